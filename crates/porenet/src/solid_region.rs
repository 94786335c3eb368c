//! The solid region of one grain: its disc clipped by the power bisector (radical line) of every
//! overlapping neighbour and by the walls (spec §2), kept exactly (arcs and chords) and then
//! polygonised for the triangulation.
//!
//! Every vertex carries a symbolic [`VKey`] (which circles and lines make it) and its
//! coordinates are computed from the key by one canonical formula, so the two grains of a contact
//! (or the three grains of a triple point) share the vertex bit for bit.

use crate::contact::{chord_end, pair_chord_vec, partner_code, ContactList, Partner};
use crate::input::{MeshInput, Wall, Walls};
use std::f64::consts::PI;

const TAU: f64 = 2.0 * PI;

/// Symbolic identity of a mesh vertex. It is also the vertex's motion rule.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub(crate) enum VKey {
    /// Centre of a grain (an interior Steiner point of its solid cell).
    Centre(u32),
    /// Arc vertex of grain `g` at body-fixed grid angle `k·2π/n_seg`.
    Arc(u32, u32),
    /// Extra arc vertex at the middle of a short arc (grain, index of the arc in the region).
    ArcMid(u32, u32),
    /// End `side` (0 or 1) of the chord of contact `c`.
    Chord(u32, u8),
    /// Intersection of two lines of a grain's region: the sorted generator codes (grain indices,
    /// walls as `u32::MAX − 3 + w`) of the three sites that meet there.
    Triple([u32; 3]),
    /// Box corner of two walls (`Wall as u8`, ascending).
    Corner(u8, u8),
    /// End of the injection slot (0 = low x, 1 = high x).
    SlotEnd(u8),
}

/// Kind of the boundary edge that leaves a region vertex (counter-clockwise).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum EdgeKind {
    /// An arc of the grain's circle.
    Arc,
    /// A straight piece of the line of contact `c` (radical line or wall).
    Line(u32),
}

/// A vertex of a grain's exact region.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RVert {
    pub key: VKey,
    pub p: [f64; 2],
    pub edge: EdgeKind,
}

/// The exact clipped disc of one grain.
#[derive(Debug, Clone, Default)]
pub(crate) struct Region {
    /// `true` if no line cuts the disc.
    pub full: bool,
    /// Counter-clockwise vertices (empty if `full`, or if the region vanished).
    pub verts: Vec<RVert>,
    /// Polar angle of each vertex about the grain centre \[rad\], computed once by
    /// [`clip_grain`] (`atan2` was the costliest call of the polygoniser and the exact area).
    pub ang: Vec<f64>,
}

/// Per-contact canonical line data, computed once from the first grain's point of view.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactLine {
    pub foot: [f64; 2],
    /// Unit normal pointing from grain `a` towards its partner.
    pub n: [f64; 2],
    /// Half-chord vector h·n \[m\] as [`pair_chord_vec`] gives it (the ends are computed from it).
    pub hv: [f64; 2],
    pub ok: bool,
}

impl ContactLine {
    /// Canonical chord end `side` (0: foot − h·n⊥, 1: foot + h·n⊥, n⊥ = n rotated +90°).
    #[inline]
    pub fn end(&self, side: u8) -> [f64; 2] {
        chord_end(self.foot, self.hv, side)
    }
}

/// Line data of every contact of the current geometry.
pub(crate) fn contact_lines(input: &MeshInput<'_>, contacts: &ContactList) -> Vec<ContactLine> {
    (0..contacts.len())
        .map(|c| contact_line(input, contacts.a[c], contacts.partner[c]))
        .collect()
}

