//! Every kind of bad scene is an error that names the field (full TOML path) and the value —
//! never a panic. Each test changes one thing in a valid scene.

use std::path::Path;

use hf::{HfError, Scene};

/// A valid small scene; tests replace one line of it.
const GOOD: &str = r#"
[specimen]
shape = "box"
width = 0.010
height = 0.010
d_min = 0.7e-3
d_max = 1.3e-3
porosity = 0.05
seed = 3

[material]
ec = 3.36e9

[walls]
p1 = 20e6
p2 = 20e6
"#;

fn parse(text: &str) -> Result<Scene, HfError> {
    Scene::from_toml(text, "test.toml", Path::new("."))
}

/// Parse `GOOD` with `from` replaced by `to`; it must fail. Returns the message.
fn bad(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "test bug: {from:?} not in the scene");
    let text = GOOD.replacen(from, to, 1);
    match parse(&text) {
        Ok(_) => panic!("scene with {to:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

fn assert_names(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "message {msg:?} does not contain {p:?}");
    }
}

#[test]
fn good_scene_parses_with_table1_defaults() {
    let s = parse(GOOD).unwrap();
    assert_eq!(s.material.cohesion, 170e6);
    assert_eq!(s.material.tensile_strength, 34e6);
    assert_eq!(s.material.friction_angle_deg, 18.0);
    assert_eq!(s.walls.bottom, hf::scene::WallMode::Fixed);
}

#[test]
fn reference_scene_is_valid() {
    let s = Scene::reference().unwrap();
    assert_eq!(s.specimen.width, Some(0.030));
    assert_eq!(s.walls.p1, 20e6);
}

#[test]
fn unknown_key_names_key_and_table() {
    let m = bad("seed = 3", "seed = 3\nporosityy = 0.05");
    assert_names(&m, &["specimen.porosityy", "unknown field `porosityy`"]);
}

#[test]
fn unknown_table_is_rejected() {
    let m = bad("[material]", "[fluidd]\nx = 1\n[material]");
    assert_names(&m, &["fluidd", "unknown field"]);
}

#[test]
fn wrong_type_names_field() {
    let m = bad("porosity = 0.05", "porosity = \"five\"");
    assert_names(&m, &["specimen.porosity", "\"five\""]);
}

#[test]
fn zero_diameter() {
    let m = bad("d_min = 0.7e-3", "d_min = 0.0");
    assert_names(&m, &["specimen.d_min = 0", "positive"]);
}

#[test]
fn negative_diameter() {
    let m = bad("d_max = 1.3e-3", "d_max = -1.3e-3");
    assert_names(&m, &["specimen.d_max = -0.0013", "positive"]);
}

#[test]
fn d_min_above_d_max() {
    let m = bad("d_min = 0.7e-3", "d_min = 2e-3");
    assert_names(&m, &["specimen.d_min = 0.002", "specimen.d_max = 0.0013"]);
}

#[test]
fn porosity_outside_unit_interval() {
    let m = bad("porosity = 0.05", "porosity = -0.1");
    assert_names(&m, &["specimen.porosity = -0.1", "between 0 and 1"]);
    let m = bad("porosity = 0.05", "porosity = 1.0");
    assert_names(&m, &["specimen.porosity = 1"]);
}

#[test]
fn porosity_as_percentage_suggests_fraction() {
    let m = bad("porosity = 0.05", "porosity = 5");
    assert_names(&m, &["specimen.porosity = 5", "percentage", "0.05"]);
}

#[test]
fn box_too_small_for_one_grain() {
    let m = bad("width = 0.010", "width = 1e-3");
    assert_names(&m, &["specimen.width = 0.001", "too small", "0.0013"]);
}

#[test]
fn negative_modulus() {
    let m = bad("ec = 3.36e9", "ec = -3.36e9");
    assert_names(&m, &["material.ec = -3360000000", "modulus"]);
}

#[test]
fn missing_packing_file() {
    let dir = tempfile::tempdir().unwrap();
    let text = GOOD.replacen("seed = 3", "seed = 3\npacking = \"nope.csv\"", 1);
    let e = Scene::from_toml(&text, "test.toml", dir.path()).unwrap_err();
    let m = e.to_string();
    assert_names(&m, &["specimen.packing = \"nope.csv\"", "nope.csv"]);
}

#[test]
fn missing_width() {
    let m = bad("width = 0.010\n", "");
    assert_names(&m, &["specimen.width", "missing", "box"]);
}

