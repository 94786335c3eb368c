//! Heat capacities and the energy ↔ temperature relation `E = C(T)·(T − T_ref)` (Eqs. 31, 50):
//! mass-weighted for the fluid (spec §4, so that advected enthalpy and stored energy agree),
//! volume × `ρ_s c_p,s` for the solid.

use crate::error::{CellId, ThermoError};
use crate::graph::ThermalGraph;
use crate::properties::PropertyHooks;

/// Per-phase `c_p` [J/(kg·K)] of VP fluid at temperature `t`.
#[inline]
pub(crate) fn fluid_cp<P: PropertyHooks + ?Sized>(
    graph: &ThermalGraph,
    props: &P,
    t: f64,
) -> (f64, f64) {
    let m = &graph.fluid_material;
    (props.cp_liquid(m.cp_liquid, t), props.cp_gas(m.cp_gas, t))
}

/// Heat capacity [J/K] of a VP: `m_q c_p,q + m_p c_p,p`.
#[inline]
pub(crate) fn fluid_capacity<P: PropertyHooks + ?Sized>(
    graph: &ThermalGraph,
    props: &P,
    m_liquid: f64,
    m_gas: f64,
    t: f64,
) -> f64 {
    let (cq, cp) = fluid_cp(graph, props, t);
    m_liquid * cq + m_gas * cp
}

/// Heat capacity [J/K] of solid cell `j`: `area·t·ρ_s c_p,s`.
#[inline]
pub(crate) fn solid_capacity<P: PropertyHooks + ?Sized>(
    graph: &ThermalGraph,
    props: &P,
    j: usize,
    t: f64,
) -> f64 {
    graph.solid.area[j] * graph.thickness * props.solid_rho_cp(graph.solid.rho_cp[j], t)
}

/// Solve `E = C(T)·(T − T_ref)` for `T`, starting from `guess`. With constant properties this is
/// the closed form; otherwise a fixed-point iteration (it contracts while `|dC/dT·(T−T_ref)| < C`,
/// i.e. for any realistic property slope).
pub(crate) fn temperature_from_energy(
    cell: CellId,
    energy: f64,
    t_ref: f64,
    guess: f64,
    constant: bool,
    capacity: impl Fn(f64) -> f64,
) -> Result<f64, ThermoError> {
    let c0 = capacity(guess);
    if c0 == 0.0 && energy == 0.0 {
        // An empty VP carries no energy; its temperature is undefined and kept.
        return Ok(guess);
    }
    if c0.is_nan() || c0 <= 0.0 {
        return Err(ThermoError::NonPositiveHeatCapacity { cell, capacity: c0 });
    }
    let mut t = t_ref + energy / c0;
    if constant {
        return Ok(t);
    }
    for _ in 0..100 {
        let c = capacity(t);
        if c.is_nan() || c <= 0.0 {
            return Err(ThermoError::NonPositiveHeatCapacity { cell, capacity: c });
        }
        let t_new = t_ref + energy / c;
        // 1e-13 relative to the absolute temperature is a few ulps of the energy's own precision.
        if (t_new - t).abs() <= 1e-13 * t_new.abs().max(1.0) {
            return Ok(t_new);
        }
        t = t_new;
    }
    Err(ThermoError::TemperatureInversion {
        cell,
        energy,
        temperature: t,
    })
}
