//! The explicit step in the common case, one sub-step with constant properties (the reference
//! specimen's limit is ~6e-3 s against a 1e-8 s DEM step), with no pass the step does not need:
//!
//! 1. [`face_rates`]: the face scatters (channels and reservoir links into the per-VP
//!    accumulators; exchange and solid faces into the powers; Dirichlet faces), at the old
//!    temperatures, into solver buffers only;
//! 2. [`vp_limits`]: the limits, the mass check and the flux check per VP — the state is still
//!    untouched, so a step that must be sub-cycled, refused or rejected leaves it as it was;
//! 3. [`vp_update`] and [`solid_update`]: masses, energies and temperatures in place.
//!
//! Unlike the general path ([`crate::coefficients`] then [`crate::rates`]) there is no input
//! validation pass (a NaN or infinite channel flux makes its VPs' mass rates non-finite, which
//! the limit sweep notices), no per-VP `c_p` arrays, no unpacking of the accumulators and no
//! copies. The face scatters are the general path's kernels, and every per-cell formula is the
//! same expression, so both paths give the same bits (the sub-cycling test
//! `step_above_limit_is_subcycled_exactly_like_manual_substeps` compares them).

use crate::coefficients::{Coefficients, VpAccumulator};
use crate::fluxes::FluidFluxes;
use crate::graph::{CellSide, ThermalGraph};
use crate::limits::LimitAccumulator;
use crate::rates::{dirichlet_flux, reservoir_advection, scatter_exchange, scatter_solid_faces};
use crate::solver::CellPowers;
use crate::state::ThermalState;

/// Net rates across the system boundary from [`face_rates`] [W].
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

/// Size `v` to `n` zeros (`fill` compiles to a memset).
fn zeroed(v: &mut Vec<f64>, n: usize) {
    v.resize(n, 0.0);
    v.fill(0.0);
}

/// Step 1: every face's rate at the state's temperatures, into `coef.acc` (channels, reservoir
/// links, Dirichlet conduction of VPs) and the solid and exchange powers.
pub(crate) fn face_rates(
    graph: &ThermalGraph,
    coef: &mut Coefficients,
    state: &ThermalState,
    fluxes: &FluidFluxes<'_>,
    powers: &mut CellPowers,
) -> BoundaryRates {
    let nf = graph.n_fluid;
    let ns = graph.n_solid();
    let tr = graph.t_ref;
    let (cq, cp) = (graph.fluid_material.cp_liquid, graph.fluid_material.cp_gas);
    let (tf, ts) = (
        &state.fluid_temperature[..nf],
        &state.solid_temperature[..ns],
    );
    coef.acc.resize(nf, VpAccumulator::default());
    coef.acc.fill(VpAccumulator::default());
    coef.channel_pass::<true, true>(graph, fluxes, tf);
    // Reservoir links after the channels, in link order. Constant c_p: the reservoir's is the
    // VP's.
    let res = &graph.reservoirs;
    let mut reservoir = 0.0;
    for r in 0..res.vp.len() {
        let v = res.vp[r] as usize;
        let (fq, fp) = (fluxes.reservoir_liquid[r], fluxes.reservoir_gas[r]);
        let a = &mut coef.acc[v];
        a.dm_liquid += fq;
        a.dm_gas += fp;
        for (f, c) in [(fq, cq), (fp, cp)] {
            if f >= 0.0 {
                a.inn += f * c;
            } else {
                a.out -= f * c;
            }
        }
        let tres = res.temperature[r];
        let w = reservoir_advection(fq, cq, tres, cq, tf[v], tr)
            + reservoir_advection(fp, cp, tres, cp, tf[v], tr);
        a.adv += w;
        reservoir += w;
    }
    zeroed(&mut powers.fluid_exchange, nf);
    zeroed(&mut powers.solid_exchange, ns);
    zeroed(&mut powers.solid_conduction, ns);
    scatter_solid_faces(graph, &coef.g_solid_face, ts, &mut powers.solid_conduction);
    scatter_exchange(
        graph,
        &coef.g_exchange,
        tf,
        ts,
        &mut powers.fluid_exchange,
        &mut powers.solid_exchange,
    );
    // Dirichlet faces after the other conduction terms.
    let d = &graph.dirichlet;
    let mut boundary = 0.0;
    for k in 0..d.cell.len() {
        let c = d.cell[k] as usize;
        let (g, tb) = (coef.g_dirichlet[k], d.temperature[k]);
        boundary += match d.side[k] {
            CellSide::Fluid => {
                let q = dirichlet_flux(g, tb, tf[c]);
                coef.acc[c].cond += q;
                q
            }
            CellSide::Solid => {
                let q = dirichlet_flux(g, tb, ts[c]);
                powers.solid_conduction[c] += q;
                q
            }
        };
    }
    BoundaryRates {
        reservoir,
        boundary,
    }
}

