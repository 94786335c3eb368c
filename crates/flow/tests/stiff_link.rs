//! An implicit step at a VP whose reservoir link dominates its capacity (the coupled
//! reference run's injection VP inside an opening crack, session 5).
//!
//! The VP (0.13 nl, 7.7 % gas, 59 MPa) sits at a 40 µm slot link whose mass conductance
//! `W ≈ 8e-5 kg/(s·Pa)` (liquid from the slot) is ~7e6 × its capacity `c = V/(Δt·V∂P/∂m)` at
//! Δt = 1e-8 s, while its volume grows by 1.1 %/µs. Its pressure is pinned within a few Pa of
//! the slot's, and the EOS residual `P_eos − P^k` amplifies an error in the iterate by
//! `1 + W/c`.

use flow::{
    Channels, FlowState, Fluids, ImplicitOptions, ImplicitSolver, Links, Network, Reservoir,
};

/// The failing VP (index 2 here, 552 in the run), its two chain neighbours on each side (the
/// outer ones closed here) and the slot link, dumped from the coupled reference run at step
/// ≈ 24 600 (t ≈ 246 µs), the level-n state of the step that did not converge.
fn crack_chain() -> (Network, FlowState, Fluids) {
    let fl = Fluids::table1();
    let t = 1.2971492333969522e-3;
    let channels = Channels {
        vp_a: vec![0, 1, 2, 3],
        vp_b: vec![1, 2, 3, 4],
        length: vec![
            1.0794645605442414e-4,
            1.2145730074932173e-4,
            1.5399728174617767e-4,
            1.0794645603283202e-4,
        ],
        aperture: vec![
            7.778382032783957e-6,
            2.77320499569761e-6,
            8.885058423563146e-7,
            2.8327515982687764e-6,
        ],
    };
    let slot = Reservoir {
        pressure: 58979999.999977246,
        temperature: 277.15,
        alpha_q: 1.0,
    };
    let links = Links {
        vp: vec![2],
        reservoir: vec![0],
        length: vec![2.1027439081408814e-7],
        aperture: vec![4.000000000000004e-5],
    };
    let net = Network::new(5, t, channels, vec![slot], links).unwrap();
    let st = FlowState::from_masses(
        &net,
        &fl,
        vec![
            1.169350568431254e-11,
            4.650615369195971e-12,
            1.2863297910288604e-13,
            2.2632557723364447e-12,
            4.592258897664874e-12,
        ],
        vec![
            5.851252901317757e-7,
            6.958245893217155e-5,
            1.438327443238139e-6,
            -1.4956056144395486e-5,
            5.005485832697534e-7,
        ],
        vec![
            1.0937411109911124e-8,
            4.349898089166569e-9,
            1.203153358391331e-10,
            2.116909522251797e-9,
            4.29579227448799e-9,
        ],
        vec![
            4.696060563080379e-10,
            1.8676631969283197e-10,
            5.165834237184932e-12,
            9.089118698627509e-11,
            1.844374144388669e-10,
        ],
        vec![
            3.0462299079876976e2,
            3.046230001858344e2,
            3.046230001858344e2,
            3.046230001858344e2,
            3.046230457068927e2,
        ],
    )
    .unwrap();
    (net, st, fl)
}

/// Backward-Euler steps of 1e-8 s (the coupled run's step), 1e-9 s and 1e-10 s from the
/// dumped state. Before session 5 every one failed after ten halvings (NotConverged at
/// Δt = 9.8e-12 s with the EOS residual stuck at 1.42 kPa at the injection VP: the PCG's
/// Jacobi-scaled stopping test saw the 0.08 Pa correction below its 0.1 Pa floor and returned
/// a zero increment, while `1 + W/c ≈ 1.7e4` turned it into a 1.4 kPa EOS residual).
/// Asserted: the step converges (the 1e-9 and 1e-10 s steps without halving); the accepted
/// state meets the EOS bound `abs_tol + rel_tol·P` at every VP (the solver's own acceptance
/// test, re-checked from the report); mass is conserved to 1e-12 relative (round-off of a
/// few flux sums); the injection VP draws liquid from the slot and its pressure is pinned
/// within 1 kPa of the slot's (the accepted pressure is the EOS one, which may sit up to the
/// EOS tolerance, ≈ 600 Pa here, above the iterate that drove the inflow).
#[test]
fn stiff_link_step_converges() {
    let (net, st0, fl) = crack_chain();
    let opt = ImplicitOptions::default();
    let p_slot = net.reservoirs()[0].pressure;
    for (dt, max_substeps) in [(1e-8, 4), (1e-9, 1), (1e-10, 1)] {
        let mut st = st0.clone();
        let r = ImplicitSolver::new()
            .step(&net, &mut st, &fl, dt, &opt)
            .unwrap_or_else(|e| panic!("dt {dt:e}: {e}"));
        println!("dt {dt:e}: {r:?}, P_2 = {:.6e} Pa", st.pressure[2]);
        assert!(r.substeps <= max_substeps, "dt {dt:e}: {r:?}");
        let p_max = st.pressure.iter().fold(0.0f64, |m, &p| m.max(p));
        assert!(r.residual <= opt.abs_tol + opt.rel_tol * p_max, "{r:?}");
        let (mq0, mp0) = st0.total_mass();
        let (mq, mp) = st.total_mass();
        assert!(
            (mq - mq0 - st.injected_q).abs() <= 1e-12 * mq,
            "liquid mass"
        );
        assert!((mp - mp0 - st.injected_p).abs() <= 1e-12 * mp0, "gas mass");
        assert!(st.injected_q > 0.0 && st.injected_p == 0.0);
        let drop = p_slot - st.pressure[2];
        assert!(drop.abs() < 1e3, "dt {dt:e}: slot - VP = {drop:e} Pa");
    }
}
