//! Quick end-to-end checks of the dense front end: KKT on seeded random
//! problems for every backend, cold (phase 1) and warm.

mod common;

use common::BACKENDS;
use qp_core::{Mode, QpProblem, QpSolver, RowMatrix, Side, Status};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_qp(rng: &mut ChaCha8Rng, n: usize, m: usize) -> QpProblem {
    let b: Vec<f64> = (0..n * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            let mut s = 0.0;
            for k in 0..n {
                s += b[i * n + k] * b[j * n + k];
            }
            h[i * n + j] = s + if i == j { 0.1 } else { 0.0 };
        }
    }
    let g: Vec<f64> = (0..n).map(|_| rng.gen_range(-5.0..5.0)).collect();
    let a: Vec<f64> = (0..m * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let xf: Vec<f64> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let mut lb = vec![0.0; m];
    let mut ub = vec![0.0; m];
    for i in 0..m {
        let ax: f64 = (0..n).map(|j| a[i * n + j] * xf[j]).sum();
        match rng.gen_range(0..4) {
            0 => {
                lb[i] = ax;
                ub[i] = ax;
            }
            1 => {
                lb[i] = ax - rng.gen_range(0.0..1.0);
                ub[i] = f64::INFINITY;
            }
            2 => {
                lb[i] = f64::NEG_INFINITY;
                ub[i] = ax + rng.gen_range(0.0..1.0);
            }
            _ => {
                lb[i] = ax - rng.gen_range(0.0..1.0);
                ub[i] = ax + rng.gen_range(0.0..1.0);
            }
        }
    }
    QpProblem::new(RowMatrix::from_row_major(n, n, h).unwrap(), g)
        .unwrap()
        .with_constraints(RowMatrix::from_row_major(m, n, a).unwrap(), lb, ub)
        .unwrap()
}

fn kkt_residuals(
    qp: &QpProblem,
    x: &[f64],
    active: &[qp_core::ActiveConstraint],
) -> (f64, f64, f64) {
    let n = qp.n();
    let mut r: Vec<f64> = (0..n)
        .map(|i| (0..n).map(|j| qp.h().row(i)[j] * x[j]).sum::<f64>() + qp.g()[i])
        .collect();
    let mut sign = 0.0f64;
    for a in active {
        let row = qp.a().row(a.row);
        for j in 0..n {
            r[j] -= a.multiplier * row[j];
        }
        let wrong = match a.side {
            Side::Lower => -a.multiplier,
            Side::Upper => a.multiplier,
            Side::Equal => 0.0,
        };
        sign = sign.max(wrong);
    }
    let stat = r.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let mut feas = 0.0f64;
    for i in 0..qp.m() {
        let ax: f64 = (0..n).map(|j| qp.a().row(i)[j] * x[j]).sum();
        feas = feas.max(qp.lb()[i] - ax).max(ax - qp.ub()[i]);
    }
    (stat, feas, sign)
}

#[test]
fn random_kkt_all_backends() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for case in 0..200 {
        let n = rng.gen_range(1..15);
        let m = rng.gen_range(0..3 * n + 1);
        let qp = random_qp(&mut rng, n, m);
        let mut objs = Vec::new();
        for kind in BACKENDS {
            let mut s = QpSolver::new(&qp, kind).unwrap();
            let sol = s.solve().clone();
            assert_eq!(sol.status, Status::Optimal, "case {case} {kind:?}");
            let (stat, feas, sign) = kkt_residuals(&qp, &sol.x, &sol.active);
            assert!(
                stat < 1e-7 && feas < 1e-7 && sign < 1e-7,
                "case {case} {kind:?}: {stat} {feas} {sign}"
            );
            objs.push(sol.objective);
            // Warm start from the answer: zero or one iteration.
            let warm = sol.warm_start_set(1e-9);
            let w = s.solve_warm(&sol.x, &warm).unwrap();
            assert_eq!(w.status, Status::Optimal);
            assert!(
                w.iterations <= 2,
                "case {case} {kind:?}: warm took {}",
                w.iterations
            );
            // Add-only: feasible, not better than the optimum.
            s.settings.mode = Mode::AddOnly;
            let ao = s.solve().clone();
            let (_, feas, _) = kkt_residuals(&qp, &ao.x, &[]);
            assert!(
                feas < 1e-7 && ao.objective >= sol.objective - 1e-8 * (1.0 + sol.objective.abs())
            );
        }
        for o in &objs {
            assert!(
                (o - objs[0]).abs() <= 1e-8 * (1.0 + objs[0].abs()),
                "case {case}: {objs:?}"
            );
        }
    }
}

