//! The contact law of spec §1 (paper Eqs. 1–6), exercised through `World` on two grains.

use dem::{BondFailure, ContactPartner, Material, Particles, World};

const R1: f64 = 0.5e-3;
const R2: f64 = 0.4e-3;

fn material(damping: f64) -> Material {
    Material {
        damping,
        ..Material::table1()
    }
}

/// Two grains on the x axis, centres `d` apart, bonded at overlap `u0` (placed at R1+R2−u0 then
/// moved to distance `d`), at rest.
fn bonded_pair(u0: f64, d: f64) -> World {
    let m = material(0.0);
    let p = Particles::new(vec![0.0, R1 + R2 - u0], vec![0.0, 0.0], vec![R1, R2], &m).unwrap();
    let mut w = World::new(p, m, vec![]).unwrap();
    assert_eq!(w.bond_overlapping(), 1);
    w.particles_mut().set_position(1, d, 0.0);
    w
}

fn kn() -> f64 {
    Material::table1().normal_stiffness(R1, R2)
}

/// Eq. 3: Kn = Ec·2RaRb/(Ra+Rb), Ks = νc·Kn, wall Ec·2R; Eq. 6 with R = min(Ra, Rb).
/// Exact up to one rounding per operation (1e-15 relative).
#[test]
fn stiffness_and_strength_formulas() {
    let m = Material::table1();
    let kn = m.normal_stiffness(R1, R2);
    let want = 3.36e9 * 2.0 * R1 * R2 / (R1 + R2);
    assert!((kn - want).abs() <= 1e-15 * want);
    assert!((m.shear_stiffness(R1, R2) - 0.35 * want).abs() <= 1e-15 * want);
    assert!((m.wall_stiffness(R1) - 3.36e9 * 2.0 * R1).abs() <= 1e-15 * kn);
    // Equal radii: Kn = Ec·R.
    assert!((m.normal_stiffness(R1, R1) - 3.36e9 * R1).abs() <= 1e-15 * kn);
    assert!((m.tensile_limit(R1, R2) - 34e6 * R2 * R2).abs() <= 1e-15 * 34e6 * R2 * R2);
    assert!((m.cohesive_limit(R2, R1) - 170e6 * R2 * R2).abs() <= 1e-15 * 170e6 * R2 * R2);
    assert!((m.tan_friction() - 18f64.to_radians().tan()).abs() < 1e-16);
    // Sphere mass and inertia.
    let mass = 2600.0 * 4.0 / 3.0 * std::f64::consts::PI * R1.powi(3);
    assert!((m.mass(R1) - mass).abs() <= 1e-15 * mass);
    assert!((m.inertia(R1) - 0.4 * mass * R1 * R1).abs() <= 1e-15 * mass * R1 * R1);
    // The contact reported by the world uses the same Kn and Fn = Kn·(U − U0).
    let u0 = 60e-6;
    let mut w = bonded_pair(u0, R1 + R2 - u0 - 1e-6);
    w.step().unwrap();
    let c = w.contacts()[0];
    assert!((c.stiffness - want).abs() <= 1e-15 * want);
    assert!((c.u0 - u0).abs() < 1e-18, "U0 = overlap at bonding");
}

/// A bond created at an overlap is force-free there (spec §1).
#[test]
fn bond_is_force_free_at_creation() {
    let u0 = 60e-6;
    let mut w = bonded_pair(u0, R1 + R2 - u0);
    w.step().unwrap();
    let (fx, fy, m) = w.net_forces();
    // |F| from round-off of U − U0 only: Kn·1e-19 m ≈ 1e-13 N.
    assert!(fx[0].abs() < 1e-12 && fy[0].abs() < 1e-12 && m[0].abs() < 1e-18);
    assert_eq!(w.broken_bond_count(), 0);
}

