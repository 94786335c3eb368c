//! The `porefrac` command line (clap derive). `main.rs` only parses and reports; the commands
//! live here so they can be tested and reused.
//!
//! Human messages go to stderr; `--json` output (one object) goes to stdout.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Parser, Subcommand};

use crate::checkpoint::{read_checkpoint, write_checkpoint};
use crate::error::HfError;
use crate::output::{H5Writer, RunMeta};
use crate::progress::Progress;
use crate::run_files::{self, RunOptions};
use crate::run_loop::{drive, RunSinks};
use crate::scene::{FlowScheme, Scene};
use crate::simulation::Simulation;
use crate::summary::Summary;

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
        /// The run stops at this many mechanical steps at the latest (overrides run.steps).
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
        /// Steps between two checkpoints (OUT.ckpt beside OUT.h5; needs --output).
        /// Default: one at every frame.
        #[arg(long, value_name = "N")]
        checkpoint_every: Option<u64>,
    },
    /// Continue a run written with `run -o OUT.h5` from its last checkpoint (OUT.ckpt).
    Resume {
        /// The output file of the interrupted run.
        output: PathBuf,
        /// Print the summary as one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Validate a scene; list its stages, stability limits and an estimated cost.
    Check {
        /// Scene file (TOML); omit it (or pass --reference) for the embedded reference scene.
        scene: Option<PathBuf>,
        /// Check the embedded reference scene.
        #[arg(long, conflicts_with = "scene")]
        reference: bool,
        /// Steps the cost estimate assumes (default run.steps).
        #[arg(long)]
        steps: Option<u64>,
        /// Do not prepare the specimen: no DEM critical step, flow limit or measured cost.
        #[arg(long)]
        quick: bool,
        /// Print the report as one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Summarise an output file: scene title, frames, fields, last diagnostics, summary.
    Info {
        /// The output file (`run -o OUT.h5`).
        output: PathBuf,
        /// Print the information as one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
}

/// Run a parsed command line.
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
            checkpoint_every,
        } => run(&RunArgs {
            scene: scene.as_deref(),
            steps,
            json,
            export: export.as_deref(),
            output: output.as_deref(),
            output_every,
            checkpoint_every,
        }),
        Command::Resume { output, json } => resume(&output, json),
        Command::Check {
            scene,
            reference: _,
            steps,
            quick,
            json,
        } => check(scene.as_deref(), steps, quick, json),
        Command::Info { output, json } => info(&output, json),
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

/// The arguments of `porefrac run`.
#[derive(Debug, Clone, Copy)]
pub struct RunArgs<'a> {
    /// Scene file; `None` for the embedded reference.
    pub scene: Option<&'a Path>,
    /// Overrides `run.steps`.
    pub steps: Option<u64>,
    /// Print the summary as JSON on stdout.
    pub json: bool,
    /// Export CSVs into this directory at the end.
    pub export: Option<&'a Path>,
    /// HDF5 output file.
    pub output: Option<&'a Path>,
    /// Steps between two frames.
    pub output_every: u64,
    /// Steps between two checkpoints (default: `output_every` when `output` is given).
    pub checkpoint_every: Option<u64>,
}

/// The scene and its text (stored in the output) from a file or the embedded reference.
fn load_scene(scene: Option<&Path>) -> Result<(Scene, String), HfError> {
    match scene {
        Some(p) => {
            let s = Scene::from_file(p)?;
            // from_file read it a moment ago; a failure now is a race worth reporting.
            let text = std::fs::read_to_string(p).map_err(|source| HfError::SceneRead {
                path: p.to_path_buf(),
                source,
            })?;
            Ok((s, text))
        }
        None => Ok((
            Scene::reference()?,
            crate::scene::REFERENCE_SCENE.to_string(),
        )),
    }
}

/// A mechanical step above the explicit flow limit with sub-cycling off fails at the first
/// coupled step (after the confinement) with a message that names no scene key; find it now.
fn preflight(sim: &Simulation) -> Result<(), HfError> {
    let s = sim.scene();
    if s.injection.is_some() && s.time.flow_scheme == FlowScheme::Explicit && !s.time.subcycle {
        crate::check::explicit_limit(sim.world(), s)?;
    }
    Ok(())
}

