//! Bad input gives an error naming the field and the value, never a panic.

use dem::{prepare, DemError, Material, Packing, Particles, SpecimenSpec, World};

fn spec_err(f: impl FnOnce(&mut SpecimenSpec)) -> String {
    let mut s = SpecimenSpec::reference();
    f(&mut s);
    s.validate().unwrap_err().to_string()
}

#[test]
fn zero_or_negative_diameters() {
    let e = spec_err(|s| s.d_min = 0.0);
    assert!(e.contains("specimen.d_min") && e.contains('0'), "{e}");
    let e = spec_err(|s| s.d_max = -1e-3);
    assert!(e.contains("specimen.d_max") && e.contains("-0.001"), "{e}");
}

#[test]
fn d_min_above_d_max() {
    let e = spec_err(|s| {
        s.d_min = 2e-3;
        s.d_max = 1e-3;
    });
    assert!(
        e.contains("d_min (0.002 m)") && e.contains("d_max (0.001 m)"),
        "{e}"
    );
}

#[test]
fn porosity_outside_unit_interval() {
    let e = spec_err(|s| s.porosity = 5.0);
    assert!(
        e.contains("specimen.porosity") && e.contains("did you mean 0.05?"),
        "{e}"
    );
    let e = spec_err(|s| s.porosity = 0.0);
    assert!(
        e.contains("specimen.porosity") && e.contains("(0, 1)"),
        "{e}"
    );
    let e = spec_err(|s| s.porosity = f64::NAN);
    assert!(e.contains("NaN"), "{e}");
}

#[test]
fn box_too_small_for_one_grain() {
    let e = spec_err(|s| s.width = 1e-3);
    assert!(
        e.contains("0.001 m") && e.contains("too small") && e.contains("0.0013"),
        "{e}"
    );
    // prepare() validates too.
    let mut s = SpecimenSpec::reference();
    s.height = 0.5e-3;
    assert!(matches!(
        prepare(&s, &Material::table1()),
        Err(DemError::BoxTooSmall { .. })
    ));
}

#[test]
fn bad_material() {
    type Case = (fn(&mut Material), &'static str);
    let cases: [Case; 8] = [
        (|m| m.contact_modulus = -3.36e9, "material.contact_modulus"),
        (|m| m.contact_modulus = 0.0, "material.contact_modulus"),
        (|m| m.density = 0.0, "material.density"),
        (|m| m.density = -2600.0, "material.density"),
        (|m| m.cohesion = -1.0, "material.cohesion"),
        (
            |m| m.tensile_strength = f64::INFINITY,
            "material.tensile_strength",
        ),
        (
            |m| m.friction_angle_deg = 95.0,
            "material.friction_angle_deg",
        ),
        (|m| m.damping = 1.5, "material.damping"),
    ];
    for (f, name) in cases {
        let mut m = Material::table1();
        f(&mut m);
        let e = m.validate().unwrap_err().to_string();
        assert!(e.contains(name), "{e}");
        let p = Particles::new(vec![0.0], vec![0.0], vec![1e-3], &Material::table1()).unwrap();
        assert!(World::new(p, m, vec![]).is_err());
    }
}

#[test]
fn bad_particles_and_loads() {
    let m = Material::table1();
    let e = Particles::new(vec![0.0, 1.0], vec![0.0, 1.0], vec![1e-3, 0.0], &m)
        .unwrap_err()
        .to_string();
    assert!(e.contains("radius[1]"), "{e}");
    let e = Particles::new(vec![0.0], vec![f64::NAN], vec![1e-3], &m)
        .unwrap_err()
        .to_string();
    assert!(e.contains("y[0]") && e.contains("NaN"), "{e}");
    let p = Particles::new(vec![0.0], vec![0.0], vec![1e-3], &m).unwrap();
    let mut w = World::new(p, m, vec![]).unwrap();
    let e = w
        .set_external_loads(&[0.0, 1.0], &[0.0], &[0.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("external fx") && e.contains("2 entries"), "{e}");
    let e = w.set_radii(&[-1e-3]).unwrap_err().to_string();
    assert!(e.contains("radii[0]") && e.contains("-0.001"), "{e}");
    let e = w.set_time_step(1.0).unwrap_err().to_string();
    assert!(e.contains("dt") && e.contains("critical"), "{e}");
    let e = w.add_bonds(&[(0, 3, 1e-5)]).unwrap_err().to_string();
    assert!(e.contains("bond j = 3"), "{e}");
}

#[test]
fn malformed_csv_lines_name_line_and_content() {
    let e = Packing::parse_csv("x,y,radius\n0,0,1e-3\n0.1,abc,1e-3\n").unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("line 3") && s.contains("0.1,abc,1e-3") && s.contains("\"abc\""),
        "{s}"
    );
    let s = Packing::parse_csv("0,0,1e-3\n1,2\n")
        .unwrap_err()
        .to_string();
    assert!(s.contains("line 2") && s.contains("3 fields"), "{s}");
    let s = Packing::parse_csv("0,0,-1e-3\n").unwrap_err().to_string();
    assert!(s.contains("line 1") && s.contains("radius"), "{s}");
    let s = Packing::parse_csv("0,0,1e-3\n1,0,1e-3\n# bonds\n0,5,1e-6\n")
        .unwrap_err()
        .to_string();
    assert!(s.contains("bond j = 5"), "{s}");
    let s = Packing::parse_csv("0,0,1e-3\n# bonds\n0,0,1e-6\n")
        .unwrap_err()
        .to_string();
    assert!(s.contains("line 3") && s.contains("itself"), "{s}");
    let s = Packing::parse_csv("0,0,1e-3\n# wall_seats\n0,front,1e-6\n")
        .unwrap_err()
        .to_string();
    assert!(s.contains("line 3") && s.contains("front"), "{s}");
    let s = Packing::parse_csv("0,0,inf\n").unwrap_err().to_string();
    assert!(s.contains("not finite"), "{s}");
    let s = Packing::read_csv("/nonexistent/packing.csv")
        .unwrap_err()
        .to_string();
    assert!(s.contains("/nonexistent/packing.csv"), "{s}");
}

/// Packings from other codes: plain `x y r` (spaces or tabs, no header) and `x;y;r` load.
#[test]
fn foreign_packings_load() {
    let p = Packing::parse_csv("0.001 0.002 0.0005\n0.002\t0.002\t0.0004\n").unwrap();
    assert_eq!(p.len(), 2);
    assert_eq!(p.radius, vec![0.0005, 0.0004]);
    assert!(p.bonds.is_empty() && p.bounds.is_none());
    let p = Packing::parse_csv("# from another code\nX;Y;R\n1e-3;2e-3;5e-4\n").unwrap();
    assert_eq!(p.x, vec![1e-3]);
    let w = World::from_packing(&p, Material::table1(), vec![]).unwrap();
    assert_eq!(w.len(), 1);
}
