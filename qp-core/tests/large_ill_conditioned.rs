//! Larger problems (n = 60..140, m = 2n rows plus bounds on every variable,
//! equalities, duplicated and dependent rows), half with cond(H) = 1e8,
//! against clarabel: every backend, exact mode, KKT at 1e-7 and the
//! objective to 1e-6 relative.
//!
//! Known weakness, not a failure: at cond(H) = 1e8 the dual phase 1 loses
//! its way on these and the elastic phase 1 finds the start instead, so
//! those cold solves take a few hundred milliseconds.

mod common;
use common::*;
use qp_core::{Mode, QpSolver, Status};

#[test]
fn large_problems_match_clarabel() {
    let mut failures = Vec::new();
    for seed in 0..20u64 {
        let mut r = rng(9000 + seed);
        let n = 60 + (seed as usize % 5) * 20;
        let mut o = GenOptions::plain(n, 2 * n);
        o.p_eq = 0.15;
        o.p_dup = 0.05;
        o.p_dep = 0.05;
        o.p_tight = 0.3;
        o.bounds = true;
        o.cond = if seed % 2 == 0 { 1e8 } else { 1e4 };
        let (p, _) = random_feasible(&mut r, &o);
        let reference = clarabel_solve(&p);
        assert!(
            reference.solved(),
            "seed {seed}: clarabel {:?}",
            reference.status
        );
        for kind in BACKENDS {
            let mut s = QpSolver::new(&p, kind).unwrap();
            let sol = s.solve().clone();
            let k = kkt(&p, &sol);
            let ok = sol.status == Status::Optimal
                && k.max() <= 1e-7
                && (sol.objective - reference.objective).abs()
                    <= obj_tol(reference.objective, 1e-6);
            if !ok {
                failures.push(format!(
                    "seed {seed} n {n} {kind:?}: {:?} {k:?}",
                    sol.status
                ));
            }
            s.settings.mode = Mode::AddOnly;
            assert_ne!(s.solve().status, Status::Infeasible, "seed {seed} {kind:?}");
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
