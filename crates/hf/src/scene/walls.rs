//! `[walls]`: what each of the four box walls does, and the confinement stresses.

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// What a wall does once the specimen is prepared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum WallMode {
    /// Held in place.
    Fixed,
    /// Servo-controlled to hold the confinement stress (`p1` for left/right, `p2` for
    /// top/bottom).
    Servo,
    /// Driven at a prescribed velocity by `[loading]` (platens of a calibration test).
    Moving,
    /// Removed after preparation: the face is stress-free.
    Free,
}

impl WallMode {
    fn name(self) -> &'static str {
        match self {
            WallMode::Fixed => "fixed",
            WallMode::Servo => "servo",
            WallMode::Moving => "moving",
            WallMode::Free => "free",
        }
    }
}

/// `[walls]` section. Rigid, frictionless, impermeable walls (spec §1); stress = wall force /
/// (wall length · t).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WallsSection {
    /// Horizontal confinement `P1` on the left and right walls, Pa (reference: 20 MPa).
    #[serde(default)]
    pub p1: f64,
    /// Vertical confinement `P2` on the top (and a servo bottom) wall, Pa (reference: 20 MPa).
    #[serde(default)]
    pub p2: f64,
    /// Left wall (default `servo`).
    #[serde(default = "servo")]
    pub left: WallMode,
    /// Right wall (default `servo`).
    #[serde(default = "servo")]
    pub right: WallMode,
    /// Top wall (default `servo`).
    #[serde(default = "servo")]
    pub top: WallMode,
    /// Bottom wall (default `fixed`, spec §1).
    #[serde(default = "fixed")]
    pub bottom: WallMode,
    /// `p1`, `p2` are total stresses (default `true`): in an injection scene the pore fluid
    /// pushes the walls and a servo wall holds grains + fluid at its target, so the grains
    /// carry the effective stress `p − pore pressure` (Terzaghi); the dry specimen is confined
    /// to `p − initial.pore_pressure` so it is in equilibrium when the fluid enters.
    /// `false` (the default until the coupled run is stable with it, docs/coupling.md):
    /// the grains carry `p` whatever the pore pressure (the walls ignore the fluid).
    #[serde(default)]
    pub total_stress: bool,
    /// Speed limit of the servo walls, m/s (default 2, dem's `ServoParams`). A fluid layer
    /// under the specimen lifts it faster than 2 m/s (docs/coupling.md, "Session 5"): capped,
    /// the top wall lags and its stress rises far above the target.
    #[serde(default = "d_servo_max_speed")]
    pub servo_max_speed: f64,
    /// How the grains seated on the bottom wall at bonding hold to it: `"none"` (default,
    /// spec §1: push only), `"bonded"` (tension up to `T·R²`, Eq. 6: the rock continues below)
    /// or `"roller"` (never leave it: a symmetry plane). Without it, fluid at the injection
    /// pressure lifts the specimen off the bottom with no strength to overcome
    /// (docs/coupling.md, "Session 6").
    #[serde(default)]
    pub bottom_adhesion: dem::WallAdhesion,
}

fn d_servo_max_speed() -> f64 {
    dem::ServoParams::default().max_speed
}

fn servo() -> WallMode {
    WallMode::Servo
}
fn fixed() -> WallMode {
    WallMode::Fixed
}

impl Default for WallsSection {
    fn default() -> Self {
        WallsSection {
            p1: 0.0,
            p2: 0.0,
            left: servo(),
            right: servo(),
            top: servo(),
            bottom: fixed(),
            total_stress: false,
            servo_max_speed: d_servo_max_speed(),
            bottom_adhesion: dem::WallAdhesion::None,
        }
    }
}

impl WallsSection {
    /// The four walls with their TOML paths, in the order left, right, bottom, top.
    pub fn modes(&self) -> [(&'static str, WallMode); 4] {
        [
            ("walls.left", self.left),
            ("walls.right", self.right),
            ("walls.bottom", self.bottom),
            ("walls.top", self.top),
        ]
    }

    /// Check every value; `has_loading` says whether the scene has a `[loading]` section,
    /// which is what drives `moving` walls.
    pub fn validate(&self, has_loading: bool) -> Result<(), HfError> {
        for (f, v) in [("walls.p1", self.p1), ("walls.p2", self.p2)] {
            if !v.is_finite() || v < 0.0 {
                return Err(HfError::invalid(
                    f,
                    v,
                    "must be a compressive confinement stress in Pa, >= 0",
                ));
            }
        }
        if !(self.servo_max_speed.is_finite() && self.servo_max_speed > 0.0) {
            return Err(HfError::invalid(
                "walls.servo_max_speed",
                self.servo_max_speed,
                "must be a speed in m/s, > 0",
            ));
        }
        if self.bottom_adhesion != dem::WallAdhesion::None && self.bottom == WallMode::Free {
            return Err(HfError::invalid(
                "walls.bottom_adhesion",
                format!("{:?}", self.bottom_adhesion).to_lowercase(),
                "grains cannot hold to a bottom wall that is \"free\" (removed)",
            ));
        }
        for (f, m) in self.modes() {
            if m == WallMode::Moving && !has_loading {
                return Err(HfError::invalid(
                    f,
                    format!("\"{}\"", m.name()),
                    "a moving wall needs a [loading] section that says how fast it moves",
                ));
            }
        }
        if has_loading {
            for (f, m) in [("walls.bottom", self.bottom), ("walls.top", self.top)] {
                if m != WallMode::Moving {
                    return Err(HfError::invalid(
                        f,
                        format!("\"{}\"", m.name()),
                        "a [loading] test drives the top and bottom platens: write \"moving\"",
                    ));
                }
            }
            for (f, m) in [("walls.left", self.left), ("walls.right", self.right)] {
                if m == WallMode::Moving {
                    return Err(HfError::invalid(
                        f,
                        format!("\"{}\"", m.name()),
                        "only the top and bottom platens move; sides are \"free\", \"servo\" or \"fixed\"",
                    ));
                }
            }
        }
        for (f, m, p, pname) in [
            ("walls.left", self.left, self.p1, "walls.p1"),
            ("walls.right", self.right, self.p1, "walls.p1"),
            ("walls.top", self.top, self.p2, "walls.p2"),
            ("walls.bottom", self.bottom, self.p2, "walls.p2"),
        ] {
            if m == WallMode::Servo && p <= 0.0 {
                return Err(HfError::invalid(
                    f,
                    "\"servo\"",
                    format!("a servo wall needs a confinement stress, but {pname} = {p}"),
                ));
            }
        }
        Ok(())
    }
}
