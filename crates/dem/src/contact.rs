//! What other crates see of a contact: partners, forces, overlap and its contact line.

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
