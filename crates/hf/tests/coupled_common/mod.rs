//! Helpers shared by the coupled-run test binaries (`coupled`, `fracture_drive`,
//! `force_cells`): where the slot is, and the small 5 %-porosity packing's mesh.
#![allow(dead_code)] // each test binary uses a subset

use hf::Simulation;
use porenet::packing::{grown_overlapping, Packing};
use porenet::{build_mesh, Mesh, MeshParams, Walls};

/// True if grain `g` is within two maximum diameters (2 × 1.3 mm) of the slot centre, counted
/// from its surface: spec §5's "the fracture starts at the slot".
pub fn near_slot(sim: &Simulation, g: usize) -> bool {
    let p = sim.world().particles();
    let walls = sim.world().wall_box().unwrap();
    let xc = 0.5 * (walls[0] + walls[2]);
    ((p.x()[g] - xc).powi(2) + (p.y()[g] - walls[1]).powi(2)).sqrt() <= 2.0 * 1.3e-3 + p.radius()[g]
}

/// A 6 × 6 mm packing at 5 % porosity (seed 7, grains 0.7–1.3 mm) and its mesh (n_seg 16).
pub fn packing_mesh() -> (Packing, Mesh) {
    let walls = Walls {
        x_min: 0.0,
        x_max: 6e-3,
        y_min: 0.0,
        y_max: 6e-3,
    };
    let p = grown_overlapping(7, walls, 0.7e-3, 1.3e-3, 0.05, 0.35, 400).unwrap();
    let mut params = MeshParams::new(&p.walls, 2.0 * p.r_max());
    params.n_seg = 16;
    let m = build_mesh(&p.input(), &params).unwrap();
    (p, m)
}
