//! Options of the heat step.

use serde::{Deserialize, Serialize};

use crate::error::ThermoError;

/// Time discretisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Scheme {
    /// Explicit Euler for advection and conduction (Eqs. 39, 49); sub-steps below the combined
    /// limit `C_i / (Σ_out ṁ c_p + Σ G)`.
    Explicit,
    /// Backward Euler for conduction (unconditionally stable, monotone), explicit upwind advection
    /// sub-stepped below the advection limit.
    ImplicitConduction,
    /// Backward Euler for advection (upwind, solved in flow order) and conduction, one step
    /// whatever its length: no stability limit, no sub-steps; first order in time (see
    /// `implicit_advection.rs`).
    Implicit,
}

/// Options of [`crate::HeatSolver`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeatOptions {
    /// Time discretisation.
    pub scheme: Scheme,
    /// Split a step above the limit into equal sub-steps; when `false` such a step is refused
    /// with [`ThermoError::StepAboveLimit`].
    pub subcycling: bool,
    /// Fraction of the exact monotonicity limit a (sub-)step may use, in (0, 1].
    pub safety: f64,
    /// Most sub-steps one call may take.
    pub max_substeps: usize,
    /// The implicit CG stops when `max_i |r_i|·Δt/C_i` (the temperature error the residual would
    /// leave after the conservative energy update) is below this \[K\].
    pub cg_tolerance: f64,
    /// Most CG iterations per implicit solve.
    pub cg_max_iterations: usize,
    /// Let the explicit step with constant properties split its sweeps into two fixed halves run
    /// by `rayon::join` (graphs from 4 096 cells, rayon pools of two or more threads). The
    /// results are the same bits either way; off by default because on a loaded machine the
    /// hand-over costs more than it saves (docs/performance/thermo.md).
    #[serde(default)]
    pub parallel: bool,
}

impl Default for HeatOptions {
    fn default() -> Self {
        Self {
            scheme: Scheme::Explicit,
            subcycling: true,
            safety: 0.9,
            max_substeps: 100_000,
            cg_tolerance: 1e-9,
            cg_max_iterations: 2_000,
            parallel: false,
        }
    }
}

impl HeatOptions {
    /// Range checks.
    pub fn validate(&self) -> Result<(), ThermoError> {
        if !(self.safety > 0.0 && self.safety <= 1.0) {
            return Err(ThermoError::InvalidOption {
                field: "safety",
                value: self.safety,
                reason: "must be in (0, 1]",
            });
        }
        if self.max_substeps == 0 {
            return Err(ThermoError::InvalidOption {
                field: "max_substeps",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        if !(self.cg_tolerance > 0.0 && self.cg_tolerance.is_finite()) {
            return Err(ThermoError::InvalidOption {
                field: "cg_tolerance",
                value: self.cg_tolerance,
                reason: "must be finite and > 0 (kelvin)",
            });
        }
        if self.cg_max_iterations == 0 {
            return Err(ThermoError::InvalidOption {
                field: "cg_max_iterations",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        Ok(())
    }
}
