//! The aperture of an S2S channel from its contact (spec §2): Eq. 8 of the contact's normal
//! stress, and, with `network.crack_opening`, a broken pair's opening `U0 − U`.

use dem::Contact;
use flow::ApertureLaw;
use porenet::Mesh;

use crate::flow_network::mesh_contact;

/// How S2S apertures follow the contacts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct S2sAperture {
    /// Eq. 8 (and Eq. 9's `γ` for the reservoir half channels).
    pub law: ApertureLaw,
    /// A broken pair's aperture is `max(Eq. 8, U0 − U)` \[m\] (spec §2's optional switch; off
    /// in the paper).
    pub crack_opening: bool,
    /// The largest aperture an opening gives \[m\] (`network.crack_opening_max`).
    pub opening_max: f64,
}

impl S2sAperture {
    /// The aperture \[m\] of a contact with normal stress `sigma` \[Pa, compressive positive\]
    /// and opening `opening` \[m\] (0 unless broken and opened), the opening capped at
    /// `opening_max`.
    pub fn of(&self, sigma: f64, opening: f64) -> f64 {
        let h = self.law.s2s(sigma);
        if self.crack_opening {
            h.max(opening.min(self.opening_max))
        } else {
            h
        }
    }
}

/// Opening of every mesh contact \[m\]: `max(0, U0 − U)` for a DEM pair whose bond has broken
/// (it no longer carries the bond's overlap, so the faces stand `U0 − U` apart from where the
/// bond held them), 0 for the rest.
pub fn contact_opening(mesh: &Mesh, contacts: &[Contact]) -> Vec<f64> {
    let mut opening = vec![0.0; mesh.contacts.len()];
    for c in contacts.iter().filter(|c| c.broken) {
        if let Some(k) = mesh_contact(mesh, c) {
            opening[k] = (c.u0 - c.overlap).max(0.0);
        }
    }
    opening
}
