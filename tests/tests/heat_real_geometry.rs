//! Heat on the real pore mesh: the reference packing (tests/data/packing_reference_5pct.csv)
//! meshed by porenet, turned into thermo's graph by `hf::heat_graph::build_heat_graph`, and
//! stepped by thermo. Checks the area partition, no spurious fluxes, energy conservation, the
//! fluid–solid relaxation limit and a 1D conduction transient against the analytical solution
//! with an effective diffusivity measured on the same mesh (docs/verification.md, "Heat on the
//! real pore mesh").

use hf::heat_graph::{
    build_heat_graph, heat_channel_widths, network_s2s, FixedWall, HeatGraphParams,
};
use porenet::packing::{read_packing_csv, Packing};
use porenet::{build_mesh, Mesh, MeshParams, Wall};
use thermo::{
    grain_mean_temperature, CellSide, ConstantProperties, HeatOptions, HeatSolver, OwnedFluxes,
    Scheme, SolidFaceKind, ThermalGraph, ThermalState, ValidGraph,
};

/// Reference temperature of the energy (arbitrary but not equal to any test temperature, so
/// energies are non-trivial).
const T_REF: f64 = 293.15;
/// Zero-stress S2S aperture `β·h0` (Eq. 8 with σn = 0, spec §6: 0.22 · 3.25e-7 m).
const H_S2S: f64 = 0.22 * 3.25e-7;
/// Plausible phase densities at the initial pore pressure of 15 MPa and ~300 K \[kg/m³\]: water
/// (slightly compressed from 977 kg/m³ at 0.1 MPa) and air (ideal gas, P·M/(R·T) = 174 kg/m³).
/// The tests only need positive, realistic masses, not the Peng–Robinson values.
const RHO_LIQUID: f64 = 984.0;
const RHO_GAS: f64 = 174.0;
/// Initial liquid volume fraction (Table 1's second case).
const ALPHA_Q: f64 = 0.8;

fn reference() -> (Packing, Mesh) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/packing_reference_5pct.csv"
    );
    let p = read_packing_csv(std::path::Path::new(path), None).expect("reference packing");
    let params = MeshParams::new(&p.walls, 2.0 * p.r_max());
    let mesh = build_mesh(&p.input(), &params).expect("mesh of the reference packing");
    (p, mesh)
}

fn graph(mesh: &Mesh, fixed_walls: Vec<FixedWall>) -> ThermalGraph {
    let mut params = HeatGraphParams::table1(mesh.params.thickness, T_REF);
    params.injection_temperature = Some(277.15);
    params.fixed_walls = fixed_walls;
    build_heat_graph(mesh, &vec![H_S2S; mesh.s2s.vp_a.len()], &params).expect("heat graph")
}

/// Closed-system graph: no reservoir link (the slot is shut), adiabatic walls.
fn closed_graph(mesh: &Mesh) -> ThermalGraph {
    let params = HeatGraphParams::table1(mesh.params.thickness, T_REF);
    build_heat_graph(mesh, &vec![H_S2S; mesh.s2s.vp_a.len()], &params).expect("heat graph")
}

/// VP phase masses from the uniform pore state: `m = α·ρ·V`.
fn masses(mesh: &Mesh) -> (Vec<f64>, Vec<f64>) {
    let liq = mesh
        .vp_volume
        .iter()
        .map(|v| ALPHA_Q * RHO_LIQUID * v)
        .collect();
    let gas = mesh
        .vp_volume
        .iter()
        .map(|v| (1.0 - ALPHA_Q) * RHO_GAS * v)
        .collect();
    (liq, gas)
}

