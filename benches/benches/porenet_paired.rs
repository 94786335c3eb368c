//! Issue 3's pore-mesh targets read beside the DEM step in the same process, in short
//! alternating blocks, so that each reading comes with the machine's speed at that moment.
//!
//! The VMs this project runs on change speed in spells of seconds to minutes
//! (docs/performance.md, "Session 23"): the same binary's motion update reads 17–19 µs in one
//! criterion run and 28–33 µs in the next. A reading from a separate run of the DEM benchmark
//! says little about the machine during another run. Here every round times, one right after
//! the other and on the same thread, a block of DEM steps (the canary, whose code is unchanged
//! since session 2) and a block of each pore-mesh operation, and the table sorts the rounds by
//! the canary's reading.
//!
//! `cargo bench -p porefrac-benches --bench porenet_paired` (≈ 2 min; `ROUNDS=N`, default 40).
//! Run it with `RAYON_NUM_THREADS=1` for the one-thread column of the targets table. Prints a
//! table; asserts nothing (speed targets live in benchmarks, never in tests).

use dem::{confine, prepare, Confinement, Material, SpecimenSpec, World};
use porenet::packing::{read_packing_csv, Packing};
use porenet::*;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// The DEM benchmark's target (issue 2): a confined reference step in ≤ 40 µs.
const CANARY_TARGET_US: f64 = 40.0;

fn reference() -> Packing {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/data/packing_reference_5pct.csv"
    );
    read_packing_csv(std::path::Path::new(path), None).expect("reference packing")
}

/// The same nudge as the `porenet` benchmark: every grain moved by ≤ 2 µm and 2 mrad.
fn nudged(p: &Packing) -> Packing {
    let mut q = p.clone();
    for g in 0..q.len() {
        let s = (g as f64 * 0.618).fract() - 0.5;
        q.x[g] += 4e-6 * s;
        q.y[g] -= 3e-6 * s;
        q.theta[g] += 4e-3 * s;
    }
    q
}

/// Median of `samples` timings of `batch` calls of `f` each, per call, in µs.
fn block(samples: usize, batch: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..samples)
        .map(|_| {
            let s = Instant::now();
            for _ in 0..batch {
                f();
            }
            s.elapsed().as_secs_f64() * 1e6 / batch as f64
        })
        .collect();
    median(&mut t)
}

fn median(x: &mut [f64]) -> f64 {
    x.sort_by(f64::total_cmp);
    let n = x.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        x[n / 2]
    } else {
        0.5 * (x[n / 2 - 1] + x[n / 2])
    }
}

/// One round's readings [µs]: canary, build, move, remesh + transfer.
type Round = [f64; 4];

fn main() {
    // `cargo bench` passes `--bench`; a filter argument is accepted and ignored.
    let rounds: usize = std::env::var("ROUNDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(40);
    let (mut w, _) = prepare(&SpecimenSpec::reference(), &Material::table1()).expect("prepare");
    confine(&mut w, &Confinement::reference()).expect("confine");
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let p = reference();
    let q = nudged(&p);
    let mut prm = MeshParams::new(&p.walls, 2.0 * p.r_max());
    prm.n_seg = 16;
    let base = build_mesh(&p.input(), &prm).expect("build");
    let mut moving = base.clone();
    let mut flip = false;
    let dem_block = |w: &mut World| {
        one.install(|| {
            block(15, 100, || {
                w.step().expect("DEM step");
            })
        })
    };
    // Warm-up: caches, the motion split built lazily at the first move, page faults.
    dem_block(&mut w);
    for _ in 0..200 {
        move_mesh(&mut moving, &q.input(), 1e-8).expect("move");
    }
    let mut all: Vec<Round> = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let canary = dem_block(&mut w);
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
        let mut rt = Vec::with_capacity(5);
        for _ in 0..5 {
            let mut m = base.clone();
            move_mesh(&mut m, &q.input(), 1e-8).expect("move");
            let mut vp = vec![m.vp_volume.clone(), m.vp_volume.clone(), m.vp_area.clone()];
            let mut solid = vec![m.solid_area.clone()];
            let s = Instant::now();
            remesh_and_transfer(&mut m, &q.input(), None, &mut vp, &mut solid).expect("remesh");
            rt.push(s.elapsed().as_secs_f64() * 1e6);
            black_box((m, vp, solid));
        }
        all.push([canary, build, mv, median(&mut rt)]);
        std::thread::sleep(Duration::from_millis(200));
    }
    if all.is_empty() {
        println!("porenet_paired: ROUNDS=0, nothing measured");
        return;
    }
    let threads = rayon::current_num_threads();
    println!(
        "porenet_paired: {rounds} rounds, rayon pool {threads} thread(s); per round, in order:"
    );
    println!("  DEM step [µs] | build [ms] | move [µs] | remesh + transfer [ms]");
    for r in &all {
        println!(
            "  {:6.1} | {:6.2} | {:6.1} | {:6.2}",
            r[0],
            r[1] / 1e3,
            r[2],
            r[3] / 1e3
        );
    }
    let targets = [CANARY_TARGET_US, 5000.0, 20.0, 10000.0];
    let names = [
        "DEM step (canary)",
        "build, n_seg 16",
        "move, n_seg 16",
        "remesh + transfer",
    ];
    let fast: Vec<&Round> = all.iter().filter(|r| r[0] <= CANARY_TARGET_US).collect();
    let slow: Vec<&Round> = all.iter().filter(|r| r[0] > CANARY_TARGET_US).collect();
    println!(
        "\n{:20} {:>8} | {:>22} | {:>22} | {:>10} | all: min / q25 / median / q75",
        "row", "target", "canary ≤ 40 µs: median", "canary > 40 µs: median", "all: met"
    );
    for k in 0..4 {
        let col = |rs: &[&Round]| {
            let mut v: Vec<f64> = rs.iter().map(|r| r[k]).collect();
            let met = v.iter().filter(|&&x| x <= targets[k]).count();
            (median(&mut v), met, rs.len())
        };
        let (mf, ff, nf) = col(&fast);
        let (ms, fs, ns) = col(&slow);
        let all_refs: Vec<&Round> = all.iter().collect();
        let (_, fa, na) = col(&all_refs);
        let unit = |x: f64| {
            if targets[k] >= 1000.0 {
                format!("{:.2} ms", x / 1e3)
            } else {
                format!("{x:.1} µs")
            }
        };
        let mut v: Vec<f64> = all.iter().map(|r| r[k]).collect();
        v.sort_by(f64::total_cmp);
        let q = |f: f64| unit(v[((v.len() - 1) as f64 * f).round() as usize]);
        println!(
            "{:20} {:>8} | {:>12} ({ff:2}/{nf:2} met) | {:>12} ({fs:2}/{ns:2} met) | {fa:3}/{na:3} | {} / {} / {} / {}",
            names[k],
            unit(targets[k]),
            unit(mf),
            unit(ms),
            q(0.0),
            q(0.25),
            q(0.5),
            q(0.75),
        );
    }
}
