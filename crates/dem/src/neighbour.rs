//! Linear-time neighbour search: a uniform cell grid with a Verlet margin.
//!
//! The candidate list holds every pair whose gap is below `margin`. It stays valid while no grain
//! has moved (plus grown) by more than `margin / 2` since the build, because two grains then
//! approach by less than `margin`; the world rebuilds it only when that happens.

/// Builds the sorted list of candidate pairs `(i, j)`, `i < j`, with
/// `distance < Ri + Rj + margin`. Cost O(N) for a dense packing: each grain scans the 3×3 cells
/// around it, cells of side `2·R_max + margin`.
pub(crate) fn candidate_pairs(x: &[f64], y: &[f64], r: &[f64], margin: f64) -> Vec<(u32, u32)> {
    let n = x.len();
    if n < 2 {
        return Vec::new();
    }
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let mut rmax = 0.0f64;
    for i in 0..n {
        xmin = xmin.min(x[i]);
        xmax = xmax.max(x[i]);
        ymin = ymin.min(y[i]);
        ymax = ymax.max(y[i]);
        rmax = rmax.max(r[i]);
    }
    let mut h = 2.0 * rmax + margin;
    // Cap the grid at ~4 cells per grain so a stray grain far away cannot blow up memory.
    let cells_for = |h: f64| {
        let cx = ((xmax - xmin) / h).floor() as usize + 1;
        let cy = ((ymax - ymin) / h).floor() as usize + 1;
        (cx, cy)
    };
    let (mut ncx, mut ncy) = cells_for(h);
    while (ncx as f64) * (ncy as f64) > 4.0 * n as f64 + 16.0 {
        h *= 2.0;
        (ncx, ncy) = cells_for(h);
    }
    let cell_of = |i: usize| {
        let cx = (((x[i] - xmin) / h) as usize).min(ncx - 1);
        let cy = (((y[i] - ymin) / h) as usize).min(ncy - 1);
        (cx, cy)
    };
    // Counting sort of grains into cells (grains keep ascending order inside a cell).
    let mut start = vec![0u32; ncx * ncy + 1];
    let mut cell = vec![0u32; n];
    for i in 0..n {
        let (cx, cy) = cell_of(i);
        let c = cy * ncx + cx;
        cell[i] = c as u32;
        start[c + 1] += 1;
    }
    for c in 0..ncx * ncy {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut members = vec![0u32; n];
    for i in 0..n {
        let c = cell[i] as usize;
        members[fill[c] as usize] = i as u32;
        fill[c] += 1;
    }
    let mut pairs = Vec::with_capacity(4 * n);
    let mut row: Vec<u32> = Vec::with_capacity(32);
    for i in 0..n {
        let c = cell[i] as usize;
        let (cx, cy) = (c % ncx, c / ncx);
        row.clear();
        for yy in cy.saturating_sub(1)..=(cy + 1).min(ncy - 1) {
            for xx in cx.saturating_sub(1)..=(cx + 1).min(ncx - 1) {
                let cc = yy * ncx + xx;
                for &j in &members[start[cc] as usize..start[cc + 1] as usize] {
                    let ju = j as usize;
                    if ju <= i {
                        continue;
                    }
                    let dx = x[ju] - x[i];
                    let dy = y[ju] - y[i];
                    let s = r[i] + r[ju] + margin;
                    if dx * dx + dy * dy < s * s {
                        row.push(j);
                    }
                }
            }
        }
        row.sort_unstable();
        pairs.extend(row.iter().map(|&j| (i as u32, j)));
    }
    pairs
}

#[cfg(test)]
mod tests {
    use super::candidate_pairs;
    use rand::{RngExt, SeedableRng};

    /// The grid finds exactly the pairs a brute-force O(N²) search finds (exact comparison).
    #[test]
    fn grid_matches_brute_force() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let n = 600;
        let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * 0.02).collect();
        let y: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * 0.01).collect();
        let r: Vec<f64> = (0..n).map(|_| 2e-4 + rng.random::<f64>() * 4e-4).collect();
        let margin = 1e-4;
        let got = candidate_pairs(&x, &y, &r, margin);
        let mut want = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                let s = r[i] + r[j] + margin;
                if (x[j] - x[i]).powi(2) + (y[j] - y[i]).powi(2) < s * s {
                    want.push((i as u32, j as u32));
                }
            }
        }
        assert!(!want.is_empty());
        assert_eq!(got, want);
    }
}
