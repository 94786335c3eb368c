//! The phase split of Eq. 29: both phases share one pressure, find the liquid fraction α_q with
//! `P_q(m_q/(α_q·V)) = P_p(m_p/((1 − α_q)·V))`, plus the edge-state clamps of spec §3.2.
//!
//! The unknown is carried as the pair of phase volumes `(V_q, V_p)` with `V_q + V_p = V`, each
//! updated by the same increment. This keeps the minority phase's volume to full relative
//! precision (a 1e-30 kg gas bubble occupies ~1e-22 of the VP, far below the spacing of doubles
//! near 1), so `1 − α_q` is never formed by cancellation.
//!
//! On the bracket `(V_q,min, V_q,max)` the residual `f = P_q − P_p` is strictly decreasing:
//! `df/dV_q = −ρ_q·P_q'/V_q − ρ_p·P_p'/V_p < 0` as long as both phases are on branches with
//! `∂P/∂ρ > 0`. The lower end is the liquid covolume (`P_q → +∞`), the upper end the gas covolume
//! (`P_p → +∞`) or the liquid spinodal, whichever comes first. A safeguarded Newton iteration
//! (Newton inside the bracket, bisection otherwise) is therefore globally convergent.

use crate::eos::PrAt;
use crate::fluids::{Fluids, SaturationPoint};

/// Which edge state, if any, a virtual pore is in (spec §3.2). Counted by the state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum EdgeState {
    /// An ordinary state.
    #[default]
    Normal,
    /// No mass at all: vacuum, P = 0.
    Empty,
    /// Liquid-only VP expanded below its saturated-liquid density: clamped to the vapour pressure
    /// (a vapour cavity of negligible mass forms; phase change is not modelled).
    Cavitating,
    /// Two-phase VP whose common pressure is below the liquid's vapour pressure (metastable
    /// liquid; allowed down to the spinodal, counted).
    MetastableLiquid,
    /// Two-phase VP whose liquid would have to expand beyond its spinodal: the liquid is held at
    /// the spinodal density and the pressure is the gas pressure.
    SpinodalClamp,
    /// Liquid above its critical temperature (no saturation curve; PR is single-rooted).
    Supercritical,
}

/// Result of the phase split of one virtual pore.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhaseSplit {
    /// Common pressure \[Pa\].
    pub pressure: f64,
    /// Liquid volume fraction α_q [-].
    pub alpha_q: f64,
    /// Gas volume fraction α_p [-] (= 1 − α_q, carried separately for precision).
    pub alpha_p: f64,
    /// Liquid density \[kg/m³\] (0 if no liquid).
    pub rho_q: f64,
    /// Gas density \[kg/m³\] (0 if no gas).
    pub rho_p: f64,
    /// Isothermal mixture bulk modulus \[Pa\]: `1/K = α_q/K_q + α_p/K_p` (Wood).
    pub bulk_modulus: f64,
    /// Liquid bulk modulus `ρ_q·∂P/∂ρ_q` \[Pa\] (0 if absent).
    pub bulk_modulus_q: f64,
    /// Gas bulk modulus `ρ_p·∂P/∂ρ_p` \[Pa\] (0 if absent).
    pub bulk_modulus_p: f64,
    /// `V·∂P/∂m_q` at fixed V and m_p [Pa·m³/kg]; 0 when the liquid is absent (computed on
    /// demand from the EOS by the stability limit).
    pub dp_dm_q: f64,
    /// `V·∂P/∂m_p` at fixed V and m_q [Pa·m³/kg]; 0 when the gas is absent.
    pub dp_dm_p: f64,
    /// Edge state.
    pub edge: EdgeState,
    /// Newton/bisection iterations used (0 for single-phase VPs).
    pub iterations: u32,
}

/// Why a phase split failed (the caller adds the VP index).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SplitFailure {
    /// The masses do not fit below the covolumes.
    Overfilled,
    /// Liquid-only VP in the unstable part of its EOS (near-critical, above the table).
    UnstableLiquid,
    /// Gas-only VP in the unstable part of its EOS (subcritical gas inside its dome).
    UnstableGas,
    /// Negative or non-finite input.
    BadInput,
}

impl SplitFailure {
    /// Human-readable description.
    pub fn describe(self) -> &'static str {
        match self {
            SplitFailure::Overfilled => {
                "overfilled: masses exceed the Peng-Robinson covolume limit"
            }
            SplitFailure::UnstableLiquid => {
                "liquid-only state in the unstable (spinodal) region of its EOS"
            }
            SplitFailure::UnstableGas => {
                "gas-only state in the unstable (spinodal) region of its EOS"
            }
            SplitFailure::BadInput => "negative or non-finite mass, volume or temperature",
        }
    }
}

