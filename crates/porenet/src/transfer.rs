//! Conservative transfer of extensive per-cell fields from an old mesh to a new one (spec §2).
//!
//! Each old cell's content is spread over its intersections with new cells of the same kind (VPs
//! → VPs; a grain's solid cells → the same grain's solid cells), in proportion to the exact
//! intersection areas, normalised by the total intersected area: so the content of old pore area
//! that is no longer pore space stays in the overlapping new VPs, and the totals are conserved to
//! round-off. Old VPs that overlap no new VP at all hand their content to the new VPs that overlap
//! their old pore region (connected component), by overlap area. Triangles whose three vertices
//! are the same symbolic vertices in both meshes (most of them: arc vertices sit on a body-fixed
//! grid) map one to one without clipping.

use crate::clip::clip_triangles;
use crate::contact::partner_code;
use crate::error::MeshError;
use crate::input::MeshInput;
use crate::mesh::{tri_centroid, Mesh};
use crate::motion::{update_positions, RemeshReason};
use crate::solid_region::VKey;
use rustc_hash::FxHashMap;
use serde::{Deserialize, Serialize};

/// Sparse old → new weights (CSR per old cell); the weights of one old cell sum to 1.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransferMap {
    /// Old VP `i` maps to `vp_to[vp_start[i]..vp_start[i+1]]`.
    pub vp_start: Vec<u32>,
    /// New VP indices.
    pub vp_to: Vec<u32>,
    /// Fractions of the old content.
    pub vp_w: Vec<f64>,
    /// Old solid cell CSR.
    pub solid_start: Vec<u32>,
    /// New solid indices.
    pub solid_to: Vec<u32>,
    /// Fractions.
    pub solid_w: Vec<f64>,
    /// Number of new VPs.
    pub n_new_vp: usize,
    /// Number of new solid cells.
    pub n_new_solid: usize,
    /// Diagnostics.
    pub report: TransferReport,
}

/// What a transfer did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransferReport {
    /// The trigger, if one was given.
    pub reason: Option<RemeshReason>,
    /// Old VPs mapped one to one onto an identical new VP.
    pub vp_identical: usize,
    /// Old VPs spread by polygon intersection.
    pub vp_clipped: usize,
    /// Old VPs with no new-VP overlap, handed to their pore region.
    pub vp_region_fallback: usize,
    /// Old VPs whose whole region vanished, handed to the nearest new VP.
    pub vp_nearest_fallback: usize,
    /// Old solid cells mapped one to one.
    pub solid_identical: usize,
    /// Old solid cells spread by intersection.
    pub solid_clipped: usize,
    /// Old solid cells with no overlap in their grain, spread over the grain's new cells.
    pub solid_fallback: usize,
    /// Triangle pairs clipped.
    pub clipped_pairs: usize,
}

/// Mesh-independent identity of a vertex (contact indices replaced by the grain pair).
fn global_key(mesh: &Mesh, k: VKey) -> u128 {
    let pack = |tag: u128, a: u32, b: u32, c: u32| {
        (tag << 96) | ((a as u128) << 64) | ((b as u128) << 32) | c as u128
    };
    match k {
        VKey::Centre(g) => pack(0, g, 0, 0),
        VKey::Arc(g, i) => pack(1, g, i, 0),
        VKey::ArcMid(g, i) => pack(2, g, i, 0),
        VKey::Chord(c, s) => {
            let c = c as usize;
            pack(
                3,
                mesh.contacts.a[c],
                partner_code(mesh.contacts.partner[c]),
                s as u32,
            )
        }
        VKey::Triple(gs) => pack(4, gs[0], gs[1], gs[2]),
        VKey::Corner(a, b) => pack(5, a as u32, b as u32, 0),
        VKey::SlotEnd(s) => pack(6, s as u32, 0, 0),
    }
}

/// Triangles of the new mesh by their three (sorted) vertex indices packed in a `u64`, in a
/// hash map. Old triangles are looked up through the old → new vertex
/// map (same mesh-independent key). (An `FxHashMap<[u128; 3], u32>` of key triples was used
/// first: Fx's weak mixing of these structured keys made long probe chains, and the lookups
/// cost as much as the whole build on the 15 000-grain specimen.)
struct TriIndex {
    map: FxHashMap<u64, u32>,
}

