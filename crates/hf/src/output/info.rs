//! `porefrac info out.h5`: a summary of an output file (run metadata, frames, time range,
//! groups and fields with shapes, the last diagnostics row) as a struct with a `Display`.

use std::fmt;
use std::path::{Path, PathBuf};

use super::error::{h5err, Result};
use super::frame::DiagnosticsRow;
use super::h5io::{read_attr, read_str_dataset};
use super::reader::{
    check_format, open_h5, read_diagnostics, read_stored_frames, FrameSummary, OUTPUT_FORMAT,
    OUTPUT_FORMAT_VERSION,
};

/// Summary of one output file.
#[derive(Debug, Clone, PartialEq)]
pub struct FileInfo {
    /// The file.
    pub path: PathBuf,
    /// Layout version (see docs/output.md).
    pub format_version: u32,
    /// porefrac version that created the file.
    pub porefrac_version: String,
    /// The run's random seed.
    pub seed: u64,
    /// The scene text stored in `/meta/scene`.
    pub scene: String,
    /// Completely written frames, in order.
    pub frames: Vec<FrameSummary>,
    /// Frames left incomplete by an interrupted write (ignored by readers).
    pub incomplete_frames: usize,
    /// Number of diagnostics rows.
    pub diagnostics_rows: usize,
    /// The last diagnostics row, if any.
    pub last_diagnostics: Option<DiagnosticsRow>,
}

impl FileInfo {
    /// First and last frame time (s), if there are frames.
    pub fn time_range_s(&self) -> Option<(f64, f64)> {
        Some((self.frames.first()?.time_s, self.frames.last()?.time_s))
    }
}

/// Summarises an output file.
pub fn info(path: &Path) -> Result<FileInfo> {
    let file = open_h5(path, false)?;
    check_format(path, &file, "output", OUTPUT_FORMAT, OUTPUT_FORMAT_VERSION)?;
    let porefrac_version = super::h5io::read_str_attr(path, &file, "porefrac_version")?;
    let meta = file.group("meta").map_err(h5err(path, "/meta"))?;
    let seed = read_attr(path, &meta, "seed")?;
    let scene = read_str_dataset(path, &meta, "scene")?;
    let stored = read_stored_frames(path, &file)?;
    let incomplete_frames = stored.iter().filter(|s| !s.complete).count();
    let frames = stored
        .into_iter()
        .filter(|s| s.complete)
        .map(|s| s.summary)
        .collect();
    drop(file);
    let diag = read_diagnostics(path)?;
    Ok(FileInfo {
        path: path.to_path_buf(),
        format_version: OUTPUT_FORMAT_VERSION,
        porefrac_version,
        seed,
        scene,
        frames,
        incomplete_frames,
        diagnostics_rows: diag.len(),
        last_diagnostics: diag.last().cloned(),
    })
}

impl fmt::Display for FileInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{}: porefrac output format {} (written by porefrac {}), seed {}, scene {} bytes",
            self.path.display(),
            self.format_version,
            self.porefrac_version,
            self.seed,
            self.scene.len()
        )?;
        match (self.time_range_s(), self.frames.first(), self.frames.last()) {
            (Some((t0, t1)), Some(a), Some(b)) => writeln!(
                f,
                "frames: {} (t = {t0:e} .. {t1:e} s, steps {} .. {})",
                self.frames.len(),
                a.step,
                b.step
            )?,
            _ => writeln!(f, "frames: 0")?,
        }
        if self.incomplete_frames > 0 {
            writeln!(
                f,
                "incomplete frames (interrupted writes, ignored): {}",
                self.incomplete_frames
            )?;
        }
        if let Some(last) = self.frames.last() {
            writeln!(
                f,
                "last frame {} (t = {:e} s, step {}):",
                last.h5_path(),
                last.time_s,
                last.step
            )?;
            for g in &last.groups {
                writeln!(f, "  {} ({}, {} rows)", g.name, g.topology.kind(), g.rows)?;
                for fld in &g.fields {
                    let shape = fld
                        .shape
                        .iter()
                        .map(|d| d.to_string())
                        .collect::<Vec<_>>()
                        .join("x");
                    writeln!(f, "    {:<24} {}[{}]", fld.name, fld.dtype.name(), shape)?;
                }
            }
        }
        write!(f, "diagnostics: {} rows", self.diagnostics_rows)?;
        if let Some(d) = &self.last_diagnostics {
            writeln!(f, "; last at t = {:e} s, step {}:", d.time_s, d.step)?;
            for (n, v) in d.values() {
                writeln!(f, "  {n:<28} {v:e}")?;
            }
        } else {
            writeln!(f)?;
        }
        Ok(())
    }
}
