//! Shared helpers of the heat tests (included with `mod common;`).
#![allow(dead_code)]

use thermo::synthetic::bar::{granular_bar, BarSpec, GranularBar};
use thermo::{ROCK_CONDUCTIVITY, ROCK_RHO_CP};

/// Initial rock temperature of the paper's gas-content study (Section 5.3) \[K\].
pub const T_ROCK: f64 = 343.15;
/// Injected water temperature \[K\].
pub const T_INJ: f64 = 277.15;

/// A bar of `n` grains over a fixed length of 18 mm, spacing `s = 1.8 R` (overlap 0.2 R).
pub fn bar(n: usize, n_arc: usize) -> GranularBar {
    let spacing = 0.018 / n as f64;
    granular_bar(&BarSpec {
        n_grains: n,
        radius: spacing / 1.8,
        spacing,
        n_arc,
        thickness: 2.6e-3,
        rho_cp: ROCK_RHO_CP,
        conductivity: ROCK_CONDUCTIVITY,
        t_ref: 273.15,
        t_left: T_INJ,
    })
}
