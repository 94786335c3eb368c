//! The vertex numbering of a built mesh, chosen for the per-step motion update (spec §2).
//!
//! The build numbers vertices as it creates them, grain by grain. The motion update writes
//! every vertex once per step, by kind: chord ends contact by contact, arc vertices grain by
//! grain. Renumbering the vertices in that order — both chord ends of each grain pair, pair by
//! pair; then the arc vertices in the motion's arc order; then the centres; then the rest by
//! their rules — makes those writes runs of consecutive vertices, which the AVX2 kernels
//! store without per-vertex indices (`crate::motion_avx2`).
//!
//! Only the numbering changes: every vertex keeps its coordinates, key and motion rule, every
//! triangle its corner order, every segment its direction, so every result is bit for bit what
//! the old numbering gave (the fingerprint example hashes vertices by their coordinates).

use crate::mesh::{Mesh, NONE};

/// Renumbers the vertices of `m` in the motion update's order (module docs), remapping every
/// vertex index the mesh holds.
pub(crate) fn renumber_for_motion(m: &mut Mesh) {
    let new = motion_order(m);
    apply(m, &new);
}

/// The new number of every vertex (module docs): a permutation of `0..n_vertices`.
fn motion_order(m: &Mesh) -> Vec<u32> {
    let nv = m.vx.len();
    let mut new = vec![NONE; nv];
    let mut next = 0u32;
    let mut place = |v: u32| {
        if v != NONE && new[v as usize] == NONE {
            new[v as usize] = next;
            next += 1;
        }
    };
    for &[_, _, v0, v1] in &m.motion.pair {
        if v0 != NONE && v1 != NONE {
            place(v0);
            place(v1);
        }
    }
    let mo = &m.motion;
    mo.arc_v.iter().for_each(|&v| place(v));
    mo.centre.iter().for_each(|&(v, _)| place(v));
    // The rest by their rules too, so the order does not depend on the numbering it starts
    // from: single chord ends, wall chord ends, then triple points, corners and slot ends.
    mo.pair.iter().for_each(|p| place(p[2]));
    mo.pair.iter().for_each(|p| place(p[3]));
    mo.wall
        .iter()
        .for_each(|(_, _, e)| e.iter().for_each(|&v| place(v)));
    mo.other.iter().for_each(|&v| place(v));
    // Every vertex has one of the rules above; this keeps the map a permutation regardless.
    (0..nv as u32).for_each(&mut place);
    new
}

