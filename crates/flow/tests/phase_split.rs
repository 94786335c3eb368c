//! The phase split of Eq. 29 over a grid of states, including masses down to 1e-30 kg.

use flow::{phase_split, Branch, EdgeState, Fluids};

const V: f64 = 1.7e-11; // a typical VP of the reference specimen [m³]

/// Pressure equality after the split: |P_q − P_p| ≤ 1e-8·P + 1e-5 Pa. The solver stops at
/// 1e-9·P + 1e-6 Pa; the looser check leaves room for recomputing P from the stored densities.
fn check_equal_pressures(fl: &Fluids, t: f64, s: &flow::PhaseSplit) {
    if s.rho_q > 0.0
        && s.rho_p > 0.0
        && matches!(s.edge, EdgeState::Normal | EdgeState::MetastableLiquid)
    {
        let pq = fl.liquid.pressure(s.rho_q, t);
        let pp = fl.gas.pressure(s.rho_p, t);
        assert!(
            (pq - pp).abs() <= 1e-8 * pq.abs().max(pp.abs()) + 1e-5,
            "P_q {pq} P_p {pp} at T {t}: {s:?}"
        );
    }
}

fn sane(s: &flow::PhaseSplit) {
    for x in [
        s.pressure,
        s.alpha_q,
        s.alpha_p,
        s.rho_q,
        s.rho_p,
        s.bulk_modulus,
        s.dp_dm_q,
        s.dp_dm_p,
    ] {
        assert!(x.is_finite(), "{s:?}");
    }
    assert!(
        (0.0..=1.0).contains(&s.alpha_q) && (0.0..=1.0).contains(&s.alpha_p),
        "{s:?}"
    );
    assert!((s.alpha_q + s.alpha_p - 1.0).abs() <= 1e-12, "{s:?}");
    assert!(s.pressure >= 0.0 && s.bulk_modulus >= 0.0);
}

#[test]
fn grid_of_states_recovers_pressure() {
    let fl = Fluids::table1();
    let mut n = 0;
    for ia in 0..=20 {
        let aq = ia as f64 / 20.0;
        for it in 0..=10 {
            let t = 250.0 + 25.0 * it as f64;
            for &p in &[0.1e6, 0.5e6, 2e6, 15e6, 50e6, 90e6, 200e6] {
                let rq = fl.liquid.density(p, t, Branch::Liquid).unwrap();
                let rp = fl.gas.density(p, t, Branch::Gas).unwrap();
                let (mq, mp) = (aq * V * rq, (1.0 - aq) * V * rp);
                for guess in [(aq, 1.0 - aq), (0.5, 0.5), (1.0, 0.0), (0.0, 1.0)] {
                    let s = phase_split(&fl, mq, mp, V, t, guess).unwrap();
                    sane(&s);
                    check_equal_pressures(&fl, t, &s);
                    // Built at pressure p: the split must return it. 1e-8 relative: the split
                    // converges to 1e-9 relative, the density solve far below.
                    if !matches!(s.edge, EdgeState::Cavitating) {
                        assert!(
                            (s.pressure - p).abs() <= 1e-8 * p,
                            "aq {aq} T {t} p {p}: {s:?}"
                        );
                        assert!((s.alpha_q - aq).abs() <= 1e-8, "aq {aq} T {t} p {p}: {s:?}");
                    }
                    n += 1;
                }
            }
        }
    }
    assert_eq!(n, 21 * 11 * 7 * 4);
}

/// Masses down to 1e-30 kg in either phase or both: finite, bracketed, equal pressures.
#[test]
fn tiny_masses_never_nan() {
    let fl = Fluids::table1();
    let tiny = [1e-30, 1e-25, 1e-20, 1e-15, 1e-12];
    for it in 0..=10 {
        let t = 250.0 + 25.0 * it as f64;
        for &p in &[0.1e6, 15e6, 200e6] {
            let rq = fl.liquid.density(p, t, Branch::Liquid).unwrap();
            let rp = fl.gas.density(p, t, Branch::Gas).unwrap();
            for &m in &tiny {
                // tiny gas in a liquid-filled VP: pressure stays the liquid's
                let s = phase_split(&fl, V * rq, m, V, t, (1.0, 0.0)).unwrap();
                sane(&s);
                check_equal_pressures(&fl, t, &s);
                // The bubble compresses the liquid by ΔP ≈ K·α_p (linear while that is small); allow
                // twice that.
                assert!(
                    s.bulk_modulus * s.alpha_p > 0.01 * p
                        || (s.pressure - p).abs() <= 1e-6 * p + 2.0 * s.bulk_modulus * s.alpha_p,
                    "gas {m} T {t} P {p}: {s:?}"
                );
                assert!(s.alpha_p > 0.0 && s.alpha_p < 1e-2, "{s:?}");
                // tiny liquid in a gas-filled VP
                let s = phase_split(&fl, m, V * rp, V, t, (0.0, 1.0)).unwrap();
                sane(&s);
                check_equal_pressures(&fl, t, &s);
                assert!(
                    s.bulk_modulus * s.alpha_q > 0.01 * p
                        || (s.pressure - p).abs() <= 1e-6 * p + 2.0 * s.bulk_modulus * s.alpha_q,
                    "liquid {m} T {t} P {p}: {s:?}"
                );
                // both tiny: near-empty, a near-vacuum
                let s = phase_split(&fl, m, m, V, t, (0.5, 0.5)).unwrap();
                sane(&s);
                check_equal_pressures(&fl, t, &s);
                // near-vacuum: the gas is ideal, P ≈ m·R·T/(W·V) (within 1 %).
                let ideal = m * flow::R_GAS * t / (fl.gas.molar_mass * V);
                assert!(
                    (s.pressure - ideal).abs() <= 0.01 * ideal,
                    "{s:?} vs {ideal}"
                );
                // single phase tiny
                let s = phase_split(&fl, 0.0, m, V, t, (0.5, 0.5)).unwrap();
                sane(&s);
                let s = phase_split(&fl, m, 0.0, V, t, (0.5, 0.5)).unwrap();
                sane(&s);
                assert_eq!(s.edge, EdgeState::Cavitating);
            }
        }
    }
}

