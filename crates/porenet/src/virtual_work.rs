//! Fluid forces as the exact virtual work of the VP pressures (an energy-consistent alternative
//! to [`crate::fluid_forces`]).
//!
//! Why: the segment rule of [`crate::fluid_forces`] (VP pressure on the grain segments it
//! borders, the mean S2S pressure on contact lines) is not the gradient of the fluid's energy on
//! the triangulated VP volumes: VP triangles that touch a grain at one vertex, and contact-line
//! ends that slide along the circles, change VP volumes without a matching force. The coupling
//! is then non-conservative and the pore-pressure spread of an undriven, confined specimen grows
//! without bound (docs/coupling.md). Here the force on a grain is `F = Σ_p P_p·∂V_p/∂q` exactly,
//! `q` the grain's position and angle, through the vertex kinematics of [`crate::move_mesh`]
//! (arc vertices and centres rigid with their grain, contact-line ends as circle–circle or
//! circle–wall intersections, triple points by central differences).
//!
//! The volumes `V_p` are the mesh volumes plus each VP's share of the change of the grains' solid
//! cells that do not move rigidly with their grain (those touching a contact-line end, a triple
//! point or a wall vertex), since the last (re)mesh: [`VirtualWork::volume_change`]. The grains
//! then keep their polygon area, as a real deforming grain keeps its volume, so the total fluid
//! volume does not change when contacts open or close and a uniform pressure gives zero net force
//! and moment (spec §2's invariant) and does no work. Shares go to the VP at each non-rigid
//! vertex (the S2S end VP at a contact-line end, as [`crate::s2s_mean_pressure`] picks it).

use crate::contact::{pair_chord, wall_chord, Partner};
use crate::error::MeshError;
use crate::forces::FluidForces;
use crate::input::{MeshInput, Wall};
use crate::mesh::{tri_area, Mesh, NONE};
use crate::solid_region::{triple_position_moved, VKey};

/// The solid cells whose area the VPs share, with their weights, at one mesh topology.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VirtualWork {
    /// Shares of solid cell `k` are entries `start[k]..start[k + 1]` of `vp`, `w`.
    start: Vec<u32>,
    /// Solid cell of each group.
    cell: Vec<u32>,
    /// Its triangle (a copy of `mesh.solid_tri[cell]`, so the per-step loops read one array).
    tri: Vec<[u32; 3]>,
    vp: Vec<u32>,
    w: Vec<f64>,
    /// Area of each shared solid cell at the reference \[m²\].
    area_ref: Vec<f64>,
}

/// Whether vertex `v` moves rigidly with grain `g` (an arc vertex or the centre of `g`).
fn rigid_with(key: &VKey, g: u32) -> bool {
    matches!(*key, VKey::Arc(h, _) | VKey::ArcMid(h, _) | VKey::Centre(h) if h == g)
}

impl VirtualWork {
    /// The shared solid cells of `mesh` at its current vertex positions.
    pub fn new(mesh: &Mesh) -> Self {
        let nv = mesh.vxy.len();
        let key = &mesh.motion.key;
        // The VP that owns each non-rigid vertex: S2S end VPs first (with the fallbacks of
        // `s2s_mean_pressure`), then the first VP triangle that holds the vertex.
        let mut owner = vec![NONE; nv];
        let s = &mesh.s2s;
        for k in 0..s.contact.len() {
            let pick = |first: u32, second: u32| {
                if first != NONE {
                    first
                } else if second != NONE {
                    second
                } else {
                    s.vp_fallback[k]
                }
            };
            for (v, o) in [
                (s.v0[k], pick(s.vp_a[k], s.vp_b[k])),
                (s.v1[k], pick(s.vp_b[k], s.vp_a[k])),
            ] {
                if v != NONE && owner[v as usize] == NONE {
                    owner[v as usize] = o;
                }
            }
        }
        for (i, t) in mesh.vp_tri.iter().enumerate() {
            for &v in t {
                if owner[v as usize] == NONE {
                    owner[v as usize] = i as u32;
                }
            }
        }
        let mut out = VirtualWork {
            start: vec![0],
            ..Default::default()
        };
        // The first VP each grain borders (for moving cells with no VP at any vertex).
        let mut first_vp = vec![NONE; mesh.n_grains];
        for (&g, &p) in mesh.grain_seg.grain.iter().zip(&mesh.grain_seg.vp) {
            if first_vp[g as usize] == NONE {
                first_vp[g as usize] = p;
            }
        }
        // Nearly every solid cell of a dense specimen is shared (it touches a contact-line end).
        let ns = mesh.solid_tri.len();
        out.start.reserve(ns);
        out.cell.reserve(ns);
        out.tri.reserve(ns);
        out.area_ref.reserve(ns);
        out.vp.reserve(2 * ns);
        out.w.reserve(2 * ns);
        for (k, tri) in mesh.solid_tri.iter().enumerate() {
            let g = mesh.solid_grain[k];
            // Owners of the non-rigid vertices, in vertex order (on the stack: this ran one
            // allocation per solid cell).
            let mut owners = [NONE; 3];
            let mut n_own = 0;
            let mut moving = false;
            for &v in tri {
                if !rigid_with(&key[v as usize], g) {
                    moving = true;
                    let o = owner[v as usize];
                    if o != NONE {
                        owners[n_own] = o;
                        n_own += 1;
                    }
                }
            }
            if !moving {
                continue;
            }
            // A moving cell with no VP at any of its vertices (deep inside a triple overlap)
            // goes to the first VP its grain borders, so a uniform pressure still sees it.
            if n_own == 0 {
                match first_vp.get(g as usize) {
                    Some(&p) if p != NONE => {
                        owners[0] = p;
                        n_own = 1;
                    }
                    _ => continue,
                }
            }
            let w = 1.0 / n_own as f64;
            out.cell.push(k as u32);
            out.tri.push(*tri);
            for &o in &owners[..n_own] {
                out.vp.push(o);
                out.w.push(w);
            }
            out.start.push(out.vp.len() as u32);
            out.area_ref.push(tri_area(&mesh.vxy, *tri));
        }
        out
    }

