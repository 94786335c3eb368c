//! The loop of `porefrac run` and `porefrac resume`: step the simulation in chunks, write a
//! frame and a diagnostics row every `output_every` steps, a checkpoint every
//! `checkpoint_every` steps, and show the progress.
//!
//! Frames and checkpoints fall on multiples of their intervals counted from step 0 (plus one
//! at the end), whatever step the loop starts from, so a resumed run writes exactly the frames
//! an uninterrupted one writes. At a step that is due for both, the frame is written first:
//! [`crate::output::H5Writer::reopen`] keeps the frames up to the checkpoint's step, so the
//! frame of that step must already be in the index when its checkpoint exists.

use crate::error::HfError;
use crate::output::H5Writer;
use crate::progress::Progress;
use crate::run_output::{diagnostics_of, frame_of};
use crate::simulation::{Simulation, Stop, StopReason};

/// Steps per chunk between two progress updates (a chunk of DEM steps takes ~0.1 s on the
/// reference specimen, so the bar moves smoothly without looking at the clock every step).
pub const PROGRESS_CHUNK: u64 = 200;

/// Called with the simulation at a checkpoint step.
pub type CheckpointFn<'a> = dyn FnMut(&Simulation) -> Result<(), HfError> + 'a;

/// Where a run writes.
pub struct RunSinks<'a> {
    /// The output and the steps between two frames.
    pub output: Option<(&'a mut H5Writer, u64)>,
    /// The steps between two checkpoints and what writes one.
    pub checkpoint: Option<(u64, &'a mut CheckpointFn<'a>)>,
}

/// The next multiple of `every` after `step`.
fn next_multiple(step: u64, every: u64) -> u64 {
    (step / every + 1) * every
}

/// Write the frame and diagnostics row of the current state unless the output already ends
/// at this step (a run that ended on an output step, or a resumed run that had ended).
fn write_output(sim: &Simulation, w: &mut H5Writer) -> Result<(), HfError> {
    if w.frames().last().is_some_and(|f| f.step == sim.steps()) {
        return Ok(());
    }
    w.write_frame(&frame_of(sim)?)?;
    w.append_diagnostics(&diagnostics_of(sim)?)?;
    Ok(())
}

/// Run `sim` until its stages are done or its step counter reaches `last_step`, writing to
/// `sinks` and showing `progress`. Returns why it stopped.
pub fn drive(
    sim: &mut Simulation,
    last_step: u64,
    mut sinks: RunSinks<'_>,
    progress: &mut Progress,
) -> Result<StopReason, HfError> {
    for every in [
        sinks.output.as_ref().map(|o| o.1),
        sinks.checkpoint.as_ref().map(|c| c.0),
    ]
    .into_iter()
    .flatten()
    {
        if every == 0 {
            // Callers validate their options; a zero here would divide by zero below.
            return Err(HfError::invalid(
                "--output-every / --checkpoint-every",
                0,
                "must be at least 1",
            ));
        }
    }
    if let Some((w, _)) = sinks.output.as_mut() {
        // The frame of the initial state, in a new output only: a resumed run continues from a
        // checkpoint step, which need not be an output step.
        if w.frames().is_empty() {
            write_output(sim, w)?;
        }
    }
    progress.update(sim);
    loop {
        let s = sim.steps();
        let mut until = last_step.min(s + PROGRESS_CHUNK);
        if let Some((_, every)) = &sinks.output {
            until = until.min(next_multiple(s, *every));
        }
        if let Some((every, _)) = &sinks.checkpoint {
            until = until.min(next_multiple(s, *every));
        }
        let r = if until > s {
            sim.run_until(Stop::StagesDone {
                max_steps: until - s,
            })?
        } else {
            StopReason::StepLimit
        };
        let s = sim.steps();
        let finished = r == StopReason::Completed || s >= last_step;
        if let Some((w, every)) = sinks.output.as_mut() {
            if finished || s % *every == 0 {
                write_output(sim, w)?;
            }
        }
        if let Some((every, write)) = sinks.checkpoint.as_mut() {
            if finished || s % *every == 0 {
                write(sim)?;
            }
        }
        progress.update(sim);
        if finished {
            progress.finish();
            // A zero-step call records the final reason (completed or step limit) in `sim`.
            return sim.run_until(Stop::StagesDone { max_steps: 0 });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::next_multiple;

    #[test]
    fn next_multiple_is_strictly_after() {
        assert_eq!(next_multiple(0, 1000), 1000);
        assert_eq!(next_multiple(999, 1000), 1000);
        assert_eq!(next_multiple(1000, 1000), 2000);
    }
}
