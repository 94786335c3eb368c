//! Issue 4's targets read beside the DEM step in the same process, in short alternating
//! blocks, so that each reading comes with the machine's speed at that moment (`common`: why,
//! and how the table reads). The rows are those of the `flow` benchmark (synthetic network)
//! and of `flow_reference` (the reference specimen's own network, prepared as there: ≈ 12 s),
//! timed the same way: each call starts from a fresh copy of one state, the copy outside the
//! timing.
//!
//! `cargo bench -p porefrac-benches --bench flow_paired` (≈ 30 s; `ROUNDS=N`, default 30).
//! Run it with `RAYON_NUM_THREADS=1` for the one-thread column. Prints a table; asserts
//! nothing.

mod common;
mod reference_flow;

use common::{block_with_setup, Row};
use flow::synthetic::reference_like;
use flow::{ExplicitOptions, ExplicitSolver, Fluids, ImplicitOptions, ImplicitSolver};
use reference_flow::reference_flow;
use std::time::Duration;

/// 60 ns per VP on the synthetic network's 7 056 VPs [µs].
const EXPLICIT_TARGET_US: f64 = 423.36;

fn main() {
    let rounds = common::rounds(30);
    let mut canary = common::canary();
    let fl = Fluids::table1();
    let s = reference_like(84, 84, 1);
    let net = &s.network;
    // The explicit two-phase sub-step, as `explicit_substep_two_phase`: one sub-step at half
    // the stability limit from the state after one such step.
    let mut st = s.ripple_state(&fl, 0.6).expect("two-phase state");
    let mut ex = ExplicitSolver::new(net);
    let eopt = ExplicitOptions::default();
    let (lim, _) = ex
        .stability_limit(net, &mut st, &fl, eopt.safety)
        .expect("stability limit");
    let dt = 0.5 * lim;
    ex.step(net, &mut st, &fl, dt, &eopt)
        .expect("explicit step");
    let ex0 = st;
    // The implicit 1e-7 s steps, as `implicit_step_1e-7_{one,two}_phase_pcg`: a solver that
    // has taken the step once (its symbolic structure reused), from the cold rippled state.
    let iopt = ImplicitOptions::default();
    let mut implicit: Vec<(flow::FlowState, ImplicitSolver)> = [1.0, 0.6]
        .into_iter()
        .map(|aq| {
            let st0 = s.ripple_state(&fl, aq).expect("rippled state");
            let mut im = ImplicitSolver::new();
            im.step(net, &mut st0.clone(), &fl, 1e-7, &iopt)
                .expect("implicit step");
            (st0, im)
        })
        .collect();
    // `flow_reference`'s rows: the main job's state 0.23 ms into injection, a solver that has
    // taken the step once from it, at the scene's step and at 10× it.
    let rf = reference_flow();
    println!("{}", rf.describe());
    let mut reference: Vec<(f64, ImplicitSolver)> = [1e-8, 1e-7]
        .into_iter()
        .map(|dt| {
            let mut im = ImplicitSolver::new();
            im.step(&rf.net, &mut rf.state.clone(), &rf.fluids, dt, &iopt)
                .expect("implicit step on the reference network");
            (dt, im)
        })
        .collect();
    canary();
    let mut all = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let mut r = vec![canary()];
        r.push(block_with_setup(
            15,
            || ex0.clone(),
            |mut st| {
                let rep = ex
                    .step(net, &mut st, &fl, dt, &eopt)
                    .expect("explicit step");
                assert_eq!(rep.substeps, 1, "the limit moved below the benchmark step");
                st
            },
        ));
        for (st0, im) in &mut implicit {
            r.push(block_with_setup(
                7,
                || st0.clone(),
                |mut st| {
                    im.step(net, &mut st, &fl, 1e-7, &iopt)
                        .expect("implicit step");
                    st
                },
            ));
        }
        for (dt, im) in &mut reference {
            let dt = *dt;
            r.push(block_with_setup(
                9,
                || rf.state.clone(),
                |mut st| {
                    im.step(&rf.net, &mut st, &rf.fluids, dt, &iopt)
                        .expect("implicit step on the reference network");
                    st
                },
            ));
        }
        all.push(r);
        std::thread::sleep(Duration::from_millis(200));
    }
    let rows = [
        Row {
            name: "explicit two-phase sub-step (7 056 VPs)",
            target_us: EXPLICIT_TARGET_US,
        },
        Row {
            name: "implicit 1e-7 s step, liquid",
            target_us: 1000.0,
        },
        Row {
            name: "implicit 1e-7 s step, two-phase",
            target_us: 1000.0,
        },
        Row {
            name: "reference network, implicit 1e-8 s step",
            target_us: 1000.0,
        },
        Row {
            name: "reference network, implicit 1e-7 s step",
            target_us: 1000.0,
        },
    ];
    common::report("flow_paired", &rows, &all);
}
