//! Material properties: the base values (Table 1) and hooks for temperature dependence.

use serde::{Deserialize, Serialize};

use crate::error::ThermoError;
use crate::graph::check_positive;

/// Base properties of the two fluid phases.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FluidMaterial {
    /// Liquid specific heat `c_p,q` [J/(kg·K)].
    pub cp_liquid: f64,
    /// Gas specific heat `c_p,p` [J/(kg·K)].
    pub cp_gas: f64,
    /// Liquid conductivity `λ_q` [W/(m·K)].
    pub conductivity_liquid: f64,
    /// Gas conductivity `λ_p` [W/(m·K)].
    pub conductivity_gas: f64,
}

impl FluidMaterial {
    /// Water and air of Table 1: c_p 4187 and 1006 J/(kg·K), λ 0.6 and 0.0262 W/(m·K).
    pub fn table1() -> Self {
        Self {
            cp_liquid: 4187.0,
            cp_gas: 1006.0,
            conductivity_liquid: 0.6,
            conductivity_gas: 0.0262,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), ThermoError> {
        check_positive("fluid_material.cp_liquid", &[self.cp_liquid], false)?;
        check_positive("fluid_material.cp_gas", &[self.cp_gas], false)?;
        check_positive(
            "fluid_material.conductivity_liquid",
            &[self.conductivity_liquid],
            false,
        )?;
        check_positive(
            "fluid_material.conductivity_gas",
            &[self.conductivity_gas],
            false,
        )
    }
}

/// Table 1 rock: `ρ_s = 2600 kg/m³`, `c_p,s = 960 J/(kg·K)`, so `ρ_s·c_p,s` [J/(m³·K)].
pub const ROCK_RHO_CP: f64 = 2600.0 * 960.0;
/// Table 1 rock conductivity `λ_s = 3.5 W/(m·K)`.
pub const ROCK_CONDUCTIVITY: f64 = 3.5;

/// Temperature dependence of the properties. Each method receives the base value (from the graph)
/// and the cell temperature \[K\] and returns the property at that temperature; the defaults return
/// the base value. Properties are evaluated once per heat step at the step's initial temperatures
/// (lagged, like Eq. 39's `c_p^n`); energy stays conserved exactly because the conserved variable
/// is the energy `E = C(T)·(T − T_ref)` and the temperature is recovered from it.
pub trait PropertyHooks: Sync {
    /// `true` only if every method returns its base value; enables the fast path (no property
    /// evaluation per cell, closed-form `T = T_ref + E/C`).
    fn is_constant(&self) -> bool {
        false
    }
    /// Liquid `c_p` [J/(kg·K)].
    fn cp_liquid(&self, base: f64, _temperature: f64) -> f64 {
        base
    }
    /// Gas `c_p` [J/(kg·K)].
    fn cp_gas(&self, base: f64, _temperature: f64) -> f64 {
        base
    }
    /// Liquid conductivity [W/(m·K)].
    fn conductivity_liquid(&self, base: f64, _temperature: f64) -> f64 {
        base
    }
    /// Gas conductivity [W/(m·K)].
    fn conductivity_gas(&self, base: f64, _temperature: f64) -> f64 {
        base
    }
    /// Solid volumetric heat capacity `ρ_s·c_p,s` [J/(m³·K)].
    fn solid_rho_cp(&self, base: f64, _temperature: f64) -> f64 {
        base
    }
    /// Solid conductivity [W/(m·K)].
    fn solid_conductivity(&self, base: f64, _temperature: f64) -> f64 {
        base
    }
}

/// Constant properties (the paper's choice, Section 5: "we assumed a constant heat transfer
/// coefficient and specific heat").
#[derive(Debug, Clone, Copy, Default)]
pub struct ConstantProperties;

impl PropertyHooks for ConstantProperties {
    fn is_constant(&self) -> bool {
        true
    }
}

/// Linear temperature dependence `p(T) = p_base·(1 + k·(T − T0))` for each property; a simple,
/// ready-made hook (coefficients 0 give constant properties).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinearProperties {
    /// Temperature at which the base values hold \[K\].
    pub t0: f64,
    /// Relative slope of the liquid `c_p` [1/K].
    pub k_cp_liquid: f64,
    /// Relative slope of the gas `c_p` [1/K].
    pub k_cp_gas: f64,
    /// Relative slope of the liquid conductivity [1/K].
    pub k_conductivity_liquid: f64,
    /// Relative slope of the gas conductivity [1/K].
    pub k_conductivity_gas: f64,
    /// Relative slope of the solid `ρ c_p` [1/K].
    pub k_solid_rho_cp: f64,
    /// Relative slope of the solid conductivity [1/K].
    pub k_solid_conductivity: f64,
}

impl LinearProperties {
    fn f(&self, base: f64, k: f64, t: f64) -> f64 {
        // Clamped so that an extreme temperature never yields a non-positive property.
        base * (1.0 + k * (t - self.t0)).max(1e-3)
    }
}

impl PropertyHooks for LinearProperties {
    fn cp_liquid(&self, base: f64, t: f64) -> f64 {
        self.f(base, self.k_cp_liquid, t)
    }
    fn cp_gas(&self, base: f64, t: f64) -> f64 {
        self.f(base, self.k_cp_gas, t)
    }
    fn conductivity_liquid(&self, base: f64, t: f64) -> f64 {
        self.f(base, self.k_conductivity_liquid, t)
    }
    fn conductivity_gas(&self, base: f64, t: f64) -> f64 {
        self.f(base, self.k_conductivity_gas, t)
    }
    fn solid_rho_cp(&self, base: f64, t: f64) -> f64 {
        self.f(base, self.k_solid_rho_cp, t)
    }
    fn solid_conductivity(&self, base: f64, t: f64) -> f64 {
        self.f(base, self.k_solid_conductivity, t)
    }
}
