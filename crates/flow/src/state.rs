//! The fluid state of the virtual pores (spec §3.2): volume, masses and temperature are the
//! primary variables; pressure, fractions, densities and compressibilities are derived by the
//! phase split. Also the per-channel mass fluxes the heat solver needs.

use crate::eos::{Branch, PrAt};
use crate::error::{non_negative_f, positive_f, FlowError};
use crate::fluids::{Fluids, SaturationPoint};
use crate::network::{Network, Reservoir};
use crate::phase_split::{liquid_only, split_with, two_phase_predicted, EdgeState, PhaseSplit};
use crate::split_memo::{Found, MemoKey, SplitMemo};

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

/// [`FlowState::coef_t`]: a cache, equal to any other (two states with the same coefficient
/// records are equal whether or not their caches are filled).
#[derive(Clone, Debug, Default)]
struct CoefTemperatures(Vec<f64>);

impl PartialEq for CoefTemperatures {
    fn eq(&self, _: &Self) -> bool {
        true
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
    /// Sum of two counts (partial counts of VP ranges).
    pub fn merged(&self, o: &EdgeCounts) -> EdgeCounts {
        EdgeCounts {
            empty: self.empty + o.empty,
            cavitating: self.cavitating + o.cavitating,
            metastable_liquid: self.metastable_liquid + o.metastable_liquid,
            spinodal_clamp: self.spinodal_clamp + o.spinodal_clamp,
            supercritical: self.supercritical + o.supercritical,
            limited_fluxes: self.limited_fluxes + o.limited_fluxes,
        }
    }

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
    /// Simulated time \[s\].
    pub time: f64,
    /// VP volume V \[m³\] (area · t); advanced by `dvdt` in each step (Eq. 25).
    pub volume: Vec<f64>,
    /// dV/dt [m³/s] from the moving mesh.
    pub dvdt: Vec<f64>,
    /// Liquid mass m_q \[kg\].
    pub m_q: Vec<f64>,
    /// Gas mass m_p \[kg\].
    pub m_p: Vec<f64>,
    /// Temperature T \[K\] (set by the heat solver).
    pub temperature: Vec<f64>,
    /// Pressure P \[Pa\] (derived).
    pub pressure: Vec<f64>,
    /// Liquid volume fraction α_q (derived).
    pub alpha_q: Vec<f64>,
    /// Gas volume fraction α_p = 1 − α_q (derived, carried separately for precision).
    pub alpha_p: Vec<f64>,
    /// Liquid density ρ_q \[kg/m³\] (derived; 0 if absent).
    pub rho_q: Vec<f64>,
    /// Gas density ρ_p \[kg/m³\] (derived; 0 if absent).
    pub rho_p: Vec<f64>,
    /// Mixture bulk modulus K \[Pa\] (derived).
    pub bulk_modulus: Vec<f64>,
    /// Liquid bulk modulus K_q \[Pa\] (derived; 0 if absent).
    pub bulk_modulus_q: Vec<f64>,
    /// Gas bulk modulus K_p \[Pa\] (derived; 0 if absent).
    pub bulk_modulus_p: Vec<f64>,
    /// V·∂P/∂m_q [Pa·m³/kg] (derived).
    pub dp_dm_q: Vec<f64>,
    /// V·∂P/∂m_p [Pa·m³/kg] (derived).
    pub dp_dm_p: Vec<f64>,
    /// Current edge state of each VP.
    pub edge: Vec<EdgeState>,
    /// Cumulative edge-state counts over all phase splits done.
    pub counts: EdgeCounts,
    /// Liquid mass flux of the last (sub-)step per channel \[kg/s\], positive from `vp_a` to `vp_b`.
    pub flux_q: Vec<f64>,
    /// Gas mass flux of the last (sub-)step per channel \[kg/s\], same sign convention.
    pub flux_p: Vec<f64>,
    /// Liquid mass flux per link \[kg/s\], positive from the reservoir into the VP.
    pub link_flux_q: Vec<f64>,
    /// Gas mass flux per link \[kg/s\], positive into the VP.
    pub link_flux_p: Vec<f64>,
    /// Liquid mass carried through each channel since the last [`FlowState::reset_transport`]
    /// \[kg\], a→b positive: exactly what the mass update used (for the heat solver's advection).
    pub transported_q: Vec<f64>,
    /// Gas mass carried through each channel since the last reset \[kg\].
    pub transported_p: Vec<f64>,
    /// Liquid mass carried through each link since the last reset \[kg\], into the VP positive.
    pub link_transported_q: Vec<f64>,
    /// Gas mass carried through each link since the last reset \[kg\].
    pub link_transported_p: Vec<f64>,
    /// Time covered by the transported masses \[s\].
    pub transport_time: f64,
    /// Cumulative liquid mass that entered from reservoirs \[kg\] (negative if it left).
    pub injected_q: f64,
    /// Cumulative gas mass that entered from reservoirs \[kg\].
    pub injected_p: f64,
    coef: Vec<VpCoefficients>,
    coef_key: [f64; 10],
    /// `coef[i].t` of every VP, contiguous, so the per-step check reads 8 bytes per VP instead
    /// of one ~200-byte coefficient record (the records outgrow the L2 cache at the reference
    /// size). A cache of `coef`: not serialised, and ignored by `==`.
    #[serde(skip)]
    coef_t: CoefTemperatures,
    /// Last phase split per VP with what it is the split of ([`crate::split_memo`]).
    memo: SplitMemo,
    /// The implicit scheme's first pressure increment of its last (sub-)step per VP \[Pa\] and
    /// that step's length \[s\] (0: none): the next step's first linear solve starts from it,
    /// scaled to its own length. State, not a cache, so a checkpoint resumes bit for bit;
    /// empty in a new state (a remeshed network starts cold). A channel that appears or goes
    /// between remeshes keeps the VP numbering, so the guess stays a guess.
    warm_increment: Vec<f64>,
    warm_dt: f64,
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
            positive_f(|| format!("volume[{i}]"), volume[i])?;
            non_negative_f(|| format!("m_q[{i}]"), m_q[i])?;
            non_negative_f(|| format!("m_p[{i}]"), m_p[i])?;
            positive_f(|| format!("temperature[{i}]"), temperature[i])?;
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
            coef_t: CoefTemperatures::default(),
            memo: SplitMemo::default(),
            warm_increment: Vec::new(),
            warm_dt: 0.0,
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
            positive_f(|| format!("pressure[{i}]"), pressure[i])?;
            positive_f(|| format!("temperature[{i}]"), temperature[i])?;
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
            // A VP whose masses, volume and temperature did not change keeps its split.
            let s = self.split_at(i, self.m_q[i], self.m_p[i], self.volume[i])?;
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
            self.coef_t.0.clear();
            // New fluid constants: no stored split is valid (the key only has T).
            self.memo.reset(self.n_vp());
            return;
        }
        if self.memo.len() != self.n_vp() {
            self.memo.reset(self.n_vp());
        }
        let ct = &mut self.coef_t.0;
        if ct.len() != self.coef.len() {
            // Empty after deserialisation or a rebuild of `coef`.
            ct.clear();
            ct.extend(self.coef.iter().map(|c| c.t));
        }
        // One vectorised comparison in the common case of unchanged temperatures (a NaN
        // temperature never compares equal: its record is rebuilt every time, as before).
        if *ct != self.temperature {
            for (i, (t, &tn)) in ct.iter_mut().zip(&self.temperature).enumerate() {
                if *t != tn {
                    self.coef[i] = VpCoefficients::new(fluids, tn);
                    *t = tn;
                }
            }
        }
    }

    /// `(hits, misses)` of the per-VP phase-split memo ([`FlowState::update_eos`] and the
    /// implicit EOS iteration) since it was last emptied (by a change of the fluid constants or
    /// of the VP count): how many splits were reused because the VP's masses, volume and
    /// temperature were bit-identical to those of its last split.
    pub fn split_memo_stats(&self) -> (u64, u64) {
        self.memo.stats()
    }

    /// Phase split of VP `i` at the given masses and volume with its cached coefficients,
    /// warm-started by a first-order prediction from its current (two-phase) state: the
    /// linearised pressure change `ΔP = (V∂P/∂m_q·Δm_q + V∂P/∂m_p·Δm_p − K·ΔV)/V` and the phase
    /// volumes `V_k + Δm_k/ρ_k − V_k·ΔP/K_k`. Its error is second order in the change, so one
    /// Newton step usually lands within the split tolerance.
    ///
    /// Memoised per VP ([`crate::split_memo`]): called with the masses,
    /// volume and temperature of the VP's last split, it returns that split (a solve of the
    /// same inputs from another warm start could differ only within the split tolerance); else
    /// it warm-starts from that last split when its temperature is the same (the previous
    /// iterate of the implicit EOS iteration), from the state otherwise.
    #[inline]
    pub(crate) fn split_at(
        &self,
        i: usize,
        m_q: f64,
        m_p: f64,
        volume: f64,
    ) -> Result<PhaseSplit, FlowError> {
        let c = &self.coef[i];
        let key = [
            m_q.to_bits(),
            m_p.to_bits(),
            volume.to_bits(),
            c.t.to_bits(),
        ];
        let slot = match self.memo.find(i, &key) {
            Found::Hit(s) => return Ok(s),
            Found::Vacant(slot) => Some(slot),
            Found::Unavailable => None,
        };
        // Warm start from the VP's most recent split at the same temperature: in the implicit
        // EOS iteration that is the previous iterate's, whose masses differ from these by the
        // last correction only (the level-n state differs by the whole step). Any converged
        // split is a valid start; only the iteration count depends on it.
        let prior = match slot.as_ref().and_then(|s| s.last()) {
            Some((k, s)) if k[3] == key[3] => Prior::of(k, s),
            _ => self.prior(i),
        };
        // One call site, so that the split stays inlined (a second one, e.g. to bypass the
        // memo for single-phase VPs, cost 13 % more instructions in the split).
        let s = predict_split(c, &prior, i, m_q, m_p, volume)?;
        if let Some(slot) = slot {
            slot.fill(&key, &s);
        }
        Ok(s)
    }

    /// Phase split of VP `i` warm-started from `warm` = the masses, volume and split of an
    /// earlier solve at the same temperature (the implicit EOS iteration's previous iterate),
    /// or from the state when `None`; without the memo (the implicit pass hands every VP new
    /// masses, so a lookup would not pay; [`FlowState::remember`] files the accepted splits).
    #[inline]
    pub(crate) fn split_warm(
        &self,
        i: usize,
        m_q: f64,
        m_p: f64,
        volume: f64,
        warm: Option<(f64, f64, f64, &PhaseSplit)>,
    ) -> Result<PhaseSplit, FlowError> {
        let prior = match warm {
            Some((mq, mp, v, s)) => Prior::of(&[mq.to_bits(), mp.to_bits(), v.to_bits(), 0], s),
            None => self.prior(i),
        };
        split_fast(&self.coef[i], &prior, i, m_q, m_p, volume)
    }

    /// Files the split just stored into VP `i` (its current masses, volume and temperature)
    /// in the memo, so that [`FlowState::update_eos`] reuses it as if `split_at` had made it.
    #[inline]
    pub(crate) fn remember(&mut self, i: usize, s: &PhaseSplit) {
        let key = [
            self.m_q[i].to_bits(),
            self.m_p[i].to_bits(),
            self.volume[i].to_bits(),
            self.coef[i].t.to_bits(),
        ];
        self.memo.put(i, &key, s);
    }

    /// The prior state of VP `i` (what the split predictor reads).
    #[inline]
    fn prior(&self, i: usize) -> Prior {
        Prior {
            m_q: self.m_q[i],
            m_p: self.m_p[i],
            volume: self.volume[i],
            alpha_q: self.alpha_q[i],
            alpha_p: self.alpha_p[i],
            rho_q: self.rho_q[i],
            rho_p: self.rho_p[i],
            k: self.bulk_modulus[i],
            kq: self.bulk_modulus_q[i],
            kp: self.bulk_modulus_p[i],
            dq: self.dp_dm_q[i],
            dp: self.dp_dm_p[i],
        }
    }

    /// The per-VP arrays as mutable rows, for kernels that update every VP independently
    /// (split into disjoint ranges for rayon by [`VpRowsMut::split_at`]), and, disjoint from
    /// them, the channel accumulators
    /// `[transported_q, transported_p]` with the fluxes `[flux_q, flux_p]` they integrate, so a
    /// sub-step can update the VPs and accumulate the channels' transport at once.
    pub(crate) fn rows_and_transport(&mut self) -> (VpRowsMut<'_>, [&mut [f64]; 2], [&[f64]; 2]) {
        let rows = VpRowsMut {
            start: 0,
            m_q: &mut self.m_q,
            m_p: &mut self.m_p,
            volume: &mut self.volume,
            pressure: &mut self.pressure,
            alpha_q: &mut self.alpha_q,
            alpha_p: &mut self.alpha_p,
            rho_q: &mut self.rho_q,
            rho_p: &mut self.rho_p,
            bulk_modulus: &mut self.bulk_modulus,
            bulk_modulus_q: &mut self.bulk_modulus_q,
            bulk_modulus_p: &mut self.bulk_modulus_p,
            dp_dm_q: &mut self.dp_dm_q,
            dp_dm_p: &mut self.dp_dm_p,
            edge: &mut self.edge,
            dvdt: &self.dvdt,
            temperature: &self.temperature,
            coef: &self.coef,
        };
        (
            rows,
            [&mut self.transported_q, &mut self.transported_p],
            [&self.flux_q, &self.flux_p],
        )
    }

    /// `RT/W` of the gas at VP `i`'s temperature [Pa·m³/kg] (ideal-gas `∂P/∂ρ`), from the
    /// cached coefficients (no `a(T)` evaluation).
    #[inline]
    /// The liquid's `V·∂P/∂m_q = K/ρ_q` [Pa·m³/kg] at VP i's level-n pressure and modulus
    /// where it holds no liquid — [`crate::explicit::absent_dp_dm`]'s value (to ~1e-9 of ρ_q)
    /// by Newton on the liquid branch from the saturated liquid's molar volume with the
    /// cached coefficients, instead of the cubic's trigonometric roots and a fresh `a(T)`
    /// (the implicit step needs it for every VP without liquid, every attempt). Falls back to
    /// `absent_dp_dm` above the critical temperature or if Newton does not settle.
    pub(crate) fn absent_liquid_dp_dm(&self, fl: &Fluids, i: usize) -> f64 {
        let (p, k) = (self.pressure[i], self.bulk_modulus[i]);
        let c = &self.coef[i];
        if let (true, Some(sat)) = (p > 0.0 && k > 0.0, c.sat) {
            let e = &c.eq;
            // P(v) is decreasing and convex on the liquid branch: from either side of the
            // root Newton lands left of it, then climbs monotonically.
            let mut v = e.molar_volume(sat.rho_liquid);
            for _ in 0..30 {
                let dv = (e.pressure_molar(v) - p) / e.dp_dv(v);
                let next = v - dv;
                if !(next > e.b) {
                    break;
                }
                v = next;
                if dv.abs() <= 1e-12 * v {
                    let rho = e.density_of_molar(v);
                    if rho > 0.0 && rho.is_finite() {
                        return k / rho;
                    }
                    break;
                }
            }
        }
        crate::explicit::absent_dp_dm(fl, self, i, crate::eos::Branch::Liquid)
    }

    pub(crate) fn gas_rt_over_w(&self, i: usize) -> f64 {
        let eg = &self.coef[i].eg;
        eg.rt / eg.w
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
            positive_f(|| format!("volume[{i}]"), volume[i])?;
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
            positive_f(|| format!("temperature[{i}]"), t)?;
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

    /// Total liquid and gas mass in the VPs \[kg\] (summed in VP order).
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
    /// VP `i` for the pressure drop `dp = P_reservoir − P_i` \[Pa\]: the reservoir's when it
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

/// The state of one VP before an update: what the first-order phase-split predictor needs.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Prior {
    pub m_q: f64,
    pub m_p: f64,
    pub volume: f64,
    pub alpha_q: f64,
    pub alpha_p: f64,
    pub rho_q: f64,
    pub rho_p: f64,
    pub k: f64,
    pub kq: f64,
    pub kp: f64,
    pub dq: f64,
    pub dp: f64,
}

