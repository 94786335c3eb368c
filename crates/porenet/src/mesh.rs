//! The pore mesh as compact arrays (structure of arrays) for tight flux, heat and force loops.
//!
//! Index conventions: vertices, triangles, VPs, solid cells, channels and segments are `u32`
//! indices into the arrays of one [`Mesh`]; [`NONE`] marks "no such item".

use crate::contact::{ContactList, NearPairs};
use crate::input::{MeshParams, Wall, Walls};
use crate::solid_region::VKey;
use serde::{Deserialize, Serialize};

/// Marker for a missing index (an S2S end at a triple point, an outer neighbour...).
pub const NONE: u32 = u32::MAX;

/// T2T channels: one per edge shared by two VPs (spec §2, Eq. 9).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct T2tChannels {
    /// First VP (`vp_a < vp_b`).
    pub vp_a: Vec<u32>,
    /// Second VP.
    pub vp_b: Vec<u32>,
    /// Channel length `L`: distance between the VP centroids \[m\].
    pub length: Vec<f64>,
    /// Shared edge length `e` \[m\].
    pub edge: Vec<f64>,
    /// Angle `ω` between the shared edge and the centroid line \[rad\], in `(0, π/2]`.
    pub omega: Vec<f64>,
    /// Aperture `h = γ·e·sin ω` (Eq. 9) \[m\].
    pub aperture: Vec<f64>,
    /// Shared edge end vertices.
    pub v0: Vec<u32>,
    /// Shared edge end vertices.
    pub v1: Vec<u32>,
}

/// S2S channels: one per contact line, grain–grain and grain–wall (spec §2, Eq. 8).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct S2sChannels {
    /// The contact (index into [`Mesh::contacts`]) whose normal stress sets the aperture (Eq. 8).
    pub contact: Vec<u32>,
    /// Contact-line end vertex (counter-clockwise around the contact's first grain).
    pub v0: Vec<u32>,
    /// Other contact-line end vertex.
    pub v1: Vec<u32>,
    /// VP at the `v0` end, [`NONE`] if no pore reaches that end (a triple point or wall corner).
    pub vp_a: Vec<u32>,
    /// VP at the `v1` end, or [`NONE`].
    pub vp_b: Vec<u32>,
    /// Channel length `L` = contact-line length \[m\].
    pub length: Vec<f64>,
    /// The VP whose pressure loads the contact line when both ends are [`NONE`] (the nearest
    /// pore along the contact-line graph), else [`NONE`].
    pub vp_fallback: Vec<u32>,
}

/// Grain–VP boundary segments (fluid forces, fluid–solid heat). The segment runs `v0 → v1`
/// counter-clockwise around its VP, so the grain lies on its right.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GrainSegments {
    /// The VP.
    pub vp: Vec<u32>,
    /// The grain.
    pub grain: Vec<u32>,
    /// The solid cell on the other side.
    pub solid: Vec<u32>,
    /// Start vertex.
    pub v0: Vec<u32>,
    /// End vertex.
    pub v1: Vec<u32>,
}

/// Cell–wall boundary segments (`v0 → v1` counter-clockwise around the cell).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WallSegments {
    /// The cell (VP index for [`Mesh::vp_wall`], solid index for [`Mesh::solid_wall`]).
    pub cell: Vec<u32>,
    /// The wall.
    pub wall: Vec<Wall>,
    /// Start vertex.
    pub v0: Vec<u32>,
    /// End vertex.
    pub v1: Vec<u32>,
    /// `true` if the segment lies in the injection slot (the slot ends are mesh vertices, so a
    /// segment is either wholly inside or wholly outside).
    pub in_slot: Vec<bool>,
}

/// Faces between two solid cells: inside one grain or across a contact line.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SolidFaces {
    /// First solid cell.
    pub a: Vec<u32>,
    /// Second solid cell.
    pub b: Vec<u32>,
    /// Face end vertex.
    pub v0: Vec<u32>,
    /// Face end vertex.
    pub v1: Vec<u32>,
    /// Contact index if the face lies on a contact line (grains differ), else [`NONE`].
    pub contact: Vec<u32>,
}

