//! The heat step: explicit (Eqs. 39, 49) or backward-Euler conduction, with computed limits and
//! automatic sub-cycling, exact energy bookkeeping and per-cell power outputs.

use serde::{Deserialize, Serialize};

use crate::capacity::{fluid_capacity, solid_capacity, temperature_from_energy};
use crate::coefficients::{negative_mass, Coefficients, FirstRates};
use crate::error::{CellId, LimitKind, ThermoError};
use crate::explicit;
use crate::fluxes::FluidFluxes;
use crate::graph::ThermalGraph;
use crate::implicit::ImplicitSystem;
use crate::implicit_advection::ImplicitAdvection;
use crate::limits::StabilityLimits;
use crate::options::{HeatOptions, Scheme};
use crate::properties::PropertyHooks;
use crate::rates::Rates;
use crate::state::ThermalState;
use crate::valid::ValidGraph;

/// Per-cell heat powers \[W\] averaged over the last step (positive = heat into the cell); the
/// paper's Figs. 10 and 16 plot fluid advection, fluid diffusion and grain diffusion.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CellPowers {
    /// Net advected enthalpy into each VP (channels and reservoir links).
    pub fluid_advection: Vec<f64>,
    /// Conduction into each VP from other VPs (T2T, S2S) and Dirichlet faces.
    pub fluid_conduction: Vec<f64>,
    /// Conduction into each VP from the solid cells it borders.
    pub fluid_exchange: Vec<f64>,
    /// Conduction into each solid cell from solid cells (same grain and across contacts) and
    /// Dirichlet faces.
    pub solid_conduction: Vec<f64>,
    /// Conduction into each solid cell from the VPs it borders.
    pub solid_exchange: Vec<f64>,
}

impl CellPowers {
    /// Total fluid diffusion power per VP: `fluid_conduction + fluid_exchange` \[W\].
    pub fn fluid_diffusion(&self) -> Vec<f64> {
        self.fluid_conduction
            .iter()
            .zip(&self.fluid_exchange)
            .map(|(a, b)| a + b)
            .collect()
    }

    /// Total solid diffusion power per solid cell: `solid_conduction + solid_exchange` \[W\].
    pub fn solid_diffusion(&self) -> Vec<f64> {
        self.solid_conduction
            .iter()
            .zip(&self.solid_exchange)
            .map(|(a, b)| a + b)
            .collect()
    }
}

/// What a step did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepReport {
    /// The step \[s\].
    pub dt: f64,
    /// Sub-steps taken.
    pub substeps: usize,
    /// Sub-step length \[s\].
    pub dt_sub: f64,
    /// The explicit limits at the start of the step.
    pub limits: StabilityLimits,
    /// The limit that governed sub-cycling.
    pub governing: LimitKind,
    /// CG iterations summed over sub-steps (0 for the explicit scheme).
    pub cg_iterations: usize,
    /// Gauss–Seidel sweeps of the implicit advection (`Scheme::Implicit`; 1 when the fluxes
    /// have no cycle, 0 for the other schemes).
    pub advection_sweeps: usize,
    /// Enthalpy brought in by reservoir links during the step \[J\].
    pub reservoir_energy: f64,
    /// Heat conducted in through Dirichlet faces during the step \[J\].
    pub boundary_energy: f64,
}

/// The heat solver: options plus reusable work arrays (no allocation per step once sized).
#[derive(Debug, Clone, Default)]
pub struct HeatSolver {
    options: HeatOptions,
    coef: Coefficients,
    rates: Rates,
    system: ImplicitSystem,
    advection: ImplicitAdvection,
    /// VP temperatures after the implicit advection \[K\].
    t_adv: Vec<f64>,
    powers: CellPowers,
    tf_new: Vec<f64>,
    ts_new: Vec<f64>,
    /// The single-step path's powers while the step may still be rejected; swapped into
    /// `powers` when it succeeds (so a rejected step leaves the last step's powers).
    next_powers: CellPowers,
}

/// Cells from which the single-step explicit path splits its sweeps over two threads (below,
/// the `rayon::join` hand-over costs more than half a sweep).
const PARALLEL_CELLS: usize = 4096;

