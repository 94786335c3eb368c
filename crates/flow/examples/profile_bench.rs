//! Runs exactly the states of `benches/benches/flow.rs` (explicit sub-step and implicit 1e-7 s
//! step on `reference_like(84, 84, 1)`) `REPS` times each from the same state, for instruction
//! counting: `valgrind --tool=callgrind --toggle-collect='*ExplicitSolver*step*'
//! target/release/examples/profile_bench` and divide by `REPS`.
//! `MODE=explicit|implicit|sequence`, `AQ=1|0.6`, `REPS=n`, `PRED=<Pa>|inf` (implicit predictor
//! threshold), `PC=dilu|tree|ic0|jacobi` (implicit preconditioner; also in `MODE=file`),
//! `PCG_REL=x` (`ImplicitOptions::pcg_rel_tol`).
//! `MODE=file STATE=<path> DT=<s>`: the implicit step on a state written by
//! `benches/benches/flow_reference.rs` (`POREFRAC_BENCH_DUMP`), the reference specimen's own
//! network, timed and counted the same way; `PCG_WARM=0` (no warm start) and `PCG_REL=x` apply
//! there too.
use flow::synthetic::reference_like;
use flow::{ExplicitOptions, ExplicitSolver, Fluids, ImplicitOptions, ImplicitSolver};
use std::time::Instant;

fn env<T: std::str::FromStr>(k: &str, d: T) -> T {
    std::env::var(k)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(d)
}

/// `PC=dilu|tree|ic0|jacobi`, else the default.
fn preconditioner() -> flow::Preconditioner {
    match env("PC", String::new()).as_str() {
        "ic0" => flow::Preconditioner::Ic0,
        "jacobi" => flow::Preconditioner::Jacobi,
        "dilu" => flow::Preconditioner::Dilu,
        "tree" => flow::Preconditioner::TreeDilu,
        _ => ImplicitOptions::default().preconditioner,
    }
}

/// Bit-pattern hash of the pressures and masses (equal hashes: the same state, bit for bit).
fn state_hash(st: &flow::FlowState) -> u64 {
    st.pressure
        .iter()
        .chain(&st.m_q)
        .chain(&st.m_p)
        .fold(0u64, |h, x| h.rotate_left(5) ^ x.to_bits())
}

/// `MODE=file`: one warm-up step, then `reps` timed steps from copies of the stored state.
fn from_file(reps: usize) {
    let path: String = env("STATE", String::new());
    let bytes = std::fs::read(&path).expect("STATE=<file written by POREFRAC_BENCH_DUMP>");
    let (net, st, fl): (flow::Network, flow::FlowState, Fluids) =
        postcard::from_bytes(&bytes).expect("a postcard (Network, FlowState, Fluids)");
    let dt: f64 = env("DT", 1e-8);
    let opt = ImplicitOptions {
        pcg_warm_start: env("PCG_WARM", 1) == 1,
        pcg_rel_tol: env("PCG_REL", ImplicitOptions::default().pcg_rel_tol),
        preconditioner: preconditioner(),
        ..Default::default()
    };
    let mut im = ImplicitSolver::new();
    im.step(&net, &mut st.clone(), &fl, dt, &opt).unwrap();
    let mut best = f64::INFINITY;
    let mut last = st.clone();
    for _ in 0..reps {
        let mut s = st.clone();
        let t = Instant::now();
        let r = im.step(&net, &mut s, &fl, dt, &opt).unwrap();
        best = best.min(t.elapsed().as_secs_f64());
        println!("{r:?}");
        last = s;
    }
    println!(
        "file: {} VPs, dt {dt:e}: best {:.3} ms; state hash {:016x}",
        net.n_vp(),
        best * 1e3,
        state_hash(&last)
    );
}

