//! Rigid, frictionless, axis-aligned walls: fixed, moved at a prescribed velocity, or
//! servo-controlled to a target normal stress (spec §1).

use crate::error::{finite, DemError};
use crate::wall_bond::WallAdhesion;
use serde::{Deserialize, Serialize};

/// Which side of the specimen a wall bounds. Each wall is a line `x = position` (left, right) or
/// `y = position` (bottom, top) whose inward normal points into the specimen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum WallSide {
    /// `x = position`, grains on the `+x` side.
    Left,
    /// `x = position`, grains on the `−x` side.
    Right,
    /// `y = position`, grains on the `+y` side.
    Bottom,
    /// `y = position`, grains on the `−y` side.
    Top,
}

impl WallSide {
    /// All four sides, in storage order.
    pub const ALL: [WallSide; 4] = [
        WallSide::Left,
        WallSide::Right,
        WallSide::Bottom,
        WallSide::Top,
    ];

    /// Inward unit normal (into the specimen).
    pub fn inward_normal(self) -> [f64; 2] {
        match self {
            WallSide::Left => [1.0, 0.0],
            WallSide::Right => [-1.0, 0.0],
            WallSide::Bottom => [0.0, 1.0],
            WallSide::Top => [0.0, -1.0],
        }
    }

    /// Lower-case name, as used in CSV files and messages.
    pub fn name(self) -> &'static str {
        match self {
            WallSide::Left => "left",
            WallSide::Right => "right",
            WallSide::Bottom => "bottom",
            WallSide::Top => "top",
        }
    }

    /// Parses a lower-case name.
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "left" => Some(WallSide::Left),
            "right" => Some(WallSide::Right),
            "bottom" => Some(WallSide::Bottom),
            "top" => Some(WallSide::Top),
            _ => None,
        }
    }

    /// True for left/right walls (their coordinate is x).
    pub fn is_vertical(self) -> bool {
        matches!(self, WallSide::Left | WallSide::Right)
    }

    /// Signed distance of a point from the wall line along the inward normal \[m\].
    #[inline]
    pub fn distance(self, position: f64, x: f64, y: f64) -> f64 {
        match self {
            WallSide::Left => x - position,
            WallSide::Right => position - x,
            WallSide::Bottom => y - position,
            WallSide::Top => position - y,
        }
    }
}

/// How a wall moves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum WallControl {
    /// Does not move.
    Fixed,
    /// Moves at this velocity along its inward normal \[m/s\] (positive = into the specimen).
    Velocity(f64),
    /// Moves so that its normal stress `force / (length · t)` reaches `target_stress` \[Pa\]
    /// (compression positive).
    Servo {
        /// Target normal stress \[Pa\].
        target_stress: f64,
    },
}

/// Servo-control tuning, shared by all servo walls of a world.
///
/// Each step a servo wall moves by `gain · (F_target − F) / K_w` along its normal, `K_w` the sum
/// of the stiffnesses of its current grain contacts, capped at `max_speed · dt`: with `gain = 1`
/// it would close the force error in one step if the grains stood still; a fraction lets the
/// grains behind follow. With no contact it approaches at `max_speed`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ServoParams {
    /// Fraction of the force error corrected per step \[-\], in (0, 1].
    pub gain: f64,
    /// Speed limit \[m/s\].
    pub max_speed: f64,
}

impl Default for ServoParams {
    fn default() -> Self {
        Self {
            gain: 0.02,
            max_speed: 2.0,
        }
    }
}

/// One rigid wall and its last measured load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    pub(crate) side: WallSide,
    pub(crate) position: f64,
    pub(crate) control: WallControl,
    /// Velocity along the inward normal in the last step \[m/s\].
    pub(crate) velocity: f64,
    /// Sum of the normal forces of its grain contacts, compression positive \[N\].
    pub(crate) force: f64,
    /// Sum of the stiffnesses of its grain contacts \[N/m\].
    pub(crate) stiffness: f64,
    /// Normal load from outside the DEM (the pore fluid), pushing the wall outward \[N\].
    pub(crate) external_force: f64,
    /// Position at the last neighbour rebuild \[m\].
    pub(crate) ref_position: f64,
    /// Per grain, the wall overlap at bonding (`U0` of the wall contact) \[m\]; empty if none.
    pub(crate) u0: Vec<f64>,
    /// How the grains seated on it hold to it ([`WallAdhesion::None`] unless set).
    pub(crate) adhesion: WallAdhesion,
    /// Per grain (sized like `u0`): its bond to this wall is intact.
    pub(crate) bonded: Vec<bool>,
    /// Per grain: simulated time its wall bond failed \[s\], NaN if it never did.
    pub(crate) bond_break_time: Vec<f64>,
    /// Grains that may touch it (rebuilt with the neighbour list).
    pub(crate) candidates: Vec<u32>,
    /// Per candidate: normal force \[N\] and overlap \[m\] at the last evaluation.
    pub(crate) contact_force: Vec<f64>,
    pub(crate) contact_overlap: Vec<f64>,
}

