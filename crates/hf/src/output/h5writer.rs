//! [`H5Writer`]: creates `out.h5` (layout in docs/output.md), appends frames and diagnostics
//! rows, flushes after each so a killed run leaves a file readable up to its last complete
//! frame, and rewrites the XDMF file beside it after every frame.

use std::path::{Path, PathBuf};

use hdf5::Extent;

use super::atomic::probe_create;
use super::error::{h5err, OutputError, Result};
use super::frame::{DiagnosticsRow, Frame, Topology};
use super::h5io::{write_array, write_attr, write_str_attr, write_str_dataset};
use super::reader::{
    check_format, frame_name, frame_path, open_h5, read_stored_frames, timeseries_columns,
    FrameSummary, OUTPUT_FORMAT, OUTPUT_FORMAT_VERSION,
};
use super::xdmf::{write_xdmf, xdmf_path_for};

/// Run-level metadata stored once in `/meta`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RunMeta {
    /// The scene file's text (TOML), so a result file documents its own input.
    pub scene: String,
    /// The random seed of the run.
    pub seed: u64,
}

/// Rows per chunk of the resizable `/timeseries` datasets: 512 × 8 B = 4 KiB, one small write
/// per output and few chunks for runs with thousands of outputs.
const TS_CHUNK: usize = 512;

/// Appends frames and diagnostics to one `out.h5` and keeps `out.xmf` in step with it.
#[derive(Debug)]
pub struct H5Writer {
    path: PathBuf,
    xmf: PathBuf,
    file: hdf5::File,
    frames: Vec<FrameSummary>,
    next_index: u64,
    /// Diagnostics columns, fixed by the first row (or by the file on reopen).
    columns: Option<Vec<String>>,
    ts_rows: usize,
}

