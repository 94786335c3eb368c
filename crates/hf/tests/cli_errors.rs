//! Bad input through the `porefrac` binary: a non-zero exit code and a message on stderr that
//! names the field and value, and no panic text.

use std::path::Path;
use std::process::Command;

fn porefrac() -> Command {
    Command::new(env!("CARGO_BIN_EXE_porefrac"))
}

const GOOD: &str = r#"
[specimen]
width = 0.005
height = 0.005
porosity = 0.05

[walls]
p1 = 1e6
p2 = 1e6
"#;

/// Write `text` as `scene.toml` (and return the dir), run `porefrac run` on it, return stderr.
fn run_bad(text: &str, extra: &[(&str, &str)]) -> (i32, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    for (name, content) in extra {
        std::fs::write(dir.path().join(name), content).unwrap();
    }
    let out = porefrac().arg("run").arg(&scene).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_clean_failure(code: i32, stderr: &str, parts: &[&str]) {
    assert_ne!(code, 0, "exit code 0 for a bad scene; stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "panic in stderr: {stderr}");
    assert!(
        !stderr.contains("RUST_BACKTRACE"),
        "panic in stderr: {stderr}"
    );
    for p in parts {
        assert!(stderr.contains(p), "stderr {stderr:?} lacks {p:?}");
    }
}

#[test]
fn unknown_key_through_binary() {
    let (code, _, err) = run_bad(&GOOD.replace("porosity", "porosty"), &[]);
    assert_clean_failure(code, &err, &["specimen.porosty", "unknown field"]);
}

#[test]
fn percentage_porosity_through_binary() {
    let (code, _, err) = run_bad(&GOOD.replace("0.05", "5"), &[]);
    assert_clean_failure(code, &err, &["specimen.porosity = 5", "0.05"]);
}

#[test]
fn d_min_above_d_max_through_binary() {
    let text = GOOD.replace("porosity = 0.05", "porosity = 0.05\nd_min = 2e-3");
    let (code, _, err) = run_bad(&text, &[]);
    assert_clean_failure(code, &err, &["specimen.d_min = 0.002"]);
}

#[test]
fn missing_packing_through_binary() {
    let text = GOOD.replace("porosity = 0.05", "porosity = 0.05\npacking = \"gone.csv\"");
    let (code, _, err) = run_bad(&text, &[]);
    assert_clean_failure(code, &err, &["specimen.packing = \"gone.csv\""]);
}

#[test]
fn malformed_packing_line_through_binary() {
    let text = GOOD.replace("porosity = 0.05", "porosity = 0.05\npacking = \"bad.csv\"");
    let csv = "x,y,radius\n0.001,0.001,0.0005\n0.002,abc,0.0005\n";
    let (code, _, err) = run_bad(&text, &[("bad.csv", csv)]);
    assert_clean_failure(code, &err, &["bad.csv", "line 3", "abc"]);
}

#[test]
fn missing_scene_file_through_binary() {
    let out = porefrac()
        .arg("run")
        .arg(Path::new("/nonexistent/scene.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_clean_failure(
        out.status.code().unwrap_or(-1),
        &err,
        &["/nonexistent/scene.toml"],
    );
}
