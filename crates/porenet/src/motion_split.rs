//! The per-step vertex motion split into contiguous vertex ranges ("parts") that rayon updates
//! in parallel, then the VP areas, volumes and `dV/dt` over VP ranges (spec §2, Eq. 25).
//!
//! Every vertex is moved by the same formula as in [`crate::mesh::VertexMotion`] (one rotation
//! per grain for arc vertices, one circle–circle or circle–wall intersection per contact for the
//! chord ends, the radical centre for triple points), and every VP area by the same `tri_area`,
//! so the result is bit for bit that of a serial update, whatever the number of parts or
//! threads: each part writes only its own vertex range, each VP chunk only its own VPs, and the
//! only reduction (the "a chord vanished" flag) is a logical or.
//!
//! The split is built lazily at the first move after a (re)build (so the build does not pay for
//! it) and cached in the mesh; a contact whose two chord ends fall into different parts is
//! intersected in both (a few per cut).

use crate::contact::{chord_end, pair_chord_vec, wall_chord};
use crate::input::{MeshInput, Wall};
use crate::mesh::{tri_area, Mesh, VertexMotion, NONE};
use crate::solid_region::{corner_position, triple_position, VKey};

/// Below this many vertices the update runs as one part. Measured on the shared 2-core machine
/// (load 2–4): the reference specimen (10 k vertices, ≈ 40 µs serial) took 70–90 µs on two
/// threads — the two hand-offs to a worker that must first be scheduled cost more than the half
/// of the work they move — while on large15k (96 k vertices, ≈ 0.8 ms) two threads were on par
/// with one, and can only gain where a core is free.
const MIN_PART_VERTICES: usize = 50_000;
/// At most this many parts (the rotation and chord set-up per part is duplicated at the cuts).
const MAX_PARTS: usize = 8;

/// The motion rules of the vertices in `lo..hi`, with vertex indices local to the range.
#[derive(Debug, Clone, Default)]
pub(crate) struct MotionPart {
    /// First vertex of the range.
    lo: u32,
    /// Grains with arc vertices in the range; grain `arc_grain[i]`'s are entries
    /// `arc_start[i]..arc_start[i + 1]`.
    arc_grain: Vec<u32>,
    arc_start: Vec<u32>,
    /// Arc vertex (local index) and its build-time unit offset from the grain centre.
    arc_v: Vec<u32>,
    arc_ux: Vec<f64>,
    arc_uy: Vec<f64>,
    /// The centre vertex (local) of grain `arc_grain[i]`, [`NONE`] if it is in another part:
    /// written with the grain's arc vertices, whose rotation set-up already holds the centre.
    arc_centre: Vec<u32>,
    /// The other grain centres (grains without arc vertices in the range): local vertex, grain.
    centre: Vec<(u32, u32)>,
    /// Grain pairs with both chord ends in the range: `[a, b, v0, v1]` (local vertices).
    pair2: Vec<[u32; 4]>,
    /// Grain pairs with one chord end in the range: `[a, b, v, side]`.
    pair1: Vec<[u32; 4]>,
    /// Grain–wall contacts: grain, wall, chord ends (local, [`NONE`] if absent or outside).
    wall: Vec<(u32, Wall, [u32; 2])>,
    /// Triple points, corners, slot ends (local vertex).
    other: Vec<u32>,
}

/// Relative cost of moving a vertex of each kind, to balance the parts (measured roughly:
/// a chord end is half an intersection with a square root and two divisions each, a triple
/// point two radical lines and a 2 × 2 solve).
fn weight(k: &VKey) -> usize {
    match k {
        VKey::Arc(..) | VKey::ArcMid(..) | VKey::Centre(_) => 2,
        VKey::Chord(..) => 5,
        VKey::Triple(_) => 8,
        _ => 1,
    }
}

