//! Smoke: build a synthetic dense specimen and print mesh statistics.
use porenet::packing::grown_overlapping;
use porenet::{build_mesh, MeshParams, Walls};
fn main() {
    let w = Walls {
        x_min: 0.0,
        x_max: 30e-3,
        y_min: 0.0,
        y_max: 30e-3,
    };
    let t0 = std::time::Instant::now();
    let p = grown_overlapping(1, w, 0.7e-3, 1.3e-3, 0.05, 0.35, 400).unwrap();
    println!(
        "gen {:?} n={} porosity={}",
        t0.elapsed(),
        p.len(),
        p.porosity().unwrap()
    );
    if std::env::var("LOOP").is_ok() {
        let prm = MeshParams::new(&w, 2.0 * p.r_max());
        let t0 = std::time::Instant::now();
        for _ in 0..50 {
            let _ = build_mesh(&p.input(), &prm).unwrap();
        }
        println!("avg build {:?}", t0.elapsed() / 50);
        return;
    }
    for n_seg in [8, 16, 32] {
        let mut prm = MeshParams::new(&w, 2.0 * p.r_max());
        prm.n_seg = n_seg;
        let t0 = std::time::Instant::now();
        let m = build_mesh(&p.input(), &prm).unwrap();
        let dt = t0.elapsed();
        let tot = m.total_vp_area() + m.total_solid_area();
        println!("n_seg {n_seg}: build {:?} verts {} vp {} solid {} t2t {} s2s {} contacts {} regions {} area_err {:e} stats {:?}",
            dt, m.vx.len(), m.n_vp(), m.n_solid(), m.t2t.vp_a.len(), m.s2s.contact.len(), m.contacts.len(), m.n_regions, (tot - w.area()) / w.area(), m.stats);
    }
}
#[allow(dead_code)]
fn unused() {}