/// Relative pressure tolerance of the two-phase solve.
pub const SPLIT_REL_TOL: f64 = 1e-9;
/// Absolute pressure tolerance of the two-phase solve \[Pa\].
pub const SPLIT_ABS_TOL: f64 = 1e-6;
/// Iteration cap (bisection alone needs ~1100 halvings to span the full double range; the
/// safeguarded Newton typically needs 1–4 iterations warm-started).
const MAX_ITER: u32 = 400;

/// Solves the phase split of one virtual pore.
///
/// `m_q`, `m_p` \[kg\], `volume` \[m³\], `temperature` \[K\]; `guess = (α_q, α_p)` from the previous
/// state (warm start; any values in [0, 1] are accepted).
pub fn phase_split(
    fluids: &Fluids,
    m_q: f64,
    m_p: f64,
    volume: f64,
    temperature: f64,
    guess: (f64, f64),
) -> Result<PhaseSplit, SplitFailure> {
    if !(m_q >= 0.0
        && m_p >= 0.0
        && m_q.is_finite()
        && m_p.is_finite()
        && volume > 0.0
        && volume.is_finite()
        && temperature > 0.0
        && temperature.is_finite())
    {
        return Err(SplitFailure::BadInput);
    }
    let eq = fluids.liquid.at(temperature);
    let eg = fluids.gas.at(temperature);
    let sat = fluids.liquid_saturation.at(temperature);
    let supercritical = temperature >= fluids.liquid.critical_temperature;
    split_with(&eq, &eg, sat, supercritical, m_q, m_p, volume, guess)
}

/// [`phase_split`] with the per-temperature coefficients already evaluated (hot path).
#[inline]
pub fn split_with(
    eq: &PrAt,
    eg: &PrAt,
    sat: Option<SaturationPoint>,
    supercritical: bool,
    m_q: f64,
    m_p: f64,
    volume: f64,
    guess: (f64, f64),
) -> Result<PhaseSplit, SplitFailure> {
    let v = volume;
    if m_q == 0.0 && m_p == 0.0 {
        return Ok(PhaseSplit {
            pressure: 0.0,
            alpha_q: 0.0,
            alpha_p: 1.0,
            rho_q: 0.0,
            rho_p: 0.0,
            bulk_modulus: 0.0,
            bulk_modulus_q: 0.0,
            bulk_modulus_p: 0.0,
            // Ideal-gas limits: the first mass to arrive raises P by (RT/W)·m/V.
            dp_dm_q: eq.rt / eq.w,
            dp_dm_p: eg.rt / eg.w,
            edge: EdgeState::Empty,
            iterations: 0,
        });
    }
    if m_p == 0.0 {
        let rho = m_q / v;
        if rho >= eq.max_density() {
            return Err(SplitFailure::Overfilled);
        }
        if let Some(s) = sat {
            if rho < s.rho_liquid {
                // Cavity at the vapour pressure; its stiffness is the vapour's (≈ P_sat).
                let k = s.pressure;
                return Ok(PhaseSplit {
                    pressure: s.pressure,
                    alpha_q: rho / s.rho_liquid,
                    alpha_p: 1.0 - rho / s.rho_liquid,
                    rho_q: s.rho_liquid,
                    rho_p: 0.0,
                    bulk_modulus: k,
                    bulk_modulus_q: k,
                    bulk_modulus_p: 0.0,
                    dp_dm_q: k / s.rho_liquid,
                    dp_dm_p: 0.0,
                    edge: EdgeState::Cavitating,
                    iterations: 0,
                });
            }
        }
        let (p, dp) = eq.pressure_and_dp_drho(rho);
        if !(dp > 0.0) {
            return Err(SplitFailure::UnstableLiquid);
        }
        return Ok(PhaseSplit {
            pressure: p,
            alpha_q: 1.0,
            alpha_p: 0.0,
            rho_q: rho,
            rho_p: 0.0,
            bulk_modulus: rho * dp,
            bulk_modulus_q: rho * dp,
            bulk_modulus_p: 0.0,
            dp_dm_q: dp,
            dp_dm_p: 0.0,
            edge: if supercritical {
                EdgeState::Supercritical
            } else {
                EdgeState::Normal
            },
            iterations: 0,
        });
    }
    if m_q == 0.0 {
        let rho = m_p / v;
        if rho >= eg.max_density() {
            return Err(SplitFailure::Overfilled);
        }
        let (p, dp) = eg.pressure_and_dp_drho(rho);
        if !(dp > 0.0) {
            return Err(SplitFailure::UnstableGas);
        }
        return Ok(PhaseSplit {
            pressure: p,
            alpha_q: 0.0,
            alpha_p: 1.0,
            rho_q: 0.0,
            rho_p: rho,
            bulk_modulus: rho * dp,
            bulk_modulus_q: 0.0,
            bulk_modulus_p: rho * dp,
            dp_dm_q: 0.0,
            dp_dm_p: dp,
            edge: EdgeState::Normal,
            iterations: 0,
        });
    }
    if let Some(s) = two_phase_fast(eq, eg, sat, supercritical, m_q, m_p, v, guess) {
        return Ok(s);
    }
    two_phase(eq, eg, sat, supercritical, m_q, m_p, v, guess)
}

