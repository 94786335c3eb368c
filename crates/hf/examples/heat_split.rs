//! Error against run time of `physics.heat_scheme` and `physics.heat_every` on a running
//! simulation: from one checkpoint, run the same number of steps once per variant
//! (`SCHEME` or `SCHEME:EVERY`) and print, per variant, the wall time per step, the heat steps,
//! sub-steps and advection-only flushes taken, the energy balance, and how far the
//! temperatures land from the first scheme's (mean and largest difference over the VPs and
//! over the solid cells, capacity-weighted means) and the flow state (injected mass, broken
//! bonds).
//!
//! `cargo run --release -p porefrac-hf --example heat_split -- OUT.ckpt STEPS implicit_conduction,implicit:1,implicit`
//! Used for docs/coupling.md, "Session 9" and "Session 10".

use hf::scene::HeatScheme;
use hf::Stop;
use std::path::Path;
use std::time::Instant;

fn scheme(name: &str) -> Result<HeatScheme, String> {
    match name {
        "explicit" => Ok(HeatScheme::Explicit),
        "implicit_conduction" => Ok(HeatScheme::ImplicitConduction),
        "implicit" => Ok(HeatScheme::Implicit),
        other => Err(format!(
            "unknown heat scheme {other:?}: explicit, implicit_conduction or implicit"
        )),
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        return Err("usage: heat_split OUT.ckpt STEPS SCHEME[:EVERY],...".into());
    }
    let steps: u64 = args[2].parse()?;
    let schemes: Vec<&str> = args[3].split(',').collect();
    println!(
        "variant steps ms_per_step heat_steps substeps advections energy_rel_err injected_kg broken \
         mean_tf_k mean_ts_k eos_its pcg_its | max_dtf_k max_dts_k d_injected"
    );
    let mut first: Option<(Vec<f64>, Vec<f64>, f64)> = None;
    for name in schemes {
        let mut sim = hf::read_checkpoint(Path::new(&args[1]))?;
        let (s_name, every) = match name.split_once(':') {
            Some((s, e)) => (s, Some(e.parse::<u32>()?)),
            None => (name, None),
        };
        sim.set_heat_scheme(scheme(s_name)?);
        if let Some(e) = every {
            sim.set_heat_every(e)?;
        }
        let heat_counts = |sim: &hf::Simulation| {
            sim.coupled()
                .and_then(|c| c.heat())
                .map_or((0, 0, 0), |h| (h.steps().0, h.steps().1, h.advections()))
        };
        let h0 = heat_counts(&sim);
        let flow_counts = |sim: &hf::Simulation| {
            sim.coupled().map_or((0, 0), |c| {
                let f = c.flow_counters();
                (f.eos_iterations, f.linear_iterations)
            })
        };
        let f0 = flow_counts(&sim);
        let from = sim.steps();
        let t0 = Instant::now();
        sim.run_until(Stop::Steps(steps))?;
        let wall = t0.elapsed().as_secs_f64();
        let n = (sim.steps() - from).max(1) as f64;
        let c = sim
            .coupled()
            .ok_or("the checkpoint is not an injection run")?;
        let h = c.heat().ok_or("the checkpoint's scene has no heat")?;
        let (hs, sub, adv) = heat_counts(&sim);
        let (eos, lin) = flow_counts(&sim);
        let s = h.state();
        let mean = |t: &[f64]| t.iter().sum::<f64>() / t.len().max(1) as f64;
        let inj = c.mass_balance().injected_kg;
        let (max_f, max_s, d_inj) = match &first {
            None => {
                first = Some((
                    s.fluid_temperature.clone(),
                    s.solid_temperature.clone(),
                    inj,
                ));
                (0.0, 0.0, 0.0)
            }
            Some((tf, ts, i0)) => {
                let d = |a: &[f64], b: &[f64]| {
                    if a.len() != b.len() {
                        return f64::NAN; // different remeshes: not comparable cell by cell
                    }
                    a.iter()
                        .zip(b)
                        .map(|(x, y)| (x - y).abs())
                        .fold(0.0, f64::max)
                };
                (
                    d(&s.fluid_temperature, tf),
                    d(&s.solid_temperature, ts),
                    (inj - i0) / i0,
                )
            }
        };
        println!(
            "{name} {} {:.3} {} {} {} {:.2e} {inj:.6e} {} {:.4} {:.4} {} {} | {max_f:.3e} {max_s:.3e} {d_inj:+.3e}",
            sim.steps() - from,
            1e3 * wall / n,
            hs - h0.0,
            sub - h0.1,
            adv - h0.2,
            h.energy_balance_rel_error(),
            sim.world().broken_bond_count(),
            mean(&s.fluid_temperature),
            mean(&s.solid_temperature),
            eos - f0.0,
            lin - f0.1,
        );
    }
    Ok(())
}
