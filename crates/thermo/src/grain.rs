//! Per-grain mean temperature, the input of thermal expansion (spec §1:
//! `R = R0·(1 + α_exp·(T_p − T_p0))`, `T_p` area-weighted over the grain's solid cells).

use crate::error::ThermoError;
use crate::state::ThermalState;
use crate::valid::ValidGraph;

/// Area-weighted mean temperature \[K\] of every grain's solid cells, written into `out`
/// (resized to `n_grains`). Sums run in cell order, so the result is deterministic.
pub fn grain_mean_temperature_into(
    graph: &ValidGraph,
    state: &ThermalState,
    out: &mut Vec<f64>,
) -> Result<(), ThermoError> {
    state.check_shape(graph)?;
    let ng = graph.n_grains;
    let mut area = vec![0.0; ng];
    out.clear();
    out.resize(ng, 0.0);
    for j in 0..graph.n_solid() {
        let g = graph.solid.grain[j] as usize;
        let a = graph.solid.area[j];
        area[g] += a;
        out[g] += a * state.solid_temperature[j];
    }
    // A ValidGraph guarantees every grain owns a cell of positive area.
    for (t, a) in out.iter_mut().zip(&area) {
        *t /= a;
    }
    Ok(())
}

/// Area-weighted mean temperature \[K\] of every grain (see [`grain_mean_temperature_into`]).
pub fn grain_mean_temperature(
    graph: &ValidGraph,
    state: &ThermalState,
) -> Result<Vec<f64>, ThermoError> {
    let mut out = Vec::new();
    grain_mean_temperature_into(graph, state, &mut out)?;
    Ok(out)
}
