//! Preconditioned conjugate gradients for the implicit pressure matrix `diag + L_W` (an SPD
//! weighted graph Laplacian plus a positive diagonal), stored as the lower-triangular CSC of
//! `crate::sparse::LaplacianPattern`.
//!
//! Why hand-written: the matrix is a symmetric M-matrix (positive diagonal, non-positive
//! off-diagonal, strictly diagonally dominant thanks to the capacity `V/(Δt·∂P/∂m)`), for which
//! the incomplete Cholesky factorisation without fill, IC(0), exists and is stable
//! (Meijerink & van der Vorst 1977); it costs one pass over the pattern, versus a complete
//! sparse Cholesky whose fill makes it ~30× dearer at the reference size. faer 0.24 offers no
//! incomplete factorisation, and the kernels here are a few loops over the CSC arrays. The
//! default, [`Preconditioner::Dilu`], is IC(0) itself on the triangle-free network graphs,
//! applied with Eisenstat's trick (two sweeps per iteration, no matrix–vector product). Every
//! loop runs in a fixed order, so the result is deterministic.

use crate::error::FlowError;
use crate::tree_order::{Pattern, Scratch, TreeOrder};

/// Preconditioner of the conjugate-gradient solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Preconditioner {
    /// Diagonal scaling (one division per unknown and iteration).
    Jacobi,
    /// Incomplete Cholesky without fill, IC(0), in natural ordering.
    Ic0,
    /// Diagonal-modified incomplete Cholesky (D-ILU), `M = (D̃ + L) D̃⁻¹ (D̃ + Lᵀ)` with `L` the
    /// matrix's own strictly lower part and the pivots `D̃_i = A_ii − Σ_{j<i} A_ij²/D̃_j`,
    /// applied with Eisenstat's trick (one forward and one backward sweep per iteration, no
    /// separate matrix–vector product). On a graph without triangles — the honeycomb of the
    /// synthetic networks, and the dual graph of a triangulation except around vertices shared
    /// by only three triangles — IC(0) drops every off-diagonal update, so this is IC(0) itself
    /// at about half its cost per iteration; elsewhere it differs from IC(0) only in the
    /// triangles' off-diagonals. The sweeps run in the natural order regrouped by level
    /// (`TreeOrder::natural_levels`: the same preconditioner, with consecutive rows
    /// independent, so they run on throughput instead of latency).
    Dilu,
    /// [`Preconditioner::Dilu`] with the unknowns reordered along a maximum spanning tree of
    /// the channel conductances (postorder, regrouped by level; see `tree_order.rs`), made
    /// for each new matrix: the factorisation is then exact on the strongest channels, which
    /// carry the slow modes of fractured networks (1–3 iterations per solve where the natural
    /// order took 6–118 on the reference specimen's fractured state). Falls back to the
    /// natural order where a row has more than 8 channels.
    #[default]
    TreeDilu,
}

/// Outcome of one PCG solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PcgOutcome {
    /// Iterations done.
    pub iterations: usize,
    /// Final `max_i |r_i| / A_ii` [units of x] (or weighted by the stopping weights).
    pub scaled_residual: f64,
    /// The same of the initial residual.
    pub initial_residual: f64,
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
    /// D-ILU pivots `D̃`, their inverses and `A_ii − 2·D̃_i` (Eisenstat's trick).
    piv: Vec<f64>,
    inv_piv: Vec<f64>,
    e_piv: Vec<f64>,
    /// [`Preconditioner::TreeDilu`]: the order and the ELL index in it.
    tree: Option<TreeSystem>,
    /// Whether the tree order is the active one for the current matrix.
    tree_active: bool,
    /// The right-hand side, iterate and stopping weights permuted into the active order (the
    /// tree's or the natural levels').
    pb: Vec<f64>,
    px: Vec<f64>,
    pw: Vec<f64>,
}

/// Iterations a [`Preconditioner::TreeDilu`] solve runs in the natural order before it
/// switches to the tree order: most solves of an unfractured network end within them, and
/// for those the order would cost more than it saves.
const TREE_SWITCH: usize = 4;

/// A solve that, at the rate of its first `TREE_SWITCH` iterations, would end within this
/// many more stays in the natural order (the tree order's set-up and, on honeycomb networks,
/// its wider rows would cost more than the iterations it saves).
const TREE_FINISH: i32 = 2;

/// The D-ILU system in a spanning-tree order.
#[derive(Clone, Debug, Default)]
struct TreeSystem {
    order: TreeOrder,
    scratch: Scratch,
    /// `None` if a row has too many channels for the ELL kernels.
    ell: Option<EllIndex>,
}

/// The ELL index of the natural order regrouped by level ([`TreeOrder::natural_levels`]),
/// built once per pattern: the natural-order D-ILU runs in it (the same preconditioner; the
/// sweeps' consecutive rows independent).
#[derive(Clone, Debug)]
pub(crate) struct LevelEll {
    order: TreeOrder,
    ell: EllIndex,
}

impl LevelEll {
    /// The level order of `a`'s pattern and its ELL index; `None` if a row is too wide for
    /// the ELL kernels.
    pub(crate) fn new(a: LowerCsc<'_>) -> Option<Self> {
        let order = TreeOrder::natural_levels(Pattern {
            col_ptr: a.col_ptr,
            row_idx: a.row_idx,
        });
        let mut ell = EllIndex::default();
        ell.rebuild_ordered(a, &order)
            .then_some(Self { order, ell })
    }
}

/// Padded row-wise (ELLPACK) index of the off-diagonal entries: every row has exactly `k`
/// lower (`j < i`) and `k` upper (`j > i`) slots, padding pointing at the row itself with a
/// zero value. VPs of a triangulation have at most 3 channels, so `k` is 2–3 and the kernels
/// run fixed-length, unrolled inner loops instead of per-row loop set-up (which dominated the
/// CSR kernels at ~1.5 entries per row).
#[derive(Clone, Debug, Default)]
pub(crate) struct EllIndex {
    k: usize,
    /// Value slot of each row's diagonal.
    diag: Vec<usize>,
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
            diag: col_ptr[..n].to_vec(),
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

