//! Dense QP data and its validation.

use crate::backend::RowMatrix;
use std::fmt;

/// Bounds of magnitude at least this count as infinite (in [`QpProblem`] and
/// in the `qp` command's files, [`crate::format`]).
pub const INFINITY_THRESHOLD: f64 = 1e20;

/// The largest estimate of the condition number of `H` (the ratio of the
/// largest to the smallest squared pivot of its Cholesky factor, a lower
/// bound on the true condition number, computed in `O(n)` from the factor)
/// for which the change of variable `v = L'x` uses `H` itself. Beyond it
/// that change of variable would lose more than 10 of the 16 digits of
/// double precision, and [`QpSolver`] solves the QP by proximal-point
/// iterations on `H + reg I` instead, as it does for a semidefinite `H`
/// (see [`QpSolver`]'s documentation).
///
/// [`QpSolver`]: crate::QpSolver
pub const MAX_CONDITION_ESTIMATE: f64 = 1e10;

/// Why problem data, or a start, was refused. Each variant names the field.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum QpError {
    /// A vector or matrix has the wrong size.
    Dimension {
        /// The field (`H`, `g`, `A`, `lb`, `ub`, `x_lb`, `x_ub`, `x0`, ...).
        field: &'static str,
        /// What the size must be.
        expected: usize,
        /// What it is.
        got: usize,
    },
    /// A NaN or infinity where a finite number is required.
    NonFinite {
        /// The field.
        field: &'static str,
        /// Row (or index) of the entry.
        row: usize,
        /// Column of the entry (0 for vectors).
        col: usize,
    },
    /// `H[row][col] != H[col][row]` beyond rounding.
    NotSymmetric {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
    },
    /// `H` is not positive semidefinite: its Cholesky factorisation met a
    /// non-positive pivot and it has an eigenvalue below `-1e-10 ||H||_inf`
    /// (`H + 1e-10 ||H||_inf I` has no Cholesky factor either).
    NotPositiveDefinite {
        /// Index of the pivot.
        pivot: usize,
    },
    /// `lb[index] > ub[index]` (or a lower bound at `+inf`, an upper at `-inf`).
    BoundsCrossed {
        /// `lb/ub` or `x_lb/x_ub`.
        field: &'static str,
        /// Index of the row or variable.
        index: usize,
        /// The lower bound.
        lb: f64,
        /// The upper bound.
        ub: f64,
    },
    /// A warm-start row does not exist.
    BadWarmStart {
        /// Row in the numbering of the output.
        row: usize,
    },
    /// The data are finite but overflow double precision after the change
    /// of variable (`L^-1 g`, for instance, with `|g|` near `f64::MAX`).
    Overflow {
        /// The field.
        field: &'static str,
    },
}

impl fmt::Display for QpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            QpError::Dimension {
                field,
                expected,
                got,
            } => write!(
                f,
                "{field}: wrong dimension, expected {expected}, got {got}"
            ),
            QpError::NonFinite { field, row, col } => {
                write!(f, "{field}: non-finite number at [{row}][{col}]")
            }
            QpError::NotSymmetric { row, col } => {
                write!(f, "H: not symmetric, H[{row}][{col}] != H[{col}][{row}]")
            }
            QpError::NotPositiveDefinite { pivot } => write!(
                f,
                "H: not positive semidefinite (Cholesky pivot {pivot} is not positive, and H has a negative eigenvalue beyond rounding)"
            ),
            QpError::BoundsCrossed {
                field,
                index,
                lb,
                ub,
            } => {
                if *lb == f64::INFINITY {
                    write!(f, "{field}: lower bound at index {index} is +infinity (|bound| >= 1e20 counts as infinite)")
                } else if *ub == f64::NEG_INFINITY {
                    write!(f, "{field}: upper bound at index {index} is -infinity (|bound| >= 1e20 counts as infinite)")
                } else {
                    write!(
                        f,
                        "{field}: lower bound {lb} > upper bound {ub} at index {index}"
                    )
                }
            }
            QpError::Overflow { field } => write!(
                f,
                "{field}: magnitudes too large for double precision (overflow in the change of variable)"
            ),
            QpError::BadWarmStart { row } => write!(
                f,
                "warm start: row {row} does not exist"
            ),
        }
    }
}

