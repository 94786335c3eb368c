//! Output and checkpoint layer, independent of the physics: the simulation fills [`Frame`]s
//! (named groups of named arrays) and [`DiagnosticsRow`]s from its state; [`H5Writer`] stores
//! them as `out.h5` (index), `out.frames/NNNNNN.h5` (one file per frame) and `out.xmf` (for
//! ParaView); [`write_checkpoint`] / [`read_checkpoint`] save and restore the full state
//! atomically and bit-for-bit; [`info()`] summarises an output for `porefrac info`. Every file
//! is written under a temporary name and renamed into place, so a killed run leaves readable
//! files only. The layout is documented in `docs/output.md`.

mod atomic;
mod checkpoint;
mod error;
mod frame;
mod h5io;
mod h5writer;
mod info;
mod layout;
mod reader;
mod xdmf;

pub(crate) use atomic::commit;
pub use atomic::{check_writable, tmp_path};
pub use checkpoint::{
    read_checkpoint, write_checkpoint, Checkpoint, CHECKPOINT_FORMAT, CHECKPOINT_FORMAT_VERSION,
};
pub use error::{OutputError, Result};
pub use frame::{Array, ArrayData, DiagnosticsRow, Dtype, Element, Frame, Group, Topology};
pub use h5writer::{H5Writer, RunMeta};
pub use info::{info, FileInfo};
pub use layout::{
    checkpoint_path_for, frame_file_for, frame_file_name, frames_dir_for, xdmf_path_for,
};
pub use reader::{
    frame_summaries, read_diagnostics, read_frame, FieldSummary, FrameSummary, GroupSummary,
    FRAME_FORMAT, OUTPUT_FORMAT, OUTPUT_FORMAT_VERSION,
};
pub use xdmf::{write_xdmf, xdmf_document};
