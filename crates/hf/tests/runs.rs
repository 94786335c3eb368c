//! Small end-to-end runs of scenes through the library and the binary: confinement reaches its
//! stresses, a small uniaxial test has a peak and a brittle drop, packings round-trip.

use std::path::Path;
use std::process::Command;

use hf::{Scene, Simulation, StageKind, Stop, StopReason};

/// 8 × 8 mm (~80 grains) confined to 5 MPa: small enough for a test, big enough for a packing.
const CONFINED: &str = r#"
[specimen]
width = 0.008
height = 0.008
seed = 7

[walls]
p1 = 5e6
p2 = 5e6
"#;

/// 12 × 12 mm unconfined compression. The rate is 4/s, twice the calibration scenes', to keep
/// the test short; it only checks the shape of the response, not the calibrated numbers.
const UNIAXIAL: &str = r#"
[specimen]
width = 0.012
height = 0.012
seed = 2

[walls]
left = "free"
right = "free"
top = "moving"
bottom = "moving"

[loading]
kind = "uniaxial"
strain_rate = 4.0
max_strain = 0.06
stop_below_peak_fraction = 0.6
sample_every = 50
"#;

fn scene(text: &str) -> Scene {
    Scene::from_toml(text, "test.toml", Path::new(".")).unwrap()
}

#[test]
fn confinement_reaches_target_stresses() {
    let s = scene(CONFINED);
    let mut sim = Simulation::from_scene(&s).unwrap();
    assert_eq!(sim.stages(), &[StageKind::Confine]);
    let r = sim
        .run_until(Stop::StagesDone { max_steps: 200_000 })
        .unwrap();
    assert_eq!(r, StopReason::Completed);
    let sum = sim.summary();
    // The stage's own criterion is 1 % (run.stress_tolerance) on each servo wall; the
    // horizontal mean is of two servo walls, so it is within 1 % too.
    assert!(
        (sum.stress_horizontal_pa / 5e6 - 1.0).abs() <= 0.01,
        "{sum:?}"
    );
    assert!(sum.unbalanced_force_ratio < s.run.unbalanced_force_ratio);
    // 5 MPa is far below the bonds' strength: nothing breaks while confining.
    assert_eq!(sum.broken_bonds, 0);
    // Porosity is measured at bonding, to dem's preparation tolerance of 2e-4.
    assert!((sum.porosity.unwrap() - 0.05).abs() <= 2e-4);
    // Out-of-plane thickness is 2·R_max (spec), R_max ≤ d_max/2 (radius scale within 1 %).
    let rmax = sim.world().particles().max_radius();
    assert_eq!(sum.thickness_m, 2.0 * rmax);
}

#[test]
fn uniaxial_has_a_peak_and_a_brittle_drop() {
    let s = scene(UNIAXIAL);
    let mut sim = Simulation::from_scene(&s).unwrap();
    assert_eq!(sim.stages(), &[StageKind::Load]);
    let r = sim
        .run_until(Stop::StagesDone {
            max_steps: 2_000_000,
        })
        .unwrap();
    assert_eq!(r, StopReason::Completed);
    let c = sim.curve().unwrap();
    let peak = c.peak().unwrap();
    let last = *c.samples.last().unwrap();
    // The test ended by the post-peak criterion, not by reaching max_strain.
    assert!(last.strain < 0.06, "no drop before max_strain: {last:?}");
    assert!(last.stress < 0.6 * peak.stress);
    assert!(peak.stress > 0.0 && peak.strain > 0.0);
    // The peak is a real maximum: samples exist on both sides of it.
    assert!(peak.step > c.samples[0].step && peak.step < last.step);
    // Bonds break, and more of them after the peak than before (localised failure).
    assert!(last.broken_bonds > peak.broken_bonds);
    assert!(sim.summary().broken_bonds > 0);
    // Before any bond breaks the response is linear elastic: stress/strain of the first sample
    // and of the last sample with no broken bond agree within 10 % (allows the small
    // stiffening as contacts seat against the platens).
    let elastic: Vec<_> = c.samples.iter().filter(|s| s.broken_bonds == 0).collect();
    assert!(elastic.len() >= 4);
    let m0 = elastic[1].stress / elastic[1].strain;
    let m1 = elastic[elastic.len() - 1].stress / elastic[elastic.len() - 1].strain;
    assert!((m1 / m0 - 1.0).abs() < 0.1, "secant moduli {m0} and {m1}");
}

