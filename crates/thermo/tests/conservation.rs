//! Must-show 3: energy conserved to round-off over 10⁵ steps in a closed system; a step above the
//! limit is sub-cycled or refused; the implicit conduction option.

mod common;

use common::{T_INJ, T_ROCK};
use thermo::synthetic::hash_unit;
use thermo::synthetic::specimen::{synthetic_specimen, SpecimenSpec, SyntheticSpecimen};
use thermo::*;

/// A small closed specimen: 3×3 mm, 12×12×2 triangles, 9 grains; no reservoirs, adiabatic walls.
fn small() -> SyntheticSpecimen {
    synthetic_specimen(&SpecimenSpec {
        side: 3e-3,
        grid: 12,
        grains_per_side: 3,
        pore_probability: 0.55,
        s2s_aperture: 8.8e-9,
        thickness: 2.6e-3,
    })
}

/// Masses (liquid 60 %, gas 40 % by volume at 1000 / 170 kg/m³) and seeded random temperatures.
fn state(sp: &SyntheticSpecimen) -> ThermalState {
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let t = g.thickness;
    let mq = sp.fluid_area.iter().map(|a| 0.6 * 1000.0 * a * t).collect();
    let mp = sp.fluid_area.iter().map(|a| 0.4 * 170.0 * a * t).collect();
    let tf = (0..g.n_fluid)
        .map(|i| T_INJ + (T_ROCK - T_INJ) * hash_unit(i as u64))
        .collect();
    let ts = (0..g.n_solid())
        .map(|j| T_INJ + (T_ROCK - T_INJ) * hash_unit(7 + 3 * j as u64))
        .collect();
    ThermalState::new(g, &ConstantProperties, mq, mp, tf, ts).unwrap()
}

/// Zero-net fluxes that change every step: a fixed random pattern times sin(ωt), so VP masses
/// oscillate (never drain) while both phases move through T2T and S2S channels.
fn oscillating(fl: &mut OwnedFluxes, pattern: &[f64], phase: f64, amp: f64) {
    let s = phase.sin();
    for (k, p) in pattern.iter().enumerate() {
        fl.channel_liquid[k] = amp * p * s;
        fl.channel_gas[k] = -0.3 * amp * p * s;
    }
}

#[test]
fn closed_system_conserves_energy_over_1e5_steps() {
    let sp = small();
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let mut st = state(&sp);
    let e0 = st.total_energy();
    let (mq0, mp0) = st.total_mass();
    let pattern: Vec<f64> = (0..g.n_channels())
        .map(|k| hash_unit(99 + k as u64) - 0.5)
        .collect();
    let mut fl = OwnedFluxes::stagnant(g, 0.6);
    let mut solver = HeatSolver::new(HeatOptions::default()).unwrap();
    let lim = solver
        .limits(g, &ConstantProperties, &st, &fl.view(), 1.0)
        .unwrap();
    let dt = 0.5 * lim.combined;
    // Flux amplitude: 0.05 of the smallest VP mass per advection time, period 200 steps.
    let m_min = st.gas_mass.iter().cloned().fold(f64::INFINITY, f64::min);
    let amp = 0.05 * m_min / (200.0 * dt);
    let steps = 100_000;
    let mut substeps = 0;
    for n in 0..steps {
        oscillating(
            &mut fl,
            &pattern,
            2.0 * std::f64::consts::PI * n as f64 / 200.0,
            amp,
        );
        substeps += solver
            .step(g, &ConstantProperties, &mut st, &fl.view(), dt)
            .unwrap()
            .substeps;
    }
    assert_eq!(substeps, steps, "the step stays below its limit");
    let err = (st.total_energy() - e0).abs() / e0;
    // Round-off: each step adds ~n_cells rounding errors of relative size 1.1e-16 that mostly
    // cancel (measured drift 1.4e-15); 1e-13 still flags any non-antisymmetric flux, which would
    // drift by ≳ 1e-6 here.
    assert!(
        err < 1e-13,
        "relative energy drift {err:e} after {steps} steps"
    );
    let (mq, mp) = st.total_mass();
    assert!(((mq - mq0) / mq0).abs() < 1e-12 && ((mp - mp0) / mp0).abs() < 1e-12);
    // Relaxed towards equilibrium: all temperatures inside the initial range (max principle).
    let all = st.fluid_temperature.iter().chain(&st.solid_temperature);
    assert!(all.clone().all(|&t| (T_INJ..=T_ROCK).contains(&t)));
    eprintln!("closed system: relative energy drift {err:e} after {steps} steps");
}

