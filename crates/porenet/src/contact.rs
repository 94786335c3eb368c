//! Contacts: overlapping grain pairs and grain–wall overlaps, found geometrically.
//!
//! porenet finds its contacts itself (every overlap must become a contact line, or the solid
//! cells would overlap), so a DEM contact list is not needed to build a mesh; the coupling maps a
//! DEM contact to the mesh's with [`ContactList::find`].

use crate::error::MeshError;
use crate::input::{MeshInput, Wall};
use serde::{Deserialize, Serialize};

/// The other side of a contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Partner {
    /// Another grain (index).
    Grain(u32),
    /// A wall.
    Wall(Wall),
}

/// Contacts as sorted parallel arrays: contact `c` is grain `a[c]` against `partner[c]`, with
/// `a < b` for grain pairs; sorted by `(a, partner)` with grains before walls.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactList {
    /// First grain.
    pub a: Vec<u32>,
    /// The partner (grain with a larger index, or wall).
    pub partner: Vec<Partner>,
    /// Overlap at detection \[m\]: `Ra + Rb − d` for pairs, `R − distance to wall` for walls.
    pub overlap: Vec<f64>,
}

/// Code of a partner used for sorting and hashing: grains first, walls after.
pub(crate) fn partner_code(p: Partner) -> u32 {
    match p {
        Partner::Grain(j) => j,
        Partner::Wall(w) => u32::MAX - 3 + w as u32,
    }
}

impl ContactList {
    /// Number of contacts.
    pub fn len(&self) -> usize {
        self.a.len()
    }

    /// `true` if there is no contact.
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }

    /// Index of the contact between grain `a` and `partner` (grain pairs in either order), if
    /// any. Binary search: O(log n).
    pub fn find(&self, a: u32, partner: Partner) -> Option<usize> {
        self.find_hinted(a, partner, usize::MAX)
    }

    /// [`ContactList::find`], trying index `hint` first (e.g. where the same pair was found on
    /// the last step): one comparison instead of the search when it is right, the same answer
    /// whatever `hint` is.
    pub fn find_hinted(&self, a: u32, partner: Partner, hint: usize) -> Option<usize> {
        let (a, p) = match partner {
            Partner::Grain(b) if b < a => (b, Partner::Grain(a)),
            _ => (a, partner),
        };
        if hint < self.a.len() && self.a[hint] == a && self.partner[hint] == p {
            return Some(hint);
        }
        let key = (a, partner_code(p));
        let mut lo = 0usize;
        let mut hi = self.a.len();
        while lo < hi {
            let mid = (lo + hi) / 2;
            let k = (self.a[mid], partner_code(self.partner[mid]));
            if k < key {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        (lo < self.a.len() && self.a[lo] == a && self.partner[lo] == p).then_some(lo)
    }
}

/// A grain pair or grain–wall pair that is not in contact but whose gap is below the detection
/// margin: the only places where a new contact can appear before the next remesh.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NearPairs {
    /// First grain.
    pub a: Vec<u32>,
    /// Partner.
    pub partner: Vec<Partner>,
}

