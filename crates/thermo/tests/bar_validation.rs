//! Must-show 1: 1D transient conduction in a bonded granular bar against the analytical series
//! solution (the paper's validation, Section 3.3.2).

mod common;

use common::{bar, T_INJ, T_ROCK};
use thermo::synthetic::bar::{analytical_temperature, GranularBar};
use thermo::*;

/// Max over grains of |T_grain − T_analytical(x_centre)| / ΔT at each dimensionless time
/// τ = D t / ℓ², explicit scheme at 0.9 × its limit.
fn errors(bar: &GranularBar, taus: &[f64]) -> Vec<f64> {
    let g = &ValidGraph::new(bar.graph.clone()).unwrap();
    let props = ConstantProperties;
    let mut state = ThermalState::uniform(g, &props, vec![], vec![], T_ROCK, T_ROCK).unwrap();
    let fluxes = OwnedFluxes::stagnant(g, 1.0);
    let mut solver = HeatSolver::new(HeatOptions::default()).unwrap();
    let dt = 0.9
        * solver
            .limits(g, &props, &state, &fluxes.view(), 1.0)
            .unwrap()
            .combined;
    let mut out = Vec::new();
    for &tau in taus {
        let t_end = tau * bar.length * bar.length / bar.diffusivity;
        while state.time < t_end {
            let step = dt.min(t_end - state.time);
            let rep = solver
                .step(g, &props, &mut state, &fluxes.view(), step)
                .unwrap();
            assert_eq!(rep.substeps, 1);
        }
        let tg = grain_mean_temperature(g, &state).unwrap();
        let e = tg
            .iter()
            .zip(&bar.centre_x)
            .map(|(t, &x)| {
                let ta = analytical_temperature(
                    x,
                    state.time,
                    bar.length,
                    bar.diffusivity,
                    T_ROCK,
                    T_INJ,
                );
                (t - ta).abs() / (T_ROCK - T_INJ)
            })
            .fold(0.0, f64::max);
        out.push(e);
        // The ledger closes the balance at every check: heat in through the hot end only.
        let scale = state.ledger.initial.abs();
        assert!(state.energy_balance_error().abs() <= 1e-12 * scale);
    }
    out
}

#[test]
fn bar_matches_series_solution_and_converges_second_order() {
    let taus = [0.05, 0.1, 0.5];
    let e10 = errors(&bar(10, 6), &taus);
    let e20 = errors(&bar(20, 6), &taus);
    for k in 0..taus.len() {
        // The lumped-grain discretisation of the bar is second order in s/ℓ; measured errors at
        // 20 grains are 2.2e-4, 1.1e-4, 4.5e-5 of ΔT: 3e-4 leaves a margin, still 100× below
        // the ~3e-2 a wrong diffusivity by 10 % would give.
        assert!(
            e20[k] < 3e-4,
            "tau {}: error {} at 20 grains",
            taus[k],
            e20[k]
        );
        // Halving s must divide the error by ~4 (measured 4.1–4.2).
        let ratio = e10[k] / e20[k];
        assert!(
            ratio > 3.5 && ratio < 4.6,
            "tau {}: error ratio {}",
            taus[k],
            ratio
        );
    }
}

#[test]
fn effective_diffusivity_is_fit_free_from_steady_state() {
    // Hold the far end too, solve the steady state with the implicit scheme, and check that the
    // conducted power equals ΔT / (N·R_p): the geometry-derived period resistance is the exact
    // discrete one (no fitting anywhere in the comparison above).
    let b = bar(12, 6);
    let per = b.cells_per_grain;
    let n = b.centre_x.len();
    let g = &mut ValidGraph::new(b.graph.clone()).unwrap();
    let (len, dist) = (g.dirichlet.length[0], g.dirichlet.dist[0]);
    g.update(|g| {
        g.dirichlet.side.push(CellSide::Solid);
        g.dirichlet.cell.push(((n - 1) * per) as u32); // the last grain's right chord cell
        g.dirichlet.length.push(len);
        g.dirichlet.dist.push(dist);
        g.dirichlet.temperature.push(T_ROCK);
    })
    .unwrap();
    let g = &*g;
    let props = ConstantProperties;
    let mut state = ThermalState::uniform(g, &props, vec![], vec![], T_ROCK, T_ROCK).unwrap();
    let fluxes = OwnedFluxes::stagnant(g, 1.0);
    let opts = HeatOptions {
        scheme: Scheme::ImplicitConduction,
        cg_tolerance: 1e-12,
        cg_max_iterations: 100_000,
        ..HeatOptions::default()
    };
    let mut solver = HeatSolver::new(opts).unwrap();
    let diffusion_time = b.length * b.length / b.diffusivity;
    // Backward Euler with Δt = ℓ²/D damps the slowest mode by 1/(1 + π²/4) ≈ 0.29 per step:
    // 40 steps leave 1e-21 of the initial deviation.
    for _ in 0..40 {
        solver
            .step(g, &props, &mut state, &fluxes.view(), diffusion_time)
            .unwrap();
    }
    let g_end = len * g.thickness * ROCK_CONDUCTIVITY / dist;
    let left = per / 2; // ring index of the left chord cell in grain 0 (n_arc + 1)
    let q = g_end * (state.solid_temperature[left] - T_INJ);
    let expected = (T_ROCK - T_INJ) / (n as f64 * b.period_resistance);
    // 1e-9 relative: the CG leaves ≤ 1e-12 K per cell against a 66 K drop.
    assert!(
        (q / expected - 1.0).abs() < 1e-9,
        "q {q} expected {expected}"
    );
}

#[test]
fn bar_structure() {
    let b = bar(8, 4);
    b.graph.validate().unwrap();
    let contacts = b
        .graph
        .solid_faces
        .kind
        .iter()
        .filter(|k| **k == SolidFaceKind::Contact)
        .count();
    assert_eq!(contacts, 7);
    assert_eq!(b.graph.n_solid(), 8 * (2 + 2 * 4));
    // Each clipped disc's fan tiles its analytic area π R² minus two circular segments, up to
    // the polygonisation of the arcs (n_arc = 4 per arc: relative defect ≈ (Δθ)²/6 ≈ 5 %).
    let r: f64 = 0.018 / 8.0 / 1.8;
    let s: f64 = 0.018 / 8.0;
    let phi = (0.5 * s / r).acos();
    let segment = r * r * (phi - phi.sin() * phi.cos());
    let exact = std::f64::consts::PI * r * r - 2.0 * segment;
    let fan: f64 = b.graph.solid.area[..b.cells_per_grain].iter().sum();
    assert!(fan < exact && fan > 0.94 * exact, "fan {fan} exact {exact}");
}

#[test]
fn face_geometry_helper() {
    // Unit right triangle pair sharing the hypotenuse edge (1,0)–(0,1).
    let (p, q) = ([1.0, 0.0], [0.0, 1.0]);
    let ca = geometry::centroid([0.0, 0.0], p, q);
    let cb = geometry::centroid([1.0, 1.0], p, q);
    let (len, da, db) = geometry::face_geometry(p, q, ca, cb);
    assert!((len - 2f64.sqrt()).abs() < 1e-15);
    // Centroid (1/3, 1/3) lies (1 − 2/3)/√2 from the line x + y = 1.
    assert!((da - (1.0 / 3.0) / 2f64.sqrt()).abs() < 1e-15);
    assert!((db - da).abs() < 1e-15);
}
