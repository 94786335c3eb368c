//! Steady single-phase flow (Dirichlet reservoirs, `Σ_c C_c (P_i − P_j) = 0` in every VP) and the
//! Darcy permeability of Eq. 55, so the permeability calibration is one call.

use crate::error::{positive, FlowError};
use crate::network::Network;
use crate::sparse::LaplacianPattern;

/// Steady single-phase solution.
#[derive(Clone, Debug, PartialEq)]
pub struct SteadyFlow {
    /// VP pressures \[Pa\]; VPs not connected to any reservoir are reported as 0 with
    /// `connected = false` (their pressure is undetermined).
    pub pressure: Vec<f64>,
    /// Whether each VP is hydraulically connected (open channels) to a reservoir.
    pub connected: Vec<bool>,
    /// Volumetric flow per channel [m³/s], positive from `vp_a` to `vp_b`.
    pub channel_flow: Vec<f64>,
    /// Volumetric flow per link [m³/s], positive from the reservoir into the VP.
    pub link_flow: Vec<f64>,
    /// Net volumetric flow out of each reservoir into the network [m³/s].
    pub reservoir_outflow: Vec<f64>,
}

/// Solves steady single-phase flow of viscosity `viscosity` \[Pa·s\] with the reservoirs as
/// fixed pressures and Eq. 10 conductances `C = h³·t/(12·μ·L)`.
pub fn steady_single_phase(net: &Network, viscosity: f64) -> Result<SteadyFlow, FlowError> {
    positive("viscosity", viscosity)?;
    let n = net.n_vp();
    let (a, b, h, tl) = (net.vp_a(), net.vp_b(), net.apertures(), net.t_over_l());
    let (lv, lr, lh, ltl) = (
        net.link_vp(),
        net.link_reservoir(),
        net.link_apertures(),
        net.link_t_over_l(),
    );
    let cond = |h: f64, tl: f64| h * h * h / (12.0 * viscosity) * tl;
    // Union-find over open channels; a component is solvable if it has an open link.
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for c in 0..a.len() {
        if cond(h[c], tl[c]) > 0.0 {
            let (ra, rb) = (
                find(&mut parent, a[c] as usize),
                find(&mut parent, b[c] as usize),
            );
            if ra != rb {
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    let mut root_ok = vec![false; n];
    for l in 0..lv.len() {
        if cond(lh[l], ltl[l]) > 0.0 {
            let r = find(&mut parent, lv[l] as usize);
            root_ok[r] = true;
        }
    }
    let mut connected = vec![false; n];
    let mut index = vec![u32::MAX; n];
    let mut m = 0usize;
    for i in 0..n {
        let r = find(&mut parent, i);
        if root_ok[r] {
            connected[i] = true;
            index[i] = m as u32;
            m += 1;
        }
    }
    let mut pressure = vec![0.0; n];
    if m > 0 {
        let mut edges = Vec::new();
        let mut w = Vec::new();
        for c in 0..a.len() {
            let (ia, ib) = (index[a[c] as usize], index[b[c] as usize]);
            let g = cond(h[c], tl[c]);
            if ia != u32::MAX && ib != u32::MAX && g > 0.0 {
                edges.push((ia, ib));
                w.push(g);
            }
        }
        let mut diag = vec![0.0; m];
        let mut rhs = vec![0.0; m];
        for l in 0..lv.len() {
            let k = index[lv[l] as usize];
            let g = cond(lh[l], ltl[l]);
            if k != u32::MAX && g > 0.0 {
                diag[k as usize] += g;
                rhs[k as usize] += g * net.reservoirs()[lr[l] as usize].pressure;
            }
        }
        // Scale to O(1) entries: conductances are ~1e-15 m³/(Pa·s) (factorisation is scale
        // invariant in exact arithmetic; this only keeps the numbers readable in debugging).
        let scale = w.iter().chain(diag.iter()).fold(0.0f64, |s, &x| s.max(x));
        let scale = if scale > 0.0 { scale } else { 1.0 };
        w.iter_mut().for_each(|x| *x /= scale);
        diag.iter_mut().for_each(|x| *x /= scale);
        rhs.iter_mut().for_each(|x| *x /= scale);
        let mut pat = LaplacianPattern::new(m, &edges)?;
        pat.assemble(&diag, &w);
        pat.factorize()?;
        pat.solve(&mut rhs);
        for i in 0..n {
            if index[i] != u32::MAX {
                pressure[i] = rhs[index[i] as usize];
            }
        }
    }
    let channel_flow: Vec<f64> = (0..a.len())
        .map(|c| {
            if connected[a[c] as usize] {
                cond(h[c], tl[c]) * (pressure[a[c] as usize] - pressure[b[c] as usize])
            } else {
                0.0
            }
        })
        .collect();
    let mut reservoir_outflow = vec![0.0; net.reservoirs().len()];
    let link_flow: Vec<f64> = (0..lv.len())
        .map(|l| {
            let i = lv[l] as usize;
            let q = if connected[i] {
                cond(lh[l], ltl[l]) * (net.reservoirs()[lr[l] as usize].pressure - pressure[i])
            } else {
                0.0
            };
            reservoir_outflow[lr[l] as usize] += q;
            q
        })
        .collect();
    Ok(SteadyFlow {
        pressure,
        connected,
        channel_flow,
        link_flow,
        reservoir_outflow,
    })
}

/// Darcy permeability of Eq. 55: `κ = (Q/A)·μ·L/ΔP` \[m²\] from the flow rate `Q` [m³/s], the
/// cross-section `A` \[m²\], the viscosity `μ` \[Pa·s\], the length `L` \[m\] and the pressure drop
/// `ΔP` \[Pa\].
pub fn darcy_permeability(
    flow_rate: f64,
    area: f64,
    viscosity: f64,
    length: f64,
    pressure_drop: f64,
) -> Result<f64, FlowError> {
    if !flow_rate.is_finite() {
        return Err(FlowError::InvalidInput {
            field: "flow_rate".into(),
            value: flow_rate,
            reason: "must be finite",
        });
    }
    positive("area", area)?;
    positive("viscosity", viscosity)?;
    positive("length", length)?;
    positive("pressure_drop", pressure_drop)?;
    Ok(flow_rate / area * viscosity * length / pressure_drop)
}

/// Result of a permeability test.
#[derive(Clone, Debug, PartialEq)]
pub struct Permeability {
    /// κ \[m²\].
    pub permeability: f64,
    /// Flow rate through the specimen [m³/s] (out of the inlet reservoir).
    pub flow_rate: f64,
    /// Relative imbalance |Q_in − Q_out|/Q_in (steady state: round-off).
    pub imbalance: f64,
    /// Cross-section A = width·t \[m²\].
    pub area: f64,
    /// The steady solution.
    pub steady: SteadyFlow,
}

/// The permeability test of spec §3.3 in one call: steady single-phase flow between the
/// `inlet` and `outlet` reservoirs (their pressures as set in `net`), zero flux elsewhere;
/// `κ` from Eq. 55 with `A = width·t` and `L = height` \[m\].
pub fn permeability_test(
    net: &Network,
    viscosity: f64,
    inlet: usize,
    outlet: usize,
    width: f64,
    height: f64,
) -> Result<Permeability, FlowError> {
    let nr = net.reservoirs().len();
    for (name, r) in [("inlet", inlet), ("outlet", outlet)] {
        if r >= nr {
            return Err(FlowError::BadIndex {
                field: name.into(),
                index: r,
                count: nr,
            });
        }
    }
    let steady = steady_single_phase(net, viscosity)?;
    let q_in = steady.reservoir_outflow[inlet];
    let q_out = -steady.reservoir_outflow[outlet];
    let dp = net.reservoirs()[inlet].pressure - net.reservoirs()[outlet].pressure;
    let area = positive("width", width)? * net.thickness();
    let permeability = darcy_permeability(q_in, area, viscosity, height, dp)?;
    let imbalance = if q_in != 0.0 {
        (q_in - q_out).abs() / q_in.abs()
    } else {
        0.0
    };
    Ok(Permeability {
        permeability,
        flow_rate: q_in,
        imbalance,
        area,
        steady,
    })
}
