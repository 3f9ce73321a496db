//! Degenerate problems: duplicated, dependent and zero rows, equalities,
//! many rows tight at one point, ill-conditioned H, warm starts off the
//! warm rows with dependent rows blocking. Correct answers against
//! clarabel, no NaN, no cycling (optimal within the default guard).

mod common;

use approx::assert_abs_diff_eq;
use common::{
    assert_feasible_not_better, assert_kkt, clarabel_solve, identity, mat, mul, normal, obj_tol,
    random_feasible, random_matrix, rng, spd, GenOptions, BACKENDS,
};
use qp_core::{Mode, QpProblem, QpSolver, RowMatrix, Settings, Side, Start, Status};

const KKT_TOL: f64 = 1e-7;
const OBJ_REL: f64 = 1e-6;
/// Feasibility of add-only and iteration-limited answers (scaled, as in
/// `common::max_violation`).
const FEAS_TOL: f64 = 1e-8;

/// Solve `qp` with every backend, exact (cold, and warm from each of
/// `starts` with an empty working set) and add-only; compare with clarabel.
fn check_against_clarabel(qp: &QpProblem, starts: &[&[f64]], name: &str) -> f64 {
    let reference = clarabel_solve(qp);
    assert!(
        reference.solved(),
        "{name}: clarabel {:?}",
        reference.status
    );
    let f = reference.objective;
    for kind in BACKENDS {
        let mut s = QpSolver::new(qp, kind).unwrap();
        let mut answers = vec![(s.solve().clone(), "cold".to_string())];
        for (i, x0) in starts.iter().enumerate() {
            answers.push((s.solve_warm(x0, &[]).unwrap().clone(), format!("start {i}")));
        }
        for (sol, how) in &answers {
            let what = format!("{name} / {} / exact / {how}", kind.name());
            assert_eq!(sol.status, Status::Optimal, "{what}: {sol:?}");
            assert_kkt(qp, sol, KKT_TOL, &what);
            assert!(
                (sol.objective - f).abs() <= obj_tol(f, OBJ_REL),
                "{what}: objective {} vs clarabel {f}",
                sol.objective
            );
        }
        s.settings.mode = Mode::AddOnly;
        let mut answers = vec![s.solve().clone()];
        for x0 in starts {
            answers.push(s.solve_warm(x0, &[]).unwrap().clone());
        }
        for sol in &answers {
            let what = format!("{name} / {} / add-only", kind.name());
            assert_eq!(sol.status, Status::Optimal, "{what}: {sol:?}");
            assert_feasible_not_better(qp, sol, f, FEAS_TOL, OBJ_REL, &what);
        }
    }
    f
}

fn qp(h: RowMatrix, g: Vec<f64>, a: RowMatrix, lb: Vec<f64>, ub: Vec<f64>) -> QpProblem {
    QpProblem::new(h, g)
        .unwrap()
        .with_constraints(a, lb, ub)
        .unwrap()
}

/// min 1/2||x - (2, 2)||^2 s.t. x1 + x2 <= 1, given as the same row, its
/// double, its negation (as a lower bound) and a copy with a looser bound:
/// x = (0.5, 0.5), objective 1/2 ||x - (2, 2)||^2 - 4 = 2.25 - 4 = -1.75.
#[test]
fn duplicated_rows() {
    let a = mat(&[
        &[1.0, 1.0],
        &[1.0, 1.0],
        &[2.0, 2.0],
        &[-1.0, -1.0],
        &[1.0, 1.0],
    ]);
    let inf = f64::INFINITY;
    let p = qp(
        identity(2),
        vec![-2.0, -2.0],
        a,
        vec![-inf, -inf, -inf, -1.0, -inf],
        vec![1.0, 1.0, 2.0, inf, 3.0],
    );
    let f = check_against_clarabel(&p, &[&[0.0, 0.0], &[-3.0, 1.0]], "duplicated");
    assert_abs_diff_eq!(f, 0.5 * 2.0 * 1.5 * 1.5 - 4.0, epsilon = 1e-6);
    for kind in BACKENDS {
        let sol = common::solve(&p, kind);
        assert_abs_diff_eq!(sol.x[0], 0.5, epsilon = 1e-10);
        assert_abs_diff_eq!(sol.x[1], 0.5, epsilon = 1e-10);
        // Exactly one of the duplicates holds the multiplier (they are
        // dependent; the factor takes one).
        assert_eq!(sol.active.len(), 1, "{}: {:?}", kind.name(), sol.active);
    }
}

/// Row 2 = row 0 + row 1, all three tight at the optimum, plus a random
/// problem with many dependent rows tight at x_feas.
#[test]
fn linearly_dependent_rows() {
    let inf = f64::INFINITY;
    // min 1/2||x - (1, 1, 1)||^2, x1 <= 0, x2 <= 0, x1 + x2 <= 0.
    let a = mat(&[&[1.0, 0.0, 0.0], &[0.0, 1.0, 0.0], &[1.0, 1.0, 0.0]]);
    let p = qp(identity(3), vec![-1.0; 3], a, vec![-inf; 3], vec![0.0; 3]);
    check_against_clarabel(&p, &[&[-1.0, -1.0, 0.0]], "dependent 3d");
    for kind in BACKENDS {
        let sol = common::solve(&p, kind);
        assert_abs_diff_eq!(sol.x[0], 0.0, epsilon = 1e-12);
        assert_abs_diff_eq!(sol.x[1], 0.0, epsilon = 1e-12);
        assert_abs_diff_eq!(sol.x[2], 1.0, epsilon = 1e-12);
    }
    for seed in 0..12u64 {
        let mut r = rng(500 + seed);
        let mut o = GenOptions::plain(6 + seed as usize, 3 * (6 + seed as usize));
        o.p_dep = 0.4;
        o.p_dup = 0.2;
        o.p_tight = 0.6;
        o.push = 1.0;
        let (p, x_feas) = random_feasible(&mut r, &o);
        check_against_clarabel(&p, &[&x_feas], &format!("random dependent {seed}"));
    }
}

