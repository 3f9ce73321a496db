//! Dense constraint matrices (rows of `M` and the precomputed Gram `M M'`)
//! and the dense kernels the solver and its front end share: dot products,
//! `y += a x`, norms, and the products and triangular solves with the
//! factor `L` of the change of variable.

use super::GramSource;
use crate::problem::QpError;
use crate::scratch::filled;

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
        // Four rows per sweep of `x`, each row's sum as `dot` forms it.
        let (k, n) = (out.len().min(self.rows), self.cols);
        if x.len() >= n {
            super::rows_dot(&self.data[..k * n], &x[..n], 1.0, &mut out[..k]);
        } else {
            for (i, o) in out.iter_mut().enumerate().take(k) {
                *o = dot(self.row(i), x);
            }
        }
    }

    /// `out = self' * y` over the rows listed in `rows` (with weights `y`).
    pub fn mul_t_rows(&self, rows: &[usize], y: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        self.add_t_rows(rows, y, out);
    }

    /// `out += self' * y` over the rows listed in `rows` (with weights
    /// `y`), added in the order of `rows`: the same bits as one
    /// [`axpy`] per row.
    pub(crate) fn add_t_rows(&self, rows: &[usize], y: &[f64], out: &mut [f64]) {
        add_rows(&self.data, self.cols, self.cols, rows, y, out);
    }
}

