//! Each range-space backend's factor under random appends and removals,
//! compared with a rebuild from scratch and with direct dense algebra.

mod common;

use common::{dense_solve, normal, random_matrix, rng};
use qp_core::backend::{
    DenseRows, DependentRow, GramCholesky, GramSchmidt, PrecomputedGram, RangeSpace,
};
use qp_core::RowMatrix;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// `M_W M_W'` (k x k, row-major).
fn gram_w(m: &RowMatrix, w: &[usize]) -> Vec<f64> {
    let k = w.len();
    let mut g = vec![0.0; k * k];
    for i in 0..k {
        for j in 0..k {
            g[i * k + j] = common::dot(m.row(w[i]), m.row(w[j]));
        }
    }
    g
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .fold(0.0f64, |acc, (x, y)| acc.max((x - y).abs()))
}

/// `L L'` of a k x k row-major lower-triangular factor.
fn llt(l: &[f64], k: usize) -> Vec<f64> {
    let mut out = vec![0.0; k * k];
    for i in 0..k {
        for j in 0..k {
            out[i * k + j] = (0..k).map(|t| l[i * k + t] * l[j * k + t]).sum();
        }
    }
    out
}

/// Checks shared by every backend: `solve` against a dense solve of
/// `M_W M_W' lam = rhs`, `gram_times` against `M (M_W' lam)`.
fn check_solve_and_products<B: RangeSpace>(
    b: &mut B,
    m: &RowMatrix,
    rng: &mut ChaCha8Rng,
    what: &str,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let w = b.working_rows().to_vec();
    let k = w.len();
    let rhs: Vec<f64> = (0..k).map(|_| normal(rng)).collect();
    let mut lam = vec![0.0; k];
    if k > 0 {
        b.solve(&rhs, &mut lam);
        let direct = dense_solve(&gram_w(m, &w), &rhs);
        let scale = 1.0 + common::norm_inf(&direct);
        let err = max_abs_diff(&lam, &direct);
        assert!(
            err <= 1e-9 * scale,
            "{what}: solve differs from a dense solve by {err:e} (W = {w:?})"
        );
    }
    let mut out = vec![0.0; m.rows()];
    b.gram_times(&lam, &mut out);
    let mut y = vec![0.0; m.cols()];
    for (p, &r) in w.iter().enumerate() {
        for j in 0..m.cols() {
            y[j] += lam[p] * m.row(r)[j];
        }
    }
    let direct = common::mul(m, &y);
    let err = max_abs_diff(&out, &direct);
    assert!(
        err <= 1e-10 * (1.0 + common::norm_inf(&direct)),
        "{what}: gram_times differs by {err:e}"
    );
    (rhs, lam, out)
}

/// A random sequence of appends and removals. `ops` calls back after every
/// change with the working rows.
fn random_walk<B: RangeSpace>(
    b: &mut B,
    m: usize,
    steps: usize,
    rng: &mut ChaCha8Rng,
    mut after: impl FnMut(&mut B, &mut ChaCha8Rng, &str),
) {
    let cap = b.capacity();
    for step in 0..steps {
        let k = b.working_rows().len();
        let add = k == 0 || (k < cap && rng.gen::<f64>() < 0.6);
        if add {
            let free: Vec<usize> = (0..m).filter(|r| !b.working_rows().contains(r)).collect();
            let row = free[rng.gen_range(0..free.len())];
            assert_eq!(
                b.add(row),
                Ok(()),
                "step {step}: independent row {row} refused"
            );
            assert_eq!(*b.working_rows().last().unwrap(), row);
        } else {
            let pos = rng.gen_range(0..k);
            let before = b.working_rows().to_vec();
            b.remove(pos);
            let mut expected = before.clone();
            expected.remove(pos);
            assert_eq!(b.working_rows(), &expected[..], "step {step}: order kept");
        }
        after(b, rng, &format!("step {step}"));
    }
}

