//! Bad input gives an error naming the field and the value, never a panic or a NaN.

mod common;

use common::bar;
use thermo::synthetic::chain::channel_chain;
use thermo::*;

fn chain() -> (ThermalGraph, ThermalState, OwnedFluxes) {
    let g = channel_chain(
        5,
        1e-4,
        1e-4,
        2.6e-3,
        273.15,
        277.15,
        FluidMaterial::table1(),
    );
    let st = ThermalState::uniform(
        &g,
        &ConstantProperties,
        vec![1e-8; 5],
        vec![1e-9; 5],
        300.0,
        300.0,
    )
    .unwrap();
    let fl = OwnedFluxes::stagnant(&g, 1.0);
    (g, st, fl)
}

fn step_err(g: &ThermalGraph, st: &mut ThermalState, fl: &OwnedFluxes, dt: f64) -> String {
    let g = &ValidGraph::new(g.clone()).unwrap();
    let mut s = HeatSolver::new(HeatOptions::default()).unwrap();
    s.step(g, &ConstantProperties, st, &fl.view(), dt)
        .unwrap_err()
        .to_string()
}

#[test]
fn graph_errors_name_field_and_value() {
    let (g, _, _) = chain();
    let mut bad = g.clone();
    bad.channels.b[2] = 9;
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("channels.b[2]") && e.contains("9"), "{e}");

    let mut bad = g.clone();
    bad.channels.length[1] = -1e-4;
    let e = bad.validate().unwrap_err().to_string();
    assert!(
        e.contains("channels.length[1]") && e.contains("-0.0001"),
        "{e}"
    );

    let mut bad = g.clone();
    bad.channels.width.pop();
    let e = bad.validate().unwrap_err().to_string();
    assert!(
        e.contains("channels.width") && e.contains("length 3"),
        "{e}"
    );

    let mut bad = g.clone();
    bad.thickness = 0.0;
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("thickness"));

    let mut bad = g.clone();
    bad.channels.b[0] = 0;
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("joins VP 0 to itself"));

    let mut bad = g.clone();
    bad.reservoirs.temperature[0] = f64::NAN;
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("reservoirs.temperature[0]"));

    let mut bad = g;
    bad.fluid_material.cp_gas = -1.0;
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("fluid_material.cp_gas"));
}

#[test]
fn solid_topology_errors() {
    let b = bar(3, 2);
    let mut g = b.graph.clone();
    let k = g
        .solid_faces
        .kind
        .iter()
        .position(|k| *k == SolidFaceKind::Contact)
        .unwrap();
    g.solid_faces.kind[k] = SolidFaceKind::Internal;
    let e = g.validate().unwrap_err().to_string();
    assert!(e.contains("internal face between grains 0 and 1"), "{e}");

    let mut g = b.graph.clone();
    g.solid_faces.kind[0] = SolidFaceKind::Contact;
    assert!(g
        .validate()
        .unwrap_err()
        .to_string()
        .contains("contact face inside grain 0"));

    let mut g = b.graph.clone();
    g.n_grains = 4;
    let e = g.validate().unwrap_err().to_string();
    assert!(e.contains("grain 3 owns no solid cell"), "{e}");

    let mut g = b.graph.clone();
    g.solid.conductivity[4] = 0.0;
    assert!(g
        .validate()
        .unwrap_err()
        .to_string()
        .contains("solid.conductivity[4]"));

    let mut g = b.graph;
    g.dirichlet.cell[0] = 1000;
    assert!(g
        .validate()
        .unwrap_err()
        .to_string()
        .contains("dirichlet.cell[0]"));
}

