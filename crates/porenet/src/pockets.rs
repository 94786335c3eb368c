//! Fast path of the triangulation: grain polygons are fanned directly (they are convex) and only
//! the pore pockets go through spade, one small constrained Delaunay triangulation per pocket
//! (independent, so they run in parallel). A CDT restricted to a region bounded by constraints
//! is the CDT of that region, so the VPs are the same as with one CDT of the whole box; the
//! saving is the grain interiors (most of the box at 5 % porosity) and the cost of one large
//! triangulation. Pockets with holes (loose packings, where the pore space surrounds grains)
//! or any anomaly return `None` and the caller falls back to the single CDT of the box.

use crate::build::{Triangles, VertexBuilder};
use crate::mesh::NONE;
use rayon::prelude::*;
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

fn common_other(vb: &VertexBuilder, a: u32, b: u32, g: u32) -> bool {
    let (oa, ob) = (&vb.owners[a as usize], &vb.owners[b as usize]);
    oa.iter().any(|&h| h != NONE && h != g && ob.contains(&h))
}

fn common_any(vb: &VertexBuilder, a: u32, b: u32) -> bool {
    let (oa, ob) = (&vb.owners[a as usize], &vb.owners[b as usize]);
    oa.iter().any(|&h| h != NONE && ob.contains(&h))
}

