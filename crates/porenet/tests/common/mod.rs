//! Shared test support: seeded packings covering the geometric edge cases.
#![allow(dead_code)]

use porenet::packing::{grown_overlapping, random_loose, Packing};
use porenet::{MeshInput, MeshParams, Walls};

pub fn walls(w: f64, h: f64) -> Walls {
    Walls {
        x_min: 0.0,
        x_max: w,
        y_min: 0.0,
        y_max: h,
    }
}

pub fn params(p: &Packing, n_seg: usize) -> MeshParams {
    let mut m = MeshParams::new(&p.walls, 2.0 * p.r_max());
    m.n_seg = n_seg;
    m
}

/// A dense specimen (≈5 % porosity, overlaps capped at 0.35·R_small) in a `w × w` box.
pub fn dense(seed: u64, w: f64) -> Packing {
    grown_overlapping(seed, walls(w, w), 0.7e-3, 1.3e-3, 0.05, 0.35, 400).unwrap()
}

/// A loose packing (no contacts, gaps ≥ `gap`).
pub fn loose(seed: u64, w: f64, gap: f64) -> Packing {
    random_loose(seed, walls(w, w), 0.7e-3, 1.3e-3, 0.4, gap)
}

/// A moderately overlapping packing (porosity ≈ 20 %).
pub fn medium(seed: u64, w: f64) -> Packing {
    grown_overlapping(seed, walls(w, w), 0.7e-3, 1.3e-3, 0.2, 0.3, 400).unwrap()
}

/// Size ratio 10: diameters 0.2–2 mm, grown to ≈ 15 % porosity.
pub fn ratio10(seed: u64, w: f64) -> Packing {
    grown_overlapping(seed, walls(w, w), 0.2e-3, 2.0e-3, 0.15, 0.3, 400).unwrap()
}

/// Hand-made cases: a triple overlap, a 1e-9 m gap, grains cut by every wall and a corner.
pub fn edge_cases() -> Packing {
    let w = walls(6e-3, 6e-3);
    let r = 0.5e-3;
    let mut x = vec![];
    let mut y = vec![];
    let mut rad = vec![];
    // Triple overlap around (2, 2) mm.
    for k in 0..3 {
        let a = k as f64 * std::f64::consts::TAU / 3.0 + 0.1;
        x.push(2e-3 + 0.42e-3 * a.cos());
        y.push(2e-3 + 0.42e-3 * a.sin());
        rad.push(r);
    }
    // Two grains 1e-9 m apart.
    x.push(4e-3);
    y.push(2e-3);
    rad.push(r);
    x.push(4e-3 + 2.0 * r + 1e-9);
    y.push(2e-3);
    rad.push(r);
    // Grains cut by the walls, one by two walls near a corner, one over the slot.
    for &(cx, cy, cr) in &[
        (0.4e-3, 3.0e-3, r),
        (5.6e-3, 3.5e-3, r),
        (3.0e-3, 0.35e-3, r),
        (3.0e-3, 5.6e-3, r),
        (0.35e-3, 5.65e-3, r),
        (1.3e-3, 5.5e-3, r),
    ] {
        x.push(cx);
        y.push(cy);
        rad.push(cr);
    }
    let n = x.len();
    Packing {
        x,
        y,
        radius: rad,
        theta: (0..n).map(|i| 0.37 * i as f64).collect(),
        walls: w,
    }
}

pub fn input(p: &Packing) -> MeshInput<'_> {
    p.input()
}
