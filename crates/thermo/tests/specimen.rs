//! The synthetic reference-size graph: consistency of advection with mass-weighted heat capacity,
//! fluid–solid exchange, property hooks, per-grain temperatures, determinism.

mod common;

use common::{T_INJ, T_ROCK};
use thermo::synthetic::hash_unit;
use thermo::synthetic::specimen::{synthetic_specimen, SpecimenSpec, SyntheticSpecimen};
use thermo::*;

fn masses(sp: &SyntheticSpecimen, liquid: f64) -> (Vec<f64>, Vec<f64>) {
    let t = sp.graph.thickness;
    (
        sp.fluid_area
            .iter()
            .map(|a| liquid * 1000.0 * a * t)
            .collect(),
        sp.fluid_area
            .iter()
            .map(|a| (1.0 - liquid) * 170.0 * a * t)
            .collect(),
    )
}

/// Divergent (not mass-conserving per VP) random fluxes, both phases, small against the masses.
fn random_fluxes(sp: &SyntheticSpecimen, scale: f64) -> OwnedFluxes {
    let mut fl = OwnedFluxes::stagnant(&sp.graph, 0.6);
    for k in 0..sp.graph.n_channels() {
        fl.channel_liquid[k] = scale * (hash_unit(3 * k as u64) - 0.5);
        fl.channel_gas[k] = 0.2 * scale * (hash_unit(3 * k as u64 + 1) - 0.5);
    }
    fl
}

#[test]
fn reference_size_counts() {
    let sp = synthetic_specimen(&SpecimenSpec::reference());
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    g.validate().unwrap();
    // The sizes the benchmark claims (docs/performance/thermo.md).
    assert!((1100..=1300).contains(&g.n_grains), "grains {}", g.n_grains);
    assert!((5000..=10_000).contains(&g.n_fluid), "VPs {}", g.n_fluid);
    assert!(
        (8000..=13_000).contains(&g.n_solid()),
        "solid cells {}",
        g.n_solid()
    );
    let s2s = g
        .channels
        .kind
        .iter()
        .filter(|k| **k == ChannelKind::S2S)
        .count();
    assert!(s2s > 300, "S2S channels {s2s}");
    eprintln!(
        "synthetic reference: {} grains, {} VPs, {} solid cells, {} channels ({} S2S), {} solid \
         faces, {} exchange faces",
        g.n_grains,
        g.n_fluid,
        g.n_solid(),
        g.n_channels(),
        s2s,
        g.solid_faces.a.len(),
        g.exchange.solid.len()
    );
    // Cells tile the box.
    let area: f64 = sp.fluid_area.iter().chain(&g.solid.area).sum();
    assert!((area / (0.03 * 0.03) - 1.0).abs() < 1e-12);
}

#[test]
fn uniform_temperature_stays_uniform_under_arbitrary_fluxes() {
    // With the mass-weighted capacity and the VP masses advanced by the same fluxes, advection of
    // a uniform field changes nothing (a volume-averaged c_p, the paper's Eq. 36, would not).
    let sp = synthetic_specimen(&SpecimenSpec::reference());
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let (mq, mp) = masses(&sp, 0.6);
    let mut st = ThermalState::uniform(g, &ConstantProperties, mq, mp, 300.0, 300.0).unwrap();
    let fl = random_fluxes(&sp, 1e-7);
    let mut solver = HeatSolver::new(HeatOptions::default()).unwrap();
    for _ in 0..20 {
        solver
            .step(g, &ConstantProperties, &mut st, &fl.view(), 1e-5)
            .unwrap();
    }
    let dev = st
        .fluid_temperature
        .iter()
        .chain(&st.solid_temperature)
        .map(|t| (t - 300.0).abs())
        .fold(0.0, f64::max);
    // Round-off of T_ref + E/C with E/C ≈ 27 K: a few 1e-14 K.
    assert!(dev < 1e-11, "max deviation {dev} K");
    let p = solver.powers();
    assert!(p
        .fluid_conduction
        .iter()
        .chain(&p.solid_exchange)
        .all(|&q| q.abs() < 1e-12));
}

