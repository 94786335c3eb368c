//! Backward-Euler conduction: the SPD system `(C¹/Δt + ΣG) θ_i − Σ_j G_ij θ_j = E/Δt + adv + G_b θ_b`
//! (θ = T − T_ref) solved matrix-free by Jacobi-preconditioned conjugate gradients.
//!
//! Hand-written rather than a sparse factorisation (faer): the matrix values change every step
//! (heat capacities follow the VP masses, `λ_eff` the liquid fraction, S2S areas the apertures),
//! the system is strongly diagonally dominant at the steps the coupling uses, so CG converges in
//! a few iterations warm-started from the old temperatures, and a serial CG with fixed-order dot
//! products is deterministic. Energy conservation does not depend on the solve accuracy: the step
//! recomputes the face fluxes from the solution, which are antisymmetric.

use crate::coefficients::Coefficients;
use crate::error::ThermoError;
use crate::graph::{CellSide, ThermalGraph};

/// Work vectors of the CG solve over `[VPs | solid cells]`.
#[derive(Debug, Clone, Default)]
pub(crate) struct ImplicitSystem {
    pub diag: Vec<f64>,
    /// `Δt/C_i` (or `1/diag_i` for a cell without capacity): turns a residual \[W\] into the
    /// temperature error \[K\] that the conservative energy update would make from it.
    pub weight: Vec<f64>,
    pub rhs: Vec<f64>,
    pub x: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    ap: Vec<f64>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl ImplicitSystem {
    /// Size the vectors for `n` unknowns. No zeroing: the caller writes every entry of `diag`,
    /// `weight`, `rhs` and `x` before [`ImplicitSystem::add_conduction`] adds to them, and
    /// [`ImplicitSystem::solve`] writes `r`, `z`, `p`, `ap` before reading them.
    pub fn reset(&mut self, n: usize) {
        for v in [
            &mut self.diag,
            &mut self.weight,
            &mut self.rhs,
            &mut self.x,
            &mut self.r,
            &mut self.z,
            &mut self.p,
            &mut self.ap,
        ] {
            v.resize(n, 0.0);
        }
    }

    /// Add the conductances to the diagonal and the Dirichlet terms to the right-hand side.
    pub fn add_conduction(&mut self, graph: &ThermalGraph, c: &Coefficients) {
        let nf = graph.n_fluid;
        for i in 0..nf {
            self.diag[i] += c.gsum_fluid[i];
        }
        for j in 0..graph.n_solid() {
            self.diag[nf + j] += c.gsum_solid[j];
        }
        let d = &graph.dirichlet;
        for k in 0..d.cell.len() {
            let i = d.cell[k] as usize;
            let row = match d.side[k] {
                CellSide::Fluid => i,
                CellSide::Solid => nf + i,
            };
            self.rhs[row] += c.g_dirichlet[k] * (d.temperature[k] - graph.t_ref);
        }
    }

    /// `y = A x` for the conduction operator (diagonal in `self.diag`).
    fn apply(&self, graph: &ThermalGraph, c: &Coefficients, x: &[f64], y: &mut [f64]) {
        let nf = graph.n_fluid;
        for i in 0..x.len() {
            y[i] = self.diag[i] * x[i];
        }
        let ch = &graph.channels;
        for k in 0..ch.a.len() {
            let (a, b) = (ch.a[k] as usize, ch.b[k] as usize);
            let g = c.g_channel[k];
            y[a] -= g * x[b];
            y[b] -= g * x[a];
        }
        let sf = &graph.solid_faces;
        for k in 0..sf.a.len() {
            let (a, b) = (nf + sf.a[k] as usize, nf + sf.b[k] as usize);
            let g = c.g_solid_face[k];
            y[a] -= g * x[b];
            y[b] -= g * x[a];
        }
        let ex = &graph.exchange;
        for k in 0..ex.solid.len() {
            let (s, f) = (nf + ex.solid[k] as usize, ex.fluid[k] as usize);
            let g = c.g_exchange[k];
            y[s] -= g * x[f];
            y[f] -= g * x[s];
        }
    }

    /// Largest `|r_i|·weight_i` \[K\].
    fn temperature_residual(&self) -> f64 {
        self.r
            .iter()
            .zip(&self.weight)
            .map(|(r, w)| (r * w).abs())
            .fold(0.0, f64::max)
    }

    /// Solve `A x = rhs` from the initial guess in `self.x` until `max_i |r_i|·Δt/C_i` is below
    /// `tolerance` \[K\]; returns the iterations used. The criterion is in kelvin because the step
    /// then updates energy conservatively from the fluxes of `x`, so `T = E/C` differs from `x`
    /// by exactly `r_i·Δt/C_i`.
    pub fn solve(
        &mut self,
        graph: &ThermalGraph,
        c: &Coefficients,
        tolerance: f64,
        max_iterations: usize,
    ) -> Result<usize, ThermoError> {
        let n = self.x.len();
        let mut ap = std::mem::take(&mut self.ap);
        self.apply(graph, c, &self.x, &mut ap);
        for i in 0..n {
            self.r[i] = self.rhs[i] - ap[i];
            self.z[i] = self.r[i] / self.diag[i];
        }
        self.p.copy_from_slice(&self.z);
        let mut rz = dot(&self.r, &self.z);
        let mut res = self.temperature_residual();
        let mut it = 0;
        while res > tolerance {
            if it == max_iterations {
                self.ap = ap;
                return Err(ThermoError::SolverNotConverged {
                    iterations: it,
                    residual: res,
                    tolerance,
                });
            }
            it += 1;
            self.apply(graph, c, &self.p, &mut ap);
            let pap = dot(&self.p, &ap);
            if pap.is_nan() || pap <= 0.0 {
                // A is SPD by construction: a non-positive curvature is round-off breakdown.
                self.ap = ap;
                return Err(ThermoError::SolverNotConverged {
                    iterations: it,
                    residual: res,
                    tolerance,
                });
            }
            let alpha = rz / pap;
            for i in 0..n {
                self.x[i] += alpha * self.p[i];
                self.r[i] -= alpha * ap[i];
                self.z[i] = self.r[i] / self.diag[i];
            }
            let rz_new = dot(&self.r, &self.z);
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 0..n {
                self.p[i] = self.z[i] + beta * self.p[i];
            }
            res = self.temperature_residual();
        }
        self.ap = ap;
        Ok(it)
    }
}