/// SplitMix64 in [0, 1): a few lines instead of a `rand` dev-dependency for one test.
fn uniform01(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn graph_follows_mesh_order_and_partitions_the_box() {
    let (p, mesh) = reference();
    let g = graph(&mesh, vec![]);
    // (a) Σ solid + Σ VP areas = box area. Both are sums of ~4·10⁴ triangle areas of ~1e-8 m²
    // with relative round-off ~1e-16 each; 1e-12 relative leaves four orders of margin.
    let total: f64 = g.solid.area.iter().sum::<f64>() + mesh.vp_area.iter().sum::<f64>();
    let box_area = p.walls.area();
    assert!(
        ((total - box_area) / box_area).abs() < 1e-12,
        "Σ cell areas {total} vs box {box_area}"
    );
    // Cell and channel conventions the flow adapter relies on.
    assert_eq!(g.n_fluid, mesh.n_vp());
    assert_eq!(g.n_solid(), mesh.n_solid());
    assert_eq!(g.n_grains, mesh.n_grains);
    let nt = mesh.t2t.vp_a.len();
    let s2s = network_s2s(&mesh);
    assert_eq!(g.n_channels(), nt + s2s.len());
    for k in 0..nt {
        assert_eq!(
            (g.channels.a[k], g.channels.b[k]),
            (mesh.t2t.vp_a[k], mesh.t2t.vp_b[k])
        );
    }
    for (i, &k) in s2s.iter().enumerate() {
        let k = k as usize;
        assert_eq!(
            (g.channels.a[nt + i], g.channels.b[nt + i]),
            (mesh.s2s.vp_a[k], mesh.s2s.vp_b[k])
        );
        assert_eq!(g.channels.width[nt + i], H_S2S);
    }
    // The per-step aperture update gives the same widths in the same order.
    let widths = heat_channel_widths(&mesh, &s2s, &vec![H_S2S; mesh.s2s.vp_a.len()]).unwrap();
    assert_eq!(widths, g.channels.width);
    let mut vg = ValidGraph::new(g.clone()).unwrap();
    vg.set_channel_widths(&widths).unwrap();
    // A fixed wall gives one Dirichlet face per wall segment of a solid cell or a VP.
    let gl = graph(
        &mesh,
        vec![FixedWall {
            wall: Wall::Left,
            temperature: 310.0,
        }],
    );
    let n_left = |w: &porenet::WallSegments| w.wall.iter().filter(|&&x| x == Wall::Left).count();
    assert_eq!(
        gl.dirichlet.cell.len(),
        n_left(&mesh.solid_wall) + n_left(&mesh.vp_wall)
    );
    // The wall segments tile the wall: their lengths sum to its height (round-off of ~100
    // segment lengths; 1e-9 relative).
    let h_box = p.walls.y_max - p.walls.y_min;
    let l_left: f64 = gl.dirichlet.length.iter().sum();
    assert!(
        ((l_left - h_box) / h_box).abs() < 1e-9,
        "{l_left} vs {h_box}"
    );
    assert!(g.dirichlet.cell.is_empty());
    assert_eq!(g.reservoirs.vp, mesh.slot_vps);
    assert!(!mesh.slot_vps.is_empty());
    assert_eq!(g.exchange.solid.len(), mesh.grain_seg.vp.len());
    assert!(g.solid_faces.kind.contains(&SolidFaceKind::Contact));
    // Every grain boundary segment is a face of its VP and its solid cell: the fluid-side
    // distances are positive (a VP centroid never lies on its own edge).
    assert!(g.exchange.dist_fluid.iter().all(|&d| d > 0.0));
    eprintln!(
        "reference mesh: {} VPs, {} solid cells, {} grains, {} T2T, {} S2S ({} in the network), \
         {} solid faces, {} exchange faces, {} slot VPs",
        mesh.n_vp(),
        mesh.n_solid(),
        mesh.n_grains,
        nt,
        mesh.s2s.vp_a.len(),
        s2s.len(),
        g.solid_faces.a.len(),
        g.exchange.solid.len(),
        mesh.slot_vps.len()
    );
}

#[test]
fn bad_inputs_are_errors_naming_the_field() {
    let (_, mesh) = reference();
    let params = HeatGraphParams::table1(mesh.params.thickness, T_REF);
    let n = mesh.s2s.vp_a.len();
    let err = build_heat_graph(&mesh, &vec![H_S2S; n + 1], &params).unwrap_err();
    assert!(err.to_string().contains("s2s_aperture.len()"), "{err}");
    let mut h = vec![H_S2S; n];
    h[3] = -1e-9;
    let err = build_heat_graph(&mesh, &h, &params).unwrap_err();
    assert!(err.to_string().contains("s2s_aperture[3]"), "{err}");
    let mut bad = params.clone();
    bad.thickness *= 2.0;
    let err = build_heat_graph(&mesh, &vec![H_S2S; n], &bad).unwrap_err();
    assert!(err.to_string().contains("heat_graph.thickness"), "{err}");
    let mut bad = params.clone();
    bad.rock_conductivity = f64::NAN;
    let err = build_heat_graph(&mesh, &vec![H_S2S; n], &bad).unwrap_err();
    assert!(err.to_string().contains("rock_conductivity"), "{err}");
}

/// Explicit steps at 0.9 × the combined limit with the given fluxes.
fn explicit_run(
    vg: &ValidGraph,
    state: &mut ThermalState,
    fluxes: &OwnedFluxes,
    steps: usize,
) -> f64 {
    let mut solver = HeatSolver::new(HeatOptions::default()).unwrap();
    let lim = solver
        .limits(vg, &ConstantProperties, state, &fluxes.view(), 1e-9)
        .unwrap();
    let dt = 0.9 * lim.combined;
    assert!(dt.is_finite() && dt > 0.0, "limit {lim:?}");
    for _ in 0..steps {
        let rep = solver
            .step(vg, &ConstantProperties, state, &fluxes.view(), dt)
            .unwrap();
        assert_eq!(rep.substeps, 1);
    }
    dt
}

#[test]
fn uniform_temperature_stays_uniform() {
    // (b) T = 350 K everywhere, open slot link with zero flux, stagnant fluid: every conduction
    // difference is exactly zero, so the only change is the round-off of T = T_ref + E/C
    // (~1e-14 K at 57 K above T_ref). 1e-9 K flags any spurious flux far below physics.
    let (_, mesh) = reference();
    let vg = ValidGraph::new(graph(&mesh, vec![])).unwrap();
    let (liq, gas) = masses(&mesh);
    let mut st = ThermalState::uniform(&vg, &ConstantProperties, liq, gas, 350.0, 350.0).unwrap();
    let fl = OwnedFluxes::stagnant(&vg, ALPHA_Q);
    explicit_run(&vg, &mut st, &fl, 300);
    let dev = st
        .fluid_temperature
        .iter()
        .chain(&st.solid_temperature)
        .map(|t| (t - 350.0).abs())
        .fold(0.0, f64::max);
    assert!(dev < 1e-9, "max deviation {dev} K");
}

#[test]
fn closed_system_conserves_energy_with_random_temperatures_and_fluxes() {
    // (c) Random temperatures 280–380 K, random small channel mass fluxes (closed: no reservoir
    // link, adiabatic walls), 1000 explicit steps.
    let (_, mesh) = reference();
    let vg = ValidGraph::new(closed_graph(&mesh)).unwrap();
    let (liq, gas) = masses(&mesh);
    let mut seed = 0x5EED_u64;
    let tf: Vec<f64> = (0..vg.n_fluid)
        .map(|_| 280.0 + 100.0 * uniform01(&mut seed))
        .collect();
    let ts: Vec<f64> = (0..vg.n_solid())
        .map(|_| 280.0 + 100.0 * uniform01(&mut seed))
        .collect();
    let mut st =
        ThermalState::new(&vg, &ConstantProperties, liq.clone(), gas.clone(), tf, ts).unwrap();
    let steps = 1000;
    // Flux scale: a VP can lose at most ~1 % of its smaller phase mass over the run (a VP has
    // few channels), so no mass goes negative; the advection limit then stays near the
    // conduction one.
    let mut fl = OwnedFluxes::stagnant(&vg, ALPHA_Q);
    let mut solver = HeatSolver::new(HeatOptions::default()).unwrap();
    let lim0 = solver
        .limits(&vg, &ConstantProperties, &st, &fl.view(), 1e-9)
        .unwrap();
    let run_time = steps as f64 * 0.5 * lim0.combined;
    for k in 0..vg.n_channels() {
        let (a, b) = (vg.channels.a[k] as usize, vg.channels.b[k] as usize);
        let ml = liq[a].min(liq[b]);
        let mg = gas[a].min(gas[b]);
        fl.channel_liquid[k] = 1e-3 * ml / run_time * (2.0 * uniform01(&mut seed) - 1.0);
        fl.channel_gas[k] = 1e-3 * mg / run_time * (2.0 * uniform01(&mut seed) - 1.0);
    }
    let e_abs: f64 = st
        .fluid_energy
        .iter()
        .chain(&st.solid_energy)
        .map(|e| e.abs())
        .sum();
    explicit_run(&vg, &mut st, &fl, steps);
    // Each step adds ~n_faces antisymmetric terms of relative size 1e-16; over 1000 steps the
    // accumulated round-off stays below 1e-12 of Σ|E| (measured ~1e-15, see docs).
    let err = st.energy_balance_error();
    eprintln!(
        "energy balance error {err:e} J of Σ|E| {e_abs:e} J (relative {:e})",
        err / e_abs
    );
    assert!(err.abs() < 1e-12 * e_abs, "energy error {err} J");
    // The masses moved with the fluxes and stayed positive.
    assert!(st.liquid_mass.iter().all(|&m| m > 0.0));
    let (ml, _) = st.total_mass();
    let ml0: f64 = liq.iter().sum();
    assert!(((ml - ml0) / ml0).abs() < 1e-12);
}

fn implicit_solver() -> HeatSolver {
    HeatSolver::new(HeatOptions {
        scheme: Scheme::ImplicitConduction,
        cg_max_iterations: 50_000,
        ..HeatOptions::default()
    })
    .unwrap()
}

#[test]
fn exchange_relaxes_to_the_capacity_weighted_mean() {
    // (d) Hot fluid (400 K), cold rock (300 K), closed and stagnant. The limit is the uniform
    // temperature T∞ = (Σ C_f T_f + Σ C_s T_s) / Σ C with the mass-weighted fluid capacity
    // C_f = m_q c_p,q + m_p c_p,p.
    let (_, mesh) = reference();
    let vg = ValidGraph::new(closed_graph(&mesh)).unwrap();
    let (liq, gas) = masses(&mesh);
    let fm = vg.fluid_material;
    let cf: f64 = (0..vg.n_fluid)
        .map(|i| liq[i] * fm.cp_liquid + gas[i] * fm.cp_gas)
        .sum();
    let cs: f64 = vg.solid.area.iter().map(|a| a * vg.thickness).sum::<f64>() * vg.solid.rho_cp[0];
    let t_inf = (cf * 400.0 + cs * 300.0) / (cf + cs);
    let mut st = ThermalState::uniform(&vg, &ConstantProperties, liq, gas, 400.0, 300.0).unwrap();
    let fl = OwnedFluxes::stagnant(&vg, ALPHA_Q);
    let mut solver = implicit_solver();
    // Two time scales: the local fluid–grain exchange and conduction across a grain
    // (d²/D ≈ (1.3 mm)² / 1.4e-6 m²/s ≈ 1.2 s), resolved with 0.5 s steps for 20 s, then the
    // specimen-scale contrast between pore-rich and pore-poor regions (slowest mode
    // W²/(π²D) ≈ 65 s), damped by ten 500 s backward-Euler steps (factor ≥ 8 each).
    let mut spread_prev = f64::INFINITY;
    let dts = std::iter::repeat_n(0.5, 40).chain(std::iter::repeat_n(500.0, 10));
    for dt in dts {
        solver
            .step(&vg, &ConstantProperties, &mut st, &fl.view(), dt)
            .unwrap();
        let all = || st.fluid_temperature.iter().chain(&st.solid_temperature);
        let spread =
            all().fold(f64::MIN, |m, &t| m.max(t)) - all().fold(f64::MAX, |m, &t| m.min(t));
        // Backward-Euler conduction is monotone: the spread never grows, up to the CG error
        // (its residual test bounds r·dt/C by 1e-9 K; the error itself is larger by the
        // condition number, ~1e3 at the 500 s steps), hence 1e-6 K.
        assert!(spread <= spread_prev + 1e-6, "spread grew to {spread}");
        spread_prev = spread;
    }
    let dev = st
        .fluid_temperature
        .iter()
        .chain(&st.solid_temperature)
        .map(|t| (t - t_inf).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "T∞ = {t_inf} K (C_f/ΣC = {:.4}); max |T − T∞| after 5020 s = {dev:e} K",
        cf / (cf + cs)
    );
    // 1e-4 K of a 100 K contrast (the residual mode is ≤ 100 K / 8¹⁰ ≈ 1e-7 K; CG stops at
    // 1e-9 K per step); a volume-weighted fluid capacity would move the limit by ~2 K.
    assert!(dev < 1e-4, "max |T − T∞| = {dev} K (T∞ = {t_inf} K)");
    assert!(st.energy_balance_error().abs() < 1e-9 * (cf + cs) * 100.0);
}

/// `erfc(x)` for `x ≥ 0`, Abramowitz & Stegun 7.1.26 (|error| ≤ 1.5e-7, far below the mesh
/// errors measured here); hand-written because std has no erf and one formula does not justify
/// a dependency.
fn erfc(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    poly * (-x * x).exp()
}

/// 1D heat equation on `0 ≤ x ≤ w`, initially 0, `θ(0, t) = 1`, `∂θ/∂x(w, t) = 0`: the image
/// series `Σ_n (−1)ⁿ [erfc((2nw + x)/2√(Dt)) + erfc((2(n+1)w − x)/2√(Dt))]` (Carslaw & Jaeger
/// §2.5); six terms leave < 1e-12 for `2√(Dt) ≤ w`.
fn slab_theta(x: f64, w: f64, d: f64, t: f64) -> f64 {
    let s = 2.0 * (d * t).sqrt();
    (0..6)
        .map(|n| {
            let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
            let n = n as f64;
            sign * (erfc((2.0 * n * w + x) / s) + erfc((2.0 * (n + 1.0) * w - x) / s))
        })
        .sum()
}

/// The solid cells only (no VP: `n_fluid = 0`, so no channel, exchange face or slot link), with
/// the solid Dirichlet faces of the given walls.
fn dry_graph(mesh: &Mesh, walls: &[(Wall, f64)]) -> ValidGraph {
    let fixed = walls
        .iter()
        .map(|&(wall, temperature)| FixedWall { wall, temperature })
        .collect();
    let mut g = graph(mesh, fixed);
    g.n_fluid = 0;
    g.channels = Default::default();
    g.exchange = Default::default();
    g.reservoirs = Default::default();
    let d = std::mem::take(&mut g.dirichlet);
    for k in (0..d.cell.len()).filter(|&k| d.side[k] == CellSide::Solid) {
        g.dirichlet.side.push(d.side[k]);
        g.dirichlet.cell.push(d.cell[k]);
        g.dirichlet.length.push(d.length[k]);
        g.dirichlet.dist.push(d.dist[k]);
        g.dirichlet.temperature.push(d.temperature[k]);
    }
    ValidGraph::new(g).unwrap()
}

/// Heat into the cells through the Dirichlet faces at temperature `tb` \[W\].
fn boundary_power(vg: &ValidGraph, st: &ThermalState, tb: f64) -> f64 {
    let d = &vg.dirichlet;
    (0..d.cell.len())
        .filter(|&k| d.temperature[k] == tb)
        .map(|k| {
            let j = d.cell[k] as usize;
            let g = d.length[k] * vg.thickness * vg.solid.conductivity[j] / d.dist[k];
            g * (tb - st.solid_temperature[j])
        })
        .sum()
}

#[test]
fn dry_strip_conduction_matches_the_1d_solution() {
    // (e) Solid-only conduction across the reference specimen (x direction).
    let (p, mesh) = reference();
    let (t0, t1) = (300.0, 310.0);
    let w = p.walls.x_max - p.walls.x_min;
    let h = p.walls.y_max - p.walls.y_min;
    let fl = OwnedFluxes {
        liquid_fraction: vec![],
        channel_liquid: vec![],
        channel_gas: vec![],
        reservoir_liquid: vec![],
        reservoir_gas: vec![],
    };
    let mut solver = implicit_solver();
    // Grains that conduct (at least one contact face); a rattler would keep its initial
    // temperature and is not part of the conducting skeleton the 1D model describes.
    let mut connected = vec![false; mesh.n_grains];

    // 1. Steady state, left wall t1, right wall t0: backward Euler with dt = 1e4 s ≫ W²/D
    // (~640 s) damps the slowest mode by ≥ 100× per step.
    let vg = dry_graph(&mesh, &[(Wall::Left, t1), (Wall::Right, t0)]);
    for k in 0..vg.solid_faces.a.len() {
        if vg.solid_faces.kind[k] == SolidFaceKind::Contact {
            connected[vg.solid.grain[vg.solid_faces.a[k] as usize] as usize] = true;
            connected[vg.solid.grain[vg.solid_faces.b[k] as usize] as usize] = true;
        }
    }
    let mut st = ThermalState::uniform(&vg, &ConstantProperties, vec![], vec![], t0, t0).unwrap();
    for _ in 0..8 {
        solver
            .step(&vg, &ConstantProperties, &mut st, &fl.view(), 1e4)
            .unwrap();
    }
    let q_in = boundary_power(&vg, &st, t1);
    let q_out = -boundary_power(&vg, &st, t0);
    assert!(
        ((q_in - q_out) / q_in).abs() < 1e-6,
        "not steady: {q_in} W in, {q_out} W out"
    );
    let lambda_eff = q_in * w / (h * vg.thickness * (t1 - t0));
    let rho_cp_eff = vg.solid.area.iter().sum::<f64>() * vg.solid.rho_cp[0] / (w * h);
    let d_eff = lambda_eff / rho_cp_eff;
    let tg = grain_mean_temperature(&vg, &st).unwrap();
    // Grain-scale heterogeneity of the conductance network: how far the steady grain
    // temperatures sit from the homogenised linear profile, per unit of the (uniform) gradient.
    let steady_dev: Vec<f64> = (0..mesh.n_grains)
        .filter(|&g| connected[g])
        .map(|g| {
            let x = (p.x[g] - p.walls.x_min) / w;
            (tg[g] - (t1 - (t1 - t0) * x)) / (t1 - t0)
        })
        .collect();
    let dev_steady = steady_dev.iter().map(|e| e.abs()).fold(0.0, f64::max);
    let rms_steady =
        (steady_dev.iter().map(|e| e * e).sum::<f64>() / steady_dev.len() as f64).sqrt();

    // 2. Transient: initially t0, left wall t1, right wall adiabatic, to the time when
    // 2√(D t) = W/2; backward Euler with 400 steps (first-order time error ~ dt/t_end).
    let vg = dry_graph(&mesh, &[(Wall::Left, t1)]);
    let mut st = ThermalState::uniform(&vg, &ConstantProperties, vec![], vec![], t0, t0).unwrap();
    let t_end = w * w / (16.0 * d_eff);
    let n_steps = 400;
    let dt = t_end / n_steps as f64;
    let mut report = Vec::new();
    for step in 1..=n_steps {
        solver
            .step(&vg, &ConstantProperties, &mut st, &fl.view(), dt)
            .unwrap();
        if step % 100 == 0 {
            let t = step as f64 * dt;
            let tg = grain_mean_temperature(&vg, &st).unwrap();
            let errs: Vec<f64> = (0..mesh.n_grains)
                .filter(|&g| connected[g])
                .map(|g| {
                    let x = p.x[g] - p.walls.x_min;
                    let exact = t0 + (t1 - t0) * slab_theta(x, w, d_eff, t);
                    (tg[g] - exact) / (t1 - t0)
                })
                .collect();
            let max = errs.iter().map(|e| e.abs()).fold(0.0, f64::max);
            let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
            report.push((t, max, rms));
        }
    }
    eprintln!(
        "λ_eff = {lambda_eff:.4} W/(m·K), (ρc)_eff = {rho_cp_eff:.4e} J/(m³·K), \
         D_eff = {d_eff:.4e} m²/s, steady |T_grain − linear|/ΔT max {dev_steady:.4} rms {rms_steady:.4}, \
         {} of {} grains connected",
        connected.iter().filter(|&&c| c).count(),
        mesh.n_grains
    );
    for (t, max, rms) in &report {
        eprintln!("t = {t:.3} s: max |error|/ΔT = {max:.4}, rms = {rms:.4}");
    }
    // Bound, fit-free: the homogenised model misses the grain-scale heterogeneity, whose error
    // is proportional to the local gradient. The steady run measures it per unit gradient
    // ΔT/W (dev_steady, rms_steady); the transient's steepest gradient is ΔT/√(πDt) at the hot
    // wall, W/√(πDt) times the steady one. Plus 0.005·ΔT for backward Euler's first-order time
    // error (≥ 100 steps at each check, error ~ dt/(4t) of ΔT).
    for (t, max, rms) in &report {
        let gain = w / (std::f64::consts::PI * d_eff * t).sqrt();
        let (max_bound, rms_bound) = (dev_steady * gain + 0.005, rms_steady * gain + 0.005);
        eprintln!("t = {t:.3} s: bounds max {max_bound:.4}, rms {rms_bound:.4}");
        assert!(
            *max < max_bound && *rms < rms_bound,
            "t = {t}: max {max} (bound {max_bound}), rms {rms} (bound {rms_bound})"
        );
    }
    // D_eff must be a plausible fraction of the rock's 3.5/(2600·960) = 1.40e-6 m²/s: the
    // contact constrictions and the 5 % pores lower it, but not by more than half.
    let d_rock = 3.5 / (2600.0 * 960.0);
    assert!(d_eff < d_rock && d_eff > 0.5 * d_rock, "D_eff = {d_eff}");
}

#[test]
fn s2s_without_two_pore_ends_are_left_out() {
    // A dense synthetic packing with triple overlaps has contact lines ending at triple points
    // (no VP at that end): they must not become channels (thermo would reject an index NONE),
    // and every other S2S keeps its mesh order.
    let walls = porenet::Walls {
        x_min: 0.0,
        x_max: 6e-3,
        y_min: 0.0,
        y_max: 6e-3,
    };
    let p = porenet::packing::grown_overlapping(7, walls, 7e-4, 1.3e-3, 0.02, 0.3, 400).unwrap();
    let mesh = build_mesh(&p.input(), &MeshParams::new(&p.walls, 2.0 * p.r_max())).unwrap();
    let s = &mesh.s2s;
    let dropped = (0..s.vp_a.len())
        .filter(|&k| {
            s.vp_a[k] == porenet::NONE || s.vp_b[k] == porenet::NONE || s.vp_a[k] == s.vp_b[k]
        })
        .count();
    let net = network_s2s(&mesh);
    eprintln!("{} S2S, {} dropped", s.vp_a.len(), dropped);
    assert!(
        dropped > 0,
        "the packing was meant to have S2S without two pore ends"
    );
    assert_eq!(net.len() + dropped, s.vp_a.len());
    assert!(net.windows(2).all(|w| w[0] < w[1]));
    let g = closed_graph(&mesh);
    assert_eq!(g.n_channels(), mesh.t2t.vp_a.len() + net.len());
}
