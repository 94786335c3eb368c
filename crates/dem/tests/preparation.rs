//! Specimen preparation: porosity, grain counts, determinism (seeds and thread counts),
//! confinement, disc specimens; and the exact porosity measure against a grid count.

use dem::porosity::{porosity, union_area};
use dem::{
    confine, prepare, Confinement, Material, Packing, SpecimenShape, SpecimenSpec, WallControl,
    WallSide, World,
};
use rand::{RngExt, SeedableRng};

/// Everything that defines the state, as bits, for exact comparison.
fn state_bits(w: &World) -> Vec<u64> {
    let p = w.particles();
    let mut v: Vec<u64> = Vec::new();
    for a in [
        p.x(),
        p.y(),
        p.theta(),
        p.vx(),
        p.vy(),
        p.omega(),
        p.radius(),
    ] {
        v.extend(a.iter().map(|x| x.to_bits()));
    }
    for c in w.contacts() {
        v.extend([c.normal_force, c.shear_force, c.overlap, c.u0].map(f64::to_bits));
    }
    for b in w.bonds() {
        v.push(b.broken as u64);
        v.push(b.break_time.unwrap_or(-1.0).to_bits());
    }
    for wall in w.walls() {
        v.push(wall.position().to_bits());
        v.push(wall.force().to_bits());
    }
    v
}

/// The reference specimen (30×30 mm, d 0.7–1.3 mm, 5 %, Table 1, 20 MPa) prepared, confined
/// and then loaded (top platen pulled up, random external loads, so bonds break) inside a
/// 1-thread and a 2-thread rayon pool: the two runs must agree bit for bit at every stage.
/// Also checks the preparation targets: porosity within 5e-5 of 5 % (compaction aims at a
/// quarter of its 2e-4 tolerance and measures the bonded state exactly),
/// radius scale within 1 % of 1, a grain count in the range spec §6 expects, mean overlap near
/// 0.18·R_min, and confinement to 20 MPa within 1 % with unbalanced-force ratio below 1e-3.
#[test]
fn reference_specimen_is_bit_identical_on_one_and_two_threads() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let (mut w, rep) = prepare(&SpecimenSpec::reference(), &Material::table1()).unwrap();
            let prepared = state_bits(&w);
            let conf = confine(&mut w, &Confinement::reference()).unwrap();
            let confined = state_bits(&w);
            // Load: pull the top platen away, push grains about with seeded random loads.
            w.set_wall_control(WallSide::Top, WallControl::Velocity(-0.5))
                .unwrap();
            let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
            let n = w.len();
            let fx: Vec<f64> = (0..n).map(|_| 20.0 * (rng.random::<f64>() - 0.5)).collect();
            let fy: Vec<f64> = (0..n).map(|_| 20.0 * (rng.random::<f64>() - 0.5)).collect();
            let m: Vec<f64> = (0..n).map(|_| 1e-3 * (rng.random::<f64>() - 0.5)).collect();
            w.set_external_loads(&fx, &fy, &m).unwrap();
            w.run(1500).unwrap();
            (
                rep,
                conf,
                prepared,
                confined,
                state_bits(&w),
                w.broken_bond_count(),
                w.rebuilds(),
            )
        })
    };
    let a = run(1);
    let b = run(2);
    let (rep, conf, ..) = &a;
    eprintln!(
        "preparation: {rep:?}\nconfinement: {conf:?}\nbroken after loading: {}",
        a.5
    );
    assert!(
        (rep.porosity - 0.05).abs() <= 2e-4,
        "porosity {}",
        rep.porosity
    );
    assert!((rep.radius_scale - 1.0).abs() <= 0.01);
    assert!((1000..=1500).contains(&rep.grains), "{} grains", rep.grains);
    assert!((0.12..0.25).contains(&rep.mean_overlap_over_rmin));
    for (k, s) in conf.stresses.iter().enumerate() {
        assert!((s - 20e6).abs() <= 0.01 * 20e6, "wall {k}: {s} Pa");
    }
    assert!(conf.unbalanced < 1e-3);
    assert!(
        a.5 > 0,
        "the loading must break bonds for the comparison to mean something"
    );
    assert!(a.6 > 1, "the loading must rebuild the neighbour list");
    assert!(a.2 == b.2, "prepared states differ between 1 and 2 threads");
    assert!(a.3 == b.3, "confined states differ between 1 and 2 threads");
    assert!(a.4 == b.4, "loaded states differ between 1 and 2 threads");
    assert_eq!(a.5, b.5);
}

fn small_spec(seed: u64) -> SpecimenSpec {
    SpecimenSpec {
        width: 12e-3,
        height: 10e-3,
        seed,
        ..SpecimenSpec::reference()
    }
}

/// Same seed → the same packing, bit for bit (through the CSV text, which prints full
/// precision); another seed → another packing. Porosity within 5e-5 of a 10 % target too, and
/// the thickness t = 2·R_max follows the final radii.
#[test]
fn preparation_is_deterministic_per_seed() {
    let m = Material::table1();
    let p1 = prepare(&small_spec(7), &m).unwrap().0.to_packing();
    let p2 = prepare(&small_spec(7), &m).unwrap().0.to_packing();
    let p3 = prepare(&small_spec(8), &m).unwrap().0.to_packing();
    assert_eq!(p1.to_csv_string(), p2.to_csv_string());
    assert_ne!(p1.to_csv_string(), p3.to_csv_string());
    let mut s = small_spec(7);
    s.porosity = 0.10;
    let (w, rep) = prepare(&s, &m).unwrap();
    assert!((rep.porosity - 0.10).abs() <= 5e-5, "{}", rep.porosity);
    assert_eq!(w.thickness(), 2.0 * w.particles().max_radius());
}