fn check_cholesky<S: qp_core::backend::GramSource>(
    b: &mut GramCholesky<S>,
    m: &RowMatrix,
    rebuild: impl Fn() -> GramCholesky<S>,
    rng: &mut ChaCha8Rng,
    what: &str,
) {
    let w = b.working_rows().to_vec();
    let k = w.len();
    let l = b.factor();
    assert_eq!(l.len(), k * k);
    // Lower triangular with a positive diagonal.
    for i in 0..k {
        assert!(l[i * k + i] > 0.0, "{what}: pivot {i} not positive");
        for j in i + 1..k {
            assert_eq!(l[i * k + j], 0.0, "{what}: factor not lower triangular");
        }
    }
    let g = gram_w(m, &w);
    let scale = 1.0 + common::norm_inf(&g);
    let err = max_abs_diff(&llt(&l, k), &g);
    assert!(
        err <= 1e-12 * scale,
        "{what}: L L' - M_W M_W' = {err:e} (W = {w:?})"
    );
    // Rebuild from scratch in the same order: the factor is unique.
    let mut fresh = rebuild();
    for &r in &w {
        fresh.add(r).expect("independent");
    }
    let err = max_abs_diff(&fresh.factor(), &l);
    assert!(
        err <= 1e-10 * scale.sqrt(),
        "{what}: updated factor differs from the rebuilt one by {err:e}"
    );
    let (rhs, lam, _) = check_solve_and_products(b, m, rng, what);
    let mut lam2 = vec![0.0; k];
    if k > 0 {
        fresh.solve(&rhs, &mut lam2);
        let err = max_abs_diff(&lam, &lam2);
        assert!(
            err <= 1e-9 * (1.0 + common::norm_inf(&lam2)),
            "{what}: solve differs from the rebuilt factor's by {err:e}"
        );
    }
}

/// Random appends and removals on `make(M)` for random `M` of the given
/// shapes (seeded from `seed`), checked after each step against a rebuild
/// by `make` and direct algebra.
fn walk_cholesky<S: qp_core::backend::GramSource>(
    seed: u64,
    shapes: &[(usize, usize)],
    make: impl Fn(&RowMatrix, usize) -> GramCholesky<S>,
) {
    for (case, &(mm, n)) in shapes.iter().enumerate() {
        let mut r = rng(seed + case as u64);
        let m = random_matrix(&mut r, mm, n);
        let mut b = make(&m, case);
        assert_eq!(b.capacity(), mm.min(n));
        random_walk(&mut b, mm, 120, &mut r, |b, rng, what| {
            check_cholesky(b, &m, || make(&m, case), rng, what)
        });
    }
}

const SHAPES: [(usize, usize); 4] = [(12, 8), (30, 30), (5, 9), (40, 17)];

#[test]
fn cholesky_dense_rows_append_remove_matches_rebuild() {
    walk_cholesky(100, &SHAPES, |m, _| {
        GramCholesky::new(DenseRows::new(m.clone()))
    });
}

#[test]
fn cholesky_precomputed_gram_append_remove_matches_rebuild() {
    walk_cholesky(200, &SHAPES, |m, _| {
        GramCholesky::new(PrecomputedGram::new(m))
    });
}

#[test]
fn cholesky_lazy_gram_append_remove_matches_rebuild() {
    // G formed at the first product, part way through the walk, after
    // 10 products, never: the factor and products agree with a rebuild and
    // with direct algebra on either side of the switch. (The rebuild is
    // made afresh and forms G at its own count.)
    walk_cholesky(300, &SHAPES, |m, case| {
        let after = [0, 5, 10, 10_000][case];
        GramCholesky::new(DenseRows::with_lazy_gram(m.clone(), after))
    });
}

/// Q (n x k, column-major) and R (k x k, column-major, upper).
fn check_gram_schmidt(b: &mut GramSchmidt, m: &RowMatrix, rng: &mut ChaCha8Rng, what: &str) {
    let n = m.cols();
    let w = b.working_rows().to_vec();
    let k = w.len();
    let (q, r) = b.factors();
    assert_eq!(q.len(), n * k);
    assert_eq!(r.len(), k * k);
    // Q'Q = I.
    for i in 0..k {
        for j in 0..k {
            let v = common::dot(&q[i * n..(i + 1) * n], &q[j * n..(j + 1) * n]);
            let want = if i == j { 1.0 } else { 0.0 };
            assert!(
                (v - want).abs() <= 1e-12,
                "{what}: Q'Q[{i},{j}] = {v} (W = {w:?})"
            );
        }
    }
    // R upper triangular, positive diagonal; Q R = M_W'.
    let mut scale = 1.0f64;
    for j in 0..k {
        assert!(r[j * k + j] > 0.0, "{what}: R[{j},{j}] = {}", r[j * k + j]);
        for i in j + 1..k {
            assert_eq!(r[j * k + i], 0.0, "{what}: R not upper triangular");
        }
        scale = scale.max(common::norm_inf(m.row(w[j])));
    }
    for (j, &row) in w.iter().enumerate() {
        for t in 0..n {
            let v: f64 = (0..=j).map(|i| q[i * n + t] * r[j * k + i]).sum();
            let err = (v - m.row(row)[t]).abs();
            assert!(
                err <= 1e-12 * scale,
                "{what}: (QR - M_W')[{t},{j}] = {err:e}"
            );
        }
    }
    // R'R is the Cholesky factorisation of M_W M_W': R' equals the
    // (unique) Cholesky factor built from scratch.
    let mut chol = GramCholesky::new(DenseRows::new(m.clone()));
    for &row in &w {
        chol.add(row).expect("independent");
    }
    let l = chol.factor();
    for i in 0..k {
        for j in 0..=i {
            let err = (l[i * k + j] - r[i * k + j]).abs();
            assert!(
                err <= 1e-10 * scale,
                "{what}: R' differs from the Cholesky factor by {err:e} at [{i},{j}]"
            );
        }
    }
    let (rhs, lam, out) = check_solve_and_products(b, m, rng, what);
    if k > 0 {
        let mut lam2 = vec![0.0; k];
        chol.solve(&rhs, &mut lam2);
        let err = max_abs_diff(&lam, &lam2);
        assert!(
            err <= 1e-9 * (1.0 + common::norm_inf(&lam2)),
            "{what}: solve differs from the Cholesky backend's by {err:e}"
        );
    }
    let mut out2 = vec![0.0; m.rows()];
    chol.gram_times(&lam, &mut out2);
    let err = max_abs_diff(&out, &out2);
    assert!(
        err <= 1e-10 * (1.0 + common::norm_inf(&out2)),
        "{what}: gram_times differs from the Cholesky backend's by {err:e}"
    );
}