/// Sorted vertex triple packed in 21 bits each (meshes have far fewer than 2²¹ vertices; a
/// larger index never matches, see [`TriIndex::get`]).
fn pack_tri(t: [u32; 3]) -> Option<u64> {
    let mut t = t;
    t.sort_unstable();
    (t[2] < 1 << 21).then(|| ((t[0] as u64) << 42) | ((t[1] as u64) << 21) | t[2] as u64)
}

impl TriIndex {
    fn new(tris: &[[u32; 3]]) -> Self {
        // A triangle is fixed by its three vertices, so keys are unique and every lookup is
        // determined (no iteration over the map, so its order does not matter).
        let mut map = FxHashMap::default();
        map.reserve(tris.len());
        for (j, &t) in tris.iter().enumerate() {
            if let Some(k) = pack_tri(t) {
                map.insert(k, j as u32);
            }
        }
        TriIndex { map }
    }

    /// The new triangle whose vertices are `t` (new indices; `NONE` never matches).
    fn get(&self, t: [u32; 3]) -> Option<u32> {
        if t.contains(&crate::mesh::NONE) {
            return None;
        }
        self.map.get(&pack_tri(t)?).copied()
    }
}

/// Old vertex → new vertex with the same mesh-independent key, [`crate::mesh::NONE`] if none.
fn vertex_map(okeys: &[u128], nkeys: &[u128]) -> Vec<u32> {
    let mut by_key: FxHashMap<u128, u32> = FxHashMap::default();
    by_key.reserve(nkeys.len());
    for (j, &k) in nkeys.iter().enumerate() {
        by_key.insert(k, j as u32);
    }
    okeys
        .iter()
        .map(|k| by_key.get(k).copied().unwrap_or(crate::mesh::NONE))
        .collect()
}

fn tri_pts(m: &Mesh, t: [u32; 3]) -> [[f64; 2]; 3] {
    t.map(|v| m.vxy[v as usize])
}

/// Relative area agreement required to accept a key match as identical (both meshes compute
/// the shared vertices by the same formulas; only arc vertices differ, by round-off).
const SAME_AREA_REL: f64 = 1e-9;

