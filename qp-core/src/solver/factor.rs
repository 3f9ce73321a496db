//! The factor of the change of variable: `H = L L'` by faer, in place,
//! or `H + reg I = L L'` for a semidefinite or ill-conditioned `H` (the
//! proximal case), with the checks that refuse an indefinite `H`.

use super::PROX_REG;
use crate::backend::RowMatrix;
use crate::problem::{QpError, MAX_CONDITION_ESTIMATE};

/// `max_i l_ii^2 / min_i l_ii^2` for `H = L L'`: the ratio of the extreme
/// pivots, a lower bound on `cond(H)` (see [`MAX_CONDITION_ESTIMATE`]).
fn condition_estimate(l: &RowMatrix) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for i in 0..l.rows() {
        let d = l.row(i)[i];
        lo = lo.min(d);
        hi = hi.max(d);
    }
    if l.rows() == 0 {
        return 1.0;
    }
    let r = hi / lo;
    r * r
}

/// An eigenvalue of `H` below `-PSD_TOL ||H||_inf` makes `H` indefinite
/// ([`QpError::NotPositiveDefinite`]); above, it is rounding of a
/// semidefinite `H`.
const PSD_TOL: f64 = 1e-10;

/// The factor the change of variable uses, and its regularisation: `H = L
/// L'` for a positive definite `H` whose condition estimate is within
/// [`MAX_CONDITION_ESTIMATE`] (`reg = 0`); else, for a semidefinite or
/// ill-conditioned `H`, `H + reg I = L L'` with `reg = PROX_REG max_i H_ii`
/// (or `PROX_REG` for `H = 0`). An `H` with a clearly negative eigenvalue
/// is refused.
pub(super) fn factor_hessian(
    h: &RowMatrix,
    f: &mut Factoring,
) -> Result<(RowMatrix, f64), QpError> {
    let mut l = RowMatrix::zeros(h.rows(), h.rows());
    let reg = factor_hessian_into(h, &mut l, f)?;
    Ok((l, reg))
}

/// [`factor_hessian`] into `l` (`n x n`), no allocation: `Ok(reg)`.
pub(super) fn factor_hessian_into(
    h: &RowMatrix,
    l: &mut RowMatrix,
    f: &mut Factoring,
) -> Result<f64, QpError> {
    match cholesky_into(h, 0.0, l, f) {
        Ok(()) if condition_estimate(l) <= MAX_CONDITION_ESTIMATE => return Ok(0.0),
        Ok(()) => {}
        Err(QpError::NotPositiveDefinite { pivot }) => {
            // Semidefinite: `H + PSD_TOL ||H||_inf I` has a factor (`||H||_inf`,
            // the largest absolute row sum, bounds the largest eigenvalue's
            // magnitude), i.e. no eigenvalue below `-PSD_TOL ||H||_inf`.
            let n = h.rows();
            let norm = (0..n).fold(0.0f64, |a, i| a.max(h.row(i).iter().map(|x| x.abs()).sum()));
            if !(norm == 0.0 || cholesky_into(h, PSD_TOL * norm, l, f).is_ok()) {
                return Err(QpError::NotPositiveDefinite { pivot });
            }
        }
        Err(e) => return Err(e),
    }
    let n = h.rows();
    let top = (0..n).fold(0.0f64, |a, i| a.max(h.row(i)[i]));
    let reg = PROX_REG * if top > 0.0 { top } else { 1.0 };
    cholesky_into(h, reg, l, f)?;
    Ok(reg)
}

/// Scratch of the factorisation of `H`: a column-major `n x n` matrix
/// (faer's native layout) and faer's stack for `n`.
#[derive(Debug, Clone)]
pub(super) struct Factoring {
    work: Vec<f64>,
    stack: Vec<std::mem::MaybeUninit<u8>>,
}

impl Factoring {
    pub(super) fn new(n: usize) -> Self {
        let req = faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
            n,
            faer::Par::Seq,
            Default::default(),
        );
        Factoring {
            work: vec![0.0; n * n],
            stack: vec![std::mem::MaybeUninit::new(0); req.size_bytes() + req.align_bytes()],
        }
    }
}

/// `H + shift I = L L'` into `l` by faer, in place (no allocation); a
/// pivot that is not positive, or numerically zero against the diagonal,
/// means `H + shift I` is not positive definite. The upper triangle of `l`
/// is zero.
fn cholesky_into(
    h: &RowMatrix,
    shift: f64,
    l: &mut RowMatrix,
    f: &mut Factoring,
) -> Result<(), QpError> {
    let n = h.rows();
    // Column-major copy: `H` is symmetric, so its row-major data serve.
    f.work.copy_from_slice(h.as_slice());
    for i in 0..n {
        f.work[i * n + i] += shift;
    }
    {
        let view = faer::MatMut::from_column_major_slice_mut(&mut f.work, n, n);
        let stack = faer::dyn_stack::MemStack::new(&mut f.stack);
        faer::linalg::cholesky::llt::factor::cholesky_in_place(
            view,
            Default::default(),
            faer::Par::Seq,
            stack,
            Default::default(),
        )
        .map_err(|e| match e {
            faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => {
                QpError::NotPositiveDefinite { pivot: index }
            }
        })?;
    }
    for i in 0..n {
        let hii = h.row(i)[i] + shift;
        let row = l.row_mut(i);
        for (j, x) in row.iter_mut().enumerate() {
            *x = if j <= i { f.work[j * n + i] } else { 0.0 };
        }
        let lii = row[i];
        if !(lii > 0.0) || !(lii * lii > 1e-14 * hii.abs()) || !lii.is_finite() {
            return Err(QpError::NotPositiveDefinite { pivot: i });
        }
    }
    Ok(())
}
