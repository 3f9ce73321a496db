//! Range-space linear algebra behind the solver loop.
//!
//! The loop of [`crate::active_set`] works in constraint space: it keeps
//! `s = M v` for every row and never touches `v` itself. What it needs from
//! the linear algebra is exactly this:
//!
//! * keep a factorisation of `M_W M_W'` for the working set `W`, with one row
//!   appended ([`RangeSpace::add`]) or removed ([`RangeSpace::remove`]) at a
//!   time;
//! * solve `(M_W M_W') lam = r` (eq. 21 of the paper), [`RangeSpace::solve`];
//! * the products `out_j = M_j M_W' lam` for every row `j`, that is
//!   `G[:, W] lam` with `G = M M'`, [`RangeSpace::gram_times`]: with them the
//!   loop gets `M d = c + G[:, W] lam - s` (eq. 20, 25) for the ratio test.
//!
//! Three implementations ship with the crate:
//!
//! * [`GramCholesky`] over [`DenseRows`]: the paper's dense Cholesky with
//!   bordered append (eq. 22-23), Gram entries from dot products of `M`;
//! * [`GramSchmidt`]: `M_W' = Q R` kept orthonormal in the style of Gill,
//!   Gould, Murray, Saunders and Wright (1984);
//! * [`GramCholesky`] over [`PrecomputedGram`]: `G = M M'` formed once, an
//!   iteration costs `m m_a + m_a^2` and never touches `n`.
//!
//! A problem with structure of its own (the walking LMPC, whose Gram entries
//! cost O(1)) implements [`GramSource`] and gets the Cholesky machinery and
//! the whole solver loop for free. For instance, box constraints
//! `lb <= v <= ub` (`M = I`, so `G = I`):
//!
//! ```
//! use qp_core::active_set::{Ldp, Settings, Workspace};
//! use qp_core::backend::{GramCholesky, GramSource};
//!
//! struct Identity(usize);
//! impl GramSource for Identity {
//!     fn num_rows(&self) -> usize { self.0 }
//!     fn num_vars(&self) -> usize { self.0 }
//!     fn diag(&self, _i: usize) -> f64 { 1.0 }
//!     fn cross(&mut self, rows: &[usize], j: usize, out: &mut [f64]) {
//!         for (o, &r) in out.iter_mut().zip(rows) { *o = if r == j { 1.0 } else { 0.0 }; }
//!     }
//!     fn gram_times(&mut self, rows: &[usize], lam: &[f64], out: &mut [f64]) {
//!         out.iter_mut().for_each(|o| *o = 0.0);
//!         for (&r, &l) in rows.iter().zip(lam) { out[r] += l; }
//!     }
//! }
//!
//! // min 1/2 ||v + p||^2 with p = (-2, 0.5), s.t. -1 <= v <= 1.
//! let p = [-2.0, 0.5];
//! let c: Vec<f64> = p.iter().map(|x| -x).collect(); // c = -M p
//! let (lb, ub) = (vec![-1.0; 2], vec![1.0; 2]);
//! let mut backend = GramCholesky::new(Identity(2));
//! let mut ws = Workspace::new(2, 2);
//! let start = [0.0, 0.0]; // s0 = M v0 with v0 = 0, feasible
//! let ldp = Ldp { c: &c, lb: &lb, ub: &ub };
//! let out = ws.solve(&mut backend, &ldp, &start, &[], &Settings::default()).unwrap();
//! assert_eq!(out.status, qp_core::Status::Optimal);
//! assert_eq!(ws.row_values(), &[1.0, -0.5]); // v* = (1, -0.5)
//! assert_eq!(ws.active().len(), 1); // the upper bound of v_1, multiplier -1
//! assert!((ws.active()[0].multiplier + 1.0).abs() < 1e-15);
//! ```

mod cholesky;
mod dense;
mod gram_schmidt;

pub use cholesky::GramCholesky;
pub(crate) use dense::{
    axpy, back_subst_t, dot, dot_and_abs, forward_subst, lt_times, max_abs, norm2,
};
pub use dense::{DenseRows, PrecomputedGram, RowMatrix};
pub use gram_schmidt::GramSchmidt;

/// A row could not join the working set: it is linearly dependent on the rows
/// already there (its pivot fell below the relative tolerance).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DependentRow {
    /// The constraint row that was refused.
    pub row: usize,
}

