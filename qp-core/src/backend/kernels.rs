//! The passes of the loop's direction over the rows, for [`GramSource`]
//! implementors who fuse them into a kernel of their own (as lmpc-walking's
//! structured Gram source does): what [`RangeSpace::direction`] must
//! compute, written once, with the AVX2 building blocks that give the same
//! bits as the baseline.
//!
//! A backend that keeps the default [`RangeSpace::direction`] never needs
//! this module. One that overrides it must return what
//! [`finish_direction`] returns on `G[:, W] lam` (the loop relies on the
//! bits: the baseline and the AVX2 copies of the loop must agree).
//!
//! [`GramSource`]: super::GramSource
//! [`RangeSpace::direction`]: super::RangeSpace::direction

use super::FullStep;
#[cfg(doc)]
use super::RangeSpace;

/// The default direction's passes after `md = G[:, W] lam`:
/// [`combine_direction`], then with `check` [`full_step`]; the values of
/// [`RangeSpace::direction`].
#[inline]
pub fn finish_direction(
    md: &mut [f64],
    c: &[f64],
    s: &[f64],
    check: Option<FullStep<'_>>,
) -> (f64, bool) {
    let big = combine_direction(md, c, s);
    (big, check.is_none_or(|fs| full_step(md, s, fs)))
}

/// The full step's row values `full = s + md` (the bits of `s + 1.0 * md`)
/// and whether some row free to block (`blocked == 0`) reaches or passes a
/// bound on it along a nonzero component: `md_j > 0` and `ub_j - s_j <=
/// md_j`, or `md_j < 0` and `lb_j - s_j >= md_j`. The loop's ratio test only
/// lets rows with `|md_j|` above its noise floor block, a subset of these,
/// so `false` is certain: the full step is taken. One branch-free pass that
/// vectorises (written once, compiled into the AVX2 copy of the loop too).
#[inline(always)]
pub fn full_step(md: &[f64], s: &[f64], fs: FullStep<'_>) -> bool {
    let m = md.len();
    let (s, lb, ub, blocked, full) = (
        &s[..m],
        &fs.lb[..m],
        &fs.ub[..m],
        &fs.blocked[..m],
        &mut fs.full[..m],
    );
    let mut any = 0u64;
    for j in 0..m {
        let (d, sj) = (md[j], s[j]);
        any += full_step_row(d, sj, lb[j], ub[j], blocked[j]) as u64;
        full[j] = sj + d;
    }
    any != 0
}

/// One row of [`full_step`]: may it stop a full step?
#[inline(always)]
pub fn full_step_row(d: f64, s: f64, lb: f64, ub: f64, blocked: f64) -> bool {
    let up = (d > 0.0) & (ub - s <= d);
    let down = (d < 0.0) & (lb - s >= d);
    (up | down) & (blocked == 0.0)
}

/// The loop's direction from `md = G[:, W] lam`: `md += c - s` (eq. 20,
/// 25), and return `big = max |md_in|, |c|, |s|` over the rows
/// (NaN skipped). The maximum of a set does not depend on the order it is
/// taken in, so the AVX2 copy (independent per-vector maxima, then one max
/// per accumulator) gives the same bits.
#[inline]
pub fn combine_direction(md: &mut [f64], c: &[f64], s: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2_enabled() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        return unsafe { combine_direction_avx2(md, c, s) };
    }
    // Four independent accumulators so that the pass vectorises.
    let (mut a0, mut a1, mut a2, mut a3) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut md4 = md.chunks_exact_mut(4);
    let (mut c4, mut s4) = (c.chunks_exact(4), s.chunks_exact(4));
    for ((d, c), s) in (&mut md4).zip(&mut c4).zip(&mut s4) {
        a0 = fmax(fmax(fmax(a0, d[0].abs()), c[0].abs()), s[0].abs());
        a1 = fmax(fmax(fmax(a1, d[1].abs()), c[1].abs()), s[1].abs());
        a2 = fmax(fmax(fmax(a2, d[2].abs()), c[2].abs()), s[2].abs());
        a3 = fmax(fmax(fmax(a3, d[3].abs()), c[3].abs()), s[3].abs());
        d[0] += c[0] - s[0];
        d[1] += c[1] - s[1];
        d[2] += c[2] - s[2];
        d[3] += c[3] - s[3];
    }
    for ((d, c), s) in md4
        .into_remainder()
        .iter_mut()
        .zip(c4.remainder())
        .zip(s4.remainder())
    {
        a0 = fmax(fmax(fmax(a0, d.abs()), c.abs()), s.abs());
        *d += c - s;
    }
    a0.max(a1).max(a2).max(a3)
}

