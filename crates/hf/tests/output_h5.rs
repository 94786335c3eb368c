//! H5Writer: layout, variable sizes per frame, bit-for-bit read-back, diagnostics time series,
//! error cases, resume truncation, and a run killed with SIGKILL mid-write.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use hf::output::{
    frame_summaries, info, read_diagnostics, read_frame, Array, DiagnosticsRow, Frame, Group,
    H5Writer, OutputError, RunMeta, Topology,
};

/// Deterministic bit source for test data (splitmix64).
struct Bits(u64);
impl Bits {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// A frame shaped like the simulation's: grains (points), bonds (lines between grains), VPs
/// (triangles over grain centres, count varying with `k` as after a remesh) and solid cells.
fn synthetic_frame(k: u64, n_grains: usize) -> Frame {
    let mut r = Bits(k * 7919 + 1);
    let xy: Vec<[f64; 2]> = (0..n_grains)
        .map(|_| [r.unit() * 0.03, r.unit() * 0.03])
        .collect();
    let force: Vec<[f64; 2]> = (0..n_grains)
        .map(|_| [r.unit() - 0.5, r.unit() - 0.5])
        .collect();
    let grains = Group::new("grains", Topology::points("xy"))
        .unwrap()
        .with("xy", Array::from_rows(&xy))
        .unwrap()
        .with(
            "radius",
            Array::from_vec(
                (0..n_grains)
                    .map(|_| 3.5e-4 + 3e-4 * r.unit())
                    .collect::<Vec<f64>>(),
            ),
        )
        .unwrap()
        .with("T", Array::from_vec(vec![343.15 + k as f64; n_grains]))
        .unwrap()
        .with("force", Array::from_rows(&force))
        .unwrap()
        .with(
            "id",
            Array::from_vec((0..n_grains as i64).collect::<Vec<i64>>()),
        )
        .unwrap();
    let n_bonds = 2 * n_grains;
    let pairs: Vec<[u32; 2]> = (0..n_bonds)
        .map(|_| {
            [
                r.below(n_grains as u64) as u32,
                r.below(n_grains as u64) as u32,
            ]
        })
        .collect();
    let bonds = Group::new("bonds", Topology::lines("grains", "xy", "pairs"))
        .unwrap()
        .with("pairs", Array::from_rows(&pairs))
        .unwrap()
        .with(
            "broken",
            Array::from_vec(
                (0..n_bonds)
                    .map(|i| u8::from(i as u64 % (k + 2) == 0))
                    .collect::<Vec<u8>>(),
            ),
        )
        .unwrap()
        .with("break_time", Array::from_vec(vec![f64::INFINITY; n_bonds]))
        .unwrap();
    // VP count changes with k, as it does on every remesh.
    let n_vp = 2 * n_grains - 3 + (k as usize % 5);
    let tri: Vec<[i64; 3]> = (0..n_vp)
        .map(|_| [0, 1, 2].map(|_| r.below(n_grains as u64) as i64))
        .collect();
    let vps = Group::new("vps", Topology::triangles("grains", "xy", "triangles"))
        .unwrap()
        .with("triangles", Array::from_rows(&tri))
        .unwrap()
        .with(
            "P",
            Array::from_vec(
                (0..n_vp)
                    .map(|_| 1.5e7 + 7.5e7 * r.unit())
                    .collect::<Vec<f64>>(),
            ),
        )
        .unwrap()
        .with(
            "liquid_fraction",
            Array::from_vec((0..n_vp).map(|_| r.unit()).collect::<Vec<f64>>()),
        )
        .unwrap()
        .with(
            "T",
            Array::from_vec(
                (0..n_vp)
                    .map(|_| 300.0 + 40.0 * r.unit())
                    .collect::<Vec<f64>>(),
            ),
        )
        .unwrap();
    let n_cells = n_grains / 2;
    let ctri: Vec<[u32; 3]> = (0..n_cells)
        .map(|_| [0, 1, 2].map(|_| r.below(n_grains as u64) as u32))
        .collect();
    let cells = Group::new(
        "solid_cells",
        Topology::triangles("grains", "xy", "triangles"),
    )
    .unwrap()
    .with("triangles", Array::from_rows(&ctri))
    .unwrap()
    .with(
        "T",
        Array::from_vec((0..n_cells).map(|_| 343.0 + r.unit()).collect::<Vec<f64>>()),
    )
    .unwrap();
    Frame::new(k as f64 * 1e-4, k * 10_000)
        .with(grains)
        .unwrap()
        .with(bonds)
        .unwrap()
        .with(vps)
        .unwrap()
        .with(cells)
        .unwrap()
}

fn diag(k: u64) -> DiagnosticsRow {
    let mut d = DiagnosticsRow::new(k as f64 * 1e-4, k * 10_000);
    d.set("injected_mass_kg", 1e-6 * k as f64).unwrap();
    d.set("mass_balance_rel_error", 1e-14 * k as f64).unwrap();
    d.set("broken_bonds", (3 * k) as f64).unwrap();
    d.set("remeshes", k as f64).unwrap();
    d
}

fn meta() -> RunMeta {
    RunMeta {
        scene: "[specimen]\nwidth_m = 0.01\n# ünïcode ok\n".into(),
        seed: 42,
    }
}

#[test]
fn frames_of_varying_size_read_back_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.h5");
    let mut w = H5Writer::create(&path, &meta()).unwrap();
    let frames: Vec<Frame> = (0..6)
        .map(|k| synthetic_frame(k, 40 + 7 * k as usize))
        .collect();
    for (k, f) in frames.iter().enumerate() {
        w.write_frame(f).unwrap();
        w.append_diagnostics(&diag(k as u64)).unwrap();
    }
    drop(w);

