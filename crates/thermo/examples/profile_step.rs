//! Runs `N` (first argument, default 200) explicit heat steps on the synthetic reference-size
//! graph; for instruction-count profiling (`valgrind --tool=callgrind`), which is repeatable on a
//! shared machine where wall-clock benchmarks are not.
//!
//! `profile_step N [explicit|implicit] [grid] [fixed|vary] [dt] [serial|parallel]`: `vary`
//! changes the liquid fraction every step (as in a coupled run: the fluid-side conductances are
//! then recomputed), `dt` is the heat step \[s\] (default 1e-8, one DEM step; k·1e-8 for one heat
//! step per k DEM steps), `parallel` sets `HeatOptions::parallel` (threads: `RAYON_NUM_THREADS`).

use thermo::synthetic::hash_unit;
use thermo::synthetic::specimen::{synthetic_specimen, SpecimenSpec};
use thermo::{
    ConstantProperties, HeatOptions, HeatSolver, OwnedFluxes, Scheme, ThermalState, ValidGraph,
};

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let implicit = std::env::args().nth(2).is_some_and(|s| s == "implicit");
    // Optional third argument: grid squares per side (default: the reference specimen's 95).
    let grid: usize = std::env::args()
        .nth(3)
        .and_then(|s| s.parse().ok())
        .unwrap_or(95);
    let vary = std::env::args().nth(4).is_some_and(|s| s == "vary");
    let dt: f64 = std::env::args()
        .nth(5)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1e-8);
    let spec = SpecimenSpec::reference();
    let spec = SpecimenSpec {
        grid,
        grains_per_side: (spec.grains_per_side * grid).div_ceil(spec.grid),
        side: spec.side * grid as f64 / spec.grid as f64,
        ..spec
    };
    let sp = synthetic_specimen(&spec);
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let t = g.thickness;
    let mq = sp.fluid_area.iter().map(|a| 0.6 * 1000.0 * a * t).collect();
    let mp = sp.fluid_area.iter().map(|a| 0.4 * 170.0 * a * t).collect();
    let mut st = ThermalState::uniform(g, &ConstantProperties, mq, mp, 277.15, 343.15).unwrap();
    let mut fl = OwnedFluxes::stagnant(g, 0.6);
    for k in 0..g.n_channels() {
        fl.channel_liquid[k] = 1e-7 * (hash_unit(3 * k as u64) - 0.5);
        fl.channel_gas[k] = 2e-8 * (hash_unit(3 * k as u64 + 1) - 0.5);
    }
    let scheme = if implicit {
        Scheme::ImplicitConduction
    } else {
        Scheme::Explicit
    };
    let parallel = std::env::args().nth(6).is_some_and(|s| s == "parallel");
    let mut solver = HeatSolver::new(HeatOptions {
        scheme,
        parallel,
        ..HeatOptions::default()
    })
    .unwrap();
    let start = std::time::Instant::now();
    let mut substeps = 0;
    // Per-step wall times: on a shared machine the minimum and the lower quartile are the
    // steps that ran undisturbed.
    let mut times = Vec::with_capacity(n);
    for i in 0..n {
        let t0 = std::time::Instant::now();
        if vary {
            // A different (but physically negligible) liquid fraction every step.
            fl.liquid_fraction.fill(0.6 + 1e-6 * (i % 2) as f64);
        }
        substeps += solver
            .step(g, &ConstantProperties, &mut st, &fl.view(), dt)
            .unwrap()
            .substeps;
        times.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    let el = start.elapsed().as_secs_f64();
    times.sort_by(f64::total_cmp);
    let q = |f: f64| times[((times.len() - 1) as f64 * f) as usize];
    println!(
        "per step [µs]: min {:.1}, lower quartile {:.1}, median {:.1}",
        q(0.0),
        q(0.25),
        q(0.5)
    );
    let cells = g.n_fluid + g.n_solid();
    let us = el / n as f64 * 1e6;
    // A fingerprint of every bit of the final state and powers (to check that a faster kernel
    // gives the same bits).
    let mut bits = 0u64;
    let p = solver.powers();
    for v in [
        &st.fluid_temperature,
        &st.fluid_energy,
        &st.liquid_mass,
        &st.gas_mass,
        &st.solid_temperature,
        &st.solid_energy,
        &p.fluid_advection,
        &p.fluid_conduction,
        &p.fluid_exchange,
        &p.solid_conduction,
        &p.solid_exchange,
    ] {
        for x in v.iter() {
            bits = bits.rotate_left(5) ^ x.to_bits();
        }
    }
    println!(
        "{n} steps ({substeps} sub-steps) of {dt:e} s, {cells} cells: {us:.1} µs/step wall \
         ({:.1} ns/cell), E = {:.6e} J, state fingerprint {bits:016x}",
        us * 1e3 / cells as f64,
        st.total_energy()
    );
}
