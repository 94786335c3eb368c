//! Stiffness: the explicit limit of a liquid-filled Table 1 network, sub-cycling or refusal of a
//! step above it, and the implicit scheme at 1e-8 and 1e-7 s against a fine explicit run.

use flow::synthetic::reference_like;
use flow::{
    ExplicitOptions, ExplicitSolver, FlowError, FlowState, Fluids, ImplicitOptions, ImplicitSolver,
};
use std::time::Instant;

const P0: f64 = 15e6;
const P_INJ: f64 = 90e6;

fn state(fl: &Fluids, net: &flow::Network, vol: &[f64], aq: f64) -> FlowState {
    let n = net.n_vp();
    FlowState::from_pressure(
        net,
        fl,
        vol.to_vec(),
        vec![0.0; n],
        &vec![P0; n],
        &vec![aq; n],
        vec![343.15; n],
    )
    .unwrap()
}

/// Max principle: with P0 inside and P_INJ at the boundary every pressure stays in [P0, P_INJ]
/// up to the linearisation slack (0.5 % of the span).
fn within_bounds(st: &FlowState) -> bool {
    let slack = 0.005 * (P_INJ - P0);
    st.pressure
        .iter()
        .all(|&p| p.is_finite() && p >= P0 - slack && p <= P_INJ + slack)
}

#[test]
fn explicit_limit_subcycles_or_refuses_twice_the_limit() {
    let fl = Fluids::table1();
    let s = reference_like(20, 20, 7);
    let net = &s.network;
    let mut st = state(&fl, net, &s.volume, 1.0);
    let mut ex = ExplicitSolver::new(net);
    let opt = ExplicitOptions::default();
    let (lim, vp) = ex.stability_limit(net, &mut st, &fl, opt.safety).unwrap();
    println!("explicit limit of the liquid-filled network: {lim:.3e} s (VP {vp}, V = {:.2e} m^3, K = {:.3e} Pa)", st.volume[vp], st.bulk_modulus[vp]);
    // Table 1 geometry with sliver VPs: the limit is of the order of the paper's 1e-9 s.
    assert!(lim > 1e-11 && lim < 1e-7, "{lim}");
    // Refused with sub-cycling off, naming the limit.
    let mut st2 = st.clone();
    let off = ExplicitOptions {
        subcycle: false,
        ..opt
    };
    match ex.step(net, &mut st2, &fl, 2.0 * lim, &off) {
        Err(FlowError::StepAboveLimit {
            requested, limit, ..
        }) => {
            assert_eq!(requested, 2.0 * lim);
            assert!((limit - lim).abs() <= 1e-12 * lim);
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    assert_eq!(st2, st, "a refused step must leave the state untouched");
    // Sub-cycled: at least two sub-steps, and stable over many such steps.
    for _ in 0..200 {
        let r = ex.step(net, &mut st, &fl, 2.0 * lim, &opt).unwrap();
        assert!(r.substeps >= 2 && r.dt_max <= r.limit_initial * (1.0 + 1e-12));
        assert!(within_bounds(&st));
    }
}

/// Runs to `t_end` with the implicit scheme at `dt`; returns the state and the wall time.
fn run_implicit(
    fl: &Fluids,
    s: &flow::synthetic::SyntheticNetwork,
    aq: f64,
    dt: f64,
    t_end: f64,
) -> (FlowState, f64, usize) {
    let mut st = state(fl, &s.network, &s.volume, aq);
    let mut im = ImplicitSolver::new();
    let opt = ImplicitOptions::default();
    let t0 = Instant::now();
    let mut iters = 0;
    let n = (t_end / dt).round() as usize;
    for _ in 0..n {
        let r = im.step(&s.network, &mut st, fl, dt, &opt).unwrap();
        iters += r.iterations;
        if r.substeps > 1 {
            println!(
                "  implicit dt {dt:.0e} at t = {:.3e}: halved into {} sub-steps",
                st.time, r.substeps
            );
        }
        assert!(within_bounds(&st), "implicit dt {dt}: out of bounds");
    }
    (st, t0.elapsed().as_secs_f64(), iters)
}

fn run_explicit(
    fl: &Fluids,
    s: &flow::synthetic::SyntheticNetwork,
    aq: f64,
    t_end: f64,
) -> (FlowState, f64, usize) {
    let mut st = state(fl, &s.network, &s.volume, aq);
    let mut ex = ExplicitSolver::new(&s.network);
    let t0 = Instant::now();
    let r = ex
        .step(
            &s.network,
            &mut st,
            fl,
            t_end,
            &ExplicitOptions {
                safety: 0.5,
                ..Default::default()
            },
        )
        .unwrap();
    (st, t0.elapsed().as_secs_f64(), r.substeps)
}

/// Error measure: max |P − P_ref| over VPs relative to the injection overpressure, and the
/// relative error of the injected mass.
fn errors(st: &FlowState, reference: &FlowState) -> (f64, f64) {
    let e = st
        .pressure
        .iter()
        .zip(&reference.pressure)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / (P_INJ - P0);
    (
        e,
        (st.injected_q - reference.injected_q).abs() / reference.injected_q,
    )
}

/// The implicit scheme is stable at 1e-8 and 1e-7 s (10–1000× the explicit limit), conserves
/// mass exactly, and its backward-Euler error against a fine explicit run is first order in Δt.
#[test]
fn implicit_stable_at_1e8_and_1e7_with_reported_error() {
    let fl = Fluids::table1();
    let s = reference_like(20, 20, 7);
    let t_end = 2e-6;
    for aq in [1.0, 0.6] {
        let (reference, t_ref, sub) = run_explicit(&fl, &s, aq, t_end);
        println!(
            "| explicit (safety 0.5) | {:.1e} (limit, {sub} sub-steps) | reference | {:.3} s |",
            t_end / sub as f64,
            t_ref
        );
        let mut errs = Vec::new();
        for dt in [1e-8, 1e-7] {
            let (st, wall, iters) = run_implicit(&fl, &s, aq, dt, t_end);
            let (e, em) = errors(&st, &reference);
            println!("| implicit, alpha_q = {aq} | {dt:.0e} | max dP/75 MPa = {e:.2e}, injected mass {em:.2e} | {wall:.3} s ({iters} EOS iterations) |");
            let (mq0, mp0) = state(&fl, &s.network, &s.volume, aq).total_mass();
            let (mq, mp) = st.total_mass();
            assert!(
                (mq - mq0 - st.injected_q).abs() <= 1e-12 * mq,
                "liquid mass balance"
            );
            assert!(
                (mp - mp0).abs() <= 1e-12 * mp0.max(1e-30),
                "gas mass balance"
            );
            errs.push(e);
        }
        // Backward Euler: error grows with Δt, roughly linearly (×10 step → ×3–×15 error, the
        // lower end because the slivers equilibrate within a step either way).
        assert!(errs[0] < 0.05, "{errs:?}");
        assert!(errs[1] < 0.25, "{errs:?}");
        assert!(errs[1] > errs[0]);
    }
}
