//! The small files `porefrac run -o out.h5` writes beside the HDF5 output, besides those of
//! [`crate::output`] (`out.frames/`, `out.xmf`, `out.ckpt.h5`):
//!
//! | path | content | written |
//! |---|---|---|
//! | `out.run.json` | the run's command-line options ([`RunOptions`]), read by `porefrac resume` | at the start |
//! | `out.summary.json` | the run summary (the `--json` object) | at the end |
//! | `out.ckpt` | the last checkpoint of the whole simulation ([`crate::checkpoint`]) | every `--checkpoint-every` steps and at the end |
//!
//! Both are written under a temporary name and renamed into place, so a killed run leaves
//! either no file or a complete one.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// The options of a run that a resumed run must repeat to continue it identically.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunOptions {
    /// The run stops at this step counter at the latest (`run.steps` or `--steps`).
    pub max_steps: u64,
    /// Steps between two frames.
    pub output_every: u64,
    /// Steps between two checkpoints (0: none).
    pub checkpoint_every: u64,
}

/// `out.h5` → `out.run.json`.
pub fn options_path_for(h5: &Path) -> PathBuf {
    h5.with_extension("run.json")
}

/// `out.h5` → `out.ckpt`: the checkpoint `porefrac run -o out.h5` writes and `porefrac resume
/// out.h5` reads. (Not [`crate::output::checkpoint_path_for`]'s `out.ckpt.h5`, the name of the
/// HDF5 array container: the whole-simulation checkpoint is a serde file, not HDF5.)
pub fn checkpoint_file_for(h5: &Path) -> PathBuf {
    h5.with_extension("ckpt")
}

/// `out.h5` → `out.summary.json`.
pub fn summary_path_for(h5: &Path) -> PathBuf {
    h5.with_extension("summary.json")
}

/// Write `text` to `path` atomically: `path.tmp`, fsync, rename. (The output layer's own
/// atomic writer is private to it and works on its error type.)
pub fn write_text_atomic(path: &Path, text: &str) -> Result<(), HfError> {
    let werr = |p: &Path| {
        let p = p.to_path_buf();
        move |source| HfError::Write { path: p, source }
    };
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let mut f = std::fs::File::create(&tmp).map_err(werr(&tmp))?;
    f.write_all(text.as_bytes()).map_err(werr(&tmp))?;
    f.sync_all().map_err(werr(&tmp))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(werr(path))
}

/// Write the run options beside `h5`.
pub fn write_options(h5: &Path, o: &RunOptions) -> Result<(), HfError> {
    let text = serde_json::to_string_pretty(o).expect("plain integers serialise");
    write_text_atomic(&options_path_for(h5), &text)
}

/// Read the run options beside `h5`.
pub fn read_options(h5: &Path) -> Result<RunOptions, HfError> {
    let path = options_path_for(h5);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        HfError::invalid(
            "out.run.json",
            path.display(),
            format!("cannot read the run options that `porefrac run -o` writes: {e}"),
        )
    })?;
    serde_json::from_str(&text).map_err(|e| {
        HfError::invalid(
            "out.run.json",
            path.display(),
            format!("not a porefrac run-options file: {e}"),
        )
    })
}