#[inline]
pub(crate) fn contact_line(input: &MeshInput<'_>, a: u32, partner: Partner) -> ContactLine {
    let i = a as usize;
    let (x, y, r) = (input.x[i], input.y[i], input.radius[i]);
    let res = match partner {
        Partner::Grain(j) => {
            let j = j as usize;
            let (xj, yj) = (input.x[j], input.y[j]);
            pair_chord_vec(x, y, r, xj, yj, input.radius[j]).map(|(foot, hv, _)| {
                let (dx, dy) = (xj - x, yj - y);
                let d = (dx * dx + dy * dy).sqrt();
                (foot, [dx / d, dy / d], hv)
            })
        }
        Partner::Wall(w) => crate::contact::wall_chord(x, y, r, w, input.walls.position(w))
            // The wall normal's components are 0 or ±1, so h·n is exact.
            .map(|(foot, n, h)| (foot, n, [h * n[0], h * n[1]])),
    };
    match res {
        Some((foot, n, hv)) => ContactLine {
            foot,
            n,
            hv,
            ok: true,
        },
        None => ContactLine {
            foot: [x, y],
            n: [1.0, 0.0],
            hv: [0.0, 0.0],
            ok: false,
        },
    }
}

/// Radical line of grains `i < j` (centres and radii) as `(n, d)`, `n·p = d`, with `n` from
/// `i` to `j`; defined even when the circles do not cut each other.
#[inline]
fn pair_line_xy(xi: f64, yi: f64, ri: f64, xj: f64, yj: f64, rj: f64) -> ([f64; 2], f64) {
    let dx = xj - xi;
    let dy = yj - yi;
    let d2 = (dx * dx + dy * dy).max(1e-300);
    let d = d2.sqrt();
    let a = (d2 + ri * ri - rj * rj) / (2.0 * d);
    let n = [dx / d, dy / d];
    let foot = [xi + a * n[0], yi + a * n[1]];
    (n, n[0] * foot[0] + n[1] * foot[1])
}

fn wall_line(walls: &Walls, w: Wall) -> ([f64; 2], f64) {
    walls.halfplane(w)
}

fn intersect_lines(l1: ([f64; 2], f64), l2: ([f64; 2], f64), fallback: [f64; 2]) -> [f64; 2] {
    let ([a, b], d1) = l1;
    let ([c, e], d2) = l2;
    let det = a * e - b * c;
    if det.abs() < 1e-14 {
        return fallback;
    }
    [(d1 * e - d2 * b) / det, (a * d2 - c * d1) / det]
}

/// Canonical coordinates of a vertex key that is not a grain-own vertex.
pub(crate) fn triple_position(
    input: &MeshInput<'_>,
    gens: [u32; 3],
    fallback: [f64; 2],
) -> [f64; 2] {
    triple_position_moved(input, gens, fallback, (usize::MAX, 0.0, 0.0))
}

/// [`triple_position`] with grain `moved.0`'s centre at `(moved.1, moved.2)` instead of its
/// input position: the virtual work's central differences perturb one centre without copying
/// the centre arrays, and get bit for bit what a perturbed input would give.
#[inline]
pub(crate) fn triple_position_moved(
    input: &MeshInput<'_>,
    gens: [u32; 3],
    fallback: [f64; 2],
    moved: (usize, f64, f64),
) -> [f64; 2] {
    let wall_base = u32::MAX - 3;
    let [g1, g2, g3] = gens;
    if g2 >= wall_base {
        // One grain and two walls: a box corner.
        let w1 = Wall::from_index((g2 - wall_base) as usize);
        let w2 = Wall::from_index((g3 - wall_base) as usize);
        return corner_position(&input.walls, w1 as u8, w2 as u8);
    }
    let at = |i: u32| {
        let i = i as usize;
        if i == moved.0 {
            (moved.1, moved.2, input.radius[i])
        } else {
            (input.x[i], input.y[i], input.radius[i])
        }
    };
    let (c1, c2) = (at(g1), at(g2));
    let l1 = pair_line_xy(c1.0, c1.1, c1.2, c2.0, c2.1, c2.2);
    let l2 = if g3 >= wall_base {
        wall_line(&input.walls, Wall::from_index((g3 - wall_base) as usize))
    } else {
        let c3 = at(g3);
        pair_line_xy(c1.0, c1.1, c1.2, c3.0, c3.1, c3.2)
    };
    intersect_lines(l1, l2, fallback)
}

/// Position of the corner of walls `a` and `b`.
pub(crate) fn corner_position(walls: &Walls, a: u8, b: u8) -> [f64; 2] {
    let (mut x, mut y) = (walls.x_min, walls.y_min);
    for w in [a, b] {
        match Wall::from_index(w as usize) {
            Wall::Left => x = walls.x_min,
            Wall::Right => x = walls.x_max,
            Wall::Bottom => y = walls.y_min,
            Wall::Top => y = walls.y_max,
        }
    }
    [x, y]
}

