//! The heat graph of one pore mesh: fills thermo's [`ThermalGraph`] from porenet's [`Mesh`]
//! (spec §4: fluid cells = VPs, solid cells = grain triangles, channels, solid–solid and
//! fluid–solid faces, the injection reservoir, optional fixed-temperature walls).
//!
//! Conventions (the flow adapter relies on them, so that its arrays and thermo's line up index
//! by index):
//!
//! - **Fluid cell `i` is VP `i`** of the mesh (`n_fluid = mesh.n_vp()`), so thermo's VP masses,
//!   temperatures and liquid fractions are flow's VP arrays.
//! - **Solid cell `j` is solid triangle `j`** of the mesh, grain `mesh.solid_grain[j]`
//!   (`n_grains = mesh.n_grains`); cells of a grain stay contiguous, as porenet groups them.
//! - **Channels**: first every T2T channel in `mesh.t2t` order (channel `k` = T2T `k`), then the
//!   S2S channels of [`network_s2s`] in `mesh.s2s` order (channel `n_t2t + i` = S2S
//!   `network_s2s(mesh)[i]`). An S2S channel enters only if both its ends are VPs and they differ:
//!   one with a [`porenet::NONE`] end (a triple point, a wall corner) or joining a VP to itself
//!   carries no flux. Channel `a`/`b` are porenet's `vp_a`/`vp_b`, so a positive mass flux goes
//!   from `vp_a` to `vp_b`, as flow's channels.
//! - **Reservoir links**: link `r` feeds VP `mesh.slot_vps[r]` at the injection temperature
//!   (none if [`HeatGraphParams::injection_temperature`] is `None`). `mesh.slot_s2s` (slot-fed
//!   S2S channels under grains covering the slot) are not links here.
//! - Solid–solid faces follow `mesh.solid_faces` (kind `Internal` within a grain, `Contact`
//!   across a contact line); exchange faces follow `mesh.grain_seg`; Dirichlet faces are the
//!   wall segments (`mesh.solid_wall`, then `mesh.vp_wall`) of each fixed wall, in
//!   [`HeatGraphParams::fixed_walls`] order. Every other wall is adiabatic (spec §4).

use porenet::{Mesh, Wall, NONE};
use thermo::geometry::{centroid, distance_to_line, face_geometry, Point};
use thermo::{
    CellSide, ChannelKind, FluidMaterial, SolidFaceKind, ThermalGraph, ROCK_CONDUCTIVITY,
    ROCK_RHO_CP,
};

use crate::error::HfError;

/// A wall held at a fixed temperature (a Dirichlet boundary for the cells it touches).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedWall {
    /// The wall.
    pub wall: Wall,
    /// Its temperature \[K\].
    pub temperature: f64,
}

/// What the heat graph needs besides the mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatGraphParams {
    /// Out-of-plane thickness `t` \[m\] (spec: `2·R_max`); must equal the mesh's.
    pub thickness: f64,
    /// Reference temperature of the energy `E = C·(T − T_ref)` \[K\] (Eqs. 31, 50).
    pub t_ref: f64,
    /// Rock volumetric heat capacity `ρ_s·c_p,s` [J/(m³·K)] (Table 1: 2600·960).
    pub rock_rho_cp: f64,
    /// Rock conductivity `λ_s` [W/(m·K)] (Table 1: 3.5).
    pub rock_conductivity: f64,
    /// Liquid and gas properties.
    pub fluid: FluidMaterial,
    /// Temperature of the fluid the injection slot delivers \[K\]; `Some` adds one reservoir link
    /// per slot VP, `None` none (a closed system).
    pub injection_temperature: Option<f64>,
    /// Walls at a fixed temperature (empty: all walls adiabatic).
    pub fixed_walls: Vec<FixedWall>,
}

impl HeatGraphParams {
    /// Table 1's rock and fluids, thickness `t` \[m\], `T_ref` \[K\], no injection link, adiabatic
    /// walls.
    pub fn table1(thickness: f64, t_ref: f64) -> Self {
        Self {
            thickness,
            t_ref,
            rock_rho_cp: ROCK_RHO_CP,
            rock_conductivity: ROCK_CONDUCTIVITY,
            fluid: FluidMaterial::table1(),
            injection_temperature: None,
            fixed_walls: Vec::new(),
        }
    }
}

