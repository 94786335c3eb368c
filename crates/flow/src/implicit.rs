//! Implicit (backward Euler) pressure step with the mixture compressibility linearised, a sparse
//! SPD solve, exact mass conservation and iteration to EOS consistency.
//!
//! Unknown: `P^{n+1}`. Composition (upstream fractions and densities) is frozen at level n
//! (IMPES-like), pressures are implicit. Per channel the phase mass conductances
//! `w_k = ρ_k,up·C_k` [kg/(s·Pa)] (two-layer conductances, upwinding at level n), and per VP
//! the capacity `c_i = V_i/(Δt·s_i)` with `s_i = V·∂P/∂m_q` the liquid's (`K/ρ_q` in a
//! mixture, Wood's modulus K; from the EOS where the VP holds no liquid). Each VP's row is its
//! mass balance in liquid-mass units: a channel enters it as `w_q + (ρ_q/ρ_p)_i·w_p` (the
//! phase factors, `ImplicitSolver::phase_factors`), exact for any channel's phase mix; the
//! matrix takes the mean of a channel's two entries (equal for a liquid channel, a few %
//! apart for a gas one), so the Jacobian `diag(c) + L_W` (L_W the weighted graph Laplacian,
//! reservoir links on the diagonal) is SPD, and exact for liquid flow whatever the
//! upstream/local density ratio:
//!
//! 1. Linear backward Euler: `(diag(c) + L_W) δ = Σ_c Σ_k σ_k,i·M_k,c(P^n) − (K_i/s_i)·dV_i/dt`,
//!    `P¹ = P^n + δ`. Newton predictor: at a VP whose Jacobi estimate `|rhs_i/A_ii|` of the
//!    change exceeds [`ImplicitOptions::predictor_threshold`] (the injection VP's jump of tens
//!    of MPa) the level-n tangent `c_i` is replaced by the secant of a local nonlinear
//!    prediction (neighbours held at level n, EOS phase split per Newton step), so the first
//!    iterate already carries the EOS curvature over the jump.
//! 2. EOS correction: masses `m^{n+1} = m^n + Δt·Σ M(P^k)` from the channel mass fluxes at the
//!    iterate (each flux once, antisymmetric, so mass is conserved exactly whatever the
//!    iterate), `P_eos = split(m^{n+1}, V^{n+1}, T)`, residual `r = P_eos − P^k`; stop when
//!    `|r| ≤ abs_tol + rel_tol·P` everywhere, else `(diag(c) + L_W) δ = c ⊙ r`,
//!    `P^{k+1} = P^k + δ` — Newton with the approximate Jacobian `I + diag(Δt·s/V)·L_W`.
//!    With PCG (default) the capacities and the conductances are refreshed at every iteration
//!    from the iterate (its moduli, and the upwind side of each channel and link as the
//!    fluxes use it); with Cholesky when the residual falls by less than 0.3 per iteration.
//!    CG stops on the residual weighted by `1/c_i` — with an exact Jacobian the next EOS
//!    residual is `ρ_i/c_i` — never on the Jacobi-scaled `ρ_i/A_ii`, which is smaller by
//!    `A_ii/c_i` (up to 1e7 at a VP whose slot link or channels dominate its capacity).
//! 3. Local projections (nonlinear Gauss–Seidel) between Newton steps: a VP whose iterate's
//!    masses do not fit (Newton overshot where a gas pocket is squeezed out and the EOS
//!    stiffens 10–1000×), or a VP beyond its tolerance (10× it while the residual falls by
//!    0.3 or more per iteration) whose conductance exceeds
//!    `STIFF_RATIO` (100) × its capacity (its residual amplifies a relative pressure error by
//!    `1 + W/c`), is set to the root of its own EOS residual with the neighbours held at the
//!    iterate. This moves iterates only; the acceptance test is unchanged. The EOS pass that
//!    follows is made only where the projections change anything (their channels, links and
//!    neighbours), bit-identical to a full pass.
//! 4. Patch Newton steps: whenever at most [`ImplicitOptions::patch_newton_max`] VPs are
//!    beyond tolerance after a global solve (the first one included), the next correction is
//!    the Newton step restricted to those VPs and their neighbours (the same Jacobian's rows,
//!    the increment held at zero outside, solved by symmetric Gauss–Seidel), followed by an
//!    EOS pass only where it changes anything — if none of them is stiff (`STIFF_RATIO`) and
//!    while each such round halves the largest residual, up to 4 rounds; else the global
//!    step. A fractured reference step ends with ~60 then ~5 VPs beyond tolerance out of
//!    5 400, which two global solves and full passes used to serve; an unfractured one leaves
//!    2 of 4 700 after its first solve, which took a second global solve and full pass. Again
//!    only the iterates move.
//!
//! The accepted state is EOS-consistent by construction (its pressure *is* `P_eos` of its
//! masses) and the fluxes reported are those that moved the mass. A positivity limiter scales
//! a donor's outgoing flux of a phase if it would remove more than the donor holds at level n
//! plus what it receives within the step (counted). If the iteration fails (no convergence, an
//! overfilled VP no pressure can empty, or a residual that stops falling), the step is taken in
//! consecutive parts of `Δt/2^k`, halving a part that fails and growing back after successes
//! (`ImplicitSolver::step_parts`).

use crate::channel_flow::layer_conductances;
use crate::eos::Branch;
use crate::error::FlowError;
use crate::explicit::absent_dp_dm;
use crate::fluids::Fluids;
use crate::network::Network;
use crate::pcg::{Pcg, Preconditioner};
use crate::phase_split::{PhaseSplit, SplitFailure};
use crate::sparse::LaplacianPattern;

/// Upper bound on the positivity limiter's sweeps per EOS iteration (each propagates the
/// inflow credit one VP further along a chain of limited donors; any sweep is safe to stop at).
const LIMITER_SWEEPS: usize = 16;

/// Residual, in EOS tolerances, beyond which a VP of a stalled iteration is projected
/// whatever its coupling: 1000 × (10 Pa + 1e-5·P) ≈ 0.2 MPa at 20 MPa, a residual no Newton
/// step near convergence leaves.
const FAR_OFF: f64 = 1000.0;

/// Relative margin of the positivity limiter (see `mass_fluxes`): far above the flux sums'
/// round-off (~1e-15 of the throughput), far below anything physical.
const LIMITER_MARGIN: f64 = 1e-10;

/// Conductance-to-capacity ratio `W_i/c_i` above which a VP out of tolerance is re-solved
/// locally before the next Newton step: at 100 its EOS residual amplifies a relative pressure
/// error 100×, beyond what the Jacobian's kinks (limiter, upwinding) leave within tolerance.
const STIFF_RATIO: f64 = 100.0;

/// Newton steps (each after an EOS pass, and after the projections that pass triggered, if
/// any) within which a part's iteration must reach a new low of its largest residual, below
/// [`STALL_FACTOR`] × the low before them; else the part is abandoned and halved (not at the
/// last level). The slowest converging iteration seen (the README's main job, step 78 077:
/// 0.71 per Newton step) gains 0.13 in 6; the two-cycles it cuts short repeat the same two
/// residuals.
const STALL_WINDOW: usize = 6;

/// See [`STALL_WINDOW`].
const STALL_FACTOR: f64 = 0.9;

/// Most halvings of a step (a part of `dt/2^63` is below any physical time scale anyway).
const MAX_LEVELS: usize = 62;

/// Rounds of [`ImplicitSolver::patch_newton`] an attempt may make (each must halve the
/// largest residual; then the global Newton step takes over). Measured on the fractured
/// reference specimen: 4 and 8 rounds gave the same EOS and PCG counts within 1 %.
const PATCH_ROUNDS: usize = 4;

/// Rings of neighbours around the out-of-tolerance VPs that a patch step may move: 1, 2 and 3
/// rings were equally fast (flow stage within 2 %); 1 is the smallest patch.
const PATCH_RINGS: usize = 1;

/// Symmetric Gauss–Seidel sweeps of a patch solve at most (it stops once a sweep changes the
/// increment by < 1e-6 of its size; a patch of ≤ 128 VPs and a ring needs a few).
const PATCH_SWEEPS: usize = 50;

/// Linear solver of the implicit pressure system `(diag(c) + L_W) δ = rhs`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum LinearSolver {
    /// Sparse Cholesky (faer, AMD ordering, symbolic analysis reused per topology); the numeric
    /// factor may serve several steps as approximate Jacobian (`jacobian_reuse`).
    Cholesky,
    /// Preconditioned conjugate gradients ([`ImplicitOptions::preconditioner`]) from a zero
    /// increment (warm start at the previous pressure / iterate). The matrix is re-assembled
    /// with the iterate's capacities at every EOS iteration (Newton on the diagonal), which a
    /// factorisation could not afford.
    #[default]
    Pcg,
}
use crate::state::{FlowState, ReservoirFluid, VP_CHUNK};
use rayon::prelude::*;

/// Options of the implicit scheme.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ImplicitOptions {
    /// EOS iterations per attempt.
    pub max_iterations: usize,
    /// Relative pressure tolerance of the EOS consistency.
    pub rel_tol: f64,
    /// Absolute pressure tolerance \[Pa\].
    pub abs_tol: f64,
    /// How many times a failing step may be halved.
    pub max_halvings: usize,
    /// Steps (of the same Δt, same topology) one numeric factorisation may serve as the
    /// approximate Jacobian. The converged answer does not depend on it (the residual is always
    /// the exact EOS one); a stale factor only costs iterations, and a slow or failed iteration
    /// triggers a fresh one. 1 refactors every step.
    pub jacobian_reuse: usize,
    /// Linear solver (default PCG).
    pub linear_solver: LinearSolver,
    /// Preconditioner of [`LinearSolver::Pcg`] (default [`Preconditioner::TreeDilu`], since
    /// session 15; [`Preconditioner::Dilu`] before).
    pub preconditioner: Preconditioner,
    /// PCG stopping tolerance relative to the right-hand side, in the Jacobi-scaled maximum
    /// norm `max_i |r_i|/A_ii` (a pressure). The EOS residual is always exact, so a looser
    /// linear solve costs EOS iterations, never accuracy.
    pub pcg_rel_tol: f64,
    /// PCG iteration cap per solve (an unconverged solve is still used as the Newton
    /// correction; the EOS residual decides acceptance).
    pub pcg_max_iterations: usize,
    /// Newton predictor threshold \[Pa\]: a VP whose linear (Jacobi) estimate of the step's
    /// pressure change `|rhs_i/A_ii|` exceeds it gets, in the first solve, the secant capacity
    /// of a local nonlinear prediction instead of the level-n tangent (the injection VP's jump
    /// of tens of MPa). `f64::INFINITY` disables it. Changes only the Jacobian, never the
    /// acceptance test.
    #[serde(default = "default_predictor_threshold")]
    pub predictor_threshold: f64,
    /// Start each step's first PCG solve from the previous step's first increment (scaled by
    /// the step ratio) instead of zero. The stopping test is relative to the right-hand side,
    /// so a guess close to the answer saves iterations (measured −11 % PCG iterations on the
    /// reference specimen, docs/performance/flow.md); the answer is still decided by the EOS
    /// residual.
    #[serde(default = "default_warm_start")]
    pub pcg_warm_start: bool,
    /// PCG floor as a fraction of each VP's EOS tolerance `abs_tol + rel_tol·|P_i|`: a solve
    /// also stops once every VP's weighted residual (its contribution to the next EOS
    /// residual, Pa) is below this fraction of its own tolerance. Without it the later Newton
    /// corrections, whose right-hand sides are the small EOS residuals, were solved to
    /// `pcg_rel_tol` of themselves — about 0.1 Pa, three decades below what the EOS test can
    /// see. Changes only how exactly each correction is solved, never the acceptance test.
    /// 0 disables it. Not serialised: checkpoints keep their format (9), and a resumed run
    /// takes the default, which is the only value a scene can give.
    #[serde(skip, default = "default_pcg_floor")]
    pub pcg_floor: f64,
    /// Largest number of out-of-tolerance VPs for which, after a global solve (the step's
    /// first included), the next correction is a Newton step on a patch around them (those
    /// VPs and their neighbours, the increment held at zero elsewhere) followed by an EOS pass
    /// only there, instead of a global solve and a full pass. 0 disables it. Changes only the
    /// iterates, never the acceptance test. Not serialised (as `pcg_floor`).
    #[serde(skip, default = "default_patch_newton_max")]
    pub patch_newton_max: usize,
}