impl Prior {
    /// The state of a stored split `s` of the masses and volume in `key` (a memo entry).
    #[inline]
    fn of(key: &MemoKey, s: &PhaseSplit) -> Self {
        Self {
            m_q: f64::from_bits(key[0]),
            m_p: f64::from_bits(key[1]),
            volume: f64::from_bits(key[2]),
            alpha_q: s.alpha_q,
            alpha_p: s.alpha_p,
            rho_q: s.rho_q,
            rho_p: s.rho_p,
            k: s.bulk_modulus,
            kq: s.bulk_modulus_q,
            kp: s.bulk_modulus_p,
            dq: s.dp_dm_q,
            dp: s.dp_dm_p,
        }
    }
}

/// Phase split of VP `i` at new masses and volume, warm-started from its prior state (see
/// [`FlowState::split_at`]).
#[inline]
pub(crate) fn predict_split(
    c: &VpCoefficients,
    o: &Prior,
    i: usize,
    m_q: f64,
    m_p: f64,
    volume: f64,
) -> Result<PhaseSplit, FlowError> {
    let mut guess = (o.alpha_q, o.alpha_p);
    if o.m_q > 0.0 && o.m_p > 0.0 && m_q > 0.0 && m_p > 0.0 && o.kq > 0.0 && o.kp > 0.0 {
        let v0 = o.volume;
        let (dmq, dmp, dv) = (m_q - o.m_q, m_p - o.m_p, volume - v0);
        let dpr = (o.dq * dmq + o.dp * dmp - o.k * dv) / v0;
        let vq = o.alpha_q * v0;
        let vp = o.alpha_p * v0;
        let xq = vq + dmq / o.rho_q - vq * dpr / o.kq;
        let xp = vp + dmp / o.rho_p - vp * dpr / o.kp;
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
        temperature: c.t,
    })
}

