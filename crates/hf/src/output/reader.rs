//! Reading a run's output back: the index file `out.h5` (metadata, frame list, diagnostics)
//! and the frame files `out.frames/NNNNNN.h5`. Used by `porefrac info`, by
//! [`H5Writer::reopen`](super::H5Writer::reopen) on resume, and by tests.

use std::collections::BTreeMap;
use std::path::Path;

use super::error::{h5err, ioerr, OutputError, Result};
use super::frame::{DiagnosticsRow, Dtype, Frame, Group, Topology};
use super::h5io::{dataset_meta, read_array, read_attr, read_str_attr, read_str_dataset};
use super::layout::frame_file_name;

/// Value of the root attribute `format` of an output index file.
pub const OUTPUT_FORMAT: &str = "porefrac-output";
/// Value of the root attribute `format` of a frame file.
pub const FRAME_FORMAT: &str = "porefrac-frame";
/// Version of the output layout described in `docs/output.md` (index and frame files); bumped
/// on incompatible changes.
pub const OUTPUT_FORMAT_VERSION: u32 = 1;

/// Name, type and shape of one stored field.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldSummary {
    /// Field name.
    pub name: String,
    /// Element type.
    pub dtype: Dtype,
    /// `[rows]` or `[rows, cols]`.
    pub shape: Vec<usize>,
}

/// One stored group of a frame, without its values.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupSummary {
    /// Group name.
    pub name: String,
    /// How the group is drawn.
    pub topology: Topology,
    /// Row count.
    pub rows: usize,
    /// Fields in name order.
    pub fields: Vec<FieldSummary>,
}

impl GroupSummary {
    /// A field's summary by name.
    pub fn field(&self, name: &str) -> Option<&FieldSummary> {
        self.fields.iter().find(|f| f.name == name)
    }
}

/// One stored frame, without its values.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSummary {
    /// Frame number (0, 1, 2, … in writing order): file `out.frames/{index:06}.h5`, link
    /// `/frames/{index:06}` in `out.h5`.
    pub index: u64,
    /// Simulated time (s).
    pub time_s: f64,
    /// Mechanical step counter.
    pub step: u64,
    /// Groups in name order.
    pub groups: Vec<GroupSummary>,
}

impl FrameSummary {
    /// Builds the summary of a frame about to be written as number `index`.
    pub(crate) fn of(frame: &Frame, index: u64) -> Self {
        let groups = frame
            .groups()
            .map(|g| GroupSummary {
                name: g.name().to_string(),
                topology: g.topology().clone(),
                rows: g.rows(),
                fields: g
                    .fields()
                    .map(|(n, a)| FieldSummary {
                        name: n.to_string(),
                        dtype: a.dtype(),
                        shape: a.shape(),
                    })
                    .collect(),
            })
            .collect();
        Self {
            index,
            time_s: frame.time_s,
            step: frame.step,
            groups,
        }
    }

    /// A group's summary by name.
    pub fn group(&self, name: &str) -> Option<&GroupSummary> {
        self.groups.iter().find(|g| g.name == name)
    }
}

/// Opens an HDF5 file, with a clear error if it is missing or not HDF5.
pub(crate) fn open_h5(path: &Path, write: bool) -> Result<hdf5::File> {
    if !path.exists() {
        return Err(ioerr("open", path)(std::io::Error::from(
            std::io::ErrorKind::NotFound,
        )));
    }
    let f = if write {
        hdf5::File::open_rw(path)
    } else {
        hdf5::File::open(path)
    };
    f.map_err(|e| OutputError::Format {
        path: path.to_path_buf(),
        kind: "HDF5",
        reason: format!("the HDF5 library cannot open it: {e}"),
    })
}

/// Checks the root `format` / `format_version` attributes; returns the porefrac version that
/// wrote the file.
pub(crate) fn check_format(
    path: &Path,
    file: &hdf5::File,
    kind: &'static str,
    format: &str,
    version: u32,
) -> Result<String> {
    let found = read_str_attr(path, file, "format").map_err(|_| OutputError::Format {
        path: path.to_path_buf(),
        kind,
        reason: "the root attribute 'format' is missing".into(),
    })?;
    if found != format {
        return Err(OutputError::Format {
            path: path.to_path_buf(),
            kind,
            reason: format!("root attribute 'format' is {found:?}, expected {format:?}"),
        });
    }
    let written_by =
        read_str_attr(path, file, "porefrac_version").unwrap_or_else(|_| "unknown".into());
    let v: u32 = read_attr(path, file, "format_version")?;
    if v != version {
        return Err(OutputError::Version {
            path: path.to_path_buf(),
            kind,
            found: v,
            expected: version,
            written_by,
            ours: crate::VERSION,
        });
    }
    Ok(written_by)
}

