//! Where the files of one run go, all beside the output file the user names (`out.h5`):
//!
//! | path | content | written |
//! |---|---|---|
//! | `out.h5` | index: run metadata, frame list (external links), diagnostics | atomically replaced after every frame / row |
//! | `out.frames/000042.h5` | one frame's groups and fields | once, atomically |
//! | `out.xmf` | XDMF for ParaView, pointing into the frame files | atomically replaced after every frame |
//! | `out.ckpt.h5` | the last checkpoint | atomically replaced |
//!
//! Every file is created as `name.tmp` and renamed into place, so a killed run never leaves a
//! half-written file under a final name (HDF5 1.10 has no journal: an HDF5 file modified in
//! place and killed mid-write can be left unreadable).

use std::path::{Path, PathBuf};

/// The directory holding the frame files of an output file (`out.h5` → `out.frames`).
pub fn frames_dir_for(h5: &Path) -> PathBuf {
    h5.with_extension("frames")
}

/// File name of frame `index` inside the frames directory (zero-padded so names sort in
/// order up to a million frames).
pub fn frame_file_name(index: u64) -> String {
    format!("{index:06}.h5")
}

/// Path of frame `index` of the output file `h5`.
pub fn frame_file_for(h5: &Path, index: u64) -> PathBuf {
    frames_dir_for(h5).join(frame_file_name(index))
}

/// The XDMF file beside an output file (`out.h5` → `out.xmf`).
pub fn xdmf_path_for(h5: &Path) -> PathBuf {
    h5.with_extension("xmf")
}

/// The checkpoint file beside an output file (`out.h5` → `out.ckpt.h5`).
pub fn checkpoint_path_for(h5: &Path) -> PathBuf {
    h5.with_extension("ckpt.h5")
}

/// Whether a file name in the frames directory is one of ours (`NNNNNN.h5` or its `.tmp`).
pub(crate) fn is_frame_file_name(name: &str) -> bool {
    let stem = name.strip_suffix(".tmp").unwrap_or(name);
    stem.strip_suffix(".h5")
        .is_some_and(|d| d.len() >= 6 && d.bytes().all(|b| b.is_ascii_digit()))
}

/// The last path component as text ("" if none).
pub(crate) fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}