/// The common case without a bracket: the warm start is on both stable branches and up to four
/// Newton steps from it land within the tolerance (Taylor remainder `½|f''|δ²`, the step limited to 1 %
/// of either phase volume so the curvature bound holds). Since `f` is strictly decreasing on the
/// stable branches, a point within tolerance there is the unique root. Otherwise `None`.
#[allow(clippy::too_many_arguments)]
#[inline]
fn two_phase_fast(
    eq: &PrAt,
    eg: &PrAt,
    sat: Option<SaturationPoint>,
    supercritical: bool,
    m_q: f64,
    m_p: f64,
    v: f64,
    guess: (f64, f64),
) -> Option<PhaseSplit> {
    let (gq, gp) = guess;
    let mm = &Mass::new(m_q, m_p);
    let (x, y) = if gq <= gp {
        (gq * v, v - gq * v)
    } else {
        (v - gp * v, gp * v)
    };
    if !(x > 0.0 && y > 0.0) {
        return None;
    }
    let rho_floor = sat.map_or(0.0, |s| s.rho_spinodal * (1.0 + 1e-6));
    let (qmax, pmax) = (
        eq.max_density() * (1.0 - 1e-14),
        eg.max_density() * (1.0 - 1e-14),
    );
    let ok = |x: f64, y: f64| {
        x > 0.0 && y > 0.0 && m_q < qmax * x && m_q > rho_floor * x && m_p < pmax * y
    };
    if !ok(x, y) {
        return None;
    }
    let edge = |p: f64| match sat {
        Some(s) if p < s.pressure => EdgeState::MetastableLiquid,
        _ if supercritical => EdgeState::Supercritical,
        _ => EdgeState::Normal,
    };
    let (mut x, mut y) = (x, y);
    // A few unbracketed Newton steps (quadratic from the predictor); any step leaving the
    // stable region or moving more than 1 % of a phase volume hands over to the bracketed solver.
    for it in 1..=4u32 {
        let (f, df, curv, pq, pp, dq, dp, rp_y) = residual(eq, eg, mm, x, y);
        if !(dq > 0.0 && dp > 0.0 && df < 0.0) {
            return None;
        }
        let tol = SPLIT_REL_TOL * pq.abs().max(pp.abs()) + SPLIT_ABS_TOL;
        if f.abs() <= tol {
            return Some(finish(mm, v, x, y, pp, dq, dp, edge(pp), it));
        }
        let d = -f / df;
        let (nx, ny) = (x + d, y - d);
        if !(d.abs() <= 0.01 * x.min(y) && ok(nx, ny)) {
            return None;
        }
        if 0.5 * curv * d * d <= tol {
            // Gas pressure moved linearly: P_p(y − δ) = P_p − dP_p/dV_p·δ, dP_p/dV_p = −∂P/∂ρ·ρ/y.
            let p = pp + dp * rp_y * d;
            return Some(finish(mm, v, nx, ny, p, dq, dp, edge(p), it));
        }
        x = nx;
        y = ny;
    }
    None
}

/// A `[liquid, gas]` pair: the two phases of the explicit fast path are evaluated side by
/// side, so that the compiler can use two-lane vector instructions for the EOS.
type Pair = [f64; 2];

#[inline(always)]
fn lanes(f: impl Fn(usize) -> f64) -> Pair {
    [f(0), f(1)]
}

