//! Atomic file replacement: write `path.tmp`, fsync it, rename it over `path`, fsync the
//! directory. `rename(2)` within one directory is atomic on POSIX file systems, so a reader (or
//! a crash at any instant) sees either the old complete file or the new complete file, never a
//! mix; the fsyncs order the data before the rename and make the rename itself durable.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::error::{ioerr, OutputError, Result};

/// The temporary sibling `path.tmp` used while `path` is being (re)written.
pub fn tmp_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".tmp");
    PathBuf::from(s)
}

/// The directory holding `path` (`.` for a bare file name).
pub(crate) fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Creates (truncating) `path` with plain file I/O, so that a missing or read-only directory
/// gives a clear OS message before the HDF5 library is involved.
pub(crate) fn probe_create(path: &Path) -> Result<()> {
    let dir = parent_dir(path);
    if !dir.is_dir() {
        return Err(OutputError::NotWritable {
            path: path.to_path_buf(),
            reason: format!("directory {} does not exist", dir.display()),
        });
    }
    fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .open(path)
        .map_err(|e| OutputError::NotWritable {
            path: path.to_path_buf(),
            reason: format!("cannot create the file: {e}"),
        })?;
    Ok(())
}

/// Creates (truncating) `path.tmp`, reporting a failure as [`OutputError::NotWritable`] for
/// `path`; returns the temporary path.
pub(crate) fn probe_tmp(path: &Path) -> Result<PathBuf> {
    let tmp = tmp_path(path);
    probe_create(&tmp).map_err(|e| match e {
        OutputError::NotWritable { reason, .. } => OutputError::NotWritable {
            path: path.to_path_buf(),
            reason,
        },
        other => other,
    })?;
    Ok(tmp)
}

/// Checks that `path` could be written (its directory exists and accepts new files) by
/// creating and removing `path.tmp`; for validating a scene's output path before a run.
pub fn check_writable(path: &Path) -> Result<()> {
    let tmp = probe_tmp(path)?;
    fs::remove_file(&tmp).map_err(ioerr("remove", &tmp))
}

/// fsyncs a file or directory.
fn sync(path: &Path) -> Result<()> {
    fs::File::open(path)
        .and_then(|f| f.sync_all())
        .map_err(ioerr("fsync", path))
}

/// Makes a finished `tmp` the new `path`: fsync `tmp`, rename over `path`, fsync the directory.
pub(crate) fn commit(tmp: &Path, path: &Path) -> Result<()> {
    sync(tmp)?;
    fs::rename(tmp, path).map_err(ioerr("rename to its final name", tmp))?;
    sync(&parent_dir(path))
}

/// Atomically replaces `path` with `bytes` (used for the XDMF file).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = tmp_path(path);
    let mut f = fs::File::create(&tmp).map_err(|e| OutputError::NotWritable {
        path: path.to_path_buf(),
        reason: format!("cannot create {}: {e}", tmp.display()),
    })?;
    f.write_all(bytes).map_err(ioerr("write", &tmp))?;
    drop(f);
    commit(&tmp, path)
}

/// Writes a new HDF5 file at `path` atomically: `fill` writes into `path.tmp` (a stale one
/// from a crash is truncated first), the file is closed, then [`commit`]ted.
pub(crate) fn write_h5_atomic(
    path: &Path,
    fill: impl FnOnce(&Path, &hdf5::File) -> Result<()>,
) -> Result<()> {
    let tmp = probe_tmp(path)?;
    let res = (|| {
        let file = hdf5::File::create(&tmp).map_err(super::error::h5err(&tmp, "create file"))?;
        fill(&tmp, &file)?;
        file.close().map_err(super::error::h5err(&tmp, "close"))
    })();
    if res.is_err() {
        // The final name is untouched; do not leave the partial file behind either.
        let _ = fs::remove_file(&tmp);
    }
    res?;
    commit(&tmp, path)
}
