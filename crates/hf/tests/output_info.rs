//! `hf::output::info`: the summary behind `porefrac info out.h5`.

use hf::output::{
    frames_dir_for, info, read_frame, write_checkpoint, Array, Checkpoint, DiagnosticsRow, Frame,
    Group, H5Writer, OutputError, RunMeta, Topology,
};

fn frame(k: u64) -> Frame {
    let n = 3 + k as usize;
    let g = Group::new("grains", Topology::points("xy"))
        .unwrap()
        .with("xy", Array::from_rows(&vec![[0.5, 0.25]; n]))
        .unwrap()
        .with("T", Array::from_vec(vec![343.15; n]))
        .unwrap();
    Frame::new(1e-3 * (k + 1) as f64, 100 * (k + 1))
        .with(g)
        .unwrap()
}

#[test]
fn info_summarises_frames_groups_and_last_diagnostics() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.h5");
    let mut w = H5Writer::create(
        &path,
        &RunMeta {
            scene: "x = 1\n".into(),
            seed: 7,
        },
    )
    .unwrap();
    for k in 0..3 {
        w.write_frame(&frame(k)).unwrap();
        let mut d = DiagnosticsRow::new(1e-3 * (k + 1) as f64, 100 * (k + 1));
        d.set("broken_bonds", k as f64 * 2.0).unwrap();
        d.set("mass_balance_rel_error", 1e-12).unwrap();
        w.append_diagnostics(&d).unwrap();
    }
    drop(w);
    let fi = info(&path).unwrap();
    assert_eq!(fi.frames.len(), 3);
    assert_eq!(fi.seed, 7);
    assert_eq!(fi.scene, "x = 1\n");
    assert_eq!(fi.porefrac_version, hf::VERSION);
    assert_eq!(fi.time_range_s(), Some((1e-3, 3e-3)));
    assert_eq!(fi.diagnostics_rows, 3);
    let last = fi.last_diagnostics.as_ref().unwrap();
    assert_eq!((last.step, last.get("broken_bonds")), (300, Some(4.0)));
    let g = fi.frames[2].group("grains").unwrap();
    assert_eq!(g.rows, 5);
    assert_eq!(g.field("xy").unwrap().shape, vec![5, 2]);
    let text = fi.to_string();
    for needle in [
        "frames: 3",
        "steps 100 .. 300",
        "out.frames/000002.h5",
        "grains (points, 5 rows)",
        "f64[5x2]",
        "seed 7",
    ] {
        assert!(text.contains(needle), "{needle:?} missing from:\n{text}");
    }
    // Counts print as integers, other values in scientific notation.
    let line = |name: &str| {
        text.lines()
            .find(|l| l.trim_start().starts_with(name))
            .unwrap()
            .to_string()
    };
    assert!(line("broken_bonds").ends_with(" 4"), "{text}");
    assert!(line("mass_balance_rel_error").ends_with(" 1e-12"), "{text}");
}

#[test]
fn unlisted_frame_files_are_reported_and_removed_on_reopen() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.h5");
    let mut w = H5Writer::create(&path, &RunMeta::default()).unwrap();
    w.write_frame(&frame(0)).unwrap();
    drop(w);
    // What a kill can leave: a frame file renamed into place before the index was rewritten,
    // and a temporary file of a frame in progress.
    let frames = frames_dir_for(&path);
    std::fs::copy(frames.join("000000.h5"), frames.join("000001.h5")).unwrap();
    std::fs::write(frames.join("000002.h5.tmp"), b"partial").unwrap();
    std::fs::write(frames.join("notes.txt"), b"the user's own file").unwrap();
    let fi = info(&path).unwrap();
    assert_eq!((fi.frames.len(), fi.unlisted_frame_files), (1, 2));
    assert!(fi.to_string().contains("unlisted frame files"), "{fi}");
    assert!(matches!(
        read_frame(&path, 1),
        Err(OutputError::Missing { .. })
    ));
    // Resuming removes them (not the user's file) and continues with frame 1.
    let mut w = H5Writer::reopen(&path, u64::MAX).unwrap();
    assert!(!frames.join("000002.h5.tmp").exists() && frames.join("notes.txt").exists());
    w.write_frame(&frame(1)).unwrap();
    drop(w);
    let fi = info(&path).unwrap();
    assert_eq!((fi.frames.len(), fi.unlisted_frame_files), (2, 0));
    assert_eq!(read_frame(&path, 1).unwrap(), frame(1));
}

#[test]
fn info_on_wrong_files_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let e = info(&dir.path().join("missing.h5")).unwrap_err();
    assert!(e.to_string().contains("missing.h5"), "{e}");
    let ck = dir.path().join("run.ckpt.h5");
    write_checkpoint(&ck, &Checkpoint::new(0, 0.0)).unwrap();
    let e = info(&ck).unwrap_err();
    assert!(
        matches!(e, OutputError::Format { kind: "output", .. }),
        "{e}"
    );
    assert!(e.to_string().contains("porefrac-checkpoint"), "{e}");

    let out = dir.path().join("future.h5");
    drop(H5Writer::create(&out, &RunMeta::default()).unwrap());
    {
        let f = hdf5::File::open_rw(&out).unwrap();
        f.delete_attr("format_version").unwrap();
        f.new_attr::<u32>()
            .shape(())
            .create("format_version")
            .unwrap()
            .write_scalar(&2u32)
            .unwrap();
    }
    let e = info(&out).unwrap_err();
    assert!(matches!(e, OutputError::Version { found: 2, .. }), "{e}");
    assert!(H5Writer::reopen(&out, 0).is_err());
    eprintln!("{e}");
}

#[test]
fn a_renamed_index_still_finds_its_frames() {
    // The index records its frames directory, so `mv out.h5 run42.h5` keeps it readable.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.h5");
    let mut w = H5Writer::create(&path, &RunMeta::default()).unwrap();
    w.write_frame(&frame(0)).unwrap();
    w.write_frame(&frame(1)).unwrap();
    drop(w);
    let renamed = dir.path().join("run42.h5");
    std::fs::rename(&path, &renamed).unwrap();
    let fi = info(&renamed).unwrap();
    assert_eq!(fi.frames.len(), 2);
    assert_eq!(fi.frames_dir, dir.path().join("out.frames"));
    assert_eq!(read_frame(&renamed, 1).unwrap(), frame(1));
    let mut w = H5Writer::reopen(&renamed, u64::MAX).unwrap();
    w.write_frame(&frame(2)).unwrap();
    drop(w);
    assert_eq!(read_frame(&renamed, 2).unwrap(), frame(2));
}
