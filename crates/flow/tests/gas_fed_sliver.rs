//! An implicit step at a two-phase sliver fed gas through one channel and liquid through the
//! other (the README's main job at step 78 077, session 20–21).
//!
//! The sliver (VP 1022 of the run, index 2 here: 9.3 fL, 13.4 MPa, gas fraction ≈ 8 % rising
//! to ≈ 28 % within the step) sits between a large liquid-rich VP (index 1, 2.9 pL) and a
//! small gas-rich one (index 3, 0.1 pL). Its conductances exceed its capacity ≈ 125× at
//! Δt ≈ 1e-11 s, so its EOS residual amplifies any error of the Jacobian's row. The gas channel
//! moves its pressure per kg `ρ_q/ρ_p` ≈ 7× more than the liquid one; a Jacobian that entered
//! every channel as `w_q + w_p` (before session 21) under-estimated that row, every Newton step
//! left the sliver 30–700 tolerances off, and the run's step failed after ten halvings
//! (`NotConverged` at Δt = 9.765625e-12 s, 393 Pa against a ≈ 210 Pa tolerance).

use flow::{Channels, FlowState, Fluids, ImplicitOptions, ImplicitSolver, Links, Network};

/// The sliver, its two neighbours and theirs (closed beyond), dumped from the run's failing
/// attempt (the level-n state of its last part, Δt = 1e-8/2¹⁰ s).
fn sliver_chain() -> (Network, FlowState, Fluids) {
    let fl = Fluids::table1();
    let t = 1.2971492333969522e-3;
    // Order: 1021, 1023, 1022 (the sliver), 2505, 2504 of the run.
    let channels = Channels {
        vp_a: vec![0, 2, 3, 3],
        vp_b: vec![1, 1, 4, 2],
        length: vec![
            6.306255693317536e-5,
            6.483143442169456e-5,
            8.001733156585049e-5,
            8.880432467759344e-6,
        ],
        aperture: vec![6.993489250647547e-6, 3e-6, 3.0290167865997114e-6, 3e-6],
    };
    let links = Links {
        vp: vec![],
        reservoir: vec![],
        length: vec![],
        aperture: vec![],
    };
    let net = Network::new(5, t, channels, vec![], links).unwrap();
    let st = FlowState::from_masses(
        &net,
        &fl,
        vec![
            4.864841116358966e-12,
            2.8989613559517588e-12,
            9.288559274203852e-18,
            1.0246799065330604e-16,
            6.980892763604564e-12,
        ],
        vec![
            1.7858722631454908e-7,
            2.0189187055681301e-7,
            0.0,
            -4.880294602677246e-9,
            -1.5736036346788882e-7,
        ],
        vec![
            2.700257549737455e-9,
            1.4323384880953066e-9,
            8.365951061598257e-15,
            4.3725208657762704e-14,
            3.36019909204195e-9,
        ],
        vec![
            2.943874086061356e-10,
            2.0063591753328402e-10,
            9.532203824725162e-17,
            7.755903599333139e-15,
            4.478933135175225e-10,
        ],
        vec![
            3.431476213673995e2,
            3.431472753421796e2,
            3.431472753417139e2,
            3.431472444665731e2,
            3.430970608927857e2,
        ],
    )
    .unwrap();
    (net, st, fl)
}

/// Steps of the run's failing part (Δt = 9.765625e-12 s) and of 1e-10 s from the dumped
/// state, neither allowed to halve (`max_halvings = 0`). Asserted: each converges in one
/// attempt, the failing part within 8 EOS passes (it takes 4; before session 21 it stalled
/// for all 40, alternating between the sliver and its gas-rich neighbour); the accepted state
/// meets the EOS bound `abs_tol + rel_tol·P` (the solver's own acceptance test, re-checked
/// from the report); mass is conserved to 1e-12 relative per phase (round-off of a few flux
/// sums: the network is closed); the sliver gains gas, which is what its gas-rich neighbour
/// feeds it. (At 1e-9 s the sliver's level-n gas leaves and refills within the step and the
/// attempt still fails: the coupled run takes such steps in parts.)
#[test]
fn gas_fed_sliver_converges_without_halving() {
    let (net, st0, fl) = sliver_chain();
    let opt = ImplicitOptions {
        max_halvings: 0,
        ..Default::default()
    };
    for (dt, passes) in [(1e-8 / 1024.0, 8), (1e-10, 40)] {
        let mut st = st0.clone();
        let r = ImplicitSolver::new()
            .step(&net, &mut st, &fl, dt, &opt)
            .unwrap_or_else(|e| panic!("dt {dt:e}: {e}"));
        println!(
            "dt {dt:e}: {} EOS passes, {} projections, sliver P {:.6e} Pa, gas {:.3e} kg",
            r.iterations, r.projected, st.pressure[2], st.m_p[2]
        );
        assert_eq!(r.substeps, 1, "dt {dt:e}: {r:?}");
        assert!(r.iterations <= passes, "dt {dt:e}: {r:?}");
        let p_max = st.pressure.iter().fold(0.0f64, |m, &p| m.max(p));
        assert!(r.residual <= opt.abs_tol + opt.rel_tol * p_max, "{r:?}");
        let (mq0, mp0) = st0.total_mass();
        let (mq, mp) = st.total_mass();
        assert!((mq - mq0).abs() <= 1e-12 * mq0, "liquid mass {mq} vs {mq0}");
        assert!((mp - mp0).abs() <= 1e-12 * mp0, "gas mass {mp} vs {mp0}");
        assert!(st.m_p[2] > st0.m_p[2], "dt {dt:e}: the sliver is fed gas");
    }
}

/// The run's full 1e-8 s step from the same state (default `max_halvings = 10`), which a
/// single attempt cannot take: it is taken in consecutive parts of `1e-8/2^k` s. Asserted:
/// the parts add up to the step (the state's time advances by 1e-8 s to round-off), mass is
/// conserved to 1e-12 relative per phase, and the sequence wastes few attempts: at most one
/// failed attempt for every two parts (125 parts, 32 failed attempts), where the recursive
/// halving before session 21 failed once per internal node of its halving tree: exactly
/// `substeps − 1`.
#[test]
fn a_failing_step_is_taken_in_consecutive_parts() {
    let (net, st0, fl) = sliver_chain();
    let opt = ImplicitOptions::default();
    let mut st = st0.clone();
    let r = ImplicitSolver::new()
        .step(&net, &mut st, &fl, 1e-8, &opt)
        .unwrap();
    println!(
        "1e-8 s: {} parts, {} failed attempts, {} EOS passes",
        r.substeps, r.failed_attempts, r.iterations
    );
    assert!(r.substeps >= 2, "{r:?}");
    assert!(
        (st.time - st0.time - 1e-8).abs() <= 1e-22,
        "{} s",
        st.time - st0.time
    );
    let (mq0, mp0) = st0.total_mass();
    let (mq, mp) = st.total_mass();
    assert!((mq - mq0).abs() <= 1e-12 * mq0, "liquid mass {mq} vs {mq0}");
    assert!((mp - mp0).abs() <= 1e-12 * mp0, "gas mass {mp} vs {mp0}");
    assert!(r.failed_attempts >= 1);
    assert!(
        2 * r.failed_attempts <= r.substeps,
        "{} failed attempts for {} parts",
        r.failed_attempts,
        r.substeps
    );
}