fn read_topology(path: &Path, g: &hdf5::Group) -> Result<Topology> {
    let kind = read_str_attr(path, g, "topology")?;
    let s = |n: &str| read_str_attr(path, g, n);
    Ok(match kind.as_str() {
        "none" => Topology::None,
        "points" => Topology::Points {
            position: s("position")?,
        },
        "lines" => Topology::Lines {
            vertices: s("vertex_group")?,
            position: s("position")?,
            connectivity: s("connectivity")?,
        },
        "triangles" => Topology::Triangles {
            vertices: s("vertex_group")?,
            position: s("position")?,
            connectivity: s("connectivity")?,
        },
        other => {
            return Err(OutputError::Format {
                path: path.to_path_buf(),
                kind: "frame",
                reason: format!("group {} has unknown topology {other:?}", g.name()),
            })
        }
    })
}

/// Opens a frame file and reads its summary (metadata only).
fn open_frame_file(path: &Path) -> Result<(hdf5::File, FrameSummary)> {
    let f = open_h5(path, false)?;
    check_format(path, &f, "frame", FRAME_FORMAT, OUTPUT_FORMAT_VERSION)?;
    let index = read_attr(path, &f, "index")?;
    let time_s = read_attr(path, &f, "time_s")?;
    let step = read_attr(path, &f, "step")?;
    let mut groups = Vec::new();
    for gname in f.member_names().map_err(h5err(path, "/"))? {
        let gg = f.group(&gname).map_err(h5err(path, format!("/{gname}")))?;
        let topology = read_topology(path, &gg)?;
        let rows: u64 = read_attr(path, &gg, "rows")?;
        let mut fields = Vec::new();
        for fname in gg.member_names().map_err(h5err(path, gg.name()))? {
            let (dtype, shape) = dataset_meta(path, &gg, &fname)?;
            fields.push(FieldSummary {
                name: fname,
                dtype,
                shape,
            });
        }
        groups.push(GroupSummary {
            name: gname,
            topology,
            rows: rows as usize,
            fields,
        });
    }
    Ok((
        f,
        FrameSummary {
            index,
            time_s,
            step,
            groups,
        },
    ))
}

/// Summary of the frame file at `path`.
pub(crate) fn frame_file_summary(path: &Path) -> Result<FrameSummary> {
    Ok(open_frame_file(path)?.1)
}

/// Everything in an index file.
pub(crate) struct Index {
    pub porefrac_version: String,
    /// The frames directory named in the index (`@frames_dir`, relative to the index file), so
    /// a renamed `out.h5` still finds its frames.
    pub frames_dir: std::path::PathBuf,
    pub seed: u64,
    pub scene: String,
    /// (index, time_s, step) of the listed frames, in order.
    pub frames: Vec<(u64, f64, u64)>,
    pub timeseries: TimeSeries,
}

/// The diagnostics time series, column-wise.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct TimeSeries {
    /// Column names (fixed by the first row), in name order.
    pub columns: Option<Vec<String>>,
    pub time_s: Vec<f64>,
    pub step: Vec<u64>,
    /// One vector per column, same order as `columns`.
    pub values: Vec<Vec<f64>>,
}

impl TimeSeries {
    pub fn rows(&self) -> usize {
        self.time_s.len()
    }

    pub fn row(&self, i: usize) -> DiagnosticsRow {
        let cols = self.columns.as_deref().unwrap_or_default();
        let values: BTreeMap<String, f64> = cols
            .iter()
            .zip(&self.values)
            .map(|(c, v)| (c.clone(), v[i]))
            .collect();
        DiagnosticsRow::from_parts(self.time_s[i], self.step[i], values)
    }

    /// Keeps the first `n` rows.
    pub fn truncate(&mut self, n: usize) {
        self.time_s.truncate(n);
        self.step.truncate(n);
        for v in &mut self.values {
            v.truncate(n);
        }
    }
}

