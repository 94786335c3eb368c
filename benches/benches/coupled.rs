//! Coupled-step benchmarks (spec §5, issue 6: an isothermal run must be cheaper than the THM
//! run on the same specimen). The specimen is the 10 × 10 mm injection scene of
//! `crates/hf/tests/coupled.rs` (124 grains, 20 MPa confinement, 90 MPa water injection into
//! 15 MPa, DEM step 1e-8 s, explicit flow). One iteration is one coupled step during injection:
//! - `isothermal_single_phase`: mechanics, mesh motion, apertures, flow;
//! - `thm_heat_every_10`: plus heat (one heat step per 10 mechanical steps, the default) and
//!   thermal expansion, rock 343.15 K, injection 277.15 K;
//! - `thm_heat_every_1`: the same with a heat step every mechanical step.
//!
//! A run of this scene stops after ~16 000–20 000 coupled steps (a sliver VP overfills,
//! docs/coupling.md), so each benchmark starts a fresh, freshly confined simulation every
//! `BUDGET` coupled steps; preparation is outside the timed region (`iter_custom`).

use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use hf::{Scene, Simulation, Stop};

/// Coupled steps one simulation is used for before it is replaced.
const BUDGET: u64 = 6_000;

fn scene(physics: &str) -> Scene {
    let text = format!(
        r#"
[specimen]
width = 0.010
height = 0.010
seed = 1
[walls]
p1 = 20e6
p2 = 20e6
[injection]
pressure = 90e6
temperature = 277.15
slot_width = 5e-4
[initial]
pore_pressure = 15e6
rock_temperature = 343.15
[time]
flow_scheme = "explicit"
[run]
dt = 1e-8
[physics]
{physics}
"#
    );
    Scene::from_toml(&text, "bench.toml", Path::new(".")).unwrap()
}

/// A simulation confined and into injection (the coupled state exists).
fn confined(s: &Scene) -> (Simulation, u64) {
    let mut sim = Simulation::from_scene(s).unwrap();
    while sim.coupled().is_none() {
        sim.run_until(Stop::Steps(100)).unwrap();
    }
    (sim, 0)
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("coupled_step_10x10mm");
    for (name, physics) in [
        ("isothermal_single_phase", ""),
        (
            "thm_heat_every_10",
            "heat = true\nthermal_expansion = true\nheat_every = 10\n",
        ),
        (
            "thm_heat_every_1",
            "heat = true\nthermal_expansion = true\nheat_every = 1\n",
        ),
    ] {
        let s = scene(physics);
        let mut run = confined(&s);
        println!(
            "{name}: stages {:?}, {} VPs",
            run.0.coupled().unwrap().stages(),
            run.0.coupled().unwrap().mesh().n_vp()
        );
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut t = Duration::ZERO;
                for _ in 0..iters {
                    if run.1 >= BUDGET {
                        run = confined(&s);
                    }
                    let t0 = Instant::now();
                    run.0.step().unwrap();
                    t += t0.elapsed();
                    run.1 += 1;
                }
                t
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