fn default_patch_newton_max() -> usize {
    PATCH_NEWTON_MAX
}

/// Default [`ImplicitOptions::patch_newton_max`]: on the fractured reference specimen (300
/// steps, one thread, before the stiff-VP guard) 32, 64, 128, 256 and 512 gave a flow stage
/// of 1.76, 1.69, 1.67, 1.70 and 1.67 s against 2.03–2.10 s without patch steps
/// (docs/performance/flow.md, "Session 12").
pub const PATCH_NEWTON_MAX: usize = 128;

fn default_pcg_floor() -> f64 {
    PCG_FLOOR
}

/// Default [`ImplicitOptions::pcg_floor`]: a tenth of the EOS tolerance, so the linear error
/// left in the next EOS residual stays an order below what the acceptance test allows
/// (docs/performance/flow.md, "Session 11").
pub const PCG_FLOOR: f64 = 0.1;

fn default_warm_start() -> bool {
    true
}

/// 1 MPa: water's tangent capacity changes by ≈ 0.2 % per MPa, a gas's by several %, so below
/// this the tangent is already a good secant; the benchmark selects only the injection VP.
fn default_predictor_threshold() -> f64 {
    1e6
}

impl ImplicitOptions {
    /// The EOS tolerance `abs_tol + rel_tol·|p|` \[Pa\] of a VP at pressure `p` \[Pa\].
    #[inline]
    pub fn eos_tolerance(&self, p: f64) -> f64 {
        self.abs_tol + self.rel_tol * p.abs()
    }
}

impl Default for ImplicitOptions {
    fn default() -> Self {
        Self {
            max_iterations: 40,
            // 1e-5 relative: the flux/EOS inconsistency it leaves is two orders below the
            // backward-Euler time error at 1e-8–1e-7 s (docs/flow.md); mass is exact anyway.
            rel_tol: 1e-5,
            abs_tol: 10.0,
            max_halvings: 10,
            jacobian_reuse: 10,
            linear_solver: LinearSolver::Pcg,
            preconditioner: Preconditioner::TreeDilu,
            // 1e-4: the EOS iteration then contracts by ~1e-4 per iteration from the linear
            // solve, below the Jacobian's own error; tighter only costs CG iterations.
            pcg_rel_tol: 1e-4,
            pcg_max_iterations: 2000,
            predictor_threshold: default_predictor_threshold(),
            pcg_warm_start: default_warm_start(),
            pcg_floor: PCG_FLOOR,
            patch_newton_max: PATCH_NEWTON_MAX,
        }
    }
}

/// What an implicit step did.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ImplicitReport {
    /// Step \[s\].
    pub dt: f64,
    /// Sub-steps after halving (1 if none).
    pub substeps: usize,
    /// EOS iterations summed over sub-steps (each is one triangular solve pair).
    pub iterations: usize,
    /// Numeric factorisations done.
    pub factorizations: usize,
    /// Whether the symbolic factorisation was reused (same topology as the previous call).
    pub symbolic_reused: bool,
    /// Largest final pressure residual \[Pa\].
    pub residual: f64,
    /// Fluxes scaled by the positivity limiter.
    pub limited_fluxes: u64,
    /// PCG iterations summed over all linear solves (0 with Cholesky).
    pub linear_iterations: usize,
    /// PCG solves that stopped at the iteration cap before reaching their tolerance.
    pub linear_unconverged: usize,
    /// Overfilled iterates re-solved locally: an EOS iteration whose masses did not fit in a
    /// VP sets that VP's pressure to the root of its own EOS residual with the neighbours held
    /// at the iterate (see `implicit.rs`), summed over attempts.
    pub projected: usize,
    /// VPs whose first-solve capacity came from the Newton predictor
    /// ([`ImplicitOptions::predictor_threshold`]), summed over attempts.
    pub predicted: usize,
    /// Patch Newton steps ([`ImplicitOptions::patch_newton_max`]) in place of global ones,
    /// summed over attempts; each is followed by an EOS pass counted in `iterations`.
    pub patch_steps: usize,
    /// Attempts that failed and were retried (at half their size, or with a fresh
    /// factorisation); their EOS passes are counted in `iterations`.
    pub failed_attempts: usize,
}

/// Net phase mass inflows `(Σ F_q, Σ F_p)` \[kg/s\] of VP i from its channels (CSR order: each
/// channel's flux added at `vp_b`, subtracted at `vp_a`) and reservoir links.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gather(
    i: usize,
    ptr: &[u32],
    adj: &[u32],
    lptr: &[u32],
    lidx: &[u32],
    fq: &[f64],
    fp: &[f64],
    lfq: &[f64],
    lfp: &[f64],
) -> (f64, f64) {
    let (mut nq, mut np) = (0.0, 0.0);
    for &e in &adj[ptr[i] as usize..ptr[i + 1] as usize] {
        let c = (e >> 1) as usize;
        if e & 1 == 1 {
            nq += fq[c];
            np += fp[c];
        } else {
            nq -= fq[c];
            np -= fp[c];
        }
    }
    for &l in &lidx[lptr[i] as usize..lptr[i + 1] as usize] {
        nq += lfq[l as usize];
        np += lfp[l as usize];
    }
    (nq, np)
}

/// One VP's entries of the EOS pass (trial masses, split, overfill flag, Newton right-hand
/// side).
struct VpSlot<'a> {
    mq: &'a mut f64,
    mp: &'a mut f64,
    split: &'a mut Option<PhaseSplit>,
    over: &'a mut bool,
    rhs: &'a mut f64,
}

/// The EOS evaluation of VP i in a pass: trial masses `m^n + Δt·(nq, np)`, their phase split
/// (the previous iterate's reused if the masses did not change, else warm-started from it),
/// the residual `r = P_eos − P^k` and the Newton right-hand side `c_i·r`. `Some((r, beyond
/// tolerance))`, or `None` for an iterate whose masses do not fit (re-solved locally by the
/// caller, not a failed attempt).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn eos_vp(
    st: &FlowState,
    i: usize,
    nq: f64,
    np: f64,
    dt: f64,
    v1: f64,
    have_prev: bool,
    slot: VpSlot<'_>,
    p_it: f64,
    cap_f: f64,
    abs_tol: f64,
    rel_tol: f64,
) -> Result<Option<(f64, bool)>, FlowError> {
    let VpSlot {
        mq: mq_out,
        mp: mp_out,
        split,
        over,
        rhs,
    } = slot;
    // The limiter bounds outflow by the level-n mass plus the credited inflow, so a negative
    // value here is round-off of a phase that fully left (|m| ~ 1 ulp of m^n).
    let mq = (st.m_q[i] + dt * nq).max(0.0);
    let mp = (st.m_p[i] + dt * np).max(0.0);
    // The previous iterate's split: reused as it is if the masses did not change (far from
    // the front, and after local projections everywhere but next to the projected VPs), else
    // the warm start.
    let same = mq == *mq_out && mp == *mp_out;
    if !(have_prev && same && split.is_some()) {
        // In place: the split is ~100 bytes, copied only once.
        let warm = if have_prev {
            split.as_ref().map(|s| (*mq_out, *mp_out, v1, s))
        } else {
            None
        };
        match st.split_warm(i, mq, mp, v1, warm) {
            Ok(s) => *split = Some(s),
            Err(FlowError::BadState { state, .. })
                if state == SplitFailure::Overfilled.describe() =>
            {
                *mq_out = mq;
                *mp_out = mp;
                *over = true;
                *rhs = 0.0;
                *split = None;
                return Ok(None);
            }
            Err(e) => return Err(e),
        }
    }
    *mq_out = mq;
    *mp_out = mp;
    *over = false;
    let p_eos = match split {
        Some(s) => s.pressure,
        None => unreachable!("split stored above"),
    };
    let r = p_eos - p_it;
    let tol = abs_tol + rel_tol * p_eos.abs();
    *rhs = cap_f * r;
    Ok(Some((r, r.abs() > tol)))
}

/// Buffers and the cached symbolic factorisation of the implicit scheme.
#[derive(Debug, Default)]
pub struct ImplicitSolver {
    pattern: Option<LaplacianPattern>,
    edges: Vec<(u32, u32)>,
    res: Vec<ReservoirFluid>,
    cap: Vec<f64>,
    /// `1/cap`, the PCG stopping weights.
    inv_cap: Vec<f64>,
    diag: Vec<f64>,
    w: Vec<f64>,
    p: Vec<f64>,
    rhs: Vec<f64>,
    v1: Vec<f64>,
    fq: Vec<f64>,
    fp: Vec<f64>,
    lfq: Vec<f64>,
    lfp: Vec<f64>,
    /// Per link the mass conductances `[w_q, w_p]` at the iterate's flow direction.
    lw: Vec<[f64; 2]>,
    /// Per VP the summed link mass conductance of the current Jacobian (on its diagonal).
    link_diag: Vec<f64>,
    /// Per VP the phase factors of its Jacobian row (see [`ImplicitSolver::phase_factors`]),
    /// from level n for the first solve, then from each iterate (as the capacities).
    sig_q: Vec<f64>,
    sig_p: Vec<f64>,
    /// Per VP without liquid at level n the liquid's `V·∂P/∂m` from the EOS (NaN elsewhere).
    sq_absent: Vec<f64>,
    out_q: Vec<f64>,
    out_p: Vec<f64>,
    lam_q: Vec<f64>,
    lam_p: Vec<f64>,
    /// Per VP the phase inflows \[kg/s\] the positivity limiter credits (scaled by the donors'
    /// factors), and the part from reservoirs (never limited).
    in_q: Vec<f64>,
    in_p: Vec<f64>,
    res_in_q: Vec<f64>,
    res_in_p: Vec<f64>,
    mq: Vec<f64>,
    mp: Vec<f64>,
    net_q: Vec<f64>,
    net_p: Vec<f64>,
    swq: Vec<f64>,
    swp: Vec<f64>,
    cap_f: Vec<f64>,
    factor_dt: f64,
    factor_age: usize,
    factor_valid: bool,
    stale_used: bool,
    force_fresh: bool,
    split: Vec<Option<PhaseSplit>>,
    /// Per VP whether the iterate's masses overfilled it (see [`ImplicitReport::projected`]).
    overfilled: Vec<bool>,
    /// Per channel the mass conductances `[w_q, w_p]` with `vp_a` upwind, then with `vp_b`
    /// upwind (composition frozen at level n, so fixed for the attempt; the EOS iterations only
    /// pick the side by the iterate's pressure drop).
    wc: Vec<[f64; 4]>,
    pcg: Pcg,
    x: Vec<f64>,
    /// VPs projected in the current round, and a per-VP mark of those whose masses they
    /// change (see [`ImplicitSolver::local_pass`]).
    proj: Vec<usize>,
    touched: Vec<bool>,
    affected: Vec<usize>,
    /// Always make full EOS passes, also after projections (the unit test's reference).
    full_passes_only: bool,
    /// The patch of [`ImplicitSolver::patch_newton`], its membership and increment.
    patch: Vec<usize>,
    in_patch: Vec<bool>,
    dx: Vec<f64>,
}