/// Splits the vertices into `n_parts` contiguous ranges of about equal weight and sorts the
/// motion rules of `mo` into them.
pub(crate) fn split_motion(mo: &VertexMotion, n_parts: usize) -> Vec<MotionPart> {
    let nv = mo.key.len();
    let n_parts = n_parts.clamp(1, MAX_PARTS);
    let total: usize = mo.key.iter().map(weight).sum();
    // Part boundaries: the first vertex at which the running weight reaches k/n of the total.
    let mut cuts = vec![0u32; n_parts + 1];
    cuts[n_parts] = nv as u32;
    let mut acc = 0usize;
    let mut k = 1;
    for (v, key) in mo.key.iter().enumerate() {
        while k < n_parts && acc * n_parts >= k * total {
            cuts[k] = v as u32;
            k += 1;
        }
        acc += weight(key);
    }
    while k < n_parts {
        cuts[k] = nv as u32;
        k += 1;
    }
    let part_of = |v: u32| cuts[1..].partition_point(|&c| c <= v);
    let mut parts: Vec<MotionPart> = (0..n_parts)
        .map(|p| MotionPart {
            lo: cuts[p],
            arc_start: vec![0],
            ..Default::default()
        })
        .collect();
    let n = mo.arc_start.len().saturating_sub(1);
    for g in 0..n {
        for i in mo.arc_start[g] as usize..mo.arc_start[g + 1] as usize {
            let v = mo.arc_v[i];
            let part = &mut parts[part_of(v)];
            if part.arc_grain.last() != Some(&(g as u32)) {
                if !part.arc_grain.is_empty() {
                    part.arc_start.push(part.arc_v.len() as u32);
                }
                part.arc_grain.push(g as u32);
            }
            part.arc_v.push(v - part.lo);
            part.arc_ux.push(mo.arc_ux[i]);
            part.arc_uy.push(mo.arc_uy[i]);
        }
    }
    for part in &mut parts {
        if !part.arc_grain.is_empty() {
            part.arc_start.push(part.arc_v.len() as u32);
        }
    }
    for part in &mut parts {
        part.arc_centre = vec![NONE; part.arc_grain.len()];
    }
    for &(v, g) in &mo.centre {
        let part = &mut parts[part_of(v)];
        // `arc_grain` is in increasing grain order.
        match part.arc_grain.binary_search(&g) {
            Ok(i) => part.arc_centre[i] = v - part.lo,
            Err(_) => part.centre.push((v - part.lo, g)),
        }
    }
    for &[a, b, v0, v1] in &mo.pair {
        let (p0, p1) = (
            (v0 != NONE).then(|| part_of(v0)),
            (v1 != NONE).then(|| part_of(v1)),
        );
        match (p0, p1) {
            (Some(p), Some(q)) if p == q => {
                let lo = parts[p].lo;
                parts[p].pair2.push([a, b, v0 - lo, v1 - lo]);
            }
            _ => {
                for (side, (v, p)) in [(v0, p0), (v1, p1)].into_iter().enumerate() {
                    if let Some(p) = p {
                        let lo = parts[p].lo;
                        parts[p].pair1.push([a, b, v - lo, side as u32]);
                    }
                }
            }
        }
    }
    for &(a, w, ends) in &mo.wall {
        for (p, part) in parts.iter_mut().enumerate() {
            let local = ends.map(|v| {
                if v != NONE && part_of(v) == p {
                    v - part.lo
                } else {
                    NONE
                }
            });
            if local != [NONE; 2] {
                part.wall.push((a, w, local));
            }
        }
    }
    for &v in &mo.other {
        let part = &mut parts[part_of(v)];
        part.other.push(v - part.lo);
    }
    parts
}

/// How many parts a mesh of `nv` vertices is split into: one per rayon thread, one for small
/// meshes.
pub(crate) fn n_parts(nv: usize) -> usize {
    if nv < MIN_PART_VERTICES {
        1
    } else {
        rayon::current_num_threads().clamp(1, MAX_PARTS)
    }
}

/// `(sin x, cos x)`; the Taylor series in Horner form for the small rotations between remeshes
/// (through x⁹ and x¹⁰: truncation below 1e-18 for |x| < 0.1, round-off about one ulp, several
/// times cheaper than `sin_cos`), `sin_cos` otherwise. Exact at 0 (sin 0 = 0, cos 0 = 1), so an
/// unrotated grain's arc vertices are those of the build.
#[inline]
pub(crate) fn small_sin_cos(x: f64) -> (f64, f64) {
    if x.abs() < SMALL_ANGLE {
        let [s3, s5, s7, s9] = SIN_TAYLOR;
        let [c2, c4, c6, c8, c10] = COS_TAYLOR;
        let x2 = x * x;
        let s = x + x * x2 * (s3 + x2 * (s5 + x2 * (s7 + x2 * s9)));
        let c = 1.0 + x2 * (c2 + x2 * (c4 + x2 * (c6 + x2 * (c8 + x2 * c10))));
        (s, c)
    } else {
        x.sin_cos()
    }
}

