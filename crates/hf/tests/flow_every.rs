//! `time.flow_every`: the flow split from the mechanics (one flow step per `flow_every`
//! mechanical steps, each VP's pressure following its own volume in between). Mass stays exact,
//! a checkpoint between two flow steps resumes bit for bit, and the result stays near the
//! paper's one-flow-step-per-DEM-step scheme.

use std::path::Path;

use hf::checkpoint::{decode_checkpoint, encode_checkpoint};
use hf::{Scene, Simulation, StageKind, Stop};

/// The small coupled scene of tests/checkpoint.rs (10 × 10 mm, 124 grains, 90 MPa into 15 MPa
/// water, implicit flow, heat), remeshing often so the legs cross remeshes.
fn scene(flow_every: u32) -> Scene {
    let text = format!(
        "[specimen]\nwidth = 0.010\nheight = 0.010\nseed = 1\n[walls]\np1 = 20e6\np2 = 20e6\n\
         [injection]\npressure = 90e6\ntemperature = 277.15\nslot_width = 5e-4\n\
         [initial]\npore_pressure = 15e6\nrock_temperature = 343.15\ngas_fraction = 0.4\n\
         [time]\nflow_scheme = \"implicit\"\nflow_every = {flow_every}\n[run]\ndt = 1e-8\n\
         [network]\nremesh_motion = 0.002\n[physics]\nheat = true\n"
    );
    Scene::from_toml(&text, "flow_every.toml", Path::new(".")).unwrap()
}

fn confine(sim: &mut Simulation) -> u64 {
    while sim.current_stage() == Some(StageKind::Confine) {
        sim.step().unwrap();
    }
    sim.steps()
}

fn run_to(sim: &mut Simulation, step: u64) {
    sim.run_until(Stop::Steps(step - sim.steps())).unwrap();
    assert_eq!(sim.steps(), step);
}

fn bytes(sim: &Simulation) -> Vec<u8> {
    encode_checkpoint(sim, Path::new("cmp")).unwrap()
}

/// A copy of `sim` through the in-memory encoding.
fn twin(sim: &Simulation) -> Simulation {
    let p = Path::new("twin");
    decode_checkpoint(&encode_checkpoint(sim, p).unwrap(), p).unwrap()
}

#[test]
fn split_flow_resumes_between_flow_steps_and_tracks_the_one_step_scheme() {
    // flow_every plays no part before injection: both confine to the same state.
    let mut one = Simulation::from_scene(&scene(1)).unwrap();
    let start = confine(&mut one);
    let mut four = Simulation::from_scene(&scene(4)).unwrap();
    assert_eq!(confine(&mut four), start);
    let mut resumed = twin(&four);
    // The same split chosen on a running simulation (`set_flow_every`) gives the same run.
    let mut switched = twin(&one);
    let e = switched.set_flow_every(0).unwrap_err().to_string();
    assert!(e.contains("time.flow_every = 0"), "{e}");
    switched.set_flow_every(4).unwrap();
    let end = start + 2_000;
    run_to(&mut one, end);
    run_to(&mut four, end);
    run_to(&mut switched, end);
    let bits = |s: &Simulation| {
        let st = s.coupled().unwrap().flow_state();
        let p = s.world().particles();
        let b = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        (b(&st.pressure), b(&st.m_q), b(&st.m_p), b(p.x()), b(p.y()))
    };
    assert!(
        bits(&switched) == bits(&four),
        "set_flow_every(4) differs from the scene's"
    );

    // Resumed two steps after a flow step, through the file format, across remeshes.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.ckpt");
    run_to(&mut resumed, start + 302);
    let remeshes_then = resumed.coupled().unwrap().remeshes();
    hf::write_checkpoint(&resumed, &path).unwrap();
    drop(resumed);
    let mut resumed = hf::read_checkpoint(&path).unwrap();
    run_to(&mut resumed, end);
    let c4 = four.coupled().unwrap();
    assert!(
        c4.remeshes() > remeshes_then,
        "the resumed leg crosses remeshes"
    );
    assert!(
        bytes(&resumed) == bytes(&four),
        "the resumed run differs from the uninterrupted one"
    );

    // One flow step per 4 mechanical steps (the solver's counters cover this process: the
    // resumed run's start at `start + 302`, two steps into an interval, to `end`).
    let f1 = one.coupled().unwrap().flow_counters();
    let f4 = c4.flow_counters();
    assert_eq!(f1.steps, 2_000);
    assert_eq!(f4.steps, 500);
    assert_eq!(
        resumed.coupled().unwrap().flow_counters().steps,
        (2_000 - 304) / 4 + 1
    );
    // Every step makes at least one EOS pass and one PCG solve (its first); a patch Newton
    // step's pass needs no PCG, so EOS passes may outnumber PCG iterations.
    assert!(f4.eos_iterations >= f4.steps && f4.linear_iterations >= f4.steps);
    assert_eq!(one.summary().flow_solver, Some(f1));

    // Mass is exact whatever the split: the flow's fluxes are antisymmetric and the local
    // pressure updates move no mass. Same bound as the one-step scheme's tests (1e-12).
    let (m1, m4) = (one.coupled().unwrap().mass_balance(), c4.mass_balance());
    assert!(m4.rel_error <= 1e-12, "{m4:?}");
    assert!(m1.rel_error <= 1e-12, "{m1:?}");
    // Transport lagged by at most 3 steps of 2 000: the injected mass and the mean pressure
    // stay within 2 % of the one-step scheme's (measured 0.35 % and 0.05 %; the
    // bound leaves room for another machine's round-off to move a remesh).
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let d_inj = rel(m4.injected_kg, m1.injected_kg);
    let mean_p = |s: &Simulation| {
        let st = s.coupled().unwrap().flow_state();
        let v: f64 = st.volume.iter().sum();
        st.pressure
            .iter()
            .zip(&st.volume)
            .map(|(p, v)| p * v)
            .sum::<f64>()
            / v
    };
    let d_p = rel(mean_p(&four), mean_p(&one));
    eprintln!("flow_every 4 against 1: injected mass {d_inj:.3e}, mean pressure {d_p:.3e}");
    assert!(m1.injected_kg > 0.0);
    assert!(d_inj <= 0.02, "injected mass differs by {d_inj}");
    assert!(d_p <= 0.02, "mean pressure differs by {d_p}");
}
