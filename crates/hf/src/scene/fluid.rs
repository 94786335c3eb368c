//! `[fluid]`: the viscosities of the liquid (water) and the gas (air), Table 1. The equations of
//! state are Table 1's Peng–Robinson water and air (spec §3.2) and are not scene keys.

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// `[fluid]` section; every key defaults to Table 1.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSection {
    /// Liquid dynamic viscosity `μ_q`, Pa·s (Table 1: 4.06e-4; the paper's second value is
    /// 2.44e-4).
    #[serde(default = "d_mu_liquid")]
    pub mu_liquid: f64,
    /// Gas dynamic viscosity `μ_p`, Pa·s (Table 1: 2.0507e-5).
    #[serde(default = "d_mu_gas")]
    pub mu_gas: f64,
}

fn d_mu_liquid() -> f64 {
    4.06e-4
}
fn d_mu_gas() -> f64 {
    2.0507e-5
}

impl Default for FluidSection {
    fn default() -> Self {
        FluidSection {
            mu_liquid: d_mu_liquid(),
            mu_gas: d_mu_gas(),
        }
    }
}

impl FluidSection {
    /// Check every value.
    pub fn validate(&self) -> Result<(), HfError> {
        for (f, v) in [
            ("fluid.mu_liquid", self.mu_liquid),
            ("fluid.mu_gas", self.mu_gas),
        ] {
            if !v.is_finite() || v <= 0.0 {
                return Err(HfError::invalid(
                    f,
                    v,
                    "must be a dynamic viscosity in Pa·s, > 0",
                ));
            }
        }
        Ok(())
    }

    /// The flow crate's fluid pair: Table 1 Peng–Robinson water and air with these viscosities.
    pub fn fluids(&self) -> Result<flow::Fluids, HfError> {
        flow::Fluids::new(
            flow::PengRobinson::water(),
            flow::PengRobinson::air(),
            self.mu_liquid,
            self.mu_gas,
        )
        .map_err(HfError::from)
    }
}
