//! DEM step cost: the confined reference specimen (30×30 mm, ~1100 grains) on 1 and 2 threads,
//! and a ~15 000-grain specimen (110×110 mm) for scaling.

use criterion::{criterion_group, criterion_main, Criterion};
use dem::{confine, prepare, Confinement, Material, SpecimenSpec, WallControl, WallSide, World};

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

fn bench_world(c: &mut Criterion, name: &str, world: &World) {
    let mut group = c.benchmark_group(name);
    group.sample_size(30);
    group.measurement_time(std::time::Duration::from_secs(4));
    for threads in [1, 2] {
        let mut w = world.clone();
        let p = pool(threads);
        // Time whole batches inside the pool: entering `install` once per step would add a
        // cross-thread hand-off to every measurement.
        group.bench_function(format!("step_{threads}_thread"), |b| {
            b.iter_custom(|iters| {
                p.install(|| {
                    let t = std::time::Instant::now();
                    for _ in 0..iters {
                        w.step().expect("step");
                    }
                    t.elapsed()
                })
            })
        });
    }
    group.finish();
}

fn reference(c: &mut Criterion) {
    let (mut w, rep) = prepare(&SpecimenSpec::reference(), &Material::table1()).expect("prepare");
    confine(&mut w, &Confinement::reference()).expect("confine");
    eprintln!(
        "reference specimen: {} grains, {} pairs, {} bonds",
        rep.grains,
        w.pair_count(),
        w.bond_count()
    );
    bench_world(c, "dem_reference", &w);
}

fn large(c: &mut Criterion) {
    let spec = SpecimenSpec {
        width: 0.11,
        height: 0.11,
        ..SpecimenSpec::reference()
    };
    let t = std::time::Instant::now();
    let (mut w, rep) = prepare(&spec, &Material::table1()).expect("prepare");
    eprintln!(
        "large specimen: {} grains, {} pairs, prepared in {:.1} s",
        rep.grains,
        w.pair_count(),
        t.elapsed().as_secs_f64()
    );
    // Bonded and at rest; servo walls on as in a confined run (every bonded pair is evaluated
    // in full, so the step costs what a confined step costs).
    for s in [WallSide::Left, WallSide::Right, WallSide::Top] {
        w.set_wall_control(
            s,
            WallControl::Servo {
                target_stress: 20e6,
            },
        )
        .expect("servo");
    }
    bench_world(c, "dem_15k", &w);
}

criterion_group!(benches, reference, large);
criterion_main!(benches);
