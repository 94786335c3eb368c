//! Errors of the heat crate: every message names the field, the index and the value.

use thiserror::Error;

/// Which explicit stability limit a step exceeded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum LimitKind {
    /// Conduction only: `C_i / Σ G_f` (the scheme runs implicit conduction, explicit advection).
    Diffusion,
    /// Upwind advection only: `C_i / Σ_out ṁ c_p`.
    Advection,
    /// Explicit advection and conduction together: `C_i / (Σ_out ṁ c_p + Σ G_f)`.
    Combined,
}

impl std::fmt::Display for LimitKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LimitKind::Diffusion => "diffusion",
            LimitKind::Advection => "advection",
            LimitKind::Combined => "advection+diffusion",
        })
    }
}

/// A cell of the thermal graph: a virtual pore (fluid) or a solid cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum CellId {
    /// Virtual pore index.
    Fluid(usize),
    /// Solid cell index.
    Solid(usize),
}

impl std::fmt::Display for CellId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CellId::Fluid(i) => write!(f, "fluid cell (VP) {i}"),
            CellId::Solid(i) => write!(f, "solid cell {i}"),
        }
    }
}

/// Everything that can go wrong in the heat crate.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ThermoError {
    /// An array does not have the length the graph implies.
    #[error("`{field}` has length {got}, expected {expected}")]
    LengthMismatch {
        /// Field name.
        field: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A cell index in a face or link list is out of range.
    #[error("`{field}[{index}]` = {value} is out of range (must be < {bound})")]
    IndexOutOfRange {
        /// Field name.
        field: &'static str,
        /// Position in the list.
        index: usize,
        /// The offending cell index.
        value: usize,
        /// Number of cells it must be below.
        bound: usize,
    },
    /// A value is non-finite or outside its physical range.
    #[error("`{field}[{index}]` = {value} is invalid: {reason}")]
    InvalidValue {
        /// Field name.
        field: &'static str,
        /// Position in the array (0 for scalars).
        index: usize,
        /// The offending value.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// A structural inconsistency (a face that joins a cell to itself, a contact inside a grain).
    #[error("`{field}[{index}]`: {reason}")]
    Topology {
        /// Field name.
        field: &'static str,
        /// Position in the list.
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// A grain owns no solid cell, so its mean temperature is undefined.
    #[error(
        "grain {grain} owns no solid cell (`solid.grain` never names it; n_grains = {n_grains})"
    )]
    EmptyGrain {
        /// Grain index.
        grain: usize,
        /// Number of grains in the graph.
        n_grains: usize,
    },
    /// The time step is not a positive finite number.
    #[error("time step dt = {dt} s is invalid: must be finite and > 0")]
    InvalidTimeStep {
        /// The step \[s\].
        dt: f64,
    },
    /// An explicit step above its stability limit with sub-cycling switched off.
    #[error(
        "dt = {dt:e} s exceeds the explicit {kind} stability limit {limit:e} s \
         (× safety {safety}) set by {cell}; enable sub-cycling or use a smaller step"
    )]
    StepAboveLimit {
        /// Requested step \[s\].
        dt: f64,
        /// The exact monotonicity limit \[s\].
        limit: f64,
        /// Safety factor applied to the limit.
        safety: f64,
        /// Which limit.
        kind: LimitKind,
        /// The cell that sets it.
        cell: CellId,
    },
    /// Sub-cycling would need more sub-steps than allowed.
    #[error(
        "dt = {dt:e} s needs {needed} sub-steps of the {kind} limit {limit:e} s, more than \
         `max_substeps` = {max}"
    )]
    TooManySubsteps {
        /// Requested step \[s\].
        dt: f64,
        /// Sub-steps needed.
        needed: f64,
        /// Allowed maximum.
        max: usize,
        /// Which limit.
        kind: LimitKind,
        /// The limit \[s\].
        limit: f64,
    },
    /// The mass fluxes would drive a phase mass of a VP negative: they are not the fluxes of a
    /// positivity-preserving flow step over this `dt`.
    #[error(
        "VP {vp}: {phase} mass would become {mass:e} kg (from {mass_before:e} kg) over dt = {dt:e} s; \
         the mass fluxes are inconsistent with the VP masses"
    )]
    NegativeMass {
        /// VP index.
        vp: usize,
        /// "liquid" or "gas".
        phase: &'static str,
        /// Mass at the end of the step \[kg\].
        mass: f64,
        /// Mass at the start \[kg\].
        mass_before: f64,
        /// Step \[s\].
        dt: f64,
    },
    /// A cell has no heat capacity but energy or a temperature to carry.
    #[error("{cell}: heat capacity {capacity:e} J/K is not positive")]
    NonPositiveHeatCapacity {
        /// The cell.
        cell: CellId,
        /// Its heat capacity [J/K].
        capacity: f64,
    },
    /// The implicit conduction solve did not converge.
    #[error(
        "implicit conduction: CG did not converge in {iterations} iterations \
         (temperature residual {residual:e} K, `cg_tolerance` {tolerance:e} K)"
    )]
    SolverNotConverged {
        /// Iterations done.
        iterations: usize,
        /// Temperature residual reached \[K\].
        residual: f64,
        /// Requested tolerance \[K\].
        tolerance: f64,
    },
    /// The temperature of a cell could not be recovered from its energy with the property hooks.
    #[error(
        "{cell}: temperature from energy {energy:e} J did not converge (last T = {temperature} K)"
    )]
    TemperatureInversion {
        /// The cell.
        cell: CellId,
        /// Its energy \[J\].
        energy: f64,
        /// Last iterate \[K\].
        temperature: f64,
    },
    /// The step produced a non-finite temperature (bad fluxes or properties).
    #[error("{cell}: temperature became {value} K")]
    NonFinite {
        /// The cell.
        cell: CellId,
        /// The value.
        value: f64,
    },
    /// An option is outside its range.
    #[error("option `{field}` = {value} is invalid: {reason}")]
    InvalidOption {
        /// Option name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
}
