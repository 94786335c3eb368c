//! `[physics]`: switches for the optional stages of the coupled step (spec §5) and the settings
//! of the heat stage (spec §4) and of thermal expansion (spec §1).

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// Time scheme of the heat stage (thermo's `Scheme`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HeatScheme {
    /// Explicit Euler for advection and conduction (Eqs. 39, 49), sub-cycled below the combined
    /// limit.
    Explicit,
    /// Backward Euler for conduction, explicit upwind advection sub-stepped below its limit
    /// (the default until session 8: sliver VPs of the pore mesh hold so little fluid that
    /// their conduction limit is below the DEM step).
    ImplicitConduction,
    /// Backward Euler for advection too (default): one heat step per call whatever the
    /// throughput of a sliver VP, whose advection limit falls to ~3e-11 s in a fractured
    /// specimen (the reference run then took ~200 heat sub-steps per step, docs/coupling.md
    /// "Session 9").
    Implicit,
}

/// `[physics]` section. Isothermal by default.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSection {
    /// Heat in fluid and solid (spec §4).
    #[serde(default)]
    pub heat: bool,
    /// Thermal expansion of the grains (needs heat): `R = R0·(1 + α_exp·(T_p − T_p0))`.
    #[serde(default)]
    pub thermal_expansion: bool,
    /// Mechanical (DEM) steps per heat step; the heat step uses the flow's mass fluxes averaged
    /// over them (thermo's `FluxAverager` rule). Default 10.
    #[serde(default = "d_heat_every")]
    pub heat_every: u32,
    /// `"implicit"` (default), `"implicit_conduction"` or `"explicit"`.
    #[serde(default = "d_heat_scheme")]
    pub heat_scheme: HeatScheme,
    /// Linear thermal expansion coefficient `α_exp` [1/K] (Table 1: 8.3e-6).
    #[serde(default = "d_alpha_exp")]
    pub expansion_coefficient: f64,
    /// Reference temperature of the energy `E = C·(T − T_ref)` \[K\] (Eqs. 31, 50); default
    /// 273.15 K. It scales the energy balance's relative error, not the physics.
    #[serde(default = "d_t_ref")]
    pub t_ref: f64,
}

fn d_heat_every() -> u32 {
    10
}
fn d_heat_scheme() -> HeatScheme {
    HeatScheme::Implicit
}
fn d_alpha_exp() -> f64 {
    8.3e-6
}
fn d_t_ref() -> f64 {
    273.15
}

impl Default for PhysicsSection {
    fn default() -> Self {
        PhysicsSection {
            heat: false,
            thermal_expansion: false,
            heat_every: d_heat_every(),
            heat_scheme: d_heat_scheme(),
            expansion_coefficient: d_alpha_exp(),
            t_ref: d_t_ref(),
        }
    }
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
        if self.heat_every == 0 {
            return Err(HfError::invalid(
                "physics.heat_every",
                0,
                "must be >= 1 (mechanical steps per heat step)",
            ));
        }
        let a = self.expansion_coefficient;
        // A rock's α_exp is ~1e-6..1e-4 1/K; 1e-2 would change a radius by 1 % per kelvin.
        if !a.is_finite() || !(0.0..1e-2).contains(&a) {
            return Err(HfError::invalid(
                "physics.expansion_coefficient",
                a,
                "must be a linear expansion coefficient in 1/K, in [0, 1e-2) (Table 1: 8.3e-6)",
            ));
        }
        if !self.t_ref.is_finite() || self.t_ref <= 0.0 {
            return Err(HfError::invalid(
                "physics.t_ref",
                self.t_ref,
                "must be an absolute temperature in K, > 0",
            ));
        }
        Ok(())
    }
}