/// The factorisation of `M_W M_W'` that the solver loop updates one row at a
/// time. Implementations size their storage once, in their constructor, for
/// at most [`RangeSpace::capacity`] rows; no method may allocate.
pub trait RangeSpace {
    /// Number of constraint rows `m` (rows are numbered `0..m`).
    fn num_rows(&self) -> usize;
    /// Largest working set the storage holds (at most `min(m, n)` is useful).
    fn capacity(&self) -> usize;
    /// Rows currently in the working set, in order.
    fn working_rows(&self) -> &[usize];
    /// Empty the working set.
    fn clear(&mut self);
    /// Append `row` at the end of the working set (eq. 22). Refuses rows that
    /// are linearly dependent on the working set and rows beyond capacity.
    fn add(&mut self, row: usize) -> Result<(), DependentRow>;
    /// Append `row` with the loosest dependence test the factorisation can
    /// afford. The loop calls it for a blocking row that [`RangeSpace::add`]
    /// refused while every working row is at its bound, where a truly
    /// dependent row could not block. Defaults to [`RangeSpace::add`].
    fn add_relaxed(&mut self, row: usize) -> Result<(), DependentRow> {
        self.add(row)
    }
    /// Remove the row at position `pos` of the working set, keeping the order
    /// of the others.
    fn remove(&mut self, pos: usize);
    /// Solve `(M_W M_W') lam = rhs` (eq. 21, 23b-c); both slices have the
    /// length of the working set.
    fn solve(&mut self, rhs: &[f64], lam: &mut [f64]);
    /// `out[j] = M_j M_W' lam` for every row `j` (length `m`).
    fn gram_times(&mut self, lam: &[f64], out: &mut [f64]);
    /// `out[i] = M_i M_j'` for every row `i`: one column of `G = M M'`
    /// (used by the dual phase 1).
    fn gram_column(&mut self, j: usize, out: &mut [f64]);
    /// `M_r M_r'`, the squared norm of row `r` (the loop weighs multipliers
    /// by row norms in its sign test).
    fn row_norm2(&self, r: usize) -> f64;
    /// The loop's direction in row space, `out = c + G[:, W] lam - s`
    /// (eq. 20, 25). Returns the largest magnitude among the entries of
    /// `G[:, W] lam`, `c` and `s` (NaN skipped; the loop's noise floor)
    /// and, with `check`, the loop's full-step check ([`full_step`]: the
    /// full step's row values into `check.full`, and whether some row free
    /// to block could stop it; `true` without a check). By default
    /// [`RangeSpace::gram_times`], [`combine_direction`], [`full_step`]; a
    /// backend may fuse the passes, with the same result.
    fn direction(
        &mut self,
        lam: &[f64],
        c: &[f64],
        s: &[f64],
        check: Option<FullStep<'_>>,
        out: &mut [f64],
    ) -> (f64, bool) {
        self.gram_times(lam, out);
        finish_direction(out, c, s, check)
    }
}

/// The full-step check: what it reads besides the direction and the row
/// values, and where it writes the full step's row values. All slices have
/// length `m`.
#[derive(Debug)]
pub struct FullStep<'a> {
    /// Lower bounds.
    pub lb: &'a [f64],
    /// Upper bounds.
    pub ub: &'a [f64],
    /// `0.0` for a row free to block, `INFINITY` for a working or ignored
    /// row (the loop's mask).
    pub blocked: &'a [f64],
    /// Out: `s + M d`.
    pub full: &'a mut [f64],
}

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

/// Gram entries and products of a constraint matrix `M`, supplied by the
/// problem. [`GramCholesky`] turns any `GramSource` into a [`RangeSpace`].
///
/// This is the extension point for structured problems: the walking LMPC
/// computes `M_r M_s'` in O(1) from a small matrix and a sparse selection,
/// without ever forming `M` or `G`.
pub trait GramSource {
    /// Number of constraint rows `m`.
    fn num_rows(&self) -> usize;
    /// Number of LDP variables `n` (bounds the rank of any working set).
    fn num_vars(&self) -> usize;
    /// `M_i M_i'`.
    fn diag(&self, i: usize) -> f64;
    /// `out[k] = M_{rows[k]} M_j'` for each `k`.
    fn cross(&mut self, rows: &[usize], j: usize, out: &mut [f64]);
    /// `out[i] = M_i M_rows' lam = sum_k G[i, rows[k]] lam[k]` for every row `i`.
    fn gram_times(&mut self, rows: &[usize], lam: &[f64], out: &mut [f64]);
    /// [`RangeSpace::direction`] over the working rows `rows`: by default
    /// [`GramSource::gram_times`] then [`finish_direction`].
    fn direction(
        &mut self,
        rows: &[usize],
        lam: &[f64],
        c: &[f64],
        s: &[f64],
        check: Option<FullStep<'_>>,
        out: &mut [f64],
    ) -> (f64, bool) {
        self.gram_times(rows, lam, out);
        finish_direction(out, c, s, check)
    }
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
