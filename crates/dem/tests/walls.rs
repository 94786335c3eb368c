//! Rigid frictionless walls: normal-only contacts with Kn = Ec·2R, contact lines, prescribed
//! velocity and servo control to a target stress.

use dem::{ContactPartner, Material, Particles, Wall, WallAdhesion, WallControl, WallSide, World};

const R: f64 = 0.5e-3;

fn grain_between_platens(damping: f64) -> World {
    let m = Material {
        damping,
        ..Material::table1()
    };
    let p = Particles::new(vec![0.0], vec![R], vec![R], &m).unwrap();
    let walls = vec![
        Wall::new(WallSide::Bottom, 0.0, WallControl::Fixed),
        Wall::new(WallSide::Top, 2.0 * R + 1e-6, WallControl::Fixed),
    ];
    World::new(p, m, walls).unwrap()
}

/// A servo wall reaches its stress: one grain squeezed between a fixed bottom and a servo top
/// platen at 10 MPa. Stress = F/(L·t) with L = the grain's extent 2R (no side walls) and
/// t = 2R_max, so F = 10 N; each wall contact then overlaps F/(Ec·2R). The damped system
/// settles geometrically; after 20 000 steps the residual is below 1e-6 relative (asserted).
#[test]
fn servo_wall_reaches_its_stress() {
    let mut w = grain_between_platens(0.7);
    let target = 10e6;
    w.set_wall_control(
        WallSide::Top,
        WallControl::Servo {
            target_stress: target,
        },
    )
    .unwrap();
    w.run(20_000).unwrap();
    let s = w.wall_stress(WallSide::Top).unwrap();
    assert!((s - target).abs() < 1e-6 * target, "stress {s}");
    let f = target * (2.0 * R) * (2.0 * R);
    assert!((w.wall(WallSide::Top).unwrap().force() - f).abs() < 1e-6 * f);
    // The fixed bottom wall carries the same force (equilibrium).
    let fb = w.wall(WallSide::Bottom).unwrap().force();
    assert!((fb - f).abs() < 1e-6 * f, "bottom {fb}");
    // Overlap F / (Ec·2R) at both walls.
    let u = f / Material::table1().wall_stiffness(R);
    let y = w.particles().y()[0];
    assert!((y - (R - u)).abs() < 1e-6 * u, "grain centre {y}");
    let top = w.wall(WallSide::Top).unwrap().position();
    assert!((top - (y + R - u)).abs() < 1e-6 * u);
    // Contacts: two wall contacts, normal-only, chord = where the wall cuts the disc.
    let c = w.contacts();
    assert_eq!(c.len(), 2);
    for c in &c {
        assert!(matches!(c.b, ContactPartner::Wall(_)));
        assert_eq!(c.shear_force, 0.0);
        assert!((c.normal_force - f).abs() < 1e-5 * f);
        let half = (R * R - (R - c.overlap).powi(2)).sqrt();
        assert!((c.chord_length() - 2.0 * half).abs() < 1e-12);
    }
}

/// A wall moved at a prescribed velocity travels exactly v·t, and its force follows the
/// grain's overlap: Kn_wall = Ec·2R (checked to 1e-9 relative after one step).
#[test]
fn prescribed_velocity_wall_and_wall_stiffness() {
    let mut w = grain_between_platens(0.0);
    let v = 0.01;
    w.set_wall_control(WallSide::Top, WallControl::Velocity(v))
        .unwrap();
    let top0 = w.wall(WallSide::Top).unwrap().position();
    let dt = w.time_step();
    w.run(1000).unwrap();
    let top = w.wall(WallSide::Top).unwrap().position();
    assert!(
        (top - (top0 - 1000.0 * v * dt)).abs() < 1e-15,
        "moved {}",
        top0 - top
    );
    // Fix the wall, put the grain at a known overlap u and read the force after one step.
    w.set_wall_control(WallSide::Top, WallControl::Fixed)
        .unwrap();
    let u = 2e-6;
    w.particles_mut().set_position(0, 0.0, top - R + u);
    w.particles_mut().zero_velocities();
    w.step().unwrap();
    let f = w.wall(WallSide::Top).unwrap().force();
    let want = 3.36e9 * 2.0 * R * u;
    assert!((f - want).abs() < 1e-9 * want, "{f} vs {want}");
}

/// Walls are validated: a left wall right of the right wall is refused with both positions.
#[test]
fn inconsistent_walls_are_refused() {
    let m = Material::table1();
    let p = Particles::new(vec![0.0], vec![0.0], vec![R], &m).unwrap();
    let walls = vec![
        Wall::new(WallSide::Left, 1.0, WallControl::Fixed),
        Wall::new(WallSide::Right, 0.0, WallControl::Fixed),
    ];
    let e = World::new(p, m, walls).unwrap_err().to_string();
    assert!(e.contains("left wall at 1 m"), "{e}");
}

/// A servo wall holds a total stress: with an external (fluid) load of 6 N pushing it out, the
/// top platen at 10 MPa settles where the grain carries only the rest, 10 N − 6 N = 4 N
/// (Terzaghi's effective stress), and `wall_stress` reports the total. Same damped system and
/// tolerance as `servo_wall_reaches_its_stress`. A non-finite load is refused by name.
#[test]
fn servo_wall_holds_grains_plus_external_load() {
    let mut w = grain_between_platens(0.7);
    let target = 10e6;
    w.set_wall_control(
        WallSide::Top,
        WallControl::Servo {
            target_stress: target,
        },
    )
    .unwrap();
    let f_total = target * (2.0 * R) * (2.0 * R);
    let f_ext = 0.6 * f_total;
    w.set_wall_external_force(WallSide::Top, f_ext).unwrap();
    w.run(20_000).unwrap();
    let grain = w.wall(WallSide::Top).unwrap().force();
    assert!(
        (grain - (f_total - f_ext)).abs() < 1e-6 * f_total,
        "grain force {grain} N"
    );
    let s = w.wall_stress(WallSide::Top).unwrap();
    assert!((s - target).abs() < 1e-6 * target, "total stress {s}");
    let e = w
        .set_wall_external_force(WallSide::Top, f64::NAN)
        .unwrap_err()
        .to_string();
    assert!(e.contains("walls.top.external_force"), "{e}");
    assert!(w.set_wall_external_force(WallSide::Left, 1.0).is_err());
}

