//! Full mesh construction (spec §2, "recommended construction"): clipped discs → polygons →
//! constrained Delaunay triangulation (spade) → VPs, solid cells, channels, segments, regions.

use crate::contact::{detect_contacts, ContactList, Partner};
use crate::error::MeshError;
use crate::input::{MeshInput, MeshParams, Wall};
use crate::mesh::*;
use crate::solid_region::{
    clip_grain, clip_grain_with, contact_lines, corner_position, exact_area, polygonise,
    ClipScratch, EdgeKind, PVert, Region, VKey,
};
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

/// Builds the mesh of the current geometry from scratch. Never panics: invalid input returns a
/// [`MeshError`] naming the grain or field.
pub fn build_mesh(input: &MeshInput<'_>, params: &MeshParams) -> Result<Mesh, MeshError> {
    input.validate()?;
    params.validate(&input.walls)?;
    let n = input.len();
    let r_min = input.radius.iter().cloned().fold(f64::INFINITY, f64::min);
    let d_min = if n > 0 { 2.0 * r_min } else { 0.0 };
    // A pair can close its gap by at most twice the per-grain motion threshold before the
    // motion trigger fires, so pairs within this margin are the only candidates for new contacts.
    let margin = 2.5 * params.motion_fraction * d_min;
    let (contacts, near) = detect_contacts(input, margin)?;
    let lines = contact_lines(input, &contacts);

    // Contacts of each grain (CSR).
    let mut adj_start = vec![0u32; n + 1];
    for c in 0..contacts.len() {
        adj_start[contacts.a[c] as usize + 1] += 1;
        if let Partner::Grain(b) = contacts.partner[c] {
            adj_start[b as usize + 1] += 1;
        }
    }
    for g in 0..n {
        adj_start[g + 1] += adj_start[g];
    }
    let mut fill = adj_start.clone();
    let mut adj = vec![0u32; adj_start[n] as usize];
    for c in 0..contacts.len() {
        let a = contacts.a[c] as usize;
        adj[fill[a] as usize] = c as u32;
        fill[a] += 1;
        if let Partner::Grain(b) = contacts.partner[c] {
            adj[fill[b as usize] as usize] = c as u32;
            fill[b as usize] += 1;
        }
    }

    // Exact regions and polygons, one grain per task (independent, so thread-count invariant).
    let slot = params.slot.extent();
    let step = std::f64::consts::TAU / params.n_seg as f64;
    let grid: Vec<(f64, f64)> = (0..params.n_seg)
        .map(|k| (k as f64 * step).sin_cos())
        .collect();
    // One clipper scratch per rayon task (temporaries only: the results do not depend on it).
    let per_grain: Vec<(Region, f64, Vec<PVert>)> = (0..n)
        .into_par_iter()
        .with_min_len(256)
        .map_init(ClipScratch::default, |scratch, g| {
            let cs = &adj[adj_start[g] as usize..adj_start[g + 1] as usize];
            let region = clip_grain_with(input, &contacts, &lines, g as u32, cs, scratch);
            let area = exact_area(&region, [input.x[g], input.y[g]], input.radius[g]);
            // Region vertices, the grid vertices of its arcs and the slot ends.
            let mut poly = Vec::with_capacity(region.verts.len() + params.n_seg + 2);
            polygonise(
                input,
                &contacts,
                &region,
                g as u32,
                params.n_seg,
                slot,
                &grid,
                &mut poly,
            );
            (region, area, poly)
        })
        .collect();

    // Global vertices: one per key.
    let mut vb = VertexBuilder::new(contacts.len());
    // Reserve up front: growing these by doubling was ~4 % of the build in realloc + memcpy.
    let total: usize = per_grain.iter().map(|p| p.2.len()).sum();
    vb.reserve(total + n + 8);
    let mut poly_start = vec![0u32; n + 1];
    let mut poly_ids: Vec<u32> = Vec::with_capacity(total);
    let mut centre_id = vec![NONE; n];
    for g in 0..n {
        let poly = &per_grain[g].2;
        for &(key, p) in poly {
            let id = vb.get_or_add(key, p, &contacts);
            vb.add_owner(id, g as u32);
            poly_ids.push(id);
        }
        poly_start[g + 1] = poly_ids.len() as u32;
        // The grain centre as a Steiner point gives fan-shaped solid cells instead of slivers
        // between nearly cocircular arc vertices; only if well inside the polygon.
        if poly.len() >= 3 && centre_inside(poly, [input.x[g], input.y[g]], 0.3 * input.radius[g]) {
            let id = vb.push(VKey::Centre(g as u32), [input.x[g], input.y[g]], 0);
            vb.add_owner(id, g as u32);
            centre_id[g] = id;
        }
    }
    let w = &input.walls;
    for (a, b) in [(0u8, 2u8), (1, 2), (0, 3), (1, 3)] {
        vb.get_or_add(VKey::Corner(a, b), corner_position(w, a, b), &contacts);
    }
    for (side, xs) in [(0u8, slot.0), (1u8, slot.1)] {
        vb.get_or_add(VKey::SlotEnd(side), [xs, w.y_min], &contacts);
    }

    // Wall vertices sit exactly on the wall lines (their formulas return the wall coordinate),
    // so the chains are straight; snap anyway in case a triple point drifted by round-off.
    for v in 0..vb.x.len() {
        let m = vb.walls[v];
        if m & 1 != 0 {
            vb.x[v] = w.x_min;
        }
        if m & 2 != 0 {
            vb.x[v] = w.x_max;
        }
        if m & 4 != 0 {
            vb.y[v] = w.y_min;
        }
        if m & 8 != 0 {
            vb.y[v] = w.y_max;
        }
    }
    let rep = merge_twins(&mut vb, 1e-9 * d_min.max(1e-300));
    // Polygons in merged ids, without repeated consecutive vertices.
    // Flat (one allocation, not one per grain); grain `g`'s polygon is `polys[g]`.
    let mut poly_flat: Vec<u32> = Vec::with_capacity(poly_ids.len());
    let mut flat_start = vec![0usize; n + 1];
    for g in 0..n {
        let base = poly_flat.len();
        for &v in &poly_ids[poly_start[g] as usize..poly_start[g + 1] as usize] {
            let v = rep.as_ref().map_or(v, |r| r[v as usize]);
            // `dedup`: no repeated consecutive vertex.
            if poly_flat.len() == base || poly_flat[poly_flat.len() - 1] != v {
                poly_flat.push(v);
            }
        }
        while poly_flat.len() - base > 1 && poly_flat[base] == poly_flat[poly_flat.len() - 1] {
            poly_flat.pop();
        }
        flat_start[g + 1] = poly_flat.len();
    }
    let polys: Vec<&[u32]> = (0..n)
        .map(|g| &poly_flat[flat_start[g]..flat_start[g + 1]])
        .collect();
    if let Some(r) = &rep {
        for c in centre_id.iter_mut() {
            if *c != NONE {
                *c = r[*c as usize];
            }
        }
    }
    // Wall chains: every vertex on a wall, sorted along it.
    let chains: [Vec<u32>; 4] = Wall::ALL.map(|wall| {
        let bit = 1u8 << wall as u8;
        let mut on: Vec<u32> = (0..vb.x.len() as u32)
            .filter(|&v| vb.walls[v as usize] & bit != 0)
            .collect();
        let coord = |v: u32| match wall {
            Wall::Left | Wall::Right => vb.y[v as usize],
            _ => vb.x[v as usize],
        };
        on.sort_by(|&a, &b| coord(a).total_cmp(&coord(b)).then(a.cmp(&b)));
        on
    });

    let (tri, owner) = match crate::pockets::triangulate_pockets(&vb, &polys, &centre_id, &chains) {
        Some((t, o)) => (t, Some(o)),
        None => {
            // Constraint edges: polygon edges off the walls, and the wall chains.
            let mut edges: Vec<[usize; 2]> = Vec::with_capacity(poly_ids.len() + 64);
            for ids in &polys {
                let m = ids.len();
                if m < 3 {
                    continue;
                }
                for k in 0..m {
                    let (a, b) = (ids[k], ids[(k + 1) % m]);
                    if a == b || vb.walls[a as usize] & vb.walls[b as usize] != 0 {
                        continue;
                    }
                    edges.push([a.min(b) as usize, a.max(b) as usize]);
                }
            }
            for on in &chains {
                for k in 1..on.len() {
                    let (a, b) = (on[k - 1], on[k]);
                    edges.push([a.min(b) as usize, a.max(b) as usize]);
                }
            }
            edges.sort_unstable();
            edges.dedup();
            (triangulate(&mut vb, &edges)?, None)
        }
    };
    assemble(
        input,
        params,
        contacts,
        near,
        &lines,
        per_grain,
        vb,
        owner,
        tri,
        d_min,
        (&adj_start, &adj),
    )
}

