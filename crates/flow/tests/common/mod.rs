//! Hand-built networks for the tests.
#![allow(dead_code)]

use flow::{Channels, FlowState, Fluids, Links, Network, Reservoir};

/// Typical reference-specimen geometry (spec §6): t = 2·R_max = 2.6 mm, VP area ≈ 6.5e-9 m²,
/// T2T aperture h = γ·e·sin ω with γ = 0.008, e = 100 µm, ω = 53°, channel length 80 µm.
pub const T: f64 = 2.6e-3;
pub const VP_VOLUME: f64 = 6.5e-9 * T;
pub const H_T2T: f64 = 0.008 * 100e-6 * 0.8;
pub const L_T2T: f64 = 80e-6;

/// A chain of `n` VPs, channel `i` joining VP i and i+1.
pub fn chain(n: usize, length: f64, aperture: f64) -> Channels {
    Channels {
        vp_a: (0..n as u32 - 1).collect(),
        vp_b: (1..n as u32).collect(),
        length: vec![length; n - 1],
        aperture: vec![aperture; n - 1],
    }
}

/// An nx × ny square lattice (VP id = j·nx + i), horizontal and vertical channels.
pub fn lattice(nx: usize, ny: usize, length: f64, h_horizontal: f64, h_vertical: f64) -> Channels {
    let mut ch = Channels::default();
    for j in 0..ny {
        for i in 0..nx {
            let id = (j * nx + i) as u32;
            if i + 1 < nx {
                ch.vp_a.push(id);
                ch.vp_b.push(id + 1);
                ch.length.push(length);
                ch.aperture.push(h_horizontal);
            }
            if j + 1 < ny {
                ch.vp_a.push(id);
                ch.vp_b.push(id + nx as u32);
                ch.length.push(length);
                ch.aperture.push(h_vertical);
            }
        }
    }
    ch
}

/// Bottom row linked to reservoir 0, top row to reservoir 1 (links of length `length/2`).
pub fn top_bottom_links(nx: usize, ny: usize, length: f64, aperture: f64) -> Links {
    let mut l = Links::default();
    for i in 0..nx {
        l.vp.push(i as u32);
        l.reservoir.push(0);
        l.length.push(0.5 * length);
        l.aperture.push(aperture);
        l.vp.push(((ny - 1) * nx + i) as u32);
        l.reservoir.push(1);
        l.length.push(0.5 * length);
        l.aperture.push(aperture);
    }
    l
}

pub fn liquid_reservoir(p: f64, t: f64) -> Reservoir {
    Reservoir {
        pressure: p,
        temperature: t,
        alpha_q: 1.0,
    }
}

pub fn closed(n: usize, channels: Channels) -> Network {
    Network::new(n, T, channels, vec![], Links::default()).unwrap()
}

/// A state on a synthetic reference-like network: 15 MPa ± 0.5 MPa (a fixed sine over the VP
/// index, so neighbours differ), liquid fraction `aq`, 343.15 K, at rest.
pub fn synthetic_state(fl: &Fluids, s: &flow::synthetic::SyntheticNetwork, aq: f64) -> FlowState {
    let n = s.network.n_vp();
    let p: Vec<f64> = (0..n)
        .map(|i| 15e6 + 0.5e6 * ((i as f64) * 0.7).sin())
        .collect();
    FlowState::from_pressure(
        &s.network,
        fl,
        s.volume.clone(),
        vec![0.0; n],
        &p,
        &vec![aq; n],
        vec![343.15; n],
    )
    .unwrap()
}
