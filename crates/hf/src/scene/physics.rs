//! `[physics]`: switches for the optional stages of the coupled step (spec §5).

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// `[physics]` section. Isothermal by default.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSection {
    /// Heat in fluid and solid (spec §4). Not wired into the coupled step yet: `true` is an
    /// error rather than a silently isothermal run.
    #[serde(default)]
    pub heat: bool,
    /// Thermal expansion of the grains (needs heat).
    #[serde(default)]
    pub thermal_expansion: bool,
}

impl PhysicsSection {
    /// Check every value.
    pub fn validate(&self) -> Result<(), HfError> {
        if self.thermal_expansion && !self.heat {
            return Err(HfError::invalid(
                "physics.thermal_expansion",
                true,
                "needs physics.heat = true (radii follow the solid temperatures)",
            ));
        }
        if self.heat {
            return Err(HfError::invalid(
                "physics.heat",
                true,
                "the heat stage is not wired into the coupled step in this version; write false",
            ));
        }
        Ok(())
    }
}