/// The phase split of VP `i` from its prior state by the fast paths of the explicit sub-step
/// ([`two_phase_predicted`] from [`predicted_volumes`], [`liquid_only`]), else the general
/// [`predict_split`]. The fast paths accept only what lands within the split's own tolerance
/// (`SPLIT_REL_TOL`·P), so the answer is [`predict_split`]'s to within it, with about half the
/// divisions; both the explicit sub-step and the implicit EOS pass split through here.
#[inline(always)]
pub(crate) fn split_fast(
    c: &VpCoefficients,
    prior: &Prior,
    i: usize,
    m_q: f64,
    m_p: f64,
    v: f64,
) -> Result<PhaseSplit, FlowError> {
    let fast = match predicted_volumes(prior, m_q, m_p, v) {
        Some((x, y)) => {
            two_phase_predicted(&c.eq, &c.eg, c.sat, c.supercritical, m_q, m_p, v, x, y)
        }
        None if m_p == 0.0 && m_q > 0.0 => liquid_only(&c.eq, c.sat, c.supercritical, m_q, v),
        None => None,
    };
    match fast {
        Some(s) => Ok(s),
        None => split_general(c, prior, i, m_q, m_p, v),
    }
}

/// The general split ([`predict_split`]) for what the fast paths hand over: edge states,
/// phases appearing or vanishing, large changes. Out of line, so that the sub-step's VP loop
/// keeps the fast paths' values in registers.
#[cold]
#[inline(never)]
fn split_general(
    c: &VpCoefficients,
    prior: &Prior,
    i: usize,
    m_q: f64,
    m_p: f64,
    v: f64,
) -> Result<PhaseSplit, FlowError> {
    predict_split(c, prior, i, m_q, m_p, v)
}