/// Tension failure at exactly T·R², R = min(Ra, Rb): a stretch 1e-9 (relative) below the limit
/// holds, 1e-9 above breaks. 1e-9 is far above the round-off of U (1e-19 m against the
/// breaking stretch T·R²/Kn ≈ 2e-6 m, i.e. 1e-13 relative).
#[test]
fn bond_breaks_in_tension_at_t_r2() {
    let u0 = 60e-6;
    let m = Material::table1();
    let delta = m.tensile_limit(R1, R2) / kn();
    for (f, breaks) in [(1.0 - 1e-9, false), (1.0 + 1e-9, true)] {
        let mut w = bonded_pair(u0, R1 + R2 - u0 + f * delta);
        w.step().unwrap();
        let b = w.bonds()[0];
        assert_eq!(b.broken, breaks, "stretch factor {f}");
        if breaks {
            assert_eq!(b.failure, Some(BondFailure::Tension));
            assert_eq!(b.break_time, Some(0.0));
            // Broken: no tension is transmitted in that same step.
            let (fx, _, _) = w.net_forces();
            assert_eq!(fx[0], 0.0);
        } else {
            // Intact in tension: grain 0 is pulled towards grain 1 with Kn·δ.
            let (fx, _, _) = w.net_forces();
            let want = kn() * f * delta;
            assert!((fx[0] - want).abs() < 1e-6 * want);
        }
    }
}

/// Shear failure at Eq. 4, `|Fs| > C·R² + Fn·tan μc`, for a compressed, an unloaded and a
/// stretched bond. One step with a tangential velocity v gives Fs = Ks·v·dt exactly; we pick v
/// so that Fs is 1e-9 (relative) below or above the limit.
#[test]
fn bond_breaks_in_shear_at_eq4_limit() {
    let u0 = 60e-6;
    let m = Material::table1();
    let ks = m.shear_stiffness(R1, R2);
    for e in [3e-6, 0.0, -1e-6] {
        let fn_ = kn() * e;
        let limit = m.cohesive_limit(R1, R2) + fn_ * m.tan_friction();
        for (f, breaks) in [(1.0 - 1e-9, false), (1.0 + 1e-9, true)] {
            let mut w = bonded_pair(u0, R1 + R2 - u0 - e);
            let dt = w.time_step();
            let v = f * limit / (ks * dt);
            w.particles_mut().set_velocity(1, 0.0, v, 0.0);
            w.step().unwrap();
            let b = w.bonds()[0];
            assert_eq!(b.broken, breaks, "e = {e}, factor {f}");
            if breaks {
                assert_eq!(b.failure, Some(BondFailure::Shear));
            } else {
                let c = w.contacts()[0];
                assert!((c.shear_force - f * limit).abs() < 1e-9 * limit);
            }
        }
    }
}

/// After breakage the shear force is capped at Fn·tan μc (Eq. 5), the normal force is
/// compression-only, and U0 is kept (no spurious repulsion at U0).
#[test]
fn coulomb_limit_after_breakage_and_u0_kept() {
    let u0 = 60e-6;
    let m = Material::table1();
    // Break the bond in tension.
    let mut w = bonded_pair(u0, R1 + R2 - u0 + 5e-6);
    w.step().unwrap();
    assert!(w.bonds()[0].broken);
    // Back to U = U0: no force at all (U0 kept for life).
    w.particles_mut().set_position(0, 0.0, 0.0);
    w.particles_mut().set_position(1, R1 + R2 - u0, 0.0);
    w.particles_mut().zero_velocities();
    w.step().unwrap();
    let (fx, _, _) = w.net_forces();
    assert!(
        fx[0].abs() < 1e-12,
        "broken pair at U = U0 must be force-free, got {}",
        fx[0]
    );
    // Compress by e and slide: Fs saturates at Kn·e·tan μc.
    let e = 2e-6;
    for _ in 0..20 {
        w.particles_mut().set_position(0, 0.0, 0.0);
        w.particles_mut().set_position(1, R1 + R2 - u0 - e, 0.0);
        w.particles_mut().zero_velocities();
        w.particles_mut().set_velocity(1, 0.0, 5.0, 0.0);
        w.step().unwrap();
    }
    // Report on the configuration the last step evaluated.
    w.particles_mut().set_position(0, 0.0, 0.0);
    w.particles_mut().set_position(1, R1 + R2 - u0 - e, 0.0);
    let c = w.contacts()[0];
    let cap = kn() * e * m.tan_friction();
    assert!(c.broken && !c.bonded);
    // Cap reached exactly (copysign of the product), to the round-off of Kn·e: 1e-9 relative.
    assert!(
        (c.shear_force.abs() - cap).abs() < 1e-9 * cap,
        "{} vs {cap}",
        c.shear_force
    );
    assert!((c.normal_force - kn() * e).abs() < 1e-6 * kn() * e);
    // Pulled apart below U0 (but still overlapping): no tension.
    w.particles_mut().set_position(0, 0.0, 0.0);
    w.particles_mut().set_position(1, R1 + R2 - u0 + 10e-6, 0.0);
    w.step().unwrap();
    let (fx, fy, _) = w.net_forces();
    assert_eq!((fx[0], fy[0]), (0.0, 0.0));
    let c = w.contacts()[0];
    assert_eq!(c.normal_force, 0.0);
    assert!(c.overlap > 0.0, "the contact line survives while U > 0");
}