/// Monotone: adding liquid at fixed gas and volume raises the pressure.
#[test]
fn pressure_monotone_in_mass() {
    let fl = Fluids::table1();
    let t = 343.15;
    let rp = fl.gas.density(15e6, t, Branch::Gas).unwrap();
    let mp = 0.4 * V * rp;
    let mut last = -1.0;
    for k in 0..200 {
        let mq = V * 1000.0 * (0.3 + 0.0035 * k as f64);
        let s = phase_split(&fl, mq, mp, V, t, (0.6, 0.4)).unwrap();
        assert!(s.pressure > last, "{k}: {s:?}");
        last = s.pressure;
    }
}

/// Edge states: expanded liquid cavitates at the vapour pressure; empty VP is a vacuum;
/// overfilled VP and negative mass are errors, not NaN.
#[test]
fn edge_states() {
    let fl = Fluids::table1();
    let t = 400.0;
    let sat = fl.liquid.saturation(t).unwrap();
    let s = phase_split(&fl, 0.5 * V * sat.1, 0.0, V, t, (1.0, 0.0)).unwrap();
    assert_eq!(s.edge, EdgeState::Cavitating);
    assert!((s.pressure - sat.0).abs() < 1e-4 * sat.0);
    let s = phase_split(&fl, 0.0, 0.0, V, t, (1.0, 0.0)).unwrap();
    assert_eq!(s.edge, EdgeState::Empty);
    assert_eq!(s.pressure, 0.0);
    assert!(phase_split(&fl, 1.2e3 * V, 0.0, V, t, (1.0, 0.0)).is_err());
    assert!(phase_split(&fl, -1.0, 0.0, V, t, (1.0, 0.0)).is_err());
    assert!(phase_split(&fl, 1e-9, f64::NAN, V, t, (1.0, 0.0)).is_err());
    // Supercritical liquid is counted
    let s = phase_split(&fl, 300.0 * V, 0.0, V, 700.0, (1.0, 0.0)).unwrap();
    assert_eq!(s.edge, EdgeState::Supercritical);
    // A two-phase VP at low pressure and high T has its liquid below the vapour pressure.
    let rp = fl.gas.density(0.1e6, 450.0, Branch::Gas).unwrap();
    let s = phase_split(&fl, 0.5 * V * 890.0, 0.5 * V * rp, V, 450.0, (0.5, 0.5)).unwrap();
    assert_eq!(s.edge, EdgeState::MetastableLiquid);
    // Near-critical (620 K, liquid spinodal pressure > 0): a dilated liquid next to a little
    // low-pressure gas cannot reach the gas pressure on its stable branch: clamped at the
    // spinodal, finite, counted.
    let (rs, ps) = fl.liquid.liquid_spinodal(620.0).unwrap();
    assert!(ps > 0.0);
    let s = phase_split(&fl, 0.5 * V * 0.8 * rs, 1e-3 * V, V, 620.0, (0.5, 0.5)).unwrap();
    sane(&s);
    assert_eq!(s.edge, EdgeState::SpinodalClamp, "{s:?}");
    assert!((s.rho_q - rs).abs() < 1e-3 * rs);
}

/// A state the EOS cannot hold is an error naming the VP and the state, never a NaN.
#[test]
fn overfilled_vp_error_names_it() {
    use flow::{Channels, FlowState, Links, Network};
    let fl = Fluids::table1();
    let net = Network::new(
        3,
        2.6e-3,
        Channels {
            vp_a: vec![0, 1],
            vp_b: vec![1, 2],
            length: vec![1e-4; 2],
            aperture: vec![1e-7; 2],
        },
        vec![],
        Links::default(),
    )
    .unwrap();
    let e = FlowState::from_masses(
        &net,
        &fl,
        vec![V; 3],
        vec![0.0; 3],
        vec![1e3 * V, 1e3 * V, 1.3e3 * V],
        vec![0.0; 3],
        vec![300.0; 3],
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("VP 2") && msg.contains("overfilled"), "{msg}");
    let e = FlowState::from_masses(
        &net,
        &fl,
        vec![V; 3],
        vec![0.0; 3],
        vec![1e3 * V; 3],
        vec![-1.0, 0.0, 0.0],
        vec![300.0; 3],
    )
    .unwrap_err();
    assert!(e.to_string().contains("m_p[0]"), "{e}");
}
