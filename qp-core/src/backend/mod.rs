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
mod passes;

pub mod kernels;

pub use cholesky::GramCholesky;
pub(crate) use dense::{
    axpy, back_subst_t, dot, dot_and_abs, forward_subst, forward_subst_rows_unit, lt_times,
    max_abs, norm2, row_shapes,
};
pub use dense::{DenseRows, PrecomputedGram, RowMatrix};
pub use gram_schmidt::GramSchmidt;
pub(crate) use passes::{row_group_spans, rows_dot, rows_dot_at, rows_dot_lower, rows_dot_spans};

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
    /// Keep the first `k` rows of the working set and remove the others
    /// (the factor of a leading run of rows is the leading block of the
    /// factor). Defaults to removing the last row until `k` are left.
    fn truncate(&mut self, k: usize) {
        while self.working_rows().len() > k {
            let last = self.working_rows().len() - 1;
            self.remove(last);
        }
    }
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
    /// and, with `check`, the loop's full-step check ([`kernels::full_step`]: the
    /// full step's row values into `check.full`, and whether some row free
    /// to block could stop it; `true` without a check). By default
    /// [`RangeSpace::gram_times`], [`kernels::combine_direction`], [`kernels::full_step`]; a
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
        kernels::finish_direction(out, c, s, check)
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
    /// [`GramSource::gram_times`] then [`kernels::finish_direction`].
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
        kernels::finish_direction(out, c, s, check)
    }
}