/// [`combine_direction`] with AVX2: per 4 rows the maximum of the three
/// magnitudes (no loop-carried chain), then one max into one of two
/// accumulators. `max_pd(b, a)` is `b > a ? b : a`, [`fmax`]`(a, b)`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn combine_direction_avx2(md: &mut [f64], c: &[f64], s: &[f64]) -> f64 {
    use std::arch::x86_64::*;
    let m = md.len();
    let (c, s) = (&c[..m], &s[..m]);
    let full = m - m % 4;
    let (mut acc0, mut acc1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
    let mut j = 0;
    while j < full {
        // SAFETY: j + 4 <= m for every slice (all cut to m above).
        unsafe {
            let d = _mm256_loadu_pd(md.as_ptr().add(j));
            let cv = _mm256_loadu_pd(c.as_ptr().add(j));
            let sv = _mm256_loadu_pd(s.as_ptr().add(j));
            let (out, t) = combine4_avx2(d, cv, sv);
            if (j / 4) % 2 == 0 {
                acc0 = _mm256_max_pd(t, acc0);
            } else {
                acc1 = _mm256_max_pd(t, acc1);
            }
            _mm256_storeu_pd(md.as_mut_ptr().add(j), out);
        }
        j += 4;
    }
    let mut big = fmax(lanes_max_avx2(acc0), lanes_max_avx2(acc1));
    for j in full..m {
        big = fmax(fmax(fmax(big, md[j].abs()), c[j].abs()), s[j].abs());
        md[j] += c[j] - s[j];
    }
    big
}

/// Four rows of the direction's combination with AVX2, for the kernels
/// that fuse it (`md = G[:, W] lam` given as `t`): `(t + (c - s),
/// max(|t|, |c|, |s|))` lane by lane, the maxima taken as
/// [`combine_direction`] takes them (`max_pd(b, a)` is `b > a ? b : a`).
///
/// # Safety
///
/// The CPU must support AVX2 (call it from an AVX2 function, or after
/// [`crate::simd::avx2_enabled`]).
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2")]
pub fn combine4_avx2(
    t: std::arch::x86_64::__m256d,
    c: std::arch::x86_64::__m256d,
    s: std::arch::x86_64::__m256d,
) -> (std::arch::x86_64::__m256d, std::arch::x86_64::__m256d) {
    use std::arch::x86_64::*;
    let sign = _mm256_set1_pd(-0.0);
    let a = _mm256_max_pd(_mm256_andnot_pd(sign, t), _mm256_setzero_pd());
    let a = _mm256_max_pd(_mm256_andnot_pd(sign, c), a);
    let a = _mm256_max_pd(_mm256_andnot_pd(sign, s), a);
    (_mm256_add_pd(t, _mm256_sub_pd(c, s)), a)
}

/// The largest of four lanes by [`fmax`] from 0 (NaN lanes skipped).
///
/// # Safety
///
/// As [`combine4_avx2`]: the CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2")]
pub fn lanes_max_avx2(acc: std::arch::x86_64::__m256d) -> f64 {
    let mut lanes = [0.0f64; 4];
    // SAFETY: four lanes into a four-element array.
    unsafe { std::arch::x86_64::_mm256_storeu_pd(lanes.as_mut_ptr(), acc) };
    lanes.iter().fold(0.0f64, |a, &x| fmax(a, x))
}

/// `max(a, b)` as one compare-and-select (no NaN handling: a NaN `b` is
/// skipped, which is what a noise floor wants).
#[inline(always)]
pub fn fmax(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
    }
}
