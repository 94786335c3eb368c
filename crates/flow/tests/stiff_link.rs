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
/// Asserted: each step converges without halving (the 1e-8 s one overshoots into an
/// overfilled iterate first and is rescued by the local projection); the accepted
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
    for dt in [1e-8, 1e-9, 1e-10] {
        let mut st = st0.clone();
        let r = ImplicitSolver::new()
            .step(&net, &mut st, &fl, dt, &opt)
            .unwrap_or_else(|e| panic!("dt {dt:e}: {e}"));
        println!("dt {dt:e}: {r:?}, P_2 = {:.6e} Pa", st.pressure[2]);
        assert_eq!(r.substeps, 1, "dt {dt:e}: {r:?}");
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

/// The flow-through VP of the coupled run at step ≈ 29 400 (VP 314 there, index 0 here): a
/// 4.7e-15 m³ VP (6 % gas by volume, 17.4 MPa) in a closing crack between a 21.0 MPa VP (311)
/// and a 17.2 MPa one (315). The liquid passing through it in one 1e-8 s step (≈ 2.6e-12 kg)
/// is about its whole content (2.9e-12 kg). Its 2-ring neighbourhood as dumped from the run,
/// the outer VPs closed.
fn flow_through() -> (Network, FlowState, Fluids) {
    let fl = Fluids::table1();
    let t = 1.2971492333969522e-3;
    // Local indices: 0 = VP 314, 1 = 311, 2 = 315, 3 = 316, 4 = 312, 5 = 255.
    let channels = Channels {
        vp_a: vec![1, 1, 4, 0, 2],
        vp_b: vec![0, 3, 2, 2, 5],
        length: vec![
            1.4188315057578295e-4,
            8.01152140036935e-5,
            4.988462928177175e-5,
            8.237075422586667e-5,
            3.7798730931117914e-4,
        ],
        aperture: vec![
            2.813178101208301e-6,
            7.846425352764775e-6,
            1.520278956114058e-5,
            6.782325694134143e-6,
            5.500840540323786e-9,
        ],
    };
    let net = Network::new(6, t, channels, vec![], Links::default()).unwrap();
    let st = FlowState::from_masses(
        &net,
        &fl,
        vec![
            4.741631966168946e-15,
            7.391795110226237e-12,
            7.33291137057805e-12,
            3.935899017646937e-12,
            1.3106672963952405e-11,
            1.0414101361857117e-11,
        ],
        vec![
            -1.7036878711589206e-7,
            -3.4145065101425054e-7,
            -1.979501379167436e-7,
            -4.041416922023199e-7,
            -1.3372657869097088e-7,
            -1.5019427666442696e-7,
        ],
        vec![
            2.8605353394503404e-12,
            5.157658409223782e-9,
            5.03567221803732e-9,
            2.8202072870299045e-9,
            8.362036128950323e-9,
            7.0287091949024014e-9,
        ],
        vec![
            3.130061213254963e-13,
            4.3430323096906934e-10,
            3.7043290030531156e-10,
            2.161346128493871e-10,
            7.730424015159703e-10,
            6.809737598770584e-10,
        ],
        vec![
            3.4315e2,
            3.4315e2,
            3.4314999999999986e2,
            3.431499999999983e2,
            3.4314999999999986e2,
            3.431499861555408e2,
        ],
    )
    .unwrap();
    (net, st, fl)
}

/// Twenty 1e-8 s steps of the flow-through VP while the crack closes by 30 % of its volume
/// per step (as in the run: 4.7, 3.0, 2.1, 1.5 … e-15 m³; here down to 3.8e-18 m³), the
/// neighbours' dV/dt held. Before session 5 the positivity limiter capped its outflow at its
/// level-n content while the inflow from the 21 MPa side went on, so the limiter itself
/// overfilled it (PR covolume error) in the first iteration of every attempt; once the
/// limiter credited the inflow, Newton still overshot into overfilled iterates as the gas was
/// squeezed out, and the squeezed liquid sliver (`W/c ≈ 5e4`) was thrown off by 7 MPa after
/// every global step. The run needed 2–512 halvings per step and stalled. Asserted: every step
/// converges without halving; mass is conserved to 1e-12 relative (round-off of a few flux
/// sums); the small VP's pressure stays between its two neighbours' to the EOS tolerance (it
/// is a flow-through node: any pressure outside would make it a source or a sink of the
/// liquid, which it cannot be at `m ≈ ρV`).
#[test]
fn flow_through_vp_is_not_overfilled_by_the_limiter() {
    let (net, mut st, fl) = flow_through();
    let opt = ImplicitOptions::default();
    let (mq0, mp0) = st.total_mass();
    let mut solver = ImplicitSolver::new();
    for k in 0..20 {
        // The crack closes by 30 % of the VP per step (as in the run: 4.7, 3.0, 2.1, 1.5 fl…).
        st.dvdt[0] = -0.3 * st.volume[0] / 1e-8;
        let r = solver
            .step(&net, &mut st, &fl, 1e-8, &opt)
            .unwrap_or_else(|e| panic!("step {k}: {e}"));
        assert_eq!(r.substeps, 1, "step {k}: {r:?}");
        let tol = opt.abs_tol + opt.rel_tol * st.pressure[1];
        let (lo, hi) = (
            st.pressure[2].min(st.pressure[1]),
            st.pressure[2].max(st.pressure[1]),
        );
        assert!(
            st.pressure[0] >= lo - tol && st.pressure[0] <= hi + tol,
            "step {k}: P = {:?}",
            &st.pressure[..3]
        );
    }
    println!(
        "flow-through VP after 20 steps: V = {:e} m^3, P = {:?}",
        st.volume[0],
        &st.pressure[..3]
    );
    let (mq, mp) = st.total_mass();
    assert!((mq - mq0).abs() <= 1e-12 * mq0, "liquid mass");
    assert!((mp - mp0).abs() <= 1e-12 * mp0, "gas mass");
}
