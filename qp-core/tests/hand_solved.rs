//! Problems solved by hand: point, objective, working set, multiplier values
//! and signs, for every backend, in exact and add-only mode, cold and warm.

mod common;

use approx::assert_abs_diff_eq;
use common::{assert_kkt, identity, mat, max_violation, BACKENDS};
use qp_core::{Mode, QpProblem, QpSolver, Settings, Side, Solution, Start, Status};

/// The expected answer of a hand-solved problem.
struct Expected<'a> {
    x: &'a [f64],
    objective: f64,
    /// (row, side, multiplier), in any order.
    active: &'a [(usize, Side, f64)],
}

fn check_exact(sol: &Solution, e: &Expected<'_>, what: &str) {
    assert_eq!(sol.status, Status::Optimal, "{what}: {sol:?}");
    assert_eq!(sol.x.len(), e.x.len(), "{what}");
    for (a, b) in sol.x.iter().zip(e.x) {
        assert_abs_diff_eq!(*a, *b, epsilon = 1e-10);
    }
    assert_abs_diff_eq!(sol.objective, e.objective, epsilon = 1e-10);
    let mut got: Vec<(usize, Side, f64)> = sol
        .active
        .iter()
        .map(|a| (a.row, a.side, a.multiplier))
        .collect();
    got.sort_by_key(|a| a.0);
    let mut want = e.active.to_vec();
    want.sort_by_key(|a| a.0);
    assert_eq!(
        got.iter().map(|a| (a.0, a.1)).collect::<Vec<_>>(),
        want.iter().map(|a| (a.0, a.1)).collect::<Vec<_>>(),
        "{what}: working set {:?}",
        sol.active
    );
    for (g, w) in got.iter().zip(&want) {
        assert_abs_diff_eq!(g.2, w.2, epsilon = 1e-10);
        // Signs: >= 0 at a lower bound, <= 0 at an upper bound.
        match g.1 {
            Side::Lower => assert!(g.2 >= 0.0, "{what}: lower row {} has {}", g.0, g.2),
            Side::Upper => assert!(g.2 <= 0.0, "{what}: upper row {} has {}", g.0, g.2),
            Side::Equal => {}
        }
    }
}

/// Solve `qp` with every backend: exact mode must give `e` exactly (cold,
/// warm from the optimum with its working set, warm from `x_start` with no
/// working set); add-only must be feasible and not better, and equal to
/// `e` whenever its multipliers all have the right sign.
fn check_all(qp: &QpProblem, e: &Expected<'_>, x_start: &[f64], name: &str) {
    for kind in BACKENDS {
        let what = format!("{name} / {} / exact", kind.name());
        let mut s = QpSolver::new(qp, kind).unwrap();
        let sol = s.solve().clone();
        check_exact(&sol, e, &what);
        assert_kkt(qp, &sol, 1e-12, &what);

        // Warm start from the answer: one iteration.
        let warm = sol.warm_start_set(1e-9);
        let again = s.solve_warm(&sol.x, &warm).unwrap().clone();
        check_exact(&again, e, &format!("{what} / warm at optimum"));
        assert!(
            again.iterations <= 2,
            "{what}: warm start at the optimum took {} iterations",
            again.iterations
        );

        // Warm start from another feasible point, empty working set.
        let from = s.solve_warm(x_start, &[]).unwrap().clone();
        check_exact(&from, e, &format!("{what} / from x_start"));

        // Add-only.
        let what = format!("{name} / {} / add-only", kind.name());
        s.settings.mode = Mode::AddOnly;
        for sol in [
            s.solve().clone(),
            s.solve_warm(x_start, &[]).unwrap().clone(),
        ] {
            assert_eq!(sol.status, Status::Optimal, "{what}: {sol:?}");
            assert!(max_violation(qp, &sol.x) <= 1e-12, "{what}: infeasible");
            assert!(
                sol.objective >= e.objective - 1e-12,
                "{what}: below optimum"
            );
            assert_abs_diff_eq!(sol.objective, qp.objective(&sol.x), epsilon = 1e-12);
            let signs_ok = sol
                .active
                .iter()
                .all(|a| a.side.sign_ok(a.multiplier, 1e-12));
            if signs_ok {
                // Correct signs on a minimiser of its working set: KKT.
                assert_kkt(qp, &sol, 1e-10, &what);
                for (a, b) in sol.x.iter().zip(e.x) {
                    assert_abs_diff_eq!(*a, *b, epsilon = 1e-9);
                }
            }
        }
    }
}

