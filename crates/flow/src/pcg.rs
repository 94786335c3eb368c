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
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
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
    /// IC(0) factor values in the matrix's CSC slots (strictly lower part used).
    l: Vec<f64>,
    /// IC(0) strictly lower values in row-wise order (`LowerCsc::t_*`).
    lt: Vec<f64>,
    /// Inverse IC(0) diagonal.
    inv_l: Vec<f64>,
    /// Matrix strictly lower values in row-wise order (for the gather-only matvec).
    at: Vec<f64>,
    /// Inverse diagonal of the matrix.
    inv_diag: Vec<f64>,
    kind: Option<Preconditioner>,
    /// ELL values: matrix lower/upper off-diagonals and diagonal, IC(0) lower/upper.
    e_alo: Vec<f64>,
    e_aup: Vec<f64>,
    e_diag: Vec<f64>,
    e_llo: Vec<f64>,
    e_lup: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    d: Vec<f64>,
    q: Vec<f64>,
}

/// Padded row-wise (ELLPACK) index of the off-diagonal entries: every row has exactly `k`
/// lower (`j < i`) and `k` upper (`j > i`) slots, padding pointing at the row itself with a
/// zero value. VPs of a triangulation have at most 3 channels, so `k` is 2–3 and the kernels
/// run fixed-length, unrolled inner loops instead of per-row loop set-up (which dominated the
/// CSR kernels at ~1.5 entries per row).
#[derive(Clone, Debug)]
pub(crate) struct EllIndex {
    k: usize,
    lo_col: Vec<usize>,
    lo_slot: Vec<usize>,
    up_col: Vec<usize>,
    up_slot: Vec<usize>,
}

/// Largest padded width handled by the ELL kernels (wider rows use the CSR kernels).
const ELL_MAX: usize = 8;

impl EllIndex {
    /// Builds the index, or `None` if a row has more than [`ELL_MAX`] lower or upper entries.
    pub(crate) fn new(
        n: usize,
        col_ptr: &[usize],
        row_idx: &[usize],
        t_ptr: &[usize],
        t_col: &[usize],
        t_slot: &[usize],
    ) -> Option<Self> {
        let kmax = (0..n)
            .map(|i| (t_ptr[i + 1] - t_ptr[i]).max(col_ptr[i + 1] - col_ptr[i] - 1))
            .max()
            .unwrap_or(0);
        let k = match kmax {
            0..=2 => 2,
            3 => 3,
            4 => 4,
            5..=ELL_MAX => ELL_MAX,
            _ => return None,
        };
        let pad = usize::MAX;
        let mut e = Self {
            k,
            lo_col: (0..n * k).map(|x| x / k).collect(),
            lo_slot: vec![pad; n * k],
            up_col: (0..n * k).map(|x| x / k).collect(),
            up_slot: vec![pad; n * k],
        };
        for i in 0..n {
            for (m, p) in (t_ptr[i]..t_ptr[i + 1]).enumerate() {
                e.lo_col[i * k + m] = t_col[p];
                e.lo_slot[i * k + m] = t_slot[p];
            }
            for (m, p) in (col_ptr[i] + 1..col_ptr[i + 1]).enumerate() {
                e.up_col[i * k + m] = row_idx[p];
                e.up_slot[i * k + m] = p;
            }
        }
        Some(e)
    }
}

/// The IC(0) elimination of a pattern, resolved once per pattern: for column j, in the order
/// the right-looking elimination performs them, the updates `l[target] −= l[q]·l[p]` (p, q
/// slots of column j; the diagonal update of row i has `q = p`). The numeric IC(0) is then
/// one pass over this list, without the per-pair binary search of the pattern (which cost
/// ≈ 280 instructions per unknown at the reference size).
#[derive(Clone, Debug, Default)]
pub(crate) struct Ic0Symbolic {
    ptr: Vec<usize>,
    target: Vec<usize>,
    p: Vec<usize>,
    q: Vec<usize>,
}

impl Ic0Symbolic {
    pub(crate) fn new(col_ptr: &[usize], row_idx: &[usize]) -> Self {
        let n = col_ptr.len() - 1;
        let mut sym = Self {
            ptr: Vec::with_capacity(n + 1),
            ..Default::default()
        };
        sym.ptr.push(0);
        for j in 0..n {
            let (s, e) = (col_ptr[j], col_ptr[j + 1]);
            for p in s + 1..e {
                let i = row_idx[p];
                let (si, ei) = (col_ptr[i], col_ptr[i + 1]);
                sym.target.push(si);
                sym.p.push(p);
                sym.q.push(p);
                for q in p + 1..e {
                    let k = row_idx[q];
                    // Updates outside the pattern are dropped (no fill).
                    if let Ok(pos) = row_idx[si + 1..ei].binary_search(&k) {
                        sym.target.push(si + 1 + pos);
                        sym.p.push(p);
                        sym.q.push(q);
                    }
                }
            }
            sym.ptr.push(sym.target.len());
        }
        sym
    }
}