    /// Rebuilds `self` as the index of the matrix with its unknowns in the order `o` (row `i`
    /// is unknown `o.perm[i]`; the slots still point into the natural lower CSC's values),
    /// reusing its arrays. Returns `false` (and leaves `self` unusable) if a row has more than
    /// [`ELL_MAX`] lower or upper entries. Each row's entries are sorted by position. `o` is
    /// [`TreeOrder::build`]'s order of this pattern (its width is that of the rows).
    pub(crate) fn rebuild_ordered(&mut self, a: LowerCsc<'_>, o: &TreeOrder) -> bool {
        // The widest row's lower or upper entries, known from the order's build.
        let kmax = o.width;
        let k = match kmax {
            0..=2 => 2,
            3 => 3,
            4 => 4,
            5..=ELL_MAX => ELL_MAX,
            _ => return false,
        };
        self.k = k;
        match k {
            2 => self.fill_ordered::<2>(a, o),
            3 => self.fill_ordered::<3>(a, o),
            4 => self.fill_ordered::<4>(a, o),
            _ => self.fill_ordered::<ELL_MAX>(a, o),
        }
        true
    }

    /// The rows of [`EllIndex::rebuild_ordered`] at width `K` (no row has more than `K`
    /// lower or upper entries): every entry of the arrays is written, so they are resized
    /// without clearing.
    fn fill_ordered<const K: usize>(&mut self, a: LowerCsc<'_>, o: &TreeOrder) {
        let n = a.n();
        let pos = &o.pos[..n];
        self.diag.resize(n, 0);
        for v in [
            &mut self.lo_col,
            &mut self.lo_slot,
            &mut self.up_col,
            &mut self.up_slot,
        ] {
            v.resize(n * K, 0);
        }
        let rows = o.perm[..n]
            .iter()
            .zip(self.diag.iter_mut())
            .zip(rows_mut::<K>(&mut self.lo_col))
            .zip(rows_mut::<K>(&mut self.lo_slot))
            .zip(rows_mut::<K>(&mut self.up_col))
            .zip(rows_mut::<K>(&mut self.up_slot));
        // Unknown u's higher neighbours are its column's rows (slot p), its lower ones its
        // row's columns (slot t_slot[p]); both are given as positions in the order.
        for (i, (((((&u, d), lc), ls), uc), us)) in rows.enumerate() {
            *d = a.col_ptr[u];
            let (mut lo, mut up) = (0, 0);
            let mut put = |j: usize, p: usize| {
                if j < i {
                    insert_sorted(lc, ls, &mut lo, j, p);
                } else {
                    insert_sorted(uc, us, &mut up, j, p);
                }
            };
            for p in a.col_ptr[u] + 1..a.col_ptr[u + 1] {
                put(pos[a.row_idx[p]], p);
            }
            for q in a.t_ptr[u]..a.t_ptr[u + 1] {
                put(pos[a.t_col[q]], a.t_slot[q]);
            }
            // Padding: the row itself, value 0.
            for m in lo..K {
                lc[m] = i;
                ls[m] = usize::MAX;
            }
            for m in up..K {
                uc[m] = i;
                us[m] = usize::MAX;
            }
        }
    }
}

/// `v` as rows of `K` entries, each a fixed-size array (so that the padding loops know their
/// length).
fn rows_mut<const K: usize>(v: &mut [usize]) -> impl Iterator<Item = &mut [usize; K]> {
    v.chunks_exact_mut(K)
        .map(|r| r.try_into().expect("chunks have K entries"))
}

/// Inserts column `j` at slot `p` into the first `*len` entries of a row, kept sorted by
/// column (at most [`ELL_MAX`] entries: insertion is the cheapest sort).
#[inline(always)]
fn insert_sorted<const K: usize>(
    col: &mut [usize; K],
    slot: &mut [usize; K],
    len: &mut usize,
    j: usize,
    p: usize,
) {
    let mut at = *len;
    while at > 0 && col[at - 1] > j {
        col[at] = col[at - 1];
        slot[at] = slot[at - 1];
        at -= 1;
    }
    col[at] = j;
    slot[at] = p;
    *len += 1;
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

/// The order and ELL index the D-ILU kernels run on: the tree order's if active, else the
/// natural levels' (`None` for the order: the pattern's own index, in the natural order).
/// Only D-ILU (`dilu`) runs in a permuted order.
fn active_system<'s>(
    tree: &'s Option<TreeSystem>,
    tree_active: bool,
    dilu: bool,
    a: LowerCsc<'s>,
) -> (Option<&'s TreeOrder>, Option<&'s EllIndex>) {
    match (tree, a.level) {
        (
            Some(TreeSystem {
                order,
                ell: Some(e),
                ..
            }),
            _,
        ) if tree_active => (Some(order), Some(e)),
        (_, Some(l)) if dilu => (Some(&l.order), Some(&l.ell)),
        _ => (None, a.ell),
    }
}