/// The issue's problem:
/// min 1/2 x'[[4,1],[1,2]]x + [1,1]'x  s.t.  x1 + x2 = 1,  0 <= x <= 0.7.
/// x = (0.3, 0.7): H x + g = (2.9, 2.7) = 2.9 (1, 1) - 0.2 (0, 1), so the
/// equality has multiplier 2.9 and the upper bound of x2 (row 1 + 1 = 2)
/// has -0.2; objective 1.88.
fn issue_problem() -> QpProblem {
    QpProblem::new(mat(&[&[4.0, 1.0], &[1.0, 2.0]]), vec![1.0, 1.0])
        .unwrap()
        .with_constraints(mat(&[&[1.0, 1.0]]), vec![1.0], vec![1.0])
        .unwrap()
        .with_bounds(Some(vec![0.0, 0.0]), Some(vec![0.7, 0.7]))
        .unwrap()
}

/// The issue's problem's answer.
const ISSUE_ANSWER: Expected<'static> = Expected {
    x: &[0.3, 0.7],
    objective: 1.88,
    active: &[(0, Side::Equal, 2.9), (2, Side::Upper, -0.2)],
};

#[test]
fn issue_problem_all_backends_both_modes() {
    check_all(&issue_problem(), &ISSUE_ANSWER, &[0.5, 0.5], "issue");
}

/// The issue's problem cold: the unconstrained minimiser misses the rows,
/// the dual phase 1 ends at the optimum, and that is the answer, with its
/// multipliers (the dual's, in the solution's units and signs), without
/// an iteration of the main loop, on every backend and in both modes.
#[test]
fn dual_optimum_is_the_answer_without_a_main_iteration() {
    let (qp, e) = (issue_problem(), ISSUE_ANSWER);
    for kind in BACKENDS {
        for mode in [Mode::Exact, Mode::AddOnly] {
            let what = format!("{} / {mode:?}", kind.name());
            let mut s = QpSolver::new(&qp, kind).unwrap();
            s.settings.mode = mode;
            let sol = s.solve().clone();
            check_exact(&sol, &e, &what);
            assert_kkt(&qp, &sol, 1e-12, &what);
            assert_eq!(sol.start, Start::Cold, "{what}");
            assert_eq!(sol.iterations, 0, "{what}: {sol:?}");
            assert!(sol.phase1_iterations > 0, "{what}: {sol:?}");
        }
    }
}

/// `H = [[4, 1], [1, 2]]`, `g = (-1, -1)`, `x1 + x2 <= 1`, `0 <= x <=
/// 0.7`: the unconstrained minimiser `x = H^-1 (1, 1) = (1, 3) / 7`
/// satisfies every row; objective `-g'H^-1 g / 2 = -2/7`.
fn interior_problem() -> QpProblem {
    let inf = f64::INFINITY;
    QpProblem::new(mat(&[&[4.0, 1.0], &[1.0, 2.0]]), vec![-1.0, -1.0])
        .unwrap()
        .with_constraints(mat(&[&[1.0, 1.0]]), vec![-inf], vec![1.0])
        .unwrap()
        .with_bounds(Some(vec![0.0, 0.0]), Some(vec![0.7, 0.7]))
        .unwrap()
}

