//! Explicit stability limits, computed exactly from the step's coefficients.
//!
//! A VP's explicit update is `C¹θ¹ = (C⁰ − Δt(out + G))θ⁰ + Δt·Σ w_in θ_up + Δt·Σ G θ_nb` with
//! `C¹ = C⁰ + Δt(in − out)`: a convex combination of old temperatures (no overshoot, no
//! undershoot) iff `Δt ≤ C⁰/(out + G)`. Sub-steps of one heat step see `C` change linearly from
//! `C⁰` to `C_end`, so the condition at the last sub-step is `Δt_s ≤ C_end/(in + G)`; the limit is
//! the minimum of both over all cells. Solid cells: `Δt ≤ C/Σ G`.

use serde::{Deserialize, Serialize};

use crate::error::{CellId, LimitKind};

/// The three explicit limits \[s\] and the cells that set them (`None`: no constraint, limit ∞).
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

/// The largest inverse limit `rate/C` offered so far and its cell, tracked as the fraction
/// `(rate, C)` so that comparing costs two multiplications instead of a division per cell
/// (`r₁/C₁ > r₀/C₀ ⇔ r₁·C₀ > r₀·C₁` for `r, C ≥ 0`). Edge cases keep the semantics of the
/// division: `C = 0` with `r > 0` is an infinite inverse limit (limit 0), and `r = C = 0` (a cell
/// with neither capacity nor rates, `0/0`) is never selected. The first cell wins ties, so the
/// reported cell is deterministic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct InverseMax {
    rate: f64,
    cap: f64,
    cell: Option<CellId>,
}

impl Default for InverseMax {
    fn default() -> Self {
        // Inverse limit 0: no constraint (limit ∞).
        Self {
            rate: 0.0,
            cap: 1.0,
            cell: None,
        }
    }
}

impl InverseMax {
    /// Whether offering `rate/cap` would replace the maximum (the exact test of
    /// [`InverseMax::offer`], for screens that must agree with it bit for bit).
    #[inline]
    pub fn beaten_by(&self, rate: f64, cap: f64) -> bool {
        rate * self.cap > self.rate * cap
    }

    /// Offer the inverse limit `rate/cap` of `cell`.
    #[inline]
    pub fn offer(&mut self, rate: f64, cap: f64, cell: CellId) {
        if self.beaten_by(rate, cap) {
            *self = Self {
                rate,
                cap,
                cell: Some(cell),
            };
        }
    }

    /// Offer another maximum (taken over later cells: it wins only if strictly larger).
    #[inline]
    pub fn merge(&mut self, other: &Self) {
        if let Some(cell) = other.cell {
            self.offer(other.rate, other.cap, cell);
        }
    }

    /// The limit `C/rate` \[s\] and its cell (`∞` and `None` when nothing constrains).
    pub fn limit(&self) -> (f64, Option<CellId>) {
        (self.cap / self.rate, self.cell)
    }
}

/// Running maxima of the three inverse limits over the cells.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct LimitAccumulator {
    pub diffusion: InverseMax,
    pub advection: InverseMax,
    pub combined: InverseMax,
}

impl LimitAccumulator {
    /// A VP with capacity `c0` at the step start and `c1` at its end, heat-capacity rates `out`
    /// leaving and `inn` entering, and conductance sum `g`.
    #[inline]
    pub fn offer_fluid(&mut self, c0: f64, c1: f64, out: f64, inn: f64, g: f64, i: usize) {
        let cell = CellId::Fluid(i);
        // max(g/C⁰, g/C¹) = g/min(C⁰, C¹) (also for C = 0: an infinite inverse limit).
        self.diffusion.offer(g, c0.min(c1), cell);
        self.advection.offer(out, c0, cell);
        self.advection.offer(inn, c1, cell);
        self.combined.offer(out + g, c0, cell);
        self.combined.offer(inn + g, c1, cell);
    }

    /// A cheap screen for [`LimitAccumulator::offer_fluid`]: false only if that offer, for any
    /// `c0, c1 ≥ cmin` and `out, inn ≤ m`, would change no maximum. Sound because the offers'
    /// comparisons `r·cap_max > rate_max·C` are monotone in `r` and `C` when the maxima's rates
    /// and capacities are ≥ 0 (see [`LimitAccumulator::screenable`]): rounding is monotone,
    /// so `m·cap_max ≥ out·cap_max` and `rate_max·cmin ≤ rate_max·c0` hold in floating point.
    #[inline]
    pub fn may_be_beaten(&self, cmin: f64, m: f64, g: f64) -> bool {
        self.diffusion.beaten_by(g, cmin)
            | self.advection.beaten_by(m, cmin)
            | self.combined.beaten_by(m + g, cmin)
    }

    /// Whether every maximum has a rate and a capacity ≥ 0, which
    /// [`LimitAccumulator::may_be_beaten`] needs (a VP whose mass went below zero by round-off
    /// can offer a negative capacity).
    #[inline]
    pub fn screenable(&self) -> bool {
        [self.diffusion, self.advection, self.combined]
            .iter()
            .all(|m| m.rate >= 0.0 && m.cap >= 0.0)
    }

    /// The limits.
    pub fn finish(&self) -> StabilityLimits {
        let (diffusion, diffusion_cell) = self.diffusion.limit();
        let (advection, advection_cell) = self.advection.limit();
        let (combined, combined_cell) = self.combined.limit();
        StabilityLimits {
            diffusion,
            diffusion_cell,
            advection,
            advection_cell,
            combined,
            combined_cell,
        }
    }
}

/// Solid cells' part of the limits (`Δt ≤ C/ΣG`, conduction only): it depends on the cached
/// conductances alone, so the solver keeps it while they are valid.
pub(crate) fn solid_part(cap_solid: &[f64], gsum_solid: &[f64]) -> InverseMax {
    let mut m = InverseMax::default();
    for (j, (&c, &g)) in cap_solid.iter().zip(gsum_solid).enumerate() {
        m.offer(g, c, CellId::Solid(j));
    }
    m
}
