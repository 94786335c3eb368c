//! Times explicit sub-steps on the benchmark network (development aid; min over repeats).
use flow::synthetic::reference_like;
use flow::{ExplicitOptions, ExplicitSolver, Fluids};
use std::time::Instant;

fn main() {
    let fl = Fluids::table1();
    let s = reference_like(84, 84, 1);
    let net = &s.network;
    let n = net.n_vp();
    for aq in [1.0, 0.6] {
        let mut st = s.ripple_state(&fl, aq).unwrap();
        let mut ex = ExplicitSolver::new(net);
        let opt = ExplicitOptions::default();
        let (lim, _) = ex.stability_limit(net, &mut st, &fl, opt.safety).unwrap();
        let mut best = f64::INFINITY;
        let mut iters = 0;
        let outer: usize = std::env::var("OUTER")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(20);
        for _ in 0..outer {
            let t = Instant::now();
            let reps = 20;
            for _ in 0..reps {
                let r = ex.step(net, &mut st, &fl, 0.5 * lim, &opt).unwrap();
                assert_eq!(r.substeps, 1);
                iters = r.split_iterations;
            }
            best = best.min(t.elapsed().as_secs_f64() / reps as f64);
        }
        println!(
            "aq {aq}: {:.1} ns per VP per sub-step ({:.3} ms), split iterations per VP {:.2}",
            best * 1e9 / n as f64,
            best * 1e3,
            iters as f64 / n as f64
        );
    }
}