/// The first-order prediction of the phase volumes `(V_q, V_p)` of a VP that stays two-phase
/// (the predictor of [`predict_split`] in volumes): `ΔP = (V∂P/∂m_q·Δm_q + V∂P/∂m_p·Δm_p −
/// K·ΔV)/V` and the minority phase's volume `V_k + Δm_k/ρ_k − V_k·ΔP/K_k`, the other one `V`
/// minus it, with one division. `None` if the VP is not two-phase before and after.
#[inline(always)]
fn predicted_volumes(o: &Prior, m_q: f64, m_p: f64, volume: f64) -> Option<(f64, f64)> {
    if !(o.m_q > 0.0 && o.m_p > 0.0 && m_q > 0.0 && m_p > 0.0 && o.kq > 0.0 && o.kp > 0.0) {
        return None;
    }
    let v0 = o.volume;
    let (dmq, dmp, dv) = (m_q - o.m_q, m_p - o.m_p, volume - v0);
    let vdp = o.dq * dmq + o.dp * dmp - o.k * dv;
    // V_k + (Δm_k·K_k·V − V_k·ρ_k·V·ΔP)/(ρ_k·K_k·V), V·ΔP = vdp.
    let minor = |vk: f64, dm: f64, rho: f64, kk: f64| {
        vk + (dm * kk * v0 - vk * rho * vdp) / (rho * kk * v0)
    };
    Some(if o.alpha_q <= o.alpha_p {
        let x = minor(o.alpha_q * v0, dmq, o.rho_q, o.kq);
        (x, volume - x)
    } else {
        let y = minor(o.alpha_p * v0, dmp, o.rho_p, o.kp);
        (volume - y, y)
    })
}

