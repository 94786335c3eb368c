//! A chain of virtual pores joined by T2T channels, fed at the first VP by a reservoir link and
//! drained at the last: the advection test bed.

use crate::graph::{ChannelKind, ThermalGraph};
use crate::properties::FluidMaterial;

/// A chain of `n` VPs, channel `k` joining VP `k` → `k+1` (width `width`, length `length` \[m\]),
/// reservoir link 0 feeding VP 0 at `t_inlet` \[K\], link 1 at VP `n−1` (an outlet: give it a
/// negative flux). `width = 0` switches fluid conduction off (pure advection).
pub fn channel_chain(
    n: usize,
    width: f64,
    length: f64,
    thickness: f64,
    t_ref: f64,
    t_inlet: f64,
    fluid: FluidMaterial,
) -> ThermalGraph {
    let mut g = ThermalGraph::empty(thickness, t_ref, fluid);
    g.n_fluid = n;
    for k in 0..n.saturating_sub(1) {
        g.channels.a.push(k as u32);
        g.channels.b.push(k as u32 + 1);
        g.channels.width.push(width);
        g.channels.length.push(length);
        g.channels.kind.push(ChannelKind::T2T);
    }
    g.reservoirs.vp = vec![0, n.saturating_sub(1) as u32];
    g.reservoirs.temperature = vec![t_inlet, t_inlet];
    g
}