#[test]
fn negative_confinement() {
    let m = bad("p1 = 20e6", "p1 = -20e6");
    assert_names(&m, &["walls.p1 = -20000000"]);
}

#[test]
fn servo_wall_without_stress() {
    let m = bad("p2 = 20e6", "p2 = 0.0");
    assert_names(&m, &["walls.top = \"servo\"", "walls.p2 = 0"]);
}

#[test]
fn unknown_wall_mode() {
    let m = bad("p2 = 20e6", "p2 = 20e6\ntop = \"sliding\"");
    assert_names(&m, &["walls.top", "unknown variant `sliding`"]);
}

#[test]
fn friction_angle_in_radians_range_checked() {
    let m = bad("ec = 3.36e9", "ec = 3.36e9\nfriction_angle_deg = 95.0");
    assert_names(&m, &["material.friction_angle_deg = 95"]);
}

#[test]
fn negative_time_step() {
    let m = bad("p2 = 20e6", "p2 = 20e6\n[run]\ndt = -1e-8");
    assert_names(&m, &["run.dt = -0.00000001"]);
}

#[test]
fn syntax_error_reports_line() {
    let m = bad("porosity = 0.05", "porosity = = 0.05");
    assert_names(&m, &["test.toml", "line 8"]);
}

#[test]
fn malformed_packing_csv_line() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("p.csv"),
        "x,y,radius\n0.002,0.002,0.0005\n0.004;0.004\n",
    )
    .unwrap();
    let text = GOOD.replacen("seed = 3", "seed = 3\npacking = \"p.csv\"", 1);
    // The file exists, so the scene parses; the bad line is found when the packing is read.
    let scene = Scene::from_toml(&text, "test.toml", dir.path()).unwrap();
    let e = hf::Simulation::from_scene(&scene).unwrap_err();
    let m = e.to_string();
    assert!(matches!(e, HfError::PackingFormat { line: 3, .. }), "{e:?}");
    assert_names(&m, &["p.csv", "line 3", "0.004;0.004"]);
}

#[test]
fn dt_above_critical_step() {
    let text = GOOD.replacen("p2 = 20e6", "p2 = 20e6\n[run]\ndt = 1e-5", 1);
    let scene = parse(&text).unwrap();
    let e = hf::Simulation::from_scene(&scene).unwrap_err().to_string();
    assert_names(&e, &["run.dt = 0.00001", "critical time step"]);
}

// ----- coupled (injection) scenes ---------------------------------------------------------------

/// A valid small injection scene (the 10 × 10 mm scene of tests/coupled.rs).
const INJ: &str = r#"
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

[initial]
pore_pressure = 15e6
gas_fraction = 0.0
rock_temperature = 343.15

[fluid]
mu_liquid = 4.06e-4

[time]
flow_scheme = "explicit"

[run]
dt = 1e-8
"#;

