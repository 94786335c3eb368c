//! Per-step coefficients, evaluated once at the step's initial temperatures (lagged properties):
//! heat capacities, conductivities, face conductances, mass-rate divergences, and the per-cell
//! sums the stability limits need.

use crate::capacity::{fluid_cp, solid_capacity};
use crate::error::ThermoError;
use crate::fluxes::FluidFluxes;
use crate::graph::{CellSide, ThermalGraph};
use crate::limits::{self, InverseMax, LimitAccumulator, StabilityLimits};
use crate::properties::PropertyHooks;
use crate::rates::{channel_advection, reservoir_advection, Rates};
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
    /// Net liquid and gas mass inflow rate per VP \[kg/s\].
    pub dm_liquid: Vec<f64>,
    pub dm_gas: Vec<f64>,
    /// Σ of heat-capacity rates `|ṁ| c_p` leaving and entering each VP [W/K].
    pub throughput: Vec<f64>,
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
    /// Graph identity and liquid fractions the fluid-side conductances (`λ_eff`, `g_channel`,
    /// `g_exchange`, `g_dirichlet`, `gsum_*`) and `solid_limit` were computed for (constant
    /// properties only).
    pub cached_conductances: Option<u64>,
    pub cached_alpha: Vec<f64>,
    /// The solid cells' part of the stability limits (depends on the conductances only).
    pub solid_limit: InverseMax,
    /// Per-VP accumulators of the fused channel sweep.
    pub acc: Vec<VpAccumulator>,
    /// `acc` is all zeros and `n_fluid` long (the single-step path's update leaves it so, which
    /// saves zeroing it in a separate pass).
    pub acc_zeroed: bool,
    /// Face conductances [W/K].
    pub g_channel: Vec<f64>,
    pub g_solid_face: Vec<f64>,
    pub g_exchange: Vec<f64>,
    pub g_dirichlet: Vec<f64>,
    /// Reservoir `c_p` at the reservoir temperature, per link.
    pub cp_res_liquid: Vec<f64>,
    pub cp_res_gas: Vec<f64>,
}

/// Per-VP sums of the channel sweep [kg/s, W/K, W].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct VpAccumulator {
    pub dm_liquid: f64,
    pub dm_gas: f64,
    /// Σ |ṁ| c_p over the VP's channels and links, both directions [W/K].
    pub thr: f64,
    /// Σ ṁ c_p into the VP (signed) [W/K].
    pub net: f64,
    pub adv: f64,
    pub cond: f64,
}

impl VpAccumulator {
    /// The heat-capacity rates leaving and entering the VP [W/K], `(thr ∓ net)/2`. Summing
    /// `|p|` and `p` per face is cheaper than splitting every face's rate into its leaving and
    /// entering parts; both are ≥ 0 (`thr ≥ |net|` holds in floating point too: the two sums
    /// add `|p|` and `p` in the same order and rounding is monotone), and a VP that only
    /// receives gets exactly 0 leaving (`net` and `thr` then add the same numbers).
    #[inline]
    pub fn out_in(&self) -> (f64, f64) {
        (0.5 * (self.thr - self.net), 0.5 * (self.thr + self.net))
    }

    /// Add a face's heat-capacity rate `p = ṁ c_p` into the VP [W/K].
    #[inline]
    pub fn add_capacity_rate(&mut self, p: f64) {
        self.thr += p.abs();
        self.net += p;
    }
}

/// `(upstream, downstream)` cells of a channel `a → b` carrying mass flux `f`, without a branch.
#[inline]
pub(crate) fn upwind(f: f64, a: usize, b: usize) -> (usize, usize) {
    let ends = [b, a];
    let pos = usize::from(f >= 0.0);
    (ends[pos], ends[1 - pos])
}

/// `a` and `b` hold the same bits (a branch-free fold that vectorises; `==` on `f64` slices
/// compares element by element with two branches each, for NaN).
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .fold(true, |same, (x, y)| same & (x.to_bits() == y.to_bits()))
}

/// Size `v` to `n` zeros (`fill` compiles to a memset; `clear` + `resize` writes element-wise).
fn refill(v: &mut Vec<f64>, n: usize) {
    v.resize(n, 0.0);
    v.fill(0.0);
}

