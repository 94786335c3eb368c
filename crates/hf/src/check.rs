//! `porefrac check SCENE.toml`: validate a scene without running it, list the stages it
//! composes, its stability limits and an estimated cost.
//!
//! Unless `quick`, the specimen is prepared (seconds on the paper's 30 × 30 mm specimen) so the
//! DEM critical step, the explicit flow limit on the initial pore mesh and the cost per step
//! can be measured on the real specimen. The cost per step is measured by timing a few steps on
//! a copy of the prepared specimen — mechanical steps, and for injection scenes coupled steps on
//! the unconfined specimen — so it is as noisy as the machine is loaded, and the estimate of
//! the whole run is an upper bound: steps × the cost of the most expensive stage's step.

use std::fmt;
use std::time::Instant;

use dem::World;
use flow::{ExplicitSolver, FlowState, Reservoir};
use porenet::{InjectionSlot, MeshInput};
use serde::Serialize;

use crate::coupled::{coupled_stages, Coupled, CoupledStage};
use crate::error::HfError;
use crate::flow_network::{PoreNetwork, ReservoirSite, SiteReservoir};
use crate::permeability::{mesh_params, mesh_walls};
use crate::progress::format_duration;
use crate::scene::{FlowScheme, Scene};
use crate::simulation::{Preparation, Simulation, StageKind};

/// Wall-clock budget for timing mechanical or coupled steps in a check, s.
const TIMING_BUDGET_S: f64 = 0.5;
/// Most steps timed per kind (enough to average the per-step noise of a few µs).
const TIMING_MAX_STEPS: u64 = 500;

/// The explicit flow stability limit on the initial pore mesh (spec §3.2, §5).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlowLimit {
    /// `"explicit"` or `"implicit"`.
    pub scheme: FlowScheme,
    /// The explicit stability limit without the safety factor, s.
    pub explicit_limit_s: f64,
    /// The sub-step the explicit scheme uses: `time.explicit_safety` × the limit, s.
    pub explicit_substep_s: f64,
    /// The virtual pore that sets the limit.
    pub limiting_vp: usize,
    /// Flow sub-steps per mechanical step with the explicit scheme (`ceil(dt / sub-step)`).
    pub substeps_per_step: u64,
    /// Virtual pores of the initial mesh.
    pub vps: usize,
    /// Flow channels (T2T and S2S) of the initial mesh.
    pub channels: usize,
}

/// Measured cost of the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CostEstimate {
    /// Mechanical steps timed, and their mean wall time, s.
    pub dem_steps_timed: u64,
    /// Mean wall time of one mechanical step, s.
    pub dem_step_s: f64,
    /// Coupled steps timed (injection scenes), and their mean wall time, s.
    pub coupled_steps_timed: Option<u64>,
    /// Mean wall time of one coupled step (injection scenes), s.
    pub coupled_step_s: Option<f64>,
    /// Why coupled steps could not be timed, if they could not.
    pub coupled_timing_error: Option<String>,
    /// Most steps of the run (`run.steps` or `--steps`).
    pub max_steps: u64,
    /// Upper bound of the run's wall time: `max_steps` × the costlier per-step time, s.
    pub max_wall_time_s: f64,
    /// Wall time per millisecond of simulated time at the run's `dt` (the paper's
    /// breakthroughs take 1–25 ms), s.
    pub wall_time_per_simulated_ms_s: f64,
    /// How the estimate was made.
    pub method: String,
}

/// What `porefrac check` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckReport {
    /// The scene's title.
    pub title: Option<String>,
    /// Always true in a report (an invalid scene is an error instead).
    pub valid: bool,
    /// Whether preparation and measurements were skipped (`--quick`).
    pub quick: bool,
    /// The stages of the simulation, in order.
    pub stages: Vec<StageKind>,
    /// The stages of one coupled step (injection scenes), in order.
    pub coupled_stages: Option<Vec<CoupledStage>>,
    /// `run.dt` as written, s (None: derived from the DEM critical step).
    pub scene_dt_s: Option<f64>,
    /// The mechanical step the run uses, s (None with `--quick` and no `run.dt`).
    pub dt_s: Option<f64>,
    /// The DEM critical step `sqrt(m_min / Kn_max)` of the prepared specimen, s.
    pub dem_critical_dt_s: Option<f64>,
    /// The explicit flow limit on the initial mesh (injection scenes).
    pub flow: Option<FlowLimit>,
    /// What preparation produced.
    pub preparation: Option<Preparation>,
    /// Measured cost per step and the run's upper bound.
    pub cost: Option<CostEstimate>,
    /// Things that are allowed but probably not meant.
    pub warnings: Vec<String>,
}

