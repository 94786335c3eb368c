//! Plain-data inputs of the pore network: grains, walls, injection slot, parameters.
//!
//! [`MeshInput`] borrows the caller's arrays (structure of arrays), so the coupling code can pass
//! the DEM's own `x`, `y`, `radius`, `theta` vectors every step without copying.

use crate::error::MeshError;
use serde::{Deserialize, Serialize};

/// One of the four walls of the axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Wall {
    /// The wall at `x = x_min`.
    Left = 0,
    /// The wall at `x = x_max`.
    Right = 1,
    /// The wall at `y = y_min` (holds the injection slot).
    Bottom = 2,
    /// The wall at `y = y_max`.
    Top = 3,
}

impl Wall {
    /// All walls in index order.
    pub const ALL: [Wall; 4] = [Wall::Left, Wall::Right, Wall::Bottom, Wall::Top];

    /// The wall with index `i` (0..4).
    pub fn from_index(i: usize) -> Wall {
        Wall::ALL[i & 3]
    }

    /// Outward unit normal of the box at this wall.
    pub fn outward_normal(self) -> [f64; 2] {
        match self {
            Wall::Left => [-1.0, 0.0],
            Wall::Right => [1.0, 0.0],
            Wall::Bottom => [0.0, -1.0],
            Wall::Top => [0.0, 1.0],
        }
    }
}

/// Positions of the four walls of the axis-aligned box \[m\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Walls {
    /// Left wall x \[m\].
    pub x_min: f64,
    /// Right wall x \[m\].
    pub x_max: f64,
    /// Bottom wall y \[m\].
    pub y_min: f64,
    /// Top wall y \[m\].
    pub y_max: f64,
}

impl Walls {
    /// The box area \[m²\].
    pub fn area(&self) -> f64 {
        (self.x_max - self.x_min) * (self.y_max - self.y_min)
    }

    /// Position of a wall along its normal axis \[m\].
    pub fn position(&self, w: Wall) -> f64 {
        match w {
            Wall::Left => self.x_min,
            Wall::Right => self.x_max,
            Wall::Bottom => self.y_min,
            Wall::Top => self.y_max,
        }
    }

    /// The half-plane `n·p ≤ d` of the box side of wall `w` as `(n, d)`.
    pub fn halfplane(&self, w: Wall) -> ([f64; 2], f64) {
        let n = w.outward_normal();
        let p = self.position(w);
        (n, n[0] * p * n[0].abs() + n[1] * p * n[1].abs())
    }

    pub(crate) fn validate(&self) -> Result<(), MeshError> {
        let ok = [self.x_min, self.x_max, self.y_min, self.y_max]
            .iter()
            .all(|v| v.is_finite())
            && self.x_min < self.x_max
            && self.y_min < self.y_max;
        if ok {
            Ok(())
        } else {
            Err(MeshError::BadWalls {
                x_min: self.x_min,
                x_max: self.x_max,
                y_min: self.y_min,
                y_max: self.y_max,
            })
        }
    }
}

/// The injection slot: a segment of the bottom wall, `x_center ± width/2` (spec §3.3: 0.5 mm
/// centred on the bottom wall). Its x position is fixed in space; it follows the bottom wall in y.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InjectionSlot {
    /// Slot centre x \[m\].
    pub x_center: f64,
    /// Slot width \[m\].
    pub width: f64,
}

impl InjectionSlot {
    /// A slot of `width` centred on the bottom wall of `walls`.
    pub fn centred(walls: &Walls, width: f64) -> Self {
        InjectionSlot {
            x_center: 0.5 * (walls.x_min + walls.x_max),
            width,
        }
    }

    /// The x extent `(x_lo, x_hi)` \[m\].
    pub fn extent(&self) -> (f64, f64) {
        (
            self.x_center - 0.5 * self.width,
            self.x_center + 0.5 * self.width,
        )
    }
}

/// The grains and walls the mesh is built from or moved to (borrowed, structure of arrays).
#[derive(Debug, Clone, Copy)]
pub struct MeshInput<'a> {
    /// Grain centre x \[m\].
    pub x: &'a [f64],
    /// Grain centre y \[m\].
    pub y: &'a [f64],
    /// Grain radius (mid-plane circle) \[m\].
    pub radius: &'a [f64],
    /// Grain orientation \[rad\] (arc vertices rotate rigidly with it).
    pub theta: &'a [f64],
    /// Wall positions.
    pub walls: Walls,
}