/// What the fused pass of [`Coefficients::prepare`] also computes: the rates of the step's first
/// sub-step at the state's temperatures (which are the first sub-step's), so the explicit step
/// needs no second sweep over the faces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FirstRates {
    /// Coefficients and limits only.
    None,
    /// Also the advection rates (the implicit scheme solves conduction itself).
    Advection,
    /// Also advection and all conduction rates (the explicit scheme).
    All,
}

impl Coefficients {
    /// Heat capacities, conductivities and face conductances (everything that does not depend on
    /// the fluxes). With constant properties the solid capacities, conductivities and solid–solid
    /// conductances depend on the geometry only and are reused while the graph keeps its topology
    /// identity; the fluid-side conductances (which follow `λ_eff(α_q)`) while the graph keeps its
    /// identity and the liquid fractions are bit-identical to the previous call's. The liquid
    /// fractions are range-checked here when they are used (a cached set was checked before).
    pub fn refresh<P: PropertyHooks + ?Sized>(
        &mut self,
        graph: &ThermalGraph,
        graph_id: (u64, u64),
        props: &P,
        state: &ThermalState,
        fluxes: &FluidFluxes<'_>,
    ) -> Result<(), ThermoError> {
        let nf = graph.n_fluid;
        let t = graph.thickness;
        let mat = &graph.fluid_material;
        let constant = props.is_constant();
        if !(constant && self.cached_topology == Some(graph_id.1)) {
            self.prepare_solid(graph, props, state, constant)?;
            self.prepare_exchange(graph);
        }
        if !(constant && self.cached_channels == Some(graph_id.0)) {
            self.prepare_channels(graph);
        }
        if constant {
            self.mark_cached(graph_id);
        }
        // Fluid-side conductances: λ_eff (Eq. 34) and every conductance and sum that depends on
        // it. Reused when nothing they depend on changed (a stagnant or slowly drained specimen
        // between two flow updates of α_q, a benchmark); recomputed otherwise.
        let reuse_g = constant
            && self.cached_conductances == Some(graph_id.0)
            && same_bits(&self.cached_alpha, fluxes.liquid_fraction);
        if reuse_g {
            return Ok(());
        }
        fluxes.validate_liquid_fraction()?;
        self.cached_conductances = None;
        self.lambda_fluid.resize(nf, 0.0);
        self.inv_lambda_fluid.resize(nf, 0.0);
        if constant {
            let (lq, lp) = (mat.conductivity_liquid, mat.conductivity_gas);
            for (l, &a) in self.lambda_fluid.iter_mut().zip(fluxes.liquid_fraction) {
                *l = a * lq + (1.0 - a) * lp;
            }
        } else {
            for i in 0..nf {
                let ti = state.fluid_temperature[i];
                let a = fluxes.liquid_fraction[i];
                self.lambda_fluid[i] = a * props.conductivity_liquid(mat.conductivity_liquid, ti)
                    + (1.0 - a) * props.conductivity_gas(mat.conductivity_gas, ti);
            }
            check_conductivity("fluid conductivity λ_eff (hook)", &self.lambda_fluid)?;
        }
        for (inv, l) in self.inv_lambda_fluid.iter_mut().zip(&self.lambda_fluid) {
            *inv = 1.0 / l;
        }
        self.gsum_solid.clear();
        self.gsum_solid.extend_from_slice(&self.gsum_solid_internal);
        refill(&mut self.gsum_fluid, nf);
        // Channels: harmonic mean of the two cells' λ_eff (two equal halves L/2 in series).
        let ch = &graph.channels;
        let nc = ch.a.len();
        self.g_channel.resize(nc, 0.0);
        {
            let (ca, cb) = (&ch.a[..nc], &ch.b[..nc]);
            let (geo, gch) = (&self.geo_channel[..nc], &mut self.g_channel[..nc]);
            let (inv, gsum) = (&self.inv_lambda_fluid[..nf], &mut self.gsum_fluid[..nf]);
            for k in 0..nc {
                let (a, b) = (ca[k] as usize, cb[k] as usize);
                let g = geo[k] / (inv[a] + inv[b]);
                gch[k] = g;
                gsum[a] += g;
                gsum[b] += g;
            }
        }
        // Exchange faces: two half-cell resistances in series, λ_eff on the fluid side.
        let ex = &graph.exchange;
        self.g_exchange.resize(ex.solid.len(), 0.0);
        for k in 0..ex.solid.len() {
            let (s, f) = (ex.solid[k] as usize, ex.fluid[k] as usize);
            let g = 1.0 / (self.ex_solid_r[k] + self.ex_fluid_d[k] * self.inv_lambda_fluid[f]);
            self.g_exchange[k] = g;
            self.gsum_solid[s] += g;
            self.gsum_fluid[f] += g;
        }
        // Dirichlet faces: one half-cell resistance.
        let d = &graph.dirichlet;
        self.g_dirichlet.resize(d.cell.len(), 0.0);
        for k in 0..d.cell.len() {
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
        self.solid_limit = limits::solid_part(&self.cap_solid, &self.gsum_solid);
        if constant {
            self.cached_conductances = Some(graph_id.0);
            self.cached_alpha.clear();
            self.cached_alpha.extend_from_slice(fluxes.liquid_fraction);
        }
        Ok(())
    }

    /// Evaluate everything for a step of length `dt` and return the explicit limits (the
    /// general path: any properties, any number of sub-steps; see [`Coefficients::refresh`] for
    /// what is cached). The graph is valid and the state and fluxes have been checked against it.
    /// `first` selects the rates of the first sub-step computed into `rates` in the same sweep
    /// (`rates` is untouched with [`FirstRates::None`]).
    pub fn prepare<P: PropertyHooks + ?Sized>(
        &mut self,
        graph: &ThermalGraph,
        graph_id: (u64, u64),
        props: &P,
        state: &ThermalState,
        fluxes: &FluidFluxes<'_>,
        dt: f64,
        first: FirstRates,
        rates: &mut Rates,
    ) -> Result<StabilityLimits, ThermoError> {
        let nf = graph.n_fluid;
        let ns = graph.n_solid();
        let tr = graph.t_ref;
        let mat = &graph.fluid_material;
        let constant = props.is_constant();

        // Fluid cells: c_p per phase.
        self.cp_liquid.resize(nf, 0.0);
        self.cp_gas.resize(nf, 0.0);
        if constant {
            self.cp_liquid.fill(mat.cp_liquid);
            self.cp_gas.fill(mat.cp_gas);
        } else {
            for i in 0..nf {
                let (cq, cp) = fluid_cp(graph, props, state.fluid_temperature[i]);
                self.cp_liquid[i] = cq;
                self.cp_gas[i] = cp;
            }
            crate::graph::check_positive("liquid c_p (hook)", &self.cp_liquid, false)?;
            crate::graph::check_positive("gas c_p (hook)", &self.cp_gas, false)?;
        }
        self.refresh(graph, graph_id, props, state, fluxes)?;

        // Per-VP accumulators of the channel sweep, interleaved (one cache line and one bounds
        // check per channel end instead of six); unpacked into the SoA arrays in the VP sweep.
        self.acc.clear();
        self.acc.resize(nf, VpAccumulator::default());
        self.acc_zeroed = false;
        if first != FirstRates::None {
            rates.reset_fused(nf, ns);
        }
        let (tf, ts) = (
            &state.fluid_temperature[..nf],
            &state.solid_temperature[..ns],
        );

        // One sweep over the channels: mass divergence, heat-capacity rates, and the first
        // sub-step's advection and conduction. Monomorphised per case so the hot loop carries no
        // flags (`CP`: constant c_p, read as a scalar instead of per VP).
        let all = first == FirstRates::All;
        match (constant, all) {
            (true, true) => self.channel_pass::<true, true>(graph, fluxes, tf),
            (true, false) => self.channel_pass::<true, false>(graph, fluxes, tf),
            (false, true) => self.channel_pass::<false, true>(graph, fluxes, tf),
            (false, false) => self.channel_pass::<false, false>(graph, fluxes, tf),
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
            let acc = &mut self.acc[v];
            acc.dm_liquid += fq;
            acc.dm_gas += fp;
            for (f, c_res, c_vp) in [(fq, cq, self.cp_liquid[v]), (fp, cp, self.cp_gas[v])] {
                // Inflow at the reservoir's c_p, outflow at the VP's.
                acc.add_capacity_rate(f * if f >= 0.0 { c_res } else { c_vp });
            }
            if first != FirstRates::None {
                let tres = res.temperature[r];
                let wq = reservoir_advection(fq, cq, tres, self.cp_liquid[v], tf[v], tr);
                let wp = reservoir_advection(fp, cp, tres, self.cp_gas[v], tf[v], tr);
                let w = wq + wp;
                acc.adv += w;
                rates.reservoir += w;
            }
        }
        // Fluid–solid exchange: two half-cell resistances in series, λ_eff on the fluid side.
        if first == FirstRates::All {
            self.exchange_pass(graph, tf, ts, rates);
            rates.add_solid_conduction(graph, self, ts);
        }
        // VP heat capacities at both ends of the step, mass positivity and the limits, in one
        // sweep over the VPs, which also unpacks the accumulators.
        for v in [
            &mut self.dm_liquid,
            &mut self.dm_gas,
            &mut self.throughput,
            &mut self.cap_fluid_start,
            &mut self.cap_fluid_end,
        ] {
            v.resize(nf, 0.0);
        }
        let mut any_negative = false;
        let mut lim = LimitAccumulator::default();
        {
            let acc = &self.acc[..nf];
            let (mq0, mp0) = (&state.liquid_mass[..nf], &state.gas_mass[..nf]);
            let (cpl, cpg, gsum) = (
                &self.cp_liquid[..nf],
                &self.cp_gas[..nf],
                &self.gsum_fluid[..nf],
            );
            let (dml, dmg) = (&mut self.dm_liquid[..nf], &mut self.dm_gas[..nf]);
            let thr = &mut self.throughput[..nf];
            let (cs, ce) = (
                &mut self.cap_fluid_start[..nf],
                &mut self.cap_fluid_end[..nf],
            );
            for i in 0..nf {
                let a = acc[i];
                let (mq, mp) = (mq0[i], mp0[i]);
                let mq_end = mq + dt * a.dm_liquid;
                let mp_end = mp + dt * a.dm_gas;
                // Round-off allowance: a flow step that drains a VP exactly leaves
                // |m_end| ≲ 1e-15 m.
                any_negative |= (mq_end < -1e-12 * mq) | (mp_end < -1e-12 * mp);
                let (cq, cp) = (cpl[i], cpg[i]);
                let c0 = mq * cq + mp * cp;
                let c1 = (mq_end * cq + mp_end * cp).max(0.0);
                cs[i] = c0;
                ce[i] = c1;
                dml[i] = a.dm_liquid;
                dmg[i] = a.dm_gas;
                thr[i] = a.thr;
                let (out, inn) = a.out_in();
                lim.offer_fluid(c0, c1, out, inn, gsum[i], i);
            }
            if first != FirstRates::None {
                let (adv, cond) = (&mut rates.adv_fluid[..nf], &mut rates.cond_fluid[..nf]);
                for i in 0..nf {
                    adv[i] = acc[i].adv;
                    cond[i] = acc[i].cond;
                }
            }
        }
        if first == FirstRates::All {
            // After the channels' conduction, as in the sub-step kernels' face order.
            rates.add_dirichlet_conduction(graph, self, tf, ts);
        }
        if any_negative {
            if let Some(err) = negative_mass(state, &self.dm_liquid, &self.dm_gas, dt) {
                return Err(err);
            }
        }
        // Solid cells come after the VPs (first cell wins ties, as in a single ordered sweep).
        lim.diffusion.merge(&self.solid_limit);
        lim.combined.merge(&self.solid_limit);
        Ok(lim.finish())
    }

    /// The channel sweep of [`Coefficients::prepare`] into `self.acc` (see [`channel_scatter`]).
    fn channel_pass<const CP: bool, const ALL: bool>(
        &mut self,
        graph: &ThermalGraph,
        fluxes: &FluidFluxes<'_>,
        tf: &[f64],
    ) {
        let (g, cpl, cpg) = (&self.g_channel, &self.cp_liquid, &self.cp_gas);
        channel_scatter::<CP, ALL>(graph, fluxes, tf, g, cpl, cpg, &mut self.acc);
    }

    /// The exchange-face sweep of [`Coefficients::prepare`]: the first sub-step's exchange rates.
    fn exchange_pass(&self, graph: &ThermalGraph, tf: &[f64], ts: &[f64], rates: &mut Rates) {
        let (ef, es) = (&mut rates.exch_fluid, &mut rates.exch_solid);
        crate::rates::scatter_exchange(graph, &self.g_exchange, tf, ts, ef, es);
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

/// The [`ThermoError::NegativeMass`] of the first VP whose mass `m + dt·ṁ` would fall below
/// round-off (slow path, only after a sweep flagged one).
pub(crate) fn negative_mass(
    state: &ThermalState,
    dm_liquid: &[f64],
    dm_gas: &[f64],
    dt: f64,
) -> Option<ThermoError> {
    let below = |m: f64, dm: f64| m + dt * dm < -1e-12 * m;
    let vp = (0..dm_liquid.len()).find(|&i| {
        below(state.liquid_mass[i], dm_liquid[i]) | below(state.gas_mass[i], dm_gas[i])
    })?;
    let (mq, mp) = (state.liquid_mass[vp], state.gas_mass[vp]);
    let (phase, mass, mass_before) = if below(mq, dm_liquid[vp]) {
        ("liquid", mq + dt * dm_liquid[vp], mq)
    } else {
        ("gas", mp + dt * dm_gas[vp], mp)
    };
    Some(ThermoError::NegativeMass {
        vp,
        phase,
        mass,
        mass_before,
        dt,
    })
}

/// The channel sweep into the per-VP accumulators `acc` (channel conductances `g_channel`,
/// per-VP `c_p` in `cp_liquid`, `cp_gas`): `CP` reads constant `c_p` as scalars instead (the
/// arrays may then be empty), `ALL` adds the first sub-step's conduction (advection is always
/// accumulated: it is needed by both schemes and harmless for the limits). Shared by the general
/// path and the single-step path, so both add the same terms in the same order.
pub(crate) fn channel_scatter<const CP: bool, const ALL: bool>(
    graph: &ThermalGraph,
    fluxes: &FluidFluxes<'_>,
    tf: &[f64],
    g_channel: &[f64],
    cp_liquid: &[f64],
    cp_gas: &[f64],
    acc: &mut [VpAccumulator],
) {
    let tr = graph.t_ref;
    let ch = &graph.channels;
    let nc = ch.a.len();
    let nf = graph.n_fluid;
    let (ca, cb) = (&ch.a[..nc], &ch.b[..nc]);
    let (fql, fgl) = (&fluxes.channel_liquid[..nc], &fluxes.channel_gas[..nc]);
    let gch = &g_channel[..nc];
    // Per-VP c_p only without `CP` (the single-step path leaves them unfilled).
    let (cpl, cpg) = (cp_liquid, cp_gas);
    let (cq_const, cp_const) = (graph.fluid_material.cp_liquid, graph.fluid_material.cp_gas);
    // Exact-length slices: one bounds check per channel end covers both arrays.
    let (acc, tf) = (&mut acc[..nf], &tf[..nf]);
    for k in 0..nc {
        let (a, b) = (ca[k] as usize, cb[k] as usize);
        let g = gch[k];
        let (fq, fp) = (fql[k], fgl[k]);
        let (ta, tb) = (tf[a], tf[b]);
        let (cq, cp) = if CP {
            (cq_const, cp_const)
        } else {
            (cpl[upwind(fq, a, b).0], cpg[upwind(fp, a, b).0])
        };
        // Heat-capacity rates a → b [W/K] (negative: b → a) and the upwind temperatures
        // (`f ≥ 0 → a`). Everything by selects and max: flux signs in channel order are
        // unpredictable, so branches would mispredict.
        let (pq, pp) = (fq * cq, fp * cp);
        let tq = if fq >= 0.0 { ta } else { tb };
        let tp = if fp >= 0.0 { ta } else { tb };
        let w = channel_advection(fq, cq, tq, fp, cp, tp, tr);
        // Heat-capacity rates: the channel's throughput `|pq| + |pp|` at both ends, its net
        // rate `pq + pp` out of a and into b (see [`VpAccumulator::out_in`]).
        let thr = pq.abs() + pp.abs();
        let net = pq + pp;
        let q = if ALL { g * (ta - tb) } else { 0.0 };
        let ea = &mut acc[a];
        ea.dm_liquid -= fq;
        ea.dm_gas -= fp;
        ea.thr += thr;
        ea.net -= net;
        ea.adv -= w;
        if ALL {
            ea.cond -= q;
        }
        let eb = &mut acc[b];
        eb.dm_liquid += fq;
        eb.dm_gas += fp;
        eb.thr += thr;
        eb.net += net;
        eb.adv += w;
        if ALL {
            eb.cond += q;
        }
    }
}