/// The explicit sub-step's two-phase split from predicted phase volumes `(x, y)` (`x + y = V`,
/// the smaller one accurate): one EOS evaluation and at most one Newton step, accepted only
/// by the tests of [`split_with`]'s fast path (residual within tolerance at the prediction,
/// or a step of at most 1 % of either phase volume whose Taylor remainder `½|f''|δ²` is within
/// it, both phases on their stable branches). The same answer as that path to round-off, with
/// 7 divisions (two of them packed pairs) instead of ~14: PR (Eq. 16) is evaluated in the
/// molar volume `v_k = (W/m_k)·V_k + s` (one division per phase for `1/(v − b)` and `1/d`), so
/// `df/dV_q = (W/m_q)·P_q'(v_q) + (W/m_p)·P_p'(v_p)` needs no `1/V_k`, and the final
/// reciprocals share one division. `None` hands over to [`split_with`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn two_phase_predicted(
    eq: &PrAt,
    eg: &PrAt,
    sat: Option<SaturationPoint>,
    supercritical: bool,
    m_q: f64,
    m_p: f64,
    v: f64,
    x: f64,
    y: f64,
) -> Option<PhaseSplit> {
    let rho_floor = sat.map_or(0.0, |s| s.rho_spinodal * (1.0 + 1e-6));
    if !(x > 0.0 && y > 0.0 && m_q > rho_floor * x) {
        return None;
    }
    let (rt, a, b, sh, w) = (
        [eq.rt, eg.rt],
        [eq.a, eg.a],
        [eq.b, eg.b],
        [eq.s, eg.s],
        [eq.w, eg.w],
    );
    let m = [m_q, m_p];
    let vol = [x, y];
    let inv_m = lanes(|l| 1.0 / m[l]);
    let wm = lanes(|l| w[l] * inv_m[l]);
    // Shrink the covolume ends by a relative 1e-14 as the bracketed solver does.
    let bmin = lanes(|l| b[l] + 1e-14 * (b[l] - sh[l]));
    let vm = lanes(|l| wm[l] * vol[l] + sh[l]);
    if !(vm[0] > bmin[0] && vm[1] > bmin[1]) {
        return None;
    }
    let vb = lanes(|l| vm[l] - b[l]);
    let dd = lanes(|l| vm[l] * vm[l] + 2.0 * b[l] * vm[l] - b[l] * b[l]);
    let r = lanes(|l| 1.0 / (vb[l] * dd[l]));
    let inv_vb = lanes(|l| dd[l] * r[l]);
    let inv_d = lanes(|l| vb[l] * r[l]);
    let two_vb = lanes(|l| 2.0 * (vm[l] + b[l]));
    let a_d2 = lanes(|l| a[l] * inv_d[l] * inv_d[l]);
    let rt_vb = lanes(|l| rt[l] * inv_vb[l]);
    let rt_vb2 = lanes(|l| rt_vb[l] * inv_vb[l]);
    let pr = lanes(|l| rt_vb[l] - a[l] * inv_d[l]);
    // dP/dv < 0 on both stable branches (then df/dV_q < 0).
    let dpdv = lanes(|l| a_d2[l] * two_vb[l] - rt_vb2[l]);
    if !(dpdv[0] < 0.0 && dpdv[1] < 0.0) {
        return None;
    }
    let (pq, pp) = (pr[0], pr[1]);
    let f = pq - pp;
    let tol = SPLIT_REL_TOL * pq.abs().max(pp.abs()) + SPLIT_ABS_TOL;
    let (nx, ny, p) = if f.abs() <= tol {
        (x, y, pp)
    } else {
        // d²P/dV_k² = (W/m)²·d²P/dv².
        let curv = lanes(|l| {
            let d2 = 2.0
                * (rt_vb2[l] * inv_vb[l] - a_d2[l] + a_d2[l] * two_vb[l] * two_vb[l] * inv_d[l]);
            (d2 * wm[l] * wm[l]).abs()
        });
        let df = wm[0] * dpdv[0] + wm[1] * dpdv[1];
        let d = -f / df;
        let (nx, ny) = (x + d, y - d);
        if !(d.abs() <= 0.01 * x.min(y)
            && 0.5 * (curv[0] + curv[1]) * d * d <= tol
            && wm[0] * nx + sh[0] > bmin[0]
            && wm[1] * ny + sh[1] > bmin[1]
            && m_q > rho_floor * nx)
        {
            return None;
        }
        // The gas pressure moves linearly: P_p(V_p − δ) = P_p − (W/m_p)·P_p'(v_p)·δ.
        (nx, ny, pp - wm[1] * dpdv[1] * d)
    };
    // ∂P/∂ρ at the evaluated point, `−(W/m)·V_k²/m·dP/dv` (what the Newton loop of
    // `two_phase_fast` hands to `finish`).
    let drho = lanes(|l| -dpdv[l] * wm[l] * vol[l] * vol[l] * inv_m[l]);
    // 1/x', 1/y', 1/V from one division (volumes ≥ ~1e-90 m³: far from underflow; else hand over).
    let prod = nx * ny * v;
    if !(prod > 1e-280 && prod.is_finite()) {
        return None;
    }
    let rr = 1.0 / prod;
    let nvol = [nx, ny];
    let inv_vol = [ny * v * rr, nx * v * rr];
    let inv_v = nx * ny * rr;
    let rho = lanes(|l| m[l] * inv_vol[l]);
    let alpha = lanes(|l| nvol[l] * inv_v);
    let kk = lanes(|l| rho[l] * drho[l]);
    // Wood: 1/K = α_q/K_q + α_p/K_p.
    let k = kk[0] * kk[1] / (alpha[0] * kk[1] + alpha[1] * kk[0]);
    // V·∂P/∂m_k = K/ρ_k = K·V_k/m_k.
    let dpdm = lanes(|l| k * nvol[l] * inv_m[l]);
    let edge = match sat {
        Some(s) if p < s.pressure => EdgeState::MetastableLiquid,
        _ if supercritical => EdgeState::Supercritical,
        _ => EdgeState::Normal,
    };
    Some(PhaseSplit {
        pressure: p,
        alpha_q: alpha[0],
        alpha_p: alpha[1],
        rho_q: rho[0],
        rho_p: rho[1],
        bulk_modulus: k,
        bulk_modulus_q: kk[0],
        bulk_modulus_p: kk[1],
        dp_dm_q: dpdm[0],
        dp_dm_p: dpdm[1],
        edge,
        iterations: 1,
    })
}

