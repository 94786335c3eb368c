//! Seeded, deterministic specimen preparation: random placement, compaction by radius growth to
//! a target porosity, bonding, and confinement by servo walls to equilibrium (spec §1).

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use crate::error::{open_fraction, positive, DemError};
use crate::material::Material;
use crate::particles::Particles;
use crate::porosity::porosity;
use crate::walls::{Wall, WallControl, WallSide};
use crate::world::World;

/// Outline of the specimen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum SpecimenShape {
    /// A `width × height` box bounded by four walls.
    Box,
    /// A disc of diameter `width` (= `height`) for the Brazilian test: prepared in the square,
    /// then only grains lying wholly inside the circle are kept; the left and right walls are
    /// removed and the bottom and top walls become fixed platens touching the disc.
    Disc,
}

/// What to prepare.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpecimenSpec {
    /// Box width \[m\] (disc diameter for [`SpecimenShape::Disc`]).
    pub width: f64,
    /// Box height \[m\].
    pub height: f64,
    /// Smallest grain diameter \[m\].
    pub d_min: f64,
    /// Largest grain diameter \[m\].
    pub d_max: f64,
    /// Target porosity (pore area / box area, overlaps counted once), in (0, 1).
    pub porosity: f64,
    /// RNG seed: the same seed gives the same packing, bit for bit.
    pub seed: u64,
    /// Box or disc.
    pub shape: SpecimenShape,
}

impl SpecimenSpec {
    /// The paper's reference specimen: 30 × 30 mm, d = 0.7–1.3 mm, 5 % porosity.
    pub fn reference() -> Self {
        Self {
            width: 0.03,
            height: 0.03,
            d_min: 0.7e-3,
            d_max: 1.3e-3,
            porosity: 0.05,
            seed: 1,
            shape: SpecimenShape::Box,
        }
    }

    /// Checks every field; errors name the field and the value.
    pub fn validate(&self) -> Result<(), DemError> {
        positive("specimen.width", self.width)?;
        positive("specimen.height", self.height)?;
        positive("specimen.d_min", self.d_min)?;
        positive("specimen.d_max", self.d_max)?;
        if self.d_min > self.d_max {
            return Err(DemError::DiameterOrder {
                d_min: self.d_min,
                d_max: self.d_max,
            });
        }
        open_fraction("specimen.porosity", self.porosity)?;
        if self.width < self.d_max || self.height < self.d_max {
            return Err(DemError::BoxTooSmall {
                width: self.width,
                height: self.height,
                d_max: self.d_max,
            });
        }
        if self.shape == SpecimenShape::Disc && self.width != self.height {
            return Err(DemError::Walls(format!(
                "a disc specimen needs width = height (its diameter), got {} m × {} m",
                self.width, self.height
            )));
        }
        Ok(())
    }
}

/// What preparation achieved.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PreparationReport {
    /// Number of grains.
    pub grains: usize,
    /// Porosity at bonding (measured exactly in the box, before any disc trimming).
    pub porosity: f64,
    /// Final common radius scale `s`: diameters are `s·d` with `d` uniform in `[d_min, d_max]`.
    pub radius_scale: f64,
    /// Bonds in the returned specimen (for a disc: those left after trimming).
    pub bonds: usize,
    /// Mean grain–grain overlap at bonding over `R_min` \[-\].
    pub mean_overlap_over_rmin: f64,
    /// Mean grain–wall overlap at bonding over `R_min` \[-\] (0 for none).
    pub mean_wall_overlap_over_rmin: f64,
    /// Mean number of bonds per grain.
    pub coordination: f64,
    /// DEM steps spent (all attempts).
    pub steps: u64,
    /// Compaction attempts (the grain count is corrected between attempts).
    pub attempts: u32,
}

/// Tuning of [`prepare`]; the defaults are what the tests and benchmarks use.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tuning {
    /// Damping during compaction (heavy, quasi-static).
    damping: f64,
    /// Radius growth per step at full speed.
    growth_rate: f64,
    /// Porosity tolerance (absolute).
    tolerance: f64,
    /// Accepted |s − 1| before correcting the grain count.
    scale_tolerance: f64,
}

