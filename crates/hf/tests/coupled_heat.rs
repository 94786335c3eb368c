//! The heat stage in the coupled run (spec §4–5): energy balance through remeshes, the cold
//! front from the slot, a uniform temperature preserved, thermal expansion, stage composition.

use std::path::Path;

use hf::coupled::CoupledStage;
use hf::{Scene, Simulation, Stop};

/// The 10 × 10 mm injection scene of `tests/coupled.rs` (124 grains, confined to 20 MPa, 90 MPa
/// into 15 MPa water, DEM step 1e-8 s, explicit flow), with `extra` appended.
fn scene(extra: &str) -> Scene {
    let text = format!(
        r#"
[specimen]
width = 0.010
height = 0.010
seed = 1

[walls]
p1 = 20e6
p2 = 20e6

[time]
flow_scheme = "explicit"

[run]
dt = 1e-8

# Remesh every 0.2 % of d_min of motion (default 5 %): the coupled run is stable, so grains move
# little; this makes the runs cross remeshes.
[network]
remesh_motion = 0.002

[initial]
pore_pressure = 15e6
rock_temperature = 343.15
{extra}
"#
    );
    Scene::from_toml(&text, "coupled_heat.toml", Path::new(".")).unwrap()
}

const ROCK: f64 = 343.15;
const INJECTED: f64 = 277.15;

/// Injection of 277.15 K water into rock (and pore water) at 343.15 K.
fn cold(physics: &str) -> Scene {
    scene(&format!(
        "[injection]\npressure = 90e6\ntemperature = {INJECTED}\nslot_width = 5e-4\n\
         [physics]\nheat = true\n{physics}"
    ))
}

/// Runs confinement, then `coupled` more steps of the coupled stage.
fn run(s: &Scene, coupled: u64) -> Simulation {
    let mut sim = Simulation::from_scene(s).unwrap();
    while sim.coupled().is_none() {
        sim.run_until(Stop::Steps(500)).unwrap();
    }
    sim.run_until(Stop::Steps(coupled)).unwrap();
    sim
}

/// Distance of every VP centroid from the slot centre (bottom wall, mid-width), m.
fn slot_distance(sim: &Simulation) -> Vec<f64> {
    let c = sim.coupled().unwrap();
    let m = c.mesh();
    let w = sim.world().wall_box().unwrap();
    let (xc, y0) = (0.5 * (w[0] + w[2]), w[1]);
    (0..m.n_vp())
        .map(|i| {
            let p = m.vp_centroid(i);
            ((p[0] - xc).powi(2) + (p[1] - y0).powi(2)).sqrt()
        })
        .collect()
}

