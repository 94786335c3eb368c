//! The explicit step in the common case, one sub-step with constant properties (the reference
//! specimen's limit is ~6e-3 s against a 1e-8 s DEM step), with no pass the step does not need:
//!
//! 1. [`face_rates`]: the face scatters (channels and reservoir links into the per-VP
//!    accumulators; Dirichlet faces; with two tasks also the exchange and solid faces, into a
//!    second powers buffer), at the old temperatures, into solver buffers only;
//! 2. [`vp_limits`]: the limits, the mass check and the flux check per VP (screened block by
//!    block) — the state is still untouched, so a step that must be sub-cycled, refused or
//!    rejected leaves it as it was;
//! 3. with one task, [`solid_rates`]: the exchange and solid faces straight into the powers (the
//!    step is known to be admissible: one powers buffer is enough);
//! 4. [`update`]: masses, energies and temperatures in place.
//!
//! With more than one thread in the rayon pool, each step runs as two tasks over fixed halves of
//! the work (`rayon::join`): channels and reservoir links ∥ solid and exchange faces; the limits
//! of the first ∥ the second half of the VPs (merged in cell order); the update of the first
//! 3/8 of the VPs and all solid cells ∥ the other 5/8 of the VPs. The tasks write disjoint data
//! and the split does not depend on the thread count, so the results are the same bits with one
//! thread or two (the split changes no sum; only the limits are compared half by half).
//!
//! Unlike the general path ([`crate::coefficients`] then [`crate::rates`]) there is no input
//! validation pass (a NaN or infinite channel flux makes its VPs' mass rates non-finite, which
//! the limit sweep notices), no per-VP `c_p` arrays, no unpacking of the accumulators and no
//! copies. The face scatters are the general path's kernels, and every per-cell formula is the
//! same expression, so both paths give the same bits (the sub-cycling test
//! `step_above_limit_is_subcycled_exactly_like_manual_substeps` compares them).

use crate::coefficients::{channel_scatter, Coefficients, VpAccumulator};
use crate::fluxes::FluidFluxes;
use crate::graph::{CellSide, ThermalGraph};
use crate::limits::LimitAccumulator;
use crate::rates::{dirichlet_flux, reservoir_advection, scatter_exchange, scatter_solid_faces};
use crate::solver::CellPowers;
use crate::state::ThermalState;

/// Net rates across the system boundary from [`face_rates`] \[W\].
#[derive(Debug, Clone, Copy)]
pub(crate) struct BoundaryRates {
    /// Enthalpy in through reservoir links, summed in link order.
    pub reservoir: f64,
    /// Heat in through Dirichlet faces, summed in face order.
    pub boundary: f64,
}

/// What [`vp_limits`] found.
#[derive(Debug, Clone, Copy)]
pub(crate) struct VpLimits {
    /// Running maxima of the VPs' inverse limits.
    pub limits: LimitAccumulator,
    /// Some VP's mass would become negative beyond round-off.
    pub negative: bool,
    /// Every VP's net mass rate is finite (false: a flux is NaN or ±∞).
    pub finite: bool,
}

/// `(a(), b())`, on two threads of the rayon pool when `par`.
fn join<A: Send, B: Send>(
    par: bool,
    a: impl FnOnce() -> A + Send,
    b: impl FnOnce() -> B + Send,
) -> (A, B) {
    if par {
        rayon::join(a, b)
    } else {
        (a(), b())
    }
}

/// Size `v` to `n` zeros (`fill` compiles to a memset).
fn zeroed(v: &mut Vec<f64>, n: usize) {
    v.resize(n, 0.0);
    v.fill(0.0);
}

