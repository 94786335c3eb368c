//! [`H5Writer`]: writes a run's output as the index file `out.h5` plus one file per frame in
//! `out.frames/` and the XDMF file `out.xmf` (layout in docs/output.md and [`super::layout`]).
//!
//! Why not append to one HDF5 file in place: HDF5 1.10 has no metadata journal, and a process
//! killed while the library updates a file can leave it unreadable ("addr overflow", "bad heap
//! free list" — seen in this crate's SIGKILL test with in-place appends and a flush after
//! every frame). Instead every file is written once under a temporary name and renamed into
//! place; the small index file is rewritten the same way after every frame or diagnostics
//! row. A kill at any instant therefore leaves `out.h5` listing exactly the frames and rows
//! that were completely written.

use std::fs;
use std::path::{Path, PathBuf};

use super::atomic::{probe_tmp, write_h5_atomic};
use super::error::{h5err, ioerr, OutputError, Result};
use super::frame::{DiagnosticsRow, Frame, Topology};
use super::h5io::{write_array, write_attr, write_str_attr, write_str_dataset, write_vec};
use super::layout::{
    file_name, frame_file_name, frames_dir_for, is_frame_file_name, xdmf_path_for,
};
use super::reader::{
    frame_file_summary, read_index, FrameSummary, TimeSeries, FRAME_FORMAT, OUTPUT_FORMAT,
    OUTPUT_FORMAT_VERSION,
};
use super::xdmf::write_xdmf;

/// Run-level metadata stored once in `/meta`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RunMeta {
    /// The scene file's text (TOML), so a result file documents its own input.
    pub scene: String,
    /// The random seed of the run.
    pub seed: u64,
}

/// Appends frames and diagnostics rows to one run's output.
#[derive(Debug)]
pub struct H5Writer {
    path: PathBuf,
    frames_dir: PathBuf,
    xmf: PathBuf,
    meta: RunMeta,
    frames: Vec<FrameSummary>,
    ts: TimeSeries,
}

impl H5Writer {
    /// Starts a new output at `path` (replacing an earlier run's index, frame files and XDMF
    /// there), writing an index with no frames. A missing or read-only directory is an
    /// [`OutputError::NotWritable`] naming the path.
    pub fn create(path: &Path, meta: &RunMeta) -> Result<Self> {
        let name = file_name(path);
        if name.is_empty() || name.contains(':') || !name.ends_with(".h5") {
            // XDMF data items read "file:/path", so a ':' cannot be referenced; the `.h5`
            // suffix keeps the sibling names (out.frames, out.xmf) distinct from the file.
            return Err(OutputError::NotWritable {
                path: path.to_path_buf(),
                reason: "the file name must end in .h5 and must not contain ':' (XDMF cannot reference it)".into(),
            });
        }
        // Checks the directory before anything else is created (the old index stays until the
        // new one replaces it).
        probe_tmp(path)?;
        let frames_dir = frames_dir_for(path);
        match fs::create_dir(&frames_dir) {
            Err(e) if e.kind() != std::io::ErrorKind::AlreadyExists => {
                return Err(OutputError::NotWritable {
                    path: frames_dir,
                    reason: format!("cannot create the frames directory: {e}"),
                })
            }
            _ => {}
        }
        remove_frame_files(&frames_dir, |_| true)?;
        let w = Self {
            path: path.to_path_buf(),
            xmf: xdmf_path_for(path),
            frames_dir,
            meta: meta.clone(),
            frames: Vec::new(),
            ts: TimeSeries::default(),
        };
        w.commit_index()?;
        w.commit_xdmf()?;
        Ok(w)
    }