/// Values of a CSC-slotted array gathered into ELL order (0 for padding, whose slot
/// `usize::MAX` is out of range: one comparison serves as padding test and bounds check).
fn gather_ell(out: &mut Vec<f64>, slots: &[usize], values: &[f64]) {
    out.clear();
    out.extend(slots.iter().map(|&p| values.get(p).copied().unwrap_or(0.0)));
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
    /// `ell` in the natural order regrouped by level (for D-ILU).
    pub level: Option<&'a LevelEll>,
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
            if !positive_finite(d) {
                return Err(FlowError::Solver(format!(
                    "PCG: diagonal of unknown {j} is {d:e} (must be finite and > 0)"
                )));
            }
            self.inv_diag[j] = 1.0 / d;
        }
        for v in [&mut self.r, &mut self.z, &mut self.d, &mut self.q] {
            v.resize(n, 0.0);
        }
        // The tree order needs the ELL kernels (rows of at most `ELL_MAX` channels).
        let kind = if kind == Preconditioner::TreeDilu && a.ell.is_none() {
            Preconditioner::Dilu
        } else {
            kind
        };
        self.kind = Some(kind);
        // A new matrix starts in the natural order (see `Pcg::solve`); the tree order's
        // arrays are kept for reuse.
        self.tree_active = false;
        if kind != Preconditioner::TreeDilu {
            self.tree = None;
        }
        if a.ell.is_none() {
            self.at.clear();
            self.at.extend(a.t_slot.iter().map(|&p| a.values[p]));
        }
        self.gather_values(a);
        if kind == Preconditioner::Jacobi {
            return Ok(());
        }
        if self.dilu() {
            return self.dilu_pivots(a);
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
            if !positive_finite(d) {
                return Err(FlowError::Solver(format!(
                    "PCG: diagonal of unknown {j} is {d:e} (must be finite and > 0)"
                )));
            }
            self.inv_diag[j] = 1.0 / d;
        }
        let dilu = self.dilu();
        let Pcg {
            e_diag,
            tree,
            tree_active,
            ..
        } = self;
        let (_, ell) = active_system(tree, *tree_active, dilu, a);
        if let Some(e) = ell {
            e_diag.clear();
            e_diag.extend(e.diag.iter().map(|&s| a.values[s]));
        }
        if self.dilu() {
            // Eisenstat's trick needs `A_ii − 2·D̃_i` of the current diagonal; the pivots of
            // the current matrix cost one sweep (≈ 1 % of a CG iteration's work).
            return self.dilu_pivots(a);
        }
        Ok(())
    }

    /// Takes new matrix values on the same pattern (diagonal and off-diagonals) and keeps the
    /// preconditioner built by [`Pcg::prepare`], which stays SPD and so still a valid
    /// preconditioner (the implicit scheme's conductances change only where a flow reversed).
    pub(crate) fn refresh_values(&mut self, a: LowerCsc<'_>) -> Result<(), FlowError> {
        if a.ell.is_none() {
            self.at.clear();
            self.at.extend(a.t_slot.iter().map(|&p| a.values[p]));
        }
        self.gather_values(a);
        // After the off-diagonals: the D-ILU pivots are rebuilt from them.
        self.refresh_diagonal(a)
    }

    /// The D-ILU pivots `D̃_i = A_ii − Σ_{j<i} A_ij²/D̃_j` of the current values (see
    /// [`Preconditioner::Dilu`]). They exist and exceed `Σ_{j>i} |A_ij|` for a strictly
    /// diagonally dominant M-matrix (induction over i), which the implicit matrix is through
    /// its capacities; anything else is reported as a breakdown.
    fn dilu_pivots(&mut self, a: LowerCsc<'_>) -> Result<(), FlowError> {
        let n = a.n();
        for v in [&mut self.piv, &mut self.inv_piv, &mut self.e_piv] {
            v.resize(n, 0.0);
        }
        let dilu = self.dilu();
        let Pcg {
            e_alo,
            e_aup,
            e_diag,
            at,
            piv,
            inv_piv,
            e_piv,
            tree,
            tree_active,
            ..
        } = self;
        let out = (&mut piv[..], &mut inv_piv[..], &mut e_piv[..]);
        let (_, ell) = active_system(tree, *tree_active, dilu, a);
        match ell {
            // The ELL diagonal is gathered with the off-diagonals (prepare, refresh).
            Some(e) => match e.k {
                2 => pivots(&EllRows::<2>::new(n, e, e_alo, e_aup), e_diag, out),
                3 => pivots(&EllRows::<3>::new(n, e, e_alo, e_aup), e_diag, out),
                4 => pivots(&EllRows::<4>::new(n, e, e_alo, e_aup), e_diag, out),
                _ => pivots(&EllRows::<ELL_MAX>::new(n, e, e_alo, e_aup), e_diag, out),
            },
            None => {
                let diag: Vec<f64> = a.col_ptr[..n].iter().map(|&s| a.values[s]).collect();
                pivots(&CsrRows { a, lo_val: at }, &diag, out)
            }
        }
    }

    /// The D-ILU solve by Eisenstat's trick ([`DiluSolve::run`]) in the active order: the
    /// tree order's once [`Pcg::activate_tree`] has run for this matrix, else the natural one.
    /// At iteration `switch_at` (`usize::MAX`: never) it stops unconverged unless it is about
    /// to finish (see [`TREE_FINISH`]).
    #[allow(clippy::too_many_arguments)]
    fn run_dilu(
        &mut self,
        a: LowerCsc<'_>,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        stop_weight: Option<&[f64]>,
        max_iterations: usize,
        switch_at: usize,
    ) -> PcgOutcome {
        let Pcg {
            inv_diag,
            e_diag,
            e_alo,
            e_aup,
            at,
            piv,
            inv_piv,
            e_piv,
            r,
            z,
            d,
            q,
            tree,
            tree_active,
            pb,
            px,
            pw,
            ..
        } = self;
        let (order, ell) = active_system(tree, *tree_active, true, a);
        let wts = stop_weight.unwrap_or(inv_diag);
        let diag_csr: Vec<f64>;
        let diag: &[f64] = if a.ell.is_some() {
            e_diag
        } else {
            diag_csr = a.col_ptr[..a.n()].iter().map(|&s| a.values[s]).collect();
            &diag_csr
        };
        let sv = DiluSolve {
            diag,
            piv,
            inv_piv,
            e_piv,
            rh: r,
            dh: d,
            t: z,
            u: q,
        };
        // In a permuted order: the right-hand side, iterate and weights permuted in, the
        // iterate permuted back out.
        let (b, x_run, wts) = match order {
            Some(o) => {
                for (v, src) in [(&mut *pb, b), (&mut *px, &*x), (&mut *pw, wts)] {
                    v.clear();
                    v.extend(o.perm.iter().map(|&u| src[u]));
                }
                (&pb[..], &mut px[..], &pw[..])
            }
            None => (b, &mut x[..], wts),
        };
        let out = match ell {
            Some(e) => {
                macro_rules! ell {
                    ($k:expr) => {
                        sv.run(
                            &EllRows::<$k>::new(b.len(), e, e_alo, e_aup),
                            b,
                            x_run,
                            tol,
                            wts,
                            (max_iterations, switch_at),
                        )
                    };
                }
                match e.k {
                    2 => ell!(2),
                    3 => ell!(3),
                    4 => ell!(4),
                    _ => ell!(ELL_MAX),
                }
            }
            None => sv.run(
                &CsrRows { a, lo_val: at },
                b,
                x_run,
                tol,
                wts,
                (max_iterations, switch_at),
            ),
        };
        if let Some(o) = order {
            for (&u, &v) in o.perm.iter().zip(&px[..]) {
                x[u] = v;
            }
        }
        out
    }

    /// Builds (or keeps, if its spanning tree is the last one) the tree order of the current matrix,
    /// gathers its values and pivots in that order, and makes it the active one until the next
    /// [`Pcg::prepare`]. Returns `false`, with the natural order still active, where the tree
    /// order cannot be used (a row with more than [`ELL_MAX`] channels in it, or a pivot
    /// breakdown, which a strictly diagonally dominant M-matrix does not have in any order).
    fn activate_tree(&mut self, a: LowerCsc<'_>) -> bool {
        let pattern = Pattern {
            col_ptr: a.col_ptr,
            row_idx: a.row_idx,
        };
        let t = self.tree.get_or_insert_with(Default::default);
        let changed = t.order.build(pattern, a.values, &mut t.scratch);
        if changed || t.ell.is_none() {
            let mut ell = t.ell.take().unwrap_or_default();
            if ell.rebuild_ordered(a, &t.order) {
                t.ell = Some(ell);
            }
        }
        if t.ell.is_none() {
            return false;
        }
        self.tree_active = true;
        self.gather_values(a);
        if self.dilu_pivots(a).is_ok() {
            return true;
        }
        self.tree_active = false;
        self.gather_values(a);
        self.dilu_pivots(a).is_ok()
    }

    /// Whether the preconditioner is D-ILU (in either order).
    fn dilu(&self) -> bool {
        matches!(
            self.kind,
            Some(Preconditioner::Dilu | Preconditioner::TreeDilu)
        )
    }

    /// Gathers the matrix values into the ELL arrays the kernels run on (D-ILU: the tree
    /// order's if active, else the natural levels'; the others: the pattern's): off-diagonals
    /// and diagonal.
    fn gather_values(&mut self, a: LowerCsc<'_>) {
        let dilu = self.dilu();
        let Pcg {
            e_alo,
            e_aup,
            e_diag,
            tree,
            tree_active,
            ..
        } = self;
        let (_, ell) = active_system(tree, *tree_active, dilu, a);
        if let Some(e) = ell {
            gather_ell(e_alo, &e.lo_slot, a.values);
            gather_ell(e_aup, &e.up_slot, a.values);
            e_diag.clear();
            e_diag.extend(e.diag.iter().map(|&s| a.values[s]));
        }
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

    /// `max_i |r_i|/A_ii` of the prepared matrix (the relative stopping reference).
    pub(crate) fn scaled_max(&self, r: &[f64]) -> f64 {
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
    /// The stopping tolerance `max(rel_tol·max_i |b_i|/A_ii, abs_tol)`; without the pass over
    /// `b` when `rel_tol` is 0 (the implicit scheme folds its relative part into the weights).
    fn tolerance(&self, b: &[f64], rel_tol: f64, abs_tol: f64) -> f64 {
        if rel_tol == 0.0 {
            abs_tol
        } else {
            (rel_tol * self.scaled_max(b)).max(abs_tol)
        }
    }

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
        if self.dilu() {
            let tol = self.tolerance(b, rel_tol, abs_tol);
            if self.kind != Some(Preconditioner::TreeDilu) || self.tree_active {
                return self.run_dilu(a, b, x, tol, stop_weight, max_iterations, usize::MAX);
            }
            // Short solves stay in the natural order, as do those that at the rate of their
            // first `TREE_SWITCH` iterations end within `TREE_FINISH` more (bit for bit the
            // `Dilu` solve); any other stops there and switches to the tree order, for itself
            // and the rest of this matrix's solves.
            let first = self.run_dilu(a, b, x, tol, stop_weight, max_iterations, TREE_SWITCH);
            if first.converged
                || first.iterations != TREE_SWITCH
                || first.iterations >= max_iterations
            {
                return first;
            }
            // The rest in the tree order (or on in the natural one where the tree order cannot
            // be used), from the iterate reached.
            self.activate_tree(a);
            let rest = max_iterations - first.iterations;
            let o = self.run_dilu(a, b, x, tol, stop_weight, rest, usize::MAX);
            return PcgOutcome {
                iterations: first.iterations + o.iterations,
                initial_residual: first.initial_residual,
                ..o
            };
        }
        let wts = stop_weight.unwrap_or(&self.inv_diag);
        let mut r = std::mem::take(&mut self.r);
        let mut z = std::mem::take(&mut self.z);
        let mut d = std::mem::take(&mut self.d);
        let mut q = std::mem::take(&mut self.q);
        self.matvec(a, x, &mut q);
        for ((r, b), q) in r.iter_mut().zip(b).zip(&q) {
            *r = b - q;
        }
        let tol = self.tolerance(b, rel_tol, abs_tol);
        let mut res = weighted_max(&r, wts);
        let initial_residual = res;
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
            initial_residual,
            converged: res <= tol,
        }
    }
}