#[inline]
fn angle_from(c: [f64; 2], p: [f64; 2]) -> f64 {
    (p[1] - c[1]).atan2(p[0] - c[0])
}

/// Polar angle of region vertex `k` about `c`: the one [`clip_grain`] stored, else `atan2`.
#[inline]
fn vert_angle(region: &Region, k: usize, c: [f64; 2]) -> f64 {
    match region.ang.get(k) {
        Some(&a) if region.ang.len() == region.verts.len() => a,
        _ => angle_from(c, region.verts[k].p),
    }
}

/// `x.rem_euclid(2π)`, bit for bit, without `fmod` for |x| < 4π (all differences of two polar
/// angles and of an angle and an orientation in (−π, π]): there `x ∓ 2π` is exact (Sterbenz),
/// as `fmod` is, and `fmod` itself is a slow library call.
#[inline]
fn rem_tau(x: f64) -> f64 {
    let r = if x > -TAU && x < TAU {
        x
    } else if (TAU..2.0 * TAU).contains(&x) {
        x - TAU
    } else if x > -2.0 * TAU && x < -TAU {
        x + TAU
    } else {
        x % TAU
    };
    if r < 0.0 {
        r + TAU
    } else {
        r
    }
}

/// Angular tolerance \[rad\] below which two points on a circle count as the same point: a
/// crossing that close to an arc end is the arc end (round-off twins of degenerate triple
/// points must not open a spurious full-circle arc).
const ANG_TOL: f64 = 1e-9;

