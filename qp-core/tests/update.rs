//! The same-shape update `QpSolver::update_matrices`: a solver updated to a
//! new `H` and/or `A` answers as a solver built afresh on the new problem
//! (an independent setup), keeps `g` and the bounds, refuses bad data with
//! the solver left as it was, and rebuilds itself when the rows that the
//! LDP carries change.

mod common;

use common::{mat, rng, spd};
use qp_core::{BackendKind, QpError, QpProblem, QpSolver, RowMatrix, Status};
use rand::Rng;

const BACKENDS: [BackendKind; 3] = [
    BackendKind::Cholesky,
    BackendKind::GramSchmidt,
    BackendKind::Gram,
];

/// A QP with equalities, two-sided rows and simple bounds, all satisfied at
/// `x = 0` whatever `A` is (so any update of `A` keeps it feasible); `seed`
/// picks `H`, `A` and the bounds.
fn problem(seed: u64, n: usize, m: usize, g: &[f64]) -> QpProblem {
    let mut r = rng(seed);
    let h = spd(&mut r, n, 1e3, 1.0);
    let a = RowMatrix::from_row_major(m, n, (0..m * n).map(|_| r.gen_range(-1.0..1.0)).collect())
        .unwrap();
    let (mut lb, mut ub) = (vec![0.0; m], vec![0.0; m]);
    for i in 2..m {
        lb[i] = -r.gen_range(0.0..0.2);
        ub[i] = r.gen_range(0.0..0.2);
    }
    QpProblem::new(h, g.to_vec())
        .unwrap()
        .with_constraints(a, lb, ub)
        .unwrap()
        .with_bounds(Some(vec![-1.0; n]), Some(vec![1.0; n]))
        .unwrap()
}

/// `b` with the matrices of `with` (same shapes): what an update of `b`'s
/// solver to `with`'s `H` and `A` must solve.
fn with_matrices(b: &QpProblem, h: &RowMatrix, a: &RowMatrix) -> QpProblem {
    QpProblem::new(h.clone(), b.g().to_vec())
        .unwrap()
        .with_constraints(a.clone(), b.lb().to_vec(), b.ub().to_vec())
        .unwrap()
        .with_bounds(b.x_lb().map(|x| x.to_vec()), b.x_ub().map(|x| x.to_vec()))
        .unwrap()
}

fn assert_same(got: &qp_core::Solution, want: &qp_core::Solution, what: &str) {
    assert_eq!(got.status, want.status, "{what}");
    let scale = 1.0 + want.objective.abs();
    assert!(
        (got.objective - want.objective).abs() <= 1e-9 * scale,
        "{what}: objective {} vs {}",
        got.objective,
        want.objective
    );
    for (a, b) in got.x.iter().zip(&want.x) {
        assert!(
            (a - b).abs() <= 1e-7,
            "{what}: x {:?} vs {:?}",
            got.x,
            want.x
        );
    }
}

#[test]
fn updated_solver_answers_as_a_fresh_one() {
    let (n, m) = (12, 18);
    let mut r = rng(5);
    let g: Vec<f64> = (0..n).map(|_| r.gen_range(-3.0..3.0)).collect();
    let base = problem(1, n, m, &g);
    for kind in BACKENDS {
        let mut solver = QpSolver::new(&base, kind).unwrap();
        assert_eq!(solver.solve().status, Status::Optimal);
        for seed in 2..8u64 {
            let next = problem(seed, n, m, &g);
            // H and A together, H alone, A alone.
            let cases = [
                (Some(next.h()), Some(next.a())),
                (Some(base.h()), None),
                (None, Some(base.a())),
            ];
            let mut current = (base.h().clone(), base.a().clone());
            if seed > 2 {
                current = (problem(seed - 1, n, m, &g).h().clone(), base.a().clone());
            }
            for (k, (h, a)) in cases.into_iter().enumerate() {
                let before = solver.solution().clone();
                solver.update_matrices(h, a).unwrap();
                if let Some(h) = h {
                    current.0 = h.clone();
                }
                if let Some(a) = a {
                    current.1 = a.clone();
                }
                let want_qp = with_matrices(&base, &current.0, &current.1);
                let want = QpSolver::new(&want_qp, kind).unwrap().solve().clone();
                let what = format!("{} seed {seed} case {k}", kind.name());
                assert_same(solver.solve(), &want, &format!("{what} cold"));
                let warm: Vec<_> = before.active.iter().map(|c| (c.row, c.side)).collect();
                let sol = solver.solve_warm(&before.x, &warm).unwrap().clone();
                assert_same(&sol, &want, &format!("{what} warm"));
            }
        }
    }
}