/// [`interior_problem`]: its unconstrained minimiser is the answer with
/// no working rows and no iteration of either phase, cold and from a warm
/// hint, on every backend and in both modes, and through `solve_qp`.
#[test]
fn unconstrained_minimiser_is_the_answer_without_a_main_iteration() {
    let qp = interior_problem();
    let e = Expected {
        x: &[1.0 / 7.0, 3.0 / 7.0],
        objective: -2.0 / 7.0,
        active: &[],
    };
    let check = |sol: &Solution, what: &str| {
        check_exact(sol, &e, what);
        assert_kkt(&qp, sol, 1e-12, what);
        assert_eq!(sol.start, Start::Cold, "{what}");
        assert_eq!(
            (sol.iterations, sol.phase1_iterations),
            (0, 0),
            "{what}: {sol:?}"
        );
    };
    for kind in BACKENDS {
        for mode in [Mode::Exact, Mode::AddOnly] {
            let what = format!("{} / {mode:?}", kind.name());
            let mut s = QpSolver::new(&qp, kind).unwrap();
            s.settings.mode = mode;
            check(&s.solve().clone(), &format!("{what} cold"));
            let sol = s
                .solve_warm(&[0.6, 0.0], &[(1, Side::Upper)])
                .unwrap()
                .clone();
            check(&sol, &format!("{what} warm"));
        }
    }
    check(
        &qp_core::solve_qp(&qp, &Settings::default()).unwrap(),
        "solve_qp",
    );
}

/// A solver built for one solve (`for_one_shot`, whose loop buffers wait
/// for the loop's first run) kept for a sequence of costs on
/// [`interior_problem`]'s rows: answers taken
/// with no loop (the unconstrained minimiser), from the dual's optimum
/// and from the loop in turn, each as a solver built for the sequence
/// gives it.
#[test]
fn one_shot_solver_reused_matches_the_sequence_solver() {
    let qp = interior_problem();
    let costs: [[f64; 2]; 5] = [
        [-1.0, -1.0],
        [-9.0, -1.0],
        [-1.0, -1.0],
        [-9.0, -9.0],
        [3.0, -1.0],
    ];
    for kind in BACKENDS {
        let mut once = QpSolver::for_one_shot(&qp).unwrap();
        let mut seq = QpSolver::new(&qp, kind).unwrap();
        for (t, g) in costs.iter().enumerate() {
            let what = format!("{} / cost {t}", kind.name());
            once.set_linear_cost(g).unwrap();
            seq.set_linear_cost(g).unwrap();
            let pairs = [
                (once.solve().clone(), seq.solve().clone()),
                // From an interior point with no warm rows: the loop.
                (
                    once.solve_warm(&[0.3, 0.3], &[]).unwrap().clone(),
                    seq.solve_warm(&[0.3, 0.3], &[]).unwrap().clone(),
                ),
            ];
            let mut loop_ran = false;
            for (a, b) in &pairs {
                assert_eq!(a.status, Status::Optimal, "{what}");
                assert_eq!(b.status, Status::Optimal, "{what}");
                assert_eq!(a.iterations, b.iterations, "{what}");
                loop_ran |= a.iterations > 0;
                for (p, q) in a.x.iter().zip(&b.x) {
                    assert_abs_diff_eq!(p, q, epsilon = 1e-12);
                }
                assert_abs_diff_eq!(a.objective, b.objective, epsilon = 1e-12);
                let rows = |s: &Solution| {
                    let mut r: Vec<_> = s.active.iter().map(|c| (c.row, c.side)).collect();
                    r.sort_by_key(|&(row, _)| row);
                    r
                };
                assert_eq!(rows(a), rows(b), "{what}");
            }
            // The constrained costs reach the loop from the point.
            assert_eq!(loop_ran, t % 2 == 1 || t == 4, "{what}");
        }
    }
}

/// The issue's problem with the equality written as a double-sided row
/// through an explicit warm start on both bounds of x: rows not at their
/// bounds at the start must be handled (the start need not lie on them).
#[test]
fn issue_problem_warm_start_off_the_warm_rows() {
    let qp = issue_problem();
    for kind in BACKENDS {
        let mut s = QpSolver::new(&qp, kind).unwrap();
        // Start at (0.5, 0.5); warm rows: x1 at its upper bound 0.7 and x2 at
        // its lower bound 0 (both wrong), plus the equality.
        let warm = [(1usize, Side::Upper), (2, Side::Lower), (0, Side::Equal)];
        let sol = s.solve_warm(&[0.5, 0.5], &warm).unwrap().clone();
        // The warm rows' minimiser (0.7, 0) misses the equality: the start
        // is the point.
        assert_eq!(sol.start, Start::Warm, "{}", kind.name());
        check_exact(
            &sol,
            &Expected {
                x: &[0.3, 0.7],
                objective: 1.88,
                active: &[(0, Side::Equal, 2.9), (2, Side::Upper, -0.2)],
            },
            &format!("issue warm / {}", kind.name()),
        );
    }
}

