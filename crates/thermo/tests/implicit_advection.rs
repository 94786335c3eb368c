//! `Scheme::Implicit` (backward-Euler upwind advection, then backward-Euler conduction): one
//! step whatever the throughput, monotone, conservative to round-off, first order in time, and
//! solved exactly in flow order or, on cycles, by sweeps.

mod common;

use common::{T_INJ, T_ROCK};
use thermo::synthetic::chain::channel_chain;
use thermo::synthetic::hash_unit;
use thermo::synthetic::specimen::{synthetic_specimen, SpecimenSpec};
use thermo::*;

const N: usize = 60;
/// Liquid and gas mass per VP \[kg\] (as in tests/advection.rs).
const MQ: f64 = 2.6e-8;
const MP: f64 = 4.4e-9;

/// A chain carrying `fq`, `fp` \[kg/s\] from the inlet reservoir to the outlet, with fluid
/// conduction along it; VP `sliver` (if any) holds `1e-4` of the others' fluid.
fn chain(fq: f64, fp: f64, sliver: Option<usize>) -> (ValidGraph, ThermalState, OwnedFluxes) {
    let graph = ValidGraph::new(channel_chain(
        N,
        1e-4,
        1e-4,
        2.6e-3,
        273.15,
        T_INJ,
        FluidMaterial::table1(),
    ))
    .unwrap();
    let mut mq = vec![MQ; N];
    let mut mp = vec![MP; N];
    if let Some(s) = sliver {
        mq[s] *= 1e-4;
        mp[s] *= 1e-4;
    }
    let state = ThermalState::uniform(&graph, &ConstantProperties, mq, mp, T_ROCK, T_ROCK).unwrap();
    let mut fl = OwnedFluxes::stagnant(&graph, 0.85);
    fl.channel_liquid.fill(fq);
    fl.channel_gas.fill(fp);
    fl.reservoir_liquid = vec![fq, -fq];
    fl.reservoir_gas = vec![fp, -fp];
    (graph, state, fl)
}

fn solver(scheme: Scheme) -> HeatSolver {
    HeatSolver::new(HeatOptions {
        scheme,
        ..HeatOptions::default()
    })
    .unwrap()
}

/// Runs to `t_end` in steps of `dt`; asserts the bounds after every step (no overshoot: 1e-9 K
/// of round-off) and returns the state and the sub-steps taken.
fn run(scheme: Scheme, sliver: Option<usize>, dt: f64, t_end: f64) -> (ThermalState, usize) {
    let (g, mut st, fl) = chain(1e-6, 2e-7, sliver);
    let mut s = solver(scheme);
    let mut substeps = 0;
    while st.time < t_end * (1.0 - 1e-12) {
        let rep = s
            .step(&g, &ConstantProperties, &mut st, &fl.view(), dt)
            .unwrap();
        substeps += rep.substeps;
        for &t in st.fluid_temperature.iter().chain(&st.solid_temperature) {
            assert!(
                (T_INJ - 1e-9..=T_ROCK + 1e-9).contains(&t),
                "{scheme:?}: T = {t} out of bounds"
            );
        }
    }
    (st, substeps)
}

