//! The factor of the change of variable: `H = L L'` by faer, in place,
//! or `H + reg I = L L'` for a semidefinite or ill-conditioned `H` (the
//! proximal case), with the checks that refuse an indefinite `H`.

use super::{PROX_REG, PROX_REG_SEMIDEFINITE};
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
/// [`MAX_CONDITION_ESTIMATE`] (`reg = 0`); else `H + reg I = L L'` with
/// `reg = r max_i H_ii` (`r` for `H = 0`), `r` being
/// [`PROX_REG_SEMIDEFINITE`] for a semidefinite `H` and [`PROX_REG`] for
/// an ill-conditioned one. An `H` with a clearly negative eigenvalue is
/// refused.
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
    let rel = match cholesky_into(h, 0.0, l, f) {
        Ok(()) if condition_estimate(l) <= MAX_CONDITION_ESTIMATE => return Ok(0.0),
        Ok(()) => PROX_REG,
        Err(QpError::NotPositiveDefinite { pivot }) => {
            // Semidefinite: `H + PSD_TOL ||H||_inf I` has a factor (`||H||_inf`,
            // the largest absolute row sum, bounds the largest eigenvalue's
            // magnitude), i.e. no eigenvalue below `-PSD_TOL ||H||_inf`.
            let n = h.rows();
            let norm = (0..n).fold(0.0f64, |a, i| a.max(h.row(i).iter().map(|x| x.abs()).sum()));
            if !(norm == 0.0 || cholesky_into(h, PSD_TOL * norm, l, f).is_ok()) {
                return Err(QpError::NotPositiveDefinite { pivot });
            }
            PROX_REG_SEMIDEFINITE
        }
        Err(e) => return Err(e),
    };
    let n = h.rows();
    let top = (0..n).fold(0.0f64, |a, i| a.max(h.row(i)[i]));
    let reg = rel * if top > 0.0 { top } else { 1.0 };
    cholesky_into(h, reg, l, f)?;
    Ok(reg)
}

/// Scratch of the factorisation of `H`: a column-major `n x n` matrix
/// (faer's native layout; filled by each factorisation, so its room is
/// reserved, not zeroed) and faer's stack for `n`.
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
            work: Vec::with_capacity(n * n),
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
    f.work.clear();
    f.work.extend_from_slice(h.as_slice());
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
    lower_from_col_major(&f.work, n, l.as_mut_slice());
    for i in 0..n {
        let hii = h.row(i)[i] + shift;
        let lii = l.row(i)[i];
        if !(lii > 0.0) || !(lii * lii > 1e-14 * hii.abs()) || !lii.is_finite() {
            return Err(QpError::NotPositiveDefinite { pivot: i });
        }
    }
    Ok(())
}

/// `l` (row-major `n x n`) = the lower triangle of the column-major `work`
/// (faer's factor), its upper triangle zero: a transpose, by 4 x 4 tiles
/// in registers where the CPU has AVX2 (entry by entry the reads or the
/// writes are strided, several cycles each).
fn lower_from_col_major(work: &[f64], n: usize, l: &mut [f64]) {
    assert!(work.len() >= n * n && l.len() >= n * n);
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2_enabled() {
        // SAFETY: the CPU supports AVX2 (checked at run time); both slices
        // hold `n * n` entries (asserted above).
        done = unsafe { lower_tiles_avx2(work, n, l) };
    }
    for i in done..n {
        for j in 0..n {
            l[i * n + j] = if j <= i { work[j * n + i] } else { 0.0 };
        }
    }
}