#[test]
fn infeasible_start_is_repaired() {
    let qp = issue_problem();
    for kind in BACKENDS {
        let mut s = QpSolver::new(&qp, kind).unwrap();
        let cold = s.solve().clone();
        assert_eq!(cold.status, Status::Optimal);
        // Violates the equality; violates the upper bound of x1 (row 1),
        // with and without the optimal working set (whose minimiser is the
        // answer: the point is then not needed).
        let optimal_set = cold.warm_start_set(1e-9);
        for (x0, warm, start) in [
            (vec![0.1, 0.1], vec![], Start::Repaired),
            (vec![0.9, 0.1], vec![], Start::Repaired),
            (vec![0.9, 0.1], optimal_set.clone(), Start::WarmSet),
            (vec![0.9, 0.1], vec![(2, Side::Lower)], Start::Repaired),
        ] {
            let sol = s.solve_warm(&x0, &warm).unwrap();
            assert_eq!(sol.status, Status::Optimal, "{}: {x0:?}", kind.name());
            assert_eq!(sol.start, start, "{}: {x0:?} {warm:?}", kind.name());
            for (a, b) in sol.x.iter().zip(&cold.x) {
                assert!(
                    (a - b).abs() <= 1e-12,
                    "{}: {x0:?}: {:?}",
                    kind.name(),
                    sol.x
                );
            }
            assert!((sol.objective - cold.objective).abs() <= 1e-12);
        }
        // A feasible point is used as it is, unless the warm rows'
        // minimiser is feasible too.
        let sol = s.solve_warm(&cold.x, &[]).unwrap();
        assert_eq!(sol.start, Start::Warm);
        let sol = s.solve_warm(&cold.x, &optimal_set).unwrap();
        assert_eq!(sol.start, Start::WarmSet);
    }
}

/// min 1/2 (2 x1^2 + 4 x2^2) - 2 x1 - 8 x2 with a row that does not bind:
/// x = (1, 2), objective 1 + 8 - 2 - 16 = -9, empty working set.
#[test]
fn unconstrained_minimiser() {
    let qp = QpProblem::new(mat(&[&[2.0, 0.0], &[0.0, 4.0]]), vec![-2.0, -8.0])
        .unwrap()
        .with_constraints(mat(&[&[1.0, 1.0]]), vec![f64::NEG_INFINITY], vec![10.0])
        .unwrap();
    let e = Expected {
        x: &[1.0, 2.0],
        objective: -9.0,
        active: &[],
    };
    check_all(&qp, &e, &[0.0, 0.0], "unconstrained");
    // No rows at all.
    let qp = QpProblem::new(mat(&[&[2.0, 0.0], &[0.0, 4.0]]), vec![-2.0, -8.0]).unwrap();
    check_all(&qp, &e, &[5.0, -5.0], "no rows");
}

/// min 1/2 ||x||^2  s.t.  x1 + x2 >= 2: x = (1, 1) = lam (1, 1), lam = 1 at
/// the lower side; objective 1.
#[test]
fn one_active_lower_inequality() {
    let qp = QpProblem::new(mat(&[&[1.0, 0.0], &[0.0, 1.0]]), vec![0.0, 0.0])
        .unwrap()
        .with_constraints(mat(&[&[1.0, 1.0]]), vec![2.0], vec![f64::INFINITY])
        .unwrap();
    let e = Expected {
        x: &[1.0, 1.0],
        objective: 1.0,
        active: &[(0, Side::Lower, 1.0)],
    };
    check_all(&qp, &e, &[3.0, 4.0], "one lower");
    // The same row scaled by 10: the multiplier scales by 1/10.
    let qp = QpProblem::new(mat(&[&[1.0, 0.0], &[0.0, 1.0]]), vec![0.0, 0.0])
        .unwrap()
        .with_constraints(mat(&[&[10.0, 10.0]]), vec![20.0], vec![f64::INFINITY])
        .unwrap();
    let e = Expected {
        x: &[1.0, 1.0],
        objective: 1.0,
        active: &[(0, Side::Lower, 0.1)],
    };
    check_all(&qp, &e, &[3.0, 4.0], "one lower scaled");
}

