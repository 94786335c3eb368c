//! Explicit VP update (Eqs. 24–28) with the per-VP stability limit and automatic sub-cycling.
//!
//! # Stability limit
//! Linearise the mass balance of VP i about the current state. With `V·∂P/∂m_k = K/ρ_k`
//! (Wood's mixture modulus K, phase density ρ_k; see [`mod@crate::phase_split`]) and the channel mass
//! flux `M_k = ρ_k,up·C_k·(P_j − P_i)` (C_k the two-layer conductance of phase k),
//!
//! `dP_i/dt = Σ_c D_ic·(P_j − P_i)`, with `D_ic = Σ_k (V·∂P/∂m_k)_i·ρ_k,up·C_k / V_i`.
//!
//! One forward-Euler step gives `P_i⁺ = (1 − Δt·Σ_c D_ic)·P_i + Δt·Σ_c D_ic·P_j`, a convex
//! combination of old pressures (a discrete maximum principle: no overshoot, no oscillation) iff
//! `Δt ≤ 1/Σ_c D_ic`. For a single liquid this is `Δt ≤ V/(K·Σ C)` (spec §3.2); for the
//! linear system it is also sufficient for stability (Gershgorin: every eigenvalue of the
//! Euler amplification matrix then lies in [−1, 1]). Fixed-pressure reservoirs add to `Σ D` but
//! are not unknowns. A second limit keeps masses positive: no phase may lose more than the
//! safety fraction of its mass in one sub-step, `Δt ≤ θ·m_k/Σ outflow_k`. A third keeps the
//! linearisation valid: the predicted pressure change of a sub-step may change the mixture
//! modulus by at most η = 20 %, `|ΔP| ≤ η·K/K'` with `K' = dK/dP ≈ 2/α_p` for a gas-bearing VP
//! (ideal-gas pocket in a stiff liquid: `K ≈ P/α_p`) and ≈ 8 for PR liquid water. Without it the
//! strongly convex `P(m)` of a gas pocket being filled overshoots the convex-combination bound
//! and can even overfill the VP. The sub-step is the minimum over VPs of all three, with the
//! safety factor θ < 1; it is re-evaluated every sub-step.
//!
//! # Mass conservation
//! Each channel flux is computed once per sub-step and added to one VP and subtracted from the
//! other (gathered per VP in a fixed CSR order), so the total mass changes only by reservoir
//! inflow, to round-off.

use crate::channel_flow::layer_conductances;
use crate::eos::Branch;
use crate::error::FlowError;
use crate::fluids::Fluids;
use crate::network::Network;
use crate::state::{
    par_rows, split_fast, EdgeCounts, FlowState, ReservoirFluid, VpRowsMut, VP_CHUNK,
};
use crate::vex;
use rayon::prelude::*;

/// Largest relative change of the mixture modulus per sub-step (see the module docs).
pub const LINEARISATION_ETA: f64 = 0.2;

/// Options of the explicit scheme.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ExplicitOptions {
    /// Safety factor θ in (0, 1] applied to the stability limit.
    pub safety: f64,
    /// Split a step above the limit into sub-steps (if false such a step is refused).
    pub subcycle: bool,
    /// Upper bound on sub-steps per call (a runaway guard).
    pub max_substeps: usize,
}

impl Default for ExplicitOptions {
    fn default() -> Self {
        Self {
            safety: 0.9,
            subcycle: true,
            max_substeps: 100_000_000,
        }
    }
}

/// What an explicit step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExplicitReport {
    /// The step asked for \[s\].
    pub dt_requested: f64,
    /// Number of sub-steps taken.
    pub substeps: usize,
    /// Smallest sub-step used \[s\].
    pub dt_min: f64,
    /// Largest sub-step used \[s\].
    pub dt_max: f64,
    /// Stability limit (with the safety factor) at the start of the step \[s\].
    pub limit_initial: f64,
    /// The VP that set the initial limit.
    pub limiting_vp: usize,
    /// Phase-split iterations summed over all VPs and sub-steps.
    pub split_iterations: u64,
}

