//! The XDMF (version 2) description written beside `out.h5`, so ParaView's "XDMF Reader" opens
//! grains, bonds, virtual pores and solid cells over time without copying any data: the XML only
//! points at HDF5 datasets in the frame files (`out.frames/000042.h5:/grains/xy`).
//!
//! Structure: one temporal collection per group name (`grains`, `bonds`, `vps`, …), each holding
//! one uniform grid per frame with its `<Time>`. Points groups are `Polyvertex` grids (one vertex
//! cell per row, default connectivity) with point attributes; lines and triangles groups are
//! `Polyline` (2 nodes) / `Triangle` grids whose geometry is their vertex group's position
//! dataset and whose fields are cell attributes. Geometry is `XY`: both of ParaView's XDMF
//! readers pad it with z = 0 (Xdmf2 `XdmfGeometry::Update`, VTK `vtkXdmf3DataSet`), and the
//! Xdmf2 reader pads n×2 `Vector` attributes likewise. Groups with zero rows are left out
//! (an empty HDF5 data item makes the readers fail).

use std::fmt::Write as _;
use std::path::Path;

use super::atomic::write_atomic;
use super::error::Result;
use super::frame::Topology;
use super::layout::frame_file_name;
use super::reader::{FrameSummary, GroupSummary};

/// Escapes text for an XML attribute or element.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn dims(shape: &[usize]) -> String {
    shape
        .iter()
        .map(|d| d.to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

/// One `<DataItem>` pointing at `h5:/frames/…/group/field`.
fn data_item(
    out: &mut String,
    indent: &str,
    frames_dir: &str,
    frame: &FrameSummary,
    group: &str,
    field: &GroupField,
) {
    let (nt, prec) = field.dtype.xdmf();
    let _ = writeln!(
        out,
        "{indent}<DataItem Dimensions=\"{}\" NumberType=\"{nt}\" Precision=\"{prec}\" Format=\"HDF\">{}/{}:/{}/{}</DataItem>",
        dims(&field.shape),
        esc(frames_dir),
        frame_file_name(frame.index),
        group,
        field.name
    );
}

type GroupField = super::reader::FieldSummary;

/// Whether a group can be drawn in this frame (non-empty, and its vertex group non-empty).
fn drawable(frame: &FrameSummary, g: &GroupSummary) -> bool {
    if g.rows == 0 {
        return false;
    }
    match &g.topology {
        Topology::None => false,
        Topology::Points { .. } => true,
        Topology::Lines { vertices, .. } | Topology::Triangles { vertices, .. } => {
            frame.group(vertices).is_some_and(|v| v.rows > 0)
        }
    }
}

/// One uniform grid for group `g` of `frame`.
fn grid(out: &mut String, frames_dir: &str, frame: &FrameSummary, g: &GroupSummary) {
    let i = "      ";
    let _ = writeln!(
        out,
        "{i}<Grid Name=\"{}_{:06}\" GridType=\"Uniform\">",
        g.name, frame.index
    );
    let _ = writeln!(out, "{i}  <Time Value=\"{:e}\"/>", frame.time_s);
    let (center, vgroup, pos) = match &g.topology {
        Topology::Points { position } => {
            let _ = writeln!(
                out,
                "{i}  <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\" NodesPerElement=\"1\"/>",
                g.rows
            );
            ("Node", g, position.as_str())
        }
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
            let (tt, npe) = if matches!(g.topology, Topology::Lines { .. }) {
                ("Polyline", 2)
            } else {
                ("Triangle", 3)
            };
            let _ = writeln!(
                out,
                "{i}  <Topology TopologyType=\"{tt}\" NumberOfElements=\"{}\" NodesPerElement=\"{npe}\">",
                g.rows
            );
            if let Some(c) = g.field(connectivity) {
                data_item(out, &format!("{i}    "), frames_dir, frame, &g.name, c);
            }
            let _ = writeln!(out, "{i}  </Topology>");
            // `drawable` guarantees the vertex group exists.
            let vg = frame.group(vertices).unwrap_or(g);
            ("Cell", vg, position.as_str())
        }
        Topology::None => return,
    };
    let _ = writeln!(out, "{i}  <Geometry GeometryType=\"XY\">");
    if let Some(p) = vgroup.field(pos) {
        data_item(out, &format!("{i}    "), frames_dir, frame, &vgroup.name, p);
    }
    let _ = writeln!(out, "{i}  </Geometry>");
    let skip = g.topology.geometry_fields();
    for f in g.fields.iter().filter(|f| !skip.contains(&f.name.as_str())) {
        let ty = match f.shape.len() {
            1 => "Scalar",
            // n×2 f64 (forces, velocities): a 2-D vector the reader pads to 3 components.
            _ if f.shape[1] == 2 && f.dtype == super::frame::Dtype::F64 => "Vector",
            _ => "Matrix",
        };
        let _ = writeln!(
            out,
            "{i}  <Attribute Name=\"{}\" AttributeType=\"{ty}\" Center=\"{center}\">",
            f.name
        );
        data_item(out, &format!("{i}    "), frames_dir, frame, &g.name, f);
        let _ = writeln!(out, "{i}  </Attribute>");
    }
    let _ = writeln!(out, "{i}</Grid>");
}

/// The XDMF document for `frames`, whose files are in the directory `frames_dir` (relative
/// to the `.xmf`, i.e. beside it).
pub fn xdmf_document(frames_dir: &str, frames: &[FrameSummary]) -> String {
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"2.0\">\n  <Domain>\n");
    // Group names in first-appearance order, so the collections are stable across rewrites.
    let mut names: Vec<&str> = Vec::new();
    for f in frames {
        for g in &f.groups {
            if drawable(f, g) && !names.contains(&g.name.as_str()) {
                names.push(&g.name);
            }
        }
    }
    for name in names {
        let _ = writeln!(
            out,
            "    <Grid Name=\"{name}\" GridType=\"Collection\" CollectionType=\"Temporal\">"
        );
        for f in frames {
            if let Some(g) = f.group(name).filter(|g| drawable(f, g)) {
                grid(&mut out, frames_dir, f, g);
            }
        }
        out.push_str("    </Grid>\n");
    }
    out.push_str("  </Domain>\n</Xdmf>\n");
    out
}

/// Atomically (re)writes `xmf` describing `frames` stored in `frames_dir` (a directory name
/// relative to the `.xmf`).
pub fn write_xdmf(xmf: &Path, frames_dir: &str, frames: &[FrameSummary]) -> Result<()> {
    write_atomic(xmf, xdmf_document(frames_dir, frames).as_bytes())
}
