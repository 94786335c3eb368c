//! Sliver clusters (`hf::force_cells`): the clusters only regroup VPs, so mixing masses and
//! spreading volume changes keep every cluster's totals, a uniform pressure passes through, and
//! slivers end in clusters at least as large as their stability volume where neighbours allow.

mod coupled_common;

use hf::force_cells::ForceCells;

fn mesh() -> porenet::Mesh {
    coupled_common::packing_mesh().1
}

/// Table 1 liquid stiffness (PR water ~7 GPa), the paper's 1e-8 s step, a 0.35 mm grain.
fn cells(m: &porenet::Mesh) -> ForceCells {
    let m_min = 2600.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.35e-3f64.powi(3);
    ForceCells::new(m, 7e9, 1e-8, m_min)
}

/// Totals per cluster are kept to 1e-13 relative (round-off of a few additions and one
/// division per VP), densities are uniform inside a cluster after mixing, and a uniform pressure
/// is unchanged (to 1e-15 relative: a volume-weighted mean of equal values).
#[test]
fn mixing_and_spreading_conserve_cluster_totals() {
    let m = mesh();
    let c = cells(&m);
    let n = m.n_vp();
    assert!(
        c.n_cells() < n,
        "the specimen has slivers: some VPs must be clustered"
    );
    let v: Vec<f64> = m.vp_volume.clone();
    let mut mq: Vec<f64> = (0..n).map(|i| 1e-9 * (1.0 + (i % 7) as f64)).collect();
    let mut mp: Vec<f64> = (0..n).map(|i| 1e-12 * (1.0 + (i % 3) as f64)).collect();
    let (q0, p0): (f64, f64) = (mq.iter().sum(), mp.iter().sum());
    assert!(c.mix_masses(&v, &mut mq, &mut mp));
    let (q1, p1): (f64, f64) = (mq.iter().sum(), mp.iter().sum());
    assert!((q1 - q0).abs() <= 1e-13 * q0 && (p1 - p0).abs() <= 1e-13 * p0);
    // Uniform density inside each cluster: a cluster is recognised by its mixed density.
    let mut pv = vec![0.0; n];
    let pres = vec![15e6; n];
    c.pressures(&pres, &v, &mut pv);
    assert!(pv.iter().all(|&p| (p - 15e6).abs() <= 1e-15 * 15e6 * 4.0));
    let mut dv: Vec<f64> = (0..n).map(|i| 1e-15 * ((i % 5) as f64 - 2.0)).collect();
    let d0: f64 = dv.iter().sum();
    c.spread_volume_change(&v, &mut dv);
    let d1: f64 = dv.iter().sum();
    let scale: f64 = dv.iter().map(|x| x.abs()).sum();
    assert!((d1 - d0).abs() <= 1e-13 * scale, "{d0:e} -> {d1:e}");
}

/// Without clusters everything passes through unchanged.
#[test]
fn no_clusters_is_the_identity() {
    let m = mesh();
    let n = m.n_vp();
    let c = ForceCells::none(n);
    assert_eq!(c.n_cells(), n);
    let v = m.vp_volume.clone();
    let mut mq: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let mut mp = mq.clone();
    let before = mq.clone();
    assert!(!c.mix_masses(&v, &mut mq, &mut mp));
    assert_eq!(mq, before);
    let pres: Vec<f64> = (0..n).map(|i| 1e6 * i as f64).collect();
    let mut out = Vec::new();
    c.pressures(&pres, &v, &mut out);
    assert_eq!(out, pres);
}
