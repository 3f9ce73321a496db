//! `solve_qp` merges rows of `A` that are exact copies or negations of
//! another row (the `G x <= h` form of two-sided rows, interleaved or
//! stacked as `[A; -A]`) and reports the answer on the rows as given. Each
//! merged solve is checked against the same QP solved without the merge
//! (`QpSolver::for_one_shot`, which does not merge): the same point and
//! objective, the same held rows with sides and multipliers, and
//! stationarity `H x + g = sum_i lam_i a_i` over the reported rows; an
//! infeasibility certificate is checked on the rows as given.

mod common;

use qp_core::{solve_qp, QpProblem, QpSolver, RowMatrix, Settings, Side, Status};
use rand::Rng;

/// How the two halves of each two-sided row are laid out.
#[derive(Clone, Copy, Debug)]
enum Layout {
    /// `a, -a` next to each other.
    Interleaved,
    /// `[A; -A]`.
    Stacked,
}

/// `H` of condition 1e3, `k` rows around a feasible point, each written as
/// the pair `a x <= u`, `-a x <= -l` (some one-sided: the other half's
/// bound infinite; some equalities: `l = u`), plus a copy of one row with
/// a looser bound and simple bounds on `x`.
fn paired_qp(seed: u64, n: usize, k: usize, layout: Layout) -> QpProblem {
    let mut rng = common::rng(seed);
    let h = common::spd(&mut rng, n, 1e3, 1.0);
    let g: Vec<f64> = (0..n).map(|_| rng.gen_range(-20.0..20.0)).collect();
    let xf: Vec<f64> = (0..n).map(|_| rng.gen_range(-0.5..0.5)).collect();
    let mut rows = Vec::new();
    for i in 0..k {
        let a: Vec<f64> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let ax: f64 = a.iter().zip(&xf).map(|(u, v)| u * v).sum();
        let (l, u) = match i % 4 {
            0 if i < n / 3 => (ax, ax),
            1 => (ax - rng.gen_range(0.0..0.2), f64::INFINITY),
            _ => (ax - rng.gen_range(0.0..0.2), ax + rng.gen_range(0.0..0.2)),
        };
        rows.push((a, l, u));
    }
    // (coefficients, upper bound) of the `G x <= h` rows.
    let upper = |(a, _, u): &(Vec<f64>, f64, f64)| (a.clone(), *u);
    let lower = |(a, l, _): &(Vec<f64>, f64, f64)| (a.iter().map(|v| -v).collect::<Vec<_>>(), -l);
    let mut g_rows: Vec<(Vec<f64>, f64)> = match layout {
        Layout::Interleaved => rows.iter().flat_map(|r| [upper(r), lower(r)]).collect(),
        Layout::Stacked => rows
            .iter()
            .map(upper)
            .chain(rows.iter().map(lower))
            .collect(),
    };
    // A copy of row 1's upper half with a looser bound, at the end.
    let (a1, u1) = g_rows[0].clone();
    g_rows.push((a1, u1 + 0.5));
    let m = g_rows.len();
    let a: Vec<f64> = g_rows.iter().flat_map(|(a, _)| a.clone()).collect();
    let ub: Vec<f64> = g_rows.iter().map(|(_, u)| *u).collect();
    QpProblem::new(h, g)
        .unwrap()
        .with_constraints(
            RowMatrix::from_row_major(m, n, a).unwrap(),
            vec![f64::NEG_INFINITY; m],
            ub,
        )
        .unwrap()
        .with_bounds(Some(vec![-1.0; n]), Some(vec![1.0; n]))
        .unwrap()
}

#[test]
fn merged_solves_match_unmerged_ones() {
    for seed in 0..40u64 {
        let layout = if seed % 2 == 0 {
            Layout::Interleaved
        } else {
            Layout::Stacked
        };
        let (n, k) = (4 + (seed as usize % 9), 3 + (seed as usize % 13));
        let qp = paired_qp(seed, n, k, layout);
        let tag = format!("seed {seed} ({layout:?}, n {n}, {} rows)", qp.m());
        check_against_unmerged(&qp, &tag);
    }
}

