//! The flow network as plain arrays: channels between virtual pores (SoA), fixed-pressure
//! reservoirs and their links to virtual pores. Walls are zero-flux: they simply have no link.
//!
//! Sign convention used everywhere in the crate: a channel flux is positive from `vp_a` to
//! `vp_b`; a link flux is positive from the reservoir into its VP.

use crate::error::{non_negative_f, positive, positive_f, FlowError};
use serde::{Deserialize, Serialize};

/// A fixed-pressure boundary (the injection slot, or the top/bottom of a permeability test).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reservoir {
    /// Pressure \[Pa\].
    pub pressure: f64,
    /// Temperature \[K\].
    pub temperature: f64,
    /// Liquid volume fraction of the fluid it delivers [-] (1 for the injection slot).
    pub alpha_q: f64,
}

/// The channel graph with geometry. Build with [`Network::new`]; apertures can be updated each
/// step with [`Network::set_apertures`] (the topology is then unchanged).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Network {
    n_vp: usize,
    thickness: f64,
    ch_a: Vec<u32>,
    ch_b: Vec<u32>,
    ch_length: Vec<f64>,
    ch_aperture: Vec<f64>,
    /// t/L per channel [-] (hot-path cache).
    ch_t_over_l: Vec<f64>,
    reservoirs: Vec<Reservoir>,
    link_vp: Vec<u32>,
    link_reservoir: Vec<u32>,
    link_length: Vec<f64>,
    link_aperture: Vec<f64>,
    link_t_over_l: Vec<f64>,
    /// CSR adjacency VP → channels: entry `2c + 1` if the VP is `b` (flux enters), `2c` if `a`.
    adj_ptr: Vec<u32>,
    adj: Vec<u32>,
    /// CSR VP → links.
    vlink_ptr: Vec<u32>,
    vlink: Vec<u32>,
}

/// Channels as structure-of-arrays input to [`Network::new`].
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Channels {
    /// First VP of each channel.
    pub vp_a: Vec<u32>,
    /// Second VP of each channel.
    pub vp_b: Vec<u32>,
    /// Channel length L \[m\] (centroid distance for T2T, contact-line length for S2S).
    pub length: Vec<f64>,
    /// Hydraulic aperture h \[m\] (Eq. 9 for T2T, Eq. 8 for S2S). 0 closes the channel.
    pub aperture: Vec<f64>,
}

/// Reservoir–VP links as structure-of-arrays input to [`Network::new`].
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Links {
    /// The VP each link feeds.
    pub vp: Vec<u32>,
    /// The reservoir index.
    pub reservoir: Vec<u32>,
    /// Link length L \[m\].
    pub length: Vec<f64>,
    /// Link aperture h \[m\].
    pub aperture: Vec<f64>,
}