/// min 1/2 ||x - (3, 3)||^2 (H = I, g = (-3, -3))  s.t.  -1 <= x1 + x2 <= 2:
/// x = (1, 1), H x + g = (-2, -2) = lam (1, 1), lam = -2 at the upper side;
/// objective 1 - 6 = -5.
#[test]
fn upper_side_negative_multiplier() {
    let qp = QpProblem::new(mat(&[&[1.0, 0.0], &[0.0, 1.0]]), vec![-3.0, -3.0])
        .unwrap()
        .with_constraints(mat(&[&[1.0, 1.0]]), vec![-1.0], vec![2.0])
        .unwrap();
    let e = Expected {
        x: &[1.0, 1.0],
        objective: -5.0,
        active: &[(0, Side::Upper, -2.0)],
    };
    check_all(&qp, &e, &[0.0, 0.0], "upper");
    // Mirror: -2 <= -(x1 + x2) <= 1 holds the lower side with +2.
    let qp = QpProblem::new(mat(&[&[1.0, 0.0], &[0.0, 1.0]]), vec![-3.0, -3.0])
        .unwrap()
        .with_constraints(mat(&[&[-1.0, -1.0]]), vec![-2.0], vec![1.0])
        .unwrap();
    let e = Expected {
        x: &[1.0, 1.0],
        objective: -5.0,
        active: &[(0, Side::Lower, 2.0)],
    };
    check_all(&qp, &e, &[0.0, 0.0], "upper mirrored");
}

/// min 1/2 x' diag(1, 2, 3) x  s.t.  x1 + x2 + x3 = 1,  x1 - x2 = 0:
/// stationarity x1 = l1 + l2, 2 x2 = l1 - l2, 3 x3 = l1, with x1 = x2:
/// l1 = -3 l2, sum = -5 l2 = 1: l2 = -1/5, l1 = 3/5, x = (2/5, 2/5, 1/5),
/// objective 1/2 (4 + 8 + 3) / 25 = 0.3.
#[test]
fn equality_only() {
    let h = mat(&[&[1.0, 0.0, 0.0], &[0.0, 2.0, 0.0], &[0.0, 0.0, 3.0]]);
    let qp = QpProblem::new(h, vec![0.0; 3])
        .unwrap()
        .with_constraints(
            mat(&[&[1.0, 1.0, 1.0], &[1.0, -1.0, 0.0]]),
            vec![1.0, 0.0],
            vec![1.0, 0.0],
        )
        .unwrap();
    let e = Expected {
        x: &[0.4, 0.4, 0.2],
        objective: 0.3,
        active: &[(0, Side::Equal, 0.6), (1, Side::Equal, -0.2)],
    };
    check_all(&qp, &e, &[0.5, 0.5, 0.0], "equalities");
}

