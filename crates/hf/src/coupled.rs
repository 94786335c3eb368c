//! The coupled hydro-mechanical step of spec §5 (paper Fig. 5), composed from the scene:
//! mechanics (contacts, walls, fluid forces) → mesh motion, remesh + conservative transfer →
//! apertures from the contact stresses → flow (implicit or explicit sub-cycled) → diagnostics.
//! With `physics.heat` the heat stage ([`crate::coupled_heat::HeatStage`], heat after the flow,
//! thermal expansion with it) is built and run; without, it is neither allocated nor run.

use dem::{WallSide, World};
use flow::{
    ExplicitOptions, ExplicitSolver, FlowState, Fluids, ImplicitOptions, ImplicitSolver, Reservoir,
};
use porenet::{FluidForces, InjectionSlot, Mesh, MeshInput, Walls};
use serde::Serialize;

use crate::coupled_heat::HeatStage;
use crate::error::HfError;
use crate::flow_counters::FlowCounters;
use crate::flow_network::{PoreNetwork, ReservoirSite, SiteReservoir};
use crate::force_cells::ForceCells;
use crate::fracture::{Breakthrough, Criterion, FractureTracker};
use crate::permeability::{mesh_params, mesh_walls};
use crate::scene::{FlowScheme, ForceRule, InitialSection, LinearSolverChoice, Scene};
use crate::stage_times::{Lap, StageTimes};

/// A stage of the coupled step, in the order of Fig. 5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoupledStage {
    /// (1) DEM step with the fluid forces of the last flow state.
    Mechanics,
    /// (2) Radii from the solid temperatures.
    ThermalExpansion,
    /// (3) Move the pore mesh, remesh and transfer when triggered.
    MeshMotion,
    /// (4) S2S apertures from the contact stresses (Eq. 8).
    Apertures,
    /// (5) Flow, single phase (no gas anywhere).
    FlowSinglePhase,
    /// (5) Flow, two phases.
    FlowTwoPhase,
    /// (6) Heat in fluid and solid.
    Heat,
    /// (7) Mass bookkeeping and fracture tracking.
    Diagnostics,
}

/// The stages a scene needs, in order. Heat and thermal expansion only with `physics.heat`.
pub fn coupled_stages(scene: &Scene) -> Vec<CoupledStage> {
    let mut v = vec![CoupledStage::Mechanics];
    if scene.physics.thermal_expansion {
        v.push(CoupledStage::ThermalExpansion);
    }
    v.push(CoupledStage::MeshMotion);
    v.push(CoupledStage::Apertures);
    let gas = scene
        .initial
        .as_ref()
        .map(|i| i.gas_fraction)
        .unwrap_or(0.0);
    v.push(if gas > 0.0 {
        CoupledStage::FlowTwoPhase
    } else {
        CoupledStage::FlowSinglePhase
    });
    if scene.physics.heat {
        v.push(CoupledStage::Heat);
    }
    v.push(CoupledStage::Diagnostics);
    v
}

/// The flow solver the scene chose.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
enum Solver {
    // Not checkpointed: with the PCG linear solver (the only one hf uses) every step
    // re-assembles and re-preconditions from the state, so the solver carries only buffers
    // across steps; a fresh one continues bit-for-bit (tested in tests/checkpoint.rs).
    Implicit(#[serde(skip)] Box<ImplicitSolver>, ImplicitOptions),
    Explicit(Box<ExplicitSolver>, ExplicitOptions),
}

/// Mass bookkeeping of the pore fluid, kg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MassBalance {
    /// Liquid mass in the pores now.
    pub liquid_kg: f64,
    /// Gas mass in the pores now.
    pub gas_kg: f64,
    /// Pore mass (both phases) at the start of injection.
    pub initial_kg: f64,
    /// Mass injected through the slot so far (both phases).
    pub injected_kg: f64,
    /// `|now − initial − injected| / max(initial, injected)`.
    pub rel_error: f64,
}