fn main() {
    if env("MODE", String::new()) == "file" {
        return from_file(env("REPS", 3));
    }
    let fl = Fluids::table1();
    let s = reference_like(84, 84, 1);
    let net = &s.network;
    let n = net.n_vp();
    let aq: f64 = env("AQ", 0.6);
    let reps: usize = env("REPS", 3);
    let mode: String = env("MODE", "explicit".to_string());
    let mut st = s.ripple_state(&fl, aq).unwrap();
    let mut best = f64::INFINITY;
    if mode == "clone" {
        // The state copy each repetition of the other modes makes (subtract it).
        let mut keep = 0.0;
        for _ in 0..reps {
            let c = std::hint::black_box(st.clone());
            keep += c.pressure[0];
        }
        println!("clone: {keep}");
    } else if mode == "sequence" {
        // A running simulation: REPS consecutive implicit 1e-7 s steps from the benchmark state,
        // each step's report printed (how the first, transient step compares with later ones).
        let opt = ImplicitOptions::default();
        let mut im = ImplicitSolver::new();
        for k in 0..reps {
            let t = Instant::now();
            let r = im.step(net, &mut st, &fl, 1e-7, &opt).unwrap();
            println!(
                "step {k}: {:.3} ms, EOS iterations {}, CG {}, sub-steps {}, predicted {}",
                t.elapsed().as_secs_f64() * 1e3,
                r.iterations,
                r.linear_iterations,
                r.substeps,
                r.predicted
            );
        }
    } else if mode == "explicit" {
        let mut ex = ExplicitSolver::new(net);
        let opt = ExplicitOptions::default();
        let (lim, _) = ex.stability_limit(net, &mut st, &fl, opt.safety).unwrap();
        let dt = 0.5 * lim;
        ex.step(net, &mut st, &fl, dt, &opt).unwrap();
        let st0 = st.clone();
        let mut last = st0.clone();
        let mut iters = 0;
        for _ in 0..reps {
            let mut st = st0.clone();
            let t = Instant::now();
            let r = ex.step(net, &mut st, &fl, dt, &opt).unwrap();
            best = best.min(t.elapsed().as_secs_f64());
            assert_eq!(r.substeps, 1);
            iters = r.split_iterations;
            last = st;
        }
        let h: u64 = last
            .pressure
            .iter()
            .chain(&last.m_q)
            .chain(&last.m_p)
            .chain(&last.alpha_q)
            .fold(0u64, |h, x| h.rotate_left(5) ^ x.to_bits());
        println!(
            "explicit aq {aq}: best {:.1} ns/VP ({:.3} ms); split iterations/VP {:.3}; state hash {h:016x}",
            best * 1e9 / n as f64,
            best * 1e3,
            iters as f64 / n as f64,
        );
    } else {
        // `PRED=inf` disables the Newton predictor (the previous algorithm), for A/B counts.
        let opt = ImplicitOptions {
            predictor_threshold: env("PRED", ImplicitOptions::default().predictor_threshold),
            pcg_rel_tol: env("PCG_REL", ImplicitOptions::default().pcg_rel_tol),
            preconditioner: preconditioner(),
            ..Default::default()
        };
        let mut im = ImplicitSolver::new();
        let mut warm = st.clone();
        im.step(net, &mut warm, &fl, 1e-7, &opt).unwrap();
        let mut last = None;
        for _ in 0..reps {
            let mut st = st.clone();
            let t = Instant::now();
            let r = im.step(net, &mut st, &fl, 1e-7, &opt).unwrap();
            best = best.min(t.elapsed().as_secs_f64());
            last = Some((r, st));
        }
        let (r, st) = last.unwrap();
        let h = state_hash(&st);
        let dp = st
            .pressure
            .iter()
            .zip(&warm.pressure)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let (hits, misses) = st.split_memo_stats();
        println!(
            "implicit aq {aq}: best {:.3} ms; {r:?}; max|P - P(first)| {dp:.2e}; hash {h:016x}; \
             split memo hits {hits} misses {misses}",
            best * 1e3
        );
    }
}
