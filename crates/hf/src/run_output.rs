//! What a run writes through [`crate::output::H5Writer`]: frames with the groups recommended in
//! `docs/output.md` (grains, bonds, and for injection runs the pore mesh's VPs and solid cells)
//! and one diagnostics row per frame. With `physics.heat` the frames carry grain, VP and solid
//! cell temperatures and the VP advection and diffusion powers, and the rows the energy balance.

use crate::error::HfError;
use crate::output::{Array, DiagnosticsRow, Frame, Group, Topology};
use crate::simulation::Simulation;

/// The frame of the simulation's current state.
pub fn frame_of(sim: &Simulation) -> Result<Frame, HfError> {
    let w = sim.world();
    let p = w.particles();
    let n = w.len();
    let xy: Vec<[f64; 2]> = (0..n).map(|i| [p.x()[i], p.y()[i]]).collect();
    let (nfx, nfy, _) = w.net_forces();
    let force: Vec<[f64; 2]> = (0..n).map(|i| [nfx[i], nfy[i]]).collect();
    let heat = match sim.coupled().and_then(|c| c.heat()) {
        Some(h) => Some(h.fields()?),
        None => None,
    };
    let mut grains = Group::new("grains", Topology::points("xy"))?
        .with("xy", Array::from_rows(&xy))?
        .with("theta", Array::from_vec(p.theta().to_vec()))?
        .with("radius", Array::from_vec(p.radius().to_vec()))?
        .with("force", Array::from_rows(&force))?
        .with("id", Array::from_vec((0..n as i64).collect::<Vec<i64>>()))?;
    if let Some(h) = &heat {
        // Area-weighted mean of each grain's solid cells (the thermal-expansion input).
        grains.insert("T", Array::from_vec(h.grain_temperature.clone()))?;
    }
    let bonds = w.bonds();
    let pairs: Vec<[u32; 2]> = bonds.iter().map(|b| [b.i as u32, b.j as u32]).collect();
    let broken: Vec<u8> = bonds.iter().map(|b| b.broken as u8).collect();
    let bt: Vec<f64> = bonds
        .iter()
        .map(|b| b.break_time.unwrap_or(f64::INFINITY))
        .collect();
    let bonds = Group::new("bonds", Topology::lines("grains", "xy", "pairs"))?
        .with("pairs", Array::from_rows(&pairs))?
        .with("broken", Array::from_vec(broken))?
        .with("break_time_s", Array::from_vec(bt))?;
    let mut frame = Frame::new(sim.time(), sim.steps())
        .with(grains)?
        .with(bonds)?;
    if let Some(c) = sim.coupled() {
        let m = c.mesh();
        let st = c.flow_state();
        let verts =
            Group::new("mesh_vertices", Topology::None)?.with("xy", Array::from_rows(&m.vxy))?;
        let tri = Topology::triangles("mesh_vertices", "xy", "triangles");
        let mut vps = Group::new("vps", tri.clone())?
            .with("triangles", Array::from_rows(&m.vp_tri))?
            .with("P", Array::from_vec(st.pressure.clone()))?
            .with("liquid_fraction", Array::from_vec(st.alpha_q.clone()))?
            .with("rho_liquid", Array::from_vec(st.rho_q.clone()))?
            .with("rho_gas", Array::from_vec(st.rho_p.clone()))?
            .with("T", Array::from_vec(st.temperature.clone()))?;
        let owner: Vec<i64> = m.solid_grain.iter().map(|&g| g as i64).collect();
        let mut solids = Group::new("solid_cells", tri)?
            .with("triangles", Array::from_rows(&m.solid_tri))?
            .with("owner", Array::from_vec(owner))?;
        if let Some(h) = heat {
            vps.insert("advection_power", Array::from_vec(h.vp_advection_power))?;
            vps.insert("diffusion_power", Array::from_vec(h.vp_diffusion_power))?;
            solids.insert("T", Array::from_vec(h.solid_temperature.to_vec()))?;
        }
        frame = frame.with(verts)?.with(vps)?.with(solids)?;
    }
    Ok(frame)
}

/// Columns of the injection diagnostics, in every row of a run with `[injection]` (NaN before the
/// injection stage starts: the time series needs the same columns in every row).
const INJECTION_COLUMNS: [&str; 10] = [
    "injected_mass_kg",
    "liquid_mass_kg",
    "gas_mass_kg",
    "mass_balance_rel_error",
    "remeshes",
    "volume_clamps",
    "pressure_caps",
    "p_min_pa",
    "p_max_pa",
    "vps",
];

/// Columns of the heat diagnostics, in every row of a run with `physics.heat` (NaN before the
/// injection stage starts).
const HEAT_COLUMNS: [&str; 6] = [
    "energy_j",
    "injected_enthalpy_j",
    "remesh_solid_energy_j",
    "energy_balance_rel_error",
    "t_min_k",
    "t_max_k",
];

/// The diagnostics row of the simulation's current state.
pub fn diagnostics_of(sim: &Simulation) -> Result<DiagnosticsRow, HfError> {
    let mut d = DiagnosticsRow::new(sim.time(), sim.steps());
    let w = sim.world();
    d.set("broken_bonds", w.broken_bond_count() as f64)?;
    if sim.has_wall_bonds() {
        d.set("broken_wall_bonds", w.broken_wall_bond_count() as f64)?;
    }
    d.set("unbalanced_force_ratio", w.unbalanced_force_ratio())?;
    if sim.coupled().is_none() && sim.scene().injection.is_some() {
        for k in INJECTION_COLUMNS {
            d.set(k, f64::NAN)?;
        }
        if sim.scene().physics.heat {
            for k in HEAT_COLUMNS {
                d.set(k, f64::NAN)?;
            }
        }
    }
    if let Some(c) = sim.coupled() {
        let m = c.mass_balance();
        let st = c.flow_state();
        d.set("injected_mass_kg", m.injected_kg)?;
        d.set("liquid_mass_kg", m.liquid_kg)?;
        d.set("gas_mass_kg", m.gas_kg)?;
        d.set("mass_balance_rel_error", m.rel_error)?;
        d.set("remeshes", c.remeshes() as f64)?;
        d.set("volume_clamps", c.volume_clamps() as f64)?;
        d.set("pressure_caps", c.pressure_caps() as f64)?;
        let (lo, hi) = st
            .pressure
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &p| {
                (a.min(p), b.max(p))
            });
        d.set("p_min_pa", lo)?;
        d.set("p_max_pa", hi)?;
        d.set("vps", st.n_vp() as f64)?;
        if let Some(h) = c.heat() {
            let e = h.energy_balance();
            d.set("energy_j", e.energy_j)?;
            d.set("injected_enthalpy_j", e.injected_enthalpy_j)?;
            d.set("remesh_solid_energy_j", e.remesh_solid_j)?;
            d.set("energy_balance_rel_error", e.rel_error)?;
            let s = h.state();
            let (lo, hi) = s
                .fluid_temperature
                .iter()
                .chain(&s.solid_temperature)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| {
                    (a.min(t), b.max(t))
                });
            d.set("t_min_k", lo)?;
            d.set("t_max_k", hi)?;
        }
    }
    Ok(d)
}