/// `chains[w]`: the vertices on wall `w` sorted along it (x for bottom/top, y for left/right).
pub(crate) fn triangulate_pockets(
    vb: &VertexBuilder,
    polys: &[&[u32]],
    centre_id: &[u32],
    chains: &[Vec<u32>; 4],
) -> Option<(Triangles, Vec<u32>)> {
    let nv = vb.x.len();
    // About two triangles per vertex (Euler); reserved to avoid regrowth.
    let mut tv: Vec<[u32; 3]> = Vec::with_capacity(2 * nv + 8);
    let mut owner: Vec<u32> = Vec::with_capacity(2 * nv + 8);
    // Centre fans: first triangle and triangle count (their inner edges are paired directly).
    let mut fans: Vec<(u32, u32)> = Vec::with_capacity(polys.len());
    // Solid cells: fans of the convex polygons, from the centre if it is a vertex, else from a
    // vertex off the walls (the bottom wall edge may hold collinear slot ends).
    for (g, ids) in polys.iter().enumerate() {
        let m = ids.len();
        if m < 3 {
            continue;
        }
        if centre_id[g] != NONE {
            fans.push((tv.len() as u32, m as u32));
            for k in 0..m {
                tv.push([centre_id[g], ids[k], ids[(k + 1) % m]]);
                owner.push(g as u32);
            }
        } else {
            let apex = (0..m)
                .find(|&k| vb.walls[ids[k] as usize] == 0)
                .unwrap_or(0);
            for j in 1..m - 1 {
                tv.push([ids[apex], ids[(apex + j) % m], ids[(apex + j + 1) % m]]);
                owner.push(g as u32);
            }
        }
    }
    // Pore boundary: directed edges with the pore on the left.
    let mut next = vec![NONE; nv];
    let mut ok = true;
    let mut add = |a: u32, b: u32, next: &mut Vec<u32>| {
        if next[a as usize] != NONE {
            ok = false;
        }
        next[a as usize] = b;
    };
    for (g, ids) in polys.iter().enumerate() {
        let m = ids.len();
        if m < 3 {
            continue;
        }
        for k in 0..m {
            let (a, b) = (ids[k], ids[(k + 1) % m]);
            if a == b
                || vb.walls[a as usize] & vb.walls[b as usize] != 0
                || common_other(vb, a, b, g as u32)
            {
                continue;
            }
            add(b, a, &mut next);
        }
    }
    // Box boundary, counter-clockwise: bottom +x, right +y, top −x, left −y.
    for (w, ch) in chains.iter().enumerate() {
        for k in 1..ch.len() {
            let (a, b) = (ch[k - 1], ch[k]);
            if a == b || common_any(vb, a, b) {
                continue;
            }
            match w {
                1 | 2 => add(a, b, &mut next), // right (ascending y), bottom (ascending x)
                _ => add(b, a, &mut next),     // left, top: descending
            }
        }
    }
    if !ok {
        return None;
    }
    // Trace the loops; every loop must be a counter-clockwise simple pocket (no holes). Loops
    // are stored flat (pocket `k` is `loop_v[loop_start[k]..loop_start[k + 1]]`): one
    // allocation instead of one per pocket.
    let mut visited = vec![false; nv];
    let mut loop_v: Vec<u32> = Vec::with_capacity(nv);
    let mut loop_start: Vec<usize> = vec![0];
    for s in 0..nv {
        if next[s] == NONE || visited[s] {
            continue;
        }
        let first = loop_v.len();
        let mut v = s as u32;
        loop {
            if visited[v as usize] {
                if v as usize != s {
                    return None; // two loops through one vertex
                }
                break;
            }
            visited[v as usize] = true;
            loop_v.push(v);
            v = next[v as usize];
            if v == NONE {
                return None;
            }
        }
        let lp = &loop_v[first..];
        let (x0, y0) = (vb.x[lp[0] as usize], vb.y[lp[0] as usize]);
        let mut area = 0.0;
        for k in 1..lp.len().saturating_sub(1) {
            let (a, b) = (lp[k] as usize, lp[k + 1] as usize);
            area += (vb.x[a] - x0) * (vb.y[b] - y0) - (vb.x[b] - x0) * (vb.y[a] - y0);
        }
        if lp.len() < 3 || area <= 0.0 {
            return None;
        }
        loop_start.push(loop_v.len());
    }
    // One CDT per pocket, in parallel over chunks of pockets (each chunk appends its pockets'
    // triangles to its own vector, concatenated in chunk order: the same triangles in the same
    // order for any thread count); a chunk is `None` on any conflict.
    let n_loops = loop_start.len() - 1;
    let ids: Vec<u32> = (0..n_loops as u32).collect();
    let pocket_tris: Vec<Option<Vec<[u32; 3]>>> = ids
        .par_chunks(64)
        .map(|ch| {
            let first = ch.first().map_or(0, |&k| loop_start[k as usize]);
            let last = ch.last().map_or(0, |&k| loop_start[k as usize + 1]);
            let mut out = Vec::with_capacity(last - first);
            for &k in ch {
                let lp = &loop_v[loop_start[k as usize]..loop_start[k as usize + 1]];
                if !pocket_cdt_into(vb, lp, &mut out) {
                    return None;
                }
            }
            Some(out)
        })
        .collect();
    for p in pocket_tris {
        for t in p? {
            tv.push(t);
            owner.push(NONE);
        }
    }
    // Adjacency. The inner edges of a centre fan `[c, p_k, p_k+1]` pair triangle k's edge
    // `c → p_k` with triangle k − 1's `p_k → c` directly, if the centre is in no other triangle
    // and no `p_k` repeats (so no other triangle holds such an edge; a repeat is an edge used
    // twice, `None`, as below). The other edges are grouped by their lower vertex (CSR; an
    // entry holds the higher vertex and `2·(3·triangle + edge) + direction`, direction 1 for
    // lower → higher) and matched within each vertex's short list, scanned in vertex order
    // (cache-friendly: the earlier search of each partner's out-edges read a random list per
    // edge). An undirected edge used in both directions must be used exactly once in each
    // (else the pockets overlap: `None`, as an edge used twice in one direction, or a partner
    // claimed twice, was before); used in one direction only it is a boundary edge (`NONE`).
    let nt = tv.len();
    // `centre[c]`: 1 if c is the centre of exactly one fan and in no other triangle (its
    // edges are then all inner edges of that fan). The triangles' vertices are the centres, the
    // polygon vertices and the wall-chain vertices (pocket loops run along polygon and chain
    // edges), so such a c is none of the latter and the centre of no other fan.
    let mut centre = vec![0u8; nv];
    for &(t0, _) in &fans {
        let c = &mut centre[tv[t0 as usize][0] as usize];
        *c = (*c + 1).min(2);
    }
    for &v in polys
        .iter()
        .flat_map(|p| p.iter())
        .chain(chains.iter().flatten())
    {
        centre[v as usize] = 2;
    }
    let exclusive = |t0: u32| centre[tv[t0 as usize][0] as usize] == 1;
    let mut start = vec![0u32; nv + 1];
    let mut degenerate = false;
    matched_edges(&tv, &fans, exclusive, |ti, k| {
        let (a, b) = (tv[ti][k], tv[ti][(k + 1) % 3]);
        degenerate |= a == b;
        start[a.min(b) as usize + 1] += 1;
    });
    if degenerate {
        return None;
    }
    for v in 0..nv {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut ent = vec![(0u32, 0u32); start[nv] as usize];
    matched_edges(&tv, &fans, exclusive, |ti, k| {
        let (a, b) = (tv[ti][k], tv[ti][(k + 1) % 3]);
        let lo = a.min(b) as usize;
        ent[fill[lo] as usize] = (a.max(b), 2 * (3 * ti as u32 + k as u32) + (a < b) as u32);
        fill[lo] += 1;
    });
    drop(fill);
    let mut nbr = vec![[NONE; 3]; nt];
    // Repeated rim vertices of one fan: `seen[p]` holds the last fan (index + 1) that had `p`.
    let mut seen = vec![0u32; nv];
    for (f, &(t0, m)) in fans.iter().enumerate() {
        let (t0, m) = (t0 as usize, m as usize);
        if !exclusive(t0 as u32) {
            continue;
        }
        for k in 0..m {
            let p = tv[t0 + k][1] as usize;
            if seen[p] == f as u32 + 1 {
                return None; // `c → p` used twice
            }
            seen[p] = f as u32 + 1;
            let prev = t0 + (k + m - 1) % m;
            nbr[t0 + k][0] = prev as u32;
            nbr[prev][2] = (t0 + k) as u32;
        }
    }
    drop(seen);
    for v in 0..nv {
        let list = &mut ent[start[v] as usize..start[v + 1] as usize];
        // Entries of one undirected edge next to each other (by higher vertex).
        // Insertion sort: the lists hold a few entries (a library sort's set-up cost more).
        for i in 1..list.len() {
            let x = list[i];
            let mut j = i;
            while j > 0 && list[j - 1].0 > x.0 {
                list[j] = list[j - 1];
                j -= 1;
            }
            list[j] = x;
        }
        let mut i = 0;
        while i < list.len() {
            let hi = list[i].0;
            let mut j = i + 1;
            while j < list.len() && list[j].0 == hi {
                j += 1;
            }
            let group = &list[i..j];
            let up = group.iter().filter(|e| e.1 & 1 == 1).count();
            let down = group.len() - up;
            if up > 0 && down > 0 {
                if up != 1 || down != 1 {
                    return None;
                }
                let (e0, e1) = (group[0].1 >> 1, group[1].1 >> 1);
                let (t0, k0) = ((e0 / 3) as usize, (e0 % 3) as usize);
                let (t1, k1) = ((e1 / 3) as usize, (e1 % 3) as usize);
                nbr[t0][k0] = t1 as u32;
                nbr[t1][k1] = t0 as u32;
            }
            i = j;
        }
    }
    Some((Triangles { v: tv, nbr }, owner))
}

/// Calls `f(triangle, edge)` for every triangle edge that the adjacency matches through its
/// CSR: all but the inner edges of the fans (`fans`: first triangle, count) for which
/// `exclusive` holds, of which only edge 1 (the rim) is matched.
fn matched_edges(
    tv: &[[u32; 3]],
    fans: &[(u32, u32)],
    exclusive: impl Fn(u32) -> bool,
    mut f: impl FnMut(usize, usize),
) {
    #[inline(always)]
    fn all(lo: usize, hi: usize, f: &mut impl FnMut(usize, usize)) {
        for ti in lo..hi {
            for k in 0..3 {
                f(ti, k);
            }
        }
    }
    let mut cursor = 0;
    for &(t0, m) in fans {
        let (lo, hi) = (t0 as usize, (t0 + m) as usize);
        all(cursor, lo, &mut f);
        if exclusive(t0) {
            for ti in lo..hi {
                f(ti, 1);
            }
        } else {
            all(lo, hi, &mut f);
        }
        cursor = hi;
    }
    all(cursor, tv.len(), &mut f);
}

/// CDT of one pocket (a CCW simple polygon of global vertex ids): appends the triangles inside
/// it to `out` and returns `true`, or returns `false` (and appends nothing) on a conflict.
fn pocket_cdt_into(vb: &VertexBuilder, lp: &[u32], out: &mut Vec<[u32; 3]>) -> bool {
    let m = lp.len();
    if m == 3 {
        out.push([lp[0], lp[1], lp[2]]);
        return true;
    }
    if m == 4 && quad_into(vb, lp, out) {
        return true;
    }
    if m <= SMALL_POCKET && small_cdt_into(vb, lp, out) {
        return true;
    }
    match spade_cdt(vb, lp) {
        Some(t) => {
            out.extend_from_slice(&t);
            true
        }
        None => false,
    }
}

/// CDT of one pocket by spade (bulk-loaded), keeping the faces inside the pocket.
fn spade_cdt(vb: &VertexBuilder, lp: &[u32]) -> Option<Vec<[u32; 3]>> {
    let m = lp.len();
    let pts: Vec<Point2<f64>> = lp
        .iter()
        .map(|&v| Point2::new(vb.x[v as usize], vb.y[v as usize]))
        .collect();
    let edges: Vec<[usize; 2]> = (0..m).map(|k| [k, (k + 1) % m]).collect();
    let mut conflicts = 0usize;
    let cdt = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        ConstrainedDelaunayTriangulation::<Point2<f64>>::try_bulk_load_cdt(pts, edges, |_| {
            conflicts += 1
        })
    }))
    .ok()?
    .ok()?;
    if conflicts > 0 || cdt.num_vertices() != m {
        return None;
    }
    let mut out = Vec::with_capacity(m - 2);
    for f in cdt.inner_faces() {
        let vs = f.vertices().map(|v| v.fix().index());
        let c = vs.iter().fold([0.0, 0.0], |acc, &i| {
            [
                acc[0] + vb.x[lp[i] as usize] / 3.0,
                acc[1] + vb.y[lp[i] as usize] / 3.0,
            ]
        });
        if inside(vb, lp, c) {
            out.push(vs.map(|i| lp[i]));
        }
    }
    // A simple polygon of m vertices has m − 2 triangles.
    (out.len() == m - 2).then_some(out)
}

