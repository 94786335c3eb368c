//! Explicit scheme: pressure diffusion along a chain against the analytical series solution,
//! mass conservation over 10⁶ sub-steps, reservoir bookkeeping.

mod common;
use common::*;
use flow::{ExplicitOptions, ExplicitSolver, FlowState, Fluids, Links, Network};

const TEMP: f64 = 343.15;

/// Continuum solution of P_t = D·P_xx on [0, ℓ], P(0) = P1, P_x(ℓ) = 0, P(x, 0) = P0.
fn analytic(x: f64, t: f64, l: f64, d: f64, p0: f64, p1: f64) -> f64 {
    let mut s = 0.0;
    for n in 0..400 {
        let k = (2 * n + 1) as f64 * std::f64::consts::PI / (2.0 * l);
        s += 4.0 / ((2 * n + 1) as f64 * std::f64::consts::PI)
            * (k * x).sin()
            * (-k * k * d * t).exp();
    }
    p1 + (p0 - p1) * s
}

/// Max error of the chain (relative to P1 − P0) at D·t/ℓ² = 0.05, 0.2, 0.5.
fn chain_error(n: usize, fl: &Fluids) -> f64 {
    let a = L_T2T;
    let (p0, p1) = (15.0e6, 15.2e6);
    let links = Links {
        vp: vec![0],
        reservoir: vec![0],
        length: vec![0.5 * a],
        aperture: vec![H_T2T],
    };
    let net = Network::new(
        n,
        T,
        chain(n, a, H_T2T),
        vec![liquid_reservoir(p1, TEMP)],
        links,
    )
    .unwrap();
    let mut st = FlowState::from_pressure(
        &net,
        fl,
        vec![VP_VOLUME; n],
        vec![0.0; n],
        &vec![p0; n],
        &vec![1.0; n],
        vec![TEMP; n],
    )
    .unwrap();
    // Linearised diffusivity D = K·C·a²/V at the mean pressure.
    let rho = fl
        .liquid
        .density(0.5 * (p0 + p1), TEMP, flow::Branch::Liquid)
        .unwrap();
    let k = fl.liquid.bulk_modulus(rho, TEMP);
    let c = H_T2T.powi(3) * T / (12.0 * fl.mu_q * a);
    let d = k * c * a * a / VP_VOLUME;
    let l = n as f64 * a;
    let mut solver = ExplicitSolver::new(&net);
    let opt = ExplicitOptions {
        safety: 0.5,
        ..Default::default()
    };
    let mut err: f64 = 0.0;
    let mut t_prev = 0.0;
    for tau in [0.05, 0.2, 0.5] {
        let t = tau * l * l / d;
        solver.step(&net, &mut st, fl, t - t_prev, &opt).unwrap();
        t_prev = t;
        for i in 0..n {
            let x = (i as f64 + 0.5) * a;
            err = err.max((st.pressure[i] - analytic(x, t, l, d, p0, p1)).abs() / (p1 - p0));
        }
    }
    err
}

/// The cell-centred scheme is second order in space (and forward Euler at a fixed fraction of
/// the stability limit is O(Δt) = O(a²) in time), so the error falls ~4× per halving of a. With
/// 20 VPs the expected error is ~(π/2N)²/12·(D t/ℓ²-weighted) ≈ 1e-3 of the pressure step; the
/// residual nonlinearity of the EOS over 0.2 MPa (K changes by ~1e-3·… relative) adds ~1e-5.
#[test]
fn pressure_diffusion_matches_analytic_and_converges() {
    let fl = Fluids::table1();
    let e20 = chain_error(20, &fl);
    let e40 = chain_error(40, &fl);
    println!(
        "chain diffusion error: N=20 {e20:.3e}, N=40 {e40:.3e}, ratio {:.2}",
        e20 / e40
    );
    assert!(e20 < 5e-3, "{e20}");
    assert!(e40 < 1.5e-3, "{e40}");
    assert!(
        e20 / e40 > 2.5 && e20 / e40 < 6.0,
        "convergence ratio {}",
        e20 / e40
    );
}