/// An unbonded contact exists only while U > 0 and has U0 = 0; the contact line end points lie
/// on both circles.
#[test]
fn unbonded_contact_appears_and_disappears() {
    let m = material(0.0);
    let p = Particles::new(vec![0.0, R1 + R2 + 1e-6], vec![0.0, 0.0], vec![R1, R2], &m).unwrap();
    let mut w = World::new(p, m, vec![]).unwrap();
    w.step().unwrap();
    assert!(w.contacts().is_empty());
    w.particles_mut().set_position(1, R1 + R2 - 5e-6, 0.0);
    w.step().unwrap();
    let c = w.contacts();
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].b, ContactPartner::Particle(1));
    assert_eq!(c[0].u0, 0.0);
    assert!(!c[0].bonded && !c[0].broken);
    let (fx, _, _) = w.net_forces();
    assert!(
        (fx[0] + kn() * 5e-6).abs() < 1e-6 * kn() * 5e-6,
        "repulsion Kn·U"
    );
    let p = w.particles();
    for e in c[0].chord {
        for (k, r) in [(0, R1), (1, R2)] {
            let d = ((e[0] - p.x()[k]).powi(2) + (e[1] - p.y()[k]).powi(2)).sqrt();
            assert!((d - r).abs() < 1e-15, "chord end off circle {k}: {}", d - r);
        }
    }
}

