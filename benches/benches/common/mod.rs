//! Shared by the `*_paired` benchmarks: each round times a block of DEM steps (the canary,
//! whose code is unchanged since session 2) and then a block of each row, one right after the
//! other on the same thread, and the table sorts the rounds by the canary's reading.
//!
//! Why: the VMs this project runs on change speed in spells shorter than one criterion run
//! (docs/performance.md, "Session 23"), so a DEM reading from a separate run says little about
//! the machine during another benchmark's run.

use dem::{confine, prepare, Confinement, Material, SpecimenSpec, World};
use std::time::Instant;

/// The DEM benchmark's target (issue 2): a confined reference step in ≤ 40 µs.
pub const CANARY_TARGET_US: f64 = 40.0;

/// One row of the table: its name and target [µs].
pub struct Row {
    pub name: &'static str,
    pub target_us: f64,
}

/// `ROUNDS` from the environment, else `default`.
pub fn rounds(default: usize) -> usize {
    std::env::var("ROUNDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// The canary: the confined reference specimen's DEM step on a one-thread pool; each call
/// returns the median of 15 batches of 100 steps, per step [µs].
pub fn canary() -> impl FnMut() -> f64 {
    let (mut w, _) = prepare(&SpecimenSpec::reference(), &Material::table1()).expect("prepare");
    confine(&mut w, &Confinement::reference()).expect("confine");
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    move || {
        let w: &mut World = &mut w;
        one.install(|| {
            block(15, 100, || {
                w.step().expect("DEM step");
            })
        })
    }
}

/// Median of `samples` timings of `batch` calls of `f` each, per call [µs].
pub fn block(samples: usize, batch: usize, mut f: impl FnMut()) -> f64 {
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

/// Median of `samples` timings of `run(setup())`, the set-up outside the timing [µs].
pub fn block_with_setup<S, R>(
    samples: usize,
    mut setup: impl FnMut() -> S,
    mut run: impl FnMut(S) -> R,
) -> f64 {
    let mut t: Vec<f64> = (0..samples)
        .map(|_| {
            let s = setup();
            let t0 = Instant::now();
            let r = run(s);
            let dt = t0.elapsed().as_secs_f64() * 1e6;
            std::hint::black_box(r);
            dt
        })
        .collect();
    median(&mut t)
}

/// The median (mean of the middle two for an even count); NaN for no values.
pub fn median(x: &mut [f64]) -> f64 {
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

/// A reading in the row's unit: ms for targets of 1 ms and more, else µs; "–" for none.
fn unit(target_us: f64, x: f64) -> String {
    if x.is_nan() {
        "–".to_string()
    } else if target_us >= 1000.0 {
        format!("{:.3} ms", x / 1e3)
    } else {
        format!("{x:.1} µs")
    }
}

/// Prints every round, then per row: the medians of the rounds in which the canary met its
/// target and of the others, how many rounds met the row's target, and the quartiles. Column 0
/// of each round is the canary; `rows` names the other columns.
pub fn report(title: &str, rows: &[Row], all: &[Vec<f64>]) {
    let threads = rayon::current_num_threads();
    println!(
        "{title}: {} rounds, rayon pool {threads} thread(s); per round, in order:",
        all.len()
    );
    let names: Vec<&str> = std::iter::once("DEM step (canary)")
        .chain(rows.iter().map(|r| r.name))
        .collect();
    let targets: Vec<f64> = std::iter::once(CANARY_TARGET_US)
        .chain(rows.iter().map(|r| r.target_us))
        .collect();
    println!("  {}", names.join(" | "));
    for r in all {
        let cells: Vec<String> = r.iter().zip(&targets).map(|(&x, &t)| unit(t, x)).collect();
        println!("  {}", cells.join(" | "));
    }
    if all.is_empty() {
        return;
    }
    let fast: Vec<&Vec<f64>> = all.iter().filter(|r| r[0] <= CANARY_TARGET_US).collect();
    let slow: Vec<&Vec<f64>> = all.iter().filter(|r| r[0] > CANARY_TARGET_US).collect();
    println!(
        "\n{:44} {:>9} | {:>24} | {:>24} | {:>8} | all: min / q25 / median / q75",
        "row", "target", "canary ≤ 40 µs: median", "canary > 40 µs: median", "all: met"
    );
    for (k, (&name, &target)) in names.iter().zip(&targets).enumerate() {
        let col = |rs: &[&Vec<f64>]| {
            let mut v: Vec<f64> = rs.iter().map(|r| r[k]).collect();
            let met = v.iter().filter(|&&x| x <= target).count();
            (median(&mut v), met, rs.len())
        };
        let (mf, ff, nf) = col(&fast);
        let (ms, fs, ns) = col(&slow);
        let mut v: Vec<f64> = all.iter().map(|r| r[k]).collect();
        v.sort_by(f64::total_cmp);
        let fa = v.iter().filter(|&&x| x <= target).count();
        let q = |f: f64| unit(target, v[((v.len() - 1) as f64 * f).round() as usize]);
        println!(
            "{name:44} {:>9} | {:>12} ({ff:2}/{nf:2} met) | {:>12} ({fs:2}/{ns:2} met) | {fa:3}/{:3} | {} / {} / {} / {}",
            unit(target, target),
            unit(target, mf),
            unit(target, ms),
            v.len(),
            q(0.0),
            q(0.25),
            q(0.5),
            q(0.75),
        );
    }
}
