//! Progress of a long run on stderr: an indicatif bar when stderr is a terminal, otherwise a
//! plain line every [`PLAIN_EVERY_S`] seconds (logs of batch jobs stay readable and small).
//!
//! Both show the simulated time, steps per second (wall clock), an ETA to the step limit, the
//! stage now running and the broken bonds. An injection run stops at breakthrough, which
//! cannot be foreseen, so its ETA is an upper bound (to the step limit) and is labelled so.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::simulation::{Simulation, StageKind};

/// Seconds between two plain progress lines when stderr is not a terminal.
pub const PLAIN_EVERY_S: f64 = 10.0;

/// How the progress is shown.
#[derive(Debug)]
enum Display {
    /// A redrawn bar (stderr is a terminal).
    Bar(ProgressBar),
    /// Plain lines; the wall-clock second and step counter of the last one.
    Plain { last_s: f64, last_step: u64 },
}

/// Progress of one `porefrac run` (or `resume`).
#[derive(Debug)]
pub struct Progress {
    display: Display,
    start: Instant,
    /// Step counter of the simulation when this reporter started (non-zero after a resume).
    first_step: u64,
    /// Step counter at which the run stops at the latest.
    last_step: u64,
    /// Whether the run stops at breakthrough (injection scene), so the ETA is an upper bound.
    until_breakthrough: bool,
}

impl Progress {
    /// A reporter for a run of `sim` that stops at step counter `last_step` at the latest
    /// (counted from preparation, so a resumed run shows the same limit). The bar is used when
    /// stderr is a terminal, plain lines otherwise.
    pub fn new(sim: &Simulation, last_step: u64) -> Progress {
        Progress::with_terminal(sim, last_step, std::io::stderr().is_terminal())
    }

    /// As [`Progress::new`], choosing the display explicitly (`terminal = false`: plain lines).
    pub fn with_terminal(sim: &Simulation, last_step: u64, terminal: bool) -> Progress {
        let first_step = sim.steps();
        let last_step = last_step.max(first_step);
        let display = if terminal {
            let bar = ProgressBar::with_draw_target(
                Some(last_step - first_step),
                ProgressDrawTarget::stderr_with_hz(4),
            );
            // The template is a constant; a typo would be a programming error caught by tests.
            let style = ProgressStyle::with_template(
                "{elapsed_precise} [{bar:20}] {pos}/{len} ETA {eta} {wide_msg}",
            )
            .expect("valid progress template")
            .progress_chars("=> ");
            bar.set_style(style);
            bar.enable_steady_tick(Duration::from_millis(500));
            Display::Bar(bar)
        } else {
            Display::Plain {
                last_s: 0.0,
                last_step: first_step,
            }
        };
        Progress {
            display,
            start: Instant::now(),
            first_step,
            last_step,
            until_breakthrough: sim.scene().injection.is_some(),
        }
    }

    /// Show the state of `sim` (the bar always; a plain line only if [`PLAIN_EVERY_S`] passed).
    pub fn update(&mut self, sim: &Simulation) {
        let done = sim.steps() - self.first_step;
        let t = self.start.elapsed().as_secs_f64();
        match &self.display {
            Display::Bar(bar) => {
                bar.set_position(done);
                bar.set_message(self.status(sim));
            }
            Display::Plain { last_s, .. } if t - *last_s >= PLAIN_EVERY_S => {
                eprintln!("  {}", self.line(sim));
                self.display = Display::Plain {
                    last_s: t,
                    last_step: sim.steps(),
                };
            }
            Display::Plain { .. } => {}
        }
    }

    /// Print a message above the bar (or as a plain line).
    pub fn println(&self, msg: &str) {
        match &self.display {
            Display::Bar(bar) => bar.println(msg),
            Display::Plain { .. } => eprintln!("{msg}"),
        }
    }

    /// Remove the bar (plain lines need nothing).
    pub fn finish(&self) {
        if let Display::Bar(bar) = &self.display {
            bar.finish_and_clear();
        }
    }

    /// Rate, stage, simulated time and broken bonds (the bar shows steps and ETA itself).
    fn status(&self, sim: &Simulation) -> String {
        let stage = stage_name(sim.current_stage());
        let mut s = format!(
            "{:.0}/s {stage} t={:.3e}s broken {}",
            self.rate(sim),
            sim.time(),
            sim.world().broken_bond_count()
        );
        if self.until_breakthrough {
            // The ETA is to the step limit; breakthrough ends the run earlier.
            s.push_str(" (or breakthrough)");
        }
        s
    }

    /// Steps per wall-clock second: since the last plain line (a coupled step costs ~30
    /// confinement steps, so a whole-run average would promise too early an end once injection
    /// starts), or since the start for the bar and the first line.
    fn rate(&self, sim: &Simulation) -> f64 {
        let wall = self.start.elapsed().as_secs_f64();
        let (t0, s0) = match self.display {
            Display::Plain { last_s, last_step } if last_s > 0.0 => (last_s, last_step),
            _ => (0.0, self.first_step),
        };
        let (dt, ds) = (wall - t0, sim.steps().saturating_sub(s0));
        if dt > 0.0 {
            ds as f64 / dt
        } else {
            0.0
        }
    }

    /// One plain progress line: wall time, steps, rate, ETA, stage, simulated time, bonds.
    pub fn line(&self, sim: &Simulation) -> String {
        let wall = self.start.elapsed().as_secs_f64();
        let rate = self.rate(sim);
        let left = self.last_step.saturating_sub(sim.steps());
        let eta = if rate > 0.0 {
            format_duration(left as f64 / rate)
        } else {
            "?".into()
        };
        let eta = if self.until_breakthrough {
            format!(
                "ETA <= {eta} (until breakthrough, at most step {})",
                self.last_step
            )
        } else {
            format!("ETA {eta}")
        };
        let mut line = format!(
            "[{}] step {}/{} ({}), t = {:.4e} s, {:.0} steps/s, {eta}, broken bonds {}",
            format_duration(wall),
            sim.steps(),
            self.last_step,
            stage_name(sim.current_stage()),
            sim.time(),
            rate,
            sim.world().broken_bond_count()
        );
        if let Some(s) = sim.curve().and_then(|c| c.samples.last().copied()) {
            line.push_str(&format!(
                ", strain {:.4} %, stress {:.3} MPa",
                s.strain * 100.0,
                s.stress / 1e6
            ));
        }
        line
    }
}

/// Lower-case stage name (`"done"` once every stage is).
pub fn stage_name(stage: Option<StageKind>) -> &'static str {
    match stage {
        Some(StageKind::Confine) => "confine",
        Some(StageKind::Load) => "load",
        Some(StageKind::Hold) => "hold",
        Some(StageKind::Permeability) => "permeability",
        Some(StageKind::Inject) => "inject",
        None => "done",
    }
}

/// `93 s` → `1m33s`; `7400 s` → `2h03m`.
pub fn format_duration(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    let s = s.max(0.0).round() as u64;
    if s < 60 {
        format!("{s}s")
    } else if s < 3600 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    }
}

#[cfg(test)]
mod tests {
    use super::format_duration;

    #[test]
    fn durations_read_as_clock_time() {
        assert_eq!(format_duration(0.4), "0s");
        assert_eq!(format_duration(93.0), "1m33s");
        assert_eq!(format_duration(7400.0), "2h03m");
        assert_eq!(format_duration(f64::INFINITY), "?");
    }
}
