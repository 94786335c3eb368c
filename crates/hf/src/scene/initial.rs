//! `[initial]`: the pore fluid and temperatures at the start of injection (spec §6).

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// `[initial]` section (defaults: the paper's 15 MPa, no gas, 343.15 K).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    /// Initial pore pressure, Pa (paper: 15 MPa).
    #[serde(default = "d_pressure")]
    pub pore_pressure: f64,
    /// Initial gas volume fraction `α_p` in every VP (paper: 0, 0.2, 0.4, 0.6).
    #[serde(default)]
    pub gas_fraction: f64,
    /// Initial rock temperature, K (paper: 338.15–408.15 K).
    #[serde(default = "d_temperature")]
    pub rock_temperature: f64,
    /// Initial pore-fluid temperature, K (default: the rock temperature).
    #[serde(default)]
    pub fluid_temperature: Option<f64>,
}

fn d_pressure() -> f64 {
    15e6
}
fn d_temperature() -> f64 {
    343.15
}

impl InitialSection {
    /// Pore-fluid temperature, K.
    pub fn fluid_temperature(&self) -> f64 {
        self.fluid_temperature.unwrap_or(self.rock_temperature)
    }

    /// Check every value.
    pub fn validate(&self) -> Result<(), HfError> {
        if !self.pore_pressure.is_finite() || self.pore_pressure <= 0.0 {
            return Err(HfError::invalid(
                "initial.pore_pressure",
                self.pore_pressure,
                "must be a pressure in Pa, > 0",
            ));
        }
        let g = self.gas_fraction;
        if !g.is_finite() || !(0.0..=1.0).contains(&g) {
            let hint = if (1.0..=100.0).contains(&g) {
                format!("; it looks like a percentage: write {}", g / 100.0)
            } else {
                String::new()
            };
            return Err(HfError::invalid(
                "initial.gas_fraction",
                g,
                format!("must be a volume fraction in [0, 1]{hint}"),
            ));
        }
        for (f, v) in [
            ("initial.rock_temperature", Some(self.rock_temperature)),
            ("initial.fluid_temperature", self.fluid_temperature),
        ] {
            if let Some(v) = v {
                if !v.is_finite() || v <= 0.0 {
                    return Err(HfError::invalid(
                        f,
                        v,
                        "must be an absolute temperature in K, > 0",
                    ));
                }
            }
        }
        Ok(())
    }
}
