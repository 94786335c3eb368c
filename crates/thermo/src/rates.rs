//! Heat rates \[W\] into every cell for given temperatures: upwind advection (Eq. 37's
//! `ρ_f v_f E_f·A_f` with `E_f` from the upwind cell), conduction across fluid, solid, exchange
//! and Dirichlet faces (two-point flux `G·(T_a − T_b)`). Every face adds `+q` to one cell and `−q`
//! to the other, so the rates sum to the boundary inflow (energy is conserved to round-off).

use crate::coefficients::{upwind, Coefficients};
use crate::fluxes::FluidFluxes;
use crate::graph::{CellSide, ThermalGraph};

/// Rates \[W\] into each cell, split by mechanism (for the paper's Figs. 10 and 16).
#[derive(Debug, Clone, Default)]
pub(crate) struct Rates {
    /// Net advected enthalpy into each VP (channels and reservoir links).
    pub adv_fluid: Vec<f64>,
    /// Conduction into each VP from other VPs (T2T, S2S) and Dirichlet faces.
    pub cond_fluid: Vec<f64>,
    /// Conduction into each VP from solid cells.
    pub exch_fluid: Vec<f64>,
    /// Conduction into each solid cell from solid cells and Dirichlet faces.
    pub cond_solid: Vec<f64>,
    /// Conduction into each solid cell from VPs.
    pub exch_solid: Vec<f64>,
    /// Net enthalpy rate in through reservoir links (summed in link order).
    pub reservoir: f64,
    /// Net heat rate in through Dirichlet faces (summed in face order).
    pub boundary: f64,
}

/// Size `v` to `n` zeros (`fill` compiles to a memset; `clear` + `resize` writes element-wise).
fn zero(v: &mut Vec<f64>, n: usize) {
    v.resize(n, 0.0);
    v.fill(0.0);
}

/// Energy flux a → b \[W\] of a channel carrying liquid `fq` and gas `fp` [kg/s]:
/// `Σ_k ṁ_k·c_p,k(up)·(T_up − T_ref)`, each phase from its upstream VP. Shared by the fused first
/// sub-step ([`Coefficients::prepare`]) and [`Rates::add_advection`], so both give the same bits.
#[inline]
pub(crate) fn channel_advection(
    fq: f64,
    cq_up: f64,
    tq_up: f64,
    fp: f64,
    cp_up: f64,
    tp_up: f64,
    tr: f64,
) -> f64 {
    fq * cq_up * (tq_up - tr) + fp * cp_up * (tp_up - tr)
}

/// Enthalpy rate \[W\] into a VP through a reservoir link carrying `f` \[kg/s\] (positive in):
/// inflow at the reservoir temperature, outflow at the VP's.
#[inline]
pub(crate) fn reservoir_advection(
    f: f64,
    c_res: f64,
    t_res: f64,
    c_vp: f64,
    t_vp: f64,
    tr: f64,
) -> f64 {
    if f >= 0.0 {
        f * c_res * (t_res - tr)
    } else {
        f * c_vp * (t_vp - tr)
    }
}

/// Heat \[W\] into a cell at `t_cell` through a Dirichlet face of conductance `g` [W/K].
#[inline]
pub(crate) fn dirichlet_flux(g: f64, t_boundary: f64, t_cell: f64) -> f64 {
    g * (t_boundary - t_cell)
}

impl Rates {
    /// Size the buffers for the fused first sub-step: the VP advection and conduction rates are
    /// written whole (not accumulated), the others zeroed.
    pub fn reset_fused(&mut self, nf: usize, ns: usize) {
        self.adv_fluid.resize(nf, 0.0);
        self.cond_fluid.resize(nf, 0.0);
        zero(&mut self.exch_fluid, nf);
        zero(&mut self.cond_solid, ns);
        zero(&mut self.exch_solid, ns);
        self.reservoir = 0.0;
        self.boundary = 0.0;
    }

    /// Size and zero the buffers, for the scatter kernels below.
    pub fn reset(&mut self, nf: usize, ns: usize) {
        zero(&mut self.adv_fluid, nf);
        zero(&mut self.cond_fluid, nf);
        zero(&mut self.exch_fluid, nf);
        zero(&mut self.cond_solid, ns);
        zero(&mut self.exch_solid, ns);
        self.reservoir = 0.0;
        self.boundary = 0.0;
    }

    /// Upwind advection rates from temperatures `tf` (VPs) \[K\].
    pub fn add_advection(
        &mut self,
        graph: &ThermalGraph,
        c: &Coefficients,
        fluxes: &FluidFluxes<'_>,
        tf: &[f64],
    ) {
        let tr = graph.t_ref;
        let ch = &graph.channels;
        let (cpl, cpg) = (&c.cp_liquid, &c.cp_gas);
        for k in 0..ch.a.len() {
            let (a, b) = (ch.a[k] as usize, ch.b[k] as usize);
            let (fq, fp) = (fluxes.channel_liquid[k], fluxes.channel_gas[k]);
            let uq = upwind(fq, a, b).0;
            let up = upwind(fp, a, b).0;
            let w = channel_advection(fq, cpl[uq], tf[uq], fp, cpg[up], tf[up], tr);
            self.adv_fluid[a] -= w;
            self.adv_fluid[b] += w;
        }
        let res = &graph.reservoirs;
        for r in 0..res.vp.len() {
            let v = res.vp[r] as usize;
            let tres = res.temperature[r];
            let wq = reservoir_advection(
                fluxes.reservoir_liquid[r],
                c.cp_res_liquid[r],
                tres,
                cpl[v],
                tf[v],
                tr,
            );
            let wp = reservoir_advection(
                fluxes.reservoir_gas[r],
                c.cp_res_gas[r],
                tres,
                cpg[v],
                tf[v],
                tr,
            );
            let w = wq + wp;
            self.adv_fluid[v] += w;
            self.reservoir += w;
        }
    }