/// `porefrac run [SCENE] [--steps N] [--json] [--export DIR] [-o OUT.h5 ...]`.
pub fn run(a: &RunArgs<'_>) -> Result<(), HfError> {
    let start = Instant::now();
    let (scene, text) = load_scene(a.scene)?;
    if a.output_every == 0 {
        return Err(HfError::invalid("--output-every", 0, "must be at least 1"));
    }
    let checkpoint_every = match (a.checkpoint_every, a.output) {
        (Some(0), _) => {
            return Err(HfError::invalid(
                "--checkpoint-every",
                0,
                "must be at least 1",
            ))
        }
        (Some(n), Some(_)) => n,
        (Some(n), None) => {
            return Err(HfError::invalid(
                "--checkpoint-every",
                n,
                "needs --output OUT.h5 (the checkpoint is OUT.ckpt beside it)",
            ))
        }
        (None, Some(_)) => a.output_every,
        (None, None) => 0,
    };
    let opts = RunOptions {
        max_steps: a.steps.unwrap_or(scene.run.steps),
        output_every: a.output_every,
        checkpoint_every,
    };
    // The output is created before preparation so an unwritable path fails at once.
    let mut writer = match a.output {
        Some(path) => Some(H5Writer::create(
            path,
            &RunMeta {
                scene: text,
                seed: scene.specimen.seed,
            },
        )?),
        None => None,
    };
    if let Some(path) = a.output {
        run_files::write_options(path, &opts)?;
        // The checkpoint and summary of an earlier run at this path belong to that run.
        for old in [
            run_files::checkpoint_file_for(path),
            run_files::summary_path_for(path),
        ] {
            if old.exists() {
                std::fs::remove_file(&old)
                    .map_err(|source| HfError::Write { path: old, source })?;
            }
        }
    }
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
    preflight(&sim)?;
    continue_run(&mut sim, &opts, writer.as_mut(), a.output, start, a.json)?;
    if let Some(dir) = a.export {
        sim.export(dir)?;
        eprintln!("  exported to {}", dir.display());
    }
    Ok(())
}

/// Drive `sim` to the end of the run `opts` describes, then report the summary (stderr, the
/// summary file beside the output, and stdout with `json`).
fn continue_run(
    sim: &mut Simulation,
    opts: &RunOptions,
    writer: Option<&mut H5Writer>,
    output: Option<&Path>,
    start: Instant,
    json: bool,
) -> Result<Summary, HfError> {
    let mut progress = Progress::new(sim, opts.max_steps);
    let ckpt = output.map(run_files::checkpoint_file_for);
    let mut write_ckpt = |s: &Simulation| -> Result<(), HfError> {
        match &ckpt {
            Some(path) => write_checkpoint(s, path),
            None => Ok(()),
        }
    };
    let sinks = RunSinks {
        output: writer.map(|w| (w, opts.output_every)),
        checkpoint: (opts.checkpoint_every > 0 && ckpt.is_some()).then_some((
            opts.checkpoint_every,
            &mut write_ckpt as &mut crate::run_loop::CheckpointFn<'_>,
        )),
    };
    drive(sim, opts.max_steps, sinks, &mut progress)?;
    let mut summary = sim.summary();
    summary.wall_time_s = start.elapsed().as_secs_f64();
    let text =
        serde_json::to_string(&summary).expect("summary serialises: plain numbers and strings");
    if let Some(path) = output {
        run_files::write_text_atomic(&run_files::summary_path_for(path), &text)?;
    }
    eprint!("{}", summary.human());
    if json {
        print_stdout(&text)?;
    }
    Ok(summary)
}

/// `porefrac resume OUT.h5 [--json]`: restore the simulation from `OUT.ckpt`, reopen the
/// output keeping the frames and diagnostics rows up to the checkpoint's step, and run on with
/// the options of the original run (`OUT.run.json`).
pub fn resume(output: &Path, json: bool) -> Result<(), HfError> {
    let start = Instant::now();
    let opts = run_files::read_options(output)?;
    let ckpt = run_files::checkpoint_file_for(output);
    if !ckpt.exists() {
        return Err(HfError::invalid(
            "resume",
            output.display(),
            format!(
                "no checkpoint {}: the run stopped before its first checkpoint (or ran with \
                 --checkpoint-every larger than its length); run it again",
                ckpt.display()
            ),
        ));
    }
    let mut sim = read_checkpoint(&ckpt)?;
    let mut writer = H5Writer::reopen(output, sim.steps())?;
    eprintln!(
        "porefrac resume: {} from step {} (t = {:.4e} s) of at most {}; {} frames kept",
        sim.scene().title.as_deref().unwrap_or("(untitled)"),
        sim.steps(),
        sim.time(),
        opts.max_steps,
        writer.frames().len()
    );
    continue_run(
        &mut sim,
        &opts,
        Some(&mut writer),
        Some(output),
        start,
        json,
    )?;
    Ok(())
}

