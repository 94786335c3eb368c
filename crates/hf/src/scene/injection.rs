//! `[injection]`: the fixed-pressure injection slot on the bottom wall (spec §3.3). A scene with
//! this section is a hydraulic-fracturing run; without it, mechanics only.

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// `[injection]` section (defaults: the paper's 90 MPa, 277.15 K, 0.5 mm).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InjectionSection {
    /// Reservoir pressure in the slot, Pa (paper: 90 MPa).
    #[serde(default = "d_pressure")]
    pub pressure: f64,
    /// Temperature of the injected liquid, K (paper: 277.15 K).
    #[serde(default = "d_temperature")]
    pub temperature: f64,
    /// Slot width, centred on the bottom wall, m (paper: 0.5 mm).
    #[serde(default = "d_width")]
    pub slot_width: f64,
    /// Time over which the slot pressure rises linearly from the initial pore pressure to
    /// `pressure`, s (default 0: a step, as in the paper). A pump pressurises over a finite
    /// time; a step load sends a stress wave through the specimen (docs/coupling.md,
    /// "Session 4").
    #[serde(default)]
    pub ramp_time: f64,
}

fn d_pressure() -> f64 {
    90e6
}
fn d_temperature() -> f64 {
    277.15
}
fn d_width() -> f64 {
    5e-4
}

impl InjectionSection {
    /// Check every value; `width` is the specimen width, m.
    pub fn validate(&self, width: f64) -> Result<(), HfError> {
        if !self.pressure.is_finite() || self.pressure <= 0.0 {
            return Err(HfError::invalid(
                "injection.pressure",
                self.pressure,
                "must be a pressure in Pa, > 0",
            ));
        }
        if !self.temperature.is_finite() || self.temperature <= 0.0 {
            return Err(HfError::invalid(
                "injection.temperature",
                self.temperature,
                "must be an absolute temperature in K, > 0",
            ));
        }
        if !self.ramp_time.is_finite() || self.ramp_time < 0.0 {
            return Err(HfError::invalid(
                "injection.ramp_time",
                self.ramp_time,
                "must be a time in s, >= 0",
            ));
        }
        if !self.slot_width.is_finite() || self.slot_width <= 0.0 || self.slot_width >= width {
            return Err(HfError::invalid(
                "injection.slot_width",
                self.slot_width,
                format!("must be a length in m in (0, specimen width = {width})"),
            ));
        }
        Ok(())
    }
}