impl Wall {
    /// A wall on `side` at `position` \[m\] with the given control.
    pub fn new(side: WallSide, position: f64, control: WallControl) -> Self {
        Self {
            side,
            position,
            control,
            velocity: 0.0,
            force: 0.0,
            stiffness: 0.0,
            external_force: 0.0,
            ref_position: position,
            u0: Vec::new(),
            adhesion: WallAdhesion::None,
            bonded: Vec::new(),
            bond_break_time: Vec::new(),
            candidates: Vec::new(),
            contact_force: Vec::new(),
            contact_overlap: Vec::new(),
        }
    }

    /// Four fixed walls on the box `[xmin, ymin, xmax, ymax]` \[m\].
    pub fn box_walls(bounds: [f64; 4]) -> Vec<Wall> {
        vec![
            Wall::new(WallSide::Left, bounds[0], WallControl::Fixed),
            Wall::new(WallSide::Right, bounds[2], WallControl::Fixed),
            Wall::new(WallSide::Bottom, bounds[1], WallControl::Fixed),
            Wall::new(WallSide::Top, bounds[3], WallControl::Fixed),
        ]
    }

    /// Which side.
    pub fn side(&self) -> WallSide {
        self.side
    }
    /// Coordinate of the wall line \[m\].
    pub fn position(&self) -> f64 {
        self.position
    }
    /// Its control mode.
    pub fn control(&self) -> WallControl {
        self.control
    }
    /// Velocity along the inward normal during the last step \[m/s\].
    pub fn velocity(&self) -> f64 {
        self.velocity
    }
    /// Total normal force from the grains at the last step, compression positive \[N\].
    pub fn force(&self) -> f64 {
        self.force
    }
    /// Normal load from outside the DEM (the pore fluid), pushing the wall outward \[N\].
    pub fn external_force(&self) -> f64 {
        self.external_force
    }
    /// Overlap at bonding of grain `i` with this wall (0 if none) \[m\].
    pub fn u0(&self, i: usize) -> f64 {
        self.u0.get(i).copied().unwrap_or(0.0)
    }
    /// How the grains seated on it hold to it.
    pub fn adhesion(&self) -> WallAdhesion {
        self.adhesion
    }

    /// No seats and no wall bonds for `n` grains.
    pub(crate) fn reset_seats(&mut self, n: usize) {
        self.u0 = vec![0.0; n];
        self.bonded = vec![false; n];
        self.bond_break_time = vec![f64::NAN; n];
    }
}

