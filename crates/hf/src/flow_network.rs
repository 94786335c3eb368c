//! The adapter from a pore mesh (porenet) and the DEM contact forces (dem) to a flow network
//! (flow): channels, apertures and reservoir links (spec §2–§3).
//!
//! - T2T channels keep porenet's length and aperture `h = γ·e·sin ω` (Eq. 9).
//! - S2S channels join the VPs at the two ends of a contact line, length = contact-line length,
//!   aperture from Eq. 8 with `σn = Fn / (chord length · t)`, `Fn` the DEM normal force of the
//!   same pair (compressive positive). A mesh contact the DEM does not list carries no force
//!   (`σn = 0`). An S2S channel with a missing end (triple point, wall corner) joins nothing and
//!   is left out.
//! - A reservoir on a wall feeds every VP with a segment on that wall through a half channel: the
//!   T2T law applied to the wall segment as the shared edge and the VP centroid's distance to the
//!   wall as the length (`ω = 90°`, `h = γ·e`, `L = d`). The injection slot feeds the VP
//!   segments inside it the same way, and the S2S channels of bottom-wall contacts that cover it
//!   (porenet's `slot_s2s`) through half their length, with their Eq. 8 aperture.
//! - With `network.crack_opening`, a broken pair's S2S aperture is `max(Eq. 8, U0 − U)`
//!   (`crate::s2s_aperture`).
//!
//! Every aperture is linear in `γ` or `β`, so doubling both doubles every aperture exactly (a
//! test relies on it).

use dem::{Contact, ContactPartner, WallSide};
use flow::{Channels, Links, Network, Reservoir};
use porenet::{Mesh, Partner, Wall, Walls, NONE};

use crate::error::HfError;
use crate::s2s_aperture::{contact_opening, S2sAperture};

/// Where a reservoir is connected to the pore space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ReservoirSite {
    /// The whole of one wall (a permeability test's top or bottom).
    Wall(Wall),
    /// The injection slot on the bottom wall (its segment, and the wall contacts covering it).
    Slot,
}

/// A fixed-pressure reservoir and where it connects.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SiteReservoir {
    /// Pressure, temperature and liquid fraction it delivers.
    pub reservoir: Reservoir,
    /// Where it feeds the pore space.
    pub site: ReservoirSite,
}

/// Where a link's aperture comes from, so it can be refreshed with the contact stresses.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
enum LinkSource {
    /// A VP–wall segment: `h = γ·e`, fixed between remeshes.
    Segment,
    /// Half of an S2S channel of a slot contact: Eq. 8 of that contact.
    S2s(u32),
}

/// A flow network built from a mesh, with the maps back to the mesh.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PoreNetwork {
    /// The flow network (channels: T2T first, then the S2S channels kept).
    pub network: Network,
    /// Number of T2T channels (network channels `0..n_t2t`).
    pub n_t2t: usize,
    /// Mesh S2S channel of network channel `n_t2t + k`.
    pub s2s_of_channel: Vec<u32>,
    /// Normal stress `σn` of each mesh contact, Pa (compressive positive), at the last update.
    pub contact_stress: Vec<f64>,
    /// Opening `U0 − U` of each broken mesh contact, m (0 for the rest), at the last update.
    pub contact_opening: Vec<f64>,
    /// T2T channels along a separated crack and their crack aperture, m
    /// ([`PoreNetwork::open_crack_gaps`]); the channel's aperture is the larger of it and
    /// Eq. 9's.
    pub t2t_crack: Vec<(u32, f64)>,
    link_source: Vec<LinkSource>,
    /// Per DEM contact (by its index in the list of the last update), the mesh contact it
    /// matched: the next update tries it first ([`porenet::ContactList::find_hinted`]); the
    /// binary searches were 2.4 % of a step of the main job. A cache: not checkpointed.
    #[serde(skip)]
    contact_hint: Vec<u32>,
}

/// The mesh contact matching a DEM contact's pair, if the mesh has it.
pub(crate) fn mesh_contact(mesh: &Mesh, c: &Contact) -> Option<usize> {
    mesh_contact_hinted(mesh, c, usize::MAX)
}

