//! The heat stage of the coupled step (spec §4 and §5 step 6, paper Eqs. 30–50): thermo's
//! finite-volume heat on the graph of the current pore mesh, advected with exactly the mass the
//! flow moved, its VP temperatures fed back into the flow state (Peng–Robinson densities depend
//! on T), the energies carried across a remesh, the energy bookkeeping, and the thermal
//! expansion of the grains (spec §1, step 2 of Fig. 5).
//!
//! - **Advection.** The flow state accumulates, per channel and link, the mass it moved
//!   (`transported_*`, over its own sub-steps). Every `physics.heat_every` mechanical steps the
//!   stage hands thermo `transported / transport_time` as the mean fluxes of one heat step of
//!   length `transport_time` (thermo's `FluxAverager` rule: `m + Δt·ṁ_avg` reproduces the flow's
//!   masses), then resets the accumulators. Channel `k` of the heat graph is channel `k` of the
//!   flow network (T2T, then the S2S of [`crate::heat_graph::network_s2s`], the same filter as
//!   [`crate::flow_network::PoreNetwork`] — checked at every build), and reservoir link `r` of
//!   the heat graph is link `r` of the flow network, at its reservoir's temperature.
//! - **Sliver clusters.** Before the coupling mixes clusters (nearly every step) the stage is
//!   brought up to the flow's transport ([`HeatStage::flush`]): under `HeatScheme::Implicit` by
//!   advection alone, the interval's conduction left to the next regular heat step, which
//!   conducts over all the time since the last one.
//! - **Feedback, mass-exact.** After the heat step, thermo's VP masses (advanced with the same
//!   fluxes, summed in another order) are replaced by the flow's (`sync_masses`, which keeps the
//!   temperatures and ledgers the round-off energy change), and the flow state gets the VP
//!   temperatures and recomputes pressures from the unchanged masses (`FlowState::update_eos`): the temperature feedback never creates or destroys mass.
//! - **Remesh.** Before porenet's transfer the stage runs a heat step over the fluxes not yet
//!   consumed (they belong to the old network), then hands the transfer the VP energies (and
//!   copies of the VP masses) and the solid energies and heat capacities as extensive fields.
//!   The transfer moves every VP field with the same weights, so a new VP's temperature is a
//!   capacity-weighted mean of old ones. Where the coupling changed the transferred masses
//!   (`equalise_overfilled` spreads a pore region's masses by volume), the region's energy is
//!   spread the same way (uniform temperature over the region, region energy kept). A new solid
//!   cell takes the capacity-weighted mean temperature of the old cells over it. The mesh's solid
//!   area of a grain changes slightly when a contact line appears or goes; the energy of that
//!   area (at its temperature) is booked in [`EnergyBalance::remesh_solid_j`] rather than spread
//!   over the grain, which would heat or cool it (a grain at the rock temperature would end
//!   above it: measured +0.26 K after 415 remeshes on the 10 × 10 mm scene).
//! - **Energy balance.** With `H_slot` the net enthalpy through
//!   the slot links (inflow at the injection temperature, outflow at the VP's), `Q_walls` the
//!   heat through fixed-temperature walls (none: walls are adiabatic, spec §4) and `ΔE_mesh` the
//!   remeshes' change of solid area (above): `E_now − E_0 − H_slot − Q_walls − ΔE_mesh`. Thermo's
//!   `adjustment` (mass re-synchronisation) is *not* excused: it counts as error.

use dem::World;
use flow::{FlowState, Fluids};
use porenet::Mesh;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use thermo::{
    ConstantProperties, HeatOptions, HeatSolver, OwnedFluxes, Scheme, ThermalGraph, ThermalState,
    ValidGraph,
};

use crate::error::HfError;
use crate::flow_network::PoreNetwork;
use crate::force_cells::ForceCells;
use crate::heat_graph::{build_heat_graph, HeatGraphParams};
use crate::scene::{HeatScheme, Scene};
use crate::thermal_expansion::ThermalExpansion;