/// Mutable per-VP arrays of a [`FlowState`] for a contiguous VP range starting at `start`
/// (the derived fields and masses; dV/dt, temperature and coefficients read-only).
pub(crate) struct VpRowsMut<'a> {
    pub start: usize,
    pub m_q: &'a mut [f64],
    pub m_p: &'a mut [f64],
    pub volume: &'a mut [f64],
    pub pressure: &'a mut [f64],
    pub alpha_q: &'a mut [f64],
    pub alpha_p: &'a mut [f64],
    pub rho_q: &'a mut [f64],
    pub rho_p: &'a mut [f64],
    pub bulk_modulus: &'a mut [f64],
    pub bulk_modulus_q: &'a mut [f64],
    pub bulk_modulus_p: &'a mut [f64],
    pub dp_dm_q: &'a mut [f64],
    pub dp_dm_p: &'a mut [f64],
    pub edge: &'a mut [EdgeState],
    pub dvdt: &'a [f64],
    pub temperature: &'a [f64],
    pub coef: &'a [VpCoefficients],
}

impl<'a> VpRowsMut<'a> {
    /// Number of VPs in the range.
    #[inline]
    pub fn len(&self) -> usize {
        self.m_q.len()
    }

    /// Splits into `[0, mid)` and `[mid, len)`.
    pub fn split_at(self, mid: usize) -> (Self, Self) {
        fn cut<T>(x: &mut [T], mid: usize) -> (&mut [T], &mut [T]) {
            x.split_at_mut(mid)
        }
        let (m_q0, m_q1) = cut(self.m_q, mid);
        let (m_p0, m_p1) = cut(self.m_p, mid);
        let (v0, v1) = cut(self.volume, mid);
        let (p0, p1) = cut(self.pressure, mid);
        let (aq0, aq1) = cut(self.alpha_q, mid);
        let (ap0, ap1) = cut(self.alpha_p, mid);
        let (rq0, rq1) = cut(self.rho_q, mid);
        let (rp0, rp1) = cut(self.rho_p, mid);
        let (k0, k1) = cut(self.bulk_modulus, mid);
        let (kq0, kq1) = cut(self.bulk_modulus_q, mid);
        let (kp0, kp1) = cut(self.bulk_modulus_p, mid);
        let (dq0, dq1) = cut(self.dp_dm_q, mid);
        let (dp0, dp1) = cut(self.dp_dm_p, mid);
        let (e0, e1) = cut(self.edge, mid);
        let (dv0, dv1) = self.dvdt.split_at(mid);
        let (t0, t1) = self.temperature.split_at(mid);
        let (c0, c1) = self.coef.split_at(mid);
        (
            Self {
                start: self.start,
                m_q: m_q0,
                m_p: m_p0,
                volume: v0,
                pressure: p0,
                alpha_q: aq0,
                alpha_p: ap0,
                rho_q: rq0,
                rho_p: rp0,
                bulk_modulus: k0,
                bulk_modulus_q: kq0,
                bulk_modulus_p: kp0,
                dp_dm_q: dq0,
                dp_dm_p: dp0,
                edge: e0,
                dvdt: dv0,
                temperature: t0,
                coef: c0,
            },
            Self {
                start: self.start + mid,
                m_q: m_q1,
                m_p: m_p1,
                volume: v1,
                pressure: p1,
                alpha_q: aq1,
                alpha_p: ap1,
                rho_q: rq1,
                rho_p: rp1,
                bulk_modulus: k1,
                bulk_modulus_q: kq1,
                bulk_modulus_p: kp1,
                dp_dm_q: dq1,
                dp_dm_p: dp1,
                edge: e1,
                dvdt: dv1,
                temperature: t1,
                coef: c1,
            },
        )
    }