#[test]
fn energy_is_conserved_and_the_cold_front_enters_from_the_slot() {
    // ~9 000 coupled steps (90 µs of injection): several hundred remeshes.
    let sim = run(&cold(""), 9_000);
    let c = sim.coupled().unwrap();
    assert!(c.stages().contains(&CoupledStage::Heat));
    assert!(c.remeshes() > 10, "remeshes: {}", c.remeshes());
    // The overfill equalisation changed transferred masses, so the energy-follows-masses path
    // of the remesh is exercised too.
    assert!(c.equalised_regions() > 0);
    let h = c.heat().expect("physics.heat builds the heat stage");
    let (steps, _) = h.steps();
    assert!(
        steps >= 800,
        "one heat step per 10 mechanical steps: {steps}"
    );
    let eb = h.energy_balance();
    // Every heat step, mass re-synchronisation and remesh transfer conserves energy up to
    // round-off (~1e-16 relative per operation, ~1e4 operations); issue 6 asks for 1e-8.
    assert!(eb.rel_error <= 1e-8, "{eb:?}");
    // Injection happened and carried enthalpy across the slot (net outflow is possible: pockets
    // beside the slot are squeezed above the slot pressure, docs/coupling.md).
    assert!(eb.injected_enthalpy_j != 0.0);
    // The temperature feedback recomputes pressures from unchanged masses: mass is still
    // conserved to round-off (the isothermal bound of tests/coupled.rs).
    let m = c.mass_balance();
    assert!(m.rel_error <= 1e-10, "{m:?}");
    assert!(m.injected_kg > 0.0);
    // The flow state carries the heat stage's VP temperatures (bit for bit).
    let st = h.state();
    assert_eq!(c.flow_state().temperature, st.fluid_temperature);

    // No source terms: every temperature stays within [injected, rock] (maximum principle of
    // the monotone scheme; round-off of E/C ~1e-13 K).
    let all = st.fluid_temperature.iter().chain(&st.solid_temperature);
    for &t in all {
        assert!(
            (INJECTED - 1e-9..=ROCK + 1e-9).contains(&t),
            "temperature {t} outside [{INJECTED}, {ROCK}]"
        );
    }
    let d = slot_distance(&sim);
    let near_min = (0..d.len())
        .filter(|&i| d[i] < 0.5e-3)
        .map(|i| st.fluid_temperature[i])
        .fold(f64::INFINITY, f64::min);
    // The slot VPs receive 277 K water: measured ~288 K after 90 µs; 10 K below the rock is a
    // front, not round-off.
    assert!(
        near_min < ROCK - 10.0,
        "coldest VP near the slot: {near_min} K"
    );
    // Far from the slot nothing can have arrived: in 90 µs heat diffuses sqrt(D·t) ≈ 11 µm in
    // the rock (D = 3.5/(2600·960) m²/s) and 4 µm in water, and the injected ~4e-12 m³ fill a
    // half-disc of ~30 µm radius over t = 2.6 mm. 2 mm away only round-off and the implicit
    // conduction solve's spreading (CG tolerance 1e-9 K per step) can act; measured 6e-14 K.
    let far_dev = (0..d.len())
        .filter(|&i| d[i] > 2e-3)
        .map(|i| (st.fluid_temperature[i] - ROCK).abs())
        .fold(0.0, f64::max);
    assert!(far_dev <= 1e-9, "far VPs moved by {far_dev} K");
    // The grains at the slot cool through the fluid–solid exchange.
    let grains = h.fields().unwrap().grain_temperature;
    let coldest = grains.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(coldest < ROCK - 1e-3, "coldest grain {coldest} K");
    eprintln!(
        "remeshes {} (equalised regions {}) heat steps {steps}: {eb:?}; mass {:e}; near-slot min {near_min} K, \
         far max deviation {far_dev:e} K, coldest grain {coldest} K",
        c.remeshes(),
        c.equalised_regions(),
        m.rel_error
    );
}

#[test]
fn implicit_heat_scheme_takes_one_substep_per_heat_step_and_agrees() {
    // `physics.heat_scheme = "implicit"` (the default; backward-Euler advection too): no
    // sub-steps however little fluid a sliver VP holds, energy conserved through remeshes as
    // with implicit conduction, the maximum principle kept, and the temperatures close to
    // implicit conduction's (both first order in the same step).
    let n = 2_000;
    let imp = run(&cold(""), n);
    let def = run(&cold("heat_scheme = \"implicit_conduction\"\n"), n);
    let (ci, cd) = (imp.coupled().unwrap(), def.coupled().unwrap());
    let (hi, hd) = (ci.heat().unwrap(), cd.heat().unwrap());
    let (steps, substeps) = hi.steps();
    assert!(steps > 0);
    assert_eq!(steps, substeps, "one sub-step per heat step");
    let (_, d_sub) = hd.steps();
    let eb = hi.energy_balance();
    assert!(eb.rel_error <= 1e-8, "{eb:?}");
    assert!(ci.remeshes() > 0);
    let st = hi.state();
    for &t in st.fluid_temperature.iter().chain(&st.solid_temperature) {
        assert!((INJECTED - 1e-9..=ROCK + 1e-9).contains(&t), "T = {t}");
    }
    // The coldest VP (at the slot) and the grains, against the default scheme.
    let coldest = |t: &[f64]| t.iter().copied().fold(f64::INFINITY, f64::min);
    let (ti, td) = (
        coldest(&st.fluid_temperature),
        coldest(&hd.state().fluid_temperature),
    );
    let gi = hi.fields().unwrap().grain_temperature;
    let gd = hd.fields().unwrap().grain_temperature;
    let d = gi
        .iter()
        .zip(&gd)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let cooled = gd.iter().map(|t| ROCK - t).fold(0.0, f64::max);
    eprintln!(
        "implicit vs implicit_conduction after {n} steps: coldest VP {ti} vs {td} K, max grain \
         |ΔT| {d:e} K of {cooled:e} K cooling; heat sub-steps {substeps} vs {d_sub}"
    );
    // A front has entered (10 K below the rock), and the two schemes put it within 10 % of
    // the cooling of each other; the grains, fed through the exchange, within 10 % too
    // (measured: coldest VP 309.03 vs 309.00 K, grains 1.2e-6 K apart of 4.3e-4 K cooling).
    assert!(td < ROCK - 10.0 && ti < ROCK - 10.0, "{ti} {td}");
    assert!(
        (ti - td).abs() < 0.1 * (ROCK - td),
        "coldest VP {ti} vs {td} K"
    );
    assert!(cooled > 1e-4);
    assert!(d < 0.1 * cooled, "max grain difference {d} K of {cooled} K");
}