/// [`mesh_contact`], trying mesh contact `hint` first.
fn mesh_contact_hinted(mesh: &Mesh, c: &Contact, hint: usize) -> Option<usize> {
    let partner = match c.b {
        ContactPartner::Particle(j) => Partner::Grain(j as u32),
        ContactPartner::Wall(side) => Partner::Wall(match side {
            WallSide::Left => Wall::Left,
            WallSide::Right => Wall::Right,
            WallSide::Bottom => Wall::Bottom,
            WallSide::Top => Wall::Top,
        }),
    };
    mesh.contacts.find_hinted(c.a as u32, partner, hint)
}

/// Normal stress of every mesh contact, Pa: `σn = Fn / (chord length · t)` of the DEM contact of
/// the same pair (spec §2), 0 where the DEM lists none or the chord has no length.
pub fn contact_normal_stress(mesh: &Mesh, contacts: &[Contact], thickness: f64) -> Vec<f64> {
    contact_normal_stress_hinted(mesh, contacts, thickness, &mut Vec::new())
}

/// [`contact_normal_stress`], with `hint[i]` the mesh contact DEM contact `i` matched last
/// time (tried first, then updated; [`u32::MAX`] for none).
fn contact_normal_stress_hinted(
    mesh: &Mesh,
    contacts: &[Contact],
    thickness: f64,
    hint: &mut Vec<u32>,
) -> Vec<f64> {
    hint.resize(contacts.len(), u32::MAX);
    let mut sigma = vec![0.0; mesh.contacts.len()];
    for (c, h) in contacts.iter().zip(hint.iter_mut()) {
        let found = mesh_contact_hinted(mesh, c, *h as usize);
        *h = found.map_or(u32::MAX, |k| k as u32);
        if let Some(k) = found {
            let l = c.chord_length();
            if l > 0.0 {
                sigma[k] = c.normal_force / (l * thickness);
            }
        }
    }
    sigma
}

/// Distance of point `p` to wall `w` of `walls`, m.
fn wall_distance(walls: &Walls, w: Wall, p: [f64; 2]) -> f64 {
    match w {
        Wall::Left => p[0] - walls.x_min,
        Wall::Right => walls.x_max - p[0],
        Wall::Bottom => p[1] - walls.y_min,
        Wall::Top => walls.y_max - p[1],
    }
}

impl PoreNetwork {
    /// Builds the network of `mesh` (whose T2T apertures were made with `aperture.law.gamma`)
    /// with the S2S apertures from the DEM `contacts`, thickness `t` \[m\], and the `reservoirs`.
    pub fn build(
        mesh: &Mesh,
        walls: &Walls,
        contacts: &[Contact],
        aperture: &S2sAperture,
        thickness: f64,
        reservoirs: &[SiteReservoir],
    ) -> Result<PoreNetwork, HfError> {
        let law = &aperture.law;
        law.validate()?;
        let sigma = contact_normal_stress(mesh, contacts, thickness);
        let opening = contact_opening(mesh, contacts);
        let s2s_h = |c: u32| aperture.of(sigma[c as usize], opening[c as usize]);
        let t2t = &mesh.t2t;
        let n_t2t = t2t.vp_a.len();
        let mut ch = Channels {
            vp_a: t2t.vp_a.clone(),
            vp_b: t2t.vp_b.clone(),
            length: t2t.length.clone(),
            aperture: t2t.aperture.clone(),
        };
        let s2s = &mesh.s2s;
        // The heat graph's channel order (crate::heat_graph): its advection uses these fluxes
        // index by index.
        let s2s_of_channel = crate::heat_graph::network_s2s(mesh);
        for &k in &s2s_of_channel {
            let k = k as usize;
            let (a, b) = (s2s.vp_a[k], s2s.vp_b[k]);
            ch.vp_a.push(a);
            ch.vp_b.push(b);
            ch.length.push(s2s.length[k]);
            ch.aperture.push(s2s_h(s2s.contact[k]));
        }
        let mut links = Links::default();
        let mut link_source = Vec::new();
        for (r, sr) in reservoirs.iter().enumerate() {
            let seg = &mesh.vp_wall;
            for s in 0..seg.cell.len() {
                let on_site = match sr.site {
                    ReservoirSite::Wall(w) => seg.wall[s] == w,
                    ReservoirSite::Slot => seg.in_slot[s],
                };
                if !on_site {
                    continue;
                }
                let vp = seg.cell[s];
                let e = mesh.seg_length(seg.v0[s], seg.v1[s]);
                let d = wall_distance(walls, seg.wall[s], mesh.vp_centroid(vp as usize));
                if e <= 0.0 || d <= 0.0 {
                    continue;
                }
                links.vp.push(vp);
                links.reservoir.push(r as u32);
                links.length.push(d);
                links.aperture.push(law.gamma * e);
                link_source.push(LinkSource::Segment);
            }
            if sr.site == ReservoirSite::Slot {
                for &k in &mesh.slot_s2s {
                    let ku = k as usize;
                    let h = s2s_h(s2s.contact[ku]);
                    for vp in [s2s.vp_a[ku], s2s.vp_b[ku]] {
                        if vp == NONE || s2s.length[ku] <= 0.0 {
                            continue;
                        }
                        links.vp.push(vp);
                        links.reservoir.push(r as u32);
                        links.length.push(0.5 * s2s.length[ku]);
                        links.aperture.push(h);
                        link_source.push(LinkSource::S2s(k));
                    }
                }
            }
        }
        let network = Network::new(
            mesh.n_vp(),
            thickness,
            ch,
            reservoirs.iter().map(|r| r.reservoir).collect(),
            links,
        )?;
        Ok(PoreNetwork {
            network,
            n_t2t,
            s2s_of_channel,
            contact_stress: sigma,
            contact_opening: opening,
            t2t_crack: Vec::new(),
            link_source,
            contact_hint: Vec::new(),
        })
    }

