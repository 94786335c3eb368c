//! The fluid state of the virtual pores (spec §3.2): volume, masses and temperature are the
//! primary variables; pressure, fractions, densities and compressibilities are derived by the
//! phase split. Also the per-channel mass fluxes the heat solver needs.

use crate::eos::{Branch, PrAt};
use crate::error::{non_negative, positive, FlowError};
use crate::fluids::{Fluids, SaturationPoint};
use crate::network::{Network, Reservoir};
use crate::phase_split::{split_with, EdgeState, PhaseSplit};

/// Temperature-dependent EOS data of one VP, cached so the sub-step kernels do not recompute
/// `a(T)` (square roots) and the saturation lookup (an exponential) while T is unchanged.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct VpCoefficients {
    pub t: f64,
    pub eq: PrAt,
    pub eg: PrAt,
    pub sat: Option<SaturationPoint>,
    pub supercritical: bool,
}

impl VpCoefficients {
    fn new(fl: &Fluids, t: f64) -> Self {
        Self {
            t,
            eq: fl.liquid.at(t),
            eg: fl.gas.at(t),
            sat: fl.liquid_saturation.at(t),
            supercritical: t >= fl.liquid.critical_temperature,
        }
    }
}

/// A fingerprint of the fluid constants the cache was built with.
fn fluids_key(fl: &Fluids) -> [f64; 10] {
    let (q, p) = (&fl.liquid, &fl.gas);
    [
        q.molar_mass,
        q.critical_temperature,
        q.critical_pressure,
        q.acentric,
        q.volume_shift,
        p.molar_mass,
        p.critical_temperature,
        p.critical_pressure,
        p.acentric,
        p.volume_shift,
    ]
}

/// Counts of edge states met by phase splits (spec §3.2: clamped states are counted).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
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
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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
    /// Liquid bulk modulus K_q [Pa] (derived; 0 if absent).
    pub bulk_modulus_q: Vec<f64>,
    /// Gas bulk modulus K_p [Pa] (derived; 0 if absent).
    pub bulk_modulus_p: Vec<f64>,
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
    coef: Vec<VpCoefficients>,
    coef_key: [f64; 10],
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
            bulk_modulus_q: vec![0.0; n],
            bulk_modulus_p: vec![0.0; n],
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
            coef: Vec::new(),
            coef_key: [f64::NAN; 10],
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
        self.refresh_coefficients(fluids);
        for i in 0..self.n_vp() {
            let s = self.split_vp(i)?;
            self.store(i, &s);
        }
        Ok(())
    }

    /// Makes the per-VP temperature coefficients current (all of them if the fluids changed).
    pub(crate) fn refresh_coefficients(&mut self, fluids: &Fluids) {
        let key = fluids_key(fluids);
        if key != self.coef_key || self.coef.len() != self.n_vp() {
            self.coef = self
                .temperature
                .iter()
                .map(|&t| VpCoefficients::new(fluids, t))
                .collect();
            self.coef_key = key;
            return;
        }
        for i in 0..self.n_vp() {
            if self.coef[i].t != self.temperature[i] {
                self.coef[i] = VpCoefficients::new(fluids, self.temperature[i]);
            }
        }
    }

    /// Phase split of VP `i` at the given masses and volume with its cached coefficients,
    /// warm-started by a first-order prediction from its current (two-phase) state: the
    /// linearised pressure change `ΔP = (V∂P/∂m_q·Δm_q + V∂P/∂m_p·Δm_p − K·ΔV)/V` and the phase
    /// volumes `V_k + Δm_k/ρ_k − V_k·ΔP/K_k`. Its error is second order in the change, so one
    /// Newton step usually lands within the split tolerance.
    #[inline]
    pub(crate) fn split_at(
        &self,
        i: usize,
        m_q: f64,
        m_p: f64,
        volume: f64,
    ) -> Result<PhaseSplit, FlowError> {
        let c = &self.coef[i];
        let mut guess = (self.alpha_q[i], self.alpha_p[i]);
        if self.m_q[i] > 0.0
            && self.m_p[i] > 0.0
            && m_q > 0.0
            && m_p > 0.0
            && self.bulk_modulus_q[i] > 0.0
            && self.bulk_modulus_p[i] > 0.0
        {
            let v0 = self.volume[i];
            let (dmq, dmp, dv) = (m_q - self.m_q[i], m_p - self.m_p[i], volume - v0);
            let dpr =
                (self.dp_dm_q[i] * dmq + self.dp_dm_p[i] * dmp - self.bulk_modulus[i] * dv) / v0;
            let vq = self.alpha_q[i] * v0;
            let vp = self.alpha_p[i] * v0;
            let xq = vq + dmq / self.rho_q[i] - vq * dpr / self.bulk_modulus_q[i];
            let xp = vp + dmp / self.rho_p[i] - vp * dpr / self.bulk_modulus_p[i];
            if xq > 0.0 && xp > 0.0 {
                guess = if xq <= xp {
                    (xq / volume, 1.0 - xq / volume)
                } else {
                    (1.0 - xp / volume, xp / volume)
                };
            }
        }
        split_with(
            &c.eq,
            &c.eg,
            c.sat,
            c.supercritical,
            m_q,
            m_p,
            volume,
            guess,
        )
        .map_err(|f| FlowError::BadState {
            vp: i,
            state: f.describe(),
            m_q,
            m_p,
            volume,
            temperature: self.temperature[i],
        })
    }

    /// Phase split of VP `i` from its current masses, volume and temperature (warm-started).
    #[inline]
    pub(crate) fn split_vp(&self, i: usize) -> Result<PhaseSplit, FlowError> {
        self.split_at(i, self.m_q[i], self.m_p[i], self.volume[i])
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
        self.bulk_modulus_q[i] = s.bulk_modulus_q;
        self.bulk_modulus_p[i] = s.bulk_modulus_p;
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
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct ReservoirFluid {
    pub pressure: f64,
    pub alpha_q: f64,
    pub alpha_p: f64,
    pub rho_q: f64,
    pub rho_p: f64,
}

impl ReservoirFluid {
    /// Upwind phase fractions and densities `(α_q, α_p, ρ_q, ρ_p)` of a reservoir link into
    /// VP `i` for the pressure drop `dp = P_reservoir − P_i` [Pa]: the reservoir's when it
    /// feeds the VP (`dp ≥ 0`), the VP's otherwise.
    #[inline]
    pub(crate) fn upwind(&self, st: &FlowState, i: usize, dp: f64) -> (f64, f64, f64, f64) {
        if dp >= 0.0 {
            (self.alpha_q, self.alpha_p, self.rho_q, self.rho_p)
        } else {
            (st.alpha_q[i], st.alpha_p[i], st.rho_q[i], st.rho_p[i])
        }
    }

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
