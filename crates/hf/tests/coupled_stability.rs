//! Stability of the fluid–grain coupling with no driving (docs/coupling.md, "Energy-consistent fluid forces").

use std::path::Path;

use hf::{Scene, Simulation};

/// The small confined specimen of tests/coupled.rs with the slot only 0.1 MPa above a uniform
/// 15 MPa pore pressure: nothing drives the fluid, so the pore pressures should stay within a
/// few MPa of 15 MPa (the step at injection start loads the grains once; the slot adds 0.1 MPa).
///
/// With the old segment-rule forces they did not: the spread grew from ~1 MPa to 14 MPa within
/// 30 µs of injection (35 MPa by 38 µs), whatever the DEM step (1e-8, 5e-9, 2.5e-9 s), with the
/// servo walls frozen, and with an artificial bulk viscosity on the force pressures — and faster
/// with no flow at all (undrained). The
/// measurements point at the fluid forces not being the virtual work of the VP pressures on the
/// VP volumes (a non-conservative, follower-force-like coupling). With `porenet::VirtualWork`
/// the spread stays near 1.2 MPa (docs/coupling.md, "Energy-consistent fluid forces").
#[test]
fn undriven_pore_pressure_stays_near_uniform() {
    undriven_spread_stays_small("");
}

/// The same with the spec's segment-rule forces and the VP volumes moved by their transpose
/// (`network.force_rule = "segment"`): with mesh volumes this rule blew up (session 2); with
/// the dual volumes the fluid's work balances the grains' and the spread stays as small.
#[test]
fn undriven_pore_pressure_stays_near_uniform_with_segment_forces() {
    undriven_spread_stays_small("[network]\nforce_rule = \"segment\"\n");
}

fn undriven_spread_stays_small(extra: &str) {
    let text = format!(
        "[specimen]\nwidth = 0.010\nheight = 0.010\nseed = 1\n[walls]\np1 = 20e6\np2 = 20e6\n\
                [injection]\npressure = 15.1e6\n[initial]\npore_pressure = 15e6\n\
                [time]\nflow_scheme = \"explicit\"\n[run]\ndt = 1e-8\n{extra}"
    );
    let s = Scene::from_toml(&text, "undriven.toml", Path::new(".")).unwrap();
    let mut sim = Simulation::from_scene(&s).unwrap();
    while sim.coupled().is_none() {
        sim.step().unwrap();
    }
    let mut worst: f64 = 0.0;
    for _ in 0..3000 {
        sim.step().unwrap();
        let p = &sim.coupled().unwrap().flow_state().pressure;
        let (lo, hi) = p
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        worst = worst.max(hi - lo);
    }
    // 3 MPa: the one-off load step at injection start moves pore pressures by ~1 MPa (measured
    // over the first 5 µs); three times that leaves room for the elastic response.
    assert!(
        worst <= 3e6,
        "pore pressure spread reached {:.3e} Pa",
        worst
    );
}
