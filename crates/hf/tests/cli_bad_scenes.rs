//! The important bad scenes through the `porefrac` binary, for `run` and `check`: a non-zero
//! exit code, a message on stderr naming the field and the value, and no panic.

use std::process::Command;

fn porefrac() -> Command {
    Command::new(env!("CARGO_BIN_EXE_porefrac"))
}

/// A valid small injection scene (10 × 10 mm, the scene of tests/coupled.rs).
const INJ: &str = r#"
[specimen]
width = 0.010
height = 0.010
seed = 1

[walls]
p1 = 20e6
p2 = 20e6

[injection]
pressure = 90e6
temperature = 277.15

[initial]
pore_pressure = 15e6
gas_fraction = 0.0
rock_temperature = 343.15

[fluid]
mu_liquid = 4.06e-4

[time]
flow_scheme = "explicit"

[run]
dt = 1e-8
steps = 10
"#;

/// Run `porefrac <args> scene.toml <tail>` on `text`; returns (exit code, stdout, stderr).
fn run_on(cmd: &str, text: &str, tail: &[&str]) -> (i32, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let out = porefrac().arg(cmd).arg(&scene).args(tail).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_clean_failure(code: i32, stderr: &str, parts: &[&str]) {
    assert_ne!(code, 0, "exit code 0 for a bad scene; stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "panic in stderr: {stderr}");
    for p in parts {
        assert!(stderr.contains(p), "stderr {stderr:?} lacks {p:?}");
    }
}

/// Each bad scene fails in `check --quick` (validation only) and in `run` the same way.
#[test]
fn bad_scenes_fail_cleanly_in_run_and_check() {
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "pressure = 90e6",
            "pressure = 10e6",
            &["injection.pressure = 10000000", "initial.pore_pressure"],
        ),
        (
            "mu_liquid = 4.06e-4",
            "mu_liquid = -1e-3",
            &["fluid.mu_liquid = -0.001"],
        ),
        (
            "rock_temperature = 343.15",
            "rock_temperature = -5.0",
            &["initial.rock_temperature = -5"],
        ),
        (
            "gas_fraction = 0.0",
            "gas_fraction = 1.2",
            &["initial.gas_fraction = 1.2"],
        ),
        (
            "seed = 1",
            "seed = 1\nporosity = 5",
            &["specimen.porosity = 5", "0.05"],
        ),
        (
            "seed = 1",
            "seed = 1\nporositty = 0.05",
            &["specimen.porositty", "unknown field"],
        ),
        (
            "[time]",
            "[physics]\nthermal_expansion = true\n[time]",
            &["physics.thermal_expansion = true"],
        ),
    ];
    for (from, to, parts) in cases {
        let text = INJ.replacen(from, to, 1);
        for cmd in ["check", "run"] {
            let tail: &[&str] = if cmd == "check" { &["--quick"] } else { &[] };
            let (code, out, err) = run_on(cmd, &text, tail);
            assert_clean_failure(code, &err, parts);
            assert!(out.is_empty(), "{cmd} {to}: nothing on stdout, got {out}");
        }
    }
}

/// An explicit step above the flow limit with sub-cycling off: found by `check` (which builds
/// the pore mesh) and by `run` before the confinement, naming `time.subcycle`.
#[test]
fn explicit_step_above_limit_without_subcycling_through_binary() {
    let text = INJ.replacen(
        "flow_scheme = \"explicit\"",
        "flow_scheme = \"explicit\"\nsubcycle = false",
        1,
    );
    for cmd in ["check", "run"] {
        let (code, _, err) = run_on(cmd, &text, &[]);
        assert_clean_failure(code, &err, &["time.subcycle = false", "run.dt = 1e-8"]);
    }
}

#[test]
fn output_path_not_writable() {
    let (code, _, err) = run_on("run", INJ, &["-o", "/nonexistent-dir/out.h5"]);
    assert_clean_failure(code, &err, &["/nonexistent-dir/out.h5"]);
    let (code, _, err) = run_on("run", INJ, &["-o", "/tmp/out.txt"]);
    assert_clean_failure(code, &err, &["out.txt", ".h5"]);
}

#[test]
fn bad_command_line_values() {
    let (code, _, err) = run_on("run", INJ, &["-o", "/tmp/x.h5", "--output-every", "0"]);
    assert_clean_failure(code, &err, &["--output-every = 0"]);
    let (code, _, err) = run_on("run", INJ, &["--checkpoint-every", "100"]);
    assert_clean_failure(code, &err, &["--checkpoint-every = 100", "--output"]);
    // clap's own errors (a word where a number goes) also exit non-zero without a panic.
    let (code, _, err) = run_on("run", INJ, &["--steps", "many"]);
    assert_clean_failure(code, &err, &["--steps", "many"]);
}
