//! What lets the slot's fluid drive a fracture (docs/coupling.md, "Session 4"): the slot's
//! pressure ramp, the broken pairs' crack opening as S2S aperture (spec §2's optional switch),
//! and the segment rule's fluid volumes, relaxed towards the mesh and carried through remeshes.

use std::path::Path;

mod coupled_common;

use coupled_common::near_slot;
use dem::ContactPartner;
use hf::s2s_aperture::{contact_opening, S2sAperture};
use hf::{Scene, Simulation, Stop};

/// The 10 × 10 mm Table 1 specimen of tests/coupled.rs (124 grains, 20 MPa, 15 MPa water,
/// 90 MPa slot, dt = 1e-8 s), with `extra` appended.
fn scene(extra: &str) -> Scene {
    scene_run(extra, "")
}

/// [`scene`] with `run` added to its `[run]` table.
fn scene_run(extra: &str, run: &str) -> Scene {
    let text = format!(
        "[specimen]\nwidth = 0.010\nheight = 0.010\nseed = 1\n[walls]\np1 = 20e6\np2 = 20e6\n\
         {extra}\n[run]\ndt = 1e-8\n{run}\n"
    );
    Scene::from_toml(&text, "drive.toml", Path::new(".")).unwrap()
}

/// The switches of docs/coupling.md's fracturing runs: total stress on the walls, segment
/// forces with relaxed dual volumes, sliver clusters, crack opening, implicit flow.
const DRIVE: &str = "total_stress = true\n[injection]\npressure = 90e6\nramp_time = RAMP\n\
     [initial]\npore_pressure = 15e6\n[network]\nforce_rule = \"segment\"\n\
     sliver_clusters = true\ncrack_opening = true\n[time]\nflow_scheme = \"implicit\"\n";

fn drive(ramp: &str) -> String {
    DRIVE.replace("RAMP", ramp)
}

/// The slot pressure rises linearly from the pore pressure to the injection pressure over
/// `injection.ramp_time` and then stays: checked at every step to 1e-9 relative (the step's
/// time is a sum of 1e-8 s steps, so the ramp's fraction carries ~1e-12 of round-off).
#[test]
fn slot_pressure_follows_its_ramp() {
    let s = scene(&drive("2e-6"));
    let mut sim = Simulation::from_scene(&s).unwrap();
    while sim.coupled().is_none() {
        sim.step().unwrap();
    }
    let t0 = sim.time();
    for _ in 0..300 {
        let t = sim.time();
        sim.step().unwrap();
        let f = ((t - t0) / 2e-6).clamp(0.0, 1.0);
        let want = 15e6 + (90e6 - 15e6) * f;
        let got = sim.coupled().unwrap().slot_pressure();
        assert!(
            (got - want).abs() <= 1e-9 * want,
            "t - t0 = {:e}: slot {got:e} Pa, ramp {want:e} Pa",
            t - t0
        );
    }
    assert_eq!(sim.coupled().unwrap().slot_pressure(), 90e6);
}

/// `network.volume_relaxation_steps = 1` keeps no offset: the flow's fluid volumes are the mesh
/// volumes after every step (exactly: the offset is multiplied by 0), while the default keeps
/// a non-zero one (the dual volumes differ from the mesh's as soon as grains move).
#[test]
fn fluid_volume_offset_relaxes_to_the_mesh() {
    for (n, expect_zero) in [("1", true), ("2000", false)] {
        let extra = drive("0").replace(
            "force_rule = \"segment\"\n",
            &format!("force_rule = \"segment\"\nvolume_relaxation_steps = {n}\n"),
        );
        let mut sim = Simulation::from_scene(&scene(&extra)).unwrap();
        while sim.coupled().is_none() {
            sim.step().unwrap();
        }
        let mut largest = 0.0f64;
        for _ in 0..200 {
            sim.step().unwrap();
            let c = sim.coupled().unwrap();
            let v = &c.flow_state().volume;
            for (i, d) in c.fluid_volume_offset().iter().enumerate() {
                largest = largest.max(d.abs() / c.mesh().vp_volume[i]);
                assert!(v[i] > 0.0, "VP {i}: fluid volume {:e}", v[i]);
            }
        }
        if expect_zero {
            assert_eq!(largest, 0.0, "N = 1 keeps no offset");
        } else {
            assert!(
                largest > 0.0,
                "N = {n}: the dual volumes move off the mesh's"
            );
            // Bounded: the clamp after a remesh is [-1/2, 1]× the mesh volume, and 200 steps
            // of drift at a few % per 1000 steps stay well inside it.
            assert!(largest < 0.5, "N = {n}: offset {largest} of a VP's volume");
        }
    }
}