/// The coupled state: mesh, network, flow state and solver, trackers.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct Coupled {
    stages: Vec<CoupledStage>,
    fluids: Fluids,
    mesh: Mesh,
    walls: Walls,
    net: PoreNetwork,
    state: FlowState,
    solver: Solver,
    reservoirs: Vec<SiteReservoir>,
    forces: FluidForces,
    /// Injected mass carried over from flow states replaced at remeshes, kg.
    injected_before: f64,
    initial_mass: f64,
    remeshes: u64,
    fluid_temperature: f64,
    slot_pressure: f64,
    /// The slot's ramp: `(initial pore pressure [Pa], target [Pa], ramp time [s], start time
    /// \[s\] once the first coupled step has run)`.
    slot_ramp: (f64, f64, f64, Option<f64>),
    fracture: FractureTracker,
    contacts: Vec<dem::Contact>,
    /// Liquid density above which a VP counts as overfilled after a transfer, kg/m³.
    density_cap: f64,
    /// Fluid volumes raised to their mass at the density cap (see `step`), count.
    volume_clamps: u64,
    /// Highest VP pressure the fluid forces use, Pa: twice the injection pressure, the
    /// pressure of the density cap (see `apply_fluid_forces`).
    force_pressure_cap: f64,
    /// VP pressures held at `force_pressure_cap` in the fluid forces, count (VP × step).
    pressure_caps: u64,
    /// Smallest fluid volume of a VP, m³: 1e-6 of the initial mesh's median VP volume.
    volume_floor: f64,
    /// Pore regions whose masses were spread evenly after a transfer (see
    /// [`equalise_overfilled`]).
    equalised_regions: u64,
    /// The energy-consistent fluid forces and volumes of the current mesh (porenet).
    virtual_work: porenet::VirtualWork,
    /// Per VP, fluid volume − mesh volume now (the VP's share of the grain area kept since the
    /// last remesh), m³.
    volume_change: Vec<f64>,
    /// Heat and thermal expansion (`physics.heat`).
    heat: Option<HeatStage>,
    /// The fluid pushes the walls (`walls.total_stress`).
    walls_take_fluid_load: bool,
    /// The fluid's load on each wall as the servos see it (relaxed) \[N\], and whether it has
    /// been set (the first step takes the load as it is: the start is in equilibrium).
    wall_load: [f64; 4],
    wall_load_started: bool,
    /// Sub-steps of the last explicit flow step and the VP that limited it.
    last_flow: (usize, usize),
    /// `network.force_rule`.
    force_rule: ForceRule,
    /// Segment rule: the fraction of the fluid volume's offset from the mesh volume kept each
    /// step, `1 − 1/network.volume_relaxation_steps`.
    volume_keep: f64,
    /// Segment rule: grain positions before the step (x, y, θ) and the VP volume changes \[m³\].
    #[serde(skip)]
    before: (Vec<f64>, Vec<f64>, Vec<f64>),
    #[serde(skip)]
    segment_dv: Vec<f64>,
    /// Segment rule: grain displacements over the step (Δx, Δy, Δθ), scratch.
    #[serde(skip)]
    displacement: (Vec<f64>, Vec<f64>, Vec<f64>),
    /// VP clusters whose mean pressure loads the grains, and `(K [Pa], dt [s], m_min [kg])`
    /// they were sized for.
    force_cells: ForceCells,
    cell_params: (f64, f64, f64),
    /// The pressures the fluid forces use (scratch) \[Pa\].
    force_pressure: Vec<f64>,
    /// Mechanical steps since the last flow step (`time.flow_every`).
    flow_pending: u32,
    /// Wall time per stage in this process (not checkpointed: wall time is not state).
    #[serde(skip)]
    times: StageTimes,
    /// What the flow solver did in this process, and its last implicit report (not
    /// checkpointed, like `times`).
    #[serde(skip)]
    flow_counters: FlowCounters,
    #[serde(skip)]
    last_implicit: Option<flow::ImplicitReport>,
}

fn input_of<'a>(world: &'a World, walls: Walls) -> MeshInput<'a> {
    let p = world.particles();
    MeshInput {
        x: p.x(),
        y: p.y(),
        radius: p.radius(),
        theta: p.theta(),
        walls,
    }
}

