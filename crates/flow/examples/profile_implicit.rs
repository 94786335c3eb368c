//! Times the parts of an implicit step on the benchmark network (development aid).
use flow::synthetic::reference_like;
use flow::{FlowState, Fluids, ImplicitOptions, ImplicitSolver};
use std::time::Instant;

fn main() {
    let fl = Fluids::table1();
    let s = reference_like(84, 84, 1);
    let n = s.network.n_vp();
    let p: Vec<f64> = (0..n)
        .map(|i| 15e6 + 1e6 * ((i % 84) as f64 / 84.0))
        .collect();
    for aq in [1.0, 0.6] {
        let st0 = FlowState::from_pressure(
            &s.network,
            &fl,
            s.volume.clone(),
            vec![0.0; n],
            &p,
            &vec![aq; n],
            vec![343.15; n],
        )
        .unwrap();
        let mut im = ImplicitSolver::new();
        let opt = ImplicitOptions::default();
        for k in 0..5 {
            let mut st = st0.clone();
            let t = Instant::now();
            let r = im.step(&s.network, &mut st, &fl, 1e-7, &opt).unwrap();
            println!(
                "aq {aq} call {k}: {:.3} ms {:?}",
                t.elapsed().as_secs_f64() * 1e3,
                r
            );
        }
        let t = Instant::now();
        let mut st = st0.clone();
        for _ in 0..100 {
            st.update_eos(&fl).unwrap();
        }
        println!(
            "  update_eos: {:.1} ns/VP",
            t.elapsed().as_secs_f64() * 1e9 / (100 * n) as f64
        );
    }
}
