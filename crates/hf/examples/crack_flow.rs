//! Diagnostic: how the slot's fluid reaches (or fails to reach) the crack.
//!
//! `cargo run --release -p porefrac-hf --example crack_flow -- SCENE.toml STEPS [RADIUS_MM]`
//! runs `STEPS` coupled steps after injection starts, then lists every VP within `RADIUS_MM`
//! (default 1.5) of the slot centre: pressure, fluid volume, and each of its channels (T2T or
//! S2S with the contact's grains, `σn`, opening and aperture) with the pressure across it and
//! its conductance `h³·t/(12·μ·L)`. Used for docs/coupling.md, "Session 4".

use std::path::Path;

use hf::{Scene, Simulation, StageKind};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let scene = Scene::from_file(Path::new(&args[1]))?;
    let steps: u64 = args.get(2).map_or(Ok(10_000), |s| s.parse())?;
    let radius = 1e-3 * args.get(3).map_or(Ok(1.5), |s| s.parse::<f64>())?;
    let mu = scene.fluid.mu_liquid;
    let mut sim = Simulation::from_scene(&scene)?;
    while sim.current_stage() != Some(StageKind::Inject) || sim.coupled().is_none() {
        if sim.step()?.is_none() {
            return Err("no injection stage".into());
        }
    }
    for _ in 0..steps {
        sim.step()?;
    }
    let c = sim.coupled().expect("injecting");
    let (mesh, net, st) = (c.mesh(), c.network(), c.flow_state());
    let walls = sim.world().wall_box().expect("walls");
    let slot = [0.5 * (walls[0] + walls[2]), walls[1]];
    let t = net.network.thickness();
    let h = net.network.apertures();
    let (va, vb, len) = (
        net.network.vp_a(),
        net.network.vp_b(),
        net.network.lengths(),
    );
    println!(
        "t = {:.4} ms, slot {:.1} MPa, {} broken bonds",
        sim.time() * 1e3,
        c.slot_pressure() / 1e6,
        sim.world().broken_bond_count()
    );
    for i in 0..mesh.n_vp() {
        let x = mesh.vp_centroid(i);
        if ((x[0] - slot[0]).powi(2) + (x[1] - slot[1]).powi(2)).sqrt() > radius {
            continue;
        }
        println!(
            "VP {i} ({:.3}, {:.3}) mm  P {:.1} MPa  V {:.2e} m³",
            x[0] * 1e3,
            x[1] * 1e3,
            st.pressure[i] / 1e6,
            st.volume[i]
        );
        for k in 0..h.len() {
            let j = if va[k] as usize == i {
                vb[k]
            } else if vb[k] as usize == i {
                va[k]
            } else {
                continue;
            } as usize;
            let g = h[k].powi(3) * t / (12.0 * mu * len[k]);
            let what = if k < net.n_t2t {
                "T2T".to_string()
            } else {
                let s = net.s2s_of_channel[k - net.n_t2t] as usize;
                let ct = mesh.s2s.contact[s] as usize;
                format!(
                    "S2S grains {}-{:?} σn {:.1} MPa opening {:.2e}",
                    mesh.contacts.a[ct],
                    mesh.contacts.partner[ct],
                    net.contact_stress[ct] / 1e6,
                    net.contact_opening[ct]
                )
            };
            println!(
                "    -> VP {j} P {:.1} MPa  h {:.2e} m  g {:.2e} m³/(s·Pa)  {what}",
                st.pressure[j] / 1e6,
                h[k],
                g
            );
        }
    }
    for l in 0..net.network.n_links() {
        let v = net.network.link_vp()[l] as usize;
        println!(
            "slot link -> VP {v} (P {:.1} MPa) h {:.2e} m L {:.2e} m",
            st.pressure[v] / 1e6,
            net.network.link_apertures()[l],
            net.network.link_lengths()[l]
        );
    }
    Ok(())
}
