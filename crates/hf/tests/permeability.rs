//! The rigid permeability test (spec §3.3, Eq. 55) on a small real specimen: the steady solve
//! balances, and κ scales as h³ when every aperture doubles.

use std::path::Path;

use hf::{Scene, Simulation, StageKind, Stop, StopReason};

/// 6 × 6 mm, confined to 20 MPa like the reference, then frozen.
fn scene(beta: f64, gamma: f64) -> Scene {
    let text = format!(
        r#"
[specimen]
width = 0.006
height = 0.006
seed = 3

[walls]
p1 = 20e6
p2 = 20e6

[network]
beta = {beta}
gamma = {gamma}

[permeability]
p_bottom = 16e6
p_top = 15e6
"#
    );
    Scene::from_toml(&text, "perm.toml", Path::new(".")).unwrap()
}

fn run(beta: f64, gamma: f64) -> hf::permeability::PermeabilityResult {
    let mut sim = Simulation::from_scene(&scene(beta, gamma)).unwrap();
    assert_eq!(sim.stages(), &[StageKind::Confine, StageKind::Permeability]);
    let r = sim
        .run_until(Stop::StagesDone { max_steps: 200_000 })
        .unwrap();
    assert_eq!(r, StopReason::Completed);
    sim.permeability()
        .cloned()
        .expect("the permeability stage ran")
}

#[test]
fn steady_solve_balances_and_kappa_scales_with_aperture_cubed() {
    let base = run(0.22, 0.008);
    // Mass balance of the steady state: inflow = outflow. 1e-9 relative is round-off for
    // ~10^3 flows of one sign summed (refined solve; the direct one alone gives ~1e-5, see
    // steady_refine.rs).
    assert!(base.imbalance <= 1e-9, "imbalance {:e}", base.imbalance);
    assert!(base.permeability_m2 > 0.0 && base.permeability_m2.is_finite());
    assert!(base.connected_vps > 0 && base.links > 0);
    // Doubling β (Eq. 8) and γ (Eq. 9, and the wall links) doubles every aperture exactly, so
    // every conductance h³ is ×8 and so is κ; the same specimen (same seed, deterministic
    // preparation). Tolerance 1e-9: the solves are scale-invariant up to round-off.
    let double = run(0.44, 0.016);
    assert!(double.imbalance <= 1e-9, "imbalance {:e}", double.imbalance);
    assert_eq!(base.vps, double.vps);
    let ratio = double.permeability_m2 / base.permeability_m2;
    assert!((ratio / 8.0 - 1.0).abs() <= 1e-9, "ratio {ratio}");
}

#[test]
fn bad_permeability_sections_name_the_field() {
    let bad = [
        (
            "[permeability]\np_top = 1e6\np_bottom = 1e6\n",
            "permeability.p_top",
        ),
        (
            "[permeability]\np_top = -1.0\np_bottom = 1e6\n",
            "permeability.p_top",
        ),
        ("[network]\nbeta = -0.2\n", "network.beta"),
        ("[network]\nh0 = 1e-9\n", "network.h0"),
        ("[network]\nn_seg = 2\n", "network.n_seg"),
        ("[fluid]\nmu_liquid = 0.0\n", "fluid.mu_liquid"),
        ("[fluid]\nmu_gas = -1e-5\n", "fluid.mu_gas"),
        ("[fluid]\nviscosity = 1e-3\n", "fluid"),
    ];
    for (section, field) in bad {
        let text = format!(
            "[specimen]\nwidth = 0.006\nheight = 0.006\n[walls]\np1 = 1e6\np2 = 1e6\n{section}"
        );
        let e = Scene::from_toml(&text, "bad.toml", Path::new("."))
            .expect_err(section)
            .to_string();
        assert!(e.contains(field), "{section}: {e}");
    }
}