/// Zero rows with bounds that admit 0 are ignored; with bounds that exclude
/// 0 the problem is infeasible (cold) or the start is refused (warm).
#[test]
fn zero_rows_feasible_and_infeasible() {
    let inf = f64::INFINITY;
    let a = mat(&[
        &[0.0, 0.0],
        &[1.0, 1.0],
        &[0.0, 0.0],
        &[0.0, 0.0],
        &[0.0, 0.0],
    ]);
    let p = qp(
        identity(2),
        vec![-2.0, -2.0],
        a.clone(),
        vec![-1.0, -inf, 0.0, 0.0, -inf],
        vec![1.0, 1.0, 0.0, inf, 0.0],
    );
    check_against_clarabel(&p, &[&[0.0, 0.0]], "zero rows feasible");
    for kind in BACKENDS {
        let mut s = QpSolver::new(&p, kind).unwrap();
        let sol = s.solve().clone();
        assert_abs_diff_eq!(sol.x[0], 0.5, epsilon = 1e-12);
        assert!(sol.active.iter().all(|c| c.row == 1), "{:?}", sol.active);
        // A zero row in the warm set is harmless.
        let sol = s
            .solve_warm(&[0.0, 0.0], &[(2, Side::Equal), (1, Side::Upper)])
            .unwrap()
            .clone();
        assert_abs_diff_eq!(sol.x[1], 0.5, epsilon = 1e-12);
    }
    for (lo, hi) in [(1.0, 2.0), (-2.0, -1.0), (1e-3, 1e-3)] {
        let p = qp(
            identity(2),
            vec![-2.0, -2.0],
            a.clone(),
            vec![lo, -inf, 0.0, 0.0, -inf],
            vec![hi, 1.0, 0.0, inf, 0.0],
        );
        assert!(clarabel_solve(&p).infeasible());
        for kind in BACKENDS {
            let mut s = QpSolver::new(&p, kind).unwrap();
            let sol = s.solve();
            assert_eq!(
                sol.status,
                Status::Infeasible,
                "[{lo}, {hi}] {}",
                kind.name()
            );
            assert!(sol.x.is_empty());
            // The hint violates the zero row: repaired, and the verdict is
            // that of the cold solve.
            let sol = s.solve_warm(&[0.0, 0.0], &[]).unwrap();
            assert_eq!(sol.status, Status::Infeasible, "zero row [{lo}, {hi}]");
            assert_eq!(sol.start, Start::Repaired);
        }
    }
    // An all-zero A.
    let p = qp(
        identity(3),
        vec![1.0, -1.0, 0.5],
        RowMatrix::zeros(4, 3),
        vec![-1.0, 0.0, -inf, 0.0],
        vec![1.0, 0.0, 0.0, inf],
    );
    for kind in BACKENDS {
        let sol = common::solve(&p, kind);
        assert_eq!(sol.status, Status::Optimal);
        for (a, b) in sol.x.iter().zip([-1.0, 1.0, -0.5]) {
            assert_abs_diff_eq!(*a, b, epsilon = 1e-15);
        }
        assert!(sol.active.is_empty());
    }
}

/// Equalities: n - 1 independent ones, their duplicates and combinations,
/// and a redundant equality whose right-hand side is off by rounding.
#[test]
fn equalities_duplicated_and_dependent() {
    let n = 6;
    let mut r = rng(600);
    let base = random_matrix(&mut r, n - 1, n);
    let x0: Vec<f64> = (0..n).map(|_| normal(&mut r)).collect();
    let mut rows: Vec<Vec<f64>> = (0..n - 1).map(|i| base.row(i).to_vec()).collect();
    rows.push(base.row(0).to_vec());
    rows.push(base.row(2).iter().map(|v| -2.0 * v).collect());
    rows.push(
        (0..n)
            .map(|j| 0.3 * base.row(1)[j] - 1.7 * base.row(3)[j])
            .collect(),
    );
    let m = rows.len();
    let a = RowMatrix::from_row_major(m, n, rows.concat()).unwrap();
    let mut b = mul(&a, &x0);
    // Off by rounding on the combination row.
    b[m - 1] *= 1.0 + 1e-14;
    let h = spd(&mut r, n, 100.0, 1.0);
    let g: Vec<f64> = (0..n).map(|_| normal(&mut r)).collect();
    let p = qp(h, g, a, b.clone(), b);
    let f = check_against_clarabel(&p, &[&x0], "equalities");
    assert!(f.is_finite());
    for kind in BACKENDS {
        let sol = common::solve(&p, kind);
        assert!(
            sol.active.iter().all(|c| c.side == Side::Equal),
            "{:?}",
            sol.active
        );
        // n - 1 independent equalities: exactly n - 1 in the working set.
        assert_eq!(sol.active.len(), n - 1, "{}: {:?}", kind.name(), sol.active);
    }
}

