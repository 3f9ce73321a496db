//! Property tests against clarabel on random QPs: exact mode is a KKT point
//! with clarabel's objective; add-only and iteration-limited answers are
//! feasible and never better than the optimum; infeasible problems are
//! reported infeasible.

mod common;

use approx::{assert_abs_diff_eq, relative_eq};
use common::{
    assert_feasible_not_better, assert_kkt, clarabel_solve, kkt, obj_tol, random_feasible,
    random_infeasible, rng, GenOptions, BACKENDS,
};
use proptest::prelude::*;
use proptest::test_runner::{RngAlgorithm, RngSeed};
use qp_core::{Mode, QpProblem, QpSolver, Settings, Side, Status};

/// KKT tolerance (scaled residuals, see `common::Kkt`).
const KKT_TOL: f64 = 1e-7;
/// Objective agreement with clarabel, relative.
const OBJ_REL: f64 = 1e-6;
/// Feasibility of add-only / iteration-limited answers (scaled).
const FEAS_TOL: f64 = 1e-8;

fn config(seed: u64) -> ProptestConfig {
    ProptestConfig {
        cases: 256,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        max_shrink_iters: 400,
        ..ProptestConfig::default()
    }
}

/// The parameters proptest draws (and shrinks); the problem itself comes
/// from a ChaCha generator seeded with `seed`.
#[derive(Debug, Clone, Copy)]
struct Case {
    n: usize,
    m: usize,
    seed: u64,
    flags: u8,
}

impl Case {
    fn options(&self) -> GenOptions {
        let f = |bit: u8| self.flags & (1 << bit) != 0;
        GenOptions {
            n: self.n,
            m: self.m,
            p_eq: if f(0) { 0.15 } else { 0.0 },
            p_dup: if f(1) { 0.15 } else { 0.0 },
            p_dep: if f(2) { 0.1 } else { 0.0 },
            p_zero: if f(5) { 0.05 } else { 0.0 },
            p_tight: if f(4) { 0.3 } else { 0.0 },
            bounds: f(3),
            cond: if f(6) { 1e4 } else { 10.0 },
            push: if f(7) { 0.3 } else { 3.0 },
        }
    }

    fn problem(&self) -> (QpProblem, Vec<f64>) {
        random_feasible(&mut rng(self.seed), &self.options())
    }
}

fn case() -> impl Strategy<Value = Case> {
    (1usize..=40, 0.0f64..=1.0, any::<u64>(), any::<u8>()).prop_map(|(n, frac, seed, flags)| Case {
        n,
        m: (frac * 3.0 * n as f64).round() as usize,
        seed,
        flags,
    })
}

/// A random warm-start set: rows with a finite bound on the chosen side,
/// the start need not lie on them.
fn random_warm_set(qp: &QpProblem, seed: u64) -> Vec<(usize, Side)> {
    use rand::Rng;
    let mut r = rng(seed ^ 0xabcd);
    let rows = common::rows_of(qp);
    let mut out = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        if r.gen::<f64>() > 0.3 {
            continue;
        }
        let side = if row.lb == row.ub {
            Side::Equal
        } else if row.lb.is_finite() && (!row.ub.is_finite() || r.gen::<bool>()) {
            Side::Lower
        } else if row.ub.is_finite() {
            Side::Upper
        } else {
            continue;
        };
        out.push((i, side));
    }
    out
}

/// Exact solves of one case with every backend and `settings`, checked
/// against clarabel: cold, warm from the feasible point with no working set
/// and with a random one, and warm from the answer itself.
fn check_exact_case(c: &Case, settings: Settings) {
    let (qp, x_feas) = c.problem();
    let reference = clarabel_solve(&qp);
    assert!(
        reference.solved(),
        "clarabel: {:?} on {c:?}",
        reference.status
    );
    let warm_set = random_warm_set(&qp, c.seed);
    for kind in BACKENDS {
        let mut s = QpSolver::new(&qp, kind).unwrap();
        s.settings = settings;
        let cold = s.solve().clone();
        let plain = s.solve_warm(&x_feas, &[]).unwrap().clone();
        let warm = s.solve_warm(&x_feas, &warm_set).unwrap().clone();
        let again = s
            .solve_warm(&cold.x, &cold.warm_start_set(1e-9))
            .unwrap()
            .clone();
        for (sol, how) in [
            (&cold, "cold"),
            (&plain, "from x_feas"),
            (&warm, "from x_feas with a random working set"),
            (&again, "from the answer"),
        ] {
            let what = format!(
                "{c:?} / {} / bulk join {} / {how}",
                kind.name(),
                settings.bulk_join
            );
            assert_eq!(sol.status, Status::Optimal, "{what}: {sol:?}");
            assert_kkt(&qp, sol, KKT_TOL, &what);
            assert!(
                relative_eq!(
                    sol.objective,
                    reference.objective,
                    epsilon = obj_tol(reference.objective, OBJ_REL),
                    max_relative = 0.0
                ),
                "{what}: objective {} vs clarabel {}",
                sol.objective,
                reference.objective
            );
        }
    }
}

