//! Channel flow: the two-layer closed form against a numerical integration of the velocity
//! profile, and its single-phase limits.

use flow::{layer_conductances, poiseuille_flow, two_layer};

/// Finite-volume solution of d/dy(μ du/dy) = −G on [0, h] with u = 0 at both walls, liquid
/// below y = h_q, gas above; returns (Q_q, Q_p, τ at y = 0, τ at y = h) per unit depth.
fn numerical_profile(
    h: f64,
    hq: f64,
    mu_q: f64,
    mu_p: f64,
    g: f64,
    n: usize,
) -> (f64, f64, f64, f64) {
    let dy = h / n as f64;
    let mu: Vec<f64> = (0..n)
        .map(|k| {
            if (k as f64 + 0.5) * dy < hq {
                mu_q
            } else {
                mu_p
            }
        })
        .collect();
    // Face viscosities (harmonic mean between cells; walls use the cell value at half spacing).
    let mut a = vec![0.0; n];
    let mut b = vec![0.0; n];
    let mut c = vec![0.0; n];
    let rhs = vec![g * dy * dy; n];
    for k in 0..n {
        let mw = if k == 0 {
            2.0 * mu[0]
        } else {
            2.0 * mu[k] * mu[k - 1] / (mu[k] + mu[k - 1])
        };
        let me = if k == n - 1 {
            2.0 * mu[n - 1]
        } else {
            2.0 * mu[k] * mu[k + 1] / (mu[k] + mu[k + 1])
        };
        a[k] = -mw;
        c[k] = -me;
        b[k] = mw + me;
    }
    // Thomas algorithm.
    let mut cp = vec![0.0; n];
    let mut dp = vec![0.0; n];
    cp[0] = c[0] / b[0];
    dp[0] = rhs[0] / b[0];
    for k in 1..n {
        let m = b[k] - a[k] * cp[k - 1];
        cp[k] = c[k] / m;
        dp[k] = (rhs[k] - a[k] * dp[k - 1]) / m;
    }
    let mut u = vec![0.0; n];
    u[n - 1] = dp[n - 1];
    for k in (0..n - 1).rev() {
        u[k] = dp[k] - cp[k] * u[k + 1];
    }
    let (mut qq, mut qp) = (0.0, 0.0);
    for k in 0..n {
        if (k as f64 + 0.5) * dy < hq {
            qq += u[k] * dy;
        } else {
            qp += u[k] * dy;
        }
    }
    (
        qq,
        qp,
        2.0 * mu[0] * u[0] / dy,
        2.0 * mu[n - 1] * u[n - 1] / dy,
    )
}

/// The closed form matches the numerical profile. The finite-volume scheme is second order with
/// the interface on a face, and the cell-midpoint flow sum is exact for the parabola up to
/// O(dy²): with 20 000 cells the relative error is ~1e-8, so 1e-6 is a safe bound; the wall
/// stress from the first cell is first order in dy, so 1e-3.
#[test]
fn two_layer_matches_numerical_profile() {
    let h = 6.4e-7;
    let (mu_q, mu_p) = (4.06e-4, 2.0507e-5);
    let g = 1e12; // 80 MPa over 80 µm
    for &aq in &[0.1, 0.25, 0.5, 0.8, 0.95] {
        let n = 20_000;
        let hq = aq * h;
        let f = two_layer(h, 1.0, 1.0, aq, 1.0 - aq, mu_q, mu_p, g);
        let (qq, qp, tq, tp) = numerical_profile(h, hq, mu_q, mu_p, g, n);
        assert!(
            (f.q_liquid - qq).abs() <= 1e-6 * qq.abs(),
            "aq {aq}: Q_q {} vs {qq}",
            f.q_liquid
        );
        assert!(
            (f.q_gas - qp).abs() <= 1e-6 * qp.abs(),
            "aq {aq}: Q_p {} vs {qp}",
            f.q_gas
        );
        assert!(
            (f.tau_wall_liquid - tq).abs() <= 1e-3 * tq.abs(),
            "aq {aq}: tau_q {} vs {tq}",
            f.tau_wall_liquid
        );
        assert!(
            (f.tau_wall_gas - tp).abs() <= 1e-3 * tp.abs(),
            "aq {aq}: tau_p {} vs {tp}",
            f.tau_wall_gas
        );
        // Force balance on the slab: τ_q + τ_p = G·h (exact in the closed form).
        assert!((f.tau_wall_liquid + f.tau_wall_gas - g * h).abs() <= 1e-12 * g * h);
    }
}

/// Limits: one layer vanishing or equal viscosities give Eq. 10 (to round-off, 1e-14).
#[test]
fn two_layer_reduces_to_poiseuille() {
    let (h, l, t, dp) = (5e-7, 1e-4, 2.6e-3, 1e7);
    let q10 = |mu: f64| poiseuille_flow(h, l, t, mu, dp);
    let f = two_layer(h, l, t, 1.0, 0.0, 4e-4, 2e-5, dp);
    assert!((f.q_liquid - q10(4e-4)).abs() <= 1e-14 * q10(4e-4) && f.q_gas == 0.0);
    let f = two_layer(h, l, t, 0.0, 1.0, 4e-4, 2e-5, dp);
    assert!((f.q_gas - q10(2e-5)).abs() <= 1e-14 * q10(2e-5) && f.q_liquid == 0.0);
    for aq in [0.1, 0.3, 0.7] {
        let f = two_layer(h, l, t, aq, 1.0 - aq, 1e-3, 1e-3, dp);
        assert!((f.q_liquid + f.q_gas - q10(1e-3)).abs() <= 1e-14 * q10(1e-3));
    }
    // Closed channel.
    assert_eq!(layer_conductances(0.0, 0.5, 0.5, 1e-3, 1e-5), (0.0, 0.0));
}

/// Reynolds number per channel from the state: for a single liquid, Re = 2ρ|Q|/(μt) with Q from
/// Eq. 10 (exact formula, 1e-12 relative), and wall stresses equal G·h/2.
#[test]
fn channel_diagnostics_single_phase() {
    use flow::{channel_diagnostics, Channels, FlowState, Fluids, Links, Network};
    let fl = Fluids::table1();
    let ch = Channels {
        vp_a: vec![0],
        vp_b: vec![1],
        length: vec![1e-4],
        aperture: vec![5e-7],
    };
    let net = Network::new(2, 2.6e-3, ch, vec![], Links::default()).unwrap();
    let st = FlowState::from_pressure(
        &net,
        &fl,
        vec![1e-11; 2],
        vec![0.0; 2],
        &[20e6, 15e6],
        &[1.0, 1.0],
        vec![300.0; 2],
    )
    .unwrap();
    let d = channel_diagnostics(&net, &st, &fl);
    let q = poiseuille_flow(5e-7, 1e-4, 2.6e-3, fl.mu_q, st.pressure[0] - st.pressure[1]);
    let re = 2.0 * st.rho_q[0] * q / (fl.mu_q * 2.6e-3);
    assert!((d.reynolds[0] - re).abs() <= 1e-12 * re);
    let g = (st.pressure[0] - st.pressure[1]) / 1e-4;
    assert!((d.tau_wall_liquid[0] - 0.5 * g * 5e-7).abs() <= 1e-12 * g * 5e-7);
    assert_eq!(d.max_reynolds.1, 0);
}
