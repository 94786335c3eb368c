//! `VirtualWork`: the fluid forces are the exact gradient of `Σ P_p·V_p`, a uniform pressure gives
//! zero net force and moment, and the fluid volumes do not change when grains move (they keep
//! their polygon area).

mod common;
use common::*;
use porenet::packing::Packing;
use porenet::{build_mesh, move_mesh, FluidForces, Mesh, MeshInput, VirtualWork};

/// Fluid volume of every VP with the grains and walls of `inp`, on `mesh`'s topology \[m³\].
fn fluid_volumes(mesh: &Mesh, vw: &VirtualWork, inp: &MeshInput<'_>) -> Vec<f64> {
    let mut m = mesh.clone();
    move_mesh(&mut m, inp, 1.0).unwrap();
    let mut dv = Vec::new();
    vw.volume_change(&m, &mut dv);
    m.vp_volume.iter().zip(&dv).map(|(v, d)| v + d).collect()
}

/// Fluid volumes at grain positions `(x, y, theta)`, walls where they are \[m³\].
fn volumes(
    mesh: &Mesh,
    vw: &VirtualWork,
    p: &Packing,
    x: &[f64],
    y: &[f64],
    th: &[f64],
) -> Vec<f64> {
    let inp = MeshInput {
        x,
        y,
        radius: &p.radius,
        theta: th,
        walls: p.walls,
    };
    fluid_volumes(mesh, vw, &inp)
}

fn set() -> Vec<(&'static str, Packing)> {
    vec![
        ("dense", dense(101, 6e-3)),
        ("medium", medium(202, 6e-3)),
        ("edge_cases", edge_cases()),
    ]
}

/// Spec §2's invariant: under a uniform pressure (slot included) every grain feels zero net force
/// and moment. Tolerance 1e-11 of `P·t·2πR` (the segment rule's bound in build_props.rs): the
/// sums cancel to round-off of the vertex forces, which are of that scale.
#[test]
fn uniform_pressure_gives_zero_force_and_moment() {
    for (name, p) in set() {
        let m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
        let vw = VirtualWork::new(&m);
        let pres = 15e6;
        let mut f = FluidForces::default();
        vw.forces(&m, &p.input(), &vec![pres; m.n_vp()], Some(pres), &mut f)
            .unwrap();
        let t = m.params.thickness;
        for g in 0..p.len() {
            let r = p.radius[g];
            let scale = pres * t * std::f64::consts::TAU * r;
            assert!(
                f.fx[g].abs() < 1e-11 * scale && f.fy[g].abs() < 1e-11 * scale,
                "{name}: grain {g}: ({:e}, {:e}) N",
                f.fx[g],
                f.fy[g]
            );
            assert!(
                f.moment[g].abs() < 1e-11 * scale * r,
                "{name}: grain {g} moment"
            );
        }
    }
}

/// Under a non-uniform pressure the force and moment on a grain equal `Σ P·∂V/∂q` by central
/// differences of the fluid volumes (step 1e-9 m, 1e-6 rad). Tolerance 1e-6 of `P·t·2πR`: the
/// difference quotient's truncation error is ~(step/R)² ≈ 1e-12 and its round-off ~1e-16·V/step
/// ≈ 1e-8 of the force scale, far below; the old segment rule misses by up to 100 %.
#[test]
fn forces_are_the_virtual_work_of_the_pressures() {
    for (name, p) in set() {
        let m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
        let vw = VirtualWork::new(&m);
        let n = m.n_vp();
        let pres: Vec<f64> = (0..n)
            .map(|i| 1e7 * (1.0 + ((i * 7919) % 13) as f64 / 13.0))
            .collect();
        let mut f = FluidForces::default();
        vw.forces(&m, &p.input(), &pres, None, &mut f).unwrap();
        let t = m.params.thickness;
        let work = |x: &[f64], y: &[f64], th: &[f64]| -> f64 {
            volumes(&m, &vw, &p, x, y, th)
                .iter()
                .zip(&pres)
                .map(|(v, q)| v * q)
                .sum()
        };
        for g in (0..p.len()).step_by(3) {
            let r = p.radius[g];
            let scale = 2e7 * t * std::f64::consts::TAU * r;
            let (h, ha) = (1e-9, 1e-6);
            let mut num = [0.0; 3];
            for (k, step) in [h, h, ha].into_iter().enumerate() {
                let mut w = [0.0; 2];
                for (s, sg) in [(0, 1.0), (1, -1.0)] {
                    let (mut x, mut y, mut th) = (p.x.clone(), p.y.clone(), p.theta.clone());
                    match k {
                        0 => x[g] += sg * step,
                        1 => y[g] += sg * step,
                        _ => th[g] += sg * step,
                    }
                    w[s] = work(&x, &y, &th);
                }
                num[k] = (w[0] - w[1]) / (2.0 * step);
            }
            assert!(
                (num[0] - f.fx[g]).abs() < 1e-6 * scale && (num[1] - f.fy[g]).abs() < 1e-6 * scale,
                "{name}: grain {g}: force ({:e}, {:e}) vs virtual work ({:e}, {:e})",
                f.fx[g],
                f.fy[g],
                num[0],
                num[1]
            );
            assert!(
                (num[2] - f.moment[g]).abs() < 1e-6 * scale * r,
                "{name}: grain {g}: moment {:e} vs {:e}",
                f.moment[g],
                num[2]
            );
        }
    }
}

