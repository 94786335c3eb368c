//! The fluid state of the virtual pores (spec §3.2): volume, masses and temperature are the
//! primary variables; pressure, fractions, densities and compressibilities are derived by the
//! phase split. Also the per-channel mass fluxes the heat solver needs.

use crate::eos::Branch;
use crate::error::{non_negative, positive, FlowError};
use crate::fluids::Fluids;
use crate::network::{Network, Reservoir};
use crate::phase_split::{phase_split, EdgeState, PhaseSplit};

/// Counts of edge states met by phase splits (spec §3.2: clamped states are counted).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EdgeCounts {
    /// Empty VPs (no mass).
    pub empty: u64,
    /// Liquid-only VPs clamped at the vapour pressure.
    pub cavitating: u64,
    /// Two-phase VPs with the liquid below its vapour pressure.
    pub metastable_liquid: u64,
    /// Two-phase VPs with the liquid clamped at its spinodal.
    pub spinodal_clamp: u64,
    /// VPs with the liquid above its critical temperature.
    pub supercritical: u64,
    /// Outgoing phase fluxes scaled down by the implicit positivity limiter.
    pub limited_fluxes: u64,
}

impl EdgeCounts {
    /// Adds one phase-split outcome.
    #[inline]
    pub fn add(&mut self, e: EdgeState) {
        match e {
            EdgeState::Normal => {}
            EdgeState::Empty => self.empty += 1,
            EdgeState::Cavitating => self.cavitating += 1,
            EdgeState::MetastableLiquid => self.metastable_liquid += 1,
            EdgeState::SpinodalClamp => self.spinodal_clamp += 1,
            EdgeState::Supercritical => self.supercritical += 1,
        }
    }
}

/// Fluid state of every VP plus the channel mass fluxes of the last step. All arrays are SoA
/// `Vec<f64>` indexed by VP (length `n_vp`) or by channel / link.
#[derive(Clone, Debug, PartialEq)]
pub struct FlowState {
    /// Simulated time [s].
    pub time: f64,
    /// VP volume V [m³] (area · t); advanced by `dvdt` in each step (Eq. 25).
    pub volume: Vec<f64>,
    /// dV/dt [m³/s] from the moving mesh.
    pub dvdt: Vec<f64>,
    /// Liquid mass m_q [kg].
    pub m_q: Vec<f64>,
    /// Gas mass m_p [kg].
    pub m_p: Vec<f64>,
    /// Temperature T [K] (set by the heat solver).
    pub temperature: Vec<f64>,
    /// Pressure P [Pa] (derived).
    pub pressure: Vec<f64>,
    /// Liquid volume fraction α_q (derived).
    pub alpha_q: Vec<f64>,
    /// Gas volume fraction α_p = 1 − α_q (derived, carried separately for precision).
    pub alpha_p: Vec<f64>,
    /// Liquid density ρ_q [kg/m³] (derived; 0 if absent).
    pub rho_q: Vec<f64>,
    /// Gas density ρ_p [kg/m³] (derived; 0 if absent).
    pub rho_p: Vec<f64>,
    /// Mixture bulk modulus K [Pa] (derived).
    pub bulk_modulus: Vec<f64>,
    /// V·∂P/∂m_q [Pa·m³/kg] (derived).
    pub dp_dm_q: Vec<f64>,
    /// V·∂P/∂m_p [Pa·m³/kg] (derived).
    pub dp_dm_p: Vec<f64>,
    /// Current edge state of each VP.
    pub edge: Vec<EdgeState>,
    /// Cumulative edge-state counts over all phase splits done.
    pub counts: EdgeCounts,
    /// Liquid mass flux of the last (sub-)step per channel [kg/s], positive from `vp_a` to `vp_b`.
    pub flux_q: Vec<f64>,
    /// Gas mass flux of the last (sub-)step per channel [kg/s], same sign convention.
    pub flux_p: Vec<f64>,
    /// Liquid mass flux per link [kg/s], positive from the reservoir into the VP.
    pub link_flux_q: Vec<f64>,
    /// Gas mass flux per link [kg/s], positive into the VP.
    pub link_flux_p: Vec<f64>,
    /// Liquid mass carried through each channel since the last [`FlowState::reset_transport`]
    /// [kg], a→b positive: exactly what the mass update used (for the heat solver's advection).
    pub transported_q: Vec<f64>,
    /// Gas mass carried through each channel since the last reset [kg].
    pub transported_p: Vec<f64>,
    /// Liquid mass carried through each link since the last reset [kg], into the VP positive.
    pub link_transported_q: Vec<f64>,
    /// Gas mass carried through each link since the last reset [kg].
    pub link_transported_p: Vec<f64>,
    /// Time covered by the transported masses [s].
    pub transport_time: f64,
    /// Cumulative liquid mass that entered from reservoirs [kg] (negative if it left).
    pub injected_q: f64,
    /// Cumulative gas mass that entered from reservoirs [kg].
    pub injected_p: f64,
}

