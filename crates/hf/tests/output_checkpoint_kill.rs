//! SIGKILL of a process that is rewriting a checkpoint leaves a complete checkpoint.
//! In its own test binary for the reason given in `output_h5_kill.rs` (inherited HDF5 locks).

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

mod output_common;
use output_common::{assert_bitwise_eq, state};

use hf::output::{read_checkpoint, tmp_path, write_checkpoint};

const CHILD_ENV: &str = "POREFRAC_TEST_CKPT_CHILD";
/// Large enough (3 × 400 000 values ≈ 10 MB) that a write takes milliseconds, so kills land
/// inside writes as well as between them.
const N_BIG: usize = 400_000;

#[test]
fn sigkill_during_checkpointing_leaves_the_previous_checkpoint_intact() {
    if let Ok(p) = std::env::var(CHILD_ENV) {
        // Child: overwrite the checkpoint with states 1, 2, 1, 2, … until killed. Both are
        // built up front so that nearly all of the child's time is spent inside writes.
        let states = [state(1, N_BIG), state(2, N_BIG)];
        for i in 0.. {
            write_checkpoint(Path::new(&p), &states[i % 2]).unwrap();
        }
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut saw_tmp = 0;
    for (trial, delay_ms) in [40u64, 75, 110, 150, 190, 230].into_iter().enumerate() {
        let path = dir.path().join(format!("k{trial}.ckpt.h5"));
        write_checkpoint(&path, &state(0, N_BIG)).unwrap();
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "sigkill_during_checkpointing_leaves_the_previous_checkpoint_intact",
                "--test-threads=1",
            ])
            .env(CHILD_ENV, &path)
            .spawn()
            .unwrap();
        // Wait for the child's first temporary file, so it is really writing, then kill.
        let t0 = Instant::now();
        while !tmp_path(&path).exists() && t0.elapsed() < Duration::from_secs(20) {
            std::thread::sleep(Duration::from_millis(1));
        }
        std::thread::sleep(Duration::from_millis(delay_ms));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        if tmp_path(&path).exists() {
            saw_tmp += 1; // killed between creating the temporary file and the rename
        }
        let back = read_checkpoint(&path).unwrap_or_else(|e| panic!("trial {trial}: {e}"));
        // Whatever state it holds, it is one complete state, bit for bit.
        let seed = back.step / 1000;
        assert!(seed <= 2, "trial {trial}: step {}", back.step);
        assert_bitwise_eq(&state(seed, N_BIG), &back);
        eprintln!(
            "trial {trial}: checkpoint holds state {seed}, stale tmp: {}",
            tmp_path(&path).exists()
        );
    }
    // At least one kill must have hit a write in progress, or the test proved nothing.
    assert!(saw_tmp > 0, "no kill landed during a write");
}