#[test]
fn gram_schmidt_append_remove_matches_rebuild() {
    for (seed, (mm, n)) in [(12usize, 8usize), (30, 30), (5, 9), (40, 17)]
        .into_iter()
        .enumerate()
    {
        let mut r = rng(300 + seed as u64);
        let m = random_matrix(&mut r, mm, n);
        let mut b = GramSchmidt::new(m.clone());
        assert_eq!(b.capacity(), mm.min(n));
        let mc = m.clone();
        random_walk(&mut b, mm, 120, &mut r, |b, rng, what| {
            check_gram_schmidt(b, &mc, rng, what)
        });
    }
}

/// Gram-Schmidt on nearly parallel rows: cancellation is large, the
/// re-orthogonalisation must keep Q orthonormal.
#[test]
fn gram_schmidt_reorthogonalises_nearly_dependent_rows() {
    let n = 10;
    let mut r = rng(7);
    let base: Vec<f64> = (0..n).map(|_| normal(&mut r)).collect();
    let mut data = Vec::new();
    for i in 0..n {
        let eps = 10f64.powi(-(i as i32) / 2 - 1);
        data.extend(base.iter().map(|b| b + eps * normal(&mut r)));
    }
    let m = RowMatrix::from_row_major(n, n, data).unwrap();
    let mut b = GramSchmidt::new(m.clone());
    for row in 0..n {
        b.add(row).expect("independent (barely)");
    }
    let (q, _) = b.factors();
    for i in 0..n {
        for j in 0..n {
            let v = common::dot(&q[i * n..(i + 1) * n], &q[j * n..(j + 1) * n]);
            let want = if i == j { 1.0 } else { 0.0 };
            assert!((v - want).abs() <= 1e-10, "Q'Q[{i},{j}] = {v}");
        }
    }
}

/// M with rows 0..4 random, then dependent rows: 5 = row 1, 6 = -3 row 2,
/// 7 = 2 row 0 - 0.5 row 1 + row 3, 8 = 0, then 9 random.
fn dependent_matrix() -> RowMatrix {
    let n = 7;
    let mut r = rng(11);
    let base = random_matrix(&mut r, 5, n);
    let mut rows: Vec<Vec<f64>> = (0..5).map(|i| base.row(i).to_vec()).collect();
    rows.push(base.row(1).to_vec());
    rows.push(base.row(2).iter().map(|v| -3.0 * v).collect());
    rows.push(
        (0..n)
            .map(|j| 2.0 * base.row(0)[j] - 0.5 * base.row(1)[j] + base.row(3)[j])
            .collect(),
    );
    rows.push(vec![0.0; n]);
    rows.push((0..n).map(|_| normal(&mut r)).collect());
    RowMatrix::from_row_major(rows.len(), n, rows.concat()).unwrap()
}

