//! Must-show 2: a temperature front advected along a channel chain moves at the speed the mass
//! flux implies, with no overshoot or undershoot.

mod common;

use common::{T_INJ, T_ROCK};
use thermo::synthetic::chain::channel_chain;
use thermo::*;

const N: usize = 80;
/// Liquid and gas mass per VP \[kg\] (a 0.1 mm × 0.1 mm × 2.6 mm pore at ~1000 and ~170 kg/m³).
const MQ: f64 = 2.6e-8;
const MP: f64 = 4.4e-9;

struct Run {
    graph: ValidGraph,
    state: ThermalState,
    fluxes: OwnedFluxes,
}

/// A chain carrying liquid flux `fq` and gas flux `fp` \[kg/s\] from the inlet reservoir to the
/// outlet; `width` > 0 adds fluid conduction along it.
fn setup(fq: f64, fp: f64, width: f64, gas: bool) -> Run {
    let graph = ValidGraph::new(channel_chain(
        N,
        width,
        1e-4,
        2.6e-3,
        273.15,
        T_INJ,
        FluidMaterial::table1(),
    ))
    .unwrap();
    let mp = if gas { MP } else { 0.0 };
    let state = ThermalState::uniform(
        &graph,
        &ConstantProperties,
        vec![MQ; N],
        vec![mp; N],
        T_ROCK,
        T_ROCK,
    )
    .unwrap();
    let mut fluxes = OwnedFluxes::stagnant(&graph, 1.0);
    fluxes.channel_liquid.fill(fq);
    fluxes.channel_gas.fill(fp);
    fluxes.reservoir_liquid = vec![fq, -fq];
    fluxes.reservoir_gas = vec![fp, -fp];
    Run {
        graph,
        state,
        fluxes,
    }
}

/// Cells the front has filled: Σ C_i (T0 − T_i) / (C_cell (T0 − T_in)). Exact conservation of
/// energy and mass makes it equal to (heat-capacity flux · t) / C_cell before breakthrough.
fn filled(r: &Run) -> f64 {
    let mat = FluidMaterial::table1();
    let cell = MQ * mat.cp_liquid + r.state.gas_mass[0] * mat.cp_gas;
    (0..N)
        .map(|i| {
            let c = r.state.liquid_mass[i] * mat.cp_liquid + r.state.gas_mass[i] * mat.cp_gas;
            c * (T_ROCK - r.state.fluid_temperature[i]) / (T_INJ - T_ROCK).abs()
        })
        .sum::<f64>()
        / cell
}

/// First position (in cells, linear interpolation between centres) where T crosses the midpoint.
fn half_crossing(t: &[f64]) -> f64 {
    let mid = 0.5 * (T_ROCK + T_INJ);
    for i in 1..t.len() {
        if t[i] > mid {
            return (i - 1) as f64 + (mid - t[i - 1]) / (t[i] - t[i - 1]);
        }
    }
    t.len() as f64
}

fn advect(r: &mut Run, dt: f64, steps: usize, subcycling: bool) -> Vec<StepReport> {
    let mut solver = HeatSolver::new(HeatOptions {
        subcycling,
        ..HeatOptions::default()
    })
    .unwrap();
    let mut reports = Vec::new();
    for _ in 0..steps {
        let rep = solver
            .step(
                &r.graph,
                &ConstantProperties,
                &mut r.state,
                &r.fluxes.view(),
                dt,
            )
            .unwrap();
        // No overshoot or undershoot: the update is a convex combination of old temperatures and
        // the inlet temperature; 1e-10 K allows for round-off only.
        for &t in &r.state.fluid_temperature {
            assert!(
                (T_INJ - 1e-10..=T_ROCK + 1e-10).contains(&t),
                "T = {t} out of bounds"
            );
        }
        reports.push(rep);
    }
    reports
}

