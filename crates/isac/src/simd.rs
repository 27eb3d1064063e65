//! Wider registers for the vectorised inner loops, where the CPU has them.
//!
//! The default x86-64 target guarantees SSE2 only (two `f64` lanes). The crate's `dispatch` runs a
//! closure compiled for AVX2 (four lanes) when the CPU has it. The loops it is used on do
//! the same IEEE operations in the same order per lane whatever the register width (no
//! fused multiply-add, no reassociated sums), so the results are the same bits either way;
//! the property tests of the callers compare both paths.

use std::sync::atomic::{AtomicBool, Ordering};

static WIDE: AtomicBool = AtomicBool::new(true);

/// Allows (the default) or forbids the AVX2 code paths, process-wide. The results are the
/// same either way; this exists to measure the difference (`cargo bench -p isac -- simd`) and
/// to check the claim on your own CPU.
pub fn set_wide_registers(allowed: bool) {
    WIDE.store(allowed, Ordering::Relaxed);
}

/// Whether the AVX2 code paths run: allowed and supported by this CPU.
pub fn wide_registers() -> bool {
    #[cfg(target_arch = "x86_64")]
    if WIDE.load(Ordering::Relaxed) {
        return std::arch::is_x86_feature_detected!("avx2");
    }
    false
}

/// Runs `f`, compiled for AVX2 when [`wide_registers`] (`f` must be `#[inline(always)]`:
/// its body is inlined into the AVX2 function).
#[inline(always)]
pub(crate) fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if wide_registers() {
        return avx2::run(f);
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx2 {
    /// The library's one `unsafe`, for a measured reason: a trial of the proposed method
    /// runs about twice as fast with the Gauss-Newton rounds in AVX2 registers as in the
    /// default target's SSE2 (`cargo bench -p isac -- simd` compares both in one run).
    #[inline(always)]
    pub(super) fn run<R>(f: impl FnOnce() -> R) -> R {
        #[target_feature(enable = "avx2")]
        fn compiled_for_avx2<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        debug_assert!(std::arch::is_x86_feature_detected!("avx2"));
        // SAFETY: a `target_feature` function may only run on a CPU with that feature; the
        // only caller, `dispatch`, checks `is_x86_feature_detected!("avx2")` first (in
        // `wide_registers`).
        unsafe { compiled_for_avx2(f) }
    }
}
