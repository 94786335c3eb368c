//! Checkpoints: bit-for-bit round trip (subnormals, ±0.0, extremes), clear version errors,
//! atomic replacement (stale .tmp, SIGKILL of a writer mid-write), unwritable paths.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use hf::output::{
    checkpoint_path_for, read_checkpoint, tmp_path, write_checkpoint, Array, Checkpoint,
    OutputError,
};

/// Deterministic bit source (splitmix64).
struct Bits(u64);
impl Bits {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// A NaN-free f64 from random bits: uniform over bit patterns, so every exponent (including
    /// subnormals and infinities) appears.
    fn f64_bits(&mut self) -> f64 {
        loop {
            let x = f64::from_bits(self.next());
            if !x.is_nan() {
                return x;
            }
        }
    }
}

/// Values that a careless format would change: signed zeros, subnormals, extremes, infinities.
fn special_values() -> Vec<f64> {
    vec![
        0.0,
        -0.0,
        f64::MIN_POSITIVE,
        f64::MIN_POSITIVE / 2.0, // subnormal
        -f64::MIN_POSITIVE / 3.0,
        f64::from_bits(1), // smallest subnormal
        -f64::from_bits(1),
        f64::from_bits(0x000F_FFFF_FFFF_FFFF), // largest subnormal
        f64::MAX,
        f64::MIN,
        f64::EPSILON,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1.0 / 3.0,
        343.15,
        9e7,
    ]
}

fn state(seed: u64, n: usize) -> Checkpoint {
    let mut r = Bits(seed);
    let mut c = Checkpoint::new(seed * 1000, seed as f64 * 1e-5);
    let mut x: Vec<f64> = special_values();
    x.extend((0..n).map(|_| r.f64_bits()));
    c.arrays.insert("grains.x".into(), Array::from_vec(x));
    let xy: Vec<f64> = (0..2 * n).map(|_| r.f64_bits()).collect();
    c.arrays
        .insert("grains.xy".into(), Array::from_flat(xy, 2).unwrap());
    c.arrays.insert(
        "bonds.pairs".into(),
        Array::from_flat((0..2 * n as u32).collect::<Vec<u32>>(), 2).unwrap(),
    );
    c.arrays.insert(
        "bonds.broken".into(),
        Array::from_vec((0..n).map(|i| (i % 3 == 0) as u8).collect::<Vec<u8>>()),
    );
    c.arrays.insert(
        "ids".into(),
        Array::from_vec((0..n as i64).map(|i| i - 7).collect::<Vec<i64>>()),
    );
    c.arrays
        .insert("empty".into(), Array::from_vec(Vec::<f64>::new()));
    for (i, v) in special_values().into_iter().enumerate() {
        c.scalars.insert(format!("s{i:02}"), v);
    }
    c.scalars.insert("wall.top.y".into(), r.f64_bits());
    c.counters.insert("remeshes".into(), r.next());
    c.counters.insert("max".into(), u64::MAX);
    c.blobs
        .insert("scene".into(), b"[specimen]\nwidth_m = 0.03\n".to_vec());
    c.blobs
        .insert("rng".into(), (0..32).map(|_| r.next() as u8).collect());
    c.blobs.insert("nul_bytes".into(), vec![0, 0, 255, 0]);
    c.blobs.insert("none".into(), vec![]);
    c
}

fn assert_bitwise_eq(a: &Checkpoint, b: &Checkpoint) {
    assert_eq!(a.step, b.step);
    assert_eq!(a.time_s.to_bits(), b.time_s.to_bits());
    assert_eq!(
        a.arrays.keys().collect::<Vec<_>>(),
        b.arrays.keys().collect::<Vec<_>>()
    );
    for (k, x) in &a.arrays {
        let y = &b.arrays[k];
        assert_eq!(x.shape(), y.shape(), "{k}");
        assert_eq!(x.dtype(), y.dtype(), "{k}");
        if let (Some(u), Some(v)) = (x.values::<f64>(), y.values::<f64>()) {
            // PartialEq would call -0.0 == 0.0; the bits must match exactly.
            let bad = u
                .iter()
                .zip(v)
                .position(|(p, q)| p.to_bits() != q.to_bits());
            assert_eq!(bad, None, "{k}");
        } else {
            assert_eq!(x, y, "{k}");
        }
    }
    assert_eq!(a.scalars.len(), b.scalars.len());
    for (k, v) in &a.scalars {
        assert_eq!(v.to_bits(), b.scalars[k].to_bits(), "{k}");
    }
    assert_eq!(a.counters, b.counters);
    assert_eq!(a.blobs, b.blobs);
}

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