fn max_diff(a: &ThermalState, b: &ThermalState) -> f64 {
    let f = a.fluid_temperature.iter().zip(&b.fluid_temperature);
    let s = a.solid_temperature.iter().zip(&b.solid_temperature);
    f.chain(s).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Largest distance of any cell's temperature from `t` \[K\].
fn deviation(st: &ThermalState, t: f64) -> f64 {
    st.fluid_temperature
        .iter()
        .chain(&st.solid_temperature)
        .map(|x| (x - t).abs())
        .fold(0.0, f64::max)
}

/// Energy balance error relative to the throughput (reservoir enthalpy) or the content.
fn balance(st: &ThermalState) -> f64 {
    st.energy_balance_error().abs() / st.ledger.reservoir.abs().max(st.ledger.initial.abs())
}

/// The chain with a solver of `scheme` and a step of 20× the explicit advection limit.
fn chain_at_twenty_times_the_limit(
    scheme: Scheme,
) -> (ValidGraph, ThermalState, OwnedFluxes, HeatSolver, f64) {
    let (g, st, fl) = chain(1e-6, 2e-7, None);
    let mut s = solver(scheme);
    let lim = s
        .limits(&g, &ConstantProperties, &st, &fl.view(), 1.0)
        .unwrap();
    (g, st, fl, s, 20.0 * lim.advection)
}

#[test]
fn one_step_at_twenty_times_the_advection_limit_is_monotone_and_conservative() {
    let (g, mut st, fl, mut s, dt) = chain_at_twenty_times_the_limit(Scheme::Implicit);
    for _ in 0..10 {
        let rep = s
            .step(&g, &ConstantProperties, &mut st, &fl.view(), dt)
            .unwrap();
        assert_eq!(rep.substeps, 1, "the implicit scheme never sub-steps");
        // A chain's fluxes have no cycle: one sweep in flow order is exact.
        assert_eq!(rep.advection_sweeps, 1);
        assert!(rep.cg_iterations > 0);
    }
    // The cold front enters from the inlet: temperatures rise monotonically along the chain
    // (upwind backward Euler is an M-matrix scheme), within the bounds.
    let tf = &st.fluid_temperature;
    assert!(tf.windows(2).all(|w| w[0] <= w[1] + 1e-12), "{tf:?}");
    assert!(tf[0] < T_ROCK - 1.0 && tf[0] >= T_INJ - 1e-9);
    let b = balance(&st);
    assert!(b < 1e-12, "energy balance error {b:e}");
}

#[test]
fn implicit_is_first_order_against_a_fine_explicit_run() {
    let (g, st, fl) = chain(1e-6, 2e-7, None);
    let lim = solver(Scheme::Explicit)
        .limits(&g, &ConstantProperties, &st, &fl.view(), 1.0)
        .unwrap();
    let t_end = 6.0 * lim.advection;
    // Reference: explicit at 1/100 of its combined limit. (Upwind smearing grows with the
    // Courant number for backward Euler, D ∝ 1 + ν, and shrinks for forward Euler, D ∝ 1 − ν:
    // the reference's Courant number must be small for the difference to show the order.)
    let (reference, _) = run(Scheme::Explicit, None, 0.01 * lim.combined, t_end);
    let mut errors = Vec::new();
    for factor in [1.0, 0.5, 0.25] {
        let (imp, substeps) = run(Scheme::Implicit, None, factor * lim.advection, t_end);
        assert_eq!(substeps as f64, (6.0 / factor).round());
        assert!(balance(&imp) < 1e-12);
        errors.push(max_diff(&imp, &reference));
    }
    eprintln!("implicit max |ΔT| at 1, 1/2, 1/4 × the advection limit: {errors:?} K");
    // First order: halving Δt about halves the error (measured 1.79, 1.85: the reference's
    // Courant number, 0.01 of the limit, keeps it a little off 2).
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (1.75..2.25).contains(&ratio),
            "ratio {ratio}, errors {errors:?}"
        );
    }
}

#[test]
fn a_flow_through_sliver_costs_one_step_not_thousands() {
    // VP 20 holds 1e-4 of the others' fluid while the whole flux passes it: its explicit
    // advection limit is 1e-4 of the others'. Implicit conduction with explicit advection must
    // sub-step there; the implicit scheme takes one step, and the sliver, being quasi-steady,
    // changes the answer elsewhere by little.
    let (g, st, fl) = chain(1e-6, 2e-7, Some(20));
    let lim = solver(Scheme::Explicit)
        .limits(&g, &ConstantProperties, &st, &fl.view(), 1.0)
        .unwrap();
    let (_, st_plain, _) = chain(1e-6, 2e-7, None);
    let lim_plain = solver(Scheme::Explicit)
        .limits(&g, &ConstantProperties, &st_plain, &fl.view(), 1.0)
        .unwrap();
    assert!(lim.advection < 2e-4 * lim_plain.advection);
    let dt = 0.5 * lim_plain.advection;
    let t_end = 20.0 * dt;
    let (imp, n_imp) = run(Scheme::Implicit, Some(20), dt, t_end);
    let (sub, n_sub) = run(Scheme::ImplicitConduction, Some(20), dt, t_end);
    assert_eq!(n_imp, 20);
    assert!(n_sub > 50_000, "sub-steps {n_sub}");
    assert!(balance(&imp) < 1e-12 && balance(&sub) < 1e-12);
    // Same physics to first order in Δt: the difference is the implicit scheme's smearing at
    // Courant 0.5 (a few kelvin of the 66 K front), measured against the same scheme without
    // the sliver to show the sliver adds nothing of its own.
    let d_sliver = max_diff(&imp, &sub);
    let (imp_plain, _) = run(Scheme::Implicit, None, dt, t_end);
    let (sub_plain, _) = run(Scheme::ImplicitConduction, None, dt, t_end);
    let d_plain = max_diff(&imp_plain, &sub_plain);
    eprintln!(
        "max |ΔT| implicit vs sub-stepped: {d_sliver} K with the sliver, {d_plain} K without; {n_sub} sub-steps"
    );
    assert!(d_sliver < 1.5 * d_plain + 1e-3, "{d_sliver} vs {d_plain}");
}

