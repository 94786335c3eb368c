//! A simulation composed from a scene: the prepared (or loaded) specimen and the stages the scene
//! asks for, driven one mechanical step at a time.
//!
//! Stages now (issue 2): `Confine` (servo walls to the scene's confinement, to equilibrium),
//! `Load` (a calibration test: both platens driven at a constant speed) and `Hold` (plain steps,
//! when the scene neither confines nor loads). The coupled stages of issue 6 (pore mesh, flow,
//! heat) join this list; only those a scene needs are built.

use std::path::Path;
use std::time::Instant;

use dem::{Material, Packing, SpecimenShape, SpecimenSpec, Wall, WallControl, WallSide, World};

use crate::coupled::Coupled;
use crate::error::HfError;
use crate::permeability::{permeability_test, PermeabilityResult};
use crate::scene::{LoadingKind, LoadingSection, Scene, Shape, WallMode};
use crate::stress_strain::{brazilian_stress, uniaxial_stress, Sample, StressStrainCurve};
use crate::summary::Summary;

/// Steps between two checks of the confinement's equilibrium criterion: the unbalanced-force
/// ratio is a per-step quantity, so checking every step would only cost time.
const CONFINE_CHECK_EVERY: u64 = 50;

/// What a stage does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StageKind {
    /// Servo walls bring the specimen to the confinement stresses, to equilibrium.
    Confine,
    /// A calibration test: platens driven towards each other at a constant speed.
    Load,
    /// Plain mechanical steps (no stopping criterion but the step limit).
    Hold,
    /// The rigid permeability test (Eq. 55) on the frozen specimen: one steady solve, no
    /// mechanical step.
    Permeability,
    /// Hydraulic fracturing: the coupled step of spec §5 until breakthrough (or the step limit).
    Inject,
}

/// Why a run stopped.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum StopReason {
    /// Every stage met its own criterion.
    Completed,
    /// The caller's step limit was reached first.
    StepLimit,
    /// The caller's simulated-time limit was reached first.
    TimeLimit,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StopReason::Completed => "completed",
            StopReason::StepLimit => "step limit",
            StopReason::TimeLimit => "time limit",
        })
    }
}

/// When [`Simulation::run_until`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stop {
    /// When every stage is done, or after `max_steps` steps of this call.
    StagesDone {
        /// Step limit of this call.
        max_steps: u64,
    },
    /// After exactly this many steps (stage criteria still advance the stages).
    Steps(u64),
    /// When the simulated time reaches this value, s.
    Time(f64),
}

/// What preparation produced.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Preparation {
    /// Number of grains.
    pub grains: usize,
    /// Porosity measured at bonding (union of discs over the box), if known.
    pub porosity: Option<f64>,
    /// Bonds created.
    pub bonds: usize,
    /// Where the specimen came from: `"prepared"` or the packing file.
    pub source: String,
    /// Wall-clock time of the preparation, s.
    pub wall_time_s: f64,
}

/// The record of a running calibration test.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct LoadTest {
    kind: LoadingKind,
    /// Platen positions at the start of loading (bottom, top), m.
    start: Option<(f64, f64)>,
    /// Specimen length between the platens at the start, m.
    length0: f64,
    /// Contact length of the platens (uniaxial) or diameter (Brazilian), m.
    width0: f64,
    curve: StressStrainCurve,
}

/// A simulation composed from a scene.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct Simulation {
    scene: Scene,
    world: World,
    preparation: Preparation,
    stages: Vec<StageKind>,
    /// Index of the current stage in `stages` (`stages.len()` once all are done).
    current: usize,
    /// Steps taken in the current stage.
    stage_steps: u64,
    /// Steps and simulated time since preparation.
    steps: u64,
    time: f64,
    load: Option<LoadTest>,
    permeability: Option<PermeabilityResult>,
    coupled: Option<Box<Coupled>>,
    last_stop: Option<StopReason>,
}