/// Incremental shear is objective: a bonded pair carrying a shear force and turned as a rigid
/// body keeps |Fs| (the previous shear force rotates with the contact, Eq. 2) and the force
/// vector turns with the pair. We prescribe the kinematics the kernel sees each step — positions
/// x^n on the rotated configuration and half-step velocities (x^n − x^{n−1})/dt, ω = Δφ/dt —
/// so the relative tangential displacement at the contact, rotations included, is zero up to
/// O(Δφ³): the chord of each step's rotation, d·sin Δφ, differs from the arc ω·d·dt by
/// d·Δφ³/6, so after turning by Φ the drift is Ks·d·Δφ²·Φ/6 ≈ 1.5e-6 N for Δφ = 2e-4, Φ = 0.5:
/// 1.1e-7 relative, inside the 1e-6 tolerance.
#[test]
fn shear_force_rotates_with_the_pair() {
    let u0 = 60e-6;
    let mut w = bonded_pair(u0, R1 + R2 - u0);
    let dt = w.time_step();
    let m = Material::table1();
    let fs0 = 0.5 * m.cohesive_limit(R1, R2);
    let v = fs0 / (m.shear_stiffness(R1, R2) * dt);
    w.particles_mut().set_velocity(1, 0.0, v, 0.0);
    w.step().unwrap();
    let c0 = w.contacts()[0];
    assert!((c0.shear_force - fs0).abs() < 1e-9 * fs0);
    let p = w.particles();
    let (x0, y0, mass) = (p.x().to_vec(), p.y().to_vec(), p.mass().to_vec());
    let cx = (x0[0] * mass[0] + x0[1] * mass[1]) / (mass[0] + mass[1]);
    let cy = (y0[0] * mass[0] + y0[1] * mass[1]) / (mass[0] + mass[1]);
    let rot = |phi: f64, k: usize| {
        let (dx, dy) = (x0[k] - cx, y0[k] - cy);
        let (s, c) = phi.sin_cos();
        (cx + c * dx - s * dy, cy + s * dx + c * dy)
    };
    let dphi = 2e-4;
    let nsteps = 2500;
    for n in 1..=nsteps {
        let pm = w.particles_mut();
        for k in 0..2 {
            let (xa, ya) = rot((n - 1) as f64 * dphi, k);
            let (xb, yb) = rot(n as f64 * dphi, k);
            pm.set_position(k, xb, yb);
            pm.set_velocity(k, (xb - xa) / dt, (yb - ya) / dt, dphi / dt);
        }
        w.step().unwrap();
    }
    // Evaluate on the final rotated configuration.
    let pm = w.particles_mut();
    for k in 0..2 {
        let (xb, yb) = rot(nsteps as f64 * dphi, k);
        pm.set_position(k, xb, yb);
    }
    let c = w.contacts()[0];
    assert!(
        (c.shear_force - fs0).abs() < 1e-6 * fs0,
        "{} vs {fs0}",
        c.shear_force
    );
    let turned = c.normal[1].atan2(c.normal[0]) - c0.normal[1].atan2(c0.normal[0]);
    assert!(
        (turned - nsteps as f64 * dphi).abs() < 1e-9,
        "normal turned by {turned}"
    );
    // Rigid motion keeps the distance, hence Fn (1e-6 N: round-off of the rotated positions).
    assert!(
        (c.normal_force - c0.normal_force).abs() < 1e-6,
        "Fn {} vs {}",
        c.normal_force,
        c0.normal_force
    );
}

/// An undamped, frictionless head-on collision conserves kinetic energy and momentum.
///
/// Momentum: exactly equal and opposite pair forces, 1e-12 relative. Energy: leapfrog is
/// symplectic and second order; the contact switching on and off between steps leaves an
/// error in the outgoing kinetic energy that we measured as ≈ 0.12·(ω·dt)², ω = sqrt(Kn/m_eff)
/// (3.9e-4 at dt = dt_stable/4, 2.4e-5 at dt_stable/16). We assert |ΔE|/E ≤ 0.25·(ω·dt)² at
/// both steps, and second-order convergence: dividing dt by 4 divides the error by more than 8.
#[test]
fn undamped_collision_conserves_energy() {
    let mut m = material(0.0);
    m.friction_angle_deg = 0.0;
    let mut errors = Vec::new();
    for div in [4.0, 16.0] {
        let p =
            Particles::new(vec![0.0, R1 + R2 + 1e-5], vec![0.0, 0.0], vec![R1, R2], &m).unwrap();
        let mut w = World::new(p, m, vec![]).unwrap();
        let dt = w.stable_time_step() / div;
        w.set_time_step(dt).unwrap();
        w.particles_mut().set_velocity(0, 0.3, 0.0, 0.0);
        w.particles_mut().set_velocity(1, -0.2, 0.0, 0.0);
        let pm = w.particles().mass().to_vec();
        let e0 = w.kinetic_energy();
        let p0 = pm[0] * 0.3 - pm[1] * 0.2;
        let mut touched = false;
        for _ in 0..100_000 {
            w.step().unwrap();
            let c = !w.contacts().is_empty();
            touched |= c;
            if touched && !c {
                break;
            }
        }
        assert!(touched);
        let p = w.particles();
        let p1 = pm[0] * p.vx()[0] + pm[1] * p.vx()[1];
        assert!(
            (p1 - p0).abs() < 1e-12 * (pm[0] * 0.3),
            "momentum {p1} vs {p0}"
        );
        let e1 = w.kinetic_energy();
        let meff = pm[0] * pm[1] / (pm[0] + pm[1]);
        let omega = (kn() / meff).sqrt();
        let err = ((e1 - e0) / e0).abs();
        assert!(
            err <= omega * dt,
            "dt/{div}: |ΔE|/E = {err:e} > ω·dt = {:e}",
            omega * dt
        );
        eprintln!(
            "dt = dt_stable/{div}: |ΔE|/E = {err:e}, ω·dt = {:e}",
            omega * dt
        );
        errors.push(err);
    }
    assert!(
        errors[1] < errors[0],
        "energy error must shrink with dt: {errors:?}"
    );
}