/// Below this |x| \[rad\], [`small_sin_cos`] uses its series.
pub(crate) const SMALL_ANGLE: f64 = 0.1;
/// Taylor coefficients (−1)ᵏ/(2k+1)! of sin x from x³ on, and (−1)ᵏ/(2k)! of cos x from x² on
/// (rounded once; their relative error, 1e-16, multiplies terms that are at most 2e-3 of the
/// result).
pub(crate) const SIN_TAYLOR: [f64; 4] = [-1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362_880.0];
/// See [`SIN_TAYLOR`].
pub(crate) const COS_TAYLOR: [f64; 5] = [
    -0.5,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
];

/// Whether the AVX2 kernels of [`crate::motion_avx2`] can run here.
fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return crate::motion_avx2::available();
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Chord ends of grain-pair contact `[a, b, v0, v1]` by [`pair_chord_vec`] into `vxy`;
/// `true` if its chord vanished (the vertices are then left where they were).
#[inline]
pub(crate) fn pair_ends(
    (gx, gy, gr): (&[f64], &[f64], &[f64]),
    vxy: &mut [[f64; 2]],
    [a, b, v0, v1]: [u32; 4],
) -> bool {
    let (a, b) = (a as usize, b as usize);
    match pair_chord_vec(gx[a], gy[a], gr[a], gx[b], gy[b], gr[b]) {
        Some((f, hv, _)) => {
            vxy[v0 as usize] = chord_end(f, hv, 0);
            vxy[v1 as usize] = chord_end(f, hv, 1);
            false
        }
        None => true,
    }
}