impl Simulation {
    /// Prepare the specimen the scene describes (or load its packing), set its walls, and
    /// compose the stages.
    pub fn from_scene(scene: &Scene) -> Result<Simulation, HfError> {
        scene.validate()?;
        let material = material_of(scene);
        let start = Instant::now();
        let (mut world, preparation) = match scene.specimen.packing_path(&scene.base_dir) {
            Some(path) => load_packing(scene, &path, material)?,
            None => prepare(scene, material)?,
        };
        let preparation = Preparation {
            wall_time_s: start.elapsed().as_secs_f64(),
            ..preparation
        };
        let dt = match scene.run.dt {
            Some(dt) => dt,
            None => scene.run.dt_safety * world.critical_time_step(),
        };
        world.set_time_step(dt).map_err(|e| match e {
            dem::DemError::OutOfRange { .. } => HfError::invalid(
                "run.dt",
                dt,
                format!(
                    "above the DEM critical time step {:e} s; omit run.dt for {:e} s",
                    world.critical_time_step(),
                    scene.run.dt_safety * world.critical_time_step()
                ),
            ),
            other => HfError::Dem(other),
        })?;
        set_walls(&mut world, scene)?;
        let mut stages = Vec::new();
        let has_servo = scene
            .walls
            .modes()
            .iter()
            .any(|(_, m)| *m == WallMode::Servo);
        if has_servo {
            stages.push(StageKind::Confine);
        }
        if scene.loading.is_some() {
            stages.push(StageKind::Load);
        }
        if scene.permeability.is_some() {
            stages.push(StageKind::Permeability);
        }
        if scene.injection.is_some() {
            stages.push(StageKind::Inject);
        }
        if stages.is_empty() {
            stages.push(StageKind::Hold);
        }
        let load = scene.loading.as_ref().map(|l| LoadTest {
            kind: l.kind,
            start: None,
            length0: 0.0,
            width0: 0.0,
            curve: StressStrainCurve::default(),
        });
        let mut sim = Simulation {
            scene: scene.clone(),
            world,
            preparation,
            stages,
            current: 0,
            stage_steps: 0,
            steps: 0,
            time: 0.0,
            load,
            permeability: None,
            coupled: None,
            last_stop: None,
        };
        sim.enter_stage()?;
        Ok(sim)
    }

    /// Restore hook of [`crate::checkpoint`]: sets what serde skips (the scene's base
    /// directory). Every other field is stored whole, so nothing else needs rebuilding.
    pub(crate) fn restored(&mut self, base_dir: std::path::PathBuf) {
        self.scene.base_dir = base_dir;
    }

    /// The scene this simulation was composed from.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Changes `time.flow_every` from the next step on (a run split from a common checkpoint,
    /// for the error a coarser split costs). Steps already taken since the last flow step
    /// count towards the next one. Refused with the field named if `k` is 0.
    pub fn set_flow_every(&mut self, k: u32) -> Result<(), HfError> {
        let mut time = self.scene.time.clone();
        time.flow_every = k;
        time.validate()?;
        self.scene.time = time;
        Ok(())
    }

    /// Changes `physics.heat_scheme` from the next heat step on (a run split from a common
    /// checkpoint, for the error a scheme costs). A scene without heat is left as it is.
    pub fn set_heat_scheme(&mut self, scheme: crate::scene::HeatScheme) {
        self.scene.physics.heat_scheme = scheme;
        if let Some(heat) = self.coupled.as_mut().and_then(|c| c.heat_mut()) {
            heat.set_scheme(scheme);
        }
    }

    /// Changes `physics.heat_every` from the next step on (a run split from a common
    /// checkpoint, for the error a coarser heat cadence costs); steps since the last heat step
    /// count towards the next one. Refused with the field named if `n` is 0. A scene without
    /// heat keeps the value for nothing.
    pub fn set_heat_every(&mut self, n: u32) -> Result<(), HfError> {
        let mut physics = self.scene.physics.clone();
        physics.heat_every = n;
        physics.validate()?;
        self.scene.physics = physics;
        if let Some(heat) = self.coupled.as_mut().and_then(|c| c.heat_mut()) {
            heat.set_every(n);
        }
        Ok(())
    }

    /// True if the scene bonds grains to the bottom wall (`walls.bottom_adhesion`).
    pub fn has_wall_bonds(&self) -> bool {
        self.scene.walls.bottom_adhesion != dem::WallAdhesion::None
    }

    /// The mechanical state (grains, bonds, walls), for reading fields as arrays.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The mechanical state for the coupling stages (external loads, radii). Changing walls or
    /// the time step here bypasses the scene's stages.
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// What preparation produced.
    pub fn preparation(&self) -> &Preparation {
        &self.preparation
    }

