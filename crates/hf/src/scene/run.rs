//! `[run]`: the mechanical time step and when a run stops.

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// `[run]` section.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// DEM time step, s. Default: `dt_safety` × the DEM critical step `sqrt(m_min/Kn_max)`.
    pub dt: Option<f64>,
    /// Fraction of the critical step used when `dt` is not given (default
    /// `dem::TIME_STEP_SAFETY` = 0.2, see its derivation there).
    #[serde(default = "d_safety")]
    pub dt_safety: f64,
    /// Most mechanical steps of the run stage (after preparation); `--steps` overrides it.
    /// Default: 2 000 000.
    #[serde(default = "d_steps")]
    pub steps: u64,
    /// Equilibrium criterion of the confinement stage: mean unbalanced force / mean contact
    /// force below this (default 1e-3).
    #[serde(default = "d_ufr")]
    pub unbalanced_force_ratio: f64,
    /// Relative tolerance on the servo walls' stress at equilibrium (default 0.01).
    #[serde(default = "d_stress_tol")]
    pub stress_tolerance: f64,
    /// Cundall damping used during the confinement stage only (default 0.7): a numerical
    /// device to reach the static equilibrium sooner; the material's `α_d` applies afterwards.
    #[serde(default = "d_confine_damping")]
    pub confinement_damping: f64,
    /// Which breakthrough ends an injection run: `"bonds"` (default, spec §5: a chain of broken
    /// bonds from the slot to within `d_max` of the top wall) or `"hydraulic"` (the slot's open
    /// pore space gets there; the paper's "the hydraulic fracture reached the specimen top").
    /// Both are tracked and reported in every run.
    #[serde(default)]
    pub breakthrough: crate::fracture::Criterion,
}

fn d_safety() -> f64 {
    dem::TIME_STEP_SAFETY
}
fn d_confine_damping() -> f64 {
    0.7
}
fn d_steps() -> u64 {
    2_000_000
}
fn d_ufr() -> f64 {
    1e-3
}
fn d_stress_tol() -> f64 {
    0.01
}

impl Default for RunSection {
    fn default() -> Self {
        RunSection {
            dt: None,
            dt_safety: d_safety(),
            steps: d_steps(),
            unbalanced_force_ratio: d_ufr(),
            stress_tolerance: d_stress_tol(),
            confinement_damping: d_confine_damping(),
            breakthrough: Default::default(),
        }
    }
}

impl RunSection {
    /// Check every value.
    pub fn validate(&self) -> Result<(), HfError> {
        if let Some(dt) = self.dt {
            if !dt.is_finite() || dt <= 0.0 {
                return Err(HfError::invalid(
                    "run.dt",
                    dt,
                    "must be a time step in s, > 0",
                ));
            }
        }
        let s = self.dt_safety;
        if !s.is_finite() || s <= 0.0 || s > 1.0 {
            return Err(HfError::invalid(
                "run.dt_safety",
                s,
                "must be a fraction of the critical step in (0, 1]",
            ));
        }
        if self.steps == 0 {
            return Err(HfError::invalid("run.steps", 0, "must be at least 1"));
        }
        let u = self.unbalanced_force_ratio;
        if !u.is_finite() || u <= 0.0 || u >= 1.0 {
            return Err(HfError::invalid(
                "run.unbalanced_force_ratio",
                u,
                "must be in (0, 1)",
            ));
        }
        let t = self.stress_tolerance;
        if !t.is_finite() || t <= 0.0 || t >= 1.0 {
            return Err(HfError::invalid(
                "run.stress_tolerance",
                t,
                "must be in (0, 1)",
            ));
        }
        let d = self.confinement_damping;
        if !d.is_finite() || !(0.0..1.0).contains(&d) {
            return Err(HfError::invalid(
                "run.confinement_damping",
                d,
                "must be in [0, 1)",
            ));
        }
        Ok(())
    }
}