/// Scratch buffers and the kernels of the explicit scheme (allocate once per network).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ExplicitSolver {
    /// Per channel `[M_q, M_p, w_q, w_p]` (mass fluxes a→b and mass conductances) of the
    /// current sub-step, interleaved so the per-VP gather reads one cache line per channel.
    cw: Vec<[f64; 4]>,
    /// Per VP `[ρ_q·c_q, ρ_p·c_p]/h³`: the upwind factor of the channel mass conductances
    /// (scratch, rebuilt every sub-step; not serialised, so older solver states still load).
    #[serde(skip)]
    mob: Vec<[f64; 2]>,
    lwq: Vec<f64>,
    lwp: Vec<f64>,
    net_q: Vec<f64>,
    net_p: Vec<f64>,
    res: Vec<ReservoirFluid>,
}

impl ExplicitSolver {
    /// Buffers sized for `net`.
    pub fn new(net: &Network) -> Self {
        let n = net.n_vp();
        Self {
            cw: vec![[0.0; 4]; net.n_channels()],
            mob: vec![[0.0; 2]; n],
            lwq: vec![0.0; net.n_links()],
            lwp: vec![0.0; net.n_links()],
            net_q: vec![0.0; n],
            net_p: vec![0.0; n],
            res: Vec::new(),
        }
    }

    fn check(&self, net: &Network, st: &FlowState) -> Result<(), FlowError> {
        if self.cw.len() != net.n_channels()
            || self.net_q.len() != net.n_vp()
            || self.lwq.len() != net.n_links()
        {
            return Err(FlowError::LengthMismatch {
                field: "ExplicitSolver buffers (network changed: build a new solver)",
                got: self.net_q.len(),
                expected: net.n_vp(),
            });
        }
        if st.n_vp() != net.n_vp()
            || st.flux_q.len() != net.n_channels()
            || st.link_flux_q.len() != net.n_links()
        {
            return Err(FlowError::LengthMismatch {
                field: "FlowState arrays (state and network disagree)",
                got: st.n_vp(),
                expected: net.n_vp(),
            });
        }
        Ok(())
    }

    /// Computes every channel and link flux of the current state (stored in `st.flux_*`).
    /// Channels in parallel (each channel's result depends only on its own inputs).
    fn fluxes(&mut self, net: &Network, st: &mut FlowState, fl: &Fluids) {
        let (mu_q, mu_p) = (fl.mu_q, fl.mu_p);
        let (a, b, h, tl) = (net.vp_a(), net.vp_b(), net.apertures(), net.t_over_l());
        let (aq, ap, rq, rp) = (&st.alpha_q, &st.alpha_p, &st.rho_q, &st.rho_p);
        // The two-layer conductance (Eqs. 11–15) is `h³` times a function of the upwind VP's
        // fractions only, so each VP's mass mobilities `ρ_k·c_k/h³` are formed once (one
        // division) instead of once per channel (three).
        let (i12q, i12p) = (1.0 / (12.0 * mu_q), 1.0 / (12.0 * mu_p));
        self.mob.resize(st.n_vp(), [0.0; 2]);
        self.mob
            .par_chunks_mut(VP_CHUNK)
            .enumerate()
            .for_each(|(k, mob)| {
                vex::dispatch(
                    #[inline(always)]
                    move || {
                        let i0 = k * VP_CHUNK;
                        let n = mob.len();
                        let (aq, ap, rq, rp) = (
                            &aq[i0..i0 + n],
                            &ap[i0..i0 + n],
                            &rq[i0..i0 + n],
                            &rp[i0..i0 + n],
                        );
                        for m in 0..n {
                            let (q, p) = (aq[m], ap[m]);
                            let (gq, gp) = if p == 0.0 {
                                (q * q * q * i12q, 0.0)
                            } else if q == 0.0 {
                                (0.0, p * p * p * i12p)
                            } else {
                                // h²·α_q·α_p/(4(μ_q h_p + μ_p h_q)) per h³, times h_q resp. h_p.
                                let s = q * p / (4.0 * (mu_q * p + mu_p * q));
                                (q * q * q * i12q + s * q, p * p * p * i12p + s * p)
                            };
                            mob[m] = [rq[m] * gq, rp[m] * gp];
                        }
                    },
                )
            });
        let (pr, mob) = (&st.pressure, &self.mob);
        self.cw
            .par_chunks_mut(CH_CHUNK)
            .zip(st.flux_q.par_chunks_mut(CH_CHUNK))
            .zip(st.flux_p.par_chunks_mut(CH_CHUNK))
            .enumerate()
            .for_each(|(k, ((cw, fq), fp))| {
                vex::dispatch(
                    #[inline(always)]
                    move || {
                        let c0 = k * CH_CHUNK;
                        let m = cw.len();
                        let (a, b, h, tl) = (
                            &a[c0..c0 + m],
                            &b[c0..c0 + m],
                            &h[c0..c0 + m],
                            &tl[c0..c0 + m],
                        );
                        for c in 0..m {
                            let (ia, ib) = (a[c] as usize, b[c] as usize);
                            let dp = pr[ia] - pr[ib];
                            let up = if dp >= 0.0 { ia } else { ib };
                            let [lq, lp] = mob[up];
                            let h3tl = h[c] * h[c] * h[c] * tl[c];
                            let w_q = lq * h3tl;
                            let w_p = lp * h3tl;
                            let (f_q, f_p) = (w_q * dp, w_p * dp);
                            cw[c] = [f_q, f_p, w_q, w_p];
                            fq[c] = f_q;
                            fp[c] = f_p;
                        }
                    },
                )
            });
        let lv = net.link_vp();
        let lr = net.link_reservoir();
        let lh = net.link_apertures();
        let ltl = net.link_t_over_l();
        for l in 0..lv.len() {
            let i = lv[l] as usize;
            let r = &self.res[lr[l] as usize];
            let dp = r.pressure - st.pressure[i];
            let (aq, ap, rq, rp) = r.upwind(st, i, dp);
            let (cq, cp) = layer_conductances(lh[l], aq, ap, mu_q, mu_p);
            self.lwq[l] = rq * cq * ltl[l];
            self.lwp[l] = rp * cp * ltl[l];
            st.link_flux_q[l] = self.lwq[l] * dp;
            st.link_flux_p[l] = self.lwp[l] * dp;
        }
    }