/// Equalities together with simple bounds that fix some variables.
#[test]
fn equalities_and_fixed_variables() {
    let inf = f64::INFINITY;
    let a = mat(&[&[1.0, 1.0, 1.0, 1.0], &[1.0, -1.0, 0.0, 0.0]]);
    let p = QpProblem::new(identity(4), vec![1.0, -2.0, 3.0, -4.0])
        .unwrap()
        .with_constraints(a, vec![2.0, 0.0], vec![2.0, 0.0])
        .unwrap()
        .with_bounds(
            Some(vec![0.5, -inf, 0.0, 0.0]),
            Some(vec![0.5, inf, 0.0, inf]),
        )
        .unwrap();
    // x1 = x2 = 0.5 fixed, x3 = 0: x4 = 2 - 1 = 1.
    check_against_clarabel(&p, &[&[0.5, 0.5, 0.0, 1.0]], "fixed");
    for kind in BACKENDS {
        let sol = common::solve(&p, kind);
        for (a, b) in sol.x.iter().zip([0.5, 0.5, 0.0, 1.0]) {
            assert_abs_diff_eq!(*a, b, epsilon = 1e-12);
        }
    }
}

/// A vertex `x_v` with `2n` rows through it, `g` chosen so that `x_v` is
/// the optimum with strictly positive multipliers on every row (and a
/// variant where half of them are weakly active, multiplier 0).
fn vertex_problem(n: usize, seed: u64, weak: bool) -> (QpProblem, Vec<f64>) {
    let mut r = rng(seed);
    let x_v: Vec<f64> = (0..n).map(|_| normal(&mut r)).collect();
    let a = random_matrix(&mut r, 2 * n, n);
    let s = mul(&a, &x_v);
    let h = spd(&mut r, n, 10.0, 1.0);
    // H x_v + g = sum_i w_i a_i with w_i > 0 (lower sides).
    let mut grad = vec![0.0; n];
    for i in 0..2 * n {
        let w = if weak && i % 2 == 1 {
            0.0
        } else {
            0.5 + normal(&mut r).abs()
        };
        for j in 0..n {
            grad[j] += w * a.row(i)[j];
        }
    }
    let hx = mul(&h, &x_v);
    let g: Vec<f64> = (0..n).map(|j| grad[j] - hx[j]).collect();
    let ub = vec![f64::INFINITY; 2 * n];
    (qp(h, g, a, s, ub), x_v)
}

#[test]
fn vertex_with_2n_tight_rows() {
    for (i, n) in [2usize, 3, 5, 8, 12].into_iter().enumerate() {
        for weak in [false, true] {
            let (p, x_v) = vertex_problem(n, 700 + i as u64, weak);
            // A strictly feasible start: x_v + t d with A d > 0 would need
            // solving; use the phase-1 answer's neighbour instead: cold only,
            // plus the vertex itself.
            check_against_clarabel(&p, &[&x_v], &format!("vertex n={n} weak={weak}"));
            for kind in BACKENDS {
                let sol = common::solve(&p, kind);
                for (a, b) in sol.x.iter().zip(&x_v) {
                    assert_abs_diff_eq!(*a, *b, epsilon = 1e-8);
                }
            }
        }
    }
}