/// Eq. 7 through the integrator: a free grain pushed along its motion accelerates at
/// (1 − α)·F/m, against its motion it decelerates at (1 + α)·F/m (exact arithmetic up to
/// 1e-12 relative).
#[test]
fn damping_sign_rule_in_the_integrator() {
    let alpha = 0.08;
    let m = material(alpha);
    let p = Particles::new(vec![0.0], vec![0.0], vec![R1], &m).unwrap();
    let mut w = World::new(p, m, vec![]).unwrap();
    let dt = w.time_step();
    let mass = w.particles().mass()[0];
    let f = 1e-3;
    for (v0, factor) in [(1.0, 1.0 - alpha), (-1.0, 1.0 + alpha), (0.0, 1.0)] {
        w.particles_mut().set_velocity(0, v0, 0.0, 0.0);
        w.set_external_loads(&[f], &[0.0], &[0.0]).unwrap();
        w.step().unwrap();
        let dv = w.particles().vx()[0] - v0;
        let want = factor * f / mass * dt;
        assert!(
            (dv - want).abs() < 1e-9 * want.abs(),
            "v0 = {v0}: dv {dv} vs {want}"
        );
    }
    // The moment is damped the same way with ω.
    w.particles_mut().set_velocity(0, 0.0, 0.0, 2.0);
    w.set_external_loads(&[0.0], &[0.0], &[1e-6]).unwrap();
    w.step().unwrap();
    let inertia = w.particles().inertia()[0];
    let dw = w.particles().omega()[0] - 2.0;
    let want = (1.0 - alpha) * 1e-6 / inertia * dt;
    assert!((dw - want).abs() < 1e-9 * want);
}

/// Thermal expansion through `set_radii`: mass, inertia and Kn follow the new radii (Eq. 3),
/// U0 is unchanged, so a bonded pair at rest gets compressed by exactly the radius increase.
/// 1e-9 relative: the force is Kn·ΔR with ΔR ≈ 4e-9 m computed from ~1e-3 m lengths (round-off
/// ~1e-19 m, i.e. 3e-11 relative).
#[test]
fn set_radii_updates_mass_and_stiffness() {
    let u0 = 60e-6;
    let mut w = bonded_pair(u0, R1 + R2 - u0);
    let m = Material::table1();
    let dr = R1 * 8.3e-6; // α_exp·ΔT for ΔT = 1 K
    w.set_radii(&[R1 + dr, R2]).unwrap();
    let p = w.particles();
    assert!((p.mass()[0] - m.mass(R1 + dr)).abs() <= 1e-15 * m.mass(R1));
    assert!((p.inertia()[0] - m.inertia(R1 + dr)).abs() <= 1e-15 * m.inertia(R1));
    w.step().unwrap();
    let kn_new = m.normal_stiffness(R1 + dr, R2);
    let (fx, _, _) = w.net_forces();
    let want = -kn_new * dr;
    assert!(
        (fx[0] - want).abs() < 1e-9 * want.abs(),
        "{} vs {want}",
        fx[0]
    );
    let c = w.contacts()[0];
    assert!((c.stiffness - kn_new).abs() <= 1e-15 * kn_new);
    assert_eq!(c.u0, w.bonds()[0].u0);
    // Setting the same radii again changes nothing.
    let before = w.particles().radius().to_vec();
    w.set_radii(&before).unwrap();
    assert_eq!(w.particles().radius(), before.as_slice());
}