#[test]
fn one_shot_solver_updates_as_a_fresh_one() {
    // `QpSolver::for_one_shot` keeps no update scratch: its first update
    // makes it, and H alone, A alone, both then answer as fresh solvers.
    let (n, m) = (12, 18);
    let mut r = rng(6);
    let g: Vec<f64> = (0..n).map(|_| r.gen_range(-3.0..3.0)).collect();
    let base = problem(1, n, m, &g);
    let next = problem(2, n, m, &g);
    let mut solver = QpSolver::for_one_shot(&base).unwrap();
    assert_eq!(solver.solve().status, Status::Optimal);
    let steps = [
        (Some(next.h()), None, (next.h(), base.a())),
        (None, Some(next.a()), (next.h(), next.a())),
        (Some(base.h()), Some(base.a()), (base.h(), base.a())),
    ];
    for (k, (h, a, (want_h, want_a))) in steps.into_iter().enumerate() {
        solver.update_matrices(h, a).unwrap();
        let want_qp = with_matrices(&base, want_h, want_a);
        let want = QpSolver::new(&want_qp, BACKENDS[0])
            .unwrap()
            .solve()
            .clone();
        assert_same(solver.solve(), &want, &format!("one-shot update {k}"));
    }
}

#[test]
fn bad_updates_are_refused_and_leave_the_solver_as_it_was() {
    let (n, m) = (4, 3);
    let g = vec![1.0, -1.0, 0.5, 0.0];
    let base = problem(11, n, m, &g);
    for kind in BACKENDS {
        let mut solver = QpSolver::new(&base, kind).unwrap();
        let want = solver.solve().clone();
        let nan = {
            let mut h = base.h().clone();
            let mut d = h.as_slice().to_vec();
            d[5] = f64::NAN;
            h = RowMatrix::from_row_major(n, n, d).unwrap();
            h
        };
        let asym = mat(&[
            &[2.0, 1.0, 0.0, 0.0],
            &[0.0, 2.0, 0.0, 0.0],
            &[0.0, 0.0, 2.0, 0.0],
            &[0.0, 0.0, 0.0, 2.0],
        ]);
        let indefinite = mat(&[
            &[1.0, 0.0, 0.0, 0.0],
            &[0.0, -1.0, 0.0, 0.0],
            &[0.0, 0.0, 1.0, 0.0],
            &[0.0, 0.0, 0.0, 1.0],
        ]);
        let a_nan = {
            let mut d = base.a().as_slice().to_vec();
            d[2] = f64::INFINITY;
            RowMatrix::from_row_major(m, n, d).unwrap()
        };
        let h_small = RowMatrix::zeros(3, 3);
        let a_wide = RowMatrix::zeros(m, n + 1);
        let a_tall = RowMatrix::zeros(m + 1, n);
        let cases: [(Option<&RowMatrix>, Option<&RowMatrix>, &str); 7] = [
            (Some(&nan), None, "H: non-finite number at [1][1]"),
            (Some(&asym), None, "H: not symmetric, H[1][0] != H[0][1]"),
            (Some(&indefinite), None, "H: not positive semidefinite"),
            (None, Some(&a_nan), "A: non-finite number at [0][2]"),
            (
                Some(&h_small),
                None,
                "H rows: wrong dimension, expected 4, got 3",
            ),
            (
                None,
                Some(&a_wide),
                "A columns: wrong dimension, expected 4, got 5",
            ),
            (
                None,
                Some(&a_tall),
                "A rows: wrong dimension, expected 3, got 4",
            ),
        ];
        for (h, a, msg) in cases {
            let e = solver.update_matrices(h, a).unwrap_err();
            assert!(
                e.to_string().starts_with(msg),
                "{}: {e} (want {msg})",
                kind.name()
            );
            assert_same(
                solver.solve(),
                &want,
                &format!("{} after {msg}", kind.name()),
            );
        }
        assert!(matches!(
            solver.update_matrices(Some(&indefinite), Some(base.a())),
            Err(QpError::NotPositiveDefinite { .. })
        ));
        assert_same(solver.solve(), &want, "after an indefinite H with an A");
    }
}

