//! Per-step coefficients, evaluated once at the step's initial temperatures (lagged properties):
//! heat capacities, conductivities, face conductances, mass-rate divergences, and the per-cell
//! sums the stability limits need.

use crate::capacity::{fluid_cp, solid_capacity};
use crate::error::ThermoError;
use crate::fluxes::FluidFluxes;
use crate::graph::{CellSide, ThermalGraph};
use crate::properties::PropertyHooks;
use crate::state::ThermalState;

/// Lagged coefficients of one heat step. All rates in W/K or kg/s, capacities in J/K.
#[derive(Debug, Clone, Default)]
pub(crate) struct Coefficients {
    /// Liquid and gas `c_p` per VP.
    pub cp_liquid: Vec<f64>,
    pub cp_gas: Vec<f64>,
    /// `λ_eff = α_q λ_q + (1 − α_q) λ_p` per VP (Eq. 34).
    pub lambda_fluid: Vec<f64>,
    /// `1/λ_eff` per VP (one division per cell instead of two per face).
    pub inv_lambda_fluid: Vec<f64>,
    /// Cached geometry: `2·width·t/length` per channel (so `G = geo/(1/λ_a + 1/λ_b)`, the
    /// harmonic mean of two equal halves `L/2`), and per exchange face the solid half-resistance
    /// `dist_s/(λ_s·length·t)` and `dist_f/(length·t)`.
    pub geo_channel: Vec<f64>,
    pub ex_solid_r: Vec<f64>,
    pub ex_fluid_d: Vec<f64>,
    /// `1/C` per solid cell.
    pub inv_cap_solid: Vec<f64>,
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
    /// Solid–solid part of `gsum_solid` (cached with `g_solid_face`).
    pub gsum_solid_internal: Vec<f64>,
    /// Graph identities the cached coefficients belong to: solid and exchange factors follow the
    /// topology identity, the channel factors the full identity (S2S widths change each step).
    pub cached_topology: Option<u64>,
    pub cached_channels: Option<u64>,
    /// Face conductances [W/K].
    pub g_channel: Vec<f64>,
    pub g_solid_face: Vec<f64>,
    pub g_exchange: Vec<f64>,
    pub g_dirichlet: Vec<f64>,
    /// Reservoir `c_p` at the reservoir temperature, per link.
    pub cp_res_liquid: Vec<f64>,
    pub cp_res_gas: Vec<f64>,
}

/// `(upstream, downstream)` cells of a channel `a → b` carrying mass flux `f`, without a branch.
#[inline]
pub(crate) fn upwind(f: f64, a: usize, b: usize) -> (usize, usize) {
    let ends = [b, a];
    let pos = usize::from(f >= 0.0);
    (ends[pos], ends[1 - pos])
}

/// Size `v` to `n` zeros (`fill` compiles to a memset; `clear` + `resize` writes element-wise).
fn refill(v: &mut Vec<f64>, n: usize) {
    v.resize(n, 0.0);
    v.fill(0.0);
}

impl Coefficients {
    /// Evaluate everything for a step of length `dt`. The graph is valid and the state and
    /// fluxes have been checked against it. With constant properties the solid capacities,
    /// conductivities and solid–solid conductances depend on the geometry only and are reused
    /// while the graph keeps its identities `(graph_id, topology_id)`.
    pub fn prepare<P: PropertyHooks + ?Sized>(
        &mut self,
        graph: &ThermalGraph,
        graph_id: (u64, u64),
        props: &P,
        state: &ThermalState,
        fluxes: &FluidFluxes<'_>,
        dt: f64,
    ) -> Result<(), ThermoError> {
        let nf = graph.n_fluid;
        let t = graph.thickness;
        let mat = &graph.fluid_material;
        let constant = props.is_constant();

        // Fluid cells: c_p per phase and λ_eff (Eq. 34).
        self.cp_liquid.resize(nf, 0.0);
        self.cp_gas.resize(nf, 0.0);
        self.lambda_fluid.resize(nf, 0.0);
        self.inv_lambda_fluid.resize(nf, 0.0);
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
            check_conductivity("fluid conductivity λ_eff (hook)", &self.lambda_fluid)?;
            crate::graph::check_positive("liquid c_p (hook)", &self.cp_liquid, false)?;
            crate::graph::check_positive("gas c_p (hook)", &self.cp_gas, false)?;
        }
        for (inv, l) in self.inv_lambda_fluid.iter_mut().zip(&self.lambda_fluid) {
            *inv = 1.0 / l;
        }
        if !(constant && self.cached_topology == Some(graph_id.1)) {
            self.prepare_solid(graph, props, state, constant)?;
            self.prepare_exchange(graph);
        }
        if !(constant && self.cached_channels == Some(graph_id.0)) {
            self.prepare_channels(graph);
        }
        self.gsum_solid.clear();
        self.gsum_solid.extend_from_slice(&self.gsum_solid_internal);

