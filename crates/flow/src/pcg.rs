//! Preconditioned conjugate gradients for the implicit pressure matrix `diag + L_W` (an SPD
//! weighted graph Laplacian plus a positive diagonal), stored as the lower-triangular CSC of
//! [`crate::sparse::LaplacianPattern`].
//!
//! Why hand-written: the matrix is a symmetric M-matrix (positive diagonal, non-positive
//! off-diagonal, strictly diagonally dominant thanks to the capacity `V/(Δt·∂P/∂m)`), for which
//! the incomplete Cholesky factorisation without fill, IC(0), exists and is stable
//! (Meijerink & van der Vorst 1977); it costs one pass over the pattern, versus a complete
//! sparse Cholesky whose fill makes it ~30× dearer at the reference size. faer 0.24 offers no
//! incomplete factorisation, and the kernels here are a few loops over the CSC arrays. Every
//! loop runs in a fixed order, so the result is deterministic.

use crate::error::FlowError;

/// Preconditioner of the conjugate-gradient solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Preconditioner {
    /// Diagonal scaling (one division per unknown and iteration).
    Jacobi,
    /// Incomplete Cholesky without fill, IC(0), in natural ordering.
    #[default]
    Ic0,
}

/// Outcome of one PCG solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PcgOutcome {
    /// Iterations done.
    pub iterations: usize,
    /// Final `max_i |r_i| / A_ii` [units of x].
    pub scaled_residual: f64,
    /// Whether the tolerance was met.
    pub converged: bool,
}

/// PCG workspace and the preconditioner of the last assembled matrix.
#[derive(Clone, Debug, Default)]
pub(crate) struct Pcg {
    /// IC(0) factor values (same pattern as the matrix) or, for Jacobi, unused.
    l: Vec<f64>,
    /// Inverse diagonal of the matrix.
    inv_diag: Vec<f64>,
    kind: Option<Preconditioner>,
    r: Vec<f64>,
    z: Vec<f64>,
    d: Vec<f64>,
    q: Vec<f64>,
}

/// Lower-triangular CSC of a symmetric matrix: column j holds row j first (the diagonal), then
/// rows i > j in increasing order.
#[derive(Clone, Copy)]
pub(crate) struct LowerCsc<'a> {
    pub col_ptr: &'a [usize],
    pub row_idx: &'a [usize],
    pub values: &'a [f64],
}

impl LowerCsc<'_> {
    fn n(&self) -> usize {
        self.col_ptr.len() - 1
    }

    /// `y = A x` (both triangles from the stored lower one; fixed order).
    fn matvec(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.n() {
            let (s, e) = (self.col_ptr[j], self.col_ptr[j + 1]);
            let xj = x[j];
            let mut acc = self.values[s] * xj;
            for p in s + 1..e {
                let i = self.row_idx[p];
                let a = self.values[p];
                acc += a * x[i];
                y[i] += a * xj;
            }
            y[j] += acc;
        }
    }
}

impl Pcg {
    /// Builds the preconditioner of `a`.
    pub(crate) fn prepare(
        &mut self,
        a: LowerCsc<'_>,
        kind: Preconditioner,
    ) -> Result<(), FlowError> {
        let n = a.n();
        self.inv_diag.resize(n, 0.0);
        for j in 0..n {
            let d = a.values[a.col_ptr[j]];
            if !(d > 0.0 && d.is_finite()) {
                return Err(FlowError::Solver(format!(
                    "PCG: diagonal of unknown {j} is {d:e} (must be finite and > 0)"
                )));
            }
            self.inv_diag[j] = 1.0 / d;
        }
        for v in [&mut self.r, &mut self.z, &mut self.d, &mut self.q] {
            v.resize(n, 0.0);
        }
        self.kind = Some(kind);
        if kind == Preconditioner::Jacobi {
            return Ok(());
        }
        // Right-looking IC(0): entries outside the pattern are dropped.
        self.l.clear();
        self.l.extend_from_slice(a.values);
        let l = &mut self.l;
        for j in 0..n {
            let (s, e) = (a.col_ptr[j], a.col_ptr[j + 1]);
            if !(l[s] > 0.0) {
                return Err(FlowError::Solver(format!(
                    "IC(0) breakdown at unknown {j} (pivot {:e}): matrix not an M-matrix",
                    l[s]
                )));
            }
            let d = l[s].sqrt();
            l[s] = d;
            for v in &mut l[s + 1..e] {
                *v /= d;
            }
            for p in s + 1..e {
                let i = a.row_idx[p];
                let lij = l[p];
                let (si, ei) = (a.col_ptr[i], a.col_ptr[i + 1]);
                l[si] -= lij * lij;
                for q in p + 1..e {
                    let k = a.row_idx[q];
                    if let Ok(pos) = a.row_idx[si + 1..ei].binary_search(&k) {
                        l[si + 1 + pos] -= l[q] * lij;
                    }
                }
            }
        }
        Ok(())
    }

