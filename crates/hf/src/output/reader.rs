//! Reading `out.h5` back: the frame index (metadata only), whole frames and the diagnostics time
//! series. Used by `porefrac info`, by [`H5Writer::reopen`](super::H5Writer::reopen) on resume,
//! and by tests.

use std::collections::BTreeMap;
use std::path::Path;

use super::error::{h5err, ioerr, OutputError, Result};
use super::frame::{DiagnosticsRow, Dtype, Frame, Group, Topology};
use super::h5io::{dataset_meta, read_array, read_attr, read_str_attr};

/// Value of the root attribute `format` of an output file.
pub const OUTPUT_FORMAT: &str = "porefrac-output";
/// Version of the output layout described in `docs/output.md`; bumped on incompatible changes.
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
    /// Frame number (0, 1, 2, … in writing order); the HDF5 group is `/frames/{index:06}`.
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

    /// HDF5 path of this frame's group.
    pub fn h5_path(&self) -> String {
        frame_path(self.index)
    }

    /// A group's summary by name.
    pub fn group(&self, name: &str) -> Option<&GroupSummary> {
        self.groups.iter().find(|g| g.name == name)
    }
}

/// HDF5 link name of frame `index` inside `/frames` (zero-padded so names sort in order up to
/// a million frames; readers sort by the `index` attribute, not by name).
pub(crate) fn frame_name(index: u64) -> String {
    format!("{index:06}")
}

/// HDF5 path of frame `index`.
pub fn frame_path(index: u64) -> String {
    format!("/frames/{}", frame_name(index))
}

/// Opens an HDF5 file without taking the HDF5 1.10 file lock, so files being written by a run
/// can be inspected (the writer opens without the lock too; see docs/output.md).
pub(crate) fn open_h5(path: &Path, write: bool) -> Result<hdf5::File> {
    if !path.exists() {
        return Err(ioerr("open", path)(std::io::Error::from(
            std::io::ErrorKind::NotFound,
        )));
    }
    let mut b = hdf5::File::with_options();
    b.with_fapl(|p| p.file_locking(false));
    let f = if write { b.open_rw(path) } else { b.open(path) };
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

/// Opens an output file read-only and checks its format and version.
pub(crate) fn open_output(path: &Path) -> Result<hdf5::File> {
    let f = open_h5(path, false)?;
    check_format(path, &f, "output", OUTPUT_FORMAT, OUTPUT_FORMAT_VERSION)?;
    Ok(f)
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
                kind: "output",
                reason: format!("group {} has unknown topology {other:?}", g.name()),
            })
        }
    })
}

/// A stored frame's summary and whether it was completely written (its `complete` attribute is
/// set last, after every dataset, so a run killed mid-frame leaves an incomplete frame).
pub(crate) struct StoredFrame {
    pub link: String,
    pub summary: FrameSummary,
    pub complete: bool,
}