/// Check `scene` (already parsed and validated). `max_steps` overrides `run.steps`. With
/// `quick`, nothing is prepared: the report has the stages and the scene's own numbers only.
pub fn check(scene: &Scene, max_steps: Option<u64>, quick: bool) -> Result<CheckReport, HfError> {
    let injection = scene.injection.is_some();
    let mut report = CheckReport {
        title: scene.title.clone(),
        valid: true,
        quick,
        stages: stage_list(scene),
        coupled_stages: injection.then(|| coupled_stages(scene)),
        scene_dt_s: scene.run.dt,
        dt_s: scene.run.dt,
        dem_critical_dt_s: None,
        flow: None,
        preparation: None,
        cost: None,
        warnings: warnings(scene),
    };
    if quick {
        return Ok(report);
    }
    // Preparation also applies the DEM step check (run.dt above the critical step).
    let sim = Simulation::from_scene(scene)?;
    debug_assert_eq!(sim.stages(), report.stages.as_slice());
    let world = sim.world();
    report.dt_s = Some(sim.dt());
    report.dem_critical_dt_s = Some(world.critical_time_step());
    report.preparation = Some(sim.preparation().clone());
    if injection {
        report.flow = Some(explicit_limit(world, scene)?);
    }
    report.cost = Some(measure_cost(
        world,
        scene,
        max_steps.unwrap_or(scene.run.steps),
    ));
    Ok(report)
}

/// The stages [`Simulation::from_scene`] composes, without preparing anything (same rules).
pub fn stage_list(scene: &Scene) -> Vec<StageKind> {
    let mut v = Vec::new();
    if scene
        .walls
        .modes()
        .iter()
        .any(|(_, m)| *m == crate::scene::WallMode::Servo)
    {
        v.push(StageKind::Confine);
    }
    if scene.loading.is_some() {
        v.push(StageKind::Load);
    }
    if scene.permeability.is_some() {
        v.push(StageKind::Permeability);
    }
    if scene.injection.is_some() {
        v.push(StageKind::Inject);
    }
    if v.is_empty() {
        v.push(StageKind::Hold);
    }
    v
}

/// Allowed but suspicious settings.
fn warnings(scene: &Scene) -> Vec<String> {
    let mut w = Vec::new();
    if let (Some(inj), Some(init)) = (&scene.injection, &scene.initial) {
        if !scene.physics.heat && inj.temperature != init.fluid_temperature() {
            w.push(format!(
                "injection.temperature = {} K differs from the pore fluid's {} K, but \
                 physics.heat = false: temperatures do not evolve (the pores stay at {} K)",
                inj.temperature,
                init.fluid_temperature(),
                init.fluid_temperature()
            ));
        }
    }
    if let Some(inj) = &scene.injection {
        // Below the freezing point of water at atmospheric pressure: the PR liquid has no ice.
        if inj.temperature < 273.15 {
            w.push(format!(
                "injection.temperature = {} K is below 273.15 K: the model has no ice, the \
                 liquid stays liquid",
                inj.temperature
            ));
        }
        let p0 = scene.initial.as_ref().map_or(15e6, |i| i.pore_pressure);
        let confinement = scene.walls.p1.min(scene.walls.p2);
        if p0 >= confinement {
            w.push(format!(
                "initial.pore_pressure = {p0} Pa is not below the confinement \
                 min(walls.p1, walls.p2) = {confinement} Pa: the grains start at zero or \
                 tensile effective stress"
            ));
        }
    }
    if scene.injection.is_some() && scene.run.dt.is_none() {
        w.push(
            "run.dt is not set: the coupled step needs the paper's 1e-8 s on the test \
             specimens (docs/coupling.md)"
                .into(),
        );
    }
    w
}