/// Step 1: every face's rate at the state's temperatures, into `coef.acc` (channels, reservoir
/// links, Dirichlet conduction of VPs) and, with `powers`, the solid and exchange powers (see
/// [`solid_rates`]; the two sides run as two tasks when `par`).
pub(crate) fn face_rates(
    graph: &ThermalGraph,
    coef: &mut Coefficients,
    state: &ThermalState,
    fluxes: &FluidFluxes<'_>,
    powers: Option<&mut CellPowers>,
    par: bool,
) -> BoundaryRates {
    let nf = graph.n_fluid;
    let ns = graph.n_solid();
    let tr = graph.t_ref;
    let (cq, cp) = (graph.fluid_material.cp_liquid, graph.fluid_material.cp_gas);
    let (tf, ts) = (
        &state.fluid_temperature[..nf],
        &state.solid_temperature[..ns],
    );
    if !(coef.acc_zeroed && coef.acc.len() == nf) {
        coef.acc.clear();
        coef.acc.resize(nf, VpAccumulator::default());
    }
    // From here until `vp_update` has consumed them, the accumulators hold this step's sums.
    coef.acc_zeroed = false;
    let mut acc = std::mem::take(&mut coef.acc);
    let c: &Coefficients = coef;
    let d = &graph.dirichlet;
    let fluid_side = || {
        channel_scatter::<true, true>(graph, fluxes, tf, &c.g_channel, &[], &[], &mut acc);
        // Reservoir links after the channels, in link order. Constant c_p: the reservoir's is
        // the VP's.
        let res = &graph.reservoirs;
        let mut reservoir = 0.0;
        for r in 0..res.vp.len() {
            let v = res.vp[r] as usize;
            let (fq, fp) = (fluxes.reservoir_liquid[r], fluxes.reservoir_gas[r]);
            let a = &mut acc[v];
            a.dm_liquid += fq;
            a.dm_gas += fp;
            a.add_capacity_rate(fq * cq);
            a.add_capacity_rate(fp * cp);
            let tres = res.temperature[r];
            let w = reservoir_advection(fq, cq, tres, cq, tf[v], tr)
                + reservoir_advection(fp, cp, tres, cp, tf[v], tr);
            a.adv += w;
            reservoir += w;
        }
        // Dirichlet faces after the channels' conduction.
        for k in 0..d.cell.len() {
            if d.side[k] == CellSide::Fluid {
                let i = d.cell[k] as usize;
                acc[i].cond += dirichlet_flux(c.g_dirichlet[k], d.temperature[k], tf[i]);
            }
        }
        reservoir
    };
    let solid_side = || {
        if let Some(p) = powers {
            solid_rates(graph, c, state, p);
        }
    };
    let (reservoir, ()) = join(par, fluid_side, solid_side);
    // The ledger's boundary sum in face order, as the general path adds it.
    let mut boundary = 0.0;
    for k in 0..d.cell.len() {
        let t = match d.side[k] {
            CellSide::Fluid => tf[d.cell[k] as usize],
            CellSide::Solid => ts[d.cell[k] as usize],
        };
        boundary += dirichlet_flux(c.g_dirichlet[k], d.temperature[k], t);
    }
    coef.acc = acc;
    BoundaryRates {
        reservoir,
        boundary,
    }
}

/// The solid side of step 1: solid-face and exchange conduction and the solid cells' Dirichlet
/// faces at the state's temperatures, into the exchange and solid-conduction arrays of `powers`.
pub(crate) fn solid_rates(
    graph: &ThermalGraph,
    c: &Coefficients,
    state: &ThermalState,
    powers: &mut CellPowers,
) {
    let nf = graph.n_fluid;
    let ns = graph.n_solid();
    let (tf, ts) = (
        &state.fluid_temperature[..nf],
        &state.solid_temperature[..ns],
    );
    let d = &graph.dirichlet;
    let (exch_f, exch_s) = (&mut powers.fluid_exchange, &mut powers.solid_exchange);
    let cond_s = &mut powers.solid_conduction;
    zeroed(exch_f, nf);
    zeroed(exch_s, ns);
    zeroed(cond_s, ns);
    scatter_solid_faces(graph, &c.g_solid_face, ts, cond_s);
    scatter_exchange(graph, &c.g_exchange, tf, ts, exch_f, exch_s);
    // Dirichlet faces after the solid faces.
    for k in 0..d.cell.len() {
        if d.side[k] == CellSide::Solid {
            let j = d.cell[k] as usize;
            cond_s[j] += dirichlet_flux(c.g_dirichlet[k], d.temperature[k], ts[j]);
        }
    }
}

/// Step 2: the VPs' limits for a step of `dt`, the mass check and the flux check.
pub(crate) fn vp_limits(
    graph: &ThermalGraph,
    coef: &Coefficients,
    state: &ThermalState,
    dt: f64,
    par: bool,
) -> VpLimits {
    let nf = graph.n_fluid;
    let half = |lo: usize, hi: usize| vp_limits_range(graph, coef, state, dt, lo, hi);
    let (a, b) = join(par, || half(0, nf / 2), || half(nf / 2, nf));
    let mut limits = a.limits;
    // The second half's cells come after the first's (first cell wins ties).
    limits.diffusion.merge(&b.limits.diffusion);
    limits.advection.merge(&b.limits.advection);
    limits.combined.merge(&b.limits.combined);
    VpLimits {
        limits,
        negative: a.negative | b.negative,
        finite: a.finite & b.finite,
    }
}

