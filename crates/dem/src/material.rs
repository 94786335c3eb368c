//! Contact material of the bonded grains (paper Table 1, Eqs. 3 and 6).

use crate::error::{non_negative, positive, unit_fraction, DemError};
use serde::{Deserialize, Serialize};

/// Micro-parameters of the contact law. SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Contact modulus `Ec` \[Pa\] (Eq. 3).
    pub contact_modulus: f64,
    /// Contact "Poisson's ratio" `νc` \[-\]: `Ks = νc·Kn` (Eq. 3).
    pub stiffness_ratio: f64,
    /// Cohesion `C` \[Pa\]: shear bond strength `C·R²` (Eq. 6).
    pub cohesion: f64,
    /// Tensile strength `T` \[Pa\]: tensile bond strength `T·R²` (Eq. 6).
    pub tensile_strength: f64,
    /// Inter-particle friction angle `μc` \[degrees\] (Eqs. 4–5 use `tan μc`).
    pub friction_angle_deg: f64,
    /// Grain density `ρ` \[kg/m³\]; mass `ρ·4/3·π·R³` (spheres).
    pub density: f64,
    /// Cundall damping coefficient `α_d` \[-\] (Eq. 7), in [0, 1).
    pub damping: f64,
}

impl Material {
    /// The rock of the paper's Table 1: Ec = 3.36 GPa, νc = 0.35, C = 170 MPa, T = 34 MPa,
    /// μc = 18°, ρ = 2600 kg/m³, α_d = 0.08.
    pub fn table1() -> Self {
        Self {
            contact_modulus: 3.36e9,
            stiffness_ratio: 0.35,
            cohesion: 170e6,
            tensile_strength: 34e6,
            friction_angle_deg: 18.0,
            density: 2600.0,
            damping: 0.08,
        }
    }

    /// Checks every field; the error names the field (`material.<name>`) and value.
    pub fn validate(&self) -> Result<(), DemError> {
        positive("material.contact_modulus", self.contact_modulus)?;
        non_negative("material.stiffness_ratio", self.stiffness_ratio)?;
        non_negative("material.cohesion", self.cohesion)?;
        non_negative("material.tensile_strength", self.tensile_strength)?;
        if !(self.friction_angle_deg.is_finite() && (0.0..90.0).contains(&self.friction_angle_deg))
        {
            return Err(DemError::OutOfRange {
                field: "material.friction_angle_deg".into(),
                value: self.friction_angle_deg,
                range: "[0, 90)".into(),
                hint: String::new(),
            });
        }
        positive("material.density", self.density)?;
        unit_fraction("material.damping", self.damping)?;
        Ok(())
    }

    /// Normal contact stiffness `Kn = Ec·2RaRb/(Ra+Rb)` \[N/m\] (Eq. 3).
    #[inline]
    pub fn normal_stiffness(&self, ra: f64, rb: f64) -> f64 {
        self.contact_modulus * 2.0 * ra * rb / (ra + rb)
    }

    /// Tangential contact stiffness `Ks = νc·Kn` \[N/m\] (Eq. 3).
    #[inline]
    pub fn shear_stiffness(&self, ra: f64, rb: f64) -> f64 {
        self.stiffness_ratio * self.normal_stiffness(ra, rb)
    }

    /// Grain–wall stiffness: Eq. 3 with the wall as a grain of infinite radius, `Ec·2R` \[N/m\].
    #[inline]
    pub fn wall_stiffness(&self, r: f64) -> f64 {
        self.contact_modulus * 2.0 * r
    }

    /// `tan μc` \[-\].
    #[inline]
    pub fn tan_friction(&self) -> f64 {
        self.friction_angle_deg.to_radians().tan()
    }

    /// Tensile bond strength `F_min^n = T·R²`, `R = min(Ra, Rb)` \[N\] (Eq. 6).
    #[inline]
    pub fn tensile_limit(&self, ra: f64, rb: f64) -> f64 {
        let r = ra.min(rb);
        self.tensile_strength * r * r
    }

    /// Shear bond strength at zero normal force `F_max^s = C·R²`, `R = min(Ra, Rb)` \[N\] (Eq. 6).
    #[inline]
    pub fn cohesive_limit(&self, ra: f64, rb: f64) -> f64 {
        let r = ra.min(rb);
        self.cohesion * r * r
    }

    /// Grain mass `ρ·4/3·π·R³` \[kg\] (spheres, spec §1).
    #[inline]
    pub fn mass(&self, r: f64) -> f64 {
        self.density * 4.0 / 3.0 * std::f64::consts::PI * r * r * r
    }

    /// Grain moment of inertia `2/5·m·R²` \[kg·m²\] (solid sphere).
    #[inline]
    pub fn inertia(&self, r: f64) -> f64 {
        0.4 * self.mass(r) * r * r
    }
}

impl Default for Material {
    fn default() -> Self {
        Self::table1()
    }
}
