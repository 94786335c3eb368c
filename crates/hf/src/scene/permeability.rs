//! `[permeability]`: the rigid permeability test of spec §3.3 (Eq. 55). The specimen is prepared
//! and confined, then frozen; steady single-phase liquid flow runs from the bottom to the top
//! wall (or back), the sides are zero-flux.

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// `[permeability]` section.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PermeabilitySection {
    /// Pressure held on the top wall, Pa.
    pub p_top: f64,
    /// Pressure held on the bottom wall, Pa.
    pub p_bottom: f64,
}

impl PermeabilitySection {
    /// Check every value.
    pub fn validate(&self) -> Result<(), HfError> {
        for (f, v) in [
            ("permeability.p_top", self.p_top),
            ("permeability.p_bottom", self.p_bottom),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(HfError::invalid(f, v, "must be a pressure in Pa, >= 0"));
            }
        }
        if self.p_top == self.p_bottom {
            return Err(HfError::invalid(
                "permeability.p_top",
                self.p_top,
                format!(
                    "equals permeability.p_bottom = {}: a permeability test needs a pressure drop",
                    self.p_bottom
                ),
            ));
        }
        Ok(())
    }
}