impl Coupled {
    /// Builds the mesh, network and initial flow state on the confined specimen in `world`.
    pub fn new(world: &World, scene: &Scene) -> Result<Coupled, HfError> {
        let inj = scene.injection.clone().ok_or_else(|| {
            HfError::invalid("injection", "(missing)", "a coupled run needs [injection]")
        })?;
        let initial = scene.initial.clone().unwrap_or(InitialSection {
            pore_pressure: 15e6,
            gas_fraction: 0.0,
            rock_temperature: 343.15,
            fluid_temperature: None,
        });
        let fluids = scene.fluid.fluids()?;
        let walls = mesh_walls(world)?;
        let t = world.thickness();
        let mut params = mesh_params(scene, &walls, t);
        params.slot = InjectionSlot::centred(&walls, inj.slot_width);
        let input = input_of(world, walls);
        let mesh = porenet::build_mesh(&input, &params)?;
        let contacts = world.contacts();
        let reservoirs = vec![SiteReservoir {
            reservoir: Reservoir {
                pressure: if inj.ramp_time > 0.0 {
                    initial.pore_pressure
                } else {
                    inj.pressure
                },
                temperature: inj.temperature,
                alpha_q: 1.0,
            },
            site: ReservoirSite::Slot,
        }];
        let law = scene.network.s2s_aperture();
        let net = PoreNetwork::build(&mesh, &walls, &contacts, &law, t, &reservoirs)?;
        let n = mesh.n_vp();
        let tf = initial.fluid_temperature();
        let virtual_work = porenet::VirtualWork::new(&mesh);
        let state = FlowState::from_pressure(
            &net.network,
            &fluids,
            mesh.vp_volume.clone(),
            vec![0.0; n],
            &vec![initial.pore_pressure; n],
            &vec![1.0 - initial.gas_fraction; n],
            vec![tf; n],
        )?;
        let solver = match scene.time.flow_scheme {
            FlowScheme::Implicit => Solver::Implicit(
                Box::new(ImplicitSolver::new()),
                ImplicitOptions {
                    linear_solver: match scene.time.linear_solver {
                        LinearSolverChoice::Pcg => flow::LinearSolver::Pcg,
                        LinearSolverChoice::Cholesky => flow::LinearSolver::Cholesky,
                    },
                    ..ImplicitOptions::default()
                },
            ),
            FlowScheme::Explicit => Solver::Explicit(
                Box::new(ExplicitSolver::new(&net.network)),
                ExplicitOptions {
                    safety: scene.time.explicit_safety,
                    subcycle: scene.time.subcycle,
                    ..ExplicitOptions::default()
                },
            ),
        };
        let initial_mass = total(&state.m_q) + total(&state.m_p);
        let volume_floor = {
            let mut v = mesh.vp_volume.clone();
            v.sort_by(f64::total_cmp);
            1e-6 * v.get(v.len() / 2).copied().unwrap_or(0.0)
        };
        // Twice the injection pressure: no VP should get there by flow; past it, a transfer
        // has packed a closing pocket's mass into a sliver.
        // At the coldest temperature the pores can see (the injected fluid is colder than the
        // rock in the paper's runs, and denser).
        let density_cap = fluids.liquid.density(
            2.0 * inj.pressure,
            tf.min(inj.temperature),
            flow::Branch::Liquid,
        )?;
        let criterion = scene.run.breakthrough;
        let fracture = FractureTracker::new(world, &mesh, &walls, scene.specimen.d_max, criterion);
        if criterion == Criterion::Hydraulic && fracture.slot_pores_reach_top(&mesh, &walls) {
            return Err(HfError::invalid(
                "run.breakthrough",
                "hydraulic",
                "the slot's pore space already reaches within d_max of the top wall at \
                 injection start, so it cannot mark a fracture; use \"bonds\"",
            ));
        }
        let k_liquid = fluids.liquid.bulk_modulus(density_cap, tf);
        let m_min = world
            .particles()
            .radius()
            .iter()
            .map(|&r| world.material().mass(r))
            .fold(f64::INFINITY, f64::min);
        let cell_params = (k_liquid, world.time_step(), m_min);
        let force_cells = if scene.network.sliver_clusters {
            ForceCells::new(&mesh, cell_params.0, cell_params.1, cell_params.2)
        } else {
            ForceCells::none(mesh.n_vp())
        };
        let heat = if scene.physics.heat {
            let t_rock = initial.rock_temperature;
            Some(HeatStage::new(
                world, scene, &mesh, &net, &state, tf, t_rock,
            )?)
        } else {
            None
        };
        Ok(Coupled {
            stages: coupled_stages(scene),
            fluids,
            mesh,
            walls,
            net,
            state,
            solver,
            reservoirs,
            forces: FluidForces::default(),
            injected_before: 0.0,
            initial_mass,
            remeshes: 0,
            fluid_temperature: tf,
            slot_pressure: if inj.ramp_time > 0.0 {
                initial.pore_pressure
            } else {
                inj.pressure
            },
            slot_ramp: (initial.pore_pressure, inj.pressure, inj.ramp_time, None),
            fracture,
            contacts,
            density_cap,
            volume_clamps: 0,
            force_pressure_cap: 2.0 * inj.pressure,
            pressure_caps: 0,
            volume_floor,
            equalised_regions: 0,
            virtual_work,
            volume_change: vec![0.0; n],
            heat,
            walls_take_fluid_load: scene.walls_take_fluid_load(),
            force_cells,
            cell_params,
            force_pressure: Vec::new(),
            flow_pending: 0,
            times: StageTimes::default(),
            flow_counters: FlowCounters::default(),
            last_implicit: None,
            wall_load: [0.0; 4],
            wall_load_started: false,
            last_flow: (0, 0),
            force_rule: scene.network.force_rule,
            volume_keep: 1.0 - 1.0 / scene.network.volume_relaxation_steps,
            before: Default::default(),
            segment_dv: Vec::new(),
            displacement: Default::default(),
        })
    }

    /// Sub-steps of the last explicit flow step and the VP whose limit set them (`(0, 0)` for
    /// the implicit scheme).
    pub fn last_flow_substeps(&self) -> (usize, usize) {
        self.last_flow
    }

    /// The stages of the coupled step, in order.
    pub fn stages(&self) -> &[CoupledStage] {
        &self.stages
    }

    /// The pore mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The flow network built from the mesh (channels, apertures, reservoir links).
    pub fn network(&self) -> &PoreNetwork {
        &self.net
    }

    /// The flow state.
    pub fn flow_state(&self) -> &FlowState {
        &self.state
    }

    /// Pore regions whose masses were spread evenly after a transfer.
    pub fn equalised_regions(&self) -> u64 {
        self.equalised_regions
    }

    /// The heat stage, if the scene has one.
    pub fn heat(&self) -> Option<&HeatStage> {
        self.heat.as_ref()
    }

    /// The heat stage for changing its settings, if the scene has one.
    pub fn heat_mut(&mut self) -> Option<&mut HeatStage> {
        self.heat.as_mut()
    }

    /// Per VP, the fluid volume the flow uses minus the mesh volume \[m³\] (virtual work: the
    /// grain area kept since the last remesh; segment rule: the dual volume's relaxed drift,
    /// carried through remeshes).
    pub fn fluid_volume_offset(&self) -> &[f64] {
        &self.volume_change
    }

    /// The slot pressure the last step used \[Pa\] (on its ramp, `injection.ramp_time`).
    pub fn slot_pressure(&self) -> f64 {
        self.slot_pressure
    }

    /// VP fluid volumes raised so far to hold their mass at the density cap (twice the
    /// injection pressure): the coupling's guard against a squeeze within one DEM step.
    pub fn volume_clamps(&self) -> u64 {
        self.volume_clamps
    }

    /// VP pressures held at twice the injection pressure in the fluid forces so far (VP ×
    /// step; see `apply_fluid_forces`).
    pub fn pressure_caps(&self) -> u64 {
        self.pressure_caps
    }