/// The rows `0..4 floor(n / 4)` of [`lower_from_col_major`], by 4 x 4
/// tiles (four columns of `work` loaded, transposed by unpacks and lane
/// permutes, stored as four rows of `l`); returns the number of rows done.
/// `work` and `l` hold at least `n * n` entries.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn lower_tiles_avx2(work: &[f64], n: usize, l: &mut [f64]) -> usize {
    use std::arch::x86_64::*;
    let full = n - n % 4;
    let (w, out) = (work.as_ptr(), l.as_mut_ptr());
    let mut i0 = 0;
    while i0 < full {
        let mut j0 = 0;
        while j0 <= i0 {
            // SAFETY: j0 + 3 <= i0 + 3 < full <= n, so every column
            // `(j0 + q) * n + i0 .. + 4` and row `(i0 + r) * n + j0 .. + 4`
            // lies within the `n * n` entries.
            unsafe {
                let c0 = _mm256_loadu_pd(w.add(j0 * n + i0));
                let c1 = _mm256_loadu_pd(w.add((j0 + 1) * n + i0));
                let c2 = _mm256_loadu_pd(w.add((j0 + 2) * n + i0));
                let c3 = _mm256_loadu_pd(w.add((j0 + 3) * n + i0));
                let t0 = _mm256_unpacklo_pd(c0, c1);
                let t1 = _mm256_unpackhi_pd(c0, c1);
                let t2 = _mm256_unpacklo_pd(c2, c3);
                let t3 = _mm256_unpackhi_pd(c2, c3);
                _mm256_storeu_pd(out.add(i0 * n + j0), _mm256_permute2f128_pd(t0, t2, 0x20));
                _mm256_storeu_pd(
                    out.add((i0 + 1) * n + j0),
                    _mm256_permute2f128_pd(t1, t3, 0x20),
                );
                _mm256_storeu_pd(
                    out.add((i0 + 2) * n + j0),
                    _mm256_permute2f128_pd(t0, t2, 0x31),
                );
                _mm256_storeu_pd(
                    out.add((i0 + 3) * n + j0),
                    _mm256_permute2f128_pd(t1, t3, 0x31),
                );
            }
            j0 += 4;
        }
        // The diagonal tile wrote above the diagonal too: the upper part.
        for i in i0..i0 + 4 {
            l[i * n + i + 1..(i + 1) * n]
                .iter_mut()
                .for_each(|x| *x = 0.0);
        }
        i0 += 4;
    }
    full
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lower_transpose_matches_entry_by_entry() {
        for baseline in [true, false] {
            crate::simd::force_baseline(baseline);
            for n in [0usize, 1, 3, 4, 5, 8, 13, 16, 17] {
                let work: Vec<f64> = (0..n * n).map(|k| k as f64 * 0.5 - 3.0).collect();
                let mut l = vec![f64::NAN; n * n];
                lower_from_col_major(&work, n, &mut l);
                for i in 0..n {
                    for j in 0..n {
                        let want = if j <= i { work[j * n + i] } else { 0.0 };
                        assert_eq!(l[i * n + j].to_bits(), want.to_bits(), "n {n} ({i}, {j})");
                    }
                }
            }
        }
        crate::simd::force_baseline(false);
    }

    /// A rank-10 `H` of 49 variables with 98 rows, equalities and a box
    /// (`tests/data/semidefinite/rank10_n49.json`, made by
    /// `benches/python/families.py --seed 0`): the Cholesky backends solve
    /// it themselves, without the Gram-Schmidt fallback. With a hundred
    /// times smaller [`PROX_REG_SEMIDEFINITE`] their dual phase 1 ends in a
    /// verdict of infeasibility its ray does not certify, and only the
    /// fallback solves it.
    #[cfg(feature = "cli")]
    #[test]
    fn a_rank_deficient_h_solves_without_the_fallback() {
        use crate::{BackendKind, QpProblem, QpSolver, Status};
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/semidefinite/rank10_n49.json");
        let data = crate::format::read_problem(&path).unwrap();
        let n = data.n;
        let c = data.constraints.expect("rows");
        let qp = QpProblem::new(RowMatrix::from_row_major(n, n, data.h).unwrap(), data.g)
            .unwrap()
            .with_constraints(RowMatrix::from_row_major(c.m, n, c.a).unwrap(), c.lb, c.ub)
            .unwrap()
            .with_bounds(data.x_lb, data.x_ub)
            .unwrap();
        let mut gs = QpSolver::new(&qp, BackendKind::GramSchmidt).unwrap();
        let want = gs.solve().objective;
        for kind in [BackendKind::Cholesky, BackendKind::Gram] {
            let mut s = QpSolver::new(&qp, kind).unwrap();
            assert!(s.map.reg > 0.0, "{kind:?}: semidefinite");
            let sol = s.solve();
            assert_eq!(sol.status, Status::Optimal, "{kind:?}");
            assert!(
                (sol.objective - want).abs() <= 1e-9 * (1.0 + want.abs()),
                "{kind:?}: {} against {want}",
                sol.objective
            );
            assert!(s.fallback.is_none(), "{kind:?}: solved on the fallback");
        }
    }
}