crate::avx2_dispatch! {
    /// `out += sum_k w_k row_{rows[k]}` of the row-major `data` (`cols`
    /// columns) over the first `len` columns, added in the order of
    /// `rows` as one `y += a x` per row would (the same bits), four rows
    /// per pass over `out` (a quarter of its loads and stores).
    fn add_rows(data: &[f64], cols: usize, len: usize, rows: &[usize], w: &[f64], out: &mut [f64]) {
        let out = &mut out[..len];
        let row = |r: usize| &data[r * cols..r * cols + len];
        let k = rows.len().min(w.len());
        let mut p = 0;
        while p + 4 <= k {
            let (a, b, c, d) = (row(rows[p]), row(rows[p + 1]), row(rows[p + 2]), row(rows[p + 3]));
            let (wa, wb, wc, wd) = (w[p], w[p + 1], w[p + 2], w[p + 3]);
            for j in 0..len {
                out[j] = (((out[j] + wa * a[j]) + wb * b[j]) + wc * c[j]) + wd * d[j];
            }
            p += 4;
        }
        for q in p..k {
            axpy(w[q], row(rows[q]), out);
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
    /// column-by-column product sums it. Four rows per pass over `out`,
    /// on the columns up to the last one's diagonal: the entries above
    /// the diagonal, which `L` holds as zeros, add zeros (the same values
    /// up to the sign of a zero sum, for a finite `x`).
    pub(crate) fn lt_times(l: &RowMatrix, x: &[f64], out: &mut [f64]) {
        let n = x.len();
        let out = &mut out[..n];
        out.iter_mut().for_each(|o| *o = 0.0);
        let mut j = 0;
        while j + 4 <= n {
            let len = j + 4;
            let (a, b, c, d) = (&l.row(j)[..len], &l.row(j + 1)[..len], &l.row(j + 2)[..len], &l.row(j + 3)[..len]);
            let (wa, wb, wc, wd) = (x[j], x[j + 1], x[j + 2], x[j + 3]);
            for (i, o) in out[..len].iter_mut().enumerate() {
                *o = (((*o + wa * a[i]) + wb * b[i]) + wc * c[i]) + wd * d[i];
            }
            j += 4;
        }
        for j in j..n {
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
    // Four lanes: one chain of `max` is latency-bound (`f64::max` skips
    // NaN and is exact, so the lanes give the same answer in any order).
    let mut acc = [0.0f64; 4];
    let chunks = x.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            acc[k] = acc[k].max(c[k].abs());
        }
    }
    for (k, v) in rest.iter().enumerate() {
        acc[k] = acc[k].max(v.abs());
    }
    (acc[0].max(acc[1])).max(acc[2].max(acc[3]))
}

crate::avx2_dispatch! {
    /// `x <- L^-1 x`.
    pub(crate) fn forward_subst(l: &RowMatrix, x: &mut [f64]) {
        for i in 0..x.len() {
            let li = l.row(i);
            let s = dot(&li[..i], &x[..i]);
            x[i] = (x[i] - s) / li[i];
        }
    }
}

/// From this many variables on, [`forward_subst_rows_unit`] uses faer's
/// blocked triangular solve; below, substitution eight rows at a time.
const BLOCK_SUBST_N: usize = 64;

/// `dst <- src L^-T`, row by row, each result scaled to unit length: for
/// each row `c` of `src` (row-major, a multiple of `n` long), `y = L^-1 c`
/// (the rows of `C L^-T` from those of `C`), `||y||` into `norms` and
/// `y / ||y||` into the same row of `dst`. A `y` of norm zero or not finite
/// is written as it is (its norm says so). `order` is scratch of one entry
/// per row. The last `units` rows of `src` are the unit rows `e_0, ...,
/// e_{units - 1}` (the variable bounds of `C = [A; I]`): their shapes are
/// known and not searched for.
///
/// Below [`BLOCK_SUBST_N`] variables, by substitution, eight rows side by
/// side so that their chains of dependent operations overlap (one row
/// alone is latency-bound, about 1 Gflop/s). The rows are taken in the
/// order of their first nonzero entry, and a block of eight starts its
/// substitution there (the entries before it are zero in each row of the
/// block): a row that starts at column `k` costs `(n - k)^2 / 2`, so that
/// bounds written as rows cost, together, about what the inverse `L^-1`
/// would; a row of a single entry in the same column as another's is that
/// one's result with its sign. The norm is summed as the entries are formed, and rescaled from
/// the largest entry when that sum is near the limits of the exponent
/// range.
///
/// From [`BLOCK_SUBST_N`] on, faer's blocked triangular solve on all rows
/// at once (the rows of `C` are the columns of `C'`), ten times faster
/// than row by row at n = 384. faer allocates its scratch once per thread,
/// on first use.
pub(crate) fn forward_subst_rows_unit(
    l: &RowMatrix,
    src: &[f64],
    dst: &mut [f64],
    norms: &mut [f64],
    order: &mut [usize],
    units: usize,
) {
    let n = l.rows();
    if n == 0 || src.is_empty() {
        norms.iter_mut().for_each(|x| *x = 0.0);
        return;
    }
    let rows = src.len() / n;
    if n < BLOCK_SUBST_N {
        // Keys `(2 first + dense) << KEY_SHIFT | row`, sorted: by first
        // nonzero, the rows of that one entry alone first, then by row.
        let searched = rows - units;
        debug_assert!(
            units <= n
                && (0..units).all(|j| {
                    let row = &src[(searched + j) * n..(searched + j + 1) * n];
                    row.iter()
                        .enumerate()
                        .all(|(k, &x)| x == if k == j { 1.0 } else { 0.0 })
                })
        );
        row_keys(&src[..searched * n], n, &mut order[..searched]);
        for (j, key) in order[searched..rows].iter_mut().enumerate() {
            *key = (2 * j) << KEY_SHIFT | (searched + j);
        }
        order[..rows].sort_unstable();
        // A row of one entry after another in the same column (`x_k <= u`
        // and `-x_k <= -l` written as rows, say) has the other's result
        // times the ratio of their signs, and its norm times the ratio of
        // their magnitudes: copied, not substituted (marked
        // by a NaN norm until then). The rows substituted go to the front
        // as keys `first << KEY_SHIFT | row`.
        let mut source = [usize::MAX; BLOCK_SUBST_N];
        let mut w = 0;
        for q in 0..rows {
            let key = order[q];
            let (class, r) = (key >> KEY_SHIFT, key & KEY_ROW);
            let first = class / 2;
            if class % 2 == 0 && first < n {
                if source[first] != usize::MAX {
                    norms[r] = f64::NAN;
                    continue;
                }
                source[first] = r;
            }
            order[w] = first << KEY_SHIFT | r;
            w += 1;
        }
        subst_rows_block(l.as_slice(), n, src, dst, norms, &order[..w]);
        if w < rows {
            for r in 0..rows {
                if !norms[r].is_nan() {
                    continue;
                }
                let k = src[r * n..(r + 1) * n]
                    .iter()
                    .position(|&x| x != 0.0)
                    .unwrap_or(0);
                let from = source[k];
                let flip = (src[r * n + k] < 0.0) != (src[from * n + k] < 0.0);
                let sign = if flip { -1.0 } else { 1.0 };
                for j in 0..n {
                    dst[r * n + j] = sign * dst[from * n + j];
                }
                norms[r] = norms[from] * (src[r * n + k].abs() / src[from * n + k].abs());
            }
        }
        return;
    }
    dst[..rows * n].copy_from_slice(&src[..rows * n]);
    let lm = faer::MatRef::from_row_major_slice(l.as_slice(), n, n);
    let rhs = faer::MatMut::from_column_major_slice_mut(&mut dst[..rows * n], n, rows);
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(lm, rhs, faer::Par::Seq);
    for (y, norm) in dst.chunks_exact_mut(n).zip(norms.iter_mut()) {
        *norm = unit_scale(y, dot(y, y));
    }
}

/// The keys of [`forward_subst_rows_unit`]: for each row `c` of `src`
/// (`n` columns), `(2 first + dense) << KEY_SHIFT | row`, `first` its
/// first nonzero column (`n` for none), `dense` whether it has more than
/// one nonzero entry ([`row_shape`]).
fn row_keys(src: &[f64], n: usize, keys: &mut [usize]) {
    let fill = |shape: &dyn Fn(&[f64]) -> (usize, bool), keys: &mut [usize]| {
        for (r, (key, c)) in keys.iter_mut().zip(src.chunks_exact(n)).enumerate() {
            let (first, dense) = shape(c);
            *key = (2 * first + dense as usize) << KEY_SHIFT | r;
        }
    };
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2_enabled() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        return fill(&|c| unsafe { row_shape_avx2(c) }, keys);
    }
    fill(&row_shape, keys)
}

/// Per row of `a`, its shape `2 first + dense` as [`row_keys`] finds it:
/// `first` the first nonzero column (`n` for a zero row), `dense` whether
/// the row has a second nonzero entry. Rows that are multiples of each
/// other have the same shape.
pub(crate) fn row_shapes(a: &RowMatrix) -> Vec<usize> {
    let mut keys = filled(0usize, a.rows());
    if a.cols() > 0 {
        row_keys(a.as_slice(), a.cols(), &mut keys);
    }
    keys.iter_mut().for_each(|k| *k >>= KEY_SHIFT);
    keys
}

/// The first nonzero column of `c` (`c.len()` for none) and whether a
/// second entry is nonzero (NaN is nonzero, `-0.0` is not). The search
/// stops at the entry that settles it: a dense row is read up to its
/// second nonzero entry only.
fn row_shape(c: &[f64]) -> (usize, bool) {
    let mut nz = c.iter().enumerate().filter(|(_, &x)| x != 0.0);
    match nz.next() {
        None => (c.len(), false),
        Some((first, _)) => (first, nz.next().is_some()),
    }
}

/// [`row_shape`] four entries at a time: one compare and one bit mask of
/// the nonzero entries per load, two loads per step.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn row_shape_avx2(c: &[f64]) -> (usize, bool) {
    use std::arch::x86_64::*;
    let n = c.len();
    let p = c.as_ptr();
    let zero = _mm256_setzero_pd();
    let mut first = None;
    let mut i = 0;
    while i + 8 <= n {
        // SAFETY: entries `i..i + 8` lie within `c` (`i + 8 <= n`).
        let (lo, hi) = unsafe { (_mm256_loadu_pd(p.add(i)), _mm256_loadu_pd(p.add(i + 4))) };
        let m = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_NEQ_UQ>(lo, zero)) as u32
            | (_mm256_movemask_pd(_mm256_cmp_pd::<_CMP_NEQ_UQ>(hi, zero)) as u32) << 4;
        if m != 0 {
            if let Some(f) = first {
                return (f, true);
            }
            let f = i + m.trailing_zeros() as usize;
            if m & (m - 1) != 0 {
                return (f, true);
            }
            first = Some(f);
        }
        i += 8;
    }
    for (k, &x) in c[i..].iter().enumerate() {
        if x != 0.0 {
            if let Some(f) = first {
                return (f, true);
            }
            first = Some(i + k);
        }
    }
    (first.unwrap_or(n), false)
}