    /// Wall time spent in each stage of the coupled step by this process \[s\] (not
    /// checkpointed: after a resume, since the resume).
    pub fn stage_times(&self) -> StageTimes {
        self.times
    }

    /// What the flow solver did in this process (not checkpointed: after a resume, since the
    /// resume).
    pub fn flow_counters(&self) -> FlowCounters {
        self.flow_counters
    }

    /// The implicit flow solver's options (`None` for an explicit scene), for drivers that
    /// change them between steps (e.g. the preconditioner of a replay); the changed options
    /// go into the next checkpoint.
    pub fn implicit_options_mut(&mut self) -> Option<&mut ImplicitOptions> {
        match &mut self.solver {
            Solver::Implicit(_, o) => Some(o),
            Solver::Explicit(..) => None,
        }
    }

    /// The implicit solver's report of the last flow step (`None` before the first one in this
    /// process, and with the explicit scheme).
    pub fn last_implicit_report(&self) -> Option<flow::ImplicitReport> {
        self.last_implicit
    }

    /// Remeshes so far.
    pub fn remeshes(&self) -> u64 {
        self.remeshes
    }

    /// Breakthrough by the scene's criterion (`run.breakthrough`), once it happened.
    pub fn breakthrough(&self) -> Option<&Breakthrough> {
        self.fracture.breakthrough()
    }

    /// The fracture tracker: both criteria's breakthroughs, the first break.
    pub fn fracture(&self) -> &FractureTracker {
        &self.fracture
    }

    /// The first broken bond's grains, if any bond broke.
    pub fn first_break(&self) -> Option<(usize, usize)> {
        self.fracture.first_break()
    }

    /// Mass bookkeeping now.
    pub fn mass_balance(&self) -> MassBalance {
        let liquid = total(&self.state.m_q);
        let gas = total(&self.state.m_p);
        let injected = self.injected_before + self.state.injected_q + self.state.injected_p;
        let err = liquid + gas - self.initial_mass - injected;
        let scale = self.initial_mass.max(injected.abs());
        MassBalance {
            liquid_kg: liquid,
            gas_kg: gas,
            initial_kg: self.initial_mass,
            injected_kg: injected,
            rel_error: if scale > 0.0 { err.abs() / scale } else { 0.0 },
        }
    }

    /// The slot pressure at `time` \[s\] on its ramp (`injection.ramp_time`), in the forces and
    /// in the flow's reservoir.
    fn ramp_slot(&mut self, time: f64) -> Result<(), HfError> {
        let (p0, p1, ramp, _) = self.slot_ramp;
        if ramp <= 0.0 {
            return Ok(());
        }
        let t0 = *self.slot_ramp.3.get_or_insert(time);
        let p = p0 + (p1 - p0) * ((time - t0) / ramp).clamp(0.0, 1.0);
        if p != self.slot_pressure {
            self.slot_pressure = p;
            self.reservoirs[0].reservoir.pressure = p;
            self.net
                .network
                .set_reservoir(0, self.reservoirs[0].reservoir)?;
        }
        Ok(())
    }

    /// Sets the DEM external loads from the current pore pressures (stage 1's input): the exact
    /// virtual work of the VP pressures on the fluid volumes (`porenet::VirtualWork`), so the
    /// coupling conserves energy (docs/coupling.md, "Energy-consistent fluid forces").
    ///
    /// A VP pressure above `force_pressure_cap` (twice the injection pressure) loads the grains
    /// at the cap. Such pressures come from a pore squeezed faster than its fluid can leave —
    /// an isolated pocket beside a closing contact, a fluid spring far stiffer than one DEM step
    /// resolves — and grow without bound towards the Peng–Robinson covolume: measured on the
    /// small scene after breakthrough, a one-VP pocket went from 386 MPa to 7e13 Pa in one step
    /// and its 5e6 N launched a grain at 8e4 m/s into its neighbour (docs/coupling.md,
    /// "Session 7"). Capped loads break the forces' energy consistency only while capped;
    /// each capped VP-step is counted (`pressure_caps`).
    fn apply_fluid_forces(&mut self, world: &mut World) -> Result<(), HfError> {
        let input = input_of(world, self.walls);
        self.force_cells.pressures(
            &self.state.pressure,
            &self.state.volume,
            &mut self.force_pressure,
        );
        self.pressure_caps += cap_pressures(&mut self.force_pressure, self.force_pressure_cap);
        match self.force_rule {
            ForceRule::VirtualWork => self.virtual_work.forces(
                &self.mesh,
                &input,
                &self.force_pressure,
                Some(self.slot_pressure),
                &mut self.forces,
            )?,
            ForceRule::Segment => {
                let loads = porenet::FluidLoads {
                    vp_pressure: &self.force_pressure,
                    s2s_pressure: None,
                    slot_pressure: Some(self.slot_pressure),
                    t2t_shear: None,
                    s2s_shear: None,
                };
                porenet::fluid_forces(&self.mesh, &input, &loads, &mut self.forces)?;
            }
        }
        world.set_external_loads(&self.forces.fx, &self.forces.fy, &self.forces.moment)?;
        if self.walls_take_fluid_load {
            // The servo sees the fluid's load relaxed over WALL_LOAD_RELAXATION_STEPS: the
            // fluid next to a wall is a far stiffer spring than the grains the servo gain is
            // sized for (K·(L·t)²/V), and fed back step by step its pressure fluctuations
            // drive the servo unstable (measured: side walls at 0.6 m/s within 100 steps).
            let a = 1.0 / WALL_LOAD_RELAXATION_STEPS;
            for k in 0..4 {
                let f = self.forces.wall_force[k];
                self.wall_load[k] = match self.wall_load_started {
                    true => self.wall_load[k] + a * (f - self.wall_load[k]),
                    false => f,
                };
            }
            self.wall_load_started = true;
            // porenet's wall order (left, right, bottom, top) is dem's `WallSide::ALL`.
            for (side, f) in WallSide::ALL.into_iter().zip(self.wall_load) {
                world.set_wall_external_force(side, f)?;
            }
        }
        Ok(())
    }