/// Factor of the stopping tolerance below which the D-ILU solve forms its exact residual
/// (see [`DiluSolve::run`]); measured on the reference benchmark, 4 never changed an
/// iteration count.
const EXACT_CHECK: f64 = 4.0;

/// Row-wise access to the strictly lower and strictly upper off-diagonals of the matrix.
trait Rows {
    /// `Σ_{j<i} A_ij·x_j`.
    fn lo(&self, i: usize, x: &[f64]) -> f64;
    /// `Σ_{j>i} A_ij·x_j`.
    fn up(&self, i: usize, x: &[f64]) -> f64;
    /// `Σ_{j<i} A_ij²·x_j`.
    fn lo_sq(&self, i: usize, x: &[f64]) -> f64;
    /// Number of rows.
    fn len(&self) -> usize;
}

/// ELL rows of width `K` (padding: column i itself, value 0; `x_i` must be finite), each
/// row taken as a fixed-size array so that the inner loops are unrolled.
struct EllRows<'a, const K: usize> {
    lo_col: &'a [usize],
    up_col: &'a [usize],
    lo_val: &'a [f64],
    up_val: &'a [f64],
}

impl<'a, const K: usize> EllRows<'a, K> {
    fn new(n: usize, e: &'a EllIndex, lo_val: &'a [f64], up_val: &'a [f64]) -> Self {
        Self {
            lo_col: &e.lo_col[..n * K],
            up_col: &e.up_col[..n * K],
            lo_val: &lo_val[..n * K],
            up_val: &up_val[..n * K],
        }
    }
}

/// Row `i` of a width-`K` ELL array.
#[inline(always)]
fn row<T, const K: usize>(a: &[T], i: usize) -> &[T; K] {
    a[i * K..(i + 1) * K]
        .try_into()
        .expect("ELL rows have exactly K entries")
}