/// The S2S channels (indices into `mesh.s2s`, increasing) that are fluid channels: both ends are
/// VPs and they differ. Heat channel `mesh.t2t.vp_a.len() + i` is S2S `network_s2s(mesh)[i]`;
/// the flow adapter must build its S2S channels from the same list.
pub fn network_s2s(mesh: &Mesh) -> Vec<u32> {
    let s = &mesh.s2s;
    (0..s.vp_a.len())
        .filter(|&k| s.vp_a[k] != NONE && s.vp_b[k] != NONE && s.vp_a[k] != s.vp_b[k])
        .map(|k| k as u32)
        .collect()
}

/// Channel widths \[m\] in the heat graph's channel order: T2T edge lengths `e`, then the S2S
/// apertures `h` (Eq. 8) of the `network_s2s` channels; for
/// [`thermo::ValidGraph::set_channel_widths`] after an aperture update. `s2s_aperture` is
/// indexed like `mesh.s2s` and must be finite and ≥ 0.
pub fn heat_channel_widths(
    mesh: &Mesh,
    network_s2s: &[u32],
    s2s_aperture: &[f64],
) -> Result<Vec<f64>, HfError> {
    check_s2s_aperture(mesh, s2s_aperture)?;
    let mut w = Vec::with_capacity(mesh.t2t.edge.len() + network_s2s.len());
    w.extend_from_slice(&mesh.t2t.edge);
    w.extend(network_s2s.iter().map(|&k| s2s_aperture[k as usize]));
    Ok(w)
}

fn check_s2s_aperture(mesh: &Mesh, s2s_aperture: &[f64]) -> Result<(), HfError> {
    let n = mesh.s2s.vp_a.len();
    if s2s_aperture.len() != n {
        return Err(HfError::invalid(
            "s2s_aperture.len()",
            s2s_aperture.len(),
            format!("must equal the mesh's S2S channel count {n}"),
        ));
    }
    if let Some(k) = s2s_aperture
        .iter()
        .position(|h| !(h.is_finite() && *h >= 0.0))
    {
        return Err(HfError::invalid(
            format!("s2s_aperture[{k}]"),
            s2s_aperture[k],
            "an aperture must be finite and >= 0 [m]",
        ));
    }
    Ok(())
}

fn check_params(mesh: &Mesh, p: &HeatGraphParams) -> Result<(), HfError> {
    let positive = |field: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(HfError::invalid(field, v, "must be finite and > 0"))
        }
    };
    positive("heat_graph.thickness", p.thickness)?;
    positive("heat_graph.t_ref", p.t_ref)?;
    positive("heat_graph.rock_rho_cp", p.rock_rho_cp)?;
    positive("heat_graph.rock_conductivity", p.rock_conductivity)?;
    if let Some(t) = p.injection_temperature {
        positive("heat_graph.injection_temperature", t)?;
    }
    for (i, w) in p.fixed_walls.iter().enumerate() {
        positive(
            &format!("heat_graph.fixed_walls[{i}].temperature"),
            w.temperature,
        )?;
    }
    // VP volumes (area·t) are the mesh's; a different t here would make the fluid masses and
    // the face areas disagree.
    let tm = mesh.params.thickness;
    if (p.thickness - tm).abs() > 1e-12 * tm {
        return Err(HfError::invalid(
            "heat_graph.thickness",
            p.thickness,
            format!("must equal the mesh thickness {tm} m"),
        ));
    }
    Ok(())
}

