//! Time-averaging of the flow's fluxes over several flow (DEM) steps, so that heat can step once
//! per `k` mechanical steps: the heat limit of a specimen (~6e-3 s for the reference graph) is
//! orders of magnitude above the DEM step (1e-8 s), and a heat step costs the same whatever its
//! length as long as it needs no sub-cycling.
//!
//! The average of the mass fluxes is weighted by the flow step lengths, `Σ ṁ·Δt / Σ Δt`, so that
//! `m + (Σ Δt)·ṁ_avg` reproduces the flow's masses (up to summation order); the liquid fraction
//! (for `λ_eff`, Eq. 34) is averaged the same way.

use crate::error::ThermoError;
use crate::fluxes::{FluidFluxes, OwnedFluxes};
use crate::graph::ThermalGraph;

/// Accumulates `ṁ·Δt` (and `α_q·Δt`) over flow steps; [`FluxAverager::average_into`] gives the
/// fluxes to hand to one heat step of length [`FluxAverager::time`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FluxAverager {
    sum: OwnedFluxes,
    time: f64,
}

impl FluxAverager {
    /// An empty accumulator sized for `graph`.
    pub fn new(graph: &ThermalGraph) -> Self {
        let mut sum = OwnedFluxes::stagnant(graph, 0.0);
        sum.liquid_fraction.fill(0.0);
        Self { sum, time: 0.0 }
    }

    /// Add the fluxes of one flow step of length `dt` \[s\] (checked like a heat step's fluxes).
    pub fn add(
        &mut self,
        graph: &ThermalGraph,
        fluxes: &FluidFluxes<'_>,
        dt: f64,
    ) -> Result<(), ThermoError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ThermoError::InvalidTimeStep { dt });
        }
        fluxes.validate(graph)?;
        for (field, got, expected) in [
            (
                "FluxAverager channels",
                self.sum.channel_liquid.len(),
                graph.n_channels(),
            ),
            (
                "FluxAverager VPs",
                self.sum.liquid_fraction.len(),
                graph.n_fluid,
            ),
            (
                "FluxAverager reservoirs",
                self.sum.reservoir_liquid.len(),
                graph.reservoirs.vp.len(),
            ),
        ] {
            // An averager built for another graph (e.g. before a remesh).
            if got != expected {
                return Err(ThermoError::LengthMismatch {
                    field,
                    expected,
                    got,
                });
            }
        }
        let s = &mut self.sum;
        for (acc, src) in [
            (&mut s.liquid_fraction, fluxes.liquid_fraction),
            (&mut s.channel_liquid, fluxes.channel_liquid),
            (&mut s.channel_gas, fluxes.channel_gas),
            (&mut s.reservoir_liquid, fluxes.reservoir_liquid),
            (&mut s.reservoir_gas, fluxes.reservoir_gas),
        ] {
            for (a, x) in acc.iter_mut().zip(src) {
                *a += x * dt;
            }
        }
        self.time += dt;
        Ok(())
    }

    /// Total time accumulated \[s\]: the length of the heat step the average is for.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Write the time-averaged fluxes into `out` (resized); an error if nothing was added.
    pub fn average_into(&self, out: &mut OwnedFluxes) -> Result<(), ThermoError> {
        if self.time <= 0.0 {
            return Err(ThermoError::InvalidTimeStep { dt: self.time });
        }
        let inv = 1.0 / self.time;
        let s = &self.sum;
        for (dst, src) in [
            (&mut out.liquid_fraction, &s.liquid_fraction),
            (&mut out.channel_liquid, &s.channel_liquid),
            (&mut out.channel_gas, &s.channel_gas),
            (&mut out.reservoir_liquid, &s.reservoir_liquid),
            (&mut out.reservoir_gas, &s.reservoir_gas),
        ] {
            dst.clear();
            dst.extend(src.iter().map(|x| x * inv));
        }
        // Round-off of Σα·Δt/ΣΔt can leave a fraction a few ulps outside [0, 1].
        out.liquid_fraction
            .iter_mut()
            .for_each(|a| *a = a.clamp(0.0, 1.0));
        Ok(())
    }

    /// Start a new interval.
    pub fn clear(&mut self) {
        let s = &mut self.sum;
        for v in [
            &mut s.liquid_fraction,
            &mut s.channel_liquid,
            &mut s.channel_gas,
            &mut s.reservoir_liquid,
            &mut s.reservoir_gas,
        ] {
            v.fill(0.0);
        }
        self.time = 0.0;
    }
}