impl MeshInput<'_> {
    /// Number of grains.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// `true` if there are no grains.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Checks lengths, finiteness, radii and that every centre is strictly inside the box.
    pub fn validate(&self) -> Result<(), MeshError> {
        let n = self.x.len();
        if self.y.len() != n || self.radius.len() != n || self.theta.len() != n {
            return Err(MeshError::LengthMismatch {
                x: n,
                y: self.y.len(),
                radius: self.radius.len(),
                theta: self.theta.len(),
            });
        }
        self.walls.validate()?;
        let w = &self.walls;
        for i in 0..n {
            for (field, v) in [
                ("x", self.x[i]),
                ("y", self.y[i]),
                ("radius", self.radius[i]),
                ("theta", self.theta[i]),
            ] {
                if !v.is_finite() {
                    return Err(MeshError::NonFinite {
                        grain: i,
                        field,
                        value: v,
                    });
                }
            }
            if self.radius[i] <= 0.0 {
                return Err(MeshError::BadRadius {
                    grain: i,
                    value: self.radius[i],
                });
            }
            let (x, y) = (self.x[i], self.y[i]);
            if !(x > w.x_min && x < w.x_max && y > w.y_min && y < w.y_max) {
                return Err(MeshError::CentreOutsideBox { grain: i, x, y });
            }
        }
        Ok(())
    }
}

/// Parameters of the mesh construction, channels and remesh triggers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeshParams {
    /// Boundary resolution: arc vertices sit on a body-fixed grid of `n_seg` angles per grain,
    /// so a free arc is split into segments of at most `1.3·2π/n_seg` (≥ 3).
    pub n_seg: usize,
    /// Out-of-plane thickness `t` \[m\] (spec: `2·R_max`).
    pub thickness: f64,
    /// T2T aperture factor γ of Eq. 9, `h = γ·e·sin ω` [-] (Table: 0.008).
    pub gamma: f64,
    /// The injection slot on the bottom wall.
    pub slot: InjectionSlot,
    /// Remesh when a grain's accumulated motion (|Δx| + R·|Δθ| + |ΔR|) or a wall's displacement
    /// since the last build exceeds `motion_fraction · d_min` [-].
    pub motion_fraction: f64,
    /// A triangle counts as degenerate when its area falls below this fraction of its area at
    /// build time [-].
    pub degenerate_fraction: f64,
    /// A near pair (grain–grain or grain–wall) counts as a new contact, and triggers a remesh,
    /// only once its overlap exceeds `contact_appear_fraction · d_min` [-] (default 0: at first
    /// overlap). A lost contact still triggers at zero overlap, so the band in between is a
    /// hysteresis: a pair whose overlap chatters around zero remeshes once, not every
    /// crossing. The polygonal arcs sit inside the discs by the chord sagitta
    /// (`R·(1 − cos(π/n_seg))`, ~10 µm for R = 0.5 mm at n_seg = 16), so an overlap below it
    /// leaves the mesh valid.
    #[serde(default)]
    pub contact_appear_fraction: f64,
}

impl MeshParams {
    /// Defaults for a box: `n_seg = 16`, `γ = 0.008`, a 0.5 mm slot centred on the bottom wall,
    /// motion threshold 0.05·d_min, degenerate below 1 % of the built area.
    pub fn new(walls: &Walls, thickness: f64) -> Self {
        MeshParams {
            n_seg: 16,
            thickness,
            gamma: 0.008,
            slot: InjectionSlot::centred(walls, 5e-4),
            motion_fraction: 0.05,
            degenerate_fraction: 0.01,
            contact_appear_fraction: 0.0,
        }
    }

    pub(crate) fn validate(&self, walls: &Walls) -> Result<(), MeshError> {
        if self.n_seg < 3 || self.n_seg > 4096 {
            return Err(MeshError::BadParameter {
                field: "n_seg",
                value: self.n_seg as f64,
                reason: "need 3 ≤ n_seg ≤ 4096",
            });
        }
        for (field, v) in [
            ("thickness", self.thickness),
            ("gamma", self.gamma),
            ("motion_fraction", self.motion_fraction),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(MeshError::BadParameter {
                    field,
                    value: v,
                    reason: "must be finite and > 0",
                });
            }
        }
        if !(self.degenerate_fraction.is_finite() && (0.0..1.0).contains(&self.degenerate_fraction))
        {
            return Err(MeshError::BadParameter {
                field: "degenerate_fraction",
                value: self.degenerate_fraction,
                reason: "must be in [0, 1)",
            });
        }
        if !(self.contact_appear_fraction.is_finite()
            && (0.0..=0.1).contains(&self.contact_appear_fraction))
        {
            return Err(MeshError::BadParameter {
                field: "contact_appear_fraction",
                value: self.contact_appear_fraction,
                reason: "must be in [0, 0.1] (a fraction of d_min)",
            });
        }
        let (lo, hi) = self.slot.extent();
        if !(self.slot.width > 0.0 && lo > walls.x_min && hi < walls.x_max) {
            return Err(MeshError::BadParameter {
                field: "slot.width",
                value: self.slot.width,
                reason: "the slot must have width > 0 and lie strictly inside the bottom wall",
            });
        }
        Ok(())
    }
}
