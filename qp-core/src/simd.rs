//! Runtime selection of wider vector instructions for the hot kernels.
//!
//! The crates build for the baseline of their target (SSE2 on `x86_64`), so
//! that a binary runs on every CPU of the architecture. The kernels whose
//! time matters (the loop's passes over the rows, the structured Gram
//! products) are compiled a second time with AVX2 enabled, and the AVX2 copy
//! runs when the CPU has it, checked at run time (`is_x86_feature_detected!`
//! caches the answer: one load per call).
//!
//! Both copies are the same Rust code: AVX2 only lets the compiler use
//! 4-wide instead of 2-wide vectors. Floating-point operations are never
//! reordered or fused by the compiler (no FMA contraction, no reassociation),
//! so both copies give **bit-identical** results.
//!
//! Set the environment variable `QP_CORE_NO_AVX2` (to anything) before the
//! first solve to force the baseline copy, or call [`force_baseline`], e.g.
//! to compare the two.

#[cfg(target_arch = "x86_64")]
use std::sync::atomic::{AtomicU8, Ordering};

/// 0: not yet known, 1: off, 2: on.
#[cfg(target_arch = "x86_64")]
static STATE: AtomicU8 = AtomicU8::new(0);

/// Run the baseline copies from now on (`true`), or go back to the AVX2
/// copies where the CPU has them (`false`). Process-wide; for tests and
/// comparisons.
pub fn force_baseline(baseline: bool) {
    #[cfg(target_arch = "x86_64")]
    STATE.store(if baseline { 1 } else { 0 }, Ordering::Relaxed);
    #[cfg(not(target_arch = "x86_64"))]
    let _ = baseline;
}

/// Whether the AVX2 copies of the kernels run on this machine.
#[inline]
pub fn avx2_enabled() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        match STATE.load(Ordering::Relaxed) {
            1 => false,
            2 => true,
            _ => {
                let on = std::arch::is_x86_feature_detected!("avx2")
                    && std::env::var_os("QP_CORE_NO_AVX2").is_none();
                STATE.store(if on { 2 } else { 1 }, Ordering::Relaxed);
                on
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Define a function whose body is compiled twice, for the baseline and
/// with AVX2, the AVX2 copy running when [`avx2_enabled`] says so.
///
/// ```
/// qp_core::avx2_dispatch! {
///     /// `y += a x`.
///     pub fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
///         for (y, x) in y.iter_mut().zip(x) {
///             *y += a * x;
///         }
///     }
/// }
/// let mut y = vec![1.0; 5];
/// axpy(2.0, &[1.0, 2.0, 3.0, 4.0, 5.0], &mut y);
/// assert_eq!(y, vec![3.0, 5.0, 7.0, 9.0, 11.0]);
/// ```
///
/// The body must not be generic; everything it calls that should use AVX2
/// too must be `#[inline]` (or `#[inline(always)]`) so that it is compiled
/// into each copy.
#[macro_export]
macro_rules! avx2_dispatch {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident ( $($arg:ident : $ty:ty),* $(,)? ) $(-> $ret:ty)? $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn body($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                #[allow(clippy::too_many_arguments)]
                fn avx2($($arg: $ty),*) $(-> $ret)? {
                    body($($arg),*)
                }
                if $crate::simd::avx2_enabled() {
                    // SAFETY: the CPU supports AVX2 (checked at run time).
                    return unsafe { avx2($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}
