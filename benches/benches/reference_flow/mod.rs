//! The reference specimen's own pore network and flow state a little into injection, shared by
//! `flow_reference` (criterion) and `flow_paired` (beside the DEM canary): issue 4's
//! "implicit step on the reference specimen's network".
//!
//! The state is the README's main job, `examples/reference.toml` on its embedded defaults
//! (1 113 grains, 40 % gas, 90 MPa injection ramped over 0.1 ms, heat on), prepared (≈ 11 s)
//! and then run `POREFRAC_BENCH_WARM_STEPS` coupled steps into injection (default 2 000;
//! t = 0.23 ms of simulated time then, preparation included).
//! `POREFRAC_BENCH_CHECKPOINT=<path>` starts instead from a checkpoint of the same scene (the
//! main job's `out/reference.ckpt`, e.g. a fractured specimen) one step after it.

use std::path::Path;
use std::time::Instant;

use flow::{FlowState, Fluids, ImplicitReport, Network};
use hf::{Scene, Simulation, Stop};

/// The flow problem of one coupled step of the reference scene, with where it came from.
pub struct ReferenceFlow {
    /// The pore network [m, m³].
    pub net: Network,
    /// The flow state at the start of the next step (with the last step's dV/dt).
    pub state: FlowState,
    /// The scene's fluids.
    pub fluids: Fluids,
    /// Coupled steps taken, and the simulated time \[s\].
    pub steps: u64,
    /// Simulated time \[s\].
    pub time: f64,
    /// Wall time of the preparation \[s\].
    pub setup_s: f64,
    /// The implicit solver's report of the last coupled step.
    pub last: Option<ImplicitReport>,
}

impl ReferenceFlow {
    /// One line on where the state came from.
    pub fn describe(&self) -> String {
        format!(
            "reference state: step {}, t = {:.3e} s, after {:.1} s of set-up; {} VPs, {} \
             channels, last step's flow report {:?}",
            self.steps,
            self.time,
            self.setup_s,
            self.net.n_vp(),
            self.net.n_channels(),
            self.last
        )
    }
}

/// Prepares the state (see the module docs).
pub fn reference_flow() -> ReferenceFlow {
    let warm: u64 = std::env::var("POREFRAC_BENCH_WARM_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2_000);
    let t0 = Instant::now();
    let sim = match std::env::var("POREFRAC_BENCH_CHECKPOINT") {
        // A checkpoint of the same scene later in its run (a fractured specimen), one step on.
        Ok(path) => {
            let mut sim = hf::read_checkpoint(Path::new(&path)).expect("checkpoint");
            sim.run_until(Stop::Steps(1))
                .expect("one step from the checkpoint");
            sim
        }
        Err(_) => {
            let scene = Scene::reference().expect("embedded reference scene");
            let mut sim = Simulation::from_scene(&scene).expect("reference simulation");
            while sim.coupled().is_none() {
                sim.run_until(Stop::Steps(1_000)).expect("preparation");
            }
            sim.run_until(Stop::Steps(warm)).expect("injection steps");
            sim
        }
    };
    let fluids = sim.scene().fluid.fluids().expect("scene fluids");
    let cp = sim.coupled().expect("coupled stage");
    ReferenceFlow {
        net: cp.network().network.clone(),
        state: cp.flow_state().clone(),
        fluids,
        steps: sim.steps(),
        time: sim.time(),
        setup_s: t0.elapsed().as_secs_f64(),
        last: cp.last_implicit_report(),
    }
}