impl<const K: usize> Rows for EllRows<'_, K> {
    #[inline(always)]
    fn lo(&self, i: usize, x: &[f64]) -> f64 {
        let (c, v) = (row::<_, K>(self.lo_col, i), row::<_, K>(self.lo_val, i));
        let mut acc = 0.0;
        for k in 0..K {
            acc += v[k] * x[c[k]];
        }
        acc
    }
    #[inline(always)]
    fn lo_sq(&self, i: usize, x: &[f64]) -> f64 {
        let (c, v) = (row::<_, K>(self.lo_col, i), row::<_, K>(self.lo_val, i));
        let mut acc = 0.0;
        for k in 0..K {
            acc += v[k] * v[k] * x[c[k]];
        }
        acc
    }
    #[inline(always)]
    fn up(&self, i: usize, x: &[f64]) -> f64 {
        let (c, v) = (row::<_, K>(self.up_col, i), row::<_, K>(self.up_val, i));
        let mut acc = 0.0;
        for k in 0..K {
            acc += v[k] * x[c[k]];
        }
        acc
    }
    #[inline(always)]
    fn len(&self) -> usize {
        self.lo_col
            .len()
            .min(self.up_col.len())
            .min(self.lo_val.len())
            .min(self.up_val.len())
            / K
    }
}

/// CSR rows: the lower part row-wise (`t_*`, values gathered in `lo_val`), the upper part as
/// the lower CSC's columns.
struct CsrRows<'a> {
    a: LowerCsc<'a>,
    lo_val: &'a [f64],
}

impl Rows for CsrRows<'_> {
    #[inline(always)]
    fn lo(&self, i: usize, x: &[f64]) -> f64 {
        let (s, e) = (self.a.t_ptr[i], self.a.t_ptr[i + 1]);
        let mut acc = 0.0;
        for (&c, &v) in self.a.t_col[s..e].iter().zip(&self.lo_val[s..e]) {
            acc += v * x[c];
        }
        acc
    }
    #[inline(always)]
    fn lo_sq(&self, i: usize, x: &[f64]) -> f64 {
        let (s, e) = (self.a.t_ptr[i], self.a.t_ptr[i + 1]);
        let mut acc = 0.0;
        for (&c, &v) in self.a.t_col[s..e].iter().zip(&self.lo_val[s..e]) {
            acc += v * v * x[c];
        }
        acc
    }
    #[inline(always)]
    fn up(&self, i: usize, x: &[f64]) -> f64 {
        let (s, e) = (self.a.col_ptr[i] + 1, self.a.col_ptr[i + 1]);
        let mut acc = 0.0;
        for (&r, &v) in self.a.row_idx[s..e].iter().zip(&self.a.values[s..e]) {
            acc += v * x[r];
        }
        acc
    }
    fn len(&self) -> usize {
        self.a.n()
    }
}

/// The D-ILU pivots `D̃_i = A_ii − Σ_{j<i} A_ij²/D̃_j`, their inverses and `A_ii − 2·D̃_i`.
fn pivots<R: Rows>(
    rows: &R,
    diag: &[f64],
    (piv, inv_piv, e_piv): (&mut [f64], &mut [f64], &mut [f64]),
) -> Result<(), FlowError> {
    let n = diag.len();
    assert!(rows.len() >= n, "PCG: matrix and pivots disagree");
    let (piv, inv_piv, e_piv) = (&mut piv[..n], &mut inv_piv[..n], &mut e_piv[..n]);
    for i in 0..n {
        // Padding reads inv_piv[i] (finite: 0 or the previous pivots') times 0.
        let d = diag[i];
        let pv = d - rows.lo_sq(i, inv_piv);
        if !positive_finite(pv) {
            return Err(FlowError::Solver(format!(
                "D-ILU breakdown at unknown {i} (pivot {pv:e}): matrix not an M-matrix"
            )));
        }
        piv[i] = pv;
        inv_piv[i] = 1.0 / pv;
        e_piv[i] = d - 2.0 * pv;
    }
    Ok(())
}

/// The D-ILU pivots and the work vectors of one Eisenstat-PCG solve.
struct DiluSolve<'a> {
    diag: &'a [f64],
    piv: &'a [f64],
    inv_piv: &'a [f64],
    e_piv: &'a [f64],
    /// Transformed residual `r̂ = P⁻¹ r`, direction `d̂ = Pᵀ d`, `t = P⁻ᵀ d̂`, and the
    /// forward-sweep vector (`d̂ + E t`, overwritten by `P⁻¹(d̂ + E t)`).
    rh: &'a mut [f64],
    dh: &'a mut [f64],
    t: &'a mut [f64],
    u: &'a mut [f64],
}

