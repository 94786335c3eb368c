//! `segment_volume_changes` is the transpose of the segment-rule forces: for any pressures and
//! any small displacements of grains and walls, `Σ_p P_p·ΔV_p` equals the work of
//! `fluid_forces` on the grains and walls (less the reservoir's own work on the slot), so a
//! coupling that moves the fluid volumes by these changes conserves energy exactly.

mod common;
use common::*;
use porenet::{
    build_mesh, fluid_forces, segment_volume_changes, Displacements, FluidForces, FluidLoads,
};

/// Work of forces `f` on the displacements \[J\].
fn work(f: &FluidForces, d: &Displacements<'_>) -> (f64, f64) {
    let mut w = 0.0;
    let mut scale = 0.0;
    for g in 0..f.fx.len() {
        for term in [
            f.fx[g] * d.dx[g],
            f.fy[g] * d.dy[g],
            f.moment[g] * d.dtheta[g],
        ] {
            w += term;
            scale += term.abs();
        }
    }
    if let Some(ws) = d.walls {
        for k in 0..4 {
            w += f.wall_force[k] * ws[k];
            scale += (f.wall_force[k] * ws[k]).abs();
        }
    }
    (w, scale)
}

/// Tolerance 1e-12 of the sum of |work terms|: both sides add the same products in a different
/// order, so they agree to round-off.
#[test]
fn volume_changes_are_the_transpose_of_the_segment_forces() {
    for (name, p) in [
        ("dense", dense(301, 6e-3)),
        ("medium", medium(302, 6e-3)),
        ("edge_cases", edge_cases()),
    ] {
        let m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
        let n = p.len();
        let nv = m.n_vp();
        let pres: Vec<f64> = (0..nv)
            .map(|i| 1e7 * (1.0 + ((i * 7919) % 13) as f64 / 13.0))
            .collect();
        let dx: Vec<f64> = (0..n)
            .map(|g| 1e-9 * ((g * 37 % 11) as f64 - 5.0))
            .collect();
        let dy: Vec<f64> = (0..n).map(|g| 1e-9 * ((g * 53 % 7) as f64 - 3.0)).collect();
        let dth: Vec<f64> = (0..n).map(|g| 1e-6 * ((g % 5) as f64 - 2.0)).collect();
        for (walls, slot) in [
            (None, None),
            (Some([1e-9, -2e-9, 0.5e-9, 3e-9]), None),
            (Some([1e-9, -2e-9, 0.0, 3e-9]), Some(9e7)),
        ] {
            let d = Displacements {
                dx: &dx,
                dy: &dy,
                dtheta: &dth,
                walls,
            };
            let forces = |pr: &[f64]| {
                let loads = FluidLoads {
                    vp_pressure: pr,
                    s2s_pressure: None,
                    slot_pressure: slot,
                    t2t_shear: None,
                    s2s_shear: None,
                };
                let mut f = FluidForces::default();
                fluid_forces(&m, &p.input(), &loads, &mut f).unwrap();
                f
            };
            let (w_all, scale) = work(&forces(&pres), &d);
            let (w_res, _) = work(&forces(&vec![0.0; nv]), &d);
            let mut dv = Vec::new();
            segment_volume_changes(&m, &p.input(), &d, slot.is_some(), &mut dv).unwrap();
            let w_vp: f64 = pres.iter().zip(&dv).map(|(p, v)| p * v).sum();
            assert!(
                ((w_all - w_res) - w_vp).abs() <= 1e-12 * scale,
                "{name}, walls {walls:?}, slot {slot:?}: forces do {:e} J, fluid volumes take {w_vp:e} J",
                w_all - w_res
            );
            assert!(
                w_vp.abs() > 1e-6 * scale,
                "{name}: the test must move something"
            );
        }
    }
}