    /// One coupled step of `dt` = the DEM step (spec §5).
    pub fn step(&mut self, world: &mut World, scene: &Scene, time: f64) -> Result<(), HfError> {
        let dt = world.time_step();
        let mut lap = Lap::start();
        self.ramp_slot(time)?;
        // (1) mechanics with the fluid forces of the current pressures.
        self.apply_fluid_forces(world)?;
        if self.force_rule == ForceRule::Segment {
            let p = world.particles();
            self.before.0.clear();
            self.before.0.extend_from_slice(p.x());
            self.before.1.clear();
            self.before.1.extend_from_slice(p.y());
            self.before.2.clear();
            self.before.2.extend_from_slice(p.theta());
        }
        let walls_before = self.walls;
        world.step()?;
        if self.force_rule == ForceRule::Segment {
            // The segment rule's own volume changes over this step, on the geometry its forces
            // were computed on (porenet::segment_volume_changes): Σ P·ΔV = the forces' work.
            let p = world.particles();
            let (b0, b1, b2) = &self.before;
            let (dx, dy, dth) = &mut self.displacement;
            for (out, now, was) in [(dx, p.x(), b0), (dy, p.y(), b1), (dth, p.theta(), b2)] {
                out.clear();
                out.extend(now.iter().zip(was).map(|(a, b)| a - b));
            }
            let (dx, dy, dth) = &self.displacement;
            let now = mesh_walls(world)?;
            let ds = [
                walls_before.x_min - now.x_min,
                now.x_max - walls_before.x_max,
                walls_before.y_min - now.y_min,
                now.y_max - walls_before.y_max,
            ];
            let input_before = MeshInput {
                x: b0,
                y: b1,
                radius: world.particles().radius(),
                theta: b2,
                walls: walls_before,
            };
            let disp = porenet::Displacements {
                dx,
                dy,
                dtheta: dth,
                walls: self.walls_take_fluid_load.then_some(ds),
            };
            porenet::segment_volume_changes(
                &self.mesh,
                &input_before,
                &disp,
                true,
                &mut self.segment_dv,
            )?;
        }
        lap.to(&mut self.times.mechanics);
        // (3) mesh motion; remesh + transfer when triggered.
        self.walls = mesh_walls(world)?;
        let input = input_of(world, self.walls);
        let law = scene.network.s2s_aperture();
        porenet::move_mesh(&mut self.mesh, &input, dt)?;
        world.contacts_into(&mut self.contacts);
        if self.force_rule == ForceRule::Segment {
            // Fluid volume = last step's + the segment rule's change, kept as the offset from
            // the moved mesh's volume (a remesh below carries it). The dual volume drifts from
            // the mesh's (it is the film model's volume, not the overlapping discs'): beside a
            // closing contact by ~3 % of the VP per 1000 steps, without bound. The offset
            // therefore decays over `volume_relaxation_steps`, bounding the drift at rate × N;
            // the decay is volume change without grain work, an energy error of P·ΔV per step.
            let keep = self.volume_keep;
            for i in 0..self.volume_change.len() {
                self.volume_change[i] =
                    (self.state.volume[i] + self.segment_dv[i] - self.mesh.vp_volume[i]) * keep;
            }
        }
        let remesh = porenet::needs_remesh(&self.mesh, &input)?;
        lap.to(&mut self.times.mesh_motion);
        if let Some(reason) = remesh {
            self.remesh(world, scene, Some(reason))?;
            self.fracture
                .update_pores(world, &self.mesh, &self.walls, time + dt);
            lap.to(&mut self.times.remesh);
        } else {
            // (4) apertures from the contact stresses.
            self.net
                .update_apertures(&self.mesh, &self.contacts, &law)?;
            match self.force_rule {
                ForceRule::VirtualWork => self
                    .virtual_work
                    .volume_change(&self.mesh, &mut self.volume_change),
                // Set above, before the remesh check.
                ForceRule::Segment => {}
            }
            self.force_cells
                .spread_volume_change(&self.mesh.vp_volume, &mut self.volume_change);
            // A VP's fluid volume may not fall below what its mass fills at the density cap
            // (twice the injection pressure): the grains move on last step's pressures, and
            // beside a sliver the fluid is a far stiffer spring than one DEM step resolves, so
            // it can be squeezed past the Peng–Robinson covolume within a step (measured: VP
            // 283, 1.27e-14 m³ at 1157 kg/m³, stopped a run). The clamp keeps the volume
            // where the fluid would push back; each use is counted (`volume_clamps`).
            let cap = self.density_cap;
            for (i, d) in self.volume_change.iter_mut().enumerate() {
                let v_min = ((self.state.m_q[i] + self.state.m_p[i]) / cap).max(self.volume_floor);
                if self.mesh.vp_volume[i] + *d < v_min {
                    *d = v_min - self.mesh.vp_volume[i];
                    self.volume_clamps += 1;
                }
            }
            // The state still holds last step's fluid volumes: the finite difference makes the
            // flow's V + dV/dt·dt land on this step's fluid volume.
            let inv_dt = 1.0 / dt;
            for (i, d) in self.state.dvdt.iter_mut().enumerate() {
                *d = (self.mesh.vp_volume[i] + self.volume_change[i] - self.state.volume[i])
                    * inv_dt;
            }
            lap.to(&mut self.times.apertures);
        }
        // (5) flow over the mechanical step, or over the last `time.flow_every` of them. On a
        // step without flow the VPs go to their end-of-step volumes now, at fixed mass.
        self.flow_pending += 1;
        let flow_now = self.flow_pending >= scene.time.flow_every;
        if !flow_now {
            for (i, v) in self.state.volume.iter_mut().enumerate() {
                *v = self.mesh.vp_volume[i] + self.volume_change[i];
            }
        }
        // Clusters of slivers are one well-mixed pore (crate::force_cells), mixed over the
        // volumes the flow starts the step from (mixing over the end-of-step volumes overfilled
        // a sliver whose volume was to grow eightfold within the step; a step without flow
        // mixes over its end volumes, which are the next flow step's start).
        // With heat, the energy is mixed with the masses (`HeatStage::mix_clusters`), after a
        // heat step over the transport so far: mixing the masses alone left the heat stage's
        // masses behind the flow's (a VP "would become −5e-16 kg").
        let mut eos_current = false;
        if self.force_cells.merged() {
            if let Some(h) = &mut self.heat {
                h.flush(&self.mesh, &self.net, &mut self.state, &self.fluids)?;
            }
            let mixed = self.force_cells.mix_masses(
                &self.state.volume,
                &mut self.state.m_q,
                &mut self.state.m_p,
            );
            match (&mut self.heat, mixed) {
                (Some(h), true) => {
                    h.mix_clusters(&self.force_cells, &mut self.state, &self.fluids)?
                }
                (None, true) => self.state.update_eos(&self.fluids)?,
                _ => {}
            }
            eos_current = mixed;
        }
        lap.to(&mut self.times.clusters);
        // The flow step: the state's volumes are those at the start of the step; the solver
        // advances them with dV/dt, this step's volume change spread over the flow step.
        if flow_now {
            let n = std::mem::take(&mut self.flow_pending);
            let dt_flow = dt * f64::from(n);
            if n > 1 {
                let share = 1.0 / f64::from(n);
                for d in self.state.dvdt.iter_mut() {
                    *d *= share;
                }
            }
            match &mut self.solver {
                Solver::Implicit(s, o) => {
                    let r = s.step(&self.net.network, &mut self.state, &self.fluids, dt_flow, o)?;
                    self.flow_counters.add_implicit(&r);
                    self.last_implicit = Some(r);
                }
                Solver::Explicit(s, o) => {
                    let r = s.step(&self.net.network, &mut self.state, &self.fluids, dt_flow, o)?;
                    self.flow_counters.add_explicit(r.substeps);
                    self.last_flow = (r.substeps, r.limiting_vp);
                }
            }
        }
        if flow_now {
            // Volumes from the mesh itself, so round-off in V + dV/dt·dt does not drift
            // (masses, the conserved quantity, are untouched). A step without flow set them
            // before the clusters mixed.
            for (i, v) in self.state.volume.iter_mut().enumerate() {
                *v = self.mesh.vp_volume[i] + self.volume_change[i];
            }
        } else if !eos_current {
            // Between flow steps each VP's pressure follows its own volume at fixed mass, so
            // the grains feel a squeezed pore at once (the fluid is far stiffer than the step
            // over which transport is lagged).
            self.state.update_eos(&self.fluids)?;
        }
        lap.to(&mut self.times.flow);
        // (6) heat with the flow's transported masses; (2) radii for the next step.
        if let Some(h) = &mut self.heat {
            h.step(world, &self.mesh, &self.net, &mut self.state, &self.fluids)?;
        }
        lap.to(&mut self.times.heat);
        // (7) diagnostics: fracture tracking.
        if self.fracture.update(world, time + dt) {
            self.fracture
                .update_pores(world, &self.mesh, &self.walls, time + dt);
        }
        lap.to(&mut self.times.diagnostics);
        Ok(())
    }