/// Exact clipped-disc area of every grain \[m²\] (no triangulation): for porosity measurements.
pub fn exact_solid_areas(input: &MeshInput<'_>) -> Result<Vec<f64>, MeshError> {
    let (contacts, _) = detect_contacts(input, 0.0)?;
    let lines = contact_lines(input, &contacts);
    let n = input.len();
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); n];
    for c in 0..contacts.len() {
        adj[contacts.a[c] as usize].push(c as u32);
        if let Partner::Grain(b) = contacts.partner[c] {
            adj[b as usize].push(c as u32);
        }
    }
    Ok((0..n)
        .map(|g| {
            let region = clip_grain(input, &contacts, &lines, g as u32, &adj[g]);
            exact_area(&region, [input.x[g], input.y[g]], input.radius[g])
        })
        .collect())
}

/// `true` if `c` is at least `margin` inside the convex CCW polygon.
fn centre_inside(poly: &[PVert], c: [f64; 2], margin: f64) -> bool {
    let m = poly.len();
    (0..m).all(|k| {
        let p = poly[k].1;
        let q = poly[(k + 1) % m].1;
        let (ex, ey) = (q[0] - p[0], q[1] - p[1]);
        let len = crate::mesh::len2(ex, ey);
        len > 0.0 && (ex * (c[1] - p[1]) - ey * (c[0] - p[0])) / len > margin
    })
}

/// Vertex set under construction.
pub(crate) struct VertexBuilder {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub key: Vec<VKey>,
    /// Bit `w` set if the vertex lies on wall `w`.
    pub walls: Vec<u8>,
    /// Grains whose solid polygon uses the vertex (up to three).
    pub owners: Vec<[u32; 3]>,
    chord: Vec<u32>,
    map: FxHashMap<VKey, u32>,
    /// Vertices merged into an identical one.
    pub merged: usize,
    /// Constraint conflicts reported by spade.
    pub conflicts: usize,
}

