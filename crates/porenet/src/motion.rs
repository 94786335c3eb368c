//! Mesh motion between remeshes and the remesh triggers (spec §2).
//!
//! Vertices follow their grains: arc vertices rigidly (rotated with the grain, at the current
//! radius, so thermal expansion scales them radially), contact-line ends as the current
//! circle–circle (or circle–wall) intersections, triple points as the current radical centres,
//! wall vertices with their walls. The topology is frozen until [`needs_remesh`] says otherwise.

use crate::contact::Partner;
use crate::error::MeshError;
use crate::input::{MeshInput, Wall};
use crate::mesh::{tri_area, Mesh};
use crate::solid_region::contact_line;
use serde::{Deserialize, Serialize};

/// Why the mesh must be rebuilt.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum RemeshReason {
    /// A near pair started to overlap (by more than
    /// [`MeshParams::contact_appear_fraction`](crate::MeshParams)·d_min).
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
        /// Its accumulated motion \[m\].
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

/// Moves every vertex to the current grain and wall state (positions only; in parallel over
/// vertex ranges, see [`crate::motion_split`]).
pub(crate) fn update_positions(mesh: &mut Mesh, input: &MeshInput<'_>) -> Result<(), MeshError> {
    check_len(mesh, input)?;
    crate::motion_split::update_positions_split(mesh, input);
    Ok(())
}

/// Moves the mesh with the grains and walls and updates every VP's area, volume `V = area·t`
/// and `dV/dt = (V_new − V_old)/dt` (Eq. 25; the finite difference makes the flow's mass update
/// exactly consistent with the volume change). `dt` \[s\] > 0.
pub fn move_mesh(mesh: &mut Mesh, input: &MeshInput<'_>, dt: f64) -> Result<(), MeshError> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(MeshError::BadParameter {
            field: "dt",
            value: dt,
            reason: "time step must be finite and > 0",
        });
    }
    check_len(mesh, input)?;
    crate::motion_split::move_split(mesh, input, dt);
    Ok(())
}

/// Recomputes the solid cell areas from the current vertex positions (for the heat solver;
/// separate from [`move_mesh`] because flow does not need it every step).
pub fn update_solid_areas(mesh: &mut Mesh) {
    for i in 0..mesh.solid_tri.len() {
        mesh.solid_area[i] = tri_area(&mesh.vxy, mesh.solid_tri[i]);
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
    let appear = mesh.params.contact_appear_fraction * mesh.build.d_min;
    for k in 0..near.a.len() {
        if overlap(near.a[k], near.partner[k]) > appear {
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
    for i in 0..mesh.solid_tri.len() {
        if tri_area(&mesh.vxy, mesh.solid_tri[i]) <= f * mesh.build.solid_area[i] {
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
