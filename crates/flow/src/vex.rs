//! Runs a kernel compiled for AVX-512 or AVX2 when the CPU has it (x86-64 only, chosen at run
//! time).
//!
//! The explicit sub-step's loops are scalar, dependency-bound code over ~17 per-VP arrays.
//! Built for baseline x86-64 (SSE2) every arithmetic instruction destroys one of its operands,
//! so about a fifth of the mass update's instructions were register copies, and 16 registers
//! did not hold the slice pointers (docs/performance/flow.md, "Session 9"). The same code
//! compiled with the VEX encoding (three-operand forms) runs the same IEEE operations in the
//! same order; compiled with AVX-512 (EVEX) it also has 32 vector registers, so fewer values
//! are spilled (−7 % of a two-phase sub-step on a Zen 5, docs/performance/flow.md,
//! "Session 23"). Rust never contracts `a*b + c` into a fused multiply–add, and LLVM does not
//! reorder floating-point reductions, so the bits do not depend on which copy runs
//! (`explicit::tests::vector_copies_give_the_baseline_bits` compares all three). Why not
//! `-C target-cpu=x86-64-v3` or `-v4` for the workspace: a binary built that way would not
//! start on a CPU without those extensions.

/// Which copy of the kernels runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Level {
    /// Baseline x86-64 (SSE2), or any other architecture.
    Baseline,
    /// AVX2 (VEX encoding, 16 vector registers).
    Avx2,
    /// AVX-512 F/VL/DQ/BW (EVEX encoding, 32 vector registers).
    Avx512,
}

/// Calls `f` in a function compiled with the widest instruction set of [`level`], or directly.
/// `f` should be `#[inline(always)]` (closure or function) so that its body is compiled into
/// each copy. `POREFRAC_NO_AVX2=1` forces the baseline copy, `POREFRAC_NO_AVX512=1` at most
/// the AVX2 copy (for comparisons).
#[inline(always)]
pub(crate) fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    match level() {
        // SAFETY: the CPU supports the copy's features (checked by `level`); with the AVX2
        // call below, the only `unsafe` of the crate.
        #[allow(unsafe_code)]
        Level::Avx512 => return unsafe { with_avx512(f) },
        // SAFETY: as above, for AVX2.
        #[allow(unsafe_code)]
        Level::Avx2 => return unsafe { with_avx2(f) },
        Level::Baseline => {}
    }
    f()
}

/// 0: not decided yet, else `1 + Level as u8`.
#[cfg(target_arch = "x86_64")]
static MODE: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

/// The copy that runs: the widest this CPU supports and the environment allows (decided once
/// per process).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn level() -> Level {
    use std::sync::atomic::Ordering::Relaxed;
    match MODE.load(Relaxed) {
        1 => Level::Baseline,
        2 => Level::Avx2,
        3 => Level::Avx512,
        _ => {
            let l = supported();
            MODE.store(1 + l as u8, Relaxed);
            l
        }
    }
}

/// The widest level this CPU supports and the environment allows.
#[cfg(target_arch = "x86_64")]
pub(crate) fn supported() -> Level {
    let off = |var: &str| std::env::var(var).is_ok_and(|v| v == "1");
    if !std::arch::is_x86_feature_detected!("avx2") || off("POREFRAC_NO_AVX2") {
        Level::Baseline
    } else if std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512vl")
        && std::arch::is_x86_feature_detected!("avx512dq")
        && std::arch::is_x86_feature_detected!("avx512bw")
        && !off("POREFRAC_NO_AVX512")
    {
        Level::Avx512
    } else {
        Level::Avx2
    }
}

/// Forces one copy (`Some`, which must be supported) or re-enables the detection (`None`), for
/// tests that compare the copies. Harmless to tests running at the same time: every copy gives
/// the same bits.
#[cfg(all(test, target_arch = "x86_64"))]
pub(crate) fn force(l: Option<Level>) {
    MODE.store(
        l.map_or(0, |l| 1 + l as u8),
        std::sync::atomic::Ordering::Relaxed,
    );
}

/// The copy that runs (always the baseline off x86-64).
#[cfg(not(target_arch = "x86_64"))]
pub(crate) fn level() -> Level {
    Level::Baseline
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512vl,avx512dq,avx512bw")]
fn with_avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}