impl std::error::Error for QpError {}

/// A dense convex QP
///
/// ```text
/// min 1/2 x'Hx + g'x   s.t.   lb <= A x <= ub,   x_lb <= x <= x_ub
/// ```
///
/// with `H` symmetric positive definite. Infinite bounds are allowed, and
/// bounds of magnitude `>= 1e20` count as infinite; `lb_i == ub_i` is an
/// equality. Built with [`QpProblem::new`] and the `with_*` methods, each of
/// which validates what it is given.
#[derive(Debug, Clone, PartialEq)]
pub struct QpProblem {
    pub(crate) h: RowMatrix,
    pub(crate) g: Vec<f64>,
    pub(crate) a: RowMatrix,
    pub(crate) lb: Vec<f64>,
    pub(crate) ub: Vec<f64>,
    pub(crate) x_lb: Option<Vec<f64>>,
    pub(crate) x_ub: Option<Vec<f64>>,
}

impl QpProblem {
    /// An unconstrained QP. `h` is `n x n`, row-major; `g` has length `n`.
    /// Symmetry is checked here (relative tolerance `1e-9` of the largest
    /// entry; `H` is then symmetrised); positive definiteness when a solver
    /// factors it.
    pub fn new(h: RowMatrix, g: Vec<f64>) -> Result<Self, QpError> {
        let n = h.rows();
        if h.cols() != n {
            return Err(QpError::Dimension {
                field: "H",
                expected: n,
                got: h.cols(),
            });
        }
        check_len("g", &g, n)?;
        check_finite("g", &g)?;
        let mut h = h;
        check_symmetrise(&mut h)?;
        Ok(QpProblem {
            a: RowMatrix::zeros(0, n),
            h,
            g,
            lb: Vec::new(),
            ub: Vec::new(),
            x_lb: None,
            x_ub: None,
        })
    }

    /// Add the general constraints `lb <= A x <= ub` (`A` is `m x n`).
    pub fn with_constraints(
        mut self,
        a: RowMatrix,
        lb: Vec<f64>,
        ub: Vec<f64>,
    ) -> Result<Self, QpError> {
        let n = self.n();
        if a.cols() != n && a.rows() > 0 {
            return Err(QpError::Dimension {
                field: "A",
                expected: n,
                got: a.cols(),
            });
        }
        let a = if a.rows() == 0 {
            RowMatrix::zeros(0, n)
        } else {
            a
        };
        let m = a.rows();
        check_finite_matrix("A", &a)?;
        let (lb, ub) = clean_bounds("lb", "ub", "lb/ub", lb, ub, m)?;
        self.a = a;
        self.lb = lb;
        self.ub = ub;
        Ok(self)
    }

    /// Add simple bounds `x_lb <= x <= x_ub` (either may be `None`: no bound).
    pub fn with_bounds(
        mut self,
        x_lb: Option<Vec<f64>>,
        x_ub: Option<Vec<f64>>,
    ) -> Result<Self, QpError> {
        let n = self.n();
        if x_lb.is_none() && x_ub.is_none() {
            self.x_lb = None;
            self.x_ub = None;
            return Ok(self);
        }
        let lo = x_lb.unwrap_or_else(|| vec![f64::NEG_INFINITY; n]);
        let hi = x_ub.unwrap_or_else(|| vec![f64::INFINITY; n]);
        let (lo, hi) = clean_bounds("x_lb", "x_ub", "x_lb/x_ub", lo, hi, n)?;
        self.x_lb = Some(lo);
        self.x_ub = Some(hi);
        Ok(self)
    }

    /// Number of variables `n`.
    pub fn n(&self) -> usize {
        self.g.len()
    }

