//! Heat rates [W] into every cell for given temperatures: upwind advection (Eq. 37's
//! `ρ_f v_f E_f·A_f` with `E_f` from the upwind cell), conduction across fluid, solid, exchange
//! and Dirichlet faces (two-point flux `G·(T_a − T_b)`). Every face adds `+q` to one cell and `−q`
//! to the other, so the rates sum to the boundary inflow (energy is conserved to round-off).

use crate::coefficients::{upwind, Coefficients};
use crate::fluxes::FluidFluxes;
use crate::graph::{CellSide, ThermalGraph};

/// Rates [W] into each cell, split by mechanism (for the paper's Figs. 10 and 16).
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

impl Rates {
    pub fn reset(&mut self, nf: usize, ns: usize) {
        zero(&mut self.adv_fluid, nf);
        zero(&mut self.cond_fluid, nf);
        zero(&mut self.exch_fluid, nf);
        zero(&mut self.cond_solid, ns);
        zero(&mut self.exch_solid, ns);
        self.reservoir = 0.0;
        self.boundary = 0.0;
    }

    /// Upwind advection rates from temperatures `tf` (VPs) [K].
    pub fn add_advection(
        &mut self,
        graph: &ThermalGraph,
        c: &Coefficients,
        fluxes: &FluidFluxes<'_>,
        tf: &[f64],
    ) {
        let tr = graph.t_ref;
        let ch = &graph.channels;
        for k in 0..ch.a.len() {
            let (a, b) = (ch.a[k] as usize, ch.b[k] as usize);
            let mut w = 0.0;
            // Energy flux a → b of each phase: ṁ·c_p,up·(T_up − T_ref).
            for (f, cp) in [
                (fluxes.channel_liquid[k], &c.cp_liquid),
                (fluxes.channel_gas[k], &c.cp_gas),
            ] {
                let up = upwind(f, a, b).0;
                w += f * cp[up] * (tf[up] - tr);
            }
            self.adv_fluid[a] -= w;
            self.adv_fluid[b] += w;
        }
        let res = &graph.reservoirs;
        for r in 0..res.vp.len() {
            let v = res.vp[r] as usize;
            let mut w = 0.0;
            for (f, c_res, c_vp) in [
                (
                    fluxes.reservoir_liquid[r],
                    c.cp_res_liquid[r],
                    c.cp_liquid[v],
                ),
                (fluxes.reservoir_gas[r], c.cp_res_gas[r], c.cp_gas[v]),
            ] {
                // Inflow at the reservoir temperature, outflow at the VP's.
                w += if f >= 0.0 {
                    f * c_res * (res.temperature[r] - tr)
                } else {
                    f * c_vp * (tf[v] - tr)
                };
            }
            self.adv_fluid[v] += w;
            self.reservoir += w;
        }
    }

    /// Conduction rates from temperatures `tf` (VPs) and `ts` (solid) [K].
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
        let sf = &graph.solid_faces;
        for k in 0..sf.a.len() {
            let (a, b) = (sf.a[k] as usize, sf.b[k] as usize);
            let q = c.g_solid_face[k] * (ts[a] - ts[b]);
            self.cond_solid[a] -= q;
            self.cond_solid[b] += q;
        }
        let ex = &graph.exchange;
        for k in 0..ex.solid.len() {
            let (s, f) = (ex.solid[k] as usize, ex.fluid[k] as usize);
            let q = c.g_exchange[k] * (ts[s] - tf[f]);
            self.exch_solid[s] -= q;
            self.exch_fluid[f] += q;
        }
        let d = &graph.dirichlet;
        for k in 0..d.cell.len() {
            let i = d.cell[k] as usize;
            let q = match d.side[k] {
                CellSide::Fluid => {
                    let q = c.g_dirichlet[k] * (d.temperature[k] - tf[i]);
                    self.cond_fluid[i] += q;
                    q
                }
                CellSide::Solid => {
                    let q = c.g_dirichlet[k] * (d.temperature[k] - ts[i]);
                    self.cond_solid[i] += q;
                    q
                }
            };
            self.boundary += q;
        }
    }
}