/// Energy bookkeeping of the heat stage \[J\] (energies relative to `physics.t_ref`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnergyBalance {
    /// Energy in fluid and solid now.
    pub energy_j: f64,
    /// Energy when the stage was built.
    pub initial_j: f64,
    /// Net enthalpy brought in through the injection slot so far.
    pub injected_enthalpy_j: f64,
    /// Heat conducted in through fixed-temperature walls so far (0: adiabatic walls).
    pub wall_heat_j: f64,
    /// Solid energy the remeshes added by changing the mesh's grain areas (new solid area at the
    /// local temperature, lost area at its temperature) so far.
    pub remesh_solid_j: f64,
    /// `energy − initial − injected_enthalpy − wall_heat − remesh_solid`.
    pub error_j: f64,
    /// `|error| / max(|initial|, |energy|, |injected_enthalpy|)`.
    pub rel_error: f64,
}

/// Per-VP and per-solid-cell fields of the heat stage for output.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatFields<'a> {
    /// VP temperature \[K\].
    pub vp_temperature: &'a [f64],
    /// Net advected enthalpy into each VP over the last heat step \[W\].
    pub vp_advection_power: Vec<f64>,
    /// Conduction into each VP (from VPs and grains) over the last heat step \[W\].
    pub vp_diffusion_power: Vec<f64>,
    /// Solid cell temperature \[K\].
    pub solid_temperature: &'a [f64],
    /// Area-weighted mean temperature of each grain \[K\].
    pub grain_temperature: Vec<f64>,
}

/// What the stage hands porenet's transfer and gets back: VP fields `[E_f, m_q, m_p]` and solid
/// fields `[E_s, C_s]`, extensive, in old-mesh order before and new-mesh order after.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HeatTransfer {
    /// VP energy \[J\], liquid and gas mass \[kg\].
    pub vp: Vec<Vec<f64>>,
    /// Solid energy \[J\] and heat capacity [J/K].
    pub solid: Vec<Vec<f64>>,
}

mod valid_graph_serde {
    use super::*;