#[test]
fn step_input_errors() {
    let (g, mut st, fl) = chain();
    assert!(step_err(&g, &mut st, &fl, 0.0).contains("dt = 0"));
    assert!(step_err(&g, &mut st, &fl, f64::NAN).contains("time step"));

    // The constant-property explicit step checks channel fluxes inside its first sweep (a NaN or
    // infinite flux makes its VPs' mass rates non-finite): same message, state untouched.
    let before = st.clone();
    for bad_value in [f64::INFINITY, f64::NAN, f64::NEG_INFINITY] {
        let mut bad = fl.clone();
        bad.channel_gas[3] = bad_value;
        assert!(step_err(&g, &mut st, &bad, 1e-6).contains("fluxes.channel_gas[3]"));
        let mut bad = fl.clone();
        bad.channel_liquid[1] = bad_value;
        assert!(step_err(&g, &mut st, &bad, 1e-6).contains("fluxes.channel_liquid[1]"));
        assert_eq!(st, before, "a rejected step must not touch the state");
    }
    // Finite fluxes whose sum at a VP overflows are rejected too.
    let mut bad = fl.clone();
    bad.channel_liquid[1] = f64::MAX;
    bad.channel_liquid[2] = -f64::MAX;
    let e = step_err(&g, &mut st, &bad, 1e-6);
    assert!(
        e.contains("net mass flux into VP") && e.contains("[2]"),
        "{e}"
    );
    assert_eq!(st, before);

    let mut bad = fl.clone();
    bad.liquid_fraction[1] = 1.5;
    let e = step_err(&g, &mut st, &bad, 1e-6);
    assert!(
        e.contains("fluxes.liquid_fraction[1]") && e.contains("1.5"),
        "{e}"
    );

    let mut bad = fl.clone();
    bad.reservoir_liquid.pop();
    assert!(step_err(&g, &mut st, &bad, 1e-6).contains("fluxes.reservoir_liquid"));

    // Fluxes that would drain more liquid than a VP holds: not the fluxes of this flow step.
    let mut bad = fl.clone();
    bad.channel_liquid[0] = 1.0;
    let e = step_err(&g, &mut st, &bad, 1e-6);
    assert!(e.contains("VP 0: liquid mass would become"), "{e}");

    let mut short = st.clone();
    short.solid_temperature.push(300.0);
    assert!(step_err(&g, &mut short, &fl, 1e-6).contains("state.solid_temperature"));

    let e = ThermalState::uniform(
        &g,
        &ConstantProperties,
        vec![1e-8; 5],
        vec![-1e-9; 5],
        300.0,
        300.0,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("gas_mass[0]"), "{e}");
    let e = ThermalState::uniform(
        &g,
        &ConstantProperties,
        vec![1e-8; 5],
        vec![0.0; 5],
        -3.0,
        300.0,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("fluid_temperature[0]"), "{e}");
}

#[test]
fn option_errors() {
    let e = HeatSolver::new(HeatOptions {
        safety: 1.5,
        ..HeatOptions::default()
    })
    .unwrap_err();
    assert!(e.to_string().contains("safety"));
    let e = HeatSolver::new(HeatOptions {
        max_substeps: 0,
        ..HeatOptions::default()
    })
    .unwrap_err();
    assert!(e.to_string().contains("max_substeps"));
    let e = HeatSolver::new(HeatOptions {
        cg_tolerance: -1.0,
        ..HeatOptions::default()
    })
    .unwrap_err();
    assert!(e.to_string().contains("cg_tolerance"));
}

#[test]
fn mass_sync_is_ledgered() {
    let (g, mut st, _) = chain();
    let delta = st
        .sync_masses(&g, &ConstantProperties, &[2e-8; 5], &[1e-9; 5])
        .unwrap();
    assert!(delta > 0.0);
    assert!(st.energy_balance_error().abs() < 1e-15 * st.total_energy());
    assert!(st
        .fluid_temperature
        .iter()
        .all(|&t| (t - 300.0).abs() < 1e-12));
}

#[test]
fn flux_averager_errors_and_weights() {
    let (g, _, mut fl) = chain();
    let mut avg = FluxAverager::new(&g);
    let mut out = OwnedFluxes::default();
    // Nothing accumulated: no heat step length to average over.
    let err = avg.average_into(&mut out).unwrap_err().to_string();
    assert!(err.contains("dt = 0"), "{err}");
    let err = avg.add(&g, &fl.view(), 0.0).unwrap_err().to_string();
    assert!(err.contains("dt = 0"), "{err}");
    fl.channel_liquid[1] = f64::NAN;
    let err = avg.add(&g, &fl.view(), 1e-8).unwrap_err().to_string();
    assert!(err.contains("fluxes.channel_liquid[1]"), "{err}");
    // Weighted by the step lengths: 1 kg/s for 1 s and 4 kg/s for 3 s average to 13/4 exactly
    // (binary fractions), and α_q likewise.
    fl.channel_liquid.fill(1.0);
    fl.liquid_fraction.fill(0.5);
    avg.add(&g, &fl.view(), 1.0).unwrap();
    fl.channel_liquid.fill(4.0);
    fl.liquid_fraction.fill(1.0);
    avg.add(&g, &fl.view(), 3.0).unwrap();
    avg.average_into(&mut out).unwrap();
    assert_eq!(avg.time(), 4.0);
    assert!(out.channel_liquid.iter().all(|&x| x == 3.25));
    assert!(out.liquid_fraction.iter().all(|&a| a == 0.875));
    // An averager of another graph (e.g. kept across a remesh) is refused, naming the list.
    let longer = channel_chain(
        6,
        1e-4,
        1e-4,
        2.6e-3,
        273.15,
        277.15,
        FluidMaterial::table1(),
    );
    let fl6 = OwnedFluxes::stagnant(&longer, 1.0);
    let err = avg.add(&longer, &fl6.view(), 1.0).unwrap_err().to_string();
    assert!(err.contains("FluxAverager"), "{err}");
    avg.clear();
    assert_eq!(avg.time(), 0.0);
}