#[test]
fn cold_fluid_cools_grains_through_exchange() {
    let sp = synthetic_specimen(&SpecimenSpec::reference());
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let (mq, mp) = masses(&sp, 0.6);
    let mut st = ThermalState::uniform(g, &ConstantProperties, mq, mp, T_INJ, T_ROCK).unwrap();
    let fl = OwnedFluxes::stagnant(g, 0.6);
    let mut solver = HeatSolver::new(HeatOptions::default()).unwrap();
    let rep = solver
        .step(g, &ConstantProperties, &mut st, &fl.view(), 1e-3)
        .unwrap();
    let p = solver.powers();
    // Powers [W] sum to zero in a closed system, and every VP receives heat from the grains.
    let total: f64 = p.fluid_exchange.iter().chain(&p.solid_exchange).sum();
    let scale: f64 = p.fluid_exchange.iter().map(|q| q.abs()).sum();
    assert!(total.abs() < 1e-12 * scale);
    assert!(p.fluid_exchange.iter().all(|&q| q >= 0.0));
    assert!(p.fluid_advection.iter().all(|&q| q == 0.0));
    // Grains cool, fluid warms, both stay between the two temperatures.
    let tg = grain_mean_temperature(g, &st).unwrap();
    assert_eq!(tg.len(), g.n_grains);
    // (A grain with no VP neighbour cools only later, through its contacts: hence ≤.)
    assert!(tg.iter().all(|&t| t <= T_ROCK && t > T_INJ));
    assert!(tg.iter().filter(|&&t| t < T_ROCK).count() > g.n_grains / 2);
    // (VPs with no grain neighbour only warm through other VPs, later: hence ≥.)
    assert!(st
        .fluid_temperature
        .iter()
        .all(|&t| (T_INJ..T_ROCK).contains(&t)));
    assert!(st.fluid_temperature.iter().filter(|&&t| t > T_INJ).count() > g.n_fluid / 2);
    assert!(rep.limits.diffusion.is_finite() && rep.limits.advection.is_infinite());
}

#[test]
fn temperature_dependent_properties_conserve_energy() {
    let sp = synthetic_specimen(&SpecimenSpec {
        grid: 30,
        grains_per_side: 10,
        side: 0.01,
        ..SpecimenSpec::reference()
    });
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let props = LinearProperties {
        t0: 300.0,
        k_cp_liquid: 1e-3,
        k_cp_gas: 5e-4,
        k_conductivity_liquid: 2e-3,
        k_conductivity_gas: 3e-3,
        k_solid_rho_cp: 1e-3,
        k_solid_conductivity: -1e-3,
    };
    let (mq, mp) = masses(&sp, 0.6);
    let ts = (0..g.n_solid())
        .map(|j| T_INJ + 60.0 * hash_unit(j as u64))
        .collect();
    let mut st = ThermalState::new(g, &props, mq, mp, vec![T_ROCK; g.n_fluid], ts).unwrap();
    let fl = random_fluxes(&sp, 1e-8);
    for scheme in [Scheme::Explicit, Scheme::ImplicitConduction] {
        let mut solver = HeatSolver::new(HeatOptions {
            scheme,
            ..HeatOptions::default()
        })
        .unwrap();
        for _ in 0..50 {
            solver.step(g, &props, &mut st, &fl.view(), 2e-4).unwrap();
        }
    }
    let e0 = st.ledger.initial;
    assert!(st.energy_balance_error().abs() < 1e-13 * e0);
    // The invariant E = C(T)(T − T_ref) holds after the inversion (rebuild from energies).
    let back = ThermalState::from_energies(
        g,
        &props,
        st.liquid_mass.clone(),
        st.gas_mass.clone(),
        st.fluid_energy.clone(),
        st.solid_energy.clone(),
        st.time,
        st.ledger,
    )
    .unwrap();
    let dev = back
        .fluid_temperature
        .iter()
        .zip(&st.fluid_temperature)
        .chain(back.solid_temperature.iter().zip(&st.solid_temperature))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dev < 1e-9, "T from E differs by {dev} K");
}

#[test]
fn results_are_bit_identical_across_runs_and_thread_pools() {
    // 50×50×2 = 5 000 cells: above the size from which the explicit step splits its sweeps
    // over two threads.
    let sp = synthetic_specimen(&SpecimenSpec {
        grid: 50,
        grains_per_side: 15,
        side: 0.015,
        ..SpecimenSpec::reference()
    });
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let (mq, mp) = masses(&sp, 0.6);
            let mut st =
                ThermalState::uniform(g, &ConstantProperties, mq, mp, T_INJ, T_ROCK).unwrap();
            let fl = random_fluxes(&sp, 1e-8);
            let (mut reports, mut powers) = (Vec::new(), Vec::new());
            for scheme in [Scheme::Explicit, Scheme::ImplicitConduction] {
                let mut s = HeatSolver::new(HeatOptions {
                    scheme,
                    parallel: true,
                    ..HeatOptions::default()
                })
                .unwrap();
                for _ in 0..10 {
                    reports.push(
                        s.step(g, &ConstantProperties, &mut st, &fl.view(), 1e-4)
                            .unwrap(),
                    );
                }
                powers.push(s.powers().clone());
            }
            (st, reports, powers)
        })
    };
    let a = run(1);
    let b = run(2);
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1, "step reports (limits and their cells)");
    assert_eq!(a.2, b.2, "powers");
}

