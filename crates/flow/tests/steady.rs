//! Steady single-phase flow through series and parallel networks, the permeability of a
//! hand-built lattice, and input validation.

mod common;
use common::*;
use flow::{
    darcy_permeability, permeability_test, steady_single_phase, Channels, FlowError, Links,
    Network, Reservoir,
};

const MU: f64 = 4.06e-4;

fn c_of(h: f64, l: f64) -> f64 {
    h * h * h * T / (12.0 * MU * l)
}

/// Series: Q = ΔP / Σ 1/C_k through a chain with different apertures and lengths.
/// Tolerance 1e-10 relative: a direct sparse solve of a tridiagonal system.
#[test]
fn series_network_flux() {
    let n = 6;
    let mut ch = chain(n, 1e-4, 5e-7);
    ch.aperture = vec![3e-7, 5e-7, 2e-7, 8e-7, 4e-7];
    ch.length = vec![1e-4, 2e-4, 5e-5, 1e-4, 3e-4];
    let links = Links {
        vp: vec![0, (n - 1) as u32],
        reservoir: vec![0, 1],
        length: vec![5e-5, 7e-5],
        aperture: vec![6e-7, 6e-7],
    };
    let res = vec![liquid_reservoir(20e6, 300.0), liquid_reservoir(15e6, 300.0)];
    let net = Network::new(n, T, ch.clone(), res, links.clone()).unwrap();
    let s = steady_single_phase(&net, MU).unwrap();
    let mut r = 1.0 / c_of(6e-7, 5e-5) + 1.0 / c_of(6e-7, 7e-5);
    for k in 0..n - 1 {
        r += 1.0 / c_of(ch.aperture[k], ch.length[k]);
    }
    let q = 5e6 / r;
    for k in 0..n - 1 {
        assert!(
            (s.channel_flow[k] - q).abs() <= 1e-10 * q,
            "{k}: {} vs {q}",
            s.channel_flow[k]
        );
    }
    assert!((s.reservoir_outflow[0] - q).abs() <= 1e-10 * q);
    assert!((s.reservoir_outflow[1] + q).abs() <= 1e-10 * q);
}

/// Parallel: three channels (one duplicated VP pair) between two VPs: Q = ΔP / (1/C_l1 + 1/ΣC + 1/C_l2).
#[test]
fn parallel_network_flux() {
    let ch = Channels {
        vp_a: vec![0, 1, 0],
        vp_b: vec![1, 0, 1],
        length: vec![1e-4, 2e-4, 1e-4],
        aperture: vec![3e-7, 5e-7, 2e-7],
    };
    let links = Links {
        vp: vec![0, 1],
        reservoir: vec![0, 1],
        length: vec![5e-5, 5e-5],
        aperture: vec![6e-7, 6e-7],
    };
    let res = vec![liquid_reservoir(20e6, 300.0), liquid_reservoir(15e6, 300.0)];
    let net = Network::new(2, T, ch, res, links).unwrap();
    let s = steady_single_phase(&net, MU).unwrap();
    let cpar = c_of(3e-7, 1e-4) + c_of(5e-7, 2e-4) + c_of(2e-7, 1e-4);
    let q = 5e6 / (2.0 / c_of(6e-7, 5e-5) + 1.0 / cpar);
    assert!((s.reservoir_outflow[0] - q).abs() <= 1e-10 * q);
    let through = s.channel_flow[0] - s.channel_flow[1] + s.channel_flow[2];
    assert!((through - q).abs() <= 1e-10 * q);
    assert!(
        (s.channel_flow[1] / s.channel_flow[0] + c_of(5e-7, 2e-4) / c_of(3e-7, 1e-4)).abs() < 1e-10
    );
}