/// min 1/2 ||x||^2 + (-2, 1, -0.5)' x  s.t.  0 <= x <= 1: x = clamp(2, -1,
/// 0.5) = (1, 0, 0.5); x1 at its upper bound with H x + g = -1, x2 at its
/// lower bound with +1; objective 1/2 (1 + 0.25) - 2 - 0.25 = -1.625.
#[test]
fn bounds_only() {
    let h = mat(&[&[1.0, 0.0, 0.0], &[0.0, 1.0, 0.0], &[0.0, 0.0, 1.0]]);
    let qp = QpProblem::new(h, vec![-2.0, 1.0, -0.5])
        .unwrap()
        .with_bounds(Some(vec![0.0; 3]), Some(vec![1.0; 3]))
        .unwrap();
    let e = Expected {
        x: &[1.0, 0.0, 0.5],
        objective: -1.625,
        active: &[(0, Side::Upper, -1.0), (1, Side::Lower, 1.0)],
    };
    check_all(&qp, &e, &[0.5, 0.5, 0.5], "bounds");
    // Only one side given: x_lb None means no lower bounds.
    let h = mat(&[&[1.0, 0.0, 0.0], &[0.0, 1.0, 0.0], &[0.0, 0.0, 1.0]]);
    let qp = QpProblem::new(h, vec![-2.0, 1.0, -0.5])
        .unwrap()
        .with_bounds(None, Some(vec![1.0; 3]))
        .unwrap();
    let e = Expected {
        x: &[1.0, -1.0, 0.5],
        objective: 0.5 * (1.0 + 1.0 + 0.25) - 2.0 - 1.0 - 0.25,
        active: &[(0, Side::Upper, -1.0)],
    };
    check_all(&qp, &e, &[0.0, 0.0, 0.0], "upper bounds only");
}

/// A non-diagonal H with rows and bounds together: min 1/2 x'Hx + g'x,
/// H = [[2, 1], [1, 2]], g = (-5, -4), s.t. x1 - x2 >= 0.5 (row 0),
/// x <= (1, 10) (rows 1, 2 = bounds of x1, x2).
/// Unconstrained: H x = (5, 4): x = (2, 1); x1 <= 1 binds: x1 = 1, then
/// min over x2 of x2^2 + x2 - 4 x2 -> 2 x2 + 1 - 4 = 0, x2 = 1.5, but
/// x1 - x2 = -0.5 < 0.5: row 0 binds too: x = (1, 0.5).
/// H x + g = (2.5 - 5, 2 - 4) = (-2.5, -2) = l0 (1, -1) + l1 (1, 0):
/// l0 = 2 (lower side, >= 0), l1 = -4.5 (upper bound, <= 0).
/// Objective 1/2 (2 + 1 + 0.5) - 5 - 2 = -5.25.
#[test]
fn row_and_bound_at_a_vertex() {
    let qp = QpProblem::new(mat(&[&[2.0, 1.0], &[1.0, 2.0]]), vec![-5.0, -4.0])
        .unwrap()
        .with_constraints(mat(&[&[1.0, -1.0]]), vec![0.5], vec![f64::INFINITY])
        .unwrap()
        .with_bounds(None, Some(vec![1.0, 10.0]))
        .unwrap();
    let e = Expected {
        x: &[1.0, 0.5],
        objective: -5.25,
        active: &[(0, Side::Lower, 2.0), (1, Side::Upper, -4.5)],
    };
    check_all(&qp, &e, &[0.0, -3.0], "vertex");
}

/// A non-binding equality-free problem solved repeatedly with changing g
/// and bounds through the setters: each answer is the hand answer.
#[test]
fn setters_change_the_problem() {
    let qp = QpProblem::new(mat(&[&[1.0, 0.0], &[0.0, 1.0]]), vec![0.0, 0.0])
        .unwrap()
        .with_constraints(mat(&[&[1.0, 1.0]]), vec![2.0], vec![f64::INFINITY])
        .unwrap();
    for kind in BACKENDS {
        let mut s = QpSolver::new(&qp, kind).unwrap();
        s.settings = Settings::default();
        let sol = s.solve().clone();
        assert_abs_diff_eq!(sol.x[0], 1.0, epsilon = 1e-12);
        // g = (-3, -3): unconstrained (3, 3) is feasible.
        s.set_linear_cost(&[-3.0, -3.0]).unwrap();
        let sol = s.solve().clone();
        assert!(sol.active.is_empty(), "{:?}", sol);
        assert_abs_diff_eq!(sol.x[1], 3.0, epsilon = 1e-12);
        // Now x1 + x2 >= 8: x = (4, 4), lam = 1.
        s.set_bounds(&[8.0], &[f64::INFINITY]).unwrap();
        let sol = s.solve().clone();
        assert_abs_diff_eq!(sol.x[0], 4.0, epsilon = 1e-12);
        assert_eq!(sol.active.len(), 1);
        assert_abs_diff_eq!(sol.active[0].multiplier, 1.0, epsilon = 1e-12);
        assert_eq!(sol.active[0].side, Side::Lower);
    }
}

