//! Allocation proof: after setup and one warm-up solve, `QpSolver::solve`,
//! `QpSolver::solve_warm` and the raw loop `active_set::Workspace::solve`
//! touch the heap not once, for every backend, in exact and add-only mode.
//!
//! A counting global allocator (`support/counting_alloc.rs`, shared with
//! lmpc-walking's `no_alloc` test) counts, per thread, the allocations made
//! while that thread's counting flag is up (tests run on parallel threads;
//! each counts only its own). With `QP_ALLOC_TRACE=1` in the environment,
//! the first allocations inside a counted region print a backtrace to
//! stderr, which names the file and line that allocated.

use qp_core::active_set::{Ldp, Settings, Workspace};
use qp_core::backend::{GramCholesky, PrecomputedGram, RangeSpace};
use qp_core::{BackendKind, Mode, QpProblem, QpSolver, RowMatrix, Side, Start, Status};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;
#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count_allocs;

/// A dense QP whose unconstrained minimiser is infeasible (phase 1 runs):
/// `H = B B' + 0.1 I`, a large `g`, rows of every kind (equalities, one- and
/// two-sided) around a known feasible point, and simple bounds on `x`.
fn hard_qp(seed: u64, n: usize, m: usize) -> QpProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let b: Vec<f64> = (0..n * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            let s: f64 = (0..n).map(|k| b[i * n + k] * b[j * n + k]).sum();
            h[i * n + j] = s + if i == j { 0.1 } else { 0.0 };
        }
    }
    let g: Vec<f64> = (0..n).map(|_| rng.gen_range(-50.0..50.0)).collect();
    let a: Vec<f64> = (0..m * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let xf: Vec<f64> = (0..n).map(|_| rng.gen_range(-0.5..0.5)).collect();
    let mut lb = vec![f64::NEG_INFINITY; m];
    let mut ub = vec![f64::INFINITY; m];
    for i in 0..m {
        let ax: f64 = (0..n).map(|j| a[i * n + j] * xf[j]).sum();
        match i % 5 {
            0 if i < n / 2 => {
                lb[i] = ax;
                ub[i] = ax;
            }
            1 => lb[i] = ax - rng.gen_range(0.0..0.3),
            2 => ub[i] = ax + rng.gen_range(0.0..0.3),
            _ => {
                lb[i] = ax - rng.gen_range(0.0..0.3);
                ub[i] = ax + rng.gen_range(0.0..0.3);
            }
        }
    }
    QpProblem::new(RowMatrix::from_row_major(n, n, h).unwrap(), g)
        .unwrap()
        .with_constraints(RowMatrix::from_row_major(m, n, a).unwrap(), lb, ub)
        .unwrap()
        .with_bounds(Some(vec![-1.0; n]), Some(vec![1.0; n]))
        .unwrap()
}

const BACKENDS: [BackendKind; 3] = [
    BackendKind::Cholesky,
    BackendKind::GramSchmidt,
    BackendKind::Gram,
];