/// Parse `INJ` with `from` replaced by `to`; it must fail. Returns the message.
fn bad_inj(from: &str, to: &str) -> String {
    assert!(INJ.contains(from), "test bug: {from:?} not in the scene");
    match parse(&INJ.replacen(from, to, 1)) {
        Ok(_) => panic!("scene with {to:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn injection_scene_is_valid() {
    let s = parse(INJ).unwrap();
    assert!(s.injection.is_some());
}

#[test]
fn injection_pressure_below_pore_pressure() {
    let m = bad_inj("pressure = 90e6", "pressure = 10e6");
    assert_names(
        &m,
        &["injection.pressure = 10000000", "initial.pore_pressure"],
    );
}

#[test]
fn negative_viscosity() {
    let m = bad_inj("mu_liquid = 4.06e-4", "mu_liquid = -4.06e-4");
    assert_names(&m, &["fluid.mu_liquid = -0.000406", "viscosity"]);
}

#[test]
fn temperature_below_absolute_zero() {
    let m = bad_inj("rock_temperature = 343.15", "rock_temperature = -20.0");
    assert_names(&m, &["initial.rock_temperature = -20", "K"]);
    let m = bad_inj(
        "rock_temperature = 343.15",
        "rock_temperature = 343.15\nfluid_temperature = -1.0",
    );
    assert_names(&m, &["initial.fluid_temperature = -1"]);
}

#[test]
fn gas_fraction_above_one() {
    let m = bad_inj("gas_fraction = 0.0", "gas_fraction = 1.5");
    assert_names(&m, &["initial.gas_fraction = 1.5", "[0, 1]"]);
    // Written as a percentage: the message suggests the fraction.
    let m = bad_inj("gas_fraction = 0.0", "gas_fraction = 40.0");
    assert_names(&m, &["initial.gas_fraction = 40", "0.4"]);
}

#[test]
fn thermal_expansion_without_heat() {
    let m = bad_inj(
        "[time]",
        "[physics]\nheat = false\nthermal_expansion = true\n[time]",
    );
    assert_names(&m, &["physics.thermal_expansion = true", "physics.heat"]);
}

#[test]
fn injection_with_a_free_wall() {
    let m = bad_inj("p2 = 20e6", "p2 = 20e6\nleft = \"free\"");
    assert_names(&m, &["walls.left = \"free\"", "four walls"]);
}

#[test]
fn zero_step_limit() {
    let m = bad_inj("dt = 1e-8", "dt = 1e-8\nsteps = 0");
    assert_names(&m, &["run.steps = 0"]);
}

#[test]
fn aperture_law_h0_below_h_inf() {
    let m = bad_inj("[time]", "[network]\nh_inf = 1e-6\nh0 = 1e-7\n[time]");
    assert_names(&m, &["network.h0 = 0.0000001"]);
}

#[test]
fn negative_injection_ramp() {
    let m = bad_inj(
        "temperature = 277.15",
        "temperature = 277.15\nramp_time = -1e-4",
    );
    assert_names(&m, &["injection.ramp_time = -0.0001", "s, >= 0"]);
}

#[test]
fn volume_relaxation_below_one_step() {
    let m = bad_inj("[time]", "[network]\nvolume_relaxation_steps = 0.5\n[time]");
    assert_names(&m, &["network.volume_relaxation_steps = 0.5", ">= 1"]);
}

#[test]
fn contact_appear_written_as_percent() {
    // A fraction of d_min, not a percentage: 5 (five diameters) is refused.
    let m = bad_inj("[time]", "[network]\ncontact_appear = 5\n[time]");
    assert_names(&m, &["network.contact_appear = 5", "[0, 0.1]"]);
}

#[test]
fn servo_speed_zero() {
    let m = bad("p2 = 20e6", "p2 = 20e6\nservo_max_speed = 0");
    assert_names(&m, &["walls.servo_max_speed = 0", "m/s"]);
}

/// The prepared (not yet confined) simulation of a 10 × 10 mm scene whose `[walls]` section
/// ends with `extra`.
fn prepared_with_walls(extra: &str) -> hf::Simulation {
    let text = format!(
        "[specimen]\nwidth = 0.010\nheight = 0.010\nseed = 1\n[walls]\np1 = 20e6\np2 = 20e6{extra}\n"
    );
    let s = Scene::from_toml(&text, "walls.toml", std::path::Path::new(".")).unwrap();
    hf::Simulation::from_scene(&s).unwrap()
}

/// The scene's servo speed limit reaches the DEM world (default: dem's 2 m/s).
#[test]
fn servo_speed_reaches_the_world() {
    for (extra, want) in [("", 2.0), ("\nservo_max_speed = 25.0", 25.0)] {
        let sim = prepared_with_walls(extra);
        assert_eq!(sim.world().servo_params().max_speed, want);
    }
}

/// Bottom-wall adhesion on a removed (free) bottom wall, and an unknown adhesion word.
#[test]
fn bottom_adhesion_on_a_free_bottom() {
    let m = bad(
        "p2 = 20e6",
        "p2 = 20e6\nbottom = \"free\"\nbottom_adhesion = \"bonded\"",
    );
    assert_names(&m, &["walls.bottom_adhesion = bonded", "free"]);
    let m = bad("p2 = 20e6", "p2 = 20e6\nbottom_adhesion = \"glued\"");
    assert_names(&m, &["bottom_adhesion", "glued"]);
}

/// The scene's bottom adhesion reaches the DEM world: every grain seated on the bottom wall at
/// bonding is bonded to it (and none without the key).
#[test]
fn bottom_adhesion_reaches_the_world() {
    for (extra, want) in [
        ("", dem::WallAdhesion::None),
        ("\nbottom_adhesion = \"bonded\"", dem::WallAdhesion::Bonded),
        ("\nbottom_adhesion = \"roller\"", dem::WallAdhesion::Roller),
    ] {
        let sim = prepared_with_walls(extra);
        let w = sim.world();
        let bottom = w.wall(dem::WallSide::Bottom).unwrap();
        assert_eq!(bottom.adhesion(), want);
        let seated = (0..w.len()).filter(|&i| bottom.u0(i) > 0.0).count();
        assert!(seated >= 5, "{seated} grains seated on the bottom wall");
        let n = w.wall_bonds().len();
        if want == dem::WallAdhesion::None {
            assert_eq!(n, 0);
        } else {
            assert_eq!(n, seated);
        }
    }
}

#[test]
fn permeability_test_with_equal_pressures() {
    let m = bad(
        "p2 = 20e6",
        "p2 = 20e6\n[permeability]\np_top = 1e6\np_bottom = 1e6",
    );
    assert_names(&m, &["permeability.p_top = 1000000"]);
}

/// Sub-cycling off and a mechanical step above the explicit flow limit: refused before the run
/// (by `porefrac check` and `porefrac run`) naming `time.subcycle` and `run.dt`, rather than by
/// the flow step after the confinement with a message that names no scene key.
#[test]
fn explicit_step_above_limit_without_subcycling() {
    let text = INJ.replacen(
        "flow_scheme = \"explicit\"",
        "flow_scheme = \"explicit\"\nsubcycle = false",
        1,
    );
    let scene = parse(&text).unwrap();
    let e = hf::check::check(&scene, None, false)
        .unwrap_err()
        .to_string();
    assert_names(
        &e,
        &[
            "time.subcycle = false",
            "run.dt = 1e-8",
            "explicit flow limit",
        ],
    );
    // With sub-cycling on, the same scene checks fine and reports the sub-steps it will take.
    let r = hf::check::check(&parse(INJ).unwrap(), None, false).unwrap();
    let fl = r.flow.expect("injection scene has a flow limit");
    assert!(fl.explicit_substep_s < 1e-8, "{fl:?}");
    assert_eq!(
        fl.substeps_per_step,
        (1e-8 / fl.explicit_substep_s).ceil() as u64
    );
}

#[test]
fn injection_with_a_loading_test() {
    let m = bad_inj(
        "[time]",
        "[loading]\nkind = \"uniaxial\"\nstrain_rate = 1.0\n[time]",
    );
    // Whichever rule fires first (walls must be "moving" for [loading], or [injection] refuses
    // [loading]), the message names the conflicting section or field.
    assert!(
        m.contains("injection") || m.contains("walls.") || m.contains("loading"),
        "{m}"
    );
}

/// With `walls.total_stress` the grains carry `p − pore pressure`: a pore pressure at or above
/// a servo wall's total confinement is refused, naming the pore pressure and the wall.
#[test]
fn pore_pressure_above_total_confinement() {
    let inj = "[injection]\npressure = 90e6\n[initial]\npore_pressure = 25e6\n";
    let m = bad(
        "p2 = 20e6\n",
        &format!("p2 = 20e6\ntotal_stress = true\n{inj}"),
    );
    assert_names(
        &m,
        &[
            "initial.pore_pressure",
            "25000000",
            "walls.p1",
            "total_stress",
        ],
    );
    // Without total_stress the same scene is valid (the grains carry p whatever the fluid).
    let text = GOOD.replacen("p2 = 20e6\n", &format!("p2 = 20e6\n{inj}"), 1);
    parse(&text).unwrap();
}

/// An unknown breakthrough criterion names the key and the word; both known words parse.
#[test]
fn unknown_breakthrough_criterion() {
    let m = bad_inj("dt = 1e-8", "dt = 1e-8\nbreakthrough = \"fluid\"");
    assert_names(&m, &["breakthrough", "fluid"]);
    for (word, want) in [
        ("bonds", hf::fracture::Criterion::Bonds),
        ("hydraulic", hf::fracture::Criterion::Hydraulic),
    ] {
        let s = parse(&INJ.replace(
            "dt = 1e-8",
            &format!("dt = 1e-8\nbreakthrough = \"{word}\""),
        ));
        assert_eq!(s.unwrap().run.breakthrough, want);
    }
}

#[test]
fn zero_flow_every() {
    let m = bad_inj(
        "flow_scheme = \"explicit\"",
        "flow_scheme = \"explicit\"\nflow_every = 0",
    );
    assert_names(
        &m,
        &["time.flow_every = 0", "mechanical steps per flow step"],
    );
    let m = bad_inj(
        "flow_scheme = \"explicit\"",
        "flow_scheme = \"explicit\"\nflow_every = -2",
    );
    assert_names(&m, &["flow_every"]);
}
