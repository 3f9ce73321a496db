//! The three backends give the same answer on the same problems; a warm
//! start from an answer's working set and point gives it back at once.

mod common;

use common::{assert_kkt, norm_inf, random_feasible, rng, GenOptions, BACKENDS};
use qp_core::{Mode, QpProblem, QpSolver, Settings, Solution, Status};
use rand::Rng;

/// Seeded random problems: plain, with equalities, with bounds, with
/// duplicated rows, sizes 1..30.
fn problems() -> Vec<(QpProblem, Vec<f64>, String)> {
    let mut out = Vec::new();
    for seed in 0..60u64 {
        let mut r = rng(2000 + seed);
        let n = r.gen_range(1..=30);
        let m = r.gen_range(0..=3 * n);
        let mut o = GenOptions::plain(n, m);
        o.p_eq = if seed % 3 == 0 { 0.15 } else { 0.0 };
        o.bounds = seed % 2 == 0;
        o.p_dup = if seed % 5 == 0 { 0.1 } else { 0.0 };
        o.cond = [10.0, 1e3, 1e5][seed as usize % 3];
        let (p, x) = random_feasible(&mut r, &o);
        out.push((p, x, format!("seed {seed} (n {n}, m {m})")));
    }
    out
}

fn same_x(a: &Solution, b: &Solution, tol: f64) -> bool {
    let scale = 1.0 + norm_inf(&a.x);
    a.x.len() == b.x.len()
        && a.x
            .iter()
            .zip(&b.x)
            .all(|(u, v)| (u - v).abs() <= tol * scale)
}

fn same_objective(a: &Solution, b: &Solution, tol: f64) -> bool {
    (a.objective - b.objective).abs() <= tol * (1.0 + a.objective.abs())
}