/// Counts of what the build found and repaired.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BuildStats {
    /// Mesh vertices.
    pub vertices: usize,
    /// Triangles (VPs + solid cells).
    pub triangles: usize,
    /// Contacts whose chord is entirely cut off by other grains (no contact line).
    pub contacts_without_line: usize,
    /// Constraint edges spade reported as crossing another one (skipped).
    pub constraint_conflicts: usize,
    /// Vertices dropped because another vertex had exactly the same position.
    pub merged_vertices: usize,
    /// Triangles whose floating-point area is ≤ 0.
    pub nonpositive_triangles: usize,
    /// S2S channels with no VP at either end.
    pub s2s_without_vp: usize,
    /// `true` if the fast path ran (grains fanned, one small CDT per pore pocket); `false` if
    /// the whole box went through one CDT (pore space with holes, e.g. loose packings).
    pub pocket_triangulation: bool,
}

/// How many remeshes each trigger caused (spec §2: "count remeshes").
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RemeshCounters {
    /// A new contact appeared.
    pub contact_appeared: u64,
    /// A contact was lost (the circles no longer cut each other).
    pub contact_lost: u64,
    /// A triangle inverted or fell below the degenerate area fraction.
    pub triangle_degenerate: u64,
    /// The accumulated motion passed its threshold.
    pub motion: u64,
    /// Remeshes requested by the caller.
    pub forced: u64,
}

impl RemeshCounters {
    /// Total number of remeshes.
    pub fn total(&self) -> u64 {
        self.contact_appeared
            + self.contact_lost
            + self.triangle_degenerate
            + self.motion
            + self.forced
    }
}

/// Motion rule of the vertices, kept from the build, grouped by kind so the per-step update runs
/// tight loops: arc vertices per grain (one rotation per grain, then a contiguous SoA loop),
/// chord ends per contact (one circle–circle intersection per contact writes both ends).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct VertexMotion {
    pub key: Vec<VKey>,
    /// Arc vertices of grain `g` are entries `arc_start[g]..arc_start[g + 1]`.
    pub arc_start: Vec<u32>,
    /// Arc vertices: vertex, and the vertex offset at build time divided by the build radius
    /// (rotated and scaled by the current radius when moving).
    pub arc_v: Vec<u32>,
    pub arc_ux: Vec<f64>,
    pub arc_uy: Vec<f64>,
    /// Grain centres: vertex, grain.
    pub centre: Vec<(u32, u32)>,
    /// Grain–grain contacts `[a, b, v0, v1]`: grains and the chord end vertices (side 0,
    /// side 1, [`NONE`] where absent), so the per-step loop needs no `Partner` match.
    pub pair: Vec<[u32; 4]>,
    /// Grain–wall contacts: grain, wall, chord end vertices.
    pub wall: Vec<(u32, Wall, [u32; 2])>,
    /// Everything else (triple points, corners, slot ends): vertex.
    pub other: Vec<u32>,
}

impl VertexMotion {
    pub(crate) fn new(
        key: Vec<VKey>,
        contacts: &ContactList,
        vxy: &[[f64; 2]],
        gx: &[f64],
        gy: &[f64],
        gr: &[f64],
    ) -> Self {
        let n = gx.len();
        let mut m = VertexMotion {
            arc_start: vec![0; n + 1],
            ..Default::default()
        };
        for k in &key {
            if let VKey::Arc(g, _) | VKey::ArcMid(g, _) = *k {
                m.arc_start[g as usize + 1] += 1;
            }
        }
        for g in 0..n {
            m.arc_start[g + 1] += m.arc_start[g];
        }
        let mut chord_v = vec![[NONE; 2]; contacts.len()];
        let na = m.arc_start[n] as usize;
        m.arc_v = vec![0; na];
        m.arc_ux = vec![0.0; na];
        m.arc_uy = vec![0.0; na];
        let mut fill = m.arc_start.clone();
        for (v, &k) in key.iter().enumerate() {
            match k {
                VKey::Arc(g, _) | VKey::ArcMid(g, _) => {
                    let g = g as usize;
                    let i = fill[g] as usize;
                    fill[g] += 1;
                    m.arc_v[i] = v as u32;
                    m.arc_ux[i] = (vxy[v][0] - gx[g]) / gr[g];
                    m.arc_uy[i] = (vxy[v][1] - gy[g]) / gr[g];
                }
                VKey::Centre(g) => m.centre.push((v as u32, g)),
                VKey::Chord(c, s) => chord_v[c as usize][s as usize] = v as u32,
                _ => m.other.push(v as u32),
            }
        }
        for (c, ends) in chord_v.iter().enumerate() {
            let a = contacts.a[c];
            match contacts.partner[c] {
                crate::contact::Partner::Grain(b) => m.pair.push([a, b, ends[0], ends[1]]),
                crate::contact::Partner::Wall(w) => m.wall.push((a, w, *ends)),
            }
        }
        m.key = key;
        m
    }
}