/// The explicit sub-step's split of a liquid-only VP (`m_p = 0`, `m_q > 0`): [`split_with`]'s
/// single-phase liquid branch with two divisions instead of seven (Eq. 16 in the molar
/// volume `v = W·V/m_q + s`, `1/m_q` and `1/V` from one division). `None` (the general
/// path decides) for an overfilled, cavitating or unstable VP.
#[inline(always)]
pub(crate) fn liquid_only(
    eq: &PrAt,
    sat: Option<SaturationPoint>,
    supercritical: bool,
    m_q: f64,
    v: f64,
) -> Option<PhaseSplit> {
    let prod = m_q * v;
    if !(prod > 1e-280 && prod.is_finite()) {
        return None;
    }
    let r = 1.0 / prod;
    let (inv_m, inv_v) = (v * r, m_q * r);
    let rho = m_q * inv_v;
    if let Some(s) = sat {
        if rho < s.rho_liquid {
            return None;
        }
    }
    let wm = eq.w * inv_m;
    let vm = wm * v + eq.s;
    // The covolume limit ρ < W/(b − s), as `v − s > b − s`.
    let vb = vm - eq.b;
    if !(wm * v > eq.b - eq.s && vb > 0.0) {
        return None;
    }
    let d = vm * vm + 2.0 * eq.b * vm - eq.b * eq.b;
    let rr = 1.0 / (vb * d);
    let (inv_vb, inv_d) = (d * rr, vb * rr);
    let rt_vb = eq.rt * inv_vb;
    let p = rt_vb - eq.a * inv_d;
    let dpdv = eq.a * inv_d * inv_d * 2.0 * (vm + eq.b) - rt_vb * inv_vb;
    // ∂P/∂ρ = −dP/dv·(v − s)²/W = −dP/dv·W·V²/m².
    let dp = -dpdv * wm * v * v * inv_m;
    if !(dp > 0.0) {
        return None;
    }
    let k = rho * dp;
    Some(PhaseSplit {
        pressure: p,
        alpha_q: 1.0,
        alpha_p: 0.0,
        rho_q: rho,
        rho_p: 0.0,
        bulk_modulus: k,
        bulk_modulus_q: k,
        bulk_modulus_p: 0.0,
        dp_dm_q: dp,
        dp_dm_p: 0.0,
        edge: if supercritical {
            EdgeState::Supercritical
        } else {
            EdgeState::Normal
        },
        iterations: 0,
    })
}

/// The two masses of a two-phase split with their reciprocals (the masses are fixed during
/// the iteration, so `W/m` and `1/m` are formed once: divisions dominate the split's cost).
#[derive(Clone, Copy)]
struct Mass {
    m_q: f64,
    m_p: f64,
    inv_q: f64,
    inv_p: f64,
}

impl Mass {
    #[inline]
    fn new(m_q: f64, m_p: f64) -> Self {
        Self {
            m_q,
            m_p,
            inv_q: 1.0 / m_q,
            inv_p: 1.0 / m_p,
        }
    }
}