    /// Rebuild the mesh, move the masses conservatively, rebuild network, state and solver.
    fn remesh(
        &mut self,
        world: &World,
        scene: &Scene,
        reason: Option<porenet::RemeshReason>,
    ) -> Result<(), HfError> {
        let input = input_of(world, self.walls);
        // The segment rule's fluid volumes are carried through the remesh as an offset from
        // the mesh volume (an extensive field, moved like the masses), so the pressures do not
        // jump: resetting them to the new mesh volumes turned 66 MPa into 170 MPa in a slot VP.
        let carry = self.force_rule == ForceRule::Segment;
        let mut fields = vec![self.state.m_q.clone(), self.state.m_p.clone()];
        if carry {
            fields.push(self.volume_change.clone());
        }
        let n_moved = fields.len();
        let mut heat_moved = match &mut self.heat {
            Some(h) => h.before_remesh(&self.mesh, &self.net, &mut self.state, &self.fluids)?,
            None => Default::default(),
        };
        fields.append(&mut heat_moved.vp);
        let solid = &mut heat_moved.solid;
        porenet::remesh_and_transfer(&mut self.mesh, &input, reason, &mut fields, solid)?;
        heat_moved.vp = fields.split_off(n_moved);
        self.remeshes += 1;
        // The new mesh is its own reference: its fluid volumes start at the mesh volumes.
        self.virtual_work = porenet::VirtualWork::new(&self.mesh);
        let (k, dt, m) = self.cell_params;
        self.force_cells = if scene.network.sliver_clusters {
            ForceCells::new(&self.mesh, k, dt, m)
        } else {
            ForceCells::none(self.mesh.n_vp())
        };
        let offset = if carry { fields.pop() } else { None };
        self.volume_change.clear();
        self.volume_change.resize(self.mesh.n_vp(), 0.0);
        if let Some(offset) = offset {
            // A transfer can hand a sliver more negative offset than it has volume (its old
            // neighbour was shrinking); bound the fluid volume to [½, 2]× the mesh volume.
            for ((d, o), &v) in self
                .volume_change
                .iter_mut()
                .zip(offset)
                .zip(&self.mesh.vp_volume)
            {
                *d = o.clamp(-0.5 * v, v);
            }
        }
        let law = scene.network.s2s_aperture();
        self.net = PoreNetwork::build(
            &self.mesh,
            &self.walls,
            &self.contacts,
            &law,
            world.thickness(),
            &self.reservoirs,
        )?;
        if law.crack_opening {
            self.net
                .open_crack_gaps(&self.mesh, &broken_bonds(world), &law)?;
        }
        self.injected_before += self.state.injected_q + self.state.injected_p;
        let n = self.mesh.n_vp();
        let mut m_p = fields.pop().expect("two fields");
        let mut m_q = fields.pop().expect("two fields");
        // A remesh can make near-degenerate VPs (measured down to 7e-25 m³): their capacity is
        // below the round-off of the fluxes through them, and the flow overfills them. Their
        // fluid volume gets a floor (`volume_floor`, 1e-6 of the median VP: ~1e-17 m³ each, a
        // 1e-9 share of the pore volume).
        let floor = self.volume_floor;
        for (d, &v) in self.volume_change.iter_mut().zip(&self.mesh.vp_volume) {
            *d = (v + *d).max(floor) - v;
        }
        let fluid_volume: Vec<f64> = self
            .mesh
            .vp_volume
            .iter()
            .zip(&self.volume_change)
            .map(|(v, d)| v + d)
            .collect();
        self.equalised_regions += equalise_overfilled(
            &self.mesh,
            &fluid_volume,
            &mut m_q,
            &mut m_p,
            self.density_cap,
        );
        // Mass may cross pore regions here, so the heat stage's fields (fluid energy and its
        // copies of the masses) first follow the equalised masses region by region, then move
        // with the overflow in proportion (re-deriving energy region by region after a move
        // across regions broke the energy balance: 1.5e-6, then 3.5e-6 with the drive).
        if let Some(h) = &self.heat {
            h.follow_region_masses(&self.mesh, &mut heat_moved, &m_q, &m_p)?;
        }
        self.equalised_regions += overflow_to_neighbours(
            &self.mesh,
            &fluid_volume,
            &mut m_q,
            &mut m_p,
            self.density_cap,
            &mut heat_moved.vp,
        );
        // With heat, the new flow state starts at the transferred temperatures.
        let temperature = match &mut self.heat {
            Some(h) => h.after_remesh(&self.mesh, &self.net, heat_moved, (&m_q, &m_p))?,
            None => vec![self.fluid_temperature; n],
        };
        self.state = FlowState::from_masses(
            &self.net.network,
            &self.fluids,
            fluid_volume,
            vec![0.0; n],
            m_q,
            m_p,
            temperature,
        )?;
        self.solver = match &self.solver {
            Solver::Implicit(_, o) => Solver::Implicit(Box::new(ImplicitSolver::new()), *o),
            Solver::Explicit(_, o) => {
                Solver::Explicit(Box::new(ExplicitSolver::new(&self.net.network)), *o)
            }
        };
        self.fracture.refresh_slot(world, &self.mesh);
        Ok(())
    }
}

