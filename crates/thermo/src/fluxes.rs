//! What the flow step hands the heat step: the per-channel, per-phase mass fluxes it used and the
//! VP liquid volume fractions.

use crate::error::ThermoError;
use crate::graph::ThermalGraph;

/// Borrowed flow data for one heat step. Mass fluxes \[kg/s\] are the flow's fluxes averaged over
/// the heat step (Σ over flow sub-steps of `ṁ·Δt_flow`, divided by the heat `dt`), so that
/// `m_end = m_start + dt·Σ ṁ` reproduces the flow's masses.
#[derive(Debug, Clone, Copy)]
pub struct FluidFluxes<'a> {
    /// Liquid volume fraction `α_q` per VP [-] (for `λ_eff`, Eq. 34).
    pub liquid_fraction: &'a [f64],
    /// Liquid mass flux per channel \[kg/s\], positive from `channels.a` to `channels.b`.
    pub channel_liquid: &'a [f64],
    /// Gas mass flux per channel \[kg/s\], same sign convention.
    pub channel_gas: &'a [f64],
    /// Liquid mass flux per reservoir link \[kg/s\], positive into the VP.
    pub reservoir_liquid: &'a [f64],
    /// Gas mass flux per reservoir link \[kg/s\], positive into the VP.
    pub reservoir_gas: &'a [f64],
}

/// Owned flow data (tests, benchmarks, or a coupling that keeps its own buffers).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OwnedFluxes {
    /// See [`FluidFluxes::liquid_fraction`].
    pub liquid_fraction: Vec<f64>,
    /// See [`FluidFluxes::channel_liquid`].
    pub channel_liquid: Vec<f64>,
    /// See [`FluidFluxes::channel_gas`].
    pub channel_gas: Vec<f64>,
    /// See [`FluidFluxes::reservoir_liquid`].
    pub reservoir_liquid: Vec<f64>,
    /// See [`FluidFluxes::reservoir_gas`].
    pub reservoir_gas: Vec<f64>,
}

impl OwnedFluxes {
    /// No flow, VPs with liquid fraction `alpha` everywhere (pure conduction).
    pub fn stagnant(graph: &ThermalGraph, alpha: f64) -> Self {
        Self {
            liquid_fraction: vec![alpha; graph.n_fluid],
            channel_liquid: vec![0.0; graph.n_channels()],
            channel_gas: vec![0.0; graph.n_channels()],
            reservoir_liquid: vec![0.0; graph.reservoirs.vp.len()],
            reservoir_gas: vec![0.0; graph.reservoirs.vp.len()],
        }
    }

    /// Borrow as [`FluidFluxes`].
    pub fn view(&self) -> FluidFluxes<'_> {
        FluidFluxes {
            liquid_fraction: &self.liquid_fraction,
            channel_liquid: &self.channel_liquid,
            channel_gas: &self.channel_gas,
            reservoir_liquid: &self.reservoir_liquid,
            reservoir_gas: &self.reservoir_gas,
        }
    }
}

fn check_finite(field: &'static str, v: &[f64]) -> Result<(), ThermoError> {
    // Branch-free fold first (vectorises; a sum would be a serial chain of dependent adds).
    if v.iter().fold(true, |ok, x| ok & x.is_finite()) {
        return Ok(());
    }
    let index = v.iter().position(|x| !x.is_finite()).unwrap_or(0);
    Err(ThermoError::InvalidValue {
        field,
        index,
        value: v[index],
        reason: "must be finite",
    })
}

impl FluidFluxes<'_> {
    /// Lengths against the graph, finiteness, `0 ≤ α_q ≤ 1`.
    pub fn validate(&self, graph: &ThermalGraph) -> Result<(), ThermoError> {
        self.validate_lengths(graph)?;
        self.validate_liquid_fraction()?;
        check_finite("fluxes.channel_liquid", self.channel_liquid)?;
        check_finite("fluxes.channel_gas", self.channel_gas)?;
        self.validate_reservoir_fluxes()
    }

    /// Array lengths against the graph.
    pub(crate) fn validate_lengths(&self, graph: &ThermalGraph) -> Result<(), ThermoError> {
        let check = |field, got: usize, expected| {
            if got == expected {
                Ok(())
            } else {
                Err(ThermoError::LengthMismatch {
                    field,
                    expected,
                    got,
                })
            }
        };
        check(
            "fluxes.liquid_fraction",
            self.liquid_fraction.len(),
            graph.n_fluid,
        )?;
        check(
            "fluxes.channel_liquid",
            self.channel_liquid.len(),
            graph.n_channels(),
        )?;
        check(
            "fluxes.channel_gas",
            self.channel_gas.len(),
            graph.n_channels(),
        )?;
        let nr = graph.reservoirs.vp.len();
        check("fluxes.reservoir_liquid", self.reservoir_liquid.len(), nr)?;
        check("fluxes.reservoir_gas", self.reservoir_gas.len(), nr)
    }

    /// `0 ≤ α_q ≤ 1` (which also excludes NaN and ±∞).
    pub(crate) fn validate_liquid_fraction(&self) -> Result<(), ThermoError> {
        let a = self.liquid_fraction;
        if a.iter().fold(true, |ok, &x| ok & (0.0..=1.0).contains(&x)) {
            return Ok(());
        }
        check_finite("fluxes.liquid_fraction", a)?;
        let index = a.iter().position(|x| !(0.0..=1.0).contains(x));
        let index = index.unwrap_or(0);
        Err(ThermoError::InvalidValue {
            field: "fluxes.liquid_fraction",
            index,
            value: a[index],
            reason: "must be in [0, 1]",
        })
    }

    /// Finite reservoir fluxes (a few links: checked every step).
    pub(crate) fn validate_reservoir_fluxes(&self) -> Result<(), ThermoError> {
        check_finite("fluxes.reservoir_liquid", self.reservoir_liquid)?;
        check_finite("fluxes.reservoir_gas", self.reservoir_gas)
    }
}