/// Constant properties that do not say so: the solver takes its general path (per-VP c_p
/// arrays, property evaluation, temperature recovery by fixed point) instead of the
/// single-sub-step explicit path.
struct ConstantInDisguise;
impl PropertyHooks for ConstantInDisguise {}

#[test]
fn single_step_explicit_path_matches_the_general_path_bit_for_bit() {
    // The single-sub-step path gathers the same terms in the same order as the general path's
    // scatter kernels, so states, powers and reports agree to the last bit (compared with
    // `==`, which also makes -0.0 equal to +0.0), with injection and Dirichlet faces present.
    let sp = synthetic_specimen(&SpecimenSpec {
        grid: 50,
        grains_per_side: 15,
        side: 0.015,
        ..SpecimenSpec::reference()
    });
    let mut graph = sp.graph.clone();
    for (vp, temperature) in [(3u32, T_INJ), (3, T_INJ - 5.0), (40, T_INJ)] {
        graph.reservoirs.vp.push(vp);
        graph.reservoirs.temperature.push(temperature);
    }
    for (side, cell) in [
        (CellSide::Fluid, 7u32),
        (CellSide::Solid, 11),
        (CellSide::Solid, 11),
    ] {
        let d = &mut graph.dirichlet;
        d.side.push(side);
        d.cell.push(cell);
        d.length.push(1e-4);
        d.dist.push(5e-5);
        d.temperature.push(T_ROCK + 20.0);
    }
    let g = &ValidGraph::new(graph).unwrap();
    let (mq, mp) = masses(&sp, 0.6);
    let st0 = ThermalState::uniform(g, &ConstantProperties, mq, mp, T_INJ, T_ROCK).unwrap();
    let mut fl = random_fluxes(&sp, 1e-8);
    fl.reservoir_liquid = vec![2e-8, -1e-9, 3e-9];
    fl.reservoir_gas = vec![1e-9, 0.0, -1e-10];
    let mut fast = HeatSolver::new(HeatOptions {
        parallel: true,
        ..HeatOptions::default()
    })
    .unwrap();
    let mut general = HeatSolver::new(HeatOptions::default()).unwrap();
    let (mut a, mut b) = (st0.clone(), st0);
    for step in 0..5 {
        // α_q changes between steps: the conductances are refreshed on both paths.
        fl.liquid_fraction.fill(0.6 + 0.01 * step as f64);
        let ra = fast
            .step(g, &ConstantProperties, &mut a, &fl.view(), 1e-4)
            .unwrap();
        let rb = general
            .step(g, &ConstantInDisguise, &mut b, &fl.view(), 1e-4)
            .unwrap();
        assert_eq!(ra.substeps, 1);
        assert_eq!(ra, rb, "step {step}");
        for (name, x, y) in [
            ("fluid_energy", &a.fluid_energy, &b.fluid_energy),
            ("solid_energy", &a.solid_energy, &b.solid_energy),
            ("liquid_mass", &a.liquid_mass, &b.liquid_mass),
            ("gas_mass", &a.gas_mass, &b.gas_mass),
            (
                "fluid_temperature",
                &a.fluid_temperature,
                &b.fluid_temperature,
            ),
        ] {
            let bad = x.iter().zip(y.iter()).position(|(p, q)| p != q);
            assert!(bad.is_none(), "step {step}: {name}[{bad:?}] differs");
        }
        // The general path recovers solid temperatures by `T_ref + E/C` (its property-hook
        // fixed point), the single-step path by `T_ref + E·(1/C)`: equal to an ulp or two
        // (3e-14 K at 343 K, bound 4 ulp). Resynchronised so that the next step compares the
        // kernels again, not this rounding.
        for (x, y) in a.solid_temperature.iter().zip(&b.solid_temperature) {
            assert!(
                (x - y).abs() <= 4.0 * f64::EPSILON * x.abs(),
                "step {step}: {x} vs {y}"
            );
        }
        b.solid_temperature.clone_from(&a.solid_temperature);
        assert_eq!(a.ledger, b.ledger, "step {step}");
        assert_eq!(fast.powers(), general.powers(), "step {step}");
    }
    // A rejected step (NaN flux) leaves the state and the last step's powers as they were.
    let (st_before, powers_before) = (a.clone(), fast.powers().clone());
    let mut bad = fl.clone();
    bad.channel_liquid[17] = f64::NAN;
    let err = fast.step(g, &ConstantProperties, &mut a, &bad.view(), 1e-4);
    assert!(err
        .unwrap_err()
        .to_string()
        .contains("fluxes.channel_liquid[17]"));
    assert_eq!(a, st_before);
    assert_eq!(fast.powers(), &powers_before);
    // The energy went somewhere: the check above is not comparing two idle states.
    assert!(a.ledger.reservoir != 0.0 && a.ledger.boundary != 0.0);
    assert!(a.energy_balance_error().abs() < 1e-12 * a.total_energy().abs());
}