impl DiluSolve<'_> {
    /// [`Pcg::solve`] with the D-ILU preconditioner by Eisenstat's trick (S. C. Eisenstat,
    /// SIAM J. Sci. Stat. Comput. 2 (1981) 1–4). With `A = L + D + Lᵀ`, `P = D̃ + L` and
    /// `E = D − 2D̃`, `A = P + Pᵀ + E`, so `P⁻¹ A P⁻ᵀ d̂ = t + P⁻¹(d̂ + E t)` with `t = P⁻ᵀ d̂`:
    /// CG on `A` preconditioned by `M = P D̃⁻¹ Pᵀ` is run on the transformed residual
    /// `r̂ = P⁻¹ r` and direction `d̂ = Pᵀ d` (so `d = t`, `z = P⁻ᵀ D̃ r̂`, `r·z = r̂·D̃ r̂`),
    /// at one backward and one forward sweep per iteration instead of a product and two
    /// sweeps. The stopping test uses the residual `r = P r̂` itself (a lower sweep fused into
    /// the update loop), so the rule is exactly that of [`Pcg::solve`].
    #[allow(clippy::too_many_arguments)]
    fn run<R: Rows>(
        self,
        rows: &R,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        wts: &[f64],
        (max_iterations, switch_at): (usize, usize),
    ) -> PcgOutcome {
        let n = b.len();
        let Self {
            diag,
            piv,
            inv_piv,
            e_piv,
            rh,
            dh,
            t,
            u,
        } = self;
        // Every per-row array re-sliced to exactly n rows: the loops over 0..n then carry no
        // bounds checks but the gathers'.
        assert!(rows.len() >= n, "PCG: matrix and vectors disagree");
        let (diag, piv, inv_piv, e_piv, wts) =
            (&diag[..n], &piv[..n], &inv_piv[..n], &e_piv[..n], &wts[..n]);
        let (rh, dh, t, u, x) = (
            &mut rh[..n],
            &mut dh[..n],
            &mut t[..n],
            &mut u[..n],
            &mut x[..n],
        );
        // Initial residual r0 = b − A x0 (x0 = 0 in the implicit scheme: no product).
        if x.iter().all(|&v| v == 0.0) {
            u.copy_from_slice(b);
        } else {
            for i in 0..n {
                u[i] = b[i] - (diag[i] * x[i] + rows.lo(i, x) + rows.up(i, x));
            }
        }
        let mut res = weighted_max(u, wts);
        let initial_residual = res;
        let mut it = 0;
        if res > tol {
            // Finite padding reads (ELL padding points at row i itself with value 0).
            rh.iter_mut().for_each(|v| *v = 0.0);
            // r̂ = P⁻¹ r0, forward.
            let mut rz = 0.0;
            for i in 0..n {
                let v = (u[i] - rows.lo(i, rh)) * inv_piv[i];
                rh[i] = v;
                rz += piv[i] * v * v;
            }
            dh.iter_mut().for_each(|v| *v = 0.0);
            t.iter_mut().for_each(|v| *v = 0.0);
            let mut beta = 0.0;
            while it < max_iterations {
                it += 1;
                // Backward: d̂ = D̃ r̂ + β d̂ (= Pᵀ(z + β d)), t = P⁻ᵀ d̂, u = d̂ + E t.
                for i in (0..n).rev() {
                    let d = piv[i] * rh[i] + beta * dh[i];
                    dh[i] = d;
                    let ti = (d - rows.up(i, t)) * inv_piv[i];
                    t[i] = ti;
                    u[i] = d + e_piv[i] * ti;
                }
                // Forward: u ← P⁻¹ u; P⁻¹ A d = t + u; d·A d = d̂·(t + u).
                let mut dq = 0.0;
                for i in 0..n {
                    let v = (u[i] - rows.lo(i, u)) * inv_piv[i];
                    u[i] = v;
                    dq += dh[i] * (t[i] + v);
                }
                if !(dq > 0.0) {
                    break;
                }
                let alpha = rz / dq;
                // x += α d, r̂ −= α P⁻¹ A d, and the estimate max_i |D̃_i r̂_i|·w_i of the
                // stopping test's residual r = P r̂ = D̃ r̂ + L r̂ (equal where the capacity
                // dominates the row).
                let mut rz_new = 0.0;
                let mut est: f64 = 0.0;
                for i in 0..n {
                    x[i] += alpha * t[i];
                    let v = rh[i] - alpha * (t[i] + u[i]);
                    rh[i] = v;
                    let dv = piv[i] * v;
                    rz_new += dv * v;
                    est = est.max((dv * wts[i]).abs());
                }
                // The exact residual (one lower sweep) only near the tolerance: an estimate
                // far above it can only mean one more iteration than the exact test, never
                // an earlier stop.
                if est <= EXACT_CHECK * tol {
                    res = 0.0;
                    for i in 0..n {
                        let r = piv[i] * rh[i] + rows.lo(i, rh);
                        res = res.max((r * wts[i]).abs());
                    }
                    if res <= tol {
                        break;
                    }
                } else {
                    res = f64::INFINITY;
                }
                if it == switch_at {
                    // Stop for a switch of order unless the estimate, at its rate so far,
                    // meets the tolerance within `TREE_FINISH` more iterations.
                    let rate = (est / initial_residual).powf(1.0 / it as f64);
                    if !(rate < 1.0 && est * rate.powi(TREE_FINISH) <= tol) {
                        res = f64::INFINITY;
                        break;
                    }
                }
                beta = rz_new / rz;
                rz = rz_new;
            }
        }
        if res == f64::INFINITY {
            // Stopped at the iteration cap without an exact residual: form it for the report.
            res = 0.0;
            for i in 0..n {
                let r = piv[i] * rh[i] + rows.lo(i, rh);
                res = res.max((r * wts[i]).abs());
            }
        }
        PcgOutcome {
            iterations: it,
            scaled_residual: res,
            initial_residual,
            converged: res <= tol,
        }
    }
}

