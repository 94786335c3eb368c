//! Issue 3's pore-mesh targets read beside the DEM step in the same process, in short
//! alternating blocks, so that each reading comes with the machine's speed at that moment
//! (`common`: why, and how the table reads).
//!
//! `cargo bench -p porefrac-benches --bench porenet_paired` (≈ 1 min; `ROUNDS=N`, default 40).
//! Run it with `RAYON_NUM_THREADS=1` for the one-thread column of the targets table. Prints a
//! table; asserts nothing (speed targets live in benchmarks, never in tests).

mod common;
mod packings;

use common::{block, block_with_setup, Row};
use packings::{nudged, reference};
use porenet::*;
use std::hint::black_box;
use std::time::Duration;

fn main() {
    let rounds = common::rounds(40);
    let mut canary = common::canary();
    let p = reference();
    let q = nudged(&p);
    let mut prm = MeshParams::new(&p.walls, 2.0 * p.r_max());
    prm.n_seg = 16;
    let base = build_mesh(&p.input(), &prm).expect("build");
    let mut moving = base.clone();
    let mut flip = false;
    // Warm-up: caches, the motion split built lazily at the first move, page faults.
    canary();
    for _ in 0..200 {
        move_mesh(&mut moving, &q.input(), 1e-8).expect("move");
    }
    let mut all = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let c = canary();
        let build = block(5, 4, || {
            black_box(build_mesh(black_box(&p.input()), &prm).expect("build"));
        });
        let mv = block(15, 200, || {
            // Alternate between two states so every call really moves the vertices.
            flip = !flip;
            let inp = if flip { q.input() } else { p.input() };
            move_mesh(&mut moving, black_box(&inp), 1e-8).expect("move");
        });
        // Remesh + transfer on a fresh copy each time, the copy outside the timing.
        let rt = block_with_setup(
            5,
            || {
                let mut m = base.clone();
                move_mesh(&mut m, &q.input(), 1e-8).expect("move");
                let vp = vec![m.vp_volume.clone(), m.vp_volume.clone(), m.vp_area.clone()];
                let solid = vec![m.solid_area.clone()];
                (m, vp, solid)
            },
            |(mut m, mut vp, mut solid)| {
                remesh_and_transfer(&mut m, &q.input(), None, &mut vp, &mut solid).expect("remesh");
                (m, vp, solid)
            },
        );
        all.push(vec![c, build, mv, rt]);
        std::thread::sleep(Duration::from_millis(200));
    }
    let rows = [
        Row {
            name: "build, n_seg 16",
            target_us: 5000.0,
        },
        Row {
            name: "move, n_seg 16",
            target_us: 20.0,
        },
        Row {
            name: "remesh + transfer",
            target_us: 10000.0,
        },
    ];
    common::report("porenet_paired", &rows, &all);
}