fn check_dependent_refused<B: RangeSpace>(mut b: B, what: &str) {
    for r in 0..4 {
        b.add(r).expect("independent");
    }
    let before: Vec<usize> = b.working_rows().to_vec();
    // Duplicate of a working row, an exact copy of one already in, a
    // multiple, a combination of three, a zero row.
    for row in [5usize, 0, 6, 7, 8] {
        // Row 0 is already in: the loop never asks, but the factor must
        // refuse it rather than break.
        assert_eq!(
            b.add(row),
            Err(DependentRow { row }),
            "{what}: dependent row {row} accepted"
        );
        assert_eq!(b.working_rows(), &before[..], "{what}: set changed");
    }
    // The factor still works after refusals: solve a known system.
    let k = before.len();
    let mut lam = vec![0.0; k];
    b.solve(&[1.0, 2.0, 3.0, 4.0], &mut lam);
    assert!(
        lam.iter().all(|v| v.is_finite()),
        "{what}: NaN after refusal"
    );
    // Independent rows still join, up to capacity; then everything is refused.
    b.add(4).expect("row 4 independent");
    b.add(9).expect("row 9 independent");
    // Remove row 1 (position 1): its duplicate 5 and the combination 7
    // become independent of the rest? Row 5 == row 1: yes.
    b.remove(1);
    b.add(5).expect("row 5 independent once row 1 left");
    assert_eq!(
        b.add(1),
        Err(DependentRow { row: 1 }),
        "{what}: row 1 now duplicates row 5"
    );
    let cap = b.capacity();
    assert_eq!(cap, 7);
    // n = 7 rows: 0, 2, 3, 4, 9, 5 = 6 rows; one more random direction
    // would fill it. Row 7 = 2 r0 - 0.5 r1 + r3 = 2 r0 - 0.5 r5 + r3.
    assert_eq!(b.add(7), Err(DependentRow { row: 7 }), "{what}: row 7");
}

#[test]
fn dependent_rows_refused_by_every_backend() {
    let m = dependent_matrix();
    check_dependent_refused(GramCholesky::new(DenseRows::new(m.clone())), "cholesky");
    check_dependent_refused(GramCholesky::new(PrecomputedGram::new(&m)), "gram");
    check_dependent_refused(GramSchmidt::new(m), "gram-schmidt");
}

#[test]
fn capacity_is_enforced() {
    let mut r = rng(12);
    let m = random_matrix(&mut r, 6, 3);
    fn fill<B: RangeSpace>(mut b: B) {
        for row in 0..3 {
            b.add(row).unwrap();
        }
        assert_eq!(b.add(3), Err(DependentRow { row: 3 }));
        assert_eq!(b.working_rows(), &[0, 1, 2]);
        b.clear();
        assert!(b.working_rows().is_empty());
        b.add(5).unwrap();
        assert_eq!(b.working_rows(), &[5]);
    }
    fill(GramCholesky::new(DenseRows::new(m.clone())));
    fill(GramCholesky::new(PrecomputedGram::new(&m)));
    fill(GramSchmidt::new(m));
}

/// Removing every position in turn, from a full set, for each backend.
#[test]
fn remove_each_position_from_full_set() {
    let n = 9;
    let mut r = rng(13);
    let m = random_matrix(&mut r, 12, n);
    for pos in 0..n {
        let mut c = GramCholesky::new(DenseRows::new(m.clone()));
        let mut g = GramCholesky::new(PrecomputedGram::new(&m));
        let mut s = GramSchmidt::new(m.clone());
        for row in [3usize, 0, 11, 7, 1, 5, 9, 2, 10] {
            c.add(row).unwrap();
            g.add(row).unwrap();
            s.add(row).unwrap();
        }
        c.remove(pos);
        g.remove(pos);
        s.remove(pos);
        let what = format!("remove at {pos}");
        check_cholesky(
            &mut c,
            &m,
            || GramCholesky::new(DenseRows::new(m.clone())),
            &mut r,
            &what,
        );
        check_cholesky(
            &mut g,
            &m,
            || GramCholesky::new(PrecomputedGram::new(&m)),
            &mut r,
            &what,
        );
        check_gram_schmidt(&mut s, &m, &mut r, &what);
    }
}

/// `k` random normalised rows, then row `k`: a combination of rows `1..k`
/// plus `eps` times row 0 (normalised). Row `k` is dependent on rows
/// `0..k`; once row 0 leaves it is independent with a pivot of order `eps`,
/// and then row 0 is dependent on rows `1..=k`.
fn swap_matrix(seed: u64, n: usize, k: usize, eps: f64) -> RowMatrix {
    let mut r = rng(seed);
    let mut rows: Vec<Vec<f64>> = (0..k)
        .map(|_| (0..n).map(|_| normal(&mut r)).collect())
        .collect();
    for row in rows.iter_mut() {
        let nr = common::norm2(row);
        row.iter_mut().for_each(|v| *v /= nr);
    }
    let mut comb: Vec<f64> = rows[0].iter().map(|v| eps * v).collect();
    for row in rows.iter().skip(1) {
        let w = normal(&mut r);
        for j in 0..n {
            comb[j] += w * row[j];
        }
    }
    let nr = common::norm2(&comb);
    rows.push(comb.iter().map(|v| v / nr).collect());
    RowMatrix::from_row_major(k + 1, n, rows.concat()).unwrap()
}

