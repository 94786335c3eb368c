//! Convex clipping of two triangles (Sutherland–Hodgman).
//!
//! Hand-written on purpose: the transfer clips tens of thousands of triangle pairs per remesh, and
//! a fixed-size, allocation-free clipper of two CCW triangles is a dozen lines, where a general
//! polygon-boolean crate (parry2d, geo) allocates and handles cases (holes, non-convex input)
//! that never occur here. Each clip line adds at most one vertex, so the output has at most 6
//! vertices (the buffers hold 9 for safety).

/// Area of a polygon given as points, computed relative to its first vertex \[m²\].
pub fn polygon_area(p: &[[f64; 2]]) -> f64 {
    if p.len() < 3 {
        return 0.0;
    }
    let o = p[0];
    let mut a = 0.0;
    for k in 1..p.len() - 1 {
        let (u, v) = (p[k], p[k + 1]);
        a += (u[0] - o[0]) * (v[1] - o[1]) - (v[0] - o[0]) * (u[1] - o[1]);
    }
    0.5 * a
}

/// Area of the intersection of two counter-clockwise triangles \[m²\] (≥ 0).
pub fn clip_triangles(s: [[f64; 2]; 3], c: [[f64; 2]; 3]) -> f64 {
    let mut buf_a = [[0.0f64; 2]; 9];
    let mut buf_b = [[0.0f64; 2]; 9];
    let mut n = 3usize;
    buf_a[..3].copy_from_slice(&s);
    for e in 0..3 {
        let (p, q) = (c[e], c[(e + 1) % 3]);
        let (ex, ey) = (q[0] - p[0], q[1] - p[1]);
        // Inside = left of the CCW clip edge (side ≥ 0).
        let side = |v: [f64; 2]| ex * (v[1] - p[1]) - ey * (v[0] - p[0]);
        let mut m = 0usize;
        for k in 0..n {
            let a = buf_a[k];
            let b = buf_a[(k + 1) % n];
            let (sa, sb) = (side(a), side(b));
            if sa >= 0.0 && m < 9 {
                buf_b[m] = a;
                m += 1;
            }
            if (sa >= 0.0) != (sb >= 0.0) {
                let t = sa / (sa - sb);
                if m < 9 {
                    buf_b[m] = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                    m += 1;
                }
            }
        }
        if m < 3 {
            return 0.0;
        }
        std::mem::swap(&mut buf_a, &mut buf_b);
        n = m;
    }
    polygon_area(&buf_a[..n]).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_and_disjoint() {
        let t = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        // Exact in binary floating point: 0.5.
        assert_eq!(clip_triangles(t, t), 0.5);
        let u = [[2.0, 0.0], [3.0, 0.0], [2.0, 1.0]];
        assert_eq!(clip_triangles(t, u), 0.0);
    }

    #[test]
    fn half_overlap_is_symmetric() {
        // Square split along both diagonals: the two triangles share a quarter of the square.
        let a = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let b = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        let ab = clip_triangles(a, b);
        let ba = clip_triangles(b, a);
        // Intersection is the triangle (0,0),(1,0),(0.5,0.5): area 0.25, to round-off.
        assert!((ab - 0.25).abs() < 1e-15 && (ba - 0.25).abs() < 1e-15);
    }
}