/// The grain and wall state the mesh was built from (for the motion trigger).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct BuildState {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub radius: Vec<f64>,
    pub theta: Vec<f64>,
    pub walls: Option<Walls>,
    pub vp_area: Vec<f64>,
    pub solid_area: Vec<f64>,
    pub near: NearPairs,
    pub d_min: f64,
}

/// The virtual pore network of one geometry: vertices, VPs, solid cells, channels, boundary
/// segments and pore regions.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Mesh {
    /// Parameters it was built with.
    pub params: MeshParams,
    /// Number of grains.
    pub n_grains: usize,
    /// Vertex positions `[x, y]` \[m\] (follow the grains between remeshes). Interleaved because
    /// every reader (triangle areas, segment lengths, the motion update) wants both coordinates
    /// of a vertex at once: one 16-byte access instead of two. Serialised as the two columns
    /// `x`, `y` (`xy_columns`), the layout checkpoints have always had.
    #[serde(with = "xy_columns")]
    pub vxy: Vec<[f64; 2]>,
    /// VP triangles, counter-clockwise vertex indices.
    pub vp_tri: Vec<[u32; 3]>,
    /// VP area \[m²\].
    pub vp_area: Vec<f64>,
    /// VP volume `V = area·t` \[m³\].
    pub vp_volume: Vec<f64>,
    /// `dV/dt` of the last [`crate::move_mesh`] (Eq. 25) [m³/s]; zero after a build.
    pub vp_dvdt: Vec<f64>,
    /// Pore region (connected component of VPs through shared edges) of each VP.
    pub vp_region: Vec<u32>,
    /// Number of pore regions.
    pub n_regions: usize,
    /// Solid cell triangles, counter-clockwise, grouped by grain.
    pub solid_tri: Vec<[u32; 3]>,
    /// Grain owning each solid cell.
    pub solid_grain: Vec<u32>,
    /// Solid cell area \[m²\].
    pub solid_area: Vec<f64>,
    /// Solid cells of grain `g` are `grain_solid_start[g]..grain_solid_start[g + 1]`.
    pub grain_solid_start: Vec<u32>,
    /// Exact area of each grain's clipped disc \[m²\] (arcs, not polygons).
    pub grain_exact_area: Vec<f64>,
    /// The contacts (grain pairs and grain–wall) of this geometry.
    pub contacts: ContactList,
    /// S2S channel of each contact, [`NONE`] if the contact has no contact line.
    pub contact_s2s: Vec<u32>,
    /// T2T channels.
    pub t2t: T2tChannels,
    /// S2S channels.
    pub s2s: S2sChannels,
    /// Grain–VP segments (grouped by VP, in VP order).
    pub grain_seg: GrainSegments,
    /// Grain segments of VP `i` are `vp_seg_start[i]..vp_seg_start[i + 1]`.
    pub vp_seg_start: Vec<u32>,
    /// VP–wall segments.
    pub vp_wall: WallSegments,
    /// Solid cell–wall segments (the grains' wall cuts).
    pub solid_wall: WallSegments,
    /// Solid–solid faces.
    pub solid_faces: SolidFaces,
    /// VPs that face the injection slot (each listed once).
    pub slot_vps: Vec<u32>,
    /// S2S channels of bottom-wall contacts whose contact line overlaps the slot: the slot feeds
    /// them directly when grains cover it (the grain's wall cut faces the reservoir).
    pub slot_s2s: Vec<u32>,
    /// Build diagnostics.
    pub stats: BuildStats,
    /// Remesh trigger counts (carried over by [`crate::remesh_and_transfer`]).
    pub counters: RemeshCounters,
    pub(crate) motion: VertexMotion,
    pub(crate) build: BuildState,
    /// Set by the last move if a contact chord vanished.
    pub(crate) lost_contact: bool,
    /// The motion rules split into vertex ranges for the parallel update, built at the first
    /// move (a cache of `motion`, so not serialised).
    #[serde(skip)]
    pub(crate) motion_split: Option<Vec<crate::motion_split::MotionPart>>,
}

