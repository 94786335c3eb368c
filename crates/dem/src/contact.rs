//! What other crates see of a contact (partners, forces, overlap, contact line) and how the
//! world lists them.

use crate::bond::BondStatus;
use crate::geometry::{circle_chord, wall_chord};
use crate::walls::WallSide;
use serde::{Deserialize, Serialize};

/// The other side of a contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ContactPartner {
    /// Another grain (index larger than `a`).
    Particle(usize),
    /// A wall.
    Wall(WallSide),
}

/// A contact whose discs overlap (`U > 0`), bonded or not, loaded or not.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    /// Grain index.
    pub a: usize,
    /// The other grain (index > `a`) or the wall.
    pub b: ContactPartner,
    /// Normal force, compression positive \[N\]; negative only for an intact bond in tension.
    pub normal_force: f64,
    /// Shear force along the tangent `(−n_y, n_x)` acting on `a` \[N\] (0 for walls).
    pub shear_force: f64,
    /// Overlap `U` \[m\] (`Ra + Rb − distance`, or `R − distance to the wall`).
    pub overlap: f64,
    /// Overlap at bonding / seating `U0` \[m\]; 0 for a contact made after preparation.
    pub u0: f64,
    /// Normal stiffness `Kn` \[N/m\] (Eq. 3; `Ec·2R` for a wall).
    pub stiffness: f64,
    /// True while an intact bond holds the pair.
    pub bonded: bool,
    /// True if the pair was bonded and the bond has failed.
    pub broken: bool,
    /// Unit normal from `a` towards `b`.
    pub normal: [f64; 2],
    /// The contact line's end points \[m\]: the two circle–circle intersection points (on the
    /// radical line), or the two points where the wall cuts the disc. `chord[0]` lies on the
    /// `−t` side, `chord[1]` on the `+t` side, `t = (−n_y, n_x)`.
    pub chord: [[f64; 2]; 2],
}

impl Contact {
    /// Contact-line length \[m\].
    pub fn chord_length(&self) -> f64 {
        let dx = self.chord[1][0] - self.chord[0][0];
        let dy = self.chord[1][1] - self.chord[0][1];
        (dx * dx + dy * dy).sqrt()
    }
}

impl crate::world::World {
    /// Every contact whose discs overlap (`U > 0`), grain–grain (bonded or not, loaded or not)
    /// and grain–wall, with its contact line. Normal forces follow the contact law at the current
    /// positions; shear forces are those of the last step.
    pub fn contacts(&self) -> Vec<Contact> {
        let mut out = Vec::with_capacity(self.pairs.len());
        self.contacts_into(&mut out);
        out
    }

    /// As [`crate::World::contacts`], reusing `out`'s allocation.
    pub fn contacts_into(&self, out: &mut Vec<Contact>) {
        out.clear();
        let p = &self.particles;
        for c in &self.pairs {
            let (i, j) = (c.i as usize, c.j as usize);
            let (ri, rj) = (p.radius[i], p.radius[j]);
            let Some(ch) = circle_chord([p.x[i], p.y[i]], ri, [p.x[j], p.y[j]], rj) else {
                continue;
            };
            let kn = self.material.normal_stiffness(ri, rj);
            let mut fnormal = kn * (ch.overlap - c.u0);
            let bonded = c.status == BondStatus::Intact;
            if !bonded {
                fnormal = fnormal.max(0.0);
            }
            out.push(Contact {
                a: i,
                b: ContactPartner::Particle(j),
                normal_force: fnormal,
                shear_force: if ch.overlap > 0.0 { c.fs } else { 0.0 },
                overlap: ch.overlap,
                u0: c.u0,
                stiffness: kn,
                bonded,
                broken: matches!(c.status, BondStatus::Broken(_)),
                normal: ch.normal,
                chord: ch.ends,
            });
        }
        let kfac = self.wall_stiffness_factor * self.material.contact_modulus * 2.0;
        for w in &self.walls {
            for &c in &w.candidates {
                let i = c as usize;
                let r = p.radius[i];
                let d = w.side.distance(w.position, p.x[i], p.y[i]);
                let Some(ends) = wall_chord(w.side, w.position, [p.x[i], p.y[i]], r) else {
                    continue;
                };
                let u = r - d;
                let n = w.side.inward_normal();
                let f = kfac * r * (u - w.u0[i]);
                out.push(Contact {
                    a: i,
                    b: ContactPartner::Wall(w.side),
                    normal_force: if w.bonded[i] { f } else { f.max(0.0) },
                    shear_force: 0.0,
                    overlap: u,
                    u0: w.u0[i],
                    stiffness: kfac * r,
                    bonded: w.bonded[i],
                    broken: w.bond_break_time[i].is_finite(),
                    normal: [-n[0], -n[1]],
                    chord: ends,
                });
            }
        }
    }
}