#[test]
fn changing_the_graph_refreshes_cached_conductances() {
    let sp = synthetic_specimen(&SpecimenSpec {
        grid: 30,
        grains_per_side: 10,
        side: 0.01,
        ..SpecimenSpec::reference()
    });
    let mut g = ValidGraph::new(sp.graph.clone()).unwrap();
    let (mq, mp) = masses(&sp, 0.6);
    let tf = (0..g.n_fluid)
        .map(|i| T_INJ + 60.0 * hash_unit(i as u64))
        .collect();
    let ts = vec![T_ROCK; g.n_solid()];
    let mut st = ThermalState::new(&g, &ConstantProperties, mq, mp, tf, ts).unwrap();
    let fl = OwnedFluxes::stagnant(&g, 0.6);
    let mut solver = HeatSolver::new(HeatOptions::default()).unwrap();
    solver
        .step(&g, &ConstantProperties, &mut st, &fl.view(), 1e-4)
        .unwrap();
    assert!(solver
        .powers()
        .fluid_conduction
        .iter()
        .any(|q| q.abs() > 0.0));
    // Closing every channel (width 0) must switch VP–VP conduction off at the next step, even
    // though the solver cached coefficients for the previous graph version.
    g.set_channel_widths(&vec![0.0; g.n_channels()]).unwrap();
    solver
        .step(&g, &ConstantProperties, &mut st, &fl.view(), 1e-4)
        .unwrap();
    assert!(solver.powers().fluid_conduction.iter().all(|&q| q == 0.0));
    // Bad widths are refused and leave the graph as it was.
    let err = g
        .set_channel_widths(&vec![-1.0; g.n_channels()])
        .unwrap_err();
    assert!(err.to_string().contains("channels.width[0]"), "{err}");
    let err = g.update(|g| g.solid.area[3] = f64::NAN).unwrap_err();
    assert!(err.to_string().contains("solid.area[3]"), "{err}");
    assert!(g.solid.area[3].is_finite());
}

