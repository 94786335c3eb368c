//! `[network]`: the aperture laws of the pore network (Eqs. 8 and 9, Table 1) and the mesh
//! resolution.

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// How the pore pressures load the grains (docs/coupling.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ForceRule {
    /// `porenet::VirtualWork`: the exact gradient of `Σ P·V` on the mesh's fluid volumes.
    #[default]
    VirtualWork,
    /// The spec's segment rule (`porenet::fluid_forces`: VP pressure on grain segments, S2S mean
    /// pressure on contact lines), with the VP volumes moved by its transpose
    /// (`porenet::segment_volume_changes`) so the fluid's work balances the grains'.
    Segment,
}

/// `[network]` section; every key defaults to Table 1 (and porenet's `n_seg = 16`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkSection {
    /// S2S aperture at infinite normal stress `h_inf`, m (Eq. 8; Table 1: 2.5e-8).
    #[serde(default = "d_h_inf")]
    pub h_inf: f64,
    /// S2S aperture at zero normal stress `h0`, m (Eq. 8; Table 1: 3.25e-7).
    #[serde(default = "d_h0")]
    pub h0: f64,
    /// S2S aperture factor `β` of Eq. 8 (Table 1: 0.22).
    #[serde(default = "d_beta")]
    pub beta: f64,
    /// T2T aperture factor `γ` of Eq. 9, `h = γ·e·sin ω` (Table 1: 0.008).
    #[serde(default = "d_gamma")]
    pub gamma: f64,
    /// Arc segments per grain circle of the pore mesh (spec §2; default 16, 3..=4096).
    #[serde(default = "d_n_seg")]
    pub n_seg: usize,
    /// Remesh when a grain or wall has moved this fraction of `d_min` since the last (re)mesh
    /// (spec §2's motion trigger; default 0.05, in (0, 1]).
    #[serde(default = "d_remesh_motion")]
    pub remesh_motion: f64,
    /// A near pair becomes a contact (and the mesh is rebuilt) only once it overlaps by this
    /// fraction of `d_min`; a contact is still lost at zero overlap, so pairs whose overlap
    /// chatters around zero stop rebuilding the mesh every crossing (porenet's
    /// `MeshParams::contact_appear_fraction`; default 0, in [0, 0.1]; docs/coupling.md,
    /// "Session 5").
    #[serde(default)]
    pub contact_appear: f64,
    /// Merge VPs below their fluid-spring stability volume into clusters that share one mean
    /// pressure for the grain forces and are mixed each step (`hf::force_cells`; default
    /// `false`, experimental: docs/coupling.md, "Sliver clusters").
    #[serde(default)]
    pub sliver_clusters: bool,
    /// `"virtual_work"` (default) or `"segment"`: how the pore pressures load the grains.
    #[serde(default)]
    pub force_rule: ForceRule,
    /// Segment rule: mechanical steps over which each VP's fluid volume relaxes towards its mesh
    /// volume (the offset decays by `1/N` per step and is carried through remeshes with the
    /// masses, so the pressure neither drifts nor jumps at a remesh; docs/coupling.md,
    /// "Session 4"). Default 2000, `>= 1`; 1 resets the fluid volume to the mesh every step.
    #[serde(default = "d_volume_relaxation_steps")]
    pub volume_relaxation_steps: f64,
    /// A broken pair's S2S aperture follows its opening, `h = max(Eq. 8, U0 − U)` (spec §2's
    /// optional switch; default `false`, as in the paper; docs/coupling.md, "Session 4").
    #[serde(default)]
    pub crack_opening: bool,
    /// Largest crack-opening aperture, m (default 3e-6). Openings reach the bonded overlap
    /// `U0` (up to ~70 µm); uncapped, the measured runs stopped within 1.6 ms (the implicit
    /// flow did not converge, or a VP beside a 10 µm channel was overfilled); at 3e-6 m they
    /// ran (docs/coupling.md, "Session 4").
    #[serde(default = "d_crack_opening_max")]
    pub crack_opening_max: f64,
}