    /// Number of general constraint rows `m`.
    pub fn m(&self) -> usize {
        self.a.rows()
    }

    /// Whether simple bounds were given (then rows `m..m+n` are the bounds).
    pub fn has_bounds(&self) -> bool {
        self.x_lb.is_some()
    }

    /// `1/2 x'Hx + g'x`.
    pub fn objective(&self, x: &[f64]) -> f64 {
        objective(&self.h, &self.g, x)
    }

    /// The Hessian.
    pub fn h(&self) -> &RowMatrix {
        &self.h
    }
    /// The linear cost.
    pub fn g(&self) -> &[f64] {
        &self.g
    }
    /// The constraint matrix.
    pub fn a(&self) -> &RowMatrix {
        &self.a
    }
    /// Lower bounds of the rows (`-inf` for none).
    pub fn lb(&self) -> &[f64] {
        &self.lb
    }
    /// Upper bounds of the rows (`+inf` for none).
    pub fn ub(&self) -> &[f64] {
        &self.ub
    }
    /// Simple lower bounds, if any.
    pub fn x_lb(&self) -> Option<&[f64]> {
        self.x_lb.as_deref()
    }
    /// Simple upper bounds, if any.
    pub fn x_ub(&self) -> Option<&[f64]> {
        self.x_ub.as_deref()
    }
}

/// `1/2 x'Hx + g'x` ([`objective_with`] on scratch of its own).
pub(crate) fn objective(h: &RowMatrix, g: &[f64], x: &[f64]) -> f64 {
    objective_with(h, g, x, &mut vec![0.0; g.len()])
}

/// `1/2 x'Hx + g'x` as `sum_i x_i (1/2 (H x)_i + g_i)`, the rows of `H`
/// four at a time into `hx` (scratch of at least `n` entries; each
/// `(H x)_i` summed as `dot` sums it).
pub(crate) fn objective_with(h: &RowMatrix, g: &[f64], x: &[f64], hx: &mut [f64]) -> f64 {
    let n = g.len();
    crate::backend::rows_dot(h.as_slice(), &x[..n], 0.5, &mut hx[..n]);
    let mut v = 0.0;
    for ((&x, &hx), &g) in x.iter().zip(&hx[..n]).zip(g) {
        v += x * (hx + g);
    }
    v
}

pub(crate) fn check_len(field: &'static str, v: &[f64], n: usize) -> Result<(), QpError> {
    if v.len() == n {
        Ok(())
    } else {
        Err(QpError::Dimension {
            field,
            expected: n,
            got: v.len(),
        })
    }
}

pub(crate) fn check_finite(field: &'static str, v: &[f64]) -> Result<(), QpError> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(QpError::NonFinite {
            field,
            row: i,
            col: 0,
        }),
    }
}

/// Check a square `h` (finite, symmetric within `1e-9` of its largest
/// entry) and make it exactly symmetric; on error `h` may be half done.
pub(crate) fn check_symmetrise(h: &mut RowMatrix) -> Result<(), QpError> {
    check_finite_matrix("H", h)?;
    let n = h.rows();
    let scale = h.as_slice().iter().fold(0.0f64, |a, x| a.max(x.abs()));
    for i in 0..n {
        for j in 0..i {
            let (a, b) = (h.row(i)[j], h.row(j)[i]);
            if (a - b).abs() > 1e-9 * scale.max(f64::MIN_POSITIVE) {
                return Err(QpError::NotSymmetric { row: i, col: j });
            }
        }
    }
    for i in 0..n {
        for j in 0..i {
            let avg = 0.5 * (h.row(i)[j] + h.row(j)[i]);
            h.row_mut(i)[j] = avg;
            h.row_mut(j)[i] = avg;
        }
    }
    Ok(())
}