/// `min 1/2 ||x - p||^2` over the box `-1 <= x <= 1` with `p = (3, 2.5, 2,
/// -1.5, 0.5, -4)`, from `x = 0`: the answer is `p` clipped, `(1, 1, 1, -1,
/// 0.5, -1)`, with multipliers `p - x` on the five clipped bounds. Without
/// the bulk join the first step is blocked by `x_5 >= -1` (step 0.25) and
/// each further bound joins one blocked step at a time (6 iterations); with
/// it the other four bounds that the full step passes join at once, their
/// multipliers are right, and the next step is full (2 iterations). Same
/// answer either way, for every backend.
#[test]
fn bulk_join_adds_the_passed_bounds_at_once() {
    let p = [3.0, 2.5, 2.0, -1.5, 0.5, -4.0];
    let g: Vec<f64> = p.iter().map(|v| -v).collect();
    let qp = QpProblem::new(identity(6), g)
        .unwrap()
        .with_bounds(Some(vec![-1.0; 6]), Some(vec![1.0; 6]))
        .unwrap();
    let e = Expected {
        x: &[1.0, 1.0, 1.0, -1.0, 0.5, -1.0],
        objective: 0.5 * (1.0 + 1.0 + 1.0 + 1.0 + 0.25 + 1.0)
            - (3.0 + 2.5 + 2.0 + 1.5 + 0.25 + 4.0),
        active: &[
            (0, Side::Upper, -2.0),
            (1, Side::Upper, -1.5),
            (2, Side::Upper, -1.0),
            (3, Side::Lower, 0.5),
            (5, Side::Lower, 3.0),
        ],
    };
    for kind in BACKENDS {
        for (bulk, iterations) in [(0, 6), (8, 2), (2, 4)] {
            let what = format!("{} / bulk join {bulk}", kind.name());
            let mut s = QpSolver::new(&qp, kind).unwrap();
            s.settings = Settings {
                bulk_join: bulk,
                ..Settings::default()
            };
            let sol = s.solve_warm(&[0.0; 6], &[]).unwrap().clone();
            check_exact(&sol, &e, &what);
            assert_kkt(&qp, &sol, 1e-12, &what);
            assert_eq!(sol.iterations, iterations, "{what}");
        }
    }
}

/// A bulk-joined row with the wrong multiplier leaves before the next step:
/// `min 1/2 ||x - (2, 2)||^2` s.t. `x1 + x2 <= 1` (row 0) and `x1 <= 0.8`
/// (row 1), from `x = 0`. Row 0 blocks first (step 0.25); the full step
/// also passes row 1, which joins; on both rows the minimiser is `(0.8,
/// 0.2)` where row 1's multiplier has the wrong sign, so it leaves at once
/// and the next step is the full one to `(0.5, 0.5)`, row 0 alone, with
/// multiplier -1.5 (2 iterations, as without the bulk join).
#[test]
fn bulk_join_drops_wrongly_signed_rows_before_stepping() {
    let qp = QpProblem::new(mat(&[&[1.0, 0.0], &[0.0, 1.0]]), vec![-2.0, -2.0])
        .unwrap()
        .with_constraints(
            mat(&[&[1.0, 1.0], &[1.0, 0.0]]),
            vec![f64::NEG_INFINITY; 2],
            vec![1.0, 0.8],
        )
        .unwrap();
    let e = Expected {
        x: &[0.5, 0.5],
        objective: 0.25 - 2.0,
        active: &[(0, Side::Upper, -1.5)],
    };
    for kind in BACKENDS {
        for bulk in [0, 1, 8] {
            let what = format!("{} / bulk join {bulk}", kind.name());
            let mut s = QpSolver::new(&qp, kind).unwrap();
            s.settings = Settings {
                bulk_join: bulk,
                ..Settings::default()
            };
            let sol = s.solve_warm(&[0.0, 0.0], &[]).unwrap().clone();
            check_exact(&sol, &e, &what);
            assert_eq!(sol.iterations, 2, "{what}");
        }
    }
}