impl crate::world::World {
    /// The walls, sorted by side (left, right, bottom, top).
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }

    /// The wall on `side`, if any.
    pub fn wall(&self, side: WallSide) -> Option<&Wall> {
        self.walls.iter().find(|w| w.side == side)
    }

    /// Changes how the wall on `side` moves.
    pub fn set_wall_control(
        &mut self,
        side: WallSide,
        control: WallControl,
    ) -> Result<(), DemError> {
        match control {
            WallControl::Velocity(v) => finite(&format!("walls.{}.velocity", side.name()), v)?,
            WallControl::Servo { target_stress } => finite(
                &format!("walls.{}.target_stress", side.name()),
                target_stress,
            )?,
            WallControl::Fixed => {}
        }
        let Some(w) = self.walls.iter_mut().find(|w| w.side == side) else {
            return Err(DemError::Walls(format!("there is no {} wall", side.name())));
        };
        w.control = control;
        w.velocity = 0.0;
        Ok(())
    }

    /// Sets the normal load from outside the DEM on the wall on `side` (the pore fluid's push),
    /// outward positive \[N\]. A servo wall holds its target stress against the grains' force
    /// plus this one, so its target is a total stress and the grains carry the effective one.
    pub fn set_wall_external_force(&mut self, side: WallSide, force: f64) -> Result<(), DemError> {
        finite(&format!("walls.{}.external_force", side.name()), force)?;
        let Some(w) = self.walls.iter_mut().find(|w| w.side == side) else {
            return Err(DemError::Walls(format!("there is no {} wall", side.name())));
        };
        w.external_force = force;
        Ok(())
    }

    /// Removes the wall on `side` (e.g. the lateral walls for an unconfined test); returns it.
    pub fn remove_wall(&mut self, side: WallSide) -> Option<Wall> {
        let k = self.walls.iter().position(|w| w.side == side)?;
        let w = self.walls.remove(k);
        self.needs_rebuild = true;
        Some(w)
    }

    /// Adds a wall (no seats). Errors if a wall on that side exists.
    pub fn add_wall(&mut self, mut wall: Wall) -> Result<(), DemError> {
        finite(
            &format!("walls.{}.position", wall.side.name()),
            wall.position,
        )?;
        if self.wall(wall.side).is_some() {
            return Err(DemError::Walls(format!(
                "there is already a {} wall",
                wall.side.name()
            )));
        }
        wall.reset_seats(self.len());
        self.walls.push(wall);
        self.walls.sort_by_key(|w| w.side);
        self.needs_rebuild = true;
        Ok(())
    }

    /// Length of the wall on `side` used for its stress \[m\]: the distance between the two
    /// perpendicular walls, or the grains' extent where one of them is missing.
    pub fn wall_length(&self, side: WallSide) -> f64 {
        let (lo, hi) = if side.is_vertical() {
            (WallSide::Bottom, WallSide::Top)
        } else {
            (WallSide::Left, WallSide::Right)
        };
        if let (Some(a), Some(b)) = (self.wall(lo), self.wall(hi)) {
            return b.position - a.position;
        }
        let p = &self.particles;
        let (mut mn, mut mx) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..p.len() {
            let c = if side.is_vertical() { p.y[i] } else { p.x[i] };
            mn = mn.min(c - p.radius[i]);
            mx = mx.max(c + p.radius[i]);
        }
        mx - mn
    }

    /// Normal stress on the wall on `side`, `(grain force + external force) / (length · t)`,
    /// compression positive \[Pa\]: the total stress a servo wall holds.
    pub fn wall_stress(&self, side: WallSide) -> Option<f64> {
        let w = self.wall(side)?;
        Some((w.force + w.external_force) / (self.wall_length(side) * self.thickness))
    }

    /// The box `[xmin, ymin, xmax, ymax]` of the four walls, if all four exist.
    pub fn wall_box(&self) -> Option<[f64; 4]> {
        Some([
            self.wall(WallSide::Left)?.position,
            self.wall(WallSide::Bottom)?.position,
            self.wall(WallSide::Right)?.position,
            self.wall(WallSide::Top)?.position,
        ])
    }

    pub(crate) fn wall_forces(&mut self) {
        let p = &self.particles;
        for w in &self.walls {
            for &c in &w.candidates {
                self.wall_fx[c as usize] = 0.0;
                self.wall_fy[c as usize] = 0.0;
            }
        }
        let kfac = self.wall_stiffness_factor * self.material.contact_modulus * 2.0;
        let (time, material) = (self.time, &self.material);
        for w in &mut self.walls {
            let [nx, ny] = w.side.inward_normal();
            let (mut f_tot, mut k_tot) = (0.0, 0.0);
            for (k, &c) in w.candidates.iter().enumerate() {
                let i = c as usize;
                let r = p.radius[i];
                let u = r - w.side.distance(w.position, p.x[i], p.y[i]);
                let u0 = w.u0[i];
                let kn = kfac * r;
                let mut f = 0.0;
                if w.bonded[i] {
                    // An intact wall bond carries tension too; `Bonded` fails at T·R² (Eq. 6,
                    // R = min(R, ∞) = the grain's), `Roller` never does.
                    f = kn * (u - u0);
                    if w.adhesion == WallAdhesion::Bonded && -f > material.tensile_limit(r, r) {
                        w.bonded[i] = false;
                        w.bond_break_time[i] = time;
                        f = f.max(0.0);
                    }
                } else if u > 0.0 && u > u0 {
                    f = kn * (u - u0);
                }
                if f != 0.0 {
                    f_tot += f;
                    k_tot += kn;
                    self.wall_fx[i] += f * nx;
                    self.wall_fy[i] += f * ny;
                }
                w.contact_force[k] = f;
                w.contact_overlap[k] = u;
            }
            w.force = f_tot;
            w.stiffness = k_tot;
        }
    }

    pub(crate) fn move_walls(&mut self) {
        let dt = self.dt;
        let servo = self.servo;
        for k in 0..self.walls.len() {
            let side = self.walls[k].side;
            let v = match self.walls[k].control {
                WallControl::Fixed => 0.0,
                WallControl::Velocity(v) => v,
                WallControl::Servo { target_stress } => {
                    let area = self.wall_length(side) * self.thickness;
                    let w = &self.walls[k];
                    let df = target_stress * area - w.force - w.external_force;
                    let v = if w.stiffness > 0.0 {
                        servo.gain * df / (w.stiffness * dt)
                    } else if df > 0.0 {
                        servo.max_speed
                    } else {
                        0.0
                    };
                    v.clamp(-servo.max_speed, servo.max_speed)
                }
            };
            let w = &mut self.walls[k];
            let [nx, ny] = w.side.inward_normal();
            w.velocity = v;
            w.position += v * dt * (nx + ny);
        }
    }
}