#[test]
fn same_scene_twice_is_bit_identical() {
    let s = scene(CONFINED);
    let run = || {
        let mut sim = Simulation::from_scene(&s).unwrap();
        sim.run_until(Stop::Steps(300)).unwrap();
        let p = sim.world().particles();
        (
            p.x().to_vec(),
            p.y().to_vec(),
            sim.summary().stress_vertical_pa,
        )
    };
    assert_eq!(run(), run());
}

#[test]
fn pack_then_run_from_packing_matches_prepared() {
    let dir = tempfile::tempdir().unwrap();
    let scene_path = dir.path().join("scene.toml");
    std::fs::write(&scene_path, CONFINED).unwrap();
    let csv = dir.path().join("packing.csv");
    let out = Command::new(env!("CARGO_BIN_EXE_porefrac"))
        .arg("pack")
        .arg(&scene_path)
        .arg("-o")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A scene that starts from the packing, written relative to the scene file.
    let from_file = CONFINED.replace("seed = 7", "seed = 7\npacking = \"packing.csv\"");
    let path2 = dir.path().join("from_packing.toml");
    std::fs::write(&path2, &from_file).unwrap();
    let a = Scene::from_file(&scene_path).unwrap();
    let b = Scene::from_file(&path2).unwrap();
    let mut sa = Simulation::from_scene(&a).unwrap();
    let mut sb = Simulation::from_scene(&b).unwrap();
    assert_eq!(sa.preparation().grains, sb.preparation().grains);
    assert_eq!(sa.preparation().bonds, sb.preparation().bonds);
    assert_eq!(sa.dt(), sb.dt());
    sa.run_until(Stop::Steps(500)).unwrap();
    sb.run_until(Stop::Steps(500)).unwrap();
    // The CSV holds full f64 precision (Debug formatting), bonds with U0 and wall seats, so the
    // run from the file follows the prepared one to round-off: 1e-12 relative on the wall
    // stress, which after 500 steps is of order MPa.
    let (fa, fb) = (
        sa.summary().stress_vertical_pa,
        sb.summary().stress_vertical_pa,
    );
    assert!((fa - fb).abs() <= 1e-12 * fa.abs(), "{fa} vs {fb}");
}

#[test]
fn run_json_through_binary() {
    let dir = tempfile::tempdir().unwrap();
    let scene_path = dir.path().join("scene.toml");
    std::fs::write(&scene_path, CONFINED).unwrap();
    let export = dir.path().join("export");
    let out = Command::new(env!("CARGO_BIN_EXE_porefrac"))
        .arg("run")
        .arg(&scene_path)
        .args(["--steps", "200", "--json", "--export"])
        .arg(&export)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "steps",
        "wall_time_s",
        "sim_time_s",
        "broken_bonds",
        "grains",
        "bonds",
    ] {
        assert!(v.get(key).is_some(), "JSON lacks {key}: {v}");
    }
    assert_eq!(v["steps"], 200);
    assert_eq!(v["stop_reason"], "step limit");
    // A non-calibration scene has no peak.
    assert!(v.get("peak_stress_pa").is_none());
    let sim_time = v["sim_time_s"].as_f64().unwrap();
    let dt = v["dt_s"].as_f64().unwrap();
    assert!((sim_time / (200.0 * dt) - 1.0).abs() < 1e-12);
    for f in ["particles.csv", "bonds.csv", "walls.csv"] {
        assert!(export.join(f).exists(), "{f} not exported");
    }
    let grains = v["grains"].as_u64().unwrap() as usize;
    let particles = std::fs::read_to_string(export.join("particles.csv")).unwrap();
    assert_eq!(particles.lines().count(), grains + 1);
}