/// Constrained Delaunay triangulation of a quadrilateral pocket without spade (most pockets of a
/// dense specimen have 3–5 vertices, and a spade triangulation per pocket is mostly allocation):
/// the diagonal whose two triangles are counter-clockwise, the Delaunay one if both are.
/// `false` (→ spade, nothing appended) when the floating-point orientation cannot decide.
fn quad_into(vb: &VertexBuilder, lp: &[u32], out: &mut Vec<[u32; 3]>) -> bool {
    let p = |i: usize| [vb.x[lp[i] as usize], vb.y[lp[i] as usize]];
    let orient = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
    };
    let (a, b, c, d) = (p(0), p(1), p(2), p(3));
    let ac_ok = orient(a, b, c) > 0.0 && orient(a, c, d) > 0.0;
    let bd_ok = orient(b, c, d) > 0.0 && orient(b, d, a) > 0.0;
    let ac = [[lp[0], lp[1], lp[2]], [lp[0], lp[2], lp[3]]];
    let bd = [[lp[1], lp[2], lp[3]], [lp[1], lp[3], lp[0]]];
    let pick = match (ac_ok, bd_ok) {
        (true, false) => ac,
        (false, true) => bd,
        (true, true) => {
            // In-circle test of d against the circumcircle of (a, b, c), relative to d.
            let (ax, ay) = (a[0] - d[0], a[1] - d[1]);
            let (bx, by) = (b[0] - d[0], b[1] - d[1]);
            let (cx, cy) = (c[0] - d[0], c[1] - d[1]);
            let det = (ax * ax + ay * ay) * (bx * cy - cx * by)
                - (bx * bx + by * by) * (ax * cy - cx * ay)
                + (cx * cx + cy * cy) * (ax * by - bx * ay);
            if det > 0.0 {
                bd
            } else {
                ac
            }
        }
        (false, false) => return false,
    };
    out.extend_from_slice(&pick);
    true
}