/// `x > 0.0 && x.is_finite()` in two comparisons (LLVM turns `is_finite` into a chain of
/// integer tests on the bits, ≈ 25 instructions per row of the pivot and diagonal loops).
#[inline(always)]
fn positive_finite(x: f64) -> bool {
    x > 0.0 && x < f64::INFINITY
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
    /// capacities do): PCG with every preconditioner reproduces the Cholesky solution (PCG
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
        let mut sols = Vec::new();
        for kind in [
            Preconditioner::Jacobi,
            Preconditioner::Ic0,
            Preconditioner::Dilu,
            Preconditioner::TreeDilu,
        ] {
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
            sols.push((o, x));
        }
        if !hubs {
            // The banded graph (a grid: 4-cycles, no triangles) drops no off-diagonal update
            // in IC(0), so D-ILU is the same preconditioner: same iteration count, and the
            // same iterates up to the round-off of the other operation order (1e-12 of the
            // solution, far below the 1e-9 solve accuracy asserted above).
            let ((oi, xi), (od, xd)) = (&sols[1], &sols[2]);
            assert_eq!(oi.iterations, od.iterations, "IC(0) {oi:?} vs D-ILU {od:?}");
            let d = xi
                .iter()
                .zip(xd)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                d <= 1e-12 * scale,
                "IC(0) vs D-ILU iterates differ by {d:e}"
            );
        }
    }

    /// A random weighted network: a 30 × 30 grid with weak channels (1e-3–1e-1), random
    /// capacities (1e-6–1e-4), and a "fracture" of strong channels (1e2–1e4) along a
    /// meandering path; unknowns numbered at random.
    fn fractured_grid(seed: u64) -> Network {
        let side = 30;
        let n = side * side;
        let mut s = seed;
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        // A random numbering, so the natural order is no help.
        let mut label: Vec<u32> = (0..n as u32).collect();
        for i in (1..n).rev() {
            let j = (rnd() * (i + 1) as f64) as usize;
            label.swap(i, j.min(i));
        }
        let at = |x: usize, y: usize| label[y * side + x];
        let mut edges = Vec::new();
        let mut w = Vec::new();
        let mut strong = std::collections::HashSet::new();
        // The fracture: up the middle column, stepping sideways now and then.
        let mut x = side / 2;
        for y in 0..side - 1 {
            if rnd() < 0.3 && x + 1 < side {
                strong.insert((at(x, y), at(x + 1, y)));
                x += 1;
            }
            strong.insert((at(x, y), at(x, y + 1)));
        }
        for y in 0..side {
            for x in 0..side {
                for (dx, dy) in [(1, 0), (0, 1)] {
                    if x + dx < side && y + dy < side {
                        let e = (at(x, y), at(x + dx, y + dy));
                        let wt = if strong.contains(&e) {
                            10f64.powf(2.0 + 2.0 * rnd())
                        } else {
                            10f64.powf(-3.0 + 2.0 * rnd())
                        };
                        edges.push(e);
                        w.push(wt);
                    }
                }
            }
        }
        let cap: Vec<f64> = (0..n).map(|_| 10f64.powf(-6.0 + 2.0 * rnd())).collect();
        (n, edges, w, cap)
    }

    /// Unknowns, edges, channel weights and capacities of a test network.
    type Network = (usize, Vec<(u32, u32)>, Vec<f64>, Vec<f64>);

    /// D-ILU run in the natural order's level regrouping is the natural order's
    /// preconditioner: on a 30 × 30 grid numbered row by row (weights over 4 decades,
    /// capacities over 2) every fixed number of iterations gives the iterate of the same
    /// solve on the pattern's own index to 1e-12 of its largest entry (round-off: the sums of
    /// the dot products run in another order), and the two solves to 1e-10 take the same
    /// number of iterations.
    #[test]
    fn level_order_is_the_natural_preconditioner() {
        let side = 30;
        let n = side * side;
        let mut edges = Vec::new();
        let mut w = Vec::new();
        for y in 0..side {
            for x in 0..side {
                let i = (y * side + x) as u32;
                if x + 1 < side {
                    edges.push((i, i + 1));
                    w.push(10f64.powf(((i * 7) % 13) as f64 / 3.0 - 2.0));
                }
                if y + 1 < side {
                    edges.push((i, i + side as u32));
                    w.push(10f64.powf(((i * 5) % 11) as f64 / 2.5 - 2.0));
                }
            }
        }
        let cap: Vec<f64> = (0..n)
            .map(|i| 10f64.powf(((i * 3) % 7) as f64 / 3.0 - 3.0))
            .collect();
        let b: Vec<f64> = (0..n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let mut pat = LaplacianPattern::new(n, &edges).unwrap();
        pat.assemble(&cap, &w);
        let levels = pat.lower();
        assert!(
            levels.level.is_some(),
            "a grid has an ELL index, so a level order"
        );
        let natural = LowerCsc {
            level: None,
            ..levels
        };
        let run = |a: LowerCsc<'_>, iterations: usize, tol: f64| {
            let mut pcg = Pcg::default();
            pcg.prepare(a, Preconditioner::Dilu).unwrap();
            let mut x = vec![0.0; n];
            let o = pcg.solve(a, &b, &mut x, tol, 0.0, iterations, None);
            (o, x)
        };
        for iterations in [1, 2, 5, 10] {
            let (ol, xl) = run(levels, iterations, 0.0);
            let (on, xn) = run(natural, iterations, 0.0);
            assert_eq!(ol.iterations, iterations);
            assert_eq!(on.iterations, iterations);
            let scale = xn.iter().map(|x| x.abs()).fold(0.0, f64::max);
            let diff = xl
                .iter()
                .zip(&xn)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                diff <= 1e-12 * scale,
                "{iterations} iterations: level order differs by {diff:e} (scale {scale:e})"
            );
        }
        let (ol, _) = run(levels, 1000, 1e-10);
        let (on, _) = run(natural, 1000, 1e-10);
        assert!(ol.converged && on.converged, "{ol:?} {on:?}");
        assert_eq!(ol.iterations, on.iterations);
    }

    /// A solve from zero with a fresh solver; `TreeDilu` with its tree order active from the
    /// start (not after the natural order's first `TREE_SWITCH` iterations).
    fn solve_with(
        pat: &LaplacianPattern,
        kind: Preconditioner,
        b: &[f64],
    ) -> (PcgOutcome, Vec<f64>) {
        let mut pcg = Pcg::default();
        pcg.prepare(pat.lower(), kind).unwrap();
        if kind == Preconditioner::TreeDilu {
            assert!(pcg.activate_tree(pat.lower()));
        }
        let mut x = vec![0.0; b.len()];
        let o = pcg.solve(pat.lower(), b, &mut x, 1e-10, 0.0, 10_000, None);
        (o, x)
    }

    /// On a fractured network (strong channels along one path, weak ones around it, tiny
    /// capacities) the natural-order D-ILU leaves the slow mode along the fracture to CG,
    /// while in the spanning-tree order the factorisation is exact on the fracture: both
    /// reach the Cholesky solution (to 1e-7 of its largest entry: a 1e-10 scaled residual
    /// times a condition number up to ≈ 1e3 in that norm), the tree order in at most half
    /// the iterations, over 5 random networks.
    #[test]
    fn tree_order_captures_the_fracture() {
        for seed in 1..=5 {
            let (n, edges, w, cap) = fractured_grid(seed);
            let mut pat = LaplacianPattern::new(n, &edges).unwrap();
            pat.assemble(&cap, &w);
            let b: Vec<f64> = (0..n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
            pat.factorize().unwrap();
            let mut exact = b.clone();
            pat.solve(&mut exact);
            let scale = exact.iter().map(|x| x.abs()).fold(0.0, f64::max);
            let (od, xd) = solve_with(&pat, Preconditioner::Dilu, &b);
            let (ot, xt) = solve_with(&pat, Preconditioner::TreeDilu, &b);
            for (o, x, name) in [(od, &xd, "natural"), (ot, &xt, "tree")] {
                assert!(o.converged, "seed {seed} {name}: {o:?}");
                let err = x
                    .iter()
                    .zip(&exact)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(
                    err <= 1e-7 * scale,
                    "seed {seed} {name}: error {err:e} of {scale:e}"
                );
            }
            assert!(
                2 * ot.iterations <= od.iterations,
                "seed {seed}: tree order {} iterations, natural {}",
                ot.iterations,
                od.iterations
            );
            eprintln!(
                "seed {seed}: D-ILU {} iterations, tree-ordered D-ILU {}",
                od.iterations, ot.iterations
            );
        }
    }

    /// On a network without cycles (a random tree, randomly numbered) the tree-ordered D-ILU
    /// is the exact factorisation, so CG converges in one iteration; the natural order is not.
    #[test]
    fn tree_order_is_exact_on_a_tree() {
        let n = 400;
        let mut s = 99u64;
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut label: Vec<u32> = (0..n as u32).collect();
        for i in (1..n).rev() {
            let j = ((rnd() * (i + 1) as f64) as usize).min(i);
            label.swap(i, j);
        }
        // Node k hangs from a random earlier node (at most 3 children each, like a VP).
        let mut children = vec![0; n];
        let mut edges = Vec::new();
        for k in 1..n {
            let mut p = ((rnd() * k as f64) as usize).min(k - 1);
            while children[p] == 2 {
                p = (p + 1) % k;
            }
            children[p] += 1;
            edges.push((label[p], label[k]));
        }
        let w: Vec<f64> = edges
            .iter()
            .map(|_| 10f64.powf(-2.0 + 4.0 * rnd()))
            .collect();
        let cap: Vec<f64> = (0..n).map(|_| 10f64.powf(-6.0 + 2.0 * rnd())).collect();
        let mut pat = LaplacianPattern::new(n, &edges).unwrap();
        pat.assemble(&cap, &w);
        let b: Vec<f64> = (0..n).map(|i| (i % 5) as f64 - 2.0).collect();
        let (ot, _) = solve_with(&pat, Preconditioner::TreeDilu, &b);
        let (od, _) = solve_with(&pat, Preconditioner::Dilu, &b);
        assert!(ot.converged && ot.iterations == 1, "tree order: {ot:?}");
        assert!(od.iterations > 1, "natural order: {od:?}");
    }

    /// A `TreeDilu` solve runs in the natural order while it is short and switches to the tree
    /// order once it has taken `TREE_SWITCH` iterations; the switch keeps the iterate, so the
    /// solve still reaches the Cholesky solution, in fewer iterations than the natural order
    /// alone; a short solve (a diagonally dominant matrix) never builds the tree.
    #[test]
    fn tree_order_switches_in_long_solves_only() {
        let (n, edges, w, cap) = fractured_grid(3);
        let b: Vec<f64> = (0..n).map(|i| ((i * 13) % 7) as f64 - 3.0).collect();
        let mut pat = LaplacianPattern::new(n, &edges).unwrap();
        pat.assemble(&cap, &w);
        let mut pcg = Pcg::default();
        pcg.prepare(pat.lower(), Preconditioner::TreeDilu).unwrap();
        let mut x = vec![0.0; n];
        let o = pcg.solve(pat.lower(), &b, &mut x, 1e-10, 0.0, 10_000, None);
        let (od, xd) = solve_with(&pat, Preconditioner::Dilu, &b);
        assert!(pcg.tree_active && o.converged, "{o:?}");
        assert!(
            o.iterations > TREE_SWITCH && o.iterations < od.iterations,
            "{o:?} {od:?}"
        );
        let scale = xd.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let diff = x
            .iter()
            .zip(&xd)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(diff <= 1e-7 * scale, "{diff:e} of {scale:e}");
        // Capacities far above the channels: Jacobi-like, a few iterations, no tree.
        let big: Vec<f64> = cap.iter().map(|c| c * 1e12).collect();
        pat.assemble(&big, &w);
        pcg.prepare(pat.lower(), Preconditioner::TreeDilu).unwrap();
        let mut x = vec![0.0; n];
        let o = pcg.solve(pat.lower(), &b, &mut x, 1e-10, 0.0, 10_000, None);
        assert!(o.converged && o.iterations <= TREE_SWITCH, "{o:?}");
        assert!(!pcg.tree_active);
    }

    /// A solve that is about to finish at its 4th iteration goes on in the natural order: the
    /// same bits as `Dilu`, no tree built. The capacities are scaled until `Dilu` takes 5–6
    /// iterations (a scale is found: checked).
    #[test]
    fn a_solve_about_to_finish_does_not_switch() {
        let (n, edges, w, cap) = fractured_grid(4);
        let b: Vec<f64> = (0..n).map(|i| ((i * 17) % 9) as f64 - 4.0).collect();
        let mut pat = LaplacianPattern::new(n, &edges).unwrap();
        let mut found = false;
        for e in 0..40 {
            let scale = 10f64.powf(2.0 + 0.2 * e as f64);
            let c: Vec<f64> = cap.iter().map(|c| c * scale).collect();
            pat.assemble(&c, &w);
            let (od, xd) = solve_with(&pat, Preconditioner::Dilu, &b);
            if !(5..=6).contains(&od.iterations) {
                continue;
            }
            let mut pcg = Pcg::default();
            pcg.prepare(pat.lower(), Preconditioner::TreeDilu).unwrap();
            let mut x = vec![0.0; n];
            let o = pcg.solve(pat.lower(), &b, &mut x, 1e-10, 0.0, 10_000, None);
            if pcg.tree_active {
                // This one was judged too slow to finish: it switched (allowed).
                continue;
            }
            found = true;
            assert_eq!(o, od, "scale {scale:e}");
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&x), bits(&xd), "scale {scale:e}");
        }
        assert!(
            found,
            "no scale gave a 5–6 iteration solve that finished in the natural order"
        );
    }

    /// A matrix whose spanning tree is the last one keeps the last order without a rebuild: the
    /// solve is bit for bit that of a fresh solver (so a resumed run, whose solver starts
    /// fresh, reproduces an uninterrupted one); a matrix whose tree changed gets the order
    /// a fresh solver builds.
    #[test]
    fn kept_order_equals_a_fresh_build() {
        let (n, edges, w, cap) = fractured_grid(7);
        let b: Vec<f64> = (0..n).map(|i| ((i * 31) % 11) as f64 - 5.0).collect();
        let mut pat = LaplacianPattern::new(n, &edges).unwrap();
        pat.assemble(&cap, &w);
        let mut warm = Pcg::default();
        warm.prepare(pat.lower(), Preconditioner::TreeDilu).unwrap();
        for (k, f) in [1.0 + 1e-9, 1.3, 1.0 + 2e-9].into_iter().enumerate() {
            // Drift every channel (k = 0, 2) or scale the fracture's (k = 1: a new ranking).
            let w2: Vec<f64> = w
                .iter()
                .map(|&x| {
                    if k == 1 && x > 1.0 {
                        x * f * 50.0
                    } else {
                        x * f
                    }
                })
                .collect();
            pat.assemble(&cap, &w2);
            warm.prepare(pat.lower(), Preconditioner::TreeDilu).unwrap();
            let mut x_warm = vec![0.0; n];
            let ow = warm.solve(pat.lower(), &b, &mut x_warm, 1e-10, 0.0, 10_000, None);
            let mut fresh = Pcg::default();
            fresh
                .prepare(pat.lower(), Preconditioner::TreeDilu)
                .unwrap();
            let mut x_fresh = vec![0.0; n];
            let of = fresh.solve(pat.lower(), &b, &mut x_fresh, 1e-10, 0.0, 10_000, None);
            assert!(
                fresh.tree_active,
                "step {k}: the solve switched to the tree order"
            );
            assert_eq!(ow, of, "step {k}");
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&x_warm), bits(&x_fresh), "step {k}");
        }
    }
}
