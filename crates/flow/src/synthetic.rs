//! Synthetic networks shaped like the reference specimen's pore network, for tests, examples
//! and benchmarks before the real mesh is available.
//!
//! A brick-wall lattice (the honeycomb topology: every VP has at most 3 neighbours, ≈ 1.5
//! channels per VP, like the dual graph of a triangulation) with Table 1-like geometry: VP
//! volumes log-uniform in [1e-14, 2e-11] m³ (the slivers near contact lines set the explicit
//! limit, the large VPs hold the fluid), 80 % T2T channels with `h = γ·e·sin ω`, e in
//! [50, 120] µm, ω in [20°, 90°], and 20 % S2S channels at 20 MPa contact stress (Eq. 8),
//! lengths in [20, 100] µm, t = 2.6 mm. One injection reservoir (90 MPa, 277.15 K, liquid)
//! feeds the bottom-middle VP.

use crate::aperture::ApertureLaw;
use crate::error::FlowError;
use crate::fluids::Fluids;
use crate::network::{Channels, Links, Network, Reservoir};
use crate::state::FlowState;

/// A synthetic network with VP volumes.
#[derive(Clone, Debug)]
pub struct SyntheticNetwork {
    /// The network (reservoir 0 is the injection slot).
    pub network: Network,
    /// VP volumes \[m³\].
    pub volume: Vec<f64>,
    /// VPs per lattice row.
    pub nx: usize,
}

/// SplitMix64: a tiny deterministic generator (the synthetic geometry only needs reproducible
/// uniform numbers, not a statistics-grade RNG crate).
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

/// Builds an `nx × ny` brick-wall network (see the module docs) from `seed`.
pub fn reference_like(nx: usize, ny: usize, seed: u64) -> SyntheticNetwork {
    let law = ApertureLaw::default();
    let mut rng = SplitMix(seed);
    let n = nx * ny;
    let volume: Vec<f64> = (0..n)
        .map(|_| (rng.uniform((1e-14f64).ln(), (2e-11f64).ln())).exp())
        .collect();
    let mut ch = Channels::default();
    let mut push = |a: usize, b: usize, rng: &mut SplitMix| {
        ch.vp_a.push(a as u32);
        ch.vp_b.push(b as u32);
        ch.length.push(rng.uniform(20e-6, 100e-6));
        let h = if rng.next() < 0.2 {
            law.s2s(20e6)
        } else {
            law.gamma
                * rng.uniform(50e-6, 120e-6)
                * rng.uniform(20f64.to_radians(), 90f64.to_radians()).sin()
        };
        ch.aperture.push(h);
    };
    for j in 0..ny {
        for i in 0..nx {
            let id = j * nx + i;
            if i + 1 < nx {
                push(id, id + 1, &mut rng);
            }
            if j + 1 < ny && (i + j) % 2 == 0 {
                push(id, id + nx, &mut rng);
            }
        }
    }
    let links = Links {
        vp: vec![(nx / 2) as u32],
        reservoir: vec![0],
        length: vec![50e-6],
        aperture: vec![law.gamma * 100e-6],
    };
    let res = vec![Reservoir {
        pressure: 90e6,
        temperature: 277.15,
        alpha_q: 1.0,
    }];
    let network = Network::new(n, 2.6e-3, ch, res, links).expect("synthetic network is valid");
    SyntheticNetwork {
        network,
        volume,
        nx,
    }
}

impl SyntheticNetwork {
    /// A pressure field with gradients everywhere \[Pa\] — a ramp of 1 MPa along each row of the
    /// lattice from 15 MPa plus a 0.2 MPa ripple — so that every channel carries flow, as during
    /// injection (the benchmarks' and profiles' starting state).
    pub fn ripple_pressure(&self) -> Vec<f64> {
        let nx = self.nx;
        (0..self.network.n_vp())
            .map(|i| 15e6 + 1e6 * ((i % nx) as f64 / nx as f64) + 0.2e6 * ((i as f64) * 0.7).sin())
            .collect()
    }

    /// The benchmarks' and profiles' starting state: [`SyntheticNetwork::ripple_pressure`],
    /// liquid volume fraction `alpha_q` in every VP, 343.15 K, volumes at rest.
    pub fn ripple_state(&self, fl: &Fluids, alpha_q: f64) -> Result<FlowState, FlowError> {
        let n = self.network.n_vp();
        FlowState::from_pressure(
            &self.network,
            fl,
            self.volume.clone(),
            vec![0.0; n],
            &self.ripple_pressure(),
            &vec![alpha_q; n],
            vec![343.15; n],
        )
    }
}