    /// Per VP, its share of the change of the shared solid cells since the reference, · t
    /// \[m³\], written into `out` (cleared first): `V_p = mesh volume + this`.
    pub fn volume_change(&self, mesh: &Mesh, out: &mut Vec<f64>) {
        out.clear();
        out.resize(mesh.n_vp(), 0.0);
        let t = mesh.params.thickness;
        // Equal lengths let one bounds check per index cover both arrays.
        let (vp, w) = (&self.vp[..], &self.w[..self.vp.len()]);
        let mut q = 0usize;
        for (j, (&tri, &a_ref)) in self.tri.iter().zip(&self.area_ref).enumerate() {
            let da = (tri_area(&mesh.vxy, tri) - a_ref) * t;
            let end = self.start[j + 1] as usize;
            while q < end {
                out[vp[q] as usize] += w[q] * da;
                q += 1;
            }
        }
    }

    /// Fluid force and moment per grain, `F = Σ_p P_p·∂V_p/∂q` (module doc), plus the injection
    /// slot: the reservoir pressure replaces the VP pressure on the part of a bottom-wall cut
    /// inside the slot, as in [`crate::fluid_forces`]; `out.wall_force` is the same virtual work
    /// on each wall's outward displacement (`crate::wall_work`), plus the slot's reaction on the
    /// bottom wall. Accumulation is serial in mesh order. Reusing `out` between calls reuses its
    /// per-vertex working buffer (no allocation per call).
    pub fn forces(
        &self,
        mesh: &Mesh,
        input: &MeshInput<'_>,
        vp_pressure: &[f64],
        slot_pressure: Option<f64>,
        out: &mut FluidForces,
    ) -> Result<(), MeshError> {
        let n = mesh.n_grains;
        if vp_pressure.len() != mesh.n_vp() || input.x.len() != n {
            return Err(MeshError::BadParameter {
                field: "vp_pressure",
                value: vp_pressure.len() as f64,
                reason: "array length differs from the mesh's item count",
            });
        }
        let t = mesh.params.thickness;
        let nv = mesh.vxy.len();
        let vxy = &mesh.vxy[..];
        // Per vertex: Σ over its triangles of w·t·∂A/∂v, in the caller's reused buffer.
        let mut fbuf = std::mem::take(&mut out.scratch.0);
        fbuf.clear();
        fbuf.resize(nv, [0.0f64; 2]);
        let f = &mut fbuf[..nv];
        for (&tri, &p) in mesh.vp_tri.iter().zip(vp_pressure) {
            add_area_gradient(vxy, f, tri, 0.5 * p * t);
        }
        let (vp, wq) = (&self.vp[..], &self.w[..self.vp.len()]);
        let mut q = 0usize;
        for (j, &tri) in self.tri.iter().enumerate() {
            let end = self.start[j + 1] as usize;
            let w: f64 = (q..end).map(|q| wq[q] * vp_pressure[vp[q] as usize]).sum();
            q = end;
            add_area_gradient(vxy, f, tri, 0.5 * w * t);
        }
        let f = &fbuf[..nv];
        out.fx.clear();
        out.fx.resize(n, 0.0);
        out.fy.clear();
        out.fy.resize(n, 0.0);
        out.moment.clear();
        out.moment.resize(n, 0.0);
        out.wall_force = [0.0; 4];
        out.shear_unapplied = 0.0;
        let mo = &mesh.motion;
        let (gx, gy, gr) = (input.x, input.y, input.radius);
        // Arc vertices: rigid with their grain. Sums per grain in arc order, from zero.
        let (fx, fy, mz) = (&mut out.fx[..n], &mut out.fy[..n], &mut out.moment[..n]);
        for g in 0..n {
            let (mut sx, mut sy, mut sm) = (0.0, 0.0, 0.0);
            let (x0, y0) = (gx[g], gy[g]);
            for &v in &mo.arc_v[mo.arc_start[g] as usize..mo.arc_start[g + 1] as usize] {
                let v = v as usize;
                let fv = f[v];
                sx += fv[0];
                sy += fv[1];
                let [x, y] = vxy[v];
                sm += (x - x0) * fv[1] - (y - y0) * fv[0];
            }
            fx[g] = sx;
            fy[g] = sy;
            mz[g] = sm;
        }
        for &(v, g) in &mo.centre {
            fx[g as usize] += f[v as usize][0];
            fy[g as usize] += f[v as usize][1];
        }
        // Contact-line ends of a grain pair: E = c_a + a·e + s·h·e⊥ (e from a to b, d the centre
        // distance, a = (d² + r_a² − r_b²)/(2d), h = √(r_a² − a²)); its Jacobian in c_b is
        // J = a'·e⊗e + (a/d)·e⊥⊗e⊥ − s·(a/h)·a'·e⊥⊗e − s·(h/d)·e⊗e⊥ with a' = da/dd, and in c_a
        // it is I − J. The force on each grain is Jᵀ·f.
        for &[a, b, v0, v1] in &mo.pair {
            let (a, b) = (a as usize, b as usize);
            // The chord `move_mesh` placed the ends on: foot c_a + a·e, unit e, half chord h.
            let Some((foot, e, h)) = pair_chord(gx[a], gy[a], gr[a], gx[b], gy[b], gr[b]) else {
                continue;
            };
            let ep = [-e[1], e[0]];
            let d = (gx[b] - gx[a]).hypot(gy[b] - gy[a]);
            let aa = (foot[0] - gx[a]) * e[0] + (foot[1] - gy[a]) * e[1];
            let da = 0.5 - (gr[a] * gr[a] - gr[b] * gr[b]) / (2.0 * d * d);
            for v in [v0, v1] {
                if v == NONE {
                    continue;
                }
                let v = v as usize;
                let [x, y] = vxy[v];
                let s = if (x - foot[0]) * ep[0] + (y - foot[1]) * ep[1] >= 0.0 {
                    1.0
                } else {
                    -1.0
                };
                let fv = f[v];
                let fe = fv[0] * e[0] + fv[1] * e[1];
                let fp = fv[0] * ep[0] + fv[1] * ep[1];
                // Jᵀ·f = e·(a'·(e·f) − s·(a/h)·a'·(e⊥·f)) + e⊥·((a/d)·(e⊥·f) − s·(h/d)·(e·f)).
                let ce = da * fe - s * (aa / h) * da * fp;
                let cp = (aa / d) * fp - s * (h / d) * fe;
                let jb = [ce * e[0] + cp * ep[0], ce * e[1] + cp * ep[1]];
                fx[b] += jb[0];
                fy[b] += jb[1];
                fx[a] += fv[0] - jb[0];
                fy[a] += fv[1] - jb[1];
            }
        }
        // Wall cut ends: v = foot + σ·h·τ, foot = c + dist·n (n the wall's outward normal,
        // τ = (n_y, −n_x)), h = √(r² − dist²): J = τ⊗τ + σ·(dist/h)·τ⊗n.
        for &(a, w, ends) in &mo.wall {
            let a = a as usize;
            // The cut `move_mesh` placed the ends on: foot = c + dist·n, outward normal n.
            let Some((foot, nn, h)) = wall_chord(gx[a], gy[a], gr[a], w, input.walls.position(w))
            else {
                continue;
            };
            let dist = (foot[0] - gx[a]) * nn[0] + (foot[1] - gy[a]) * nn[1];
            let tau = [nn[1], -nn[0]];
            for v in ends {
                if v == NONE {
                    continue;
                }
                let v = v as usize;
                let [x, y] = vxy[v];
                let sg = if (x - foot[0]) * tau[0] + (y - foot[1]) * tau[1] >= 0.0 {
                    1.0
                } else {
                    -1.0
                };
                let ft = f[v][0] * tau[0] + f[v][1] * tau[1];
                fx[a] += ft * (tau[0] + sg * (dist / h) * nn[0]);
                fy[a] += ft * (tau[1] + sg * (dist / h) * nn[1]);
            }
        }
        // Triple points: central differences of their position in each grain's centre (the
        // centre moved in place of a copied input: `triple_position_moved`).
        let wall_base = u32::MAX - 3;
        for &v in &mo.other {
            let v = v as usize;
            let VKey::Triple(gens) = mo.key[v] else {
                continue;
            };
            if f[v] == [0.0, 0.0] {
                continue;
            }
            for &g in gens.iter().filter(|&&g| g < wall_base) {
                let g = g as usize;
                let eps = 1e-7 * gr[g];
                let mut grad = [0.0; 2];
                for dir in 0..2 {
                    let mut pos = [[0.0; 2]; 2];
                    for (side, sgn) in [(0, 1.0), (1, -1.0)] {
                        let moved = if dir == 0 {
                            (g, gx[g] + sgn * eps, gy[g])
                        } else {
                            (g, gx[g], gy[g] + sgn * eps)
                        };
                        pos[side] = triple_position_moved(input, gens, vxy[v], moved);
                    }
                    grad[dir] = ((pos[0][0] - pos[1][0]) * f[v][0]
                        + (pos[0][1] - pos[1][1]) * f[v][1])
                        / (2.0 * eps);
                }
                fx[g] += grad[0];
                fy[g] += grad[1];
            }
        }
        out.wall_force = crate::wall_work::wall_forces(mesh, input, f);
        out.scratch.0 = fbuf;
        if let Some(ps) = slot_pressure {
            slot_correction(mesh, input, vp_pressure, ps, out);
        }
        Ok(())
    }
}

