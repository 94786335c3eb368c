//! Fluid forces and moments on grains (spec §2): VP pressure on the grain segments it borders
//! (`P·length·t`, inward), S2S mean pressure on contact lines (pushing the two grains apart, and
//! a grain away from a wall), the slot pressure on the grain boundary it faces, and channel wall
//! shear along the walls.
//!
//! Every edge of a grain's solid polygon is one of: a grain–VP segment, a contact line, or a wall
//! cut (itself a wall contact line with its S2S channel). Those edges close the polygon, so a
//! uniform pressure gives exactly the pressure integral over a closed curve: zero force and zero
//! moment, to round-off.

use crate::contact::Partner;
use crate::error::MeshError;
use crate::input::{MeshInput, Wall};
use crate::mesh::{Mesh, NONE};

/// The fluid state that loads the grains.
#[derive(Debug, Clone, Copy)]
pub struct FluidLoads<'a> {
    /// Pressure per VP \[Pa\].
    pub vp_pressure: &'a [f64],
    /// Pressure per S2S channel \[Pa\]; `None` = [`s2s_mean_pressure`].
    pub s2s_pressure: Option<&'a [f64]>,
    /// Reservoir pressure on grain wall cuts inside the injection slot \[Pa\]; `None` = the S2S
    /// pressure of that wall contact.
    pub slot_pressure: Option<f64>,
    /// Wall shear stress per T2T channel \[Pa\], positive for flow from `vp_a` to `vp_b`.
    pub t2t_shear: Option<&'a [f64]>,
    /// Wall shear stress per S2S channel \[Pa\], positive for flow from the `v0` end to `v1`.
    pub s2s_shear: Option<&'a [f64]>,
}

/// Fluid force and moment per grain, and normal force per wall.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FluidForces {
    /// Force x per grain \[N\].
    pub fx: Vec<f64>,
    /// Force y per grain \[N\].
    pub fy: Vec<f64>,
    /// Moment about the grain centre [N·m] (counter-clockwise positive).
    pub moment: Vec<f64>,
    /// Outward normal force on each wall (index `Wall as usize`) \[N\].
    pub wall_force: [f64; 4],
    /// Shear force that found no grain segment to act on (VPs bordering no grain) \[N\].
    pub shear_unapplied: f64,
    /// Working buffer of [`crate::VirtualWork::forces`] (per-vertex forces), kept here so that
    /// the per-step call allocates nothing: the caller reuses its `FluidForces`.
    #[serde(skip)]
    pub(crate) scratch: Scratch,
}

/// A reusable per-vertex buffer. Not part of the result: it compares equal, clones empty and
/// prints only its length.
#[derive(Default)]
pub(crate) struct Scratch(pub(crate) Vec<[f64; 2]>);

impl Clone for Scratch {
    fn clone(&self) -> Self {
        Scratch(Vec::new())
    }
}

impl PartialEq for Scratch {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for Scratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Scratch({} vertices)", self.0.len())
    }
}

/// Mean pressure of each S2S channel: the average of its end VPs, the one end if only one
/// exists, the fallback VP otherwise \[Pa\].
pub fn s2s_mean_pressure(mesh: &Mesh, vp_pressure: &[f64]) -> Vec<f64> {
    (0..mesh.s2s.contact.len())
        .map(|k| s2s_mean_pressure_of(mesh, vp_pressure, k))
        .collect()
}

/// [`s2s_mean_pressure`] of S2S channel `k` alone \[Pa\].
#[inline]
pub(crate) fn s2s_mean_pressure_of(mesh: &Mesh, vp_pressure: &[f64], k: usize) -> f64 {
    let s = &mesh.s2s;
    match (s.vp_a[k], s.vp_b[k]) {
        (NONE, NONE) => {
            let f = s.vp_fallback[k];
            if f == NONE {
                0.0
            } else {
                vp_pressure[f as usize]
            }
        }
        (a, NONE) => vp_pressure[a as usize],
        (NONE, b) => vp_pressure[b as usize],
        (a, b) => 0.5 * (vp_pressure[a as usize] + vp_pressure[b as usize]),
    }
}