#[test]
fn changing_liquid_fraction_refreshes_cached_conductances() {
    // The solver keeps the fluid-side conductances (λ_eff of Eq. 34) while the graph and the
    // liquid fractions are unchanged. A reused solver must give exactly (bit for bit) what a fresh
    // solver gives, whether α_q stayed the same or changed, and a changed α_q must change the
    // result (otherwise this test could not see a stale cache).
    let sp = synthetic_specimen(&SpecimenSpec {
        grid: 30,
        grains_per_side: 10,
        side: 0.01,
        ..SpecimenSpec::reference()
    });
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let (mq, mp) = masses(&sp, 0.6);
    let tf = (0..g.n_fluid)
        .map(|i| T_INJ + 60.0 * hash_unit(i as u64))
        .collect();
    let ts = vec![T_ROCK; g.n_solid()];
    let st0 = ThermalState::new(g, &ConstantProperties, mq, mp, tf, ts).unwrap();
    let mut fl = random_fluxes(&sp, 1e-8);
    let dt = 1e-4;
    for scheme in [Scheme::Explicit, Scheme::ImplicitConduction] {
        let opts = HeatOptions {
            scheme,
            ..HeatOptions::default()
        };
        let mut reused = HeatSolver::new(opts).unwrap();
        let mut st = st0.clone();
        fl.liquid_fraction.fill(0.6);
        reused
            .step(g, &ConstantProperties, &mut st, &fl.view(), dt)
            .unwrap();
        let st1 = st.clone();
        for alpha in [0.6, 0.2, 0.2, 0.9] {
            fl.liquid_fraction.fill(alpha);
            let before = st.clone();
            let rep = reused
                .step(g, &ConstantProperties, &mut st, &fl.view(), dt)
                .unwrap();
            let mut fresh_state = before.clone();
            let mut fresh = HeatSolver::new(opts).unwrap();
            let rep_fresh = fresh
                .step(g, &ConstantProperties, &mut fresh_state, &fl.view(), dt)
                .unwrap();
            assert_eq!(st, fresh_state, "{scheme:?}, α_q = {alpha}");
            assert_eq!(rep, rep_fresh, "{scheme:?}, α_q = {alpha}");
            assert_eq!(reused.powers(), fresh.powers(), "{scheme:?}, α_q = {alpha}");
        }
        // λ_eff matters: from the same state, α_q = 0.2 and 0.6 give different temperatures.
        let mut a = st1.clone();
        let mut b = st1.clone();
        fl.liquid_fraction.fill(0.2);
        HeatSolver::new(opts)
            .unwrap()
            .step(g, &ConstantProperties, &mut a, &fl.view(), dt)
            .unwrap();
        fl.liquid_fraction.fill(0.6);
        HeatSolver::new(opts)
            .unwrap()
            .step(g, &ConstantProperties, &mut b, &fl.view(), dt)
            .unwrap();
        assert_ne!(a.fluid_temperature, b.fluid_temperature);
    }
}

#[test]
fn heat_every_k_dem_steps_with_averaged_fluxes_matches_k_single_steps() {
    // The coupling may take one heat step per k mechanical steps with the fluxes averaged over
    // them (FluxAverager). Compared with k heat steps of the DEM step each: masses agree to
    // round-off (they are linear in the fluxes), both runs conserve energy to round-off, and the
    // temperatures differ only by the first-order time error of the longer step.
    let sp = synthetic_specimen(&SpecimenSpec {
        grid: 30,
        grains_per_side: 10,
        side: 0.01,
        ..SpecimenSpec::reference()
    });
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let (mq, mp) = masses(&sp, 0.6);
    let tf = (0..g.n_fluid)
        .map(|i| T_INJ + 60.0 * hash_unit(i as u64))
        .collect();
    let ts = vec![T_ROCK; g.n_solid()];
    let st0 = ThermalState::new(g, &ConstantProperties, mq, mp, tf, ts).unwrap();
    let base = random_fluxes(&sp, 1e-8);
    let mut solver = HeatSolver::new(HeatOptions::default()).unwrap();
    let lim = solver
        .limits(g, &ConstantProperties, &st0, &base.view(), 1e-6)
        .unwrap()
        .combined;
    let k = 50;
    let interval = 0.05 * lim;
    let dt = interval / k as f64;
    // Fluxes and liquid fraction varying from one DEM step to the next (±50 %).
    let field = |i: usize| {
        let s = 1.0 + 0.5 * (0.7 * i as f64).sin();
        let mut f = base.clone();
        f.channel_liquid.iter_mut().for_each(|x| *x *= s);
        f.channel_gas.iter_mut().for_each(|x| *x *= 2.0 - s);
        f.liquid_fraction.fill(0.5 + 0.1 * s);
        f
    };
    let mut small = st0.clone();
    let mut avg = FluxAverager::new(g);
    for i in 0..k {
        let f = field(i);
        solver
            .step(g, &ConstantProperties, &mut small, &f.view(), dt)
            .unwrap();
        avg.add(g, &f.view(), dt).unwrap();
    }
    let mut fl = OwnedFluxes::default();
    avg.average_into(&mut fl).unwrap();
    // Σ of k equal steps: a few ulps of the interval.
    assert!((avg.time() / interval - 1.0).abs() < 1e-13);
    let mut big = st0.clone();
    let rep = HeatSolver::new(HeatOptions::default())
        .unwrap()
        .step(g, &ConstantProperties, &mut big, &fl.view(), avg.time())
        .unwrap();
    assert_eq!(rep.substeps, 1, "one heat step, not sub-cycled");
    // Masses: m + Σ ṁ_i dt vs m + k·dt·avg(ṁ), the same sum in another order (relative 1e-12:
    // k = 50 additions of terms ≲ 1 % of the mass, each rounded to 1e-16).
    for (a, b) in [
        (&big.liquid_mass, &small.liquid_mass),
        (&big.gas_mass, &small.gas_mass),
    ] {
        for (x, y) in a.iter().zip(b.iter()) {
            assert!((x - y).abs() <= 1e-12 * y.abs(), "{x} vs {y}");
        }
    }
    // Closed system (no reservoir flux, adiabatic walls): both conserve energy to round-off.
    for st in [&big, &small] {
        let rel = st.energy_balance_error().abs() / st.total_energy().abs();
        assert!(rel < 1e-12, "energy balance {rel:e}");
    }
    // Temperatures: explicit Euler's global error over the interval with step h is ≈ (h/2)·|T''|
    // per unit time, and |T''| ≲ |T'|/τ with τ ≥ the combined limit, so the long step differs
    // from the k short ones by ≈ (interval / 2·lim) × the temperature change; bound with a
    // factor 4 margin (the flux variation inside the interval adds an error of the same order).
    let max_abs = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let change = max_abs(&small.fluid_temperature, &st0.fluid_temperature)
        .max(max_abs(&small.solid_temperature, &st0.solid_temperature));
    let diff = max_abs(&big.fluid_temperature, &small.fluid_temperature)
        .max(max_abs(&big.solid_temperature, &small.solid_temperature));
    assert!(
        change > 1e-3,
        "the interval must change temperatures: {change} K"
    );
    let bound = 2.0 * (interval / lim) * change;
    assert!(
        diff <= bound,
        "difference {diff} K > bound {bound} K (change {change} K)"
    );
    eprintln!(
        "k = {k}: change {change:.3e} K, long-step difference {diff:.3e} K, bound {bound:.3e} K"
    );
}