/// Uniform grid over triangles' bounding boxes for candidate search.
struct TriGrid {
    x0: f64,
    y0: f64,
    inv: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl TriGrid {
    fn new(m: &Mesh, tris: &[[u32; 3]], members: &[u32], cell: f64) -> Self {
        let w = m.build.walls.expect("built mesh has walls");
        let (x0, y0) = (w.x_min - cell, w.y_min - cell);
        let inv = 1.0 / cell;
        let nx = (((w.x_max - w.x_min) * inv) as usize + 3).min(2048);
        let ny = (((w.y_max - w.y_min) * inv) as usize + 3).min(2048);
        let range = |t: [u32; 3]| {
            let p = tri_pts(m, t);
            let (mut xa, mut xb, mut ya, mut yb) = (p[0][0], p[0][0], p[0][1], p[0][1]);
            for q in &p[1..] {
                xa = xa.min(q[0]);
                xb = xb.max(q[0]);
                ya = ya.min(q[1]);
                yb = yb.max(q[1]);
            }
            let cl = |v: f64, n: usize| (v.max(0.0) as usize).min(n - 1);
            (
                cl((xa - x0) * inv, nx),
                cl((xb - x0) * inv, nx),
                cl((ya - y0) * inv, ny),
                cl((yb - y0) * inv, ny),
            )
        };
        let mut count = vec![0u32; nx * ny + 1];
        for &i in members {
            let (a, b, c, d) = range(tris[i as usize]);
            for y in c..=d {
                for x in a..=b {
                    count[y * nx + x + 1] += 1;
                }
            }
        }
        for k in 0..nx * ny {
            count[k + 1] += count[k];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; count[nx * ny] as usize];
        for &i in members {
            let (a, b, c, d) = range(tris[i as usize]);
            for y in c..=d {
                for x in a..=b {
                    let k = y * nx + x;
                    items[fill[k] as usize] = i;
                    fill[k] += 1;
                }
            }
        }
        TriGrid {
            x0,
            y0,
            inv,
            nx,
            ny,
            start: count,
            items,
        }
    }

    fn candidates(&self, p: &[[f64; 2]; 3], stamp: &mut [u32], tag: u32, out: &mut Vec<u32>) {
        out.clear();
        let (mut xa, mut xb, mut ya, mut yb) = (p[0][0], p[0][0], p[0][1], p[0][1]);
        for q in &p[1..] {
            xa = xa.min(q[0]);
            xb = xb.max(q[0]);
            ya = ya.min(q[1]);
            yb = yb.max(q[1]);
        }
        let cl = |v: f64, n: usize| (v.max(0.0) as usize).min(n - 1);
        let (a, b) = (
            cl((xa - self.x0) * self.inv, self.nx),
            cl((xb - self.x0) * self.inv, self.nx),
        );
        let (c, d) = (
            cl((ya - self.y0) * self.inv, self.ny),
            cl((yb - self.y0) * self.inv, self.ny),
        );
        for y in c..=d {
            for x in a..=b {
                let k = y * self.nx + x;
                for &i in &self.items[self.start[k] as usize..self.start[k + 1] as usize] {
                    if stamp[i as usize] != tag {
                        stamp[i as usize] = tag;
                        out.push(i);
                    }
                }
            }
        }
        out.sort_unstable();
    }
}

/// Builds the transfer weights from `old` (already moved to the geometry `new` was built from)
/// to `new`.
pub fn transfer_map(old: &Mesh, new: &Mesh) -> TransferMap {
    let okeys: Vec<u128> = old.motion.key.iter().map(|&k| global_key(old, k)).collect();
    let nkeys: Vec<u128> = new.motion.key.iter().map(|&k| global_key(new, k)).collect();
    let mut rep = TransferReport::default();

    // ---- VPs ----
    let o2n = vertex_map(&okeys, &nkeys);
    let to_new = |t: [u32; 3]| t.map(|v| o2n[v as usize]);
    let new_vp_by_key = TriIndex::new(&new.vp_tri);
    let n_old = old.n_vp();
    let mut matched_old = vec![u32::MAX; n_old];
    let mut new_taken = vec![false; new.n_vp()];
    for i in 0..n_old {
        if let Some(j) = new_vp_by_key.get(to_new(old.vp_tri[i])) {
            let (ao, an) = (old.vp_area[i], new.vp_area[j as usize]);
            if !new_taken[j as usize] && (ao - an).abs() <= SAME_AREA_REL * ao.abs().max(an.abs()) {
                matched_old[i] = j;
                new_taken[j as usize] = true;
            }
        }
    }
    let unmatched_new: Vec<u32> = (0..new.n_vp() as u32)
        .filter(|&j| !new_taken[j as usize])
        .collect();
    let cell = (2.0 * old.build.d_min.max(1e-12))
        .max((new.total_vp_area() / new.n_vp().max(1) as f64).sqrt() * 2.0);
    let grid = TriGrid::new(new, &new.vp_tri, &unmatched_new, cell);
    let mut stamp = vec![u32::MAX; new.n_vp()];
    let mut cand = Vec::new();
    // Raw intersections (new index, area) per old VP.
    let mut raw_start = vec![0u32; n_old + 1];
    let mut raw: Vec<(u32, f64)> = Vec::new();
    for i in 0..n_old {
        if matched_old[i] != u32::MAX {
            raw.push((matched_old[i], old.vp_area[i]));
            rep.vp_identical += 1;
        } else {
            let p = tri_pts(old, old.vp_tri[i]);
            grid.candidates(&p, &mut stamp, i as u32, &mut cand);
            for &j in &cand {
                let a = clip_triangles(p, tri_pts(new, new.vp_tri[j as usize]));
                rep.clipped_pairs += 1;
                if a > 0.0 {
                    raw.push((j, a));
                }
            }
            rep.vp_clipped += 1;
        }
        raw_start[i + 1] = raw.len() as u32;
    }
    // Region fallback for old VPs with no new-VP overlap.
    let needs: Vec<usize> = (0..n_old)
        .filter(|&i| {
            raw[raw_start[i] as usize..raw_start[i + 1] as usize]
                .iter()
                .map(|e| e.1)
                .sum::<f64>()
                <= 0.0
        })
        .collect();
    let mut region_targets: FxHashMap<u32, Vec<(u32, f64)>> = FxHashMap::default();
    if !needs.is_empty() {
        let mut want: Vec<u32> = needs.iter().map(|&i| old.vp_region[i]).collect();
        want.sort_unstable();
        want.dedup();
        let mut acc: FxHashMap<u32, FxHashMap<u32, f64>> = FxHashMap::default();
        for i in 0..n_old {
            let r = old.vp_region[i];
            if want.binary_search(&r).is_ok() {
                let e = acc.entry(r).or_default();
                for &(j, a) in &raw[raw_start[i] as usize..raw_start[i + 1] as usize] {
                    *e.entry(j).or_insert(0.0) += a;
                }
            }
        }
        for r in want {
            let mut v: Vec<(u32, f64)> = acc.remove(&r).unwrap_or_default().into_iter().collect();
            v.sort_unstable_by_key(|e| e.0);
            region_targets.insert(r, v);
        }
    }
    let mut map = TransferMap {
        n_new_vp: new.n_vp(),
        n_new_solid: new.n_solid(),
        ..Default::default()
    };
    map.vp_start.push(0);
    for i in 0..n_old {
        let mut list: &[(u32, f64)] = &raw[raw_start[i] as usize..raw_start[i + 1] as usize];
        let mut s: f64 = list.iter().map(|e| e.1).sum();
        let nearest;
        if s <= 0.0 {
            let r = old.vp_region[i];
            list = region_targets.get(&r).map(|v| v.as_slice()).unwrap_or(&[]);
            s = list.iter().map(|e| e.1).sum();
            if s > 0.0 {
                rep.vp_region_fallback += 1;
            } else if new.n_vp() > 0 {
                let c = old.vp_centroid(i);
                let j = nearest_cell(new, &new.vp_tri, c);
                nearest = [(j, 1.0)];
                list = &nearest;
                s = 1.0;
                rep.vp_nearest_fallback += 1;
            }
        }
        for &(j, a) in list {
            map.vp_to.push(j);
            map.vp_w.push(a / s);
        }
        map.vp_start.push(map.vp_to.len() as u32);
    }

    // ---- solid cells, grain by grain ----
    let new_solid_by_key = TriIndex::new(&new.solid_tri);
    let mut taken = vec![false; new.n_solid()];
    let mut smatch = vec![u32::MAX; old.n_solid()];
    for i in 0..old.n_solid() {
        if let Some(j) = new_solid_by_key.get(to_new(old.solid_tri[i])) {
            let (ao, an) = (old.solid_area[i], new.solid_area[j as usize]);
            if !taken[j as usize]
                && new.solid_grain[j as usize] == old.solid_grain[i]
                && (ao - an).abs() <= SAME_AREA_REL * ao.abs().max(an.abs())
            {
                smatch[i] = j;
                taken[j as usize] = true;
            }
        }
    }
    map.solid_start.push(0);
    let mut list: Vec<(u32, f64)> = Vec::new();
    for i in 0..old.n_solid() {
        list.clear();
        let g = old.solid_grain[i] as usize;
        if smatch[i] != u32::MAX {
            list.push((smatch[i], 1.0));
            rep.solid_identical += 1;
        } else {
            let p = tri_pts(old, old.solid_tri[i]);
            let (a0, b0) = if g < new.n_grains {
                (
                    new.grain_solid_start[g] as usize,
                    new.grain_solid_start[g + 1] as usize,
                )
            } else {
                (0, 0)
            };
            for j in a0..b0 {
                if taken[j] {
                    continue;
                }
                let a = clip_triangles(p, tri_pts(new, new.solid_tri[j]));
                rep.clipped_pairs += 1;
                if a > 0.0 {
                    list.push((j as u32, a));
                }
            }
            rep.solid_clipped += 1;
            if list.is_empty() {
                rep.solid_fallback += 1;
                for j in a0..b0 {
                    list.push((j as u32, new.solid_area[j].max(0.0)));
                }
                if list.iter().map(|e| e.1).sum::<f64>() <= 0.0 && new.n_solid() > 0 {
                    list.clear();
                    list.push((
                        nearest_cell(new, &new.solid_tri, old.solid_centroid(i)),
                        1.0,
                    ));
                }
            }
        }
        let s: f64 = list.iter().map(|e| e.1).sum();
        for &(j, a) in &list {
            map.solid_to.push(j);
            map.solid_w.push(a / s);
        }
        map.solid_start.push(map.solid_to.len() as u32);
    }
    map.report = rep;
    map
}

fn nearest_cell(m: &Mesh, tris: &[[u32; 3]], c: [f64; 2]) -> u32 {
    let mut best = (f64::INFINITY, 0u32);
    for (j, &t) in tris.iter().enumerate() {
        let q = tri_centroid(&m.vxy, t);
        let d = (q[0] - c[0]).powi(2) + (q[1] - c[1]).powi(2);
        if d < best.0 {
            best = (d, j as u32);
        }
    }
    best.1
}

/// Applies a transfer map to extensive fields in place: each `vp_fields[k]` must have one value
/// per old VP and becomes one value per new VP (same for `solid_fields`). Accumulation runs in
/// old-cell order, so results are deterministic.
pub fn transfer_fields(
    map: &TransferMap,
    vp_fields: &mut [Vec<f64>],
    solid_fields: &mut [Vec<f64>],
) -> Result<(), MeshError> {
    let n_old_vp = map.vp_start.len() - 1;
    let n_old_solid = map.solid_start.len() - 1;
    for (k, f) in vp_fields.iter().enumerate() {
        if f.len() != n_old_vp {
            return Err(MeshError::FieldLength {
                what: "VP",
                index: k,
                len: f.len(),
                expected: n_old_vp,
            });
        }
    }
    for (k, f) in solid_fields.iter().enumerate() {
        if f.len() != n_old_solid {
            return Err(MeshError::FieldLength {
                what: "solid",
                index: k,
                len: f.len(),
                expected: n_old_solid,
            });
        }
    }
    for f in vp_fields.iter_mut() {
        let mut out = vec![0.0; map.n_new_vp];
        for i in 0..n_old_vp {
            let v = f[i];
            for e in map.vp_start[i] as usize..map.vp_start[i + 1] as usize {
                out[map.vp_to[e] as usize] += v * map.vp_w[e];
            }
        }
        *f = out;
    }
    for f in solid_fields.iter_mut() {
        let mut out = vec![0.0; map.n_new_solid];
        for i in 0..n_old_solid {
            let v = f[i];
            for e in map.solid_start[i] as usize..map.solid_start[i + 1] as usize {
                out[map.solid_to[e] as usize] += v * map.solid_w[e];
            }
        }
        *f = out;
    }
    Ok(())
}

/// Rebuilds the mesh for the current geometry and transfers the extensive fields (e.g. liquid
/// mass, gas mass, fluid energy per VP; energy per solid cell) to it. The old mesh is first moved
/// to `input`; `reason` (from [`crate::needs_remesh`], `None` = forced) is counted in
/// [`Mesh::counters`]. Totals of every field are conserved to round-off.
pub fn remesh_and_transfer(
    mesh: &mut Mesh,
    input: &MeshInput<'_>,
    reason: Option<RemeshReason>,
    vp_fields: &mut [Vec<f64>],
    solid_fields: &mut [Vec<f64>],
) -> Result<TransferReport, MeshError> {
    for (k, f) in vp_fields.iter().enumerate() {
        if f.len() != mesh.n_vp() {
            return Err(MeshError::FieldLength {
                what: "VP",
                index: k,
                len: f.len(),
                expected: mesh.n_vp(),
            });
        }
    }
    for (k, f) in solid_fields.iter().enumerate() {
        if f.len() != mesh.n_solid() {
            return Err(MeshError::FieldLength {
                what: "solid",
                index: k,
                len: f.len(),
                expected: mesh.n_solid(),
            });
        }
    }
    update_positions(mesh, input)?;
    crate::motion::update_solid_areas(mesh);
    for i in 0..mesh.n_vp() {
        mesh.vp_area[i] = crate::mesh::tri_area(&mesh.vxy, mesh.vp_tri[i]);
    }
    let mut new = crate::build::build_mesh(input, &mesh.params)?;
    let mut map = transfer_map(mesh, &new);
    map.report.reason = reason;
    transfer_fields(&map, vp_fields, solid_fields)?;
    let mut counters = mesh.counters;
    match reason {
        Some(RemeshReason::ContactAppeared { .. }) => counters.contact_appeared += 1,
        Some(RemeshReason::ContactLost { .. }) => counters.contact_lost += 1,
        Some(RemeshReason::TriangleDegenerate { .. }) => counters.triangle_degenerate += 1,
        Some(RemeshReason::Motion { .. }) => counters.motion += 1,
        Some(RemeshReason::Forced) | None => counters.forced += 1,
    }
    new.counters = counters;
    *mesh = new;
    Ok(map.report)
}
