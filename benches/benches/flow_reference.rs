//! The implicit flow step on the reference specimen's own pore network (issue 4's
//! "implicit step on the reference specimen's network"; `benches/flow.rs` times a synthetic
//! network of the same size from a cold, rippled state).
//!
//! The state is the README's main job, `examples/reference.toml` on its embedded defaults
//! (1 113 grains, 40 % gas, 90 MPa injection ramped over 0.1 ms, heat on), prepared (≈ 12 s
//! here) and then run `POREFRAC_BENCH_WARM_STEPS` coupled steps into injection (default 2 000;
//! t = 0.23 ms of simulated time then, preparation included). One iteration is one
//! `ImplicitSolver::step` from a copy of that state, with the VP volume rates of the last
//! coupled step and `ImplicitOptions::default()` (what the reference scene's PCG solver runs
//! with), at the scene's step (1e-8 s) and at 10× it.
//! The solver's cross-step memory (the warm-start increment, the symbolic pattern) is that of
//! the running simulation's next step: a solver that has taken one step from the same state.
//! `POREFRAC_BENCH_CHECKPOINT=<path>` starts instead from a checkpoint of the same scene (the
//! main job's `out/reference.ckpt`, e.g. a fractured specimen) one step after it;
//! `POREFRAC_BENCH_DUMP=<path>` also writes the network, state and fluids (postcard).

use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use flow::{ImplicitOptions, ImplicitSolver};
use hf::{Scene, Simulation, Stop};

fn bench(c: &mut Criterion) {
    let warm: u64 = std::env::var("POREFRAC_BENCH_WARM_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2_000);
    let t0 = Instant::now();
    let sim = match std::env::var("POREFRAC_BENCH_CHECKPOINT") {
        // A checkpoint of the same scene later in its run (a fractured specimen), one step on.
        Ok(path) => {
            let mut sim = hf::read_checkpoint(Path::new(&path)).expect("checkpoint");
            sim.run_until(Stop::Steps(1))
                .expect("one step from the checkpoint");
            sim
        }
        Err(_) => {
            let scene = Scene::reference().expect("embedded reference scene");
            let mut sim = Simulation::from_scene(&scene).expect("reference simulation");
            while sim.coupled().is_none() {
                sim.run_until(Stop::Steps(1_000)).expect("preparation");
            }
            sim.run_until(Stop::Steps(warm)).expect("injection steps");
            sim
        }
    };
    let fluids = sim.scene().fluid.fluids().expect("scene fluids");
    let cp = sim.coupled().expect("coupled stage");
    let net = cp.network().network.clone();
    let state = cp.flow_state().clone();
    println!(
        "reference state: step {}, t = {:.3e} s, after {:.1} s of set-up; {} VPs, {} channels, \
         last step's flow report {:?}",
        sim.steps(),
        sim.time(),
        t0.elapsed().as_secs_f64(),
        net.n_vp(),
        net.n_channels(),
        cp.last_implicit_report()
    );
    if let Ok(path) = std::env::var("POREFRAC_BENCH_DUMP") {
        // For instruction counts without the preparation: `MODE=file STATE=<path>` of
        // crates/flow/examples/profile_bench.rs steps this state under callgrind.
        let bytes = postcard::to_allocvec(&(&net, &state, &fluids)).expect("serialise state");
        std::fs::write(&path, bytes).expect("write POREFRAC_BENCH_DUMP");
        println!("state written to {path}");
    }
    let opt = ImplicitOptions::default();
    let mut group = c.benchmark_group("flow_reference");
    for (name, dt) in [("implicit_step_1e-8", 1e-8), ("implicit_step_1e-7", 1e-7)] {
        let mut solver = ImplicitSolver::new();
        let r = solver
            .step(&net, &mut state.clone(), &fluids, dt, &opt)
            .expect("first step");
        println!("{name}: {r:?}");
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let mut st = state.clone();
                    let t = Instant::now();
                    solver
                        .step(&net, &mut st, &fluids, dt, &opt)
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
