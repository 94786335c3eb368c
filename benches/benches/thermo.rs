//! One heat step on a synthetic graph of the reference specimen's size (30×30 mm, 1 225 grains,
//! 7 752 VPs, 10 298 solid cells; see `thermo::synthetic::specimen`), results in
//! `docs/performance/thermo.md`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use thermo::synthetic::hash_unit;
use thermo::synthetic::specimen::{synthetic_specimen, SpecimenSpec};
use thermo::{
    ConstantProperties, HeatOptions, HeatSolver, OwnedFluxes, Scheme, ThermalState, ValidGraph,
};

fn bench(c: &mut Criterion) {
    let sp = synthetic_specimen(&SpecimenSpec::reference());
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let t = g.thickness;
    // 60 % liquid / 40 % gas by volume, rock at 343.15 K, fluid at 277.15 K.
    let mq = sp.fluid_area.iter().map(|a| 0.6 * 1000.0 * a * t).collect();
    let mp = sp.fluid_area.iter().map(|a| 0.4 * 170.0 * a * t).collect();
    let state = ThermalState::uniform(g, &ConstantProperties, mq, mp, 277.15, 343.15).unwrap();
    // Both phases flowing in every channel, and injection at the first 10 VPs.
    let mut fl = OwnedFluxes::stagnant(g, 0.6);
    for k in 0..g.n_channels() {
        fl.channel_liquid[k] = 1e-7 * (hash_unit(3 * k as u64) - 0.5);
        fl.channel_gas[k] = 2e-8 * (hash_unit(3 * k as u64 + 1) - 0.5);
    }
    let dt = 1e-8; // one DEM step of the paper
    eprintln!(
        "thermo bench graph: {} grains, {} VPs, {} solid cells, {} channels, {} solid faces, {} \
         exchange faces",
        g.n_grains,
        g.n_fluid,
        g.n_solid(),
        g.n_channels(),
        g.solid_faces.a.len(),
        g.exchange.solid.len()
    );
    let mut group = c.benchmark_group("thermo_reference");
    for (name, scheme) in [
        ("explicit_step", Scheme::Explicit),
        ("implicit_step", Scheme::ImplicitConduction),
    ] {
        let mut solver = HeatSolver::new(HeatOptions {
            scheme,
            ..HeatOptions::default()
        })
        .unwrap();
        let rep = solver
            .step(g, &ConstantProperties, &mut state.clone(), &fl.view(), dt)
            .unwrap();
        eprintln!(
            "{name}: substeps {}, cg iterations {}, limits: combined {:.3e} s, advection {:.3e} s",
            rep.substeps, rep.cg_iterations, rep.limits.combined, rep.limits.advection
        );
        group.bench_function(name, |b| {
            b.iter_batched_ref(
                || state.clone(),
                |st| {
                    solver
                        .step(black_box(g), &ConstantProperties, st, &fl.view(), dt)
                        .unwrap()
                },
                BatchSize::LargeInput,
            )
        });
    }
    // The explicit step with its sweeps split over two threads (same bits; the global pool has
    // RAYON_NUM_THREADS threads, all cores by default).
    let mut solver = HeatSolver::new(HeatOptions {
        parallel: true,
        ..HeatOptions::default()
    })
    .unwrap();
    group.bench_function("explicit_step_parallel", |b| {
        b.iter_batched_ref(
            || state.clone(),
            |st| {
                solver
                    .step(black_box(g), &ConstantProperties, st, &fl.view(), dt)
                    .unwrap()
            },
            BatchSize::LargeInput,
        )
    });
    // As in a coupled run: the liquid fraction changes every step, so the fluid-side conductances
    // (λ_eff, Eq. 34) are recomputed; two flux sets differing only in α_q, alternated.
    let mut fl2 = fl.clone();
    fl2.liquid_fraction.fill(0.6 + 1e-6);
    let mut solver = HeatSolver::new(HeatOptions::default()).unwrap();
    let mut flip = false;
    group.bench_function("explicit_step_new_alpha", |b| {
        b.iter_batched_ref(
            || state.clone(),
            |st| {
                flip = !flip;
                let f = if flip { &fl2 } else { &fl };
                solver
                    .step(black_box(g), &ConstantProperties, st, &f.view(), dt)
                    .unwrap()
            },
            BatchSize::LargeInput,
        )
    });
    // One heat step per k = 100 DEM steps (fluxes averaged over them): same cost per heat step
    // while no sub-cycling is needed, i.e. 1/100 of it per DEM step.
    let k = 100.0;
    let rep = solver
        .step(
            g,
            &ConstantProperties,
            &mut state.clone(),
            &fl.view(),
            k * dt,
        )
        .unwrap();
    assert_eq!(rep.substeps, 1);
    group.bench_function("explicit_step_k100", |b| {
        b.iter_batched_ref(
            || state.clone(),
            |st| {
                solver
                    .step(black_box(g), &ConstantProperties, st, &fl.view(), k * dt)
                    .unwrap()
            },
            BatchSize::LargeInput,
        )
    });
    let mut solver = HeatSolver::new(HeatOptions::default()).unwrap();
    group.bench_function("validate_graph", |b| {
        b.iter(|| black_box(g).validate().unwrap())
    });
    group.bench_function("limits_only", |b| {
        b.iter(|| {
            solver
                .limits(black_box(g), &ConstantProperties, &state, &fl.view(), dt)
                .unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
