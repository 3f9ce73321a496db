//! Dense constraint matrices (rows of `M` and the precomputed Gram `M M'`)
//! and the dense kernels the solver and its front end share: dot products,
//! `y += a x`, norms, and the products and triangular solves with the
//! factor `L` of the change of variable.

use super::GramSource;
use crate::problem::QpError;

/// A dense row-major matrix: row `i` is contiguous.
#[derive(Debug, Clone, PartialEq)]
pub struct RowMatrix {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl RowMatrix {
    /// A `rows x cols` matrix of zeros.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        RowMatrix {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    /// A matrix from row-major data: [`QpError::Dimension`] (field
    /// `"matrix data"`, the length expected and given) if the length is not
    /// `rows * cols`.
    pub fn from_row_major(rows: usize, cols: usize, data: Vec<f64>) -> Result<Self, QpError> {
        let expected = rows.saturating_mul(cols);
        if data.len() == expected {
            Ok(RowMatrix { rows, cols, data })
        } else {
            Err(QpError::Dimension {
                field: "matrix data",
                expected,
                got: data.len(),
            })
        }
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Row `i`.
    #[inline]
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// Row `i`, mutable.
    #[inline]
    pub fn row_mut(&mut self, i: usize) -> &mut [f64] {
        &mut self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// All entries, row-major.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// All entries, row-major, mutable.
    pub(crate) fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.data
    }

    /// Overwrite with `other`, of the same dimensions (no allocation).
    pub(crate) fn copy_from(&mut self, other: &RowMatrix) {
        debug_assert!(self.rows == other.rows && self.cols == other.cols);
        self.data.copy_from_slice(&other.data);
    }

    /// `out = self * x`.
    pub fn mul_vec(&self, x: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate().take(self.rows) {
            *o = dot(self.row(i), x);
        }
    }

    /// `out = self' * y` over the rows listed in `rows` (with weights `y`).
    pub fn mul_t_rows(&self, rows: &[usize], y: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        for (&r, &w) in rows.iter().zip(y) {
            axpy(w, self.row(r), out);
        }
    }
}

/// `x . y`, unrolled by four for the auto-vectoriser.
#[inline]
pub(crate) fn dot(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &y[..n]);
    let mut acc = [0.0f64; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        let i = 4 * c;
        acc[0] += x[i] * y[i];
        acc[1] += x[i + 1] * y[i + 1];
        acc[2] += x[i + 2] * y[i + 2];
        acc[3] += x[i + 3] * y[i + 3];
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for i in 4 * chunks..n {
        s += x[i] * y[i];
    }
    s
}

/// `y += a x`.
#[inline]
pub(crate) fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, &xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// `(a x, sum_j |a_j x_j|)`: a row's value and the scale of its rounding.
#[inline]
pub(crate) fn dot_and_abs(a: &[f64], x: &[f64]) -> (f64, f64) {
    // Four lanes: the sums are latency-bound otherwise.
    let (mut t, mut sabs) = ([0.0f64; 4], [0.0f64; 4]);
    let (ac, xc) = (a.chunks_exact(4), x.chunks_exact(4));
    let (ar, xr) = (ac.remainder(), xc.remainder());
    for (ca, cx) in ac.zip(xc) {
        for k in 0..4 {
            let y = ca[k] * cx[k];
            t[k] += y;
            sabs[k] += y.abs();
        }
    }
    for (k, (aj, xj)) in ar.iter().zip(xr).enumerate() {
        let y = aj * xj;
        t[k] += y;
        sabs[k] += y.abs();
    }
    (
        (t[0] + t[1]) + (t[2] + t[3]),
        (sabs[0] + sabs[1]) + (sabs[2] + sabs[3]),
    )
}

crate::avx2_dispatch! {
    /// `out = L' x`, by rows of `L` (`out[..=j] += x_j L_j`, contiguous):
    /// each `out_i` is summed over `j = i..n` in increasing order, as the
    /// column-by-column product sums it.
    pub(crate) fn lt_times(l: &RowMatrix, x: &[f64], out: &mut [f64]) {
        let n = x.len();
        let out = &mut out[..n];
        out.iter_mut().for_each(|o| *o = 0.0);
        for j in 0..n {
            let xj = x[j];
            for (o, &lji) in out[..=j].iter_mut().zip(&l.row(j)[..=j]) {
                *o += lji * xj;
            }
        }
    }
}

/// Euclidean norm, scaled so that it neither overflows nor underflows.
#[inline]
pub(crate) fn norm2(x: &[f64]) -> f64 {
    let s = max_abs(x);
    if s == 0.0 || !s.is_finite() {
        return s;
    }
    s * x.iter().map(|v| (v / s) * (v / s)).sum::<f64>().sqrt()
}

/// The largest magnitude of `x` (0 for an empty `x`; NaN entries are
/// skipped by `f64::max`).
#[inline]
pub(crate) fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

/// `x <- L^-1 x`.
#[inline]
pub(crate) fn forward_subst(l: &RowMatrix, x: &mut [f64]) {
    for i in 0..x.len() {
        let li = l.row(i);
        let s = dot(&li[..i], &x[..i]);
        x[i] = (x[i] - s) / li[i];
    }
}

/// From this many variables on, [`forward_subst_rows`] uses faer's blocked
/// triangular solve; below, the row-by-row substitution.
const BLOCK_SUBST_N: usize = 64;

/// `x <- L^-1 x` for each of the rows of `x` (row-major, a multiple of
/// `n` long): the rows of `C L^-T` from those of `C`. Below
/// [`BLOCK_SUBST_N`] variables row by row ([`forward_subst`]); from it on
/// by faer's blocked triangular solve on all rows at once (the rows of `C`
/// are the columns of `C'`), the same backward-stable substitution
/// reordered into matrix products: row by row it is latency-bound, about
/// 1 Gflop/s, ten times slower at n = 384. faer allocates its scratch once
/// per thread, on first use.
pub(crate) fn forward_subst_rows(l: &RowMatrix, x: &mut [f64]) {
    let n = l.rows();
    if n == 0 || x.is_empty() {
        return;
    }
    if n < BLOCK_SUBST_N {
        for row in x.chunks_exact_mut(n) {
            forward_subst(l, row);
        }
        return;
    }
    let k = x.len() / n;
    let lm = faer::MatRef::from_row_major_slice(l.as_slice(), n, n);
    let rhs = faer::MatMut::from_column_major_slice_mut(&mut x[..k * n], n, k);
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(lm, rhs, faer::Par::Seq);
}

/// `x <- L^-T x`.
#[inline]
pub(crate) fn back_subst_t(l: &RowMatrix, x: &mut [f64]) {
    let n = x.len();
    for i in (0..n).rev() {
        let xi = x[i] / l.row(i)[i];
        x[i] = xi;
        for j in 0..i {
            x[j] -= l.row(i)[j] * xi;
        }
    }
}

/// Gram entries from an explicit `M`: each entry is a dot product of two rows
/// (`n` flops), `G[:, W] lam = M (M_W' lam)` costs `n m_a + n m`. This is the
/// paper's dense Cholesky backend once wrapped in [`super::GramCholesky`].
#[derive(Debug, Clone)]
pub struct DenseRows {
    m: RowMatrix,
    /// Scratch of length `n` for `M_W' lam`.
    y: Vec<f64>,
}

impl DenseRows {
    /// Rows of `M` (m x n).
    pub fn new(m: RowMatrix) -> Self {
        let n = m.cols();
        DenseRows { m, y: vec![0.0; n] }
    }