impl Network {
    /// Validates and builds the network. `thickness` is the out-of-plane depth t \[m\]
    /// (spec: `t = 2·R_max`), shared by every channel.
    pub fn new(
        n_vp: usize,
        thickness: f64,
        channels: Channels,
        reservoirs: Vec<Reservoir>,
        links: Links,
    ) -> Result<Self, FlowError> {
        positive("network.thickness", thickness)?;
        if n_vp == 0 {
            return Err(FlowError::InvalidInput {
                field: "network.n_vp".into(),
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        if n_vp >= u32::MAX as usize / 2 {
            return Err(FlowError::InvalidInput {
                field: "network.n_vp".into(),
                value: n_vp as f64,
                reason: "too many VPs for u32 indices",
            });
        }
        let nc = channels.vp_a.len();
        for (name, len) in [
            ("channels.vp_b", channels.vp_b.len()),
            ("channels.length", channels.length.len()),
            ("channels.aperture", channels.aperture.len()),
        ] {
            if len != nc {
                return Err(FlowError::LengthMismatch {
                    field: name,
                    got: len,
                    expected: nc,
                });
            }
        }
        for c in 0..nc {
            let (a, b) = (channels.vp_a[c] as usize, channels.vp_b[c] as usize);
            if a >= n_vp {
                return Err(FlowError::BadIndex {
                    field: format!("channel[{c}].vp_a"),
                    index: a,
                    count: n_vp,
                });
            }
            if b >= n_vp {
                return Err(FlowError::BadIndex {
                    field: format!("channel[{c}].vp_b"),
                    index: b,
                    count: n_vp,
                });
            }
            if a == b {
                return Err(FlowError::InvalidInput {
                    field: format!("channel[{c}].vp_b"),
                    value: b as f64,
                    reason: "a channel must join two different VPs",
                });
            }
            positive_f(|| format!("channel[{c}].length"), channels.length[c])?;
            non_negative_f(|| format!("channel[{c}].aperture"), channels.aperture[c])?;
        }
        for (r, res) in reservoirs.iter().enumerate() {
            positive_f(|| format!("reservoir[{r}].pressure"), res.pressure)?;
            positive_f(|| format!("reservoir[{r}].temperature"), res.temperature)?;
            if !(res.alpha_q >= 0.0 && res.alpha_q <= 1.0) {
                return Err(FlowError::InvalidInput {
                    field: format!("reservoir[{r}].alpha_q"),
                    value: res.alpha_q,
                    reason: "must be in [0, 1]",
                });
            }
        }
        let nl = links.vp.len();
        for (name, len) in [
            ("links.reservoir", links.reservoir.len()),
            ("links.length", links.length.len()),
            ("links.aperture", links.aperture.len()),
        ] {
            if len != nl {
                return Err(FlowError::LengthMismatch {
                    field: name,
                    got: len,
                    expected: nl,
                });
            }
        }
        for l in 0..nl {
            if links.vp[l] as usize >= n_vp {
                return Err(FlowError::BadIndex {
                    field: format!("link[{l}].vp"),
                    index: links.vp[l] as usize,
                    count: n_vp,
                });
            }
            if links.reservoir[l] as usize >= reservoirs.len() {
                return Err(FlowError::BadIndex {
                    field: format!("link[{l}].reservoir"),
                    index: links.reservoir[l] as usize,
                    count: reservoirs.len(),
                });
            }
            positive_f(|| format!("link[{l}].length"), links.length[l])?;
            non_negative_f(|| format!("link[{l}].aperture"), links.aperture[l])?;
        }
        // CSR adjacency in channel order (fixed order → deterministic sums).
        let mut deg = vec![0u32; n_vp + 1];
        for c in 0..nc {
            deg[channels.vp_a[c] as usize + 1] += 1;
            deg[channels.vp_b[c] as usize + 1] += 1;
        }
        for i in 0..n_vp {
            deg[i + 1] += deg[i];
        }
        let adj_ptr = deg.clone();
        let mut fill = deg;
        let mut adj = vec![0u32; 2 * nc];
        for c in 0..nc {
            let a = channels.vp_a[c] as usize;
            let b = channels.vp_b[c] as usize;
            adj[fill[a] as usize] = 2 * c as u32;
            fill[a] += 1;
            adj[fill[b] as usize] = 2 * c as u32 + 1;
            fill[b] += 1;
        }
        let mut ldeg = vec![0u32; n_vp + 1];
        for l in 0..nl {
            ldeg[links.vp[l] as usize + 1] += 1;
        }
        for i in 0..n_vp {
            ldeg[i + 1] += ldeg[i];
        }
        let vlink_ptr = ldeg.clone();
        let mut lfill = ldeg;
        let mut vlink = vec![0u32; nl];
        for l in 0..nl {
            let v = links.vp[l] as usize;
            vlink[lfill[v] as usize] = l as u32;
            lfill[v] += 1;
        }
        let ch_t_over_l = channels.length.iter().map(|&l| thickness / l).collect();
        let link_t_over_l = links.length.iter().map(|&l| thickness / l).collect();
        Ok(Self {
            n_vp,
            thickness,
            ch_a: channels.vp_a,
            ch_b: channels.vp_b,
            ch_length: channels.length,
            ch_aperture: channels.aperture,
            ch_t_over_l,
            reservoirs,
            link_vp: links.vp,
            link_reservoir: links.reservoir,
            link_length: links.length,
            link_aperture: links.aperture,
            link_t_over_l,
            adj_ptr,
            adj,
            vlink_ptr,
            vlink,
        })
    }

    /// Number of virtual pores.
    pub fn n_vp(&self) -> usize {
        self.n_vp
    }
    /// Number of channels.
    pub fn n_channels(&self) -> usize {
        self.ch_a.len()
    }
    /// Number of reservoir links.
    pub fn n_links(&self) -> usize {
        self.link_vp.len()
    }
    /// Out-of-plane thickness t \[m\].
    pub fn thickness(&self) -> f64 {
        self.thickness
    }
    /// First VP of each channel.
    pub fn vp_a(&self) -> &[u32] {
        &self.ch_a
    }
    /// Second VP of each channel.
    pub fn vp_b(&self) -> &[u32] {
        &self.ch_b
    }
    /// Channel lengths \[m\].
    pub fn lengths(&self) -> &[f64] {
        &self.ch_length
    }
    /// Channel apertures \[m\].
    pub fn apertures(&self) -> &[f64] {
        &self.ch_aperture
    }
    /// t/L per channel.
    pub(crate) fn t_over_l(&self) -> &[f64] {
        &self.ch_t_over_l
    }
    /// Reservoirs.
    pub fn reservoirs(&self) -> &[Reservoir] {
        &self.reservoirs
    }
    /// Link VPs.
    pub fn link_vp(&self) -> &[u32] {
        &self.link_vp
    }
    /// Link reservoirs.
    pub fn link_reservoir(&self) -> &[u32] {
        &self.link_reservoir
    }
    /// Link lengths \[m\].
    pub fn link_lengths(&self) -> &[f64] {
        &self.link_length
    }
    /// Link apertures \[m\].
    pub fn link_apertures(&self) -> &[f64] {
        &self.link_aperture
    }
    pub(crate) fn link_t_over_l(&self) -> &[f64] {
        &self.link_t_over_l
    }
    /// CSR adjacency (`ptr`, entries `2c + side`, side 1 if the VP is `vp_b`).
    pub(crate) fn adjacency(&self) -> (&[u32], &[u32]) {
        (&self.adj_ptr, &self.adj)
    }
    /// CSR VP → links.
    pub(crate) fn vp_links(&self) -> (&[u32], &[u32]) {
        (&self.vlink_ptr, &self.vlink)
    }

    /// Replaces every channel aperture \[m\] (e.g. Eq. 8 from new contact stresses); validated
    /// (finite, ≥ 0), the network is unchanged on error.
    pub fn set_apertures(&mut self, apertures: &[f64]) -> Result<(), FlowError> {
        check_apertures("apertures", "channel", apertures, self.ch_a.len())?;
        self.ch_aperture.copy_from_slice(apertures);
        Ok(())
    }

    /// Replaces every reservoir-link aperture \[m\] (e.g. Eq. 8 of the slot contacts); validated
    /// like [`Network::set_apertures`]. With it a coupled run refreshes the geometry in place
    /// instead of rebuilding the network (topology, lengths and CSR indices are unchanged).
    pub fn set_link_apertures(&mut self, apertures: &[f64]) -> Result<(), FlowError> {
        check_apertures("link_apertures", "link", apertures, self.link_vp.len())?;
        self.link_aperture.copy_from_slice(apertures);
        Ok(())
    }

    /// Replaces one reservoir's pressure, temperature and liquid fraction; validated.
    pub fn set_reservoir(&mut self, index: usize, reservoir: Reservoir) -> Result<(), FlowError> {
        if index >= self.reservoirs.len() {
            return Err(FlowError::BadIndex {
                field: "reservoir".into(),
                index,
                count: self.reservoirs.len(),
            });
        }
        positive_f(
            || format!("reservoir[{index}].pressure"),
            reservoir.pressure,
        )?;
        positive(
            &format!("reservoir[{index}].temperature"),
            reservoir.temperature,
        )?;
        if !(reservoir.alpha_q >= 0.0 && reservoir.alpha_q <= 1.0) {
            return Err(FlowError::InvalidInput {
                field: format!("reservoir[{index}].alpha_q"),
                value: reservoir.alpha_q,
                reason: "must be in [0, 1]",
            });
        }
        self.reservoirs[index] = reservoir;
        Ok(())
    }

    /// True if `other` has the same channel and link topology (same VP pairs in the same order):
    /// the implicit solver's symbolic factorisation can then be reused.
    pub fn same_topology(&self, other: &Network) -> bool {
        self.n_vp == other.n_vp
            && self.ch_a == other.ch_a
            && self.ch_b == other.ch_b
            && self.link_vp == other.link_vp
    }
}

/// Length and finite-and-non-negative check of an aperture array, one branch-free pass; the
/// field name of the first bad entry is formatted only on failure.
fn check_apertures(
    field: &'static str,
    item: &'static str,
    h: &[f64],
    expected: usize,
) -> Result<(), FlowError> {
    if h.len() != expected {
        return Err(FlowError::LengthMismatch {
            field,
            got: h.len(),
            expected,
        });
    }
    let ok = |x: f64| x.is_finite() && x >= 0.0;
    if !h.iter().fold(true, |a, &x| a & ok(x)) {
        let c = h.iter().position(|&x| !ok(x)).unwrap_or(0);
        non_negative_f(|| format!("{item}[{c}].aperture"), h[c])?;
    }
    Ok(())
}
