//! The one run-time check for the AVX2 + FMA builds of the hot kernels
//! (kinematics, model derivatives, RK4 sensitivities), so every kernel agrees
//! on when the wide build runs.

/// AVX2 and FMA detected on this CPU.
pub(crate) fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Run `f` compiled for AVX2 and FMA when the CPU has them, else as is.
///
/// The arithmetic is the same (Rust never contracts a·b + c into an FMA), so
/// the results are bit-identical; the three-operand VEX forms and wider moves
/// only need fewer instructions. `f`'s body is inlined into the AVX2 copy
/// (one call site), and so are the `#[inline(always)]` functions it calls.
#[inline(always)]
pub(crate) fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if available() {
        #[target_feature(enable = "avx2,fma")]
        fn avx2<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        // SAFETY: AVX2 and FMA were detected at run time just above.
        return unsafe { avx2(f) };
    }
    f()
}