impl H5Writer {
    /// Creates (truncating) `path` with the root format attributes and `/meta`, and an XDMF
    /// file beside it. A missing or read-only directory is a [`OutputError::NotWritable`].
    pub fn create(path: &Path, meta: &RunMeta) -> Result<Self> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if name.is_empty() || name.contains(':') {
            // XDMF data items read "file:/path", so a ':' in the file name cannot be referenced.
            return Err(OutputError::NotWritable {
                path: path.to_path_buf(),
                reason: "the file name must be non-empty and must not contain ':' (XDMF cannot reference it)".into(),
            });
        }
        probe_create(path)?;
        let xmf = xdmf_path_for(path);
        let mut b = hdf5::File::with_options();
        // No HDF5 1.10 file lock, so ParaView or `porefrac info` can read the file during a run.
        b.with_fapl(|p| p.file_locking(false));
        let file = b.create(path).map_err(h5err(path, "create file"))?;
        write_str_attr(path, &file, "format", OUTPUT_FORMAT)?;
        write_attr(path, &file, "format_version", &OUTPUT_FORMAT_VERSION)?;
        write_str_attr(path, &file, "porefrac_version", crate::VERSION)?;
        let m = file.create_group("meta").map_err(h5err(path, "/meta"))?;
        write_attr(path, &m, "seed", &meta.seed)?;
        write_str_dataset(path, &m, "scene", &meta.scene)?;
        file.create_group("frames")
            .map_err(h5err(path, "/frames"))?;
        file.flush().map_err(h5err(path, "flush"))?;
        let w = Self {
            path: path.to_path_buf(),
            xmf,
            file,
            frames: Vec::new(),
            next_index: 0,
            columns: None,
            ts_rows: 0,
        };
        w.rewrite_xdmf()?;
        Ok(w)
    }

    /// Reopens an existing output file to continue a run resumed from a checkpoint taken at
    /// `keep_through_step`: frames and diagnostics rows with a larger step, and frames left
    /// incomplete by a kill, are removed, so the resumed run appends exactly what an
    /// uninterrupted run would have written.
    pub fn reopen(path: &Path, keep_through_step: u64) -> Result<Self> {
        let file = open_h5(path, true)?;
        check_format(path, &file, "output", OUTPUT_FORMAT, OUTPUT_FORMAT_VERSION)?;
        let frames_g = file.group("frames").map_err(h5err(path, "/frames"))?;
        let mut frames = Vec::new();
        for s in read_stored_frames(path, &file)? {
            if s.complete && s.summary.step <= keep_through_step {
                frames.push(s.summary);
            } else {
                frames_g
                    .unlink(&s.link)
                    .map_err(h5err(path, format!("unlink /frames/{}", s.link)))?;
            }
        }
        let next_index = frames.last().map_or(0, |f| f.index + 1);
        let columns = timeseries_columns(path, &file)?;
        let mut ts_rows = 0;
        if columns.is_some() {
            let ts = file
                .group("timeseries")
                .map_err(h5err(path, "/timeseries"))?;
            let steps: Vec<u64> = ts
                .dataset("step")
                .and_then(|d| d.read_raw())
                .map_err(h5err(path, "/timeseries/step"))?;
            ts_rows = steps
                .iter()
                .take_while(|&&s| s <= keep_through_step)
                .count();
            for n in ts.member_names().map_err(h5err(path, "/timeseries"))? {
                let ds = ts
                    .dataset(&n)
                    .map_err(h5err(path, format!("/timeseries/{n}")))?;
                ds.resize((ts_rows,))
                    .map_err(h5err(path, format!("/timeseries/{n}")))?;
            }
        }
        file.flush().map_err(h5err(path, "flush"))?;
        let w = Self {
            path: path.to_path_buf(),
            xmf: xdmf_path_for(path),
            file,
            frames,
            next_index,
            columns,
            ts_rows,
        };
        w.rewrite_xdmf()?;
        Ok(w)
    }

    /// The HDF5 file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The XDMF file's path (beside the HDF5 file).
    pub fn xdmf_path(&self) -> &Path {
        &self.xmf
    }

    /// Summaries of the frames written so far (complete frames only).
    pub fn frames(&self) -> &[FrameSummary] {
        &self.frames
    }

    /// Number of diagnostics rows in the file.
    pub fn diagnostics_rows(&self) -> usize {
        self.ts_rows
    }

    /// Appends `frame` as `/frames/{index:06}`, flushes, and rewrites the XDMF file. The frame
    /// is validated first (see [`Frame::validate`]) and its time must exceed the previous
    /// frame's, so nothing is written for a bad frame.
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
        let index = self.next_index;
        let link = frame_name(index);
        let res = self.write_frame_group(frame, index, &link);
        if res.is_err() {
            // Best effort: drop the partial group so the next attempt can reuse the name; if
            // this fails too, readers skip it because `complete` was never set.
            if let Ok(g) = self.file.group("frames") {
                let _ = g.unlink(&link);
            }
            return res;
        }
        self.file.flush().map_err(h5err(&self.path, "flush"))?;
        self.frames.push(FrameSummary::of(frame, index));
        self.next_index += 1;
        self.rewrite_xdmf()
    }

    fn write_frame_group(&self, frame: &Frame, index: u64, link: &str) -> Result<()> {
        let p = &self.path;
        let fg = self
            .file
            .create_group(&format!("frames/{link}"))
            .map_err(h5err(p, frame_path(index)))?;
        write_attr(p, &fg, "index", &index)?;
        write_attr(p, &fg, "time_s", &frame.time_s)?;
        write_attr(p, &fg, "step", &frame.step)?;
        for g in frame.groups() {
            let gg = fg
                .create_group(g.name())
                .map_err(h5err(p, format!("{}/{}", frame_path(index), g.name())))?;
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
        // Written last: marks the frame as complete for readers and for `reopen`.
        write_attr(p, &fg, "complete", &1u8)
    }

    /// Appends one row to `/timeseries` and flushes. The first row fixes the columns; later
    /// rows must have exactly the same ones (an error names the missing or extra columns).
    pub fn append_diagnostics(&mut self, row: &DiagnosticsRow) -> Result<()> {
        let p = self.path.clone();
        if !row.time_s.is_finite() {
            return Err(OutputError::Diagnostics {
                step: row.step,
                reason: format!("time_s is {}", row.time_s),
            });
        }
        let names: Vec<String> = row.values().map(|(n, _)| n.to_string()).collect();
        match &self.columns {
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
                let ts = self
                    .file
                    .create_group("timeseries")
                    .map_err(h5err(&p, "/timeseries"))?;
                let mk = |n: &str, u64col: bool| -> Result<()> {
                    let b = if u64col {
                        ts.new_dataset::<u64>()
                    } else {
                        ts.new_dataset::<f64>()
                    };
                    b.chunk(TS_CHUNK)
                        .shape(Extent::resizable(0))
                        .create(n)
                        .map_err(h5err(&p, format!("/timeseries/{n}")))?;
                    Ok(())
                };
                mk("time_s", false)?;
                mk("step", true)?;
                for n in &names {
                    mk(n, false)?;
                }
                self.columns = Some(names.clone());
            }
        }
        let ts = self
            .file
            .group("timeseries")
            .map_err(h5err(&p, "/timeseries"))?;
        let n = self.ts_rows;
        let put = |name: &str, f: &dyn Fn(&hdf5::Dataset) -> hdf5::Result<()>| -> Result<()> {
            let obj = format!("/timeseries/{name}");
            let ds = ts.dataset(name).map_err(h5err(&p, obj.clone()))?;
            ds.resize((n + 1,))
                .and_then(|_| f(&ds))
                .map_err(h5err(&p, obj))
        };
        put("time_s", &|d| d.write_slice(&[row.time_s], n..n + 1))?;
        put("step", &|d| d.write_slice(&[row.step], n..n + 1))?;
        for (name, v) in row.values() {
            put(name, &|d| d.write_slice(&[v], n..n + 1))?;
        }
        self.ts_rows += 1;
        self.file.flush().map_err(h5err(&p, "flush"))
    }

    fn rewrite_xdmf(&self) -> Result<()> {
        write_xdmf(&self.xmf, &self.path, &self.frames)
    }

    /// Flushes and closes the file.
    pub fn close(self) -> Result<()> {
        self.file.flush().map_err(h5err(&self.path, "flush"))?;
        self.file.close().map_err(h5err(&self.path, "close"))
    }
}
