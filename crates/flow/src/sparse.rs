//! The SPD network matrix (a weighted graph Laplacian plus a diagonal) in lower-triangular CSC
//! form, and its sparse Cholesky factorisation with faer. The symbolic analysis (AMD ordering,
//! elimination tree, supernodes) depends only on the pattern and is reused while the channel
//! topology is unchanged; each step refactors numerically only.

use crate::error::FlowError;
use crate::pcg::{EllIndex, Ic0Symbolic, LevelEll, LowerCsc};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// Lower-triangular CSC pattern of `diag + Σ_c w_c·(e_a − e_b)(e_a − e_b)ᵀ` with the slot of
/// every diagonal entry and of every edge's off-diagonal entry.
pub(crate) struct LaplacianPattern {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Transposed index of the strictly lower part (row-wise): row i's entries are
    /// `t_col[t_ptr[i]..t_ptr[i+1]]` (columns j < i, increasing) at value slots `t_slot`.
    t_ptr: Vec<usize>,
    t_col: Vec<usize>,
    t_slot: Vec<usize>,
    /// Padded (ELLPACK) index of the off-diagonal entries for the PCG kernels, if the largest
    /// degree is small (see [`EllIndex`]).
    ell: Option<EllIndex>,
    /// The same index in the natural order regrouped by level, for the D-ILU sweeps (see
    /// [`LevelEll`]); with `ell`.
    level: Option<LevelEll>,
    /// Symbolic IC(0): the value updates of the right-looking elimination in execution order.
    ic0: Ic0Symbolic,
    diag_slot: Vec<usize>,
    edge_slot: Vec<usize>,
    /// Edges incident to each unknown in increasing edge order (CSR), so the diagonal can be
    /// re-summed in exactly the order of [`LaplacianPattern::assemble`].
    inc_ptr: Vec<usize>,
    inc_edge: Vec<usize>,
    /// Edges the pattern was built for (for the reuse check).
    edges: Vec<(u32, u32)>,
    /// Symbolic factorisation, its numeric values and workspace: built on the first Cholesky
    /// request (a PCG-only solver never pays for it).
    chol: Option<CholeskyParts>,
    pub(crate) values: Vec<f64>,
}

struct CholeskyParts {
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    mem: MemBuffer,
}

impl std::fmt::Debug for LaplacianPattern {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LaplacianPattern")
            .field("n", &self.n)
            .field("nnz", &self.row_idx.len())
            .field("l_nnz", &self.chol.as_ref().map(|c| c.l_values.len()))
            .finish()
    }
}

