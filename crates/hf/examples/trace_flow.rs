//! Diagnostic: step a checkpointed injection run and print every step slower than a threshold
//! with the implicit flow solver's report (halvings, EOS and PCG iterations, unconverged
//! solves, projections, final residual) — to find what makes a run stall.
//!
//! `cargo run --release -p porefrac-hf --example trace_flow -- OUT.ckpt STEPS [MIN_MS] [END.ckpt]`
//! (default threshold 50 ms); the last line sums the whole leg, and with `END.ckpt` the state
//! at the end is written there (a start for the next trace). Used for docs/coupling.md,
//! "Session 8". `POREFRAC_PRECONDITIONER=dilu|tree` replays the checkpoint with that
//! preconditioner instead of the one it was written with.

use std::path::Path;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: trace_flow OUT.ckpt STEPS [MIN_MS] [END.ckpt]".into());
    }
    let mut sim = hf::read_checkpoint(Path::new(&args[1]))?;
    // A checkpoint resumes with the solver options it was written with; this replays it
    // with another preconditioner.
    if let Ok(pc) = std::env::var("POREFRAC_PRECONDITIONER") {
        let o = sim
            .implicit_options_mut()
            .ok_or("not an implicit injection run")?;
        o.preconditioner = match pc.as_str() {
            "dilu" => flow::Preconditioner::Dilu,
            "tree" => flow::Preconditioner::TreeDilu,
            _ => return Err(format!("POREFRAC_PRECONDITIONER={pc}: expected dilu or tree").into()),
        };
    }
    let steps: u64 = args[2].parse()?;
    let min_ms: f64 = args.get(3).map_or(Ok(50.0), |s| s.parse())?;
    println!(
        "step t_ms wall_ms remeshed n_vp substeps eos_iter cg_iter unconverged projected \
         residual_pa broken"
    );
    let t_all = Instant::now();
    for _ in 0..steps {
        let r0 = sim.coupled().map_or(0, |c| c.remeshes());
        let t0 = Instant::now();
        sim.step()?;
        let ms = 1e3 * t0.elapsed().as_secs_f64();
        let c = sim
            .coupled()
            .ok_or("the checkpoint is not an injection run")?;
        if ms < min_ms {
            continue;
        }
        let r = c.last_implicit_report().unwrap_or_default();
        println!(
            "{} {:.5} {ms:.1} {} {} {} {} {} {} {} {:.3e} {}",
            sim.steps(),
            1e3 * sim.time(),
            c.remeshes() > r0,
            c.mesh().n_vp(),
            r.substeps,
            r.iterations,
            r.linear_iterations,
            r.linear_unconverged,
            r.projected,
            r.residual,
            sim.world().broken_bond_count(),
        );
    }
    if let Some(end) = args.get(4) {
        hf::write_checkpoint(&sim, Path::new(end))?;
    }
    let c = sim.coupled().ok_or("not an injection run")?;
    println!(
        "# {steps} steps in {:.1} s; stages {:?}; flow {:?}",
        t_all.elapsed().as_secs_f64(),
        c.stage_times(),
        c.flow_counters()
    );
    Ok(())
}
