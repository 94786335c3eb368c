//! H5Writer: layout, variable sizes per frame, bit-for-bit read-back, diagnostics time series,
//! error cases, resume truncation (SIGKILL: output_h5_kill.rs).

use std::path::Path;

mod output_common;
use output_common::{diag, meta, synthetic_frame};

use hf::output::{
    frame_summaries, read_diagnostics, read_frame, Array, DiagnosticsRow, Frame, Group, H5Writer,
    OutputError, Topology,
};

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