/// `true` if `p` lies strictly inside the counter-clockwise arc from `a` to `b` around `c`
/// (by more than [`ANG_TOL`] from either end). Cross products instead of `atan2`: this runs for
/// every arc at every clip.
fn on_arc(c: [f64; 2], a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> bool {
    let (ax, ay) = (a[0] - c[0], a[1] - c[1]);
    let (bx, by) = (b[0] - c[0], b[1] - c[1]);
    let (px, py) = (p[0] - c[0], p[1] - c[1]);
    let na = (ax * ax + ay * ay).sqrt();
    let nb = (bx * bx + by * by).sqrt();
    let np = (px * px + py * py).sqrt();
    // Sines of the angles a→p and p→b, a→b (normalised cross products).
    let s_ap = (ax * py - ay * px) / (na * np);
    let s_pb = (px * by - py * bx) / (np * nb);
    let s_ab = (ax * by - ay * bx) / (na * nb);
    let c_ab = (ax * bx + ay * by) / (na * nb);
    if s_ab.abs() <= ANG_TOL && c_ab > 0.0 {
        // a and b coincide: the arc is the full circle.
        let c_ap = (ax * px + ay * py) / (na * np);
        return !(s_ap.abs() <= ANG_TOL && c_ap > 0.0);
    }
    if s_ab > 0.0 || (s_ab.abs() <= ANG_TOL && c_ab < 0.0 && s_ap > 0.0) {
        // Span ≤ π: p must be left of a and right of b.
        s_ap > ANG_TOL && s_pb > ANG_TOL
    } else {
        // Span > π: p is on the arc unless it lies in the complementary arc b → a (span < π).
        let s_bp = -s_pb;
        let s_pa = -s_ap;
        !(s_bp >= -ANG_TOL && s_pa >= -ANG_TOL)
    }
}

/// Angular span of the CCW arc edge leaving vertex `k` of a region. Ends closer than
/// [`ANG_TOL`] give 0, except for a two-vertex region (one chord and one arc) whose arc is the
/// large one when the centre lies inside the chord's half-plane.
pub(crate) fn arc_span(region: &Region, k: usize, c: [f64; 2]) -> f64 {
    let m = region.verts.len();
    let a = region.verts[k].p;
    let b = region.verts[(k + 1) % m].p;
    let span = rem_tau(vert_angle(region, (k + 1) % m, c) - vert_angle(region, k, c));
    if span > ANG_TOL && span < TAU - ANG_TOL {
        return span;
    }
    if m == 2 {
        // Chord from b to a: the centre is inside if it lies left of b → a.
        let side = (a[0] - b[0]) * (c[1] - b[1]) - (a[1] - b[1]) * (c[0] - b[0]);
        if side > 0.0 {
            return TAU;
        }
    }
    0.0
}

/// Working buffers of [`clip_grain_with`], reused from grain to grain (the clipper's
/// temporaries were two allocations per grain, plus regrowth).
#[derive(Default)]
pub(crate) struct ClipScratch {
    verts: Vec<RVert>,
    out: Vec<RVert>,
    s: Vec<f64>,
}

/// Clips grain `g`'s disc by the lines of its contacts `cs` (indices into `contacts`).
pub(crate) fn clip_grain(
    input: &MeshInput<'_>,
    contacts: &ContactList,
    lines: &[ContactLine],
    g: u32,
    cs: &[u32],
) -> Region {
    clip_grain_with(input, contacts, lines, g, cs, &mut ClipScratch::default())
}

/// [`clip_grain`] with caller-owned working buffers.
pub(crate) fn clip_grain_with(
    input: &MeshInput<'_>,
    contacts: &ContactList,
    lines: &[ContactLine],
    g: u32,
    cs: &[u32],
    scratch: &mut ClipScratch,
) -> Region {
    let gi = g as usize;
    let c = [input.x[gi], input.y[gi]];
    let r = input.radius[gi];
    let mut region = Region {
        full: true,
        verts: std::mem::take(&mut scratch.verts),
        ang: Vec::new(),
    };
    region.verts.clear();
    let mut out = std::mem::take(&mut scratch.out);
    let s = &mut scratch.s;
    for &ci in cs {
        let cl = &lines[ci as usize];
        if !cl.ok {
            continue;
        }
        let is_a = contacts.a[ci as usize] == g;
        let other = if is_a {
            partner_code(contacts.partner[ci as usize])
        } else {
            contacts.a[ci as usize]
        };
        // This grain's half-plane n·p ≤ d (exact negation for the second grain).
        let (n, d) = if is_a {
            (cl.n, cl.n[0] * cl.foot[0] + cl.n[1] * cl.foot[1])
        } else {
            (
                [-cl.n[0], -cl.n[1]],
                -(cl.n[0] * cl.foot[0] + cl.n[1] * cl.foot[1]),
            )
        };
        // Chord ends as this grain sees them: `pm` is where a CCW walk leaves the half-plane,
        // `pp` where it re-enters.
        let (side_m, side_p) = if is_a { (0u8, 1u8) } else { (1u8, 0u8) };
        let pm = RVert {
            key: VKey::Chord(ci, side_m),
            p: cl.end(side_m),
            edge: EdgeKind::Line(ci),
        };
        let pp = RVert {
            key: VKey::Chord(ci, side_p),
            p: cl.end(side_p),
            edge: EdgeKind::Arc,
        };
        if region.full {
            region.full = false;
            region.verts.clear();
            region.verts.push(pm);
            region.verts.push(pp);
            continue;
        }
        let m = region.verts.len();
        if m < 2 {
            break;
        }
        s.clear();
        s.extend(
            region
                .verts
                .iter()
                .map(|v| n[0] * v.p[0] + n[1] * v.p[1] - d),
        );
        // With every vertex inside, the chord can only cut into an arc: the first arc holding
        // `pm` is remembered, so the loop below does not test `pm` on it and the arcs before
        // it again (the same test on the same points).
        let all_in = s.iter().all(|&v| v <= 0.0);
        let mut hit = usize::MAX;
        if all_in {
            match (0..m).find(|&k| {
                region.verts[k].edge == EdgeKind::Arc
                    && on_arc(c, region.verts[k].p, region.verts[(k + 1) % m].p, pm.p)
            }) {
                Some(k) => hit = k,
                None => continue, // nothing cut off
            }
        }
        out.clear();
        for k in 0..m {
            let a = region.verts[k];
            let b = region.verts[(k + 1) % m];
            let (sa, sb) = (s[k], s[(k + 1) % m]);
            let (ain, bin) = (sa <= 0.0, sb <= 0.0);
            if ain {
                out.push(a);
            }
            match a.edge {
                EdgeKind::Line(lc) => {
                    if ain != bin {
                        let lother = {
                            let la = contacts.a[lc as usize];
                            if la == g {
                                partner_code(contacts.partner[lc as usize])
                            } else {
                                la
                            }
                        };
                        let key = triple_key(g, lother, other);
                        let t = sa / (sa - sb);
                        let fb = [
                            a.p[0] + t * (b.p[0] - a.p[0]),
                            a.p[1] + t * (b.p[1] - a.p[1]),
                        ];
                        let p = match key {
                            VKey::Triple(gs) => triple_position(input, gs, fb),
                            VKey::Corner(w1, w2) => corner_position(&input.walls, w1, w2),
                            _ => fb,
                        };
                        let edge = if ain { EdgeKind::Line(ci) } else { a.edge };
                        out.push(RVert { key, p, edge });
                    }
                }
                EdgeKind::Arc => match (ain, bin) {
                    (true, false) => out.push(pm),
                    (false, true) => out.push(pp),
                    (true, true) => {
                        let pm_on = if all_in && k <= hit {
                            k == hit
                        } else {
                            on_arc(c, a.p, b.p, pm.p)
                        };
                        if pm_on && on_arc(c, a.p, b.p, pp.p) {
                            out.push(pm);
                            out.push(pp);
                        }
                    }
                    (false, false) => {
                        if on_arc(c, a.p, b.p, pm.p) && on_arc(c, a.p, b.p, pp.p) {
                            out.push(pp);
                            out.push(pm);
                        }
                    }
                },
            }
        }
        std::mem::swap(&mut region.verts, &mut out);
        if region.verts.len() < 2 {
            region.verts.clear();
            break;
        }
    }
    let _ = r;
    // The result gets exactly sized vectors; the working ones go back to the scratch.
    let verts = region.verts.to_vec();
    scratch.verts = std::mem::replace(&mut region.verts, verts);
    scratch.out = out;
    // Polar angles are read only at the ends of arc edges (`arc_span`, `polygonise`): other
    // vertices (between two lines, most of them at low porosity) skip the `atan2` and hold NaN.
    let m = region.verts.len();
    region.ang = (0..m)
        .map(|k| {
            let v = &region.verts[k];
            if v.edge == EdgeKind::Arc || region.verts[(k + m - 1) % m].edge == EdgeKind::Arc {
                angle_from(c, v.p)
            } else {
                f64::NAN
            }
        })
        .collect();
    region
}

/// Key of the intersection of two lines of grain `g` whose other sites are `o1` and `o2`.
fn triple_key(g: u32, o1: u32, o2: u32) -> VKey {
    let wall_base = u32::MAX - 3;
    if o1 >= wall_base && o2 >= wall_base {
        let (a, b) = ((o1 - wall_base) as u8, (o2 - wall_base) as u8);
        return VKey::Corner(a.min(b), a.max(b));
    }
    let mut gs = [g, o1, o2];
    gs.sort_unstable();
    VKey::Triple(gs)
}

/// Exact area of a region \[m²\]: the polygon of its vertices plus a circular segment per arc.
pub(crate) fn exact_area(region: &Region, c: [f64; 2], r: f64) -> f64 {
    if region.full {
        return PI * r * r;
    }
    let m = region.verts.len();
    if m < 2 {
        return 0.0;
    }
    let mut a = 0.0;
    for k in 0..m {
        let p = region.verts[k].p;
        let q = region.verts[(k + 1) % m].p;
        a += 0.5 * ((p[0] - c[0]) * (q[1] - c[1]) - (q[0] - c[0]) * (p[1] - c[1]));
        if region.verts[k].edge == EdgeKind::Arc {
            let span = arc_span(region, k, c);
            a += 0.5 * r * r * (span - span.sin());
        }
    }
    a
}

/// Radial factor of arc grid vertex `k`: `1 − (1 + k mod 5)·1e-10`. All boundary points of a
/// grain lie on one circle, and four cocircular points send every Delaunay in-circle test of
/// spade's robust predicates down the slow exact path (measured: half the build time). Pulling
/// the arc vertices inside by ≤ 5e-10·R (≤ 3e-13 m, far below the 1e-9 m gaps the mesher must
/// resolve) breaks the ties while keeping them on a body-fixed, remesh-reproducible grid.
#[inline]
pub(crate) fn arc_radius_factor(k: u32) -> f64 {
    1.0 - (1.0 + (k % 5) as f64) * 1e-10
}

/// A polygon vertex: key and position.
pub(crate) type PVert = (VKey, [f64; 2]);

/// Polygonises a region: arcs get the body-fixed grid vertices `θ + k·2π/n_seg` that lie more
/// than `0.3·2π/n_seg` from the arc ends (so unchanged arcs are reproduced by every remesh),
/// the bottom wall edge gets the slot ends that fall on it. `grid[k] = sin_cos(k·2π/n_seg)`.
/// Appends to `out`, CCW.
pub(crate) fn polygonise(
    input: &MeshInput<'_>,
    contacts: &ContactList,
    region: &Region,
    g: u32,
    n_seg: usize,
    slot: (f64, f64),
    grid: &[(f64, f64)],
    out: &mut Vec<PVert>,
) {
    let gi = g as usize;
    let c = [input.x[gi], input.y[gi]];
    let r = input.radius[gi];
    let th = input.theta[gi];
    let step = TAU / n_seg as f64;
    // Grid directions θ + k·step by rotating the shared table `grid[k] = sin_cos(k·step)` by θ:
    // one `sin_cos` per grain instead of one per arc vertex.
    let (s_th, c_th) = th.sin_cos();
    let arc_point = |k: i64| -> PVert {
        let kk = k.rem_euclid(n_seg as i64) as u32;
        let (sk, ck) = grid[kk as usize];
        let (sn, cs) = (s_th * ck + c_th * sk, c_th * ck - s_th * sk);
        let rr = r * arc_radius_factor(kk);
        (VKey::Arc(g, kk), [c[0] + rr * cs, c[1] + rr * sn])
    };
    out.clear();
    if region.full {
        for k in 0..n_seg as i64 {
            out.push(arc_point(k));
        }
        return;
    }
    let m = region.verts.len();
    if m < 2 {
        return;
    }
    let delta = 0.3 * step;
    for k in 0..m {
        let a = region.verts[k];
        let b = region.verts[(k + 1) % m];
        out.push((a.key, a.p));
        match a.edge {
            EdgeKind::Arc => {
                let alpha = vert_angle(region, k, c);
                let span = arc_span(region, k, c);
                let rel = rem_tau(alpha - th);
                let k_lo = ((rel + delta) / step).floor() as i64 + 1;
                let k_hi = ((rel + span - delta) / step).ceil() as i64 - 1;
                for kk in k_lo..=k_hi {
                    out.push(arc_point(kk));
                }
            }
            EdgeKind::Line(lc) => {
                if contacts.partner[lc as usize] == Partner::Wall(Wall::Bottom) {
                    let y = input.walls.y_min;
                    for (side, xs) in [(0u8, slot.0), (1u8, slot.1)] {
                        if xs > a.p[0] && xs < b.p[0] {
                            out.push((VKey::SlotEnd(side), [xs, y]));
                        }
                    }
                }
            }
        }
    }
    if out.len() < 3 {
        // A tiny cap: add the middle of every arc so the polygon has an area.
        let mut extra: Vec<PVert> = Vec::with_capacity(out.len() + m);
        let mut idx = 0;
        for k in 0..m {
            let a = region.verts[k];
            while idx < out.len() && out[idx].0 != a.key {
                idx += 1;
            }
            extra.push((a.key, a.p));
            if a.edge == EdgeKind::Arc && arc_span(region, k, c) > 0.0 {
                let alpha = vert_angle(region, k, c);
                let span = arc_span(region, k, c);
                let psi = alpha + 0.5 * span;
                let (sn, cs) = psi.sin_cos();
                let rr = r * arc_radius_factor(k as u32 + 1);
                extra.push((VKey::ArcMid(g, k as u32), [c[0] + rr * cs, c[1] + rr * sn]));
            }
        }
        *out = extra;
    }
}