    /// Gathers net fluxes per VP and returns the stability limit (with safety) and its VP:
    /// VPs in parallel, each VP's limit as a rate `1/Δt_i` (one division per bound instead of
    /// two), the largest rate taken with ties to the lowest VP (the sequential answer, whatever
    /// the thread count), and one division for the limit itself.
    fn gather(&mut self, net: &Network, st: &FlowState, fl: &Fluids, safety: f64) -> (f64, usize) {
        let (ptr, adj) = net.adjacency();
        let (lptr, lidx) = net.vp_links();
        let (cw, lwq, lwp) = (&self.cw, &self.lwq, &self.lwp);
        let inv_safety = 1.0 / safety;
        let pick = |x: (f64, usize), y: (f64, usize)| {
            if y.0 > x.0 || (y.0 == x.0 && y.1 < x.1) {
                y
            } else {
                x
            }
        };
        let (rate, vp) = self
            .net_q
            .par_chunks_mut(VP_CHUNK)
            .zip(self.net_p.par_chunks_mut(VP_CHUNK))
            .enumerate()
            .map(|(k, (net_q, net_p))| {
                vex::dispatch(
                    #[inline(always)]
                    move || {
                        let i0 = k * VP_CHUNK;
                        let len = net_q.len();
                        // Chunk-local views of exactly `len` (+1) entries: no per-array
                        // bounds checks.
                        let ptr = &ptr[i0..i0 + len + 1];
                        let lptr = &lptr[i0..i0 + len + 1];
                        let vr = i0..i0 + len;
                        let (m_q, m_p, dq, dp) = (
                            &st.m_q[vr.clone()],
                            &st.m_p[vr.clone()],
                            &st.dp_dm_q[vr.clone()],
                            &st.dp_dm_p[vr.clone()],
                        );
                        let (vol, bk, dvdt, ap) = (
                            &st.volume[vr.clone()],
                            &st.bulk_modulus[vr.clone()],
                            &st.dvdt[vr.clone()],
                            &st.alpha_p[vr],
                        );
                        let mut best = (0.0, i0);
                        for (m, (nq_out, np_out)) in
                            net_q.iter_mut().zip(net_p.iter_mut()).enumerate()
                        {
                            let i = i0 + m;
                            let (mut nq, mut np, mut swq, mut swp, mut oq, mut op) =
                                (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
                            for &e in &adj[ptr[m] as usize..ptr[m + 1] as usize] {
                                let x = cw[(e >> 1) as usize];
                                // ±1 is exact: the same sums as negating the a→b flux.
                                let sign = if e & 1 == 1 { 1.0 } else { -1.0 };
                                let (fq, fp) = (sign * x[0], sign * x[1]);
                                nq += fq;
                                np += fp;
                                swq += x[2];
                                swp += x[3];
                                oq += (-fq).max(0.0);
                                op += (-fp).max(0.0);
                            }
                            for &l in &lidx[lptr[m] as usize..lptr[m + 1] as usize] {
                                let l = l as usize;
                                let (fq, fp) = (st.link_flux_q[l], st.link_flux_p[l]);
                                nq += fq;
                                np += fp;
                                swq += lwq[l];
                                swp += lwp[l];
                                oq += (-fq).max(0.0);
                                op += (-fp).max(0.0);
                            }
                            *nq_out = nq;
                            *np_out = np;
                            let local = VpLocal {
                                m_q: m_q[m],
                                m_p: m_p[m],
                                dp_dm_q: dq[m],
                                dp_dm_p: dp[m],
                                volume: vol[m],
                                bulk_modulus: bk[m],
                                dvdt: dvdt[m],
                                alpha_p: ap[m],
                            };
                            let g = [nq, np, swq, swp, oq, op];
                            let r = vp_rate(fl, st, i, inv_safety, g, &local);
                            if r > best.0 {
                                best = (r, i);
                            }
                        }
                        if best.0 > 0.0 {
                            best
                        } else {
                            (0.0, 0)
                        }
                    },
                )
            })
            .reduce(|| (0.0, 0usize), pick);
        (
            if rate > 0.0 {
                1.0 / rate
            } else {
                f64::INFINITY
            },
            vp,
        )
    }

    /// Applies one sub-step of length `dt` with the gathered fluxes: VPs in parallel (each
    /// VP's update reads and writes only its own row).
    fn apply(&mut self, net: &Network, st: &mut FlowState, dt: f64) -> Result<u64, FlowError> {
        let (net_q, net_p) = (&self.net_q, &self.net_p);
        let (rows, transported, flux) = st.rows_and_transport();
        // The VP update and the channels' transport integral are independent (the fluxes are
        // this sub-step's, already formed): one fork–join for both instead of three.
        let (update, ()) = rayon::join(
            || par_rows(rows, &|r| update_rows(r, net_q, net_p, dt)),
            || {
                let [tq, tp] = transported;
                let [fq, fp] = flux;
                tq.par_chunks_mut(CH_CHUNK)
                    .zip(tp.par_chunks_mut(CH_CHUNK))
                    .zip(fq.par_chunks(CH_CHUNK).zip(fp.par_chunks(CH_CHUNK)))
                    .for_each(|((aq, ap), (fq, fp))| {
                        add_scaled(aq, fq, dt);
                        add_scaled(ap, fp, dt);
                    })
            },
        );
        let (iters, counts) = update?;
        st.counts = st.counts.merged(&counts);
        for l in 0..net.n_links() {
            st.link_transported_q[l] += dt * st.link_flux_q[l];
            st.link_transported_p[l] += dt * st.link_flux_p[l];
            st.injected_q += dt * st.link_flux_q[l];
            st.injected_p += dt * st.link_flux_p[l];
        }
        st.transport_time += dt;
        Ok(iters)
    }

    fn prepare(&mut self, net: &Network, fl: &Fluids) -> Result<(), FlowError> {
        self.res.clear();
        for r in net.reservoirs() {
            self.res.push(ReservoirFluid::new(fl, r)?);
        }
        Ok(())
    }

    /// The explicit stability limit of the current state \[s\] (with the safety factor) and the
    /// VP that sets it. Also leaves the current fluxes in `st.flux_*`.
    pub fn stability_limit(
        &mut self,
        net: &Network,
        st: &mut FlowState,
        fl: &Fluids,
        safety: f64,
    ) -> Result<(f64, usize), FlowError> {
        self.check(net, st)?;
        self.prepare(net, fl)?;
        self.fluxes(net, st, fl);
        Ok(self.gather(net, st, fl, safety))
    }

    /// Advances the state by `dt` \[s\], sub-cycling at the stability limit if needed.
    ///
    /// Runs on a thread of rayon's pool (entered once per call, a no-op when called from one):
    /// the sub-step's four parallel regions then start from a pool thread instead of each
    /// handing its work from the calling thread to the pool and waiting to be woken.
    pub fn step(
        &mut self,
        net: &Network,
        st: &mut FlowState,
        fl: &Fluids,
        dt: f64,
        opt: &ExplicitOptions,
    ) -> Result<ExplicitReport, FlowError> {
        rayon::scope(|_| self.step_in_pool(net, st, fl, dt, opt))
    }

    fn step_in_pool(
        &mut self,
        net: &Network,
        st: &mut FlowState,
        fl: &Fluids,
        dt: f64,
        opt: &ExplicitOptions,
    ) -> Result<ExplicitReport, FlowError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(FlowError::InvalidInput {
                field: "dt".into(),
                value: dt,
                reason: "must be finite and > 0",
            });
        }
        if !(opt.safety > 0.0 && opt.safety <= 1.0) {
            return Err(FlowError::InvalidInput {
                field: "explicit.safety".into(),
                value: opt.safety,
                reason: "must be in (0, 1]",
            });
        }
        self.check(net, st)?;
        self.prepare(net, fl)?;
        st.refresh_coefficients(fl);
        let t0 = st.time;
        let mut done = 0.0;
        let mut rep = ExplicitReport {
            dt_requested: dt,
            substeps: 0,
            dt_min: f64::INFINITY,
            dt_max: 0.0,
            limit_initial: 0.0,
            limiting_vp: 0,
            split_iterations: 0,
        };
        loop {
            self.fluxes(net, st, fl);
            let (lim, vp) = self.gather(net, st, fl, opt.safety);
            let remaining = dt - done;
            if rep.substeps == 0 {
                rep.limit_initial = lim;
                rep.limiting_vp = vp;
                if !opt.subcycle && dt > lim {
                    return Err(FlowError::StepAboveLimit {
                        requested: dt,
                        limit: lim,
                        vp,
                    });
                }
            }
            if rep.substeps >= opt.max_substeps {
                return Err(FlowError::TooManySubsteps {
                    requested: dt,
                    max_substeps: opt.max_substeps,
                    limit: lim,
                });
            }
            // Take the rest if it fits; avoid a sliver last sub-step by splitting the rest evenly.
            let h = if remaining <= lim {
                remaining
            } else if remaining < 2.0 * lim {
                0.5 * remaining
            } else {
                lim
            };
            rep.split_iterations += self.apply(net, st, h)?;
            rep.substeps += 1;
            rep.dt_min = rep.dt_min.min(h);
            rep.dt_max = rep.dt_max.max(h);
            if h == remaining {
                break;
            }
            done += h;
        }
        st.time = t0 + dt;
        Ok(rep)
    }
}