fn check(len: usize, expected: usize, field: &'static str) -> Result<(), MeshError> {
    if len != expected {
        return Err(MeshError::BadParameter {
            field,
            value: len as f64,
            reason: "array length differs from the mesh's item count",
        });
    }
    Ok(())
}

/// Computes the fluid forces on grains and walls for the current mesh positions. `input` gives
/// the grain centres for the moments. Accumulation is serial in mesh order (deterministic).
pub fn fluid_forces(
    mesh: &Mesh,
    input: &MeshInput<'_>,
    loads: &FluidLoads<'_>,
    out: &mut FluidForces,
) -> Result<(), MeshError> {
    let n = mesh.n_grains;
    check(input.x.len(), n, "input.x")?;
    check(loads.vp_pressure.len(), mesh.n_vp(), "vp_pressure")?;
    let ns = mesh.s2s.contact.len();
    let s2s_p_owned;
    let s2s_p = match loads.s2s_pressure {
        Some(p) => {
            check(p.len(), ns, "s2s_pressure")?;
            p
        }
        None => {
            s2s_p_owned = s2s_mean_pressure(mesh, loads.vp_pressure);
            &s2s_p_owned
        }
    };
    if let Some(s) = loads.t2t_shear {
        check(s.len(), mesh.t2t.vp_a.len(), "t2t_shear")?;
    }
    if let Some(s) = loads.s2s_shear {
        check(s.len(), ns, "s2s_shear")?;
    }
    let t = mesh.params.thickness;
    let vxy = &mesh.vxy;
    out.fx.clear();
    out.fx.resize(n, 0.0);
    out.fy.clear();
    out.fy.resize(n, 0.0);
    // Moments are accumulated about the origin and shifted to the centre at the end:
    // M_c = M_o − c × F.
    out.moment.clear();
    out.moment.resize(n, 0.0);
    out.wall_force = [0.0; 4];
    out.shear_unapplied = 0.0;
    let add = |out: &mut FluidForces, g: usize, f: [f64; 2], at: [f64; 2]| {
        out.fx[g] += f[0];
        out.fy[g] += f[1];
        out.moment[g] += at[0] * f[1] - at[1] * f[0];
    };
    let rel = |v: u32, g: usize| {
        let [x, y] = vxy[v as usize];
        [x - input.x[g], y - input.y[g]]
    };
    // Positions relative to the grain centre keep the moment sums free of cancellation.
    let gs = &mesh.grain_seg;
    for k in 0..gs.vp.len() {
        let g = gs.grain[k] as usize;
        let p = loads.vp_pressure[gs.vp[k] as usize];
        let (a, b) = (rel(gs.v0[k], g), rel(gs.v1[k], g));
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let f = [p * t * ey, -p * t * ex];
        add(out, g, f, [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])]);
    }
    let (slo, shi) = mesh.params.slot.extent();
    let s = &mesh.s2s;
    for k in 0..ns {
        let c = s.contact[k] as usize;
        let ga = mesh.contacts.a[c] as usize;
        let p = s2s_p[k];
        // v0 → v1 runs CCW around grain a: its left normal points into a.
        let (a, b) = (rel(s.v0[k], ga), rel(s.v1[k], ga));
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
        match mesh.contacts.partner[c] {
            Partner::Grain(gb) => {
                let gb = gb as usize;
                let f = [-p * t * ey, p * t * ex];
                add(out, ga, f, mid);
                let (a2, b2) = (rel(s.v0[k], gb), rel(s.v1[k], gb));
                let mid2 = [0.5 * (a2[0] + b2[0]), 0.5 * (a2[1] + b2[1])];
                add(out, gb, [-f[0], -f[1]], mid2);
            }
            Partner::Wall(w) => {
                // Split a bottom wall cut at the slot ends: the slot part carries the reservoir
                // pressure.
                let len = crate::mesh::len2(ex, ey);
                let mut pieces: [(f64, f64, f64); 2] = [(0.0, 1.0, p), (1.0, 1.0, p)];
                let mut np = 1;
                if w == Wall::Bottom && len > 0.0 {
                    if let Some(ps) = loads.slot_pressure {
                        let (x0, x1) = (vxy[s.v0[k] as usize][0], vxy[s.v1[k] as usize][0]);
                        let (lo, hi) = (x0.min(x1), x0.max(x1));
                        let (ol, oh) = (lo.max(slo), hi.min(shi));
                        if oh > ol {
                            // Parameters along v0 → v1 of the slot overlap.
                            let ta = (ol - x0) / (x1 - x0);
                            let tb = (oh - x0) / (x1 - x0);
                            let (t0, t1) = (ta.min(tb), ta.max(tb));
                            pieces = [(0.0, 1.0, p), (t0, t1, ps)];
                            np = 2;
                        }
                    }
                }
                for (i, &(t0, t1, pp)) in pieces[..np].iter().enumerate() {
                    // Piece 0 is the whole segment at p; piece 1 replaces p by ps on [t0, t1].
                    let (pp, t0, t1) = if i == 0 {
                        (pp, t0, t1)
                    } else {
                        (pp - p, t0, t1)
                    };
                    let pa = [a[0] + t0 * ex, a[1] + t0 * ey];
                    let pb = [a[0] + t1 * ex, a[1] + t1 * ey];
                    let (qx, qy) = (pb[0] - pa[0], pb[1] - pa[1]);
                    let f = [-pp * t * qy, pp * t * qx];
                    add(out, ga, f, [0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1])]);
                    out.wall_force[w as usize] += pp * t * crate::mesh::len2(qx, qy);
                }
            }
        }
    }
    for k in 0..mesh.vp_wall.cell.len() {
        let w = mesh.vp_wall.wall[k] as usize;
        let p = loads.vp_pressure[mesh.vp_wall.cell[k] as usize];
        out.wall_force[w] += p * t * mesh.seg_length(mesh.vp_wall.v0[k], mesh.vp_wall.v1[k]);
    }
    if let Some(tau) = loads.t2t_shear {
        let ch = &mesh.t2t;
        for k in 0..ch.vp_a.len() {
            let (ia, ib) = (ch.vp_a[k] as usize, ch.vp_b[k] as usize);
            let (ca, cb) = (mesh.vp_centroid(ia), mesh.vp_centroid(ib));
            let l = ch.length[k];
            if l <= 0.0 {
                continue;
            }
            let d = [(cb[0] - ca[0]) / l, (cb[1] - ca[1]) / l];
            // Both walls over the half channel inside each VP: τ·L·t per VP.
            let f = tau[k] * l * t;
            for vp in [ia, ib] {
                let (s0, s1) = (
                    mesh.vp_seg_start[vp] as usize,
                    mesh.vp_seg_start[vp + 1] as usize,
                );
                let total: f64 = (s0..s1).map(|q| mesh.seg_length(gs.v0[q], gs.v1[q])).sum();
                if total <= 0.0 {
                    out.shear_unapplied += f.abs();
                    continue;
                }
                for q in s0..s1 {
                    let g = gs.grain[q] as usize;
                    let (a, b) = (rel(gs.v0[q], g), rel(gs.v1[q], g));
                    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                    let len = crate::mesh::len2(ex, ey);
                    if len <= 0.0 {
                        continue;
                    }
                    let tan = [ex / len, ey / len];
                    let proj = d[0] * tan[0] + d[1] * tan[1];
                    let mag = f * len / total * proj;
                    add(
                        out,
                        g,
                        [mag * tan[0], mag * tan[1]],
                        [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])],
                    );
                }
            }
        }
    }
    if let Some(tau) = loads.s2s_shear {
        for k in 0..ns {
            let c = s.contact[k] as usize;
            let ga = mesh.contacts.a[c] as usize;
            let l = s.length[k];
            if l <= 0.0 {
                continue;
            }
            let (a, b) = (rel(s.v0[k], ga), rel(s.v1[k], ga));
            let d = [(b[0] - a[0]) / l, (b[1] - a[1]) / l];
            let f = [tau[k] * l * t * d[0], tau[k] * l * t * d[1]];
            add(out, ga, f, [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])]);
            if let Partner::Grain(gb) = mesh.contacts.partner[c] {
                let gb = gb as usize;
                let (a2, b2) = (rel(s.v0[k], gb), rel(s.v1[k], gb));
                add(out, gb, f, [0.5 * (a2[0] + b2[0]), 0.5 * (a2[1] + b2[1])]);
            }
        }
    }
    Ok(())
}