/// Canonical chord of a grain pair `i < j` as the mesh places its ends: the foot of the radical
/// line `f = c_i + k·(c_j − c_i)` and the half-chord vector `hv = q·(c_j − c_i)` (= h·n), with
/// `k = a/d`, `q = h/d` taken from `1/d²`, so one division and one square root (the centre
/// distance itself is not needed). The ends are `f ± hv⊥` ([`chord_end`]). Also returns `q`.
/// `None` if the circles do not cut each other (`q² ≤ 0` in floating point, which also covers
/// tangency). Every code path (contact detection, build, motion, [`pair_chord`]) uses this one
/// function, so they agree on which pairs cut and the build and the motion get bit-identical
/// chord ends.
#[inline]
pub(crate) fn pair_chord_vec(
    xi: f64,
    yi: f64,
    ri: f64,
    xj: f64,
    yj: f64,
    rj: f64,
) -> Option<([f64; 2], [f64; 2], f64)> {
    let dx = xj - xi;
    let dy = yj - yi;
    let d2 = dx * dx + dy * dy;
    if d2 <= 0.0 {
        return None;
    }
    let inv = 1.0 / d2;
    // k = a/d = k′/d² with k′ = (d² + r_i² − r_j²)/2, and q = h/d = √(r_i²·d² − k′²)/d²: the
    // division and the square root do not wait for each other (the motion update's chord
    // kernel is bound by that chain, docs/performance/porenet.md "Session 18").
    let ri2 = ri * ri;
    let kp = (d2 + ri2 - rj * rj) * 0.5;
    let q2 = ri2 * d2 - kp * kp;
    if q2 <= 0.0 {
        return None;
    }
    let k = kp * inv;
    let q = q2.sqrt() * inv;
    Some(([xi + k * dx, yi + k * dy], [q * dx, q * dy], q))
}

/// Chord end `side` of a chord with foot `f` and half-chord vector `hv` (= h·n): side 0 is
/// `f − h·n⊥`, side 1 `f + h·n⊥` (n⊥ = n rotated +90°).
#[inline]
pub(crate) fn chord_end(f: [f64; 2], hv: [f64; 2], side: u8) -> [f64; 2] {
    if side == 0 {
        [f[0] + hv[1], f[1] - hv[0]]
    } else {
        [f[0] - hv[1], f[1] + hv[0]]
    }
}

/// The chord of [`pair_chord_vec`] as foot, unit normal from `i` to `j` and half chord (for the
/// virtual work's Jacobians).
#[inline]
pub(crate) fn pair_chord(
    xi: f64,
    yi: f64,
    ri: f64,
    xj: f64,
    yj: f64,
    rj: f64,
) -> Option<([f64; 2], [f64; 2], f64)> {
    let (foot, _, q) = pair_chord_vec(xi, yi, ri, xj, yj, rj)?;
    let (dx, dy) = (xj - xi, yj - yi);
    let d = (dx * dx + dy * dy).sqrt();
    Some((foot, [dx / d, dy / d], q * d))
}

/// Chord of grain `(x, y, r)` cut by wall `w` at position `p`: foot, outward normal, half chord.
#[inline]
pub(crate) fn wall_chord(
    x: f64,
    y: f64,
    r: f64,
    w: Wall,
    p: f64,
) -> Option<([f64; 2], [f64; 2], f64)> {
    let n = w.outward_normal();
    let (foot, dist) = match w {
        Wall::Left => ([p, y], x - p),
        Wall::Right => ([p, y], p - x),
        Wall::Bottom => ([x, p], y - p),
        Wall::Top => ([x, p], p - y),
    };
    let h2 = r * r - dist * dist;
    if h2 <= 0.0 || dist <= 0.0 {
        return None;
    }
    Some((foot, n, h2.sqrt()))
}

