//! Pore-network benchmarks (issue 3): full build, per-step motion update, trigger check, remesh
//! with transfer, fluid forces (segment rule and virtual work), on the reference specimen
//! (tests/data/packing_reference_5pct.csv, 1114 grains from `dem::prepare` + `confine`, seed 1)
//! and on a 15 000-grain synthetic packing (porenet's own seeded generator, ≈5 % porosity,
//! 115 × 115 mm).

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
mod packings;

use packings::{nudged, reference};
use porenet::packing::{grown_overlapping, Packing};
use porenet::*;
use std::hint::black_box;

fn large() -> Packing {
    let w = Walls {
        x_min: 0.0,
        x_max: 0.115,
        y_min: 0.0,
        y_max: 0.115,
    };
    grown_overlapping(15, w, 0.7e-3, 1.3e-3, 0.05, 0.35, 400).expect("large packing")
}

fn params(p: &Packing, n_seg: usize) -> MeshParams {
    let mut m = MeshParams::new(&p.walls, 2.0 * p.r_max());
    m.n_seg = n_seg;
    m
}

fn bench_specimen(c: &mut Criterion, name: &str, p: &Packing) {
    for n_seg in [8usize, 16, 32] {
        let m = build_mesh(&p.input(), &params(p, n_seg)).unwrap();
        eprintln!(
            "{name} n_seg {n_seg}: grains {} vertices {} VPs {} solid cells {} T2T {} S2S {} contacts {} regions {}",
            p.len(),
            m.vxy.len(),
            m.n_vp(),
            m.n_solid(),
            m.t2t.vp_a.len(),
            m.s2s.contact.len(),
            m.contacts.len(),
            m.n_regions
        );
        c.bench_function(&format!("porenet/{name}/build/n_seg{n_seg}"), |b| {
            b.iter(|| build_mesh(black_box(&p.input()), &params(p, n_seg)).unwrap())
        });
    }
    let prm = params(p, 16);
    let base = build_mesh(&p.input(), &prm).unwrap();
    let q = nudged(p);
    let mut m = base.clone();
    let mut flip = false;
    c.bench_function(&format!("porenet/{name}/move/n_seg16"), |b| {
        b.iter(|| {
            // Alternate between two states so every call really moves the vertices.
            flip = !flip;
            let inp = if flip { q.input() } else { p.input() };
            move_mesh(&mut m, black_box(&inp), 1e-8).unwrap();
        })
    });
    let mut m = base.clone();
    move_mesh(&mut m, &q.input(), 1e-8).unwrap();
    c.bench_function(&format!("porenet/{name}/needs_remesh/n_seg16"), |b| {
        b.iter(|| needs_remesh(black_box(&m), &q.input()).unwrap())
    });
    let pres = vec![15e6; base.n_vp()];
    let mut out = FluidForces::default();
    c.bench_function(&format!("porenet/{name}/fluid_forces/n_seg16"), |b| {
        b.iter(|| {
            let loads = FluidLoads {
                vp_pressure: &pres,
                s2s_pressure: None,
                slot_pressure: Some(90e6),
                t2t_shear: None,
                s2s_shear: None,
            };
            fluid_forces(black_box(&base), &p.input(), &loads, &mut out).unwrap()
        })
    });
    // The trigger check when nothing triggers (every loop runs: the coupled step's usual case).
    c.bench_function(&format!("porenet/{name}/needs_remesh_none/n_seg16"), |b| {
        b.iter(|| needs_remesh(black_box(&base), &p.input()).unwrap())
    });
    // The coupled step's virtual-work calls (issue 3 follow-up): forces from non-uniform VP
    // pressures on the moved mesh, and the fluid-volume correction.
    let vw = VirtualWork::new(&base);
    let mut moved = base.clone();
    move_mesh(&mut moved, &q.input(), 1e-8).unwrap();
    let vp_p: Vec<f64> = (0..base.n_vp())
        .map(|i| 1e7 + 1e5 * (i as f64 * 0.618).fract())
        .collect();
    let mut vw_out = FluidForces::default();
    c.bench_function(
        &format!("porenet/{name}/virtual_work_forces/n_seg16"),
        |b| {
            b.iter(|| {
                vw.forces(black_box(&moved), &q.input(), &vp_p, Some(2e7), &mut vw_out)
                    .unwrap()
            })
        },
    );
    let mut dv = Vec::new();
    c.bench_function(
        &format!("porenet/{name}/virtual_work_volume_change/n_seg16"),
        |b| b.iter(|| vw.volume_change(black_box(&moved), &mut dv)),
    );
    c.bench_function(&format!("porenet/{name}/virtual_work_new/n_seg16"), |b| {
        b.iter(|| VirtualWork::new(black_box(&base)))
    });
    c.bench_function(&format!("porenet/{name}/remesh_transfer/n_seg16"), |b| {
        b.iter_batched(
            || {
                let mut m = base.clone();
                move_mesh(&mut m, &q.input(), 1e-8).unwrap();
                let vp = vec![m.vp_volume.clone(), m.vp_volume.clone(), m.vp_area.clone()];
                let solid = vec![m.solid_area.clone()];
                (m, vp, solid)
            },
            |(mut m, mut vp, mut solid)| {
                remesh_and_transfer(&mut m, &q.input(), None, &mut vp, &mut solid).unwrap();
                (m, vp, solid)
            },
            BatchSize::LargeInput,
        )
    });
}

fn benches(c: &mut Criterion) {
    bench_specimen(c, "reference", &reference());
    if std::env::var_os("PORENET_BENCH_SKIP_LARGE").is_none() {
        bench_specimen(c, "large15k", &large());
    }
}

criterion_group! {
    name = porenet_benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = benches
}
criterion_main!(porenet_benches);