    /// Reopens an output to continue a run resumed from a checkpoint taken at
    /// `keep_through_step`: frames and diagnostics rows with a larger step are dropped (their
    /// files deleted), so the resumed run appends exactly what an uninterrupted run would have.
    /// This holds if the run writes the output of a step before the checkpoint of that step.
    pub fn reopen(path: &Path, keep_through_step: u64) -> Result<Self> {
        let index = read_index(path)?;
        let frames_dir = index.frames_dir.clone();
        let mut frames = Vec::new();
        for &(i, _, step) in &index.frames {
            if step <= keep_through_step {
                frames.push(frame_file_summary(&frames_dir.join(frame_file_name(i)))?);
            }
        }
        let keep: Vec<String> = frames.iter().map(|f| frame_file_name(f.index)).collect();
        // Also removes stale `.tmp` files and frames written after the last index update.
        remove_frame_files(&frames_dir, |n| !keep.iter().any(|k| k == n))?;
        let mut ts = index.timeseries;
        let n = ts
            .step
            .iter()
            .take_while(|&&s| s <= keep_through_step)
            .count();
        ts.truncate(n);
        let w = Self {
            path: path.to_path_buf(),
            xmf: xdmf_path_for(path),
            frames_dir,
            meta: RunMeta {
                scene: index.scene,
                seed: index.seed,
            },
            frames,
            ts,
        };
        w.commit_index()?;
        w.commit_xdmf()?;
        Ok(w)
    }

    /// The index file's path (`out.h5`).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The directory holding the frame files (`out.frames`).
    pub fn frames_dir(&self) -> &Path {
        &self.frames_dir
    }

    /// The XDMF file's path (`out.xmf`).
    pub fn xdmf_path(&self) -> &Path {
        &self.xmf
    }

    /// Summaries of the frames written so far.
    pub fn frames(&self) -> &[FrameSummary] {
        &self.frames
    }

    /// Number of diagnostics rows written so far.
    pub fn diagnostics_rows(&self) -> usize {
        self.ts.rows()
    }

    /// Writes `frame` as the next frame file, then the index and the XDMF file. The frame is
    /// validated first (see [`Frame::validate`]) and must be later in time than the previous
    /// one, so nothing is written for a bad frame.
    pub fn write_frame(&mut self, frame: &Frame) -> Result<()> {
        frame.validate()?;
        if let Some(last) = self.frames.last() {
            if frame.time_s <= last.time_s || frame.step < last.step {
                return Err(OutputError::FrameOrder {
                    step: frame.step,
                    time_s: frame.time_s,
                    reason: format!(
                        "the previous frame is at step {}, time {} s; frames must advance in time",
                        last.step, last.time_s
                    ),
                });
            }
        }
        let index = self.frames.last().map_or(0, |f| f.index + 1);
        let file = self.frames_dir.join(frame_file_name(index));
        write_h5_atomic(&file, |p, f| write_frame_file(p, f, frame, index))?;
        self.frames.push(FrameSummary::of(frame, index));
        if let Err(e) = self.commit_index() {
            // Keep memory and files in step: the frame is not in the index, so drop it (an
            // unlisted frame file would be ignored by readers anyway).
            self.frames.pop();
            let _ = fs::remove_file(&file);
            return Err(e);
        }
        self.commit_xdmf()
    }

    /// Appends one diagnostics row and rewrites the index. The first row fixes the columns;
    /// later rows must have exactly the same ones (the error names missing and extra columns).
    pub fn append_diagnostics(&mut self, row: &DiagnosticsRow) -> Result<()> {
        if !row.time_s.is_finite() {
            return Err(OutputError::Diagnostics {
                step: row.step,
                reason: format!("time_s is {}", row.time_s),
            });
        }
        if let Some(&last) = self.ts.step.last() {
            // `reopen` truncates at the first row past the checkpoint step.
            if row.step < last {
                return Err(OutputError::Diagnostics {
                    step: row.step,
                    reason: format!("the previous row is at step {last}; steps must not decrease"),
                });
            }
        }
        let names: Vec<String> = row.values().map(|(n, _)| n.to_string()).collect();
        match &self.ts.columns {
            Some(cols) if *cols != names => {
                let missing: Vec<&String> = cols.iter().filter(|c| !names.contains(c)).collect();
                let extra: Vec<&String> = names.iter().filter(|c| !cols.contains(c)).collect();
                return Err(OutputError::Diagnostics {
                    step: row.step,
                    reason: format!("missing columns {missing:?}, unexpected columns {extra:?}"),
                });
            }
            Some(_) => {}
            None => {
                self.ts.values = vec![Vec::new(); names.len()];
                self.ts.columns = Some(names);
            }
        }
        self.ts.time_s.push(row.time_s);
        self.ts.step.push(row.step);
        for (v, (_, x)) in self.ts.values.iter_mut().zip(row.values()) {
            v.push(x);
        }
        if let Err(e) = self.commit_index() {
            // Keep memory and file in step: the row is not in the file.
            let n = self.ts.rows() - 1;
            self.ts.truncate(n);
            return Err(e);
        }
        Ok(())
    }

