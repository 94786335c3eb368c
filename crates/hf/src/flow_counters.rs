//! What the flow solver did over a run, for the summary: a step that takes seconds instead of
//! milliseconds shows up here as halvings, EOS iterations or CG iterations.
//!
//! Like [`crate::stage_times`], not checkpointed: after a resume the counts cover this process.

use flow::ImplicitReport;
use serde::Serialize;

/// Totals over the flow steps of this process.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct FlowCounters {
    /// Flow steps taken (one per `time.flow_every` mechanical steps).
    pub steps: u64,
    /// Sub-steps: the explicit scheme's sub-cycles, or the implicit scheme's steps after
    /// halving (equal to `steps` when nothing was halved).
    pub substeps: u64,
    /// Implicit: EOS iterations (one linear solve each).
    pub eos_iterations: u64,
    /// Implicit: PCG iterations summed over all linear solves.
    pub linear_iterations: u64,
    /// Implicit: linear solves stopped at the iteration cap.
    pub linear_unconverged: u64,
    /// Implicit: the most EOS iterations one flow step took.
    pub max_eos_iterations: u64,
    /// Implicit: the most sub-steps one flow step was halved into.
    pub max_substeps: u64,
    /// Implicit: attempts that failed and were retried smaller (or with a fresh
    /// factorisation); their EOS iterations are in `eos_iterations`.
    pub failed_attempts: u64,
}

impl FlowCounters {
    /// Adds one implicit flow step.
    pub fn add_implicit(&mut self, r: &ImplicitReport) {
        self.steps += 1;
        self.substeps += r.substeps as u64;
        self.eos_iterations += r.iterations as u64;
        self.linear_iterations += r.linear_iterations as u64;
        self.linear_unconverged += r.linear_unconverged as u64;
        self.max_eos_iterations = self.max_eos_iterations.max(r.iterations as u64);
        self.max_substeps = self.max_substeps.max(r.substeps as u64);
        self.failed_attempts += r.failed_attempts as u64;
    }

    /// Adds one explicit flow step of `substeps` sub-cycles.
    pub fn add_explicit(&mut self, substeps: usize) {
        self.steps += 1;
        self.substeps += substeps as u64;
        self.max_substeps = self.max_substeps.max(substeps as u64);
    }
}
