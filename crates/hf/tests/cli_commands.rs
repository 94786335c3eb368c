//! `porefrac check`, `porefrac info` and the progress report, through the binary and the
//! library.

use std::path::Path;
use std::process::Command;

use hf::{Scene, Simulation, StageKind, Stop};

fn porefrac() -> Command {
    Command::new(env!("CARGO_BIN_EXE_porefrac"))
}

const MECH: &str = r#"
title = "small confinement"
[specimen]
width = 0.006
height = 0.006
seed = 4
[walls]
p1 = 5e6
p2 = 5e6
[run]
steps = 3000
"#;

const INJ: &str = r#"
title = "small injection"
[specimen]
width = 0.010
height = 0.010
seed = 1
[walls]
p1 = 20e6
p2 = 20e6
[injection]
[initial]
pore_pressure = 15e6
gas_fraction = 0.4
[time]
flow_scheme = "explicit"
[run]
dt = 1e-8
"#;

fn json_of(args: &[&str], scene: &str) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.toml");
    std::fs::write(&p, scene).unwrap();
    let o = porefrac()
        .args(args)
        .arg(&p)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// `check` reports the same stages and the same DEM critical step as the simulation it would
/// run (bit-identical: preparation is deterministic), and a cost bound consistent with its own
/// per-step time.
#[test]
fn check_matches_the_simulation() {
    let v = json_of(&["check"], MECH);
    let scene = Scene::from_toml(MECH, "m.toml", Path::new(".")).unwrap();
    let sim = Simulation::from_scene(&scene).unwrap();
    assert_eq!(v["stages"], serde_json::json!(["confine"]));
    assert!(v["coupled_stages"].is_null());
    // serde_json's default float parser is not correctly rounded (it can be 1 ulp off), so
    // compare to 4 ulp; a different specimen or formula would differ in the leading digits.
    let close = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * b.abs();
    let crit = v["dem_critical_dt_s"].as_f64().unwrap();
    assert!(close(crit, sim.world().critical_time_step()), "{crit}");
    assert!(close(v["dt_s"].as_f64().unwrap(), sim.dt()));
    assert_eq!(v["preparation"]["grains"], sim.preparation().grains);
    let c = &v["cost"];
    assert_eq!(c["max_steps"], 3000);
    let per = c["dem_step_s"].as_f64().unwrap();
    assert!(per > 0.0 && per < 1.0, "{c}");
    // max_wall_time_s = steps × per-step time (one multiplication: relative round-off 1e-16).
    let bound = c["max_wall_time_s"].as_f64().unwrap();
    assert!((bound - 3000.0 * per).abs() <= 1e-12 * bound, "{c}");
}

/// For an injection scene: the coupled stage list of the scene (two-phase with 40 % gas), the
/// explicit flow limit and its sub-step count, a timed coupled step; `--quick` prepares nothing.
#[test]
fn check_an_injection_scene() {
    let v = json_of(&["check", "--steps", "1000"], INJ);
    assert_eq!(v["stages"], serde_json::json!(["confine", "inject"]));
    assert_eq!(
        v["coupled_stages"],
        serde_json::json!([
            "mechanics",
            "mesh_motion",
            "apertures",
            "flow_two_phase",
            "diagnostics"
        ])
    );
    let f = &v["flow"];
    let lim = f["explicit_limit_s"].as_f64().unwrap();
    let sub = f["explicit_substep_s"].as_f64().unwrap();
    assert!(lim > 0.0 && lim.is_finite(), "{f}");
    // time.explicit_safety defaults to 0.5 (4 ulp: serde_json's float parsing, see above).
    assert!((sub - 0.5 * lim).abs() <= 4.0 * f64::EPSILON * sub, "{f}");
    assert_eq!(f["substeps_per_step"], (1e-8 / sub).ceil() as u64);
    assert!(f["vps"].as_u64().unwrap() > 100, "{f}");
    let c = &v["cost"];
    let coupled = c["coupled_step_s"].as_f64().expect("coupled step timed");
    assert!(coupled > c["dem_step_s"].as_f64().unwrap(), "{c}");
    let q = json_of(&["check", "--quick"], INJ);
    assert_eq!(q["quick"], true);
    assert!(q["preparation"].is_null() && q["flow"].is_null() && q["cost"].is_null());
    assert_eq!(q["stages"], v["stages"]);
    assert_eq!(q["coupled_stages"], v["coupled_stages"]);
}