/// Reads the index of every frame group under `/frames`, sorted by frame number.
pub(crate) fn read_stored_frames(path: &Path, file: &hdf5::File) -> Result<Vec<StoredFrame>> {
    let frames = match file.group("frames") {
        Ok(g) => g,
        Err(_) => return Ok(Vec::new()),
    };
    let mut out = Vec::new();
    for link in frames.member_names().map_err(h5err(path, "/frames"))? {
        let g = frames
            .group(&link)
            .map_err(h5err(path, format!("/frames/{link}")))?;
        let complete = read_attr::<u8>(path, &g, "complete")
            .map(|c| c == 1)
            .unwrap_or(false);
        let attrs = (|| -> Result<(u64, f64, u64)> {
            Ok((
                read_attr(path, &g, "index")?,
                read_attr(path, &g, "time_s")?,
                read_attr(path, &g, "step")?,
            ))
        })();
        let (index, time_s, step) = match attrs {
            Ok(a) => a,
            // A frame killed before its attributes were written is incomplete by definition.
            Err(_) if !complete => (u64::MAX, f64::NAN, 0),
            Err(e) => return Err(e),
        };
        let mut groups = Vec::new();
        if complete {
            for gname in g.member_names().map_err(h5err(path, g.name()))? {
                let gg = g
                    .group(&gname)
                    .map_err(h5err(path, format!("{}/{gname}", g.name())))?;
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
        }
        out.push(StoredFrame {
            link,
            summary: FrameSummary {
                index,
                time_s,
                step,
                groups,
            },
            complete,
        });
    }
    out.sort_by_key(|f| f.summary.index);
    Ok(out)
}

/// Summaries of the completely written frames of an output file, in order.
pub fn frame_summaries(path: &Path) -> Result<Vec<FrameSummary>> {
    let f = open_output(path)?;
    Ok(read_stored_frames(path, &f)?
        .into_iter()
        .filter(|s| s.complete)
        .map(|s| s.summary)
        .collect())
}

/// Reads frame number `index` back completely (bit-for-bit the arrays that were written).
pub fn read_frame(path: &Path, index: u64) -> Result<Frame> {
    let f = open_output(path)?;
    let stored = read_stored_frames(path, &f)?;
    let s = stored
        .into_iter()
        .find(|s| s.complete && s.summary.index == index)
        .ok_or_else(|| OutputError::Missing {
            path: path.to_path_buf(),
            what: "complete frame",
            name: index.to_string(),
        })?;
    let fg = f
        .group(&format!("frames/{}", s.link))
        .map_err(h5err(path, frame_path(index)))?;
    let mut frame = Frame::new(s.summary.time_s, s.summary.step);
    for gs in &s.summary.groups {
        let gg = fg
            .group(&gs.name)
            .map_err(h5err(path, format!("{}/{}", fg.name(), gs.name)))?;
        let mut group = Group::new(&gs.name, gs.topology.clone())?;
        for fs in &gs.fields {
            group.insert(&fs.name, read_array(path, &gg, &fs.name)?)?;
        }
        frame.add_group(group)?;
    }
    Ok(frame)
}

/// Column names of `/timeseries` other than the axis (`time_s`, `step`), in name order.
pub(crate) fn timeseries_columns(path: &Path, file: &hdf5::File) -> Result<Option<Vec<String>>> {
    let ts = match file.group("timeseries") {
        Ok(g) => g,
        Err(_) => return Ok(None),
    };
    let names = ts.member_names().map_err(h5err(path, "/timeseries"))?;
    Ok(Some(
        names
            .into_iter()
            .filter(|n| n != "time_s" && n != "step")
            .collect(),
    ))
}

/// Reads the whole diagnostics time series.
pub fn read_diagnostics(path: &Path) -> Result<Vec<DiagnosticsRow>> {
    let f = open_output(path)?;
    let Some(cols) = timeseries_columns(path, &f)? else {
        return Ok(Vec::new());
    };
    let ts = f.group("timeseries").map_err(h5err(path, "/timeseries"))?;
    let rd = |n: &str| -> Result<hdf5::Dataset> {
        ts.dataset(n)
            .map_err(h5err(path, format!("/timeseries/{n}")))
    };
    let time: Vec<f64> = rd("time_s")?
        .read_raw()
        .map_err(h5err(path, "/timeseries/time_s"))?;
    let step: Vec<u64> = rd("step")?
        .read_raw()
        .map_err(h5err(path, "/timeseries/step"))?;
    let mut columns = Vec::new();
    for c in &cols {
        let v: Vec<f64> = rd(c)?
            .read_raw()
            .map_err(h5err(path, format!("/timeseries/{c}")))?;
        columns.push(v);
    }
    // Rows are appended to every column before the flush, so lengths agree; a file killed in
    // the middle of an append is truncated to the shortest column.
    let n = columns
        .iter()
        .map(Vec::len)
        .chain([time.len(), step.len()])
        .min()
        .unwrap_or(0);
    Ok((0..n)
        .map(|i| {
            let values: BTreeMap<String, f64> = cols
                .iter()
                .zip(&columns)
                .map(|(c, v)| (c.clone(), v[i]))
                .collect();
            DiagnosticsRow::from_parts(time[i], step[i], values)
        })
        .collect())
}