#[test]
fn sliver_clusters_advect_every_step_and_conduct_at_the_heat_cadence() {
    // With sliver clusters the coupling mixes pores on nearly every step, and first brings the
    // heat stage's masses up to the flow's (`HeatStage::flush`). Under the implicit scheme that
    // is an advection-only step; conduction keeps the `heat_every` cadence (it ran on every
    // mixing step before: ~a sixth of the reference run). Against `heat_every = 1` (a whole
    // heat step per mechanical step, which is what every mixing step cost before): energy
    // exact, the maximum principle, and the front and the grains cooled alike. The split's
    // error is larger here than the cadence's without clusters (measured after 2 000 steps:
    // coldest VP 314.0 vs 306.3 K, grains 1.3e-4 K apart of 4.8e-4 K cooling; without
    // clusters 309.0 vs 305.9 K and 6.2e-5 K), so the bounds catch a lost or doubled
    // conduction interval (grains cooled 10× less or twice as much), not the split's size.
    let n = 2_000;
    let clustered = |every: u32| {
        let mut s = cold(&format!("heat_every = {every}\n"));
        s.network.sliver_clusters = true;
        s
    };
    let (a, b) = (run(&clustered(10), n), run(&clustered(1), n));
    let (ca, cb) = (a.coupled().unwrap(), b.coupled().unwrap());
    let (ha, hb) = (ca.heat().unwrap(), cb.heat().unwrap());
    let ((sa, _), (sb, _)) = (ha.steps(), hb.steps());
    eprintln!(
        "heat_every 10: {sa} heat steps, {} advections, {} remeshes; heat_every 1: {sb} heat \
         steps, {} advections",
        ha.advections(),
        ca.remeshes(),
        hb.advections()
    );
    // With a heat step after every coupled step there is nothing left to flush: `sb` counts
    // the coupled steps (the run's last 2 000 and the injection steps before).
    assert_eq!(hb.advections(), 0);
    assert!(sb >= n, "{sb}");
    assert!(
        ha.advections() > sb / 2,
        "the clusters mixed: {}",
        ha.advections()
    );
    // One conduction per 10 steps, plus one before each remesh's transfer.
    assert!(sa <= sb / 10 + ca.remeshes() + 2, "{sa} heat steps");
    for (h, c) in [(ha, ca), (hb, cb)] {
        let eb = h.energy_balance();
        assert!(eb.rel_error <= 1e-8, "{eb:?}");
        assert!(
            c.mass_balance().rel_error <= 1e-10,
            "{:?}",
            c.mass_balance()
        );
        let st = h.state();
        for &t in st.fluid_temperature.iter().chain(&st.solid_temperature) {
            assert!((INJECTED - 1e-9..=ROCK + 1e-9).contains(&t), "T = {t}");
        }
        // The flush leaves the flow's temperatures to the mix that follows it: after a step
        // the flow state's VP temperatures are the heat stage's, bit for bit.
        let tf = &c.flow_state().temperature;
        assert_eq!(tf.len(), st.fluid_temperature.len());
        let off = tf
            .iter()
            .zip(&st.fluid_temperature)
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count();
        assert_eq!(off, 0, "VPs whose flow temperature is not the heat stage's");
    }
    let coldest = |t: &[f64]| t.iter().copied().fold(f64::INFINITY, f64::min);
    let (ta, tb) = (
        coldest(&ha.state().fluid_temperature),
        coldest(&hb.state().fluid_temperature),
    );
    let (ga, gb) = (
        ha.fields().unwrap().grain_temperature,
        hb.fields().unwrap().grain_temperature,
    );
    let cooled = gb.iter().map(|t| ROCK - t).fold(0.0, f64::max);
    let d = if ga.len() == gb.len() {
        ga.iter()
            .zip(&gb)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    } else {
        f64::NAN
    };
    eprintln!("coldest VP {ta} vs {tb} K; max grain |ΔT| {d:e} K of {cooled:e} K cooling");
    assert!(tb < ROCK - 10.0 && ta < ROCK - 10.0, "{ta} {tb}");
    assert!(
        (ta - tb).abs() < 0.35 * (ROCK - tb),
        "coldest VP {ta} vs {tb} K"
    );
    assert!(cooled > 1e-4);
    assert!(d < 0.5 * cooled, "max grain difference {d} K of {cooled} K");
}