/// Values of a CSC-slotted array gathered into ELL order (0 for padding).
fn gather_ell(out: &mut Vec<f64>, slots: &[usize], values: &[f64]) {
    out.clear();
    out.extend(
        slots
            .iter()
            .map(|&p| if p == usize::MAX { 0.0 } else { values[p] }),
    );
}

/// Lower-triangular CSC of a symmetric matrix: column j holds row j first (the diagonal), then
/// rows i > j in increasing order; plus a row-wise index of the strictly lower part.
#[derive(Clone, Copy)]
pub(crate) struct LowerCsc<'a> {
    pub col_ptr: &'a [usize],
    pub row_idx: &'a [usize],
    pub t_ptr: &'a [usize],
    pub t_col: &'a [usize],
    pub t_slot: &'a [usize],
    pub ell: Option<&'a EllIndex>,
    pub ic0: &'a Ic0Symbolic,
    pub values: &'a [f64],
}

impl LowerCsc<'_> {
    fn n(&self) -> usize {
        self.col_ptr.len() - 1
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
        if a.ell.is_none() {
            self.at.clear();
            self.at.extend(a.t_slot.iter().map(|&p| a.values[p]));
        }
        if let Some(e) = a.ell {
            gather_ell(&mut self.e_alo, &e.lo_slot, a.values);
            gather_ell(&mut self.e_aup, &e.up_slot, a.values);
            self.e_diag.clear();
            self.e_diag
                .extend(a.col_ptr[..n].iter().map(|&s| a.values[s]));
        }
        if kind == Preconditioner::Jacobi {
            return Ok(());
        }
        // Right-looking IC(0): updates outside the pattern are dropped.
        self.l.clear();
        self.l.extend_from_slice(a.values);
        let l = &mut self.l;
        let sym = a.ic0;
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
            let (us, ue) = (sym.ptr[j], sym.ptr[j + 1]);
            for ((&t, &p), &q) in sym.target[us..ue]
                .iter()
                .zip(&sym.p[us..ue])
                .zip(&sym.q[us..ue])
            {
                l[t] -= l[q] * l[p];
            }
        }
        self.inv_l.clear();
        self.inv_l
            .extend(a.col_ptr[..n].iter().map(|&s| 1.0 / self.l[s]));
        if let Some(e) = a.ell {
            gather_ell(&mut self.e_llo, &e.lo_slot, &self.l);
            gather_ell(&mut self.e_lup, &e.up_slot, &self.l);
        } else {
            self.lt.clear();
            self.lt.extend(a.t_slot.iter().map(|&p| self.l[p]));
        }
        Ok(())
    }

    /// Takes a new diagonal of the matrix (same off-diagonals) and keeps the preconditioner
    /// built by [`Pcg::prepare`]: any SPD preconditioner leaves the CG answer to its tolerance
    /// unchanged, and within one implicit step the capacities move little, so rebuilding
    /// IC(0) at every EOS iteration (≈ 260 instructions per unknown) bought almost nothing.
    pub(crate) fn refresh_diagonal(&mut self, a: LowerCsc<'_>) -> Result<(), FlowError> {
        let n = a.n();
        for j in 0..n {
            let d = a.values[a.col_ptr[j]];
            if !(d > 0.0 && d.is_finite()) {
                return Err(FlowError::Solver(format!(
                    "PCG: diagonal of unknown {j} is {d:e} (must be finite and > 0)"
                )));
            }
            self.inv_diag[j] = 1.0 / d;
        }
        if a.ell.is_some() {
            self.e_diag.clear();
            self.e_diag
                .extend(a.col_ptr[..n].iter().map(|&s| a.values[s]));
        }
        Ok(())
    }

    /// Takes new matrix values on the same pattern (diagonal and off-diagonals) and keeps the
    /// preconditioner built by [`Pcg::prepare`], which stays SPD and so still a valid
    /// preconditioner (the implicit scheme's conductances change only where a flow reversed).
    pub(crate) fn refresh_values(&mut self, a: LowerCsc<'_>) -> Result<(), FlowError> {
        self.refresh_diagonal(a)?;
        if let Some(e) = a.ell {
            gather_ell(&mut self.e_alo, &e.lo_slot, a.values);
            gather_ell(&mut self.e_aup, &e.up_slot, a.values);
        } else {
            self.at.clear();
            self.at.extend(a.t_slot.iter().map(|&p| a.values[p]));
        }
        Ok(())
    }

    /// `y = A x`, row by row (gathers only; fixed order).
    fn matvec(&self, a: LowerCsc<'_>, x: &[f64], y: &mut [f64]) {
        match a.ell.map(|e| e.k) {
            Some(2) => return self.matvec_ell::<2>(a.ell.unwrap(), x, y),
            Some(3) => return self.matvec_ell::<3>(a.ell.unwrap(), x, y),
            Some(4) => return self.matvec_ell::<4>(a.ell.unwrap(), x, y),
            Some(ELL_MAX) => return self.matvec_ell::<ELL_MAX>(a.ell.unwrap(), x, y),
            _ => {}
        }
        for (i, yi) in y.iter_mut().enumerate() {
            let (s, e) = (a.col_ptr[i], a.col_ptr[i + 1]);
            let mut acc = a.values[s] * x[i];
            for (&r, &v) in a.row_idx[s + 1..e].iter().zip(&a.values[s + 1..e]) {
                acc += v * x[r];
            }
            let (ts, te) = (a.t_ptr[i], a.t_ptr[i + 1]);
            for (&c, &v) in a.t_col[ts..te].iter().zip(&self.at[ts..te]) {
                acc += v * x[c];
            }
            *yi = acc;
        }
    }

    /// `y = A x` with the ELL index of width `K` (same sums as the CSR kernel, other order).
    fn matvec_ell<const K: usize>(&self, e: &EllIndex, x: &[f64], y: &mut [f64]) {
        let rows = y
            .iter_mut()
            .zip(x)
            .zip(&self.e_diag)
            .zip(e.lo_col.chunks_exact(K).zip(self.e_alo.chunks_exact(K)))
            .zip(e.up_col.chunks_exact(K).zip(self.e_aup.chunks_exact(K)));
        for ((((yi, &xi), &d), (lc, lv)), (uc, uv)) in rows {
            let mut acc = d * xi;
            for k in 0..K {
                acc += lv[k] * x[lc[k]];
            }
            for k in 0..K {
                acc += uv[k] * x[uc[k]];
            }
            *yi = acc;
        }
    }

    /// IC(0) solve `z = (L Lᵀ)⁻¹ r` with the ELL index of width `K`.
    fn ic0_ell<const K: usize>(&self, e: &EllIndex, r: &[f64], z: &mut [f64]) {
        let n = r.len();
        for i in 0..n {
            let (lc, lv) = (
                &e.lo_col[i * K..(i + 1) * K],
                &self.e_llo[i * K..(i + 1) * K],
            );
            let mut acc = r[i];
            for k in 0..K {
                // Padding points at row i itself with value 0 (z[i] is finite: the previous
                // solve's result or zero).
                acc -= lv[k] * z[lc[k]];
            }
            z[i] = acc * self.inv_l[i];
        }
        for j in (0..n).rev() {
            let (uc, uv) = (
                &e.up_col[j * K..(j + 1) * K],
                &self.e_lup[j * K..(j + 1) * K],
            );
            let mut acc = z[j];
            for k in 0..K {
                acc -= uv[k] * z[uc[k]];
            }
            z[j] = acc * self.inv_l[j];
        }
    }

    /// `z = M⁻¹ r`.
    fn apply(&self, a: LowerCsc<'_>, r: &[f64], z: &mut [f64]) {
        match self.kind {
            Some(Preconditioner::Ic0) if a.ell.is_some() => {
                let e = a.ell.unwrap();
                match e.k {
                    2 => self.ic0_ell::<2>(e, r, z),
                    3 => self.ic0_ell::<3>(e, r, z),
                    4 => self.ic0_ell::<4>(e, r, z),
                    _ => self.ic0_ell::<ELL_MAX>(e, r, z),
                }
            }
            Some(Preconditioner::Ic0) => {
                let n = a.n();
                // Forward L y = r, row-wise (gathers over the row index).
                for i in 0..n {
                    let (ts, te) = (a.t_ptr[i], a.t_ptr[i + 1]);
                    let mut acc = r[i];
                    for (&c, &v) in a.t_col[ts..te].iter().zip(&self.lt[ts..te]) {
                        acc -= v * z[c];
                    }
                    z[i] = acc * self.inv_l[i];
                }
                // Backward Lᵀ z = y: row j of Lᵀ is column j of L.
                for j in (0..n).rev() {
                    let (s, e) = (a.col_ptr[j], a.col_ptr[j + 1]);
                    let mut acc = z[j];
                    for (&r, &v) in a.row_idx[s + 1..e].iter().zip(&self.l[s + 1..e]) {
                        acc -= v * z[r];
                    }
                    z[j] = acc * self.inv_l[j];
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
        weighted_max(r, &self.inv_diag)
    }

    /// Solves `A x = b` from the initial guess in `x` (zero = warm start from the previous
    /// pressure, as the unknown is a pressure increment). Stops when the weighted residual
    /// `max_i |r_i|·stop_weight_i` is at most `max(rel_tol·max_i |b_i|/A_ii, abs_tol)` (the
    /// reference is the largest Jacobi estimate of x), or after `max_iterations`. With
    /// `stop_weight = None` the weights are `1/A_ii` (the Jacobi-scaled residual, a local
    /// imbalance in units of x); the implicit scheme passes `1/c_i`, the weights in which the
    /// residual is the next EOS residual (see `implicit.rs`). Weights must be > 0.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn solve(
        &mut self,
        a: LowerCsc<'_>,
        b: &[f64],
        x: &mut [f64],
        rel_tol: f64,
        abs_tol: f64,
        max_iterations: usize,
        stop_weight: Option<&[f64]>,
    ) -> PcgOutcome {
        let wts = stop_weight.unwrap_or(&self.inv_diag);
        let mut r = std::mem::take(&mut self.r);
        let mut z = std::mem::take(&mut self.z);
        let mut d = std::mem::take(&mut self.d);
        let mut q = std::mem::take(&mut self.q);
        self.matvec(a, x, &mut q);
        for ((r, b), q) in r.iter_mut().zip(b).zip(&q) {
            *r = b - q;
        }
        let tol = (rel_tol * self.scaled_max(b)).max(abs_tol);
        let mut res = weighted_max(&r, wts);
        let mut it = 0;
        if res > tol {
            self.apply(a, &r, &mut z);
            d.copy_from_slice(&z);
            let mut rz = dot(&r, &z);
            while it < max_iterations {
                it += 1;
                self.matvec(a, &d, &mut q);
                let dq = dot(&d, &q);
                if !(dq > 0.0) {
                    break;
                }
                let alpha = rz / dq;
                res = 0.0;
                for ((((x, r), d), q), w) in x.iter_mut().zip(r.iter_mut()).zip(&d).zip(&q).zip(wts)
                {
                    *x += alpha * d;
                    *r -= alpha * q;
                    res = res.max((*r * w).abs());
                }
                if res <= tol {
                    break;
                }
                self.apply(a, &r, &mut z);
                let rz_new = dot(&r, &z);
                let beta = rz_new / rz;
                rz = rz_new;
                for (d, z) in d.iter_mut().zip(&z) {
                    *d = z + beta * *d;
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

/// `max_i |r_i|·w_i`.
fn weighted_max(r: &[f64], w: &[f64]) -> f64 {
    r.iter()
        .zip(w)
        .map(|(r, w)| (r * w).abs())
        .fold(0.0, f64::max)
}

/// Dot product in index order (deterministic).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::LaplacianPattern;

    /// A 300-unknown SPD Laplacian-plus-diagonal with weights spanning 6 decades (as the VP
    /// capacities do): PCG with either preconditioner reproduces the Cholesky solution (PCG
    /// asked for 1e-12 in its scaled residual; solution checked to 1e-9 of its largest entry,
    /// leaving a factor 1000 for the condition number). Two graphs: a banded one (rows of
    /// degree ≤ 4, the ELL kernels) and one with hubs of degree 30 (the CSR kernels).
    #[test]
    fn pcg_matches_cholesky() {
        let n = 300;
        for hubs in [false, true] {
            let mut edges = Vec::new();
            for i in 0..n as u32 - 1 {
                edges.push((i, i + 1));
                if i + 17 < n as u32 {
                    edges.push((i, i + 17));
                }
                if hubs && i % 30 != 0 {
                    edges.push((i - i % 30, i));
                }
            }
            check(n, &edges, hubs);
        }
    }

    fn check(n: usize, edges: &[(u32, u32)], hubs: bool) {
        let edges = edges.to_vec();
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
        assert_eq!(pat.lower().ell.is_none(), hubs, "kernel choice");
        pat.assemble(&diag, &w);
        pat.factorize().unwrap();
        let mut exact = b.clone();
        pat.solve(&mut exact);
        let scale = exact.iter().map(|x| x.abs()).fold(0.0, f64::max);
        for kind in [Preconditioner::Jacobi, Preconditioner::Ic0] {
            let mut pcg = Pcg::default();
            pcg.prepare(pat.lower(), kind).unwrap();
            let mut x = vec![0.0; n];
            let o = pcg.solve(pat.lower(), &b, &mut x, 1e-12, 0.0, 10_000, None);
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
