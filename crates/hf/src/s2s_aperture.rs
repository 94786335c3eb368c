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

/// The T2T channels that run along the crack between two grains of a broken pair that have come
/// apart, with their crack aperture \[m\]: `min(U0 + e·sin ω, opening_max)`, `e·sin ω` the gap
/// the shared edge spans across the flow. Once the faces separate, the contact line and its S2S
/// channel are gone and the gap is meshed by VPs whose Eq. 9 aperture `γ·e·sin ω` is 125×
/// smaller than the gap (measured: 0.37 µm for a 46 µm gap), so without this the crack's
/// conductance would drop ~10⁶× at separation; with it, the aperture continues the contact
/// crack's `U0 − U` past `U = 0`. `broken` lists the broken bonds `(i, j, U0 [m])`.
pub fn crack_gap_channels(
    mesh: &Mesh,
    broken: &[(usize, usize, f64)],
    opening_max: f64,
) -> Vec<(u32, f64)> {
    if broken.is_empty() {
        return Vec::new();
    }
    let pairs: std::collections::HashMap<(u32, u32), f64> = broken
        .iter()
        .map(|&(i, j, u0)| ((i.min(j) as u32, i.max(j) as u32), u0))
        .collect();
    // Grains each vertex lies on (arc vertices: one; contact-line ends: two).
    let mut owner = vec![[porenet::NONE; 2]; mesh.vxy.len()];
    let gs = &mesh.grain_seg;
    for s in 0..gs.grain.len() {
        for v in [gs.v0[s], gs.v1[s]] {
            let o = &mut owner[v as usize];
            if o[0] == porenet::NONE || o[0] == gs.grain[s] {
                o[0] = gs.grain[s];
            } else if o[1] == porenet::NONE {
                o[1] = gs.grain[s];
            }
        }
    }
    let t2t = &mesh.t2t;
    let mut out = Vec::new();
    for k in 0..t2t.vp_a.len() {
        let (oa, ob) = (owner[t2t.v0[k] as usize], owner[t2t.v1[k] as usize]);
        let u0 = oa
            .iter()
            .flat_map(|&a| ob.iter().map(move |&b| (a, b)))
            .filter(|&(a, b)| a != porenet::NONE && b != porenet::NONE && a != b)
            .find_map(|(a, b)| pairs.get(&(a.min(b), a.max(b))).copied());
        if let Some(u0) = u0 {
            let gap = t2t.edge[k] * t2t.omega[k].sin();
            out.push((k as u32, (u0 + gap).min(opening_max)));
        }
    }
    out
}
