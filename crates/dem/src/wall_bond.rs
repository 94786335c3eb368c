//! Bonds between grains and a wall: how the grains seated on a wall at bonding hold to it.
//!
//! The spec's walls are frictionless and push only (spec §1). In a hydraulic-fracturing scene
//! that lets fluid at the injection pressure lift the specimen off the fixed bottom wall with
//! no strength to overcome (docs/coupling.md, "Session 5"); a bottom wall that stands for the
//! rock below, or for a symmetry plane, holds its grains in tension. Walls stay frictionless:
//! a wall bond carries normal force only.

use crate::error::DemError;
use crate::walls::WallSide;
use serde::{Deserialize, Serialize};

/// How the grains seated on a wall (overlapping it at bonding) hold to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WallAdhesion {
    /// Push only (spec §1): a grain leaves the wall freely.
    #[default]
    None,
    /// Bonded like a grain pair in tension: the wall contact carries `Kn·(U − U0)` either way
    /// and fails once the tension exceeds `T·R²` (Eq. 6, `R` the grain's radius: a wall's is
    /// infinite). Broken, it pushes only. The rock continues below the wall.
    Bonded,
    /// Bilateral without a limit: the seated grains slide along the wall but never leave it
    /// (a symmetry plane: the mirror image of the specimen below holds it).
    Roller,
}

/// A grain's bond to a wall, as seen from outside the crate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WallBond {
    /// The grain.
    pub grain: usize,
    /// The wall.
    pub side: WallSide,
    /// Wall overlap at bonding `U0` \[m\] (the bond is force-free at `U = U0`).
    pub u0: f64,
    /// True once the bond has failed (it never heals).
    pub broken: bool,
    /// Simulated time of failure \[s\], if broken.
    pub break_time: Option<f64>,
}

impl crate::world::World {
    /// Bonds every grain seated on the wall on `side` (wall overlap `U0 > 0` at bonding, see
    /// [`World::bond_overlapping`](crate::World::bond_overlapping)) with `adhesion`, and returns
    /// how many; [`WallAdhesion::None`] removes the wall's bonds, broken ones included. Call it
    /// after seating. Errors if there is no wall on `side`.
    pub fn set_wall_adhesion(
        &mut self,
        side: WallSide,
        adhesion: WallAdhesion,
    ) -> Result<usize, DemError> {
        let Some(w) = self.walls.iter_mut().find(|w| w.side == side) else {
            return Err(DemError::Walls(format!(
                "there is no {} wall to bond grains to",
                side.name()
            )));
        };
        w.adhesion = adhesion;
        let bond = adhesion != WallAdhesion::None;
        let mut count = 0;
        for (b, (&u0, t)) in w
            .bonded
            .iter_mut()
            .zip(w.u0.iter().zip(w.bond_break_time.iter_mut()))
        {
            *b = bond && u0 > 0.0;
            *t = f64::NAN;
            count += usize::from(*b);
        }
        // The bonded grains must be wall candidates from now on.
        self.needs_rebuild = true;
        Ok(count)
    }

    /// Every grain–wall bond ever made (intact or broken), by wall (left, right, bottom, top)
    /// and grain index.
    pub fn wall_bonds(&self) -> Vec<WallBond> {
        let mut out = Vec::new();
        for w in &self.walls {
            for i in 0..w.bonded.len() {
                let t = w.bond_break_time[i];
                if w.bonded[i] || t.is_finite() {
                    out.push(WallBond {
                        grain: i,
                        side: w.side,
                        u0: w.u0[i],
                        broken: t.is_finite(),
                        break_time: t.is_finite().then_some(t),
                    });
                }
            }
        }
        out
    }

    /// Number of broken grain–wall bonds.
    pub fn broken_wall_bond_count(&self) -> usize {
        self.walls
            .iter()
            .map(|w| w.bond_break_time.iter().filter(|t| t.is_finite()).count())
            .sum()
    }
}
