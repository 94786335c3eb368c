//! Per-step coefficients, evaluated once at the step's initial temperatures (lagged properties):
//! heat capacities, conductivities, face conductances, mass-rate divergences, and the per-cell
//! sums the stability limits need.

use crate::capacity::{fluid_cp, solid_capacity};
use crate::error::ThermoError;
use crate::fluxes::FluidFluxes;
use crate::graph::{CellSide, ThermalGraph};
use crate::properties::PropertyHooks;
use crate::state::ThermalState;

/// Harmonic mean `2ab/(a+b)`: two equal half-lengths in series (the T2T and S2S face
/// conductivity, since only the centroid distance `L` is known for a fluid–fluid channel).
#[inline]
fn harmonic(a: f64, b: f64) -> f64 {
    2.0 * a * b / (a + b)
}

/// Lagged coefficients of one heat step. All rates in W/K or kg/s, capacities in J/K.
#[derive(Debug, Clone, Default)]
pub(crate) struct Coefficients {
    /// Liquid and gas `c_p` per VP.
    pub cp_liquid: Vec<f64>,
    pub cp_gas: Vec<f64>,
    /// `λ_eff = α_q λ_q + (1 − α_q) λ_p` per VP (Eq. 34).
    pub lambda_fluid: Vec<f64>,
    /// VP heat capacity at the step start and end (`m + dt·Σṁ`).
    pub cap_fluid_start: Vec<f64>,
    pub cap_fluid_end: Vec<f64>,
    /// Net liquid and gas mass inflow rate per VP [kg/s].
    pub dm_liquid: Vec<f64>,
    pub dm_gas: Vec<f64>,
    /// Σ of heat-capacity rates `|ṁ| c_p` leaving / entering each VP [W/K].
    pub out_rate: Vec<f64>,
    pub in_rate: Vec<f64>,
    /// Σ of conductances at each VP / solid cell, Dirichlet faces included [W/K].
    pub gsum_fluid: Vec<f64>,
    pub gsum_solid: Vec<f64>,
    /// Solid heat capacity and conductivity.
    pub cap_solid: Vec<f64>,
    pub lambda_solid: Vec<f64>,
    /// Face conductances [W/K].
    pub g_channel: Vec<f64>,
    pub g_solid_face: Vec<f64>,
    pub g_exchange: Vec<f64>,
    pub g_dirichlet: Vec<f64>,
    /// Reservoir `c_p` at the reservoir temperature, per link.
    pub cp_res_liquid: Vec<f64>,
    pub cp_res_gas: Vec<f64>,
}

fn refill(v: &mut Vec<f64>, n: usize) {
    v.clear();
    v.resize(n, 0.0);
}