/// `y / ||y||` in place, from `sumsq = y'y` when that is well inside the
/// exponent range, else from `y` rescaled by its largest entry; returns
/// `||y||`. A norm of zero or not finite leaves `y` as it is.
#[inline]
fn unit_scale(y: &mut [f64], sumsq: f64) -> f64 {
    let norm = if sumsq > 1e-290 && sumsq < 1e290 {
        sumsq.sqrt()
    } else {
        norm2(y)
    };
    if norm > 0.0 && norm.is_finite() {
        let inv = 1.0 / norm;
        if inv >= f64::MIN_POSITIVE {
            y.iter_mut().for_each(|x| *x *= inv);
        } else {
            y.iter_mut().for_each(|x| *x /= norm);
        }
    }
    norm
}

/// The sort keys of [`forward_subst_rows_unit`]: a row's index in the low
/// bits (shifts, not divisions, take a key apart), its class (below
/// `2 BLOCK_SUBST_N + 2`) in the top eight.
const KEY_SHIFT: u32 = usize::BITS - 8;
const KEY_ROW: usize = (1 << KEY_SHIFT) - 1;

/// Rows substituted together by [`subst_rows_block`].
const SUBST_BLOCK: usize = 8;

/// `sum_{k0 <= k < len} lj[k] y[k]`, lane by lane over [`SUBST_BLOCK`]
/// rows held side by side: the step of the eight-row substitutions
/// (`lj` a row of `L`, `y[k][r]` entry `k` of row `r`). Four partial sums,
/// over `k` modulo 4, so that the chains of additions overlap.
#[inline(always)]
fn lanes_dot(lj: &[f64], y: &[[f64; SUBST_BLOCK]], k0: usize) -> [f64; SUBST_BLOCK] {
    const B: usize = SUBST_BLOCK;
    let mut acc = [[0.0f64; B]; 4];
    let (lj, y) = (&lj[k0..], &y[k0..lj.len()]);
    let (lc, yc) = (lj.chunks_exact(4), y.chunks_exact(4));
    let (lr, yr) = (lc.remainder(), yc.remainder());
    for (l4, y4) in lc.zip(yc) {
        for q in 0..4 {
            for r in 0..B {
                acc[q][r] += l4[q] * y4[q][r];
            }
        }
    }
    // The remainder with fixed indices: `acc` stays in registers.
    if !lr.is_empty() {
        for r in 0..B {
            acc[0][r] += lr[0] * yr[0][r];
        }
    }
    if lr.len() > 1 {
        for r in 0..B {
            acc[1][r] += lr[1] * yr[1][r];
        }
    }
    if lr.len() > 2 {
        for r in 0..B {
            acc[2][r] += lr[2] * yr[2][r];
        }
    }
    let mut out = [0.0f64; B];
    for r in 0..B {
        out[r] = (acc[0][r] + acc[1][r]) + (acc[2][r] + acc[3][r]);
    }
    out
}

