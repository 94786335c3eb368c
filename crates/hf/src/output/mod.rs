//! Output and checkpoint layer, independent of the physics: the simulation fills [`Frame`]s
//! (named groups of named arrays) and [`DiagnosticsRow`]s from its state; [`H5Writer`] stores
//! them in `out.h5` with an XDMF file beside it for ParaView; [`write_checkpoint`] /
//! [`read_checkpoint`] save and restore the full state atomically and bit-for-bit; [`info`]
//! summarises a file for `porefrac info`. The HDF5 layout is documented in `docs/output.md`.

mod atomic;
mod checkpoint;
mod error;
mod frame;
mod h5io;
mod h5writer;
mod info;
mod reader;
mod xdmf;

pub use atomic::tmp_path;
pub use checkpoint::{
    checkpoint_path_for, read_checkpoint, write_checkpoint, Checkpoint, CHECKPOINT_FORMAT,
    CHECKPOINT_FORMAT_VERSION,
};
pub use error::{OutputError, Result};
pub use frame::{Array, ArrayData, DiagnosticsRow, Dtype, Element, Frame, Group, Topology};
pub use h5writer::{H5Writer, RunMeta};
pub use info::{info, FileInfo};
pub use reader::{
    frame_path, frame_summaries, read_diagnostics, read_frame, FieldSummary, FrameSummary,
    GroupSummary, OUTPUT_FORMAT, OUTPUT_FORMAT_VERSION,
};
pub use xdmf::{write_xdmf, xdmf_document, xdmf_path_for};