impl FlowState {
    /// Builds a state from masses; runs the phase split of every VP.
    pub fn from_masses(
        net: &Network,
        fluids: &Fluids,
        volume: Vec<f64>,
        dvdt: Vec<f64>,
        m_q: Vec<f64>,
        m_p: Vec<f64>,
        temperature: Vec<f64>,
    ) -> Result<Self, FlowError> {
        let n = net.n_vp();
        for (name, len) in [
            ("volume", volume.len()),
            ("dvdt", dvdt.len()),
            ("m_q", m_q.len()),
            ("m_p", m_p.len()),
            ("temperature", temperature.len()),
        ] {
            if len != n {
                return Err(FlowError::LengthMismatch {
                    field: name,
                    got: len,
                    expected: n,
                });
            }
        }
        for i in 0..n {
            positive(&format!("volume[{i}]"), volume[i])?;
            non_negative(&format!("m_q[{i}]"), m_q[i])?;
            non_negative(&format!("m_p[{i}]"), m_p[i])?;
            positive(&format!("temperature[{i}]"), temperature[i])?;
            if !dvdt[i].is_finite() {
                return Err(FlowError::InvalidInput {
                    field: format!("dvdt[{i}]"),
                    value: dvdt[i],
                    reason: "must be finite",
                });
            }
        }
        let nc = net.n_channels();
        let nl = net.n_links();
        let mut s = Self {
            time: 0.0,
            volume,
            dvdt,
            m_q,
            m_p,
            temperature,
            pressure: vec![0.0; n],
            alpha_q: vec![1.0; n],
            alpha_p: vec![0.0; n],
            rho_q: vec![0.0; n],
            rho_p: vec![0.0; n],
            bulk_modulus: vec![0.0; n],
            dp_dm_q: vec![0.0; n],
            dp_dm_p: vec![0.0; n],
            edge: vec![EdgeState::Normal; n],
            counts: EdgeCounts::default(),
            flux_q: vec![0.0; nc],
            flux_p: vec![0.0; nc],
            link_flux_q: vec![0.0; nl],
            link_flux_p: vec![0.0; nl],
            transported_q: vec![0.0; nc],
            transported_p: vec![0.0; nc],
            link_transported_q: vec![0.0; nl],
            link_transported_p: vec![0.0; nl],
            transport_time: 0.0,
            injected_q: 0.0,
            injected_p: 0.0,
        };
        s.update_eos(fluids)?;
        Ok(s)
    }

    /// Builds a state from a pressure, a liquid volume fraction and a temperature per VP
    /// (masses `m_k = α_k·V·ρ_k(P, T)`), then runs the phase split (which returns the same
    /// pressure to the split tolerance).
    pub fn from_pressure(
        net: &Network,
        fluids: &Fluids,
        volume: Vec<f64>,
        dvdt: Vec<f64>,
        pressure: &[f64],
        alpha_q: &[f64],
        temperature: Vec<f64>,
    ) -> Result<Self, FlowError> {
        let n = net.n_vp();
        for (name, len) in [
            ("pressure", pressure.len()),
            ("alpha_q", alpha_q.len()),
            ("volume", volume.len()),
            ("temperature", temperature.len()),
        ] {
            if len != n {
                return Err(FlowError::LengthMismatch {
                    field: name,
                    got: len,
                    expected: n,
                });
            }
        }
        let mut m_q = vec![0.0; n];
        let mut m_p = vec![0.0; n];
        for i in 0..n {
            positive(&format!("pressure[{i}]"), pressure[i])?;
            positive(&format!("temperature[{i}]"), temperature[i])?;
            if !(alpha_q[i] >= 0.0 && alpha_q[i] <= 1.0) {
                return Err(FlowError::InvalidInput {
                    field: format!("alpha_q[{i}]"),
                    value: alpha_q[i],
                    reason: "must be in [0, 1]",
                });
            }
            if alpha_q[i] > 0.0 {
                m_q[i] = alpha_q[i]
                    * volume[i]
                    * fluids
                        .liquid
                        .density(pressure[i], temperature[i], Branch::Liquid)?;
            }
            if alpha_q[i] < 1.0 {
                m_p[i] = (1.0 - alpha_q[i])
                    * volume[i]
                    * fluids
                        .gas
                        .density(pressure[i], temperature[i], Branch::Gas)?;
            }
        }
        let mut s = Self::from_masses(net, fluids, volume, dvdt, m_q, m_p, temperature)?;
        s.counts = EdgeCounts::default();
        Ok(s)
    }

    /// Number of VPs.
    pub fn n_vp(&self) -> usize {
        self.m_q.len()
    }

    /// Recomputes pressure, fractions and densities of every VP from masses, volume and
    /// temperature (after a remesh transfer or a temperature change).
    pub fn update_eos(&mut self, fluids: &Fluids) -> Result<(), FlowError> {
        for i in 0..self.n_vp() {
            let s = self.split_vp(fluids, i)?;
            self.store(i, &s);
        }
        Ok(())
    }