/// Moves the vertices of one part (`vxy` is the part's range). Returns `true` if a
/// contact chord vanished.
fn move_part(part: &MotionPart, cx: &Ctx<'_, '_>, vxy: &mut [[f64; 2]]) -> bool {
    let (input, key) = (cx.input, cx.key);
    let n = input.x.len();
    let th0 = &cx.th0[..n];
    let (gx, gy, gr, gt) = (
        &input.x[..n],
        &input.y[..n],
        &input.radius[..n],
        &input.theta[..n],
    );
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if cx.avx2 {
        #[allow(unsafe_code)]
        // SAFETY: `cx.avx2` is `motion_avx2::available()`, so this CPU has AVX2.
        let n = unsafe {
            crate::motion_avx2::arcs(
                (
                    &part.arc_grain,
                    &part.arc_start,
                    &part.arc_v,
                    &part.arc_centre,
                ),
                (&part.arc_ux, &part.arc_uy),
                (gx, gy, gr, gt),
                th0,
                vxy,
            )
        };
        done = n;
    }
    for (i, &g) in part.arc_grain.iter().enumerate().skip(done) {
        let g = g as usize;
        let (s, c) = small_sin_cos(gt[g] - th0[g]);
        let r = gr[g];
        let (rc, rs) = (r * c, r * s);
        let (x0, y0) = (gx[g], gy[g]);
        if part.arc_centre[i] != NONE {
            vxy[part.arc_centre[i] as usize] = [x0, y0];
        }
        let (lo, hi) = (part.arc_start[i] as usize, part.arc_start[i + 1] as usize);
        for ((&v, &u0), &u1) in part.arc_v[lo..hi]
            .iter()
            .zip(&part.arc_ux[lo..hi])
            .zip(&part.arc_uy[lo..hi])
        {
            vxy[v as usize] = [x0 + rc * u0 - rs * u1, y0 + rs * u0 + rc * u1];
        }
    }
    for &(v, g) in &part.centre {
        vxy[v as usize] = [gx[g as usize], gy[g as usize]];
    }
    // Chord ends by the build's formulas (`pair_chord_vec`, `wall_chord`, `chord_end`), so a
    // vertex shared with a rebuild is bit-identical.
    let mut lost = false;
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if cx.avx2 {
        #[allow(unsafe_code)]
        // SAFETY: as above.
        let (n, l) = unsafe { crate::motion_avx2::pair_chords(&part.pair2, (gx, gy, gr), vxy) };
        (done, lost) = (n, l);
    }
    // Two contacts per iteration, lane by lane with `pair_chord_vec`'s operations in its order
    // (so the same bits), which lets the compiler pair the divisions and products in SSE2
    // registers; a pair with a vanished chord falls back to `pair_chord_vec` for both lanes.
    let mut pairs = part.pair2[done..].chunks_exact(2);
    for ch in &mut pairs {
        let ([a0, b0, p0, q0], [a1, b1, p1, q1]) = (ch[0], ch[1]);
        let (a0, b0, a1, b1) = (a0 as usize, b0 as usize, a1 as usize, b1 as usize);
        let (xi, yi, ri) = ([gx[a0], gx[a1]], [gy[a0], gy[a1]], [gr[a0], gr[a1]]);
        let (xj, yj, rj) = ([gx[b0], gx[b1]], [gy[b0], gy[b1]], [gr[b0], gr[b1]]);
        let dx = [xj[0] - xi[0], xj[1] - xi[1]];
        let dy = [yj[0] - yi[0], yj[1] - yi[1]];
        let d2 = [dx[0] * dx[0] + dy[0] * dy[0], dx[1] * dx[1] + dy[1] * dy[1]];
        let inv = [1.0 / d2[0], 1.0 / d2[1]];
        let ri2 = [ri[0] * ri[0], ri[1] * ri[1]];
        let kp = [
            (d2[0] + ri2[0] - rj[0] * rj[0]) * 0.5,
            (d2[1] + ri2[1] - rj[1] * rj[1]) * 0.5,
        ];
        let q2 = [
            ri2[0] * d2[0] - kp[0] * kp[0],
            ri2[1] * d2[1] - kp[1] * kp[1],
        ];
        // `!(x > 0)` also catches NaN, as `pair_chord_vec`'s `x <= 0` tests return before it.
        if !(d2[0] > 0.0 && d2[1] > 0.0 && q2[0] > 0.0 && q2[1] > 0.0) {
            for &c in ch {
                lost |= pair_ends((gx, gy, gr), vxy, c);
            }
            continue;
        }
        let k = [kp[0] * inv[0], kp[1] * inv[1]];
        let q = [q2[0].sqrt() * inv[0], q2[1].sqrt() * inv[1]];
        let fx = [xi[0] + k[0] * dx[0], xi[1] + k[1] * dx[1]];
        let fy = [yi[0] + k[0] * dy[0], yi[1] + k[1] * dy[1]];
        let hx = [q[0] * dx[0], q[1] * dx[1]];
        let hy = [q[0] * dy[0], q[1] * dy[1]];
        let (p0, q0, p1, q1) = (p0 as usize, q0 as usize, p1 as usize, q1 as usize);
        vxy[p0] = [fx[0] + hy[0], fy[0] - hx[0]];
        vxy[q0] = [fx[0] - hy[0], fy[0] + hx[0]];
        vxy[p1] = [fx[1] + hy[1], fy[1] - hx[1]];
        vxy[q1] = [fx[1] - hy[1], fy[1] + hx[1]];
    }
    for &c in pairs.remainder() {
        lost |= pair_ends((gx, gy, gr), vxy, c);
    }
    for &[a, b, v, side] in &part.pair1 {
        let (a, b) = (a as usize, b as usize);
        match pair_chord_vec(gx[a], gy[a], gr[a], gx[b], gy[b], gr[b]) {
            Some((f, hv, _)) => {
                let v = v as usize;
                vxy[v] = chord_end(f, hv, side as u8);
            }
            None => lost = true,
        }
    }
    for &(a, w, [v0, v1]) in &part.wall {
        let a = a as usize;
        match wall_chord(gx[a], gy[a], gr[a], w, input.walls.position(w)) {
            Some((f, nn, h)) => {
                if v0 != NONE {
                    vxy[v0 as usize] = [f[0] + h * nn[1], f[1] - h * nn[0]];
                }
                if v1 != NONE {
                    vxy[v1 as usize] = [f[0] - h * nn[1], f[1] + h * nn[0]];
                }
            }
            None => lost = true,
        }
    }
    let (slo, shi) = cx.slot;
    for &v in &part.other {
        let v = v as usize;
        let p = match key[part.lo as usize + v] {
            VKey::Triple(gs) => triple_position(input, gs, vxy[v]),
            VKey::Corner(a, b) => corner_position(&input.walls, a, b),
            VKey::SlotEnd(s) => [if s == 0 { slo } else { shi }, input.walls.y_min],
            _ => vxy[v],
        };
        vxy[v] = p;
    }
    lost
}