    /// The stages composed from the scene, in order.
    pub fn stages(&self) -> &[StageKind] {
        &self.stages
    }

    /// The stage now running, `None` once all are done.
    pub fn current_stage(&self) -> Option<StageKind> {
        self.stages.get(self.current).copied()
    }

    /// DEM time step, s.
    pub fn dt(&self) -> f64 {
        self.world.time_step()
    }

    /// Mechanical steps since preparation.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time since preparation, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The coupled state (pore mesh, flow), once the Inject stage has started.
    pub fn coupled(&self) -> Option<&Coupled> {
        self.coupled.as_deref()
    }

    /// The implicit flow solver's options, once the Inject stage has started with the
    /// implicit scheme (see [`Coupled::implicit_options_mut`]).
    pub fn implicit_options_mut(&mut self) -> Option<&mut flow::ImplicitOptions> {
        self.coupled.as_deref_mut()?.implicit_options_mut()
    }

    /// The result of the permeability test, once its stage has run.
    pub fn permeability(&self) -> Option<&PermeabilityResult> {
        self.permeability.as_ref()
    }

    /// The stress–strain record of a calibration scene.
    pub fn curve(&self) -> Option<&StressStrainCurve> {
        self.load.as_ref().map(|l| &l.curve)
    }

    /// One mechanical step of the current stage, then the stage's criterion at its check
    /// interval (moving on to the next stage when met). Returns the stage that was stepped, or
    /// `None` if every stage was already done (then nothing happens).
    ///
    /// The step runs on a thread of rayon's pool (see `on_pool`).
    pub fn step(&mut self) -> Result<Option<StageKind>, HfError> {
        on_pool(|| self.step_here())
    }

    /// [`Simulation::step`] on the calling thread.
    fn step_here(&mut self) -> Result<Option<StageKind>, HfError> {
        let Some(stage) = self.current_stage() else {
            return Ok(None);
        };
        if stage == StageKind::Permeability {
            // The specimen is frozen: no mechanical step, one steady solve.
            self.permeability = Some(permeability_test(&self.world, &self.scene)?);
            self.leave_stage()?;
            return Ok(Some(stage));
        }
        if stage == StageKind::Inject {
            let c = self
                .coupled
                .as_mut()
                .expect("built when the Inject stage starts");
            c.step(&mut self.world, &self.scene, self.time)?;
        } else {
            self.world.step()?;
        }
        self.steps += 1;
        self.stage_steps += 1;
        self.time += self.world.time_step();
        let done = match stage {
            StageKind::Confine => self.stage_steps % CONFINE_CHECK_EVERY == 0 && self.confined(),
            StageKind::Load => self.sample_load(),
            StageKind::Hold => false,
            StageKind::Permeability => unreachable!("handled above without a step"),
            StageKind::Inject => self
                .coupled
                .as_ref()
                .is_some_and(|c| c.breakthrough().is_some()),
        };
        if done {
            self.leave_stage()?;
        }
        Ok(Some(stage))
    }

    /// Step until `stop`; returns why it stopped.
    pub fn run_until(&mut self, stop: Stop) -> Result<StopReason, HfError> {
        on_pool(|| self.run_until_here(stop))
    }

    /// [`Simulation::run_until`] on the calling thread (one hand-off to the pool for the whole
    /// loop instead of one per step).
    fn run_until_here(&mut self, stop: Stop) -> Result<StopReason, HfError> {
        let mut taken = 0u64;
        let reason = loop {
            if self.current_stage().is_none() {
                break StopReason::Completed;
            }
            match stop {
                Stop::StagesDone { max_steps } | Stop::Steps(max_steps) if taken >= max_steps => {
                    break StopReason::StepLimit;
                }
                Stop::Time(t) if self.time >= t => break StopReason::TimeLimit,
                _ => {}
            }
            self.step_here()?;
            taken += 1;
        };
        self.last_stop = Some(reason.clone());
        Ok(reason)
    }