/// Cold solves (phase 1 included) and warm solves after a change of `g`, in
/// `mode`, for one backend: every counted region must allocate nothing.
fn check_solver(kind: BackendKind, mode: Mode) {
    let n = 14;
    let qp = hard_qp(20_240_901, n, 2 * n);
    let mut solver = QpSolver::new(&qp, kind).unwrap();
    solver.settings.mode = mode;

    // Warm-up: one cold and one warm solve outside the counted region.
    let first = solver.solve().clone();
    assert_eq!(first.status, Status::Optimal, "{kind:?} {mode:?}");
    let mut warm: Vec<(usize, Side)> = Vec::with_capacity(solver.num_rows());
    first.warm_start_set_into(1e-9, &mut warm);
    solver.solve_warm(&first.x, &warm).unwrap();

    // Cold solve: phase 1 and several iterations, no allocation.
    let ((status, iters, p1), count) = count_allocs(|| {
        let s = solver.solve();
        (
            s.status,
            s.iterations + s.phase1_iterations,
            s.phase1_iterations,
        )
    });
    assert_eq!(status, Status::Optimal, "{kind:?} {mode:?}");
    assert!(p1 > 0, "{kind:?} {mode:?}: the problem must need phase 1");
    assert!(
        iters >= 4,
        "{kind:?} {mode:?}: only {iters} iterations, too easy"
    );
    assert_eq!(count, 0, "{kind:?} {mode:?}: solve allocated {count} times");

    // Warm solves over a sequence of costs: the previous answer's point and
    // working set (wrong-sign rows dropped) start the next QP.
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let g0 = qp.g().to_vec();
    let mut g = g0.clone();
    let mut x = first.x.clone();
    let mut total_iters = 0;
    for step in 0..6 {
        for (gi, g0i) in g.iter_mut().zip(&g0) {
            *gi = g0i + rng.gen_range(-20.0..20.0);
        }
        solver.set_linear_cost(&g).unwrap();
        let (res, count) = count_allocs(|| {
            let sol = solver.solution();
            sol.warm_start_set_into(1e-9, &mut warm);
            match solver.solve_warm(&x, &warm) {
                Ok(s) => Ok((s.status, s.iterations)),
                Err(e) => Err(e),
            }
        });
        let (status, iters) = res.unwrap();
        assert_eq!(status, Status::Optimal, "{kind:?} {mode:?} step {step}");
        assert_eq!(
            count, 0,
            "{kind:?} {mode:?} step {step}: solve_warm allocated {count} times"
        );
        total_iters += iters;
        x.clear();
        x.extend_from_slice(&solver.solution().x);
    }
    assert!(
        total_iters >= 6,
        "{kind:?} {mode:?}: warm solves took {total_iters} iterations in all"
    );

    // Iteration-limited solve (the report path re-solves for multipliers):
    // from the first answer, with no working set, for the original cost.
    solver.set_linear_cost(&g0).unwrap();
    solver.settings.max_iter = Some(1);
    let (status, count) = count_allocs(|| solver.solve_warm(&first.x, &[]).map(|s| s.status));
    assert_eq!(status, Ok(Status::IterationLimit), "{kind:?} {mode:?}");
    assert_eq!(count, 0, "{kind:?} {mode:?}: limited solve allocated");
    solver.settings.max_iter = None;

    // An infeasible start is not needed with the optimal working set (its
    // minimiser is the start), and is repaired without one (the dual
    // phase 1), both without allocating.
    let bad = vec![10.0; n];
    let warm: Vec<(usize, Side)> = first.active.iter().map(|a| (a.row, a.side)).collect();
    for (set, start) in [(&warm[..], Start::WarmSet), (&[][..], Start::Repaired)] {
        let (res, count) =
            count_allocs(|| solver.solve_warm(&bad, set).map(|s| (s.status, s.start)));
        assert_eq!(
            res,
            Ok((Status::Optimal, start)),
            "{kind:?} {mode:?}: infeasible x0"
        );
        assert_eq!(
            count, 0,
            "{kind:?} {mode:?}: {start:?} from an infeasible x0 allocated"
        );
    }
}

#[test]
fn no_alloc_cholesky_exact() {
    check_solver(BACKENDS[0], Mode::Exact);
}

#[test]
fn no_alloc_cholesky_add_only() {
    check_solver(BACKENDS[0], Mode::AddOnly);
}

#[test]
fn no_alloc_gram_schmidt_exact() {
    check_solver(BACKENDS[1], Mode::Exact);
}

#[test]
fn no_alloc_gram_schmidt_add_only() {
    check_solver(BACKENDS[1], Mode::AddOnly);
}

#[test]
fn no_alloc_gram_exact() {
    check_solver(BACKENDS[2], Mode::Exact);
}

#[test]
fn no_alloc_gram_add_only() {
    check_solver(BACKENDS[2], Mode::AddOnly);
}

/// The same-shape update (`QpSolver::update_matrices`) of `H` and `A`,
/// the new model's bounds and cost, then a warm solve, over a sequence of
/// models: nothing allocated, from
/// the first update on, for every backend.
#[test]
fn no_alloc_same_shape_update() {
    // n = 14: the row-by-row substitution and the Gram matrix by dots;
    // n = 70: faer's blocked substitution and product (their scratch is
    // set up by the first setup on the thread).
    for (n, kind) in [14, 70]
        .into_iter()
        .flat_map(|n| BACKENDS.into_iter().map(move |k| (n, k)))
    {
        let qp = hard_qp(7, n, 2 * n);
        let mut solver = QpSolver::new(&qp, kind).unwrap();
        let first = solver.solve().clone();
        assert_eq!(first.status, Status::Optimal, "{kind:?}");
        let mut warm: Vec<(usize, Side)> = Vec::with_capacity(solver.num_rows());
        let mut x = first.x.clone();
        for step in 0..4 {
            let next = hard_qp(100 + step, n, 2 * n);
            let (res, count) = count_allocs(|| {
                solver.update_matrices(Some(next.h()), Some(next.a()))?;
                solver.set_bounds(next.lb(), next.ub())?;
                solver.set_linear_cost(next.g())?;
                solver.solution().warm_start_set_into(1e-9, &mut warm);
                solver.solve_warm(&x, &warm).map(|s| s.status)
            });
            assert_eq!(res, Ok(Status::Optimal), "{kind:?} step {step}");
            assert_eq!(
                count, 0,
                "{kind:?} step {step}: update + solve allocated {count} times"
            );
            x.clear();
            x.extend_from_slice(&solver.solution().x);
        }
    }
}

