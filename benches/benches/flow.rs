//! Flow benchmarks on a synthetic network of the reference specimen's size:
//! `flow::synthetic::reference_like(84, 84)` = 7 056 VPs, 10 458 channels (1.48 per VP).
//! - one explicit sub-step (fluxes, limit, mass update, phase split) with one phase and with
//!   two phases (α_q = 0.6);
//! - one implicit step of 1e-7 s (assembly, linear solves, EOS iterations) from the same
//!   transient state each time: with the default PCG + IC(0) solver, and with the sparse
//!   Cholesky refactoring every step or reusing the factor (one factorisation per 10 steps of
//!   equal Δt).

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use flow::synthetic::reference_like;
use flow::{
    ExplicitOptions, ExplicitSolver, FlowState, Fluids, ImplicitOptions, ImplicitSolver,
    LinearSolver,
};

fn initial_state(fl: &Fluids, s: &flow::synthetic::SyntheticNetwork, aq: f64) -> FlowState {
    s.ripple_state(fl, aq).unwrap()
}

fn bench_explicit(c: &mut Criterion) {
    let fl = Fluids::table1();
    let s = reference_like(84, 84, 1);
    let net = &s.network;
    println!(
        "network: {} VPs, {} channels ({:.2} per VP)",
        net.n_vp(),
        net.n_channels(),
        net.n_channels() as f64 / net.n_vp() as f64
    );
    for (name, aq) in [
        ("explicit_substep_one_phase", 1.0),
        ("explicit_substep_two_phase", 0.6),
    ] {
        let mut st = initial_state(&fl, &s, aq);
        let mut ex = ExplicitSolver::new(net);
        let opt = ExplicitOptions::default();
        let (lim, _) = ex.stability_limit(net, &mut st, &fl, opt.safety).unwrap();
        let dt = 0.5 * lim;
        let r = ex.step(net, &mut st, &fl, dt, &opt).unwrap();
        assert_eq!(r.substeps, 1);
        // Each iteration starts from the same state, so the step stays one sub-step.
        let st0 = st.clone();
        c.bench_function(name, |b| {
            b.iter_batched(
                || st0.clone(),
                |mut st| {
                    let r = ex.step(net, &mut st, &fl, dt, &opt).unwrap();
                    assert_eq!(r.substeps, 1, "the limit moved below the benchmark step");
                    st
                },
                BatchSize::LargeInput,
            )
        });
    }
}

fn bench_implicit(c: &mut Criterion) {
    let fl = Fluids::table1();
    let s = reference_like(84, 84, 1);
    let net = &s.network;
    for (name, aq, solver, reuse) in [
        (
            "implicit_step_1e-7_one_phase_pcg",
            1.0,
            LinearSolver::Pcg,
            1,
        ),
        (
            "implicit_step_1e-7_two_phase_pcg",
            0.6,
            LinearSolver::Pcg,
            1,
        ),
        (
            "implicit_step_1e-7_one_phase_refactor",
            1.0,
            LinearSolver::Cholesky,
            1,
        ),
        (
            "implicit_step_1e-7_one_phase_reuse10",
            1.0,
            LinearSolver::Cholesky,
            10,
        ),
        (
            "implicit_step_1e-7_two_phase_reuse10",
            0.6,
            LinearSolver::Cholesky,
            10,
        ),
    ] {
        let st0 = initial_state(&fl, &s, aq);
        let mut im = ImplicitSolver::new();
        let opt = ImplicitOptions {
            linear_solver: solver,
            jacobian_reuse: reuse,
            ..Default::default()
        };
        // First call builds the symbolic factorisation (reused afterwards, as between remeshes).
        let mut warm = st0.clone();
        im.step(net, &mut warm, &fl, 1e-7, &opt).unwrap();
        c.bench_function(name, |b| {
            b.iter_batched(
                || st0.clone(),
                |mut st| {
                    let r = im.step(net, &mut st, &fl, 1e-7, &opt).unwrap();
                    assert!(r.symbolic_reused);
                    st
                },
                BatchSize::LargeInput,
            )
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(4));
    targets = bench_explicit, bench_implicit
}
criterion_main!(benches);