impl LaplacianPattern {
    /// Builds the pattern for `n` unknowns and `edges` (pairs of unknowns; duplicates share a
    /// slot). The symbolic Cholesky factorisation is built on first use.
    pub(crate) fn new(n: usize, edges: &[(u32, u32)]) -> Result<Self, FlowError> {
        // Column j holds rows i > j; collect, sort, dedup.
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); n];
        for &(a, b) in edges {
            let (i, j) = if a > b {
                (a as usize, b as usize)
            } else {
                (b as usize, a as usize)
            };
            cols[j].push(i);
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        let mut diag_slot = vec![0; n];
        col_ptr.push(0);
        for (j, col) in cols.iter_mut().enumerate() {
            col.sort_unstable();
            col.dedup();
            diag_slot[j] = row_idx.len();
            row_idx.push(j);
            row_idx.extend_from_slice(col);
            col_ptr.push(row_idx.len());
        }
        let mut edge_slot = Vec::with_capacity(edges.len());
        for &(a, b) in edges {
            let (i, j) = if a > b {
                (a as usize, b as usize)
            } else {
                (b as usize, a as usize)
            };
            let rows = &row_idx[col_ptr[j] + 1..col_ptr[j + 1]];
            let k = rows
                .binary_search(&i)
                .map_err(|_| FlowError::Solver("pattern lookup failed".into()))?;
            edge_slot.push(col_ptr[j] + 1 + k);
        }
        // Row-wise index of the strictly lower part (counting sort by row; columns come out in
        // increasing order because the columns are visited in order).
        let mut t_ptr = vec![0usize; n + 1];
        for j in 0..n {
            for &i in &row_idx[col_ptr[j] + 1..col_ptr[j + 1]] {
                t_ptr[i + 1] += 1;
            }
        }
        for i in 0..n {
            t_ptr[i + 1] += t_ptr[i];
        }
        let m = t_ptr[n];
        let (mut t_col, mut t_slot) = (vec![0usize; m], vec![0usize; m]);
        let mut next = t_ptr.clone();
        for j in 0..n {
            for p in col_ptr[j] + 1..col_ptr[j + 1] {
                let i = row_idx[p];
                t_col[next[i]] = j;
                t_slot[next[i]] = p;
                next[i] += 1;
            }
        }
        let ell = EllIndex::new(n, &col_ptr, &row_idx, &t_ptr, &t_col, &t_slot);
        let mut inc_ptr = vec![0usize; n + 1];
        for &(a, b) in edges {
            inc_ptr[a as usize + 1] += 1;
            inc_ptr[b as usize + 1] += 1;
        }
        for i in 0..n {
            inc_ptr[i + 1] += inc_ptr[i];
        }
        let mut inc_edge = vec![0usize; inc_ptr[n]];
        let mut fill = inc_ptr.clone();
        for (e, &(a, b)) in edges.iter().enumerate() {
            for v in [a as usize, b as usize] {
                inc_edge[fill[v]] = e;
                fill[v] += 1;
            }
        }
        let ic0 = Ic0Symbolic::new(&col_ptr, &row_idx);
        let nnz = row_idx.len();
        let mut pat = Self {
            n,
            col_ptr,
            row_idx,
            t_ptr,
            t_col,
            t_slot,
            ell,
            ic0,
            diag_slot,
            edge_slot,
            inc_ptr,
            inc_edge,
            edges: edges.to_vec(),
            chol: None,
            values: vec![0.0; nnz],
            level: None,
        };
        if pat.ell.is_some() {
            pat.level = LevelEll::new(pat.lower());
        }
        Ok(pat)
    }

    /// The assembled matrix as a lower-triangular CSC view (for PCG).
    pub(crate) fn lower(&self) -> LowerCsc<'_> {
        LowerCsc {
            col_ptr: &self.col_ptr,
            row_idx: &self.row_idx,
            t_ptr: &self.t_ptr,
            t_col: &self.t_col,
            t_slot: &self.t_slot,
            ell: self.ell.as_ref(),
            level: self.level.as_ref(),
            ic0: &self.ic0,
            values: &self.values,
        }
    }

    /// True if the pattern was built for exactly these unknowns and edges.
    pub(crate) fn matches(&self, n: usize, edges: &[(u32, u32)]) -> bool {
        self.n == n && self.edges == edges
    }

    /// Assembles `diag_i + Σ w` on the diagonal and `−w` off it. `extra_diag` adds to each
    /// diagonal (capacity and reservoir links).
    pub(crate) fn assemble(&mut self, extra_diag: &[f64], weights: &[f64]) {
        self.values.iter_mut().for_each(|v| *v = 0.0);
        for (i, &d) in extra_diag.iter().enumerate() {
            self.values[self.diag_slot[i]] += d;
        }
        for (e, &(a, b)) in self.edges.iter().enumerate() {
            let w = weights[e];
            self.values[self.diag_slot[a as usize]] += w;
            self.values[self.diag_slot[b as usize]] += w;
            self.values[self.edge_slot[e]] -= w;
        }
    }

    /// Re-sums only the diagonal, `extra_diag_i + Σ w` in the order of [`Self::assemble`] (so
    /// the matrix equals a full re-assembly bit for bit); the off-diagonals are unchanged.
    /// For EOS iterations, where only the capacities change.
    pub(crate) fn set_diagonal(&mut self, extra_diag: &[f64], weights: &[f64]) {
        for (i, &d) in extra_diag.iter().enumerate() {
            let mut v = 0.0 + d;
            for &e in &self.inc_edge[self.inc_ptr[i]..self.inc_ptr[i + 1]] {
                v += weights[e];
            }
            self.values[self.diag_slot[i]] = v;
        }
    }

    /// Numeric Cholesky of the assembled values (sequential: deterministic, and the cores are
    /// shared with the other physics).
    pub(crate) fn factorize(&mut self) -> Result<(), FlowError> {
        let sym = SymbolicSparseColMatRef::new_checked(
            self.n,
            self.n,
            &self.col_ptr,
            None,
            &self.row_idx,
        );
        if self.chol.is_none() {
            let symbolic = factorize_symbolic_cholesky(
                sym,
                Side::Lower,
                SymmetricOrdering::Amd,
                Default::default(),
            )
            .map_err(|e| FlowError::Solver(format!("symbolic Cholesky: {e:?}")))?;
            let l_values = vec![0.0; symbolic.len_val()];
            let req = symbolic
                .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
                .or(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq));
            let mem = MemBuffer::try_new(req).map_err(|_| {
                FlowError::Solver("out of memory for the factorisation workspace".into())
            })?;
            self.chol = Some(CholeskyParts {
                symbolic,
                l_values,
                mem,
            });
        }
        let c = self.chol.as_mut().expect("built above");
        let a = SparseColMatRef::new(sym, &self.values);
        let stack = MemStack::new(&mut c.mem);
        c.symbolic
            .factorize_numeric_llt::<f64>(&mut c.l_values, a, Side::Lower, LltRegularization::default(), Par::Seq, stack, Default::default())
            .map_err(|e| FlowError::Solver(format!("numeric Cholesky (matrix not positive definite: a network component without storage or reservoir?): {e:?}")))?;
        Ok(())
    }

    /// Solves `A x = rhs` in place with the last factorisation.
    pub(crate) fn solve(&mut self, rhs: &mut [f64]) {
        let c = self
            .chol
            .as_mut()
            .expect("solve is only called after factorize");
        let llt =
            faer::sparse::linalg::cholesky::LltRef::<'_, usize, f64>::new(&c.symbolic, &c.l_values);
        let stack = MemStack::new(&mut c.mem);
        let n = rhs.len();
        let m = MatMut::from_column_major_slice_mut(rhs, n, 1);
        llt.solve_in_place_with_conj(Conj::No, m, Par::Seq, stack);
    }
}
