//! Errors of the DEM crate. Every message names the offending field and its value.

use thiserror::Error;

/// Everything that can go wrong when building, preparing, running or loading a DEM specimen.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DemError {
    /// A quantity that must be strictly positive (and finite) is not.
    #[error("{field} must be positive and finite, got {value}")]
    NotPositive {
        /// Name of the field, e.g. `d_min` or `material.contact_modulus`.
        field: String,
        /// The value given.
        value: f64,
    },
    /// A quantity that must be finite is not (NaN or infinite).
    #[error("{field} must be finite, got {value}")]
    NotFinite {
        /// Name of the field, e.g. `x[3]`.
        field: String,
        /// The value given.
        value: f64,
    },
    /// A quantity that must be non-negative (and finite) is not.
    #[error("{field} must be non-negative and finite, got {value}")]
    Negative {
        /// Name of the field.
        field: String,
        /// The value given.
        value: f64,
    },
    /// A fraction outside its admissible interval.
    #[error("{field} must lie in {range}, got {value}{hint}")]
    OutOfRange {
        /// Name of the field.
        field: String,
        /// The value given.
        value: f64,
        /// The admissible interval, e.g. `(0, 1)`.
        range: String,
        /// An extra hint (e.g. "; did you mean 0.05?"), possibly empty.
        hint: String,
    },
    /// `d_min > d_max`.
    #[error("d_min ({d_min} m) must not exceed d_max ({d_max} m)")]
    DiameterOrder {
        /// Smallest diameter given \[m\].
        d_min: f64,
        /// Largest diameter given \[m\].
        d_max: f64,
    },
    /// The specimen box cannot hold even one grain.
    #[error("box {width} m × {height} m is too small for one grain of diameter {d_max} m")]
    BoxTooSmall {
        /// Box width \[m\].
        width: f64,
        /// Box height \[m\].
        height: f64,
        /// Largest grain diameter \[m\].
        d_max: f64,
    },
    /// Arrays that must have one entry per particle have the wrong length.
    #[error("{field} has {got} entries, expected {expected} (one per particle)")]
    LengthMismatch {
        /// Name of the array.
        field: String,
        /// Its length.
        got: usize,
        /// The number of particles.
        expected: usize,
    },
    /// A particle or bond index that does not exist.
    #[error("{field} = {value} is out of range (there are {count} particles)")]
    IndexOutOfRange {
        /// Name of the field.
        field: String,
        /// The index given.
        value: usize,
        /// Number of particles.
        count: usize,
    },
    /// A bond between a particle and itself, or a duplicated bond.
    #[error("invalid bond {i}-{j}: {reason}")]
    InvalidBond {
        /// First particle.
        i: usize,
        /// Second particle.
        j: usize,
        /// What is wrong.
        reason: String,
    },
    /// A malformed line in a packing CSV file.
    #[error("packing CSV line {line}: {reason}: {content:?}")]
    Csv {
        /// 1-based line number.
        line: usize,
        /// The line as read.
        content: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An I/O error while reading or writing a packing file.
    #[error("packing file {path}: {message}")]
    Io {
        /// The path.
        path: String,
        /// The operating-system message.
        message: String,
    },
    /// Two walls bound the specimen inconsistently (e.g. left wall right of the right wall).
    #[error("walls: {0}")]
    Walls(String),
    /// An iterative procedure (compaction, confinement) did not converge.
    #[error("{stage} did not converge within {steps} steps: {detail}")]
    NotConverged {
        /// Which stage.
        stage: String,
        /// Steps taken.
        steps: u64,
        /// State at the end.
        detail: String,
    },
    /// A state that has become non-finite (blow-up), e.g. from a time step above the limit.
    #[error("non-finite state at particle {particle} after step {step} (time step {dt} s; critical {dt_crit} s)")]
    NonFinite {
        /// Particle index.
        particle: usize,
        /// Step counter.
        step: u64,
        /// Time step in use \[s\].
        dt: f64,
        /// Critical time step \[s\].
        dt_crit: f64,
    },
}

/// Checks `value > 0` and finite.
pub(crate) fn positive(field: &str, value: f64) -> Result<(), DemError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(DemError::NotPositive {
            field: field.to_string(),
            value,
        })
    }
}

/// Checks `value >= 0` and finite.
pub(crate) fn non_negative(field: &str, value: f64) -> Result<(), DemError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(DemError::Negative {
            field: field.to_string(),
            value,
        })
    }
}

/// Checks a fraction in the open interval (0, 1); a value in (1, 100) is likely a percentage.
pub(crate) fn open_fraction(field: &str, value: f64) -> Result<(), DemError> {
    if value.is_finite() && value > 0.0 && value < 1.0 {
        return Ok(());
    }
    let hint = if (1.0..100.0).contains(&value) {
        format!("; did you mean {}?", value / 100.0)
    } else {
        String::new()
    };
    Err(DemError::OutOfRange {
        field: field.to_string(),
        value,
        range: "(0, 1)".to_string(),
        hint,
    })
}

/// Checks a fraction in the half-open interval [0, 1).
pub(crate) fn unit_fraction(field: &str, value: f64) -> Result<(), DemError> {
    if value.is_finite() && (0.0..1.0).contains(&value) {
        Ok(())
    } else {
        Err(DemError::OutOfRange {
            field: field.to_string(),
            value,
            range: "[0, 1)".to_string(),
            hint: String::new(),
        })
    }
}

/// Checks that `value` is finite.
pub(crate) fn finite(field: &str, value: f64) -> Result<(), DemError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(DemError::NotFinite {
            field: field.to_string(),
            value,
        })
    }
}
