//! Thermal expansion of the grains (spec §1, stage 2 of Fig. 5): `R = R0·(1 + α_exp·(T_p −
//! T_p0))`, `T_p` the area-weighted mean temperature of the grain's solid cells.

use dem::World;
use serde::{Deserialize, Serialize};
use thermo::{grain_mean_temperature_into, ThermalState, ValidGraph};

use crate::error::HfError;

/// The reference radii and temperatures of the grains, and `α_exp`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThermalExpansion {
    /// Linear expansion coefficient `α_exp` [1/K] (Table 1: 8.3e-6).
    pub alpha: f64,
    /// Radius of each grain at its reference temperature \[m\].
    pub r0: Vec<f64>,
    /// Reference temperature of each grain \[K\].
    pub t0: Vec<f64>,
    /// Work array: grain mean temperatures \[K\].
    #[serde(skip)]
    t_grain: Vec<f64>,
    /// Work array: new radii \[m\].
    #[serde(skip)]
    radii: Vec<f64>,
}

impl ThermalExpansion {
    /// Reference state: the grains' current radii `r0` \[m\] at the temperatures `t0` \[K\].
    pub fn new(alpha: f64, r0: Vec<f64>, t0: Vec<f64>) -> Result<Self, HfError> {
        if r0.len() != t0.len() {
            return Err(HfError::invalid(
                "thermal_expansion.t0.len()",
                t0.len(),
                format!("must equal the grain count {}", r0.len()),
            ));
        }
        if !(alpha.is_finite() && alpha >= 0.0) {
            return Err(HfError::invalid(
                "physics.expansion_coefficient",
                alpha,
                "must be finite and >= 0 [1/K]",
            ));
        }
        Ok(ThermalExpansion {
            alpha,
            r0,
            t0,
            t_grain: Vec::new(),
            radii: Vec::new(),
        })
    }

    /// Sets the DEM radii from the grain mean temperatures of `state` on `graph` (whose grains
    /// are the DEM's, in the same order). A radius that would not be positive (a grain cooled
    /// by more than `1/α_exp` kelvin) is an error.
    pub fn apply(
        &mut self,
        world: &mut World,
        graph: &ValidGraph,
        state: &ThermalState,
    ) -> Result<(), HfError> {
        grain_mean_temperature_into(graph, state, &mut self.t_grain)?;
        if self.t_grain.len() != self.r0.len() || world.len() != self.r0.len() {
            return Err(HfError::invalid(
                "thermal_expansion grains",
                self.t_grain.len(),
                format!(
                    "the heat graph's grain count must equal the DEM's {} and the reference's {}",
                    world.len(),
                    self.r0.len()
                ),
            ));
        }
        self.radii.clear();
        self.radii.extend(
            self.r0
                .iter()
                .zip(&self.t0)
                .zip(&self.t_grain)
                .map(|((r0, t0), t)| r0 * (1.0 + self.alpha * (t - t0))),
        );
        world.set_radii(&self.radii)?;
        Ok(())
    }
}