proptest! {
    #![proptest_config(config(0x51ed_0001))]

    #[test]
    fn exact_mode_is_kkt_and_matches_clarabel(c in case()) {
        check_exact_case(&c, Settings::default());
    }
}

proptest! {
    #![proptest_config(config(0x51ed_0006))]

    /// The bulk join changes the path, never the answer: with it, every
    /// exact solve (cold, warm from a feasible point with and without a
    /// random working set, warm from the answer) is still a KKT point with
    /// clarabel's objective.
    #[test]
    fn bulk_join_is_kkt_and_matches_clarabel(c in case(), count in 1usize..=16) {
        check_exact_case(&c, Settings { bulk_join: count, ..Settings::default() });
    }
}

proptest! {
    #![proptest_config(config(0x51ed_0005))]

    /// A warm start at the answer with its own working set is immediate
    /// (the paper's real-time scheme allows 2 iterations per QP). Rows tight
    /// at the answer but outside the working set must not cost zero-length
    /// iterations.
    #[test]
    fn warm_start_from_the_answer_takes_at_most_two_iterations(c in case()) {
        let (qp, _) = c.problem();
        for kind in BACKENDS {
            let mut s = QpSolver::new(&qp, kind).unwrap();
            let cold = s.solve().clone();
            prop_assert_eq!(cold.status, Status::Optimal);
            let again = s.solve_warm(&cold.x, &cold.warm_start_set(1e-9)).unwrap().clone();
            prop_assert_eq!(again.status, Status::Optimal);
            prop_assert!(
                again.iterations <= 2,
                "{:?} / {}: {} iterations (working set {}, cold {})",
                c, kind.name(), again.iterations, cold.active.len(), cold.iterations
            );
        }
    }
}

proptest! {
    #![proptest_config(config(0x51ed_0002))]

    #[test]
    fn add_only_is_feasible_and_not_better(c in case()) {
        let (qp, x_feas) = c.problem();
        let reference = clarabel_solve(&qp);
        prop_assert!(reference.solved(), "clarabel: {:?}", reference.status);
        let f_opt = reference.objective;
        for kind in BACKENDS {
            let what = format!("{c:?} / {} / add-only", kind.name());
            let mut s = QpSolver::new(&qp, kind).unwrap();
            s.settings.mode = Mode::AddOnly;
            let sol = s.solve().clone();
            prop_assert_eq!(sol.status, Status::Optimal, "{}: {:?}", what, sol);
            assert_feasible_not_better(&qp, &sol, f_opt, FEAS_TOL, OBJ_REL, &what);
            let warm = s.solve_warm(&x_feas, &[]).unwrap().clone();
            assert_feasible_not_better(&qp, &warm, f_opt, FEAS_TOL, OBJ_REL, &format!("{what} / from x_feas"));
        }
    }
}