    pub fn serialize<S: Serializer>(g: &ValidGraph, s: S) -> Result<S::Ok, S::Error> {
        g.graph().serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<ValidGraph, D::Error> {
        ValidGraph::new(ThermalGraph::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

/// The heat stage: graph, state and solver of thermo, plus the coupling's bookkeeping.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HeatStage {
    #[serde(with = "valid_graph_serde")]
    graph: ValidGraph,
    state: ThermalState,
    options: HeatOptions,
    /// Rebuilt from `options` after a restore (it holds only caches and work arrays).
    #[serde(skip)]
    solver: HeatSolver,
    #[serde(skip)]
    fluxes: OwnedFluxes,
    params_t_ref: f64,
    every: u32,
    pending: u32,
    expansion: Option<ThermalExpansion>,
    heat_steps: u64,
    substeps: u64,
    /// Σ over remeshes of the solid energy the mesh's change of grain area added \[J\].
    remesh_solid_j: f64,
    /// Time already advected by [`HeatStage::flush`] but not yet conducted \[s\]: the next heat
    /// step conducts over it as well.
    unconducted_s: f64,
    /// Advection-only flushes so far.
    advections: u64,
}

/// The S2S apertures \[m\] indexed like `mesh.s2s`, from the flow network's S2S channels (0 for
/// S2S channels that are not network channels: they carry no flux).
fn mesh_s2s_apertures(mesh: &Mesh, net: &PoreNetwork) -> Vec<f64> {
    let mut h = vec![0.0; mesh.s2s.vp_a.len()];
    let ap = net.network.apertures();
    for (i, &k) in net.s2s_of_channel.iter().enumerate() {
        h[k as usize] = ap[net.n_t2t + i];
    }
    h
}

/// Builds the heat graph of `mesh` with the flow network's channels and reservoir links.
fn graph_of(mesh: &Mesh, net: &PoreNetwork, t_ref: f64) -> Result<ValidGraph, HfError> {
    let params = HeatGraphParams::table1(mesh.params.thickness, t_ref);
    let mut g = build_heat_graph(mesh, &mesh_s2s_apertures(mesh, net), &params)?;
    let n = &net.network;
    // The advection is only exact if heat channel k is flow channel k (module doc).
    if g.channels.a != n.vp_a() || g.channels.b != n.vp_b() {
        return Err(HfError::invalid(
            "heat_graph.channels",
            g.channels.a.len(),
            format!(
                "must be the flow network's {} channels in its order (T2T, then network_s2s)",
                n.n_channels()
            ),
        ));
    }
    // One heat reservoir link per flow link, at its reservoir's temperature.
    g.reservoirs.vp = n.link_vp().to_vec();
    g.reservoirs.temperature = n
        .link_reservoir()
        .iter()
        .map(|&r| n.reservoirs()[r as usize].temperature)
        .collect();
    Ok(ValidGraph::new(g)?)
}

/// The VP temperatures \[K\] into the flow state, pressures recomputed from the unchanged masses.
/// `FlowState::set_temperatures` does the same but formats a field name per VP for its check
/// (60 % of its cost on the 10 × 10 mm scene): one branch-free check here instead, the
/// diagnostic search only on failure.
fn feed_temperatures(flow: &mut FlowState, fluids: &Fluids, t: &[f64]) -> Result<(), HfError> {
    if t.len() != flow.temperature.len() {
        return Err(HfError::invalid(
            "heat fluid_temperature.len()",
            t.len(),
            format!(
                "must equal the flow state's VP count {}",
                flow.temperature.len()
            ),
        ));
    }
    check_temperatures(t)?;
    flow.temperature.copy_from_slice(t);
    flow.update_eos(fluids)?;
    Ok(())
}

/// Every VP temperature `t` \[K\] finite and > 0, else an error naming the first that is not.
fn check_temperatures(t: &[f64]) -> Result<(), HfError> {
    let ok = |x: f64| x.is_finite() && x > 0.0;
    if !t.iter().fold(true, |a, &x| a & ok(x)) {
        let i = t.iter().position(|&x| !ok(x)).unwrap_or(0);
        return Err(HfError::invalid(
            format!("heat fluid_temperature[{i}]"),
            t[i],
            "a VP temperature must be finite and > 0 K",
        ));
    }
    Ok(())
}

/// Whether a heat step hands its VP temperatures to the flow state at once (and so recomputes
/// its EOS), or does not because the caller makes that pass itself: [`HeatStage::flush`],
/// followed by [`HeatStage::mix_clusters`], and [`HeatStage::before_remesh`], whose flow state
/// the remesh replaces by one built at [`HeatStage::after_remesh`]'s temperatures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Feed {
    Yes,
    No,
}

/// Every pore region whose VP masses `m_q`, `m_p` \[kg\] differ from `mq_t`, `mp_t` (the masses
/// `e_f` \[J\] belongs to) gets its fluid energy re-derived for the new masses at the region's
/// capacity-weighted mean temperature; the region's energy is kept when its capacity is.
fn energy_follows_region_masses(
    mesh: &Mesh,
    fm: thermo::FluidMaterial,
    e_f: &mut [f64],
    mq_t: &[f64],
    mp_t: &[f64],
    m_q: &[f64],
    m_p: &[f64],
) {
    let cap = |mq: f64, mp: f64| mq * fm.cp_liquid + mp * fm.cp_gas;
    let (n, nr) = (mesh.n_vp(), mesh.n_regions);
    let mut changed = vec![false; nr];
    for i in 0..n {
        if mq_t[i] != m_q[i] || mp_t[i] != m_p[i] {
            changed[mesh.vp_region[i] as usize] = true;
        }
    }
    if !changed.iter().any(|&c| c) {
        return;
    }
    let (mut er, mut cr) = (vec![0.0; nr], vec![0.0; nr]);
    for i in 0..n {
        let r = mesh.vp_region[i] as usize;
        if changed[r] {
            er[r] += e_f[i];
            cr[r] += cap(mq_t[i], mp_t[i]);
        }
    }
    for i in 0..n {
        let r = mesh.vp_region[i] as usize;
        if changed[r] && cr[r] > 0.0 {
            e_f[i] = er[r] / cr[r] * cap(m_q[i], m_p[i]);
        }
    }
}

fn heat_options(scheme: HeatScheme) -> HeatOptions {
    HeatOptions {
        scheme: match scheme {
            HeatScheme::Explicit => Scheme::Explicit,
            HeatScheme::ImplicitConduction => Scheme::ImplicitConduction,
            HeatScheme::Implicit => Scheme::Implicit,
        },
        ..HeatOptions::default()
    }
}

impl HeatStage {
    /// The stage on the pore mesh and network just built, with the flow state's masses, the
    /// fluid at `fluid_temperature` \[K\] and the rock at `rock_temperature` \[K\]; thermal expansion
    /// (when the scene asks) is referenced to the current radii at the rock temperature.
    pub fn new(
        world: &World,
        scene: &Scene,
        mesh: &Mesh,
        net: &PoreNetwork,
        flow: &FlowState,
        fluid_temperature: f64,
        rock_temperature: f64,
    ) -> Result<HeatStage, HfError> {
        let ph = &scene.physics;
        ph.validate()?;
        let graph = graph_of(mesh, net, ph.t_ref)?;
        let state = ThermalState::uniform(
            &graph,
            &ConstantProperties,
            flow.m_q.clone(),
            flow.m_p.clone(),
            fluid_temperature,
            rock_temperature,
        )?;
        let options = heat_options(ph.heat_scheme);
        let expansion = if ph.thermal_expansion {
            let r0 = world.particles().radius().to_vec();
            let t0 = vec![rock_temperature; r0.len()];
            Some(ThermalExpansion::new(ph.expansion_coefficient, r0, t0)?)
        } else {
            None
        };
        Ok(HeatStage {
            graph,
            state,
            options,
            solver: HeatSolver::new(options)?,
            fluxes: OwnedFluxes::default(),
            params_t_ref: ph.t_ref,
            every: ph.heat_every,
            pending: 0,
            expansion,
            heat_steps: 0,
            substeps: 0,
            remesh_solid_j: 0.0,
            unconducted_s: 0.0,
            advections: 0,
        })
    }

    /// The thermo state (temperatures, energies, masses, ledger).
    pub fn state(&self) -> &ThermalState {
        &self.state
    }

    /// The heat graph of the current mesh.
    pub fn graph(&self) -> &ValidGraph {
        &self.graph
    }

    /// Heat steps taken, and heat sub-steps summed over them.
    pub fn steps(&self) -> (u64, u64) {
        (self.heat_steps, self.substeps)
    }

    /// Thermal expansion (reference radii and temperatures), if it runs.
    pub fn expansion(&self) -> Option<&ThermalExpansion> {
        self.expansion.as_ref()
    }

    /// The energy bookkeeping now.
    pub fn energy_balance(&self) -> EnergyBalance {
        let s = &self.state;
        let l = &s.ledger;
        let e = s.total_energy();
        let err = e - l.initial - l.reservoir - l.boundary - self.remesh_solid_j;
        let scale = l.initial.abs().max(e.abs()).max(l.reservoir.abs());
        EnergyBalance {
            energy_j: e,
            initial_j: l.initial,
            injected_enthalpy_j: l.reservoir,
            wall_heat_j: l.boundary,
            remesh_solid_j: self.remesh_solid_j,
            error_j: err,
            rel_error: if scale > 0.0 { err.abs() / scale } else { 0.0 },
        }
    }

    /// `EnergyBalance::rel_error` now.
    pub fn energy_balance_rel_error(&self) -> f64 {
        self.energy_balance().rel_error
    }

    /// Output fields (temperatures, powers of the last heat step; zero powers before the first).
    pub fn fields(&self) -> Result<HeatFields<'_>, HfError> {
        let p = self.solver.powers();
        let nf = self.graph.n_fluid;
        let (adv, dif) = if p.fluid_advection.len() == nf && p.fluid_exchange.len() == nf {
            (p.fluid_advection.clone(), p.fluid_diffusion())
        } else {
            (vec![0.0; nf], vec![0.0; nf])
        };
        Ok(HeatFields {
            vp_temperature: &self.state.fluid_temperature,
            vp_advection_power: adv,
            vp_diffusion_power: dif,
            solid_temperature: &self.state.solid_temperature,
            grain_temperature: thermo::grain_mean_temperature(&self.graph, &self.state)?,
        })
    }

    /// Stage 6 (and 2) of one mechanical step, after the flow: every `heat_every`-th call, one
    /// heat step over the flow's accumulated mass transport, the VP temperatures into the flow
    /// state, and the grain radii from the solid temperatures (thermal expansion).
    pub fn step(
        &mut self,
        world: &mut World,
        mesh: &Mesh,
        net: &PoreNetwork,
        flow: &mut FlowState,
        fluids: &Fluids,
    ) -> Result<(), HfError> {
        self.pending += 1;
        if self.pending < self.every {
            return Ok(());
        }
        self.advance(mesh, net, flow, fluids, Feed::Yes)?;
        if let Some(x) = &mut self.expansion {
            x.apply(world, &self.graph, &self.state)?;
        }
        Ok(())
    }

    /// Mechanical steps per heat step from now on (`physics.heat_every`, validated ≥ 1 by the
    /// caller); steps since the last heat step count towards the next one.
    pub fn set_every(&mut self, n: u32) {
        self.every = n.max(1);
    }

    /// Switches the time scheme from the next heat step on (the solver is rebuilt there).
    pub fn set_scheme(&mut self, scheme: HeatScheme) {
        self.options = heat_options(scheme);
    }

    /// Before the sliver clusters mix the flow's masses: bring the heat stage's masses and
    /// energies up to the flow's transport so far (`crate::force_cells`). With
    /// `HeatScheme::Implicit` that is an advection-only step (`thermo::HeatSolver::advect`) and
    /// the conduction of the interval waits for the next regular heat step, so
    /// `physics.heat_every` still thins the conduction solves of a scene with clusters (which
    /// mix on nearly every step); the other schemes take a whole heat step, as before.
    ///
    /// The flow state's temperatures and EOS are left as they were: [`HeatStage::mix_clusters`],
    /// which must follow, feeds the mixed temperatures and recomputes the EOS once. Feeding
    /// them here as well was a whole EOS pass over the VPs per step, every one of them redone
    /// by the mix (4.6 % of a step of the main job, docs/performance.md "Session 22").
    pub fn flush(
        &mut self,
        mesh: &Mesh,
        net: &PoreNetwork,
        flow: &mut FlowState,
        fluids: &Fluids,
    ) -> Result<(), HfError> {
        if self.options.scheme != Scheme::Implicit {
            return self.advance(mesh, net, flow, fluids, Feed::No);
        }
        let dt = flow.transport_time;
        if dt <= 0.0 {
            return Ok(());
        }
        self.load_fluxes(mesh, net, flow, dt)?;
        let report = self.solver.advect(
            &self.graph,
            &ConstantProperties,
            &mut self.state,
            &self.fluxes.view(),
            dt,
        )?;
        debug_assert_eq!(report.substeps, 1);
        self.advections += 1;
        self.unconducted_s += dt;
        self.consumed(flow, fluids, Feed::No)
    }

    /// Advection-only flushes so far (see [`HeatStage::flush`]).
    pub fn advections(&self) -> u64 {
        self.advections
    }

    /// After the clusters mixed the flow's masses (right after [`HeatStage::flush`]): the fluid
    /// energy is mixed the same way, each cluster at its capacity-weighted mean temperature, so
    /// the energy total is exact (re-deriving it from the old temperatures would book the
    /// difference as an adjustment); the temperatures go to the flow state.
    pub fn mix_clusters(
        &mut self,
        cells: &ForceCells,
        flow: &mut FlowState,
        fluids: &Fluids,
    ) -> Result<(), HfError> {
        let fm = self.graph.graph().fluid_material;
        let cap: Vec<f64> = flow
            .m_q
            .iter()
            .zip(&flow.m_p)
            .map(|(q, p)| q * fm.cp_liquid + p * fm.cp_gas)
            .collect();
        let s = &mut self.state;
        cells.mix_field(&cap, &mut s.fluid_energy);
        s.liquid_mass.copy_from_slice(&flow.m_q);
        s.gas_mass.copy_from_slice(&flow.m_p);
        let t_ref = self.graph.graph().t_ref;
        for (i, t) in s.fluid_temperature.iter_mut().enumerate() {
            if cap[i] > 0.0 {
                *t = t_ref + s.fluid_energy[i] / cap[i];
            }
        }
        feed_temperatures(flow, fluids, &s.fluid_temperature)
    }

    /// One heat step over everything the flow has transported since the last one, conducting
    /// also over the time the flushes advected without conduction.
    fn advance(
        &mut self,
        mesh: &Mesh,
        net: &PoreNetwork,
        flow: &mut FlowState,
        fluids: &Fluids,
        feed: Feed,
    ) -> Result<(), HfError> {
        self.pending = 0;
        let dt = flow.transport_time + self.unconducted_s;
        if dt <= 0.0 {
            return Ok(());
        }
        self.load_fluxes(mesh, net, flow, dt)?;
        let report = self.solver.step(
            &self.graph,
            &ConstantProperties,
            &mut self.state,
            &self.fluxes.view(),
            dt,
        )?;
        self.heat_steps += 1;
        self.substeps += report.substeps as u64;
        self.unconducted_s = 0.0;
        self.consumed(flow, fluids, feed)
    }

    /// Before a heat step or a flush: the solver for the current options, the S2S widths of
    /// this step into the graph, and the flow's accumulated transport as mean fluxes over `dt`
    /// \[s\] (`transported / dt`: the masses advance by exactly the transport).
    fn load_fluxes(
        &mut self,
        mesh: &Mesh,
        net: &PoreNetwork,
        flow: &FlowState,
        dt: f64,
    ) -> Result<(), HfError> {
        if *self.solver.options() != self.options {
            self.solver = HeatSolver::new(self.options)?;
        }
        // S2S widths follow the contact stresses (Eq. 8, Eq. 40's area h·t); T2T widths are the
        // mesh edges, fixed between remeshes.
        let n_t2t = net.n_t2t;
        let mut w = Vec::with_capacity(self.graph.n_channels());
        w.extend_from_slice(&mesh.t2t.edge);
        w.extend_from_slice(&net.network.apertures()[n_t2t..]);
        self.graph.set_channel_widths(&w)?;
        let inv = 1.0 / dt;
        let f = &mut self.fluxes;
        for (dst, src) in [
            (&mut f.channel_liquid, &flow.transported_q),
            (&mut f.channel_gas, &flow.transported_p),
            (&mut f.reservoir_liquid, &flow.link_transported_q),
            (&mut f.reservoir_gas, &flow.link_transported_p),
        ] {
            dst.clear();
            dst.extend(src.iter().map(|m| m * inv));
        }
        f.liquid_fraction.clear();
        f.liquid_fraction.extend_from_slice(&flow.alpha_q);
        Ok(())
    }

    /// After a heat step or a flush consumed the flow's transport: reset it, make the heat
    /// stage's masses the flow's exactly, and (with [`Feed::Yes`]) give the flow the new VP
    /// temperatures.
    fn consumed(
        &mut self,
        flow: &mut FlowState,
        fluids: &Fluids,
        feed: Feed,
    ) -> Result<(), HfError> {
        flow.reset_transport();
        self.state
            .sync_masses(&self.graph, &ConstantProperties, &flow.m_q, &flow.m_p)?;
        if feed == Feed::Yes {
            feed_temperatures(flow, fluids, &self.state.fluid_temperature)?;
        }
        Ok(())
    }

    /// Before porenet's remesh transfer: a heat step over the fluxes the old network carried,
    /// then the extensive fields the transfer must move (see [`HeatTransfer`]).
    pub fn before_remesh(
        &mut self,
        mesh: &Mesh,
        net: &PoreNetwork,
        flow: &mut FlowState,
        fluids: &Fluids,
    ) -> Result<HeatTransfer, HfError> {
        // The old flow state is replaced after the transfer, which moves masses, not pressures:
        // feeding it the temperatures would be an EOS pass for nothing.
        self.advance(mesh, net, flow, fluids, Feed::No)?;
        let s = &self.state;
        let g = &self.graph;
        let cap: Vec<f64> = (0..g.n_solid())
            .map(|j| g.solid.area[j] * g.thickness * g.solid.rho_cp[j])
            .collect();
        Ok(HeatTransfer {
            vp: vec![
                s.fluid_energy.clone(),
                s.liquid_mass.clone(),
                s.gas_mass.clone(),
            ],
            solid: vec![s.solid_energy.clone(), cap],
        })
    }

    /// Between the coupling's mass fixes after a remesh transfer (before the overflow moves mass
    /// across regions): every region whose masses `m_q`, `m_p` \[kg\] differ from the transferred
    /// ones in `moved` gets its fluid energy re-derived at the region's mean temperature, and
    /// `moved`'s mass copies become `m_q`, `m_p`. Exact when the fix kept the region's totals
    /// (`equalise_overfilled` does); the overflow then moves energy and copies together.
    pub fn follow_region_masses(
        &self,
        mesh: &Mesh,
        moved: &mut HeatTransfer,
        m_q: &[f64],
        m_p: &[f64],
    ) -> Result<(), HfError> {
        let [e_f, mq_t, mp_t] = moved.vp.as_mut_slice() else {
            return Err(HfError::invalid(
                "heat transfer VP fields",
                moved.vp.len(),
                "must be 3",
            ));
        };
        let fm = self.graph.graph().fluid_material;
        energy_follows_region_masses(mesh, fm, e_f, mq_t, mp_t, m_q, m_p);
        mq_t.copy_from_slice(m_q);
        mp_t.copy_from_slice(m_p);
        Ok(())
    }

    /// After the transfer, before the new flow state: the graph of the new mesh and the
    /// energies (made consistent with the flow's final masses `m_q`, `m_p` \[kg\], see the module
    /// doc). Returns the VP temperatures \[K\] the new flow state starts from (so its one EOS pass
    /// is at these: building it at a uniform temperature and feeding these after was two).
    pub fn after_remesh(
        &mut self,
        mesh: &Mesh,
        net: &PoreNetwork,
        moved: HeatTransfer,
        (m_q, m_p): (&[f64], &[f64]),
    ) -> Result<Vec<f64>, HfError> {
        let [e_f, mq_t, mp_t]: [Vec<f64>; 3] = moved.vp.try_into().map_err(|v: Vec<_>| {
            HfError::invalid("heat transfer VP fields", v.len(), "must be 3")
        })?;
        let [e_s, c_t]: [Vec<f64>; 2] = moved.solid.try_into().map_err(|v: Vec<_>| {
            HfError::invalid("heat transfer solid fields", v.len(), "must be 2")
        })?;
        let graph = graph_of(mesh, net, self.params_t_ref)?;
        let fm = graph.fluid_material;
        let n = mesh.n_vp();
        for (name, len) in [
            ("flow m_q", m_q.len()),
            ("flow m_p", m_p.len()),
            ("heat transfer E_f", e_f.len()),
            ("heat transfer m_q", mq_t.len()),
            ("heat transfer m_p", mp_t.len()),
        ] {
            if len != n {
                return Err(HfError::invalid(name, len, format!("must be {n} (VPs)")));
            }
        }
        // Regions whose masses the coupling changed after the transfer: energy follows the masses
        // at the region's mean temperature.
        let mut e_fluid = e_f;
        energy_follows_region_masses(mesh, fm, &mut e_fluid, &mq_t, &mp_t, m_q, m_p);
        // Solid: capacity-weighted mean temperature of the old cells, then each grain's energy
        // restored by a uniform shift over its cells.
        let ns = graph.n_solid();
        if e_s.len() != ns || c_t.len() != ns {
            return Err(HfError::invalid(
                "heat transfer solid fields",
                e_s.len(),
                format!("must be {ns} (solid cells)"),
            ));
        }
        let ng = graph.n_grains;
        let c_new: Vec<f64> = (0..ns)
            .map(|j| graph.solid.area[j] * graph.thickness * graph.solid.rho_cp[j])
            .collect();
        let (mut eg, mut cg_t) = (vec![0.0; ng], vec![0.0; ng]);
        for j in 0..ns {
            let g = graph.solid.grain[j] as usize;
            eg[g] += e_s[j];
            cg_t[g] += c_t[j];
        }
        let e_solid: Vec<f64> = (0..ns)
            .map(|j| {
                let g = graph.solid.grain[j] as usize;
                let theta = if c_t[j] > 0.0 {
                    e_s[j] / c_t[j]
                } else if cg_t[g] > 0.0 {
                    eg[g] / cg_t[g]
                } else {
                    0.0
                };
                c_new[j] * theta
            })
            .collect();
        // The mesh's solid area of a grain changes when a contact line appears or goes (the
        // overlap lens is counted once, not twice): the energy of that area at the local
        // temperature is booked, not spread (spreading it would heat or cool the grain).
        let mut eg_new = vec![0.0; ng];
        for j in 0..ns {
            eg_new[graph.solid.grain[j] as usize] += e_solid[j];
        }
        self.remesh_solid_j += (0..ng).map(|g| eg_new[g] - eg[g]).sum::<f64>();
        self.state = ThermalState::from_energies(
            &graph,
            &ConstantProperties,
            m_q.to_vec(),
            m_p.to_vec(),
            e_fluid,
            e_solid,
            self.state.time,
            self.state.ledger,
        )?;
        self.graph = graph;
        self.pending = 0;
        check_temperatures(&self.state.fluid_temperature)?;
        Ok(self.state.fluid_temperature.clone())
    }
}
