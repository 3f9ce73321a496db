//! Problems shaped like the dense Maros-Meszaros DUAL1-4 set (n = 75..111,
//! one equality `sum x = 1`, `0 <= x <= 1`, dense positive definite H with
//! condition number 1e2..1e6): every backend, cold, against clarabel.

mod common;
use common::*;
use qp_core::{QpProblem, QpSolver, RowMatrix, Status};

#[test]
fn dual_like_problems_match_clarabel() {
    for seed in 0..12u64 {
        let mut r = rng(777 + seed);
        let n = [75usize, 85, 96, 111][seed as usize % 4];
        let cond = [1e2, 1e4, 1e6][seed as usize % 3];
        let h = spd(&mut r, n, cond, 1.0);
        let g: Vec<f64> = (0..n).map(|_| normal(&mut r)).collect();
        let a = RowMatrix::from_row_major(1, n, vec![1.0; n]).unwrap();
        let p = QpProblem::new(h, g)
            .unwrap()
            .with_constraints(a, vec![1.0], vec![1.0])
            .unwrap()
            .with_bounds(Some(vec![0.0; n]), Some(vec![1.0; n]))
            .unwrap();
        let reference = clarabel_solve(&p);
        assert!(
            reference.solved(),
            "seed {seed}: clarabel {:?}",
            reference.status
        );
        for kind in BACKENDS {
            let mut s = QpSolver::new(&p, kind).unwrap();
            let sol = s.solve().clone();
            let what = format!("seed {seed} n {n} cond {cond:e} {}", kind.name());
            assert_eq!(sol.status, Status::Optimal, "{what}");
            assert_kkt(&p, &sol, 1e-7, &what);
            assert!(
                (sol.objective - reference.objective).abs() <= obj_tol(reference.objective, 1e-6),
                "{what}: objective {} vs clarabel {}",
                sol.objective,
                reference.objective
            );
            // The dual phase 1 ends at the optimum: the primal loop confirms
            // it in one iteration.
            assert!(sol.iterations <= 2, "{what}: {} iterations", sol.iterations);
        }
    }
}