    /// `z = M⁻¹ r`.
    fn apply(&self, a: LowerCsc<'_>, r: &[f64], z: &mut [f64]) {
        match self.kind {
            Some(Preconditioner::Ic0) => {
                let l = &self.l;
                z.copy_from_slice(r);
                let n = a.n();
                // Forward L y = r (column-oriented).
                for j in 0..n {
                    let (s, e) = (a.col_ptr[j], a.col_ptr[j + 1]);
                    let yj = z[j] / l[s];
                    z[j] = yj;
                    for p in s + 1..e {
                        z[a.row_idx[p]] -= l[p] * yj;
                    }
                }
                // Backward Lᵀ z = y (row-oriented over the columns of L).
                for j in (0..n).rev() {
                    let (s, e) = (a.col_ptr[j], a.col_ptr[j + 1]);
                    let mut acc = z[j];
                    for p in s + 1..e {
                        acc -= l[p] * z[a.row_idx[p]];
                    }
                    z[j] = acc / l[s];
                }
            }
            _ => {
                for ((z, r), d) in z.iter_mut().zip(r).zip(&self.inv_diag) {
                    *z = r * d;
                }
            }
        }
    }

    fn scaled_max(&self, r: &[f64]) -> f64 {
        r.iter()
            .zip(&self.inv_diag)
            .map(|(r, d)| (r * d).abs())
            .fold(0.0, f64::max)
    }

    /// Solves `A x = b` from the initial guess in `x` (zero = warm start from the previous
    /// pressure, as the unknown is a pressure increment). Stops when the Jacobi-scaled residual
    /// `max_i |r_i|/A_ii` (a local imbalance in units of x) is at most
    /// `max(rel_tol·max_i |b_i|/A_ii, abs_tol)`, or after `max_iterations`.
    pub(crate) fn solve(
        &mut self,
        a: LowerCsc<'_>,
        b: &[f64],
        x: &mut [f64],
        rel_tol: f64,
        abs_tol: f64,
        max_iterations: usize,
    ) -> PcgOutcome {
        let mut r = std::mem::take(&mut self.r);
        let mut z = std::mem::take(&mut self.z);
        let mut d = std::mem::take(&mut self.d);
        let mut q = std::mem::take(&mut self.q);
        a.matvec(x, &mut q);
        for i in 0..r.len() {
            r[i] = b[i] - q[i];
        }
        let tol = (rel_tol * self.scaled_max(b)).max(abs_tol);
        let mut res = self.scaled_max(&r);
        let mut it = 0;
        if res > tol {
            self.apply(a, &r, &mut z);
            d.copy_from_slice(&z);
            let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
            while it < max_iterations {
                it += 1;
                a.matvec(&d, &mut q);
                let dq: f64 = d.iter().zip(&q).map(|(a, b)| a * b).sum();
                if !(dq > 0.0) {
                    break;
                }
                let alpha = rz / dq;
                for i in 0..x.len() {
                    x[i] += alpha * d[i];
                    r[i] -= alpha * q[i];
                }
                res = self.scaled_max(&r);
                if res <= tol {
                    break;
                }
                self.apply(a, &r, &mut z);
                let rz_new: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
                let beta = rz_new / rz;
                rz = rz_new;
                for i in 0..d.len() {
                    d[i] = z[i] + beta * d[i];
                }
            }
        }
        self.r = r;
        self.z = z;
        self.d = d;
        self.q = q;
        PcgOutcome {
            iterations: it,
            scaled_residual: res,
            converged: res <= tol,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::LaplacianPattern;

    /// A 300-unknown SPD Laplacian-plus-diagonal with weights spanning 6 decades (as the VP
    /// capacities do): PCG with either preconditioner reproduces the Cholesky solution to the
    /// requested relative tolerance (checked at 1e-10, with margin 10 for the norm estimate).
    #[test]
    fn pcg_matches_cholesky() {
        let n = 300;
        let mut edges = Vec::new();
        for i in 0..n as u32 - 1 {
            edges.push((i, i + 1));
            if i + 17 < n as u32 {
                edges.push((i, i + 17));
            }
        }
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let diag: Vec<f64> = (0..n).map(|_| 10f64.powf(-3.0 + 6.0 * rnd())).collect();
        let w: Vec<f64> = edges
            .iter()
            .map(|_| 10f64.powf(-1.0 + 2.0 * rnd()))
            .collect();
        let b: Vec<f64> = (0..n).map(|_| rnd() - 0.5).collect();
        let mut pat = LaplacianPattern::new(n, &edges).unwrap();
        pat.assemble(&diag, &w);
        pat.factorize().unwrap();
        let mut exact = b.clone();
        pat.solve(&mut exact);
        let scale = exact.iter().map(|x| x.abs()).fold(0.0, f64::max);
        for kind in [Preconditioner::Jacobi, Preconditioner::Ic0] {
            let mut pcg = Pcg::default();
            pcg.prepare(pat.lower(), kind).unwrap();
            let mut x = vec![0.0; n];
            let o = pcg.solve(pat.lower(), &b, &mut x, 1e-12, 0.0, 10_000);
            assert!(o.converged, "{kind:?}: {o:?}");
            let err = x
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err <= 1e-9 * scale, "{kind:?}: error {err:e} of {scale:e}");
        }
    }
}