    /// The summary of the run so far (`wall_time_s` is the preparation's; the caller who
    /// timed the whole command overwrites it).
    pub fn summary(&self) -> Summary {
        let w = &self.world;
        let mean = |sides: [WallSide; 2]| {
            let s: Vec<f64> = sides.iter().filter_map(|&s| w.wall_stress(s)).collect();
            if s.is_empty() {
                0.0
            } else {
                s.iter().sum::<f64>() / s.len() as f64
            }
        };
        let peak = self.curve().and_then(|c| c.peak());
        Summary {
            title: self.scene.title.clone(),
            stages: self.stages.clone(),
            steps: self.steps,
            wall_time_s: self.preparation.wall_time_s,
            prepare_wall_time_s: self.preparation.wall_time_s,
            sim_time_s: self.time,
            dt_s: w.time_step(),
            critical_dt_s: w.critical_time_step(),
            grains: w.len(),
            porosity: self.preparation.porosity,
            bonds: self.preparation.bonds,
            broken_bonds: w.broken_bond_count(),
            wall_bonds: self.has_wall_bonds().then(|| w.wall_bonds().len()),
            broken_wall_bonds: self.has_wall_bonds().then(|| w.broken_wall_bond_count()),
            thickness_m: w.thickness(),
            stress_horizontal_pa: mean([WallSide::Left, WallSide::Right]),
            stress_vertical_pa: mean([WallSide::Bottom, WallSide::Top]),
            unbalanced_force_ratio: w.unbalanced_force_ratio(),
            stop_reason: match (&self.last_stop, self.current_stage()) {
                (_, None) => StopReason::Completed.to_string(),
                (Some(r), _) => r.to_string(),
                (None, Some(_)) => "not run".to_string(),
            },
            peak_stress_pa: peak.map(|p| p.stress),
            strain_at_peak: peak.map(|p| p.strain),
            displacement_at_peak_m: peak.map(|p| p.displacement),
            permeability_m2: self.permeability.as_ref().map(|p| p.permeability_m2),
            permeability: self.permeability.clone(),
            coupled_stages: self.coupled.as_ref().map(|c| c.stages().to_vec()),
            breakthrough_time_s: self
                .coupled
                .as_ref()
                .and_then(|c| c.breakthrough().map(|b| b.time_s)),
            l_rel: self
                .coupled
                .as_ref()
                .and_then(|c| c.breakthrough().map(|b| b.l_rel)),
            breakthrough_path_xy: self
                .coupled
                .as_ref()
                .and_then(|c| c.breakthrough().map(|b| b.path_xy.clone())),
            breakthrough_criterion: self.coupled.as_ref().map(|c| c.fracture().criterion()),
            bond_breakthrough_time_s: self
                .coupled
                .as_ref()
                .and_then(|c| c.fracture().bond_breakthrough().map(|b| b.time_s)),
            hydraulic_breakthrough_time_s: self
                .coupled
                .as_ref()
                .and_then(|c| c.fracture().hydraulic_breakthrough().map(|b| b.time_s)),
            remeshes: self.coupled.as_ref().map(|c| c.remeshes()).unwrap_or(0),
            remesh_reasons: self.coupled.as_ref().map(|c| c.mesh().counters),
            volume_clamps: self.coupled.as_ref().map(|c| c.volume_clamps()),
            pressure_caps: self.coupled.as_ref().map(|c| c.pressure_caps()),
            mass_balance_rel_error: self.coupled.as_ref().map(|c| c.mass_balance().rel_error),
            mass: self.coupled.as_ref().map(|c| c.mass_balance()),
            energy_balance_rel_error: self
                .coupled
                .as_ref()
                .and_then(|c| c.heat())
                .map(|h| h.energy_balance_rel_error()),
            energy: self
                .coupled
                .as_ref()
                .and_then(|c| c.heat())
                .map(|h| h.energy_balance()),
            stage_wall_time_s: self.coupled.as_ref().map(|c| c.stage_times()),
            flow_solver: self.coupled.as_ref().map(|c| c.flow_counters()),
        }
    }

    /// Write the current specimen as a packing CSV (positions, radii, box, intact bonds, wall
    /// seats), readable by `specimen.packing`.
    pub fn write_packing(&self, path: &Path) -> Result<(), HfError> {
        std::fs::write(path, self.world.to_packing().to_csv_string()).map_err(|source| {
            HfError::Write {
                path: path.to_path_buf(),
                source,
            }
        })
    }

