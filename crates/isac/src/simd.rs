//! Wider registers for the vectorised inner loops, where the CPU has them.
//!
//! The default x86-64 target guarantees SSE2 only (two `f64` lanes). [`dispatch`] runs a
//! closure compiled for AVX2 (four lanes) when the CPU has it. The loops it is used on do
//! the same IEEE operations in the same order per lane whatever the register width (no
//! fused multiply-add, no reassociated sums), so the results are the same bits either way;
//! the property tests of the callers compare both paths.

/// Runs `f`, compiled for AVX2 when this CPU has it (`f` must be `#[inline(always)]`-able:
/// its body is inlined into the AVX2 function).
#[inline(always)]
pub(crate) fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        return avx2::run(f);
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx2 {
    /// The library's one `unsafe`, for a measured reason: one trial of the proposed method
    /// runs 1.9 times faster with the Gauss-Newton rounds in AVX2 registers, and the Fig. 5
    /// sum-rate N·U·N path-loss terms 2.3 times faster (`cargo bench -p isac`: the rows
    /// `portable` and `dispatched` of `simd`).
    #[inline(always)]
    pub(super) fn run<R>(f: impl FnOnce() -> R) -> R {
        #[target_feature(enable = "avx2")]
        fn compiled_for_avx2<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        debug_assert!(std::arch::is_x86_feature_detected!("avx2"));
        // SAFETY: a `target_feature` function may only run on a CPU with that feature; the
        // only caller, `dispatch`, checks `is_x86_feature_detected!("avx2")` first.
        unsafe { compiled_for_avx2(f) }
    }
}