/// Pressure, `∂P/∂ρ` and `d²P/dV_k²` of one phase of mass `m` (`inv_m = 1/m`) in volume `vk`.
/// The PR molar volume `v = (W/m)·V_k + s` is linear in V_k, so `dP/dV_k = (W/m)·dP/dv` and
/// `d²P/dV_k² = (W/m)²·d²P/dv²`; `∂P/∂ρ = −(V_k/ρ)·dP/dV_k`. Two divisions.
#[inline]
fn phase_eval(c: &PrAt, inv_m: f64, vk: f64) -> (f64, f64, f64) {
    let wm = c.w * inv_m;
    let v = wm * vk + c.s;
    let d = v * v + 2.0 * c.b * v - c.b * c.b;
    let inv_vb = 1.0 / (v - c.b);
    let inv_d = 1.0 / d;
    let p = c.rt * inv_vb - c.a * inv_d;
    let two_vb = 2.0 * (v + c.b);
    let a_d2 = c.a * inv_d * inv_d;
    let rt_vb2 = c.rt * inv_vb * inv_vb;
    let dpdv = -rt_vb2 + a_d2 * two_vb;
    let d2pdv2 = 2.0 * rt_vb2 * inv_vb - 2.0 * a_d2 + 2.0 * a_d2 * two_vb * two_vb * inv_d;
    // ∂P/∂ρ = −(V_k/ρ)·(W/m)·dP/dv = −(V_k²/m)·(W/m)·dP/dv
    (p, -dpdv * wm * vk * vk * inv_m, d2pdv2 * wm * wm)
}

/// Residual f = P_q − P_p at phase volumes (x, y), its derivative with respect to V_q, the
/// curvature bound `|P_q''| + |P_p''|`, the two pressures, the two `∂P/∂ρ` and `ρ_p/V_p`.
#[inline]
fn residual(
    eq: &PrAt,
    eg: &PrAt,
    mm: &Mass,
    x: f64,
    y: f64,
) -> (f64, f64, f64, f64, f64, f64, f64, f64) {
    let (pq, dq, cq) = phase_eval(eq, mm.inv_q, x);
    let (pp, dp, cp) = phase_eval(eg, mm.inv_p, y);
    let (inv_x, inv_y) = (1.0 / x, 1.0 / y);
    let rq_x = mm.m_q * inv_x * inv_x;
    let rp_y = mm.m_p * inv_y * inv_y;
    let df = -dq * rq_x - dp * rp_y;
    (pq - pp, df, cq.abs() + cp.abs(), pq, pp, dq, dp, rp_y)
}