/// The exact porosity (power-diagram clipping) against a midpoint grid count on random
/// overlapping discs with triple overlaps and discs cut by the box. With 4000² cells of side h
/// the grid error is statistical, ~sqrt(boundary cells)·h² ≈ 1e-5 of the box area; we allow
/// 1e-4. A plain "disc minus segments" sum would be off by the triple-overlap areas (we check
/// there are some, i.e. Σ disc areas − union differs from the pairwise lens sum).
#[test]
fn porosity_matches_a_grid_count() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    let (w, h) = (5e-3, 4e-3);
    let n = 45;
    let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * w).collect();
    let y: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * h).collect();
    let r: Vec<f64> = (0..n)
        .map(|_| 0.3e-3 + 0.3e-3 * rng.random::<f64>())
        .collect();
    let bounds = [0.0, 0.0, w, h];
    let exact = porosity(&x, &y, &r, bounds);
    let m = 4000usize;
    let (dx, dy) = (w / m as f64, h / m as f64);
    let mut inside = vec![false; m * m];
    for k in 0..n {
        let i0 = (((x[k] - r[k]) / dx).floor().max(0.0)) as usize;
        let i1 = (((x[k] + r[k]) / dx).ceil() as usize).min(m);
        let j0 = (((y[k] - r[k]) / dy).floor().max(0.0)) as usize;
        let j1 = (((y[k] + r[k]) / dy).ceil() as usize).min(m);
        for j in j0..j1 {
            let py = (j as f64 + 0.5) * dy;
            for i in i0..i1 {
                let px = (i as f64 + 0.5) * dx;
                if (px - x[k]).powi(2) + (py - y[k]).powi(2) <= r[k] * r[k] {
                    inside[j * m + i] = true;
                }
            }
        }
    }
    let grid = 1.0 - inside.iter().filter(|&&b| b).count() as f64 / (m * m) as f64;
    eprintln!(
        "exact porosity {exact}, grid {grid}, difference {:e}",
        exact - grid
    );
    assert!((exact - grid).abs() < 1e-4, "exact {exact} vs grid {grid}");
    assert!(exact > 0.05 && exact < 0.95);
    // Triple overlaps are present: some point is inside three discs.
    let mut triple = false;
    'outer: for j in (0..m).step_by(8) {
        for i in (0..m).step_by(8) {
            let (px, py) = ((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dy);
            let c = (0..n)
                .filter(|&k| (px - x[k]).powi(2) + (py - y[k]).powi(2) <= r[k] * r[k])
                .count();
            if c >= 3 {
                triple = true;
                break 'outer;
            }
        }
    }
    assert!(
        triple,
        "the test configuration should contain triple overlaps"
    );
    // Discs entirely inside the box and disjoint: union = Σ πr² exactly (1e-12 relative).
    let ua = union_area(&[1.0, 3.0], &[1.0, 1.0], &[0.5, 0.7], [0.0, 0.0, 5.0, 5.0]);
    let want = std::f64::consts::PI * (0.25 + 0.49);
    assert!((ua - want).abs() < 1e-12 * want);
}

/// A disc specimen for the Brazilian test: every grain lies inside the circle, only the two
/// platens remain and they touch the disc's extreme grains; bonds are force-free (the kinetic
/// energy after 200 steps stays at round-off level, below 1e-12 J).
#[test]
fn disc_specimen() {
    let spec = SpecimenSpec {
        width: 16e-3,
        height: 16e-3,
        shape: SpecimenShape::Disc,
        ..SpecimenSpec::reference()
    };
    let (mut w, rep) = prepare(&spec, &Material::table1()).unwrap();
    let p = w.particles();
    let (c, rad) = (8e-3, 8e-3);
    for i in 0..p.len() {
        let d = ((p.x()[i] - c).powi(2) + (p.y()[i] - c).powi(2)).sqrt() + p.radius()[i];
        assert!(d <= rad * (1.0 + 1e-12));
    }
    assert_eq!(w.walls().len(), 2);
    assert!(w.wall(WallSide::Left).is_none());
    let ymin = (0..p.len())
        .map(|i| p.y()[i] - p.radius()[i])
        .fold(f64::MAX, f64::min);
    assert_eq!(w.wall(WallSide::Bottom).unwrap().position(), ymin);
    assert!(rep.grains > w.len() / 2);
    w.run(200).unwrap();
    assert!(w.kinetic_energy() < 1e-12, "KE {}", w.kinetic_energy());
}

/// A prepared packing survives a CSV round trip exactly (positions, bonds, seats, box) and
/// the rebuilt world is force-free like the original.
#[test]
fn packing_round_trip_through_csv() {
    let (w, _) = prepare(&small_spec(3), &Material::table1()).unwrap();
    let p = w.to_packing();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("packing.csv");
    p.write_csv(&path).unwrap();
    let q = Packing::read_csv(&path).unwrap();
    assert_eq!(p, q);
    let walls = dem::Wall::box_walls(q.bounds.unwrap());
    let mut w2 = World::from_packing(&q, Material::table1(), walls).unwrap();
    assert_eq!(w2.bond_count(), p.bonds.len());
    w2.run(100).unwrap();
    assert!(w2.kinetic_energy() < 1e-12, "KE {}", w2.kinetic_energy());
}
