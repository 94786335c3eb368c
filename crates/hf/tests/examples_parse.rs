//! Every scene under `examples/` parses and validates (heat scenes included, now that the heat
//! stage is wired). The ten scenes of the paper's Section 5 (spec §6) are checked against the
//! studies they reproduce.

use std::path::{Path, PathBuf};

use hf::Scene;

fn examples_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

fn scenes_under(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            scenes_under(&p, out);
        } else if p.extension().is_some_and(|x| x == "toml") {
            out.push(p);
        }
    }
}

#[test]
fn every_example_parses() {
    let mut files = Vec::new();
    scenes_under(&examples_dir(), &mut files);
    files.sort();
    assert!(files.len() >= 14, "examples found: {files:?}");
    for f in &files {
        if let Err(e) = Scene::from_file(f) {
            panic!("{}: {e}", f.display());
        }
    }
}

/// The ten studies of Section 5 (spec §6): rock temperature (K), gas fraction, liquid viscosity
/// (Pa·s), heat on; each scene states its figure and expected results in a header comment.
#[test]
fn paper_scenes_are_the_ten_studies() {
    let dir = examples_dir().join("paper");
    let mut files = Vec::new();
    scenes_under(&dir, &mut files);
    let mut got: Vec<(String, f64, f64, f64, bool)> = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        assert!(
            text.starts_with("# Section 5.") && text.contains("Expected"),
            "{}: header comment should name the section and the expected result",
            f.display()
        );
        let t: toml::Table = toml::from_str(&text).unwrap();
        let num = |s: &str, k: &str| t[s][k].as_float().unwrap();
        // Common to all (spec §6): 30 × 30 mm, 20 MPa, 15 MPa pores, 90 MPa at 0.5 mm, 1e-8 s.
        assert_eq!(num("specimen", "width"), 0.030);
        assert_eq!(num("specimen", "height"), 0.030);
        assert_eq!(num("specimen", "porosity"), 0.05);
        assert_eq!(num("walls", "p1"), 20e6);
        assert_eq!(num("walls", "p2"), 20e6);
        assert_eq!(num("initial", "pore_pressure"), 15e6);
        assert_eq!(num("injection", "pressure"), 90e6);
        assert_eq!(num("injection", "slot_width"), 5e-4);
        assert_eq!(num("run", "dt"), 1e-8);
        let heat = t["physics"]["heat"].as_bool().unwrap();
        // Every non-isothermal run injects at 277.15 K.
        if heat {
            assert_eq!(num("injection", "temperature"), 277.15);
        }
        got.push((
            f.file_name().unwrap().to_string_lossy().into_owned(),
            num("initial", "rock_temperature"),
            num("initial", "gas_fraction"),
            num("fluid", "mu_liquid"),
            heat,
        ));
    }
    let mut studies: Vec<(f64, f64, f64, bool)> =
        got.iter().map(|g| (g.1, g.2, g.3, g.4)).collect();
    studies.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let mut want = vec![
        (338.15, 0.4, 4.06e-4, true),
        (368.15, 0.4, 4.06e-4, true),
        (408.15, 0.4, 4.06e-4, true),
        // Sec. 5.2's viscosity pair (case a repeats Sec. 5.1's 408.15 K run).
        (408.15, 0.4, 4.06e-4, true),
        (408.15, 0.4, 2.44e-4, true),
        (343.15, 0.0, 4.06e-4, true),
        (343.15, 0.2, 4.06e-4, true),
        (343.15, 0.4, 4.06e-4, true),
        (343.15, 0.6, 4.06e-4, true),
        (343.15, 0.0, 4.06e-4, false),
    ];
    want.sort_by(|a, b| a.partial_cmp(b).unwrap());
    assert_eq!(studies, want, "{got:?}");
}

/// The isothermal scene runs in this version: it parses, and `check --quick` lists its stages.
#[test]
fn isothermal_paper_scene_checks() {
    let f = examples_dir().join("paper/sec53_isothermal_gas00.toml");
    let s = Scene::from_file(&f).unwrap();
    let r = hf::check::check(&s, None, true).unwrap();
    assert_eq!(
        r.stages,
        vec![hf::StageKind::Confine, hf::StageKind::Inject]
    );
    assert_eq!(
        r.coupled_stages.unwrap()[3],
        hf::coupled::CoupledStage::FlowSinglePhase
    );
}