/// Unbalanced-force ratio at which a compaction relaxation round stops. Bonding makes the
/// packing force-free whatever its residual forces; relaxing only lets the overlaps (and so the
/// porosity) settle before the final radius correction.
const RELAX_UNBALANCED: f64 = 1e-2;

/// Steps between radius increments during growth.
const GROW_EVERY: u64 = 10;

const TUNING: Tuning = Tuning {
    damping: 0.7,
    growth_rate: 4e-5,
    tolerance: 2e-4,
    scale_tolerance: 0.01,
};

/// Nominal area fraction `Σπr²/A` expected at porosity `φ` (overlaps counted twice): 1 − φ
/// at and above jamming (~16 % for this polydispersity), ≈ 1.00 at 5 % (trials: 0.994 in a
/// 30 mm box, 1.010 in a 100 mm box — walls loosen the packing next to them). Only the first
/// guess of the grain count; it is corrected if the final radius scale is off by more than 1 %.
fn nominal_fraction(phi: f64) -> f64 {
    let jam = 0.16;
    if phi >= jam {
        1.0 - phi
    } else {
        (1.0 - jam) + (jam - phi) * (1.0 - (1.0 - jam)) / (jam - 0.05)
    }
}

/// Prepares a specimen: diameters uniform in `[d_min, d_max]` (seeded), random placement at
/// half density, radius growth with heavy damping and frictionless contacts until the exact
/// porosity reaches the target, relaxation, and bonding of every overlapping pair (`U0` = overlap)
/// and of every grain–wall overlap. The grain count is corrected (same seed stream) until the
/// final radius scale is within 1 % of 1.
///
/// During compaction the wall stiffness is `0.75·Ec·2R`, chosen so that grains overlap the walls
/// about as much as each other (spec §2: mean wall overlap 0.20·R_min against 0.19·R_min
/// between grains for the reference specimen; with the full `Ec·2R` wall grains overlap about
/// half as much). After bonding it is Eq. 3's `Ec·2R`, and the wall overlaps become the wall
/// contacts' `U0`, so the specimen is force-free at bonding.
/// The returned world has `material`, four fixed walls (box) or two platens (disc), zero
/// velocities and its clock at zero.
pub fn prepare(
    spec: &SpecimenSpec,
    material: &Material,
) -> Result<(World, PreparationReport), DemError> {
    spec.validate()?;
    material.validate()?;
    let area = spec.width * spec.height;
    let mean_disc = std::f64::consts::PI / 4.0
        * (spec.d_min * spec.d_min + spec.d_min * spec.d_max + spec.d_max * spec.d_max)
        / 3.0;
    let mut n = ((area * nominal_fraction(spec.porosity) / mean_disc).round() as usize).max(1);
    let mut total_steps = 0;
    let mut attempts = 0;
    loop {
        attempts += 1;
        let (mut world, scale, steps) = compact(spec, material, n)?;
        total_steps += steps;
        let ok = (scale - 1.0).abs() <= TUNING.scale_tolerance;
        if ok || attempts >= 4 {
            if !ok {
                return Err(DemError::NotConverged {
                    stage: "preparation (grain count)".into(),
                    steps: total_steps,
                    detail: format!(
                        "radius scale {scale} with {n} grains after {attempts} attempts"
                    ),
                });
            }
            let report = finish(&mut world, spec, material, scale, total_steps, attempts)?;
            return Ok((world, report));
        }
        // Solid area ∝ N·s²: the count that would have reached the target at s = 1.
        n = ((n as f64) * scale * scale).round().max(1.0) as usize;
    }
}