#[test]
fn a_circulating_ring_is_swept_to_convergence() {
    // A ring (the chain closed by a channel from its last VP to its first) with the fluid
    // circulating: the whole ring is one flux cycle, so there is no flow order and the solve
    // must sweep. The sweeps converge to the backward-Euler answer: bounded, energy conserved
    // to round-off, and a uniform field stays uniform.
    let mut graph = channel_chain(
        N,
        1e-4,
        1e-4,
        2.6e-3,
        273.15,
        T_INJ,
        FluidMaterial::table1(),
    );
    graph.channels.a.push(N as u32 - 1);
    graph.channels.b.push(0);
    graph.channels.width.push(1e-4);
    graph.channels.length.push(1e-4);
    graph.channels.kind.push(ChannelKind::T2T);
    let g = ValidGraph::new(graph).unwrap();
    let mut fl = OwnedFluxes::stagnant(&g, 0.85);
    fl.channel_liquid.fill(1e-6);
    fl.channel_gas.fill(2e-7);
    fl.reservoir_liquid = vec![0.0, 0.0];
    fl.reservoir_gas = vec![0.0, 0.0];
    let mut s = solver(Scheme::Implicit);
    let dt = 5.0 * MQ / 1e-6; // Courant 5 around the ring
    let uniform = |t: f64| {
        ThermalState::uniform(&g, &ConstantProperties, vec![MQ; N], vec![MP; N], t, t).unwrap()
    };
    let mut st = uniform(300.0);
    s.step(&g, &ConstantProperties, &mut st, &fl.view(), dt)
        .unwrap();
    let dev = deviation(&st, 300.0);
    assert!(dev < 1e-9, "max deviation {dev} K");
    // A hot half ring next to a cold half.
    let mut st = uniform(T_INJ);
    for i in 0..N / 2 {
        let c = MQ * FluidMaterial::table1().cp_liquid + MP * FluidMaterial::table1().cp_gas;
        st.fluid_temperature[i] = T_ROCK;
        st.fluid_energy[i] = c * (T_ROCK - 273.15);
    }
    st.ledger.initial = st.total_energy();
    for _ in 0..10 {
        let rep = s
            .step(&g, &ConstantProperties, &mut st, &fl.view(), dt)
            .unwrap();
        assert!(rep.advection_sweeps > 1, "a cycle must be swept");
        assert!(rep.advection_sweeps < 50, "sweeps {}", rep.advection_sweeps);
        for &t in &st.fluid_temperature {
            assert!((T_INJ - 1e-9..=T_ROCK + 1e-9).contains(&t), "T = {t}");
        }
    }
    let e0 = st.ledger.initial;
    let err = (st.total_energy() - e0).abs();
    assert!(err <= 1e-12 * e0.abs(), "energy change {err} J of {e0} J");
}

#[test]
fn random_fluxes_keep_a_uniform_field_uniform() {
    // Divergent random channel fluxes on the synthetic reference graph: with the mass-weighted
    // capacity following the same fluxes, advection of a uniform field changes nothing.
    let sp = synthetic_specimen(&SpecimenSpec::reference());
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let t = g.thickness;
    let mq: Vec<f64> = sp.fluid_area.iter().map(|a| 600.0 * a * t).collect();
    let mp: Vec<f64> = sp.fluid_area.iter().map(|a| 70.0 * a * t).collect();
    let mut fl = OwnedFluxes::stagnant(g, 0.6);
    for k in 0..g.n_channels() {
        fl.channel_liquid[k] = 1e-7 * (hash_unit(3 * k as u64) - 0.5);
        fl.channel_gas[k] = 2e-8 * (hash_unit(3 * k as u64 + 1) - 0.5);
    }
    let mut s = solver(Scheme::Implicit);
    let mut st = ThermalState::uniform(g, &ConstantProperties, mq, mp, 300.0, 300.0).unwrap();
    for _ in 0..5 {
        s.step(g, &ConstantProperties, &mut st, &fl.view(), 1e-5)
            .unwrap();
    }
    let dev = deviation(&st, 300.0);
    // Round-off of T_ref + E/C (as for the other schemes, tests/specimen.rs).
    assert!(dev < 1e-11, "max deviation {dev} K");
}

/// `fl` with every flux scaled by `k`.
fn scaled(fl: &OwnedFluxes, k: f64) -> OwnedFluxes {
    let mut f = fl.clone();
    for v in [
        &mut f.channel_liquid,
        &mut f.channel_gas,
        &mut f.reservoir_liquid,
        &mut f.reservoir_gas,
    ] {
        v.iter_mut().for_each(|x| *x *= k);
    }
    f
}