    /// Conduction rates from temperatures `tf` (VPs) and `ts` (solid) \[K\]: channels, solid
    /// faces, exchange faces, Dirichlet faces (each cell array receives its faces in this order,
    /// the same as the fused first sub-step of [`Coefficients::prepare`]).
    pub fn add_conduction(
        &mut self,
        graph: &ThermalGraph,
        c: &Coefficients,
        tf: &[f64],
        ts: &[f64],
    ) {
        let ch = &graph.channels;
        for k in 0..ch.a.len() {
            let (a, b) = (ch.a[k] as usize, ch.b[k] as usize);
            let q = c.g_channel[k] * (tf[a] - tf[b]);
            self.cond_fluid[a] -= q;
            self.cond_fluid[b] += q;
        }
        self.add_solid_conduction(graph, c, ts);
        scatter_exchange(
            graph,
            &c.g_exchange,
            tf,
            ts,
            &mut self.exch_fluid,
            &mut self.exch_solid,
        );
        self.add_dirichlet_conduction(graph, c, tf, ts);
    }

    /// Conduction across solid–solid faces (same grain and contacts).
    pub fn add_solid_conduction(&mut self, graph: &ThermalGraph, c: &Coefficients, ts: &[f64]) {
        scatter_solid_faces(graph, &c.g_solid_face, ts, &mut self.cond_solid);
    }

    /// Conduction through Dirichlet faces, summed into `boundary` in face order.
    pub fn add_dirichlet_conduction(
        &mut self,
        graph: &ThermalGraph,
        c: &Coefficients,
        tf: &[f64],
        ts: &[f64],
    ) {
        let d = &graph.dirichlet;
        for k in 0..d.cell.len() {
            let i = d.cell[k] as usize;
            let q = match d.side[k] {
                CellSide::Fluid => {
                    let q = dirichlet_flux(c.g_dirichlet[k], d.temperature[k], tf[i]);
                    self.cond_fluid[i] += q;
                    q
                }
                CellSide::Solid => {
                    let q = dirichlet_flux(c.g_dirichlet[k], d.temperature[k], ts[i]);
                    self.cond_solid[i] += q;
                    q
                }
            };
            self.boundary += q;
        }
    }
}

/// Solid–solid conduction `q = G·(T_a − T_b)` \[W\] of every face into `cond` (`−q` at `a`, `+q`
/// at `b`), in face order.
pub(crate) fn scatter_solid_faces(graph: &ThermalGraph, g: &[f64], ts: &[f64], cond: &mut [f64]) {
    let sf = &graph.solid_faces;
    let n = sf.a.len();
    let (fa, fb, g) = (&sf.a[..n], &sf.b[..n], &g[..n]);
    // Equal lengths: one bounds check per face end covers both arrays.
    let ns = graph.n_solid();
    let (ts, cond) = (&ts[..ns], &mut cond[..ns]);
    // Two faces per iteration: both fluxes in one packed multiply, then the four updates in face
    // order (the same sums, bit for bit, as one face at a time).
    for p in 0..n / 2 {
        let k = 2 * p;
        let (a0, b0, a1, b1) = (
            fa[k] as usize,
            fb[k] as usize,
            fa[k + 1] as usize,
            fb[k + 1] as usize,
        );
        let (q0, q1) = (g[k] * (ts[a0] - ts[b0]), g[k + 1] * (ts[a1] - ts[b1]));
        cond[a0] -= q0;
        cond[b0] += q0;
        cond[a1] -= q1;
        cond[b1] += q1;
    }
    if n % 2 == 1 {
        let k = n - 1;
        let (a, b) = (fa[k] as usize, fb[k] as usize);
        let q = g[k] * (ts[a] - ts[b]);
        cond[a] -= q;
        cond[b] += q;
    }
}

/// Fluid–solid exchange `q = G·(T_s − T_f)` \[W\] of every face: `+q` into the VP's
/// `exch_fluid`, `−q` into the solid cell's `exch_solid`, in face order.
pub(crate) fn scatter_exchange(
    graph: &ThermalGraph,
    g: &[f64],
    tf: &[f64],
    ts: &[f64],
    exch_fluid: &mut [f64],
    exch_solid: &mut [f64],
) {
    let ex = &graph.exchange;
    let n = ex.solid.len();
    let (es, ef, g) = (&ex.solid[..n], &ex.fluid[..n], &g[..n]);
    // Equal lengths: one bounds check per face end covers both arrays.
    let (nf, ns) = (graph.n_fluid, graph.n_solid());
    let (tf, exch_fluid) = (&tf[..nf], &mut exch_fluid[..nf]);
    let (ts, exch_solid) = (&ts[..ns], &mut exch_solid[..ns]);
    // Two faces per iteration, as in `scatter_solid_faces`.
    for p in 0..n / 2 {
        let k = 2 * p;
        let (s0, f0, s1, f1) = (
            es[k] as usize,
            ef[k] as usize,
            es[k + 1] as usize,
            ef[k + 1] as usize,
        );
        let (q0, q1) = (g[k] * (ts[s0] - tf[f0]), g[k + 1] * (ts[s1] - tf[f1]));
        exch_solid[s0] -= q0;
        exch_fluid[f0] += q0;
        exch_solid[s1] -= q1;
        exch_fluid[f1] += q1;
    }
    if n % 2 == 1 {
        let k = n - 1;
        let (s, f) = (es[k] as usize, ef[k] as usize);
        let q = g[k] * (ts[s] - tf[f]);
        exch_solid[s] -= q;
        exch_fluid[f] += q;
    }
}