    let sums = frame_summaries(&path).unwrap();
    assert_eq!(sums.len(), frames.len());
    for (k, f) in frames.iter().enumerate() {
        let back = read_frame(&path, k as u64).unwrap();
        // Frame derives PartialEq on f64 values; compare bits too so -0.0/NaN-free equality is exact.
        assert_eq!(&back, f, "frame {k}");
        let a = back
            .group("vps")
            .unwrap()
            .get("P")
            .unwrap()
            .values::<f64>()
            .unwrap();
        let b = f
            .group("vps")
            .unwrap()
            .get("P")
            .unwrap()
            .values::<f64>()
            .unwrap();
        assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_eq!(
            sums[k].group("vps").unwrap().rows,
            f.group("vps").unwrap().rows()
        );
    }
    // VP counts really differ between frames (the variable-size case).
    let counts: std::collections::BTreeSet<usize> =
        sums.iter().map(|s| s.group("vps").unwrap().rows).collect();
    assert!(counts.len() > 1);

    let rows = read_diagnostics(&path).unwrap();
    assert_eq!(rows, (0..6).map(diag).collect::<Vec<_>>());

    // Documented layout: root attributes, /meta, frame attributes. The frames are external
    // links to out.frames/NNNNNN.h5; the process's working directory is not the file's, so
    // this also checks that HDF5 resolves them relative to out.h5 (as h5py users rely on).
    assert_ne!(std::env::current_dir().unwrap(), dir.path());
    let f = hdf5::File::open(&path).unwrap();
    assert_eq!(
        f.attr("format")
            .unwrap()
            .read_scalar::<hdf5::types::VarLenUnicode>()
            .unwrap()
            .as_str(),
        "porefrac-output"
    );
    assert_eq!(
        f.dataset("frame_index/step")
            .unwrap()
            .read_raw::<u64>()
            .unwrap(),
        vec![0, 10_000, 20_000, 30_000, 40_000, 50_000]
    );
    let fr = f.group("frames/000003").unwrap();
    assert_eq!(
        fr.attr("step").unwrap().read_scalar::<u64>().unwrap(),
        30_000
    );
    assert_eq!(
        fr.attr("time_s").unwrap().read_scalar::<f64>().unwrap(),
        3.0 * 1e-4
    );
    assert_eq!(
        f.dataset("frames/000003/grains/xy").unwrap().shape(),
        vec![61, 2]
    );
    assert_eq!(
        f.dataset("timeseries/broken_bonds").unwrap().shape(),
        vec![6]
    );
    let scene = f
        .dataset("meta/scene")
        .unwrap()
        .read_scalar::<hdf5::types::VarLenUnicode>()
        .unwrap();
    assert_eq!(scene.as_str(), meta().scene);
}

#[test]
fn empty_groups_are_stored() {
    // Before the first mesh there are no VPs: a zero-row group must round-trip.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.h5");
    let mut w = H5Writer::create(&path, &meta()).unwrap();
    let vps = Group::new("vps", Topology::None)
        .unwrap()
        .with("P", Array::from_vec(Vec::<f64>::new()))
        .unwrap()
        .with("tri", Array::from_flat(Vec::<u32>::new(), 3).unwrap())
        .unwrap();
    let f = Frame::new(0.0, 0).with(vps).unwrap();
    w.write_frame(&f).unwrap();
    drop(w);
    let back = read_frame(&path, 0).unwrap();
    assert_eq!(back, f);
    assert_eq!(
        back.group("vps").unwrap().get("tri").unwrap().shape(),
        vec![0, 3]
    );
}

