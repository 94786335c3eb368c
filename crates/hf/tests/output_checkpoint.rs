//! Checkpoints: bit-for-bit round trip (subnormals, ±0.0, extremes), clear version errors,
//! atomic replacement (stale .tmp; SIGKILL: output_checkpoint_kill.rs), unwritable paths.

use std::path::Path;

mod output_common;
use output_common::{assert_bitwise_eq, state};

use hf::output::{checkpoint_path_for, read_checkpoint, tmp_path, write_checkpoint, OutputError};

#[test]
fn round_trip_is_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.ckpt.h5");
    let c = state(3, 5000);
    // The random part really covers subnormals and both zeros' neighbourhoods.
    let x = c.arrays["grains.x"].values::<f64>().unwrap();
    assert!(x.iter().any(|v| v.is_subnormal()));
    assert!(x.iter().any(|v| *v == 0.0 && v.is_sign_negative()));
    write_checkpoint(&path, &c).unwrap();
    assert!(!tmp_path(&path).exists());
    let back = read_checkpoint(&path).unwrap();
    assert_bitwise_eq(&c, &back);
    // Overwriting replaces the previous content completely.
    let c2 = state(4, 10);
    write_checkpoint(&path, &c2).unwrap();
    assert_bitwise_eq(&c2, &read_checkpoint(&path).unwrap());
    assert_eq!(
        checkpoint_path_for(Path::new("/x/out.h5")),
        Path::new("/x/out.ckpt.h5")
    );
}

#[test]
fn incompatible_version_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("old.ckpt.h5");
    write_checkpoint(&path, &state(1, 10)).unwrap();
    {
        // Simulate a file from a future format: rewrite the version attribute.
        let f = hdf5::File::open_rw(&path).unwrap();
        f.delete_attr("format_version").unwrap();
        f.new_attr::<u32>()
            .shape(())
            .create("format_version")
            .unwrap()
            .write_scalar(&7u32)
            .unwrap();
    }
    let e = read_checkpoint(&path).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(
            e,
            OutputError::Version {
                found: 7,
                expected: 1,
                ..
            }
        ),
        "{msg}"
    );
    assert!(
        msg.contains("version 7") && msg.contains(hf::VERSION) && msg.contains("old.ckpt.h5"),
        "{msg}"
    );

    // An output file (or any other HDF5 file) is not a checkpoint.
    let other = dir.path().join("other.h5");
    hdf5::File::create(&other).unwrap();
    let e = read_checkpoint(&other).unwrap_err();
    assert!(
        matches!(
            e,
            OutputError::Format {
                kind: "checkpoint",
                ..
            }
        ),
        "{e}"
    );
    // Garbage bytes and a missing file.
    let junk = dir.path().join("junk.ckpt.h5");
    std::fs::write(&junk, b"not hdf5 at all").unwrap();
    let e = read_checkpoint(&junk).unwrap_err();
    assert!(e.to_string().contains("junk.ckpt.h5"), "{e}");
    let e = read_checkpoint(&dir.path().join("nope.ckpt.h5")).unwrap_err();
    assert!(e.to_string().contains("nope.ckpt.h5"), "{e}");
}

#[test]
fn stale_tmp_from_a_crash_does_not_harm() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.ckpt.h5");
    let good = state(5, 100);
    write_checkpoint(&path, &good).unwrap();
    // A crash between write and rename leaves a half-written temporary file.
    std::fs::write(tmp_path(&path), b"\x89HDF\r\n\x1a\n truncated").unwrap();
    assert_bitwise_eq(&good, &read_checkpoint(&path).unwrap());
    // The next checkpoint replaces the stale temporary file and succeeds.
    let next = state(6, 100);
    write_checkpoint(&path, &next).unwrap();
    assert!(!tmp_path(&path).exists());
    assert_bitwise_eq(&next, &read_checkpoint(&path).unwrap());
}

#[test]
fn unwritable_checkpoint_path_and_bad_names() {
    let dir = tempfile::tempdir().unwrap();
    let e = write_checkpoint(&dir.path().join("missing/run.ckpt.h5"), &state(1, 1)).unwrap_err();
    assert!(matches!(e, OutputError::NotWritable { .. }), "{e}");
    assert!(e.to_string().contains("missing"), "{e}");
    let e = write_checkpoint(Path::new("/proc/run.ckpt.h5"), &state(1, 1)).unwrap_err();
    assert!(e.to_string().contains("/proc/run.ckpt.h5"), "{e}");
    let mut c = state(1, 1);
    c.scalars.insert("bad/name".into(), 1.0);
    let e = write_checkpoint(&dir.path().join("a.ckpt.h5"), &c).unwrap_err();
    assert!(e.to_string().contains("bad/name"), "{e}");
}