crate::avx2_dispatch! {
    /// The small case of [`forward_subst_rows_unit`]: `L y = c` for
    /// [`SUBST_BLOCK`] rows `c` at once, by substitution, the rows side by
    /// side (`y[k][r]`) so that each step `y_j -= L_jk y_k` is one vector
    /// operation over the rows and the chains of the rows overlap
    /// ([`lanes_dot`]), from the block's first nonzero column on; the
    /// division by `L_jj` is a product with its reciprocal, off the chain
    /// of dependent operations. `order` holds the sorted keys `first <<
    /// KEY_SHIFT | row` of the rows to substitute. `n <`
    /// [`BLOCK_SUBST_N`].
    fn subst_rows_block(
        l: &[f64],
        n: usize,
        src: &[f64],
        dst: &mut [f64],
        norms: &mut [f64],
        order: &[usize],
    ) {
        // Its arrays on the stack sized to `n`'s bracket: they are zeroed
        // on every call, and one setup makes one call.
        if n <= 16 {
            subst_rows_block_in::<16>(l, n, src, dst, norms, order)
        } else if n <= 32 {
            subst_rows_block_in::<32>(l, n, src, dst, norms, order)
        } else {
            subst_rows_block_in::<BLOCK_SUBST_N>(l, n, src, dst, norms, order)
        }
    }
}