/// VPs per block of the limit screen: a block is swept exactly only when one of its VPs would
/// change a running maximum or fails a check (a few dozen blocks of the reference specimen's
/// ~240: the maxima are records, and records are rare).
const SCREEN_BLOCK: usize = 32;

/// [`vp_limits`] over the VPs `lo..hi`, block by block: a branch-free screen of each block
/// against the running maxima at its start, and the exact sweep only where the screen fires.
/// Exact: when no VP of a block can beat the maxima at the block's start (comparisons that
/// over-estimate [`LimitAccumulator::offer_fluid`]'s), the exact sweep would change nothing, and
/// the screen's mass and flux tests are the negations of the exact sweep's.
fn vp_limits_range(
    graph: &ThermalGraph,
    coef: &Coefficients,
    state: &ThermalState,
    dt: f64,
    lo: usize,
    hi: usize,
) -> VpLimits {
    let cp = (graph.fluid_material.cp_liquid, graph.fluid_material.cp_gas);
    let (acc, gsum) = (&coef.acc[lo..hi], &coef.gsum_fluid[lo..hi]);
    let (mq, mp) = (&state.liquid_mass[lo..hi], &state.gas_mass[lo..hi]);
    let mut out = VpLimits {
        limits: LimitAccumulator::default(),
        negative: false,
        finite: true,
    };
    let n = hi - lo;
    let mut start = 0;
    while start < n {
        let end = (start + SCREEN_BLOCK).min(n);
        let b = VpBlock {
            acc: &acc[start..end],
            gsum: &gsum[start..end],
            mq: &mq[start..end],
            mp: &mp[start..end],
        };
        if screen_fires(&out.limits, cp, dt, &b) {
            sweep_exact(&mut out, cp, dt, &b, lo + start);
        }
        start = end;
    }
    out
}

/// One block of VPs for the limit sweep.
struct VpBlock<'a> {
    acc: &'a [VpAccumulator],
    gsum: &'a [f64],
    mq: &'a [f64],
    mp: &'a [f64],
}

/// A VP's masses at the step end, and its capacities at the start and end (`c1 ≥ 0`).
#[inline]
fn vp_ends(a: &VpAccumulator, mq: f64, mp: f64, (cq, cp): (f64, f64), dt: f64) -> [f64; 4] {
    let mq_end = mq + dt * a.dm_liquid;
    let mp_end = mp + dt * a.dm_gas;
    let c0 = mq * cq + mp * cp;
    let c1 = (mq_end * cq + mp_end * cp).max(0.0);
    [mq_end, mp_end, c0, c1]
}

/// Whether some VP of the block may change a maximum of `lim` (a sound over-estimate, see
/// [`LimitAccumulator::may_be_beaten`]), or may fail the mass or flux check (no branch per VP;
/// two VPs per iteration, lane by lane, so that both share SSE2 registers).
fn screen_fires(lim: &LimitAccumulator, cp: (f64, f64), dt: f64, b: &VpBlock<'_>) -> bool {
    let n = b.acc.len();
    let (acc, gsum, mq, mp) = (&b.acc[..n], &b.gsum[..n], &b.mq[..n], &b.mp[..n]);
    let lane = |i: usize| {
        let a = &acc[i];
        let [mq_end, mp_end, c0, c1] = vp_ends(a, mq[i], mp[i], cp, dt);
        // The negations of the exact sweep's tests (NaN fails them too).
        let ok = (mq_end >= -1e-12 * mq[i])
            & (mp_end >= -1e-12 * mp[i])
            & (a.dm_liquid + a.dm_gas).is_finite();
        // Bounds of the offers' arguments: `max(out, inn) = (thr + |net|)/2` (≥ both, by
        // monotone rounding) and `min(c0, c1)`.
        let m = 0.5 * (a.thr + a.net.abs());
        !ok | lim.may_be_beaten(c0.min(c1), m, gsum[i])
    };
    if !lim.screenable() {
        return true;
    }
    let mut fires = [false; 2];
    let pairs = n / 2;
    for p in 0..pairs {
        for l in 0..2 {
            fires[l] |= lane(2 * p + l);
        }
    }
    if n % 2 == 1 {
        fires[0] |= lane(n - 1);
    }
    fires[0] | fires[1]
}

