//! `[material]`: the rock's contact constants (spec §1, Table 1). Thermal constants join this
//! section when heat arrives (issue 6).

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// `[material]` section; every key defaults to Table 1 of the paper.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSection {
    /// Contact modulus `Ec`, Pa (Table 1: 3.36 GPa); `Kn = Ec·2RaRb/(Ra+Rb)`.
    #[serde(default = "d_ec")]
    pub ec: f64,
    /// Contact stiffness ratio `νc = Ks/Kn` (Table 1: 0.35).
    #[serde(default = "d_nu_c")]
    pub nu_c: f64,
    /// Bond cohesion `C`, Pa (Table 1: 170 MPa); shear strength `C·R²` (Eq. 4).
    #[serde(default = "d_cohesion")]
    pub cohesion: f64,
    /// Bond tensile strength `T`, Pa (Table 1: 34 MPa); tensile strength `T·R²`.
    #[serde(default = "d_tensile")]
    pub tensile_strength: f64,
    /// Inter-particle friction angle `μc`, degrees (Table 1: 18°).
    #[serde(default = "d_friction")]
    pub friction_angle_deg: f64,
    /// Grain density `ρ`, kg/m³ (Table 1: 2600).
    #[serde(default = "d_density")]
    pub density: f64,
    /// Cundall damping factor `α_d` (Eq. 7, 0.08).
    #[serde(default = "d_damping")]
    pub damping: f64,
}

fn d_ec() -> f64 {
    3.36e9
}
fn d_nu_c() -> f64 {
    0.35
}
fn d_cohesion() -> f64 {
    170e6
}
fn d_tensile() -> f64 {
    34e6
}
fn d_friction() -> f64 {
    18.0
}
fn d_density() -> f64 {
    2600.0
}
fn d_damping() -> f64 {
    0.08
}

impl Default for MaterialSection {
    fn default() -> Self {
        MaterialSection {
            ec: d_ec(),
            nu_c: d_nu_c(),
            cohesion: d_cohesion(),
            tensile_strength: d_tensile(),
            friction_angle_deg: d_friction(),
            density: d_density(),
            damping: d_damping(),
        }
    }
}

impl MaterialSection {
    /// Check every value.
    pub fn validate(&self) -> Result<(), HfError> {
        let positive = [
            ("material.ec", self.ec, "a contact modulus in Pa, > 0"),
            ("material.density", self.density, "a density in kg/m³, > 0"),
        ];
        for (f, v, what) in positive {
            if !v.is_finite() || v <= 0.0 {
                return Err(HfError::invalid(f, v, format!("must be {what}")));
            }
        }
        let non_negative = [
            ("material.nu_c", self.nu_c, "a stiffness ratio Ks/Kn, >= 0"),
            ("material.cohesion", self.cohesion, "a cohesion in Pa, >= 0"),
            (
                "material.tensile_strength",
                self.tensile_strength,
                "a strength in Pa, >= 0",
            ),
        ];
        for (f, v, what) in non_negative {
            if !v.is_finite() || v < 0.0 {
                return Err(HfError::invalid(f, v, format!("must be {what}")));
            }
        }
        let mu = self.friction_angle_deg;
        if !mu.is_finite() || !(0.0..90.0).contains(&mu) {
            return Err(HfError::invalid(
                "material.friction_angle_deg",
                mu,
                "must be an angle in degrees in [0, 90)",
            ));
        }
        let a = self.damping;
        if !a.is_finite() || !(0.0..1.0).contains(&a) {
            return Err(HfError::invalid("material.damping", a, "must be in [0, 1)"));
        }
        Ok(())
    }
}
