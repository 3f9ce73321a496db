//! Gram-Schmidt range space in the style of Gill, Gould, Murray, Saunders and
//! Wright (1984): `M_W' = Q R` with `Q` orthonormal (n x m_a).

use super::cholesky::solve_llt;
use super::dense::{axpy, dot};
use super::{DependentRow, RangeSpace, RowMatrix};
use crate::scratch::filled;

/// Relative remainder below which an appended row counts as dependent:
/// `remainder^2 <= DEP_TOL * ||e||^2`, a remainder below 1e-9 of the row's
/// norm after two orthogonalisation passes. QR does not square the
/// conditioning of the working rows, so rows independent at 1e-6..1e-8
/// relative (which an answer may need: equalities independent only at 1e-6
/// occur in ordinary data) join; the Cholesky backends cannot hold them
/// (their pivots square it) and reach them through their Gram-Schmidt
/// fallback. Below about 1e-11 rounding remainders of truly dependent rows
/// pass as independent and the loop cycles.
const DEP_TOL: f64 = 1e-18;

/// `M_W' = Q R`, `Q` with orthonormal columns, `R` upper triangular, so that
/// `M_W M_W' = R'R`.
///
/// * append: orthogonalise the new row against `Q` (`2 n m_a` flops), once
///   more when cancellation is large (the "twice is enough" rule: when the
///   remainder is below `1/sqrt(2)` of the row);
/// * removal: delete a column of `R` and restore the triangle with Givens
///   rotations applied to `R` and `Q`, `O(n m_a)`;
/// * solve: `lam = R^-1 R^-T rhs`, `m_a^2` flops;
/// * `G[:, W] lam = M (Q (R lam))`: `n m_a + n m`.
#[derive(Debug, Clone)]
pub struct GramSchmidt {
    m: RowMatrix,
    n: usize,
    cap: usize,
    /// Column-major `n x cap`.
    q: Vec<f64>,
    /// Column-major `cap x cap`, upper triangle used.
    r: Vec<f64>,
    rows: Vec<usize>,
    /// Scratch: the new direction (n), then `Q R lam`.
    e: Vec<f64>,
    /// Scratch of length cap.
    t: Vec<f64>,
}

impl GramSchmidt {
    /// Over the rows of `M` (m x n), working sets of up to `min(m, n)` rows.
    pub fn new(m: RowMatrix) -> Self {
        let n = m.cols();
        let cap = m.rows().min(n);
        GramSchmidt {
            n,
            cap,
            q: vec![0.0; n * cap],
            r: vec![0.0; cap * cap],
            rows: Vec::with_capacity(cap),
            e: filled(0.0, n),
            t: filled(0.0, cap),
            m,
        }
    }

    /// The matrix `M`.
    pub fn matrix(&self) -> &RowMatrix {
        &self.m
    }

    /// The matrix `M`, to be rewritten in place between solves.
    pub fn matrix_mut(&mut self) -> &mut RowMatrix {
        &mut self.m
    }

    /// Dense `Q` (n x k, column-major) and `R` (k x k, column-major) for tests.
    pub fn factors(&self) -> (Vec<f64>, Vec<f64>) {
        let k = self.rows.len();
        let q = self.q[..self.n * k].to_vec();
        let mut r = vec![0.0; k * k];
        for j in 0..k {
            r[j * k..j * k + j + 1].copy_from_slice(&self.r[j * self.cap..j * self.cap + j + 1]);
        }
        (q, r)
    }
}

impl RangeSpace for GramSchmidt {
    fn num_rows(&self) -> usize {
        self.m.rows()
    }

    fn capacity(&self) -> usize {
        self.cap
    }

    fn working_rows(&self) -> &[usize] {
        &self.rows
    }

    fn clear(&mut self) {
        self.rows.clear();
    }

