//! Runs one operation on the reference specimen for instruction counting:
//! `valgrind --tool=callgrind target/release/examples/profile <build|move|remesh|vw|vwf|vwv|vwnew|needs|large|large_remesh|large_move> [n_seg] [reps]`
//! (one rayon thread is set by `RAYON_NUM_THREADS=1`). Deterministic nudge as in the benches.

use porenet::packing::read_packing_csv;
use porenet::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map(String::as_str).unwrap_or("build");
    let n_seg: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(16);
    let reps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/data/packing_reference_5pct.csv"
    );
    let p = read_packing_csv(std::path::Path::new(path), None).expect("reference packing");
    let mut prm = MeshParams::new(&p.walls, 2.0 * p.r_max());
    prm.n_seg = n_seg;
    let mut q = p.clone();
    for g in 0..q.len() {
        let s = (g as f64 * 0.618).fract() - 0.5;
        q.x[g] += 4e-6 * s;
        q.y[g] -= 3e-6 * s;
        q.theta[g] += 4e-3 * s;
    }
    let t0 = std::time::Instant::now();
    match what {
        "build" => {
            for _ in 0..reps {
                let m = build_mesh(&p.input(), &prm).unwrap();
                std::hint::black_box(&m);
            }
        }
        "move" => {
            let mut m = build_mesh(&p.input(), &prm).unwrap();
            let t1 = std::time::Instant::now();
            for k in 0..reps {
                let inp = if k % 2 == 0 { q.input() } else { p.input() };
                move_mesh(&mut m, &inp, 1e-8).unwrap();
            }
            eprintln!("move only: {:?}/rep", t1.elapsed() / reps as u32);
        }
        "remesh" => {
            let base = build_mesh(&p.input(), &prm).unwrap();
            let t1 = std::time::Instant::now();
            for _ in 0..reps {
                let mut m = base.clone();
                move_mesh(&mut m, &q.input(), 1e-8).unwrap();
                let mut vp = vec![m.vp_volume.clone(), m.vp_volume.clone(), m.vp_area.clone()];
                let mut solid = vec![m.solid_area.clone()];
                remesh_and_transfer(&mut m, &q.input(), None, &mut vp, &mut solid).unwrap();
                std::hint::black_box(&m);
            }
            eprintln!("remesh only: {:?}/rep", t1.elapsed() / reps as u32);
        }
        "vw" | "vwf" | "vwv" => {
            // The coupled step's per-step calls: VirtualWork::forces and ::volume_change on the
            // moved mesh, with a non-uniform pressure.
            let mut m = build_mesh(&p.input(), &prm).unwrap();
            let vw = VirtualWork::new(&m);
            move_mesh(&mut m, &q.input(), 1e-8).unwrap();
            let pres: Vec<f64> = (0..m.n_vp())
                .map(|i| 1e7 + 1e5 * (i as f64 * 0.618).fract())
                .collect();
            let mut out = FluidForces::default();
            let mut dv = Vec::new();
            let t1 = std::time::Instant::now();
            // `vwf` / `vwv`: forces or volume_change alone.
            for _ in 0..reps {
                if what != "vwv" {
                    vw.forces(&m, &q.input(), &pres, Some(2e7), &mut out)
                        .unwrap();
                }
                if what != "vwf" {
                    vw.volume_change(&m, &mut dv);
                }
                std::hint::black_box((&out, &dv));
            }
            eprintln!("vw only: {:?}/rep", t1.elapsed() / reps as u32);
        }
        "needs" => {
            // The per-step trigger check when nothing triggers (every loop runs): the built
            // mesh against its own input.
            let m = build_mesh(&p.input(), &prm).unwrap();
            for _ in 0..reps {
                let r = needs_remesh(&m, &p.input()).unwrap();
                std::hint::black_box(&r);
            }
            eprintln!("needs_remesh: {:?}", needs_remesh(&m, &p.input()).unwrap());
        }
        "vwnew" => {
            // VirtualWork::new, once per (re)mesh in the coupled run.
            let m = build_mesh(&p.input(), &prm).unwrap();
            for _ in 0..reps {
                std::hint::black_box(VirtualWork::new(&m));
            }
        }
        "large" => {
            let w = Walls {
                x_min: 0.0,
                x_max: 0.115,
                y_min: 0.0,
                y_max: 0.115,
            };
            let p = porenet::packing::grown_overlapping(15, w, 0.7e-3, 1.3e-3, 0.05, 0.35, 400)
                .expect("large packing");
            let mut prm = MeshParams::new(&p.walls, 2.0 * p.r_max());
            prm.n_seg = n_seg;
            let t1 = std::time::Instant::now();
            for _ in 0..reps {
                let m = build_mesh(&p.input(), &prm).unwrap();
                let box_area = (w.x_max - w.x_min) * (w.y_max - w.y_min);
                eprintln!(
                    "pocket path: {}, stats {:?}, (Σ solid + Σ VP − box)/box = {:e}, VPs {}",
                    m.stats.pocket_triangulation,
                    m.stats,
                    (m.total_solid_area() + m.total_vp_area() - box_area) / box_area,
                    m.n_vp()
                );
            }
            eprintln!("large build: {:?}/rep", t1.elapsed() / reps as u32);
        }
        "large_remesh" => {
            let w = Walls {
                x_min: 0.0,
                x_max: 0.115,
                y_min: 0.0,
                y_max: 0.115,
            };
            let p = porenet::packing::grown_overlapping(15, w, 0.7e-3, 1.3e-3, 0.05, 0.35, 400)
                .expect("large packing");
            let mut prm = MeshParams::new(&p.walls, 2.0 * p.r_max());
            prm.n_seg = n_seg;
            let mut q = p.clone();
            for g in 0..q.len() {
                let s = (g as f64 * 0.618).fract() - 0.5;
                q.x[g] += 4e-6 * s;
                q.y[g] -= 3e-6 * s;
                q.theta[g] += 4e-3 * s;
            }
            let mut m = build_mesh(&p.input(), &prm).unwrap();
            move_mesh(&mut m, &q.input(), 1e-8).unwrap();
            let mut vp = vec![m.vp_volume.clone(), m.vp_volume.clone(), m.vp_area.clone()];
            let mut solid = vec![m.solid_area.clone()];
            let t1 = std::time::Instant::now();
            let rep = remesh_and_transfer(&mut m, &q.input(), None, &mut vp, &mut solid).unwrap();
            eprintln!("large remesh: {:?}, {rep:?}", t1.elapsed());
        }
        "large_move" => {
            // The per-step motion update on the 15 000-grain specimen (as the bench).
            let w = Walls {
                x_min: 0.0,
                x_max: 0.115,
                y_min: 0.0,
                y_max: 0.115,
            };
            let p = porenet::packing::grown_overlapping(15, w, 0.7e-3, 1.3e-3, 0.05, 0.35, 400)
                .expect("large packing");
            let mut prm = MeshParams::new(&p.walls, 2.0 * p.r_max());
            prm.n_seg = n_seg;
            let mut q = p.clone();
            for g in 0..q.len() {
                let s = (g as f64 * 0.618).fract() - 0.5;
                q.x[g] += 4e-6 * s;
                q.y[g] -= 3e-6 * s;
                q.theta[g] += 4e-3 * s;
            }
            let mut m = build_mesh(&p.input(), &prm).unwrap();
            let t1 = std::time::Instant::now();
            for k in 0..reps {
                let inp = if k % 2 == 0 { q.input() } else { p.input() };
                move_mesh(&mut m, &inp, 1e-8).unwrap();
            }
            eprintln!("large move only: {:?}/rep", t1.elapsed() / reps as u32);
        }
        _ => panic!("unknown operation {what}"),
    }
    eprintln!("total {:?}/rep", t0.elapsed() / reps as u32);
}