        refill(&mut self.gsum_fluid, nf);
        refill(&mut self.dm_liquid, nf);
        refill(&mut self.dm_gas, nf);
        refill(&mut self.out_rate, nf);
        refill(&mut self.in_rate, nf);

        // Fluid–fluid channels: G = λ_face·width·t/L; heat-capacity rates |ṁ|c_p upwind.
        let ch = &graph.channels;
        let nc = ch.a.len();
        self.g_channel.resize(nc, 0.0);
        for k in 0..nc {
            let (a, b) = (ch.a[k] as usize, ch.b[k] as usize);
            // Harmonic mean of the two cells' λ_eff: two equal halves L/2 in series.
            let g = self.geo_channel[k] / (self.inv_lambda_fluid[a] + self.inv_lambda_fluid[b]);
            self.g_channel[k] = g;
            self.gsum_fluid[a] += g;
            self.gsum_fluid[b] += g;
            let (fq, fp) = (fluxes.channel_liquid[k], fluxes.channel_gas[k]);
            self.dm_liquid[a] -= fq;
            self.dm_liquid[b] += fq;
            self.dm_gas[a] -= fp;
            self.dm_gas[b] += fp;
            // Branch-free upwind selection: flux signs in channel order are unpredictable.
            let (up, down) = upwind(fq, a, b);
            let w = fq.abs() * self.cp_liquid[up];
            self.out_rate[up] += w;
            self.in_rate[down] += w;
            let (up, down) = upwind(fp, a, b);
            let w = fp.abs() * self.cp_gas[up];
            self.out_rate[up] += w;
            self.in_rate[down] += w;
        }
        // Reservoir links.
        let res = &graph.reservoirs;
        let nr = res.vp.len();
        self.cp_res_liquid.resize(nr, 0.0);
        self.cp_res_gas.resize(nr, 0.0);
        for r in 0..nr {
            let v = res.vp[r] as usize;
            let (cq, cp) = fluid_cp(graph, props, res.temperature[r]);
            if !(cq > 0.0 && cp > 0.0 && cq.is_finite() && cp.is_finite()) {
                return Err(ThermoError::InvalidValue {
                    field: "reservoir c_p (hook)",
                    index: r,
                    value: if cq > 0.0 { cp } else { cq },
                    reason: "must be finite and > 0",
                });
            }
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
        // Fluid–solid exchange: two half-cell resistances in series, λ_eff on the fluid side.
        let ex = &graph.exchange;
        let ne = ex.solid.len();
        self.g_exchange.resize(ne, 0.0);
        for k in 0..ne {
            let (s, f) = (ex.solid[k] as usize, ex.fluid[k] as usize);
            let g = 1.0 / (self.ex_solid_r[k] + self.ex_fluid_d[k] * self.inv_lambda_fluid[f]);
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
        let mut any_negative = false;
        for i in 0..nf {
            let (mq, mp) = (state.liquid_mass[i], state.gas_mass[i]);
            let mq_end = mq + dt * self.dm_liquid[i];
            let mp_end = mp + dt * self.dm_gas[i];
            // Round-off allowance: a flow step that drains a VP exactly leaves |m_end| ≲ 1e-15 m.
            any_negative |= (mq_end < -1e-12 * mq) | (mp_end < -1e-12 * mp);
            let (cq, cp) = (self.cp_liquid[i], self.cp_gas[i]);
            self.cap_fluid_start[i] = mq * cq + mp * cp;
            self.cap_fluid_end[i] = (mq_end * cq + mp_end * cp).max(0.0);
        }
        // Slow path only on failure: find the first offending VP for the message.
        let negative = || {
            (0..nf).find(|&i| {
                let (mq, mp) = (state.liquid_mass[i], state.gas_mass[i]);
                (mq + dt * self.dm_liquid[i] < -1e-12 * mq)
                    | (mp + dt * self.dm_gas[i] < -1e-12 * mp)
            })
        };
        if let Some(vp) = any_negative.then(negative).flatten() {
            let (mq, mp) = (state.liquid_mass[vp], state.gas_mass[vp]);
            let mq_end = mq + dt * self.dm_liquid[vp];
            let (phase, mass, mass_before) = if mq_end < -1e-12 * mq {
                ("liquid", mq_end, mq)
            } else {
                ("gas", mp + dt * self.dm_gas[vp], mp)
            };
            return Err(ThermoError::NegativeMass {
                vp,
                phase,
                mass,
                mass_before,
                dt,
            });
        }
        Ok(())
    }

    /// Solid capacities, conductivities and solid–solid conductances.
    fn prepare_solid<P: PropertyHooks + ?Sized>(
        &mut self,
        graph: &ThermalGraph,
        props: &P,
        state: &ThermalState,
        constant: bool,
    ) -> Result<(), ThermoError> {
        let ns = graph.n_solid();
        let t = graph.thickness;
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
        refill(&mut self.gsum_solid_internal, ns);
        let sf = &graph.solid_faces;
        let nsf = sf.a.len();
        self.g_solid_face.resize(nsf, 0.0);
        for k in 0..nsf {
            let (a, b) = (sf.a[k] as usize, sf.b[k] as usize);
            let r = sf.dist_a[k] / self.lambda_solid[a] + sf.dist_b[k] / self.lambda_solid[b];
            let g = sf.length[k] * t / r;
            self.g_solid_face[k] = g;
            self.gsum_solid_internal[a] += g;
            self.gsum_solid_internal[b] += g;
        }
        self.cached_topology = None;
        Ok(())
    }

    /// Geometric factors of the channels.
    fn prepare_channels(&mut self, graph: &ThermalGraph) {
        let t = graph.thickness;
        let ch = &graph.channels;
        self.geo_channel.clear();
        self.geo_channel.extend(
            ch.width
                .iter()
                .zip(&ch.length)
                .map(|(w, l)| 2.0 * w * t / l),
        );
        self.cached_channels = None;
    }

    /// Geometric factors of the exchange faces and the inverse solid capacities.
    fn prepare_exchange(&mut self, graph: &ThermalGraph) {
        let t = graph.thickness;
        let ex = &graph.exchange;
        let ne = ex.solid.len();
        self.ex_solid_r.resize(ne, 0.0);
        self.ex_fluid_d.resize(ne, 0.0);
        for k in 0..ne {
            let area = ex.length[k] * t;
            if area > 0.0 {
                let s = ex.solid[k] as usize;
                self.ex_solid_r[k] = ex.dist_solid[k] / (self.lambda_solid[s] * area);
                self.ex_fluid_d[k] = ex.dist_fluid[k] / area;
            } else {
                // A zero-length segment conducts nothing: G = 1/∞ = 0.
                self.ex_solid_r[k] = f64::INFINITY;
                self.ex_fluid_d[k] = 0.0;
            }
        }
        self.inv_cap_solid.clear();
        self.inv_cap_solid
            .extend(self.cap_solid.iter().map(|c| 1.0 / c));
    }

    /// Mark the cached coefficients as valid for `(graph_id, topology_id)` (constant
    /// properties only).
    pub fn mark_cached(&mut self, id: (u64, u64)) {
        self.cached_channels = Some(id.0);
        self.cached_topology = Some(id.1);
    }
}

fn check_capacity(v: &[f64], allow_zero: bool) -> Result<(), ThermoError> {
    crate::graph::check_positive("solid heat capacity (area·t·ρc, hook)", v, allow_zero)
}

fn check_conductivity(field: &'static str, v: &[f64]) -> Result<(), ThermoError> {
    crate::graph::check_positive(field, v, false)
}
