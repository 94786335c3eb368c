//! Peng–Robinson equation of state with the Péneloux volume shift (paper Eqs. 16–23, spec §3.2).
//!
//! Molar volumes are in m³/kmol and `R = 8314.4598 J/(kmol·K)` (Table 1 prints 8.3144598e-4, a
//! typo). The Péneloux shift is applied as the spec fixes it: the true molar volume is
//! `V_PR − s`, so `ρ = W/(V_PR − s)` and `V_PR = W/ρ + s`. This sign reproduces the paper's
//! densities (see the tests).

use crate::error::{positive, FlowError};
use serde::{Deserialize, Serialize};

/// Universal gas constant [J/(kmol·K)].
pub const R_GAS: f64 = 8314.4598;

/// The temperature dependence of the attraction parameter `a(T)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum AlphaFunction {
    /// Standard Peng–Robinson: `α = [1 + n(1 − √Tr)]²`, `n = 0.37464 + 1.54226ω − 0.26992ω²`
    /// (Eqs. 17–18). With the paper's constants Eq. 22 reduces to this (spec §3.2).
    Standard,
    /// Mathias–Copeman (Eq. 22): `α = [1 + c1·x + c2·x² + c3·x³]²`, `x = 1 − √Tr`, used below
    /// the critical temperature; above it only the `c1` term is kept (the usual convention).
    MathiasCopeman {
        /// First coefficient.
        c1: f64,
        /// Second coefficient.
        c2: f64,
        /// Third coefficient.
        c3: f64,
    },
}

/// Which root of the cubic to take when computing a density from pressure and temperature.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Branch {
    /// Smallest molar volume (densest root): the liquid.
    Liquid,
    /// Largest molar volume: vapour or supercritical gas.
    Gas,
}

/// One pure fluid described by Peng–Robinson.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PengRobinson {
    /// Molar mass W [kg/kmol].
    pub molar_mass: f64,
    /// Critical temperature Tc \[K\].
    pub critical_temperature: f64,
    /// Critical pressure Pc \[Pa\].
    pub critical_pressure: f64,
    /// Acentric factor ω [-].
    pub acentric: f64,
    /// Péneloux volume shift s [m³/kmol] (0.0034 for water, 0 for the gas).
    pub volume_shift: f64,
    /// The α(T) function.
    pub alpha: AlphaFunction,
    ac: f64,
    b: f64,
    n: f64,
}

/// The Peng–Robinson coefficients frozen at one temperature: the hot-path evaluator.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PrAt {
    /// `R·T` [J/kmol].
    pub rt: f64,
    /// Attraction parameter a(T) [Pa·m⁶/kmol²].
    pub a: f64,
    /// Covolume b [m³/kmol].
    pub b: f64,
    /// Volume shift s [m³/kmol].
    pub s: f64,
    /// Molar mass W [kg/kmol].
    pub w: f64,
}

impl PrAt {
    /// Pressure \[Pa\] at PR molar volume `v` [m³/kmol] (Eq. 16).
    #[inline]
    pub fn pressure_molar(&self, v: f64) -> f64 {
        self.rt / (v - self.b) - self.a / (v * v + 2.0 * self.b * v - self.b * self.b)
    }

    /// `∂P/∂v` [Pa·kmol/m³] at PR molar volume `v`.
    #[inline]
    pub fn dp_dv(&self, v: f64) -> f64 {
        let d = v * v + 2.0 * self.b * v - self.b * self.b;
        let vb = v - self.b;
        -self.rt / (vb * vb) + self.a * 2.0 * (v + self.b) / (d * d)
    }

    /// PR molar volume [m³/kmol] of density `rho` [kg/m³]: `V_PR = W/ρ + s`.
    #[inline]
    pub fn molar_volume(&self, rho: f64) -> f64 {
        self.w / rho + self.s
    }

    /// Density \[kg/m³\] of PR molar volume `v`: `ρ = W/(v − s)`.
    #[inline]
    pub fn density_of_molar(&self, v: f64) -> f64 {
        self.w / (v - self.s)
    }

    /// Pressure \[Pa\] at density `rho` \[kg/m³\]. `rho = 0` gives 0.
    #[inline]
    pub fn pressure(&self, rho: f64) -> f64 {
        if rho <= 0.0 {
            return 0.0;
        }
        self.pressure_molar(self.molar_volume(rho))
    }

    /// Pressure \[Pa\] and `∂P/∂ρ` [Pa·m³/kg] at density `rho`. At `rho = 0` the ideal-gas limit
    /// `(0, RT/W)` (from `v → ∞`).
    #[inline]
    pub fn pressure_and_dp_drho(&self, rho: f64) -> (f64, f64) {
        if rho <= 0.0 {
            return (0.0, self.rt / self.w);
        }
        let v = self.molar_volume(rho);
        let d = v * v + 2.0 * self.b * v - self.b * self.b;
        let vb = v - self.b;
        let p = self.rt / vb - self.a / d;
        let dpdv = -self.rt / (vb * vb) + self.a * 2.0 * (v + self.b) / (d * d);
        // dv/dρ = −W/ρ²
        (p, -dpdv * self.w / (rho * rho))
    }