impl ImplicitSolver {
    /// An empty solver; buffers and the symbolic factorisation are built on first use.
    pub fn new() -> Self {
        Self::default()
    }

    fn ensure(&mut self, net: &Network) -> Result<bool, FlowError> {
        self.edges.clear();
        self.edges
            .extend(net.vp_a().iter().zip(net.vp_b()).map(|(&a, &b)| (a, b)));
        let reuse = matches!(&self.pattern, Some(p) if p.matches(net.n_vp(), &self.edges));
        if !reuse {
            self.pattern = Some(LaplacianPattern::new(net.n_vp(), &self.edges)?);
            self.factor_valid = false;
        }
        let n = net.n_vp();
        let nc = net.n_channels();
        let nl = net.n_links();
        for v in [
            &mut self.cap,
            &mut self.inv_cap,
            &mut self.link_diag,
            &mut self.sig_q,
            &mut self.sig_p,
            &mut self.sq_absent,
            &mut self.diag,
            &mut self.p,
            &mut self.rhs,
            &mut self.v1,
            &mut self.out_q,
            &mut self.out_p,
            &mut self.lam_q,
            &mut self.lam_p,
            &mut self.in_q,
            &mut self.in_p,
            &mut self.res_in_q,
            &mut self.res_in_p,
            &mut self.mq,
            &mut self.mp,
            &mut self.net_q,
            &mut self.net_p,
            &mut self.swq,
            &mut self.swp,
            &mut self.x,
            &mut self.dx,
        ] {
            v.resize(n, 0.0);
        }
        for v in [&mut self.w, &mut self.fq, &mut self.fp] {
            v.resize(nc, 0.0);
        }
        for v in [&mut self.lfq, &mut self.lfp] {
            v.resize(nl, 0.0);
        }
        self.split.resize(n, None);
        self.overfilled.resize(n, false);
        self.touched.clear();
        self.touched.resize(n, false);
        self.in_patch.clear();
        self.in_patch.resize(n, false);
        self.wc.resize(nc, [0.0; 4]);
        self.lw.resize(nl, [0.0; 2]);
        Ok(reuse)
    }

    /// Advances the state by `dt` \[s\] with backward Euler.
    ///
    /// Runs on a thread of rayon's pool (entered once per call, a no-op when called from one),
    /// as [`crate::ExplicitSolver::step`] does: its EOS passes then start from a pool thread
    /// instead of each handing its work to the pool and waiting to be woken.
    pub fn step(
        &mut self,
        net: &Network,
        st: &mut FlowState,
        fl: &Fluids,
        dt: f64,
        opt: &ImplicitOptions,
    ) -> Result<ImplicitReport, FlowError> {
        rayon::scope(|_| self.step_in_pool(net, st, fl, dt, opt))
    }

