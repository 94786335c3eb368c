//! The two fluids (liquid q = water, gas p = air) with their viscosities and a tabulated
//! saturation curve of the liquid for the edge-state clamps of the phase split.

use crate::eos::PengRobinson;
use crate::error::{positive, FlowError};

/// Number of temperatures in the saturation table.
const SAT_TABLE_N: usize = 2048;

/// Liquid saturation curve tabulated on a uniform temperature grid from `t_min` to just below
/// Tc, linear interpolation (ln P for the pressure). Computing an equal-fugacity solve per VP
/// per sub-step would cost microseconds; the table costs a few nanoseconds and its interpolation
/// error (below 1e-5 relative on this grid, checked in the tests) only moves the clamp points.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SaturationTable {
    t_min: f64,
    dt: f64,
    ln_p: Vec<f64>,
    rho_l: Vec<f64>,
    rho_spinodal: Vec<f64>,
    t_max: f64,
}

/// Saturation properties at one temperature.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SaturationPoint {
    /// Vapour pressure \[Pa\].
    pub pressure: f64,
    /// Saturated liquid density \[kg/m³\].
    pub rho_liquid: f64,
    /// Liquid spinodal density \[kg/m³\] (below it the liquid branch of PR is unstable).
    pub rho_spinodal: f64,
}

impl SaturationTable {
    /// Tabulates `eos` from `t_min` \[K\] to 0.999·Tc.
    pub fn new(eos: &PengRobinson, t_min: f64) -> Result<Self, FlowError> {
        positive("saturation.t_min", t_min)?;
        let t_max = 0.999 * eos.critical_temperature;
        if t_min >= t_max {
            return Err(FlowError::InvalidInput {
                field: "saturation.t_min".into(),
                value: t_min,
                reason: "must be below 0.999 Tc",
            });
        }
        let dt = (t_max - t_min) / (SAT_TABLE_N - 1) as f64;
        let mut ln_p = Vec::with_capacity(SAT_TABLE_N);
        let mut rho_l = Vec::with_capacity(SAT_TABLE_N);
        let mut rho_sp = Vec::with_capacity(SAT_TABLE_N);
        for i in 0..SAT_TABLE_N {
            let t = t_min + dt * i as f64;
            let (p, rl, _) = eos.saturation(t).ok_or(FlowError::InvalidInput {
                field: "saturation.temperature".into(),
                value: t,
                reason: "no saturation solution (is the fluid subcritical here?)",
            })?;
            let (rs, _) = eos.liquid_spinodal(t).ok_or(FlowError::InvalidInput {
                field: "saturation.temperature".into(),
                value: t,
                reason: "no liquid spinodal",
            })?;
            ln_p.push(p.ln());
            rho_l.push(rl);
            rho_sp.push(rs);
        }
        Ok(Self {
            t_min,
            dt,
            ln_p,
            rho_l,
            rho_spinodal: rho_sp,
            t_max,
        })
    }

    /// Saturation point at `t` \[K\]; `None` above the table (near-critical or supercritical).
    /// Below `t_min` the `t_min` values are returned.
    #[inline]
    pub fn at(&self, t: f64) -> Option<SaturationPoint> {
        if !(t <= self.t_max) {
            return None;
        }
        let x = ((t - self.t_min) / self.dt).max(0.0);
        let i = (x as usize).min(SAT_TABLE_N - 2);
        let f = (x - i as f64).min(1.0);
        let lerp = |v: &[f64]| v[i] + f * (v[i + 1] - v[i]);
        Some(SaturationPoint {
            pressure: lerp(&self.ln_p).exp(),
            rho_liquid: lerp(&self.rho_l),
            rho_spinodal: lerp(&self.rho_spinodal),
        })
    }
}

/// Liquid and gas of the model with their viscosities (Table 1).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Fluids {
    /// Liquid (water) EOS.
    pub liquid: PengRobinson,
    /// Gas (air) EOS.
    pub gas: PengRobinson,
    /// Liquid dynamic viscosity μ_q \[Pa·s\].
    pub mu_q: f64,
    /// Gas dynamic viscosity μ_p \[Pa·s\].
    pub mu_p: f64,
    /// Saturation curve of the liquid.
    pub liquid_saturation: SaturationTable,
}

impl Fluids {
    /// Builds the fluid pair; viscosities must be positive.
    pub fn new(
        liquid: PengRobinson,
        gas: PengRobinson,
        mu_q: f64,
        mu_p: f64,
    ) -> Result<Self, FlowError> {
        positive("fluids.mu_q", mu_q)?;
        positive("fluids.mu_p", mu_p)?;
        let t_min = 0.35 * liquid.critical_temperature;
        let liquid_saturation = SaturationTable::new(&liquid, t_min)?;
        Ok(Self {
            liquid,
            gas,
            mu_q,
            mu_p,
            liquid_saturation,
        })
    }

    /// Table 1: water (μ_q = 4.06e-4 Pa·s) and air (μ_p = 2.0507e-5 Pa·s).
    pub fn table1() -> Self {
        Self::new(
            PengRobinson::water(),
            PengRobinson::air(),
            4.06e-4,
            2.0507e-5,
        )
        .expect("Table 1 fluids are valid")
    }
}