/// Step 2: the VPs' limits for a step of `dt`, the mass check and the flux check.
pub(crate) fn vp_limits(
    graph: &ThermalGraph,
    coef: &Coefficients,
    state: &ThermalState,
    dt: f64,
) -> VpLimits {
    let nf = graph.n_fluid;
    let (cq, cp) = (graph.fluid_material.cp_liquid, graph.fluid_material.cp_gas);
    let (acc, gsum) = (&coef.acc[..nf], &coef.gsum_fluid[..nf]);
    let (mq0, mp0) = (&state.liquid_mass[..nf], &state.gas_mass[..nf]);
    let mut lim = LimitAccumulator::default();
    let (mut negative, mut finite) = (false, true);
    for i in 0..nf {
        let a = &acc[i];
        let (mq, mp) = (mq0[i], mp0[i]);
        let mq_end = mq + dt * a.dm_liquid;
        let mp_end = mp + dt * a.dm_gas;
        // Round-off allowance: a flow step that drains a VP exactly leaves |m_end| ≲ 1e-15 m.
        negative |= (mq_end < -1e-12 * mq) | (mp_end < -1e-12 * mp);
        // A NaN or infinite flux makes both its VPs' mass rates non-finite.
        finite &= (a.dm_liquid + a.dm_gas).is_finite();
        let c0 = mq * cq + mp * cp;
        let c1 = (mq_end * cq + mp_end * cp).max(0.0);
        lim.offer_fluid(c0, c1, a.out, a.inn, gsum[i], i);
    }
    VpLimits {
        limits: lim,
        negative,
        finite,
    }
}

/// Step 3 for the VPs: masses, energies and temperatures advanced in place by `dt` (the
/// temperature recovered with the end-of-step capacity, kept for a VP drained to round-off);
/// the advection and conduction powers written. Returns whether the temperatures are finite.
pub(crate) fn vp_update(
    graph: &ThermalGraph,
    coef: &Coefficients,
    state: &mut ThermalState,
    dt: f64,
    powers: &mut CellPowers,
) -> bool {
    let nf = graph.n_fluid;
    let tr = graph.t_ref;
    let (cq, cp) = (graph.fluid_material.cp_liquid, graph.fluid_material.cp_gas);
    powers.fluid_advection.resize(nf, 0.0);
    powers.fluid_conduction.resize(nf, 0.0);
    let acc = &coef.acc[..nf];
    let (adv, cond) = (
        &mut powers.fluid_advection[..nf],
        &mut powers.fluid_conduction[..nf],
    );
    let exch = &powers.fluid_exchange[..nf];
    let (mq, mp) = (&mut state.liquid_mass[..nf], &mut state.gas_mass[..nf]);
    let (e, tf) = (
        &mut state.fluid_energy[..nf],
        &mut state.fluid_temperature[..nf],
    );
    let mut finite = true;
    for i in 0..nf {
        let a = &acc[i];
        let c0 = mq[i] * cq + mp[i] * cp;
        mq[i] += dt * a.dm_liquid;
        mp[i] += dt * a.dm_gas;
        e[i] += dt * (a.adv + a.cond + exch[i]);
        let cap = mq[i] * cq + mp[i] * cp;
        // A VP drained to round-off has no meaningful temperature: keep the old one (its
        // residual energy is round-off of the throughput and stays in the balance).
        if cap > 1e-12 * (c0 + dt * (a.inn + a.out)) {
            tf[i] = tr + e[i] / cap;
        }
        finite &= tf[i].is_finite();
        adv[i] = a.adv;
        cond[i] = a.cond;
    }
    finite
}

/// Step 3 for the solid cells: energies and temperatures advanced in place by `dt`. Returns
/// whether the temperatures are finite.
pub(crate) fn solid_update(
    graph: &ThermalGraph,
    coef: &Coefficients,
    state: &mut ThermalState,
    dt: f64,
    powers: &CellPowers,
) -> bool {
    let ns = graph.n_solid();
    let tr = graph.t_ref;
    let (cond, exch) = (&powers.solid_conduction[..ns], &powers.solid_exchange[..ns]);
    let inv_cap = &coef.inv_cap_solid[..ns];
    let (e, ts) = (
        &mut state.solid_energy[..ns],
        &mut state.solid_temperature[..ns],
    );
    let mut finite = true;
    for j in 0..ns {
        e[j] += dt * (cond[j] + exch[j]);
        ts[j] = tr + e[j] * inv_cap[j];
        finite &= ts[j].is_finite();
    }
    finite
}
