//! Mesh motion between remeshes and the remesh triggers (spec §2).
//!
//! Vertices follow their grains: arc vertices rigidly (rotated with the grain, at the current
//! radius, so thermal expansion scales them radially), contact-line ends as the current
//! circle–circle (or circle–wall) intersections, triple points as the current radical centres,
//! wall vertices with their walls. The topology is frozen until [`needs_remesh`] says otherwise.

use crate::contact::Partner;
use crate::contact::{pair_chord, wall_chord};
use crate::error::MeshError;
use crate::input::{MeshInput, Wall};
use crate::mesh::NONE;
use crate::mesh::{tri_area, Mesh};
use crate::solid_region::{contact_line, corner_position, triple_position, VKey};
use serde::{Deserialize, Serialize};

/// Why the mesh must be rebuilt.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum RemeshReason {
    /// A near pair started to overlap.
    ContactAppeared {
        /// Grain.
        a: u32,
        /// Its new partner.
        partner: Partner,
    },
    /// Contact `contact` (index into [`Mesh::contacts`]) no longer overlaps.
    ContactLost {
        /// Contact index.
        contact: u32,
    },
    /// A cell's area fell below `degenerate_fraction` of its built area (or inverted).
    TriangleDegenerate {
        /// `true` for a VP, `false` for a solid cell.
        vp: bool,
        /// Cell index.
        cell: u32,
    },
    /// Accumulated motion of a grain (or wall, `grain = None`) passed the threshold.
    Motion {
        /// The grain, or `None` for a wall.
        grain: Option<u32>,
        /// Its accumulated motion [m].
        amount: f64,
    },
    /// The caller asked for a rebuild.
    Forced,
}

fn check_len(mesh: &Mesh, input: &MeshInput<'_>) -> Result<(), MeshError> {
    let n = mesh.n_grains;
    for (name, len) in [
        ("x", input.x.len()),
        ("y", input.y.len()),
        ("radius", input.radius.len()),
        ("theta", input.theta.len()),
    ] {
        if len != n {
            return Err(MeshError::BadParameter {
                field: name,
                value: len as f64,
                reason: "grain array length differs from the mesh's grain count",
            });
        }
    }
    Ok(())
}

/// `(sin x, cos x)`; a Taylor series for the small rotations between remeshes (error below
/// 1e-18 for |x| < 0.1, several times cheaper than `sin_cos`), `sin_cos` otherwise.
#[inline]
fn small_sin_cos(x: f64) -> (f64, f64) {
    if x.abs() < 0.1 {
        let x2 = x * x;
        // Reciprocal constants: multiplications instead of nine divisions (the relative
        // round-off of 1/6 etc. is 1e-16, far below the series' truncation error).
        const R6: f64 = 1.0 / 6.0;
        const R20: f64 = 1.0 / 20.0;
        const R42: f64 = 1.0 / 42.0;
        const R72: f64 = 1.0 / 72.0;
        const R12: f64 = 1.0 / 12.0;
        const R30: f64 = 1.0 / 30.0;
        const R56: f64 = 1.0 / 56.0;
        const R90: f64 = 1.0 / 90.0;
        let s = x * (1.0 - x2 * R6 * (1.0 - x2 * R20 * (1.0 - x2 * R42 * (1.0 - x2 * R72))));
        let c = 1.0
            - x2 * 0.5 * (1.0 - x2 * R12 * (1.0 - x2 * R30 * (1.0 - x2 * R56 * (1.0 - x2 * R90))));
        (s, c)
    } else {
        x.sin_cos()
    }
}

