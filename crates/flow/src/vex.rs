//! Runs a kernel compiled for AVX2 when the CPU has it (x86-64 only, chosen at run time).
//!
//! The explicit sub-step's loops are scalar, dependency-bound code over ~17 per-VP arrays.
//! Built for baseline x86-64 (SSE2) every arithmetic instruction destroys one of its operands,
//! so about a fifth of the mass update's instructions were register copies, and 16 registers
//! did not hold the slice pointers (docs/performance/flow.md, "Session 9"). The same code
//! compiled with the VEX encoding (three-operand forms) runs the same IEEE operations in the
//! same order — Rust never contracts `a*b + c` into a fused multiply–add, and LLVM does not
//! reorder floating-point reductions — so the bits do not depend on which copy runs
//! (`explicit::tests::avx2_copies_give_the_baseline_bits` compares both). Why not
//! `-C target-cpu=x86-64-v3` for the workspace: a binary built that way would not start on a
//! CPU without AVX2.

/// Calls `f` in a function compiled with AVX2 enabled if this CPU has it, else directly.
/// `f` should be `#[inline(always)]` (closure or function) so that its body is compiled into
/// the AVX2 copy; `POREFRAC_NO_AVX2=1` forces the baseline copy (for comparisons).
#[inline(always)]
pub(crate) fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if available() {
        // SAFETY: the CPU supports AVX2 (checked by `available`); the only `unsafe` of the crate.
        #[allow(unsafe_code)]
        return unsafe { with_avx2(f) };
    }
    f()
}

/// 0: not decided yet, 1: AVX2 copies, 2: baseline copies.
#[cfg(target_arch = "x86_64")]
static MODE: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

/// Whether the AVX2 copies run: the CPU has AVX2 and `POREFRAC_NO_AVX2` is not `1` (decided
/// once per process).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn available() -> bool {
    use std::sync::atomic::Ordering::Relaxed;
    match MODE.load(Relaxed) {
        1 => true,
        2 => false,
        _ => {
            let on = std::arch::is_x86_feature_detected!("avx2")
                && std::env::var("POREFRAC_NO_AVX2").map_or(true, |v| v != "1");
            MODE.store(if on { 1 } else { 2 }, Relaxed);
            on
        }
    }
}

/// Forces the baseline copies (`true`) or re-enables the detection (`false`), for tests that
/// compare the two. Harmless to tests running at the same time: both copies give the same bits.
#[cfg(all(test, target_arch = "x86_64"))]
pub(crate) fn force_baseline(on: bool) {
    MODE.store(if on { 2 } else { 0 }, std::sync::atomic::Ordering::Relaxed);
}

/// Whether the AVX2 copies run (never off x86-64).
#[cfg(not(target_arch = "x86_64"))]
pub(crate) fn available() -> bool {
    false
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}
