//! Exact porosity of a packing: pore area / box area, overlaps counted once.
//!
//! The union of the discs is split into disjoint pieces by the power diagram: grain `i` owns
//! its disc clipped by the radical line of every overlapping neighbour (the contact lines of the
//! pore mesh) and by the box. Two disjoint circles have their radical line between them, so only
//! overlapping neighbours clip. The pieces tile the union exactly, even with triple overlaps,
//! and each piece's area is computed in closed form (`crate::geometry`).

use crate::geometry::{clipped_disc_area, HalfPlane};
use crate::neighbour::candidate_pairs;

/// Disc area of each grain clipped by the radical lines of its overlapping neighbours and by the
/// box `[xmin, ymin, xmax, ymax]` \[m²\]: the solid region of spec §2.
pub fn solid_areas(x: &[f64], y: &[f64], r: &[f64], bounds: [f64; 4]) -> Vec<f64> {
    let n = x.len();
    let pairs = candidate_pairs(x, y, r, 0.0);
    let mut neigh: Vec<Vec<u32>> = vec![Vec::new(); n];
    for &(i, j) in &pairs {
        neigh[i as usize].push(j);
        neigh[j as usize].push(i);
    }
    let [xmin, ymin, xmax, ymax] = bounds;
    let mut planes = Vec::with_capacity(16);
    let mut out = vec![0.0; n];
    for (i, o) in out.iter_mut().enumerate() {
        planes.clear();
        planes.push(HalfPlane {
            n: [-1.0, 0.0],
            c: -xmin,
        });
        planes.push(HalfPlane {
            n: [1.0, 0.0],
            c: xmax,
        });
        planes.push(HalfPlane {
            n: [0.0, -1.0],
            c: -ymin,
        });
        planes.push(HalfPlane {
            n: [0.0, 1.0],
            c: ymax,
        });
        for &j in &neigh[i] {
            let j = j as usize;
            // Radical line: |p − a|² − ra² = |p − b|² − rb², i.e.
            // (b − a)·p = ½(|b|² − |a|² + ra² − rb²); grain i keeps the side of its centre.
            // Unit normal, so the clipper's "line misses the disc" test compares lengths.
            let nx = x[j] - x[i];
            let ny = y[j] - y[i];
            let l = (nx * nx + ny * ny).sqrt();
            if l == 0.0 {
                continue;
            }
            let c = 0.5
                * (x[j] * x[j] + y[j] * y[j] - x[i] * x[i] - y[i] * y[i] + r[i] * r[i]
                    - r[j] * r[j]);
            planes.push(HalfPlane {
                n: [nx / l, ny / l],
                c: c / l,
            });
        }
        *o = clipped_disc_area([x[i], y[i]], r[i], &planes);
    }
    out
}

/// Area of the union of the discs clipped to the box `[xmin, ymin, xmax, ymax]` \[m²\].
pub fn union_area(x: &[f64], y: &[f64], r: &[f64], bounds: [f64; 4]) -> f64 {
    solid_areas(x, y, r, bounds).iter().sum()
}

/// Porosity `1 − union area / box area` of discs in the box `[xmin, ymin, xmax, ymax]`.
pub fn porosity(x: &[f64], y: &[f64], r: &[f64], bounds: [f64; 4]) -> f64 {
    let area = (bounds[2] - bounds[0]) * (bounds[3] - bounds[1]);
    1.0 - union_area(x, y, r, bounds) / area
}
