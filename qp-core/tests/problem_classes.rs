//! The problem classes of the public MPC benchmark set and of a user's MPC
//! loop: zero rows with bounds that are zero up to rounding, semidefinite
//! and unbounded QPs, warm starts whose point the new bounds made
//! infeasible, and infeasibility answered with a Farkas certificate.

mod common;

use common::{clarabel_solve, kkt, mat, random_infeasible, rng, GenOptions, BACKENDS};
use qp_core::{QpProblem, QpSolver, RowMatrix, Side, Solution, Start, Status};

const INF: f64 = f64::INFINITY;

#[test]
fn zero_rows_with_bounds_zero_up_to_rounding_are_feasible() {
    // min 1/2 ||x||^2 - x1 - x2 s.t. x1 + x2 <= 1, and zero rows with
    // upper bounds -2.8e-17 and -6.9e-18 and a lower bound 3e-17 (as in
    // the LIPMWALK problems): 0 <= b holds within any tolerance.
    let a = mat(&[&[1.0, 1.0], &[0.0, 0.0], &[0.0, 0.0], &[0.0, 0.0]]);
    let qp = QpProblem::new(mat(&[&[1.0, 0.0], &[0.0, 1.0]]), vec![-1.0, -1.0])
        .unwrap()
        .with_constraints(
            a.clone(),
            vec![-INF, -INF, -INF, 3e-17],
            vec![1.0, -2.8e-17, -6.9e-18, INF],
        )
        .unwrap();
    for kind in BACKENDS {
        let mut s = QpSolver::new(&qp, kind).unwrap();
        let sol = s.solve().clone();
        assert_eq!(sol.status, Status::Optimal, "{kind:?}: {sol:?}");
        assert!((sol.x[0] - 0.5).abs() < 1e-12 && (sol.x[1] - 0.5).abs() < 1e-12);
        // Its own answer is accepted back as a warm start.
        let again = s.solve_warm(&sol.x, &sol.warm_start_set(1e-9)).unwrap();
        assert_eq!((again.status, again.start), (Status::Optimal, Start::Warm));
    }
    // A zero row whose bound excludes 0 by more than the tolerance.
    let bad = QpProblem::new(mat(&[&[1.0, 0.0], &[0.0, 1.0]]), vec![-1.0, -1.0])
        .unwrap()
        .with_constraints(a, vec![-INF, -INF, -INF, 0.0], vec![1.0, -1e-6, 0.0, INF])
        .unwrap();
    for kind in BACKENDS {
        let sol = QpSolver::new(&bad, kind).unwrap().solve().clone();
        assert_eq!(sol.status, Status::Infeasible, "{kind:?}");
    }
}

fn diag(d: &[f64]) -> RowMatrix {
    let n = d.len();
    let mut h = RowMatrix::zeros(n, n);
    for (i, &v) in d.iter().enumerate() {
        h.row_mut(i)[i] = v;
    }
    h
}

#[test]
fn semidefinite_and_linear_problems_are_solved() {
    // An LP: min -x1 - 2 x2 s.t. x1 + x2 <= 1, 0 <= x <= 0.7: x = (0.3,
    // 0.7), objective -1.7.
    let lp = QpProblem::new(diag(&[0.0, 0.0]), vec![-1.0, -2.0])
        .unwrap()
        .with_constraints(mat(&[&[1.0, 1.0]]), vec![-INF], vec![1.0])
        .unwrap()
        .with_bounds(Some(vec![0.0; 2]), Some(vec![0.7; 2]))
        .unwrap();
    // Rank one with a free direction that the rows bound: min 1/2 (x1 -
    // x2)^2 - x1 s.t. x1 + x2 <= 2, x2 <= 0.5: x = (1.5, 0.5), objective
    // 0.5 - 1.5 = -1.
    let rank1 = QpProblem::new(mat(&[&[1.0, -1.0], &[-1.0, 1.0]]), vec![-1.0, 0.0])
        .unwrap()
        .with_constraints(
            mat(&[&[1.0, 1.0], &[0.0, 1.0]]),
            vec![-INF, -INF],
            vec![2.0, 0.5],
        )
        .unwrap();
    for (what, qp, x, f) in [
        ("LP", &lp, [0.3, 0.7], -1.7),
        ("rank one", &rank1, [1.5, 0.5], -1.0),
    ] {
        for kind in BACKENDS {
            let mut s = QpSolver::new(qp, kind).unwrap();
            let sol = s.solve().clone();
            assert_eq!(sol.status, Status::Optimal, "{what} {kind:?}: {sol:?}");
            let k = kkt(qp, &sol);
            assert!(k.max() <= 1e-10 && k.sides_ok, "{what} {kind:?}: {k:?}");
            assert!(
                (sol.objective - f).abs() <= 1e-10,
                "{what} {kind:?}: {}",
                sol.objective
            );
            for (a, b) in sol.x.iter().zip(x) {
                assert!((a - b).abs() <= 1e-9, "{what} {kind:?}: {:?}", sol.x);
            }
        }
    }
}

