//! Grains as structure-of-arrays (one `Vec<f64>` per quantity), ready for zero-copy export.

use crate::error::{finite, positive, DemError};
use crate::material::Material;

/// The grains: spheres whose mid-plane sections are the simulated discs (spec §1).
///
/// Velocities live at half steps (leapfrog): after a step, `vx, vy, omega` are `v^{n+1/2}`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Particles {
    pub(crate) x: Vec<f64>,
    pub(crate) y: Vec<f64>,
    pub(crate) theta: Vec<f64>,
    pub(crate) vx: Vec<f64>,
    pub(crate) vy: Vec<f64>,
    pub(crate) omega: Vec<f64>,
    pub(crate) radius: Vec<f64>,
    pub(crate) mass: Vec<f64>,
    pub(crate) inertia: Vec<f64>,
}

impl Particles {
    /// Grains at rest at centres `(x, y)` \[m\] with radii `radius` \[m\]; mass and inertia from
    /// `material.density` (spheres: `m = ρ·4/3·πR³`, `I = 2/5·m·R²`).
    pub fn new(
        x: Vec<f64>,
        y: Vec<f64>,
        radius: Vec<f64>,
        material: &Material,
    ) -> Result<Self, DemError> {
        let n = x.len();
        for (field, len) in [("y", y.len()), ("radius", radius.len())] {
            if len != n {
                return Err(DemError::LengthMismatch {
                    field: field.into(),
                    got: len,
                    expected: n,
                });
            }
        }
        positive("material.density", material.density)?;
        for i in 0..n {
            finite(&format!("x[{i}]"), x[i])?;
            finite(&format!("y[{i}]"), y[i])?;
            positive(&format!("radius[{i}]"), radius[i])?;
        }
        let mass: Vec<f64> = radius.iter().map(|&r| material.mass(r)).collect();
        let inertia: Vec<f64> = radius.iter().map(|&r| material.inertia(r)).collect();
        Ok(Self {
            x,
            y,
            theta: vec![0.0; n],
            vx: vec![0.0; n],
            vy: vec![0.0; n],
            omega: vec![0.0; n],
            radius,
            mass,
            inertia,
        })
    }

    /// Number of grains.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True if there are no grains.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Centre x \[m\].
    pub fn x(&self) -> &[f64] {
        &self.x
    }
    /// Centre y \[m\].
    pub fn y(&self) -> &[f64] {
        &self.y
    }
    /// Rotation angle θ \[rad\] (counter-clockwise).
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }
    /// Velocity x \[m/s\] (half step).
    pub fn vx(&self) -> &[f64] {
        &self.vx
    }
    /// Velocity y \[m/s\] (half step).
    pub fn vy(&self) -> &[f64] {
        &self.vy
    }
    /// Angular velocity ω \[rad/s\] (half step, counter-clockwise positive).
    pub fn omega(&self) -> &[f64] {
        &self.omega
    }
    /// Radius \[m\].
    pub fn radius(&self) -> &[f64] {
        &self.radius
    }
    /// Mass \[kg\].
    pub fn mass(&self) -> &[f64] {
        &self.mass
    }
    /// Moment of inertia \[kg·m²\].
    pub fn inertia(&self) -> &[f64] {
        &self.inertia
    }

    /// Largest radius \[m\] (0 if empty).
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }

    /// Smallest radius \[m\] (infinity if empty).
    pub fn min_radius(&self) -> f64 {
        self.radius.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Sets the velocity of grain `i` \[m/s, rad/s\] (for tests and scripted set-ups).
    pub fn set_velocity(&mut self, i: usize, vx: f64, vy: f64, omega: f64) {
        self.vx[i] = vx;
        self.vy[i] = vy;
        self.omega[i] = omega;
    }

    /// Moves grain `i` to `(x, y)` \[m\] (for tests and scripted set-ups; the world rebuilds
    /// its neighbour list after [`crate::World::particles_mut`]).
    pub fn set_position(&mut self, i: usize, x: f64, y: f64) {
        self.x[i] = x;
        self.y[i] = y;
    }

    /// Sets every velocity to zero.
    pub fn zero_velocities(&mut self) {
        self.vx.iter_mut().for_each(|v| *v = 0.0);
        self.vy.iter_mut().for_each(|v| *v = 0.0);
        self.omega.iter_mut().for_each(|v| *v = 0.0);
    }

    /// Sets the radius of grain `i` and keeps mass and inertia consistent with it.
    pub(crate) fn set_radius(&mut self, i: usize, r: f64, material: &Material) {
        self.radius[i] = r;
        self.mass[i] = material.mass(r);
        self.inertia[i] = material.inertia(r);
    }

    /// Keeps only the grains for which `keep[i]` is true; returns the old→new index map.
    pub(crate) fn retain(&mut self, keep: &[bool]) -> Vec<Option<usize>> {
        let mut map = vec![None; self.len()];
        let mut k = 0;
        for (i, m) in map.iter_mut().enumerate() {
            if keep[i] {
                *m = Some(k);
                k += 1;
            }
        }
        for v in [
            &mut self.x,
            &mut self.y,
            &mut self.theta,
            &mut self.vx,
            &mut self.vy,
            &mut self.omega,
            &mut self.radius,
            &mut self.mass,
            &mut self.inertia,
        ] {
            let mut i = 0;
            v.retain(|_| {
                i += 1;
                keep[i - 1]
            });
        }
        map
    }

    /// Total kinetic energy, translational plus rotational \[J\], summed in index order.
    pub fn kinetic_energy(&self) -> f64 {
        let mut e = 0.0;
        for i in 0..self.len() {
            e += 0.5 * self.mass[i] * (self.vx[i] * self.vx[i] + self.vy[i] * self.vy[i])
                + 0.5 * self.inertia[i] * self.omega[i] * self.omega[i];
        }
        e
    }
}