/// One grain seated on a fixed bottom wall (overlap 2 µm at bonding, no other wall), pulled
/// up by an external force `f` for `steps` steps with heavy damping, with the given adhesion.
fn pulled_off_the_bottom(adhesion: WallAdhesion, f: f64, steps: u64) -> World {
    let m = Material {
        damping: 0.7,
        ..Material::table1()
    };
    let p = Particles::new(vec![0.0], vec![R - 2e-6], vec![R], &m).unwrap();
    let walls = vec![Wall::new(WallSide::Bottom, 0.0, WallControl::Fixed)];
    let mut w = World::new(p, m, walls).unwrap();
    w.bond_overlapping();
    assert!((w.wall(WallSide::Bottom).unwrap().u0(0) - 2e-6).abs() < 1e-15);
    let n = w.set_wall_adhesion(WallSide::Bottom, adhesion).unwrap();
    assert_eq!(n, usize::from(adhesion != WallAdhesion::None));
    w.set_external_loads(&[0.0], &[f], &[0.0]).unwrap();
    w.run(steps).unwrap();
    w
}

/// A bonded wall holds a grain in tension up to `T·R²` (Eq. 6 with the wall's radius infinite)
/// and lets go above it, recording when; a roller wall holds ten times that; a push-only wall
/// (the spec's default) lets the grain go under any pull. Below the limit the damped grain
/// settles where the bond's stretch is `f/Kn`, `Kn = Ec·2R` (to 1e-6 relative, like the servo
/// tests' settling); the contact list then shows the bond with a tensile (negative) force.
#[test]
fn wall_bonds_hold_in_tension_up_to_their_strength() {
    let m = Material::table1();
    let limit = m.tensile_strength * R * R;
    let kn = m.wall_stiffness(R);
    let y_rest = R - 2e-6;

    let w = pulled_off_the_bottom(WallAdhesion::Bonded, 0.5 * limit, 20_000);
    let stretch = w.particles().y()[0] - y_rest;
    let want = 0.5 * limit / kn;
    assert!((stretch - want).abs() < 1e-6 * want, "{stretch} vs {want}");
    assert_eq!(w.broken_wall_bond_count(), 0);
    let b = w.wall_bonds();
    assert_eq!(b.len(), 1);
    assert!(!b[0].broken && b[0].grain == 0 && b[0].side == WallSide::Bottom);
    let c = w.contacts();
    // 0.5·T·R²/Kn is well below the 2 µm seat, so the disc still cuts the wall.
    assert!(want < 2e-6);
    assert_eq!(c.len(), 1);
    assert!(c[0].bonded && !c[0].broken);
    assert!((c[0].normal_force + 0.5 * limit).abs() < 1e-5 * limit);
    // The fixed wall feels the pull: its grain force is tensile.
    assert!(w.wall(WallSide::Bottom).unwrap().force() < 0.0);

    let w = pulled_off_the_bottom(WallAdhesion::Bonded, 1.5 * limit, 20_000);
    assert_eq!(w.broken_wall_bond_count(), 1);
    let b = w.wall_bonds();
    assert!(b[0].broken);
    let t = b[0].break_time.unwrap();
    assert!(t > 0.0 && t < w.time(), "break time {t}");
    assert!(w.particles().y()[0] > R, "the grain left the wall");
    assert_eq!(w.wall(WallSide::Bottom).unwrap().force(), 0.0);

    let w = pulled_off_the_bottom(WallAdhesion::Roller, 10.0 * limit, 20_000);
    let stretch = w.particles().y()[0] - y_rest;
    let want = 10.0 * limit / kn;
    assert!((stretch - want).abs() < 1e-6 * want, "{stretch} vs {want}");
    assert_eq!(w.broken_wall_bond_count(), 0);
    // Pulled past the seat, the disc no longer cuts the wall: no contact line, bond intact.
    assert!(want > 2e-6);
    assert!(w.contacts().is_empty());
    assert!(!w.wall_bonds()[0].broken);

    let w = pulled_off_the_bottom(WallAdhesion::None, 0.01 * limit, 20_000);
    assert!(
        w.particles().y()[0] > R,
        "a push-only wall lets the grain go"
    );
    assert!(w.wall_bonds().is_empty());
}

/// Bonding a missing wall is refused by name; `None` removes the bonds.
#[test]
fn wall_adhesion_errors_and_removal() {
    let mut w = pulled_off_the_bottom(WallAdhesion::Bonded, 0.0, 10);
    let e = w
        .set_wall_adhesion(WallSide::Top, WallAdhesion::Bonded)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no top wall"), "{e}");
    assert_eq!(w.wall_bonds().len(), 1);
    assert_eq!(
        w.set_wall_adhesion(WallSide::Bottom, WallAdhesion::None)
            .unwrap(),
        0
    );
    assert!(w.wall_bonds().is_empty());
    assert_eq!(
        w.wall(WallSide::Bottom).unwrap().adhesion(),
        WallAdhesion::None
    );
}
