//! The `porefrac` command line (clap derive). `main.rs` only parses and reports; the commands
//! live here so they can be tested and reused.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Parser, Subcommand};

use crate::error::HfError;
use crate::output::{H5Writer, RunMeta};
use crate::run_output::{diagnostics_of, frame_of};
use crate::scene::Scene;
use crate::simulation::{Simulation, StageKind, Stop, StopReason};

/// Pore-scale thermo-hydro-mechanical simulation of hydraulic fracturing.
#[derive(Debug, Parser)]
#[command(name = "porefrac", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Prepare the specimen a scene describes and export it as a packing CSV.
    Pack {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Output packing CSV (`x,y,radius` per grain, then the bond list).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Prepare and run a scene; without a scene, the reference scene embedded in the binary.
    Run {
        /// Scene file (TOML); omit it (or pass --reference) for the embedded reference scene.
        scene: Option<PathBuf>,
        /// Run the embedded reference scene (examples/reference.toml).
        #[arg(long, conflicts_with = "scene")]
        reference: bool,
        /// Most mechanical steps of the run stage (overrides run.steps).
        #[arg(long)]
        steps: Option<u64>,
        /// Print the summary as one JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// Write particles.csv, bonds.csv and (calibration scenes) stress_strain.csv here.
        #[arg(long, value_name = "DIR")]
        export: Option<PathBuf>,
        /// Write frames and diagnostics to this HDF5 file (with out.frames/ and out.xmf beside).
        #[arg(short, long, value_name = "OUT.h5")]
        output: Option<PathBuf>,
        /// Steps between two frames (with --output).
        #[arg(long, default_value_t = 1000)]
        output_every: u64,
    },
}

/// Run a parsed command line. Human messages go to stderr, `--json` output to stdout.
pub fn execute(cli: Cli) -> Result<(), HfError> {
    match cli.command {
        Command::Pack { scene, output } => pack(&scene, &output),
        Command::Run {
            scene,
            reference: _,
            steps,
            json,
            export,
            output,
            output_every,
        } => run(
            scene.as_deref(),
            steps,
            json,
            export.as_deref(),
            output.as_deref().map(|p| (p, output_every)),
        ),
    }
}

/// `porefrac pack SCENE -o OUT`.
pub fn pack(scene: &Path, output: &Path) -> Result<(), HfError> {
    let start = Instant::now();
    let scene = Scene::from_file(scene)?;
    let sim = Simulation::from_scene(&scene)?;
    sim.write_packing(output)?;
    let p = sim.preparation();
    eprintln!(
        "porefrac pack: {} grains, porosity {}, {} bonds -> {} ({:.2} s)",
        p.grains,
        p.porosity
            .map(|p| format!("{p:.4}"))
            .unwrap_or_else(|| "n/a".into()),
        p.bonds,
        output.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Steps per chunk between two looks at the wall clock (cheap next to one DEM step).
const PROGRESS_CHUNK: u64 = 1000;
/// Seconds between two progress lines on stderr.
const PROGRESS_EVERY_S: f64 = 10.0;

/// Run the stages to completion or `max_steps`, with a plain progress line on stderr every
/// [`PROGRESS_EVERY_S`] seconds (long calibration runs take minutes). Issue 6 replaces it with
/// an indicatif bar on terminals.
fn run_with_progress(
    sim: &mut Simulation,
    max_steps: u64,
    mut out: Option<(&mut H5Writer, u64)>,
) -> Result<StopReason, HfError> {
    let start = Instant::now();
    let mut last = 0.0;
    let mut taken = 0;
    let chunk_len = out
        .as_ref()
        .map(|(_, every)| (*every).max(1))
        .unwrap_or(PROGRESS_CHUNK);
    if let Some((w, _)) = out.as_mut() {
        w.write_frame(&frame_of(sim)?)?;
        w.append_diagnostics(&diagnostics_of(sim)?)?;
    }
    loop {
        let chunk = chunk_len.min(max_steps - taken);
        let before = sim.steps();
        let r = sim.run_until(Stop::StagesDone { max_steps: chunk })?;
        taken += sim.steps() - before;
        if let Some((w, _)) = out.as_mut() {
            w.write_frame(&frame_of(sim)?)?;
            w.append_diagnostics(&diagnostics_of(sim)?)?;
        }
        if r == StopReason::Completed || taken >= max_steps {
            // A zero-step call records the final reason (completed or step limit) in `sim`.
            return sim.run_until(Stop::StagesDone { max_steps: 0 });
        }
        let t = start.elapsed().as_secs_f64();
        if t - last >= PROGRESS_EVERY_S {
            last = t;
            let mut line = format!(
                "  [{:.0} s] step {} ({:?}), t = {:.4e} s, broken bonds {}",
                t,
                sim.steps(),
                sim.current_stage().unwrap_or(StageKind::Hold),
                sim.time(),
                sim.world().broken_bond_count()
            );
            if let Some(s) = sim.curve().and_then(|c| c.samples.last().copied()) {
                line.push_str(&format!(
                    ", strain {:.4} %, stress {:.3} MPa",
                    s.strain * 100.0,
                    s.stress / 1e6
                ));
            }
            eprintln!("{line}");
        }
    }
}

/// `porefrac run [SCENE] [--steps N] [--json] [--export DIR]`.
pub fn run(
    scene: Option<&Path>,
    steps: Option<u64>,
    json: bool,
    export: Option<&Path>,
    output: Option<(&Path, u64)>,
) -> Result<(), HfError> {
    let start = Instant::now();
    let (scene, text) = match scene {
        Some(p) => (
            Scene::from_file(p)?,
            std::fs::read_to_string(p).unwrap_or_default(),
        ),
        None => (
            Scene::reference()?,
            crate::scene::REFERENCE_SCENE.to_string(),
        ),
    };
    let mut writer = match output {
        Some((path, every)) => {
            if every == 0 {
                return Err(HfError::invalid("--output-every", 0, "must be at least 1"));
            }
            Some((
                H5Writer::create(
                    path,
                    &RunMeta {
                        scene: text,
                        seed: scene.specimen.seed,
                    },
                )?,
                every,
            ))
        }
        None => None,
    };
    if let Some(t) = &scene.title {
        eprintln!("porefrac run: {t}");
    }
    let mut sim = Simulation::from_scene(&scene)?;
    let p = sim.preparation();
    eprintln!(
        "  {} {} grains, porosity {}, {} bonds in {:.2} s; dt = {:.3e} s; stages {:?}",
        p.source,
        p.grains,
        p.porosity
            .map(|p| format!("{p:.4}"))
            .unwrap_or_else(|| "n/a".into()),
        p.bonds,
        p.wall_time_s,
        sim.dt(),
        sim.stages()
    );
    let max_steps = steps.unwrap_or(scene.run.steps);
    run_with_progress(
        &mut sim,
        max_steps,
        writer.as_mut().map(|(w, every)| (w, *every)),
    )?;
    let mut summary = sim.summary();
    summary.wall_time_s = start.elapsed().as_secs_f64();
    if let Some(dir) = export {
        sim.export(dir)?;
        eprintln!("  exported to {}", dir.display());
    }
    eprint!("{}", summary.human());
    if json {
        let text =
            serde_json::to_string(&summary).expect("summary serialises: plain numbers and strings");
        let mut out = std::io::stdout().lock();
        writeln!(out, "{text}").map_err(|source| HfError::Write {
            path: PathBuf::from("<stdout>"),
            source,
        })?;
    }
    Ok(())
}