    /// Largest representable density \[kg/m³\]: the covolume limit `V_PR → b`.
    #[inline]
    pub fn max_density(&self) -> f64 {
        self.w / (self.b - self.s)
    }
}

impl PengRobinson {
    /// Builds a fluid; every constant must be positive (the shift may be any value below b).
    pub fn new(
        molar_mass: f64,
        critical_temperature: f64,
        critical_pressure: f64,
        acentric: f64,
        volume_shift: f64,
        alpha: AlphaFunction,
    ) -> Result<Self, FlowError> {
        positive("eos.molar_mass", molar_mass)?;
        positive("eos.critical_temperature", critical_temperature)?;
        positive("eos.critical_pressure", critical_pressure)?;
        if !acentric.is_finite() {
            return Err(FlowError::InvalidInput {
                field: "eos.acentric".into(),
                value: acentric,
                reason: "must be finite",
            });
        }
        let ac = 0.457247 * R_GAS * R_GAS * critical_temperature * critical_temperature
            / critical_pressure;
        let b = 0.07780 * R_GAS * critical_temperature / critical_pressure;
        if !volume_shift.is_finite() || volume_shift >= b {
            return Err(FlowError::InvalidInput {
                field: "eos.volume_shift".into(),
                value: volume_shift,
                reason: "must be finite and below the covolume b (else the density is unbounded)",
            });
        }
        let n = 0.37464 + 1.54226 * acentric - 0.26992 * acentric * acentric;
        Ok(Self {
            molar_mass,
            critical_temperature,
            critical_pressure,
            acentric,
            volume_shift,
            alpha,
            ac,
            b,
            n,
        })
    }

    /// Water with the Table 1 constants (W 18.01528, Tc 647.096 K, Pc 22.064 MPa, ω 0.344,
    /// s = 0.0034 m³/kmol), standard PR.
    pub fn water() -> Self {
        Self::new(
            18.01528,
            647.096,
            22.064e6,
            0.344,
            0.0034,
            AlphaFunction::Standard,
        )
        .expect("Table 1 water is valid")
    }

    /// Air with the Table 1 constants (W 28.9647, Tc 132.63 K, Pc 3.786 MPa, ω 0.035, s = 0),
    /// standard PR.
    pub fn air() -> Self {
        Self::new(
            28.9647,
            132.63,
            3.786e6,
            0.035,
            0.0,
            AlphaFunction::Standard,
        )
        .expect("Table 1 air is valid")
    }

    /// Covolume b [m³/kmol] (Eq. 21).
    pub fn covolume(&self) -> f64 {
        self.b
    }

    /// `a(T)` [Pa·m⁶/kmol²] and `da/dT` (Eqs. 17, 19, 20, 22).
    pub fn attraction(&self, t: f64) -> (f64, f64) {
        let sq = (t / self.critical_temperature).sqrt();
        let x = 1.0 - sq;
        // dx/dT = −1/(2√(T·Tc))
        let dx_dt = -0.5 / (t * self.critical_temperature).sqrt();
        let (s, ds_dx) = match self.alpha {
            AlphaFunction::Standard => (1.0 + self.n * x, self.n),
            AlphaFunction::MathiasCopeman { c1, c2, c3 } => {
                if x > 0.0 {
                    (
                        1.0 + x * (c1 + x * (c2 + x * c3)),
                        c1 + x * (2.0 * c2 + 3.0 * c3 * x),
                    )
                } else {
                    (1.0 + c1 * x, c1)
                }
            }
        };
        (self.ac * s * s, self.ac * 2.0 * s * ds_dx * dx_dt)
    }

    /// The coefficients at temperature `t` \[K\].
    #[inline]
    pub fn at(&self, t: f64) -> PrAt {
        let (a, _) = self.attraction(t);
        PrAt {
            rt: R_GAS * t,
            a,
            b: self.b,
            s: self.volume_shift,
            w: self.molar_mass,
        }
    }

    /// Pressure \[Pa\] at density `rho` \[kg/m³\] and temperature `t` \[K\] (Eq. 16).
    pub fn pressure(&self, rho: f64, t: f64) -> f64 {
        self.at(t).pressure(rho)
    }

    /// `∂P/∂ρ` at constant T [Pa·m³/kg].
    pub fn dp_drho(&self, rho: f64, t: f64) -> f64 {
        self.at(t).pressure_and_dp_drho(rho).1
    }