    /// The same rows with every slice cut to exactly `len()` entries, so that after inlining
    /// the compiler can drop the per-array bounds checks of a `0..len()` loop.
    #[inline(always)]
    pub fn exact(self) -> Self {
        let n = self.m_q.len();
        Self {
            start: self.start,
            m_q: &mut self.m_q[..n],
            m_p: &mut self.m_p[..n],
            volume: &mut self.volume[..n],
            pressure: &mut self.pressure[..n],
            alpha_q: &mut self.alpha_q[..n],
            alpha_p: &mut self.alpha_p[..n],
            rho_q: &mut self.rho_q[..n],
            rho_p: &mut self.rho_p[..n],
            bulk_modulus: &mut self.bulk_modulus[..n],
            bulk_modulus_q: &mut self.bulk_modulus_q[..n],
            bulk_modulus_p: &mut self.bulk_modulus_p[..n],
            dp_dm_q: &mut self.dp_dm_q[..n],
            dp_dm_p: &mut self.dp_dm_p[..n],
            edge: &mut self.edge[..n],
            dvdt: &self.dvdt[..n],
            temperature: &self.temperature[..n],
            coef: &self.coef[..n],
        }
    }

    /// The prior state of local row `k`.
    #[inline(always)]
    pub fn prior(&self, k: usize) -> Prior {
        Prior {
            m_q: self.m_q[k],
            m_p: self.m_p[k],
            volume: self.volume[k],
            alpha_q: self.alpha_q[k],
            alpha_p: self.alpha_p[k],
            rho_q: self.rho_q[k],
            rho_p: self.rho_p[k],
            k: self.bulk_modulus[k],
            kq: self.bulk_modulus_q[k],
            kp: self.bulk_modulus_p[k],
            dq: self.dp_dm_q[k],
            dp: self.dp_dm_p[k],
        }
    }