#[test]
fn no_alloc_infeasible_detection() {
    // Phase 1 proving infeasibility: x1 + x2 >= 3 with 0 <= x <= 1.
    let h = RowMatrix::from_row_major(2, 2, vec![2.0, 0.0, 0.0, 2.0]).unwrap();
    let a = RowMatrix::from_row_major(1, 2, vec![1.0, 1.0]).unwrap();
    let qp = QpProblem::new(h, vec![1.0, -1.0])
        .unwrap()
        .with_constraints(a, vec![3.0], vec![f64::INFINITY])
        .unwrap()
        .with_bounds(Some(vec![0.0, 0.0]), Some(vec![1.0, 1.0]))
        .unwrap();
    for kind in BACKENDS {
        let mut solver = QpSolver::new(&qp, kind).unwrap();
        assert_eq!(solver.solve().status, Status::Infeasible);
        let (status, count) = count_allocs(|| solver.solve().status);
        assert_eq!(status, Status::Infeasible, "{kind:?}");
        assert_eq!(count, 0, "{kind:?}: infeasible solve allocated");
    }
}

/// The raw loop over the precomputed Gram backend: an LDP in constraint
/// space with a feasible start `s0 = M v0` far from the minimiser `-p`.
#[test]
fn no_alloc_raw_loop_precomputed_gram() {
    let common::RandomLdp {
        m: mrows,
        c,
        mut lb,
        mut ub,
        s0,
        ..
    } = common::random_ldp(4242, 40, 16, 8.0);
    let m = mrows.rows();
    lb[5] = s0[5];
    ub[5] = s0[5];
    let mut backend = GramCholesky::new(PrecomputedGram::new(&mrows));
    let mut ws = Workspace::new(m, backend.capacity());
    let ldp = Ldp {
        c: &c,
        lb: &lb,
        ub: &ub,
    };
    let warm = [(5usize, Side::Equal)];
    for mode in [Mode::Exact, Mode::AddOnly] {
        let settings = Settings {
            mode,
            ..Settings::default()
        };
        let first = ws.solve(&mut backend, &ldp, &s0, &warm, &settings).unwrap();
        assert_eq!(first.status, Status::Optimal);
        let (out, count) = count_allocs(|| ws.solve(&mut backend, &ldp, &s0, &warm, &settings));
        let out = out.unwrap();
        assert_eq!(out, first, "{mode:?}: the same solve twice differs");
        assert!(
            out.iterations >= 4,
            "{mode:?}: {} iterations",
            out.iterations
        );
        assert_eq!(
            count, 0,
            "{mode:?}: Workspace::solve allocated {count} times"
        );
        // Warm from the answer's working set, with the time budget path on.
        let sides: Vec<(usize, Side)> = ws.active().iter().map(|a| (a.row, a.side)).collect();
        let budget = Settings {
            time_budget: Some(std::time::Duration::from_secs(5)),
            ..settings
        };
        let (out, count) = count_allocs(|| ws.solve(&mut backend, &ldp, &s0, &sides, &budget));
        assert_eq!(out.unwrap().status, Status::Optimal);
        assert_eq!(count, 0, "{mode:?}: warm Workspace::solve allocated");
        // The answer is feasible.
        for (j, &s) in ws.row_values().iter().enumerate() {
            assert!(s >= lb[j] - 1e-8 && s <= ub[j] + 1e-8, "row {j}: {s}");
        }
        // From the working set's minimiser (the answer), and refused from
        // row 5's alone (it misses other rows: the minimiser `-p` is far).
        let (out, count) = count_allocs(|| ws.solve_from_set(&mut backend, &ldp, &sides, &budget));
        assert_eq!(out.unwrap().status, Status::Optimal);
        assert_eq!(count, 0, "{mode:?}: Workspace::solve_from_set allocated");
        let (out, count) = count_allocs(|| ws.solve_from_set(&mut backend, &ldp, &warm, &budget));
        assert!(out.is_err(), "{mode:?}: {out:?}");
        assert_eq!(count, 0, "{mode:?}: a refused solve_from_set allocated");
    }
}
