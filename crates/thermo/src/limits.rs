//! Explicit stability limits, computed exactly from the step's coefficients.
//!
//! A VP's explicit update is `C¹θ¹ = (C⁰ − Δt(out + G))θ⁰ + Δt·Σ w_in θ_up + Δt·Σ G θ_nb` with
//! `C¹ = C⁰ + Δt(in − out)`: a convex combination of old temperatures (no overshoot, no
//! undershoot) iff `Δt ≤ C⁰/(out + G)`. Sub-steps of one heat step see `C` change linearly from
//! `C⁰` to `C_end`, so the condition at the last sub-step is `Δt_s ≤ C_end/(in + G)`; the limit is
//! the minimum of both over all cells. Solid cells: `Δt ≤ C/Σ G`.

use serde::{Deserialize, Serialize};

use crate::coefficients::Coefficients;
use crate::error::{CellId, LimitKind};

/// The three explicit limits [s] and the cells that set them (`None`: no constraint, limit ∞).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StabilityLimits {
    /// Conduction alone.
    pub diffusion: f64,
    /// Cell setting `diffusion`.
    pub diffusion_cell: Option<CellId>,
    /// Upwind advection alone.
    pub advection: f64,
    /// Cell setting `advection`.
    pub advection_cell: Option<CellId>,
    /// Both together (the explicit scheme's limit).
    pub combined: f64,
    /// Cell setting `combined`.
    pub combined_cell: Option<CellId>,
}

impl StabilityLimits {
    /// The limit and cell of the given kind.
    pub fn get(&self, kind: LimitKind) -> (f64, Option<CellId>) {
        match kind {
            LimitKind::Diffusion => (self.diffusion, self.diffusion_cell),
            LimitKind::Advection => (self.advection, self.advection_cell),
            LimitKind::Combined => (self.combined, self.combined_cell),
        }
    }
}

#[inline]
fn ratio(c: f64, rate: f64) -> f64 {
    if rate > 0.0 {
        c / rate
    } else {
        f64::INFINITY
    }
}

#[inline]
fn keep_min(best: &mut (f64, Option<CellId>), value: f64, cell: CellId) {
    if value < best.0 {
        *best = (value, Some(cell));
    }
}

/// Compute the limits from prepared coefficients (first minimum in index order wins ties, so the
/// reported cell is deterministic).
pub(crate) fn compute(c: &Coefficients) -> StabilityLimits {
    let mut dif = (f64::INFINITY, None);
    let mut adv = (f64::INFINITY, None);
    let mut com = (f64::INFINITY, None);
    for i in 0..c.cap_fluid_start.len() {
        let (c0, c1) = (c.cap_fluid_start[i], c.cap_fluid_end[i]);
        let (out, inn, g) = (c.out_rate[i], c.in_rate[i], c.gsum_fluid[i]);
        let cell = CellId::Fluid(i);
        keep_min(&mut dif, ratio(c0.min(c1), g), cell);
        keep_min(&mut adv, ratio(c0, out).min(ratio(c1, inn)), cell);
        keep_min(&mut com, ratio(c0, out + g).min(ratio(c1, inn + g)), cell);
    }
    for j in 0..c.cap_solid.len() {
        let l = ratio(c.cap_solid[j], c.gsum_solid[j]);
        let cell = CellId::Solid(j);
        keep_min(&mut dif, l, cell);
        keep_min(&mut com, l, cell);
    }
    StabilityLimits {
        diffusion: dif.0,
        diffusion_cell: dif.1,
        advection: adv.0,
        advection_cell: adv.1,
        combined: com.0,
        combined_cell: com.1,
    }
}