#[allow(clippy::too_many_arguments)]
fn two_phase(
    eq: &PrAt,
    eg: &PrAt,
    sat: Option<SaturationPoint>,
    supercritical: bool,
    m_q: f64,
    m_p: f64,
    v: f64,
    guess: (f64, f64),
) -> Result<PhaseSplit, SplitFailure> {
    let mm = &Mass::new(m_q, m_p);
    // Bracket ends as (V_q, V_p) pairs, each built from its own physical definition.
    // Shrink the covolume ends by a relative 1e-14 so the EOS stays finite there.
    let x_min = m_q / (eq.max_density() * (1.0 - 1e-14));
    let y_min = m_p / (eg.max_density() * (1.0 - 1e-14));
    let mut lo = (x_min, v - x_min);
    let mut hi = (v - y_min, y_min);
    let mut top_is_spinodal = false;
    let mut x_top = f64::INFINITY;
    if let Some(s) = sat {
        // Stay a hair on the stable side of the (tabulated) spinodal.
        let x_sp = m_q / (s.rho_spinodal * (1.0 + 1e-6));
        if x_sp < hi.0 {
            hi = (x_sp, v - x_sp);
            top_is_spinodal = true;
            x_top = x_sp;
        }
    }
    // Non-empty bracket, tested on sums of positive numbers (no cancellation).
    let non_empty = if top_is_spinodal {
        x_min < x_top
    } else {
        x_min + y_min < v
    };
    if !non_empty {
        return Err(SplitFailure::Overfilled);
    }
    let mut iterations = 0u32;
    // Warm start: the minority phase's fraction is the accurate one.
    let (gq, gp) = guess;
    let mut cur = if gq.is_finite() && gp.is_finite() && gq >= 0.0 && gp >= 0.0 {
        if gq <= gp {
            (gq * v, v - gq * v)
        } else {
            (v - gp * v, gp * v)
        }
    } else {
        (f64::NAN, f64::NAN)
    };
    if !inside(cur, lo, hi) {
        cur = midpoint(lo, hi, v);
    }
    loop {
        let (f, df, curv, pq, pp, dq, dp, rp_y) = residual(eq, eg, mm, cur.0, cur.1);
        iterations += 1;
        let scale = pq.abs().max(pp.abs());
        if f.abs() <= SPLIT_REL_TOL * scale + SPLIT_ABS_TOL || iterations >= MAX_ITER {
            let p = pp; // the gas pressure: free of the liquid's cancellation error (~1e-6 Pa)
            let edge = match sat {
                Some(s) if p < s.pressure => EdgeState::MetastableLiquid,
                _ if supercritical => EdgeState::Supercritical,
                _ => EdgeState::Normal,
            };
            return Ok(finish(mm, v, cur.0, cur.1, p, dq, dp, edge, iterations));
        }
        if f > 0.0 {
            lo = cur;
        } else {
            hi = cur;
        }
        // Newton step on V_q (V_p moves by the opposite amount).
        let d = -f / df;
        let newton = (cur.0 + d, cur.1 - d);
        if d.is_finite()
            && inside(newton, lo, hi)
            && 0.5 * curv * d * d <= SPLIT_REL_TOL * scale + SPLIT_ABS_TOL
        {
            // The Newton step lands within tolerance (Taylor remainder ½|f''|δ² bounded by the
            // curvature): accept it without another EOS evaluation. The gas pressure moves
            // linearly, `P_p(y − δ) = P_p + ∂P/∂ρ_p·(ρ_p/y)·δ`.
            let p = pp + dp * rp_y * d;
            let edge = match sat {
                Some(s) if p < s.pressure => EdgeState::MetastableLiquid,
                _ if supercritical => EdgeState::Supercritical,
                _ => EdgeState::Normal,
            };
            return Ok(finish(
                mm, v, newton.0, newton.1, p, dq, dp, edge, iterations,
            ));
        }
        let next = if d.is_finite() && inside(newton, lo, hi) {
            newton
        } else {
            midpoint(lo, hi, v)
        };
        if next == cur || !inside(next, lo, hi) {
            // The bracket has collapsed to adjacent doubles: machine precision reached. If the
            // residual is still positive against the spinodal end, the gas pressure lies below
            // the liquid spinodal pressure: clamp the liquid at its spinodal (f(hi) was never
            // negative, so every iterate had f > 0 and the bracket closed onto hi).
            if top_is_spinodal && f > 0.0 && f > SPLIT_REL_TOL * scale + SPLIT_ABS_TOL {
                let (_, _, _, _, pp, dq, dp, _) = residual(eq, eg, mm, hi.0, hi.1);
                return Ok(finish(
                    mm,
                    v,
                    hi.0,
                    hi.1,
                    pp,
                    dq,
                    dp,
                    EdgeState::SpinodalClamp,
                    iterations + 1,
                ));
            }
            let p = pp; // the gas pressure: free of the liquid's cancellation error (~1e-6 Pa)
            let edge = match sat {
                Some(s) if p < s.pressure => EdgeState::MetastableLiquid,
                _ => EdgeState::Normal,
            };
            return Ok(finish(mm, v, cur.0, cur.1, p, dq, dp, edge, iterations));
        }
        cur = next;
    }
}

/// Strictly inside the bracket, judged on the smaller (precisely represented) phase volume.
#[inline]
fn inside(p: (f64, f64), lo: (f64, f64), hi: (f64, f64)) -> bool {
    if !(p.0 > 0.0 && p.1 > 0.0) {
        return false;
    }
    if p.0 <= p.1 {
        p.0 > lo.0 && p.0 < hi.0
    } else {
        p.1 < lo.1 && p.1 > hi.1
    }
}

#[inline]
fn midpoint(lo: (f64, f64), hi: (f64, f64), v: f64) -> (f64, f64) {
    // For very wide brackets bisect the minority phase's volume geometrically so that tiny
    // volumes (1e-30 kg of one phase) are reached in tens, not a thousand, of halvings.
    let xm = if lo.0 > 0.0 && hi.0 > 1e3 * lo.0 {
        (lo.0 * hi.0).sqrt()
    } else {
        0.5 * (lo.0 + hi.0)
    };
    let ym = if hi.1 > 0.0 && lo.1 > 1e3 * hi.1 {
        (lo.1 * hi.1).sqrt()
    } else {
        0.5 * (lo.1 + hi.1)
    };
    // The smaller volume is the precise one; the larger follows from V.
    if xm <= ym {
        (xm, v - xm)
    } else {
        (v - ym, ym)
    }
}

