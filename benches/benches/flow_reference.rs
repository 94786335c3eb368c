//! The implicit flow step on the reference specimen's own pore network (issue 4's
//! "implicit step on the reference specimen's network"; `benches/flow.rs` times a synthetic
//! network of the same size from a cold, rippled state). The state is the README's main job
//! 0.23 ms into injection (`reference_flow`: how it is prepared, and
//! `POREFRAC_BENCH_WARM_STEPS` / `POREFRAC_BENCH_CHECKPOINT` to start elsewhere). One
//! iteration is one `ImplicitSolver::step` from a copy of that state, with the VP volume rates
//! of the last coupled step and `ImplicitOptions::default()` (what the reference scene's PCG
//! solver runs with), at the scene's step (1e-8 s) and at 10× it.
//! The solver's cross-step memory (the warm-start increment, the symbolic pattern) is that of
//! the running simulation's next step: a solver that has taken one step from the same state.
//! `POREFRAC_BENCH_DUMP=<path>` also writes the network, state and fluids (postcard).
//! `flow_paired` reads the same two rows beside the DEM canary.

mod reference_flow;

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use flow::{ImplicitOptions, ImplicitSolver};
use reference_flow::reference_flow;

fn bench(c: &mut Criterion) {
    let r = reference_flow();
    let (net, state, fluids) = (&r.net, &r.state, &r.fluids);
    println!("{}", r.describe());
    if let Ok(path) = std::env::var("POREFRAC_BENCH_DUMP") {
        // For instruction counts without the preparation: `MODE=file STATE=<path>` of
        // crates/flow/examples/profile_bench.rs steps this state under callgrind.
        let bytes = postcard::to_allocvec(&(net, state, fluids)).expect("serialise state");
        std::fs::write(&path, bytes).expect("write POREFRAC_BENCH_DUMP");
        println!("state written to {path}");
    }
    let opt = ImplicitOptions::default();
    let mut group = c.benchmark_group("flow_reference");
    for (name, dt) in [("implicit_step_1e-8", 1e-8), ("implicit_step_1e-7", 1e-7)] {
        let mut solver = ImplicitSolver::new();
        let r = solver
            .step(net, &mut state.clone(), fluids, dt, &opt)
            .expect("first step");
        println!("{name}: {r:?}");
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let mut st = state.clone();
                    let t = Instant::now();
                    solver
                        .step(net, &mut st, fluids, dt, &opt)
                        .expect("implicit step");
                    total += t.elapsed();
                }
                total
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
