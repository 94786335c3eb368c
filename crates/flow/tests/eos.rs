//! EOS tests: the paper's densities, derivatives against finite differences, saturation.

use flow::{Branch, Fluids, PengRobinson};

/// The paper's densities (spec §3.2) to ±0.1 kg/m³ (the paper prints one decimal).
#[test]
fn paper_densities_within_0_1() {
    let w = PengRobinson::water();
    let a = PengRobinson::air();
    for (t, p, want) in [
        (277.15, 90e6, 1036.3),
        (338.15, 15e6, 979.7),
        (408.15, 15e6, 910.3),
    ] {
        let r = w.density(p, t, Branch::Liquid).unwrap();
        assert!(
            (r - want).abs() <= 0.1,
            "water at {t} K, {p} Pa: {r} vs {want}"
        );
    }
    let r = a.density(90e6, 277.15, Branch::Gas).unwrap();
    assert!((r - 694.1).abs() <= 0.1, "air: {r}");
}

/// P(ρ(P)) = P: the density solve inverts the EOS (tolerance 1e-9 relative: Newton-polished roots).
#[test]
fn density_inverts_pressure() {
    let fl = Fluids::table1();
    for &t in &[250.0, 300.0, 400.0, 500.0] {
        for &p in &[0.1e6, 1e6, 15e6, 90e6, 200e6] {
            let rq = fl.liquid.density(p, t, Branch::Liquid).unwrap();
            assert!(
                (fl.liquid.pressure(rq, t) - p).abs() <= 1e-9 * p,
                "liquid {t} {p}"
            );
            let rp = fl.gas.density(p, t, Branch::Gas).unwrap();
            assert!(
                (fl.gas.pressure(rp, t) - p).abs() <= 1e-9 * p,
                "gas {t} {p}"
            );
            assert!(rq > 500.0 && rq < fl.liquid.max_density());
        }
    }
}

/// ∂P/∂ρ and ∂P/∂T against central differences. Step 1e-6 relative: truncation error ~1e-12,
/// round-off ~1e-16/1e-6 = 1e-10 relative on P, so 1e-6 relative agreement is a safe bound.
#[test]
fn derivatives_match_finite_differences() {
    let fl = Fluids::table1();
    for eos in [&fl.liquid, &fl.gas] {
        for &t in &[260.0, 340.0, 480.0] {
            for &p in &[0.5e6, 15e6, 90e6] {
                let branch = if std::ptr::eq(eos, &fl.liquid) {
                    Branch::Liquid
                } else {
                    Branch::Gas
                };
                let rho = eos.density(p, t, branch).unwrap();
                let dr = 1e-6 * rho;
                let fd = (eos.pressure(rho + dr, t) - eos.pressure(rho - dr, t)) / (2.0 * dr);
                let an = eos.dp_drho(rho, t);
                assert!(
                    (fd - an).abs() <= 1e-6 * an.abs() + 1e-3,
                    "dP/drho {t} {p}: {fd} vs {an}"
                );
                let dt = 1e-6 * t;
                let fdt = (eos.pressure(rho, t + dt) - eos.pressure(rho, t - dt)) / (2.0 * dt);
                let ant = eos.dp_dt(rho, t);
                assert!(
                    (fdt - ant).abs() <= 1e-6 * ant.abs() + 1e-2,
                    "dP/dT {t} {p}: {fdt} vs {ant}"
                );
            }
        }
    }
}