impl VertexBuilder {
    pub(crate) fn new(n_contacts: usize) -> Self {
        VertexBuilder {
            x: Vec::new(),
            y: Vec::new(),
            key: Vec::new(),
            walls: Vec::new(),
            owners: Vec::new(),
            chord: vec![NONE; 2 * n_contacts],
            map: FxHashMap::default(),
            merged: 0,
            conflicts: 0,
        }
    }

    fn reserve(&mut self, n: usize) {
        self.x.reserve(n);
        self.y.reserve(n);
        self.key.reserve(n);
        self.walls.reserve(n);
        self.owners.reserve(n);
    }

    fn push(&mut self, key: VKey, p: [f64; 2], walls: u8) -> u32 {
        let id = self.x.len() as u32;
        self.x.push(p[0]);
        self.y.push(p[1]);
        self.key.push(key);
        self.walls.push(walls);
        self.owners.push([NONE; 3]);
        id
    }

    /// Adds a plain vertex (unit tests of the triangulators).
    #[cfg(test)]
    pub(crate) fn push_test(&mut self, p: [f64; 2]) -> u32 {
        self.push(VKey::Centre(self.x.len() as u32), p, 0)
    }

    fn get_or_add(&mut self, key: VKey, p: [f64; 2], contacts: &ContactList) -> u32 {
        let wall_base = u32::MAX - 3;
        match key {
            VKey::Arc(..) | VKey::ArcMid(..) | VKey::Centre(..) => self.push(key, p, 0),
            VKey::Chord(c, s) => {
                let slot = 2 * c as usize + s as usize;
                if self.chord[slot] != NONE {
                    return self.chord[slot];
                }
                let walls = match contacts.partner[c as usize] {
                    Partner::Wall(w) => 1u8 << w as u8,
                    _ => 0,
                };
                let id = self.push(key, p, walls);
                self.chord[slot] = id;
                id
            }
            _ => {
                if let Some(&id) = self.map.get(&key) {
                    return id;
                }
                let walls = match key {
                    VKey::Triple(gs) => gs
                        .iter()
                        .filter(|&&g| g >= wall_base)
                        .fold(0u8, |m, &g| m | 1 << (g - wall_base)),
                    VKey::Corner(a, b) => (1u8 << a) | (1u8 << b),
                    VKey::SlotEnd(_) => 1 << Wall::Bottom as u8,
                    _ => 0,
                };
                let id = self.push(key, p, walls);
                self.map.insert(key, id);
                id
            }
        }
    }

    fn add_owner(&mut self, v: u32, g: u32) {
        let o = &mut self.owners[v as usize];
        if o.contains(&g) {
            return;
        }
        if let Some(s) = o.iter_mut().find(|s| **s == NONE) {
            *s = g;
        }
    }

    pub(crate) fn id_of(&self, key: VKey) -> u32 {
        match key {
            VKey::Chord(c, s) => self.chord[2 * c as usize + s as usize],
            _ => self.map.get(&key).copied().unwrap_or(NONE),
        }
    }
}

/// Triangles with their neighbours across edge `k` (`v_k → v_{k+1}`), [`NONE`] = outside.
pub(crate) struct Triangles {
    pub v: Vec<[u32; 3]>,
    pub nbr: Vec<[u32; 3]>,
}

/// Runs spade's bulk-loaded CDT. Vertices closer than `eps` (round-off twins such as a chord
/// end that coincides with a triple point) are merged first: spade would otherwise drop exact
/// duplicates silently (shifting indices) and see crossing constraints between near twins.
fn merge_twins(vb: &mut VertexBuilder, eps: f64) -> Option<Vec<u32>> {
    let n = vb.x.len();
    // Sweep in x order: O(n log n).
    // Sorting packed integer keys (x in `total_cmp` order, then the index) gives the order of
    // `sort_by(x.total_cmp, then index)` without a comparator reading `x` through the indices
    // (that sort was ~8 % of the build).
    let total_order_key = |x: f64| {
        let b = x.to_bits() as i64;
        ((b ^ (((b >> 63) as u64) >> 1) as i64) as u64) ^ (1u64 << 63)
    };
    let keys: Vec<u64> = (0..n).map(|v| total_order_key(vb.x[v])).collect();
    let order = bucket_order(&vb.x, &keys);
    drop(keys);
    let mut rep: Vec<u32> = (0..n as u32).collect();
    let mut any = false;
    for a in 0..n {
        let i = order[a] as usize;
        if rep[i] as usize != i {
            continue;
        }
        for &j in &order[a + 1..] {
            let j = j as usize;
            if vb.x[j] - vb.x[i] > eps {
                break;
            }
            if rep[j] as usize == j && (vb.y[j] - vb.y[i]).abs() <= eps {
                // Keep the lower index as representative.
                let (lo, hi) = (i.min(j), i.max(j));
                rep[hi] = lo as u32;
                if lo != i {
                    rep[i] = lo as u32;
                }
                any = true;
            }
        }
    }
    if any {
        // Resolve chains and compact the kept vertices in index order.
        for v in 0..n {
            let mut r = rep[v] as usize;
            while rep[r] as usize != r {
                r = rep[r] as usize;
            }
            rep[v] = r as u32;
        }
        let mut new_id = vec![NONE; n];
        let mut keep: Vec<u32> = Vec::new();
        for v in 0..n {
            if rep[v] as usize == v {
                new_id[v] = keep.len() as u32;
                keep.push(v as u32);
            }
        }
        for v in 0..n {
            rep[v] = new_id[rep[v] as usize];
        }
        vb.merged = n - keep.len();
        let old_owners = vb.owners.clone();
        let mut nb = VertexBuilder::new(0);
        for &v in &keep {
            let v = v as usize;
            nb.push(vb.key[v], [vb.x[v], vb.y[v]], vb.walls[v]);
        }
        for v in 0..n {
            let r = rep[v];
            nb.walls[r as usize] |= vb.walls[v];
            for &o in &old_owners[v] {
                if o != NONE {
                    nb.add_owner(r, o);
                }
            }
        }
        for c in vb.chord.iter_mut() {
            if *c != NONE {
                *c = rep[*c as usize];
            }
        }
        for id in vb.map.values_mut() {
            *id = rep[*id as usize];
        }
        vb.x = nb.x;
        vb.y = nb.y;
        vb.key = nb.key;
        vb.walls = nb.walls;
        vb.owners = nb.owners;
        return Some(rep);
    }
    None
}