/// The inverse explicit limit `1/Δt_i` of VP `i` \[1/s\] (with the safety factor θ given as
/// `1/θ`) from its gathered sums `[net_q, net_p, Σw_q, Σw_p, out_q, out_p]`: the largest of
/// the convex-combination, linearisation and positivity rates (module docs); 0 if unbounded.
#[inline(always)]
fn vp_rate(
    fl: &Fluids,
    st: &FlowState,
    i: usize,
    inv_safety: f64,
    g: [f64; 6],
    o: &VpLocal,
) -> f64 {
    let [nq, np, swq, swp, oq, op] = g;
    let (m_q, m_p) = (o.m_q, o.m_p);
    // A phase arriving in a VP that has none of it needs the EOS (rare: out of line, so the
    // common path keeps its values in registers).
    let (dq, dpp) = if (swq > 0.0 && m_q == 0.0) || (swp > 0.0 && m_p == 0.0) {
        absent_pair(fl, st, i, [swq, swp], [m_q, m_p], [o.dp_dm_q, o.dp_dm_p])
    } else {
        (o.dp_dm_q, o.dp_dm_p)
    };
    let inv_v = 1.0 / o.volume;
    let d = (dq * swq + dpp * swp) * inv_v;
    // NaN-safe maxima: a NaN candidate fails `r > rate` and is ignored (as `f64::max` does),
    // and `rate` itself is never NaN.
    let mut rate = if d > 0.0 { d * inv_safety } else { 0.0 };
    // Linearisation bound: the modulus may change by at most a fraction of itself per
    // sub-step, |ΔP| ≤ η·K/K' (K' = dK/dP ≈ 2/α_p for gas-bearing VPs, ≈ 8 for PR
    // liquid water), else the convex P(m) of a compressing gas pocket overshoots.
    let k = o.bulk_modulus;
    let dpdt = ((dq * nq + dpp * np) - k * o.dvdt).abs() * inv_v;
    if dpdt > 0.0 && k > 0.0 {
        let ap = o.alpha_p;
        let r = if m_p > 0.0 && ap > 0.0 {
            2.0 * dpdt / (LINEARISATION_ETA * k * ap)
        } else {
            8.0 * dpdt / (LINEARISATION_ETA * k)
        };
        if r > rate {
            rate = r;
        }
    }
    // Positivity: no phase loses more than θ of its mass (an empty donor gives an infinite
    // rate: a zero limit, as before).
    if oq > 0.0 {
        let r = oq * inv_safety / m_q;
        if r > rate {
            rate = r;
        }
    }
    if op > 0.0 {
        let r = op * inv_safety / m_p;
        if r > rate {
            rate = r;
        }
    }
    rate
}