/// `solve_qp` (merged) against `QpSolver::for_one_shot` (not merged) on
/// `qp`: the same point and objective, the same held rows with sides and
/// multipliers, and a KKT point over the rows as given.
fn check_against_unmerged(qp: &QpProblem, tag: &str) {
    let merged = solve_qp(qp, &Settings::default()).unwrap();
    let mut solver = QpSolver::for_one_shot(qp).unwrap();
    let plain = solver.solve().clone();
    assert_eq!(merged.status, Status::Optimal, "{tag}");
    assert_eq!(plain.status, Status::Optimal, "{tag}");
    let scale = 1.0 + merged.x.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    for (u, v) in merged.x.iter().zip(&plain.x) {
        assert!((u - v).abs() <= 1e-8 * scale, "{tag}: x {u} vs {v}");
    }
    let obj_scale = 1.0 + plain.objective.abs();
    assert!(
        (merged.objective - plain.objective).abs() <= 1e-9 * obj_scale,
        "{tag}: objective {} vs {}",
        merged.objective,
        plain.objective
    );
    // The reported rows, sides and multipliers make a KKT point of the
    // QP as given: each row at its side's bound, multipliers of the
    // right sign, `H x + g = sum_i lam_i a_i` over them, no row twice.
    common::assert_kkt(qp, &merged, 1e-9, tag);
    // The same rows held (a merged pair holds the row that supplied
    // the bound; without the merge, the solver may hold either copy of
    // a duplicated row, so compare the held rows' coefficients).
    let rows = common::rows_of(qp);
    let key = |row: usize, side: Side| {
        let c = &rows[row].c;
        let flip = matches!(side, Side::Lower);
        let c: Vec<u64> = c
            .iter()
            .map(|v| if flip { -v } else { *v }.to_bits())
            .collect();
        (c, matches!(side, Side::Equal))
    };
    let mut held: Vec<_> = merged.active.iter().map(|a| key(a.row, a.side)).collect();
    let mut want: Vec<_> = plain.active.iter().map(|a| key(a.row, a.side)).collect();
    held.sort();
    want.sort();
    assert_eq!(held, want, "{tag}: held rows differ");
}

/// Variable bounds written as rows `v e_j` (`v` in `+-1, +-2, +-0.5`,
/// some two-sided, some one-sided, some as `G x <= h` pairs), among dense
/// rows, around a feasible point; a row `3 e_0` (not a power of two: stays
/// a row). With `own_bounds`, the QP also has simple bounds, looser or
/// tighter than the rows' (only some variables get a row); without, every
/// variable gets one (so all become bounds).
fn bound_rows_qp(seed: u64, n: usize, own_bounds: bool) -> QpProblem {
    let mut rng = common::rng(seed);
    let h = common::spd(&mut rng, n, 1e3, 1.0);
    let g: Vec<f64> = (0..n).map(|_| rng.gen_range(-30.0..30.0)).collect();
    let xf: Vec<f64> = (0..n).map(|_| rng.gen_range(-0.5..0.5)).collect();
    let inf = f64::INFINITY;
    let scales = [1.0, -1.0, 2.0, -2.0, 0.5, -0.5];
    let mut rows: Vec<(Vec<f64>, f64, f64)> = Vec::new();
    let dense = |rng: &mut rand_chacha::ChaCha8Rng, rows: &mut Vec<(Vec<f64>, f64, f64)>| {
        let a: Vec<f64> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let ax: f64 = a.iter().zip(&xf).map(|(u, v)| u * v).sum();
        rows.push((a, -inf, ax + rng.gen_range(0.0..0.3)));
    };
    for j in 0..n {
        if own_bounds && j % 2 == 1 {
            dense(&mut rng, &mut rows);
            continue;
        }
        let v = scales[rng.gen_range(0..scales.len())];
        let mut a = vec![0.0; n];
        a[j] = v;
        // `v x_j` in [v xf_j - d1, v xf_j + d2], one side sometimes open.
        let (d1, d2) = (rng.gen_range(0.05..0.6), rng.gen_range(0.05..0.6));
        let c = v * xf[j];
        match j % 3 {
            0 => rows.push((a, c - d1, c + d2)),
            1 => rows.push((a, -inf, c + d2)),
            _ => {
                // The `G x <= h` pair of a two-sided row.
                let neg: Vec<f64> = a.iter().map(|x| -x).collect();
                rows.push((a, -inf, c + d2));
                rows.push((neg, -inf, -(c - d1)));
            }
        }
        if j % 4 == 3 {
            dense(&mut rng, &mut rows);
        }
    }
    let mut a3 = vec![0.0; n];
    a3[0] = 3.0;
    rows.push((a3, -inf, 3.0 * xf[0] + 0.1));
    let m = rows.len();
    let a: Vec<f64> = rows.iter().flat_map(|(a, _, _)| a.clone()).collect();
    let qp = QpProblem::new(h, g)
        .unwrap()
        .with_constraints(
            RowMatrix::from_row_major(m, n, a).unwrap(),
            rows.iter().map(|r| r.1).collect(),
            rows.iter().map(|r| r.2).collect(),
        )
        .unwrap();
    if !own_bounds {
        return qp;
    }
    let lo: Vec<f64> = xf.iter().map(|x| x - rng.gen_range(0.1..0.8)).collect();
    let hi: Vec<f64> = xf.iter().map(|x| x + rng.gen_range(0.1..0.8)).collect();
    qp.with_bounds(Some(lo), Some(hi)).unwrap()
}