/// Indices `0..x.len()` sorted by `(keys[i], i)`, `keys[i]` the `total_cmp` key of the finite
/// `x[i]`: a bucket sort on `x` (the bucket index `⌊(x − min)·n/(max − min)⌋` never decreases
/// as `x` grows, floating-point rounding being monotone), then a stable insertion sort by key
/// inside each bucket (about one vertex per bucket). Gives what `sort_by_key(|i| (keys[i], i))`
/// gives, in linear time for spread-out coordinates; a crowded bucket (vertices on a wall share
/// one x) falls back to a comparison sort.
fn bucket_order(x: &[f64], keys: &[u64]) -> Vec<u32> {
    let n = x.len();
    if n == 0 {
        return Vec::new();
    }
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let scale = if hi > lo { n as f64 / (hi - lo) } else { 0.0 };
    let bucket = |v: f64| (((v - lo) * scale) as usize).min(n - 1);
    let mut start = vec![0u32; n + 1];
    for &v in x {
        start[bucket(v) + 1] += 1;
    }
    for b in 0..n {
        start[b + 1] += start[b];
    }
    let mut fill = start.clone();
    let mut order = vec![0u32; n];
    for (i, &v) in x.iter().enumerate() {
        let b = bucket(v);
        order[fill[b] as usize] = i as u32;
        fill[b] += 1;
    }
    for b in 0..n {
        let part = &mut order[start[b] as usize..start[b + 1] as usize];
        if part.len() > 32 {
            part.sort_unstable_by_key(|&i| (keys[i as usize], i));
            continue;
        }
        // Stable insertion sort by key (the bucket holds its indices in increasing order).
        for k in 1..part.len() {
            let item = part[k];
            let key = keys[item as usize];
            let mut j = k;
            while j > 0 && keys[part[j - 1] as usize] > key {
                part[j] = part[j - 1];
                j -= 1;
            }
            part[j] = item;
        }
    }
    order
}

/// One constrained Delaunay triangulation of the whole box (the fallback when the pore space
/// is not a set of simple pockets).
fn triangulate(vb: &mut VertexBuilder, edges: &[[usize; 2]]) -> Result<Triangles, MeshError> {
    let nv = vb.x.len();
    // spade refuses |coordinate| below ~1e-142 (other than 0).
    let snap = |c: f64| if c.abs() < 1e-100 { 0.0 } else { c };
    let pts: Vec<Point2<f64>> = (0..nv)
        .map(|v| Point2::new(snap(vb.x[v]), snap(vb.y[v])))
        .collect();
    // spade panics only on violated invariants; a panic would be a spade bug (non-finite input
    // is excluded by validation), so it is turned into an error rather than a crash.
    let mut conflicts = 0usize;
    let cdt = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        ConstrainedDelaunayTriangulation::<Point2<f64>>::try_bulk_load_cdt(
            pts,
            edges.to_vec(),
            |_| conflicts += 1,
        )
    }))
    .map_err(|_| MeshError::Triangulation("spade panicked".into()))?
    .map_err(|e| MeshError::Triangulation(format!("{e:?}")))?;
    if cdt.num_vertices() != nv {
        return Err(MeshError::Triangulation(format!(
            "spade kept {} of {nv} vertices",
            cdt.num_vertices()
        )));
    }
    vb.conflicts = conflicts;
    let nf = cdt.num_all_faces();
    let mut face_map = vec![NONE; nf];
    let mut count = 0u32;
    for f in cdt.inner_faces() {
        face_map[f.fix().index()] = count;
        count += 1;
    }
    let mut v = Vec::with_capacity(count as usize);
    let mut nbr = Vec::with_capacity(count as usize);
    for f in cdt.inner_faces() {
        let es = f.adjacent_edges();
        let mut tv = [0u32; 3];
        let mut tn = [NONE; 3];
        for k in 0..3 {
            tv[k] = es[k].from().fix().index() as u32;
            let of = es[k].rev().face();
            tn[k] = if of.is_outer() {
                NONE
            } else {
                face_map[of.fix().index()]
            };
        }
        v.push(tv);
        nbr.push(tn);
    }
    Ok(Triangles { v, nbr })
}

