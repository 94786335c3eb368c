//! The implicit step's linear solvers (sparse Cholesky, PCG with Jacobi, IC(0) or D-ILU) give the same
//! EOS-consistent state: the converged answer is decided by the exact EOS residual, so the
//! solvers may differ only within the EOS tolerance.

use flow::synthetic::reference_like;
use flow::{
    FlowError, FlowState, Fluids, ImplicitOptions, ImplicitReport, ImplicitSolver, LinearSolver,
    Preconditioner,
};

mod common;
use common::synthetic_state as state;

fn run(
    fl: &Fluids,
    s: &flow::synthetic::SyntheticNetwork,
    aq: f64,
    opt: &ImplicitOptions,
) -> FlowState {
    let mut st = state(fl, s, aq);
    let mut im = ImplicitSolver::new();
    for _ in 0..5 {
        im.step(&s.network, &mut st, fl, 1e-7, opt).unwrap();
    }
    st
}

/// `steps` implicit steps of `dt` from the test state with `opt`: the state and each step's
/// report.
fn run_reports(
    fl: &Fluids,
    s: &flow::synthetic::SyntheticNetwork,
    aq: f64,
    opt: &ImplicitOptions,
    steps: usize,
    dt: f64,
) -> (FlowState, Vec<ImplicitReport>) {
    let mut st = state(fl, s, aq);
    let mut im = ImplicitSolver::new();
    let reports = (0..steps)
        .map(|_| im.step(&s.network, &mut st, fl, dt, opt).unwrap())
        .collect();
    (st, reports)
}

/// `steps` implicit 1e-7 s steps from the test state with `opt`: the state and the PCG and EOS
/// iterations and patch Newton steps they took.
fn run_counted(
    fl: &Fluids,
    s: &flow::synthetic::SyntheticNetwork,
    aq: f64,
    opt: &ImplicitOptions,
    steps: usize,
) -> (FlowState, usize, usize, usize) {
    let (st, reports) = run_reports(fl, s, aq, opt, steps, 1e-7);
    let sum = |f: fn(&ImplicitReport) -> usize| reports.iter().map(f).sum::<usize>();
    (
        st,
        sum(|r| r.linear_iterations),
        sum(|r| r.iterations),
        sum(|r| r.patch_steps),
    )
}

/// Two 20-step runs agree in every VP's pressure within 20 steps × 2 EOS tolerances (each
/// accepted state is within one tolerance of its own iteration's answer).
fn assert_agree_over_20_steps(a: &FlowState, b: &FlowState, what: &str) {
    for i in 0..a.n_vp() {
        let tol = 40.0 * (10.0 + 1e-5 * b.pressure[i]);
        assert!(
            (a.pressure[i] - b.pressure[i]).abs() <= tol,
            "{what} VP {i}: {} vs {}",
            a.pressure[i],
            b.pressure[i]
        );
    }
}

/// Mass after a run from the test state equals the initial mass plus the injected mass, per
/// phase, to 1e-12 relative (the fluxes are antisymmetric whatever the iterate).
fn assert_mass_exact(fl: &Fluids, s: &flow::synthetic::SyntheticNetwork, aq: f64, st: &FlowState) {
    let (mq0, mp0) = state(fl, s, aq).total_mass();
    let (mq, mp) = st.total_mass();
    assert!((mq - mq0 - st.injected_q).abs() <= 1e-12 * mq);
    assert!((mp - mp0 - st.injected_p).abs() <= 1e-12 * mp.max(mp0).max(1e-30));
}

