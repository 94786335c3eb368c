//! Plane geometry of discs: contact lines (radical chords), wall cuts, and the exact area of a
//! disc clipped by half-planes (for porosity).

use crate::walls::WallSide;
use std::f64::consts::PI;

/// A circle–circle contact line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Chord {
    /// `Ra + Rb − distance` \[m\].
    pub overlap: f64,
    /// Unit normal from a to b.
    pub normal: [f64; 2],
    /// End points: `m − h·t`, `m + h·t`, with `m` the foot of the radical line on the centre line.
    pub ends: [[f64; 2]; 2],
}

/// The chord of two overlapping circles, or `None` if they do not overlap (or one contains the
/// other, where no intersection points exist).
pub(crate) fn circle_chord(a: [f64; 2], ra: f64, b: [f64; 2], rb: f64) -> Option<Chord> {
    let dx = b[0] - a[0];
    let dy = b[1] - a[1];
    let d2 = dx * dx + dy * dy;
    let d = d2.sqrt();
    let overlap = ra + rb - d;
    if overlap <= 0.0 || d <= (ra - rb).abs() {
        return None;
    }
    let (nx, ny) = (dx / d, dy / d);
    let da = (d2 + ra * ra - rb * rb) / (2.0 * d);
    let h = (ra * ra - da * da).max(0.0).sqrt();
    let m = [a[0] + da * nx, a[1] + da * ny];
    let (tx, ty) = (-ny, nx);
    Some(Chord {
        overlap,
        normal: [nx, ny],
        ends: [
            [m[0] - h * tx, m[1] - h * ty],
            [m[0] + h * tx, m[1] + h * ty],
        ],
    })
}

/// The two points where the wall line cuts the disc, ordered along `t = (−n_y, n_x)` with
/// `n` the normal from the grain to the wall; `None` if the disc does not reach the wall.
pub(crate) fn wall_chord(
    side: WallSide,
    position: f64,
    c: [f64; 2],
    r: f64,
) -> Option<[[f64; 2]; 2]> {
    let d = side.distance(position, c[0], c[1]);
    if d >= r {
        return None;
    }
    let h = (r * r - d * d).max(0.0).sqrt();
    let [inx, iny] = side.inward_normal();
    let (nx, ny) = (-inx, -iny);
    let foot = [c[0] + d * nx, c[1] + d * ny];
    let (tx, ty) = (-ny, nx);
    Some([
        [foot[0] - h * tx, foot[1] - h * ty],
        [foot[0] + h * tx, foot[1] + h * ty],
    ])
}

/// A half-plane `{p : n·p ≤ c}`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HalfPlane {
    pub n: [f64; 2],
    pub c: f64,
}