#[test]
fn uniform_temperature_stays_uniform_and_radii_stay_put() {
    // Fluid, rock and injected water all at 343.15 K, with thermal expansion.
    let s = scene(&format!(
        "[injection]\npressure = 90e6\ntemperature = {ROCK}\nslot_width = 5e-4\n\
         [physics]\nheat = true\nthermal_expansion = true\n"
    ));
    let sim = run(&s, 5_000);
    let c = sim.coupled().unwrap();
    assert_eq!(
        c.stages(),
        &[
            CoupledStage::Mechanics,
            CoupledStage::ThermalExpansion,
            CoupledStage::MeshMotion,
            CoupledStage::Apertures,
            CoupledStage::FlowSinglePhase,
            CoupledStage::Heat,
            CoupledStage::Diagnostics
        ]
    );
    assert!(c.remeshes() > 0, "crosses a remesh");
    let h = c.heat().unwrap();
    let st = h.state();
    let dev = |v: &[f64]| v.iter().map(|t| (t - ROCK).abs()).fold(0.0, f64::max);
    // Upwind advection with the flow's own fluxes is a convex combination of equal temperatures,
    // conduction between equal temperatures is zero, and the transfer averages equal
    // temperatures: round-off only (E/C at ~1e-16 relative of a 70 K θ ≈ 1e-14 K per
    // operation); 1e-9 K would catch any real source.
    let (df, ds) = (dev(&st.fluid_temperature), dev(&st.solid_temperature));
    assert!(df <= 1e-9 && ds <= 1e-9, "fluid {df} K, solid {ds} K off");
    eprintln!(
        "uniform: {} remeshes, deviation fluid {df:e} K, solid {ds:e} K",
        c.remeshes()
    );
    assert!(h.energy_balance().rel_error <= 1e-8);
    // Radii follow R0·(1 + α·(T − T0)) with T − T0 at round-off: 1e-12 relative.
    let x = h.expansion().expect("thermal expansion on");
    let r = sim.world().particles().radius();
    for (g, (&r, &r0)) in r.iter().zip(&x.r0).enumerate() {
        assert!((r / r0 - 1.0).abs() <= 1e-12, "grain {g}: R {r} vs R0 {r0}");
    }
}