/// What every part reads.
struct Ctx<'m, 'i> {
    key: &'m [VKey],
    /// Grain orientations at the build \[rad\].
    th0: &'m [f64],
    input: &'m MeshInput<'i>,
    /// Injection slot extent in x \[m\].
    slot: (f64, f64),
    /// Whether the AVX2 kernels run ([`crate::motion_avx2::available`]).
    avx2: bool,
}

/// Moves the parts `parts` (covering vertices `parts[0].lo..`, the range `vxy`), halving
/// the list over `rayon::join`. Returns `true` if a contact chord vanished in any part.
fn move_parts(parts: &[MotionPart], cx: &Ctx<'_, '_>, vxy: &mut [[f64; 2]]) -> bool {
    match parts {
        [] => false,
        [one] => move_part(one, cx, vxy),
        _ => {
            let mid = parts.len() / 2;
            let at = (parts[mid].lo - parts[0].lo) as usize;
            let (va, vb) = vxy.split_at_mut(at);
            let (la, lb) = rayon::join(
                || move_parts(&parts[..mid], cx, va),
                || move_parts(&parts[mid..], cx, vb),
            );
            la || lb
        }
    }
}

/// Per-VP outputs of one move.
struct VpOut<'a> {
    dvdt: &'a mut [f64],
    volume: &'a mut [f64],
    area: &'a mut [f64],
}

/// VP areas, volumes `V = area·t` and `dV/dt = (V_new − V_old)/dt` (Eq. 25) of the VPs `tri`,
/// split into `parts` chunks over `rayon::join` (each VP is written by its own chunk only).
fn vp_update(
    tri: &[[u32; 3]],
    vxy: &[[f64; 2]],
    out: VpOut<'_>,
    (t, inv_dt): (f64, f64),
    (parts, avx2): (usize, bool),
) {
    if parts <= 1 {
        let n = tri.len();
        let (dv, vo, ar) = (&mut out.dvdt[..n], &mut out.volume[..n], &mut out.area[..n]);
        let mut done = 0;
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            #[allow(unsafe_code)]
            // SAFETY: `avx2` is `motion_avx2::available()` (see `move_split_with`).
            let m = unsafe {
                crate::motion_avx2::vp_areas(tri, vxy, (&mut *dv, &mut *vo, &mut *ar), (t, inv_dt))
            };
            done = m;
        }
        for (((&tv, dvdt), vol), area) in tri[done..]
            .iter()
            .zip(dv[done..].iter_mut())
            .zip(vo[done..].iter_mut())
            .zip(ar[done..].iter_mut())
        {
            let a = tri_area(vxy, tv);
            let v = a * t;
            *dvdt = (v - *vol) * inv_dt;
            *vol = v;
            *area = a;
        }
        return;
    }
    let half = parts / 2;
    let at = tri.len() * half / parts;
    let (ta, tb) = tri.split_at(at);
    let (da, db) = out.dvdt.split_at_mut(at);
    let (va, vb) = out.volume.split_at_mut(at);
    let (aa, ab) = out.area.split_at_mut(at);
    rayon::join(
        || {
            let o = VpOut {
                dvdt: da,
                volume: va,
                area: aa,
            };
            vp_update(ta, vxy, o, (t, inv_dt), (half, avx2))
        },
        || {
            let o = VpOut {
                dvdt: db,
                volume: vb,
                area: ab,
            };
            vp_update(tb, vxy, o, (t, inv_dt), (parts - half, avx2))
        },
    );
}