/// Warm start at the optimum of a degenerate vertex, with the answer's
/// working set: the answer is immediate. Rows that are tight at the vertex
/// but not in the working set must not cost zero-length iterations.
#[test]
fn warm_start_at_degenerate_vertex_is_immediate() {
    let mut failures = Vec::new();
    for (i, n) in [3usize, 6, 10, 16].into_iter().enumerate() {
        let (p, _) = vertex_problem(n, 800 + i as u64, false);
        for kind in BACKENDS {
            let mut s = QpSolver::new(&p, kind).unwrap();
            let cold = s.solve().clone();
            assert_eq!(cold.status, Status::Optimal);
            let warm = cold.warm_start_set(1e-9);
            let again = s.solve_warm(&cold.x, &warm).unwrap().clone();
            assert_eq!(again.status, Status::Optimal);
            assert_kkt(&p, &again, KKT_TOL, "warm at vertex");
            let dx = again
                .x
                .iter()
                .zip(&cold.x)
                .fold(0.0f64, |a, (u, v)| a.max((u - v).abs()));
            if again.iterations > 2 {
                failures.push(format!(
                    "n={n} / {}: {} iterations (working set of {} rows, {} rows tight, \
                     the point moved by {dx:e})",
                    kind.name(),
                    again.iterations,
                    warm.len(),
                    2 * n
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "warm start at the optimum is not immediate:\n{}",
        failures.join("\n")
    );
}

fn ill_conditioned_problem(seed: u64) -> (QpProblem, Vec<f64>) {
    let mut r = rng(900 + seed);
    let n = 5 + 3 * seed as usize;
    let mut o = GenOptions::plain(n, 2 * n);
    o.cond = 1e8;
    o.bounds = seed % 2 == 0;
    o.p_eq = 0.1;
    o.p_dup = 0.1;
    o.push = 1.0;
    random_feasible(&mut r, &o)
}

/// H with condition number 1e8 (eigenvalues 1 .. 1e8), random rows and
/// bounds, against clarabel. Every seed is checked; the failures are listed
/// together.
#[test]
fn ill_conditioned_h() {
    let mut failures = Vec::new();
    for seed in 0..10u64 {
        let (p, x_feas) = ill_conditioned_problem(seed);
        let res = std::panic::catch_unwind(|| {
            check_against_clarabel(&p, &[&x_feas], &format!("cond 1e8, seed {seed}"));
            for kind in BACKENDS {
                let sol = common::solve(&p, kind);
                assert!(sol.x.iter().all(|v| v.is_finite()));
            }
        });
        if res.is_err() {
            failures.push(seed);
        }
    }
    assert!(
        failures.is_empty(),
        "failing seeds: {failures:?} (messages above)"
    );
}

/// Reproducer: phase 1 calls a feasible problem infeasible. `H` has
/// condition number 1e8 (objective about 1.3e6); a warm start from the
/// feasible point used to build the problem solves it (clarabel agrees),
/// but the cold solve returns `Status::Infeasible` after 1268 phase-1
/// iterations, with every backend (phase 1 is shared). Seed 5 of
/// `ill_conditioned_h` fails the same way after 65.
#[test]
fn phase1_must_not_call_a_feasible_ill_conditioned_problem_infeasible() {
    let (p, x_feas) = ill_conditioned_problem(4);
    assert!(common::max_violation(&p, &x_feas) <= 0.0);
    let reference = clarabel_solve(&p);
    assert!(reference.solved());
    for kind in BACKENDS {
        let mut s = QpSolver::new(&p, kind).unwrap();
        let warm = s.solve_warm(&x_feas, &[]).unwrap().clone();
        assert_eq!(warm.status, Status::Optimal);
        let cold = s.solve().clone();
        assert_ne!(
            cold.status,
            Status::Infeasible,
            "{}: feasible problem reported infeasible after {} phase-1 iterations \
             (clarabel objective {}, warm start objective {})",
            kind.name(),
            cold.phase1_iterations,
            reference.objective,
            warm.objective
        );
    }
}

/// Reproducer (fuzzer, `fuzz/artifacts/qp_bytes/crash-59d510d6…`): twelve
/// equalities in six variables that `x = (-5, ..., -5)` satisfies, three
/// copies of `sum x = -30`, four of `5 sum x = -150` and rows within 0.06
/// of them, with `H` near-singular (`6.0001` beside `6`). The dual phase 1
/// gives no start and the elastic one on Cholesky rounded `tau` up as its
/// penalty grew (1e9: 3.6e-7, then 0.125) and called the QP infeasible;
/// its verdict is now confirmed on Gram-Schmidt, which finds the start.
#[test]
fn phase1_near_parallel_duplicated_equalities_are_feasible() {
    let h = mat(&[
        &[
            34.80869375,
            -12.34375,
            2.83984375,
            -30.3125,
            -6.0625,
            -6.0625,
        ],
        &[
            -12.34375,
            102.18369375,
            31.3203125,
            -62.8125,
            -12.5625,
            -12.5625,
        ],
        &[
            2.83984375,
            31.3203125,
            67.04306875,
            -78.4375,
            -15.6875,
            -15.6875,
        ],
        &[-30.3125, -62.8125, -78.4375, 150.0001, 30.0, 30.0],
        &[-6.0625, -12.5625, -15.6875, 30.0, 6.0001, 6.0],
        &[-6.0625, -12.5625, -15.6875, 30.0, 6.0, 6.0001],
    ]);
    let ones = [-1.0; 6];
    let fives = [-5.0; 6];
    let a = mat(&[
        &ones,
        &ones,
        &ones,
        &[-1.0, -1.0, -1.0, -1.0, 0.0, 0.0625],
        &[-5.0, -4.9375, -5.0, -5.0, -5.0, -5.0],
        &[-5.0, -5.0, -5.0, 4.375, 4.3125, 4.3125],
        &[-1.25, 4.25, -2.6875, -5.0, -5.0, -5.0],
        &[-5.0, -5.0, -4.1875, -4.625, -5.0, -5.0],
        &fives,
        &fives,
        &fives,
        &fives,
    ]);
    let b = vec![
        30.0, 30.0, 30.0, 19.6875, 149.6875, 10.0, 73.4375, 144.0625, 150.0, 150.0, 150.0, 150.0,
    ];
    let p = QpProblem::new(h, vec![-1.0; 6])
        .unwrap()
        .with_constraints(a, b.clone(), b)
        .unwrap()
        .with_bounds(Some(vec![-10.0; 6]), Some(vec![0.0; 6]))
        .unwrap();
    let x_feas = [-5.0; 6];
    assert!(common::max_violation(&p, &x_feas) <= 0.0);
    for kind in BACKENDS {
        for (mode, max_iter) in [
            (Mode::Exact, None),
            (Mode::AddOnly, None),
            (Mode::Exact, Some(1)),
            (Mode::AddOnly, Some(1)),
        ] {
            let what = format!("{} / {mode:?} / max_iter {max_iter:?}", kind.name());
            let mut s = QpSolver::new(&p, kind).unwrap();
            s.settings.mode = mode;
            s.settings.max_iter = max_iter;
            let cold = s.solve().clone();
            assert_ne!(cold.status, Status::Infeasible, "{what}: {cold:?}");
            assert_ne!(cold.status, Status::NumericalFailure, "{what}: {cold:?}");
            // The iteration-limited answer keeps the start's accuracy
            // (phase 1's tolerance): 2e-8 on this scale.
            let feas = if max_iter.is_some() { 1e-7 } else { FEAS_TOL };
            assert!(
                common::max_violation(&p, &cold.x) <= feas,
                "{what}: violation {}",
                common::max_violation(&p, &cold.x)
            );
            if max_iter.is_some() {
                continue;
            }
            assert_eq!(cold.status, Status::Optimal, "{what}: {cold:?}");
            // The rows fix x (six independent directions among them).
            for xi in &cold.x {
                assert!((*xi + 5.0).abs() <= 1e-6, "{what}: x = {:?}", cold.x);
            }
            if mode == Mode::Exact {
                assert_kkt(&p, &cold, KKT_TOL, &what);
            }
        }
    }
}

/// `x1 + 1e-13 x2 <= -1` with `x1 >= 0`: feasible only at `x2 <= -1e13`
/// (the entry `1e-13` is wide, `qp_core::WIDE_ROW_RATIO`). With `x2` free
/// phase 1 finds no point and must not call the QP infeasible (reproducers
/// `fuzz/artifacts/qp_bytes/crash-6e86d5bc…` and others, feasible at
/// 5.7e9 and 1e19); with `x2` bounded in `[-1, 1]` it is infeasible.
#[test]
fn wide_entries_give_no_infeasibility_verdict() {
    let a = mat(&[&[1.0, 1e-13], &[1.0, 0.0]]);
    let lb = vec![f64::NEG_INFINITY, 0.0];
    let ub = vec![-1.0, f64::INFINITY];
    let free = qp(
        identity(2),
        vec![0.0, 0.0],
        a.clone(),
        lb.clone(),
        ub.clone(),
    );
    assert!(common::max_violation(&free, &[0.0, -2e13]) <= 0.0);
    let bounded = qp(identity(2), vec![0.0, 0.0], a, lb, ub)
        .with_bounds(Some(vec![-1.0, -1.0]), Some(vec![1.0, 1.0]))
        .unwrap();
    for kind in BACKENDS {
        let mut s = QpSolver::new(&free, kind).unwrap();
        let sol = s.solve().clone();
        assert_ne!(sol.status, Status::Infeasible, "{}: {sol:?}", kind.name());
        if sol.status != Status::NumericalFailure {
            assert!(common::max_violation(&free, &sol.x) <= FEAS_TOL);
        }
        let mut s = QpSolver::new(&bounded, kind).unwrap();
        assert_eq!(s.solve().status, Status::Infeasible, "{}", kind.name());
    }
}

/// Reproducer (fuzzer, `fuzz/artifacts/qp_bytes/crash-60f80ed9…`, and two
/// more like it): seven copies of `sum x = -30`, three more of it scaled
/// by `1.2e-6`, and two equalities `-5 (x1 + x2 + x3) + 1.2e-6 (x4 + x5 +
/// x6) = b` and `1.2e-6 (x1 + x2) - 1.23e-6 x3 - 5 (x4 + x5 + x6) = b'`:
/// the three distinct rows are independent only at 1e-6 relative, and
/// the answer needs all three. Gram-Schmidt's dependence test refused a
/// remainder below 1e-7 relative (and Cholesky's, on the squared
/// conditioning, can only), so one of them sat out and the optimum missed
/// it by 6e-8: a numerical failure on every backend. Gram-Schmidt now
/// refuses only below 1e-9, and the Cholesky backends reach the answer
/// through their Gram-Schmidt fallback.
#[test]
fn equalities_independent_at_1e6_relative() {
    let h = mat(&[
        &[
            62.734375,
            -6.78125,
            -51.875,
            29.16796875,
            22.18359375,
            17.1875,
        ],
        &[
            -6.78125,
            23.5234375,
            -31.2421875,
            -46.37890625,
            -51.70703125,
            -58.00390625,
        ],
        &[
            -51.875,
            -31.2421875,
            108.5078125,
            50.3125,
            65.796875,
            80.74609375,
        ],
        &[
            29.16796875,
            -46.37890625,
            50.3125,
            126.37890625,
            103.125,
            119.375,
        ],
        &[
            22.18359375,
            -51.70703125,
            65.796875,
            103.125,
            127.31640625,
            133.140625,
        ],
        &[
            17.1875,
            -58.00390625,
            80.74609375,
            119.375,
            133.140625,
            150.37890625,
        ],
    ]);
    let g = vec![-5.0, -5.0, -5.0, -5.0, -4.6875, -5.0];
    let a = mat(&[
        &[-5.0, -5.0, -5.0, -5.0, -5.0, -5.0],
        &[-5.0, -5.0, -5.0, -5.0, -5.0, -5.0],
        &[-5.0, -5.0, -5.0, 1.2e-6, 1.2e-6, 1.2e-6],
        &[1.2e-6, 1.2e-6, 1.2e-6, 1.2e-6, 1.2e-6, 1.2e-6],
        &[1.2e-6, 1.2e-6, 1.2e-6, 1.2e-6, 1.2e-6, 1.2e-6],
        &[1.2e-6, 1.2e-6, 1.2e-6, 1.2e-6, 1.2e-6, 1.2e-6],
        &[1.2e-6, 1.2e-6, -1.23e-6, -5.0, -5.0, -5.0],
        &[-5.0, -5.0, -5.0, -5.0, -5.0, -5.0],
        &[-5.0, -5.0, -5.0, -5.0, -5.0, -5.0],
        &[-5.0, -5.0, -5.0, -5.0, -5.0, -5.0],
        &[-5.0, -5.0, -5.0, -5.0, -5.0, -5.0],
        &[-5.0, -5.0, -5.0, -5.0, -5.0, -5.0],
    ]);
    let lb = vec![
        150.0,
        150.0,
        74.999982,
        -3.6e-5,
        -3.6e-5,
        -3.6e-5,
        74.99999414999999,
        150.0,
        150.0,
        150.0,
        150.0,
        150.0,
    ];
    // Equalities: lb = ub.
    let ub = lb.clone();
    let xl = vec![-10.0, -10.0, -10.0, -10.0, -10.0, -10.0];
    let xu = vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let p = qp(h, g, a, lb, ub).with_bounds(Some(xl), Some(xu)).unwrap();
    let x_feas = [-5.0; 6];
    assert!(common::max_violation(&p, &x_feas) <= 0.0);
    check_against_clarabel(&p, &[&x_feas], "equalities independent at 1e-6");
}

/// Reproducer (fuzzer, `fuzz/artifacts/qp_bytes/crash-7acaaf5e…`): `x3 = 0`
/// beside `-8 x3 + 1.2e-6 x4 - 1.27e-6 x5 = -9.2e-6`, two rows independent
/// only at 1.5e-7 relative. Phase 1's start missed the second by 1.4e-7
/// in x-space (the certificate asks 1e-8) and an iteration-limited cold
/// solve inherited it: a numerical failure on every backend at
/// `max_iter` 1..6. The start is now refined onto the rows it is at
/// (`QpSolver::polish_start`); from 2 iterations on the answer is
/// certified. (At 1 iteration it still fails: see
/// `fuzz/known-bugs/README.md`.)
#[test]
fn iteration_limited_cold_solve_on_rows_independent_at_1e7() {
    let h = mat(&[
        &[24.726562501, 7.0546875, -4.734375, 21.875, 24.19140625],
        &[7.0546875, 14.863281251, 14.83203125, 42.8125, 26.23828125],
        &[-4.734375, 14.83203125, 88.925781251, 47.8125, 19.15234375],
        &[21.875, 42.8125, 47.8125, 125.000000001, 75.3125],
        &[24.19140625, 26.23828125, 19.15234375, 75.3125, 57.683593751],
    ]);
    let g = vec![-4.9375, -5.0, 0.0, 0.0, -2.0625];
    let a = mat(&[
        &[0.0, 0.0, -4.375, 0.0, 0.0],
        &[0.0, 0.0, -8.0, 1.2e-6, -1.2700000000000001e-6],
        &[-5.0, 0.0, 0.0, -2.0625, 0.0],
    ]);
    let lb = vec![0.0, -9.20125e-6, -65.4609375];
    let ub = vec![0.0, -9.20125e-6, -65.4609375];
    let xl = vec![10.0, -5.0, -5.0, -9.625, -2.125];
    let xu = vec![20.0, 5.0, 5.0, 0.375, 7.875];
    let p = qp(h, g, a, lb, ub).with_bounds(Some(xl), Some(xu)).unwrap();
    let x_feas = [15.0, 0.0, 0.0, -4.625, 2.875];
    assert!(common::max_violation(&p, &x_feas) <= 0.0);
    for kind in BACKENDS {
        for max_iter in [2, 6] {
            let mut s = QpSolver::new(&p, kind).unwrap();
            s.settings.max_iter = Some(max_iter);
            let sol = s.solve().clone();
            let what = format!("{} / max_iter {max_iter}", kind.name());
            assert!(
                matches!(sol.status, Status::Optimal | Status::IterationLimit),
                "{what}: {sol:?}"
            );
            assert!(
                common::max_violation(&p, &sol.x) <= 1e-7,
                "{what}: violation {}",
                common::max_violation(&p, &sol.x)
            );
        }
    }
}

/// Five equalities that pin `x = -5` in five variables, two of them
/// independent only at 1.5e-7 relative (`x3 = -5` beside `-8 x3 + 1.2e-6
/// x4 - 1.24e-6 x5 = 40.0000002`), plus two duplicates of the sum row.
/// Phase 1 cannot certify its start on such rows (it misses the second by
/// about 1e-6), so an iteration-limited run from it has no feasible iterate
/// at the limit: the solver runs the loop once more without the limit and
/// answers, the limited run counted as phase-1 iterations.
#[test]
fn iteration_limited_solve_from_an_uncertified_start_answers() {
    let h = mat(&[
        &[15892.289062501, 655.375, 639.375, 7.875, -519.8125],
        &[
            655.375,
            102.640625001,
            39.375,
            5.625000000000001,
            -20.7265625,
        ],
        &[639.375, 39.375, 51.562500001, 2.65625, -20.9375],
        &[7.875, 5.625000000000001, 2.65625, 5.515625001, 0.0],
        &[-519.8125, -20.7265625, -20.9375, 0.0, 17.019531251],
    ]);
    let g = vec![0.0, 0.0, 0.0, 0.0, -2.0625];
    let a = mat(&[
        &[0.0, 0.0, -4.375, 0.0, 0.0],
        &[0.0, 0.0, -8.0, 1.2e-6, -1.24e-6],
        &[-0.0625, 1.0000000000000002, 0.0, 0.0, 0.0],
        &[0.0, 0.0, 0.0, 0.0, -4.625],
        &[-5.0; 5],
        &[-5.0; 5],
        &[-5.0; 5],
    ]);
    let b = vec![
        21.875,
        40.0000002,
        -4.687500000000001,
        23.125,
        125.0,
        125.0,
        125.0,
    ];
    let p = qp(h, g, a, b.clone(), b)
        .with_bounds(Some(vec![-10.0; 5]), Some(vec![0.0; 5]))
        .unwrap();
    assert!(common::max_violation(&p, &[-5.0; 5]) <= 1e-12);
    for kind in BACKENDS {
        for max_iter in [1, 6] {
            let mut s = QpSolver::new(&p, kind).unwrap();
            s.settings.max_iter = Some(max_iter);
            let sol = s.solve().clone();
            let what = format!("{} / max_iter {max_iter}", kind.name());
            assert_eq!(sol.status, Status::Optimal, "{what}: {sol:?}");
            assert!(sol.iterations <= max_iter, "{what}");
            for (xi, e) in sol.x.iter().zip([-5.0; 5]) {
                assert!((xi - e).abs() <= 1e-6, "{what}: x = {:?}", sol.x);
            }
            assert!(
                common::max_violation(&p, &sol.x) <= 1e-7,
                "{what}: violation {}",
                common::max_violation(&p, &sol.x)
            );
        }
    }
}

/// Rows, lower and upper bounds, the row expected in the working set and
/// its multiplier.
type Variant = (&'static [&'static [f64]], Vec<f64>, Vec<f64>, usize, f64);

/// Warm start from a point that is not on the warm rows, where a row
/// parallel to a warm row blocks on the way: `x1 <= 1` (row 0, warm) and
/// `x1 <= 0.5` (row 1), `H = I`, `g = (-3, 0)`, start (0, 0). Answer
/// x = (0.5, 0), row 1 upper with multiplier -2.5.
#[test]
fn warm_start_off_warm_rows_parallel_row_blocks() {
    let inf = f64::INFINITY;
    let variants: [Variant; 3] = [
        // parallel, same direction
        (
            &[&[1.0, 0.0], &[1.0, 0.0]],
            vec![-inf, -inf],
            vec![1.0, 0.5],
            1,
            -2.5,
        ),
        // parallel, scaled by 2: 2 x1 <= 1
        (
            &[&[1.0, 0.0], &[2.0, 0.0]],
            vec![-inf, -inf],
            vec![1.0, 1.0],
            1,
            -1.25,
        ),
        // negated: -x1 >= -0.5
        (
            &[&[1.0, 0.0], &[-1.0, 0.0]],
            vec![-inf, -0.5],
            vec![1.0, inf],
            1,
            2.5,
        ),
    ];
    for (k, (rows, lb, ub, row, mult)) in variants.into_iter().enumerate() {
        let p = qp(identity(2), vec![-3.0, 0.0], mat(rows), lb, ub);
        check_against_clarabel(&p, &[&[0.0, 0.0]], &format!("parallel {k}"));
        for kind in BACKENDS {
            for mode in [Mode::Exact, Mode::AddOnly] {
                let mut s = QpSolver::new(&p, kind).unwrap();
                s.settings.mode = mode;
                let sol = s
                    .solve_warm(&[0.0, 0.0], &[(0, Side::Upper)])
                    .unwrap()
                    .clone();
                let what = format!("parallel {k} / {} / {mode:?}", kind.name());
                assert_eq!(sol.status, Status::Optimal, "{what}: {sol:?}");
                assert_abs_diff_eq!(sol.x[0], 0.5, epsilon = 1e-12);
                assert_abs_diff_eq!(sol.x[1], 0.0, epsilon = 1e-12);
                assert_eq!(sol.active.len(), 1, "{what}: {:?}", sol.active);
                assert_eq!(sol.active[0].row, row, "{what}");
                assert_abs_diff_eq!(sol.active[0].multiplier, mult, epsilon = 1e-12);
            }
        }
    }
}

/// Warm set {x1 = 1, x2 = 1} from (0, 0, 0) in 3-d, with the row
/// `x1 + x2 <= 1` (a combination of the two warm rows) blocking first.
#[test]
fn warm_start_off_warm_rows_combination_blocks() {
    let inf = f64::INFINITY;
    let a = mat(&[&[1.0, 0.0, 0.0], &[0.0, 1.0, 0.0], &[1.0, 1.0, 0.0]]);
    // min 1/2||x - (2, 1, 1)||^2, x1 <= 1, x2 <= 1, x1 + x2 <= 1.
    // Answer: on x1 + x2 = 1 closest to (2, 1): x = (1, 0, 1), and x1 <= 1
    // is tight too (degenerate): H x + g = (-1, -1, 0) = -1 (1, 1, 0).
    let p = qp(
        identity(3),
        vec![-2.0, -1.0, -1.0],
        a,
        vec![-inf; 3],
        vec![1.0, 1.0, 1.0],
    );
    check_against_clarabel(&p, &[&[0.0, 0.0, 0.0]], "combination");
    for kind in BACKENDS {
        for mode in [Mode::Exact, Mode::AddOnly] {
            let mut s = QpSolver::new(&p, kind).unwrap();
            s.settings.mode = mode;
            let sol = s
                .solve_warm(&[0.0, 0.0, 0.0], &[(0, Side::Upper), (1, Side::Upper)])
                .unwrap()
                .clone();
            let what = format!("combination / {} / {mode:?}", kind.name());
            assert_eq!(sol.status, Status::Optimal, "{what}: {sol:?}");
            assert!(
                common::max_violation(&p, &sol.x) <= 1e-12,
                "{what}: {sol:?}"
            );
            assert!(sol.x.iter().all(|v| v.is_finite()));
            if mode == Mode::Exact {
                assert_kkt(&p, &sol, 1e-10, &what);
                for (a, b) in sol.x.iter().zip([1.0, 0.0, 1.0]) {
                    assert_abs_diff_eq!(*a, b, epsilon = 1e-10);
                }
            } else {
                assert!(sol.objective >= p.objective(&[1.0, 0.0, 1.0]) - 1e-12);
            }
        }
    }
}

/// Random degenerate problems, warm-started from `x_feas` with every row
/// tight at `x_feas` in the warm set (rows dependent on each other among
/// them) and from random points: optimal, KKT, clarabel's objective.
#[test]
fn random_degenerate_warm_starts() {
    let mut failures = Vec::new();
    for seed in 0..30u64 {
        let mut r = rng(1000 + seed);
        let n = 3 + seed as usize % 10;
        let o = GenOptions {
            n,
            m: 3 * n,
            p_eq: 0.1,
            p_dup: 0.25,
            p_dep: 0.25,
            p_zero: 0.05,
            p_tight: 0.7,
            bounds: seed % 2 == 1,
            cond: 1e3,
            push: 1.0,
        };
        let (p, x_feas) = random_feasible(&mut r, &o);
        let f = check_against_clarabel(&p, &[&x_feas], &format!("degenerate {seed}"));
        // Warm set: every row tight at x_feas, in the output numbering.
        let rows = common::rows_of(&p);
        let mut warm = Vec::new();
        for (i, row) in rows.iter().enumerate() {
            let v = common::dot(&row.c, &x_feas);
            if row.lb == row.ub {
                warm.push((i, Side::Equal));
            } else if row.lb == v {
                warm.push((i, Side::Lower));
            } else if row.ub == v {
                warm.push((i, Side::Upper));
            }
        }
        // And the same set with all sides flipped where possible (rows then
        // are not at the bounds of their sides).
        let flipped: Vec<(usize, Side)> = warm
            .iter()
            .filter_map(|&(i, s)| match s {
                Side::Lower if rows[i].ub.is_finite() => Some((i, Side::Upper)),
                Side::Upper if rows[i].lb.is_finite() => Some((i, Side::Lower)),
                Side::Equal => Some((i, Side::Equal)),
                _ => None,
            })
            .collect();
        for kind in BACKENDS {
            let mut s = QpSolver::new(&p, kind).unwrap();
            for (set, how) in [(&warm, "tight"), (&flipped, "flipped")] {
                let sol = s.solve_warm(&x_feas, set).unwrap().clone();
                let what = format!("degenerate {seed} / {} / warm {how}", kind.name());
                let k = common::kkt(&p, &sol);
                if sol.status != Status::Optimal
                    || !k.sides_ok
                    || k.max() > KKT_TOL
                    || (sol.objective - f).abs() > obj_tol(f, OBJ_REL)
                {
                    failures.push(format!(
                        "{what}: {:?}, objective {} vs clarabel {f}, {k:?}",
                        sol.status, sol.objective
                    ));
                }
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

/// No cycling: a highly degenerate problem (every row duplicated three
/// times, all tight at the start, many at the optimum) ends optimal well
/// inside the default iteration guard, with every backend.
#[test]
fn no_cycling_on_heavily_degenerate_problem() {
    for seed in 0..6u64 {
        let n = 8;
        let (base, x_v) = vertex_problem(n, 1100 + seed, true);
        let a = base.a();
        let mut rows = Vec::new();
        let mut lb = Vec::new();
        for i in 0..a.rows() {
            for s in [1.0, 2.0, 0.5] {
                rows.push(a.row(i).iter().map(|v| s * v).collect::<Vec<_>>());
                lb.push(s * base.lb()[i]);
            }
        }
        let m = rows.len();
        let a = RowMatrix::from_row_major(m, n, rows.concat()).unwrap();
        let p = qp(
            base.h().clone(),
            base.g().to_vec(),
            a,
            lb,
            vec![f64::INFINITY; m],
        );
        check_against_clarabel(&p, &[&x_v], &format!("cycling {seed}"));
        for kind in BACKENDS {
            let mut s = QpSolver::new(&p, kind).unwrap();
            let sol = s.solve().clone();
            assert_eq!(sol.status, Status::Optimal);
            // Guard: 10 (m + n) + 100; a sane solve needs far fewer.
            assert!(
                sol.iterations < 10 * (m + n) + 100,
                "{}: {} iterations",
                kind.name(),
                sol.iterations
            );
            let again = s.solve_warm(&x_v, &[]).unwrap();
            assert_eq!(again.status, Status::Optimal);
        }
    }
}

/// Settings with an explicit small iteration limit on a degenerate problem
/// still give a feasible point, never NaN.
#[test]
fn iteration_limit_on_degenerate_problem_is_feasible() {
    let (p, x_v) = vertex_problem(6, 1200, true);
    let f = clarabel_solve(&p).objective;
    for kind in BACKENDS {
        for max_iter in 0..8 {
            let mut s = QpSolver::new(&p, kind).unwrap();
            s.settings = Settings {
                max_iter: Some(max_iter),
                ..Settings::default()
            };
            let sol = s.solve().clone();
            assert_feasible_not_better(&p, &sol, f, FEAS_TOL, OBJ_REL, "limited cold");
            let sol = s.solve_warm(&x_v, &[]).unwrap().clone();
            assert_feasible_not_better(&p, &sol, f, FEAS_TOL, OBJ_REL, "limited warm");
        }
    }
}