#[test]
fn unbounded_problems_are_reported() {
    // min 1/2 x2^2 - x1 - x3 s.t. x2 <= 1, x1 - x3 = 0: along d = (1, 0,
    // 1) every row holds, H d = 0 and g'd = -2.
    let qp = QpProblem::new(diag(&[0.0, 1.0, 0.0]), vec![-1.0, 0.0, -1.0])
        .unwrap()
        .with_constraints(
            mat(&[&[0.0, 1.0, 0.0], &[1.0, 0.0, -1.0]]),
            vec![-INF, 0.0],
            vec![1.0, 0.0],
        )
        .unwrap();
    for kind in BACKENDS {
        let mut s = QpSolver::new(&qp, kind).unwrap();
        let sol = s.solve();
        assert_eq!(sol.status, Status::Unbounded, "{kind:?}: {sol:?}");
        assert!(sol.x.is_empty() && sol.objective == f64::NEG_INFINITY);
        // Bounded once x1 <= 2: the answer x = (2, 0, 2), objective -4.
        let bounded = qp
            .clone()
            .with_bounds(Some(vec![-INF; 3]), Some(vec![2.0, INF, INF]))
            .unwrap();
        let sol = QpSolver::new(&bounded, kind).unwrap().solve().clone();
        assert_eq!(sol.status, Status::Optimal, "{kind:?}: {sol:?}");
        assert!(
            (sol.objective + 4.0).abs() <= 1e-9,
            "{kind:?}: {}",
            sol.objective
        );
    }
}

/// The condensed MPC of a double integrator (`p' = v`, `v' = u`, `dt =
/// 0.1`), horizon `N`: `min sum_k 1/2 (x_k'Q x_k + r u_k^2)` in `u_0..N-1`
/// with `|u| <= 1` (variable bounds) and `-0.1 <= p_k <= 10`, `|v_k| <= 1`
/// (rows) for `k = 1..N`. Returns `H`, the rows, and closures for `g` and
/// the row bounds from the state.
struct DoubleIntegrator {
    n: usize,
    /// `x_k = A^k x0 + Phi_k u`: `Phi` rows (2 per k), and `A^k`.
    phi: Vec<Vec<f64>>,
    ak: Vec<[[f64; 2]; 2]>,
    q: [f64; 2],
}

impl DoubleIntegrator {
    fn new(n: usize) -> Self {
        let a = [[1.0, 0.1], [0.0, 1.0]];
        let b = [0.005, 0.1];
        let mut ak = vec![[[1.0, 0.0], [0.0, 1.0]]];
        for k in 0..n {
            let p = ak[k];
            ak.push([
                [
                    p[0][0] * a[0][0] + p[0][1] * a[1][0],
                    p[0][0] * a[0][1] + p[0][1] * a[1][1],
                ],
                [
                    p[1][0] * a[0][0] + p[1][1] * a[1][0],
                    p[1][0] * a[0][1] + p[1][1] * a[1][1],
                ],
            ]);
        }
        // Phi_k[:, j] = A^{k-1-j} B for j < k.
        let mut phi = Vec::new();
        for k in 1..=n {
            for comp in 0..2 {
                let mut row = vec![0.0; n];
                for (j, r) in row.iter_mut().enumerate().take(k) {
                    let m = ak[k - 1 - j];
                    *r = m[comp][0] * b[0] + m[comp][1] * b[1];
                }
                phi.push(row);
            }
        }
        DoubleIntegrator {
            n,
            phi,
            ak,
            q: [10.0, 1.0],
        }
    }