/// `V·∂P/∂m_k` of both phases of VP `i` when at least one of them is absent but arriving.
#[cold]
#[inline(never)]
fn absent_pair(
    fl: &Fluids,
    st: &FlowState,
    i: usize,
    sw: [f64; 2],
    m: [f64; 2],
    dpdm: [f64; 2],
) -> (f64, f64) {
    let dq = if sw[0] > 0.0 && m[0] == 0.0 {
        absent_dp_dm(fl, st, i, Branch::Liquid)
    } else {
        dpdm[0]
    };
    let dp = if sw[1] > 0.0 && m[1] == 0.0 {
        absent_dp_dm(fl, st, i, Branch::Gas)
    } else {
        dpdm[1]
    };
    (dq, dp)
}

/// The sub-step's VP update of one range of rows: masses and volume advanced by `dt` with the
/// gathered net fluxes `net_q`, `net_p` (indexed by VP), then the phase split. Returns the
/// split iterations and edge counts of the range. Compiled for AVX2 where the CPU has it
/// ([`crate::vex`]).
fn update_rows(
    r: VpRowsMut<'_>,
    net_q: &[f64],
    net_p: &[f64],
    dt: f64,
) -> Result<(u64, EdgeCounts), FlowError> {
    vex::dispatch(
        #[inline(always)]
        move || update_rows_impl(r, net_q, net_p, dt),
    )
}