/// The explicit flow stability limit on the initial pore mesh of the prepared (unconfined)
/// specimen in `world`. The mesh, network and flow state are built as `Coupled::new` builds
/// them (same helpers, same initial state); `Coupled` keeps them private, so they are rebuilt
/// here rather than exposed. With `time.flow_scheme = "explicit"` and `time.subcycle = false`,
/// a mechanical step above the limit is an error naming `time.subcycle`, as the flow step would
/// refuse it (with a message that names no scene key) once injection starts.
pub fn explicit_limit(world: &World, scene: &Scene) -> Result<FlowLimit, HfError> {
    let inj = scene.injection.as_ref().ok_or_else(|| {
        HfError::invalid("injection", "(missing)", "the flow limit needs [injection]")
    })?;
    let (p0, gas, tf) = scene
        .initial
        .as_ref()
        .map(|i| (i.pore_pressure, i.gas_fraction, i.fluid_temperature()))
        .unwrap_or((15e6, 0.0, 343.15));
    let fluids = scene.fluid.fluids()?;
    let walls = mesh_walls(world)?;
    let t = world.thickness();
    let mut params = mesh_params(scene, &walls, t);
    params.slot = InjectionSlot::centred(&walls, inj.slot_width);
    let p = world.particles();
    let input = MeshInput {
        x: p.x(),
        y: p.y(),
        radius: p.radius(),
        theta: p.theta(),
        walls,
    };
    let mesh = porenet::build_mesh(&input, &params)?;
    let reservoirs = [SiteReservoir {
        reservoir: Reservoir {
            pressure: inj.pressure,
            temperature: inj.temperature,
            alpha_q: 1.0,
        },
        site: ReservoirSite::Slot,
    }];
    let law = scene.network.s2s_aperture();
    let net = PoreNetwork::build(&mesh, &walls, &world.contacts(), &law, t, &reservoirs)?;
    let n = mesh.n_vp();
    let mut state = FlowState::from_pressure(
        &net.network,
        &fluids,
        mesh.vp_volume.clone(),
        vec![0.0; n],
        &vec![p0; n],
        &vec![1.0 - gas; n],
        vec![tf; n],
    )?;
    let mut solver = ExplicitSolver::new(&net.network);
    let (limit, vp) = solver.stability_limit(&net.network, &mut state, &fluids, 1.0)?;
    let safety = scene.time.explicit_safety;
    let substep = safety * limit;
    let dt = world.time_step();
    if scene.time.flow_scheme == FlowScheme::Explicit && !scene.time.subcycle && dt > substep {
        return Err(HfError::invalid(
            "time.subcycle",
            false,
            format!(
                "the mechanical step run.dt = {dt:e} s is above the explicit flow limit \
                 time.explicit_safety × {limit:e} s = {substep:e} s on the initial pore mesh \
                 (set by VP {vp}); set time.subcycle = true, a run.dt below {substep:e} s, or \
                 time.flow_scheme = \"implicit\""
            ),
        ));
    }
    Ok(FlowLimit {
        scheme: scene.time.flow_scheme,
        explicit_limit_s: limit,
        explicit_substep_s: substep,
        limiting_vp: vp,
        substeps_per_step: if substep > 0.0 {
            (dt / substep).ceil().max(1.0) as u64
        } else {
            0
        },
        vps: n,
        channels: net.network.n_channels(),
    })
}

/// Time steps until [`TIMING_BUDGET_S`] or [`TIMING_MAX_STEPS`]; returns (steps, mean s).
fn time_steps(mut step: impl FnMut() -> Result<(), HfError>) -> Result<(u64, f64), HfError> {
    let start = Instant::now();
    let mut n = 0;
    while n < TIMING_MAX_STEPS && (n < 5 || start.elapsed().as_secs_f64() < TIMING_BUDGET_S) {
        step()?;
        n += 1;
    }
    Ok((n, start.elapsed().as_secs_f64() / n as f64))
}

