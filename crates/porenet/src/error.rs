//! Errors of the pore-network construction.

use thiserror::Error;

/// Why a mesh could not be built or a call was refused. Every variant names the offending
/// field, grain or contact and its value.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MeshError {
    /// The grain arrays do not all have the same length.
    #[error("grain arrays differ in length: x has {x}, y has {y}, radius has {radius}, theta has {theta}")]
    LengthMismatch {
        /// `x.len()`
        x: usize,
        /// `y.len()`
        y: usize,
        /// `radius.len()`
        radius: usize,
        /// `theta.len()`
        theta: usize,
    },
    /// A grain has a non-finite coordinate, radius or orientation.
    #[error("grain {grain}: field `{field}` is not finite ({value})")]
    NonFinite {
        /// Grain index.
        grain: usize,
        /// Field name.
        field: &'static str,
        /// Offending value.
        value: f64,
    },
    /// A grain radius is zero or negative.
    #[error("grain {grain}: radius must be > 0 m, got {value}")]
    BadRadius {
        /// Grain index.
        grain: usize,
        /// Offending value \[m\].
        value: f64,
    },
    /// A grain centre lies on or outside the box.
    #[error("grain {grain}: centre ({x}, {y}) m is not strictly inside the box")]
    CentreOutsideBox {
        /// Grain index.
        grain: usize,
        /// Centre x \[m\].
        x: f64,
        /// Centre y \[m\].
        y: f64,
    },
    /// The box walls are not finite or not ordered.
    #[error("walls: need finite x_min < x_max and y_min < y_max, got x {x_min}..{x_max}, y {y_min}..{y_max}")]
    BadWalls {
        /// Left wall position \[m\].
        x_min: f64,
        /// Right wall position \[m\].
        x_max: f64,
        /// Bottom wall position \[m\].
        y_min: f64,
        /// Top wall position \[m\].
        y_max: f64,
    },
    /// A grain lies inside another one, so the power bisector does not cut both discs and the
    /// pair has no contact line.
    #[error("grains {inner} and {outer}: grain {inner} lies inside grain {outer} (centre distance {distance} m, radii {r_inner} m and {r_outer} m)")]
    GrainInsideGrain {
        /// The enclosed grain.
        inner: usize,
        /// The enclosing grain.
        outer: usize,
        /// Centre distance \[m\].
        distance: f64,
        /// Radius of the enclosed grain \[m\].
        r_inner: f64,
        /// Radius of the enclosing grain \[m\].
        r_outer: f64,
    },
    /// A parameter is out of range.
    #[error("parameter `{field}` = {value} is invalid: {reason}")]
    BadParameter {
        /// Parameter name.
        field: &'static str,
        /// Offending value.
        value: f64,
        /// What is expected.
        reason: &'static str,
    },
    /// A field passed to the transfer has the wrong length.
    #[error("{what} field {index} has length {len}, expected {expected}")]
    FieldLength {
        /// "VP" or "solid".
        what: &'static str,
        /// Index of the field in the list.
        index: usize,
        /// Its length.
        len: usize,
        /// The number of cells.
        expected: usize,
    },
    /// The triangulation library refused the vertex set.
    #[error("triangulation failed: {0}")]
    Triangulation(String),
    /// A packing file could not be read or parsed.
    #[error("packing file {path}: {reason}")]
    PackingFile {
        /// File path.
        path: String,
        /// What went wrong (line number and content).
        reason: String,
    },
}