/// Five 1e-7 s steps on a 400-VP network with injection: PCG (both preconditioners) and
/// Cholesky agree in pressure to twice the EOS tolerance `abs_tol + rel_tol·P` (each accepted
/// state is within one tolerance of the exact backward-Euler solution of its own iteration),
/// and every run conserves mass to round-off (1e-12 relative).
#[test]
fn pcg_and_cholesky_agree_within_the_eos_tolerance() {
    let fl = Fluids::table1();
    let s = reference_like(20, 20, 3);
    for aq in [1.0, 0.6] {
        let chol = ImplicitOptions {
            linear_solver: LinearSolver::Cholesky,
            ..Default::default()
        };
        let reference = run(&fl, &s, aq, &chol);
        for pc in [
            Preconditioner::Jacobi,
            Preconditioner::Ic0,
            Preconditioner::Dilu,
        ] {
            let opt = ImplicitOptions {
                linear_solver: LinearSolver::Pcg,
                preconditioner: pc,
                ..Default::default()
            };
            let st = run(&fl, &s, aq, &opt);
            let dmax = st
                .pressure
                .iter()
                .zip(&reference.pressure)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            println!("aq {aq} {pc:?}: max |P_pcg - P_cholesky| = {dmax:.3e} Pa after 5 steps");
            for i in 0..st.n_vp() {
                // Tolerances accumulate over 5 steps through the masses: allow 5 × 2 tolerances.
                let tol = 10.0 * (opt.abs_tol + opt.rel_tol * reference.pressure[i]);
                assert!(
                    (st.pressure[i] - reference.pressure[i]).abs() <= tol,
                    "aq {aq} {pc:?} VP {i}: {} vs {}",
                    st.pressure[i],
                    reference.pressure[i]
                );
            }
            let (mq0, mp0) = state(&fl, &s, aq).total_mass();
            let (mq, mp) = st.total_mass();
            assert!((mq - mq0 - st.injected_q).abs() <= 1e-12 * mq);
            assert!((mp - mp0 - st.injected_p).abs() <= 1e-12 * mp0.max(1e-30));
        }
    }
}

/// PCG needs no numeric factorisation and reports its iterations.
#[test]
fn pcg_reports_iterations_and_no_factorisation() {
    let fl = Fluids::table1();
    let s = reference_like(20, 20, 3);
    let mut st = state(&fl, &s, 1.0);
    let r = ImplicitSolver::new()
        .step(&s.network, &mut st, &fl, 1e-7, &ImplicitOptions::default())
        .unwrap();
    assert_eq!(r.factorizations, 0);
    assert!(r.linear_iterations > 0);
    assert_eq!(r.linear_unconverged, 0);
}

/// Same input → bit-identical result (all PCG loops run in a fixed order).
#[test]
fn pcg_is_deterministic() {
    let fl = Fluids::table1();
    let s = reference_like(20, 20, 3);
    let opt = ImplicitOptions::default();
    assert_eq!(run(&fl, &s, 0.6, &opt), run(&fl, &s, 0.6, &opt));
}

/// A PCG tolerance outside (0, 1), or a PCG floor outside [0, 1), is an error naming the field.
#[test]
fn bad_pcg_tolerance_is_an_error() {
    let fl = Fluids::table1();
    let s = reference_like(4, 4, 3);
    let rel = [0.0, 1.0, f64::NAN, -1e-3].map(|bad| ImplicitOptions {
        pcg_rel_tol: bad,
        ..Default::default()
    });
    let floor = [-0.1, 1.0, f64::NAN].map(|bad| ImplicitOptions {
        pcg_floor: bad,
        ..Default::default()
    });
    let cases = rel.iter().map(|o| (o, "pcg_rel_tol"));
    for (opt, field) in cases.chain(floor.iter().map(|o| (o, "implicit.pcg_floor"))) {
        let mut st = state(&fl, &s, 1.0);
        let e = ImplicitSolver::new()
            .step(&s.network, &mut st, &fl, 1e-7, opt)
            .unwrap_err();
        assert!(matches!(e, FlowError::InvalidInput { .. }), "{e}");
        assert!(e.to_string().contains(field), "{e}");
    }
}

/// The implicit EOS pass runs over VPs with rayon: three 1e-7 s steps with injection on a
/// 3 600-VP network (15 rayon chunks of 256) give bit-identical states and reports with 1, 2 and 3
/// threads, for a liquid and a two-phase fill.
#[test]
fn implicit_is_bit_identical_across_thread_counts() {
    let fl = Fluids::table1();
    let s = reference_like(60, 60, 3);
    for aq in [1.0, 0.6] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut st = state(&fl, &s, aq);
                let mut im = ImplicitSolver::new();
                let opt = ImplicitOptions::default();
                let reps: Vec<_> = (0..3)
                    .map(|_| im.step(&s.network, &mut st, &fl, 1e-7, &opt).unwrap())
                    .collect();
                (st, reps)
            })
        };
        let (s1, r1) = run(1);
        for threads in [2, 3] {
            let (sk, rk) = run(threads);
            assert_eq!(r1, rk, "aq {aq}: reports with {threads} threads");
            assert!(s1 == sk, "aq {aq}: state with {threads} threads differs");
        }
    }
}

