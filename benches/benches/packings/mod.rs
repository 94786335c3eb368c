//! The packings the pore-mesh benchmarks share (`porenet`, `porenet_paired`).

use porenet::packing::{read_packing_csv, Packing};

/// The reference specimen: tests/data/packing_reference_5pct.csv, 1114 grains from
/// `dem::prepare` + `confine` (seed 1).
pub fn reference() -> Packing {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/data/packing_reference_5pct.csv"
    );
    read_packing_csv(std::path::Path::new(path), None).expect("reference packing")
}

/// The packing with every grain nudged by a deterministic pattern (≤ 2 µm, 2 mrad), as between
/// two remeshes.
pub fn nudged(p: &Packing) -> Packing {
    let mut q = p.clone();
    for g in 0..q.len() {
        let s = (g as f64 * 0.618).fract() - 0.5;
        q.x[g] += 4e-6 * s;
        q.y[g] -= 3e-6 * s;
        q.theta[g] += 4e-3 * s;
    }
    q
}