/// The exact sweep over one block starting at VP `first`: limits, mass and flux checks.
fn sweep_exact(out: &mut VpLimits, cp: (f64, f64), dt: f64, b: &VpBlock<'_>, first: usize) {
    let n = b.acc.len();
    let (gsum, mq, mp) = (&b.gsum[..n], &b.mq[..n], &b.mp[..n]);
    for i in 0..n {
        let a = &b.acc[i];
        let [mq_end, mp_end, c0, c1] = vp_ends(a, mq[i], mp[i], cp, dt);
        // Round-off allowance: a flow step that drains a VP exactly leaves |m_end| ≲ 1e-15 m.
        out.negative |= (mq_end < -1e-12 * mq[i]) | (mp_end < -1e-12 * mp[i]);
        // A NaN or infinite flux makes both its VPs' mass rates non-finite.
        out.finite &= (a.dm_liquid + a.dm_gas).is_finite();
        let (rate_out, rate_in) = a.out_in();
        out.limits
            .offer_fluid(c0, c1, rate_out, rate_in, gsum[i], first + i);
    }
}

/// Step 3: VP masses, energies and temperatures (the temperature recovered with the
/// end-of-step capacity, kept for a VP drained to round-off) and solid energies and temperatures
/// advanced in place by `dt`; the fluid advection and conduction powers written, the
/// accumulators reset to zero for the next step. Returns whether every temperature is finite.
pub(crate) fn update(
    graph: &ThermalGraph,
    coef: &mut Coefficients,
    state: &mut ThermalState,
    dt: f64,
    powers: &mut CellPowers,
    par: bool,
) -> bool {
    let nf = graph.n_fluid;
    let ns = graph.n_solid();
    let k = VpConstants {
        cq: graph.fluid_material.cp_liquid,
        cp: graph.fluid_material.cp_gas,
        tr: graph.t_ref,
        dt,
    };
    powers.fluid_advection.resize(nf, 0.0);
    powers.fluid_conduction.resize(nf, 0.0);
    let ThermalState {
        fluid_temperature,
        fluid_energy,
        liquid_mass,
        gas_mass,
        solid_temperature,
        solid_energy,
        ..
    } = state;
    // The first 3/8 of the VPs go with the solid cells (about half the work each).
    let h = 3 * nf / 8;
    let (acc_a, acc_b) = coef.acc[..nf].split_at_mut(h);
    let (mq_a, mq_b) = liquid_mass[..nf].split_at_mut(h);
    let (mp_a, mp_b) = gas_mass[..nf].split_at_mut(h);
    let (e_a, e_b) = fluid_energy[..nf].split_at_mut(h);
    let (t_a, t_b) = fluid_temperature[..nf].split_at_mut(h);
    let (adv_a, adv_b) = powers.fluid_advection[..nf].split_at_mut(h);
    let (cond_a, cond_b) = powers.fluid_conduction[..nf].split_at_mut(h);
    let (exch_a, exch_b) = powers.fluid_exchange[..nf].split_at(h);
    let solid = SolidSlices {
        inv_cap: &coef.inv_cap_solid[..ns],
        cond: &powers.solid_conduction[..ns],
        exch: &powers.solid_exchange[..ns],
        energy: &mut solid_energy[..ns],
        temperature: &mut solid_temperature[..ns],
    };
    let (fa, fb) = join(
        par,
        || {
            let vp = VpSlices {
                acc: acc_a,
                exch: exch_a,
                mq: mq_a,
                mp: mp_a,
                energy: e_a,
                temperature: t_a,
                adv: adv_a,
                cond: cond_a,
            };
            vp_update(&k, vp) & solid_update(&k, solid)
        },
        || {
            let vp = VpSlices {
                acc: acc_b,
                exch: exch_b,
                mq: mq_b,
                mp: mp_b,
                energy: e_b,
                temperature: t_b,
                adv: adv_b,
                cond: cond_b,
            };
            vp_update(&k, vp)
        },
    );
    // Every accumulator was taken (reset to zero) by `vp_update`.
    coef.acc_zeroed = true;
    fa & fb
}

/// Scalars of the update.
struct VpConstants {
    /// Liquid and gas `c_p` [J/(kg·K)].
    cq: f64,
    cp: f64,
    /// Reference temperature \[K\].
    tr: f64,
    /// Step \[s\].
    dt: f64,
}

/// A run of VPs: accumulators and exchange powers in, state and powers updated.
struct VpSlices<'a> {
    acc: &'a mut [VpAccumulator],
    exch: &'a [f64],
    mq: &'a mut [f64],
    mp: &'a mut [f64],
    energy: &'a mut [f64],
    temperature: &'a mut [f64],
    adv: &'a mut [f64],
    cond: &'a mut [f64],
}

/// The solid cells: capacities and powers in, state updated.
struct SolidSlices<'a> {
    inv_cap: &'a [f64],
    cond: &'a [f64],
    exch: &'a [f64],
    energy: &'a mut [f64],
    temperature: &'a mut [f64],
}