    /// Stores a phase split into local row `k` (the caller counts its edge state).
    #[inline(always)]
    pub fn store(&mut self, k: usize, s: &PhaseSplit) {
        self.pressure[k] = s.pressure;
        self.alpha_q[k] = s.alpha_q;
        self.alpha_p[k] = s.alpha_p;
        self.rho_q[k] = s.rho_q;
        self.rho_p[k] = s.rho_p;
        self.bulk_modulus[k] = s.bulk_modulus;
        self.bulk_modulus_q[k] = s.bulk_modulus_q;
        self.bulk_modulus_p[k] = s.bulk_modulus_p;
        self.dp_dm_q[k] = s.dp_dm_q;
        self.dp_dm_p[k] = s.dp_dm_p;
        self.edge[k] = s.edge;
    }
}

/// VPs per rayon task of the per-VP kernels: large enough that the task overhead (~µs) is
/// small against the work (~0.1 µs per VP), small enough that 7 056 VPs make ~28 tasks, which
/// two or three threads share evenly (with 1 024, 7 tasks left one thread a seventh idle).
/// The results do not depend on it (per-VP results, order-free reductions).
pub(crate) const VP_CHUNK: usize = 256;

/// Runs `f` over disjoint ranges of `rows` in parallel (ranges fixed by the length only) and
/// combines the results in VP order: the per-VP results do not depend on the thread count,
/// the partial sums are integers, and the error reported is that of the lowest failing range.
pub(crate) fn par_rows<F>(rows: VpRowsMut<'_>, f: &F) -> Result<(u64, EdgeCounts), FlowError>
where
    F: Fn(VpRowsMut<'_>) -> Result<(u64, EdgeCounts), FlowError> + Sync,
{
    if rows.len() <= VP_CHUNK {
        return f(rows);
    }
    let mid = rows.len() / 2;
    let (a, b) = rows.split_at(mid);
    let (ra, rb) = rayon::join(|| par_rows(a, f), || par_rows(b, f));
    let (ia, ca) = ra?;
    let (ib, cb) = rb?;
    Ok((ia + ib, ca.merged(&cb)))
}

impl FlowState {
    /// The last implicit step's first pressure increment \[Pa\] scaled to a step of `dt` \[s\], if
    /// one is stored for this many VPs.
    pub(crate) fn warm_increment(&self, dt: f64) -> Option<(&[f64], f64)> {
        (self.warm_dt > 0.0 && self.warm_increment.len() == self.n_vp())
            .then(|| (self.warm_increment.as_slice(), dt / self.warm_dt))
    }

    /// Stores a step's first pressure increment \[Pa\] for a step of `dt` \[s\].
    pub(crate) fn set_warm_increment(&mut self, increment: &[f64], dt: f64) {
        self.warm_increment.clear();
        self.warm_increment.extend_from_slice(increment);
        self.warm_dt = dt;
    }
}