#[test]
fn liquid_front_moves_at_flux_speed_without_overshoot() {
    let fq = 1e-6; // kg/s: one cell's liquid passes in 0.026 s
    let mut r = setup(fq, 0.0, 0.0, false);
    let mut solver = HeatSolver::new(HeatOptions::default()).unwrap();
    let lim = solver
        .limits(
            &r.graph,
            &ConstantProperties,
            &r.state,
            &r.fluxes.view(),
            1e-3,
        )
        .unwrap();
    // Pure advection: the limit is exactly the time to empty one VP, m / ṁ.
    assert!((lim.advection / (MQ / fq) - 1.0).abs() < 1e-12);
    assert_eq!(lim.combined, lim.advection);
    let dt = 0.5 * MQ / fq; // Courant number 0.5
    let steps = 80; // the front travels 40 cells
    advect(&mut r, dt, steps, false);
    let expected = fq * r.state.time / MQ;
    assert!((expected - 40.0).abs() < 1e-9);
    // Exact: energy and mass conservation fix the filled volume (round-off tolerance).
    assert!(
        (filled(&r) / expected - 1.0).abs() < 1e-12,
        "filled {}",
        filled(&r)
    );
    // The mid-temperature point sits at the advected distance; upwind smears the front
    // symmetrically (binomial profile, σ ≈ 3.2 cells here), so its median lies within one cell.
    // The cell-centred front starts at x = −0.5 (the inlet face), hence the offset.
    let x_half = half_crossing(&r.state.fluid_temperature) + 0.5;
    assert!(
        (x_half - expected).abs() < 1.0,
        "front at {x_half}, expected {expected}"
    );
    // Masses are untouched: inflow = outflow everywhere.
    assert!(r
        .state
        .liquid_mass
        .iter()
        .all(|&m| (m / MQ - 1.0).abs() < 1e-12));
}

#[test]
fn two_phase_front_moves_at_heat_capacity_weighted_speed() {
    // Liquid and gas move at different mass rates; the thermal front moves at
    // (ṁ_q c_q + ṁ_p c_p) / (m_q c_q + m_p c_p) cells per second.
    let (fq, fp) = (1e-6, 8e-7);
    let mut r = setup(fq, fp, 0.0, true);
    let mat = FluidMaterial::table1();
    let rate = (fq * mat.cp_liquid + fp * mat.cp_gas) / (MQ * mat.cp_liquid + MP * mat.cp_gas);
    let dt = 0.4 / rate;
    advect(&mut r, dt, 100, false);
    let expected = rate * r.state.time;
    assert!((filled(&r) / expected - 1.0).abs() < 1e-12);
    let x_half = half_crossing(&r.state.fluid_temperature) + 0.5;
    assert!(
        (x_half - expected).abs() < 1.0,
        "front at {x_half}, expected {expected}"
    );
}

#[test]
fn subcycled_advection_stays_monotone_and_on_speed() {
    let fq = 1e-6;
    let mut r = setup(fq, 0.0, 1e-4, false);
    let dt = 10.0 * MQ / fq; // 10× the advection limit
    let reps = advect(&mut r, dt, 4, true);
    for rep in &reps {
        // With conduction on, the combined limit C/(out + ΣG) is ≈ 0.57 m/ṁ, so ≈ 20 sub-steps.
        let needed = (dt / (0.9 * rep.limits.combined)).ceil() as usize;
        assert_eq!(rep.substeps, needed);
        assert!(rep.substeps > 10);
        assert!(rep.dt_sub <= 0.9 * rep.limits.combined * (1.0 + 1e-12));
    }
    let expected = fq * r.state.time / MQ;
    assert!((filled(&r) / expected - 1.0).abs() < 1e-12);
}

#[test]
fn refused_above_advection_limit_when_subcycling_is_off() {
    let fq = 1e-6;
    let mut r = setup(fq, 0.0, 0.0, false);
    let before = r.state.clone();
    let mut solver = HeatSolver::new(HeatOptions {
        subcycling: false,
        ..HeatOptions::default()
    })
    .unwrap();
    let err = solver
        .step(
            &r.graph,
            &ConstantProperties,
            &mut r.state,
            &r.fluxes.view(),
            2.0 * MQ / fq,
        )
        .unwrap_err();
    match &err {
        ThermoError::StepAboveLimit { limit, .. } => {
            assert!((limit / (MQ / fq) - 1.0).abs() < 1e-12)
        }
        e => panic!("unexpected error {e}"),
    }
    assert!(err.to_string().contains("stability limit"), "{err}");
    assert_eq!(r.state, before, "a refused step must not touch the state");
}

#[test]
fn reservoir_enthalpy_is_in_the_ledger() {
    let fq = 1e-6;
    let mut r = setup(fq, 3e-7, 1e-4, true);
    advect(&mut r, 0.3 * MQ / fq, 300, true);
    // Net reservoir enthalpy in − out equals the energy change; relative to the throughput.
    let err = r.state.energy_balance_error();
    let scale = r
        .state
        .ledger
        .reservoir
        .abs()
        .max(r.state.ledger.initial.abs());
    assert!(
        err.abs() <= 1e-12 * scale,
        "balance error {err} J of {scale} J"
    );
    assert!(
        r.state.ledger.reservoir < 0.0,
        "cold inflow, hot outflow: net energy leaves"
    );
}