/// [`subst_rows_block`] for `n <= R` (`R <=` [`BLOCK_SUBST_N`]).
#[inline(always)]
fn subst_rows_block_in<const R: usize>(
    l: &[f64],
    n: usize,
    src: &[f64],
    dst: &mut [f64],
    norms: &mut [f64],
    order: &[usize],
) {
    const B: usize = SUBST_BLOCK;
    let mut y = [[0.0f64; B]; R];
    let mut ct = [[0.0f64; B]; R];
    let mut inv_diag = [0.0f64; R];
    for (j, d) in inv_diag[..n].iter_mut().enumerate() {
        *d = 1.0 / l[j * n + j];
    }
    for block in order.chunks(B) {
        let rows = block.len();
        let mut idx = [0usize; B];
        for (i, &key) in idx.iter_mut().zip(block) {
            *i = key & KEY_ROW;
        }
        let j0 = block[0] >> KEY_SHIFT;
        // The block's rows side by side, read as vectors below.
        for (r, &i) in idx[..rows].iter().enumerate() {
            for (cj, &x) in ct[j0..n].iter_mut().zip(&src[i * n + j0..(i + 1) * n]) {
                cj[r] = x;
            }
        }
        for cj in &mut ct[j0..n] {
            cj[rows..].iter_mut().for_each(|x| *x = 0.0);
        }
        let mut ss = [0.0f64; B];
        for j in j0..n {
            let sum = lanes_dot(&l[j * n..j * n + j], &y, j0);
            let c = ct[j];
            let dinv = inv_diag[j];
            let mut yj = [0.0f64; B];
            for r in 0..B {
                yj[r] = (c[r] - sum[r]) * dinv;
                ss[r] += yj[r] * yj[r];
            }
            y[j] = yj;
        }
        for r in 0..rows {
            let out = &mut dst[idx[r] * n..(idx[r] + 1) * n];
            out[..j0].iter_mut().for_each(|x| *x = 0.0);
            for j in j0..n {
                out[j] = y[j][r];
            }
            norms[idx[r]] = unit_scale(&mut out[j0..], ss[r]);
        }
    }
}

crate::avx2_dispatch! {
    /// `x <- L^-T x`.
    pub(crate) fn back_subst_t(l: &RowMatrix, x: &mut [f64]) {
        let n = x.len();
        for i in (0..n).rev() {
            let li = &l.row(i)[..i + 1];
            let xi = x[i] / li[i];
            x[i] = xi;
            for (t, &lij) in x[..i].iter_mut().zip(&li[..i]) {
                *t -= lij * xi;
            }
        }
    }
}

/// Gram entries from an explicit `M`: each entry is a dot product of two rows
/// (`n` flops), `G[:, W] lam = M (M_W' lam)` costs `n m_a + n m`. This is the
/// paper's dense Cholesky backend once wrapped in [`super::GramCholesky`].
///
/// Built by [`DenseRows::with_lazy_gram`], it forms `G = M M'` once after a
/// given number of products and serves entries and products from `G` from
/// then on (what a single solve of unknown length wants: see that
/// constructor).
#[derive(Debug, Clone)]
pub struct DenseRows {
    m: RowMatrix,
    /// Scratch of length `n` for `M_W' lam`.
    y: Vec<f64>,
    /// The lazily formed Gram matrix, if asked for.
    lazy: Option<LazyGram>,
}

/// The state of [`DenseRows::with_lazy_gram`].
#[derive(Debug, Clone)]
struct LazyGram {
    /// Products `G[:, W] lam` still to make from `M` before `G` is formed.
    left: usize,
    /// `G`, once formed.
    gram: Option<PrecomputedGram>,
}

impl DenseRows {
    /// Rows of `M` (m x n).
    pub fn new(m: RowMatrix) -> Self {
        let n = m.cols();
        DenseRows {
            m,
            y: filled(0.0, n),
            lazy: None,
        }
    }

    /// Rows of `M` (m x n) whose Gram matrix `G = M M'` is formed once, at
    /// the product `G[:, W] lam` (or column of `G`) number `after + 1`;
    /// until then, and for every entry asked for before, the rows' dot
    /// products. A product from `M` costs `n (m + |W|)` flops, one from `G`
    /// `m |W|`, and forming `G` costs `m^2 n / 2` (fewer in time: faer's
    /// blocked product beyond small sizes): with `after = m / 2`, a solve
    /// of few iterations never pays for `G`, and a long one pays at most
    /// about what it would have paid with `G` from the start, plus the
    /// products made before (about as much again). Forming `G` allocates its `m^2` entries, once.
    pub fn with_lazy_gram(m: RowMatrix, after: usize) -> Self {
        let mut rows = DenseRows::new(m);
        rows.lazy = Some(LazyGram {
            left: after,
            gram: None,
        });
        rows
    }