/// Size `v` to `n` zeros (`fill` compiles to a memset; `clear` + `resize` writes element-wise).
fn zeroed(v: &mut Vec<f64>, n: usize) {
    v.resize(n, 0.0);
    v.fill(0.0);
}

fn check_finite(cells: &[f64], id: fn(usize) -> CellId) -> Result<(), ThermoError> {
    if cells.iter().fold(true, |acc, x| acc & x.is_finite()) {
        return Ok(());
    }
    let i = cells.iter().position(|x| !x.is_finite()).unwrap_or(0);
    Err(ThermoError::NonFinite {
        cell: id(i),
        value: cells[i],
    })
}

impl HeatSolver {
    /// A solver with validated options.
    pub fn new(options: HeatOptions) -> Result<Self, ThermoError> {
        options.validate()?;
        Ok(Self {
            options,
            ..Self::default()
        })
    }

    /// The options.
    pub fn options(&self) -> &HeatOptions {
        &self.options
    }

    /// Per-cell powers of the last step.
    pub fn powers(&self) -> &CellPowers {
        &self.powers
    }

    /// The explicit stability limits a step of length `dt` would see (the VP heat capacity at the
    /// step end enters through `dt`).
    pub fn limits<P: PropertyHooks + ?Sized>(
        &mut self,
        graph: &ValidGraph,
        props: &P,
        state: &ThermalState,
        fluxes: &FluidFluxes<'_>,
        dt: f64,
    ) -> Result<StabilityLimits, ThermoError> {
        self.check_inputs(graph, state, fluxes, dt)?;
        self.prepare(graph, props, state, fluxes, dt, FirstRates::None)
    }

    /// Coefficients and limits, plus the first sub-step's rates selected by `first`.
    fn prepare<P: PropertyHooks + ?Sized>(
        &mut self,
        graph: &ValidGraph,
        props: &P,
        state: &ThermalState,
        fluxes: &FluidFluxes<'_>,
        dt: f64,
        first: FirstRates,
    ) -> Result<StabilityLimits, ThermoError> {
        let ids = (graph.id(), graph.topology_id());
        let limits =
            self.coef
                .prepare(graph, ids, props, state, fluxes, dt, first, &mut self.rates)?;
        if props.is_constant() {
            self.coef.mark_cached(ids);
        }
        Ok(limits)
    }