/// The working-set swap the solver performs when a dependent row blocks
/// (drop a row, add the blocking one), then the dropped row again: it is
/// dependent and must be refused. Also the same final set built from
/// scratch. Returns (refused before the swap, swapped in, re-add refused,
/// refused when built from scratch).
fn swap_then_readd<B: RangeSpace>(mut b: B, mut fresh: B, k: usize) -> (bool, bool, bool, bool) {
    for row in 0..k {
        b.add(row).expect("independent");
    }
    let before = b.add(k).is_err();
    b.remove(0);
    let swapped = b.add(k).is_ok();
    let readd_refused = b.add(0).is_err();
    for row in 1..=k {
        fresh.add(row).expect("independent");
    }
    let scratch_refused = fresh.add(0).is_err();
    (before, swapped, readd_refused, scratch_refused)
}

/// A row that is dependent on the working rows must be refused, after a
/// swap and when the set is built from scratch.
///
/// Reproducer of a GramCholesky bug (both Gram sources; Gram-Schmidt
/// passes): the bordered pivot `G[e, e] - l'l` of an exactly dependent row
/// is computed with a cancellation error far above `DEP_TOL * G[e, e] =
/// 1e-14 G[e, e]` once the working set holds a pivot of order 1e-1..1e-3
/// (errors in `l` grow like eps / pivot^2), so the dependent row is accepted
/// and `M_W M_W'` becomes numerically singular.
#[test]
fn dependent_row_refused_after_swap() {
    let mut failures = Vec::new();
    for seed in 0..60u64 {
        let (n, k) = (11, 8);
        let eps = [1e-1, 1e-2, 3e-3][seed as usize % 3];
        let m = swap_matrix(1300 + seed, n, k, eps);
        let results = [
            swap_then_readd(
                GramCholesky::new(DenseRows::new(m.clone())),
                GramCholesky::new(DenseRows::new(m.clone())),
                k,
            ),
            swap_then_readd(
                GramCholesky::new(PrecomputedGram::new(&m)),
                GramCholesky::new(PrecomputedGram::new(&m)),
                k,
            ),
            swap_then_readd(GramSchmidt::new(m.clone()), GramSchmidt::new(m.clone()), k),
        ];
        for (name, res) in ["cholesky", "gram", "gram-schmidt"].iter().zip(results) {
            if res != (true, true, true, true) {
                failures.push(format!(
                    "seed {seed} (eps {eps}) / {name}: (refused before, swapped in, \
                     re-add refused, refused from scratch) = {res:?}"
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// An append right after a solve whose right-hand side was the new row's
/// border `G[W, e]` (what the dual phase 1 does) takes that solve's
/// forward solution as the border: the factor still matches a rebuild
/// and direct algebra, as does an append after a solve with another
/// right-hand side.
#[test]
fn append_after_a_solve_with_its_border_matches_rebuild() {
    for (case, &(mm, n)) in SHAPES.iter().enumerate() {
        let mut r = rng(70 + case as u64);
        let m = random_matrix(&mut r, mm, n);
        let cap = mm.min(n);
        for precomputed in [false, true] {
            let make = || {
                if precomputed {
                    GramCholesky::new(DenseRows::with_lazy_gram(m.clone(), 0))
                } else {
                    GramCholesky::new(DenseRows::new(m.clone()))
                }
            };
            let mut b = make();
            let mut col = vec![0.0; mm];
            for step in 0..cap {
                let w = b.working_rows().to_vec();
                let free: Vec<usize> = (0..mm).filter(|x| !w.contains(x)).collect();
                let e = free[r.gen_range(0..free.len())];
                if !w.is_empty() {
                    b.gram_column(e, &mut col);
                    let mut rhs: Vec<f64> = w.iter().map(|&i| col[i]).collect();
                    if step % 3 == 2 {
                        // Not the border: the append substitutes.
                        rhs[0] *= 1.0 + 1e-9;
                    }
                    let mut lam = vec![0.0; w.len()];
                    b.solve(&rhs, &mut lam);
                }
                assert_eq!(b.add(e), Ok(()), "case {case} step {step}: row {e} refused");
                let what = format!("case {case} precomputed {precomputed} step {step}");
                check_cholesky(&mut b, &m, make, &mut r, &what);
            }
        }
    }
}