/// Builds the thermal graph of `mesh` (see the module doc for the cell, channel, link and face
/// order). `s2s_aperture[k]` \[m\] is the Eq. 8 aperture of S2S channel `k` of `mesh.s2s` (the
/// S2S channel width, Eq. 40). Geometry: solid areas are `mesh.solid_area`; centroid-to-face
/// distances come from [`thermo::geometry::face_geometry`]; T2T widths and lengths are porenet's
/// `e` and `L`, S2S lengths the contact-line lengths.
///
/// Errors ([`HfError::InvalidValue`]): a bad parameter, an aperture array of the wrong length
/// or with a negative/non-finite entry, a mesh thickness different from `params.thickness`, or a
/// graph thermo's `validate` rejects (a degenerate triangle, say); the thermo error's message is
/// quoted in `reason`.
pub fn build_heat_graph(
    mesh: &Mesh,
    s2s_aperture: &[f64],
    params: &HeatGraphParams,
) -> Result<ThermalGraph, HfError> {
    check_params(mesh, params)?;
    check_s2s_aperture(mesh, s2s_aperture)?;
    let pt = |v: u32| -> Point { mesh.vxy[v as usize] };
    let tri_c = |t: [u32; 3]| centroid(pt(t[0]), pt(t[1]), pt(t[2]));
    let vp_c: Vec<Point> = mesh.vp_tri.iter().map(|&t| tri_c(t)).collect();
    let solid_c: Vec<Point> = mesh.solid_tri.iter().map(|&t| tri_c(t)).collect();

    let mut g = ThermalGraph::empty(params.thickness, params.t_ref, params.fluid);
    g.n_fluid = mesh.n_vp();
    g.n_grains = mesh.n_grains;

    let ns = mesh.n_solid();
    g.solid.area = mesh.solid_area.clone();
    g.solid.rho_cp = vec![params.rock_rho_cp; ns];
    g.solid.conductivity = vec![params.rock_conductivity; ns];
    g.solid.grain = mesh.solid_grain.clone();

    // Channels: T2T in mesh order, then the network S2S in mesh order (flow's order).
    let t2t = &mesh.t2t;
    let s2s = network_s2s(mesh);
    let nc = t2t.vp_a.len() + s2s.len();
    let c = &mut g.channels;
    c.a.reserve(nc);
    c.a.extend_from_slice(&t2t.vp_a);
    c.b.extend_from_slice(&t2t.vp_b);
    c.width.extend_from_slice(&t2t.edge);
    c.length.extend_from_slice(&t2t.length);
    c.kind.resize(t2t.vp_a.len(), ChannelKind::T2T);
    for &k in &s2s {
        let k = k as usize;
        c.a.push(mesh.s2s.vp_a[k]);
        c.b.push(mesh.s2s.vp_b[k]);
        c.width.push(s2s_aperture[k]);
        c.length.push(mesh.s2s.length[k]);
        c.kind.push(ChannelKind::S2S);
    }

    // Solid–solid faces: the kind follows the grains (a contact line separates two grains).
    let sf = &mesh.solid_faces;
    let f = &mut g.solid_faces;
    for k in 0..sf.a.len() {
        let (a, b) = (sf.a[k], sf.b[k]);
        let (len, da, db) = face_geometry(
            pt(sf.v0[k]),
            pt(sf.v1[k]),
            solid_c[a as usize],
            solid_c[b as usize],
        );
        f.a.push(a);
        f.b.push(b);
        f.length.push(len);
        f.dist_a.push(da);
        f.dist_b.push(db);
        f.kind.push(
            if mesh.solid_grain[a as usize] == mesh.solid_grain[b as usize] {
                SolidFaceKind::Internal
            } else {
                SolidFaceKind::Contact
            },
        );
    }

    // Fluid–solid exchange: every grain–VP boundary segment.
    let gs = &mesh.grain_seg;
    let e = &mut g.exchange;
    for k in 0..gs.vp.len() {
        let (s, v) = (gs.solid[k], gs.vp[k]);
        let (len, ds, dv) = face_geometry(
            pt(gs.v0[k]),
            pt(gs.v1[k]),
            solid_c[s as usize],
            vp_c[v as usize],
        );
        e.solid.push(s);
        e.fluid.push(v);
        e.length.push(len);
        e.dist_solid.push(ds);
        e.dist_fluid.push(dv);
    }

    if let Some(t_inj) = params.injection_temperature {
        g.reservoirs.vp = mesh.slot_vps.clone();
        g.reservoirs.temperature = vec![t_inj; mesh.slot_vps.len()];
    }

    for fw in &params.fixed_walls {
        for (side, segs, cents) in [
            (CellSide::Solid, &mesh.solid_wall, &solid_c),
            (CellSide::Fluid, &mesh.vp_wall, &vp_c),
        ] {
            for k in (0..segs.cell.len()).filter(|&k| segs.wall[k] == fw.wall) {
                let (p, q) = (pt(segs.v0[k]), pt(segs.v1[k]));
                let cell = segs.cell[k];
                let d = &mut g.dirichlet;
                d.side.push(side);
                d.cell.push(cell);
                d.length.push(thermo::geometry::distance(p, q));
                d.dist.push(distance_to_line(cents[cell as usize], p, q));
                d.temperature.push(fw.temperature);
            }
        }
    }

    g.validate()
        .map_err(|err| HfError::invalid("heat_graph", "(built from the mesh)", err.to_string()))?;
    Ok(g)
}
