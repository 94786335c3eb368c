//! Channel apertures: the S2S law of Eq. 8 (a flow-network law, so it lives here) and the T2T
//! geometry law of Eq. 9, with the Table 1 constants as defaults.

use crate::error::{non_negative, positive, FlowError};
use serde::{Deserialize, Serialize};

/// Stress sensitivity of Eq. 8 [1/Pa].
pub const EQ8_STRESS_COEFFICIENT: f64 = 1.5e-7;

/// Parameters of the aperture laws (Table 1: h_inf 2.5e-8 m, h0 3.25e-7 m, β 0.22, γ 0.008).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApertureLaw {
    /// Hydraulic aperture at infinite normal stress h_inf \[m\].
    pub h_inf: f64,
    /// Hydraulic aperture at zero normal stress h0 \[m\].
    pub h0: f64,
    /// Aperture coefficient β of Eq. 8 [-].
    pub beta: f64,
    /// Reduction factor γ of Eq. 9 [-].
    pub gamma: f64,
}

impl Default for ApertureLaw {
    fn default() -> Self {
        Self {
            h_inf: 2.5e-8,
            h0: 3.25e-7,
            beta: 0.22,
            gamma: 0.008,
        }
    }
}

impl ApertureLaw {
    /// Checks the parameters (all positive, h0 ≥ h_inf).
    pub fn validate(&self) -> Result<(), FlowError> {
        positive("aperture.h_inf", self.h_inf)?;
        positive("aperture.h0", self.h0)?;
        positive("aperture.beta", self.beta)?;
        positive("aperture.gamma", self.gamma)?;
        if self.h0 < self.h_inf {
            return Err(FlowError::InvalidInput {
                field: "aperture.h0".into(),
                value: self.h0,
                reason: "must be >= h_inf",
            });
        }
        Ok(())
    }

    /// S2S aperture \[m\] from the contact normal stress σn \[Pa\] (compressive positive), Eq. 8:
    /// `h = β·(h_inf + (h0 − h_inf)·exp(−1.5e-7·σn))`. At 20 MPa, `exp(−3)` gives
    /// h = 8.78e-9 m; at zero stress h = β·h0 = 7.15e-8 m (spec §2). Tension (σn < 0) is
    /// treated as zero stress, so the aperture never exceeds β·h0.
    pub fn s2s(&self, sigma_n: f64) -> f64 {
        let s = if sigma_n.is_finite() {
            sigma_n.max(0.0)
        } else {
            0.0
        };
        self.beta * (self.h_inf + (self.h0 - self.h_inf) * (-EQ8_STRESS_COEFFICIENT * s).exp())
    }

    /// T2T aperture \[m\] from the shared edge length e \[m\] and the angle ω \[rad\] between the edge
    /// and the centroid line, Eq. 9: `h = γ·e·sin ω`.
    pub fn t2t(&self, edge_length: f64, omega: f64) -> Result<f64, FlowError> {
        non_negative("t2t.edge_length", edge_length)?;
        Ok(self.gamma * edge_length * omega.sin().abs())
    }
}