/// `pcg_warm_start` (the default): from the second step on, the first PCG solve starts from the
/// previous step's first increment. On 20 steps of 1e-7 s with injection into the 400-VP
/// network (liquid and two-phase) it takes fewer PCG iterations than the cold start and lands
/// on the same state within the accumulated EOS tolerance, with mass exact; a state cloned
/// mid-run (what a checkpoint stores) continues bit for bit.
///
/// The iteration counts are compared with the natural-order D-ILU: with `TreeDilu` a solve's
/// count also depends on whether it switches order at its 4th iteration, which a better guess
/// can tip either way (cold 144, warm 147 here), so it would not measure the guess.
#[test]
fn warm_started_pcg_saves_iterations_and_agrees() {
    let fl = Fluids::table1();
    let s = reference_like(20, 20, 3);
    for aq in [1.0, 0.6] {
        let run = |warm: bool, steps: usize| {
            let opt = ImplicitOptions {
                pcg_warm_start: warm,
                preconditioner: Preconditioner::Dilu,
                ..Default::default()
            };
            let (st, pcg, _, _) = run_counted(&fl, &s, aq, &opt, steps);
            (st, pcg)
        };
        let (cold, its_cold) = run(false, 20);
        let (warm, its_warm) = run(true, 20);
        println!("aq {aq}: PCG iterations over 20 steps, cold {its_cold}, warm {its_warm}");
        assert!(its_warm < its_cold, "{its_warm} vs {its_cold}");
        assert_agree_over_20_steps(&warm, &cold, &format!("aq {aq}, warm vs cold:"));
        let (mq0, _) = state(&fl, &s, aq).total_mass();
        let (mq, _) = warm.total_mass();
        assert!((mq - mq0 - warm.injected_q).abs() <= 1e-12 * mq);
        // A clone of the state after 10 steps continues with a fresh solver to the same bits:
        // the guess lives in the state, not in the solver.
        let opt = ImplicitOptions {
            preconditioner: Preconditioner::Dilu,
            ..Default::default()
        };
        let (mut mid, _) = run(true, 10);
        let mut resumed = mid.clone();
        let (mut a, mut b) = (ImplicitSolver::new(), ImplicitSolver::new());
        for _ in 0..10 {
            a.step(&s.network, &mut mid, &fl, 1e-7, &opt).unwrap();
            b.step(&s.network, &mut resumed, &fl, 1e-7, &opt).unwrap();
        }
        assert_eq!(mid.pressure, warm.pressure);
        assert_eq!(resumed.pressure, warm.pressure);
        // The same with the default `TreeDilu`, whose solver keeps its tree order between
        // steps: the solver that ran the first 10 steps and a fresh one on the clone agree.
        let opt = ImplicitOptions::default();
        let mut first = ImplicitSolver::new();
        let mut st = state(&fl, &s, aq);
        let mut tree_pcg = 0;
        for _ in 0..10 {
            tree_pcg += first
                .step(&s.network, &mut st, &fl, 1e-7, &opt)
                .unwrap()
                .linear_iterations;
        }
        let mut resumed = st.clone();
        let mut fresh = ImplicitSolver::new();
        for _ in 0..10 {
            first.step(&s.network, &mut st, &fl, 1e-7, &opt).unwrap();
            fresh
                .step(&s.network, &mut resumed, &fl, 1e-7, &opt)
                .unwrap();
        }
        assert!(tree_pcg > 0);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&st.pressure),
            bits(&resumed.pressure),
            "aq {aq}: TreeDilu resume"
        );
    }
}

/// `pcg_floor` (default 0.1 of each VP's EOS tolerance): the Newton corrections after the first
/// solve are solved only until their error in the next EOS residual is a tenth of what the
/// acceptance test allows, not to `pcg_rel_tol` of their own small right-hand side. On 20
/// steps of 1e-7 s with injection into the 400-VP network (liquid and two-phase) it takes
/// no more PCG iterations than without a floor (`pcg_floor = 0`) in either case and fewer in
/// all (liquid 218 → 147; two-phase 59 → 57 before session 21's phase factors, 60 → 60 with
/// them: its corrections there are solved in a few iterations anyway), no more EOS
/// iterations than one extra per step, lands on the same state within the accumulated EOS
/// tolerance (each accepted state is within one tolerance of its step's answer), and mass
/// stays exact.
#[test]
fn pcg_floor_saves_iterations_and_agrees() {
    let fl = Fluids::table1();
    let s = reference_like(20, 20, 3);
    let (mut all_tight, mut all_floor) = (0, 0);
    for aq in [1.0, 0.6] {
        let run = |floor: f64| {
            let opt = ImplicitOptions {
                pcg_floor: floor,
                ..Default::default()
            };
            run_counted(&fl, &s, aq, &opt, 20)
        };
        let (tight, pcg_tight, eos_tight, _) = run(0.0);
        let (floored, pcg_floor, eos_floor, _) = run(ImplicitOptions::default().pcg_floor);
        println!(
            "aq {aq}: over 20 steps, no floor PCG {pcg_tight} / EOS {eos_tight}, \
             floor PCG {pcg_floor} / EOS {eos_floor}"
        );
        assert!(pcg_floor <= pcg_tight, "{pcg_floor} vs {pcg_tight}");
        assert!(eos_floor <= eos_tight + 20, "{eos_floor} vs {eos_tight}");
        assert_agree_over_20_steps(&floored, &tight, &format!("aq {aq}, floor vs none:"));
        assert_mass_exact(&fl, &s, aq, &floored);
        all_tight += pcg_tight;
        all_floor += pcg_floor;
    }
    assert!(all_floor < all_tight, "{all_floor} vs {all_tight}");
}

