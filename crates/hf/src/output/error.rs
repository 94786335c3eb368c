//! Errors of the output and checkpoint layer. Every variant names the file and, where one is
//! involved, the group, field or column, so a user can act on the message alone.

use std::path::PathBuf;

/// What went wrong while building, writing or reading output frames, time series or checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The directory an output file should go to does not exist or cannot be written.
    #[error("output path {path}: {reason}")]
    NotWritable {
        /// The file that was to be created.
        path: PathBuf,
        /// Why it cannot be created (missing or read-only directory, …).
        reason: String,
    },
    /// An operating-system I/O call failed.
    #[error("{op} {path}: {source}")]
    Io {
        /// What was being done ("rename", "fsync", …).
        op: &'static str,
        /// The file or directory involved.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The HDF5 library reported an error.
    #[error("HDF5 error in {path} at {object}: {source}")]
    Hdf5 {
        /// The HDF5 file.
        path: PathBuf,
        /// The HDF5 object path (or a description of the operation).
        object: String,
        /// The library's message.
        source: hdf5::Error,
    },
    /// A group, field, diagnostic, scalar or blob name that cannot be stored.
    #[error("invalid {what} name {name:?}: {reason}")]
    InvalidName {
        /// Which kind of name ("group", "field", "diagnostic", …).
        what: &'static str,
        /// The offending name.
        name: String,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A name was given twice where names must be unique.
    #[error("duplicate {what} {name:?}")]
    Duplicate {
        /// Which kind of name.
        what: &'static str,
        /// The repeated name.
        name: String,
    },
    /// A 2-D array whose flat length is not a multiple of its column count.
    #[error("field {field:?}: {len} values cannot form rows of {cols} columns")]
    BadShape {
        /// The field, or `(unnamed)` for an array not yet added to a group.
        field: String,
        /// Number of values supplied.
        len: usize,
        /// Requested number of columns.
        cols: usize,
    },
    /// A field whose row count differs from the other fields of its group.
    #[error("group {group:?}: field {field:?} has {rows} rows, the group has {expected}")]
    InconsistentRows {
        /// The group.
        group: String,
        /// The field that does not fit.
        field: String,
        /// Its row count.
        rows: usize,
        /// The group's row count (set by its first field).
        expected: usize,
    },
    /// A group's topology (points, lines, triangles) refers to something missing or malformed.
    #[error("group {group:?}: topology: {reason}")]
    Topology {
        /// The group.
        group: String,
        /// What is wrong.
        reason: String,
    },
    /// A frame whose time or step is not finite, negative, or goes back in time.
    #[error("frame at step {step}, time {time_s} s: {reason}")]
    FrameOrder {
        /// The frame's step.
        step: u64,
        /// The frame's time (s).
        time_s: f64,
        /// What is wrong.
        reason: String,
    },
    /// A diagnostics row whose columns differ from those fixed by the first row.
    #[error("diagnostics row at step {step}: {reason}")]
    Diagnostics {
        /// The row's step.
        step: u64,
        /// Which columns are missing or unexpected.
        reason: String,
    },
    /// The file is not a porefrac file of the expected kind.
    #[error("{path} is not a porefrac {kind} file: {reason}")]
    Format {
        /// The file.
        path: PathBuf,
        /// "output" or "checkpoint".
        kind: &'static str,
        /// What is missing or wrong.
        reason: String,
    },
    /// The file was written by an incompatible format version.
    #[error(
        "{path}: {kind} format version {found} (written by porefrac {written_by}) is not \
         supported; this porefrac {ours} reads version {expected}"
    )]
    Version {
        /// The file.
        path: PathBuf,
        /// "output" or "checkpoint".
        kind: &'static str,
        /// The version found in the file.
        found: u32,
        /// The version this build reads and writes.
        expected: u32,
        /// The porefrac version recorded in the file.
        written_by: String,
        /// This build's porefrac version.
        ours: &'static str,
    },
    /// A requested frame, field or entry does not exist.
    #[error("{path}: no {what} {name:?}")]
    Missing {
        /// The file.
        path: PathBuf,
        /// What was looked for ("frame", "field", …).
        what: &'static str,
        /// Its name or index.
        name: String,
    },
}

/// Shorthand for results of this module.
pub type Result<T> = std::result::Result<T, OutputError>;

/// Wraps an HDF5 error with the file and object it concerns.
pub(crate) fn h5err(
    path: &std::path::Path,
    object: impl Into<String>,
) -> impl FnOnce(hdf5::Error) -> OutputError {
    let path = path.to_path_buf();
    let object = object.into();
    move |source| OutputError::Hdf5 {
        path,
        object,
        source,
    }
}

/// Wraps an I/O error with the operation and path it concerns.
pub(crate) fn ioerr(
    op: &'static str,
    path: &std::path::Path,
) -> impl FnOnce(std::io::Error) -> OutputError {
    let path = path.to_path_buf();
    move |source| OutputError::Io { op, path, source }
}