/// A closed ring of 8 two-phase VPs at different pressures, fractions and temperatures, with
/// moving volumes: 10⁶ explicit sub-steps conserve each phase's mass to round-off. Expected
/// drift: a random walk of 1e-16 relative per update over 10⁶ steps and 8 VPs ≈ 1e-13; bound 1e-12.
#[test]
fn closed_network_conserves_mass_over_a_million_steps() {
    let fl = Fluids::table1();
    let n = 8;
    let mut ch = chain(n, L_T2T, H_T2T);
    ch.vp_a.push(n as u32 - 1);
    ch.vp_b.push(0);
    ch.length.push(L_T2T);
    ch.aperture.push(H_T2T);
    let net = closed(n, ch);
    let p: Vec<f64> = (0..n).map(|i| 10e6 + 1.3e6 * i as f64).collect();
    let aq: Vec<f64> = (0..n)
        .map(|i| [1.0, 0.6, 0.4, 0.9, 0.0, 0.5, 0.8, 0.3][i])
        .collect();
    let temp: Vec<f64> = (0..n).map(|i| 300.0 + 10.0 * i as f64).collect();
    let dvdt: Vec<f64> = (0..n)
        .map(|i| if i % 2 == 0 { 1e-12 } else { -1e-12 })
        .collect();
    let mut st =
        FlowState::from_pressure(&net, &fl, vec![VP_VOLUME; n], dvdt, &p, &aq, temp).unwrap();
    let (mq0, mp0) = st.total_mass();
    let mut solver = ExplicitSolver::new(&net);
    let opt = ExplicitOptions::default();
    let (lim, _) = solver
        .stability_limit(&net, &mut st, &fl, opt.safety)
        .unwrap();
    let mut steps = 0;
    while steps < 1_000_000 {
        let r = solver.step(&net, &mut st, &fl, 1000.0 * lim, &opt).unwrap();
        steps += r.substeps;
    }
    let (mq, mp) = st.total_mass();
    println!(
        "mass drift after {steps} sub-steps: liquid {:.2e}, gas {:.2e}",
        (mq - mq0) / mq0,
        (mp - mp0) / mp0
    );
    assert!(((mq - mq0) / mq0).abs() < 1e-12);
    assert!(((mp - mp0) / mp0).abs() < 1e-12);
    for i in 0..n {
        assert!(st.pressure[i].is_finite() && st.m_q[i] >= 0.0 && st.m_p[i] >= 0.0);
    }
}

/// Injection: mass in the VPs grows by exactly what the reservoir delivered (1e-12 relative),
/// the transported masses per channel are consistent with the VP masses, and the gas front
/// (liquid entering two-phase VPs) stays finite.
#[test]
fn injection_bookkeeping() {
    let fl = Fluids::table1();
    let n = 30;
    let links = Links {
        vp: vec![0],
        reservoir: vec![0],
        length: vec![0.5 * L_T2T],
        aperture: vec![H_T2T],
    };
    let net = Network::new(
        n,
        T,
        chain(n, L_T2T, H_T2T),
        vec![liquid_reservoir(90e6, 277.15)],
        links,
    )
    .unwrap();
    let mut st = FlowState::from_pressure(
        &net,
        &fl,
        vec![VP_VOLUME; n],
        vec![0.0; n],
        &vec![15e6; n],
        &vec![0.6; n],
        vec![343.15; n],
    )
    .unwrap();
    let (mq0, mp0) = st.total_mass();
    let mut solver = ExplicitSolver::new(&net);
    let opt = ExplicitOptions::default();
    let (lim, _) = solver
        .stability_limit(&net, &mut st, &fl, opt.safety)
        .unwrap();
    let r = solver.step(&net, &mut st, &fl, 200.0 * lim, &opt).unwrap();
    println!(
        "injection: initial limit {lim:.3e} s, {} sub-steps, P0 = {:.3e} Pa",
        r.substeps, st.pressure[0]
    );
    assert!(r.substeps >= 200);
    let (mq, mp) = st.total_mass();
    assert!(st.injected_q > 0.0);
    assert!((mq - mq0 - st.injected_q).abs() <= 1e-12 * mq);
    assert!((mp - mp0 - st.injected_p).abs() <= 1e-12 * mp0);
    // VP 0 gained link inflow minus what went through channel 0.
    assert!(
        (st.transported_q[0] - (st.link_transported_q[0] - (st.m_q[0] - mq0 / n as f64))).abs()
            <= 1e-9 * st.link_transported_q[0]
    );
    assert!(st.pressure.iter().all(|p| p.is_finite() && *p > 0.0));
    assert!(st.pressure[0] > st.pressure[n - 1]);
}

/// The explicit kernels run over VPs and channels with rayon: the state after several
/// sub-cycled two-phase steps with injection must be bit-identical with 1, 2 and 3 threads
/// (per-item results, reductions in a fixed order). 3 600 VPs = 15 rayon chunks.
#[test]
fn explicit_is_bit_identical_across_thread_counts() {
    let fl = Fluids::table1();
    let s = flow::synthetic::reference_like(60, 60, 7);
    let net = &s.network;
    let n = net.n_vp();
    let p: Vec<f64> = (0..n)
        .map(|i| 15e6 + 0.3e6 * ((i as f64) * 0.37).sin())
        .collect();
    let aq: Vec<f64> = (0..n).map(|i| 0.3 + 0.6 * ((i % 7) as f64 / 7.0)).collect();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut st = FlowState::from_pressure(
                net,
                &fl,
                s.volume.clone(),
                vec![0.0; n],
                &p,
                &aq,
                vec![TEMP; n],
            )
            .unwrap();
            let mut ex = ExplicitSolver::new(net);
            let opt = ExplicitOptions::default();
            let (lim, _) = ex.stability_limit(net, &mut st, &fl, opt.safety).unwrap();
            let mut reports = Vec::new();
            for _ in 0..5 {
                reports.push(ex.step(net, &mut st, &fl, 3.3 * lim, &opt).unwrap());
            }
            (st, reports)
        })
    };
    let (s1, r1) = run(1);
    assert!(r1.iter().all(|r| r.substeps >= 2), "steps were sub-cycled");
    for threads in [2, 3] {
        let (sk, rk) = run(threads);
        assert_eq!(r1, rk, "reports with {threads} threads");
        assert!(
            s1 == sk,
            "state with {threads} threads differs from 1 thread"
        );
    }
}