    /// Export the state for plots into `dir` (created if missing): `particles.csv`
    /// (`x,y,radius,theta`), `bonds.csv` (`i,j,u0,broken,break_time_s,failure`), `walls.csv`
    /// (`side,position,force_n,stress_pa`) and, for calibration scenes, `stress_strain.csv`.
    pub fn export(&self, dir: &Path) -> Result<(), HfError> {
        let werr = |path: &Path| {
            let path = path.to_path_buf();
            move |source| HfError::Write { path, source }
        };
        std::fs::create_dir_all(dir).map_err(werr(dir))?;
        let p = self.world.particles();
        let mut s = String::from("x,y,radius,theta\n");
        for i in 0..p.len() {
            s.push_str(&format!(
                "{:?},{:?},{:?},{:?}\n",
                p.x()[i],
                p.y()[i],
                p.radius()[i],
                p.theta()[i]
            ));
        }
        let f = dir.join("particles.csv");
        std::fs::write(&f, s).map_err(werr(&f))?;
        let mut s = String::from("i,j,u0,broken,break_time_s,failure\n");
        for b in self.world.bonds() {
            let mode = match b.failure {
                Some(dem::BondFailure::Tension) => "tension",
                Some(dem::BondFailure::Shear) => "shear",
                None => "",
            };
            let t = b.break_time.map(|t| format!("{t:?}")).unwrap_or_default();
            s.push_str(&format!(
                "{},{},{:?},{},{},{}\n",
                b.i, b.j, b.u0, b.broken as u8, t, mode
            ));
        }
        let f = dir.join("bonds.csv");
        std::fs::write(&f, s).map_err(werr(&f))?;
        let mut s = String::from("side,position,force_n,stress_pa\n");
        for w in self.world.walls() {
            let st = self.world.wall_stress(w.side()).unwrap_or(0.0);
            s.push_str(&format!(
                "{},{:?},{:?},{:?}\n",
                w.side().name(),
                w.position(),
                w.force(),
                st
            ));
        }
        let f = dir.join("walls.csv");
        std::fs::write(&f, s).map_err(werr(&f))?;
        if let Some(c) = self.curve() {
            let f = dir.join("stress_strain.csv");
            std::fs::write(&f, c.to_csv()).map_err(werr(&f))?;
        }
        Ok(())
    }

    // ----- stages ------------------------------------------------------------------------------

