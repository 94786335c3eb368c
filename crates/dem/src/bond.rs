//! Cohesive bonds between grains (paper Eqs. 4–6), how they fail, and the world's bond
//! bookkeeping (creation at preparation, import, listing).

use crate::contact_law::Interaction;
use crate::error::DemError;
use crate::walls::WallSide;
use serde::{Deserialize, Serialize};

/// How a bond failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum BondFailure {
    /// The tensile normal force exceeded `T·R²` (Eq. 6).
    Tension,
    /// The shear force exceeded `C·R² + Fn·tan μc` (Eq. 4).
    Shear,
}

/// A bond as seen from outside the crate: one per pair bonded at preparation, intact or broken.
///
/// The pair keeps its `u0` for life (spec §1): after breakage it carries compression
/// `Kn·(U − U0)` only while `U > U0`, with Coulomb friction, and no tension.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bond {
    /// First grain (the smaller index).
    pub i: usize,
    /// Second grain.
    pub j: usize,
    /// Overlap at bonding `U0` \[m\] (the bond is force-free at `U = U0`).
    pub u0: f64,
    /// True once the bond has failed (it never heals).
    pub broken: bool,
    /// Simulated time of failure \[s\], if broken.
    pub break_time: Option<f64>,
    /// Failure mode, if broken.
    pub failure: Option<BondFailure>,
}

/// Bond status stored with each interacting pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) enum BondStatus {
    /// Never bonded: `U0 = 0`, the record may be dropped when the pair separates.
    None,
    /// Bonded and intact: tension allowed up to `T·R²`, shear up to Eq. 4.
    Intact,
    /// Bonded once, failed: Coulomb friction, no tension, `U0` kept.
    Broken(BondFailure),
}

impl crate::world::World {
    /// Creates a bond for every overlapping grain pair not yet bonded, with `U0` = its current
    /// overlap (force-free, spec §1), zeroes its shear force, and seats every grain overlapping a
    /// wall (`U0` of the wall contact = its overlap). Returns the number of new bonds.
    pub fn bond_overlapping(&mut self) -> usize {
        self.rebuild();
        let p = &self.particles;
        let mut count = 0;
        for c in &mut self.pairs {
            if c.status != BondStatus::None {
                continue;
            }
            let (i, j) = (c.i as usize, c.j as usize);
            let dx = p.x[j] - p.x[i];
            let dy = p.y[j] - p.y[i];
            let u = p.radius[i] + p.radius[j] - (dx * dx + dy * dy).sqrt();
            if u > 0.0 {
                c.status = BondStatus::Intact;
                c.u0 = u;
                c.refresh_limit();
                c.fs = 0.0;
                count += 1;
            }
        }
        for w in &mut self.walls {
            for &c in &w.candidates {
                let i = c as usize;
                let u = p.radius[i] - w.side.distance(w.position, p.x[i], p.y[i]);
                if u > 0.0 {
                    w.u0[i] = u;
                }
            }
        }
        count
    }

    /// Adds bonds `(i, j, U0)` explicitly (packing import). Errors on bad indices, `i = j`,
    /// a negative `U0` or a pair bonded twice.
    pub fn add_bonds(&mut self, bonds: &[(usize, usize, f64)]) -> Result<(), DemError> {
        let n = self.len();
        let mut list: Vec<(u32, u32, f64)> = Vec::with_capacity(bonds.len());
        for &(a, b, u0) in bonds {
            for (name, v) in [("bond i", a), ("bond j", b)] {
                if v >= n {
                    return Err(DemError::IndexOutOfRange {
                        field: name.into(),
                        value: v,
                        count: n,
                    });
                }
            }
            if a == b {
                return Err(DemError::InvalidBond {
                    i: a,
                    j: b,
                    reason: "a grain cannot bond to itself".into(),
                });
            }
            crate::error::non_negative(&format!("u0 of bond {a}-{b}"), u0)?;
            list.push((a.min(b) as u32, a.max(b) as u32, u0));
        }
        list.sort_by_key(|p| (p.0, p.1));
        for k in 1..list.len() {
            if (list[k].0, list[k].1) == (list[k - 1].0, list[k - 1].1) {
                return Err(DemError::InvalidBond {
                    i: list[k].0 as usize,
                    j: list[k].1 as usize,
                    reason: "bonded twice".into(),
                });
            }
        }
        for c in &self.pairs {
            if c.status != BondStatus::None
                && list
                    .binary_search_by(|p| (p.0, p.1).cmp(&(c.i, c.j)))
                    .is_ok()
            {
                return Err(DemError::InvalidBond {
                    i: c.i as usize,
                    j: c.j as usize,
                    reason: "already bonded".into(),
                });
            }
        }
        // Merge the bonded records into the pair list (both sorted), then rebuild adjacency.
        let old = std::mem::take(&mut self.pairs);
        let mut merged = Vec::with_capacity(old.len() + list.len());
        let mut a = 0;
        for &(i, j, u0) in &list {
            while a < old.len() && (old[a].i, old[a].j) < (i, j) {
                merged.push(old[a]);
                a += 1;
            }
            let mut c = if a < old.len() && (old[a].i, old[a].j) == (i, j) {
                a += 1;
                old[a - 1]
            } else {
                Interaction::new(i, j)
            };
            c.status = BondStatus::Intact;
            c.u0 = u0;
            c.fs = 0.0;
            merged.push(c);
        }
        merged.extend_from_slice(&old[a..]);
        self.pairs = merged;
        self.rebuild();
        Ok(())
    }

    /// Sets the `U0` of grain `i`'s contact with the wall on `side` \[m\] (packing import).
    pub fn set_wall_seat(&mut self, i: usize, side: WallSide, u0: f64) -> Result<(), DemError> {
        let n = self.len();
        if i >= n {
            return Err(DemError::IndexOutOfRange {
                field: "wall seat particle".into(),
                value: i,
                count: n,
            });
        }
        crate::error::non_negative("wall seat u0", u0)?;
        let Some(w) = self.walls.iter_mut().find(|w| w.side == side) else {
            return Err(DemError::Walls(format!(
                "no {} wall for a seat of grain {i}",
                side.name()
            )));
        };
        w.u0[i] = u0;
        Ok(())
    }

    /// Every bond ever made (intact or broken), sorted by `(i, j)`: a stable order, since bonds
    /// are only created by [`crate::World::bond_overlapping`] / [`crate::World::add_bonds`].
    pub fn bonds(&self) -> Vec<Bond> {
        self.pairs
            .iter()
            .filter(|c| c.status != BondStatus::None)
            .map(|c| {
                let failure = match c.status {
                    BondStatus::Broken(f) => Some(f),
                    _ => None,
                };
                Bond {
                    i: c.i as usize,
                    j: c.j as usize,
                    u0: c.u0,
                    broken: failure.is_some(),
                    break_time: failure.map(|_| c.break_time),
                    failure,
                }
            })
            .collect()
    }

    /// Number of bonds ever made.
    pub fn bond_count(&self) -> usize {
        self.pairs
            .iter()
            .filter(|c| c.status != BondStatus::None)
            .count()
    }

    /// Number of broken bonds.
    pub fn broken_bond_count(&self) -> usize {
        self.pairs
            .iter()
            .filter(|c| matches!(c.status, BondStatus::Broken(_)))
            .count()
    }
}