#[inline(always)]
fn update_rows_impl(
    r: VpRowsMut<'_>,
    net_q: &[f64],
    net_p: &[f64],
    dt: f64,
) -> Result<(u64, EdgeCounts), FlowError> {
    let mut r = r.exact();
    let n = r.len();
    let (net_q, net_p) = (&net_q[r.start..r.start + n], &net_p[r.start..r.start + n]);
    let mut iters = 0u64;
    let mut counts = EdgeCounts::default();
    for k in 0..n {
        let i = r.start + k;
        let mq = r.m_q[k] + dt * net_q[k];
        let mp = r.m_p[k] + dt * net_p[k];
        let v = r.volume[k] + r.dvdt[k] * dt;
        if !(v > 0.0) {
            return Err(FlowError::BadState {
                vp: i,
                state: "volume became non-positive (dV/dt too negative for this step)",
                m_q: mq,
                m_p: mp,
                volume: v,
                temperature: r.temperature[k],
            });
        }
        // The positivity limit keeps masses >= (1 − θ)·m; only exact cancellation can
        // give a negative zero-crossing here, which is round-off of a vanished phase.
        let mq = if mq < 0.0 && mq > -1e-300 { 0.0 } else { mq };
        let mp = if mp < 0.0 && mp > -1e-300 { 0.0 } else { mp };
        let s = split_fast(&r.coef[k], &r.prior(k), i, mq, mp, v)?;
        r.m_q[k] = mq;
        r.m_p[k] = mp;
        r.volume[k] = v;
        iters += s.iterations as u64;
        r.store(k, &s);
        counts.add(s.edge);
    }
    Ok((iters, counts))
}

/// `acc += dt·f`, element by element.
fn add_scaled(acc: &mut [f64], f: &[f64], dt: f64) {
    for (a, f) in acc.iter_mut().zip(f) {
        *a += dt * f;
    }
}