/// Moves every vertex to the current grain and wall state (positions only).
pub(crate) fn update_positions(mesh: &mut Mesh, input: &MeshInput<'_>) -> Result<(), MeshError> {
    check_len(mesh, input)?;
    let n = mesh.n_grains;
    let mo = &mesh.motion;
    // Equal lengths let one bounds check per index cover both coordinate arrays.
    let nv = mesh.vx.len();
    let (vx, vy) = (&mut mesh.vx[..nv], &mut mesh.vy[..nv]);
    // Arc vertices, grain by grain: one rotation (since the build, scaled by the current radius)
    // per grain, then a contiguous loop over its vertices.
    let th0 = &mesh.build.theta[..n];
    let (gx, gy, gr, gt) = (
        &input.x[..n],
        &input.y[..n],
        &input.radius[..n],
        &input.theta[..n],
    );
    for g in 0..n {
        let (s, c) = small_sin_cos(gt[g] - th0[g]);
        let r = gr[g];
        let (rc, rs) = (r * c, r * s);
        let (x0, y0) = (gx[g], gy[g]);
        let (lo, hi) = (mo.arc_start[g] as usize, mo.arc_start[g + 1] as usize);
        for ((&v, &u0), &u1) in mo.arc_v[lo..hi]
            .iter()
            .zip(&mo.arc_ux[lo..hi])
            .zip(&mo.arc_uy[lo..hi])
        {
            vx[v as usize] = x0 + rc * u0 - rs * u1;
            vy[v as usize] = y0 + rs * u0 + rc * u1;
        }
    }
    for &(v, g) in &mo.centre {
        vx[v as usize] = input.x[g as usize];
        vy[v as usize] = input.y[g as usize];
    }
    // Chord ends: one circle–circle (or circle–wall) intersection per contact gives both, by
    // the build's formulas (`pair_chord`, `wall_chord`, `ContactLine::end`), so a vertex shared
    // with a rebuild is bit-identical.
    let mut lost = false;
    let mut put = |v: u32, p: [f64; 2]| {
        if v != NONE {
            vx[v as usize] = p[0];
            vy[v as usize] = p[1];
        }
    };
    for &[a, b, v0, v1] in &mo.pair {
        let (a, b) = (a as usize, b as usize);
        match pair_chord(gx[a], gy[a], gr[a], gx[b], gy[b], gr[b]) {
            Some((f, nn, h)) => {
                put(v0, [f[0] + h * nn[1], f[1] - h * nn[0]]);
                put(v1, [f[0] - h * nn[1], f[1] + h * nn[0]]);
            }
            None => lost = true,
        }
    }
    for &(a, w, [v0, v1]) in &mo.wall {
        let a = a as usize;
        match wall_chord(gx[a], gy[a], gr[a], w, input.walls.position(w)) {
            Some((f, nn, h)) => {
                put(v0, [f[0] + h * nn[1], f[1] - h * nn[0]]);
                put(v1, [f[0] - h * nn[1], f[1] + h * nn[0]]);
            }
            None => lost = true,
        }
    }
    mesh.lost_contact = lost;
    let (slo, shi) = mesh.params.slot.extent();
    for &v in &mo.other {
        let v = v as usize;
        let p = match mo.key[v] {
            VKey::Triple(gs) => triple_position(input, gs, [vx[v], vy[v]]),
            VKey::Corner(a, b) => corner_position(&input.walls, a, b),
            VKey::SlotEnd(s) => [if s == 0 { slo } else { shi }, input.walls.y_min],
            _ => [vx[v], vy[v]],
        };
        vx[v] = p[0];
        vy[v] = p[1];
    }
    Ok(())
}

/// Moves the mesh with the grains and walls and updates every VP's area, volume `V = area·t`
/// and `dV/dt = (V_new − V_old)/dt` (Eq. 25; the finite difference makes the flow's mass update
/// exactly consistent with the volume change). `dt` [s] > 0.
pub fn move_mesh(mesh: &mut Mesh, input: &MeshInput<'_>, dt: f64) -> Result<(), MeshError> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(MeshError::BadParameter {
            field: "dt",
            value: dt,
            reason: "time step must be finite and > 0",
        });
    }
    update_positions(mesh, input)?;
    let t = mesh.params.thickness;
    let inv_dt = 1.0 / dt;
    let nv = mesh.vx.len();
    let (vx, vy) = (&mesh.vx[..nv], &mesh.vy[..nv]);
    for (((&tv, dvdt), vol), area) in mesh
        .vp_tri
        .iter()
        .zip(mesh.vp_dvdt.iter_mut())
        .zip(mesh.vp_volume.iter_mut())
        .zip(mesh.vp_area.iter_mut())
    {
        let a = tri_area(vx, vy, tv);
        let v = a * t;
        *dvdt = (v - *vol) * inv_dt;
        *vol = v;
        *area = a;
    }
    Ok(())
}