/// Many rows through one vertex, duplicated: min ||x - (2,2)||^2 with every
/// row tight at (1, 1).
#[test]
fn vertex_with_many_duplicated_rows() {
    let rows: Vec<[f64; 2]> = vec![[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [2.0, 1.0], [1.0, 2.0]];
    let mut a = Vec::new();
    let mut ub = Vec::new();
    for _ in 0..3 {
        for r in &rows {
            a.extend_from_slice(r);
            ub.push(r[0] + r[1]);
        }
    }
    let m = ub.len();
    let h = RowMatrix::from_row_major(2, 2, vec![2.0, 0.0, 0.0, 2.0]).unwrap();
    let qp = QpProblem::new(h, vec![-4.0, -4.0])
        .unwrap()
        .with_constraints(
            RowMatrix::from_row_major(m, 2, a).unwrap(),
            vec![f64::NEG_INFINITY; m],
            ub,
        )
        .unwrap();
    for kind in BACKENDS {
        for mode in [Mode::Exact, Mode::AddOnly] {
            let mut s = QpSolver::new(&qp, kind).unwrap();
            s.settings.mode = mode;
            let sol = s.solve().clone();
            assert_eq!(sol.status, Status::Optimal, "{kind:?} {mode:?}");
            assert!(
                (sol.x[0] - 1.0).abs() < 1e-9 && (sol.x[1] - 1.0).abs() < 1e-9,
                "{:?}",
                sol.x
            );
            let (stat, feas, sign) = kkt_residuals(&qp, &sol.x, &sol.active);
            if mode == Mode::Exact {
                assert!(
                    stat < 1e-9 && feas < 1e-9 && sign < 1e-9,
                    "{kind:?}: {stat} {feas} {sign}"
                );
            }
            // From a feasible interior point, warm with every row claimed.
            let warm: Vec<(usize, Side)> = (0..m).map(|r| (r, Side::Upper)).collect();
            let w = s.solve_warm(&[0.0, 0.0], &warm).unwrap().clone();
            assert_eq!(w.status, Status::Optimal);
            assert!(
                (w.x[0] - 1.0).abs() < 1e-9 && (w.x[1] - 1.0).abs() < 1e-9,
                "{:?}",
                w.x
            );
        }
    }
}

#[test]
fn row_major_data_of_the_wrong_length_is_a_typed_error() {
    use qp_core::QpError;
    let m = RowMatrix::from_row_major(2, 3, vec![1.0; 6]).unwrap();
    assert_eq!((m.rows(), m.cols()), (2, 3));
    match RowMatrix::from_row_major(2, 3, vec![1.0; 5]) {
        Err(e @ QpError::Dimension { .. }) => {
            assert_eq!(
                e,
                QpError::Dimension {
                    field: "matrix data",
                    expected: 6,
                    got: 5
                }
            );
            assert!(e.to_string().starts_with("matrix data: "), "{e}");
        }
        other => panic!("{other:?}"),
    }
    // rows * cols beyond usize: never a matrix.
    assert!(RowMatrix::from_row_major(usize::MAX, 2, vec![]).is_err());
}

#[test]
fn bad_bounds_are_refused_by_row_and_leave_the_solver_as_it_was() {
    use qp_core::QpError;
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (n, m) = (5, 9);
    let qp = random_qp(&mut rng, n, m);
    let inf = f64::INFINITY;
    for kind in BACKENDS {
        let mut solver = QpSolver::new(&qp, kind).unwrap();
        let want = solver.solve().clone();
        let (lb, ub) = (qp.lb().to_vec(), qp.ub().to_vec());
        let with = |v: &[f64], i: usize, x: f64| {
            let mut v = v.to_vec();
            v[i] = x;
            v
        };
        let cases = [
            (with(&lb, 3, f64::NAN), ub.clone(), "lb", 3),
            (lb.clone(), with(&ub, 6, f64::NAN), "ub", 6),
            (with(&lb, 4, ub[4] + 1.0), ub.clone(), "lb/ub", 4),
            (with(&lb, 7, inf), with(&ub, 7, inf), "lb/ub", 7),
            (lb.clone(), with(&ub, 2, -1e25), "lb/ub", 2),
        ];
        for (lo, hi, field, row) in cases {
            let e = solver.set_bounds(&lo, &hi).unwrap_err();
            let (got_field, got_row) = match e {
                QpError::NonFinite { field, row, .. } => (field, row),
                QpError::BoundsCrossed { field, index, .. } => (field, index),
                other => panic!("{}: {other:?}", kind.name()),
            };
            assert_eq!((got_field, got_row), (field, row), "{}: {e}", kind.name());
            let again = solver.solve();
            assert_eq!(again.x, want.x, "{} after {e}", kind.name());
        }
        // Bounds of 1e20 and beyond are infinite, and accepted as such.
        let wide_lb = with(&lb, 0, -1e20);
        solver.set_bounds(&wide_lb, &ub).unwrap();
        assert_eq!(solver.solve().status, Status::Optimal);
    }
}
