//! Test data shared by the `output_*` test binaries: a deterministic bit source, frames shaped
//! like the simulation's, diagnostics rows and checkpoint states.
#![allow(dead_code)] // each test binary uses a subset

use hf::output::{Array, Checkpoint, DiagnosticsRow, Frame, Group, RunMeta, Topology};

/// Deterministic bit source for test data (splitmix64).
pub struct Bits(pub u64);
impl Bits {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in 0..n.
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    /// A NaN-free f64 from random bits: uniform over bit patterns, so every exponent (including
    /// subnormals and infinities) appears.
    pub fn f64_bits(&mut self) -> f64 {
        loop {
            let x = f64::from_bits(self.next());
            if !x.is_nan() {
                return x;
            }
        }
    }
}

/// A frame shaped like the simulation's: grains (points), bonds (lines between grains), VPs
/// (triangles over grain centres, count varying with `k` as after a remesh) and solid cells.
pub fn synthetic_frame(k: u64, n_grains: usize) -> Frame {
    let mut r = Bits(k * 7919 + 1);
    let xy: Vec<[f64; 2]> = (0..n_grains)
        .map(|_| [r.unit() * 0.03, r.unit() * 0.03])
        .collect();
    let force: Vec<[f64; 2]> = (0..n_grains)
        .map(|_| [r.unit() - 0.5, r.unit() - 0.5])
        .collect();
    let grains = Group::new("grains", Topology::points("xy"))
        .unwrap()
        .with("xy", Array::from_rows(&xy))
        .unwrap()
        .with(
            "radius",
            Array::from_vec(
                (0..n_grains)
                    .map(|_| 3.5e-4 + 3e-4 * r.unit())
                    .collect::<Vec<f64>>(),
            ),
        )
        .unwrap()
        .with("T", Array::from_vec(vec![343.15 + k as f64; n_grains]))
        .unwrap()
        .with("force", Array::from_rows(&force))
        .unwrap()
        .with(
            "id",
            Array::from_vec((0..n_grains as i64).collect::<Vec<i64>>()),
        )
        .unwrap();
    let n_bonds = 2 * n_grains;
    let pairs: Vec<[u32; 2]> = (0..n_bonds)
        .map(|_| {
            [
                r.below(n_grains as u64) as u32,
                r.below(n_grains as u64) as u32,
            ]
        })
        .collect();
    let bonds = Group::new("bonds", Topology::lines("grains", "xy", "pairs"))
        .unwrap()
        .with("pairs", Array::from_rows(&pairs))
        .unwrap()
        .with(
            "broken",
            Array::from_vec(
                (0..n_bonds)
                    .map(|i| u8::from(i as u64 % (k + 2) == 0))
                    .collect::<Vec<u8>>(),
            ),
        )
        .unwrap()
        .with("break_time", Array::from_vec(vec![f64::INFINITY; n_bonds]))
        .unwrap();
    // VP count changes with k, as it does on every remesh.
    let n_vp = 2 * n_grains - 3 + (k as usize % 5);
    let tri: Vec<[i64; 3]> = (0..n_vp)
        .map(|_| [0, 1, 2].map(|_| r.below(n_grains as u64) as i64))
        .collect();
    let vps = Group::new("vps", Topology::triangles("grains", "xy", "triangles"))
        .unwrap()
        .with("triangles", Array::from_rows(&tri))
        .unwrap()
        .with(
            "P",
            Array::from_vec(
                (0..n_vp)
                    .map(|_| 1.5e7 + 7.5e7 * r.unit())
                    .collect::<Vec<f64>>(),
            ),
        )
        .unwrap()
        .with(
            "liquid_fraction",
            Array::from_vec((0..n_vp).map(|_| r.unit()).collect::<Vec<f64>>()),
        )
        .unwrap()
        .with(
            "T",
            Array::from_vec(
                (0..n_vp)
                    .map(|_| 300.0 + 40.0 * r.unit())
                    .collect::<Vec<f64>>(),
            ),
        )
        .unwrap();
    let n_cells = n_grains / 2;
    let ctri: Vec<[u32; 3]> = (0..n_cells)
        .map(|_| [0, 1, 2].map(|_| r.below(n_grains as u64) as u32))
        .collect();
    let cells = Group::new(
        "solid_cells",
        Topology::triangles("grains", "xy", "triangles"),
    )
    .unwrap()
    .with("triangles", Array::from_rows(&ctri))
    .unwrap()
    .with(
        "T",
        Array::from_vec((0..n_cells).map(|_| 343.0 + r.unit()).collect::<Vec<f64>>()),
    )
    .unwrap();
    Frame::new(k as f64 * 1e-4, k * 10_000)
        .with(grains)
        .unwrap()
        .with(bonds)
        .unwrap()
        .with(vps)
        .unwrap()
        .with(cells)
        .unwrap()
}

