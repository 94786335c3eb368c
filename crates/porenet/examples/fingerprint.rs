//! Bit-level fingerprint of everything the pore network computes (build, move, remesh +
//! transfer, virtual-work forces and volumes) on the reference specimen, a loose packing (the
//! whole-box CDT path) and a medium packing: one FNV-1a hash per output group, of the bit
//! patterns of every float and of the geometry of every index (vertex ids enter through their
//! coordinates, so a renumbering of the vertices does not change the hash). Used to show that a
//! performance change leaves the results bit-identical: run before and after and diff.
//! `cargo run --release -p porefrac-porenet --example fingerprint`

use porenet::packing::{grown_overlapping, random_loose, read_packing_csv, Packing};
use porenet::*;

struct H(u64);

impl H {
    fn new() -> Self {
        H(0xcbf29ce484222325)
    }
    fn u(&mut self, v: u64) {
        for b in v.to_le_bytes() {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x100000001b3);
        }
    }
    fn f(&mut self, v: f64) {
        self.u(v.to_bits());
    }
    fn fs(&mut self, v: &[f64]) {
        self.u(v.len() as u64);
        v.iter().for_each(|&x| self.f(x));
    }
    fn us(&mut self, v: &[u32]) {
        self.u(v.len() as u64);
        v.iter().for_each(|&x| self.u(x as u64));
    }
}

/// A vertex by its coordinates ([`NONE`] hashes as a marker).
fn vert(h: &mut H, m: &Mesh, v: u32) {
    if v == NONE {
        h.u(u64::MAX);
    } else {
        h.f(m.vxy[v as usize][0]);
        h.f(m.vxy[v as usize][1]);
    }
}

fn verts(h: &mut H, m: &Mesh, vs: &[u32]) {
    h.u(vs.len() as u64);
    vs.iter().for_each(|&v| vert(h, m, v));
}

fn mesh_hashes(m: &Mesh) -> Vec<(&'static str, u64)> {
    let mut out = Vec::new();
    let mut h = H::new();
    for t in &m.vp_tri {
        verts(&mut h, m, t);
    }
    h.fs(&m.vp_area);
    h.fs(&m.vp_volume);
    h.fs(&m.vp_dvdt);
    out.push(("vp", h.0));
    let mut h = H::new();
    for t in &m.solid_tri {
        verts(&mut h, m, t);
    }
    h.fs(&m.solid_area);
    h.us(&m.solid_grain);
    h.us(&m.grain_solid_start);
    h.fs(&m.grain_exact_area);
    out.push(("solid", h.0));
    let mut h = H::new();
    h.us(&m.vp_region);
    h.u(m.n_regions as u64);
    h.us(&m.contacts.a);
    h.fs(&m.contacts.overlap);
    h.us(&m.contact_s2s);
    h.us(&m.slot_vps);
    h.us(&m.slot_s2s);
    out.push(("regions+contacts", h.0));
    let mut h = H::new();
    let c = &m.t2t;
    h.us(&c.vp_a);
    h.us(&c.vp_b);
    h.fs(&c.length);
    h.fs(&c.edge);
    h.fs(&c.omega);
    h.fs(&c.aperture);
    verts(&mut h, m, &c.v0);
    verts(&mut h, m, &c.v1);
    out.push(("t2t", h.0));
    let mut h = H::new();
    let s = &m.s2s;
    h.us(&s.contact);
    h.us(&s.vp_a);
    h.us(&s.vp_b);
    h.us(&s.vp_fallback);
    h.fs(&s.length);
    verts(&mut h, m, &s.v0);
    verts(&mut h, m, &s.v1);
    out.push(("s2s", h.0));
    let mut h = H::new();
    let g = &m.grain_seg;
    h.us(&g.vp);
    h.us(&g.grain);
    h.us(&g.solid);
    verts(&mut h, m, &g.v0);
    verts(&mut h, m, &g.v1);
    h.us(&m.vp_seg_start);
    for w in [&m.vp_wall, &m.solid_wall] {
        h.us(&w.cell);
        h.us(&w.wall.iter().map(|&x| x as u32).collect::<Vec<_>>());
        verts(&mut h, m, &w.v0);
        verts(&mut h, m, &w.v1);
        h.us(&w.in_slot.iter().map(|&x| x as u32).collect::<Vec<_>>());
    }
    let f = &m.solid_faces;
    h.us(&f.a);
    h.us(&f.b);
    h.us(&f.contact);
    verts(&mut h, m, &f.v0);
    verts(&mut h, m, &f.v1);
    out.push(("segments+faces", h.0));
    let mut h = H::new();
    // The vertex set itself, in a numbering-independent order.
    let mut p: Vec<(u64, u64)> = m
        .vxy
        .iter()
        .map(|[x, y]| (x.to_bits(), y.to_bits()))
        .collect();
    p.sort_unstable();
    for (x, y) in p {
        h.u(x);
        h.u(y);
    }
    h.u(format!("{:?}", m.stats).len() as u64);
    for b in format!("{:?}", m.stats).bytes() {
        h.u(b as u64);
    }
    out.push(("vertices+stats", h.0));
    out
}