#[test]
fn backends_give_the_same_answer_exact_mode() {
    let mut failures = Vec::new();
    for (p, x_feas, name) in problems() {
        let answers: Vec<Solution> = BACKENDS.iter().map(|&k| common::solve(&p, k)).collect();
        for (k, sol) in BACKENDS.iter().zip(&answers) {
            assert_eq!(sol.status, Status::Optimal, "{name} / {}", k.name());
            assert_kkt(&p, sol, 1e-7, &format!("{name} / {}", k.name()));
        }
        // Warm from x_feas with no working set: the same answer again.
        let warm: Vec<Solution> = BACKENDS
            .iter()
            .map(|&k| {
                QpSolver::new(&p, k)
                    .unwrap()
                    .solve_warm(&x_feas, &[])
                    .unwrap()
                    .clone()
            })
            .collect();
        for (i, (a, w)) in answers.iter().zip(&warm).enumerate() {
            let other = &answers[0];
            for (b, what) in [(other, "vs cholesky"), (w, "warm vs cold")] {
                if !same_x(a, b, 1e-8) || !same_objective(a, b, 1e-8) {
                    failures.push(format!(
                        "{name} / {} {what}: x {:?} vs {:?}, objective {} vs {}",
                        BACKENDS[i].name(),
                        a.x,
                        b.x,
                        a.objective,
                        b.objective
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Add-only from the same start follows the same path in exact arithmetic:
/// on non-degenerate problems the backends agree on it too.
#[test]
fn backends_agree_in_add_only_mode() {
    let mut failures = Vec::new();
    for (p, x_feas, name) in problems() {
        let answers: Vec<Solution> = BACKENDS
            .iter()
            .map(|&k| {
                let mut s = QpSolver::new(&p, k).unwrap();
                s.settings.mode = Mode::AddOnly;
                s.solve_warm(&x_feas, &[]).unwrap().clone()
            })
            .collect();
        for (i, a) in answers.iter().enumerate().skip(1) {
            if !same_x(a, &answers[0], 1e-8) || a.active.len() != answers[0].active.len() {
                failures.push(format!(
                    "{name} / {}: add-only answer differs from cholesky's",
                    BACKENDS[i].name()
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Warm start with the previous answer's `warm_start_set()` and `x`: the
/// same answer in one or two iterations.
#[test]
fn warm_start_from_the_answer_is_immediate() {
    let mut failures = Vec::new();
    for (p, _, name) in problems() {
        for kind in BACKENDS {
            let mut s = QpSolver::new(&p, kind).unwrap();
            let cold = s.solve().clone();
            let set = cold.warm_start_set(1e-9);
            let again = s.solve_warm(&cold.x, &set).unwrap().clone();
            if again.status != Status::Optimal
                || !same_x(&again, &cold, 1e-8)
                || !same_objective(&again, &cold, 1e-10)
                || again.iterations > 2
            {
                failures.push(format!(
                    "{name} / {}: {:?} after {} iterations (cold {} iterations)",
                    kind.name(),
                    again.status,
                    again.iterations,
                    cold.iterations
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The MPC use: a sequence of QPs in which only `g` changes (so the last
/// answer stays feasible). Each warm-started answer equals the cold answer
/// of the same QP, for every backend, and the backends agree.
#[test]
fn warm_started_sequence_with_changing_cost() {
    for seed in 0..8u64 {
        let mut r = rng(3000 + seed);
        let n = 4 + 3 * seed as usize;
        let mut o = GenOptions::plain(n, 2 * n);
        o.bounds = true;
        o.p_eq = 0.1;
        let (p, _) = random_feasible(&mut r, &o);
        let g0 = p.g().to_vec();
        let mut solvers: Vec<QpSolver> = BACKENDS
            .iter()
            .map(|&k| QpSolver::new(&p, k).unwrap())
            .collect();
        let mut last: Vec<Solution> = solvers.iter_mut().map(|s| s.solve().clone()).collect();
        let mut total_warm = 0;
        let mut total_cold = 0;
        for step in 0..10 {
            let g: Vec<f64> = g0
                .iter()
                .map(|v| v * (1.0 + 0.05 * common::normal(&mut r)) + 0.1 * common::normal(&mut r))
                .collect();
            let pk = QpProblem::new(p.h().clone(), g.clone())
                .unwrap()
                .with_constraints(p.a().clone(), p.lb().to_vec(), p.ub().to_vec())
                .unwrap()
                .with_bounds(p.x_lb().map(|v| v.to_vec()), p.x_ub().map(|v| v.to_vec()))
                .unwrap();
            for (i, s) in solvers.iter_mut().enumerate() {
                let what = format!("seed {seed} step {step} / {}", BACKENDS[i].name());
                s.set_linear_cost(&g).unwrap();
                let set = last[i].warm_start_set(1e-9);
                let warm = s.solve_warm(&last[i].x, &set).unwrap().clone();
                let cold = common::solve_with(&pk, BACKENDS[i], Settings::default());
                assert_eq!(warm.status, Status::Optimal, "{what}");
                assert_kkt(&pk, &warm, 1e-7, &what);
                assert!(
                    same_x(&warm, &cold, 1e-8),
                    "{what}: warm {:?} cold {:?}",
                    warm.x,
                    cold.x
                );
                total_warm += warm.iterations;
                total_cold += cold.iterations + cold.phase1_iterations;
                last[i] = warm;
            }
            assert!(same_x(&last[1], &last[0], 1e-8) && same_x(&last[2], &last[0], 1e-8));
        }
        assert!(
            total_warm <= total_cold,
            "seed {seed}: warm starts took {total_warm} iterations, cold {total_cold}"
        );
    }
}

/// The exact answer with a generous explicit iteration limit equals the one
/// with the default guard; a solve with an exhausted limit reports it.
#[test]
fn iteration_limit_status_is_reported() {
    for (p, x_feas, name) in problems().into_iter().take(20) {
        for kind in BACKENDS {
            let mut s = QpSolver::new(&p, kind).unwrap();
            let full = s.solve_warm(&x_feas, &[]).unwrap().clone();
            if full.iterations < 2 {
                continue;
            }
            s.settings.max_iter = Some(full.iterations - 1);
            let cut = s.solve_warm(&x_feas, &[]).unwrap().clone();
            assert_eq!(
                cut.status,
                Status::IterationLimit,
                "{name} / {}",
                kind.name()
            );
            assert_eq!(cut.iterations, full.iterations - 1);
            s.settings.max_iter = Some(full.iterations + 100);
            let again = s.solve_warm(&x_feas, &[]).unwrap().clone();
            assert_eq!(again.status, Status::Optimal);
            assert!(same_x(&again, &full, 1e-12), "{name} / {}", kind.name());
        }
    }
}

#[test]
fn one_shot_solver_gives_the_backends_answer() {
    // `QpSolver::for_one_shot` (cholesky whose rows form G part way through
    // a long solve) and `solve_qp` against the cholesky backend.
    let mut failures = Vec::new();
    for (p, _, name) in problems() {
        let reference = common::solve(&p, BACKENDS[0]);
        let one_shot = QpSolver::for_one_shot(&p).unwrap().solve().clone();
        let via_fn = qp_core::solve_qp(&p, &Settings::default()).unwrap();
        for (sol, what) in [(&one_shot, "for_one_shot"), (&via_fn, "solve_qp")] {
            assert_eq!(sol.status, Status::Optimal, "{name} / {what}");
            assert_kkt(&p, sol, 1e-7, &format!("{name} / {what}"));
            if !same_x(&reference, sol, 1e-8) || !same_objective(&reference, sol, 1e-8) {
                failures.push(format!(
                    "{name} / {what}: x {:?} vs {:?}",
                    sol.x, reference.x
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