#[test]
fn rows_stating_bounds_solve_as_bounds() {
    for seed in 0..40u64 {
        let own_bounds = seed % 2 == 0;
        let n = 3 + (seed as usize % 11);
        let qp = bound_rows_qp(100 + seed, n, own_bounds);
        let tag = format!("seed {seed} (n {n}, {} rows, bounds {own_bounds})", qp.m());
        check_against_unmerged(&qp, &tag);
    }
}

#[test]
fn certificates_and_held_rows_name_the_given_rows() {
    // x1 + x2 in [0.5, 1] as a pair (merged), then x1 + x2 <= 0.2 (a copy
    // two rows on: kept apart), min ||x||^2. The certificate weighs the
    // lower bound 0.5, which the negated row supplies: on the rows as
    // given, the second row's upper bound.
    let h = RowMatrix::from_row_major(2, 2, vec![1.0, 0.0, 0.0, 1.0]).unwrap();
    let a = RowMatrix::from_row_major(3, 2, vec![1.0, 1.0, -1.0, -1.0, 1.0, 1.0]).unwrap();
    let inf = f64::INFINITY;
    let qp = QpProblem::new(h, vec![0.0, 0.0])
        .unwrap()
        .with_constraints(a, vec![-inf; 3], vec![1.0, -0.5, 0.2])
        .unwrap();
    let sol = solve_qp(&qp, &Settings::default()).unwrap();
    assert_eq!(sol.status, Status::Infeasible);
    assert!(!sol.certificate.is_empty());
    // sum_i y_i a_i = 0 and sum_i y_i b_i > 0 on the rows as given (every
    // certificate row exists, no weight on an infinite bound).
    let f = common::farkas(&qp, &sol, "merged pair");
    assert!(f.r_norm <= 1e-12 * (1.0 + f.lsum.abs()), "{f:?}");
    assert!(f.lsum > 0.0, "{f:?}");

    // Feasible: the merged row holds x1 + x2 >= 0.5, reported on the
    // negated copy `-x1 - x2 <= -0.5` (upper side, multiplier -0.25).
    let h = RowMatrix::from_row_major(2, 2, vec![1.0, 0.0, 0.0, 1.0]).unwrap();
    let a = RowMatrix::from_row_major(2, 2, vec![1.0, 1.0, -1.0, -1.0]).unwrap();
    let qp = QpProblem::new(h, vec![0.0, 0.0])
        .unwrap()
        .with_constraints(a, vec![-inf; 2], vec![1.0, -0.5])
        .unwrap();
    let sol = solve_qp(&qp, &Settings::default()).unwrap();
    assert_eq!(sol.status, Status::Optimal);
    assert!((sol.x[0] - 0.25).abs() < 1e-12 && (sol.x[1] - 0.25).abs() < 1e-12);
    assert_eq!(sol.active.len(), 1);
    let a = sol.active[0];
    assert_eq!((a.row, a.side), (1, Side::Upper));
    assert!((a.multiplier + 0.25).abs() < 1e-12, "{}", a.multiplier);
}