/// One compaction with `n` grains; returns the world at the target porosity, the radius scale
/// reached and the steps taken.
fn compact(
    spec: &SpecimenSpec,
    material: &Material,
    n: usize,
) -> Result<(World, f64, u64), DemError> {
    let mut rng = Pcg64::seed_from_u64(spec.seed);
    let d: Vec<f64> = (0..n)
        .map(|_| spec.d_min + (spec.d_max - spec.d_min) * rng.random::<f64>())
        .collect();
    let r0: Vec<f64> = d.iter().map(|d| 0.5 * d).collect();
    let nominal: f64 = r0.iter().map(|r| std::f64::consts::PI * r * r).sum::<f64>();
    let area = spec.width * spec.height;
    // Start at nominal fraction 0.5: loose enough that random overlaps resolve quickly.
    let mut s = (0.5 * area / nominal).sqrt().min(1.0);
    let mut x = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for r in &r0 {
        let r = r * s;
        let (lx, ly) = (
            (spec.width - 2.0 * r).max(0.0),
            (spec.height - 2.0 * r).max(0.0),
        );
        x.push(r + lx * rng.random::<f64>());
        y.push(r + ly * rng.random::<f64>());
    }
    let radii: Vec<f64> = r0.iter().map(|r| r * s).collect();
    let mut prep_mat = *material;
    prep_mat.friction_angle_deg = 0.0;
    prep_mat.damping = TUNING.damping;
    prep_mat.cohesion = 0.0;
    prep_mat.tensile_strength = 0.0;
    let particles = Particles::new(x, y, radii, &prep_mat)?;
    let bounds = [0.0, 0.0, spec.width, spec.height];
    let mut world = World::new(particles, prep_mat, Wall::box_walls(bounds))?;
    world.wall_stiffness_factor = 0.75;
    // Time step for the final (largest) radii: mass ∝ R³ and Kn ∝ R, so dt ∝ R; fix it now.
    let dt_final = world.stable_time_step() / s;
    world.set_time_step(world.stable_time_step())?;
    let target = spec.porosity;
    let phi_of = |w: &World| {
        let p = w.particles();
        porosity(p.x(), p.y(), p.radius(), bounds)
    };
    let mut phi = phi_of(&world);
    let check_every = 50u64;
    let max_steps = 400_000u64;
    let mut steps = 0u64;
    let mut radii = vec![0.0; n];
    // Growth phase: continuous radius growth, fast while the packing is loose, slowing down
    // near the target. Porosity is measured when the growth since the last measurement could
    // have closed half the gap (dφ ≈ −2(1 − φ)·ds/s), at least every 50 steps.
    while phi > target + TUNING.tolerance {
        let gap = phi - target;
        let rate = TUNING.growth_rate * (gap / 0.02).clamp(0.02, 4.0);
        let predicted = (0.5 * gap / (2.0 * (1.0 - phi) * rate)) as u64;
        let chunk = predicted.clamp(check_every, 40 * check_every);
        // Radii grow every GROW_EVERY steps (refreshing mass and pair constants is not free);
        // one increment, GROW_EVERY·rate ≤ 1.6e-3 of the radius, is ~1 µm against ~60 µm
        // overlaps: still quasi-static.
        for _ in 0..chunk.div_ceil(GROW_EVERY) {
            s *= 1.0 + GROW_EVERY as f64 * rate;
            for i in 0..n {
                radii[i] = r0[i] * s;
            }
            world.set_radii_unchecked(&radii);
            world.run(GROW_EVERY)?;
            steps += GROW_EVERY;
        }
        let dt = world.stable_time_step().min(dt_final);
        world.set_time_step(dt)?;
        phi = phi_of(&world);
        if steps > max_steps {
            return Err(DemError::NotConverged {
                stage: "compaction".into(),
                steps,
                detail: format!("porosity {phi} (target {target}) at radius scale {s}"),
            });
        }
        if s > 1.5 {
            break; // far too few grains: let the count correction act
        }
    }
    // Relaxation at fixed radii, with small Newton corrections of the radius scale: porosity
    // drifts slightly while overlaps even out.
    let mut prev: Option<(f64, f64)> = None;
    for _round in 0..12 {
        let mut relax = 0;
        while relax < 20_000 {
            world.run(check_every)?;
            relax += check_every;
            if world.unbalanced_force_ratio() < RELAX_UNBALANCED {
                break;
            }
        }
        steps += relax;
        phi = phi_of(&world);
        // Aim at a quarter of the tolerance: relaxation moves porosity a little afterwards.
        if (phi - target).abs() <= 0.25 * TUNING.tolerance {
            break;
        }
        // dφ/ds: from two relaxed states if available, else the estimate −2(1 − φ)/s.
        let slope = match prev {
            Some((s0, p0)) if (s - s0).abs() > 1e-12 && (phi - p0) / (s - s0) < 0.0 => {
                (phi - p0) / (s - s0)
            }
            _ => -2.0 * (1.0 - phi) / s,
        };
        prev = Some((s, phi));
        s += (target - phi) / slope;
        for i in 0..n {
            radii[i] = r0[i] * s;
        }
        world.set_radii_unchecked(&radii);
    }
    if (phi - target).abs() > TUNING.tolerance && (s - 1.0).abs() <= TUNING.scale_tolerance {
        return Err(DemError::NotConverged {
            stage: "compaction".into(),
            steps,
            detail: format!("porosity {phi} (target {target} ± {})", TUNING.tolerance),
        });
    }
    Ok((world, s, steps))
}

