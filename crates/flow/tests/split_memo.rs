//! The per-VP phase-split memo (`FlowState::split_memo_stats`): a VP whose masses, volume and
//! temperature are bit-identical to those of its last split gets that split back, and that
//! split is a phase split of its inputs to the split tolerance.

use flow::phase_split::{SPLIT_ABS_TOL, SPLIT_REL_TOL};
use flow::synthetic::reference_like;
use flow::{phase_split, FlowState, Fluids, ImplicitOptions, ImplicitSolver};

mod common;
use common::synthetic_state as state;

/// `update_eos` with nothing changed reuses every VP's split (one hit each, no new miss) and
/// leaves the state bit-identical; a changed temperature or mass re-solves exactly that VP.
#[test]
fn update_eos_reuses_unchanged_splits() {
    let fl = Fluids::table1();
    let s = reference_like(20, 20, 3);
    let n = s.network.n_vp();
    for aq in [1.0, 0.6] {
        let mut st = state(&fl, &s, aq);
        let before = st.clone();
        let all = n as u64;
        let (h0, m0) = st.split_memo_stats();
        st.update_eos(&fl).unwrap();
        let (h1, m1) = st.split_memo_stats();
        assert_eq!((h1 - h0, m1 - m0), (all, 0), "aq {aq}");
        let bits = |s: &FlowState| -> Vec<u64> {
            s.pressure
                .iter()
                .chain(&s.alpha_q)
                .chain(&s.rho_q)
                .chain(&s.rho_p)
                .chain(&s.dp_dm_q)
                .chain(&s.dp_dm_p)
                .map(|x| x.to_bits())
                .collect()
        };
        assert_eq!(bits(&st), bits(&before), "aq {aq}: state changed");
        // Changed inputs: exactly those VPs miss.
        st.temperature[3] += 0.5;
        st.m_q[7] *= 1.0 + 1e-9;
        st.update_eos(&fl).unwrap();
        let (h2, m2) = st.split_memo_stats();
        assert_eq!((h2 - h1, m2 - m1), (all - 2, 2), "aq {aq}");
    }
}

/// After implicit steps with injection (each VP's memo holding the split of its accepted
/// state), every reused split agrees with a fresh `phase_split` of the same masses, volume and
/// temperature to twice the split tolerance `SPLIT_REL_TOL·P + SPLIT_ABS_TOL`: each solve stops
/// with `|P_q − P_p|` within the tolerance, and the gas pressure of such a point is within
/// `|P_q − P_p|` of the root (the two phase pressures move in opposite directions with the
/// liquid volume), so two solves differ by at most two tolerances.
#[test]
fn a_reused_split_is_a_split_of_its_inputs() {
    let fl = Fluids::table1();
    let s = reference_like(20, 20, 3);
    let n = s.network.n_vp();
    for aq in [1.0, 0.6] {
        let mut st = state(&fl, &s, aq);
        let mut im = ImplicitSolver::new();
        for _ in 0..3 {
            im.step(&s.network, &mut st, &fl, 1e-7, &ImplicitOptions::default())
                .unwrap();
        }
        let (h0, _) = st.split_memo_stats();
        st.update_eos(&fl).unwrap();
        let (h1, _) = st.split_memo_stats();
        assert_eq!(h1 - h0, n as u64, "aq {aq}: every accepted split is reused");
        for i in 0..n {
            let fresh = phase_split(
                &fl,
                st.m_q[i],
                st.m_p[i],
                st.volume[i],
                st.temperature[i],
                (1.0, 0.0),
            )
            .unwrap();
            let tol = 2.0 * (SPLIT_REL_TOL * fresh.pressure.abs() + SPLIT_ABS_TOL);
            assert!(
                (st.pressure[i] - fresh.pressure).abs() <= tol,
                "aq {aq}, VP {i}: reused {} vs fresh {} Pa",
                st.pressure[i],
                fresh.pressure
            );
            assert_eq!(st.edge[i], fresh.edge, "aq {aq}, VP {i}");
        }
    }
}

/// A clone carries the memo: the clone and the original continue bit-identically (what a
/// resumed run relies on; the state's `PartialEq` compares the stored splits too).
#[test]
fn a_clone_continues_bit_identically() {
    let fl = Fluids::table1();
    let s = reference_like(20, 20, 3);
    let mut a = state(&fl, &s, 0.6);
    let mut im = ImplicitSolver::new();
    let opt = ImplicitOptions::default();
    im.step(&s.network, &mut a, &fl, 1e-7, &opt).unwrap();
    let mut b = a.clone();
    assert!(a == b);
    let mut im_b = ImplicitSolver::new();
    for _ in 0..2 {
        im.step(&s.network, &mut a, &fl, 1e-7, &opt).unwrap();
        im_b.step(&s.network, &mut b, &fl, 1e-7, &opt).unwrap();
        a.update_eos(&fl).unwrap();
        b.update_eos(&fl).unwrap();
    }
    assert!(a == b, "clone diverged");
}