/// Adds `h·∂(2A)/∂v` of triangle `tri` to the three vertex entries of `f` (`2A` the doubled
/// signed area, so `h = w·t/2` gives `w·t·∂A/∂v`). Always inlined into the triangle loops.
#[inline(always)]
fn add_area_gradient(vxy: &[[f64; 2]], f: &mut [[f64; 2]], tri: [u32; 3], h: f64) {
    let [a, b, c] = tri.map(|v| v as usize);
    let ([xa, ya], [xb, yb], [xc, yc]) = (vxy[a], vxy[b], vxy[c]);
    f[a][0] += h * (yb - yc);
    f[a][1] += h * (xc - xb);
    f[b][0] += h * (yc - ya);
    f[b][1] += h * (xa - xc);
    f[c][0] += h * (ya - yb);
    f[c][1] += h * (xb - xa);
}

/// On the part of a bottom-wall cut inside the slot, the reservoir pressure replaces the mean
/// pressure of the cut's end VPs (which is what the shared solid cells put there): the
/// difference pushes the grain off the wall.
fn slot_correction(
    mesh: &Mesh,
    input: &MeshInput<'_>,
    vp_pressure: &[f64],
    ps: f64,
    out: &mut FluidForces,
) {
    let (slo, shi) = mesh.params.slot.extent();
    let t = mesh.params.thickness;
    let s = &mesh.s2s;
    for k in 0..s.contact.len() {
        let c = s.contact[k] as usize;
        if mesh.contacts.partner[c] != Partner::Wall(Wall::Bottom) {
            continue;
        }
        let ga = mesh.contacts.a[c] as usize;
        let (v0, v1) = (s.v0[k] as usize, s.v1[k] as usize);
        let (x0, x1) = (mesh.vxy[v0][0], mesh.vxy[v1][0]);
        let (lo, hi) = (x0.min(x1), x0.max(x1));
        let (ol, oh) = (lo.max(slo), hi.min(shi));
        if oh <= ol || hi <= lo {
            continue;
        }
        let pp = ps - crate::forces::s2s_mean_pressure_of(mesh, vp_pressure, k);
        // The wall pushes up (+y) through the cut: the fluid there pushes the grain up.
        let len = oh - ol;
        let fy = pp * t * len;
        let xm = 0.5 * (ol + oh);
        out.fy[ga] += fy;
        out.moment[ga] += (xm - input.x[ga]) * fy;
        out.wall_force[Wall::Bottom as usize] += fy;
    }
}