#[test]
fn advect_moves_energy_with_the_mass_and_leaves_the_solid_alone() {
    // `HeatSolver::advect`: the advection half of a step, for any scheme, at 20× the explicit
    // advection limit: monotone along the chain, energy conserved to round-off (the ledger
    // takes the inlet enthalpy), the solid untouched bit for bit, the clock not advanced.
    let (g, mut st, fl, mut s, dt) = chain_at_twenty_times_the_limit(Scheme::Explicit);
    let st0 = st.clone();
    for _ in 0..10 {
        let rep = s
            .advect(&g, &ConstantProperties, &mut st, &fl.view(), dt)
            .unwrap();
        assert_eq!((rep.substeps, rep.cg_iterations), (1, 0));
        assert_eq!(rep.advection_sweeps, 1, "a chain has no cycle");
    }
    assert_eq!(st.solid_energy, st0.solid_energy);
    assert_eq!(st.solid_temperature, st0.solid_temperature);
    assert_eq!(st.time, 0.0);
    let tf = &st.fluid_temperature;
    assert!(tf.windows(2).all(|w| w[0] <= w[1] + 1e-12), "{tf:?}");
    assert!(tf[0] < T_ROCK - 1.0 && tf[0] >= T_INJ - 1e-9, "{}", tf[0]);
    // In = out on every VP: the masses stay (to the round-off of `m + dt·(ṁ − ṁ)`).
    for (m, m0) in st.liquid_mass.iter().zip(&st0.liquid_mass) {
        assert!((m - m0).abs() <= 1e-15 * m0, "{m} vs {m0}");
    }
    let b = balance(&st);
    assert!(b < 1e-12, "energy balance error {b:e}");
}

#[test]
fn advection_depends_on_the_fluxes_only_through_flux_times_dt() {
    // What lets the coupling advect a short interval now and conduct a longer one later: the
    // same transported masses over a 3× longer step give the same temperatures (to round-off:
    // the products ṁ·dt differ in their last bits).
    let (g, st, fl) = chain(1e-6, 2e-7, Some(N / 2));
    let mut s = solver(Scheme::Implicit);
    let dt = 2e-3;
    let (mut a, mut b) = (st.clone(), st);
    s.advect(&g, &ConstantProperties, &mut a, &fl.view(), dt)
        .unwrap();
    s.advect(
        &g,
        &ConstantProperties,
        &mut b,
        &scaled(&fl, 1.0 / 3.0).view(),
        3.0 * dt,
    )
    .unwrap();
    let d = max_diff(&a, &b);
    let front = T_ROCK - a.fluid_temperature[0];
    assert!(front > 1.0, "the front moved {front} K");
    assert!(d <= 1e-10 * T_ROCK, "max |ΔT| {d:e} K");
}

#[test]
fn advect_now_conduct_later_is_first_order_close_to_one_step() {
    // The coupling's split on a step with clusters: advect the first part `dt1` of an
    // interval, then one step over the whole `dt1 + dt2` with the rest of the transport
    // spread over it. Against one step over the interval with all the transport: the same
    // clock, the same masses, energy exact in both, and temperatures apart by a splitting
    // error that shrinks in proportion to the interval (first order).
    let (g, st, fl) = chain(1e-6, 2e-7, None);
    let gap = |total: f64| {
        let (dt1, dt2) = (0.5 * total, 0.5 * total);
        let (mut one, mut split) = (st.clone(), st.clone());
        let (mut s, mut s1) = (solver(Scheme::Implicit), solver(Scheme::Implicit));
        s1.step(&g, &ConstantProperties, &mut one, &fl.view(), total)
            .unwrap();
        s.advect(&g, &ConstantProperties, &mut split, &fl.view(), dt1)
            .unwrap();
        let rest = scaled(&fl, dt2 / total);
        s.step(&g, &ConstantProperties, &mut split, &rest.view(), total)
            .unwrap();
        assert_eq!(one.time, split.time);
        for (a, b) in one.liquid_mass.iter().zip(&split.liquid_mass) {
            assert!((a - b).abs() <= 1e-15 * a);
        }
        assert!(balance(&one) < 1e-12 && balance(&split) < 1e-12);
        let change = deviation(&one, T_ROCK);
        (max_diff(&one, &split), change)
    };
    let (d1, c1) = gap(4e-3);
    let (d2, c2) = gap(2e-3);
    eprintln!(
        "advect+step vs step: {d1:e} K of {c1:e} K change; half the interval {d2:e} K of {c2:e} K"
    );
    assert!(c1 > 1.0 && c2 > 0.5, "{c1} {c2}");
    assert!(d1 < 0.1 * c1, "{d1} vs {c1}");
    // First order: halving the interval at least roughly halves the gap.
    assert!(d2 < 0.7 * d1, "{d2} vs {d1}");
}