    fn step_in_pool(
        &mut self,
        net: &Network,
        st: &mut FlowState,
        fl: &Fluids,
        dt: f64,
        opt: &ImplicitOptions,
    ) -> Result<ImplicitReport, FlowError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(FlowError::InvalidInput {
                field: "dt".into(),
                value: dt,
                reason: "must be finite and > 0",
            });
        }
        if st.n_vp() != net.n_vp()
            || st.flux_q.len() != net.n_channels()
            || st.link_flux_q.len() != net.n_links()
        {
            return Err(FlowError::LengthMismatch {
                field: "FlowState arrays (state and network disagree)",
                got: st.n_vp(),
                expected: net.n_vp(),
            });
        }
        if !(opt.pcg_rel_tol > 0.0 && opt.pcg_rel_tol < 1.0) {
            return Err(FlowError::InvalidInput {
                field: "implicit.pcg_rel_tol".into(),
                value: opt.pcg_rel_tol,
                reason: "must be in (0, 1)",
            });
        }
        if !(opt.pcg_floor >= 0.0 && opt.pcg_floor < 1.0) {
            return Err(FlowError::InvalidInput {
                field: "implicit.pcg_floor".into(),
                value: opt.pcg_floor,
                reason: "must be in [0, 1) (a fraction of the EOS tolerance; 0: no floor)",
            });
        }
        if !(opt.predictor_threshold > 0.0) {
            return Err(FlowError::InvalidInput {
                field: "implicit.predictor_threshold".into(),
                value: opt.predictor_threshold,
                reason: "must be > 0 (f64::INFINITY disables the predictor)",
            });
        }
        let reused = self.ensure(net)?;
        st.refresh_coefficients(fl);
        self.res.clear();
        for r in net.reservoirs() {
            self.res.push(ReservoirFluid::new(fl, r)?);
        }
        let mut rep = ImplicitReport {
            dt,
            symbolic_reused: reused,
            ..Default::default()
        };
        self.step_parts(net, st, fl, dt, opt, &mut rep)?;
        Ok(rep)
    }

    /// Takes the step as consecutive parts of `dt/2^k` (k ≤ `max_halvings`): a failed part
    /// is retried at half its size; after a run of successes a part grows back by one level
    /// where the position allows it (parts stay aligned to their size, so the last one ends
    /// exactly at `dt`). The run of successes a growth needs starts at 2 and doubles after
    /// every growth that fails. Until session 21 the step was halved recursively — both halves
    /// of a failed part starting again at the failed part's half — which re-tried every
    /// failing size once per node of the halving tree: in the README's main job at step
    /// ≈ 78 070 a step of 64 parts of 1.56e-10 s made 63 failed attempts of 40 EOS iterations
    /// (80 % of its 3 129); in sequence it makes one per level, plus the failed growths.
    #[allow(clippy::too_many_arguments)]
    fn step_parts(
        &mut self,
        net: &Network,
        st: &mut FlowState,
        fl: &Fluids,
        dt: f64,
        opt: &ImplicitOptions,
        rep: &mut ImplicitReport,
    ) -> Result<(), FlowError> {
        let levels = opt.max_halvings.min(MAX_LEVELS);
        // Position and part size in units of the smallest part, dt/2^levels.
        let total = 1u64 << levels;
        let (mut pos, mut depth) = (0u64, 0usize);
        let (mut streak, mut need, mut grown) = (0usize, 2usize, false);
        while pos < total {
            let size = 1u64 << (levels - depth);
            // A power-of-two scaling: exact.
            let part = dt / (1u64 << depth) as f64;
            let r = self.attempt(net, st, fl, part, opt, depth == levels, rep);
            let fresh = std::mem::take(&mut self.force_fresh);
            match r {
                Ok(()) => {
                    rep.substeps += 1;
                    pos += size;
                    streak += 1;
                    grown = false;
                    if depth > 0 && streak >= need && pos % (2 * size) == 0 {
                        depth -= 1;
                        streak = 0;
                        grown = true;
                    }
                }
                Err(_) if self.stale_used && !fresh => {
                    // A reused factorisation may be too stale for this part: retry it, same
                    // size, with a fresh one.
                    rep.failed_attempts += 1;
                    self.force_fresh = true;
                }
                Err(e) if depth == levels => return Err(e),
                Err(_) => {
                    rep.failed_attempts += 1;
                    if grown {
                        need *= 2;
                    }
                    grown = false;
                    depth += 1;
                    streak = 0;
                }
            }
        }
        Ok(())
    }

    /// Mass fluxes at pressures `self.p` with upwinding by the iterate and level-n composition,
    /// then the positivity limiter. Fills `fq, fp, lfq, lfp`.
    /// Weights and mass fluxes of reservoir link `l` (reservoir `r`, aperture `h` \[m\], `t/L`
    /// \[-\]) into VP `i` at the iterate's pressure: the two-layer conductances of spec §3.1
    /// with the phases upwind of the link. Returns `P_reservoir − P_i` \[Pa\].
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn link_flux(
        &mut self,
        l: usize,
        i: usize,
        r: usize,
        h: f64,
        t_over_l: f64,
        st: &FlowState,
        fl: &Fluids,
    ) -> f64 {
        let r = &self.res[r];
        let dp = r.pressure - self.p[i];
        let (aq, ap, rq, rp) = r.upwind(st, i, dp);
        let (cq, cp) = layer_conductances(h, aq, ap, fl.mu_q, fl.mu_p);
        self.lw[l] = [rq * cq * t_over_l, rp * cp * t_over_l];
        self.lfq[l] = self.lw[l][0] * dp;
        self.lfp[l] = self.lw[l][1] * dp;
        dp
    }

    fn mass_fluxes(&mut self, net: &Network, st: &FlowState, fl: &Fluids, dt: f64) -> u64 {
        let (a, b) = (net.vp_a(), net.vp_b());
        // Outflows (per donor) and inflows (per receiver) of each phase in the same pass as
        // the fluxes: the positivity test below needs both, and in the common case nothing
        // else.
        for v in [
            &mut self.out_q,
            &mut self.out_p,
            &mut self.in_q,
            &mut self.in_p,
        ] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        {
            // Zipped per-channel arrays: only the per-VP accesses carry bounds checks.
            let (p, out_q, out_p, in_q, in_p) = (
                &self.p,
                &mut self.out_q,
                &mut self.out_p,
                &mut self.in_q,
                &mut self.in_p,
            );
            let chans = a
                .iter()
                .zip(b)
                .zip(&self.wc)
                .zip(self.fq.iter_mut().zip(self.fp.iter_mut()));
            for (((&ia, &ib), w), (fq_c, fp_c)) in chans {
                let (ia, ib) = (ia as usize, ib as usize);
                let dp = p[ia] - p[ib];
                let (up, dn, k) = if dp >= 0.0 { (ia, ib, 0) } else { (ib, ia, 2) };
                let (fq, fp) = (w[k] * dp, w[k + 1] * dp);
                *fq_c = fq;
                *fp_c = fp;
                out_q[up] += fq.abs();
                out_p[up] += fp.abs();
                in_q[dn] += fq.abs();
                in_p[dn] += fp.abs();
            }
        }
        let (lv, lr, lh, ltl) = (
            net.link_vp(),
            net.link_reservoir(),
            net.link_apertures(),
            net.link_t_over_l(),
        );
        for l in 0..lv.len() {
            let i = lv[l] as usize;
            let dp = self.link_flux(l, i, lr[l] as usize, lh[l], ltl[l], st, fl);
            if dp < 0.0 {
                self.out_q[i] += self.lfq[l].abs();
                self.out_p[i] += self.lfp[l].abs();
            }
            if self.lfq[l] > 0.0 {
                self.in_q[i] += self.lfq[l];
            }
            if self.lfp[l] > 0.0 {
                self.in_p[i] += self.lfp[l];
            }
        }
        // Positivity: a donor may give at most what it holds at level n plus what it receives
        // within the step, `dt·λ_i·out_i ≤ m_i^n + dt·in_i(λ)`. Bounding the outflow by m^n
        // alone (until session 5) throttled a flow-through VP — a 3 pl VP in a closing crack
        // passing 1.5× its content per 1e-8 s step — while its inflow went on, so the limiter
        // itself overfilled it and every attempt failed (coupled reference run, step
        // ≈ 29 400; tests/stiff_link.rs). With unlimited inflows nothing may need limiting
        // (the common case: no extra pass). Otherwise `λ` is found by monotone sweeps from the
        // level-n bound (inflows from reservoirs only): each sweep recomputes `λ_i` with the
        // inflows scaled by the donors' previous `λ`, which only grow, so every sweep's `λ`
        // keeps every mass ≥ 0 and the sweeps can stop at any point (at the first sweep that
        // changes nothing, or after `LIMITER_SWEEPS`).
        let needs =
            |m: f64, out: f64, inflow: f64| dt * out > (1.0 - LIMITER_MARGIN) * (m + dt * inflow);
        let any = st
            .m_q
            .iter()
            .zip(&self.out_q)
            .zip(&self.in_q)
            .zip(st.m_p.iter().zip(&self.out_p).zip(&self.in_p))
            .any(|(((&mq, &oq), &iq), ((&mp, &op), &ip))| needs(mq, oq, iq) || needs(mp, op, ip));
        if !any {
            // No donor is limited (the common case): skip the scaling passes.
            return 0;
        }
        // The inflows from reservoirs alone (never limited): the sweeps' starting credit.
        self.res_in_q.iter_mut().for_each(|x| *x = 0.0);
        self.res_in_p.iter_mut().for_each(|x| *x = 0.0);
        for l in 0..lv.len() {
            let i = lv[l] as usize;
            if self.lfq[l] > 0.0 {
                self.res_in_q[i] += self.lfq[l];
            }
            if self.lfp[l] > 0.0 {
                self.res_in_p[i] += self.lfp[l];
            }
        }
        // The margin keeps a limited phase's new mass ≥ 1e-10 of its throughput instead of at
        // a round-off zero: the flux sums (here, and wherever the transported masses are
        // re-summed, e.g. by the heat stage) differ by a few ulps, and an emptied phase that
        // received inflow within the step (m^n = 0, in > 0) came out at −5e-31 kg in the
        // coupled run, which the heat stage rightly refused.
        let lam = |m: f64, out: f64, inflow: f64| {
            if needs(m, out, inflow) {
                (1.0 - LIMITER_MARGIN) * (m + dt * inflow) / (dt * out)
            } else {
                1.0
            }
        };
        for i in 0..net.n_vp() {
            self.lam_q[i] = lam(st.m_q[i], self.out_q[i], self.res_in_q[i]);
            self.lam_p[i] = lam(st.m_p[i], self.out_p[i], self.res_in_p[i]);
        }
        for _ in 0..LIMITER_SWEEPS {
            self.in_q.clone_from(&self.res_in_q);
            self.in_p.clone_from(&self.res_in_p);
            for c in 0..a.len() {
                let (ia, ib) = (a[c] as usize, b[c] as usize);
                let (up, dn) = if self.p[ia] - self.p[ib] >= 0.0 {
                    (ia, ib)
                } else {
                    (ib, ia)
                };
                self.in_q[dn] += self.lam_q[up] * self.fq[c].abs();
                self.in_p[dn] += self.lam_p[up] * self.fp[c].abs();
            }
            let mut changed = false;
            for i in 0..net.n_vp() {
                let (lq, lp) = (
                    lam(st.m_q[i], self.out_q[i], self.in_q[i]),
                    lam(st.m_p[i], self.out_p[i], self.in_p[i]),
                );
                // max: exact monotonicity, whatever the round-off of the inflow sums.
                if lq > self.lam_q[i] || lp > self.lam_p[i] {
                    changed = true;
                    self.lam_q[i] = self.lam_q[i].max(lq);
                    self.lam_p[i] = self.lam_p[i].max(lp);
                }
            }
            if !changed {
                break;
            }
        }
        let mut limited = 0u64;
        for c in 0..a.len() {
            let (ia, ib) = (a[c] as usize, b[c] as usize);
            let up = if self.p[ia] - self.p[ib] >= 0.0 {
                ia
            } else {
                ib
            };
            if self.lam_q[up] < 1.0 && self.fq[c] != 0.0 {
                self.fq[c] *= self.lam_q[up];
                limited += 1;
            }
            if self.lam_p[up] < 1.0 && self.fp[c] != 0.0 {
                self.fp[c] *= self.lam_p[up];
                limited += 1;
            }
        }
        for l in 0..lv.len() {
            let i = lv[l] as usize;
            if self.res[lr[l] as usize].pressure - self.p[i] < 0.0 {
                if self.lam_q[i] < 1.0 && self.lfq[l] != 0.0 {
                    self.lfq[l] *= self.lam_q[i];
                    limited += 1;
                }
                if self.lam_p[i] < 1.0 && self.lfp[l] != 0.0 {
                    self.lfp[l] *= self.lam_p[i];
                    limited += 1;
                }
            }
        }
        limited
    }

    /// The per-phase conductance sums `swq, swp` at the iterate's flow directions (upwind by
    /// `self.p`, as in [`Self::mass_fluxes`], which must have run at this iterate) that
    /// weight `V·∂P/∂m` and the phase factors.
    fn iterate_sums(&mut self, net: &Network) {
        let (a, b) = (net.vp_a(), net.vp_b());
        self.swq.iter_mut().for_each(|x| *x = 0.0);
        self.swp.iter_mut().for_each(|x| *x = 0.0);
        for c in 0..a.len() {
            let (ia, ib) = (a[c] as usize, b[c] as usize);
            let k = if self.p[ia] - self.p[ib] >= 0.0 { 0 } else { 2 };
            let (wq, wp) = (self.wc[c][k], self.wc[c][k + 1]);
            self.swq[ia] += wq;
            self.swq[ib] += wq;
            self.swp[ia] += wp;
            self.swp[ib] += wp;
        }
        for (l, &i) in net.link_vp().iter().enumerate() {
            let (i, [wq, wp]) = (i as usize, self.lw[l]);
            self.swq[i] += wq;
            self.swp[i] += wp;
        }
    }

    /// The Jacobian's conductances at the iterate's flow directions with the current phase
    /// factors: channel weights `w` and the per-VP link diagonal `link_diag`, which it also
    /// adds to `diag` (which must hold the capacities; VPs without links keep a zero
    /// `link_diag` from the attempt's start). Returns whether
    /// any channel weight changed (a flow reversed within the step, or a two-phase VP's
    /// factors moved).
    fn iterate_weights(&mut self, net: &Network) -> bool {
        let (a, b) = (net.vp_a(), net.vp_b());
        let mut changed = false;
        for c in 0..a.len() {
            let (ia, ib) = (a[c] as usize, b[c] as usize);
            let k = if self.p[ia] - self.p[ib] >= 0.0 { 0 } else { 2 };
            let (wq, wp) = (self.wc[c][k], self.wc[c][k + 1]);
            let w = self.sym_weight(ia, ib, wq, wp);
            if w != self.w[c] {
                changed = true;
                self.w[c] = w;
            }
        }
        for &i in net.link_vp() {
            self.link_diag[i as usize] = 0.0;
        }
        for (l, &i) in net.link_vp().iter().enumerate() {
            let (i, [wq, wp]) = (i as usize, self.lw[l]);
            let wl = self.sig_q[i] * wq + self.sig_p[i] * wp;
            self.link_diag[i] += wl;
            self.diag[i] += wl;
        }
        changed
    }

    /// The row scale `d` [Pa·m³/kg] of VP i's Jacobian row (its capacity is `V/(Δt·d)`) and
    /// its phase factors `σ_k = (V·∂P/∂m_k)/d`: a channel carrying mass conductances
    /// `(w_q, w_p)` enters the row exactly as `σ_q·w_q + σ_p·w_p`. The scale is the liquid's
    /// `d = V·∂P/∂m_q` (from the EOS at the VP's pressure where it holds no liquid,
    /// `sq_absent`), so `σ_q = 1` and, in any ordinary state (Wood: `V·∂P/∂m_k = K/ρ_k`),
    /// `σ_p = ρ_q/ρ_p`: each row is its VP's balance in liquid-mass units. A liquid channel
    /// enters both of its rows exactly (the mass form, exact for one phase whatever the
    /// upstream/local density ratio, which the stiff liquid slivers need: a volume form was
    /// tried and cost the 1e-8 s endgame its one-patch acceptance); a gas channel's two
    /// entries differ by the two VPs' `ρ_q/ρ_p`, a few % between neighbours, and the matrix
    /// takes their mean ([`Self::sym_weight`]).
    ///
    /// Until session 21 the scale was the conductance-weighted mean of `V·∂P/∂m_k` and a
    /// channel entered every row as `w_q + w_p`, off by up to the factor `ρ_q/ρ_p` ≈ 7 (at
    /// 13 MPa) for a channel whose phase mix differs from the VP's mean. In the README's main
    /// job at step 78 077 (a 9 fL VP, `W/c` ≈ 125, fed gas through one channel and liquid
    /// through the others) every Newton step left that VP 700 tolerances off and the step
    /// failed after ten halvings.
    #[allow(clippy::too_many_arguments)]
    fn phase_factors(
        fl: &Fluids,
        st: &FlowState,
        s: Option<&PhaseSplit>,
        i: usize,
        swq: f64,
        swp: f64,
        sq_absent: f64,
    ) -> (f64, f64, f64) {
        let floor = st.gas_rt_over_w(i) * 1e-6;
        // The common row, liquid only flowing through a VP holding liquid, first and cheaply:
        // what the general path gives (σ_p multiplies only zero gas conductances there).
        if let Some(s) = s {
            if swp == 0.0 && s.rho_q > 0.0 && s.dp_dm_q.is_finite() && s.dp_dm_q > floor {
                return (s.dp_dm_q, 1.0, 1.0);
            }
        }
        let (m_q, m_p, dq0, dp0, k, rho) = match s {
            Some(s) => (
                s.rho_q,
                s.rho_p,
                s.dp_dm_q,
                s.dp_dm_p,
                s.bulk_modulus,
                s.rho_q * s.alpha_q + s.rho_p * s.alpha_p,
            ),
            None => (
                st.m_q[i],
                st.m_p[i],
                st.dp_dm_q[i],
                st.dp_dm_p[i],
                st.bulk_modulus[i],
                (st.m_q[i] + st.m_p[i]) / st.volume[i],
            ),
        };
        let dq = if m_q == 0.0 {
            if sq_absent.is_nan() {
                st.absent_liquid_dp_dm(fl, i)
            } else {
                sq_absent
            }
        } else {
            dq0
        };
        let dp = if swp > 0.0 && m_p == 0.0 {
            absent_dp_dm(fl, st, i, Branch::Gas)
        } else {
            dp0
        };
        let d = if dq > 0.0 && dq.is_finite() {
            dq
        } else if swq + swp > 0.0 {
            (dq.max(0.0) * swq + dp * swp) / (swq + swp)
        } else if rho > 0.0 && k > 0.0 {
            k / rho
        } else {
            st.gas_rt_over_w(i)
        };
        // Never zero: a vanishing ∂P/∂m (cavitating VP) would make the capacity infinite.
        let d = d.max(floor);
        let f = |x: f64| if x > 0.0 && x.is_finite() { x / d } else { 1.0 };
        if d == dq {
            (d, 1.0, f(dp))
        } else {
            (d, f(dq), f(dp))
        }
    }

    /// The Jacobian's symmetric weight of a channel between VPs `ia` and `ib` carrying mass
    /// conductances `(wq, wp)`: the mean of its two rows' exact entries `σ_q·w_q + σ_p·w_p`
    /// (see [`Self::phase_factors`]), so the matrix stays SPD.
    #[inline]
    fn sym_weight(&self, ia: usize, ib: usize, wq: f64, wp: f64) -> f64 {
        0.5 * ((self.sig_q[ia] + self.sig_q[ib]) * wq + (self.sig_p[ia] + self.sig_p[ib]) * wp)
    }

    /// The conductance part of VP i's Jacobian row, `Σ_k σ_k·Σ w_k` [kg/(s·Pa)] over the
    /// iterate's sums: what `STIFF_RATIO` compares with the capacity.
    #[inline]
    fn row_conductance(&self, i: usize) -> f64 {
        self.sig_q[i] * self.swq[i] + self.sig_p[i] * self.swp[i]
    }

    /// Secant capacity [kg/(s·Pa)] of VP i over its locally predicted pressure change δ: with
    /// the neighbours (and reservoirs) held at level n every flux of phase k changes by
    /// `−w_k·δ`, so δ solves the scalar equation
    /// `P_eos(m_q^n + Δt(M_q − W_q δ), m_p^n + Δt(M_p − W_p δ), V^{n+1}) = P^n + δ`
    /// (`M_k` the level-n net inflow, `W_k` the summed conductances; Newton from the linear
    /// estimate `dj`, one phase split per iteration, monotone because P rises with mass).
    /// Returns `c` such that the linear row `(c + W)·δ = rhs` reproduces that δ. `None` (keep
    /// the tangent) if a phase would empty, the split fails, Newton does not converge, or the
    /// change is below 1000 × the absolute EOS tolerance (no secant needed).
    #[allow(clippy::too_many_arguments)]
    fn local_secant(
        &self,
        net: &Network,
        st: &FlowState,
        fl: &Fluids,
        i: usize,
        dt: f64,
        dj: f64,
        opt: &ImplicitOptions,
    ) -> Option<f64> {
        let (wq, wp) = (self.out_q[i], self.out_p[i]);
        // The conductance part of the row's diagonal as assembled (symmetric channel weights,
        // so not `σ_q·w_q + σ_p·w_p` where the neighbours' phase factors differ).
        let (ptr, adj) = net.adjacency();
        let w = self.link_diag[i]
            + adj[ptr[i] as usize..ptr[i + 1] as usize]
                .iter()
                .map(|&e| self.w[(e >> 1) as usize])
                .sum::<f64>();
        if !(w > 0.0 && wq + wp > 0.0) {
            return None;
        }
        let v1 = self.v1[i];
        let p_n = st.pressure[i];
        // Level-n net inflow per phase [kg/s] through VP i's channels and links, with the
        // frozen conductances of the assembly; each flux changes by −w_k·δ with the
        // neighbours held at level n.
        let (mut m0q, mut m0p) = (0.0, 0.0);
        let (a, b) = (net.vp_a(), net.vp_b());
        for &e in &adj[ptr[i] as usize..ptr[i + 1] as usize] {
            let c = (e >> 1) as usize;
            let dp = st.pressure[a[c] as usize] - st.pressure[b[c] as usize];
            let k = if dp >= 0.0 { 0 } else { 2 };
            let sign = if e & 1 == 1 { 1.0 } else { -1.0 };
            m0q += sign * self.wc[c][k] * dp;
            m0p += sign * self.wc[c][k + 1] * dp;
        }
        let (lptr, lidx) = net.vp_links();
        for &l in &lidx[lptr[i] as usize..lptr[i + 1] as usize] {
            let l = l as usize;
            let r = &self.res[net.link_reservoir()[l] as usize];
            let dp = r.pressure - p_n;
            let (aq, ap, rq, rp) = r.upwind(st, i, dp);
            let (cq, cp) = layer_conductances(net.link_apertures()[l], aq, ap, fl.mu_q, fl.mu_p);
            let tl = net.link_t_over_l()[l];
            m0q += rq * cq * tl * dp;
            m0p += rp * cp * tl * dp;
        }
        let mut delta = dj;
        let mut converged = false;
        for _ in 0..30 {
            let mq = st.m_q[i] + dt * (m0q - wq * delta);
            let mp = st.m_p[i] + dt * (m0p - wp * delta);
            if mq < 0.0 || mp < 0.0 {
                return None;
            }
            let s = st.split_at(i, mq, mp, v1).ok()?;
            let h = s.pressure - p_n - delta;
            let dq = if s.rho_q > 0.0 { s.dp_dm_q } else { 0.0 };
            let dp = if s.rho_p > 0.0 { s.dp_dm_p } else { 0.0 };
            let dh = -dt * (dq * wq + dp * wp) / v1 - 1.0;
            let step = -h / dh;
            delta += step;
            // 1e-3 of the EOS tolerance: the prediction is only a Jacobian, but a converged one.
            if step.abs() <= 1e-3 * opt.abs_tol {
                converged = true;
                break;
            }
        }
        let c = self.rhs[i] / delta - w;
        (converged && c > 0.0 && c.is_finite() && delta.abs() > 1e3 * opt.abs_tol).then_some(c)
    }

    /// The pressure \[Pa\] of VP i at which its own EOS residual
    /// `g(p) = P_eos(m(p), V^{n+1}) − p` vanishes, with every neighbour (and reservoir) held
    /// at the iterate `self.p` and the fluxes upwinded and weighted as in
    /// [`Self::mass_fluxes`] (the limiter only as far as it empties a phase of this VP).
    /// `m(p) = m^n + Δt·Σ flux(p)` decreases with p and `P_eos` increases with m, so g is
    /// decreasing: +∞ (overfilled) below the root, and below zero or drained above it. The root is bracketed by doubling steps up from the (overfilled) iterate and found
    /// by bisection to 1e-6 of the EOS tolerance — a starting point for the next Newton
    /// iteration, not an accepted answer. Errors (the overfill) if no pressure makes room
    /// (no channel can carry the fluid out).
    fn local_pressure(
        &self,
        net: &Network,
        st: &FlowState,
        fl: &Fluids,
        i: usize,
        dt: f64,
    ) -> Result<f64, FlowError> {
        let (a, b) = (net.vp_a(), net.vp_b());
        let (ptr, adj) = net.adjacency();
        let (lptr, lidx) = net.vp_links();
        // true: g > 0 or overfilled (raise p); false: g ≤ 0 or a phase drained (lower p).
        let raise = |p: f64| -> Result<bool, FlowError> {
            let (mut nq, mut np) = (st.m_q[i], st.m_p[i]);
            for &e in &adj[ptr[i] as usize..ptr[i + 1] as usize] {
                let c = (e >> 1) as usize;
                let (pa, pb) = if e & 1 == 1 {
                    (self.p[a[c] as usize], p)
                } else {
                    (p, self.p[b[c] as usize])
                };
                let k = if pa - pb >= 0.0 { 0 } else { 2 };
                let sign = if e & 1 == 1 { dt } else { -dt };
                nq += sign * self.wc[c][k] * (pa - pb);
                np += sign * self.wc[c][k + 1] * (pa - pb);
            }
            for &l in &lidx[lptr[i] as usize..lptr[i + 1] as usize] {
                let l = l as usize;
                let r = &self.res[net.link_reservoir()[l] as usize];
                let dp = r.pressure - p;
                let (aq, ap, rq, rp) = r.upwind(st, i, dp);
                let (cq, cp) =
                    layer_conductances(net.link_apertures()[l], aq, ap, fl.mu_q, fl.mu_p);
                let tl = net.link_t_over_l()[l];
                nq += dt * rq * cq * tl * dp;
                np += dt * rp * cp * tl * dp;
            }
            // A phase that would more than drain is what the limiter scales to exactly
            // empty; both drained: p is too high.
            let (nq, np) = (nq.max(0.0), np.max(0.0));
            if nq == 0.0 && np == 0.0 {
                return Ok(false);
            }
            match st.split_at(i, nq, np, self.v1[i]) {
                Ok(s) => Ok(s.pressure > p),
                Err(FlowError::BadState { state, .. })
                    if state == SplitFailure::Overfilled.describe() =>
                {
                    Ok(true)
                }
                Err(e) => Err(e),
            }
        };
        let overfilled = || FlowError::Overfilled {
            vp: i,
            m_q: self.mq[i],
            m_p: self.mp[i],
            volume: self.v1[i],
            temperature: st.temperature[i],
        };
        let p0 = self.p[i];
        let mut step = (1e-3 * p0.abs()).max(1e3);
        let (mut lo, mut hi) = (p0, p0);
        let mut found = false;
        // Doubling from 1e-3·p: 60 doublings span far beyond any pressure the EOS reaches.
        if raise(p0)? {
            for _ in 0..60 {
                hi = lo + step;
                if !raise(hi)? {
                    found = true;
                    break;
                }
                lo = hi;
                step *= 2.0;
            }
        } else {
            for _ in 0..60 {
                lo = hi - step;
                if raise(lo)? {
                    found = true;
                    break;
                }
                hi = lo;
                step *= 2.0;
            }
        }
        if !found {
            return Err(overfilled());
        }
        // To the last bit: g falls by 1 + W/c per Pa of p (up to ~1e7), so any coarser stop
        // would leave a residual above the EOS tolerance. ~45 halvings from a 10 kPa bracket.
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if !(mid > lo && mid < hi) {
                break;
            }
            if raise(mid)? {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        // hi: the side where the masses fit.
        Ok(hi)
    }

    /// The EOS pass after local projections of `self.proj`, evaluated where it can differ
    /// from the previous pass: only the projected VPs' pressures moved, so only their
    /// channels' and links' fluxes change, and only their own and their neighbours' masses.
    /// Those fluxes are recomputed as in [`Self::mass_fluxes`], those VPs re-evaluated as in
    /// the full pass, and the residual maximum taken over all VPs, so the result is the full
    /// pass's bit for bit (the untouched VPs keep their splits there too). `None` (make the
    /// full pass) if a touched VP would need the positivity limiter: the caller only asks
    /// when the previous full pass limited nothing.
    fn local_pass(
        &mut self,
        net: &Network,
        st: &FlowState,
        fl: &Fluids,
        dt: f64,
        opt: &ImplicitOptions,
    ) -> Result<Option<(f64, bool, usize)>, FlowError> {
        let (a, b) = (net.vp_a(), net.vp_b());
        let (ptr, adj) = net.adjacency();
        let (lptr, lidx) = net.vp_links();
        let (lr, lh, ltl) = (
            net.link_reservoir(),
            net.link_apertures(),
            net.link_t_over_l(),
        );
        self.affected.clear();
        // Taken out for the loop (no allocation): `link_flux` borrows the solver mutably.
        let proj = std::mem::take(&mut self.proj);
        for &i in &proj {
            for &e in &adj[ptr[i] as usize..ptr[i + 1] as usize] {
                let c = (e >> 1) as usize;
                let (ia, ib) = (a[c] as usize, b[c] as usize);
                let dp = self.p[ia] - self.p[ib];
                let k = if dp >= 0.0 { 0 } else { 2 };
                let w = &self.wc[c];
                self.fq[c] = w[k] * dp;
                self.fp[c] = w[k + 1] * dp;
                for j in [ia, ib] {
                    if !self.touched[j] {
                        self.touched[j] = true;
                        self.affected.push(j);
                    }
                }
            }
            for &l in &lidx[lptr[i] as usize..lptr[i + 1] as usize] {
                let l = l as usize;
                self.link_flux(l, i, lr[l] as usize, lh[l], ltl[l], st, fl);
            }
            if !self.touched[i] {
                self.touched[i] = true;
                self.affected.push(i);
            }
        }
        self.proj = proj;
        // Increasing index: the lowest failing VP's error, as in the full pass.
        self.affected.sort_unstable();
        for &j in &self.affected {
            self.touched[j] = false;
        }
        // The positivity test of the touched VPs, summed in the order of `mass_fluxes`
        // (channels in index order, then links), so the decision is the full pass's.
        let needs =
            |m: f64, out: f64, inflow: f64| dt * out > (1.0 - LIMITER_MARGIN) * (m + dt * inflow);
        for &j in &self.affected {
            let (mut oq, mut op, mut iq, mut ip) = (0.0, 0.0, 0.0, 0.0);
            for &e in &adj[ptr[j] as usize..ptr[j + 1] as usize] {
                let c = (e >> 1) as usize;
                let up = if self.p[a[c] as usize] - self.p[b[c] as usize] >= 0.0 {
                    a[c]
                } else {
                    b[c]
                } as usize;
                if up == j {
                    oq += self.fq[c].abs();
                    op += self.fp[c].abs();
                } else {
                    iq += self.fq[c].abs();
                    ip += self.fp[c].abs();
                }
            }
            for &l in &lidx[lptr[j] as usize..lptr[j + 1] as usize] {
                let l = l as usize;
                if self.res[lr[l] as usize].pressure - self.p[j] < 0.0 {
                    oq += self.lfq[l].abs();
                    op += self.lfp[l].abs();
                }
                if self.lfq[l] > 0.0 {
                    iq += self.lfq[l];
                }
                if self.lfp[l] > 0.0 {
                    ip += self.lfp[l];
                }
            }
            if needs(st.m_q[j], oq, iq) || needs(st.m_p[j], op, ip) {
                return Ok(None);
            }
        }
        let (abs_tol, rel_tol) = (opt.abs_tol, opt.rel_tol);
        for &j in &self.affected {
            let (nq, np) = gather(
                j, ptr, adj, lptr, lidx, &self.fq, &self.fp, &self.lfq, &self.lfp,
            );
            self.net_q[j] = nq;
            self.net_p[j] = np;
            let slot = VpSlot {
                mq: &mut self.mq[j],
                mp: &mut self.mp[j],
                split: &mut self.split[j],
                over: &mut self.overfilled[j],
                rhs: &mut self.rhs[j],
            };
            eos_vp(
                st,
                j,
                nq,
                np,
                dt,
                self.v1[j],
                true,
                slot,
                self.p[j],
                self.cap_f[j],
                abs_tol,
                rel_tol,
            )?;
        }
        let (mut max_res, mut ok, mut n_over) = (0.0f64, true, 0);
        for i in 0..net.n_vp() {
            if self.overfilled[i] {
                n_over += 1;
                ok = false;
            } else if let Some(s) = &self.split[i] {
                let r = s.pressure - self.p[i];
                max_res = max_res.max(r.abs());
                if r.abs() > abs_tol + rel_tol * s.pressure.abs() {
                    ok = false;
                }
            }
        }
        Ok(Some((max_res, ok, n_over)))
    }

    /// A Newton step restricted to a patch: the VPs of `self.proj` and `PATCH_RINGS` rings of
    /// their neighbours, with the increment held at zero outside it. Solves the current
    /// Jacobian's rows of the patch, `A_ii δ_i − Σ_{j∈patch} W_ij δ_j = rhs_i`, by symmetric
    /// Gauss–Seidel, adds δ to the iterate, and leaves the patch in `self.proj` (the VPs that
    /// moved, for [`Self::local_pass`]).
    fn patch_newton(&mut self, net: &Network) {
        let (a, b) = (net.vp_a(), net.vp_b());
        let (ptr, adj) = net.adjacency();
        self.patch.clear();
        for &i in &self.proj {
            self.in_patch[i] = true;
            self.patch.push(i);
        }
        let mut start = 0;
        for _ in 0..PATCH_RINGS {
            let end = self.patch.len();
            for k in start..end {
                let i = self.patch[k];
                for &e in &adj[ptr[i] as usize..ptr[i + 1] as usize] {
                    let c = (e >> 1) as usize;
                    let j = if e & 1 == 1 { a[c] } else { b[c] } as usize;
                    if !self.in_patch[j] {
                        self.in_patch[j] = true;
                        self.patch.push(j);
                    }
                }
            }
            start = end;
        }
        self.patch.sort_unstable();
        // The rows' diagonals as the last global solve's matrix holds them.
        let l = self
            .pattern
            .as_ref()
            .expect("pattern built in ensure")
            .lower();
        let diag = |i: usize| l.values[l.col_ptr[i]];
        let row = |i: usize, dx: &[f64], w: &[f64], rhs: &[f64]| -> f64 {
            let mut s = rhs[i];
            for &e in &adj[ptr[i] as usize..ptr[i + 1] as usize] {
                let c = (e >> 1) as usize;
                let j = if e & 1 == 1 { a[c] } else { b[c] } as usize;
                s += w[c] * dx[j];
            }
            s
        };
        let m = self.patch.len();
        for _ in 0..PATCH_SWEEPS {
            let mut change: f64 = 0.0;
            let mut size: f64 = 0.0;
            for k in (0..m).chain((0..m).rev()) {
                let i = self.patch[k];
                let v = row(i, &self.dx, &self.w, &self.rhs) / diag(i);
                change = change.max((v - self.dx[i]).abs());
                size = size.max(v.abs());
                self.dx[i] = v;
            }
            if change <= 1e-6 * size {
                break;
            }
        }
        for &i in &self.patch {
            self.p[i] += self.dx[i];
            self.dx[i] = 0.0;
            self.in_patch[i] = false;
        }
        std::mem::swap(&mut self.proj, &mut self.patch);
    }

    /// Whether no VP of `self.proj` is stiff (conductance above `STIFF_RATIO` × capacity): a
    /// stiff VP's correction reaches far beyond one ring of neighbours, so a patch step there
    /// fails and costs a pass (the small breakthrough scene without this test: +30 to +37 %
    /// EOS passes and +4 to +8 % flow time; with it +20 % EOS passes, all cheap ones, and the
    /// flow time unchanged).
    fn patch_not_stiff(&self) -> bool {
        self.proj
            .iter()
            .all(|&i| self.row_conductance(i) <= STIFF_RATIO * self.cap[i])
    }

    /// Fills `self.proj` with the VPs whose last pass left them beyond tolerance, in index
    /// order; `false` if there are more than `limit` (or none, or `limit` is 0).
    fn collect_beyond(&mut self, opt: &ImplicitOptions, limit: usize) -> bool {
        self.proj.clear();
        if limit == 0 {
            return false;
        }
        for (i, s) in self.split.iter().enumerate() {
            if let Some(s) = s {
                let r = (s.pressure - self.p[i]).abs();
                if r > opt.eos_tolerance(s.pressure) {
                    if self.proj.len() == limit {
                        self.proj.clear();
                        return false;
                    }
                    self.proj.push(i);
                }
            }
        }
        !self.proj.is_empty()
    }

    /// Solves `(diag(c) + L_W) δ = rhs` in place with the current factor or preconditioner.
    /// PCG starts from `guess` (an increment \[Pa\] and the factor to scale it by) or from zero.
    fn linear_solve(
        &mut self,
        opt: &ImplicitOptions,
        rep: &mut ImplicitReport,
        guess: Option<(&[f64], f64)>,
        pressure: &[f64],
    ) {
        let pat = self.pattern.as_mut().expect("pattern built in ensure");
        match opt.linear_solver {
            LinearSolver::Cholesky => pat.solve(&mut self.rhs),
            LinearSolver::Pcg => {
                match guess {
                    Some((g, k)) => {
                        for (x, g) in self.x.iter_mut().zip(g) {
                            *x = k * g;
                        }
                    }
                    None => self.x.iter_mut().for_each(|v| *v = 0.0),
                }
                // Residual weighted by 1/c_i: with an exact Jacobian the next EOS residual is
                // ρ_i/c_i (ρ the linear residual), whereas the Jacobi-scaled ρ_i/A_ii
                // underestimates it by A_ii/c_i, which reaches 1e4–1e7 at a VP whose channels
                // or slot link dominate its capacity; there the Jacobi test stopped CG with a
                // zero correction while the EOS residual stood at 1.4 kPa (coupled run,
                // tests/stiff_link.rs). Each VP stops at the larger of the relative tolerance
                // and its floor (a fraction of its EOS tolerance at the level-n pressure, the
                // smaller one where the pressure rises), folded into its weight: the test is
                // then `max_i |r_i|·w_i ≤ 1`.
                let rel = opt.pcg_rel_tol * self.pcg.scaled_max(&self.rhs);
                for ((w, c), p) in self.inv_cap.iter_mut().zip(&self.cap).zip(pressure) {
                    let floor = opt.pcg_floor * opt.eos_tolerance(*p);
                    *w = 1.0 / (c * rel.max(floor).max(f64::MIN_POSITIVE));
                }
                let o = self.pcg.solve(
                    pat.lower(),
                    &self.rhs,
                    &mut self.x,
                    0.0,
                    1.0,
                    opt.pcg_max_iterations,
                    Some(&self.inv_cap),
                );
                rep.linear_iterations += o.iterations;
                if !o.converged {
                    rep.linear_unconverged += 1;
                }
                self.rhs.copy_from_slice(&self.x);
            }
        }
    }

    /// One backward-Euler attempt; on success the state is advanced.
    fn attempt(
        &mut self,
        net: &Network,
        st: &mut FlowState,
        fl: &Fluids,
        dt: f64,
        opt: &ImplicitOptions,
        last_level: bool,
        rep: &mut ImplicitReport,
    ) -> Result<(), FlowError> {
        let n = net.n_vp();
        for i in 0..n {
            let v = st.volume[i] + st.dvdt[i] * dt;
            if !(v > 0.0) {
                return Err(FlowError::BadState {
                    vp: i,
                    state: "volume became non-positive (dV/dt too negative for this step)",
                    m_q: st.m_q[i],
                    m_p: st.m_p[i],
                    volume: v,
                    temperature: st.temperature[i],
                });
            }
            self.v1[i] = v;
            self.out_q[i] = 0.0; // Σ liquid mass conductance around VP i
            self.out_p[i] = 0.0; // Σ gas mass conductance
            self.link_diag[i] = 0.0;
            self.rhs[i] = 0.0;
        }
        // Frozen mass conductances (upwinding at level n): symmetric per channel, so the
        // mass-form Jacobian `diag(V/(Δt·∂P/∂m)) + L_M` is SPD and exact for a single phase.
        let (a, b, h, tl) = (net.vp_a(), net.vp_b(), net.apertures(), net.t_over_l());
        let (mu_q, mu_p) = (fl.mu_q, fl.mu_p);
        let (aq, ap, rq, rp) = (&st.alpha_q, &st.alpha_p, &st.rho_q, &st.rho_p);
        self.wc
            .par_chunks_mut(VP_CHUNK)
            .enumerate()
            .for_each(|(k, wc)| {
                for (m, w) in wc.iter_mut().enumerate() {
                    let c = k * VP_CHUNK + m;
                    for (o, up) in [(0, a[c] as usize), (2, b[c] as usize)] {
                        let (cq, cp) = layer_conductances(h[c], aq[up], ap[up], mu_q, mu_p);
                        w[o] = rq[up] * cq * tl[c];
                        w[o + 1] = rp[up] * cp * tl[c];
                    }
                }
            });
        // Two passes: the per-phase conductance sums first, which weight each VP's `V·∂P/∂m`
        // and so its phase factors (`phase_factors`), then the Jacobian's channel weights and
        // the first right-hand side with those factors.
        for c in 0..a.len() {
            let (ia, ib) = (a[c] as usize, b[c] as usize);
            let k = if st.pressure[ia] - st.pressure[ib] >= 0.0 {
                0
            } else {
                2
            };
            let (wq, wp) = (self.wc[c][k], self.wc[c][k + 1]);
            self.out_q[ia] += wq;
            self.out_q[ib] += wq;
            self.out_p[ia] += wp;
            self.out_p[ib] += wp;
        }
        let (lv, lr, lh, ltl) = (
            net.link_vp(),
            net.link_reservoir(),
            net.link_apertures(),
            net.link_t_over_l(),
        );
        for l in 0..lv.len() {
            let i = lv[l] as usize;
            let r = &self.res[lr[l] as usize];
            let dp = r.pressure - st.pressure[i];
            let (aq, ap, rq, rp) = r.upwind(st, i, dp);
            let (cq, cp) = layer_conductances(lh[l], aq, ap, fl.mu_q, fl.mu_p);
            self.lw[l] = [rq * cq * ltl[l], rp * cp * ltl[l]];
            self.out_q[i] += self.lw[l][0];
            self.out_p[i] += self.lw[l][1];
        }
        for i in 0..n {
            // The liquid's `V·∂P/∂m` of a VP without liquid depends on level n only: once
            // per attempt (an EOS root).
            self.sq_absent[i] = if st.m_q[i] == 0.0 {
                st.absent_liquid_dp_dm(fl, i)
            } else {
                f64::NAN
            };
            let (d, fq, fp) = Self::phase_factors(
                fl,
                st,
                None,
                i,
                self.out_q[i],
                self.out_p[i],
                self.sq_absent[i],
            );
            self.sig_q[i] = fq;
            self.sig_p[i] = fp;
            self.cap[i] = self.v1[i] / (d * dt);
            // Volume change at fixed mass, in mass-equivalent units: −(K/(V∂P/∂m))·dV/dt.
            self.rhs[i] = -st.bulk_modulus[i] / d * st.dvdt[i];
        }
        for c in 0..a.len() {
            let (ia, ib) = (a[c] as usize, b[c] as usize);
            let dp = st.pressure[ia] - st.pressure[ib];
            let k = if dp >= 0.0 { 0 } else { 2 };
            let (wq, wp) = (self.wc[c][k], self.wc[c][k + 1]);
            self.w[c] = self.sym_weight(ia, ib, wq, wp);
            // Each row's own factors: the right-hand side needs no symmetry.
            self.rhs[ia] -= (self.sig_q[ia] * wq + self.sig_p[ia] * wp) * dp;
            self.rhs[ib] += (self.sig_q[ib] * wq + self.sig_p[ib] * wp) * dp;
        }
        for l in 0..lv.len() {
            let i = lv[l] as usize;
            let dp = self.res[lr[l] as usize].pressure - st.pressure[i];
            let [wq, wp] = self.lw[l];
            let wl = self.sig_q[i] * wq + self.sig_p[i] * wp;
            self.link_diag[i] += wl;
            self.rhs[i] += wl * dp;
        }
        for i in 0..n {
            self.diag[i] = self.link_diag[i] + self.cap[i];
            self.net_q[i] = self.out_q[i];
            self.net_p[i] = self.out_p[i];
        }
        self.swq.clone_from(&self.net_q);
        self.swp.clone_from(&self.net_p);
        // Newton predictor: where the linear estimate of the step's pressure change is large
        // (the injection VP jumps by tens of MPa), the level-n tangent capacity is far from the
        // EOS's secant over the step, and the first solve lands far off (two-phase benchmark:
        // 21.7 MPa EOS residual, 5 EOS iterations). Replace it by the secant of a local
        // nonlinear prediction (3 EOS iterations). Only the Jacobian changes; the answer is still
        // decided by the EOS residual.
        for i in 0..n {
            // |rhs/A_ii| > threshold, without a division per VP.
            let a_ii = self.cap[i] + self.sig_q[i] * self.out_q[i] + self.sig_p[i] * self.out_p[i];
            if self.rhs[i].abs() > opt.predictor_threshold * a_ii {
                let dj = self.rhs[i] / a_ii;
                if let Some(c) = self.local_secant(net, st, fl, i, dt, dj, opt) {
                    self.diag[i] += c - self.cap[i];
                    self.cap[i] = c;
                    rep.predicted += 1;
                }
            }
        }
        let pcg = opt.linear_solver == LinearSolver::Pcg;
        let pat = self.pattern.as_mut().expect("pattern built in ensure");
        let reuse = !pcg
            && self.factor_valid
            && self.factor_dt == dt
            && self.factor_age < opt.jacobian_reuse
            && !self.force_fresh;
        if reuse {
            self.factor_age += 1;
            self.stale_used = true;
        } else {
            pat.assemble(&self.diag, &self.w);
            if pcg {
                self.pcg.prepare(pat.lower(), opt.preconditioner)?;
            } else {
                pat.factorize()?;
                rep.factorizations += 1;
            }
            self.cap_f.clone_from(&self.cap);
            self.factor_dt = dt;
            self.factor_age = 1;
            self.factor_valid = !pcg;
            self.stale_used = false;
        }
        let warm = (pcg && opt.pcg_warm_start)
            .then(|| st.warm_increment(dt))
            .flatten();
        self.linear_solve(opt, rep, warm, &st.pressure);
        if pcg && opt.pcg_warm_start {
            st.set_warm_increment(&self.rhs, dt);
        }
        for i in 0..n {
            self.p[i] = st.pressure[i] + self.rhs[i];
        }
        let mut last_res = f64::INFINITY;
        // Whether the previous pass was followed by local projections (then the next one is
        // followed by a Newton step, so the two alternate).
        let mut projected_last = false;
        // Whether `mq, mp, split` hold this attempt's previous pass (v1 and T are fixed within
        // an attempt), so that a VP can start from, or reuse, its previous iterate's split.
        let mut have_prev = false;
        // Fluxes scaled by the positivity limiter in the last full pass.
        let mut limited = 0;
        // A pass already made by `local_pass` (after projections).
        let mut pending = None;
        // Patch Newton rounds made, the residual before the last patch round.
        let mut patch_rounds = 0;
        let mut last_patch = f64::INFINITY;
        // The largest residual of every pass that reached the convergence test.
        let mut history: Vec<f64> = Vec::new();
        for _ in 0..opt.max_iterations {
            rep.iterations += 1;
            let pass = match pending.take() {
                Some(pass) => pass,
                None => {
                    limited = self.mass_fluxes(net, st, fl, dt);
                    // Masses from the fluxes: each flux added once and subtracted once (gathered per
                    // VP in CSR order), then the phase split, in one pass over the VPs — in parallel
                    // over fixed VP ranges (each VP's result is its own; the max and the flag are
                    // order-free; an error is the lowest failing VP's, as sequentially).
                    let (ptr, adj) = net.adjacency();
                    let (lptr, lidx) = net.vp_links();
                    let (fq, fp, lfq, lfp) = (&self.fq, &self.fp, &self.lfq, &self.lfp);
                    let (p_it, v1, cap_f) = (&self.p, &self.v1, &self.cap_f);
                    let (abs_tol, rel_tol) = (opt.abs_tol, opt.rel_tol);
                    let st_ref: &FlowState = st;
                    // Ok: (max |r| over the VPs that split, all within tolerance, overfilled VPs).
                    type Chunk = (usize, Result<(f64, bool, usize), FlowError>);
                    let combine = |a: Chunk, b: Chunk| -> Chunk {
                        match (&a.1, &b.1) {
                            (Ok((ra, oa, na)), Ok((rb, ob, nb))) => (
                                a.0.min(b.0),
                                Ok((ra.max(*rb), *oa && *ob && na + nb == 0, na + nb)),
                            ),
                            (Err(_), Err(_)) => {
                                if a.0 <= b.0 {
                                    a
                                } else {
                                    b
                                }
                            }
                            (Err(_), _) => a,
                            _ => b,
                        }
                    };
                    let (_, res) =
                        self.net_q
                            .par_chunks_mut(VP_CHUNK)
                            .zip(self.net_p.par_chunks_mut(VP_CHUNK))
                            .zip(self.mq.par_chunks_mut(VP_CHUNK))
                            .zip(self.mp.par_chunks_mut(VP_CHUNK))
                            .zip(self.rhs.par_chunks_mut(VP_CHUNK))
                            .zip(self.split.par_chunks_mut(VP_CHUNK))
                            .zip(self.overfilled.par_chunks_mut(VP_CHUNK))
                            .enumerate()
                            .map(
                                |(
                                    k,
                                    ((((((net_q, net_p), mq_out), mp_out), rhs), split), over),
                                )|
                                 -> Chunk {
                                    let i0 = k * VP_CHUNK;
                                    let mut max_res: f64 = 0.0;
                                    let mut ok = true;
                                    let mut n_over = 0;
                                    for m in 0..net_q.len() {
                                        let i = i0 + m;
                                        let (nq, np) =
                                            gather(i, ptr, adj, lptr, lidx, fq, fp, lfq, lfp);
                                        net_q[m] = nq;
                                        net_p[m] = np;
                                        let slot = VpSlot {
                                            mq: &mut mq_out[m],
                                            mp: &mut mp_out[m],
                                            split: &mut split[m],
                                            over: &mut over[m],
                                            rhs: &mut rhs[m],
                                        };
                                        match eos_vp(
                                            st_ref, i, nq, np, dt, v1[i], have_prev, slot, p_it[i],
                                            cap_f[i], abs_tol, rel_tol,
                                        ) {
                                            Ok(Some((r, bad))) => {
                                                max_res = max_res.max(r.abs());
                                                if bad {
                                                    ok = false;
                                                }
                                            }
                                            Ok(None) => {
                                                n_over += 1;
                                                ok = false;
                                            }
                                            Err(e) => return (i0, Err(e)),
                                        }
                                    }
                                    (i0, Ok((max_res, ok, n_over)))
                                },
                            )
                            .reduce(|| (usize::MAX, Ok((0.0, true, 0))), combine);
                    res?
                }
            };
            let (max_res, ok, n_over) = pass;
            // Endgame: after a global solve, few VPs are left beyond tolerance (a fractured
            // reference step: ~60, then ~5, out of 5 400; an unfractured one: 2 of 4 700 after
            // its first solve), none of them stiff. A Newton step on a patch around them, then
            // an EOS pass only there, replaces a global PCG solve and a full pass, while it
            // halves the residual per round. The acceptance test is unchanged
            // (docs/performance/flow.md, "Session 12" and "Session 14").
            if !ok
                && n_over == 0
                && limited == 0
                && !self.full_passes_only
                && patch_rounds < PATCH_ROUNDS
                && max_res <= 0.5 * last_patch
                && self.collect_beyond(opt, opt.patch_newton_max)
                && self.patch_not_stiff()
            {
                last_patch = max_res;
                patch_rounds += 1;
                rep.patch_steps += 1;
                self.patch_newton(net);
                have_prev = true;
                projected_last = true;
                pending = self.local_pass(net, st, fl, dt, opt)?;
                continue;
            }
            have_prev = true;
            if n_over > 0 || (!ok && !projected_last) {
                // Local projections (nonlinear Gauss–Seidel, in index order) of
                // - VPs whose iterate overfilled them: Newton overshot (the EOS stiffens by
                //   10–1000× where a gas pocket is squeezed out, so the tangent from the soft
                //   side under-predicts the pressure that makes room);
                // - "stiff" VPs beyond (10×) their tolerance whose conductance exceeds
                //   STIFF_RATIO × their capacity: their EOS residual amplifies a pressure
                //   error relative to the neighbours by 1 + W/c (5e4 for a squeezed liquid
                //   sliver), so a kink the Jacobian cannot see (a limited phase, a reversed
                //   upwind) throws them far off after every global step.
                // - once the iteration stalls, any VP beyond FAR_OFF × its tolerance: Newton
                //   oscillating between the soft and the stiff side of a gas pocket being
                //   crushed (coupled run, step ≈ 42 950: a 5e-14 m³ VP losing 25 % of its
                //   volume per step, residuals alternating −4 MPa / +2 GPa, W/c only 15).
                // Each is set to the root of its own EOS residual with the neighbours held at
                // the iterate; then the pass is redone. The acceptance test is unchanged.
                // Beyond 10× the tolerance while Newton converges (a residual it is about to
                // remove quadratically is not worth a pass: with 1× always, the liquid
                // benchmark took 58 EOS iterations instead of 41, with 10× 43); beyond 1× once
                // it stalls (the residual fell by less than 0.3: with 10× always, the coupled
                // run stalled at 1.1–1.6 kPa, inside 10× its 210 Pa tolerance).
                let stalled = max_res > 0.3 * last_res;
                let stiff_factor = if stalled { 1.0 } else { 10.0 };
                let mut any = false;
                self.proj.clear();
                for i in 0..n {
                    let project = self.overfilled[i]
                        || match &self.split[i] {
                            Some(s) if !projected_last => {
                                let r = (s.pressure - self.p[i]).abs();
                                let tol = opt.eos_tolerance(s.pressure);
                                (r > stiff_factor * tol
                                    && self.row_conductance(i) > STIFF_RATIO * self.cap[i])
                                    || (stalled && r > FAR_OFF * tol)
                            }
                            _ => false,
                        };
                    if project {
                        self.p[i] = self.local_pressure(net, st, fl, i, dt)?;
                        rep.projected += 1;
                        self.proj.push(i);
                        any = true;
                    }
                }
                if any {
                    projected_last = true;
                    // The next pass: only the projected VPs' channels and neighbours change.
                    if limited == 0 && !self.full_passes_only {
                        pending = self.local_pass(net, st, fl, dt, opt)?;
                    }
                    continue;
                }
            }
            projected_last = false;
            if !max_res.is_finite() {
                return Err(FlowError::NotConverged {
                    dt,
                    iterations: rep.iterations,
                    residual: max_res,
                });
            }
            if ok {
                // Accept: masses are exactly m^n + Δt·ΣF; the pressure is the EOS pressure.
                for i in 0..n {
                    st.m_q[i] = self.mq[i];
                    st.m_p[i] = self.mp[i];
                    st.volume[i] = self.v1[i];
                    let s = self.split[i].expect("split computed above");
                    st.store(i, &s);
                    st.remember(i, &s);
                }
                st.flux_q.copy_from_slice(&self.fq);
                st.flux_p.copy_from_slice(&self.fp);
                st.link_flux_q.copy_from_slice(&self.lfq);
                st.link_flux_p.copy_from_slice(&self.lfp);
                for c in 0..net.n_channels() {
                    st.transported_q[c] += dt * self.fq[c];
                    st.transported_p[c] += dt * self.fp[c];
                }
                for l in 0..net.n_links() {
                    st.link_transported_q[l] += dt * self.lfq[l];
                    st.link_transported_p[l] += dt * self.lfp[l];
                    st.injected_q += dt * self.lfq[l];
                    st.injected_p += dt * self.lfp[l];
                }
                st.transport_time += dt;
                st.time += dt;
                st.counts.limited_fluxes += limited;
                rep.limited_fluxes += limited;
                rep.residual = rep.residual.max(max_res);
                return Ok(());
            }
            // Diverging iterations are abandoned early (the caller halves the step), and so
            // are stagnating ones unless no smaller part is left: no new low of the residual
            // by STALL_FACTOR within STALL_WINDOW passes (the Newton steps and projections
            // that alternate between two overfilled or drained VPs repeat the same two
            // residuals for all 40 iterations).
            if max_res > 1e3 * last_res.max(1.0) {
                break;
            }
            history.push(max_res);
            if !last_level && history.len() > STALL_WINDOW {
                let k = history.len() - STALL_WINDOW;
                let before = history[..k].iter().fold(f64::INFINITY, |a, &b| a.min(b));
                let recent = history[k..].iter().fold(f64::INFINITY, |a, &b| a.min(b));
                if recent > STALL_FACTOR * before {
                    break;
                }
            }
            if pcg || max_res > 0.3 * last_res {
                // Slow convergence: the modulus changed over the step (a gas pocket being
                // compressed). Refresh the capacities with the iterate's modulus and refactor.
                // With PCG this is done at every iteration (assembly and IC(0) are one pass
                // over the pattern): Newton with the current diagonal converges faster.
                // The conductances follow the iterate's flow directions too (those the
                // fluxes use): a link or channel whose flow reversed within the step has
                // another upwind composition, and with the level-n one the iteration only
                // contracts by 1 − W_true/W_level-n per iteration (0.58 at the injection VP
                // of tests/stiff_link.rs, whose slot link turned from two-phase outflow to
                // liquid inflow) or diverges where the true conductance is twice or more.
                self.iterate_sums(net);
                for i in 0..n {
                    let (d, fq, fp) = Self::phase_factors(
                        fl,
                        st,
                        self.split[i].as_ref(),
                        i,
                        self.swq[i],
                        self.swp[i],
                        self.sq_absent[i],
                    );
                    self.sig_q[i] = fq;
                    self.sig_p[i] = fp;
                    let cap = self.v1[i] / (d * dt);
                    self.rhs[i] *= cap / self.cap_f[i];
                    self.cap[i] = cap;
                    self.diag[i] = cap;
                }
                let w_changed = self.iterate_weights(net);
                let pat = self.pattern.as_mut().expect("pattern built in ensure");
                if pcg && !w_changed {
                    // Only the diagonal changed: re-sum it, keep the step's preconditioner.
                    pat.set_diagonal(&self.diag, &self.w);
                    self.pcg.refresh_diagonal(pat.lower())?;
                } else if pcg {
                    // Off-diagonals changed too; the step's IC(0) is still an SPD
                    // preconditioner of the new matrix.
                    pat.assemble(&self.diag, &self.w);
                    self.pcg.refresh_values(pat.lower())?;
                } else {
                    pat.assemble(&self.diag, &self.w);
                    pat.factorize()?;
                    rep.factorizations += 1;
                }
                self.cap_f.clone_from(&self.cap);
                self.factor_dt = dt;
                self.factor_age = 1;
                self.factor_valid = !pcg;
                self.stale_used = false;
            }
            last_res = max_res;
            self.linear_solve(opt, rep, None, &st.pressure);
            for i in 0..n {
                self.p[i] += self.rhs[i];
            }
        }
        Err(FlowError::NotConverged {
            dt,
            iterations: rep.iterations,
            residual: last_res,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::reference_like;

    /// The liquid's `V·∂P/∂m_q` where a VP holds none, by Newton from the saturated liquid
    /// (`FlowState::absent_liquid_dp_dm`, the implicit step's row scale of a gas-only VP),
    /// equals the cubic-root value of `absent_dp_dm` to 1e-9 relative over 0.5–150 MPa and
    /// 280–600 K (above the critical temperature both are the same function: the fallback).
    #[test]
    fn absent_liquid_derivative_matches_the_cubic_root() {
        let fl = Fluids::table1();
        let s = reference_like(12, 12, 5);
        let n = s.network.n_vp();
        let mut worst: f64 = 0.0;
        for t in [280.0, 343.15, 450.0, 600.0] {
            let p: Vec<f64> = (0..n)
                .map(|i| 0.5e6 + 149.5e6 * (i as f64) / (n as f64 - 1.0))
                .collect();
            let mut st = FlowState::from_pressure(
                &s.network,
                &fl,
                s.volume.clone(),
                vec![0.0; n],
                &p,
                &vec![0.0; n],
                vec![t; n],
            )
            .unwrap();
            st.refresh_coefficients(&fl);
            for i in 0..n {
                let fast = st.absent_liquid_dp_dm(&fl, i);
                let slow = absent_dp_dm(&fl, &st, i, Branch::Liquid);
                let rel = (fast - slow).abs() / slow;
                assert!(rel <= 1e-9, "T {t} P {:e}: {fast:e} vs {slow:e}", p[i]);
                worst = worst.max(rel);
            }
        }
        println!("worst relative difference {worst:e}");
    }

    /// The EOS pass after local projections, made only where the projections change anything
    /// (`local_pass`), gives the full pass's state bit for bit: two 1e-7 s steps of the
    /// benchmark's liquid state (84 × 84 VPs, injection at 90 MPa), which project stiff VPs,
    /// with and without it.
    #[test]
    fn local_pass_equals_the_full_pass() {
        let fl = Fluids::table1();
        let s = reference_like(84, 84, 1);
        let net = &s.network;
        let st0 = s.ripple_state(&fl, 1.0).unwrap();
        // Without patch steps, which full passes never take (with the phase factors the
        // second step's endgame takes one).
        let opt = ImplicitOptions {
            patch_newton_max: 0,
            ..Default::default()
        };
        let run = |full: bool| {
            let mut im = ImplicitSolver {
                full_passes_only: full,
                ..Default::default()
            };
            let mut st = st0.clone();
            let mut projected = 0;
            for _ in 0..2 {
                projected += im.step(net, &mut st, &fl, 1e-7, &opt).unwrap().projected;
            }
            (st, projected)
        };
        let (local, n_local) = run(false);
        let (full, n_full) = run(true);
        println!("projections in two steps: {n_local}");
        assert!(
            n_local > 0,
            "the steps must project for the test to mean anything"
        );
        assert_eq!(n_local, n_full);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for (a, b) in [
            (&local.pressure, &full.pressure),
            (&local.m_q, &full.m_q),
            (&local.m_p, &full.m_p),
            (&local.rho_q, &full.rho_q),
            (&local.flux_q, &full.flux_q),
        ] {
            assert_eq!(bits(a), bits(b));
        }
    }
}