    fn free(&self, k: usize, x0: [f64; 2]) -> [f64; 2] {
        let m = self.ak[k];
        [
            m[0][0] * x0[0] + m[0][1] * x0[1],
            m[1][0] * x0[0] + m[1][1] * x0[1],
        ]
    }

    fn hessian(&self) -> RowMatrix {
        let n = self.n;
        let mut h = RowMatrix::zeros(n, n);
        for i in 0..n {
            h.row_mut(i)[i] = 0.1;
        }
        for (r, row) in self.phi.iter().enumerate() {
            let w = self.q[r % 2];
            for i in 0..n {
                for j in 0..n {
                    h.row_mut(i)[j] += w * row[i] * row[j];
                }
            }
        }
        h
    }

    fn cost(&self, x0: [f64; 2]) -> Vec<f64> {
        let mut g = vec![0.0; self.n];
        for (r, row) in self.phi.iter().enumerate() {
            let f = self.free(r / 2 + 1, x0)[r % 2] * self.q[r % 2];
            for (gi, &p) in g.iter_mut().zip(row) {
                *gi += f * p;
            }
        }
        g
    }

    fn bounds(&self, x0: [f64; 2]) -> (Vec<f64>, Vec<f64>) {
        let (mut lb, mut ub) = (Vec::new(), Vec::new());
        for r in 0..self.phi.len() {
            let f = self.free(r / 2 + 1, x0)[r % 2];
            let (lo, hi) = if r % 2 == 0 {
                (-0.1, 10.0)
            } else {
                (-1.0, 1.0)
            };
            lb.push(lo - f);
            ub.push(hi - f);
        }
        (lb, ub)
    }

    fn problem(&self, x0: [f64; 2]) -> QpProblem {
        let (lb, ub) = self.bounds(x0);
        let a = RowMatrix::from_row_major(
            self.phi.len(),
            self.n,
            self.phi.iter().flatten().copied().collect(),
        )
        .unwrap();
        QpProblem::new(self.hessian(), self.cost(x0))
            .unwrap()
            .with_constraints(a, lb, ub)
            .unwrap()
            .with_bounds(Some(vec![-1.0; self.n]), Some(vec![1.0; self.n]))
            .unwrap()
    }

    fn step(&self, x: [f64; 2], u: f64) -> [f64; 2] {
        [x[0] + 0.1 * x[1] + 0.005 * u, x[1] + 0.1 * u]
    }
}

/// The horizon answer shifted by one sample (the last input repeated) and
/// its working set shifted with it: what an MPC loop warm-starts from.
fn shifted(sol: &Solution, n: usize) -> (Vec<f64>, Vec<(usize, Side)>) {
    let mut x: Vec<f64> = sol.x[1..].to_vec();
    x.push(sol.x[n - 1]);
    let rows = 2 * n;
    let mut warm = Vec::new();
    for a in &sol.active {
        if a.row < rows {
            if a.row >= 2 {
                warm.push((a.row - 2, a.side));
            }
        } else if a.row > rows {
            warm.push((a.row - 1, a.side));
        }
    }
    (x, warm)
}