#[test]
fn step_above_limit_is_subcycled_exactly_like_manual_substeps() {
    let sp = small();
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let pattern: Vec<f64> = (0..g.n_channels())
        .map(|k| hash_unit(5 + k as u64) - 0.5)
        .collect();
    let mut fl = OwnedFluxes::stagnant(g, 0.6);
    let st0 = state(&sp);
    let m_min = st0.gas_mass.iter().cloned().fold(f64::INFINITY, f64::min);
    let mut solver = HeatSolver::new(HeatOptions::default()).unwrap();
    let lim = solver
        .limits(g, &ConstantProperties, &st0, &fl.view(), 1.0)
        .unwrap()
        .combined;
    oscillating(&mut fl, &pattern, 1.0, 0.02 * m_min / lim);
    let lim = solver
        .limits(g, &ConstantProperties, &st0, &fl.view(), 5.0 * lim)
        .unwrap()
        .combined;
    let dt = 5.0 * lim;

    let mut a = st0.clone();
    let rep = solver
        .step(g, &ConstantProperties, &mut a, &fl.view(), dt)
        .unwrap();
    assert_eq!(rep.substeps, (5.0f64 / 0.9).ceil() as usize);
    let mut b = st0.clone();
    for _ in 0..rep.substeps {
        solver
            .step(g, &ConstantProperties, &mut b, &fl.view(), rep.dt_sub)
            .unwrap();
    }
    // Same coefficients, same operations in the same order: identical to the last bit.
    assert_eq!(a.fluid_temperature, b.fluid_temperature);
    assert_eq!(a.solid_temperature, b.solid_temperature);
    assert_eq!(a.liquid_mass, b.liquid_mass);

    // With sub-cycling off the same step is refused, naming the limit.
    let mut strict = HeatSolver::new(HeatOptions {
        subcycling: false,
        ..HeatOptions::default()
    })
    .unwrap();
    let mut c = st0.clone();
    let err = strict
        .step(g, &ConstantProperties, &mut c, &fl.view(), dt)
        .unwrap_err();
    let msg = err.to_string();
    assert!(matches!(
        err,
        ThermoError::StepAboveLimit {
            kind: LimitKind::Combined,
            ..
        }
    ));
    assert!(msg.contains("advection+diffusion stability limit"), "{msg}");
    assert_eq!(c, st0);
    // A step within the limit is accepted unchanged.
    let ok = strict
        .step(g, &ConstantProperties, &mut c, &fl.view(), 0.8 * lim)
        .unwrap();
    assert_eq!(ok.substeps, 1);

    // And a step needing more sub-steps than allowed is an error, not a silent blow-up.
    let mut capped = HeatSolver::new(HeatOptions {
        max_substeps: 3,
        ..HeatOptions::default()
    })
    .unwrap();
    let err = capped
        .step(g, &ConstantProperties, &mut st0.clone(), &fl.view(), dt)
        .unwrap_err();
    assert!(matches!(err, ThermoError::TooManySubsteps { .. }), "{err}");
}

fn run(sp: &SyntheticSpecimen, scheme: Scheme, dt: f64, t_end: f64) -> (ThermalState, usize) {
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let mut st = state(sp);
    let fl = OwnedFluxes::stagnant(g, 0.6);
    let mut solver = HeatSolver::new(HeatOptions {
        scheme,
        ..HeatOptions::default()
    })
    .unwrap();
    let mut it = 0;
    while st.time < t_end * (1.0 - 1e-12) {
        it += solver
            .step(g, &ConstantProperties, &mut st, &fl.view(), dt)
            .unwrap()
            .cg_iterations;
    }
    (st, it)
}

fn max_diff(a: &ThermalState, b: &ThermalState) -> f64 {
    let f = a.fluid_temperature.iter().zip(&b.fluid_temperature);
    let s = a.solid_temperature.iter().zip(&b.solid_temperature);
    f.chain(s).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn implicit_conduction_is_stable_monotone_conservative_and_first_order() {
    let sp = small();
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let st = state(&sp);
    let fl = OwnedFluxes::stagnant(g, 0.6);
    let lim = HeatSolver::new(HeatOptions::default())
        .unwrap()
        .limits(g, &ConstantProperties, &st, &fl.view(), 1.0)
        .unwrap()
        .diffusion;
    let t_end = 400.0 * lim;
    // Reference: explicit at 1/4 of its limit.
    let (reference, _) = run(&sp, Scheme::Explicit, 0.25 * lim, t_end);
    let mut errors = Vec::new();
    for &factor in &[100.0, 50.0, 25.0] {
        let (imp, iterations) = run(&sp, Scheme::ImplicitConduction, factor * lim, t_end);
        let e0 = imp.ledger.initial;
        assert!(
            (imp.total_energy() - e0).abs() <= 1e-13 * e0,
            "energy at dt = {factor}×limit"
        );
        let all = imp.fluid_temperature.iter().chain(&imp.solid_temperature);
        assert!(all
            .clone()
            .all(|&t| (T_INJ - 1e-9..=T_ROCK + 1e-9).contains(&t)));
        assert!(iterations > 0);
        errors.push(max_diff(&imp, &reference));
    }
    // Backward Euler is first order: halving Δt halves the error (measured ratios 2.02, 2.02).
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            ratio > 1.8 && ratio < 2.2,
            "error ratio {ratio}, errors {errors:?}"
        );
    }
    // And even at 100× the explicit limit the answer is within a fraction of a kelvin.
    assert!(errors[0] < 1.0, "errors {errors:?}");
    eprintln!("implicit errors at 100/50/25 × limit: {errors:?} K");
}
