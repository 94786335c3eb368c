//! `[loading]`: a strain-controlled calibration test (paper Section 4.1) with two platens.

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// Which calibration test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LoadingKind {
    /// Uniaxial compression of a box between top and bottom platens; stress = platen force /
    /// (platen contact length · t).
    Uniaxial,
    /// Brazilian splitting of a disc between two platens; stress `σ = 2F/(π·D·t)`.
    Brazilian,
}

/// `[loading]` section. Both platens move towards each other, each at half the approach speed
/// `strain_rate · L` (L the specimen height or diameter), so the specimen stays centred.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LoadingSection {
    /// `"uniaxial"` or `"brazilian"`.
    pub kind: LoadingKind,
    /// Nominal strain rate (platen approach speed / L), 1/s.
    pub strain_rate: f64,
    /// Stop at this nominal strain (platen approach / L), default 0.03.
    #[serde(default = "d_max_strain")]
    pub max_strain: f64,
    /// Stop once the stress has fallen below this fraction of its peak (default 0.5): the
    /// brittle post-peak drop has happened.
    #[serde(default = "d_post_peak")]
    pub stop_below_peak_fraction: f64,
    /// Steps between two samples of the stress–strain curve (default 200).
    #[serde(default = "d_sample")]
    pub sample_every: u64,
}

fn d_max_strain() -> f64 {
    0.03
}
fn d_post_peak() -> f64 {
    0.5
}
fn d_sample() -> u64 {
    200
}

impl LoadingSection {
    /// Check every value.
    pub fn validate(&self) -> Result<(), HfError> {
        let r = self.strain_rate;
        if !r.is_finite() || r <= 0.0 {
            return Err(HfError::invalid(
                "loading.strain_rate",
                r,
                "must be a compressive strain rate in 1/s, > 0",
            ));
        }
        let m = self.max_strain;
        if !m.is_finite() || m <= 0.0 || m >= 0.5 {
            return Err(HfError::invalid(
                "loading.max_strain",
                m,
                "must be in (0, 0.5)",
            ));
        }
        let f = self.stop_below_peak_fraction;
        if !f.is_finite() || !(0.0..1.0).contains(&f) {
            return Err(HfError::invalid(
                "loading.stop_below_peak_fraction",
                f,
                "must be in [0, 1)",
            ));
        }
        if self.sample_every == 0 {
            return Err(HfError::invalid(
                "loading.sample_every",
                0,
                "must be at least 1",
            ));
        }
        Ok(())
    }
}