/// The VP update over one run (see [`update`]); whether the temperatures are finite. Two VPs
/// per iteration, written lane by lane so that the compiler packs both lanes into one SSE2
/// register (one `divpd` for two temperatures: the division is the loop's bottleneck); every
/// lane computes exactly the scalar expression, so the bits do not depend on the pairing.
fn vp_update(k: &VpConstants, v: VpSlices<'_>) -> bool {
    let n = v.acc.len();
    let (exch, mq, mp) = (&v.exch[..n], &mut v.mq[..n], &mut v.mp[..n]);
    let (e, tf) = (&mut v.energy[..n], &mut v.temperature[..n]);
    let (adv, cond) = (&mut v.adv[..n], &mut v.cond[..n]);
    let acc = &mut v.acc[..n];
    let mut finite = [true; 2];
    let pairs = n / 2;
    for p in 0..pairs {
        let i = 2 * p;
        let a = [std::mem::take(&mut acc[i]), std::mem::take(&mut acc[i + 1])];
        let mut out = [VpUpdate::default(); 2];
        for l in 0..2 {
            out[l] = vp_lane(
                k,
                &a[l],
                mq[i + l],
                mp[i + l],
                e[i + l],
                tf[i + l],
                exch[i + l],
            );
        }
        // Stores of both lanes at once (one 16-byte store per array).
        let [o0, o1] = out;
        mq[i..i + 2].copy_from_slice(&[o0.mq, o1.mq]);
        mp[i..i + 2].copy_from_slice(&[o0.mp, o1.mp]);
        e[i..i + 2].copy_from_slice(&[o0.e, o1.e]);
        tf[i..i + 2].copy_from_slice(&[o0.t, o1.t]);
        adv[i..i + 2].copy_from_slice(&[a[0].adv, a[1].adv]);
        cond[i..i + 2].copy_from_slice(&[a[0].cond, a[1].cond]);
        finite[0] &= o0.t.is_finite();
        finite[1] &= o1.t.is_finite();
    }
    for i in 2 * pairs..n {
        let a = std::mem::take(&mut acc[i]);
        let o = vp_lane(k, &a, mq[i], mp[i], e[i], tf[i], exch[i]);
        (mq[i], mp[i], e[i], tf[i]) = (o.mq, o.mp, o.e, o.t);
        finite[0] &= o.t.is_finite();
        adv[i] = a.adv;
        cond[i] = a.cond;
    }
    finite[0] & finite[1]
}

/// One VP's new masses, energy and temperature.
#[derive(Debug, Clone, Copy, Default)]
struct VpUpdate {
    mq: f64,
    mp: f64,
    e: f64,
    t: f64,
}

/// [`vp_update`] for one VP: masses and energy advanced by `dt`, the temperature recovered with
/// the end-of-step capacity (evaluated always, selected only where the capacity is meaningful:
/// no branch, so two lanes can share the division).
#[inline(always)]
fn vp_lane(
    k: &VpConstants,
    a: &VpAccumulator,
    mq: f64,
    mp: f64,
    e: f64,
    t: f64,
    exch: f64,
) -> VpUpdate {
    let (cq, cp, tr, dt) = (k.cq, k.cp, k.tr, k.dt);
    let c0 = mq * cq + mp * cp;
    let mq = mq + dt * a.dm_liquid;
    let mp = mp + dt * a.dm_gas;
    let e = e + dt * (a.adv + a.cond + exch);
    let cap = mq * cq + mp * cp;
    let t_new = tr + e / cap;
    // A VP drained to round-off has no meaningful temperature: keep the old one (its residual
    // energy is round-off of the throughput and stays in the balance).
    let t = if cap > 1e-12 * (c0 + dt * a.thr) {
        t_new
    } else {
        t
    };
    VpUpdate { mq, mp, e, t }
}

/// The solid update (see [`update`]); whether the temperatures are finite.
fn solid_update(k: &VpConstants, s: SolidSlices<'_>) -> bool {
    let n = s.inv_cap.len();
    let (tr, dt) = (k.tr, k.dt);
    let (cond, exch, inv_cap) = (&s.cond[..n], &s.exch[..n], s.inv_cap);
    let (e, ts) = (&mut s.energy[..n], &mut s.temperature[..n]);
    let mut finite = true;
    for j in 0..n {
        e[j] += dt * (cond[j] + exch[j]);
        ts[j] = tr + e[j] * inv_cap[j];
        finite &= ts[j].is_finite();
    }
    finite
}