pub fn diag(k: u64) -> DiagnosticsRow {
    let mut d = DiagnosticsRow::new(k as f64 * 1e-4, k * 10_000);
    d.set("injected_mass_kg", 1e-6 * k as f64).unwrap();
    d.set("mass_balance_rel_error", 1e-14 * k as f64).unwrap();
    d.set("broken_bonds", (3 * k) as f64).unwrap();
    d.set("remeshes", k as f64).unwrap();
    d
}

pub fn meta() -> RunMeta {
    RunMeta {
        scene: "[specimen]\nwidth_m = 0.01\n# ünïcode ok\n".into(),
        seed: 42,
    }
}

/// Values that a careless format would change: signed zeros, subnormals, extremes, infinities.
pub fn special_values() -> Vec<f64> {
    vec![
        0.0,
        -0.0,
        f64::MIN_POSITIVE,
        f64::MIN_POSITIVE / 2.0, // subnormal
        -f64::MIN_POSITIVE / 3.0,
        f64::from_bits(1), // smallest subnormal
        -f64::from_bits(1),
        f64::from_bits(0x000F_FFFF_FFFF_FFFF), // largest subnormal
        f64::MAX,
        f64::MIN,
        f64::EPSILON,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1.0 / 3.0,
        343.15,
        9e7,
    ]
}

pub fn state(seed: u64, n: usize) -> Checkpoint {
    let mut r = Bits(seed);
    let mut c = Checkpoint::new(seed * 1000, seed as f64 * 1e-5);
    let mut x: Vec<f64> = special_values();
    x.extend((0..n).map(|_| r.f64_bits()));
    c.arrays.insert("grains.x".into(), Array::from_vec(x));
    let xy: Vec<f64> = (0..2 * n).map(|_| r.f64_bits()).collect();
    c.arrays
        .insert("grains.xy".into(), Array::from_flat(xy, 2).unwrap());
    c.arrays.insert(
        "bonds.pairs".into(),
        Array::from_flat((0..2 * n as u32).collect::<Vec<u32>>(), 2).unwrap(),
    );
    c.arrays.insert(
        "bonds.broken".into(),
        Array::from_vec((0..n).map(|i| (i % 3 == 0) as u8).collect::<Vec<u8>>()),
    );
    c.arrays.insert(
        "ids".into(),
        Array::from_vec((0..n as i64).map(|i| i - 7).collect::<Vec<i64>>()),
    );
    c.arrays
        .insert("empty".into(), Array::from_vec(Vec::<f64>::new()));
    for (i, v) in special_values().into_iter().enumerate() {
        c.scalars.insert(format!("s{i:02}"), v);
    }
    c.scalars.insert("wall.top.y".into(), r.f64_bits());
    c.counters.insert("remeshes".into(), r.next());
    c.counters.insert("max".into(), u64::MAX);
    c.blobs
        .insert("scene".into(), b"[specimen]\nwidth_m = 0.03\n".to_vec());
    c.blobs
        .insert("rng".into(), (0..32).map(|_| r.next() as u8).collect());
    c.blobs.insert("nul_bytes".into(), vec![0, 0, 255, 0]);
    c.blobs.insert("none".into(), vec![]);
    c
}

pub fn assert_bitwise_eq(a: &Checkpoint, b: &Checkpoint) {
    assert_eq!(a.step, b.step);
    assert_eq!(a.time_s.to_bits(), b.time_s.to_bits());
    assert_eq!(
        a.arrays.keys().collect::<Vec<_>>(),
        b.arrays.keys().collect::<Vec<_>>()
    );
    for (k, x) in &a.arrays {
        let y = &b.arrays[k];
        assert_eq!(x.shape(), y.shape(), "{k}");
        assert_eq!(x.dtype(), y.dtype(), "{k}");
        if let (Some(u), Some(v)) = (x.values::<f64>(), y.values::<f64>()) {
            // PartialEq would call -0.0 == 0.0; the bits must match exactly.
            let bad = u
                .iter()
                .zip(v)
                .position(|(p, q)| p.to_bits() != q.to_bits());
            assert_eq!(bad, None, "{k}");
        } else {
            assert_eq!(x, y, "{k}");
        }
    }
    assert_eq!(a.scalars.len(), b.scalars.len());
    for (k, v) in &a.scalars {
        assert_eq!(v.to_bits(), b.scalars[k].to_bits(), "{k}");
    }
    assert_eq!(a.counters, b.counters);
    assert_eq!(a.blobs, b.blobs);
}