#[test]
fn rejected_steps_leave_state_and_powers_with_one_task_or_two() {
    // The single-step path writes the solid side's powers after its checks with one task and
    // into a second buffer with two: either way a step rejected by a check (a NaN flux, a VP
    // drained below zero) leaves the state and the last step's powers exactly as they were.
    let sp = synthetic_specimen(&SpecimenSpec {
        grid: 50,
        grains_per_side: 15,
        side: 0.015,
        ..SpecimenSpec::reference()
    });
    let g = &ValidGraph::new(sp.graph.clone()).unwrap();
    let (mq, mp) = masses(&sp, 0.6);
    let st0 = ThermalState::uniform(g, &ConstantProperties, mq, mp, T_INJ, T_ROCK).unwrap();
    let fl = random_fluxes(&sp, 1e-8);
    for parallel in [false, true] {
        let mut solver = HeatSolver::new(HeatOptions {
            parallel,
            ..HeatOptions::default()
        })
        .unwrap();
        let mut st = st0.clone();
        solver
            .step(g, &ConstantProperties, &mut st, &fl.view(), 1e-4)
            .unwrap();
        let (st_before, powers_before) = (st.clone(), solver.powers().clone());
        // Not idle: the exchange powers that a clobbered buffer would change are non-zero.
        assert!(powers_before.solid_exchange.iter().any(|&q| q != 0.0));
        let mut nan = fl.clone();
        nan.channel_gas[5] = f64::NAN;
        let err = solver.step(g, &ConstantProperties, &mut st, &nan.view(), 1e-4);
        assert!(err
            .unwrap_err()
            .to_string()
            .contains("fluxes.channel_gas[5]"));
        // 1 kg/s out of the first VP of channel 0 drains it within the step.
        let mut drain = fl.clone();
        drain.channel_liquid[0] = 1.0;
        let err = solver.step(g, &ConstantProperties, &mut st, &drain.view(), 1e-4);
        assert!(
            matches!(err, Err(ThermoError::NegativeMass { .. })),
            "{err:?}"
        );
        assert_eq!(st, st_before, "parallel {parallel}");
        assert_eq!(solver.powers(), &powers_before, "parallel {parallel}");
        // And the solver goes on as if the rejected steps had not been asked for.
        let mut fresh = HeatSolver::new(HeatOptions::default()).unwrap();
        let mut st_ref = st0.clone();
        for _ in 0..2 {
            fresh
                .step(g, &ConstantProperties, &mut st_ref, &fl.view(), 1e-4)
                .unwrap();
        }
        solver
            .step(g, &ConstantProperties, &mut st, &fl.view(), 1e-4)
            .unwrap();
        assert_eq!(st, st_ref, "parallel {parallel}");
        assert_eq!(solver.powers(), fresh.powers(), "parallel {parallel}");
    }
}
