//! The fluid-volume changes that make the spec's segment-rule forces ([`crate::fluid_forces`])
//! energy-consistent: `ΔV_p = Σ_g (∂F_g/∂P_p)·Δq_g` (plus the walls), the transpose of the force
//! rule applied to the grains' (and walls') displacements over a step.
//!
//! Why: the segment rule (each VP's pressure on its grain segments, the S2S mean pressure on the
//! contact lines) wedges contacts open as the paper intends, but it is not the gradient of the
//! mesh's VP volumes, so with mesh volumes the fluid's work and the grains' work differ and the
//! coupling is non-conservative (docs/coupling.md, session 2). Taking the VP volume changes from
//! the force rule itself makes `Σ_p P_p·ΔV_p` equal the work of the forces on the grains and walls
//! exactly, for any pressures: the fluid loses what the grains gain. The forces are linear in the
//! pressures, so the transpose is the same loops with the pressure replaced by the displacement.

use crate::contact::Partner;
use crate::error::MeshError;
use crate::input::{MeshInput, Wall};
use crate::mesh::{Mesh, NONE};

/// Displacements over one step: grain centres \[m\], rotations \[rad\], and each wall's outward
/// displacement (index `Wall as usize`) \[m\], or `None` when the walls take no fluid load.
#[derive(Debug, Clone, Copy)]
pub struct Displacements<'a> {
    /// Δx per grain \[m\].
    pub dx: &'a [f64],
    /// Δy per grain \[m\].
    pub dy: &'a [f64],
    /// Δθ per grain \[rad\].
    pub dtheta: &'a [f64],
    /// Outward displacement of each wall \[m\]; `None`: walls do no work on the fluid.
    pub walls: Option<[f64; 4]>,
}

/// The weights with which S2S channel `k`'s pressure is made of VP pressures, as
/// [`crate::s2s_mean_pressure`] makes it.
fn s2s_weights(mesh: &Mesh, k: usize) -> [(u32, f64); 2] {
    let s = &mesh.s2s;
    match (s.vp_a[k], s.vp_b[k]) {
        (NONE, NONE) => [(s.vp_fallback[k], 1.0), (NONE, 0.0)],
        (a, NONE) => [(a, 1.0), (NONE, 0.0)],
        (NONE, b) => [(b, 1.0), (NONE, 0.0)],
        (a, b) => [(a, 0.5), (b, 0.5)],
    }
}

/// `ΔV_p` \[m³\] of every VP for the displacements `d`, written into `out`: what
/// [`crate::fluid_forces`] with `slot_pressure = slot` does per unit pressure of each VP, dotted
/// with the displacements. Shear loads are not included (they are tangential and carry no VP
/// pressure). `input` is the geometry the forces were computed on.
pub fn segment_volume_changes(
    mesh: &Mesh,
    input: &MeshInput<'_>,
    d: &Displacements<'_>,
    slot: bool,
    out: &mut Vec<f64>,
) -> Result<(), MeshError> {
    let n = mesh.n_grains;
    for (field, len) in [
        ("input.x", input.x.len()),
        ("dx", d.dx.len()),
        ("dy", d.dy.len()),
        ("dtheta", d.dtheta.len()),
    ] {
        if len != n {
            return Err(MeshError::BadParameter {
                field,
                value: len as f64,
                reason: "array length differs from the grain count",
            });
        }
    }
    out.clear();
    out.resize(mesh.n_vp(), 0.0);
    let t = mesh.params.thickness;
    let vxy = &mesh.vxy;
    let rel = |v: u32, g: usize| {
        let [x, y] = vxy[v as usize];
        [x - input.x[g], y - input.y[g]]
    };
    // Work of a unit-pressure force `f` at arm `r` on grain g.
    let work = |g: usize, f: [f64; 2], r: [f64; 2]| -> f64 {
        f[0] * d.dx[g] + f[1] * d.dy[g] + (r[0] * f[1] - r[1] * f[0]) * d.dtheta[g]
    };
    let gs = &mesh.grain_seg;
    for k in 0..gs.vp.len() {
        let g = gs.grain[k] as usize;
        let (a, b) = (rel(gs.v0[k], g), rel(gs.v1[k], g));
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let f = [t * ey, -t * ex];
        out[gs.vp[k] as usize] += work(g, f, [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])]);
    }
    let (slo, shi) = mesh.params.slot.extent();
    let s = &mesh.s2s;
    for k in 0..s.contact.len() {
        let c = s.contact[k] as usize;
        let ga = mesh.contacts.a[c] as usize;
        let (a, b) = (rel(s.v0[k], ga), rel(s.v1[k], ga));
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
        let dv = match mesh.contacts.partner[c] {
            Partner::Grain(gb) => {
                let gb = gb as usize;
                let f = [-t * ey, t * ex];
                let (a2, b2) = (rel(s.v0[k], gb), rel(s.v1[k], gb));
                let mid2 = [0.5 * (a2[0] + b2[0]), 0.5 * (a2[1] + b2[1])];
                work(ga, f, mid) + work(gb, [-f[0], -f[1]], mid2)
            }
            Partner::Wall(w) => {
                let wall_ds = d.walls.map_or(0.0, |ws| ws[w as usize]);
                let piece = |t0: f64, t1: f64| -> f64 {
                    let pa = [a[0] + t0 * ex, a[1] + t0 * ey];
                    let pb = [a[0] + t1 * ex, a[1] + t1 * ey];
                    let (qx, qy) = (pb[0] - pa[0], pb[1] - pa[1]);
                    let f = [-t * qy, t * qx];
                    work(ga, f, [0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1])])
                        + t * crate::mesh::len2(qx, qy) * wall_ds
                };
                let mut dv = piece(0.0, 1.0);
                // On the slot part of a bottom cut the reservoir pressure replaces the VPs'.
                let len = crate::mesh::len2(ex, ey);
                if slot && w == Wall::Bottom && len > 0.0 {
                    let (x0, x1) = (vxy[s.v0[k] as usize][0], vxy[s.v1[k] as usize][0]);
                    let (lo, hi) = (x0.min(x1), x0.max(x1));
                    let (ol, oh) = (lo.max(slo), hi.min(shi));
                    if oh > ol {
                        let ta = (ol - x0) / (x1 - x0);
                        let tb = (oh - x0) / (x1 - x0);
                        dv -= piece(ta.min(tb), ta.max(tb));
                    }
                }
                dv
            }
        };
        for (vp, w) in s2s_weights(mesh, k) {
            if vp != NONE && w != 0.0 {
                out[vp as usize] += w * dv;
            }
        }
    }
    if let Some(ws) = d.walls {
        for k in 0..mesh.vp_wall.cell.len() {
            let w = mesh.vp_wall.wall[k] as usize;
            out[mesh.vp_wall.cell[k] as usize] +=
                t * mesh.seg_length(mesh.vp_wall.v0[k], mesh.vp_wall.v1[k]) * ws[w];
        }
    }
    Ok(())
}