/// Patch Newton steps (the endgame correction on the few VPs left beyond tolerance, with an EOS
/// pass only around them) replace global PCG solves and full passes: over 20 steps on the
/// 400-VP network they are taken, the PCG iterations do not grow, the pressures agree with the
/// global-only iteration within the accumulated EOS tolerance, and mass stays exact (1e-12
/// relative: the fluxes are antisymmetric whatever the iterate).
#[test]
fn patch_newton_replaces_global_solves_and_agrees() {
    let fl = Fluids::table1();
    let s = reference_like(20, 20, 3);
    let mut taken = 0;
    for aq in [1.0, 0.6] {
        let run = |max: usize| {
            let opt = ImplicitOptions {
                patch_newton_max: max,
                ..Default::default()
            };
            run_counted(&fl, &s, aq, &opt, 20)
        };
        let (global, pcg_global, eos_global, none) = run(0);
        let (patched, pcg_patch, eos_patch, steps) =
            run(ImplicitOptions::default().patch_newton_max);
        println!(
            "aq {aq}: over 20 steps, global only PCG {pcg_global} / EOS {eos_global}, \
             with patches PCG {pcg_patch} / EOS {eos_patch} / patch steps {steps}"
        );
        assert_eq!(none, 0, "patch_newton_max = 0 disables them");
        taken += steps;
        assert!(pcg_patch <= pcg_global, "{pcg_patch} vs {pcg_global}");
        assert_agree_over_20_steps(&patched, &global, &format!("aq {aq}, patch vs global:"));
        assert_mass_exact(&fl, &s, aq, &patched);
    }
    assert!(taken > 0, "no patch step was taken");
}

/// The step's first global solve counts for the patch rule (session 14): on the 400-VP network
/// at the coupled runs' 1e-8 s step, the first solve leaves a few VPs beyond tolerance, and a
/// step is accepted at its second EOS pass after one patch step. Before, a patch step needed a
/// global Newton correction first, so a patched step took at least three passes and every
/// step here took a second global solve. The patched run takes fewer PCG iterations than the
/// global-only one (`patch_newton_max = 0`), agrees with it within 20 steps × 2 EOS
/// tolerances, and conserves mass to 1e-12.
#[test]
fn first_solve_hands_its_last_vps_to_a_patch_step() {
    let fl = Fluids::table1();
    let s = reference_like(20, 20, 3);
    for aq in [1.0, 0.6] {
        let run = |max: usize| {
            let opt = ImplicitOptions {
                patch_newton_max: max,
                ..Default::default()
            };
            let (st, reports) = run_reports(&fl, &s, aq, &opt, 20, 1e-8);
            let pcg: usize = reports.iter().map(|r| r.linear_iterations).sum();
            let second_pass_patched = reports
                .iter()
                .filter(|r| r.iterations == 2 && r.patch_steps == 1)
                .count();
            (st, pcg, second_pass_patched)
        };
        let (global, pcg_global, none) = run(0);
        let (patched, pcg_patch, taken) = run(ImplicitOptions::default().patch_newton_max);
        println!(
            "aq {aq}: 20 steps of 1e-8 s: PCG {pcg_global} global only, {pcg_patch} with \
             patches; {taken} steps accepted at the second pass after one patch step"
        );
        assert_eq!(none, 0, "patch_newton_max = 0 disables them");
        assert!(
            taken >= 10,
            "aq {aq}: only {taken} of 20 steps patched after the first solve"
        );
        assert!(pcg_patch < pcg_global, "{pcg_patch} vs {pcg_global}");
        assert_agree_over_20_steps(&patched, &global, &format!("aq {aq}, 1e-8 s:"));
        assert_mass_exact(&fl, &s, aq, &patched);
    }
}