fn read_vec<T: hdf5::H5Type>(path: &Path, g: &hdf5::Group, name: &str) -> Result<Vec<T>> {
    g.dataset(name)
        .and_then(|d| d.read_raw())
        .map_err(h5err(path, format!("{}/{name}", g.name())))
}

/// Reads and checks an index file.
pub(crate) fn read_index(path: &Path) -> Result<Index> {
    let f = open_h5(path, false)?;
    let porefrac_version = check_format(path, &f, "output", OUTPUT_FORMAT, OUTPUT_FORMAT_VERSION)?;
    let frames_dir = super::atomic::parent_dir(path).join(read_str_attr(path, &f, "frames_dir")?);
    let meta = f.group("meta").map_err(h5err(path, "/meta"))?;
    let seed = read_attr(path, &meta, "seed")?;
    let scene = read_str_dataset(path, &meta, "scene")?;
    let fi = f
        .group("frame_index")
        .map_err(h5err(path, "/frame_index"))?;
    let (idx, time, step): (Vec<u64>, Vec<f64>, Vec<u64>) = (
        read_vec(path, &fi, "index")?,
        read_vec(path, &fi, "time_s")?,
        read_vec(path, &fi, "step")?,
    );
    if idx.len() != time.len() || idx.len() != step.len() {
        return Err(OutputError::Format {
            path: path.to_path_buf(),
            kind: "output",
            reason: "/frame_index columns differ in length".into(),
        });
    }
    let frames = idx
        .into_iter()
        .zip(time)
        .zip(step)
        .map(|((i, t), s)| (i, t, s))
        .collect();
    let mut timeseries = TimeSeries::default();
    if let Ok(ts) = f.group("timeseries") {
        let names = ts.member_names().map_err(h5err(path, "/timeseries"))?;
        let cols: Vec<String> = names
            .into_iter()
            .filter(|n| n != "time_s" && n != "step")
            .collect();
        timeseries.time_s = read_vec(path, &ts, "time_s")?;
        timeseries.step = read_vec(path, &ts, "step")?;
        for c in &cols {
            let v: Vec<f64> = read_vec(path, &ts, c)?;
            if v.len() != timeseries.rows() {
                return Err(OutputError::Format {
                    path: path.to_path_buf(),
                    kind: "output",
                    reason: format!(
                        "/timeseries/{c} has {} rows, time_s has {}",
                        v.len(),
                        timeseries.rows()
                    ),
                });
            }
            timeseries.values.push(v);
        }
        timeseries.columns = Some(cols);
    }
    Ok(Index {
        porefrac_version,
        frames_dir,
        seed,
        scene,
        frames,
        timeseries,
    })
}

/// Summaries of the frames listed in the output file `path`, in order.
pub fn frame_summaries(path: &Path) -> Result<Vec<FrameSummary>> {
    let index = read_index(path)?;
    index
        .frames
        .iter()
        .map(|&(i, _, _)| frame_file_summary(&index.frames_dir.join(frame_file_name(i))))
        .collect()
}

/// Reads frame number `index` of the output file `path` back completely (bit-for-bit the
/// arrays that were written).
pub fn read_frame(path: &Path, index: u64) -> Result<Frame> {
    let idx = read_index(path)?;
    let listed = idx.frames.iter().any(|&(i, _, _)| i == index);
    if !listed {
        return Err(OutputError::Missing {
            path: path.to_path_buf(),
            what: "frame",
            name: index.to_string(),
        });
    }
    let fpath = idx.frames_dir.join(frame_file_name(index));
    let (f, s) = open_frame_file(&fpath)?;
    let mut frame = Frame::new(s.time_s, s.step);
    for gs in &s.groups {
        let gg = f
            .group(&gs.name)
            .map_err(h5err(&fpath, format!("/{}", gs.name)))?;
        let mut group = Group::new(&gs.name, gs.topology.clone())?;
        for fs in &gs.fields {
            group.insert(&fs.name, read_array(&fpath, &gg, &fs.name)?)?;
        }
        frame.add_group(group)?;
    }
    Ok(frame)
}

/// Reads the whole diagnostics time series of the output file `path`.
pub fn read_diagnostics(path: &Path) -> Result<Vec<DiagnosticsRow>> {
    let ts = read_index(path)?.timeseries;
    Ok((0..ts.rows()).map(|i| ts.row(i)).collect())
}
