//! What the coupling relies on: volume changes act through the EOS, steps are deterministic,
//! bad steps are named errors, the implicit scheme conserves mass with injection.

mod common;
use common::*;
use flow::{
    ExplicitOptions, ExplicitSolver, FlowError, FlowState, Fluids, ImplicitOptions, ImplicitSolver,
    Links, Network,
};

/// A closed liquid VP compressed by dV/dt: after the step ΔP ≈ −K·ΔV/V (first order in
/// ΔV/V = 1e-5, so the second-order remainder is ~1e-5 relative; bound 1e-3) and the mass is
/// unchanged (a zero-flux wall).
#[test]
fn compression_raises_pressure_by_the_bulk_modulus() {
    let fl = Fluids::table1();
    let net = closed(2, chain(2, L_T2T, 0.0));
    let v = VP_VOLUME;
    let dvdt = -1e-5 * v / 1e-6;
    let mut st = FlowState::from_pressure(
        &net,
        &fl,
        vec![v; 2],
        vec![dvdt, 0.0],
        &[15e6, 15e6],
        &[1.0, 1.0],
        vec![343.15; 2],
    )
    .unwrap();
    let (k, p0, m0) = (st.bulk_modulus[0], st.pressure[0], st.m_q[0]);
    ExplicitSolver::new(&net)
        .step(&net, &mut st, &fl, 1e-6, &ExplicitOptions::default())
        .unwrap();
    let want = k * 1e-5;
    assert!(
        ((st.pressure[0] - p0) - want).abs() <= 1e-3 * want,
        "{} vs {want}",
        st.pressure[0] - p0
    );
    assert_eq!(st.m_q[0], m0);
    assert!((st.volume[0] - (v + dvdt * 1e-6)).abs() <= 1e-15 * v);
}

/// Same input → bit-identical state (no hidden order dependence), explicit and implicit.
#[test]
fn steps_are_deterministic() {
    let fl = Fluids::table1();
    let s = flow::synthetic::reference_like(12, 10, 3);
    let n = s.network.n_vp();
    let st0 = FlowState::from_pressure(
        &s.network,
        &fl,
        s.volume.clone(),
        vec![0.0; n],
        &vec![15e6; n],
        &vec![0.7; n],
        vec![343.15; n],
    )
    .unwrap();
    let run = || {
        let mut st = st0.clone();
        let mut ex = ExplicitSolver::new(&s.network);
        ex.step(&s.network, &mut st, &fl, 2e-8, &ExplicitOptions::default())
            .unwrap();
        let mut im = ImplicitSolver::new();
        im.step(&s.network, &mut st, &fl, 1e-8, &ImplicitOptions::default())
            .unwrap();
        st
    };
    let (a, b) = (run(), run());
    assert_eq!(
        a.pressure.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        b.pressure.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(a.m_q, b.m_q);
    assert_eq!(a.transported_p, b.transported_p);
}

/// Bad steps and mismatched networks are named errors; the state is left untouched.
#[test]
fn bad_steps_are_errors() {
    let fl = Fluids::table1();
    let net = closed(3, chain(3, L_T2T, H_T2T));
    let mut st = FlowState::from_pressure(
        &net,
        &fl,
        vec![VP_VOLUME; 3],
        vec![0.0; 3],
        &[15e6; 3],
        &[1.0; 3],
        vec![300.0; 3],
    )
    .unwrap();
    let before = st.clone();
    let mut ex = ExplicitSolver::new(&net);
    for dt in [0.0, -1e-9, f64::NAN, f64::INFINITY] {
        let e = ex
            .step(&net, &mut st, &fl, dt, &ExplicitOptions::default())
            .unwrap_err();
        assert!(e.to_string().contains("dt"), "{e}");
        assert!(ImplicitSolver::new()
            .step(&net, &mut st, &fl, dt, &ImplicitOptions::default())
            .is_err());
    }
    let e = ex
        .step(
            &net,
            &mut st,
            &fl,
            1e-9,
            &ExplicitOptions {
                safety: 1.5,
                ..Default::default()
            },
        )
        .unwrap_err();
    assert!(e.to_string().contains("explicit.safety"), "{e}");
    let other = closed(4, chain(4, L_T2T, H_T2T));
    assert!(matches!(
        ex.step(&other, &mut st, &fl, 1e-9, &ExplicitOptions::default()),
        Err(FlowError::LengthMismatch { .. })
    ));
    assert_eq!(st, before);
    // A VP squeezed to zero volume within the step is an error naming it.
    let mut st2 = FlowState::from_pressure(
        &net,
        &fl,
        vec![VP_VOLUME; 3],
        vec![0.0, -VP_VOLUME / 1e-9, 0.0],
        &[15e6; 3],
        &[0.5; 3],
        vec![300.0; 3],
    )
    .unwrap();
    let e = ImplicitSolver::new()
        .step(
            &net,
            &mut st2,
            &fl,
            2e-9,
            &ImplicitOptions {
                max_halvings: 0,
                ..Default::default()
            },
        )
        .unwrap_err();
    assert!(e.to_string().contains("VP 1"), "{e}");
}

/// Implicit injection: VP masses grow by exactly the reservoir inflow (1e-12), and the
/// per-link transported mass equals the injected mass.
#[test]
fn implicit_injection_bookkeeping() {
    let fl = Fluids::table1();
    let n = 20;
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
    let mut im = ImplicitSolver::new();
    for _ in 0..20 {
        im.step(&net, &mut st, &fl, 1e-7, &ImplicitOptions::default())
            .unwrap();
    }
    let (mq, mp) = st.total_mass();
    assert!(st.injected_q > 0.0);
    assert!((mq - mq0 - st.injected_q).abs() <= 1e-12 * mq);
    assert!((mp - mp0).abs() <= 1e-12 * mp0);
    assert!((st.link_transported_q[0] - st.injected_q).abs() <= 1e-12 * st.injected_q);
    assert!((st.transport_time - 2e-6).abs() < 1e-18);
}
