//! Finite-volume heat transfer (spec §4, paper Eqs. 30–50): upwind advection and diffusion in the
//! pore fluid, conduction in and between grains, and fluid–solid exchange, on a plain
//! finite-volume graph ([`ThermalGraph`]) that the coupling fills from the pore network.
//!
//! - Conserved variable: the energy `E = C·(T − T_ref)` per cell, with the mass-weighted VP heat
//!   capacity `C = m_q c_p,q + m_p c_p,p` (spec §4) and `C = V ρ_s c_p,s` in the solid.
//! - Advection uses exactly the flow's per-channel, per-phase mass fluxes; the VP masses advance
//!   with them, so a uniform temperature stays uniform and energy is conserved to round-off.
//! - [`HeatSolver::step`]: explicit (Eqs. 39, 49) or backward-Euler conduction, with exact
//!   monotonicity limits ([`StabilityLimits`]) and automatic sub-cycling.
//! - [`FluxAverager`]: one heat step per k flow (DEM) steps with the time-averaged fluxes.
//! - Outputs: per-grain mean temperature ([`grain_mean_temperature`]) and per-cell powers
//!   ([`CellPowers`]); the [`EnergyLedger`] makes `E_now − E_0 − Σ inflow` checkable.
//!
//! See `docs/thermo.md` for the model choices and `docs/verification.md` for the validation.

pub mod averaging;
mod capacity;
mod coefficients;
pub mod error;
mod explicit;
pub mod fluxes;
pub mod geometry;
pub mod grain;
pub mod graph;
mod implicit;
mod implicit_advection;
pub mod limits;
pub mod options;
pub mod properties;
mod rates;
pub mod solver;
pub mod state;
pub mod synthetic;
pub mod valid;

pub use averaging::FluxAverager;
pub use error::{CellId, LimitKind, ThermoError};
pub use fluxes::{FluidFluxes, OwnedFluxes};
pub use grain::{grain_mean_temperature, grain_mean_temperature_into};
pub use graph::{
    CellSide, ChannelKind, Channels, DirichletFaces, ExchangeFaces, ReservoirLinks, SolidCells,
    SolidFaceKind, SolidFaces, ThermalGraph,
};
pub use limits::StabilityLimits;
pub use options::{HeatOptions, Scheme};
pub use properties::{
    ConstantProperties, FluidMaterial, LinearProperties, PropertyHooks, ROCK_CONDUCTIVITY,
    ROCK_RHO_CP,
};
pub use solver::{CellPowers, HeatSolver, StepReport};
pub use state::{EnergyLedger, ThermalState};
pub use valid::ValidGraph;
