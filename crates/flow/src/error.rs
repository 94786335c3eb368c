//! Errors of the flow crate: every message names the offending field or virtual pore and value.

use thiserror::Error;

/// Everything that can go wrong in the flow crate.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum FlowError {
    /// A parameter or input array entry is outside its physical range.
    #[error("invalid input: {field} = {value} ({reason})")]
    InvalidInput {
        /// Name of the field (e.g. `channel[3].aperture`).
        field: String,
        /// The offending value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// Array lengths disagree.
    #[error("length mismatch: {field} has {got} entries, expected {expected}")]
    LengthMismatch {
        /// Name of the array.
        field: &'static str,
        /// Its length.
        got: usize,
        /// The required length.
        expected: usize,
    },
    /// A channel or link refers to a virtual pore or reservoir that does not exist.
    #[error("{field} refers to index {index}, but only {count} exist")]
    BadIndex {
        /// Name of the field (e.g. `channel[3].vp_b`).
        field: String,
        /// The index given.
        index: usize,
        /// Number of valid entries.
        count: usize,
    },
    /// The phases of a virtual pore cannot fit in its volume below the Peng–Robinson covolume.
    #[error(
        "VP {vp} is overfilled: liquid {m_q:e} kg + gas {m_p:e} kg exceed the Peng-Robinson \
         covolume limit of V = {volume:e} m^3 at T = {temperature} K"
    )]
    Overfilled {
        /// Virtual pore index.
        vp: usize,
        /// Liquid mass \[kg\].
        m_q: f64,
        /// Gas mass \[kg\].
        m_p: f64,
        /// Volume \[m³\].
        volume: f64,
        /// Temperature \[K\].
        temperature: f64,
    },
    /// A state of a virtual pore that the model cannot represent.
    #[error("VP {vp}: {state} (m_q = {m_q:e} kg, m_p = {m_p:e} kg, V = {volume:e} m^3, T = {temperature} K)")]
    BadState {
        /// Virtual pore index.
        vp: usize,
        /// What is wrong.
        state: &'static str,
        /// Liquid mass \[kg\].
        m_q: f64,
        /// Gas mass \[kg\].
        m_p: f64,
        /// Volume \[m³\].
        volume: f64,
        /// Temperature \[K\].
        temperature: f64,
    },
    /// The equation of state has no root on the requested branch.
    #[error("no {branch} density root at P = {pressure} Pa, T = {temperature} K")]
    NoDensityRoot {
        /// `liquid` or `gas`.
        branch: &'static str,
        /// Pressure \[Pa\].
        pressure: f64,
        /// Temperature \[K\].
        temperature: f64,
    },
    /// An explicit step above the stability limit was asked for with sub-cycling switched off.
    #[error(
        "explicit flow step dt = {requested:e} s exceeds the stability limit {limit:e} s \
         (set by VP {vp}); enable sub-cycling or use the implicit scheme"
    )]
    StepAboveLimit {
        /// Requested step \[s\].
        requested: f64,
        /// Stability limit \[s\].
        limit: f64,
        /// The virtual pore that sets the limit.
        vp: usize,
    },
    /// Sub-cycling would need more sub-steps than allowed.
    #[error("explicit flow step dt = {requested:e} s needs more than max_substeps = {max_substeps} sub-steps (limit {limit:e} s)")]
    TooManySubsteps {
        /// Requested step \[s\].
        requested: f64,
        /// The allowed number of sub-steps.
        max_substeps: usize,
        /// The last stability limit \[s\].
        limit: f64,
    },
    /// The sparse linear solve failed (matrix not positive definite, usually a VP network
    /// component with neither storage nor a reservoir).
    #[error("sparse solve failed: {0}")]
    Solver(String),
    /// The implicit iteration did not reach EOS consistency.
    #[error("implicit step dt = {dt:e} s did not converge after {iterations} iterations (pressure residual {residual:e} Pa)")]
    NotConverged {
        /// Step \[s\].
        dt: f64,
        /// Iterations done.
        iterations: usize,
        /// Final max pressure residual \[Pa\].
        residual: f64,
    },
}

/// Checks that `value` is finite and strictly positive, naming `field` otherwise.
pub(crate) fn positive(field: &str, value: f64) -> Result<f64, FlowError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(FlowError::InvalidInput {
            field: field.to_string(),
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// Checks that `value` is finite and non-negative, naming `field` otherwise.
pub(crate) fn non_negative(field: &str, value: f64) -> Result<f64, FlowError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(FlowError::InvalidInput {
            field: field.to_string(),
            value,
            reason: "must be finite and >= 0",
        })
    }
}

/// [`positive`] with the field name built only on failure (validation loops over every VP or
/// channel must not format a string per entry).
#[inline]
pub(crate) fn positive_f(field: impl FnOnce() -> String, value: f64) -> Result<f64, FlowError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(FlowError::InvalidInput {
            field: field(),
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// [`non_negative`] with the field name built only on failure.
#[inline]
pub(crate) fn non_negative_f(field: impl FnOnce() -> String, value: f64) -> Result<f64, FlowError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(FlowError::InvalidInput {
            field: field(),
            value,
            reason: "must be finite and >= 0",
        })
    }
}
