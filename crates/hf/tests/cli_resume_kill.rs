//! Issue 6, must show 2: a `porefrac run` killed with SIGKILL mid-way and finished by
//! `porefrac resume` ends identical to an uninterrupted run — summary JSON (wall times aside),
//! every frame's arrays and every diagnostics row. Its own test binary with one test: it opens
//! HDF5 files in-process and spawns children, and a child forked while another test thread has
//! an HDF5 file open would inherit its lock (docs/output.md, "Note for tests that spawn
//! processes").

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn porefrac() -> Command {
    Command::new(env!("CARGO_BIN_EXE_porefrac"))
}

/// The small injection scene of tests/coupled.rs: 10 × 10 mm (124 grains), confinement to
/// 20 MPa (~11 000 steps at 1e-8 s), then 90 MPa water into 15 MPa pores, explicit flow.
/// 15 000 steps end ~4 000 steps into the injection (before the known sliver overfill of
/// that scene past 16 000 steps, docs/coupling.md).
const SCENE: &str = r#"
title = "resume test"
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
slot_width = 5e-4
[initial]
pore_pressure = 15e6
[time]
flow_scheme = "explicit"
[run]
dt = 1e-8
steps = 15000
"#;

/// Kill once the checkpoint is at least this far: past the confinement, inside the injection.
const KILL_AFTER_STEP: u64 = 12_500;

fn run_args(scene: &Path, out: &Path) -> Vec<String> {
    vec![
        "run".into(),
        scene.display().to_string(),
        "-o".into(),
        out.display().to_string(),
        "--output-every".into(),
        "1000".into(),
        // Not a divisor of the output interval: most checkpoints (12 600, 13 300, 14 700) fall
        // between frames, so the resume must add no frame at its first step.
        "--checkpoint-every".into(),
        "700".into(),
        "--json".into(),
    ]
}

fn summary_without_wall_times(stdout: &[u8]) -> serde_json::Value {
    without_process_counts(stdout).0
}

/// The summary without what belongs to the process rather than the run: wall-clock times,
/// which differ between any two runs, and the flow solver's counts, which after a resume cover
/// the resumed part (returned, to be checked against it). Everything else must not differ.
fn without_process_counts(stdout: &[u8]) -> (serde_json::Value, serde_json::Value) {
    let mut v: serde_json::Value = serde_json::from_slice(stdout).unwrap();
    let m = v.as_object_mut().unwrap();
    assert!(m.remove("wall_time_s").is_some());
    assert!(m.remove("prepare_wall_time_s").is_some());
    assert!(m.remove("stage_wall_time_s").is_some());
    let flow = m
        .remove("flow_solver")
        .expect("an injection run has flow_solver");
    (v, flow)
}

/// Every frame and diagnostics row of an output, as text. `{:?}` of an f64 is its shortest
/// round-trip form, so equal text means equal bits (NaN break times of intact bonds included,
/// which `==` would call unequal).
fn output_text(out: &Path) -> (Vec<u64>, Vec<String>, String) {
    let info = hf::output::info(out).unwrap();
    let steps = info.frames.iter().map(|f| f.step).collect();
    let frames = info
        .frames
        .iter()
        .map(|f| format!("{:?}", hf::output::read_frame(out, f.index).unwrap()))
        .collect();
    let diag = format!("{:?}", hf::output::read_diagnostics(out).unwrap());
    (steps, frames, diag)
}

#[test]
fn killed_run_resumed_ends_identical() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, SCENE).unwrap();

    // A: uninterrupted.
    let a_out = dir.path().join("a.h5");
    let a = porefrac().args(run_args(&scene, &a_out)).output().unwrap();
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let a_sum = summary_without_wall_times(&a.stdout);
    assert_eq!(a_sum["steps"], 15000, "{a_sum}");
    assert_eq!(a_sum["stages"][1], "inject");

    // B: the same run, killed with SIGKILL once its checkpoint is inside the injection.
    let b_out = dir.path().join("b.h5");
    let ckpt: PathBuf = hf::run_files::checkpoint_file_for(&b_out);
    let mut child = porefrac()
        .args(run_args(&scene, &b_out))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let killed_at = loop {
        assert!(
            child.try_wait().unwrap().is_none(),
            "run B finished before it could be killed"
        );
        // The checkpoint is replaced by rename, so a read sees a complete file.
        if let Ok(sim) = hf::read_checkpoint(&ckpt) {
            if sim.steps() >= KILL_AFTER_STEP {
                child.kill().unwrap(); // SIGKILL on Unix
                break sim.steps();
            }
        }
        assert!(start.elapsed() < Duration::from_secs(80), "no checkpoint");
        std::thread::sleep(Duration::from_millis(5));
    };
    let status = child.wait().unwrap();
    assert!(!status.success(), "B was killed, not finished: {status:?}");
    assert!(killed_at < 15000);
    // The output of B ends at or after the checkpoint's step (frames are written before the
    // checkpoint of the same step), and before the end.
    let before = hf::output::info(&b_out).unwrap();
    let last = before.frames.last().unwrap().step;
    assert!(
        last >= killed_at - killed_at % 1000 && last < 15000,
        "{last}"
    );
    assert!(!hf::run_files::summary_path_for(&b_out).exists());

    let r = porefrac()
        .args(["resume", b_out.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let err = String::from_utf8_lossy(&r.stderr);
    // It continued from the checkpoint (a restart from step 0 would end identical too, so this
    // is what shows the checkpoint was used): the kill step or a later checkpoint written
    // between the poll and the kill.
    let from: u64 = err
        .split("porefrac resume: resume test from step ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no resume line in {err}"));
    assert!(from >= killed_at && from < 15000, "resumed from {from}");
    let (b_sum, b_flow) = without_process_counts(&r.stdout);
    // One flow step per mechanical step since the resume (flow_every = 1).
    assert_eq!(b_flow["steps"].as_u64(), Some(15000 - from), "{b_flow}");
    assert_eq!(a_sum, b_sum);
    let (a_steps, a_frames, a_diag) = output_text(&a_out);
    let (b_steps, b_frames, b_diag) = output_text(&b_out);
    // Frames at 0, 1000, ..., 15000.
    assert_eq!(a_steps, (0..=15000).step_by(1000).collect::<Vec<u64>>());
    assert_eq!(a_steps, b_steps);
    for (i, (fa, fb)) in a_frames.iter().zip(&b_frames).enumerate() {
        assert!(fa == fb, "frame {i} differs");
    }
    assert!(a_diag == b_diag, "diagnostics differ");
    // The summary file beside the output is the --json object.
    let file = std::fs::read(hf::run_files::summary_path_for(&b_out)).unwrap();
    assert_eq!(summary_without_wall_times(&file), b_sum);
}