    /// The matrix `M`.
    pub fn matrix(&self) -> &RowMatrix {
        &self.m
    }

    /// The matrix `M`, to be rewritten in place between solves (its shape is
    /// fixed). The owner of a [`super::GramCholesky`] over it must not do this
    /// while a working set is held; every solve starts by clearing it.
    pub fn matrix_mut(&mut self) -> &mut RowMatrix {
        &mut self.m
    }
}

impl GramSource for DenseRows {
    fn num_rows(&self) -> usize {
        self.m.rows()
    }
    fn num_vars(&self) -> usize {
        self.m.cols()
    }
    fn diag(&self, i: usize) -> f64 {
        let r = self.m.row(i);
        dot(r, r)
    }
    fn cross(&mut self, rows: &[usize], j: usize, out: &mut [f64]) {
        let e = self.m.row(j);
        for (o, &r) in out.iter_mut().zip(rows) {
            *o = dot(self.m.row(r), e);
        }
    }
    fn gram_times(&mut self, rows: &[usize], lam: &[f64], out: &mut [f64]) {
        self.m.mul_t_rows(rows, lam, &mut self.y);
        self.m.mul_vec(&self.y, out);
    }
}

/// `G = M M'` formed once (m x m, `m^2 n / 2` flops offline). Entries are
/// look-ups and `G[:, W] lam` costs `m m_a`: no `n` in the iteration.
#[derive(Debug, Clone)]
pub struct PrecomputedGram {
    g: RowMatrix,
    n: usize,
}

/// Below this many `rows^2 n`, [`PrecomputedGram::recompute`] forms `G`
/// by dots (`rows^2 n / 2` flops) rather than faer's product.
const SMALL_GRAM: usize = 1 << 16;

impl PrecomputedGram {
    /// Form `G = M M'` (its lower triangle by dots for a small `M`, by one
    /// faer product beyond, then made exactly symmetric from it).
    pub fn new(m: &RowMatrix) -> Self {
        let mut g = PrecomputedGram {
            g: RowMatrix::zeros(m.rows(), m.rows()),
            n: m.cols(),
        };
        g.recompute(m);
        g
    }

