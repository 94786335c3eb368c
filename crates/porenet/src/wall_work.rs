//! The fluid's load on the walls as virtual work: `F_w = Σ_p P_p·∂V_p/∂s_w`, `s_w` the wall's
//! outward displacement, through the vertices that move with a wall (box corners, slot ends,
//! wall-cut ends, triple points with a wall among their generators).
//!
//! Why: a servo wall holds a total stress (grains plus fluid); without the fluid's share the
//! grains carry the whole confinement whatever the pore pressure, and the pore pressure never
//! lowers the effective stress (docs/coupling.md, "Fluid load on the walls"). Using the same
//! vertex forces as the grains keeps the coupling energy-consistent: the work of the fluid on a
//! moving wall is exactly `Σ P·ΔV` of the volumes it changes.

use crate::contact::wall_chord;
use crate::input::{MeshInput, Wall, Walls};
use crate::mesh::Mesh;
use crate::solid_region::{triple_position, VKey};

/// Outward normal force on each wall (index `Wall as usize`) \[N\], from the per-vertex
/// `f[v] = Σ w·t·∂A/∂v` of [`crate::VirtualWork::forces`]. Serial in mesh order.
pub(crate) fn wall_forces(mesh: &Mesh, input: &MeshInput<'_>, f: &[[f64; 2]]) -> [f64; 4] {
    // Generalised force on each wall's coordinate (x for left/right, y for bottom/top).
    let mut g = [0.0f64; 4];
    let vxy = &mesh.vxy;
    let (gx, gy, gr) = (input.x, input.y, input.radius);
    let mo = &mesh.motion;
    let axis = |w: Wall| usize::from(matches!(w, Wall::Bottom | Wall::Top));
    // Wall-cut ends: v = foot + σ·h·τ with dist = s·pos − n·c (s = n_x + n_y) and
    // h = √(r² − dist²): ∂v/∂pos = s·(n − σ·(dist/h)·τ).
    for &(a, w, ends) in &mo.wall {
        let a = a as usize;
        let Some((foot, nn, h)) = wall_chord(gx[a], gy[a], gr[a], w, input.walls.position(w))
        else {
            continue;
        };
        let dist = (foot[0] - gx[a]) * nn[0] + (foot[1] - gy[a]) * nn[1];
        let tau = [nn[1], -nn[0]];
        let s = nn[0] + nn[1];
        for v in ends {
            if v == crate::mesh::NONE {
                continue;
            }
            let v = v as usize;
            let [x, y] = vxy[v];
            let sg = if (x - foot[0]) * tau[0] + (y - foot[1]) * tau[1] >= 0.0 {
                1.0
            } else {
                -1.0
            };
            let k = sg * dist / h;
            let d = [s * (nn[0] - k * tau[0]), s * (nn[1] - k * tau[1])];
            g[w as usize] += f[v][0] * d[0] + f[v][1] * d[1];
        }
    }
    let wall_base = u32::MAX - 3;
    for &v in &mo.other {
        let v = v as usize;
        if f[v] == [0.0, 0.0] {
            continue;
        }
        match mo.key[v] {
            VKey::Corner(a, b) => {
                for w in [a, b] {
                    let w = Wall::from_index(w as usize);
                    g[w as usize] += f[v][axis(w)];
                }
            }
            // The slot follows the bottom wall in y.
            VKey::SlotEnd(_) => g[Wall::Bottom as usize] += f[v][1],
            VKey::Triple(gens) => {
                // Central differences in each wall generator's position, as for the grains.
                let eps = 1e-7 * gr[gens[0] as usize];
                for &code in gens.iter().filter(|&&c| c >= wall_base) {
                    let w = Wall::from_index((code - wall_base) as usize);
                    let mut pos = [[0.0; 2]; 2];
                    for (side, sgn) in [(0, 1.0), (1, -1.0)] {
                        let walls = shifted(input.walls, w, sgn * eps);
                        let inp = MeshInput { walls, ..*input };
                        pos[side] = triple_position(&inp, gens, vxy[v]);
                    }
                    g[w as usize] += ((pos[0][0] - pos[1][0]) * f[v][0]
                        + (pos[0][1] - pos[1][1]) * f[v][1])
                        / (2.0 * eps);
                }
            }
            _ => {}
        }
    }
    // Outward push: the coordinate grows outward for right/top, inward for left/bottom.
    let mut out = [0.0; 4];
    for w in Wall::ALL {
        let n = w.outward_normal();
        out[w as usize] = g[w as usize] * (n[0] + n[1]);
    }
    out
}

/// `walls` with wall `w` moved by `d` along its coordinate \[m\].
fn shifted(mut walls: Walls, w: Wall, d: f64) -> Walls {
    match w {
        Wall::Left => walls.x_min += d,
        Wall::Right => walls.x_max += d,
        Wall::Bottom => walls.y_min += d,
        Wall::Top => walls.y_max += d,
    }
    walls
}