    /// Phase split of VP `i` from its current masses, volume and temperature (warm-started).
    pub(crate) fn split_vp(&self, fluids: &Fluids, i: usize) -> Result<PhaseSplit, FlowError> {
        phase_split(
            fluids,
            self.m_q[i],
            self.m_p[i],
            self.volume[i],
            self.temperature[i],
            (self.alpha_q[i], self.alpha_p[i]),
        )
        .map_err(|f| self.bad_state(i, f.describe()))
    }

    /// The error for VP `i` in `state`.
    pub(crate) fn bad_state(&self, i: usize, state: &'static str) -> FlowError {
        FlowError::BadState {
            vp: i,
            state,
            m_q: self.m_q[i],
            m_p: self.m_p[i],
            volume: self.volume[i],
            temperature: self.temperature[i],
        }
    }

    /// Stores a phase split into VP `i` and counts its edge state.
    #[inline]
    pub(crate) fn store(&mut self, i: usize, s: &PhaseSplit) {
        self.pressure[i] = s.pressure;
        self.alpha_q[i] = s.alpha_q;
        self.alpha_p[i] = s.alpha_p;
        self.rho_q[i] = s.rho_q;
        self.rho_p[i] = s.rho_p;
        self.bulk_modulus[i] = s.bulk_modulus;
        self.dp_dm_q[i] = s.dp_dm_q;
        self.dp_dm_p[i] = s.dp_dm_p;
        self.edge[i] = s.edge;
        self.counts.add(s.edge);
    }

    /// Sets the volumes and their rates from the moving mesh and recomputes the EOS.
    pub fn set_volumes(
        &mut self,
        fluids: &Fluids,
        volume: &[f64],
        dvdt: &[f64],
    ) -> Result<(), FlowError> {
        let n = self.n_vp();
        if volume.len() != n {
            return Err(FlowError::LengthMismatch {
                field: "volume",
                got: volume.len(),
                expected: n,
            });
        }
        if dvdt.len() != n {
            return Err(FlowError::LengthMismatch {
                field: "dvdt",
                got: dvdt.len(),
                expected: n,
            });
        }
        for i in 0..n {
            positive(&format!("volume[{i}]"), volume[i])?;
            if !dvdt[i].is_finite() {
                return Err(FlowError::InvalidInput {
                    field: format!("dvdt[{i}]"),
                    value: dvdt[i],
                    reason: "must be finite",
                });
            }
        }
        self.volume.copy_from_slice(volume);
        self.dvdt.copy_from_slice(dvdt);
        self.update_eos(fluids)
    }

    /// Sets the temperatures (from the heat solver) and recomputes the EOS.
    pub fn set_temperatures(
        &mut self,
        fluids: &Fluids,
        temperature: &[f64],
    ) -> Result<(), FlowError> {
        if temperature.len() != self.n_vp() {
            return Err(FlowError::LengthMismatch {
                field: "temperature",
                got: temperature.len(),
                expected: self.n_vp(),
            });
        }
        for (i, &t) in temperature.iter().enumerate() {
            positive(&format!("temperature[{i}]"), t)?;
        }
        self.temperature.copy_from_slice(temperature);
        self.update_eos(fluids)
    }

    /// Zeroes the transported-mass accumulators (call after the heat solver consumed them).
    pub fn reset_transport(&mut self) {
        self.transported_q.iter_mut().for_each(|x| *x = 0.0);
        self.transported_p.iter_mut().for_each(|x| *x = 0.0);
        self.link_transported_q.iter_mut().for_each(|x| *x = 0.0);
        self.link_transported_p.iter_mut().for_each(|x| *x = 0.0);
        self.transport_time = 0.0;
    }

    /// Total liquid and gas mass in the VPs [kg] (summed in VP order).
    pub fn total_mass(&self) -> (f64, f64) {
        (self.m_q.iter().sum(), self.m_p.iter().sum())
    }
}

/// Fluid delivered by a reservoir: fractions and densities at its (P, T).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ReservoirFluid {
    pub pressure: f64,
    pub alpha_q: f64,
    pub alpha_p: f64,
    pub rho_q: f64,
    pub rho_p: f64,
}

impl ReservoirFluid {
    pub(crate) fn new(fluids: &Fluids, r: &Reservoir) -> Result<Self, FlowError> {
        let rho_q = if r.alpha_q > 0.0 {
            fluids
                .liquid
                .density(r.pressure, r.temperature, Branch::Liquid)?
        } else {
            0.0
        };
        let rho_p = if r.alpha_q < 1.0 {
            fluids.gas.density(r.pressure, r.temperature, Branch::Gas)?
        } else {
            0.0
        };
        Ok(Self {
            pressure: r.pressure,
            alpha_q: r.alpha_q,
            alpha_p: 1.0 - r.alpha_q,
            rho_q,
            rho_p,
        })
    }
}