    /// `∂P/∂T` at constant density [Pa/K].
    pub fn dp_dt(&self, rho: f64, t: f64) -> f64 {
        if rho <= 0.0 {
            return 0.0;
        }
        let (_, da) = self.attraction(t);
        let v = self.molar_volume(rho);
        let d = v * v + 2.0 * self.b * v - self.b * self.b;
        R_GAS / (v - self.b) - da / d
    }

    /// Isothermal bulk modulus `K = ρ·∂P/∂ρ` \[Pa\].
    pub fn bulk_modulus(&self, rho: f64, t: f64) -> f64 {
        rho * self.dp_drho(rho, t)
    }

    /// PR molar volume of density `rho`.
    pub fn molar_volume(&self, rho: f64) -> f64 {
        self.molar_mass / rho + self.volume_shift
    }

    /// Largest density \[kg/m³\] (covolume limit).
    pub fn max_density(&self) -> f64 {
        self.molar_mass / (self.b - self.volume_shift)
    }

    /// Real roots `Z > B` of the PR cubic at (P, T), sorted ascending, polished by Newton in v.
    fn z_roots(&self, p: f64, t: f64) -> ([f64; 3], usize) {
        let c = self.at(t);
        let a_ = c.a * p / (c.rt * c.rt);
        let b_ = c.b * p / c.rt;
        // Z³ + p2 Z² + p1 Z + p0 = 0
        let p2 = -(1.0 - b_);
        let p1 = a_ - 3.0 * b_ * b_ - 2.0 * b_;
        let p0 = -(a_ * b_ - b_ * b_ - b_ * b_ * b_);
        let q = (3.0 * p1 - p2 * p2) / 9.0;
        let r = (9.0 * p2 * p1 - 27.0 * p0 - 2.0 * p2 * p2 * p2) / 54.0;
        let disc = q * q * q + r * r;
        let mut roots = [0.0; 3];
        let n;
        if disc > 0.0 {
            let sd = disc.sqrt();
            roots[0] = (r + sd).cbrt() + (r - sd).cbrt() - p2 / 3.0;
            n = 1;
        } else {
            let mq = (-q).max(0.0);
            let denom = (mq * mq * mq).sqrt();
            let arg = if denom > 0.0 {
                (r / denom).clamp(-1.0, 1.0)
            } else {
                0.0
            };
            let th = arg.acos();
            let m = 2.0 * mq.sqrt();
            for k in 0..3 {
                roots[k] =
                    m * ((th + 2.0 * std::f64::consts::PI * k as f64) / 3.0).cos() - p2 / 3.0;
            }
            n = 3;
        }
        // keep Z > B, polish in v (two Newton steps, kept above b)
        let mut out = [0.0; 3];
        let mut m = 0;
        for &z in roots.iter().take(n) {
            if !(z > b_) || !z.is_finite() {
                continue;
            }
            let mut v = z * c.rt / p;
            for _ in 0..3 {
                let f = c.pressure_molar(v) - p;
                let d = c.dp_dv(v);
                if d >= 0.0 || !d.is_finite() {
                    break;
                }
                let vn = v - f / d;
                if vn > c.b && vn.is_finite() {
                    v = vn;
                }
            }
            out[m] = v * p / c.rt;
            m += 1;
        }
        out[..m].sort_by(|x, y| x.partial_cmp(y).unwrap_or(std::cmp::Ordering::Equal));
        (out, m)
    }

    /// PR molar volume [m³/kmol] at (P, T) on `branch`. For a single real root (supercritical,
    /// or outside the three-root region) that root is returned for either branch, except that a
    /// `Liquid` request below the liquid spinodal (only a vapour-like root, `v` above the
    /// critical molar volume while `T < Tc`) is an error.
    pub fn molar_volume_at(&self, p: f64, t: f64, branch: Branch) -> Result<f64, FlowError> {
        if !(p.is_finite() && p > 0.0 && t.is_finite() && t > 0.0) {
            return Err(FlowError::NoDensityRoot {
                branch: branch_name(branch),
                pressure: p,
                temperature: t,
            });
        }
        let (z, m) = self.z_roots(p, t);
        if m == 0 {
            return Err(FlowError::NoDensityRoot {
                branch: branch_name(branch),
                pressure: p,
                temperature: t,
            });
        }
        let rt = R_GAS * t;
        let zc = if branch == Branch::Liquid {
            z[0]
        } else {
            z[m - 1]
        };
        let v = zc * rt / p;
        if branch == Branch::Liquid && m == 1 && t < self.critical_temperature {
            // Vapour-like single root: the liquid does not exist at this pressure.
            let vc = 0.30740 * R_GAS * self.critical_temperature / self.critical_pressure;
            if v > vc {
                return Err(FlowError::NoDensityRoot {
                    branch: "liquid",
                    pressure: p,
                    temperature: t,
                });
            }
        }
        Ok(v)
    }