/// The crack-opening aperture (spec §2): a broken pair whose overlap fell below its bonded
/// overlap `U0` opens by `U0 − U`; the rule takes the larger of that and Eq. 8, and only with
/// the switch on. Checked on the confined specimen's real contacts with one pair broken by hand.
#[test]
fn broken_pairs_open_by_their_lost_overlap() {
    let mut sim = Simulation::from_scene(&scene(&drive("0"))).unwrap();
    while sim.coupled().is_none() {
        sim.step().unwrap();
    }
    let mesh = sim.coupled().unwrap().mesh();
    let mut contacts = sim.world().contacts();
    let k = contacts
        .iter()
        .position(|c| c.bonded && matches!(c.b, ContactPartner::Particle(_)) && c.u0 > 1e-5)
        .expect("a bonded grain pair");
    assert!(
        contact_opening(mesh, &contacts).iter().all(|&o| o == 0.0),
        "nothing is broken yet, nothing opens"
    );
    let c = &mut contacts[k];
    c.bonded = false;
    c.broken = true;
    c.overlap = c.u0 - 4e-6;
    let opening = contact_opening(mesh, &contacts);
    let open: Vec<f64> = opening.iter().copied().filter(|&o| o > 0.0).collect();
    assert_eq!(open.len(), 1, "exactly the broken pair opens");
    assert!((open[0] - 4e-6).abs() <= 1e-12, "opening {:e} m", open[0]);
    let law = scene("").network.aperture_law();
    let on = S2sAperture {
        law,
        crack_opening: true,
        opening_max: 3e-6,
    };
    let off = S2sAperture {
        crack_opening: false,
        ..on
    };
    // At 5 MPa Eq. 8 gives ~8e-8 m (Table 1), so the opening wins, up to its cap; at no
    // opening Eq. 8 stays.
    assert_eq!(on.of(5e6, 2e-6), 2e-6);
    assert_eq!(on.of(5e6, 4e-6), 3e-6);
    assert_eq!(on.of(5e6, 0.0), law.s2s(5e6));
    assert_eq!(off.of(5e6, 4e-6), law.s2s(5e6));
}

/// Spec §5: the fracture starts at the slot. With the drive above, on Table 1 rock, the first
/// bond to break is within two maximum diameters of the slot centre (measured: pair 49–87 at
/// (5.13, 0.45) mm, ~95 µs after injection started, docs/coupling.md "Session 4").
#[test]
fn fracture_starts_at_the_slot_with_the_drive() {
    let s = scene(&drive("1e-4"));
    let mut sim = Simulation::from_scene(&s).unwrap();
    let mut first = None;
    for _ in 0..40 {
        sim.run_until(Stop::Steps(1000)).unwrap();
        if let Some(b) = sim.coupled().and_then(|c| c.first_break()) {
            first = Some(b);
            break;
        }
    }
    let (i, j) = first.expect("a bond breaks within 40 000 steps (0.4 ms)");
    assert!(
        near_slot(&sim, i) || near_slot(&sim, j),
        "first break ({i}, {j}) is not at the slot"
    );
}

