//! `[time]`: the flow scheme and its step policy (spec §3.2, §5).

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// How the flow advances over one mechanical step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FlowScheme {
    /// Backward Euler on pressure, one step per mechanical step (flow's `ImplicitSolver`).
    Implicit,
    /// Explicit with the computed stability limit and automatic sub-cycling
    /// (flow's `ExplicitSolver`).
    Explicit,
}

/// The implicit scheme's linear solver (flow's `LinearSolver`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LinearSolverChoice {
    /// Preconditioned conjugate gradients with IC(0) (flow's default).
    #[default]
    Pcg,
    /// Sparse Cholesky (faer), symbolic analysis reused until the next remesh: for networks
    /// whose conductances span many decades (open cracks beside closed contacts), where CG
    /// needs hundreds of iterations.
    Cholesky,
}

/// `[time]` section.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSection {
    /// `"implicit"` (default) or `"explicit"`.
    #[serde(default = "d_scheme")]
    pub flow_scheme: FlowScheme,
    /// Explicit scheme: fraction of the stability limit per sub-step (default 0.5).
    #[serde(default = "d_safety")]
    pub explicit_safety: f64,
    /// Explicit scheme: sub-cycle when the mechanical step exceeds the limit (default true);
    /// off, a step above the limit is an error.
    #[serde(default = "d_true")]
    pub subcycle: bool,
    /// Implicit scheme: `"pcg"` (default) or `"cholesky"`.
    #[serde(default)]
    pub linear_solver: LinearSolverChoice,
    /// Mechanical steps per flow step (default 1: the paper's one flow step per DEM step).
    /// Above 1 the flow is split: every mechanical step each VP's pressure follows its own
    /// volume change (Peng–Robinson at fixed mass), and every `flow_every`-th step one flow
    /// step of `flow_every · dt` moves the mass between VPs. The error this costs is reported
    /// in docs/coupling.md ("Session 8").
    #[serde(default = "d_flow_every")]
    pub flow_every: u32,
}

fn d_scheme() -> FlowScheme {
    FlowScheme::Implicit
}
fn d_safety() -> f64 {
    0.5
}
fn d_true() -> bool {
    true
}
fn d_flow_every() -> u32 {
    1
}

impl Default for TimeSection {
    fn default() -> Self {
        TimeSection {
            flow_scheme: d_scheme(),
            explicit_safety: d_safety(),
            subcycle: true,
            linear_solver: LinearSolverChoice::Pcg,
            flow_every: d_flow_every(),
        }
    }
}

impl TimeSection {
    /// Check every value.
    pub fn validate(&self) -> Result<(), HfError> {
        let s = self.explicit_safety;
        if !s.is_finite() || s <= 0.0 || s > 1.0 {
            return Err(HfError::invalid(
                "time.explicit_safety",
                s,
                "must be a fraction of the stability limit in (0, 1]",
            ));
        }
        if self.flow_every == 0 {
            return Err(HfError::invalid(
                "time.flow_every",
                0,
                "must be >= 1 (mechanical steps per flow step)",
            ));
        }
        Ok(())
    }
}
