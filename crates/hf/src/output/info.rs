//! `porefrac info out.h5`: a summary of an output file (run metadata, frames, time range,
//! groups and fields with shapes, the last diagnostics row) as a struct with a `Display`.

use std::fmt;
use std::path::{Path, PathBuf};

use super::error::Result;
use super::frame::DiagnosticsRow;
use super::layout::{frame_file_name, is_frame_file_name};
use super::reader::{frame_file_summary, read_index, FrameSummary, OUTPUT_FORMAT_VERSION};

/// Summary of one run's output.
#[derive(Debug, Clone, PartialEq)]
pub struct FileInfo {
    /// The index file.
    pub path: PathBuf,
    /// Layout version (see docs/output.md).
    pub format_version: u32,
    /// porefrac version that wrote the index.
    pub porefrac_version: String,
    /// The run's random seed.
    pub seed: u64,
    /// The scene text stored in `/meta/scene`.
    pub scene: String,
    /// The directory holding the frame files.
    pub frames_dir: PathBuf,
    /// The frames listed in the index, in order.
    pub frames: Vec<FrameSummary>,
    /// Files in the frames directory that the index does not list (a frame or temporary file
    /// written just before a kill); readers ignore them, `reopen` deletes them.
    pub unlisted_frame_files: usize,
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

/// Summarises the output whose index file is `path` (`porefrac info out.h5`).
pub fn info(path: &Path) -> Result<FileInfo> {
    let index = read_index(path)?;
    let frames = index
        .frames
        .iter()
        .map(|&(i, _, _)| frame_file_summary(&index.frames_dir.join(frame_file_name(i))))
        .collect::<Result<Vec<_>>>()?;
    let listed: Vec<String> = frames.iter().map(|f| frame_file_name(f.index)).collect();
    let unlisted_frame_files = std::fs::read_dir(&index.frames_dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| is_frame_file_name(n) && !listed.contains(n))
                .count()
        })
        .unwrap_or(0);
    let ts = &index.timeseries;
    Ok(FileInfo {
        path: path.to_path_buf(),
        format_version: OUTPUT_FORMAT_VERSION,
        porefrac_version: index.porefrac_version,
        seed: index.seed,
        scene: index.scene,
        frames_dir: index.frames_dir.clone(),
        frames,
        unlisted_frame_files,
        diagnostics_rows: ts.rows(),
        last_diagnostics: ts.rows().checked_sub(1).map(|i| ts.row(i)),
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
        if self.unlisted_frame_files > 0 {
            writeln!(
                f,
                "unlisted frame files (written just before an interruption, ignored): {}",
                self.unlisted_frame_files
            )?;
        }
        if let Some(last) = self.frames.last() {
            writeln!(
                f,
                "last frame {} (t = {:e} s, step {}):",
                self.frames_dir.join(frame_file_name(last.index)).display(),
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
                writeln!(f, "  {n:<28} {}", number(v))?;
            }
        } else {
            writeln!(f)?;
        }
        Ok(())
    }
}

/// Whole numbers (counts such as broken bonds) as integers, everything else in shortest
/// round-trip scientific notation.
fn number(v: f64) -> String {
    if v.is_finite() && v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v:e}")
    }
}
