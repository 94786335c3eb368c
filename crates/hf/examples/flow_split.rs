//! Error against run time of `time.flow_every` on a running simulation: from one checkpoint,
//! run the same number of steps once per split and print, per split, the wall time per step,
//! the flow stage's share, and how far the state lands from the first split's (broken bonds,
//! injected mass, volume-mean and peak VP pressure).
//!
//! `cargo run --release -p porefrac-hf --example flow_split -- OUT.ckpt STEPS 1,2,5`
//! Used for docs/coupling.md, "Session 8".

use hf::Stop;
use std::path::Path;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        return Err("usage: flow_split OUT.ckpt STEPS K1,K2,...".into());
    }
    let steps: u64 = args[2].parse()?;
    let splits: Vec<u32> = args[3]
        .split(',')
        .map(|k| k.parse())
        .collect::<Result<_, _>>()?;
    println!(
        "flow_every steps ms_per_step flow_ms_per_step broken_bonds injected_kg mean_p_mpa \
         max_p_mpa remeshes | d_injected d_mean_p"
    );
    let mut first: Option<(f64, f64)> = None;
    for k in splits {
        let mut sim = hf::read_checkpoint(Path::new(&args[1]))?;
        sim.set_flow_every(k)?;
        let flow_before = sim.coupled().map_or(0.0, |c| c.stage_times().flow);
        let from = sim.steps();
        let t0 = Instant::now();
        sim.run_until(Stop::Steps(steps))?;
        let wall = t0.elapsed().as_secs_f64();
        let n = (sim.steps() - from).max(1) as f64;
        let c = sim
            .coupled()
            .ok_or("the checkpoint is not an injection run")?;
        let st = c.flow_state();
        let v: f64 = st.volume.iter().sum();
        let mean_p = st
            .pressure
            .iter()
            .zip(&st.volume)
            .map(|(p, v)| p * v)
            .sum::<f64>()
            / v;
        let max_p = st.pressure.iter().cloned().fold(f64::MIN, f64::max);
        let inj = c.mass_balance().injected_kg;
        let broken = sim.world().broken_bond_count();
        let (d_inj, d_p) = match first {
            None => {
                first = Some((inj, mean_p));
                (0.0, 0.0)
            }
            Some((i0, p0)) => ((inj - i0) / i0, (mean_p - p0) / p0),
        };
        println!(
            "{k} {} {:.3} {:.3} {broken} {inj:.6e} {:.4} {:.3} {} | {d_inj:+.3e} {d_p:+.3e}",
            sim.steps() - from,
            1e3 * wall / n,
            1e3 * (c.stage_times().flow - flow_before) / n,
            mean_p / 1e6,
            max_p / 1e6,
            c.remeshes(),
        );
    }
    Ok(())
}
