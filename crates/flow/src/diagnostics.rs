//! Per-channel diagnostics of the current state: Reynolds numbers (laminar check), wall shear
//! stresses and interface velocities of the two-layer solution, for output and for the fluid
//! shear forces on the particles. Computed on demand (once per mechanical step), not in the
//! flow sub-step kernels.

use crate::channel_flow::{reynolds, two_layer};
use crate::fluids::Fluids;
use crate::network::Network;
use crate::state::FlowState;

/// Diagnostics per channel (SoA, indexed like the network's channels).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ChannelDiagnostics {
    /// Largest layer Reynolds number `2|ρQ_k|/(μ_k t)` [-].
    pub reynolds: Vec<f64>,
    /// Wall shear stress on the liquid-wetted wall \[Pa\], positive in the a→b direction.
    pub tau_wall_liquid: Vec<f64>,
    /// Wall shear stress on the gas-wetted wall \[Pa\], positive in the a→b direction.
    pub tau_wall_gas: Vec<f64>,
    /// Interface velocity \[m/s\], a→b positive.
    pub u_interface: Vec<f64>,
    /// Largest Reynolds number over all channels and the channel it occurs in.
    pub max_reynolds: (f64, usize),
}

/// Evaluates the two-layer solution of every channel at the state's pressures, with the
/// upstream VP's fractions (as the flux kernels do).
pub fn channel_diagnostics(net: &Network, st: &FlowState, fl: &Fluids) -> ChannelDiagnostics {
    let nc = net.n_channels();
    let mut d = ChannelDiagnostics {
        reynolds: vec![0.0; nc],
        tau_wall_liquid: vec![0.0; nc],
        tau_wall_gas: vec![0.0; nc],
        u_interface: vec![0.0; nc],
        max_reynolds: (0.0, 0),
    };
    let (a, b, h, l) = (net.vp_a(), net.vp_b(), net.apertures(), net.lengths());
    let t = net.thickness();
    for c in 0..nc {
        let (ia, ib) = (a[c] as usize, b[c] as usize);
        let dp = st.pressure[ia] - st.pressure[ib];
        let up = if dp >= 0.0 { ia } else { ib };
        let f = two_layer(
            h[c],
            l[c],
            t,
            st.alpha_q[up],
            st.alpha_p[up],
            fl.mu_q,
            fl.mu_p,
            dp,
        );
        let re = reynolds(st.rho_q[up] * f.q_liquid, fl.mu_q, t).max(reynolds(
            st.rho_p[up] * f.q_gas,
            fl.mu_p,
            t,
        ));
        d.reynolds[c] = re;
        d.tau_wall_liquid[c] = f.tau_wall_liquid;
        d.tau_wall_gas[c] = f.tau_wall_gas;
        d.u_interface[c] = f.u_interface;
        if re > d.max_reynolds.0 {
            d.max_reynolds = (re, c);
        }
    }
    d
}
