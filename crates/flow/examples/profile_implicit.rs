//! Times implicit steps on the benchmark network (development aid; min over repeats), for each
//! linear solver: `cargo run --release -p porefrac-flow --example profile_implicit`.
use flow::synthetic::reference_like;
use flow::{Fluids, ImplicitOptions, ImplicitSolver, LinearSolver, Preconditioner};
use std::time::Instant;

fn main() {
    let fl = Fluids::table1();
    let s = reference_like(84, 84, 1);
    let net = &s.network;
    let reps: usize = std::env::var("REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10);
    let only = std::env::var("ONLY").unwrap_or_default();
    let cases = [
        (
            "cholesky_refactor",
            LinearSolver::Cholesky,
            Preconditioner::Ic0,
            1,
        ),
        (
            "cholesky_reuse10",
            LinearSolver::Cholesky,
            Preconditioner::Ic0,
            10,
        ),
        ("pcg_jacobi", LinearSolver::Pcg, Preconditioner::Jacobi, 1),
        ("pcg_ic0", LinearSolver::Pcg, Preconditioner::Ic0, 1),
    ];
    let aqs: Vec<f64> = match std::env::var("AQ").ok().and_then(|v| v.parse().ok()) {
        Some(a) => vec![a],
        None => vec![1.0, 0.6],
    };
    for aq in aqs {
        let st0 = s.ripple_state(&fl, aq).unwrap();
        for (name, ls, pc, reuse) in cases {
            if !only.is_empty() && !name.contains(&only) {
                continue;
            }
            let opt = ImplicitOptions {
                linear_solver: ls,
                preconditioner: pc,
                jacobian_reuse: reuse,
                pcg_rel_tol: std::env::var("PCG_TOL")
                    .ok()
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(ImplicitOptions::default().pcg_rel_tol),
                ..Default::default()
            };
            let mut im = ImplicitSolver::new();
            let mut warm = st0.clone();
            im.step(net, &mut warm, &fl, 1e-7, &opt).unwrap();
            let mut best = f64::INFINITY;
            let mut last = None;
            for _ in 0..reps {
                let mut st = st0.clone();
                let t = Instant::now();
                let r = im.step(net, &mut st, &fl, 1e-7, &opt).unwrap();
                best = best.min(t.elapsed().as_secs_f64());
                last = Some((r, st));
            }
            let (r, st) = last.unwrap();
            let dp = st
                .pressure
                .iter()
                .zip(&warm.pressure)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            println!(
                "aq {aq} {name}: {:.3} ms, EOS iterations {}, factorisations {}, CG iterations {}, unconverged {}, residual {:.2e} Pa, substeps {}, max|P - P(first call)| {:.2e} Pa",
                best * 1e3,
                r.iterations,
                r.factorizations,
                r.linear_iterations,
                r.linear_unconverged,
                r.residual,
                r.substeps,
                dp
            );
        }
    }
}