    fn check_inputs(
        &self,
        graph: &ThermalGraph,
        state: &ThermalState,
        fluxes: &FluidFluxes<'_>,
        dt: f64,
    ) -> Result<(), ThermoError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ThermoError::InvalidTimeStep { dt });
        }
        state.check_shape(graph)?;
        fluxes.validate(graph)
    }

    /// Advance `state` by `dt` \[s\] with the flow's mass fluxes (advection) and conduction.
    /// Sub-cycles in equal sub-steps below `safety ×` the governing limit, or refuses with
    /// [`ThermoError::StepAboveLimit`] when sub-cycling is off. The VP masses in `state` advance
    /// by `dt·Σ ṁ`; energy crossing reservoir links and Dirichlet faces goes to `state.ledger`.
    /// Input and limit errors leave the state unchanged; a numerical failure after sub-stepping
    /// began ([`ThermoError::SolverNotConverged`], [`ThermoError::TemperatureInversion`],
    /// [`ThermoError::NonFinite`]) leaves it partially advanced, to be discarded (it is updated in
    /// place: copying it every step would cost as much as the step).
    pub fn step<P: PropertyHooks + ?Sized>(
        &mut self,
        graph: &ValidGraph,
        props: &P,
        state: &mut ThermalState,
        fluxes: &FluidFluxes<'_>,
        dt: f64,
    ) -> Result<StepReport, ThermoError> {
        if self.options.scheme == Scheme::Explicit && props.is_constant() {
            if let Some(report) = self.single_explicit_step(graph, state, fluxes, dt)? {
                return Ok(report);
            }
            // The step must be sub-cycled: the general path below (the single-step path left
            // the state untouched).
        }
        self.check_inputs(graph, state, fluxes, dt)?;
        // The fused coefficient sweep also computes the first sub-step's rates: the explicit
        // scheme needs advection and conduction, the implicit one advection only.
        let (governing, first) = match self.options.scheme {
            Scheme::Explicit => (LimitKind::Combined, FirstRates::All),
            Scheme::ImplicitConduction | Scheme::Implicit => {
                (LimitKind::Advection, FirstRates::Advection)
            }
        };
        let limits = self.prepare(graph, props, state, fluxes, dt, first)?;
        let graph: &ThermalGraph = graph;
        // The fully implicit scheme has no limit: the limits are only reported.
        let substeps = if self.options.scheme == Scheme::Implicit {
            1
        } else {
            self.substeps(&limits, governing, dt)?
        };
        let dt_sub = dt / substeps as f64;

        let work = state;
        let nf = graph.n_fluid;
        let ns = graph.n_solid();
        let p = &mut self.powers;
        if substeps > 1 {
            zeroed(&mut p.fluid_advection, nf);
            zeroed(&mut p.fluid_conduction, nf);
            zeroed(&mut p.fluid_exchange, nf);
            zeroed(&mut p.solid_conduction, ns);
            zeroed(&mut p.solid_exchange, ns);
        }
        let mut cg_iterations = 0;
        let mut advection_sweeps = 0;
        let (mut reservoir_energy, mut boundary_energy) = (0.0, 0.0);
        let mut finite = true;
        for sub in 0..substeps {
            if sub > 0 {
                // The first sub-step's rates came with the coefficients; later ones start from
                // the advanced temperatures.
                self.rates.reset(nf, ns);
                self.rates
                    .add_advection(graph, &self.coef, fluxes, &work.fluid_temperature);
            }
            match self.options.scheme {
                Scheme::Explicit => {
                    if sub > 0 {
                        self.rates.add_conduction(
                            graph,
                            &self.coef,
                            &work.fluid_temperature,
                            &work.solid_temperature,
                        );
                    }
                    finite &= self.apply_explicit(graph, work, dt, dt_sub);
                }
                Scheme::ImplicitConduction => {
                    self.advance_masses(work, dt_sub);
                    cg_iterations += self.implicit_conduction(graph, work, dt_sub)?;
                    self.apply_rates(graph, work, dt, dt_sub);
                }
                Scheme::Implicit => {
                    self.advance_masses(work, dt_sub);
                    // Then conduction as above, with the advection rates in its right-hand side.
                    advection_sweeps += self.implicit_advection(graph, fluxes, work, dt_sub)?;
                    cg_iterations += self.implicit_conduction(graph, work, dt_sub)?;
                    self.apply_rates(graph, work, dt, dt_sub);
                }
            }
            reservoir_energy += dt_sub * self.rates.reservoir;
            boundary_energy += dt_sub * self.rates.boundary;
            let (r, p) = (&mut self.rates, &mut self.powers);
            if substeps == 1 {
                // The rates of the only sub-step are the powers: hand the buffers over.
                std::mem::swap(&mut p.fluid_advection, &mut r.adv_fluid);
                std::mem::swap(&mut p.fluid_conduction, &mut r.cond_fluid);
                std::mem::swap(&mut p.fluid_exchange, &mut r.exch_fluid);
                std::mem::swap(&mut p.solid_conduction, &mut r.cond_solid);
                std::mem::swap(&mut p.solid_exchange, &mut r.exch_solid);
                continue;
            }
            for (acc, src) in [
                (&mut p.fluid_advection, &r.adv_fluid),
                (&mut p.fluid_conduction, &r.cond_fluid),
                (&mut p.fluid_exchange, &r.exch_fluid),
                (&mut p.solid_conduction, &r.cond_solid),
                (&mut p.solid_exchange, &r.exch_solid),
            ] {
                for (a, s) in acc.iter_mut().zip(src.iter()) {
                    *a += s;
                }
            }
        }
        if substeps > 1 {
            let inv_n = 1.0 / substeps as f64;
            let p = &mut self.powers;
            for v in [
                &mut p.fluid_advection,
                &mut p.fluid_conduction,
                &mut p.fluid_exchange,
                &mut p.solid_conduction,
                &mut p.solid_exchange,
            ] {
                v.iter_mut().for_each(|x| *x *= inv_n);
            }
        }
        if !props.is_constant() {
            recover_temperatures(graph, props, work)?;
        }
        // The explicit sweeps fold a finiteness flag; the implicit path and the property
        // recovery are checked here.
        if !(finite && props.is_constant() && self.options.scheme == Scheme::Explicit) {
            check_finite(&work.fluid_temperature, CellId::Fluid)?;
            check_finite(&work.solid_temperature, CellId::Solid)?;
        }
        work.ledger.reservoir += reservoir_energy;
        work.ledger.boundary += boundary_energy;
        work.time += dt;
        Ok(StepReport {
            dt,
            substeps,
            dt_sub,
            limits,
            governing,
            cg_iterations,
            advection_sweeps,
            reservoir_energy,
            boundary_energy,
        })
    }

    /// Advection only, over `dt` \[s\]: the VP masses advance by `dt·Σ ṁ` and the fluid energies
    /// by [`Scheme::Implicit`]'s backward-Euler upwind advection (one step whatever the
    /// throughput, monotone, energy conserved face by face; reservoir enthalpy to
    /// `state.ledger`); no conduction, no fluid–solid exchange, whatever the scheme.
    ///
    /// For a caller that must bring the masses up to date more often than it conducts (the
    /// coupling mixes sliver clusters every step, its heat cadence is `heat_every` steps): the
    /// interval's conduction is left to a later [`HeatSolver::step`] whose `dt` spans it. The
    /// advection depends on the fluxes only through `ṁ·dt`, so that step's fluxes are the
    /// transport since this call divided by its longer `dt`. `state.time` is therefore not
    /// advanced here (it is the time conduction has reached), and the powers of the last
    /// [`HeatSolver::step`] stay what [`HeatSolver::powers`] reports. Errors as `step`'s.
    pub fn advect<P: PropertyHooks + ?Sized>(
        &mut self,
        graph: &ValidGraph,
        props: &P,
        state: &mut ThermalState,
        fluxes: &FluidFluxes<'_>,
        dt: f64,
    ) -> Result<StepReport, ThermoError> {
        self.check_inputs(graph, state, fluxes, dt)?;
        let limits = self.prepare(graph, props, state, fluxes, dt, FirstRates::None)?;
        let graph: &ThermalGraph = graph;
        self.advance_masses(state, dt);
        let sweeps = self.implicit_advection(graph, fluxes, state, dt)?;
        self.apply_rates(graph, state, dt, dt);
        if !props.is_constant() {
            recover_temperatures(graph, props, state)?;
        }
        check_finite(&state.fluid_temperature, CellId::Fluid)?;
        let (reservoir_energy, boundary_energy) =
            (dt * self.rates.reservoir, dt * self.rates.boundary);
        state.ledger.reservoir += reservoir_energy;
        state.ledger.boundary += boundary_energy;
        Ok(StepReport {
            dt,
            substeps: 1,
            dt_sub: dt,
            limits,
            governing: LimitKind::Advection,
            cg_iterations: 0,
            advection_sweeps: sweeps,
            reservoir_energy,
            boundary_energy,
        })
    }

    /// Equal sub-steps needed below `safety ×` the governing limit, or the refusal.
    fn substeps(
        &self,
        limits: &StabilityLimits,
        governing: LimitKind,
        dt: f64,
    ) -> Result<usize, ThermoError> {
        substeps(&self.options, limits, governing, dt)
    }

    /// The explicit step with constant properties when it needs one sub-step, in three cell
    /// sweeps ([`crate::explicit`]); `None` (state untouched) when it must be sub-cycled. Same
    /// checks, errors and results as the general path.
    fn single_explicit_step(
        &mut self,
        graph: &ValidGraph,
        state: &mut ThermalState,
        fluxes: &FluidFluxes<'_>,
        dt: f64,
    ) -> Result<Option<StepReport>, ThermoError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ThermoError::InvalidTimeStep { dt });
        }
        state.check_shape(graph)?;
        fluxes.validate_lengths(graph)?;
        fluxes.validate_reservoir_fluxes()?;
        let ids = (graph.id(), graph.topology_id());
        // Validates α_q when the conductances use it; channel fluxes are checked by the sweep.
        self.coef
            .refresh(graph, ids, &crate::ConstantProperties, state, fluxes)?;
        let graph: &ThermalGraph = graph;
        let nf = graph.n_fluid;
        // Two tasks per sweep when asked for, the pool has two threads and the graph is large
        // enough to pay for the hand-over (a few µs per `join`); same bits either way.
        let par = self.options.parallel
            && rayon::current_num_threads() > 1
            && graph.n_fluid + graph.n_solid() >= PARALLEL_CELLS;
        // With two tasks, the solid side's powers are computed beside the channels, into the
        // second buffer (a rejected step must leave the last step's powers). One task computes
        // them after the checks, straight into `powers`: one buffer, less memory streamed
        // (measured −2 % per step).
        let p = par.then_some(&mut self.next_powers);
        let rates = explicit::face_rates(graph, &mut self.coef, state, fluxes, p, par);
        let sweep = explicit::vp_limits(graph, &self.coef, state, dt, par);
        if !sweep.finite {
            // A bad flux (the fluxes' own message), or finite fluxes whose sum overflows.
            fluxes.validate(graph)?;
            let acc = &self.coef.acc;
            let vp = (0..nf)
                .find(|&i| !(acc[i].dm_liquid + acc[i].dm_gas).is_finite())
                .unwrap_or(0);
            return Err(ThermoError::InvalidValue {
                field: "net mass flux into VP (sum of fluxes.channel_*)",
                index: vp,
                value: acc[vp].dm_liquid + acc[vp].dm_gas,
                reason: "must be finite",
            });
        }
        if sweep.negative {
            let acc = &self.coef.acc;
            let dml: Vec<f64> = acc.iter().map(|a| a.dm_liquid).collect();
            let dmg: Vec<f64> = acc.iter().map(|a| a.dm_gas).collect();
            if let Some(err) = negative_mass(state, &dml, &dmg, dt) {
                return Err(err);
            }
        }
        let mut lim = sweep.limits;
        // Solid cells come after the VPs (first cell wins ties, as in a single ordered sweep).
        lim.diffusion.merge(&self.coef.solid_limit);
        lim.combined.merge(&self.coef.solid_limit);
        let limits = lim.finish();
        let governing = LimitKind::Combined;
        if substeps(&self.options, &limits, governing, dt)? > 1 {
            return Ok(None);
        }
        let finite = if par {
            let p = &mut self.next_powers;
            let finite = explicit::update(graph, &mut self.coef, state, dt, p, par);
            std::mem::swap(&mut self.powers, &mut self.next_powers);
            finite
        } else {
            let p = &mut self.powers;
            explicit::solid_rates(graph, &self.coef, state, p);
            explicit::update(graph, &mut self.coef, state, dt, p, par)
        };
        if !finite {
            check_finite(&state.fluid_temperature, CellId::Fluid)?;
            check_finite(&state.solid_temperature, CellId::Solid)?;
        }
        // As the general path: `0 + dt·rate` for the one sub-step.
        let (reservoir_energy, boundary_energy) = (dt * rates.reservoir, dt * rates.boundary);
        state.ledger.reservoir += reservoir_energy;
        state.ledger.boundary += boundary_energy;
        state.time += dt;
        Ok(Some(StepReport {
            dt,
            substeps: 1,
            dt_sub: dt,
            limits,
            governing,
            cg_iterations: 0,
            advection_sweeps: 0,
            reservoir_energy,
            boundary_energy,
        }))
    }

    fn advance_masses(&self, work: &mut ThermalState, dt_sub: f64) {
        for i in 0..work.liquid_mass.len() {
            work.liquid_mass[i] += dt_sub * self.coef.dm_liquid[i];
            work.gas_mass[i] += dt_sub * self.coef.dm_gas[i];
        }
    }

    /// One explicit sub-step in one sweep per cell list: advance the VP masses by `dt_sub·Σṁ`,
    /// the energies by `dt_sub × rates`, and recover the temperatures with the lagged `c_p`
    /// (the same operations as [`HeatSolver::advance_masses`] followed by
    /// [`HeatSolver::apply_rates`]). Returns whether every new temperature is finite.
    fn apply_explicit(
        &self,
        graph: &ThermalGraph,
        work: &mut ThermalState,
        dt: f64,
        dt_sub: f64,
    ) -> bool {
        let (c, r) = (&self.coef, &self.rates);
        let tr = graph.t_ref;
        let nf = work.fluid_energy.len();
        let mut finite = true;
        // Exact-length slices: no bounds checks and no pointer reloads in the loops.
        let (mq, mp) = (&mut work.liquid_mass[..nf], &mut work.gas_mass[..nf]);
        let (e, tf) = (
            &mut work.fluid_energy[..nf],
            &mut work.fluid_temperature[..nf],
        );
        let (dml, dmg) = (&c.dm_liquid[..nf], &c.dm_gas[..nf]);
        let (cpl, cpg) = (&c.cp_liquid[..nf], &c.cp_gas[..nf]);
        let (c0, thr) = (&c.cap_fluid_start[..nf], &c.throughput[..nf]);
        let (adv, cond, exch) = (&r.adv_fluid[..nf], &r.cond_fluid[..nf], &r.exch_fluid[..nf]);
        for i in 0..nf {
            mq[i] += dt_sub * dml[i];
            mp[i] += dt_sub * dmg[i];
            e[i] += dt_sub * (adv[i] + cond[i] + exch[i]);
            let cap = mq[i] * cpl[i] + mp[i] * cpg[i];
            // A VP drained to round-off has no meaningful temperature: keep the old one (its
            // residual energy is round-off of the throughput and stays in the balance).
            let scale = c0[i] + dt * thr[i];
            if cap > 1e-12 * scale {
                tf[i] = tr + e[i] / cap;
            }
            finite &= tf[i].is_finite();
        }
        let ns = work.solid_energy.len();
        let (e, ts) = (
            &mut work.solid_energy[..ns],
            &mut work.solid_temperature[..ns],
        );
        let (cond, exch) = (&r.cond_solid[..ns], &r.exch_solid[..ns]);
        let inv_cap = &c.inv_cap_solid[..ns];
        for j in 0..ns {
            e[j] += dt_sub * (cond[j] + exch[j]);
            ts[j] = tr + e[j] * inv_cap[j];
            finite &= ts[j].is_finite();
        }
        finite
    }

    /// Add `dt_sub × rates` to the energies and recover temperatures with the lagged capacities.
    fn apply_rates(&self, graph: &ThermalGraph, work: &mut ThermalState, dt: f64, dt_sub: f64) {
        let (c, r) = (&self.coef, &self.rates);
        let tr = graph.t_ref;
        for i in 0..work.fluid_energy.len() {
            work.fluid_energy[i] += dt_sub * (r.adv_fluid[i] + r.cond_fluid[i] + r.exch_fluid[i]);
            let cap = work.liquid_mass[i] * c.cp_liquid[i] + work.gas_mass[i] * c.cp_gas[i];
            // A VP drained to round-off has no meaningful temperature: keep the old one (its
            // residual energy is round-off of the throughput and stays in the balance).
            let scale = c.cap_fluid_start[i] + dt * c.throughput[i];
            if cap > 1e-12 * scale {
                work.fluid_temperature[i] = tr + work.fluid_energy[i] / cap;
            }
        }
        for j in 0..work.solid_energy.len() {
            work.solid_energy[j] += dt_sub * (r.cond_solid[j] + r.exch_solid[j]);
            work.solid_temperature[j] = tr + work.solid_energy[j] * c.inv_cap_solid[j];
        }
    }

    /// Backward-Euler advection for one sub-step (`work` holds the masses at its end): solve for
    /// the advected temperatures, then reset `self.rates` to the advection rates at them, face
    /// by face, so applying the rates conserves energy exactly. Returns the sweeps made.
    fn implicit_advection(
        &mut self,
        graph: &ThermalGraph,
        fluxes: &FluidFluxes<'_>,
        work: &ThermalState,
        dt_sub: f64,
    ) -> Result<usize, ThermoError> {
        let sweeps = self.advection.solve(
            graph,
            &self.coef,
            fluxes,
            work,
            dt_sub,
            self.options.cg_tolerance,
            self.options.cg_max_iterations,
            &mut self.t_adv,
        )?;
        self.rates.reset(graph.n_fluid, graph.n_solid());
        self.rates
            .add_advection(graph, &self.coef, fluxes, &self.t_adv);
        Ok(sweeps)
    }

    /// Backward-Euler conduction for one sub-step: solve for the end temperatures, then evaluate
    /// the conduction rates at them (into `self.rates`).
    fn implicit_conduction(
        &mut self,
        graph: &ThermalGraph,
        work: &ThermalState,
        dt_sub: f64,
    ) -> Result<usize, ThermoError> {
        let nf = graph.n_fluid;
        let ns = graph.n_solid();
        let tr = graph.t_ref;
        let (c, r, sys) = (&self.coef, &self.rates, &mut self.system);
        sys.reset(nf + ns);
        for i in 0..nf {
            let cap = work.liquid_mass[i] * c.cp_liquid[i] + work.gas_mass[i] * c.cp_gas[i];
            sys.diag[i] = cap.max(0.0) / dt_sub;
            sys.weight[i] = if cap > 0.0 { dt_sub / cap } else { 0.0 };
            sys.rhs[i] = work.fluid_energy[i] / dt_sub + r.adv_fluid[i];
            sys.x[i] = work.fluid_temperature[i] - tr;
        }
        for j in 0..ns {
            sys.diag[nf + j] = c.cap_solid[j] / dt_sub;
            sys.weight[nf + j] = dt_sub / c.cap_solid[j];
            sys.rhs[nf + j] = work.solid_energy[j] / dt_sub;
            sys.x[nf + j] = work.solid_temperature[j] - tr;
        }
        sys.add_conduction(graph, c);
        for i in 0..nf + ns {
            if sys.diag[i] <= 0.0 {
                // An isolated, drained VP: its row is empty; pin it to its old temperature.
                sys.diag[i] = 1.0;
                sys.rhs[i] = sys.x[i];
            }
            if sys.weight[i] == 0.0 {
                sys.weight[i] = 1.0 / sys.diag[i];
            }
        }
        let it = sys.solve(
            graph,
            c,
            self.options.cg_tolerance,
            self.options.cg_max_iterations,
        )?;
        self.tf_new.clear();
        self.tf_new.extend(sys.x[..nf].iter().map(|x| x + tr));
        self.ts_new.clear();
        self.ts_new.extend(sys.x[nf..].iter().map(|x| x + tr));
        self.rates
            .add_conduction(graph, &self.coef, &self.tf_new, &self.ts_new);
        Ok(it)
    }
}