/// Recomputes the solid cell areas from the current vertex positions (for the heat solver;
/// separate from [`move_mesh`] because flow does not need it every step).
pub fn update_solid_areas(mesh: &mut Mesh) {
    for i in 0..mesh.solid_tri.len() {
        mesh.solid_area[i] = tri_area(&mesh.vx, &mesh.vy, mesh.solid_tri[i]);
    }
}

/// Checks the remesh triggers against the current geometry (call after [`move_mesh`]).
/// Returns the first trigger found, in the order: contact lost, contact appeared, degenerate
/// triangle, motion.
pub fn needs_remesh(mesh: &Mesh, input: &MeshInput<'_>) -> Result<Option<RemeshReason>, MeshError> {
    check_len(mesh, input)?;
    let w = &input.walls;
    let overlap = |a: u32, p: Partner| -> f64 {
        let a = a as usize;
        let (x, y, r) = (input.x[a], input.y[a], input.radius[a]);
        match p {
            Partner::Grain(b) => {
                let b = b as usize;
                r + input.radius[b] - crate::mesh::len2(input.x[b] - x, input.y[b] - y)
            }
            Partner::Wall(wall) => {
                let p = w.position(wall);
                r - match wall {
                    Wall::Left => x - p,
                    Wall::Right => p - x,
                    Wall::Bottom => y - p,
                    Wall::Top => p - y,
                }
            }
        }
    };
    let cs = &mesh.contacts;
    for c in 0..cs.len() {
        // The chord test repeats the last move's (flagged in `lost_contact`), so it only runs
        // when that flag is set.
        if overlap(cs.a[c], cs.partner[c]) <= 0.0
            || (mesh.lost_contact && !contact_line(input, cs.a[c], cs.partner[c]).ok)
        {
            return Ok(Some(RemeshReason::ContactLost { contact: c as u32 }));
        }
    }
    let near = &mesh.build.near;
    for k in 0..near.a.len() {
        if overlap(near.a[k], near.partner[k]) > 0.0 {
            return Ok(Some(RemeshReason::ContactAppeared {
                a: near.a[k],
                partner: near.partner[k],
            }));
        }
    }
    let f = mesh.params.degenerate_fraction;
    // `vp_area` is always the area at the current vertex positions (every move and rebuild
    // sets it by the same `tri_area`), so it is read instead of recomputed.
    for i in 0..mesh.vp_tri.len() {
        if mesh.vp_area[i] <= f * mesh.build.vp_area[i] {
            return Ok(Some(RemeshReason::TriangleDegenerate {
                vp: true,
                cell: i as u32,
            }));
        }
    }
    let (vx, vy) = (&mesh.vx[..], &mesh.vy[..mesh.vx.len()]);
    for i in 0..mesh.solid_tri.len() {
        if tri_area(vx, vy, mesh.solid_tri[i]) <= f * mesh.build.solid_area[i] {
            return Ok(Some(RemeshReason::TriangleDegenerate {
                vp: false,
                cell: i as u32,
            }));
        }
    }
    let limit = mesh.params.motion_fraction * mesh.build.d_min;
    let b = &mesh.build;
    for g in 0..mesh.n_grains {
        let m = crate::mesh::len2(input.x[g] - b.x[g], input.y[g] - b.y[g])
            + input.radius[g] * (input.theta[g] - b.theta[g]).abs()
            + (input.radius[g] - b.radius[g]).abs();
        if m > limit {
            return Ok(Some(RemeshReason::Motion {
                grain: Some(g as u32),
                amount: m,
            }));
        }
    }
    if let Some(bw) = b.walls {
        for wall in Wall::ALL {
            let m = (w.position(wall) - bw.position(wall)).abs();
            if m > limit {
                return Ok(Some(RemeshReason::Motion {
                    grain: None,
                    amount: m,
                }));
            }
        }
    }
    Ok(None)
}
