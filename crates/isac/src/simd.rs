//! Wider registers for the vectorised inner loops, where the CPU has them.
//!
//! The default x86-64 target guarantees SSE2 only (two `f64` lanes). The crate's `dispatch`
//! runs a closure compiled for AVX2 (four lanes) or AVX-512 (eight lanes) when the CPU has
//! them. The loops it is used on do the same IEEE operations in the same order per lane
//! whatever the register width (no fused multiply-add, no reassociated sums), so the results
//! are the same bits either way; the property tests of the callers compare every path.

use std::sync::atomic::{AtomicU8, Ordering};

/// The vector registers the inner loops may run in, narrowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Registers {
    /// The default target's: SSE2 on x86-64 (two `f64` lanes), whatever other architectures
    /// guarantee.
    Baseline,
    /// AVX2 (four `f64` lanes).
    Avx2,
    /// AVX-512 F, VL, DQ and BW (eight `f64` lanes).
    Avx512,
}

impl Registers {
    /// Every kind, narrowest first.
    pub const ALL: [Registers; 3] = [Registers::Baseline, Registers::Avx2, Registers::Avx512];

    /// The name `FromStr` reads: `baseline`, `avx2` or `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Registers::Baseline => "baseline",
            Registers::Avx2 => "avx2",
            Registers::Avx512 => "avx512",
        }
    }

    /// The widest registers this CPU has (detected once).
    fn widest_supported() -> Registers {
        static WIDEST: std::sync::OnceLock<Registers> = std::sync::OnceLock::new();
        *WIDEST.get_or_init(Registers::detect_widest)
    }

    fn detect_widest() -> Registers {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") {
                let avx512 = has!("avx512f") && has!("avx512vl") && has!("avx512dq") && has!("avx512bw");
                return if avx512 { Registers::Avx512 } else { Registers::Avx2 };
            }
        }
        Registers::Baseline
    }
}

impl std::fmt::Display for Registers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Registers {
    type Err = crate::Error;

    fn from_str(s: &str) -> crate::Result<Self> {
        Registers::ALL
            .into_iter()
            .find(|r| r.name() == s)
            .ok_or_else(|| crate::Error::invalid("registers", s, "must be baseline, avx2 or avx512"))
    }
}

static LIMIT: AtomicU8 = AtomicU8::new(Registers::Avx512 as u8);

/// Caps the registers the inner loops use, process-wide (the default allows the widest). The
/// results are the same whatever the cap; this exists to measure the difference (`cargo bench
/// -p isac -- simd`) and to check that claim on your own CPU.
pub fn set_register_limit(limit: Registers) {
    LIMIT.store(limit as u8, Ordering::Relaxed);
}

/// Runs `f` with the registers capped at `limit` ([`set_register_limit`]), then restores the
/// cap that was in force before, also when `f` panics. The cap is process-wide: other
/// threads run under it meanwhile (with the same results), and calls on several threads at
/// once restore in the order they end.
pub fn with_register_limit<R>(limit: Registers, f: impl FnOnce() -> R) -> R {
    struct Restore(u8);
    impl Drop for Restore {
        fn drop(&mut self) {
            LIMIT.store(self.0, Ordering::Relaxed);
        }
    }
    let _restore = Restore(LIMIT.swap(limit as u8, Ordering::Relaxed));
    f()
}

/// The registers the inner loops run in: the widest this CPU has, within the limit.
pub fn registers() -> Registers {
    let limit = Registers::ALL[usize::from(LIMIT.load(Ordering::Relaxed))];
    Registers::widest_supported().min(limit)
}

/// Runs `f`, compiled for the [`registers`] in use (`f` must be `#[inline(always)]`: its body
/// is inlined into the function compiled for them).
#[inline(always)]
pub(crate) fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    dispatch_by_width(
        f,
        #[inline(always)]
        |f| f(),
        #[inline(always)]
        |f| f(),
    )
}

/// [`dispatch`] for loops laid out for a register width: `eight(arg)` (written for chunks of
/// 8 lanes) runs in AVX-512 registers, `four(arg)` (chunks of 4 lanes) in all others.
#[inline(always)]
pub(crate) fn dispatch_by_width<A, R>(arg: A, four: impl FnOnce(A) -> R, eight: impl FnOnce(A) -> R) -> R {
    match registers() {
        #[cfg(target_arch = "x86_64")]
        Registers::Avx512 => x86::avx512(
            #[inline(always)]
            || eight(arg),
        ),
        #[cfg(target_arch = "x86_64")]
        Registers::Avx2 => x86::avx2(
            #[inline(always)]
            || four(arg),
        ),
        _ => four(arg),
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    //! The library's two `unsafe` calls, for a measured reason: a trial of the proposed method
    //! (AWGN, M = 1) runs about twice as fast with the Gauss-Newton rounds in AVX2 registers
    //! as in the default target's SSE2, and the fading points of Fig. 4 about 1.3 times faster
    //! again in AVX-512 registers (`cargo bench -p isac -- simd` compares them in one run).

    #[inline(always)]
    pub(super) fn avx2<R>(f: impl FnOnce() -> R) -> R {
        #[target_feature(enable = "avx2")]
        fn compiled_for_avx2<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        debug_assert!(std::arch::is_x86_feature_detected!("avx2"));
        // SAFETY: a `target_feature` function may only run on a CPU with those features; the
        // only callers, `dispatch` and `dispatch_by_width`, take this path only when
        // `registers` found AVX2 with `is_x86_feature_detected!`.
        unsafe { compiled_for_avx2(f) }
    }

    #[inline(always)]
    pub(super) fn avx512<R>(f: impl FnOnce() -> R) -> R {
        #[target_feature(enable = "avx2,avx512f,avx512vl,avx512dq,avx512bw")]
        fn compiled_for_avx512<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        debug_assert!(std::arch::is_x86_feature_detected!("avx512bw"));
        // SAFETY: as for `avx2`: `registers` found every one of these features (AVX2,
        // AVX-512 F, VL, DQ and BW) with `is_x86_feature_detected!` before this path is taken.
        unsafe { compiled_for_avx512(f) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn register_names_parse_back() {
        for r in Registers::ALL {
            assert_eq!(r.name().parse::<Registers>(), Ok(r));
            assert_eq!(r.to_string(), r.name());
        }
        let err = "avx1024".parse::<Registers>().unwrap_err();
        assert!(err.is_bad_input() && err.to_string().contains("`registers` = avx1024"), "{err}");
    }
}
