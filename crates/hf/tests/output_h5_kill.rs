//! A run killed with SIGKILL while writing output leaves files that open and read back.
//! In its own test binary: the child is spawned with fork+exec, and HDF5 opens files without
//! O_CLOEXEC, so a child forked while another test thread has an HDF5 file open would inherit
//! that descriptor and its HDF5 1.10 lock (`flock`) and make the file unopenable ("unable to
//! lock file, errno = 11") until the child dies.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

mod output_common;
use output_common::{diag, meta, synthetic_frame};

use hf::output::{info, read_diagnostics, read_frame, Frame, H5Writer};

const CHILD_ENV: &str = "POREFRAC_TEST_H5_CHILD";

const KILL_GRAINS: usize = 1500;

/// Child half of the SIGKILL test: writes frames until killed. The frames are built up front
/// so that nearly all of the child's time is spent inside the writer.
fn child_writer(path: &Path) {
    let frames: Vec<Frame> = (0..400).map(|k| synthetic_frame(k, KILL_GRAINS)).collect();
    let mut w = H5Writer::create(path, &meta()).unwrap();
    for (k, f) in frames.iter().enumerate() {
        w.write_frame(f).unwrap();
        w.append_diagnostics(&diag(k as u64)).unwrap();
    }
}

#[test]
fn killed_run_leaves_a_readable_file() {
    if let Ok(p) = std::env::var(CHILD_ENV) {
        child_writer(Path::new(&p));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // Several kills at different instants, so some land in the middle of a frame write.
    let mut hits = 0;
    for (trial, delay_ms) in [40u64, 90, 140, 190, 240, 290].into_iter().enumerate() {
        let path = dir.path().join(format!("killed{trial}.h5"));
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "killed_run_leaves_a_readable_file",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD_ENV, &path)
            .spawn()
            .unwrap();
        // Wait until the child has written at least two frames, then a little more.
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(20) {
            if std::fs::read_to_string(dir.path().join(format!("killed{trial}.xmf")))
                .map(|s| s.matches("grains_").count() >= 2)
                .unwrap_or(false)
            {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(delay_ms));
        child.kill().unwrap(); // SIGKILL on Unix
        child.wait().unwrap();
        // A temporary file or an unlisted frame shows the kill landed inside a write.
        let frames_dir = hf::output::frames_dir_for(&path);
        let in_write = hf::output::tmp_path(&path).exists()
            || hf::output::tmp_path(&hf::output::xdmf_path_for(&path)).exists()
            || std::fs::read_dir(&frames_dir).unwrap().count() > info(&path).unwrap().frames.len();
        hits += usize::from(in_write);

        let fi = info(&path).unwrap_or_else(|e| panic!("trial {trial}: {e}"));
        assert!(
            fi.frames.len() >= 2,
            "trial {trial}: {} frames",
            fi.frames.len()
        );
        for s in &fi.frames {
            let f = read_frame(&path, s.index).unwrap();
            assert_eq!(
                f,
                synthetic_frame(s.index, KILL_GRAINS),
                "trial {trial} frame {}",
                s.index
            );
        }
        // Every diagnostics row that was read is intact.
        for (k, row) in read_diagnostics(&path).unwrap().iter().enumerate() {
            assert_eq!(*row, diag(k as u64));
        }
        eprintln!(
            "trial {trial}: {} listed frames, {} unlisted frame files, {} diagnostics rows",
            fi.frames.len(),
            fi.unlisted_frame_files,
            fi.diagnostics_rows
        );
        // The file can be resumed from its last complete frame.
        let last = fi.frames.last().unwrap().step;
        let w = H5Writer::reopen(&path, last).unwrap();
        assert_eq!(w.frames().len(), fi.frames.len());
        assert_eq!(
            std::fs::read_dir(&frames_dir).unwrap().count(),
            fi.frames.len()
        );
    }
    // Otherwise the test showed nothing about interrupted writes.
    assert!(hits > 0, "no kill landed inside a write");
    eprintln!("{hits} of 6 kills landed inside a write");
}