/// A lattice of vertical slits of aperture h at spacing a has κ = h³/(12·a) (Eq. 55 with
/// Q = n_x·C·ΔP/n_y, A = n_x·a·t, L = n_y·a). Horizontal channels carry no flow by symmetry, so
/// their (random) apertures must not matter. Disconnected VPs are reported, not solved.
#[test]
fn lattice_permeability_is_analytic() {
    let (nx, ny, a, h) = (12, 9, 1e-4, 4e-7);
    let mut ch = lattice(nx, ny, a, 0.0, h);
    // Pseudo-random horizontal apertures (deterministic LCG).
    let mut s = 12345u64;
    for k in 0..ch.aperture.len() {
        if ch.vp_b[k] == ch.vp_a[k] + 1 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ch.aperture[k] = 1e-7 + 5e-7 * ((s >> 11) as f64 / (1u64 << 53) as f64);
        }
    }
    // One extra, isolated VP (no channels): must be flagged, not break the solve.
    let net = Network::new(
        nx * ny + 1,
        T,
        ch,
        vec![liquid_reservoir(16e6, 300.0), liquid_reservoir(15e6, 300.0)],
        top_bottom_links(nx, ny, a, h),
    )
    .unwrap();
    let p = permeability_test(&net, MU, 0, 1, nx as f64 * a, ny as f64 * a).unwrap();
    let want = h * h * h / (12.0 * a);
    // 1e-9: direct solve; the symmetry makes the horizontal flows cancel only to round-off.
    assert!(
        (p.permeability - want).abs() <= 1e-9 * want,
        "{} vs {want}",
        p.permeability
    );
    assert!(p.imbalance < 1e-10);
    assert!(!p.steady.connected[nx * ny]);
    assert_eq!(p.steady.pressure[nx * ny], 0.0);
    assert!(darcy_permeability(1e-12, 1.0, MU, 1.0, 0.0).is_err());
}

/// Bad input names the field and value.
#[test]
fn bad_network_input_is_named() {
    let bad_len = Network::new(
        3,
        T,
        Channels {
            vp_a: vec![0],
            vp_b: vec![1],
            length: vec![1e-4],
            aperture: vec![],
        },
        vec![],
        Links::default(),
    );
    assert!(matches!(
        bad_len,
        Err(FlowError::LengthMismatch {
            field: "channels.aperture",
            ..
        })
    ));
    let e = Network::new(3, T, chain(3, -1e-4, 1e-7), vec![], Links::default()).unwrap_err();
    assert!(
        e.to_string().contains("channel[0].length") && e.to_string().contains("-0.0001"),
        "{e}"
    );
    let e = Network::new(
        2,
        T,
        Channels {
            vp_a: vec![0],
            vp_b: vec![5],
            length: vec![1e-4],
            aperture: vec![1e-7],
        },
        vec![],
        Links::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("channel[0].vp_b"), "{e}");
    let e = Network::new(2, 0.0, chain(2, 1e-4, 1e-7), vec![], Links::default()).unwrap_err();
    assert!(e.to_string().contains("network.thickness"), "{e}");
    let e = Network::new(
        2,
        T,
        chain(2, 1e-4, 1e-7),
        vec![Reservoir {
            pressure: 1e6,
            temperature: 300.0,
            alpha_q: 1.5,
        }],
        Links::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("reservoir[0].alpha_q"), "{e}");
    let e = Network::new(2, T, chain(2, 1e-4, f64::NAN), vec![], Links::default()).unwrap_err();
    assert!(e.to_string().contains("channel[0].aperture"), "{e}");
    let mut net = closed(2, chain(2, 1e-4, 1e-7));
    assert!(net
        .set_apertures(&[-1.0])
        .unwrap_err()
        .to_string()
        .contains("channel[0].aperture"));
}

/// Eq. 8 with Table 1: 8.78e-9 m at 20 MPa, β·h0 at zero stress (spec §2), monotone.
#[test]
fn eq8_aperture() {
    let law = flow::ApertureLaw::default();
    let h20 = law.s2s(20e6);
    assert!((h20 - 0.22 * (2.5e-8 + 3.0e-7 * (-3.0f64).exp())).abs() < 1e-20);
    assert!((h20 - 8.78e-9).abs() < 0.01e-9);
    assert!((law.s2s(0.0) - 0.22 * 3.25e-7).abs() < 1e-20);
    assert_eq!(law.s2s(-5e6), law.s2s(0.0));
    assert!(law.s2s(1e9) >= 0.22 * 2.5e-8 && law.s2s(1e9) < h20);
    assert!((law.t2t(1e-4, std::f64::consts::FRAC_PI_2).unwrap() - 0.008e-4).abs() < 1e-20);
}