/// PR water near real water: vapour pressure at 373.15 K within 5 % of 0.101 MPa (PR with ω fits
/// vapour pressures well), equal fugacities reached, spinodal below saturation.
#[test]
fn saturation_curve_is_consistent() {
    let w = PengRobinson::water();
    let (p, rl, rv) = w.saturation(373.15).unwrap();
    assert!(
        (p - 0.101325e6).abs() < 0.05 * 0.101325e6,
        "P_sat(373.15) = {p}"
    );
    assert!(rl > 900.0 && rv < 1.0, "{rl} {rv}");
    // Both saturated densities reproduce P_sat (the Péneloux shift does not move the equilibrium).
    assert!((w.pressure(rl, 373.15) - p).abs() < 1e-6 * p + 1e-3);
    assert!((w.pressure(rv, 373.15) - p).abs() < 1e-6 * p + 1e-3);
    let (rs, ps) = w.liquid_spinodal(373.15).unwrap();
    assert!(rs < rl && ps < p);
    assert!(w.dp_drho(rs * 1.001, 373.15) > 0.0 && w.dp_drho(rs * 0.999, 373.15) < 0.0);
    // Table interpolation error below 1e-5 relative between grid points.
    let fl = Fluids::table1();
    for &t in &[251.3, 333.33, 407.77, 499.9] {
        let (p, rl, _) = w.saturation(t).unwrap();
        let s = fl.liquid_saturation.at(t).unwrap();
        assert!(
            (s.pressure - p).abs() < 1e-5 * p,
            "{t}: {} vs {p}",
            s.pressure
        );
        assert!((s.rho_liquid - rl).abs() < 1e-5 * rl);
    }
    assert!(w.saturation(700.0).is_none());
}

/// Air is supercritical over the whole range: a single root, K > 0 everywhere.
#[test]
fn gas_is_stable_over_range() {
    let a = PengRobinson::air();
    for t in [250.0, 300.0, 400.0, 500.0] {
        for k in 0..200 {
            let rho = 1e-3 + k as f64 * 6.0;
            assert!(a.dp_drho(rho, t) > 0.0);
        }
    }
}

/// Mathias–Copeman with c1 = n, c2 = c3 = 0 is standard PR (identical α below and above Tc);
/// non-zero c2 changes a(T) only below Tc.
#[test]
fn mathias_copeman_reduces_to_standard() {
    use flow::AlphaFunction;
    let w = PengRobinson::water();
    let n = 0.37464 + 1.54226 * 0.344 - 0.26992 * 0.344 * 0.344;
    let mc = PengRobinson::new(
        18.01528,
        647.096,
        22.064e6,
        0.344,
        0.0034,
        AlphaFunction::MathiasCopeman {
            c1: n,
            c2: 0.0,
            c3: 0.0,
        },
    )
    .unwrap();
    for t in [280.0, 400.0, 700.0] {
        let (a1, d1) = w.attraction(t);
        let (a2, d2) = mc.attraction(t);
        assert!((a1 - a2).abs() <= 1e-14 * a1 && (d1 - d2).abs() <= 1e-12 * d1.abs());
    }
    let mc2 = PengRobinson::new(
        18.01528,
        647.096,
        22.064e6,
        0.344,
        0.0034,
        AlphaFunction::MathiasCopeman {
            c1: n,
            c2: 0.3,
            c3: 0.0,
        },
    )
    .unwrap();
    assert!(mc2.attraction(400.0).0 > w.attraction(400.0).0);
    assert_eq!(mc2.attraction(700.0).0, w.attraction(700.0).0);
}

/// Bad EOS constants are named errors.
#[test]
fn bad_eos_input_is_named() {
    use flow::AlphaFunction;
    let e = PengRobinson::new(-1.0, 647.0, 22e6, 0.3, 0.0, AlphaFunction::Standard).unwrap_err();
    assert!(
        e.to_string().contains("eos.molar_mass") && e.to_string().contains("-1"),
        "{e}"
    );
    let e = PengRobinson::new(18.0, 647.0, 22e6, 0.3, 1.0, AlphaFunction::Standard).unwrap_err();
    assert!(e.to_string().contains("eos.volume_shift"), "{e}");
    assert!(
        Fluids::new(PengRobinson::water(), PengRobinson::air(), 0.0, 1e-5)
            .unwrap_err()
            .to_string()
            .contains("fluids.mu_q")
    );
    assert!(PengRobinson::water()
        .density(-1.0, 300.0, Branch::Liquid)
        .is_err());
}