/// With temperature-dependent properties, restore `E = C(T)(T − T_ref)` exactly by solving for
/// `T` (energy, the conserved variable, is not touched).
fn recover_temperatures<P: PropertyHooks + ?Sized>(
    graph: &ThermalGraph,
    props: &P,
    work: &mut ThermalState,
) -> Result<(), ThermoError> {
    let tr = graph.t_ref;
    for i in 0..graph.n_fluid {
        let (mq, mp) = (work.liquid_mass[i], work.gas_mass[i]);
        if mq.max(0.0) + mp.max(0.0) <= 0.0 {
            continue;
        }
        work.fluid_temperature[i] = temperature_from_energy(
            CellId::Fluid(i),
            work.fluid_energy[i],
            tr,
            work.fluid_temperature[i],
            false,
            |t| fluid_capacity(graph, props, mq, mp, t),
        )?;
    }
    for j in 0..graph.n_solid() {
        work.solid_temperature[j] = temperature_from_energy(
            CellId::Solid(j),
            work.solid_energy[j],
            tr,
            work.solid_temperature[j],
            false,
            |t| solid_capacity(graph, props, j, t),
        )?;
    }
    Ok(())
}

/// Equal sub-steps needed below `safety ×` the governing limit, or the refusal.
fn substeps(
    options: &HeatOptions,
    limits: &StabilityLimits,
    governing: LimitKind,
    dt: f64,
) -> Result<usize, ThermoError> {
    let (limit, cell) = limits.get(governing);
    let allowed = options.safety * limit;
    if dt <= allowed {
        return Ok(1);
    }
    let cell = cell.unwrap_or(CellId::Fluid(0));
    if !options.subcycling {
        return Err(ThermoError::StepAboveLimit {
            dt,
            limit,
            safety: options.safety,
            kind: governing,
            cell,
        });
    }
    let needed = (dt / allowed).ceil();
    if needed.is_nan() || needed > options.max_substeps as f64 {
        return Err(ThermoError::TooManySubsteps {
            dt,
            needed,
            max: options.max_substeps,
            kind: governing,
            limit,
        });
    }
    Ok(needed as usize)
}
