//! The implicit step's Newton predictor (`ImplicitOptions::predictor_threshold`): the first
//! solve uses, at VPs whose linear estimate of the step's pressure change is large (the
//! injection VP), the secant capacity of a local nonlinear prediction. It changes the Jacobian
//! only, so the accepted state still satisfies the same EOS residual bound.

use flow::synthetic::reference_like;
use flow::{FlowError, FlowState, Fluids, ImplicitOptions, ImplicitSolver};

/// The benchmark's transient: a 15–16 MPa ramp with a ripple, 90 MPa injection (a 75 MPa jump
/// at the injection VP), 343.15 K.
fn state(fl: &Fluids, s: &flow::synthetic::SyntheticNetwork, aq: f64) -> FlowState {
    s.ripple_state(fl, aq).unwrap()
}

/// One 1e-7 s step from the benchmark's injection transient on the reference-size network
/// (`reference_like(84, 84, 1)`, 7 056 VPs; the state of `benches/benches/flow.rs`), with and
/// without the predictor:
/// - the predictor fires at the injection VP only, and never costs EOS iterations (two phases:
///   strictly fewer — the gas pocket at the injection VP is where the level-n tangent is
///   worst);
/// - both accepted states satisfy the EOS bound, so they agree to twice the EOS tolerance
///   `abs_tol + rel_tol·P` per VP;
/// - mass is conserved to round-off (1e-12 relative) either way.
#[test]
fn predictor_saves_eos_iterations_and_keeps_the_answer() {
    let fl = Fluids::table1();
    let nx = 84;
    let s = reference_like(nx, nx, 1);
    for aq in [1.0, 0.6] {
        let on = ImplicitOptions::default();
        let off = ImplicitOptions {
            predictor_threshold: f64::INFINITY,
            ..Default::default()
        };
        let st0 = state(&fl, &s, aq);
        let (mut a, mut b) = (st0.clone(), st0.clone());
        let ra = ImplicitSolver::new()
            .step(&s.network, &mut a, &fl, 1e-7, &on)
            .unwrap();
        let rb = ImplicitSolver::new()
            .step(&s.network, &mut b, &fl, 1e-7, &off)
            .unwrap();
        println!(
            "aq {aq}: predictor on: {} EOS iterations, {} CG; off: {} EOS iterations, {} CG",
            ra.iterations, ra.linear_iterations, rb.iterations, rb.linear_iterations
        );
        assert_eq!(ra.predicted, 1, "only the injection VP jumps by > 1 MPa");
        assert_eq!(rb.predicted, 0);
        assert!(ra.iterations <= rb.iterations, "{ra:?} vs {rb:?}");
        if aq < 1.0 {
            assert!(ra.iterations < rb.iterations, "{ra:?} vs {rb:?}");
        }
        for i in 0..a.n_vp() {
            let tol = 2.0 * (on.abs_tol + on.rel_tol * b.pressure[i]);
            assert!(
                (a.pressure[i] - b.pressure[i]).abs() <= tol,
                "aq {aq} VP {i}: {} vs {}",
                a.pressure[i],
                b.pressure[i]
            );
        }
        let (mq0, mp0) = st0.total_mass();
        for st in [&a, &b] {
            let (mq, mp) = st.total_mass();
            assert!((mq - mq0 - st.injected_q).abs() <= 1e-12 * mq);
            assert!((mp - mp0 - st.injected_p).abs() <= 1e-12 * mp0.max(1e-30));
        }
    }
}

/// A predictor threshold that is not > 0 is an error naming the field.
#[test]
fn bad_predictor_threshold_is_an_error() {
    let fl = Fluids::table1();
    let s = reference_like(4, 4, 3);
    for bad in [0.0, -1.0, f64::NAN] {
        let mut st = state(&fl, &s, 1.0);
        let e = ImplicitSolver::new()
            .step(
                &s.network,
                &mut st,
                &fl,
                1e-7,
                &ImplicitOptions {
                    predictor_threshold: bad,
                    ..Default::default()
                },
            )
            .unwrap_err();
        assert!(matches!(e, FlowError::InvalidInput { .. }), "{e}");
        assert!(e.to_string().contains("predictor_threshold"), "{e}");
    }
}