/// Finds every contact (pairs whose circles cut each other, grains cut by a wall) and every near
/// pair (gap below `margin`), with a cell grid: O(n).
pub fn detect_contacts(
    input: &MeshInput<'_>,
    margin: f64,
) -> Result<(ContactList, NearPairs), MeshError> {
    input.validate()?;
    let n = input.len();
    let mut contacts = ContactList::default();
    let mut near = NearPairs::default();
    if n == 0 {
        return Ok((contacts, near));
    }
    let w = &input.walls;
    let r_max = input.radius.iter().cloned().fold(0.0, f64::max);
    let cell = (2.0 * r_max + margin).max(1e-300);
    let nx = (((w.x_max - w.x_min) / cell).floor() as usize).clamp(1, 1 << 12);
    let ny = (((w.y_max - w.y_min) / cell).floor() as usize).clamp(1, 1 << 12);
    let cx = |x: f64| (((x - w.x_min) / (w.x_max - w.x_min) * nx as f64) as usize).min(nx - 1);
    let cy = |y: f64| (((y - w.y_min) / (w.y_max - w.y_min) * ny as f64) as usize).min(ny - 1);
    // Counting sort of grains into cells (CSR), deterministic.
    let mut start = vec![0u32; nx * ny + 1];
    let mut cell_of = vec![0u32; n];
    for i in 0..n {
        let c = cy(input.y[i]) * nx + cx(input.x[i]);
        cell_of[i] = c as u32;
        start[c + 1] += 1;
    }
    for c in 0..nx * ny {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut items = vec![0u32; n];
    for i in 0..n {
        let c = cell_of[i] as usize;
        items[fill[c] as usize] = i as u32;
        fill[c] += 1;
    }
    let mut row: Vec<(u32, f64)> = Vec::new();
    let mut row_near: Vec<u32> = Vec::new();
    for i in 0..n {
        let (xi, yi, ri) = (input.x[i], input.y[i], input.radius[i]);
        let c = cell_of[i] as usize;
        let (ci, cj) = ((c % nx) as isize, (c / nx) as isize);
        row.clear();
        row_near.clear();
        for dj in -1..=1isize {
            for di in -1..=1isize {
                let (a, b) = (ci + di, cj + dj);
                if a < 0 || b < 0 || a >= nx as isize || b >= ny as isize {
                    continue;
                }
                let cc = b as usize * nx + a as usize;
                for &j in &items[start[cc] as usize..start[cc + 1] as usize] {
                    let j = j as usize;
                    if j <= i {
                        continue;
                    }
                    let (xj, yj, rj) = (input.x[j], input.y[j], input.radius[j]);
                    let d2 = (xj - xi).powi(2) + (yj - yi).powi(2);
                    // Most candidates of the 3 × 3 cells are far: this test without the square
                    // root drops only pairs that fail both tests below by a relative 5e-11, far
                    // above their round-off (1e-16), so the same pairs are kept.
                    let reach = ri + rj + margin;
                    if d2 > reach * reach * (1.0 + 1e-10) {
                        continue;
                    }
                    let d = d2.sqrt();
                    let overlap = ri + rj - d;
                    if overlap > 0.0 {
                        if d <= (ri - rj).abs() {
                            let (inner, outer) = if ri < rj { (i, j) } else { (j, i) };
                            return Err(MeshError::GrainInsideGrain {
                                inner,
                                outer,
                                distance: d,
                                r_inner: input.radius[inner],
                                r_outer: input.radius[outer],
                            });
                        }
                        if pair_chord_vec(xi, yi, ri, xj, yj, rj).is_some() {
                            row.push((j as u32, overlap));
                            continue;
                        }
                    }
                    if overlap > -margin {
                        row_near.push(j as u32);
                    }
                }
            }
        }
        row.sort_by_key(|p| p.0);
        row_near.sort_unstable();
        for &(j, ov) in &row {
            contacts.a.push(i as u32);
            contacts.partner.push(Partner::Grain(j));
            contacts.overlap.push(ov);
        }
        for &j in &row_near {
            near.a.push(i as u32);
            near.partner.push(Partner::Grain(j));
        }
        for wall in Wall::ALL {
            let p = w.position(wall);
            let dist = match wall {
                Wall::Left => xi - p,
                Wall::Right => p - xi,
                Wall::Bottom => yi - p,
                Wall::Top => p - yi,
            };
            let ov = ri - dist;
            if ov > 0.0 && wall_chord(xi, yi, ri, wall, p).is_some() {
                contacts.a.push(i as u32);
                contacts.partner.push(Partner::Wall(wall));
                contacts.overlap.push(ov);
            } else if ov > -margin {
                near.a.push(i as u32);
                near.partner.push(Partner::Wall(wall));
            }
        }
    }
    Ok((contacts, near))
}
