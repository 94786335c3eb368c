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

/// Keep the largest inverse limit `rate/C` and its cell; `f64::max` semantics: a NaN
/// (`0·∞`, a cell with neither capacity nor rates) is never selected.
#[inline]
fn keep_max(best: &mut (f64, Option<CellId>), value: f64, cell: CellId) {
    if value > best.0 {
        *best = (value, Some(cell));
    }
}

fn limit(best: (f64, Option<CellId>)) -> (f64, Option<CellId>) {
    (1.0 / best.0, best.1)
}

/// Compute the limits from prepared coefficients (first extremum in index order wins ties, so
/// the reported cell is deterministic). Works with inverse limits `rate/C` so that each cell
/// costs two divisions, not six.
pub(crate) fn compute(c: &Coefficients) -> StabilityLimits {
    let mut dif = (0.0, None);
    let mut adv = (0.0, None);
    let mut com = (0.0, None);
    for i in 0..c.cap_fluid_start.len() {
        let (i0, i1) = (1.0 / c.cap_fluid_start[i], 1.0 / c.cap_fluid_end[i]);
        let (out, inn, g) = (c.out_rate[i], c.in_rate[i], c.gsum_fluid[i]);
        let cell = CellId::Fluid(i);
        keep_max(&mut dif, g * i0.max(i1), cell);
        keep_max(&mut adv, (out * i0).max(inn * i1), cell);
        keep_max(&mut com, ((out + g) * i0).max((inn + g) * i1), cell);
    }
    for j in 0..c.inv_cap_solid.len() {
        let v = c.gsum_solid[j] * c.inv_cap_solid[j];
        let cell = CellId::Solid(j);
        keep_max(&mut dif, v, cell);
        keep_max(&mut com, v, cell);
    }
    let (diffusion, diffusion_cell) = limit(dif);
    let (advection, advection_cell) = limit(adv);
    let (combined, combined_cell) = limit(com);
    StabilityLimits {
        diffusion,
        diffusion_cell,
        advection,
        advection_cell,
        combined,
        combined_cell,
    }
}
