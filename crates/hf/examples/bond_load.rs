//! Diagnostic: how close the bonds of a coupled run are to failure.
//!
//! `cargo run --release -p porefrac-hf --example bond_load -- SCENE.toml STEPS EVERY` prints,
//! every `EVERY` coupled steps, the largest tensile and shear utilisation of the intact bonds
//! (`-Fn/(T·R²)`, `|Fs|/(C·R² + Fn·tan μc)`, 1 = failure) with the position of the worst one,
//! the broken bonds, the pressure range and the wall stresses. Environment switches:
//! `PF_SPEED=1` prints the fastest grain, the walls (velocity, grain and fluid force) and the
//! flow sub-steps every 10 steps; `PF_TRACE=i` follows VP `i`'s volume and pressure every step;
//! `PF_VP=i` describes VP `i` if the run stops on an error. Used for the diagnosis in
//! docs/coupling.md ("Why no bond breaks").

use std::path::Path;

use dem::{ContactPartner, WallSide};
use hf::{Scene, Simulation, StageKind};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = Path::new(&args[1]);
    let steps: u64 = args.get(2).map_or(Ok(20_000), |s| s.parse())?;
    let every: u64 = args.get(3).map_or(Ok(1000), |s| s.parse())?;
    let scene = Scene::from_file(path)?;
    let mut sim = Simulation::from_scene(&scene)?;
    while sim.current_stage() != Some(StageKind::Inject) {
        if sim.step()?.is_none() {
            return Err("no injection stage".into());
        }
    }
    let mat = *sim.world().material();
    let mut taken = 0u64;
    loop {
        if taken % every == 0 {
            let w = sim.world();
            let p = w.particles();
            let (mut ut, mut us) = (0.0f64, 0.0f64);
            let (mut at, mut at_s) = ([0.0; 2], [0.0; 2]);
            for c in w.contacts() {
                let ContactPartner::Particle(b) = c.b else {
                    continue;
                };
                if !c.bonded {
                    continue;
                }
                let (ra, rb) = (p.radius()[c.a], p.radius()[b]);
                let xm = [0.5 * (p.x()[c.a] + p.x()[b]), 0.5 * (p.y()[c.a] + p.y()[b])];
                let t = -c.normal_force / mat.tensile_limit(ra, rb);
                let s = c.shear_force.abs()
                    / (mat.cohesive_limit(ra, rb) + c.normal_force * mat.tan_friction());
                if t > ut {
                    ut = t;
                    at = xm;
                }
                if s > us {
                    us = s;
                    at_s = xm;
                }
            }
            let (pmin, pmax) = sim
                .coupled()
                .map(|c| {
                    let pr = &c.flow_state().pressure;
                    let lo = pr.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = pr.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    (lo, hi)
                })
                .unwrap_or((f64::NAN, f64::NAN));
            let sx = w.wall_stress(WallSide::Right).unwrap_or(f64::NAN);
            let sy = w.wall_stress(WallSide::Top).unwrap_or(f64::NAN);
            println!(
                "t={:.4e} tens={ut:.3} at ({:.2},{:.2})mm shear={us:.3} at ({:.2},{:.2})mm broken={} p=[{:.1},{:.1}]MPa wall x={:.1} y={:.1}MPa",
                sim.time(),
                at[0] * 1e3,
                at[1] * 1e3,
                at_s[0] * 1e3,
                at_s[1] * 1e3,
                w.broken_bond_count(),
                pmin * 1e-6,
                pmax * 1e-6,
                sx * 1e-6,
                sy * 1e-6,
            );
        }
        if taken >= steps {
            break;
        }
        if std::env::var_os("PF_SPEED").is_some()
            && (taken % 10 == 0 || taken > 98)
            && sim.coupled().is_some()
        {
            let w = sim.world();
            let p = w.particles();
            let (mut vmax, mut at) = (0.0f64, 0);
            for i in 0..p.len() {
                let v = p.vx()[i].hypot(p.vy()[i]);
                if v > vmax {
                    vmax = v;
                    at = i;
                }
            }
            let wv: Vec<String> = w
                .walls()
                .iter()
                .map(|x| {
                    format!(
                        "{:.3e} g{:.1} f{:.1}",
                        x.velocity(),
                        x.force(),
                        x.external_force()
                    )
                })
                .collect();
            let st = sim.coupled().unwrap().flow_state();
            let pmax = st.pressure.iter().copied().fold(0.0, f64::max);
            let imax = st.pressure.iter().position(|&x| x == pmax).unwrap();
            let (nsub, lim) = sim.coupled().unwrap().last_flow_substeps();
            println!(
                "  step {taken}: substeps {nsub} limited by VP {lim} (V={:e}, P={:e})",
                st.volume.get(lim).copied().unwrap_or(0.0),
                st.pressure.get(lim).copied().unwrap_or(0.0)
            );
            println!("  step {taken}: vmax {vmax:.3e} m/s grain {at} at ({:.2},{:.2}) walls v {wv:?} pmax {pmax:.3e} at VP {imax}", p.x()[at]*1e3, p.y()[at]*1e3);
        }
        if let (Some(c), Ok(vp)) = (sim.coupled(), std::env::var("PF_TRACE")) {
            let vp: usize = vp.parse()?;
            let st = c.flow_state();
            if vp < st.volume.len() {
                println!(
                    "  step {taken}: VP {vp} V={:e} mesh V={:e} P={:e} dvdt={:e} remeshes={}",
                    st.volume[vp],
                    c.mesh().vp_volume[vp],
                    st.pressure[vp],
                    st.dvdt[vp],
                    c.remeshes()
                );
            }
        }
        match sim.step() {
            Ok(Some(_)) => {}
            Ok(None) => break,
            Err(e) => {
                println!("t={:.5e} error: {e}", sim.time());
                if let (Some(c), Some(vp)) = (sim.coupled(), std::env::var("PF_VP").ok()) {
                    let vp: usize = vp.parse()?;
                    let m = c.mesh();
                    let tri = m.vp_tri[vp];
                    let cx = tri.iter().map(|&v| m.vxy[v as usize][0]).sum::<f64>() / 3.0;
                    let cy = tri.iter().map(|&v| m.vxy[v as usize][1]).sum::<f64>() / 3.0;
                    let st = c.flow_state();
                    let nt = m
                        .t2t
                        .vp_a
                        .iter()
                        .zip(&m.t2t.vp_b)
                        .filter(|(a, b)| **a as usize == vp || **b as usize == vp)
                        .count();
                    let ns = m
                        .s2s
                        .vp_a
                        .iter()
                        .zip(&m.s2s.vp_b)
                        .filter(|(a, b)| **a as usize == vp || **b as usize == vp)
                        .count();
                    let same_region = m
                        .vp_region
                        .iter()
                        .filter(|&&r| r == m.vp_region[vp])
                        .count();
                    let e: Vec<f64> = (0..3)
                        .map(|k| m.seg_length(tri[k], tri[(k + 1) % 3]) * 1e6)
                        .collect();
                    println!("VP {vp}: {nt} T2T, {ns} S2S, region has {same_region} VPs, edges {e:?} um, area {:e}", m.vp_area[vp]);
                    println!(
                        "VP {vp} at ({:.3},{:.3}) mm V={:e} P={:e} dvdt={:e} region={}",
                        cx * 1e3,
                        cy * 1e3,
                        st.volume[vp],
                        st.pressure[vp],
                        st.dvdt[vp],
                        m.vp_region[vp]
                    );
                }
                return Err(e.into());
            }
        }
        taken += 1;
    }
    Ok(())
}