#[test]
fn thermal_expansion_shrinks_the_cooled_grains() {
    let started = std::time::Instant::now();
    let sim = run(&cold("thermal_expansion = true\n"), 4_000);
    let elapsed = started.elapsed().as_secs_f64();
    let c = sim.coupled().unwrap();
    let h = c.heat().unwrap();
    let x = h.expansion().unwrap();
    assert_eq!(x.alpha, 8.3e-6, "Table 1's α_exp is the default");
    let t = h.fields().unwrap().grain_temperature;
    let r = sim.world().particles().radius();
    let mut shrunk = 0;
    for g in 0..r.len() {
        let expected = x.r0[g] * (1.0 + x.alpha * (t[g] - x.t0[g]));
        // Radii are set at the last heat step; up to 9 mechanical steps and a remesh later the
        // grain temperature has moved by far less than 1 % of its change (≤ 66 K): tolerance
        // 1 % of the expansion plus round-off.
        let tol = 0.01 * x.r0[g] * x.alpha * (t[g] - x.t0[g]).abs() + 1e-15 * x.r0[g];
        assert!(
            (r[g] - expected).abs() <= tol,
            "grain {g}: R {} expected {expected}",
            r[g]
        );
        if r[g] < x.r0[g] {
            shrunk += 1;
        }
    }
    assert!(shrunk > 0, "some grain cooled and shrank");
    assert!(h.energy_balance().rel_error <= 1e-8);

    // Output: the frame carries the temperatures and powers, the row and the summary the
    // energy balance (the same numbers as the stage's).
    let f = hf::run_output::frame_of(&sim).unwrap();
    let field = |g: &str, k: &str| -> Vec<f64> {
        let a = f.group(g).unwrap().get(k);
        a.unwrap_or_else(|| panic!("{g}/{k} missing"))
            .values::<f64>()
            .unwrap()
            .to_vec()
    };
    assert_eq!(field("grains", "T"), t);
    assert_eq!(field("vps", "T"), h.state().fluid_temperature);
    assert_eq!(field("solid_cells", "T"), h.state().solid_temperature);
    let adv = field("vps", "advection_power");
    let dif = field("vps", "diffusion_power");
    assert_eq!(adv.len(), c.mesh().n_vp());
    assert_eq!(dif.len(), c.mesh().n_vp());
    // Stage timing: every stage of this scene ran and was charged some time, and the stages
    // together took no longer than the whole run (which also prepared the specimen); a lap
    // charged twice, or to the wrong stage, breaks one of these.
    let times = c.stage_times();
    for (name, t) in [
        ("mechanics", times.mechanics),
        ("mesh_motion", times.mesh_motion),
        ("apertures", times.apertures),
        ("flow", times.flow),
        ("heat", times.heat),
        ("diagnostics", times.diagnostics),
    ] {
        assert!(t > 0.0 && t.is_finite(), "{name}: {t} s");
    }
    assert_eq!(
        times.remesh > 0.0,
        c.remeshes() > 0,
        "remesh time {} s",
        times.remesh
    );
    assert!(
        times.total() <= elapsed,
        "{} s > {elapsed} s",
        times.total()
    );
    assert_eq!(sim.summary().stage_wall_time_s, Some(times));
    let d = hf::run_output::diagnostics_of(&sim).unwrap();
    let rel = h.energy_balance_rel_error();
    assert_eq!(d.get("energy_balance_rel_error"), Some(rel));
    assert!(d.get("t_min_k").unwrap() < ROCK && d.get("t_max_k").unwrap() <= ROCK + 1e-9);
    assert_eq!(sim.summary().energy_balance_rel_error, Some(rel));
    assert_eq!(sim.summary().energy, Some(h.energy_balance()));

    // Checkpoints can hold the stage: a serde round trip (serde_json with `float_roundtrip`,
    // exact for every f64) reproduces it bit for bit, graph re-validated.
    let json = serde_json::to_string(h).unwrap();
    let back: hf::coupled_heat::HeatStage = serde_json::from_str(&json).unwrap();
    let again = serde_json::to_string(&back).unwrap();
    assert!(again == json, "the serde round trip changed the heat stage");
    assert_eq!(back.state(), h.state());
    assert_eq!(back.energy_balance(), h.energy_balance());
}

#[test]
fn isothermal_scene_builds_no_heat_stage() {
    let s = scene("[injection]\npressure = 90e6\ntemperature = 277.15\nslot_width = 5e-4\n");
    let sim = run(&s, 10);
    let c = sim.coupled().unwrap();
    assert!(c.heat().is_none());
    assert!(!c.stages().contains(&CoupledStage::Heat));
    assert_eq!(sim.summary().energy_balance_rel_error, None);
}

#[test]
fn bad_heat_settings_name_the_field() {
    let base = "[specimen]\nwidth = 0.01\nheight = 0.01\n[walls]\np1 = 1e6\np2 = 1e6\n\
                [injection]\n[physics]\nheat = true\n";
    for (extra, field) in [
        ("heat_every = 0\n", "physics.heat_every"),
        (
            "expansion_coefficient = 8.3\n",
            "physics.expansion_coefficient",
        ),
        (
            "expansion_coefficient = -1e-6\n",
            "physics.expansion_coefficient",
        ),
        ("t_ref = -273.15\n", "physics.t_ref"),
        ("heat_scheme = \"crank\"\n", "physics.heat_scheme"),
    ] {
        let e = Scene::from_toml(&format!("{base}{extra}"), "bad.toml", Path::new("."))
            .expect_err(extra)
            .to_string();
        assert!(e.contains(field), "{extra}: {e}");
    }
}

#[test]
fn heat_runs_are_bit_identical() {
    // The heat stage is serial with sums in a fixed order (and the DEM's parallel loops
    // reduce in a fixed order): the same scene on a 1-thread and a 2-thread pool agrees to the
    // last bit (temperatures, energies, and the pressures the feedback changed).
    let s = cold("");
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let a = pool(1).install(|| run(&s, 2_000));
    let b = pool(2).install(|| run(&s, 2_000));
    let (ca, cb) = (a.coupled().unwrap(), b.coupled().unwrap());
    assert_eq!(a.steps(), b.steps());
    assert_eq!(ca.heat().unwrap().state(), cb.heat().unwrap().state());
    assert_eq!(ca.flow_state().pressure, cb.flow_state().pressure);
}