/// Moves every vertex to the current grain and wall state (positions only), in parallel over
/// the cached split (built here if the mesh has none yet). Sets `mesh.lost_contact`.
pub(crate) fn update_positions_split(mesh: &mut Mesh, input: &MeshInput<'_>) {
    update_positions_with(mesh, input, avx2());
}

/// [`update_positions_split`] with the AVX2 kernels on or off (`avx2` must be `false` where
/// [`crate::motion_avx2::available`] is not).
fn update_positions_with(mesh: &mut Mesh, input: &MeshInput<'_>, avx2: bool) {
    if mesh.motion_split.is_none() {
        mesh.motion_split = Some(split_motion(&mesh.motion, n_parts(mesh.vxy.len())));
    }
    let parts = mesh.motion_split.as_deref().unwrap_or(&[]);
    let cx = Ctx {
        key: &mesh.motion.key,
        th0: &mesh.build.theta,
        input,
        slot: mesh.params.slot.extent(),
        avx2,
    };
    mesh.lost_contact = move_parts(parts, &cx, &mut mesh.vxy);
}

/// [`update_positions_split`], then the VP areas, volumes and `dV/dt` (over as many chunks as
/// the split has parts).
pub(crate) fn move_split(mesh: &mut Mesh, input: &MeshInput<'_>, dt: f64) {
    move_split_with(mesh, input, dt, avx2());
}