fn nudged(p: &Packing, amp: f64) -> Packing {
    let mut q = p.clone();
    for g in 0..q.len() {
        let s = (g as f64 * 0.618).fract() - 0.5;
        q.x[g] += 4e-6 * amp * s;
        q.y[g] -= 3e-6 * amp * s;
        q.theta[g] += 4e-3 * s;
    }
    q
}

fn run(name: &str, p: &Packing, n_seg: usize) {
    let mut prm = MeshParams::new(&p.walls, 2.0 * p.r_max());
    prm.n_seg = n_seg;
    let m0 = build_mesh(&p.input(), &prm).unwrap();
    let pr = |what: &str, hs: Vec<(&'static str, u64)>| {
        for (k, v) in hs {
            println!("{name} n_seg={n_seg} {what} {k}: {v:016x}");
        }
    };
    pr("build", mesh_hashes(&m0));
    let q = nudged(p, 1.0);
    let mut m = m0.clone();
    move_mesh(&mut m, &q.input(), 1e-8).unwrap();
    update_solid_areas(&mut m);
    pr("move", mesh_hashes(&m));
    let mut h = H::new();
    h.u(format!("{:?}", needs_remesh(&m, &q.input()).unwrap()).len() as u64);
    pr("needs_remesh", vec![("reason", h.0)]);
    // Virtual work on the moved mesh (reference = the build).
    let vw = VirtualWork::new(&m0);
    let pres: Vec<f64> = (0..m.n_vp())
        .map(|i| 1e7 + 1e5 * (i as f64 * 0.618).fract())
        .collect();
    let mut f = FluidForces::default();
    vw.forces(&m, &q.input(), &pres, Some(2e7), &mut f).unwrap();
    let mut dv = Vec::new();
    vw.volume_change(&m, &mut dv);
    let mut h = H::new();
    h.fs(&f.fx);
    h.fs(&f.fy);
    h.fs(&f.moment);
    h.fs(&f.wall_force);
    h.f(f.shear_unapplied);
    h.fs(&dv);
    pr("virtual_work", vec![("forces+dv", h.0)]);
    // Twice (the second call reuses any buffers).
    vw.forces(&m, &q.input(), &pres, None, &mut f).unwrap();
    vw.forces(&m, &q.input(), &pres, None, &mut f).unwrap();
    let mut h = H::new();
    h.fs(&f.fx);
    h.fs(&f.fy);
    h.fs(&f.moment);
    pr("virtual_work", vec![("forces again", h.0)]);
    let loads = FluidLoads {
        vp_pressure: &pres,
        s2s_pressure: None,
        slot_pressure: Some(2e7),
        t2t_shear: None,
        s2s_shear: None,
    };
    fluid_forces(&m, &q.input(), &loads, &mut f).unwrap();
    let mut h = H::new();
    h.fs(&f.fx);
    h.fs(&f.fy);
    h.fs(&f.moment);
    h.fs(&f.wall_force);
    pr("fluid_forces", vec![("segment rule", h.0)]);
    // Remesh + transfer after a larger move.
    let q2 = nudged(p, 3.0);
    let mut m = m0.clone();
    move_mesh(&mut m, &q2.input(), 1e-8).unwrap();
    let mut vp = vec![
        m.vp_volume.clone(),
        pres.iter().map(|x| x * 1e-9).collect::<Vec<f64>>(),
    ];
    let mut solid = vec![m.solid_area.clone()];
    let rep = remesh_and_transfer(&mut m, &q2.input(), None, &mut vp, &mut solid).unwrap();
    pr("remesh", mesh_hashes(&m));
    let mut h = H::new();
    vp.iter().for_each(|v| h.fs(v));
    solid.iter().for_each(|v| h.fs(v));
    for b in format!("{rep:?}").bytes() {
        h.u(b as u64);
    }
    pr("transfer", vec![("fields+report", h.0)]);
}

fn main() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/data/packing_reference_5pct.csv"
    );
    let r = read_packing_csv(std::path::Path::new(path), None).expect("reference packing");
    for n_seg in [8, 16, 32] {
        run("reference", &r, n_seg);
    }
    let w = Walls {
        x_min: 0.0,
        x_max: 8e-3,
        y_min: 0.0,
        y_max: 8e-3,
    };
    run("loose", &random_loose(3, w, 0.7e-3, 1.3e-3, 0.4, 1e-6), 16);
    run(
        "medium",
        &grown_overlapping(202, w, 0.7e-3, 1.3e-3, 0.2, 0.3, 400).unwrap(),
        16,
    );
}