/// Holds every pressure in `p` \[Pa\] at most at `cap` \[Pa\]; returns how many were above it.
/// A NaN stays NaN (the flow stage reports those).
fn cap_pressures(p: &mut [f64], cap: f64) -> u64 {
    let mut n = 0;
    for x in p.iter_mut() {
        if *x > cap {
            *x = cap;
            n += 1;
        }
    }
    n
}

/// Steps over which the servos' view of the fluid's wall load relaxes to the current one.
const WALL_LOAD_RELAXATION_STEPS: f64 = 1000.0;

/// After a transfer, mass whose old pore area became solid lands in the new VPs of the same pore
/// region (porenet); when a pocket closes, that can pack more liquid into a sliver than the
/// Peng–Robinson covolume allows. For every region with a VP above `cap` (liquid density,
/// kg/m³, or gas filling a VP past the same mass per volume), spread the region's liquid and gas
/// masses over its VPs in proportion to their fluid volumes `volume` (m³): conservative (the
/// region total is kept to round-off) and local (the region is one connected pore). Returns the
/// regions changed.
fn equalise_overfilled(
    mesh: &Mesh,
    volume: &[f64],
    m_q: &mut [f64],
    m_p: &mut [f64],
    cap: f64,
) -> u64 {
    let nr = mesh.n_regions;
    let mut over = vec![false; nr];
    for i in 0..mesh.n_vp() {
        let v = volume[i];
        if (m_q[i] + m_p[i]) > cap * v {
            over[mesh.vp_region[i] as usize] = true;
        }
    }
    if !over.iter().any(|&o| o) {
        return 0;
    }
    let mut vol = vec![0.0; nr];
    let mut mq = vec![0.0; nr];
    let mut mp = vec![0.0; nr];
    for i in 0..mesh.n_vp() {
        let r = mesh.vp_region[i] as usize;
        if over[r] {
            vol[r] += volume[i];
            mq[r] += m_q[i];
            mp[r] += m_p[i];
        }
    }
    for i in 0..mesh.n_vp() {
        let r = mesh.vp_region[i] as usize;
        if over[r] && vol[r] > 0.0 {
            let f = volume[i] / vol[r];
            m_q[i] = mq[r] * f;
            m_p[i] = mp[r] * f;
        }
    }
    over.iter().filter(|&&o| o).count() as u64
}