/// A row of `A` that becomes zero leaves the LDP: the solver rebuilds itself
/// (the one allocating path) and still answers as a fresh one; a row that
/// comes back rebuilds again.
#[test]
fn rows_entering_or_leaving_the_ldp_rebuild() {
    let (n, m) = (5, 4);
    let g = vec![1.0, 2.0, -1.0, 0.5, 0.0];
    let base = problem(21, n, m, &g);
    let mut zeroed = base.a().as_slice().to_vec();
    zeroed[2 * n..3 * n].iter_mut().for_each(|x| *x = 0.0);
    let zeroed = RowMatrix::from_row_major(m, n, zeroed).unwrap();
    // Row 2's bounds then compare 0 with them: keep it feasible.
    let relaxed = QpProblem::new(base.h().clone(), g.clone())
        .unwrap()
        .with_constraints(
            base.a().clone(),
            base.lb()
                .iter()
                .enumerate()
                .map(|(i, &b)| if i == 2 { -1.0 } else { b })
                .collect(),
            base.ub()
                .iter()
                .enumerate()
                .map(|(i, &b)| if i == 2 { 1.0 } else { b })
                .collect(),
        )
        .unwrap()
        .with_bounds(
            base.x_lb().map(|x| x.to_vec()),
            base.x_ub().map(|x| x.to_vec()),
        )
        .unwrap();
    for kind in BACKENDS {
        let mut solver = QpSolver::new(&relaxed, kind).unwrap();
        solver.settings.max_iter = Some(50);
        solver.update_matrices(None, Some(&zeroed)).unwrap();
        assert_eq!(solver.settings.max_iter, Some(50), "settings kept");
        let want = QpSolver::new(&with_matrices(&relaxed, base.h(), &zeroed), kind)
            .unwrap()
            .solve()
            .clone();
        assert_same(solver.solve(), &want, &format!("{} zero row", kind.name()));
        solver.update_matrices(None, Some(base.a())).unwrap();
        let want = QpSolver::new(&relaxed, kind).unwrap().solve().clone();
        assert_same(solver.solve(), &want, &format!("{} row back", kind.name()));
    }
}

/// An update to a semidefinite `H` goes the proximal way, as a fresh
/// solver does; back to a definite one, the plain way.
#[test]
fn semidefinite_update_goes_the_proximal_way() {
    let (n, m) = (6, 4);
    let g = vec![1.0, -2.0, 0.5, 0.0, 1.0, -1.0];
    let base = problem(31, n, m, &g);
    // Rank 3: H = B B' with B of 3 columns.
    let mut r = rng(32);
    let b: Vec<f64> = (0..n * 3).map(|_| r.gen_range(-1.0..1.0)).collect();
    let mut hd = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            hd[i * n + j] = (0..3).map(|k| b[i * 3 + k] * b[j * 3 + k]).sum();
        }
    }
    let h_psd = RowMatrix::from_row_major(n, n, hd).unwrap();
    for kind in BACKENDS {
        let mut solver = QpSolver::new(&base, kind).unwrap();
        solver.update_matrices(Some(&h_psd), None).unwrap();
        let want = QpSolver::new(&with_matrices(&base, &h_psd, base.a()), kind)
            .unwrap()
            .solve()
            .clone();
        assert_eq!(want.status, Status::Optimal);
        assert_same(
            solver.solve(),
            &want,
            &format!("{} semidefinite", kind.name()),
        );
        solver.update_matrices(Some(base.h()), None).unwrap();
        let want = QpSolver::new(&base, kind).unwrap().solve().clone();
        assert_same(
            solver.solve(),
            &want,
            &format!("{} definite again", kind.name()),
        );
    }
}

/// From 64 variables on the change of variable substitutes all rows at
/// once (faer's blocked triangular solve), in `new` and in the update: the
/// updated solver still answers as a fresh one, and a row that becomes zero
/// still rebuilds.
#[test]
fn blocked_change_of_variable_updates_as_a_fresh_one() {
    let (n, m) = (70, 90);
    let mut r = rng(41);
    let g: Vec<f64> = (0..n).map(|_| r.gen_range(-3.0..3.0)).collect();
    let base = problem(42, n, m, &g);
    let next = problem(43, n, m, &g);
    let mut zeroed = next.a().as_slice().to_vec();
    zeroed[5 * n..6 * n].iter_mut().for_each(|x| *x = 0.0);
    let zeroed = RowMatrix::from_row_major(m, n, zeroed).unwrap();
    for kind in BACKENDS {
        let mut solver = QpSolver::new(&base, kind).unwrap();
        assert_eq!(solver.solve().status, Status::Optimal);
        solver
            .update_matrices(Some(next.h()), Some(next.a()))
            .unwrap();
        let updated = with_matrices(&base, next.h(), next.a());
        let want = QpSolver::new(&updated, kind).unwrap().solve().clone();
        assert_eq!(want.status, Status::Optimal);
        assert_same(
            solver.solve(),
            &want,
            &format!("{} blocked update", kind.name()),
        );
        // Row 5 of A zero: its bounds (around 0) still hold at 0.
        solver.update_matrices(None, Some(&zeroed)).unwrap();
        let want = QpSolver::new(&with_matrices(&base, next.h(), &zeroed), kind)
            .unwrap()
            .solve()
            .clone();
        assert_same(
            solver.solve(),
            &want,
            &format!("{} blocked rebuild", kind.name()),
        );
    }
}