fn finish(
    world: &mut World,
    spec: &SpecimenSpec,
    material: &Material,
    scale: f64,
    steps: u64,
    attempts: u32,
) -> Result<PreparationReport, DemError> {
    let bounds = world.wall_box().expect("compaction uses four walls");
    let phi = {
        let p = world.particles();
        porosity(p.x(), p.y(), p.radius(), bounds)
    };
    world.particles_mut().zero_velocities();
    world.bond_overlapping();
    let rmin = world.particles().min_radius();
    let b = world.bonds();
    let mean_overlap = b.iter().map(|b| b.u0).sum::<f64>() / (b.len().max(1) as f64);
    let (mut wsum, mut wcount) = (0.0, 0usize);
    for w in world.walls() {
        for i in 0..world.len() {
            let u0 = w.u0(i);
            if u0 > 0.0 {
                wsum += u0;
                wcount += 1;
            }
        }
    }
    world.set_material(*material)?;
    world.wall_stiffness_factor = 1.0;
    // The world was built with the initial (shrunk) radii: thickness t = 2·R_max and the
    // Verlet margin 0.1·d_min must follow the final ones.
    let rmax = world.particles().max_radius();
    world.set_thickness(2.0 * rmax)?;
    world.set_verlet_margin(0.2 * rmin)?;
    let dt = world.stable_time_step();
    world.set_time_step(dt)?;
    if spec.shape == SpecimenShape::Disc {
        let c = [0.5 * spec.width, 0.5 * spec.height];
        let rad = 0.5 * spec.width;
        let p = world.particles();
        let keep: Vec<bool> = (0..p.len())
            .map(|i| {
                ((p.x()[i] - c[0]).powi(2) + (p.y()[i] - c[1]).powi(2)).sqrt() + p.radius()[i]
                    <= rad
            })
            .collect();
        world.retain_particles(&keep)?;
        world.remove_wall(WallSide::Left);
        world.remove_wall(WallSide::Right);
        let bottom = world.remove_wall(WallSide::Bottom);
        let top = world.remove_wall(WallSide::Top);
        drop((bottom, top));
        let p = world.particles();
        let ymin = (0..p.len())
            .map(|i| p.y()[i] - p.radius()[i])
            .fold(f64::INFINITY, f64::min);
        let ymax = (0..p.len())
            .map(|i| p.y()[i] + p.radius()[i])
            .fold(f64::NEG_INFINITY, f64::max);
        world.add_wall(Wall::new(WallSide::Bottom, ymin, WallControl::Fixed))?;
        world.add_wall(Wall::new(WallSide::Top, ymax, WallControl::Fixed))?;
    }
    world.reset_clock();
    let bonds = world.bond_count();
    let grains = world.len();
    let coordination = 2.0 * world.bond_count() as f64 / grains as f64;
    Ok(PreparationReport {
        grains,
        porosity: phi,
        radius_scale: scale,
        bonds,
        mean_overlap_over_rmin: mean_overlap / rmin,
        mean_wall_overlap_over_rmin: if wcount > 0 {
            wsum / wcount as f64 / rmin
        } else {
            0.0
        },
        coordination,
        steps,
        attempts,
    })
}

/// Confinement by servo walls (spec §1): the bottom wall fixed, the left and right walls servoed
/// to `stress_x`, the top wall to `stress_y`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Confinement {
    /// Horizontal stress `P2` on the left and right walls \[Pa\].
    pub stress_x: f64,
    /// Vertical stress `P1` on the top wall \[Pa\].
    pub stress_y: f64,
    /// Stop when the unbalanced-force ratio is below this \[-\] ...
    pub unbalanced_tolerance: f64,
    /// ... and every servo wall's stress is within this relative error of its target \[-\].
    pub stress_tolerance: f64,
    /// Damping used while confining (restored to the material's afterwards) \[-\].
    pub damping: f64,
    /// Give up after this many steps.
    pub max_steps: u64,
}