    /// Set the walls for the stage that starts now.
    fn enter_stage(&mut self) -> Result<(), HfError> {
        self.stage_steps = 0;
        let Some(stage) = self.current_stage() else {
            return Ok(());
        };
        match stage {
            StageKind::Confine => {
                let mut m = material_of(&self.scene);
                m.damping = self.scene.run.confinement_damping;
                self.world.set_material(m)?;
            }
            StageKind::Load => {
                let loading = self
                    .scene
                    .loading
                    .clone()
                    .expect("Load stage only with [loading]");
                self.start_load(&loading)?;
            }
            StageKind::Hold | StageKind::Permeability => {}
            StageKind::Inject => {
                self.coupled = Some(Box::new(Coupled::new(&self.world, &self.scene)?));
                if self.scene.walls_take_fluid_load() {
                    // The fluid now pushes the walls: the servos hold the total stresses.
                    let w = &self.scene.walls;
                    for (side, p) in [
                        (WallSide::Left, w.p1),
                        (WallSide::Right, w.p1),
                        (WallSide::Bottom, w.p2),
                        (WallSide::Top, w.p2),
                    ] {
                        if let Some(WallControl::Servo { .. }) =
                            self.world.wall(side).map(|w| w.control())
                        {
                            self.world
                                .set_wall_control(side, WallControl::Servo { target_stress: p })?;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn leave_stage(&mut self) -> Result<(), HfError> {
        if self.current_stage() == Some(StageKind::Confine) {
            self.world.set_material(material_of(&self.scene))?;
        }
        self.current += 1;
        self.enter_stage()
    }

    /// Whether the servo walls hold their targets and the specimen is in equilibrium.
    fn confined(&self) -> bool {
        let run = &self.scene.run;
        if self.world.unbalanced_force_ratio() >= run.unbalanced_force_ratio {
            return false;
        }
        for w in self.world.walls() {
            if let WallControl::Servo { target_stress } = w.control() {
                let s = self.world.wall_stress(w.side()).unwrap_or(0.0);
                if (s - target_stress).abs() > run.stress_tolerance * target_stress {
                    return false;
                }
            }
        }
        true
    }

    fn start_load(&mut self, loading: &LoadingSection) -> Result<(), HfError> {
        let (bottom, top) = platens(&self.world)?;
        let length0 = top - bottom;
        let width0 = match loading.kind {
            LoadingKind::Uniaxial => self.world.wall_length(WallSide::Top),
            LoadingKind::Brazilian => self.scene.specimen.diameter.unwrap_or(length0),
        };
        // Each platen moves at half the approach speed, so the specimen stays centred.
        let v = 0.5 * loading.strain_rate * length0;
        for side in [WallSide::Bottom, WallSide::Top] {
            self.world
                .set_wall_control(side, WallControl::Velocity(v))?;
        }
        let l = self
            .load
            .as_mut()
            .expect("load record exists with [loading]");
        l.start = Some((bottom, top));
        l.length0 = length0;
        l.width0 = width0;
        Ok(())
    }

    /// Record a sample if due; returns whether the test is over.
    fn sample_load(&mut self) -> bool {
        let loading = self
            .scene
            .loading
            .as_ref()
            .expect("Load stage only with [loading]");
        let due = self.stage_steps % loading.sample_every == 0;
        if !due {
            return false;
        }
        let w = &self.world;
        let t = w.thickness();
        let l = self
            .load
            .as_mut()
            .expect("load record exists with [loading]");
        let (b0, t0) = l.start.expect("set when the Load stage starts");
        let (Some(bw), Some(tw)) = (w.wall(WallSide::Bottom), w.wall(WallSide::Top)) else {
            return true;
        };
        let displacement = (bw.position() - b0) + (t0 - tw.position());
        let force = 0.5 * (bw.force() + tw.force());
        let stress = match l.kind {
            LoadingKind::Uniaxial => uniaxial_stress(force, l.width0, t),
            LoadingKind::Brazilian => brazilian_stress(force, l.width0, t),
        };
        let strain = displacement / l.length0;
        l.curve.push(Sample {
            step: self.stage_steps,
            strain,
            displacement,
            stress,
            broken_bonds: w.broken_bond_count(),
        });
        strain >= loading.max_strain || l.curve.dropped_below(loading.stop_below_peak_fraction)
    }
}

/// The DEM material of a scene (Table 1 defaults).
pub fn material_of(scene: &Scene) -> Material {
    let m = &scene.material;
    Material {
        contact_modulus: m.ec,
        stiffness_ratio: m.nu_c,
        cohesion: m.cohesion,
        tensile_strength: m.tensile_strength,
        friction_angle_deg: m.friction_angle_deg,
        density: m.density,
        damping: m.damping,
    }
}

fn prepare(scene: &Scene, material: Material) -> Result<(World, Preparation), HfError> {
    let s = &scene.specimen;
    let (width, height) = s.extent();
    let spec = SpecimenSpec {
        width,
        height,
        d_min: s.d_min,
        d_max: s.d_max,
        porosity: s.porosity,
        seed: s.seed,
        shape: match s.shape {
            Shape::Box => SpecimenShape::Box,
            Shape::Disc => SpecimenShape::Disc,
        },
    };
    let (world, report) = dem::prepare(&spec, &material)?;
    // Counted on the specimen as it is: a disc keeps only the bonds inside its circle.
    let bonds = world.bond_count();
    Ok((
        world,
        Preparation {
            grains: report.grains,
            porosity: Some(report.porosity),
            bonds,
            source: "prepared".into(),
            wall_time_s: 0.0,
        },
    ))
}

/// Load a packing CSV. A box specimen gets four walls on the file's box (or, if it has none,
/// on `[0, width] × [0, height]`); a disc gets two platens touching its top and bottom grains.
/// A file without a bond list (from another code) is bonded like a prepared specimen: every
/// overlapping pair, force-free.
fn load_packing(
    scene: &Scene,
    path: &Path,
    material: Material,
) -> Result<(World, Preparation), HfError> {
    let text = std::fs::read_to_string(path).map_err(|source| HfError::PackingRead {
        given: scene.specimen.packing.clone().unwrap_or_default(),
        resolved: path.to_path_buf(),
        source,
    })?;
    let packing = Packing::parse_csv(&text).map_err(|e| match e {
        dem::DemError::Csv {
            line,
            content,
            reason,
        } => HfError::PackingFormat {
            path: path.to_path_buf(),
            line,
            content,
            message: reason,
        },
        other => HfError::PackingFormat {
            path: path.to_path_buf(),
            line: 0,
            content: String::new(),
            message: other.to_string(),
        },
    })?;
    if packing.is_empty() {
        return Err(HfError::PackingFormat {
            path: path.to_path_buf(),
            line: 0,
            content: String::new(),
            message: "no grains".into(),
        });
    }
    let (width, height) = scene.specimen.extent();
    let walls = match scene.specimen.shape {
        Shape::Box => Wall::box_walls(packing.bounds.unwrap_or([0.0, 0.0, width, height])),
        Shape::Disc => {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for i in 0..packing.len() {
                lo = lo.min(packing.y[i] - packing.radius[i]);
                hi = hi.max(packing.y[i] + packing.radius[i]);
            }
            vec![
                Wall::new(WallSide::Bottom, lo, WallControl::Fixed),
                Wall::new(WallSide::Top, hi, WallControl::Fixed),
            ]
        }
    };
    let mut world =
        World::from_packing(&packing, material, walls).map_err(|e| HfError::PackingFormat {
            path: path.to_path_buf(),
            line: 0,
            content: String::new(),
            message: e.to_string(),
        })?;
    let bonds = if packing.bonds.is_empty() {
        world.bond_overlapping()
    } else {
        packing.bonds.len()
    };
    let porosity = world.wall_box().map(|b| {
        let p = world.particles();
        dem::porosity::porosity(p.x(), p.y(), p.radius(), b)
    });
    Ok((
        world,
        Preparation {
            grains: packing.len(),
            porosity,
            bonds,
            source: path.display().to_string(),
            wall_time_s: 0.0,
        },
    ))
}

/// Apply the scene's wall modes: remove `free` walls, hold `fixed` and (until loading starts)
/// `moving` ones, servo the others to `p1` (left, right) or `p2` (bottom, top).
fn set_walls(world: &mut World, scene: &Scene) -> Result<(), HfError> {
    let w = &scene.walls;
    world.set_servo_params(dem::ServoParams {
        max_speed: w.servo_max_speed,
        ..world.servo_params()
    })?;
    let sides = [
        (WallSide::Left, w.left, w.p1),
        (WallSide::Right, w.right, w.p1),
        (WallSide::Bottom, w.bottom, w.p2),
        (WallSide::Top, w.top, w.p2),
    ];
    for (side, mode, p) in sides {
        if world.wall(side).is_none() {
            // A disc has only its platens; validation allows only free sides there.
            continue;
        }
        match mode {
            WallMode::Free => {
                world.remove_wall(side);
            }
            WallMode::Fixed | WallMode::Moving => {
                world.set_wall_control(side, WallControl::Fixed)?;
            }
            WallMode::Servo => {
                let target_stress = scene.dry_confinement(p);
                world.set_wall_control(side, WallControl::Servo { target_stress })?;
            }
        }
    }
    if w.bottom_adhesion != dem::WallAdhesion::None {
        world.set_wall_adhesion(WallSide::Bottom, w.bottom_adhesion)?;
    }
    Ok(())
}

/// Positions of the bottom and top walls.
fn platens(world: &World) -> Result<(f64, f64), HfError> {
    match (world.wall(WallSide::Bottom), world.wall(WallSide::Top)) {
        (Some(b), Some(t)) => Ok((b.position(), t.position())),
        _ => Err(HfError::invalid(
            "walls",
            "(bottom or top missing)",
            "a calibration test needs a bottom and a top platen",
        )),
    }
}

/// Runs `op` on a thread of rayon's global pool (inline if the caller is one already).
///
/// The stages' parallel loops (the flow's EOS passes, the pore mesh's motion, the DEM forces)
/// are rayon iterators. Called from a thread outside the pool, each one hands its work to the
/// pool and sleeps until it is done: two thread wake-ups per loop, ≈ 15 loops per coupled
/// step. From a pool thread they run in place. On the main job's state at step 57 000 with
/// one thread that was 12 % of the step (docs/performance.md, "Session 22"); the results are
/// bit for bit the same.
fn on_pool<R: Send>(op: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| op())
}