/// Time mechanical steps (and coupled steps for injection scenes) on copies of `world`.
fn measure_cost(world: &World, scene: &Scene, max_steps: u64) -> CostEstimate {
    let mut w = world.clone();
    let dem = time_steps(|| w.step().map_err(HfError::from));
    let (dem_n, dem_s) = dem.unwrap_or((0, f64::NAN));
    let mut coupled = None;
    let mut coupled_err = None;
    if scene.injection.is_some() {
        let mut w = world.clone();
        let r = Coupled::new(&w, scene).and_then(|mut c| {
            let mut t = 0.0;
            time_steps(|| {
                let dt = w.time_step();
                c.step(&mut w, scene, t)?;
                t += dt;
                Ok(())
            })
        });
        match r {
            Ok(v) => coupled = Some(v),
            Err(e) => coupled_err = Some(e.to_string()),
        }
    }
    let per_step = coupled.map(|c| c.1).unwrap_or(dem_s).max(dem_s);
    let dt = world.time_step();
    let method = if scene.injection.is_some() {
        format!(
            "timed {dem_n} mechanical steps and {} coupled steps on copies of the prepared, \
             unconfined specimen (at most {TIMING_BUDGET_S} s each); upper bound = steps × the \
             coupled step (confinement steps are cheaper; the run stops earlier at breakthrough)",
            coupled.map(|c| c.0).unwrap_or(0)
        )
    } else {
        format!(
            "timed {dem_n} mechanical steps on a copy of the prepared specimen (at most \
             {TIMING_BUDGET_S} s); upper bound = steps × that (stages stop at their own criteria)"
        )
    };
    CostEstimate {
        dem_steps_timed: dem_n,
        dem_step_s: dem_s,
        coupled_steps_timed: coupled.map(|c| c.0),
        coupled_step_s: coupled.map(|c| c.1),
        coupled_timing_error: coupled_err,
        max_steps,
        max_wall_time_s: max_steps as f64 * per_step,
        wall_time_per_simulated_ms_s: 1e-3 / dt * per_step,
        method,
    }
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "scene OK{}",
            self.title
                .as_ref()
                .map(|t| format!(": {t}"))
                .unwrap_or_default()
        )?;
        let names = |v: &[StageKind]| {
            v.iter()
                .map(|s| crate::progress::stage_name(Some(*s)))
                .collect::<Vec<_>>()
                .join(" -> ")
        };
        writeln!(f, "stages: {}", names(&self.stages))?;
        if let Some(cs) = &self.coupled_stages {
            let v: Vec<String> = cs
                .iter()
                .map(|s| {
                    serde_json::to_value(s)
                        .ok()
                        .and_then(|v| v.as_str().map(str::to_string))
                        .unwrap_or_else(|| format!("{s:?}"))
                })
                .collect();
            writeln!(f, "coupled step: {}", v.join(" -> "))?;
        }
        if let Some(p) = &self.preparation {
            writeln!(
                f,
                "specimen: {} grains, porosity {}, {} bonds ({}, {:.2} s)",
                p.grains,
                p.porosity
                    .map(|x| format!("{x:.4}"))
                    .unwrap_or_else(|| "n/a".into()),
                p.bonds,
                p.source,
                p.wall_time_s
            )?;
        }
        writeln!(f, "stability:")?;
        match (self.dt_s, self.scene_dt_s) {
            (Some(dt), Some(_)) => writeln!(f, "  mechanical step      {dt:.3e} s (run.dt)")?,
            (Some(dt), None) => writeln!(
                f,
                "  mechanical step      {dt:.3e} s (run.dt_safety × the critical step)"
            )?,
            (None, _) => writeln!(
                f,
                "  mechanical step      run.dt_safety × the critical step (--quick: not computed)"
            )?,
        }
        match self.dem_critical_dt_s {
            Some(c) => writeln!(
                f,
                "  DEM critical step    {c:.3e} s (dt / critical = {:.3})",
                self.dt_s.map(|d| d / c).unwrap_or(f64::NAN)
            )?,
            None => writeln!(
                f,
                "  DEM critical step    not computed (--quick skips preparing the specimen)"
            )?,
        }
        if let Some(fl) = &self.flow {
            writeln!(
                f,
                "  explicit flow limit  {:.3e} s on the initial mesh ({} VPs, {} channels; set by VP {})",
                fl.explicit_limit_s, fl.vps, fl.channels, fl.limiting_vp
            )?;
            match fl.scheme {
                FlowScheme::Explicit => writeln!(
                    f,
                    "  flow sub-step        {:.3e} s -> {} sub-step(s) per mechanical step",
                    fl.explicit_substep_s, fl.substeps_per_step
                )?,
                FlowScheme::Implicit => writeln!(
                    f,
                    "  flow scheme          implicit (one solve per mechanical step; the limit does not bind)"
                )?,
            }
        } else if self.coupled_stages.is_some() {
            writeln!(
                f,
                "  explicit flow limit  not computed (--quick skips building the pore mesh)"
            )?;
        }
        if let Some(c) = &self.cost {
            writeln!(f, "cost (estimate):")?;
            writeln!(
                f,
                "  mechanical step      {:.3e} s wall ({} timed)",
                c.dem_step_s, c.dem_steps_timed
            )?;
            if let (Some(s), Some(n)) = (c.coupled_step_s, c.coupled_steps_timed) {
                writeln!(f, "  coupled step         {s:.3e} s wall ({n} timed)")?;
            }
            if let Some(e) = &c.coupled_timing_error {
                writeln!(f, "  coupled step         not timed: {e}")?;
            }
            writeln!(
                f,
                "  whole run            <= {} wall (at most {} steps); {} per simulated ms",
                format_duration(c.max_wall_time_s),
                c.max_steps,
                format_duration(c.wall_time_per_simulated_ms_s)
            )?;
            writeln!(f, "  method: {}", c.method)?;
        }
        for w in &self.warnings {
            writeln!(f, "warning: {w}")?;
        }
        Ok(())
    }
}
