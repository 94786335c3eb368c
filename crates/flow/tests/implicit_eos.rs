//! The implicit step's accepted state is EOS-consistent: every VP's pressure, phase fractions
//! and densities are the phase split (Eq. 29) of its own masses, volume and temperature. The
//! EOS pass splits through the explicit sub-step's fast paths (one Newton step from the
//! predicted phase volumes, accepted only within the split's own tolerance), so this holds to
//! that tolerance against the general bracketed solver, not just to the implicit EOS bound.

use flow::phase_split::{SPLIT_ABS_TOL, SPLIT_REL_TOL};
use flow::synthetic::reference_like;
use flow::{phase_split, Fluids, ImplicitOptions, ImplicitSolver};

/// Two 1e-7 s steps and one 1e-8 s step from the benchmark's injection transient
/// (`reference_like(40, 40, 1)`, 1 600 VPs, 90 MPa injection, a rippled 15–16 MPa ramp), at a
/// liquid fraction of 0.6 (two phases everywhere: the two-phase fast path) and 1 (liquid only:
/// the liquid fast path). After each step every VP is split again from its masses by the
/// general solver, cold-started: pressures agree to twice the split tolerance
/// `SPLIT_REL_TOL·P + SPLIT_ABS_TOL` (each answer lies within one of the root), phase
/// fractions to 1e-6 relative (the root's volume error over the tolerance's pressure error
/// is the inverse stiffness, ≪ 1e-6 of the volume at these moduli).
#[test]
fn implicit_state_is_the_general_split_of_its_masses() {
    let fl = Fluids::table1();
    let s = reference_like(40, 40, 1);
    let opt = ImplicitOptions::default();
    for aq in [0.6, 1.0] {
        let mut st = s.ripple_state(&fl, aq).unwrap();
        let mut solver = ImplicitSolver::new();
        for dt in [1e-7, 1e-7, 1e-8] {
            solver.step(&s.network, &mut st, &fl, dt, &opt).unwrap();
            let mut two_phase = 0;
            for i in 0..s.network.n_vp() {
                let (mq, mp, v, t) = (st.m_q[i], st.m_p[i], st.volume[i], st.temperature[i]);
                let g = phase_split(&fl, mq, mp, v, t, (0.5, 0.5))
                    .unwrap_or_else(|e| panic!("VP {i}: general split failed: {e:?}"));
                let tol = SPLIT_REL_TOL * g.pressure.abs() + SPLIT_ABS_TOL;
                assert!(
                    (st.pressure[i] - g.pressure).abs() <= 2.0 * tol,
                    "aq {aq}, dt {dt}, VP {i}: P {} against the general split's {}",
                    st.pressure[i],
                    g.pressure
                );
                assert!(
                    (st.alpha_q[i] - g.alpha_q).abs() <= 1e-6 * g.alpha_q.max(1e-12),
                    "aq {aq}, dt {dt}, VP {i}: alpha_q {} against {}",
                    st.alpha_q[i],
                    g.alpha_q
                );
                if mq > 0.0 && mp > 0.0 {
                    two_phase += 1;
                }
            }
            // The case each liquid fraction is meant to exercise.
            if aq < 1.0 {
                assert_eq!(two_phase, s.network.n_vp(), "aq {aq}: all VPs two-phase");
            } else {
                assert_eq!(two_phase, 0, "aq 1: no gas");
            }
        }
    }
}