impl Mesh {
    /// Number of VPs.
    pub fn n_vp(&self) -> usize {
        self.vp_tri.len()
    }

    /// Number of solid cells.
    pub fn n_solid(&self) -> usize {
        self.solid_tri.len()
    }

    /// Length of the segment between vertices `a` and `b` \[m\].
    #[inline]
    pub fn seg_length(&self, a: u32, b: u32) -> f64 {
        let (a, b) = (a as usize, b as usize);
        let ([xa, ya], [xb, yb]) = (self.vxy[a], self.vxy[b]);
        crate::mesh::len2(xb - xa, yb - ya)
    }

    /// Centroid of VP `i` \[m\].
    pub fn vp_centroid(&self, i: usize) -> [f64; 2] {
        tri_centroid(&self.vxy, self.vp_tri[i])
    }

    /// Centroid of solid cell `i` \[m\].
    pub fn solid_centroid(&self, i: usize) -> [f64; 2] {
        tri_centroid(&self.vxy, self.solid_tri[i])
    }

    /// Σ VP area \[m²\].
    pub fn total_vp_area(&self) -> f64 {
        self.vp_area.iter().sum()
    }

    /// Σ solid area \[m²\].
    pub fn total_solid_area(&self) -> f64 {
        self.solid_area.iter().sum()
    }

    /// Polygon (meshed) solid area of grain `g` \[m²\].
    pub fn grain_solid_area(&self, g: usize) -> f64 {
        let (a, b) = (
            self.grain_solid_start[g] as usize,
            self.grain_solid_start[g + 1] as usize,
        );
        self.solid_area[a..b].iter().sum()
    }
}

/// Length of the vector `(x, y)` \[m\]. Plain `sqrt(x² + y²)`: glibc's `hypot` guards against
/// overflow that mesh coordinates (~1e-3 m) cannot reach, at several times the cost.
#[inline]
pub fn len2(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// Signed area of a triangle (positive if counter-clockwise) \[m²\], from differences to the first
/// vertex so that far-from-origin coordinates lose no digits.
#[inline(always)]
pub fn tri_area(vxy: &[[f64; 2]], t: [u32; 3]) -> f64 {
    let ([x0, y0], [xb, yb], [xc, yc]) =
        (vxy[t[0] as usize], vxy[t[1] as usize], vxy[t[2] as usize]);
    0.5 * ((xb - x0) * (yc - y0) - (xc - x0) * (yb - y0))
}

/// Centroid of a triangle \[m\].
#[inline]
pub fn tri_centroid(vxy: &[[f64; 2]], t: [u32; 3]) -> [f64; 2] {
    let ([xa, ya], [xb, yb], [xc, yc]) =
        (vxy[t[0] as usize], vxy[t[1] as usize], vxy[t[2] as usize]);
    [(xa + xb + xc) / 3.0, (ya + yb + yc) / 3.0]
}

/// Serde adapter for [`Mesh::vxy`]: written as two sequences, all x then all y, so the bytes
/// (postcard concatenates a tuple's elements) are those of the former `vx`, `vy` fields and
/// existing checkpoints still load.
mod xy_columns {
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[[f64; 2]], s: S) -> Result<S::Ok, S::Error> {
        let x: Vec<f64> = v.iter().map(|p| p[0]).collect();
        let y: Vec<f64> = v.iter().map(|p| p[1]).collect();
        (x, y).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f64; 2]>, D::Error> {
        let (x, y) = <(Vec<f64>, Vec<f64>)>::deserialize(d)?;
        if x.len() != y.len() {
            return Err(D::Error::custom(format!(
                "mesh vertices: {} x but {} y coordinates",
                x.len(),
                y.len()
            )));
        }
        Ok(x.into_iter().zip(y).map(|(x, y)| [x, y]).collect())
    }
}