/// When a whole pore region is still above `cap` after [`equalise_overfilled`] (a pocket that
/// closed onto a sliver), pass each overfilled VP's excess mass to its T2T and S2S neighbours in
/// proportion to their volumes, pass after pass (at most 64), until no VP is above the cap.
/// Conservative (mass only moves); the liquid/gas split of the moved mass is the VP's. Returns
/// the VPs that overflowed. Each of `carried` (per-VP extensive fields that belong to the mass,
/// e.g. the heat stage's fluid energy) moves in the same proportion as the mass it leaves.
fn overflow_to_neighbours(
    mesh: &Mesh,
    volume: &[f64],
    m_q: &mut [f64],
    m_p: &mut [f64],
    cap: f64,
    carried: &mut [Vec<f64>],
) -> u64 {
    let n = volume.len();
    let over = |i: usize, m_q: &[f64], m_p: &[f64]| m_q[i] + m_p[i] > cap * volume[i];
    if !(0..n).any(|i| over(i, m_q, m_p)) {
        return 0;
    }
    let mut nb: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut link = |a: u32, b: u32| {
        if a != porenet::NONE && b != porenet::NONE && a != b {
            nb[a as usize].push(b);
            nb[b as usize].push(a);
        }
    };
    for k in 0..mesh.t2t.vp_a.len() {
        link(mesh.t2t.vp_a[k], mesh.t2t.vp_b[k]);
    }
    for k in 0..mesh.s2s.vp_a.len() {
        link(mesh.s2s.vp_a[k], mesh.s2s.vp_b[k]);
    }
    // A VP with no channel (a sliver fed only by the slot) overflows into the VPs it shares a
    // mesh vertex with.
    if (0..n).any(|i| nb[i].is_empty() && over(i, m_q, m_p)) {
        let touch = crate::vp_touch::VpTouch::new(mesh);
        for (i, list) in nb.iter_mut().enumerate() {
            if list.is_empty() {
                *list = touch.of(mesh, i);
            }
        }
    }
    let mut moved = 0;
    for _ in 0..64 {
        let mut any = false;
        for i in 0..n {
            if !over(i, m_q, m_p) || nb[i].is_empty() {
                continue;
            }
            let m = m_q[i] + m_p[i];
            let excess = m - 0.999 * cap * volume[i];
            let (fq, fp) = (m_q[i] / m, m_p[i] / m);
            let vn: f64 = nb[i].iter().map(|&j| volume[j as usize]).sum();
            if vn <= 0.0 {
                continue;
            }
            for &j in &nb[i] {
                let share = excess * volume[j as usize] / vn;
                m_q[j as usize] += share * fq;
                m_p[j as usize] += share * fp;
                for f in carried.iter_mut() {
                    f[j as usize] += f[i] * (share / m);
                }
            }
            m_q[i] -= excess * fq;
            m_p[i] -= excess * fp;
            for f in carried.iter_mut() {
                f[i] -= f[i] * (excess / m);
            }
            moved += 1;
            any = true;
        }
        if !any {
            break;
        }
    }
    moved
}

/// Sum in index order (deterministic).
/// The broken bonds `(i, j, U0 [m])` of `world`.
fn broken_bonds(world: &World) -> Vec<(usize, usize, f64)> {
    world
        .bonds()
        .into_iter()
        .filter(|b| b.broken)
        .map(|b| (b.i, b.j, b.u0))
        .collect()
}

fn total(v: &[f64]) -> f64 {
    v.iter().sum()
}

#[cfg(test)]
mod tests {
    use super::cap_pressures;

    /// Pressures above the cap are held at it and counted; those at or below it, and a NaN,
    /// are left as they are (bit for bit).
    #[test]
    fn cap_pressures_holds_only_what_exceeds_the_cap() {
        let mut p = vec![15e6, 180e6, 180.000001e6, 7e13, -2e6, f64::NAN, 0.0];
        let before = p.clone();
        assert_eq!(cap_pressures(&mut p, 180e6), 2);
        assert_eq!(p[2], 180e6);
        assert_eq!(p[3], 180e6);
        for i in [0, 1, 4, 6] {
            assert_eq!(p[i].to_bits(), before[i].to_bits(), "entry {i}");
        }
        assert!(p[5].is_nan());
    }
}