impl Coefficients {
    /// Evaluate everything for a step of length `dt`. The graph, state and fluxes are validated.
    pub fn prepare<P: PropertyHooks + ?Sized>(
        &mut self,
        graph: &ThermalGraph,
        props: &P,
        state: &ThermalState,
        fluxes: &FluidFluxes<'_>,
        dt: f64,
    ) -> Result<(), ThermoError> {
        let nf = graph.n_fluid;
        let ns = graph.n_solid();
        let t = graph.thickness;
        let mat = &graph.fluid_material;
        let constant = props.is_constant();

        // Fluid cells: c_p per phase and λ_eff (Eq. 34).
        self.cp_liquid.resize(nf, 0.0);
        self.cp_gas.resize(nf, 0.0);
        self.lambda_fluid.resize(nf, 0.0);
        if constant {
            self.cp_liquid.fill(mat.cp_liquid);
            self.cp_gas.fill(mat.cp_gas);
            let (lq, lp) = (mat.conductivity_liquid, mat.conductivity_gas);
            for (l, &a) in self.lambda_fluid.iter_mut().zip(fluxes.liquid_fraction) {
                *l = a * lq + (1.0 - a) * lp;
            }
        } else {
            for i in 0..nf {
                let ti = state.fluid_temperature[i];
                let (cq, cp) = fluid_cp(graph, props, ti);
                self.cp_liquid[i] = cq;
                self.cp_gas[i] = cp;
                let a = fluxes.liquid_fraction[i];
                self.lambda_fluid[i] = a * props.conductivity_liquid(mat.conductivity_liquid, ti)
                    + (1.0 - a) * props.conductivity_gas(mat.conductivity_gas, ti);
            }
        }
        // Solid cells.
        self.cap_solid.resize(ns, 0.0);
        self.lambda_solid.resize(ns, 0.0);
        for j in 0..ns {
            let tj = state.solid_temperature[j];
            self.cap_solid[j] = solid_capacity(graph, props, j, tj);
            self.lambda_solid[j] = if constant {
                graph.solid.conductivity[j]
            } else {
                props.solid_conductivity(graph.solid.conductivity[j], tj)
            };
        }
        check_capacity(&self.cap_solid, false)?;
        check_conductivity("solid conductivity (hook)", &self.lambda_solid)?;
        check_conductivity("fluid conductivity λ_eff", &self.lambda_fluid)?;

        refill(&mut self.gsum_fluid, nf);
        refill(&mut self.gsum_solid, ns);
        refill(&mut self.dm_liquid, nf);
        refill(&mut self.dm_gas, nf);
        refill(&mut self.out_rate, nf);
        refill(&mut self.in_rate, nf);

        // Fluid–fluid channels: G = λ_face·width·t/L; advection capacity rates upwind.
        let ch = &graph.channels;
        let nc = ch.a.len();
        self.g_channel.resize(nc, 0.0);
        for k in 0..nc {
            let (a, b) = (ch.a[k] as usize, ch.b[k] as usize);
            let lam = harmonic(self.lambda_fluid[a], self.lambda_fluid[b]);
            let g = lam * ch.width[k] * t / ch.length[k];
            self.g_channel[k] = g;
            self.gsum_fluid[a] += g;
            self.gsum_fluid[b] += g;
            let (fq, fp) = (fluxes.channel_liquid[k], fluxes.channel_gas[k]);
            self.dm_liquid[a] -= fq;
            self.dm_liquid[b] += fq;
            self.dm_gas[a] -= fp;
            self.dm_gas[b] += fp;
            for (f, cp) in [(fq, &self.cp_liquid), (fp, &self.cp_gas)] {
                let (up, down) = if f >= 0.0 { (a, b) } else { (b, a) };
                let w = f.abs() * cp[up];
                self.out_rate[up] += w;
                self.in_rate[down] += w;
            }
        }
        // Reservoir links.
        let res = &graph.reservoirs;
        let nr = res.vp.len();
        self.cp_res_liquid.resize(nr, 0.0);
        self.cp_res_gas.resize(nr, 0.0);
        for r in 0..nr {
            let v = res.vp[r] as usize;
            let (cq, cp) = fluid_cp(graph, props, res.temperature[r]);
            self.cp_res_liquid[r] = cq;
            self.cp_res_gas[r] = cp;
            let (fq, fp) = (fluxes.reservoir_liquid[r], fluxes.reservoir_gas[r]);
            self.dm_liquid[v] += fq;
            self.dm_gas[v] += fp;
            for (f, c_res, c_vp) in [(fq, cq, self.cp_liquid[v]), (fp, cp, self.cp_gas[v])] {
                if f >= 0.0 {
                    self.in_rate[v] += f * c_res;
                } else {
                    self.out_rate[v] -= f * c_vp;
                }
            }
        }
        // Solid–solid faces: two half-cell resistances in series.
        let sf = &graph.solid_faces;
        let nsf = sf.a.len();
        self.g_solid_face.resize(nsf, 0.0);
        for k in 0..nsf {
            let (a, b) = (sf.a[k] as usize, sf.b[k] as usize);
            let r = sf.dist_a[k] / self.lambda_solid[a] + sf.dist_b[k] / self.lambda_solid[b];
            let g = sf.length[k] * t / r;
            self.g_solid_face[k] = g;
            self.gsum_solid[a] += g;
            self.gsum_solid[b] += g;
        }
        // Fluid–solid exchange: the same series resistance with λ_eff on the fluid side.
        let ex = &graph.exchange;
        let ne = ex.solid.len();
        self.g_exchange.resize(ne, 0.0);
        for k in 0..ne {
            let (s, f) = (ex.solid[k] as usize, ex.fluid[k] as usize);
            let r =
                ex.dist_solid[k] / self.lambda_solid[s] + ex.dist_fluid[k] / self.lambda_fluid[f];
            let g = ex.length[k] * t / r;
            self.g_exchange[k] = g;
            self.gsum_solid[s] += g;
            self.gsum_fluid[f] += g;
        }
        // Dirichlet faces: one half-cell resistance.
        let d = &graph.dirichlet;
        let nd = d.cell.len();
        self.g_dirichlet.resize(nd, 0.0);
        for k in 0..nd {
            let c = d.cell[k] as usize;
            let g = match d.side[k] {
                CellSide::Fluid => {
                    let g = d.length[k] * t * self.lambda_fluid[c] / d.dist[k];
                    self.gsum_fluid[c] += g;
                    g
                }
                CellSide::Solid => {
                    let g = d.length[k] * t * self.lambda_solid[c] / d.dist[k];
                    self.gsum_solid[c] += g;
                    g
                }
            };
            self.g_dirichlet[k] = g;
        }

        // VP heat capacities at both ends of the step, and mass positivity.
        self.cap_fluid_start.resize(nf, 0.0);
        self.cap_fluid_end.resize(nf, 0.0);
        for i in 0..nf {
            let (mq, mp) = (state.liquid_mass[i], state.gas_mass[i]);
            let mq_end = mq + dt * self.dm_liquid[i];
            let mp_end = mp + dt * self.dm_gas[i];
            // Round-off allowance: a flow step that drains a VP exactly leaves |m_end| ≲ 1e-15 m.
            for (phase, m0, m1) in [("liquid", mq, mq_end), ("gas", mp, mp_end)] {
                if m1 < -1e-12 * m0 {
                    return Err(ThermoError::NegativeMass {
                        vp: i,
                        phase,
                        mass: m1,
                        mass_before: m0,
                        dt,
                    });
                }
            }
            self.cap_fluid_start[i] = mq * self.cp_liquid[i] + mp * self.cp_gas[i];
            self.cap_fluid_end[i] = (mq_end * self.cp_liquid[i] + mp_end * self.cp_gas[i]).max(0.0);
        }
        Ok(())
    }
}

fn check_capacity(v: &[f64], allow_zero: bool) -> Result<(), ThermoError> {
    crate::graph::check_positive("solid heat capacity (area·t·ρc, hook)", v, allow_zero)
}

fn check_conductivity(field: &'static str, v: &[f64]) -> Result<(), ThermoError> {
    crate::graph::check_positive(field, v, false)
}