    fn add(&mut self, row: usize) -> Result<(), DependentRow> {
        let k = self.rows.len();
        if k >= self.cap {
            return Err(DependentRow { row });
        }
        let n = self.n;
        self.e.copy_from_slice(self.m.row(row));
        let norm0 = dot(&self.e, &self.e).sqrt();
        if !(norm0 > 0.0) || !norm0.is_finite() {
            return Err(DependentRow { row });
        }
        self.t[..k].iter_mut().for_each(|x| *x = 0.0);
        let mut norm = norm0;
        for _pass in 0..2 {
            for j in 0..k {
                let qj = &self.q[j * n..(j + 1) * n];
                let c = dot(qj, &self.e);
                self.t[j] += c;
                axpy(-c, qj, &mut self.e);
            }
            let before = norm;
            norm = dot(&self.e, &self.e).sqrt();
            if norm > std::f64::consts::FRAC_1_SQRT_2 * before {
                break;
            }
        }
        if !(norm * norm > DEP_TOL * norm0 * norm0) {
            return Err(DependentRow { row });
        }
        let inv = 1.0 / norm;
        let cap = self.cap;
        for (qi, &ei) in self.q[k * n..(k + 1) * n].iter_mut().zip(&self.e) {
            *qi = ei * inv;
        }
        self.r[k * cap..k * cap + k].copy_from_slice(&self.t[..k]);
        self.r[k * cap + k] = norm;
        self.rows.push(row);
        Ok(())
    }

    fn remove(&mut self, pos: usize) {
        let k = self.rows.len();
        if pos >= k {
            return;
        }
        let (n, cap) = (self.n, self.cap);
        // Delete column `pos` of R: R becomes upper Hessenberg from `pos` on.
        for j in pos..k - 1 {
            for i in 0..=j + 1 {
                self.r[j * cap + i] = self.r[(j + 1) * cap + i];
            }
        }
        // Givens on rows (j, j+1) to clear R[j+1, j]; same rotation on Q's
        // columns j, j+1 so that Q R is unchanged.
        for j in pos..k - 1 {
            let a = self.r[j * cap + j];
            let b = self.r[j * cap + j + 1];
            let h = a.hypot(b);
            if h == 0.0 {
                continue;
            }
            let (c, s) = (a / h, b / h);
            for col in j..k - 1 {
                let x = self.r[col * cap + j];
                let y = self.r[col * cap + j + 1];
                self.r[col * cap + j] = c * x + s * y;
                self.r[col * cap + j + 1] = -s * x + c * y;
            }
            self.r[j * cap + j + 1] = 0.0;
            let (lo, hi) = self.q.split_at_mut((j + 1) * n);
            let qa = &mut lo[j * n..];
            let qb = &mut hi[..n];
            for (x, y) in qa.iter_mut().zip(qb.iter_mut()) {
                let (u, w) = (*x, *y);
                *x = c * u + s * w;
                *y = -s * u + c * w;
            }
        }
        self.rows.remove(pos);
    }

    fn solve(&mut self, rhs: &[f64], lam: &mut [f64]) {
        // R' R lam = rhs; R (column-major upper) is L' (row-major lower).
        solve_llt(&self.r, self.cap, self.rows.len(), rhs, lam, &mut self.t);
    }

    fn row_norm2(&self, r: usize) -> f64 {
        let row = self.m.row(r);
        dot(row, row)
    }

    fn gram_column(&mut self, j: usize, out: &mut [f64]) {
        self.e.copy_from_slice(self.m.row(j));
        self.m.mul_vec(&self.e, out);
    }

    fn gram_times(&mut self, lam: &[f64], out: &mut [f64]) {
        let k = self.rows.len();
        let cap = self.cap;
        // t = R lam, e = Q t = M_W' lam, out = M e.
        for i in 0..k {
            let mut v = 0.0;
            for j in i..k {
                v += self.r[j * cap + i] * lam[j];
            }
            self.t[i] = v;
        }
        self.e.iter_mut().for_each(|x| *x = 0.0);
        for j in 0..k {
            let tj = self.t[j];
            let (q, e) = (&self.q, &mut self.e);
            axpy(tj, &q[j * self.n..(j + 1) * self.n], e);
        }
        self.m.mul_vec(&self.e, out);
    }
}
