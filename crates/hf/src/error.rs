//! The one error type of the coupling crate: every bad input names its field and value.

use std::path::PathBuf;

/// Everything that can go wrong between reading a scene and finishing a run.
///
/// Messages name the offending field by its full TOML path (`specimen.porosity`) and quote the
/// value, so a user can fix the scene without reading code.
#[derive(Debug, thiserror::Error)]
pub enum HfError {
    /// The scene file could not be read.
    #[error("cannot read scene file {}: {source}", path.display())]
    SceneRead {
        /// Path of the scene file.
        path: PathBuf,
        /// Underlying I/O error.
        source: std::io::Error,
    },
    /// The TOML is malformed, has an unknown key, a missing key or a value of the wrong type.
    #[error("{origin}: {field}: {message}{}", line.map(|l| format!(" (line {l})")).unwrap_or_default())]
    SceneSyntax {
        /// Where the scene came from (file path or `<embedded reference>`).
        origin: String,
        /// Full TOML path of the offending key (`specimen.foo`), or `.` for the document.
        field: String,
        /// What the parser said.
        message: String,
        /// 1-based line of the offending key when known.
        line: Option<usize>,
    },
    /// A value parsed but is physically or logically invalid.
    #[error("{field} = {value}: {reason}")]
    InvalidValue {
        /// Full TOML path of the field (`specimen.d_min`).
        field: String,
        /// The value as written (formatted).
        value: String,
        /// Why it is rejected and, where possible, what to write instead.
        reason: String,
    },
    /// The packing file named by `specimen.packing` does not exist or cannot be read.
    #[error("specimen.packing = \"{}\": cannot read packing file {}: {source}", given, resolved.display())]
    PackingRead {
        /// The value as written in the scene.
        given: String,
        /// The path after resolving it against the scene's directory.
        resolved: PathBuf,
        /// Underlying I/O error.
        source: std::io::Error,
    },
    /// A line of a packing CSV file is malformed.
    #[error("{}: line {line}: {message}: \"{content}\"", path.display())]
    PackingFormat {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The offending line as written.
        content: String,
        /// What is wrong with it.
        message: String,
    },
    /// An output file or directory could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The path that failed.
        path: PathBuf,
        /// Underlying I/O error.
        source: std::io::Error,
    },
    /// The mechanics crate refused an input or failed during a run.
    #[error("mechanics: {0}")]
    Dem(#[from] dem::DemError),
    /// The pore-mesh crate refused an input or failed to build or move the mesh.
    #[error("pore mesh: {0}")]
    Mesh(#[from] porenet::MeshError),
    /// The flow crate refused an input or failed during a step.
    #[error("flow: {0}")]
    Flow(#[from] flow::FlowError),
    /// Writing the HDF5 output failed.
    #[error("output: {0}")]
    Output(#[from] crate::output::OutputError),
    /// A checkpoint file could not be read.
    #[error("cannot read checkpoint {}: {source}", path.display())]
    CheckpointRead {
        /// The checkpoint file.
        path: PathBuf,
        /// Underlying I/O error.
        source: std::io::Error,
    },
    /// The file does not start with the checkpoint magic bytes.
    #[error("{} is not a porefrac checkpoint (wrong magic bytes)", path.display())]
    NotACheckpoint {
        /// The file.
        path: PathBuf,
    },
    /// The checkpoint was written with another file format or porefrac version.
    #[error(
        "checkpoint {}: format version {format} written by porefrac {written_by}; this is \
         porefrac {} reading format version {}",
        path.display(),
        crate::VERSION,
        crate::checkpoint::CHECKPOINT_VERSION
    )]
    CheckpointVersion {
        /// The checkpoint file.
        path: PathBuf,
        /// Format version in the file.
        format: u32,
        /// porefrac version that wrote it.
        written_by: String,
    },
    /// The checkpoint is shorter than its header declares (an interrupted copy, a full disk).
    #[error(
        "checkpoint {} is truncated: {actual} bytes, the header needs {expected}",
        path.display()
    )]
    CheckpointTruncated {
        /// The checkpoint file.
        path: PathBuf,
        /// Bytes the header declares (or the header itself needs).
        expected: u64,
        /// Bytes in the file.
        actual: u64,
    },
    /// The checkpoint's payload fails its checksum or does not decode.
    #[error("checkpoint {} is corrupt: {reason}", path.display())]
    CheckpointCorrupt {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The state could not be encoded (e.g. a base directory that is not UTF-8).
    #[error("cannot encode checkpoint {}: {reason}", path.display())]
    CheckpointEncode {
        /// The checkpoint file.
        path: PathBuf,
        /// What the encoder said.
        reason: String,
    },
}

impl HfError {
    /// Shorthand for [`HfError::InvalidValue`].
    pub fn invalid(
        field: impl Into<String>,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Self {
        HfError::InvalidValue {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}