#[allow(clippy::too_many_arguments)]
fn assemble(
    input: &MeshInput<'_>,
    params: &MeshParams,
    contacts: ContactList,
    near: crate::contact::NearPairs,
    lines: &[crate::solid_region::ContactLine],
    per_grain: Vec<(Region, f64, Vec<PVert>)>,
    mut vb: VertexBuilder,
    owner_given: Option<Vec<u32>>,
    tri: Triangles,
    d_min: f64,
    (adj_start, adj): (&[u32], &[u32]),
) -> Result<Mesh, MeshError> {
    let n = input.len();
    let nt = tri.v.len();
    let vxy: Vec<[f64; 2]> = vb.x.iter().zip(&vb.y).map(|(&x, &y)| [x, y]).collect();
    let t = params.thickness;

    // Classification: a triangle is a solid cell of grain g iff all three vertices belong to g's
    // convex polygon (a triangle of a convex polygon's vertices lies inside it; a pore triangle
    // always has a vertex that is not on the polygon).
    let mut owner = vec![NONE; nt];
    let given = owner_given.is_some();
    let pocket_triangulation = given;
    if let Some(o) = owner_given {
        owner = o;
    }
    for (k, tv) in tri.v.iter().enumerate().filter(|_| !given) {
        let o0 = vb.owners[tv[0] as usize];
        for &g in &o0 {
            if g != NONE
                && vb.owners[tv[1] as usize].contains(&g)
                && vb.owners[tv[2] as usize].contains(&g)
            {
                owner[k] = g;
                break;
            }
        }
    }
    // Index maps: VPs in triangle order, solids grouped by grain.
    let mut cell = vec![0u32; nt];
    let mut vp_tri = Vec::with_capacity(nt);
    let mut grain_solid_start = vec![0u32; n + 1];
    for k in 0..nt {
        if owner[k] == NONE {
            cell[k] = vp_tri.len() as u32;
            vp_tri.push(tri.v[k]);
        } else {
            grain_solid_start[owner[k] as usize + 1] += 1;
        }
    }
    for g in 0..n {
        grain_solid_start[g + 1] += grain_solid_start[g];
    }
    let n_solid = grain_solid_start[n] as usize;
    let mut solid_tri = vec![[0u32; 3]; n_solid];
    let mut solid_grain = vec![0u32; n_solid];
    let mut sfill = grain_solid_start.clone();
    for k in 0..nt {
        let g = owner[k];
        if g != NONE {
            let s = sfill[g as usize];
            sfill[g as usize] += 1;
            cell[k] = s;
            solid_tri[s as usize] = tri.v[k];
            solid_grain[s as usize] = g;
        }
    }
    let n_vp = vp_tri.len();
    let vp_area: Vec<f64> = vp_tri.iter().map(|&tv| tri_area(&vxy, tv)).collect();
    let solid_area: Vec<f64> = solid_tri.iter().map(|&tv| tri_area(&vxy, tv)).collect();
    let nonpositive = vp_area
        .iter()
        .chain(solid_area.iter())
        .filter(|&&a| a <= 0.0)
        .count();
    let vp_cen: Vec<[f64; 2]> = vp_tri.iter().map(|&tv| tri_centroid(&vxy, tv)).collect();

    // Edges of every triangle: channels and segments.
    let mut t2t = T2tChannels::default();
    let mut grain_seg = GrainSegments::default();
    let mut vp_wall = WallSegments::default();
    let mut solid_wall = WallSegments::default();
    let mut solid_faces = SolidFaces::default();
    // Capacities: a VP has at most three T2T or grain edges; a solid cell at most 1.5 faces.
    let n_face = 3 * n_solid / 2 + 1;
    solid_faces.a.reserve(n_face);
    solid_faces.b.reserve(n_face);
    solid_faces.v0.reserve(n_face);
    solid_faces.v1.reserve(n_face);
    solid_faces.contact.reserve(n_face);
    // A VP has at most three grain edges (two is typical of a pocket between grains).
    for v in [
        &mut grain_seg.vp,
        &mut grain_seg.grain,
        &mut grain_seg.solid,
        &mut grain_seg.v0,
        &mut grain_seg.v1,
    ] {
        v.reserve(2 * n_vp);
    }
    // At most 3·n_vp/2 T2T channels (three edges per VP, two VPs per channel).
    let n_t2t = 3 * n_vp / 2 + 1;
    for v in [&mut t2t.vp_a, &mut t2t.vp_b, &mut t2t.v0, &mut t2t.v1] {
        v.reserve(n_t2t);
    }
    for v in [
        &mut t2t.length,
        &mut t2t.edge,
        &mut t2t.omega,
        &mut t2t.aperture,
    ] {
        v.reserve(n_t2t);
    }
    let (slo, shi) = params.slot.extent();
    let wall_of = |a: u32, b: u32| -> Option<Wall> {
        let m = vb.walls[a as usize] & vb.walls[b as usize];
        (m != 0).then(|| Wall::from_index(m.trailing_zeros() as usize))
    };
    let mut union = UnionFind::new(n_vp);
    for k in 0..nt {
        let tv = tri.v[k];
        for e in 0..3 {
            let (a, b) = (tv[e], tv[(e + 1) % 3]);
            let nb = tri.nbr[k][e];
            let me_vp = owner[k] == NONE;
            if nb == NONE {
                let wall = wall_of(a, b).unwrap_or(Wall::Bottom);
                let in_slot = wall == Wall::Bottom
                    && [a, b]
                        .iter()
                        .all(|&v| vxy[v as usize][0] >= slo && vxy[v as usize][0] <= shi);
                let segs = if me_vp { &mut vp_wall } else { &mut solid_wall };
                segs.cell.push(cell[k]);
                segs.wall.push(wall);
                segs.v0.push(a);
                segs.v1.push(b);
                segs.in_slot.push(in_slot);
                continue;
            }
            let nb = nb as usize;
            let nb_vp = owner[nb] == NONE;
            match (me_vp, nb_vp) {
                (true, true) => {
                    if cell[k] < cell[nb] {
                        let (ia, ib) = (cell[k] as usize, cell[nb] as usize);
                        let (ca, cb) = (vp_cen[ia], vp_cen[ib]);
                        let (lx, ly) = (cb[0] - ca[0], cb[1] - ca[1]);
                        let (ex, ey) = (
                            vxy[b as usize][0] - vxy[a as usize][0],
                            vxy[b as usize][1] - vxy[a as usize][1],
                        );
                        let l = crate::mesh::len2(lx, ly);
                        let el = crate::mesh::len2(ex, ey);
                        let sin_w = if l > 0.0 && el > 0.0 {
                            ((ex * ly - ey * lx).abs() / (l * el)).min(1.0)
                        } else {
                            0.0
                        };
                        t2t.vp_a.push(ia as u32);
                        t2t.vp_b.push(ib as u32);
                        t2t.length.push(l);
                        t2t.edge.push(el);
                        t2t.omega.push(sin_w.asin());
                        t2t.aperture.push(params.gamma * el * sin_w);
                        t2t.v0.push(a);
                        t2t.v1.push(b);
                        union.union(ia, ib);
                    }
                }
                (true, false) => {
                    grain_seg.vp.push(cell[k]);
                    grain_seg.grain.push(owner[nb]);
                    grain_seg.solid.push(cell[nb]);
                    grain_seg.v0.push(a);
                    grain_seg.v1.push(b);
                }
                (false, false) => {
                    if k < nb {
                        solid_faces.a.push(cell[k]);
                        solid_faces.b.push(cell[nb]);
                        solid_faces.v0.push(a);
                        solid_faces.v1.push(b);
                        let (ga, gb) = (owner[k], owner[nb]);
                        let c = if ga != gb {
                            // The contact (lo, Grain(hi)) among lo's few contacts: what
                            // `contacts.find` returns, without the binary search.
                            let (lo, hi) = (ga.min(gb), ga.max(gb));
                            adj[adj_start[lo as usize] as usize
                                ..adj_start[lo as usize + 1] as usize]
                                .iter()
                                .copied()
                                .find(|&c| {
                                    contacts.a[c as usize] == lo
                                        && contacts.partner[c as usize] == Partner::Grain(hi)
                                })
                                .unwrap_or(NONE)
                        } else {
                            NONE
                        };
                        solid_faces.contact.push(c);
                    }
                }
                (false, true) => {}
            }
        }
    }
    // The triangles and their classification are in the cell arrays now: freed before the
    // channel and motion arrays below allocate (smaller peak, fewer fresh pages).
    drop((tri, owner, cell, vp_cen));
    let (vp_region, n_regions) = union.labels();
    let mut vp_seg_start = vec![0u32; n_vp + 1];
    for &v in &grain_seg.vp {
        vp_seg_start[v as usize + 1] += 1;
    }
    for i in 0..n_vp {
        vp_seg_start[i + 1] += vp_seg_start[i];
    }
    let mut slot_vps: Vec<u32> = (0..vp_wall.cell.len())
        .filter(|&s| vp_wall.in_slot[s])
        .map(|s| vp_wall.cell[s])
        .collect();
    slot_vps.sort_unstable();
    slot_vps.dedup();

    // Contact lines and S2S channels.
    let mut best_vp = vec![NONE; vxy.len()];
    for (i, tv) in vp_tri.iter().enumerate() {
        for &v in tv {
            let b = &mut best_vp[v as usize];
            if *b == NONE || vp_area[*b as usize] < vp_area[i] {
                *b = i as u32;
            }
        }
    }
    let mut s2s = S2sChannels::default();
    let nc = contacts.len();
    for v in [
        &mut s2s.contact,
        &mut s2s.v0,
        &mut s2s.v1,
        &mut s2s.vp_a,
        &mut s2s.vp_b,
        &mut s2s.vp_fallback,
    ] {
        v.reserve(nc);
    }
    s2s.length.reserve(nc);
    let mut contact_s2s = vec![NONE; contacts.len()];
    let mut without_line = 0usize;
    // Where each contact's line starts in its first grain's region and in its partner's: one
    // pass over the regions instead of a search of the region per contact.
    let mut line_at = vec![[NONE; 2]; nc];
    for (g, pg) in per_grain.iter().enumerate() {
        for (k, v) in pg.0.verts.iter().enumerate() {
            if let EdgeKind::Line(c) = v.edge {
                let side = usize::from(contacts.a[c as usize] as usize != g);
                let at = &mut line_at[c as usize][side];
                if *at == NONE {
                    *at = k as u32;
                }
            }
        }
    }
    for c in 0..contacts.len() {
        let a = contacts.a[c] as usize;
        let mut found = line_ends(&per_grain[a].0, line_at[c][0], &vb);
        if found.is_none() {
            if let Partner::Grain(b) = contacts.partner[c] {
                found =
                    line_ends(&per_grain[b as usize].0, line_at[c][1], &vb).map(|(p, q)| (q, p));
            }
        }
        match found {
            Some((v0, v1)) if v0 != NONE && v1 != NONE && v0 != v1 => {
                contact_s2s[c] = s2s.contact.len() as u32;
                s2s.contact.push(c as u32);
                s2s.v0.push(v0);
                s2s.v1.push(v1);
                s2s.vp_a.push(best_vp[v0 as usize]);
                s2s.vp_b.push(best_vp[v1 as usize]);
                s2s.length.push(crate::mesh::len2(
                    vxy[v1 as usize][0] - vxy[v0 as usize][0],
                    vxy[v1 as usize][1] - vxy[v0 as usize][1],
                ));
                s2s.vp_fallback.push(NONE);
            }
            _ => without_line += 1,
        }
    }
    resolve_s2s_ends(&mut s2s, &contacts, &grain_seg, n);
    let slot_s2s: Vec<u32> = (0..s2s.contact.len() as u32)
        .filter(|&k| {
            let k = k as usize;
            let (x0, x1) = (vxy[s2s.v0[k] as usize][0], vxy[s2s.v1[k] as usize][0]);
            contacts.partner[s2s.contact[k] as usize] == Partner::Wall(Wall::Bottom)
                && x0.min(x1) < shi
                && x0.max(x1) > slo
        })
        .collect();
    let s2s_without_vp = (0..s2s.contact.len())
        .filter(|&s| s2s.vp_a[s] == NONE && s2s.vp_b[s] == NONE)
        .count();

    let motion = VertexMotion::new(
        std::mem::take(&mut vb.key),
        &contacts,
        &vxy,
        input.x,
        input.y,
        input.radius,
    );
    let _ = lines;
    let grain_exact_area = per_grain.iter().map(|p| p.1).collect();
    let stats = BuildStats {
        vertices: vxy.len(),
        triangles: nt,
        contacts_without_line: without_line,
        constraint_conflicts: vb.conflicts,
        merged_vertices: vb.merged,
        nonpositive_triangles: nonpositive,
        s2s_without_vp,
        pocket_triangulation,
    };
    let vp_volume = vp_area.iter().map(|a| a * t).collect();
    Ok(Mesh {
        params: *params,
        n_grains: n,
        vp_volume,
        vp_dvdt: vec![0.0; n_vp],
        vp_region,
        n_regions,
        solid_grain,
        grain_solid_start,
        grain_exact_area,
        contacts,
        contact_s2s,
        t2t,
        s2s,
        grain_seg,
        vp_seg_start,
        vp_wall,
        solid_wall,
        solid_faces,
        slot_vps,
        slot_s2s,
        stats,
        counters: RemeshCounters::default(),
        motion,
        build: BuildState {
            x: input.x.to_vec(),
            y: input.y.to_vec(),
            radius: input.radius.to_vec(),
            theta: input.theta.to_vec(),
            walls: Some(input.walls),
            vp_area: vp_area.clone(),
            solid_area: solid_area.clone(),
            near,
            d_min,
        },
        lost_contact: false,
        motion_split: None,
        vxy,
        vp_tri,
        vp_area,
        solid_tri,
        solid_area,
    })
}