/// Crack gaps: on a 5 %-porosity packing, take the closest pair of grains that do not touch as
/// a separated broken pair. Exactly the T2T channels whose shared edge runs from one of the two
/// grains to the other take `min(U0 + e·sin ω, cap)`; with no broken pair nothing changes.
#[test]
fn separated_broken_pairs_keep_a_crack_aperture() {
    use hf::s2s_aperture::crack_gap_channels;
    let (p, mesh) = coupled_common::packing_mesh();
    let n = p.x.len();
    let gap = |i: usize, j: usize| {
        ((p.x[i] - p.x[j]).powi(2) + (p.y[i] - p.y[j]).powi(2)).sqrt() - p.radius[i] - p.radius[j]
    };
    let (a, b) = (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .filter(|&(i, j)| gap(i, j) > 0.0)
        .min_by(|&(i, j), &(k, l)| gap(i, j).total_cmp(&gap(k, l)))
        .unwrap();
    assert!(crack_gap_channels(&mesh, &[], 3e-6).is_empty());
    let (u0, cap) = (1e-6, 3e-6);
    let crack = crack_gap_channels(&mesh, &[(b, a, u0)], cap);
    assert!(
        !crack.is_empty(),
        "the gap between {a} and {b} has T2T edges"
    );
    // The grains each vertex lies on, from the grain segments.
    let gs = &mesh.grain_seg;
    let on = |v: u32, g: usize| {
        (0..gs.grain.len()).any(|s| gs.grain[s] as usize == g && (gs.v0[s] == v || gs.v1[s] == v))
    };
    let t2t = &mesh.t2t;
    for k in 0..t2t.vp_a.len() {
        let (v0, v1) = (t2t.v0[k], t2t.v1[k]);
        let spans = (on(v0, a) && on(v1, b)) || (on(v0, b) && on(v1, a));
        let found = crack.iter().find(|c| c.0 as usize == k);
        assert_eq!(spans, found.is_some(), "T2T {k}");
        if let Some(&(_, h)) = found {
            let want = (u0 + t2t.edge[k] * t2t.omega[k].sin()).min(cap);
            assert_eq!(h, want, "T2T {k}");
            assert!(h > t2t.aperture[k], "the crack aperture exceeds Eq. 9's");
        }
    }
}

/// The drive of `breakthrough_small.toml`: 0.1 ms ramp, γ = 0.08, heat.
fn breakthrough_drive() -> String {
    drive("1e-4")
        .replace(
            "crack_opening = true\n",
            "crack_opening = true\ngamma = 0.08\n",
        )
        .replace("[time]", "[physics]\nheat = true\n[time]")
}

/// Issue 6's end-to-end run with heat: the 10 × 10 mm Table 1 specimen (rock 343.15 K, water
/// injected at 277.15 K) with the drive and T2T apertures ×10 (`network.gamma = 0.08`; with
/// Table 1's 0.008 the crack arrests, docs/coupling.md "Session 4"), from preparation to
/// breakthrough (`examples/diagnostics/breakthrough_small.toml`). Measured on main: the first
/// bond breaks beside the slot, breakthrough at 0.37 ms with l_rel 1.90 after ~36 800 steps
/// (91 s release on the shared machine), mass balance 1.0e-15, energy balance 3.5e-15.
/// Asserted: breakthrough within 60 000 steps, a chain at least the specimen's height
/// (l_rel ≥ 1), the first break at the slot, pore mass conserved to 1e-10 and energy to 1e-8
/// (issue 6's bounds; round-off of ~1e5 conservative updates is ~1e-14) through the fracture's
/// remeshes, cluster mixing and overflows.
#[test]
fn small_scene_breaks_through_from_the_slot() {
    let extra = breakthrough_drive();
    let mut sim = Simulation::from_scene(&scene(&extra)).unwrap();
    sim.run_until(Stop::StagesDone { max_steps: 60_000 })
        .unwrap();
    let c = sim.coupled().expect("injection started");
    let b = c.breakthrough().expect("breakthrough within 60 000 steps");
    assert!(b.l_rel >= 1.0, "l_rel {}", b.l_rel);
    let m = c.mass_balance();
    assert!(m.rel_error <= 1e-10, "mass balance {:e}", m.rel_error);
    let e = c.heat().expect("heat stage").energy_balance();
    assert!(e.rel_error <= 1e-8, "energy balance {e:?}");
    assert!(e.injected_enthalpy_j != 0.0, "the slot brought enthalpy");
    assert!(c.remeshes() > 10, "the fracture remeshed the pores");
    let (i, j) = c.first_break().expect("a first break");
    assert!(
        near_slot(&sim, i) || near_slot(&sim, j),
        "first break ({i}, {j}) is not at the slot"
    );
    let s = sim.summary();
    assert_eq!(s.breakthrough_time_s, Some(b.time_s));
    // The default criterion is spec §5's chain of broken bonds; the fluid path is tracked
    // beside it and reported (measured: not through at the bond breakthrough here,
    // docs/coupling.md "Session 7").
    assert_eq!(
        s.breakthrough_criterion,
        Some(hf::fracture::Criterion::Bonds)
    );
    assert_eq!(b.criterion, hf::fracture::Criterion::Bonds);
    assert_eq!(s.bond_breakthrough_time_s, s.breakthrough_time_s);
    assert_eq!(b.path_xy.len(), b.chain.len());
    let h = c.fracture().hydraulic_breakthrough();
    assert_eq!(s.hydraulic_breakthrough_time_s, h.map(|h| h.time_s));
}

/// The same scene run to the hydraulic breakthrough (`run.breakthrough = "hydraulic"`): the
/// run goes on past the bond chain (recorded on the way) until the fracture's fluid path —
/// open pores and broken contacts from the slot — reaches the top band. Measured (release,
/// docs/coupling.md "Session 7"): bond chain at 0.362 ms, fluid path at 0.526 ms (l_rel 1.24),
/// 192 broken bonds, mass balance 1.1e-14, energy 1.2e-14; before the fluid forces' pressure
/// cap this run stopped at 0.455 ms on a grain launched by a 7e13 Pa pocket. Asserted: the
/// stop by the hydraulic criterion within 80 000 steps, after the bond chain, a path from a
/// VP the slot feeds to the top band at least 0.8 of the height long (it climbs from y = 0
/// to within d_max of the top, centroid to centroid), conservation as above, and capped
/// pressures reported.
#[test]
fn small_scene_runs_on_to_the_hydraulic_breakthrough() {
    let extra = breakthrough_drive();
    let mut sim =
        Simulation::from_scene(&scene_run(&extra, "breakthrough = \"hydraulic\"")).unwrap();
    sim.run_until(Stop::StagesDone { max_steps: 80_000 })
        .unwrap();
    let c = sim.coupled().expect("injection started");
    let h = c
        .breakthrough()
        .expect("hydraulic breakthrough within 80 000 steps");
    assert_eq!(h.criterion, hf::fracture::Criterion::Hydraulic);
    assert_eq!(sim.current_stage(), None, "the run stopped at it");
    let b = c
        .fracture()
        .bond_breakthrough()
        .expect("the bond chain on the way");
    assert!(
        b.time_s < h.time_s,
        "bonds {} s, fluid {} s",
        b.time_s,
        h.time_s
    );
    assert!(h.l_rel >= 0.8, "l_rel {}", h.l_rel);
    let mesh = c.mesh();
    assert!(
        hf::fracture::slot_fed_vps(mesh)[h.chain[0]],
        "the path starts where the slot feeds"
    );
    let top = sim.world().wall_box().expect("walls")[3] - 1.3e-3;
    let last = *h.chain.last().unwrap();
    assert!(mesh.vp_tri[last]
        .iter()
        .any(|&k| mesh.vxy[k as usize][1] >= top - 1e-5));
    let m = c.mass_balance();
    assert!(m.rel_error <= 1e-10, "mass balance {:e}", m.rel_error);
    let e = c.heat().expect("heat stage").energy_balance();
    assert!(e.rel_error <= 1e-8, "energy balance {e:?}");
    let s = sim.summary();
    assert_eq!(s.breakthrough_time_s, Some(h.time_s));
    assert_eq!(s.hydraulic_breakthrough_time_s, Some(h.time_s));
    assert_eq!(s.bond_breakthrough_time_s, Some(b.time_s));
    assert!(
        s.pressure_caps.is_some_and(|n| n > 0),
        "{:?}",
        s.pressure_caps
    );
}

/// `time.linear_solver = "cholesky"` solves the same backward-Euler steps as the default PCG:
/// both stop on the same exact EOS residual (≤ 10 Pa + 1e-5·P), so over 300 steps of the
/// ramp the VP pressures agree to 1e-4 of the slot pressure (two tolerances per step,
/// accumulated, well below the 90 MPa scale) and the masses injected to 1e-4 relative.
#[test]
fn cholesky_and_pcg_solve_the_same_steps() {
    let run = |solver: &str| {
        let extra = drive("1e-5").replace(
            "flow_scheme = \"implicit\"\n",
            &format!("flow_scheme = \"implicit\"\nlinear_solver = \"{solver}\"\n"),
        );
        let mut sim = Simulation::from_scene(&scene(&extra)).unwrap();
        while sim.coupled().is_none() {
            sim.step().unwrap();
        }
        for _ in 0..300 {
            sim.step().unwrap();
        }
        let c = sim.coupled().unwrap();
        let st = c.flow_state();
        (
            st.pressure.clone(),
            st.injected_q + st.injected_p,
            c.remeshes(),
        )
    };
    let (p_pcg, inj_pcg, r_pcg) = run("pcg");
    let (p_chol, inj_chol, r_chol) = run("cholesky");
    assert_eq!(r_pcg, r_chol, "remeshes");
    assert_eq!(p_pcg.len(), p_chol.len());
    let worst = p_pcg
        .iter()
        .zip(&p_chol)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f64, f64::max);
    assert!(
        worst <= 1e-4 * 90e6,
        "largest pressure difference {worst:e} Pa"
    );
    // Different solvers stop at different iterates: bit-identical results would mean the key
    // was ignored.
    assert!(
        worst > 0.0,
        "bit-identical pressures: linear_solver ignored?"
    );
    assert!(inj_pcg > 0.0);
    assert!(
        ((inj_chol - inj_pcg) / inj_pcg).abs() <= 1e-4,
        "injected {inj_pcg:e} vs {inj_chol:e} kg"
    );
}