    /// With `network.crack_opening`: the T2T channels along the gap of a separated broken pair
    /// take the crack aperture (`crate::s2s_aperture::crack_gap_channels`; `broken` lists the
    /// broken bonds `(i, j, U0 [m])`). Call after [`PoreNetwork::build`]; kept until the next
    /// build (the T2T topology changes only at a remesh, and a pair separates only through
    /// one).
    pub fn open_crack_gaps(
        &mut self,
        mesh: &Mesh,
        broken: &[(usize, usize, f64)],
        aperture: &S2sAperture,
    ) -> Result<(), HfError> {
        if !aperture.crack_opening {
            return Ok(());
        }
        self.t2t_crack =
            crate::s2s_aperture::crack_gap_channels(mesh, broken, aperture.opening_max);
        if self.t2t_crack.is_empty() {
            return Ok(());
        }
        let mut h = self.network.apertures().to_vec();
        for &(k, hc) in &self.t2t_crack {
            h[k as usize] = h[k as usize].max(hc);
        }
        self.network.set_apertures(&h)?;
        Ok(())
    }

    /// Refreshes the S2S apertures (channels and slot links) from new DEM contact forces on the
    /// same mesh (step 4 of Fig. 5). T2T apertures are geometric and were set by the mesh.
    pub fn update_apertures(
        &mut self,
        mesh: &Mesh,
        contacts: &[Contact],
        aperture: &S2sAperture,
    ) -> Result<(), HfError> {
        let t = self.network.thickness();
        self.contact_stress =
            contact_normal_stress_hinted(mesh, contacts, t, &mut self.contact_hint);
        self.contact_opening = contact_opening(mesh, contacts);
        let (sigma, opening) = (&self.contact_stress, &self.contact_opening);
        let s2s_h = |c: u32| aperture.of(sigma[c as usize], opening[c as usize]);
        let mut h = self.network.apertures().to_vec();
        h[..self.n_t2t].copy_from_slice(&mesh.t2t.aperture);
        for &(k, hc) in &self.t2t_crack {
            h[k as usize] = h[k as usize].max(hc);
        }
        for (i, &k) in self.s2s_of_channel.iter().enumerate() {
            let c = mesh.s2s.contact[k as usize];
            h[self.n_t2t + i] = s2s_h(c);
        }
        self.network.set_apertures(&h)?;
        let mut lh = self.network.link_apertures().to_vec();
        let mut changed = false;
        for (l, src) in self.link_source.iter().enumerate() {
            if let LinkSource::S2s(k) = *src {
                let c = mesh.s2s.contact[k as usize];
                let v = s2s_h(c);
                if v != lh[l] {
                    lh[l] = v;
                    changed = true;
                }
            }
        }
        if changed {
            // In place: same topology, lengths and indices (the implicit solver's pattern and
            // symbolic factorisation still fit); rebuilding the network cost ~0.9 M of 3.9 M
            // instructions of a small coupled step.
            self.network.set_link_apertures(&lh)?;
        }
        Ok(())
    }
}