fn d_h_inf() -> f64 {
    2.5e-8
}
fn d_h0() -> f64 {
    3.25e-7
}
fn d_beta() -> f64 {
    0.22
}
fn d_gamma() -> f64 {
    0.008
}
fn d_n_seg() -> usize {
    16
}
fn d_remesh_motion() -> f64 {
    0.05
}
fn d_crack_opening_max() -> f64 {
    3e-6
}
fn d_volume_relaxation_steps() -> f64 {
    2000.0
}

impl Default for NetworkSection {
    fn default() -> Self {
        NetworkSection {
            h_inf: d_h_inf(),
            h0: d_h0(),
            beta: d_beta(),
            gamma: d_gamma(),
            n_seg: d_n_seg(),
            remesh_motion: d_remesh_motion(),
            contact_appear: 0.0,
            sliver_clusters: false,
            force_rule: ForceRule::VirtualWork,
            volume_relaxation_steps: d_volume_relaxation_steps(),
            crack_opening: false,
            crack_opening_max: d_crack_opening_max(),
        }
    }
}

impl NetworkSection {
    /// Check every value.
    pub fn validate(&self) -> Result<(), HfError> {
        for (f, v, what) in [
            ("network.h_inf", self.h_inf, "an aperture in m, > 0"),
            ("network.h0", self.h0, "an aperture in m, > 0"),
            ("network.beta", self.beta, "a factor, > 0"),
            ("network.gamma", self.gamma, "a factor, > 0"),
            (
                "network.crack_opening_max",
                self.crack_opening_max,
                "an aperture in m, > 0",
            ),
        ] {
            if !v.is_finite() || v <= 0.0 {
                return Err(HfError::invalid(f, v, format!("must be {what}")));
            }
        }
        if self.h0 < self.h_inf {
            return Err(HfError::invalid(
                "network.h0",
                self.h0,
                format!(
                    "must be >= network.h_inf = {} (the aperture closes as stress grows)",
                    self.h_inf
                ),
            ));
        }
        if !(self.remesh_motion.is_finite()
            && self.remesh_motion > 0.0
            && self.remesh_motion <= 1.0)
        {
            return Err(HfError::invalid(
                "network.remesh_motion",
                self.remesh_motion,
                "must be a fraction of d_min in (0, 1]",
            ));
        }
        if !(self.contact_appear.is_finite() && (0.0..=0.1).contains(&self.contact_appear)) {
            return Err(HfError::invalid(
                "network.contact_appear",
                self.contact_appear,
                "must be a fraction of d_min in [0, 0.1]",
            ));
        }
        if !(self.volume_relaxation_steps.is_finite() && self.volume_relaxation_steps >= 1.0) {
            return Err(HfError::invalid(
                "network.volume_relaxation_steps",
                self.volume_relaxation_steps,
                "must be a number of mechanical steps, >= 1",
            ));
        }
        if !(3..=4096).contains(&self.n_seg) {
            return Err(HfError::invalid(
                "network.n_seg",
                self.n_seg,
                "must be in 3..=4096",
            ));
        }
        Ok(())
    }

    /// The S2S aperture rule: [`Self::aperture_law`] and `crack_opening`.
    pub fn s2s_aperture(&self) -> crate::s2s_aperture::S2sAperture {
        crate::s2s_aperture::S2sAperture {
            law: self.aperture_law(),
            crack_opening: self.crack_opening,
            opening_max: self.crack_opening_max,
        }
    }

    /// The flow crate's aperture laws with these constants.
    pub fn aperture_law(&self) -> flow::ApertureLaw {
        flow::ApertureLaw {
            h_inf: self.h_inf,
            h0: self.h0,
            beta: self.beta,
            gamma: self.gamma,
        }
    }
}