/// Moves vertex `v` of `m` to number `new[v]` (a permutation), in every array that holds
/// vertices or vertex indices.
fn apply(m: &mut Mesh, new: &[u32]) {
    let nv = m.vx.len();
    let map = |v: &mut u32| {
        if *v != NONE {
            *v = new[*v as usize];
        }
    };
    let map_all = |vs: &mut [u32]| vs.iter_mut().for_each(map);
    // Coordinates and keys move to their new slots.
    let mut vx = vec![0.0; nv];
    let mut vy = vec![0.0; nv];
    let mut key = m.motion.key.clone();
    for old in 0..nv {
        let n = new[old] as usize;
        vx[n] = m.vx[old];
        vy[n] = m.vy[old];
        key[n] = m.motion.key[old];
    }
    (m.vx, m.vy, m.motion.key) = (vx, vy, key);
    // Every vertex index.
    m.vp_tri.iter_mut().for_each(|t| t.iter_mut().for_each(map));
    m.solid_tri
        .iter_mut()
        .for_each(|t| t.iter_mut().for_each(map));
    map_all(&mut m.t2t.v0);
    map_all(&mut m.t2t.v1);
    map_all(&mut m.s2s.v0);
    map_all(&mut m.s2s.v1);
    map_all(&mut m.grain_seg.v0);
    map_all(&mut m.grain_seg.v1);
    map_all(&mut m.vp_wall.v0);
    map_all(&mut m.vp_wall.v1);
    map_all(&mut m.solid_wall.v0);
    map_all(&mut m.solid_wall.v1);
    map_all(&mut m.solid_faces.v0);
    map_all(&mut m.solid_faces.v1);
    let mo = &mut m.motion;
    map_all(&mut mo.arc_v);
    mo.centre.iter_mut().for_each(|(v, _)| map(v));
    mo.pair
        .iter_mut()
        .for_each(|p| p[2..].iter_mut().for_each(map));
    mo.wall
        .iter_mut()
        .for_each(|(_, _, e)| e.iter_mut().for_each(map));
    map_all(&mut mo.other);
    m.motion_split = None;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The renumbering touches every vertex index the mesh holds: after a random permutation
    /// every vertex reference of every field still points at the same coordinates, and the
    /// moved vertices and VP areas are the same; renumbering the scrambled mesh gives back the
    /// built one, field for field (so the motion order depends on the motion rules only); and a
    /// built mesh is already in the motion order.
    #[test]
    fn renumbering_reaches_every_vertex_index() {
        let (built, q) = crate::motion_split::tests::dense_moved();
        let dump = |m: &Mesh| format!("{m:?}");
        let mut again = built.clone();
        renumber_for_motion(&mut again);
        assert!(
            dump(&again) == dump(&built),
            "renumbering a built mesh changed it"
        );
        // A seeded shuffle (Fisher–Yates on a 64-bit LCG).
        let nv = built.vx.len();
        let mut perm: Vec<u32> = (0..nv as u32).collect();
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        for i in (1..nv).rev() {
            s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            perm.swap(i, (s >> 33) as usize % (i + 1));
        }
        let mut scr = built.clone();
        apply(&mut scr, &perm);
        assert_ne!(scr.vx, built.vx);
        // Every vertex reference, as coordinates.
        let at = |m: &Mesh, vs: &[u32]| -> Vec<(u64, u64)> {
            vs.iter()
                .filter(|&&v| v != NONE)
                .map(|&v| (m.vx[v as usize].to_bits(), m.vy[v as usize].to_bits()))
                .collect()
        };
        let fields = |m: &Mesh| -> Vec<Vec<u32>> {
            let mo = &m.motion;
            vec![
                m.vp_tri.iter().flatten().copied().collect(),
                m.solid_tri.iter().flatten().copied().collect(),
                m.t2t.v0.clone(),
                m.t2t.v1.clone(),
                m.s2s.v0.clone(),
                m.s2s.v1.clone(),
                m.grain_seg.v0.clone(),
                m.grain_seg.v1.clone(),
                m.vp_wall.v0.clone(),
                m.vp_wall.v1.clone(),
                m.solid_wall.v0.clone(),
                m.solid_wall.v1.clone(),
                m.solid_faces.v0.clone(),
                m.solid_faces.v1.clone(),
                mo.arc_v.clone(),
                mo.centre.iter().map(|c| c.0).collect(),
                mo.pair.iter().flat_map(|p| [p[2], p[3]]).collect(),
                mo.wall.iter().flat_map(|w| w.2).collect(),
                mo.other.clone(),
            ]
        };
        for (k, (a, b)) in fields(&built).iter().zip(fields(&scr)).enumerate() {
            assert!(
                !a.is_empty() || k >= 16,
                "field {k} is empty in the test mesh"
            );
            assert_eq!(at(&built, a), at(&scr, &b), "field {k}");
        }
        for v in 0..nv {
            assert_eq!(built.motion.key[v], scr.motion.key[perm[v] as usize]);
        }
        // The same motion on both numberings.
        let (mut mb, mut ms) = (built.clone(), scr.clone());
        crate::move_mesh(&mut mb, &q.input(), 1e-8).unwrap();
        crate::move_mesh(&mut ms, &q.input(), 1e-8).unwrap();
        for v in 0..nv {
            let w = perm[v] as usize;
            assert_eq!(
                (mb.vx[v].to_bits(), mb.vy[v].to_bits()),
                (ms.vx[w].to_bits(), ms.vy[w].to_bits())
            );
        }
        assert_eq!(mb.vp_area, ms.vp_area);
        renumber_for_motion(&mut scr);
        assert!(
            dump(&scr) == dump(&built),
            "scrambled and renumbered differs from the built mesh"
        );
    }
}
