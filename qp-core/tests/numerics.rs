//! The limits of double precision: an `H` too ill-conditioned for the change
//! of variable is solved by proximal-point iterations, a start is judged in
//! x-space (rows of subnormal entries included), and an answer that fails
//! the end-of-solve certificate is reported as a numerical failure, not as
//! an answer.

mod common;

use common::BACKENDS;
use qp_core::{QpProblem, QpSolver, RowMatrix, Start, Status, MAX_CONDITION_ESTIMATE};

fn mat(r: usize, c: usize, v: &[f64]) -> RowMatrix {
    RowMatrix::from_row_major(r, c, v.to_vec()).unwrap()
}

fn diag_qp(d: &[f64]) -> QpProblem {
    let n = d.len();
    let mut h = vec![0.0; n * n];
    for (i, &di) in d.iter().enumerate() {
        h[i * n + i] = di;
    }
    QpProblem::new(mat(n, n, &h), vec![1.0; n]).unwrap()
}

#[test]
fn ill_conditioned_h_is_solved_by_proximal_iterations() {
    // Squared pivot ratio 1e11, above the limit: x = (-1, -1e11), to the
    // KKT residual |1e-11 x2 + 1| of the tolerance.
    let qp = diag_qp(&[1.0, 1e-11]);
    for kind in BACKENDS {
        let mut s = QpSolver::new(&qp, kind).unwrap();
        let sol = s.solve();
        assert_eq!(sol.status, Status::Optimal, "{kind:?}: {sol:?}");
        assert!((sol.x[0] + 1.0).abs() < 1e-12, "{kind:?}: {:?}", sol.x);
        assert!(
            (sol.x[1] * 1e-11 + 1.0).abs() < 1e-9,
            "{kind:?}: {:?}",
            sol.x
        );
    }
    // 1e8 (what the issue asks for) and just below the limit solve.
    for d in [1e-8, 2.0 / MAX_CONDITION_ESTIMATE] {
        let qp = diag_qp(&[1.0, d]);
        for kind in BACKENDS {
            let mut s = QpSolver::new(&qp, kind).unwrap();
            let sol = s.solve();
            assert_eq!(sol.status, Status::Optimal, "{kind:?} d = {d:e}");
            assert!((sol.x[0] + 1.0).abs() < 1e-12);
            assert!((sol.x[1] * d + 1.0).abs() < 1e-9, "{kind:?}: {:?}", sol.x);
        }
    }
}

/// `min 1/2 x^2  s.t.  0.01 <= 1e-310 x <= 0.02`: the row is subnormal,
/// so the LDP (whose rows are normalised by `L^-1 a`) never sees it, but
/// `x0 = 1.5e308` satisfies it (`a x0 = 0.015`).
fn subnormal_row_qp() -> QpProblem {
    QpProblem::new(mat(1, 1, &[1.0]), vec![0.0])
        .unwrap()
        .with_constraints(mat(1, 1, &[1e-310]), vec![0.01], vec![0.02])
        .unwrap()
}

#[test]
fn a_feasible_start_on_a_subnormal_row_is_accepted() {
    let qp = subnormal_row_qp();
    for kind in BACKENDS {
        let mut s = QpSolver::new(&qp, kind).unwrap();
        // Feasible: accepted. The minimiser on the rows the LDP carries
        // is x = 0, which violates the subnormal row: the certificate
        // reports it instead of returning it.
        let sol = s.solve_warm(&[1.5e308], &[]).unwrap();
        assert_eq!(sol.status, Status::NumericalFailure, "{kind:?}: {sol:?}");
        assert!(sol.x.is_empty() && sol.objective.is_nan() && sol.active.is_empty());
        // Infeasible (a x0 = 0.005 < 0.01): repaired, which is the cold
        // solve, and that meets the same certificate.
        let sol = s.solve_warm(&[5e307], &[]).unwrap();
        assert_eq!(sol.start, Start::Repaired, "{kind:?}");
        assert_eq!(sol.status, Status::NumericalFailure, "{kind:?}: {sol:?}");
    }
}

#[test]
fn the_solvers_own_answer_is_a_feasible_start() {
    // Rows whose values are huge next to the bounds' scale: the start
    // check and the certificate use the same x-space scale, so an answer
    // that passed the certificate is accepted back.
    let qp = QpProblem::new(mat(2, 2, &[2.0, 0.5, 0.5, 1.0]), vec![-3.0, 1e6])
        .unwrap()
        .with_constraints(
            mat(2, 2, &[1e150, 1e150, 1.0, -1.0]),
            vec![-1e150, 0.5],
            vec![1e150, f64::INFINITY],
        )
        .unwrap();
    for kind in BACKENDS {
        let mut s = QpSolver::new(&qp, kind).unwrap();
        let sol = s.solve().clone();
        assert_eq!(sol.status, Status::Optimal, "{kind:?}: {sol:?}");
        let warm = sol.warm_start_set(1e-9);
        let again = s.solve_warm(&sol.x, &warm).unwrap();
        assert_eq!(again.status, Status::Optimal, "{kind:?}");
        for (a, b) in again.x.iter().zip(&sol.x) {
            assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{kind:?}");
        }
    }
}
