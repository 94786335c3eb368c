//! The rigid permeability test of spec §3.3 (Eq. 55) on a prepared, confined and then frozen
//! specimen: mesh its pore space, turn it into a flow network with reservoirs on the top and
//! bottom walls (sides zero-flux), solve steady single-phase flow, `κ = (Q/A)·μ·L/ΔP`.

use dem::World;
use flow::Reservoir;
use porenet::{MeshInput, MeshParams, Wall, Walls};
use serde::Serialize;

use crate::error::HfError;
use crate::flow_network::{PoreNetwork, ReservoirSite, SiteReservoir};
use crate::scene::Scene;
use crate::steady_refine::refine_steady;

/// Temperature of the test liquid, K. Single-phase steady flow does not depend on it (the
/// viscosity is a scene constant); it is only the reservoirs' nominal value.
const TEST_TEMPERATURE: f64 = 293.15;

/// Result of a permeability test.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct PermeabilityResult {
    /// Darcy permeability `κ`, m² (Eq. 55).
    pub permeability_m2: f64,
    /// Volumetric flow rate out of the inlet reservoir, m³/s.
    pub flow_rate_m3_s: f64,
    /// `|Q_in − Q_out| / Q_in` of the steady solve (round-off).
    pub imbalance: f64,
    /// `|Q_in − Q_out| / Q_in` of flow's direct solve before refinement.
    pub imbalance_direct: f64,
    /// Relative residual of the per-VP balances after refinement.
    pub residual: f64,
    /// Cross-section `A = width · t`, m².
    pub area_m2: f64,
    /// Specimen width and height between the walls, m.
    pub width_m: f64,
    /// Specimen height between the walls (the flow length `L`), m.
    pub height_m: f64,
    /// Out-of-plane thickness `t`, m.
    pub thickness_m: f64,
    /// VPs of the mesh.
    pub vps: usize,
    /// VPs hydraulically connected to a reservoir.
    pub connected_vps: usize,
    /// T2T channels.
    pub t2t_channels: usize,
    /// S2S channels in the network (both ends on a VP).
    pub s2s_channels: usize,
    /// Reservoir links (top + bottom).
    pub links: usize,
    /// Mean normal stress on the grain–grain S2S contact lines, Pa.
    pub mean_contact_stress_pa: f64,
}

/// The walls of `world` as porenet's box.
pub fn mesh_walls(world: &World) -> Result<Walls, HfError> {
    let b = world.wall_box().ok_or_else(|| {
        HfError::invalid(
            "walls",
            "(a wall is missing)",
            "the pore mesh needs all four walls",
        )
    })?;
    Ok(Walls {
        x_min: b[0],
        y_min: b[1],
        x_max: b[2],
        y_max: b[3],
    })
}

/// Mesh parameters of a scene for the box `walls` and thickness `t`.
pub fn mesh_params(scene: &Scene, walls: &Walls, thickness: f64) -> MeshParams {
    let mut p = MeshParams::new(walls, thickness);
    p.n_seg = scene.network.n_seg;
    p.gamma = scene.network.gamma;
    p.motion_fraction = scene.network.remesh_motion;
    p.contact_appear_fraction = scene.network.contact_appear;
    p
}

/// Runs the permeability test of `scene` (which must have a `[permeability]` section) on the
/// specimen as it is in `world` (frozen: nothing moves).
pub fn permeability_test(world: &World, scene: &Scene) -> Result<PermeabilityResult, HfError> {
    let section = scene.permeability.as_ref().ok_or_else(|| {
        HfError::invalid(
            "permeability",
            "(missing)",
            "a permeability test needs a [permeability] section",
        )
    })?;
    let walls = mesh_walls(world)?;
    let t = world.thickness();
    let p = world.particles();
    let input = MeshInput {
        x: p.x(),
        y: p.y(),
        radius: p.radius(),
        theta: p.theta(),
        walls,
    };
    let mesh = porenet::build_mesh(&input, &mesh_params(scene, &walls, t))?;
    let contacts = world.contacts();
    let law = scene.network.s2s_aperture();
    let res = |pressure, w| SiteReservoir {
        reservoir: Reservoir {
            pressure,
            temperature: TEST_TEMPERATURE,
            alpha_q: 1.0,
        },
        site: ReservoirSite::Wall(w),
    };
    let reservoirs = [
        res(section.p_bottom, Wall::Bottom),
        res(section.p_top, Wall::Top),
    ];
    let pn = PoreNetwork::build(&mesh, &walls, &contacts, &law, t, &reservoirs)?;
    let (inlet, outlet) = if section.p_bottom > section.p_top {
        (0, 1)
    } else {
        (1, 0)
    };
    let width = walls.x_max - walls.x_min;
    let height = walls.y_max - walls.y_min;
    let mu = scene.fluid.mu_liquid;
    let mut k = flow::permeability_test(&pn.network, mu, inlet, outlet, width, height)?;
    let imbalance_direct = k.imbalance;
    let residual = refine_steady(&pn.network, mu, &mut k.steady);
    let q_in = k.steady.reservoir_outflow[inlet];
    let q_out = -k.steady.reservoir_outflow[outlet];
    let dp = section.p_bottom.max(section.p_top) - section.p_bottom.min(section.p_top);
    k.permeability = flow::darcy_permeability(q_in, k.area, mu, height, dp)?;
    k.flow_rate = q_in;
    k.imbalance = (q_in - q_out).abs() / q_in.abs();
    let (mut s_sum, mut s_n) = (0.0, 0usize);
    for &c in &pn.s2s_of_channel {
        let contact = mesh.s2s.contact[c as usize] as usize;
        if matches!(mesh.contacts.partner[contact], porenet::Partner::Grain(_)) {
            s_sum += pn.contact_stress[contact];
            s_n += 1;
        }
    }
    Ok(PermeabilityResult {
        permeability_m2: k.permeability,
        flow_rate_m3_s: k.flow_rate,
        imbalance: k.imbalance,
        imbalance_direct,
        residual,
        area_m2: k.area,
        width_m: width,
        height_m: height,
        thickness_m: t,
        vps: mesh.n_vp(),
        connected_vps: k.steady.connected.iter().filter(|&&c| c).count(),
        t2t_channels: pn.n_t2t,
        s2s_channels: pn.s2s_of_channel.len(),
        links: pn.network.n_links(),
        mean_contact_stress_pa: if s_n > 0 { s_sum / s_n as f64 } else { 0.0 },
    })
}
