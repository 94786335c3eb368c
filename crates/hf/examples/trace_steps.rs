//! Diagnostic: step a checkpointed run one mechanical step at a time and print, per step, the
//! fastest grain (index, speed, position), the largest DEM net force, the VP pressure range and
//! whether the pore mesh was rebuilt — to find where a run goes wrong before its error.
//!
//! `cargo run --release -p porefrac-hf --example trace_steps -- OUT.ckpt STEPS [EVERY]`
//! prints one line every `EVERY` steps (default 1) and the error, if the run stops on one; each
//! line ends with the highest-pressure VP: index, fluid volume and mesh volume \[m³\], liquid
//! density \[kg/m³\], liquid fraction, how many VPs its pore region has, the highest pressure
//! among its channel neighbours [MPa], and its mass and fluid-volume change over the step
//! (relative; `nan` across a remesh, when the VPs are renumbered).
//! Used for docs/coupling.md, "Session 7".

use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let mut sim = hf::checkpoint::read_checkpoint(Path::new(&args[1]))?;
    let steps: u64 = args.get(2).map_or(Ok(1000), |s| s.parse())?;
    let every: u64 = args.get(3).map_or(Ok(1), |s| s.parse())?;
    println!(
        "step t_ms fastest speed_m_s x_mm y_mm max_force_n p_min_mpa p_max_mpa remeshes broken \
         | vp volume mesh_volume rho_q alpha_q region_vps p_neighbour_mpa dm_rel dv_rel"
    );
    for k in 0..steps {
        let before = sim.coupled().map(|c| {
            let st = c.flow_state();
            let m: Vec<f64> = st.m_q.iter().zip(&st.m_p).map(|(a, b)| a + b).collect();
            (m, st.volume.clone(), c.remeshes())
        });
        if let Err(e) = sim.step() {
            println!("error after {k} steps: {e}");
            break;
        }
        if k % every != 0 {
            continue;
        }
        let w = sim.world();
        let p = w.particles();
        let (vx, vy) = (p.vx(), p.vy());
        let (g, v) = (0..w.len())
            .map(|i| (i, vx[i].hypot(vy[i])))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let (fx, fy, _) = w.net_forces();
        let fmax = fx
            .iter()
            .zip(fy)
            .map(|(a, b)| a.hypot(*b))
            .fold(0.0, f64::max);
        let (pmin, pmax, rem, vp) =
            sim.coupled()
                .map_or((f64::NAN, f64::NAN, 0, String::new()), |c| {
                    let st = c.flow_state();
                    let pr = &st.pressure;
                    let i = (0..pr.len()).fold(0, |a, b| if pr[b] > pr[a] { b } else { a });
                    let m = c.mesh();
                    let region = m.vp_region[i];
                    let n_region = m.vp_region.iter().filter(|&&r| r == region).count();
                    let net = &c.network().network;
                    let (a, b) = (net.vp_a(), net.vp_b());
                    let p_nb = (0..a.len())
                        .filter_map(|k| match (a[k] as usize, b[k] as usize) {
                            (x, y) if x == i => Some(pr[y]),
                            (x, y) if y == i => Some(pr[x]),
                            _ => None,
                        })
                        .fold(f64::NEG_INFINITY, f64::max);
                    let (dm, dv) = match &before {
                        Some((m0, v0, r0)) if *r0 == c.remeshes() && i < m0.len() => (
                            (st.m_q[i] + st.m_p[i]) / m0[i] - 1.0,
                            st.volume[i] / v0[i] - 1.0,
                        ),
                        _ => (f64::NAN, f64::NAN),
                    };
                    let vp = format!(
                        "| {i} {:.3e} {:.3e} {:.1} {:.3} {n_region} {:.2} {dm:.3e} {dv:.3e}",
                        st.volume[i],
                        m.vp_volume[i],
                        st.rho_q[i],
                        st.alpha_q[i],
                        p_nb * 1e-6
                    );
                    (
                        pr.iter().copied().fold(f64::INFINITY, f64::min),
                        pr.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                        c.remeshes(),
                        vp,
                    )
                });
        println!(
            "{} {:.6} {g} {v:.3} {:.4} {:.4} {fmax:.4e} {:.2} {:.2} {rem} {} {vp}",
            sim.steps(),
            sim.time() * 1e3,
            p.x()[g] * 1e3,
            p.y()[g] * 1e3,
            pmin * 1e-6,
            pmax * 1e-6,
            w.broken_bond_count()
        );
    }
    Ok(())
}
