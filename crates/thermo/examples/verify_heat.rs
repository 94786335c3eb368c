//! Verification data for `docs/verification.md` (heat section): the bonded granular bar against
//! the analytical series solution, error against time and against resolution. Writes CSV files
//! into the directory given as the first argument (default `target/verify_heat`);
//! `scripts/verify_heat.py` runs this and plots them.

use std::fmt::Write as _;
use std::fs;
use std::path::PathBuf;

use thermo::synthetic::bar::{analytical_temperature, granular_bar, BarSpec, GranularBar};
use thermo::{
    grain_mean_temperature, ConstantProperties, HeatOptions, HeatSolver, OwnedFluxes, ThermalState,
    ValidGraph, ROCK_CONDUCTIVITY, ROCK_RHO_CP,
};

const T0: f64 = 343.15;
const T1: f64 = 277.15;
/// Bar length \[m\] (kept fixed while the grain count varies).
const LENGTH: f64 = 0.018;

fn spec(n_grains: usize, n_arc: usize) -> BarSpec {
    // Spacing s = 1.8 R: overlap 0.2 R, near the reference specimen's mean 0.18 R_min.
    let spacing = LENGTH / n_grains as f64;
    BarSpec {
        n_grains,
        radius: spacing / 1.8,
        spacing,
        n_arc,
        thickness: 2.6e-3,
        rho_cp: ROCK_RHO_CP,
        conductivity: ROCK_CONDUCTIVITY,
        t_ref: 273.15,
        t_left: T1,
    }
}

/// Run the bar to each dimensionless time `τ = D t / ℓ²` and return (τ, max error, grain temps).
fn run(bar: &GranularBar, taus: &[f64]) -> Vec<(f64, f64, Vec<f64>)> {
    let g = &ValidGraph::new(bar.graph.clone()).unwrap();
    let props = ConstantProperties;
    let mut state = ThermalState::uniform(g, &props, vec![], vec![], T0, T0).expect("state");
    let fluxes = OwnedFluxes::stagnant(g, 1.0);
    let mut solver = HeatSolver::new(HeatOptions::default()).expect("options");
    let limit = solver
        .limits(g, &props, &state, &fluxes.view(), 1.0)
        .expect("limits")
        .combined;
    let dt = 0.9 * limit;
    let mut out = Vec::new();
    for &tau in taus {
        let t_end = tau * bar.length * bar.length / bar.diffusivity;
        while state.time < t_end {
            let step = dt.min(t_end - state.time);
            solver
                .step(g, &props, &mut state, &fluxes.view(), step)
                .expect("step");
        }
        let tg = grain_mean_temperature(g, &state).expect("grain means");
        let err = tg
            .iter()
            .zip(&bar.centre_x)
            .map(|(t, &x)| {
                let ta = analytical_temperature(x, state.time, bar.length, bar.diffusivity, T0, T1);
                (t - ta).abs() / (T0 - T1)
            })
            .fold(0.0, f64::max);
        out.push((tau, err, tg));
    }
    out
}

fn main() {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or("target/verify_heat".into()),
    );
    fs::create_dir_all(&dir).expect("output directory");
    let taus = [0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.8];

    // Error against time, and profiles, for three grain counts.
    let mut err_time = String::from("n_grains,n_arc,tau,max_error\n");
    let mut profiles = String::from("n_grains,tau,x_over_l,t_grain,t_analytical\n");
    let mut err_res = String::from("n_grains,n_arc,cells,diffusivity,max_error_tau0.1\n");
    for &n in &[5usize, 10, 20, 40] {
        let bar = granular_bar(&spec(n, 6));
        let res = run(&bar, &taus);
        for (tau, err, tg) in &res {
            writeln!(err_time, "{n},6,{tau},{err:e}").unwrap();
            if [0.02, 0.1, 0.5].contains(tau) {
                for (t, &x) in tg.iter().zip(&bar.centre_x) {
                    let time = tau * bar.length * bar.length / bar.diffusivity;
                    let ta = analytical_temperature(x, time, bar.length, bar.diffusivity, T0, T1);
                    writeln!(profiles, "{n},{tau},{},{t},{ta}", x / bar.length).unwrap();
                }
            }
        }
        let e01 = res.iter().find(|r| r.0 == 0.1).unwrap().1;
        writeln!(
            err_res,
            "{n},6,{},{:e},{e01:e}",
            bar.graph.n_solid(),
            bar.diffusivity
        )
        .unwrap();
        println!(
            "n_grains {n:3}: D = {:.4e} m²/s, errors {:?}",
            bar.diffusivity,
            res.iter()
                .map(|r| format!("{:.2e}", r.1))
                .collect::<Vec<_>>()
        );
    }
    // Error against triangles per grain at 20 grains.
    for &m in &[1usize, 2, 4, 8, 16] {
        let bar = granular_bar(&spec(20, m));
        let res = run(&bar, &[0.1]);
        writeln!(
            err_res,
            "20,{m},{},{:e},{:e}",
            bar.graph.n_solid(),
            bar.diffusivity,
            res[0].1
        )
        .unwrap();
        println!(
            "n_arc {m:2}: D = {:.4e} m²/s, error(τ=0.1) {:.2e}",
            bar.diffusivity, res[0].1
        );
    }
    fs::write(dir.join("bar_error_time.csv"), err_time).unwrap();
    fs::write(dir.join("bar_profiles.csv"), profiles).unwrap();
    fs::write(dir.join("bar_error_resolution.csv"), err_res).unwrap();
}