/// Largest pocket triangulated by [`small_cdt_into`] (its ear search is O(m³)); larger ones go to
/// spade.
const SMALL_POCKET: usize = 32;

/// Orientation of `(a, b, c)`: > 0 if counter-clockwise.
#[inline]
fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
}

/// `> 0` if `d` lies inside the circumcircle of the counter-clockwise triangle `(a, b, c)`
/// (coordinates relative to `d` keep the digits of far-from-origin points).
#[inline]
fn in_circle(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> f64 {
    let (ax, ay) = (a[0] - d[0], a[1] - d[1]);
    let (bx, by) = (b[0] - d[0], b[1] - d[1]);
    let (cx, cy) = (c[0] - d[0], c[1] - d[1]);
    (ax * ax + ay * ay) * (bx * cy - cx * by) - (bx * bx + by * by) * (ax * cy - cx * ay)
        + (cx * cx + cy * cy) * (ax * by - bx * ay)
}

/// Constrained Delaunay triangulation of a small simple CCW pocket without spade: ear clipping
/// gives a triangulation of the polygon, Lawson flips of its diagonals make every diagonal
/// locally Delaunay, which makes it the CDT of the polygon (the polygon edges are the
/// constraints). Most pockets of a dense specimen have 5–12 vertices, and a spade bulk load per
/// pocket was a fifth of the build (mostly allocation and set-up). Fixed-size stack arrays, no
/// allocation but the result. `None` (→ spade) when floating-point orientation cannot find an
/// ear or the flips do not settle (round-off on nearly cocircular points).
#[cfg(test)]
fn small_cdt(vb: &VertexBuilder, lp: &[u32]) -> Option<Vec<[u32; 3]>> {
    let mut out = Vec::new();
    small_cdt_into(vb, lp, &mut out).then_some(out)
}

/// `small_cdt` appending to `out`; `false` (nothing appended) where it returns `None`.
fn small_cdt_into(vb: &VertexBuilder, lp: &[u32], out: &mut Vec<[u32; 3]>) -> bool {
    small_cdt_tris(vb, lp).is_some_and(|(tri, nt)| {
        out.extend(tri[..nt].iter().map(|t| t.map(|i| lp[i as usize])));
        true
    })
}

/// The triangles of [`small_cdt_into`] in local indices (`tri[..nt]`), on the stack.
fn small_cdt_tris(vb: &VertexBuilder, lp: &[u32]) -> Option<([[u8; 3]; SMALL_POCKET], usize)> {
    let m = lp.len();
    debug_assert!((3..=SMALL_POCKET).contains(&m));
    let mut p = [[0.0f64; 2]; SMALL_POCKET];
    for (k, &v) in lp.iter().enumerate() {
        p[k] = [vb.x[v as usize], vb.y[v as usize]];
    }
    // Ear clipping over the remaining vertices (local indices).
    let mut rem = [0u8; SMALL_POCKET];
    for (k, r) in rem.iter_mut().enumerate().take(m) {
        *r = k as u8;
    }
    let mut nr = m;
    let mut tri = [[0u8; 3]; SMALL_POCKET];
    let mut nt = 0;
    while nr > 3 {
        let ear = (0..nr).find(|&i| {
            let (a, b, c) = (
                rem[(i + nr - 1) % nr] as usize,
                rem[i] as usize,
                rem[(i + 1) % nr] as usize,
            );
            orient(p[a], p[b], p[c]) > 0.0
                && rem[..nr].iter().all(|&q| {
                    let q = q as usize;
                    q == a
                        || q == b
                        || q == c
                        || !(orient(p[a], p[b], p[q]) >= 0.0
                            && orient(p[b], p[c], p[q]) >= 0.0
                            && orient(p[c], p[a], p[q]) >= 0.0)
                })
        })?;
        tri[nt] = [rem[(ear + nr - 1) % nr], rem[ear], rem[(ear + 1) % nr]];
        nt += 1;
        rem.copy_within(ear + 1..nr, ear);
        nr -= 1;
    }
    if orient(p[rem[0] as usize], p[rem[1] as usize], p[rem[2] as usize]) <= 0.0 {
        return None;
    }
    tri[nt] = [rem[0], rem[1], rem[2]];
    nt += 1;
    // Lawson flips: a diagonal (not a polygon edge) whose opposite vertex lies inside the
    // circumcircle is flipped while the quadrilateral is strictly convex.
    let boundary = |a: u8, b: u8| {
        let (a, b) = (a as usize, b as usize);
        (a + 1) % m == b || (b + 1) % m == a
    };
    // `edge_tri[a][b]`: the triangle holding the directed edge a → b (each directed edge is in
    // exactly one triangle: ear clipping and flips keep the triangulation combinatorially
    // valid), so the triangle across an edge is a table read, not a search over all triangles.
    const NO_TRI: u8 = u8::MAX;
    let mut edge_tri = [[NO_TRI; SMALL_POCKET]; SMALL_POCKET];
    for (t, tr) in tri[..nt].iter().enumerate() {
        for e in 0..3 {
            edge_tri[tr[e] as usize][tr[(e + 1) % 3] as usize] = t as u8;
        }
    }
    let mut flips = 0usize;
    let max_flips = 4 * m * m;
    loop {
        let mut changed = false;
        for t in 0..nt {
            for e in 0..3 {
                let (a, b, c) = (tri[t][e], tri[t][(e + 1) % 3], tri[t][(e + 2) % 3]);
                if boundary(a, b) {
                    continue;
                }
                // The triangle on the other side holds the edge as b → a.
                let u = edge_tri[b as usize][a as usize];
                if u == NO_TRI {
                    return None;
                }
                let u = u as usize;
                let f = (0..3).find(|&f| tri[u][f] == b && tri[u][(f + 1) % 3] == a)?;
                let d = tri[u][(f + 2) % 3];
                let (pa, pb, pc, pd) = (p[a as usize], p[b as usize], p[c as usize], p[d as usize]);
                if in_circle(pa, pb, pc, pd) > 0.0
                    && orient(pa, pd, pc) > 0.0
                    && orient(pd, pb, pc) > 0.0
                {
                    tri[t] = [a, d, c];
                    tri[u] = [d, b, c];
                    for (k, tr) in [(t, tri[t]), (u, tri[u])] {
                        for e in 0..3 {
                            edge_tri[tr[e] as usize][tr[(e + 1) % 3] as usize] = k as u8;
                        }
                    }
                    edge_tri[a as usize][b as usize] = NO_TRI;
                    edge_tri[b as usize][a as usize] = NO_TRI;
                    changed = true;
                    flips += 1;
                    if flips > max_flips {
                        return None;
                    }
                    break;
                }
            }
        }
        if !changed {
            break;
        }
    }
    Some((tri, nt))
}

/// Crossing-number point-in-polygon test.
fn inside(vb: &VertexBuilder, lp: &[u32], p: [f64; 2]) -> bool {
    let m = lp.len();
    let mut c = false;
    for k in 0..m {
        let (a, b) = (lp[k] as usize, lp[(k + 1) % m] as usize);
        let (ax, ay, bx, by) = (vb.x[a], vb.y[a], vb.x[b], vb.y[b]);
        if (ay > p[1]) != (by > p[1]) {
            let x = ax + (p[1] - ay) / (by - ay) * (bx - ax);
            if p[0] < x {
                c = !c;
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Canonical form of a triangle set: each triangle rotated to start at its smallest vertex.
    fn canon(mut t: Vec<[u32; 3]>) -> Vec<[u32; 3]> {
        for x in t.iter_mut() {
            let k = (0..3).min_by_key(|&k| x[k]).unwrap();
            *x = [x[k], x[(k + 1) % 3], x[(k + 2) % 3]];
        }
        t.sort_unstable();
        t
    }

    /// The hand-written pocket CDT must be spade's: random star-shaped (hence simple, and
    /// often non-convex) pockets of 3..=32 vertices in general position, where the CDT is
    /// unique, give the identical triangle set.
    #[test]
    fn small_cdt_matches_spade_on_random_pockets() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let mut handled = 0;
        for case in 0..400 {
            let m = 3 + case % (SMALL_POCKET - 2);
            let mut ang: Vec<f64> = (0..m)
                .map(|_| rng.random::<f64>() * std::f64::consts::TAU)
                .collect();
            ang.sort_by(f64::total_cmp);
            // Every angular gap below π: the pocket is star-shaped about the centre, hence
            // simple and counter-clockwise (as the traced pockets are).
            let max_gap = (0..m)
                .map(|k| (ang[(k + 1) % m] - ang[k]).rem_euclid(std::f64::consts::TAU))
                .fold(0.0, f64::max);
            if max_gap >= 0.95 * std::f64::consts::PI {
                continue;
            }
            let mut vb = VertexBuilder::new(0);
            for &a in &ang {
                // Millimetre scale, far from the origin, as in a specimen.
                let r = 1e-3 * (0.3 + rng.random::<f64>());
                vb.push_test([0.01 + r * a.cos(), 0.02 + r * a.sin()]);
            }
            let lp: Vec<u32> = (0..m as u32).collect();
            let Some(reference) = spade_cdt(&vb, &lp) else {
                continue;
            };
            let mine = small_cdt(&vb, &lp).expect("ear clipping of a simple pocket");
            assert_eq!(mine.len(), m - 2);
            assert_eq!(canon(mine), canon(reference), "case {case}, m = {m}");
            handled += 1;
        }
        // Small pockets often have a gap ≥ π and are skipped; the rest must all be compared.
        assert!(handled > 300, "only {handled} cases compared");
    }
}