    /// Atomically rewrites the index file from the in-memory state.
    fn commit_index(&self) -> Result<()> {
        let dir_name = file_name(&self.frames_dir);
        write_h5_atomic(&self.path, |p, f| {
            write_str_attr(p, f, "format", OUTPUT_FORMAT)?;
            write_attr(p, f, "format_version", &OUTPUT_FORMAT_VERSION)?;
            write_str_attr(p, f, "porefrac_version", crate::VERSION)?;
            write_str_attr(p, f, "frames_dir", &dir_name)?;
            let g = |n: &str| f.create_group(n).map_err(h5err(p, format!("/{n}")));
            let m = g("meta")?;
            write_attr(p, &m, "seed", &self.meta.seed)?;
            write_str_dataset(p, &m, "scene", &self.meta.scene)?;
            let fi = g("frame_index")?;
            let ix: Vec<u64> = self.frames.iter().map(|f| f.index).collect();
            let t: Vec<f64> = self.frames.iter().map(|f| f.time_s).collect();
            let st: Vec<u64> = self.frames.iter().map(|f| f.step).collect();
            write_vec(p, &fi, "index", &ix)?;
            write_vec(p, &fi, "time_s", &t)?;
            write_vec(p, &fi, "step", &st)?;
            let links = g("frames")?;
            for fr in &self.frames {
                let name = frame_file_name(fr.index);
                let link = name.trim_end_matches(".h5");
                links
                    .link_external(&format!("{dir_name}/{name}"), "/", link)
                    .map_err(h5err(p, format!("/frames/{link}")))?;
            }
            if let Some(cols) = &self.ts.columns {
                let ts = g("timeseries")?;
                write_vec(p, &ts, "time_s", &self.ts.time_s)?;
                write_vec(p, &ts, "step", &self.ts.step)?;
                for (c, v) in cols.iter().zip(&self.ts.values) {
                    write_vec(p, &ts, c, v)?;
                }
            }
            Ok(())
        })
    }

    fn commit_xdmf(&self) -> Result<()> {
        write_xdmf(&self.xmf, &file_name(&self.frames_dir), &self.frames)
    }
}

/// Writes one frame file's content (root attributes, one HDF5 group per frame group).
fn write_frame_file(p: &Path, f: &hdf5::File, frame: &Frame, index: u64) -> Result<()> {
    write_str_attr(p, f, "format", FRAME_FORMAT)?;
    write_attr(p, f, "format_version", &OUTPUT_FORMAT_VERSION)?;
    write_str_attr(p, f, "porefrac_version", crate::VERSION)?;
    write_attr(p, f, "index", &index)?;
    write_attr(p, f, "time_s", &frame.time_s)?;
    write_attr(p, f, "step", &frame.step)?;
    for g in frame.groups() {
        let gg = f
            .create_group(g.name())
            .map_err(h5err(p, format!("/{}", g.name())))?;
        let t = g.topology();
        write_str_attr(p, &gg, "topology", t.kind())?;
        write_attr(p, &gg, "rows", &(g.rows() as u64))?;
        match t {
            Topology::None => {}
            Topology::Points { position } => write_str_attr(p, &gg, "position", position)?,
            Topology::Lines {
                vertices,
                position,
                connectivity,
            }
            | Topology::Triangles {
                vertices,
                position,
                connectivity,
            } => {
                write_str_attr(p, &gg, "vertex_group", vertices)?;
                write_str_attr(p, &gg, "position", position)?;
                write_str_attr(p, &gg, "connectivity", connectivity)?;
            }
        }
        for (name, a) in g.fields() {
            write_array(p, &gg, name, a)?;
        }
    }
    Ok(())
}

/// Deletes our frame files (and their `.tmp`) in `dir` for which `doomed(name)` holds.
fn remove_frame_files(dir: &Path, doomed: impl Fn(&str) -> bool) -> Result<()> {
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(ioerr("list", dir)(e)),
    };
    for e in entries {
        let e = e.map_err(ioerr("list", dir))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if is_frame_file_name(&name) && doomed(&name) {
            fs::remove_file(e.path()).map_err(ioerr("remove", &e.path()))?;
        }
    }
    Ok(())
}