    /// `G = M M'` anew for rows `M` of the shape this was built for, in
    /// place.
    pub fn recompute(&mut self, m: &RowMatrix) {
        let (rows, n) = (m.rows(), m.cols());
        debug_assert!(rows == self.g.rows() && n == self.n);
        let g = &mut self.g;
        if rows * rows * n <= SMALL_GRAM {
            // Small: one dot per entry of the lower triangle. faer's
            // product is faster beyond, but its first call in a process
            // sets up packing buffers (about 50 us), which a one-shot
            // solve of a small QP would pay in full.
            for i in 0..rows {
                for j in 0..=i {
                    let v = dot(m.row(i), m.row(j));
                    g.row_mut(i)[j] = v;
                }
            }
        } else {
            let lhs = faer::MatRef::from_row_major_slice(m.as_slice(), rows, n);
            let dst = faer::MatMut::from_row_major_slice_mut(&mut g.data, rows, rows);
            faer::linalg::matmul::matmul(
                dst,
                faer::Accum::Replace,
                lhs,
                lhs.transpose(),
                1.0,
                faer::Par::Seq,
            );
        }
        for i in 0..rows {
            for j in 0..i {
                let v = g.row(i)[j];
                g.row_mut(j)[i] = v;
            }
        }
    }

    /// From a Gram matrix already at hand (symmetric, m x m) for an LDP in
    /// `n` variables. `None` if `g` is not square.
    pub fn from_gram(g: RowMatrix, n: usize) -> Option<Self> {
        (g.rows() == g.cols()).then_some(PrecomputedGram { g, n })
    }

    /// The Gram matrix.
    pub fn gram(&self) -> &RowMatrix {
        &self.g
    }
}

impl GramSource for PrecomputedGram {
    fn num_rows(&self) -> usize {
        self.g.rows()
    }
    fn num_vars(&self) -> usize {
        self.n
    }
    fn diag(&self, i: usize) -> f64 {
        self.g.row(i)[i]
    }
    fn cross(&mut self, rows: &[usize], j: usize, out: &mut [f64]) {
        let gj = self.g.row(j);
        for (o, &r) in out.iter_mut().zip(rows) {
            *o = gj[r];
        }
    }
    fn gram_times(&mut self, rows: &[usize], lam: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        // G symmetric: column W_k is row W_k, contiguous.
        for (&r, &l) in rows.iter().zip(lam) {
            axpy(l, self.g.row(r), out);
        }
    }
}