impl Confinement {
    /// 20 MPa both ways (the paper's reference), tolerances 1e-3 (unbalanced) and 1 % (stress).
    pub fn reference() -> Self {
        Self {
            stress_x: 20e6,
            stress_y: 20e6,
            unbalanced_tolerance: 1e-3,
            stress_tolerance: 0.01,
            damping: 0.7,
            max_steps: 200_000,
        }
    }
}

/// Result of [`confine`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConfinementReport {
    /// Steps taken.
    pub steps: u64,
    /// Final unbalanced-force ratio.
    pub unbalanced: f64,
    /// Final stresses on the left, right and top walls \[Pa\].
    pub stresses: [f64; 3],
    /// Porosity in the final wall box.
    pub porosity: f64,
    /// Bonds broken while confining.
    pub broken_bonds: usize,
}

/// Brings a boxed specimen to equilibrium under servo walls. The walls stay servo-controlled
/// afterwards (so a following run keeps the confinement); the clock is reset to zero.
pub fn confine(world: &mut World, c: &Confinement) -> Result<ConfinementReport, DemError> {
    crate::error::finite("confinement.stress_x", c.stress_x)?;
    crate::error::finite("confinement.stress_y", c.stress_y)?;
    positive("confinement.unbalanced_tolerance", c.unbalanced_tolerance)?;
    positive("confinement.stress_tolerance", c.stress_tolerance)?;
    crate::error::unit_fraction("confinement.damping", c.damping)?;
    for s in WallSide::ALL {
        if world.wall(s).is_none() {
            return Err(DemError::Walls(format!(
                "confinement needs a {} wall",
                s.name()
            )));
        }
    }
    let material = *world.material();
    let mut m = material;
    m.damping = c.damping;
    world.set_material(m)?;
    world.set_wall_control(WallSide::Bottom, WallControl::Fixed)?;
    world.set_wall_control(
        WallSide::Left,
        WallControl::Servo {
            target_stress: c.stress_x,
        },
    )?;
    world.set_wall_control(
        WallSide::Right,
        WallControl::Servo {
            target_stress: c.stress_x,
        },
    )?;
    world.set_wall_control(
        WallSide::Top,
        WallControl::Servo {
            target_stress: c.stress_y,
        },
    )?;
    let broken0 = world.broken_bond_count();
    let mut steps = 0;
    let stresses = |w: &World| {
        [
            w.wall_stress(WallSide::Left).unwrap_or(0.0),
            w.wall_stress(WallSide::Right).unwrap_or(0.0),
            w.wall_stress(WallSide::Top).unwrap_or(0.0),
        ]
    };
    let targets = [c.stress_x, c.stress_y];
    let converged = |w: &World| {
        let s = stresses(w);
        let t = [targets[0], targets[0], targets[1]];
        let ok_s = (0..3).all(|k| (s[k] - t[k]).abs() <= c.stress_tolerance * t[k].abs().max(1.0));
        ok_s && w.unbalanced_force_ratio() < c.unbalanced_tolerance
    };
    loop {
        world.run(50)?;
        steps += 50;
        if converged(world) {
            break;
        }
        if steps >= c.max_steps {
            world.set_material(material)?;
            return Err(DemError::NotConverged {
                stage: "confinement".into(),
                steps,
                detail: format!(
                    "wall stresses {:?} Pa (targets {:?}), unbalanced-force ratio {}",
                    stresses(world),
                    targets,
                    world.unbalanced_force_ratio()
                ),
            });
        }
    }
    world.set_material(material)?;
    let bounds = world.wall_box().expect("four walls checked above");
    let phi = {
        let p = world.particles();
        porosity(p.x(), p.y(), p.radius(), bounds)
    };
    let report = ConfinementReport {
        steps,
        unbalanced: world.unbalanced_force_ratio(),
        stresses: stresses(world),
        porosity: phi,
        broken_bonds: world.broken_bond_count() - broken0,
    };
    world.reset_clock();
    Ok(report)
}