proptest! {
    #![proptest_config(config(0x51ed_0003))]

    #[test]
    fn iteration_limited_is_feasible_and_not_better(c in case(), max_iter in 0usize..6, add_only in any::<bool>()) {
        let (qp, x_feas) = c.problem();
        let reference = clarabel_solve(&qp);
        prop_assert!(reference.solved(), "clarabel: {:?}", reference.status);
        let f_opt = reference.objective;
        for kind in BACKENDS {
            let what = format!("{c:?} / {} / max_iter {max_iter} / add-only {add_only}", kind.name());
            let mut s = QpSolver::new(&qp, kind).unwrap();
            s.settings = Settings {
                max_iter: Some(max_iter),
                mode: if add_only { Mode::AddOnly } else { Mode::Exact },
                ..Settings::default()
            };
            let cold = s.solve().clone();
            let warm = s.solve_warm(&x_feas, &[]).unwrap().clone();
            for (sol, how) in [(cold, "cold"), (warm, "from x_feas")] {
                let what = format!("{what} / {how}");
                prop_assert!(
                    matches!(sol.status, Status::Optimal | Status::IterationLimit),
                    "{}: {:?}", what, sol
                );
                assert_feasible_not_better(&qp, &sol, f_opt, FEAS_TOL, OBJ_REL, &what);
                if how == "from x_feas" {
                    prop_assert!(sol.iterations <= max_iter, "{}: {} iterations", what, sol.iterations);
                }
                if sol.status == Status::Optimal && !add_only {
                    assert_kkt(&qp, &sol, KKT_TOL, &what);
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(config(0x51ed_0004))]

    #[test]
    fn infeasible_problems_are_reported(c in case()) {
        let qp = random_infeasible(&mut rng(c.seed), &c.options());
        let reference = clarabel_solve(&qp);
        prop_assert!(reference.infeasible(), "generator: clarabel says {:?}", reference.status);
        for kind in BACKENDS {
            let mut s = QpSolver::new(&qp, kind).unwrap();
            let sol = s.solve();
            prop_assert_eq!(sol.status, Status::Infeasible, "{:?} / {}: {:?}", c, kind.name(), sol);
            prop_assert!(sol.x.is_empty());
        }
    }
}

/// Clarabel's duals, mapped by `common::clarabel_solve`, follow our sign
/// convention: on the problem they are 2.9 for the equality and
/// -0.2 for the upper bound of x2, as ours.
#[test]
fn clarabel_duals_follow_our_sign_convention() {
    let qp = QpProblem::new(common::mat(&[&[4.0, 1.0], &[1.0, 2.0]]), vec![1.0, 1.0])
        .unwrap()
        .with_constraints(common::mat(&[&[1.0, 1.0]]), vec![1.0], vec![1.0])
        .unwrap()
        .with_bounds(Some(vec![0.0, 0.0]), Some(vec![0.7, 0.7]))
        .unwrap();
    let r = clarabel_solve(&qp);
    assert!(r.solved());
    assert_abs_diff_eq!(r.x[0], 0.3, epsilon = 1e-7);
    assert_abs_diff_eq!(r.objective, 1.88, epsilon = 1e-7);
    assert_abs_diff_eq!(r.multipliers[0], 2.9, epsilon = 1e-6);
    assert_abs_diff_eq!(r.multipliers[1], 0.0, epsilon = 1e-6);
    assert_abs_diff_eq!(r.multipliers[2], -0.2, epsilon = 1e-6);
    // A lower side: min 1/2||x||^2 s.t. x1 + x2 >= 2 has lam = +1.
    let qp = QpProblem::new(common::mat(&[&[1.0, 0.0], &[0.0, 1.0]]), vec![0.0, 0.0])
        .unwrap()
        .with_constraints(common::mat(&[&[1.0, 1.0]]), vec![2.0], vec![f64::INFINITY])
        .unwrap();
    let r = clarabel_solve(&qp);
    assert_abs_diff_eq!(r.multipliers[0], 1.0, epsilon = 1e-6);
}

/// On random problems with independent rows (unique multipliers), our
/// multipliers equal clarabel's, row by row, sign included.
#[test]
fn multipliers_match_clarabel_duals() {
    let mut compared = 0;
    for seed in 0..40u64 {
        let mut r = rng(9000 + seed);
        let n = 3 + (seed as usize % 12);
        let mut o = GenOptions::plain(n, n / 2 + 1);
        o.bounds = seed % 2 == 0;
        o.p_eq = if seed % 3 == 0 { 0.2 } else { 0.0 };
        let (qp, _) = random_feasible(&mut r, &o);
        let reference = clarabel_solve(&qp);
        assert!(reference.solved());
        for kind in BACKENDS {
            let sol = common::solve(&qp, kind);
            assert_kkt(&qp, &sol, KKT_TOL, "multipliers");
            let mut ours = vec![0.0; reference.multipliers.len()];
            for a in &sol.active {
                ours[a.row] = a.multiplier;
                match a.side {
                    Side::Lower => assert!(a.multiplier >= -1e-9),
                    Side::Upper => assert!(a.multiplier <= 1e-9),
                    Side::Equal => {}
                }
            }
            let scale = 1.0 + common::norm_inf(&reference.multipliers);
            for (i, (a, b)) in ours.iter().zip(&reference.multipliers).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-5 * scale,
                    "seed {seed} / {}: row {i}: ours {a} vs clarabel {b}",
                    kind.name()
                );
            }
            compared += sol.active.len();
        }
    }
    assert!(compared > 50, "too few active rows compared: {compared}");
}

/// Sanity of the KKT checker itself: a wrong point or a wrong sign is caught.
#[test]
fn kkt_checker_catches_wrong_answers() {
    let qp = QpProblem::new(common::mat(&[&[1.0, 0.0], &[0.0, 1.0]]), vec![0.0, 0.0])
        .unwrap()
        .with_constraints(common::mat(&[&[1.0, 1.0]]), vec![2.0], vec![f64::INFINITY])
        .unwrap();
    let mut sol = common::solve(&qp, qp_core::BackendKind::Cholesky);
    assert!(kkt(&qp, &sol).max() < 1e-12);
    sol.active[0].multiplier = -1.0;
    assert!(kkt(&qp, &sol).sign > 0.1);
    sol.active[0].multiplier = 1.0;
    sol.x[0] += 0.1;
    assert!(kkt(&qp, &sol).stationarity > 0.01);
    sol.x[0] -= 0.2;
    assert!(kkt(&qp, &sol).primal > 0.01);
}

/// Cases on which the first reference stopped short and the second one
/// decided (counted and printed, never skipped).
static SECOND_REFERENCE: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// A semidefinite QP from a case: the rows of [`Case::problem`], `H = B B'`
/// with `B` of `n x r` for a rank `r < n` drawn from the case (`H = 0`, an
/// LP, for `r = 0`), a random `g`, and a finite box around the feasible
/// point, so that the QP is bounded.
fn semidefinite_problem(c: &Case) -> QpProblem {
    use rand::Rng;
    let (qp, x_feas) = c.problem();
    let n = qp.n();
    let mut r = rng(c.seed ^ 0x5eed_0001);
    let rank = c.flags as usize % n;
    let b: Vec<f64> = (0..n * rank).map(|_| common::normal(&mut r)).collect();
    let mut h = qp_core::RowMatrix::zeros(n, n);
    for i in 0..n {
        for j in 0..n {
            h.row_mut(i)[j] = (0..rank).map(|k| b[i * rank + k] * b[j * rank + k]).sum();
        }
    }
    let g: Vec<f64> = (0..n).map(|_| common::normal(&mut r)).collect();
    let lo: Vec<f64> = x_feas.iter().map(|x| x - r.gen_range(0.5..1.5)).collect();
    let hi: Vec<f64> = x_feas.iter().map(|x| x + r.gen_range(0.5..1.5)).collect();
    QpProblem::new(h, g)
        .unwrap()
        .with_constraints(qp.a().clone(), qp.lb().to_vec(), qp.ub().to_vec())
        .unwrap()
        .with_bounds(Some(lo), Some(hi))
        .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..config(0x51ed_0007) })]

    /// Semidefinite `H` (proximal-point outer iterations): every backend's
    /// answer is a KKT point of the QP itself with clarabel's objective.
    #[test]
    fn semidefinite_h_is_kkt_and_matches_clarabel(c in case()) {
        let qp = semidefinite_problem(&c);
        let mut reference = clarabel_solve(&qp);
        if !reference.solved() {
            let count = SECOND_REFERENCE.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            eprintln!("clarabel {:?} on {c:?}: second reference (case {count})", reference.status);
            reference = common::clarabel_solve_second(&qp);
        }
        prop_assert!(reference.solved(), "both references failed on {:?}: {:?}", c, reference.status);
        for kind in BACKENDS {
            let sol = QpSolver::new(&qp, kind).unwrap().solve().clone();
            let what = format!("{c:?} / {}", kind.name());
            prop_assert_eq!(sol.status, Status::Optimal, "{}: {:?}", what, sol);
            assert_kkt(&qp, &sol, KKT_TOL, &what);
            prop_assert!(
                (sol.objective - reference.objective).abs()
                    <= obj_tol(reference.objective, OBJ_REL),
                "{}: objective {} vs clarabel {}", what, sol.objective, reference.objective
            );
        }
    }
}