    /// The matrix `M`.
    pub fn matrix(&self) -> &RowMatrix {
        &self.m
    }

    /// The matrix `M`, to be rewritten in place between solves (its shape is
    /// fixed). The owner of a [`super::GramCholesky`] over it must not do this
    /// while a working set is held; every solve starts by clearing it. A
    /// lazily formed `G` is dropped (and formed again after as many
    /// products as at first).
    pub fn matrix_mut(&mut self) -> &mut RowMatrix {
        if let Some(lazy) = &mut self.lazy {
            lazy.gram = None;
        }
        &mut self.m
    }

    /// The formed `G`, if [`DenseRows::with_lazy_gram`] formed it.
    fn gram(&self) -> Option<&PrecomputedGram> {
        self.lazy.as_ref().and_then(|l| l.gram.as_ref())
    }

    /// Count one product; form `G` when its turn has come.
    fn count_product(&mut self) {
        if let Some(lazy) = &mut self.lazy {
            if lazy.gram.is_none() {
                if lazy.left == 0 {
                    lazy.gram = Some(PrecomputedGram::new(&self.m));
                } else {
                    lazy.left -= 1;
                }
            }
        }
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
        if let Some(g) = self.gram() {
            return g.diag(i);
        }
        let r = self.m.row(i);
        dot(r, r)
    }
    fn cross(&mut self, rows: &[usize], j: usize, out: &mut [f64]) {
        if let Some(g) = self.lazy.as_mut().and_then(|l| l.gram.as_mut()) {
            return g.cross(rows, j, out);
        }
        let e = self.m.row(j);
        for (o, &r) in out.iter_mut().zip(rows) {
            *o = dot(self.m.row(r), e);
        }
    }
    fn gram_times(&mut self, rows: &[usize], lam: &[f64], out: &mut [f64]) {
        self.count_product();
        if let Some(g) = self.lazy.as_mut().and_then(|l| l.gram.as_mut()) {
            return g.gram_times(rows, lam, out);
        }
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
            // Small: one dot per entry of the lower triangle, four rows
            // per sweep (each as `dot` sums it). faer's
            // product is faster beyond, but its first call in a process
            // sets up packing buffers (about 50 us), which a one-shot
            // solve of a small QP would pay in full.
            for i in 0..rows {
                super::rows_dot(
                    &m.as_slice()[..(i + 1) * n],
                    m.row(i),
                    1.0,
                    &mut g.row_mut(i)[..=i],
                );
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
        // G symmetric: column W_k is row W_k, contiguous.
        self.g.mul_t_rows(rows, lam, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A lower-triangular `L` (row-major) with pivots spread over
    /// `10^-spread..1` and off-diagonal entries up to 1.
    fn random_l(rng: &mut rand_chacha::ChaCha8Rng, n: usize, spread: f64) -> RowMatrix {
        let mut l = RowMatrix::zeros(n, n);
        for i in 0..n {
            for j in 0..i {
                l.row_mut(i)[j] = rng.gen_range(-1.0..1.0);
            }
            l.row_mut(i)[i] = 10f64.powf(-spread * rng.gen::<f64>());
        }
        l
    }

    #[test]
    fn row_keys_name_the_first_entry_and_a_second() {
        // Zero rows, signed zeros, a NaN, one entry anywhere, two, dense.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for n in [1usize, 2, 3, 4, 5, 7, 8, 9, 15, 16, 17, 24, 33] {
            let mut src = Vec::new();
            for r in 0..40 {
                let mut row = vec![if r % 5 == 0 { -0.0 } else { 0.0 }; n];
                for _ in 0..r % 4 {
                    let k = rng.gen_range(0..n);
                    row[k] = if r % 7 == 0 {
                        f64::NAN
                    } else {
                        rng.gen_range(-1.0..1.0)
                    };
                }
                src.extend_from_slice(&row);
            }
            let mut keys = vec![0; 40];
            row_keys(&src, n, &mut keys);
            for (r, (c, &key)) in src.chunks_exact(n).zip(&keys).enumerate() {
                let nonzero: Vec<usize> = (0..n).filter(|&k| c[k] != 0.0).collect();
                let first = nonzero.first().copied().unwrap_or(n);
                let want = (2 * first + (nonzero.len() > 1) as usize) << KEY_SHIFT | r;
                assert_eq!(key, want, "n {n} row {r}: {c:?}");
                // The portable copy (`row_keys` takes the AVX2 one where
                // the CPU has it).
                assert_eq!(row_shape(c), (first, nonzero.len() > 1), "n {n} row {r}");
            }
        }
    }

    #[test]
    fn unit_rows_named_as_such_give_the_same_bits() {
        // Rows of `A` then the bounds' unit rows, as the change of variable
        // lays them out: the known shapes of the unit rows order the rows
        // exactly as the search does.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for n in [1usize, 3, 8, 17, 50, 63, 70] {
            let l = random_l(&mut rng, n, 3.0);
            let m = 2 * n + 1;
            let mut src = vec![0.0; (m + n) * n];
            for (r, row) in src.chunks_exact_mut(n).take(m).enumerate() {
                if r % 2 == 0 {
                    row[rng.gen_range(0..n)] = rng.gen_range(-2.0..2.0);
                } else {
                    row.iter_mut().for_each(|x| *x = rng.gen_range(-1.0..1.0));
                }
            }
            for j in 0..n {
                src[(m + j) * n + j] = 1.0;
            }
            let run = |units: usize| {
                let mut dst = vec![f64::NAN; (m + n) * n];
                let (mut norms, mut order) = (vec![f64::NAN; m + n], vec![0; m + n]);
                forward_subst_rows_unit(&l, &src, &mut dst, &mut norms, &mut order, units);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                (bits(&dst), bits(&norms))
            };
            assert_eq!(run(n), run(0), "n {n}");
        }
    }

    #[test]
    fn subst_rows_match_the_row_by_row_substitution() {
        // Every size on both sides of the blocked path, dense and sparse
        // rows (a single entry, as a bound written as a row, in any
        // column), several conditionings: `L^-1 c / ||L^-1 c||` by the
        // kernel against the substitution, entry by entry relative to
        // `|L^-1| |c| / ||L^-1 c||` (the bound both obey), and the norms.
        // A third of the rows sparse, then two thirds; 9 rows (a partial
        // block of eight) and 20.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for (n, spread, mostly_sparse) in [1usize, 2, 3, 5, 8, 16, 31, 50, 63, 64, 70]
            .into_iter()
            .flat_map(|n| [0.0, 3.0, 6.0].map(move |s| (n, s)))
            .flat_map(|(n, s)| [false, true].map(move |m| (n, s, m)))
        {
            let l = random_l(&mut rng, n, spread);
            let rows = if n % 2 == 0 { 9 } else { 20 };
            let mut src = vec![0.0; rows * n];
            for (r, row) in src.chunks_exact_mut(n).enumerate() {
                if (r % 3 == 0) != mostly_sparse {
                    row[rng.gen_range(0..n)] = rng.gen_range(-2.0..2.0);
                } else {
                    row.iter_mut().for_each(|x| *x = rng.gen_range(-1.0..1.0));
                }
            }
            let mut dst = vec![f64::NAN; rows * n];
            let (mut norms, mut order) = (vec![f64::NAN; rows], vec![0; rows]);
            forward_subst_rows_unit(&l, &src, &mut dst, &mut norms, &mut order, 0);
            // |L^-1| by substituting the unit vectors, in absolute value.
            let mut abs_inv = vec![0.0; n * n];
            for j in 0..n {
                let mut e = vec![0.0; n];
                e[j] = 1.0;
                forward_subst(&l, &mut e);
                for i in 0..n {
                    abs_inv[i * n + j] = e[i].abs();
                }
            }
            for ((c, got), &norm) in src.chunks_exact(n).zip(dst.chunks_exact(n)).zip(&norms) {
                let mut want = c.to_vec();
                forward_subst(&l, &mut want);
                let want_norm = norm2(&want);
                assert!(
                    (norm - want_norm).abs() <= 1e-13 * n as f64 * want_norm,
                    "n {n} spread {spread}: norm {norm} vs {want_norm}"
                );
                for i in 0..n {
                    let scale: f64 = (0..n).map(|j| abs_inv[i * n + j] * c[j].abs()).sum();
                    let err = (got[i] - want[i] / want_norm).abs();
                    assert!(
                        err <= 1e-13 * n as f64 * (scale / want_norm).max(f64::MIN_POSITIVE),
                        "n {n} spread {spread} entry {i}: {} vs {} (scale {scale})",
                        got[i],
                        want[i] / want_norm
                    );
                }
            }
        }
    }
}