/// End vertices of the contact line that starts at region vertex `k` (CCW around the region's
/// grain), `None` if `k` is [`NONE`] (the contact has no line in this region).
fn line_ends(region: &Region, k: u32, vb: &VertexBuilder) -> Option<(u32, u32)> {
    let m = region.verts.len();
    (k != NONE).then(|| {
        let k = k as usize;
        (
            vb.id_of(region.verts[k].key),
            vb.id_of(region.verts[(k + 1) % m].key),
        )
    })
}

/// S2S ends at triple points have no pore: take the pore at the far end of a neighbouring
/// contact line that shares the vertex (the fluid path continues along it), and give every S2S
/// without any end VP a fallback VP (one bordering its grains) to load it under pressure.
fn resolve_s2s_ends(s2s: &mut S2sChannels, contacts: &ContactList, seg: &GrainSegments, n: usize) {
    let ns = s2s.contact.len();
    // The (vertex, channel) pairs sorted, by a counting sort on the vertex (channels are
    // visited in increasing order, so each vertex's entries come out sorted too: the array
    // `sort_unstable` gave, without the comparison sort).
    let nv = s2s
        .v0
        .iter()
        .chain(&s2s.v1)
        .map(|&v| v as usize + 1)
        .max()
        .unwrap_or(0);
    let mut vstart = vec![0u32; nv + 1];
    for s in 0..ns {
        vstart[s2s.v0[s] as usize + 1] += 1;
        vstart[s2s.v1[s] as usize + 1] += 1;
    }
    for v in 0..nv {
        vstart[v + 1] += vstart[v];
    }
    let mut fill = vstart.clone();
    let mut ends: Vec<(u32, u32)> = vec![(0, 0); 2 * ns];
    for s in 0..ns {
        for v in [s2s.v0[s], s2s.v1[s]] {
            let slot = &mut fill[v as usize];
            ends[*slot as usize] = (v, s as u32);
            *slot += 1;
        }
    }
    let lookup = |v: u32| vstart[v as usize] as usize..vstart[v as usize + 1] as usize;
    let (a0, b0) = (s2s.vp_a.clone(), s2s.vp_b.clone());
    for s in 0..ns {
        for end in 0..2 {
            let (v, cur) = if end == 0 {
                (s2s.v0[s], a0[s])
            } else {
                (s2s.v1[s], b0[s])
            };
            if cur != NONE {
                continue;
            }
            let mut pick = NONE;
            for &(_, o) in &ends[lookup(v)] {
                let o = o as usize;
                if o == s {
                    continue;
                }
                let far = if s2s.v0[o] == v { b0[o] } else { a0[o] };
                if far != NONE && (pick == NONE || far < pick) {
                    pick = far;
                }
            }
            if end == 0 {
                s2s.vp_a[s] = pick;
            } else {
                s2s.vp_b[s] = pick;
            }
        }
    }
    // Fallback VP: the first VP bordering the nearest grain (breadth-first over the contact
    // graph from the contact's grains) that borders any VP. Grains fully enclosed by contacts
    // (common at 5 % porosity) thus see the pressure of the closest pore.
    let mut first_vp = vec![NONE; n];
    for k in 0..seg.vp.len() {
        let g = seg.grain[k] as usize;
        if first_vp[g] == NONE {
            first_vp[g] = seg.vp[k];
        }
    }
    // The contact graph, built only if some channel needs it.
    let needed = (0..ns).any(|s| s2s.vp_a[s] == NONE && s2s.vp_b[s] == NONE);
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); if needed { n } else { 0 }];
    for c in (0..contacts.len()).filter(|_| needed) {
        if let Partner::Grain(b) = contacts.partner[c] {
            adj[contacts.a[c] as usize].push(b);
            adj[b as usize].push(contacts.a[c]);
        }
    }
    let mut seen = vec![u32::MAX; n];
    let mut queue = std::collections::VecDeque::new();
    for s in 0..ns {
        if s2s.vp_a[s] != NONE || s2s.vp_b[s] != NONE {
            continue;
        }
        let c = s2s.contact[s] as usize;
        queue.clear();
        let mut start = vec![contacts.a[c]];
        if let Partner::Grain(b) = contacts.partner[c] {
            start.push(b);
        }
        for &g in &start {
            seen[g as usize] = s as u32;
            queue.push_back(g);
        }
        let mut found = NONE;
        while let Some(g) = queue.pop_front() {
            if first_vp[g as usize] != NONE {
                found = first_vp[g as usize];
                break;
            }
            for &h in &adj[g as usize] {
                if seen[h as usize] != s as u32 {
                    seen[h as usize] = s as u32;
                    queue.push_back(h);
                }
            }
        }
        s2s.vp_fallback[s] = found;
    }
}