/// Area of the disc (centre `o`, radius `r`) intersected with all half-planes, exactly (to
/// round-off): the disc's bounding square is clipped by each half-plane (Sutherland–Hodgman on
/// a convex polygon), and the area of disc ∩ convex polygon is summed over the triangles
/// (o, p_k, p_{k+1}) in closed form. Hand-written because it is 60 lines and parry2d has no
/// disc–polygon intersection area.
pub(crate) fn clipped_disc_area(o: [f64; 2], r: f64, planes: &[HalfPlane]) -> f64 {
    // Work relative to the centre.
    let s = 1.5 * r;
    let mut poly: Vec<[f64; 2]> = vec![[-s, -s], [s, -s], [s, s], [-s, s]];
    let mut next: Vec<[f64; 2]> = Vec::with_capacity(16);
    for hp in planes {
        let c = hp.c - (hp.n[0] * o[0] + hp.n[1] * o[1]);
        if c >= r {
            continue; // the line misses the disc on the kept side
        }
        if c <= -r {
            return 0.0; // the disc lies entirely outside
        }
        next.clear();
        let m = poly.len();
        for k in 0..m {
            let p = poly[k];
            let q = poly[(k + 1) % m];
            let fp = hp.n[0] * p[0] + hp.n[1] * p[1] - c;
            let fq = hp.n[0] * q[0] + hp.n[1] * q[1] - c;
            if fp <= 0.0 {
                next.push(p);
            }
            if (fp < 0.0 && fq > 0.0) || (fp > 0.0 && fq < 0.0) {
                let t = fp / (fp - fq);
                next.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
        }
        std::mem::swap(&mut poly, &mut next);
        if poly.len() < 3 {
            return 0.0;
        }
    }
    let m = poly.len();
    let mut area = 0.0;
    for k in 0..m {
        area += disc_triangle_area(poly[k], poly[(k + 1) % m], r);
    }
    area.clamp(0.0, PI * r * r)
}

/// Signed area of the disc of radius `r` at the origin intersected with triangle (0, a, b).
fn disc_triangle_area(a: [f64; 2], b: [f64; 2], r: f64) -> f64 {
    let r2 = r * r;
    let la = a[0] * a[0] + a[1] * a[1];
    let lb = b[0] * b[0] + b[1] * b[1];
    let cross = a[0] * b[1] - a[1] * b[0];
    let sector = |p: [f64; 2], q: [f64; 2]| {
        let ang = (p[0] * q[1] - p[1] * q[0]).atan2(p[0] * q[0] + p[1] * q[1]);
        0.5 * r2 * ang
    };
    let tri = |p: [f64; 2], q: [f64; 2]| 0.5 * (p[0] * q[1] - p[1] * q[0]);
    if cross == 0.0 {
        return 0.0;
    }
    // Intersections of segment a + s·(b − a), s ∈ (0, 1), with the circle.
    let d = [b[0] - a[0], b[1] - a[1]];
    let qa = d[0] * d[0] + d[1] * d[1];
    let qb = 2.0 * (a[0] * d[0] + a[1] * d[1]);
    let qc = la - r2;
    let disc = qb * qb - 4.0 * qa * qc;
    let a_in = la <= r2;
    let b_in = lb <= r2;
    if a_in && b_in {
        return tri(a, b);
    }
    if disc <= 0.0 {
        return sector(a, b);
    }
    let sq = disc.sqrt();
    let s1 = (-qb - sq) / (2.0 * qa);
    let s2 = (-qb + sq) / (2.0 * qa);
    let at = |s: f64| [a[0] + s * d[0], a[1] + s * d[1]];
    if a_in {
        // leaves the circle at s2
        let p = at(s2);
        return tri(a, p) + sector(p, b);
    }
    if b_in {
        // enters at s1
        let p = at(s1);
        return sector(a, p) + tri(p, b);
    }
    // Both ends outside: the segment either crosses the circle twice or misses it.
    if s1 > 0.0 && s2 < 1.0 {
        let p1 = at(s1);
        let p2 = at(s2);
        return sector(a, p1) + tri(p1, p2) + sector(p2, b);
    }
    sector(a, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A full disc, a half disc and a circular segment against closed forms (1e-12 relative:
    /// only round-off in atan2 and sqrt).
    #[test]
    fn clipped_disc_area_closed_forms() {
        let r = 2.0;
        let full = clipped_disc_area([1.0, -3.0], r, &[]);
        assert!((full - PI * r * r).abs() < 1e-12 * full);
        let half = clipped_disc_area(
            [1.0, -3.0],
            r,
            &[HalfPlane {
                n: [1.0, 0.0],
                c: 1.0,
            }],
        );
        assert!((half - 0.5 * PI * r * r).abs() < 1e-12 * full);
        // Segment beyond the line x = o + h: area r² acos(h/r) − h sqrt(r² − h²).
        let h = 0.7;
        let seg = r * r * (h / r).acos() - h * (r * r - h * h).sqrt();
        let cut = clipped_disc_area(
            [0.0, 0.0],
            r,
            &[HalfPlane {
                n: [1.0, 0.0],
                c: h,
            }],
        );
        assert!((cut - (PI * r * r - seg)).abs() < 1e-12 * full);
        // Two orthogonal cuts through the centre: a quarter.
        let q = clipped_disc_area(
            [0.0, 0.0],
            r,
            &[
                HalfPlane {
                    n: [1.0, 0.0],
                    c: 0.0,
                },
                HalfPlane {
                    n: [0.0, -1.0],
                    c: 0.0,
                },
            ],
        );
        assert!((q - 0.25 * PI * r * r).abs() < 1e-12 * full);
    }

    /// The chord end points lie on both circles (1e-12 relative to the radii).
    #[test]
    fn chord_ends_on_both_circles() {
        let (a, ra, b, rb) = ([0.1, 0.2], 0.5, [0.9, 0.5], 0.4);
        let ch = circle_chord(a, ra, b, rb).unwrap();
        for e in ch.ends {
            let da = ((e[0] - a[0]).powi(2) + (e[1] - a[1]).powi(2)).sqrt();
            let db = ((e[0] - b[0]).powi(2) + (e[1] - b[1]).powi(2)).sqrt();
            assert!((da - ra).abs() < 1e-12 && (db - rb).abs() < 1e-12);
        }
        assert!(circle_chord(a, 0.1, b, 0.1).is_none());
    }
}