pub(crate) fn check_finite_matrix(field: &'static str, a: &RowMatrix) -> Result<(), QpError> {
    for i in 0..a.rows() {
        if let Some(j) = a.row(i).iter().position(|x| !x.is_finite()) {
            return Err(QpError::NonFinite {
                field,
                row: i,
                col: j,
            });
        }
    }
    Ok(())
}

/// [`clean_bounds`] without allocating: validates `lo`/`hi` completely, and
/// only then writes the cleaned values into `out_lo`/`out_hi` (whose length
/// is the required one). On error the outputs are untouched.
pub(crate) fn clean_bounds_into(
    (lo_name, hi_name, pair): (&'static str, &'static str, &'static str),
    lo: &[f64],
    hi: &[f64],
    out_lo: &mut [f64],
    out_hi: &mut [f64],
) -> Result<(), QpError> {
    let n = out_lo.len();
    check_len(lo_name, lo, n)?;
    check_len(hi_name, hi, n)?;
    // One pass without branches decides the usual case (valid bounds);
    // only a failure (a NaN compares false) looks for the first bad row,
    // with the output untouched.
    for i in 0..if bounds_valid(lo, hi) { 0 } else { n } {
        for (v, name) in [(lo[i], lo_name), (hi[i], hi_name)] {
            if v.is_nan() {
                return Err(QpError::NonFinite {
                    field: name,
                    row: i,
                    col: 0,
                });
            }
        }
        let (a, b) = (clean_bound(lo[i]), clean_bound(hi[i]));
        if a > b || a == f64::INFINITY || b == f64::NEG_INFINITY {
            return Err(QpError::BoundsCrossed {
                field: pair,
                index: i,
                lb: a,
                ub: b,
            });
        }
    }
    write_clean_bounds(lo, hi, out_lo, out_hi);
    Ok(())
}

/// `|v| >= INFINITY_THRESHOLD` as the infinity of its sign, else `v`.
#[inline(always)]
fn clean_bound(v: f64) -> f64 {
    if v.abs() >= INFINITY_THRESHOLD {
        v.signum() * f64::INFINITY
    } else {
        v
    }
}

crate::avx2_dispatch! {
    /// Whether every pair `(clean_bound(lo_i), clean_bound(hi_i))` is
    /// valid (`lo <= hi`, no NaN, no `+inf` below nor `-inf` above), in
    /// one pass without branches (`lo`, `hi` of one length).
    fn bounds_valid(lo: &[f64], hi: &[f64]) -> bool {
        let hi = &hi[..lo.len()];
        let mut valid = true;
        for i in 0..lo.len() {
            let (a, b) = (clean_bound(lo[i]), clean_bound(hi[i]));
            valid &= (a <= b) & (a != f64::INFINITY) & (b != f64::NEG_INFINITY);
        }
        valid
    }
}

crate::avx2_dispatch! {
    /// The cleaned bounds into `out_lo` and `out_hi` (all four of one
    /// length).
    fn write_clean_bounds(lo: &[f64], hi: &[f64], out_lo: &mut [f64], out_hi: &mut [f64]) {
        let n = out_lo.len();
        let (lo, hi, out_hi) = (&lo[..n], &hi[..n], &mut out_hi[..n]);
        for i in 0..n {
            out_lo[i] = clean_bound(lo[i]);
            out_hi[i] = clean_bound(hi[i]);
        }
    }
}

/// Validate a pair of bound vectors: lengths, no NaN, `|b| >= 1e20` becomes
/// infinite, `lb <= ub`, no lower bound at `+inf` nor upper at `-inf`.
pub(crate) fn clean_bounds(
    lo_name: &'static str,
    hi_name: &'static str,
    pair: &'static str,
    lo: Vec<f64>,
    hi: Vec<f64>,
    n: usize,
) -> Result<(Vec<f64>, Vec<f64>), QpError> {
    let (mut out_lo, mut out_hi) = (vec![0.0; n], vec![0.0; n]);
    clean_bounds_into((lo_name, hi_name, pair), &lo, &hi, &mut out_lo, &mut out_hi)?;
    Ok((out_lo, out_hi))
}