#[test]
fn mpc_warm_starts_from_points_the_new_bounds_made_infeasible() {
    let n = 30;
    let di = DoubleIntegrator::new(n);
    let mut state = [5.0, 0.0];
    for kind in BACKENDS {
        let mut s = QpSolver::new(&di.problem(state), kind).unwrap();
        let mut prev = s.solve().clone();
        assert_eq!(prev.status, Status::Optimal);
        let (mut repaired, mut warm_used, mut from_set, mut unconstrained) = (0, 0, 0, 0);
        state = [5.0, 0.0];
        for tick in 0..99 {
            state = di.step(state, prev.x[0]);
            s.set_linear_cost(&di.cost(state)).unwrap();
            let (lb, ub) = di.bounds(state);
            s.set_bounds(&lb, &ub).unwrap();
            let qp = di.problem(state);
            let cold = QpSolver::new(&qp, kind).unwrap().solve().clone();
            // Last tick's answer as it is (the simplest pattern), then the
            // shifted horizon with its shifted working set.
            let (x0, warm) = shifted(&prev, n);
            let plain = s
                .solve_warm(&prev.x, &prev.warm_start_set(1e-9))
                .unwrap()
                .clone();
            let sol = s.solve_warm(&x0, &warm).unwrap().clone();
            for (how, sol) in [("as it is", &plain), ("shifted", &sol)] {
                assert_eq!(sol.status, Status::Optimal, "{kind:?} tick {tick} {how}");
                match sol.start {
                    Start::Repaired => repaired += 1,
                    Start::Warm => warm_used += 1,
                    // The minimiser on the warm rows is feasible: the start.
                    Start::WarmSet => from_set += 1,
                    // The unconstrained minimiser is feasible: taken at once.
                    Start::Cold => {
                        assert!(sol.active.is_empty(), "{kind:?} tick {tick} {how}");
                        unconstrained += 1;
                    }
                    other => panic!("{other:?}"),
                }
                // The same optimum as a cold solve of the same QP.
                assert!(
                    (sol.objective - cold.objective).abs() <= 1e-9 * (1.0 + cold.objective.abs()),
                    "{kind:?} tick {tick} {how}: {} vs {}",
                    sol.objective,
                    cold.objective
                );
                let k = kkt(&qp, sol);
                assert!(
                    k.max() <= 1e-9 && k.sides_ok,
                    "{kind:?} tick {tick} {how}: {k:?}"
                );
            }
            prev = sol;
        }
        // The state bounds move with the state: some shifted points are
        // infeasible, most are not, and mostly the working set holds; at
        // the end no row is active.
        assert!(
            repaired > 0 && warm_used > 0 && from_set > 0 && unconstrained > 0,
            "{kind:?}: {repaired} repaired, {warm_used} warm, {from_set} from the set, \
             {unconstrained} unconstrained"
        );
    }
}

#[test]
fn infeasibility_comes_with_a_farkas_certificate() {
    let mut certified = 0;
    let mut total = 0;
    for seed in 0..60u64 {
        let n = 2 + (seed as usize % 12);
        let mut o = GenOptions::plain(n, n + seed as usize % 7);
        o.bounds = seed % 3 == 0;
        let qp = random_infeasible(&mut rng(seed), &o);
        if !clarabel_solve(&qp).infeasible() {
            continue;
        }
        for kind in BACKENDS {
            let sol = QpSolver::new(&qp, kind).unwrap().solve().clone();
            assert_eq!(sol.status, Status::Infeasible, "seed {seed} {kind:?}");
            total += 1;
            if sol.certificate.is_empty() {
                continue;
            }
            certified += 1;
            // sum y_i a_i = 0 and sum y_i b_i > 0, checked here.
            let f = common::farkas(&qp, &sol, &format!("seed {seed} {kind:?}"));
            let (rn, l, scale) = (f.r_norm, f.lsum, f.scale);
            assert!(rn <= 1e-9 * scale, "seed {seed} {kind:?}: |C'y| = {rn:e}");
            assert!(l > 1e-9 * scale, "seed {seed} {kind:?}: y'b = {l:e}");
        }
    }
    // The elastic fallback is the rare case.
    assert!(
        total > 60 && certified * 10 >= total * 9,
        "{certified} of {total} certified"
    );
}
