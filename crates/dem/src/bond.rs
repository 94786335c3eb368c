//! Cohesive bonds between grains (paper Eqs. 4–6) and how they fail.

use serde::{Deserialize, Serialize};

/// How a bond failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum BondFailure {
    /// The tensile normal force exceeded `T·R²` (Eq. 6).
    Tension,
    /// The shear force exceeded `C·R² + Fn·tan μc` (Eq. 4).
    Shear,
}

/// A bond as seen from outside the crate: one per pair bonded at preparation, intact or broken.
///
/// The pair keeps its `u0` for life (spec §1): after breakage it carries compression
/// `Kn·(U − U0)` only while `U > U0`, with Coulomb friction, and no tension.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bond {
    /// First grain (the smaller index).
    pub i: usize,
    /// Second grain.
    pub j: usize,
    /// Overlap at bonding `U0` \[m\] (the bond is force-free at `U = U0`).
    pub u0: f64,
    /// True once the bond has failed (it never heals).
    pub broken: bool,
    /// Simulated time of failure \[s\], if broken.
    pub break_time: Option<f64>,
    /// Failure mode, if broken.
    pub failure: Option<BondFailure>,
}

/// Bond status stored with each interacting pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BondStatus {
    /// Never bonded: `U0 = 0`, the record may be dropped when the pair separates.
    None,
    /// Bonded and intact: tension allowed up to `T·R²`, shear up to Eq. 4.
    Intact,
    /// Bonded once, failed: Coulomb friction, no tension, `U0` kept.
    Broken(BondFailure),
}