/// The per-VP state the limit needs, loaded by the gather from chunk-local slices.
struct VpLocal {
    m_q: f64,
    m_p: f64,
    dp_dm_q: f64,
    dp_dm_p: f64,
    volume: f64,
    bulk_modulus: f64,
    dvdt: f64,
    alpha_p: f64,
}

/// Channels per rayon task of the per-channel kernels (~20 tasks at the reference size).
const CH_CHUNK: usize = 512;

/// `V·∂P/∂m_k` for a phase absent from VP i (its first mass arriving): `K/ρ_k(P, T)`.
pub(crate) fn absent_dp_dm(fl: &Fluids, st: &FlowState, i: usize, branch: Branch) -> f64 {
    let p = st.pressure[i];
    let t = st.temperature[i];
    let k = st.bulk_modulus[i];
    let (eos, ideal) = match branch {
        Branch::Liquid => (&fl.liquid, fl.liquid.at(t).rt / fl.liquid.molar_mass),
        Branch::Gas => (&fl.gas, fl.gas.at(t).rt / fl.gas.molar_mass),
    };
    if !(p > 0.0 && k > 0.0) {
        return ideal;
    }
    match eos.density(p, t, branch) {
        Ok(rho) if rho > 0.0 => k / rho,
        // No root on that branch (liquid below its spinodal): the ideal-gas value bounds it.
        _ => ideal.max(k / eos.max_density()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sub-cycled steps with injection from `aq` (liquid fraction per VP) and a shrinking
    /// volume: the final state and the reports.
    fn run(aq_of: impl Fn(usize) -> f64) -> (FlowState, Vec<ExplicitReport>) {
        let fl = Fluids::table1();
        let s = crate::synthetic::reference_like(40, 40, 7);
        let net = &s.network;
        let n = net.n_vp();
        let p: Vec<f64> = (0..n)
            .map(|i| 15e6 + 0.3e6 * ((i as f64) * 0.37).sin())
            .collect();
        let aq: Vec<f64> = (0..n).map(aq_of).collect();
        let dvdt: Vec<f64> = (0..n)
            .map(|i| -1e-3 * s.volume[i] * (i % 3) as f64)
            .collect();
        let mut st =
            FlowState::from_pressure(net, &fl, s.volume.clone(), dvdt, &p, &aq, vec![343.15; n])
                .unwrap();
        let mut ex = ExplicitSolver::new(net);
        let opt = ExplicitOptions::default();
        let (lim, _) = ex.stability_limit(net, &mut st, &fl, opt.safety).unwrap();
        let reports = (0..4)
            .map(|_| ex.step(net, &mut st, &fl, 3.3 * lim, &opt).unwrap())
            .collect();
        (st, reports)
    }

    /// The AVX2 and AVX-512 copies of the sub-step's kernels ([`crate::vex`]) give the bits
    /// of the baseline copies, for a two-phase and a liquid-filled network (the two fast paths
    /// of the VP update). Each copy this CPU lacks is skipped; the test checks that the widest
    /// supported copy is the one chosen.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn vector_copies_give_the_baseline_bits() {
        use vex::Level;
        let widest = vex::supported();
        assert_eq!(
            vex::level(),
            widest,
            "the widest supported copy is not chosen"
        );
        let levels: Vec<Level> = [Level::Avx2, Level::Avx512]
            .into_iter()
            .filter(|&l| l as u8 <= widest as u8)
            .collect();
        let two_phase = |i: usize| 0.3 + 0.6 * ((i % 7) as f64 / 7.0);
        let liquid = |_: usize| 1.0;
        for (name, aq) in [
            ("two-phase", two_phase as fn(usize) -> f64),
            ("liquid", liquid),
        ] {
            vex::force(Some(Level::Baseline));
            let (base, rb) = run(aq);
            vex::force(None);
            assert!(rb.iter().all(|r| r.substeps >= 2), "{name}: not sub-cycled");
            for &l in &levels {
                vex::force(Some(l));
                let (fast, rf) = run(aq);
                vex::force(None);
                assert_eq!(rf, rb, "{name}: reports differ ({l:?})");
                assert!(
                    fast == base,
                    "{name}: states differ between the {l:?} and baseline copies"
                );
            }
        }
    }
}