    /// Density \[kg/m³\] at (P, T) on `branch` (see [`PengRobinson::molar_volume_at`]).
    pub fn density(&self, p: f64, t: f64, branch: Branch) -> Result<f64, FlowError> {
        let v = self.molar_volume_at(p, t, branch)?;
        Ok(self.molar_mass / (v - self.volume_shift))
    }

    /// The liquid spinodal at `t` < Tc: the PR molar volume where `∂P/∂v = 0` on the liquid side,
    /// returned as (density \[kg/m³\], pressure \[Pa\]). `None` at or above Tc.
    pub fn liquid_spinodal(&self, t: f64) -> Option<(f64, f64)> {
        if !(t > 0.0 && t < self.critical_temperature) {
            return None;
        }
        let c = self.at(t);
        let vc = 0.30740 * R_GAS * self.critical_temperature / self.critical_pressure;
        // ∂P/∂v < 0 just above b and > 0 at vc for T < Tc: bisect.
        let (mut lo, mut hi) = (c.b * (1.0 + 1e-12), vc);
        if c.dp_dv(hi) <= 0.0 {
            return None;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if c.dp_dv(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-15 * hi {
                break;
            }
        }
        Some((c.density_of_molar(lo), c.pressure_molar(lo)))
    }

    /// The vapour spinodal at `t` < Tc as (PR molar volume, pressure).
    fn vapour_spinodal(&self, t: f64) -> Option<(f64, f64)> {
        if !(t > 0.0 && t < self.critical_temperature) {
            return None;
        }
        let c = self.at(t);
        let vc = 0.30740 * R_GAS * self.critical_temperature / self.critical_pressure;
        let mut hi = (4.0 * c.a / c.rt).max(10.0 * vc);
        while c.dp_dv(hi) >= 0.0 {
            hi *= 2.0;
        }
        let mut lo = vc;
        if c.dp_dv(lo) <= 0.0 {
            return None;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if c.dp_dv(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-15 * hi {
                break;
            }
        }
        Some((hi, c.pressure_molar(hi)))
    }

    /// ln of the fugacity coefficient at compressibility Z and (A, B) (standard PR).
    fn ln_phi(z: f64, a_: f64, b_: f64) -> f64 {
        let s2 = std::f64::consts::SQRT_2;
        z - 1.0
            - (z - b_).ln()
            - a_ / (2.0 * s2 * b_) * ((z + (1.0 + s2) * b_) / (z + (1.0 - s2) * b_)).ln()
    }

    /// Vapour–liquid saturation at `t` < Tc by equal fugacities (the Péneloux shift of a pure
    /// fluid does not change the equilibrium pressure). Returns (P_sat \[Pa\], ρ_liquid, ρ_vapour)
    /// or `None` at or above Tc or if no three-root region with P > 0 exists.
    pub fn saturation(&self, t: f64) -> Option<(f64, f64, f64)> {
        let (_, p_sp_l) = self.liquid_spinodal(t)?;
        let (_, p_sp_g) = self.vapour_spinodal(t)?;
        let c = self.at(t);
        let mut lo = p_sp_l.max(p_sp_g * 1e-300).max(1e-300);
        let mut hi = p_sp_g;
        if !(hi > lo) {
            return None;
        }
        let g = |p: f64| -> Option<(f64, f64, f64)> {
            let (z, m) = self.z_roots(p, t);
            if m < 2 {
                return None;
            }
            let a_ = c.a * p / (c.rt * c.rt);
            let b_ = c.b * p / c.rt;
            Some((
                Self::ln_phi(z[0], a_, b_) - Self::ln_phi(z[m - 1], a_, b_),
                z[0],
                z[m - 1],
            ))
        };
        // g > 0 below P_sat (vapour stable), g < 0 above; bisect in ln P.
        let mut best = None;
        for _ in 0..300 {
            let mid = (0.5 * (lo.ln() + hi.ln())).exp();
            match g(mid) {
                Some((gv, zl, zv)) => {
                    best = Some((mid, zl, zv));
                    if gv > 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                None => {
                    // At the edges of the three-root region one root merges; shrink toward the middle.
                    if mid < 0.5 * (lo + hi) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
            }
            if hi - lo <= 1e-14 * hi {
                break;
            }
        }
        let (p, zl, zv) = best?;
        let vl = zl * c.rt / p;
        let vv = zv * c.rt / p;
        Some((p, c.density_of_molar(vl), c.density_of_molar(vv)))
    }
}

fn branch_name(b: Branch) -> &'static str {
    match b {
        Branch::Liquid => "liquid",
        Branch::Gas => "gas",
    }
}