/// The grains keep their polygon area, so moving grains (walls fixed, no topology change) leaves
/// the total fluid volume unchanged — while the geometric VP volume changes. Tolerance 1e-12
/// relative (round-off of the area sums).
#[test]
fn total_fluid_volume_is_invariant_under_grain_motion() {
    let p = dense(103, 6e-3);
    let m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    let vw = VirtualWork::new(&m);
    let v0: f64 = volumes(&m, &vw, &p, &p.x, &p.y, &p.theta).iter().sum();
    let (mut x, mut y, mut th) = (p.x.clone(), p.y.clone(), p.theta.clone());
    for g in 0..p.len() {
        x[g] += 2e-8 * ((g * 37 % 11) as f64 - 5.0) / 5.0;
        y[g] += 2e-8 * ((g * 53 % 7) as f64 - 3.0) / 3.0;
        th[g] += 1e-5 * ((g % 5) as f64 - 2.0);
    }
    let v1: f64 = volumes(&m, &vw, &p, &x, &y, &th).iter().sum();
    let inp = MeshInput {
        x: &x,
        y: &y,
        radius: &p.radius,
        theta: &th,
        walls: p.walls,
    };
    let mut moved = m.clone();
    move_mesh(&mut moved, &inp, 1.0).unwrap();
    let geom0: f64 = m.vp_volume.iter().sum();
    let geom1: f64 = moved.vp_volume.iter().sum();
    assert!(
        (v1 - v0).abs() <= 1e-12 * v0,
        "fluid volume {v0:e} -> {v1:e}"
    );
    assert!(
        (geom1 - geom0).abs() > 1e3 * (v1 - v0).abs(),
        "the motion must change the geometric volume for the test to mean anything"
    );
}

/// Fluid volumes with wall `w` moved outward by `d` \[m\] (grains where they are).
fn volumes_wall_moved(mesh: &Mesh, vw: &VirtualWork, p: &Packing, w: usize, d: f64) -> Vec<f64> {
    let mut walls = p.walls;
    match w {
        0 => walls.x_min -= d,
        1 => walls.x_max += d,
        2 => walls.y_min -= d,
        _ => walls.y_max += d,
    }
    fluid_volumes(mesh, vw, &MeshInput { walls, ..p.input() })
}

/// A uniform pressure pushes each wall out with `P·L·t`, `L` the wall's length: the fluid volume
/// is the box minus the grains' fixed polygon areas, so `∂V/∂s = L·t` exactly. This is what makes
/// a servo wall's target a total stress (Terzaghi). Tolerance 1e-10 relative: round-off of the
/// vertex-force sums, which are of the size of the result.
#[test]
fn uniform_pressure_pushes_each_wall_with_p_times_its_length() {
    for (name, p) in set() {
        let m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
        let vw = VirtualWork::new(&m);
        let pres = 15e6;
        let mut f = FluidForces::default();
        vw.forces(&m, &p.input(), &vec![pres; m.n_vp()], Some(pres), &mut f)
            .unwrap();
        let t = m.params.thickness;
        let w = &p.walls;
        let len = [
            w.y_max - w.y_min,
            w.y_max - w.y_min,
            w.x_max - w.x_min,
            w.x_max - w.x_min,
        ];
        for k in 0..4 {
            let want = pres * len[k] * t;
            assert!(
                (f.wall_force[k] - want).abs() < 1e-10 * want,
                "{name}: wall {k}: {:e} N vs P·L·t = {want:e} N",
                f.wall_force[k]
            );
        }
    }
}

/// Under a non-uniform pressure each wall's force equals `Σ P·∂V/∂s` by central differences of
/// the fluid volumes in the wall's outward displacement (step 1e-9 m). Tolerance 1e-6 of
/// `P_max·L·t`, as for the grains (truncation ~(step/R)², round-off ~1e-16·V/step).
#[test]
fn wall_forces_are_the_virtual_work_of_the_pressures() {
    for (name, p) in set() {
        let m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
        let vw = VirtualWork::new(&m);
        let n = m.n_vp();
        let pres: Vec<f64> = (0..n)
            .map(|i| 1e7 * (1.0 + ((i * 7919) % 13) as f64 / 13.0))
            .collect();
        let mut f = FluidForces::default();
        vw.forces(&m, &p.input(), &pres, None, &mut f).unwrap();
        let t = m.params.thickness;
        let h = 1e-9;
        for k in 0..4 {
            let work = |d: f64| -> f64 {
                volumes_wall_moved(&m, &vw, &p, k, d)
                    .iter()
                    .zip(&pres)
                    .map(|(v, q)| v * q)
                    .sum()
            };
            let num = (work(h) - work(-h)) / (2.0 * h);
            let scale = 2e7 * (p.walls.x_max - p.walls.x_min) * t;
            assert!(
                (num - f.wall_force[k]).abs() < 1e-6 * scale,
                "{name}: wall {k}: force {:e} vs virtual work {num:e}",
                f.wall_force[k]
            );
        }
    }
}