#[test]
fn embedded_reference_scene_runs_without_a_file() {
    let out = Command::new(env!("CARGO_BIN_EXE_porefrac"))
        .args(["run", "--steps", "5", "--json"])
        .current_dir(std::env::temp_dir())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Spec §6: a 30 × 30 mm box at 5 % porosity holds about 1100–1500 grains.
    let grains = v["grains"].as_u64().unwrap();
    assert!((1100..=1500).contains(&grains), "{grains} grains");
    assert_eq!(v["stages"][0], "confine");
    // The human summary goes to stderr, never to stdout (stdout is the JSON alone).
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("grains") && err.contains("porosity"));
}

#[test]
fn run_until_time_stops_at_the_first_step_past_it() {
    let s = scene(CONFINED);
    let mut sim = Simulation::from_scene(&s).unwrap();
    let dt = sim.dt();
    let target = 10.5 * dt;
    assert_eq!(
        sim.run_until(Stop::Time(target)).unwrap(),
        StopReason::TimeLimit
    );
    // 11 steps reach 11·dt ≥ 10.5·dt; 10 would not.
    assert_eq!(sim.steps(), 11);
    assert!(sim.time() >= target && sim.time() - dt < target);
}

/// A small disc between platens, for the Brazilian path.
const DISC: &str = r#"
[specimen]
shape = "disc"
diameter = 0.008
seed = 4

[walls]
left = "free"
right = "free"
top = "moving"
bottom = "moving"

[loading]
kind = "brazilian"
strain_rate = 4.0
"#;

#[test]
fn disc_packing_round_trip_and_platens() {
    let dir = tempfile::tempdir().unwrap();
    let a = Scene::from_toml(DISC, "disc.toml", dir.path()).unwrap();
    let sa = Simulation::from_scene(&a).unwrap();
    // A disc has exactly two walls, the platens, touching its lowest and highest grains.
    let w = sa.world();
    assert_eq!(w.walls().len(), 2);
    let p = w.particles();
    let (lo, hi) = (0..p.len()).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), i| {
        (
            lo.min(p.y()[i] - p.radius()[i]),
            hi.max(p.y()[i] + p.radius()[i]),
        )
    });
    let bottom = w.wall(dem::WallSide::Bottom).unwrap().position();
    let top = w.wall(dem::WallSide::Top).unwrap().position();
    assert_eq!((bottom, top), (lo, hi));
    // Every grain lies wholly inside the circle of diameter 8 mm centred in its square.
    for i in 0..p.len() {
        let r = ((p.x()[i] - 0.004).powi(2) + (p.y()[i] - 0.004).powi(2)).sqrt() + p.radius()[i];
        assert!(r <= 0.004, "grain {i} reaches {r} m");
    }
    let csv = dir.path().join("disc.csv");
    sa.write_packing(&csv).unwrap();
    let b = Scene::from_toml(
        &DISC.replace("seed = 4", "seed = 4\npacking = \"disc.csv\""),
        "disc2.toml",
        dir.path(),
    )
    .unwrap();
    let sb = Simulation::from_scene(&b).unwrap();
    assert_eq!(sb.preparation().grains, sa.preparation().grains);
    assert_eq!(sb.preparation().bonds, sa.preparation().bonds);
    // The file has no box for a disc, so no porosity can be measured from it.
    assert_eq!(sb.preparation().porosity, None);
    let wb = sb.world();
    assert_eq!(wb.wall(dem::WallSide::Bottom).unwrap().position(), bottom);
    assert_eq!(wb.wall(dem::WallSide::Top).unwrap().position(), top);
}