/// One line on stdout. A closed pipe (`porefrac info out.h5 | head`) is not an error: the
/// reader has what it wanted.
fn print_stdout(text: &str) -> Result<(), HfError> {
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(HfError::Write {
            path: PathBuf::from("<stdout>"),
            source: e,
        }),
        _ => Ok(()),
    }
}

/// `porefrac check [SCENE] [--steps N] [--quick] [--json]`.
pub fn check(
    scene: Option<&Path>,
    steps: Option<u64>,
    quick: bool,
    json: bool,
) -> Result<(), HfError> {
    let (scene, _) = load_scene(scene)?;
    if !quick {
        // Seconds for the paper's specimens, ~10 s for a 100 × 100 mm calibration specimen.
        eprintln!(
            "porefrac check: preparing the specimen to measure the limits and the cost \
             (--quick skips it)"
        );
    }
    let report = crate::check::check(&scene, steps, quick)?;
    if json {
        let text = serde_json::to_string(&report).expect("report serialises: plain data");
        print_stdout(&text)?;
    } else {
        print_stdout(report.to_string().trim_end())?;
    }
    Ok(())
}

/// `porefrac info OUT.h5 [--json]`.
pub fn info(output: &Path, json: bool) -> Result<(), HfError> {
    let fi = crate::output::info(output)?;
    let title = toml::from_str::<toml::Table>(&fi.scene)
        .ok()
        .and_then(|t| t.get("title").and_then(|v| v.as_str().map(str::to_string)));
    let summary_path = run_files::summary_path_for(output);
    let summary: Option<serde_json::Value> = std::fs::read_to_string(&summary_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let ckpt_path = run_files::checkpoint_file_for(output);
    let ckpt = ckpt_path
        .exists()
        .then(|| read_checkpoint(&ckpt_path))
        .transpose()?
        .map(|c| (c.steps(), c.time()));
    if json {
        let frames: Vec<serde_json::Value> = fi
            .frames
            .iter()
            .map(|f| serde_json::json!({"index": f.index, "time_s": f.time_s, "step": f.step}))
            .collect();
        let groups: Vec<serde_json::Value> = fi
            .frames
            .last()
            .map(|f| {
                f.groups
                    .iter()
                    .map(|g| {
                        let fields: serde_json::Map<String, serde_json::Value> = g
                            .fields
                            .iter()
                            .map(|x| {
                                (
                                    x.name.clone(),
                                    serde_json::json!({"dtype": x.dtype.name(), "shape": x.shape}),
                                )
                            })
                            .collect();
                        serde_json::json!({"name": g.name, "rows": g.rows, "fields": fields})
                    })
                    .collect()
            })
            .unwrap_or_default();
        let last: Option<serde_json::Map<String, serde_json::Value>> =
            fi.last_diagnostics.as_ref().map(|d| {
                let mut m = serde_json::Map::new();
                m.insert("time_s".into(), d.time_s.into());
                m.insert("step".into(), d.step.into());
                for (n, v) in d.values() {
                    // NaN (a column that does not apply yet) is not JSON: null.
                    m.insert(n.to_string(), serde_json::Number::from_f64(v).into());
                }
                m
            });
        let v = serde_json::json!({
            "path": fi.path.display().to_string(),
            "title": title,
            "format_version": fi.format_version,
            "porefrac_version": fi.porefrac_version,
            "seed": fi.seed,
            "frames": frames,
            "time_range_s": fi.time_range_s().map(|(a, b)| [a, b]),
            "last_frame_groups": groups,
            "diagnostics_rows": fi.diagnostics_rows,
            "last_diagnostics": last,
            "checkpoint": ckpt.map(|(s, t)| serde_json::json!({
                "path": ckpt_path.display().to_string(), "step": s, "time_s": t})),
            "summary": summary,
        });
        print_stdout(&v.to_string())?;
        return Ok(());
    }
    let mut s = String::new();
    s.push_str(&format!(
        "title: {}\n",
        title.as_deref().unwrap_or("(none)")
    ));
    s.push_str(&fi.to_string());
    match ckpt {
        Some((step, t)) => s.push_str(&format!(
            "checkpoint: {} (step {step}, t = {t:e} s)\n",
            ckpt_path.display()
        )),
        None => s.push_str("checkpoint: none\n"),
    }
    match &summary {
        Some(v) => {
            s.push_str(&format!("summary ({}):\n", summary_path.display()));
            if let Some(m) = v.as_object() {
                for (k, v) in m {
                    if v.is_object() || v.is_array() {
                        continue;
                    }
                    s.push_str(&format!("  {k:<28} {v}\n"));
                }
            }
        }
        None => s.push_str("summary: none (the run has not finished)\n"),
    }
    print_stdout(s.trim_end())
}