#[allow(clippy::too_many_arguments)]
#[inline]
fn finish(
    mm: &Mass,
    v: f64,
    x: f64,
    y: f64,
    p: f64,
    dq: f64,
    dp: f64,
    edge: EdgeState,
    iterations: u32,
) -> PhaseSplit {
    let rho_q = mm.m_q / x;
    let rho_p = mm.m_p / y;
    let inv_v = 1.0 / v;
    let alpha_q = x * inv_v;
    let alpha_p = y * inv_v;
    let kq = rho_q * dq;
    let kp = rho_p * dp;
    let k = 1.0 / (alpha_q / kq + alpha_p / kp);
    PhaseSplit {
        pressure: p,
        alpha_q,
        alpha_p,
        rho_q,
        rho_p,
        bulk_modulus: k,
        bulk_modulus_q: kq,
        bulk_modulus_p: kp,
        // K/ρ_k = K·V_k/m_k
        dp_dm_q: k * x * mm.inv_q,
        dp_dm_p: k * y * mm.inv_p,
        edge,
        iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eos::Branch;

    /// The explicit fast path returns the root of Eq. 29 within the split tolerance, and the
    /// same split as the general solver to that tolerance, or hands over (`None`).
    #[test]
    fn predicted_split_matches_the_general_solver() {
        let fl = Fluids::table1();
        let mut accepted = 0;
        for &t in &[300.0, 343.15, 450.0] {
            let (eq, eg) = (fl.liquid.at(t), fl.gas.at(t));
            let sat = fl.liquid_saturation.at(t);
            for &p in &[2e5, 1.5e7, 9e7] {
                let rq = fl.liquid.density(p, t, Branch::Liquid).unwrap();
                let rg = fl.gas.density(p, t, Branch::Gas).unwrap();
                for &aq in &[1e-6, 0.3, 0.6, 0.999] {
                    let v = 2e-12;
                    let (mq, mp) = (aq * v * rq, (1.0 - aq) * v * rg);
                    for &err in &[0.0, 1e-7, 1e-5, 1e-3, 3e-2] {
                        // A prediction off by a relative `err` in the minority volume.
                        let (x, y) = if aq <= 0.5 {
                            let x = aq * v * (1.0 + err);
                            (x, v - x)
                        } else {
                            let y = (1.0 - aq) * v * (1.0 + err);
                            (v - y, y)
                        };
                        let Some(f) = two_phase_predicted(&eq, &eg, sat, false, mq, mp, v, x, y)
                        else {
                            continue;
                        };
                        accepted += 1;
                        let g =
                            split_with(&eq, &eg, sat, false, mq, mp, v, (aq, 1.0 - aq)).unwrap();
                        let tol = SPLIT_REL_TOL * p + SPLIT_ABS_TOL;
                        assert!(
                            (f.pressure - g.pressure).abs() <= 2.0 * tol,
                            "{t} {p} {aq} {err}"
                        );
                        let res =
                            eq.pressure(mq / (f.alpha_q * v)) - eg.pressure(mp / (f.alpha_p * v));
                        assert!(
                            res.abs() <= 2.0 * tol,
                            "residual {res} at {t} {p} {aq} {err}"
                        );
                        assert!((f.alpha_q - g.alpha_q).abs() <= 1e-6 * g.alpha_q.max(1e-12));
                        assert!((f.bulk_modulus / g.bulk_modulus - 1.0).abs() < 1e-3);
                        assert!(f.pressure.is_finite() && f.alpha_p > 0.0 && f.alpha_q > 0.0);
                    }
                }
            }
        }
        assert!(accepted > 20, "fast path taken {accepted} times");
    }

    /// The explicit liquid-only path equals the general single-phase branch to round-off.
    #[test]
    fn liquid_only_matches_the_general_solver() {
        let fl = Fluids::table1();
        for &t in &[300.0, 343.15, 500.0, 700.0] {
            let eq = fl.liquid.at(t);
            let sat = fl.liquid_saturation.at(t);
            let sc = t >= fl.liquid.critical_temperature;
            for &rho in &[1.0, 500.0, 950.0, 1000.0, 1100.0, 1300.0] {
                let v = 3e-13;
                let g = split_with(&eq, &eq, sat, sc, rho * v, 0.0, v, (1.0, 0.0));
                match liquid_only(&eq, sat, sc, rho * v, v) {
                    Some(f) => {
                        let g = g.unwrap();
                        assert_eq!(f.edge, g.edge);
                        assert!((f.pressure - g.pressure).abs() <= 1e-9 * g.pressure.abs() + 1e-3);
                        assert!((f.rho_q / g.rho_q - 1.0).abs() < 1e-14);
                        assert!((f.bulk_modulus / g.bulk_modulus - 1.0).abs() < 1e-10);
                        assert!((f.dp_dm_q / g.dp_dm_q - 1.0).abs() < 1e-10);
                    }
                    None => assert!(g.is_err() || g.unwrap().edge == EdgeState::Cavitating),
                }
            }
        }
    }
}