#[test]
fn diagnostics_columns_are_fixed_by_the_first_row() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.h5");
    let mut w = H5Writer::create(&path, &meta()).unwrap();
    w.append_diagnostics(&diag(0)).unwrap();
    let mut bad = DiagnosticsRow::new(1.0, 1);
    bad.set("injected_mass_kg", 1.0).unwrap();
    bad.set("new_column", 2.0).unwrap();
    let e = w.append_diagnostics(&bad).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, OutputError::Diagnostics { step: 1, .. }),
        "{msg}"
    );
    assert!(
        msg.contains("broken_bonds") && msg.contains("new_column"),
        "{msg}"
    );
    // Steps must not go back (resume truncates at the first row past the checkpoint).
    let mut back = diag(0);
    back.step = 0;
    w.append_diagnostics(&diag(1)).unwrap();
    let e = w.append_diagnostics(&back).unwrap_err();
    assert!(e.to_string().contains("must not decrease"), "{e}");
    // Reserved and invalid names are refused when set.
    assert!(DiagnosticsRow::new(0.0, 0).set("time_s", 1.0).is_err());
    assert!(DiagnosticsRow::new(0.0, 0).set("a/b", 1.0).is_err());
    // The failed rows left the file consistent: the two good rows.
    drop(w);
    assert_eq!(read_diagnostics(&path).unwrap(), vec![diag(0), diag(1)]);
}

#[test]
fn frames_must_advance_in_time() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.h5");
    let mut w = H5Writer::create(&path, &meta()).unwrap();
    w.write_frame(&synthetic_frame(2, 10)).unwrap();
    let e = w.write_frame(&synthetic_frame(1, 10)).unwrap_err();
    assert!(
        matches!(e, OutputError::FrameOrder { step: 10_000, .. }),
        "{e}"
    );
    let e = w.write_frame(&Frame::new(f64::NAN, 99)).unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
    assert_eq!(w.frames().len(), 1);
}

#[test]
fn unwritable_output_paths_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no_such_dir").join("out.h5");
    let e = H5Writer::create(&missing, &meta()).unwrap_err();
    assert!(matches!(e, OutputError::NotWritable { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("no_such_dir") && msg.contains("does not exist"),
        "{msg}"
    );

    // The same check without creating anything, for validating a scene before a run.
    let e = hf::output::check_writable(&missing).unwrap_err();
    assert!(matches!(e, OutputError::NotWritable { .. }), "{e}");
    hf::output::check_writable(&dir.path().join("fine.h5")).unwrap();
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "check_writable left a file"
    );

    // /proc refuses new files even for root: a read-only location.
    let e = H5Writer::create(Path::new("/proc/porefrac_out.h5"), &meta()).unwrap_err();
    assert!(matches!(e, OutputError::NotWritable { .. }), "{e}");
    assert!(e.to_string().contains("/proc/porefrac_out.h5"), "{e}");

    // A chmod 0555 directory: only meaningful when not running as root (root ignores modes).
    use std::os::unix::fs::PermissionsExt;
    let ro = dir.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    let root_like = std::fs::File::create(ro.join("probe")).is_ok();
    if !root_like {
        let e = H5Writer::create(&ro.join("out.h5"), &meta()).unwrap_err();
        assert!(matches!(e, OutputError::NotWritable { .. }), "{e}");
    }
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();

    let e = H5Writer::create(&dir.path().join("a:b.h5"), &meta()).unwrap_err();
    assert!(e.to_string().contains("':'"), "{e}");
    let e = H5Writer::create(&dir.path().join("out.hdf"), &meta()).unwrap_err();
    assert!(e.to_string().contains(".h5"), "{e}");
}

#[test]
fn reopen_drops_frames_and_rows_after_the_checkpoint_step() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.h5");
    let mut w = H5Writer::create(&path, &meta()).unwrap();
    for k in 0..5 {
        w.write_frame(&synthetic_frame(k, 20)).unwrap();
        w.append_diagnostics(&diag(k)).unwrap();
    }
    drop(w);
    // Resume from a checkpoint at step 20 000 (frame 2): frames 3, 4 and their rows go away,
    // and the resumed run's frames continue with number 3.
    let mut w = H5Writer::reopen(&path, 20_000).unwrap();
    assert_eq!(w.frames().len(), 3);
    assert_eq!(w.diagnostics_rows(), 3);
    for k in 3..6 {
        w.write_frame(&synthetic_frame(k, 20)).unwrap();
        w.append_diagnostics(&diag(k)).unwrap();
    }
    drop(w);
    let sums = frame_summaries(&path).unwrap();
    assert_eq!(
        sums.iter().map(|s| s.index).collect::<Vec<_>>(),
        vec![0, 1, 2, 3, 4, 5]
    );
    for k in 0..6 {
        assert_eq!(read_frame(&path, k).unwrap(), synthetic_frame(k, 20));
    }
    assert_eq!(
        read_diagnostics(&path).unwrap(),
        (0..6).map(diag).collect::<Vec<_>>()
    );
}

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