/// Union–find with path halving; labels are assigned in order of first VP, so deterministic.
struct UnionFind {
    p: Vec<u32>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        UnionFind {
            p: (0..n as u32).collect(),
        }
    }
    fn find(&mut self, mut a: usize) -> usize {
        while self.p[a] as usize != a {
            let g = self.p[self.p[a] as usize];
            self.p[a] = g;
            a = g as usize;
        }
        a
    }
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            self.p[hi] = lo as u32;
        }
    }
    fn labels(mut self) -> (Vec<u32>, usize) {
        let n = self.p.len();
        let mut label = vec![NONE; n];
        let mut out = vec![0u32; n];
        let mut k = 0u32;
        for i in 0..n {
            let r = self.find(i);
            if label[r] == NONE {
                label[r] = k;
                k += 1;
            }
            out[i] = label[r];
        }
        (out, k as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The bucket sort of the twin sweep gives exactly the comparison sort's order by
    /// (x in `total_cmp` order, index): spread coordinates, repeated values (vertices on a
    /// wall), a crowded bucket (> 32 equal values), ±0 and a lone outlier.
    #[test]
    fn bucket_order_matches_the_comparison_sort() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let key = |x: f64| {
            let b = x.to_bits() as i64;
            ((b ^ (((b >> 63) as u64) >> 1) as i64) as u64) ^ (1u64 << 63)
        };
        for case in 0..40 {
            let n = 1 + case * 37;
            let mut x: Vec<f64> = (0..n).map(|_| 0.03 * rng.random::<f64>()).collect();
            for k in (0..n).step_by(7) {
                x[k] = 0.0; // a wall
            }
            if case % 3 == 0 {
                x[0] = -0.0;
                x[n - 1] = 1e3; // outlier: most values share a few buckets
            }
            let keys: Vec<u64> = x.iter().map(|&v| key(v)).collect();
            let mut want: Vec<u32> = (0..n as u32).collect();
            want.sort_by(|&a, &b| x[a as usize].total_cmp(&x[b as usize]).then(a.cmp(&b)));
            assert_eq!(bucket_order(&x, &keys), want, "case {case}");
        }
    }
}