/// `check`'s stage list without preparation equals the one `Simulation` composes.
#[test]
fn quick_stage_list_equals_the_simulations() {
    let base = "[specimen]\nwidth = 0.006\nheight = 0.006\n";
    for extra in [
        "[walls]\np1 = 1e6\np2 = 1e6\n",
        "[walls]\nleft = \"fixed\"\nright = \"fixed\"\ntop = \"fixed\"\n",
        "[walls]\np1 = 1e6\np2 = 1e6\n[permeability]\np_top = 1e6\np_bottom = 2e6\n",
        "[walls]\nleft = \"free\"\nright = \"free\"\ntop = \"moving\"\nbottom = \"moving\"\n[loading]\nkind = \"uniaxial\"\nstrain_rate = 1.0\n",
    ] {
        let s = Scene::from_toml(&format!("{base}{extra}"), "s.toml", Path::new(".")).unwrap();
        let sim = Simulation::from_scene(&s).unwrap();
        assert_eq!(hf::check::stage_list(&s), sim.stages(), "{extra}");
    }
}

#[test]
fn check_warns_about_suspicious_values() {
    let text = INJ.replace("pore_pressure = 15e6", "pore_pressure = 25e6");
    let text = text.replace("[injection]", "[injection]\ntemperature = 260.0");
    let v = json_of(&["check", "--quick"], &text);
    let w = v["warnings"].to_string();
    assert!(w.contains("initial.pore_pressure = 25000000"), "{w}");
    assert!(w.contains("injection.temperature = 260"), "{w}");
}

/// `run -o` then `info`: the title, frame count and time range, the groups, the last
/// diagnostics row and the summary written at the end.
#[test]
fn info_reports_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, MECH).unwrap();
    let out = dir.path().join("out.h5");
    let o = porefrac()
        .arg("run")
        .arg(&scene)
        .args(["--steps", "2500", "--output-every", "1000", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = porefrac()
        .arg("info")
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["title"], "small confinement");
    // Frames at steps 0, 1000, 2000 and the last step 2500 (or earlier if confinement ends).
    let frames = v["frames"].as_array().unwrap();
    let steps: Vec<u64> = frames.iter().map(|f| f["step"].as_u64().unwrap()).collect();
    let last = v["summary"]["steps"].as_u64().unwrap();
    let mut want: Vec<u64> = (0..=last).step_by(1000).collect();
    if last % 1000 != 0 {
        want.push(last);
    }
    assert_eq!(steps, want);
    assert_eq!(v["diagnostics_rows"], frames.len());
    assert_eq!(v["last_diagnostics"]["step"], last);
    let t = v["time_range_s"].as_array().unwrap();
    assert_eq!(
        t[1].as_f64().unwrap(),
        v["summary"]["sim_time_s"].as_f64().unwrap()
    );
    let groups: Vec<&str> = v["last_frame_groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["name"].as_str().unwrap())
        .collect();
    assert!(
        groups.contains(&"grains") && groups.contains(&"bonds"),
        "{groups:?}"
    );
    // The human form names the same things.
    let o = porefrac().arg("info").arg(&out).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    for part in [
        "title: small confinement",
        "frames:",
        "diagnostics:",
        "summary (",
        "grains",
    ] {
        assert!(text.contains(part), "info lacks {part:?}:\n{text}");
    }
}

#[test]
fn info_on_a_missing_file_fails_cleanly() {
    let o = porefrac()
        .args(["info", "/nonexistent/out.h5"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("/nonexistent/out.h5") && !err.contains("panicked"),
        "{err}"
    );
}

/// The plain progress line (stderr not a terminal) has the step, the limit, the stage, the
/// simulated time, the rate, the ETA and the broken bonds.
#[test]
fn plain_progress_line_has_the_run_state() {
    let s = Scene::from_toml(MECH, "m.toml", Path::new(".")).unwrap();
    let mut sim = Simulation::from_scene(&s).unwrap();
    let p = hf::progress::Progress::with_terminal(&sim, 3000, false);
    sim.run_until(Stop::Steps(100)).unwrap();
    assert_eq!(sim.current_stage(), Some(StageKind::Confine));
    let line = p.line(&sim);
    let t = format!("t = {:.4e} s", sim.time());
    for part in [
        "step 100/3000",
        "(confine)",
        &t,
        "steps/s",
        "ETA",
        "broken bonds 0",
    ] {
        assert!(line.contains(part), "{line:?} lacks {part:?}");
    }
    let s = Scene::from_toml(INJ, "i.toml", Path::new(".")).unwrap();
    let sim = Simulation::from_scene(&s).unwrap();
    let p = hf::progress::Progress::with_terminal(&sim, 5000, false);
    assert!(p
        .line(&sim)
        .contains("until breakthrough, at most step 5000"));
}

#[test]
fn resume_without_checkpoint_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("none.h5");
    let r = porefrac()
        .args(["resume", out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success());
    assert!(
        err.contains("none.run.json") && !err.contains("panicked"),
        "{err}"
    );
}
