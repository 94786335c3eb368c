use porenet::packing::read_packing_csv;
use porenet::*;
fn main() {
    let p = read_packing_csv(
        std::path::Path::new("tests/data/packing_reference_5pct.csv"),
        None,
    )
    .unwrap();
    let prm = MeshParams::new(&p.walls, 2.0 * p.r_max());
    let what = std::env::args().nth(1).unwrap_or("build".into());
    let n: u32 = std::env::var("N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(40);
    let mut m = build_mesh(&p.input(), &prm).unwrap();
    let t0 = std::time::Instant::now();
    for _ in 0..n {
        match what.as_str() {
            "build" => {
                m = build_mesh(&p.input(), &prm).unwrap();
            }
            "move" => {
                move_mesh(&mut m, &p.input(), 1e-8).unwrap();
            }
            "remesh" => {
                let mut f = vec![m.vp_volume.clone()];
                let mut s = vec![m.solid_area.clone()];
                remesh_and_transfer(&mut m, &p.input(), None, &mut f, &mut s).unwrap();
            }
            _ => {}
        }
    }
    println!("{what}: {:?}", t0.elapsed() / n);
}