/// [`move_split`] with the AVX2 kernels on or off (see [`update_positions_with`]).
fn move_split_with(mesh: &mut Mesh, input: &MeshInput<'_>, dt: f64, avx2: bool) {
    update_positions_with(mesh, input, avx2);
    let parts = mesh.motion_split.as_ref().map_or(1, Vec::len);
    let out = VpOut {
        dvdt: &mut mesh.vp_dvdt,
        volume: &mut mesh.vp_volume,
        area: &mut mesh.vp_area,
    };
    vp_update(
        &mesh.vp_tri,
        &mesh.vxy,
        out,
        (mesh.params.thickness, 1.0 / dt),
        (parts, avx2),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::{MeshParams, Walls};
    use crate::packing::grown_overlapping;

    /// A dense 412-grain packing with walls and the slot, its mesh, and the packing moved by a
    /// deterministic nudge (every grain shifted by up to 1 µm and turned by up to 1 mrad).
    fn dense_moved() -> (Mesh, crate::packing::Packing) {
        let w = Walls {
            x_min: 0.0,
            x_max: 8e-3,
            y_min: 0.0,
            y_max: 8e-3,
        };
        let p = grown_overlapping(412, w, 0.7e-3, 1.3e-3, 0.05, 0.35, 400).unwrap();
        let mut prm = MeshParams::new(&p.walls, 2.0 * p.r_max());
        prm.n_seg = 16;
        let base = crate::build_mesh(&p.input(), &prm).unwrap();
        let mut q = p;
        for g in 0..q.len() {
            let s = (g as f64 * 0.618).fract() - 0.5;
            q.x[g] += 2e-6 * s;
            q.y[g] -= 1.5e-6 * s;
            q.theta[g] += 2e-3 * s;
        }
        (base, q)
    }

    /// The AVX2 kernels (chord ends four contacts at a time, arc rotations four grains at a
    /// time, VP areas four VPs at a time) give bit for bit the portable loops' vertices, VP arrays and lost-chord flag, on a
    /// moved dense packing that also takes both kernels' fallbacks: one contact pulled apart
    /// until its chord vanishes, and grains rotated past the series' 0.1 rad.
    #[test]
    fn avx2_kernels_give_the_portable_bits() {
        if !avx2() {
            eprintln!("no AVX2 on this CPU: only the portable loops run here");
            return;
        }
        let (base, mut q) = dense_moved();
        let f = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        let run = |q: &crate::packing::Packing, avx2: bool| {
            let mut m = base.clone();
            move_split_with(&mut m, &q.input(), 1e-8, avx2);
            let arrays = [m.vxy.as_flattened(), &m.vp_area, &m.vp_volume, &m.vp_dvdt].map(f);
            (arrays, m.lost_contact)
        };
        let plain = run(&q, false);
        assert!(!plain.1);
        assert!(plain.0[0]
            .iter()
            .zip(base.vxy.as_flattened())
            .any(|(a, b)| *a != b.to_bits()));
        assert_eq!(run(&q, true), plain, "small moves");
        // A grain-pair contact in the middle of the list, its second grain moved away along
        // the centre line until the circles no longer cut: the chord vanishes.
        let cs = &base.contacts;
        let c = (0..cs.len())
            .filter(|&c| matches!(cs.partner[c], crate::contact::Partner::Grain(_)))
            .nth(40)
            .unwrap();
        let (a, b) = match (cs.a[c] as usize, cs.partner[c]) {
            (a, crate::contact::Partner::Grain(b)) => (a, b as usize),
            _ => unreachable!(),
        };
        let (dx, dy) = (q.x[b] - q.x[a], q.y[b] - q.y[a]);
        let d = (dx * dx + dy * dy).sqrt();
        let gap = 1.01 * (q.radius[a] + q.radius[b]) / d;
        (q.x[b], q.y[b]) = (q.x[a] + gap * dx, q.y[a] + gap * dy);
        // Every 7th grain rotated by 0.2 rad, beyond the series.
        for g in (3..q.len()).step_by(7) {
            q.theta[g] += 0.2;
        }
        let plain = run(&q, false);
        assert!(plain.1, "the pulled contact's chord vanished");
        assert_eq!(run(&q, true), plain, "a vanished chord and large rotations");
    }

    /// The split update is exact, not approximate: any number of parts (cuts through grains'
    /// arcs, chords with ends in two parts, wall contacts, corners) gives bit for bit the
    /// vertices and VP areas, volumes and `dV/dt` of one part, on a moved dense packing (walls
    /// and slot included), run serially and inside a 3-thread pool.
    #[test]
    fn any_split_gives_the_same_bits() {
        let (base, q) = dense_moved();
        // Bit patterns of the moved vertices and VP arrays, and the lost-chord flag.
        let run = |parts: usize| {
            let mut m = base.clone();
            m.motion_split = Some(split_motion(&m.motion, parts));
            move_split(&mut m, &q.input(), 1e-8);
            let f = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
            let arrays = [m.vxy.as_flattened(), &m.vp_area, &m.vp_volume, &m.vp_dvdt].map(f);
            (arrays, m.lost_contact)
        };
        // The cuts do split contacts across parts (the one-end path is exercised).
        assert!(split_motion(&base.motion, 5)
            .iter()
            .any(|part| !part.pair1.is_empty()));
        let one = run(1);
        // The move really moved the vertices (so the comparison is not of unchanged arrays).
        assert!(one.0[0]
            .iter()
            .zip(base.vxy.as_flattened())
            .any(|(a, b)| *a != b.to_bits()));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        for parts in [2, 3, 5, MAX_PARTS] {
            assert_eq!(run(parts), one, "{parts} parts");
            assert_eq!(pool.install(|| run(parts)), one, "{parts} parts, 3 threads");
        }
    }

    /// The Horner series is exact at 0 and within a few ulps of `sin_cos` below 0.1 (where it
    /// is used), and is `sin_cos` itself above.
    #[test]
    fn small_sin_cos_matches_sin_cos() {
        assert_eq!(small_sin_cos(0.0), (0.0, 1.0));
        for i in 0..=2000 {
            let x = (i as f64 - 1000.0) * 1.2e-4;
            let (s, c) = small_sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!(
                (s - s0).abs() <= 4.0 * f64::EPSILON * s0.abs(),
                "sin {x}: {s} {s0}"
            );
            assert!((c - c0).abs() <= 2.0 * f64::EPSILON, "cos {x}: {c} {c0}");
        }
        assert_eq!(small_sin_cos(0.3), 0.3f64.sin_cos());
    }

    /// The chord ends from 1/d² agree with the earlier formulation (unit normal, `a` and `h`
    /// from the centre distance) to round-off, relative to the grain size.
    #[test]
    fn chord_ends_agree_with_the_distance_formula() {
        let mut worst = 0.0f64;
        for i in 0..500 {
            let t = i as f64 * 0.618_033_988_75;
            let (ri, rj) = (1e-3 * (0.5 + t.fract()), 1e-3 * (0.5 + (1.7 * t).fract()));
            let d = (ri + rj)
                * (0.55 + 0.44 * (2.3 * t).fract()).max((ri - rj).abs() / (ri + rj) + 0.01);
            let ang = std::f64::consts::TAU * (3.1 * t).fract();
            let (xi, yi) = (1e-2 * (1.3 * t).fract(), 1e-2 * (0.7 * t).fract());
            let (xj, yj) = (xi + d * ang.cos(), yi + d * ang.sin());
            let Some((f, hv, _)) = pair_chord_vec(xi, yi, ri, xj, yj, rj) else {
                continue;
            };
            // The formulation before session 9 (three divisions, two square roots).
            let (dx, dy) = (xj - xi, yj - yi);
            let d2 = dx * dx + dy * dy;
            let dd = d2.sqrt();
            let a = (d2 + ri * ri - rj * rj) / (2.0 * dd);
            let h2 = ri * ri - a * a;
            if h2 <= 0.0 {
                continue;
            }
            let (n, h) = ([dx / dd, dy / dd], h2.sqrt());
            let foot = [xi + a * n[0], yi + a * n[1]];
            let old = [
                [foot[0] + h * n[1], foot[1] - h * n[0]],
                [foot[0] - h * n[1], foot[1] + h * n[0]],
            ];
            for side in 0..2 {
                let e = chord_end(f, hv, side as u8);
                for k in 0..2 {
                    worst = worst.max((e[k] - old[side][k]).abs() / ri.min(rj));
                }
            }
        }
        assert!(worst < 1e-12, "worst relative difference {worst:e}");
        eprintln!("worst chord-end difference / radius: {worst:e}");
    }

    /// The two-lane chord loop gives `pair_chord_vec`'s bits for every grain pair, and a pair whose
    /// chord vanished (a contact pulled 1 µm apart) sets the lost flag and leaves the other lane
    /// exact (the fallback).
    #[test]
    fn paired_chords_are_pair_chord_vec_bit_for_bit() {
        let w = Walls {
            x_min: 0.0,
            x_max: 8e-3,
            y_min: 0.0,
            y_max: 8e-3,
        };
        let p = grown_overlapping(413, w, 0.7e-3, 1.3e-3, 0.05, 0.35, 400).unwrap();
        let mut prm = MeshParams::new(&p.walls, 2.0 * p.r_max());
        prm.n_seg = 16;
        let base = crate::build_mesh(&p.input(), &prm).unwrap();
        let split = split_motion(&base.motion, 1);
        let pairs = &split[0].pair2;
        assert!(pairs.len() > 10);
        for pull in [false, true] {
            let mut q = p.clone();
            for g in 0..q.len() {
                let s = (g as f64 * 0.618).fract() - 0.5;
                q.x[g] += 2e-6 * s;
                q.theta[g] += 2e-3 * s;
            }
            // Pull the second grain of the first pair (lane 1 of the first two) out of contact.
            let [a, b, ..] = pairs[1].map(|i| i as usize);
            if pull {
                let (dx, dy) = (q.x[b] - q.x[a], q.y[b] - q.y[a]);
                let d = (dx * dx + dy * dy).sqrt();
                let shift = q.radius[a] + q.radius[b] - d + 1e-6;
                q.x[b] += dx / d * shift;
                q.y[b] += dy / d * shift;
            }
            let mut m = base.clone();
            m.motion_split = Some(split.clone());
            move_split(&mut m, &q.input(), 1e-8);
            assert_eq!(m.lost_contact, pull);
            let (x, y, r) = (&q.x, &q.y, &q.radius);
            for &[a, b, v0, v1] in pairs {
                let (a, b) = (a as usize, b as usize);
                if let Some((f, hv, _)) = pair_chord_vec(x[a], y[a], r[a], x[b], y[b], r[b]) {
                    for (side, v) in [(0, v0), (1, v1)] {
                        let e = chord_end(f, hv, side);
                        assert_eq!(m.vxy[v as usize].map(f64::to_bits), e.map(f64::to_bits));
                    }
                }
            }
        }
    }
}
