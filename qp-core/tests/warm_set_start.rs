//! The loop's start from the minimiser on the warm rows
//! (`Workspace::solve_from_set`): taken when that point satisfies every
//! row, refused (naming a violated row, leaving nothing behind) when it
//! does not.

use qp_core::active_set::{Ldp, Settings, Side, StartError, Workspace};
use qp_core::backend::{GramCholesky, GramSchmidt, PrecomputedGram, RangeSpace};
use qp_core::Status;

mod common;
use common::{dense_solve, dot, random_ldp, RandomLdp as Case};

fn case(seed: u64) -> Case {
    random_ldp(seed, 30, 12, 6.0)
}

impl Case {
    fn ldp(&self) -> Ldp<'_> {
        Ldp {
            c: &self.c,
            lb: &self.lb,
            ub: &self.ub,
        }
    }

    fn bound(&self, row: usize, side: Side) -> f64 {
        match side {
            Side::Lower | Side::Equal => self.lb[row],
            Side::Upper => self.ub[row],
        }
    }

    /// The row values at the minimiser on the rows `warm` (independent
    /// ones), formed independently of the backends: `v = -p + M_W' lam`
    /// with `(M_W M_W') lam = b_W + M_W p`.
    fn minimiser_rows(&self, warm: &[(usize, Side)]) -> Vec<f64> {
        let row = |i: usize| self.m.row(i);
        let g: Vec<f64> = warm
            .iter()
            .flat_map(|&(i, _)| warm.iter().map(move |&(j, _)| dot(row(i), row(j))))
            .collect();
        let r: Vec<f64> = warm
            .iter()
            .map(|&(i, side)| self.bound(i, side) + dot(row(i), &self.p))
            .collect();
        let lam = dense_solve(&g, &r);
        let mut v: Vec<f64> = self.p.iter().map(|x| -x).collect();
        for (&(i, _), l) in warm.iter().zip(&lam) {
            for (vj, mij) in v.iter_mut().zip(row(i)) {
                *vj += l * mij;
            }
        }
        (0..self.m.rows()).map(|i| dot(row(i), &v)).collect()
    }
}

fn optimum<B: RangeSpace>(case: &Case, mut backend: B) -> (Vec<(usize, Side)>, Vec<f64>) {
    let mut ws = Workspace::new(case.m.rows(), backend.capacity());
    let out = ws
        .solve(
            &mut backend,
            &case.ldp(),
            &case.s0,
            &[],
            &Settings::default(),
        )
        .unwrap();
    assert_eq!(out.status, Status::Optimal);
    assert!(out.iterations >= 3, "{} iterations", out.iterations);
    let set = ws.active().iter().map(|a| (a.row, a.side)).collect();
    (set, ws.row_values().to_vec())
}

fn cholesky(case: &Case) -> GramCholesky<PrecomputedGram> {
    GramCholesky::new(PrecomputedGram::new(&case.m))
}

#[test]
fn the_optimal_working_set_starts_at_the_answer() {
    for seed in 0..6 {
        let case = case(seed);
        let (set, want) = optimum(&case, cholesky(&case));
        let check = |name: &str, ws: &Workspace, iterations: usize| {
            assert_eq!(iterations, 1, "{name} seed {seed}");
            let got: Vec<(usize, Side)> = ws.active().iter().map(|a| (a.row, a.side)).collect();
            assert_eq!(got, set, "{name} seed {seed}");
            for (j, (a, b)) in ws.row_values().iter().zip(&want).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-11,
                    "{name} seed {seed} row {j}: {a} vs {b}"
                );
            }
        };
        // Each backend, then again with a limit of no iterations, which
        // does not stop the first: it finds the point.
        let limited = Settings {
            max_iter: Some(0),
            ..Settings::default()
        };
        let (mut chol, mut gs) = (cholesky(&case), GramSchmidt::new(case.m.clone()));
        let backends: [(&str, &mut dyn RangeSpace); 2] =
            [("cholesky", &mut chol), ("gram-schmidt", &mut gs)];
        for (name, b) in backends {
            let mut ws = Workspace::new(case.m.rows(), b.capacity());
            for (how, settings) in [("", Settings::default()), (" limited", limited)] {
                let out = ws.solve_from_set(b, &case.ldp(), &set, &settings).unwrap();
                assert_eq!(out.status, Status::Optimal, "{name}{how} seed {seed}");
                check(&format!("{name}{how}"), &ws, out.iterations);
            }
        }
    }
}

#[test]
fn a_minimiser_that_violates_a_row_is_refused_and_leaves_nothing_behind() {
    let mut refused = 0;
    for seed in 0..6 {
        let case = case(seed);
        let (set, want) = optimum(&case, cholesky(&case));
        // The optimal set less its first row: the minimiser on the rest
        // moves past some row, or is another answer's start.
        for drop in 0..set.len() {
            let warm: Vec<(usize, Side)> = set
                .iter()
                .enumerate()
                .filter(|&(q, _)| q != drop)
                .map(|(_, &a)| a)
                .collect();
            let mut b = cholesky(&case);
            let mut ws = Workspace::new(case.m.rows(), b.capacity());
            ws.set_keep_factor(true);
            let tol = Settings::default().feas_tol;
            let at = case.minimiser_rows(&warm);
            match ws.solve_from_set(&mut b, &case.ldp(), &warm, &Settings::default()) {
                Err(StartError::InfeasibleStart { row, violation }) => {
                    refused += 1;
                    // The row named is violated there, by what is said.
                    let v = at[row];
                    let viol = (case.lb[row] - v).max(v - case.ub[row]);
                    assert!(
                        viol > tol * (1.0 + v.abs()),
                        "seed {seed} row {row}: {viol}"
                    );
                    assert!(
                        (viol - violation).abs() <= 1e-9 * (1.0 + viol.abs()),
                        "seed {seed} row {row}: {viol} vs {violation}"
                    );
                    assert!(ws.active().is_empty());
                    // Nothing of the warm rows stays in the workspace: a
                    // cold solve from s0 ends at the answer.
                    let out = ws
                        .solve(&mut b, &case.ldp(), &case.s0, &[], &Settings::default())
                        .unwrap();
                    assert_eq!(out.status, Status::Optimal);
                    for (j, (a, b)) in ws.row_values().iter().zip(&want).enumerate() {
                        assert!((a - b).abs() <= 1e-10, "seed {seed} row {j}: {a} vs {b}");
                    }
                    // Refused again, the warm rows stay factored, and the
                    // start from s0 with them ends at the answer.
                    let again = ws.solve_from_set(&mut b, &case.ldp(), &warm, &Settings::default());
                    match again {
                        Err(StartError::InfeasibleStart {
                            row: r,
                            violation: w,
                        }) => {
                            assert_eq!(r, row, "seed {seed} drop {drop}");
                            assert!((w - violation).abs() <= 1e-9 * (1.0 + w.abs()));
                        }
                        other => panic!("seed {seed} drop {drop}: {other:?}"),
                    }
                    assert_eq!(b.working_rows().len(), warm.len());
                    let out = ws
                        .solve(&mut b, &case.ldp(), &case.s0, &warm, &Settings::default())
                        .unwrap();
                    assert_eq!(out.status, Status::Optimal);
                    let got: Vec<(usize, Side)> =
                        ws.active().iter().map(|a| (a.row, a.side)).collect();
                    let (mut g, mut s) = (got.clone(), set.clone());
                    g.sort_by_key(|a| a.0);
                    s.sort_by_key(|a| a.0);
                    assert_eq!(g, s, "seed {seed} drop {drop}");
                    for (j, (a, b)) in ws.row_values().iter().zip(&want).enumerate() {
                        assert!((a - b).abs() <= 1e-10, "seed {seed} row {j}: {a} vs {b}");
                    }
                }
                Ok(out) => {
                    // Taken: the minimiser satisfied every row.
                    for (j, &v) in at.iter().enumerate() {
                        let t = 10.0 * tol * (1.0 + v.abs());
                        assert!(
                            v >= case.lb[j] - t && v <= case.ub[j] + t,
                            "seed {seed} drop {drop}: taken, row {j} at {v}"
                        );
                    }
                    assert_eq!(out.status, Status::Optimal);
                    for (j, (a, b)) in ws.row_values().iter().zip(&want).enumerate() {
                        assert!((a - b).abs() <= 1e-10, "seed {seed} row {j}: {a} vs {b}");
                    }
                }
                Err(e) => panic!("seed {seed} drop {drop}: {e:?}"),
            }
        }
    }
    assert!(refused >= 6, "only {refused} refusals");
}

/// `QpSolver::solve_warm` when the minimiser on the warm rows misses rows:
/// the row it misses most joins them and the minimiser on the larger set
/// is tried once more. `min 1/2 |x - a|^2` over `0 <= x <= 1` with `a`
/// beyond the upper bounds in its first entries: the answer is `a`
/// clipped, those upper bounds hold with multipliers `1 - a_j`. With one
/// of them missing from the warm rows that second minimiser is the answer
/// (`Start::WarmSet`, one iteration); with two missing it misses the other
/// too, and the start from `x0` decides (`Start::Warm`). The cold answer
/// either way.
#[test]
fn the_row_missed_most_joins_the_warm_rows() {
    use qp_core::{QpProblem, QpSolver, Start};
    // (a, warm rows, start)
    type Setup<'a> = (&'a [f64], &'a [(usize, Side)], Start);
    let cases: [Setup<'_>; 3] = [
        (
            &[2.0, 3.0, 0.5][..],
            &[(1, Side::Upper)][..],
            Start::WarmSet,
        ),
        (
            &[2.0, 3.0, 0.5][..],
            &[(0, Side::Upper)][..],
            Start::WarmSet,
        ),
        (
            &[2.0, 3.0, 4.0, 0.5][..],
            &[(0, Side::Upper)][..],
            Start::Warm,
        ),
    ];
    for (a, warm, start) in cases {
        let n = a.len();
        let qp = QpProblem::new(common::identity(n), a.iter().map(|x| -x).collect())
            .unwrap()
            .with_bounds(Some(vec![0.0; n]), Some(vec![1.0; n]))
            .unwrap();
        let want: Vec<f64> = a.iter().map(|x| x.min(1.0)).collect();
        for kind in common::BACKENDS {
            let what = format!("{} / a = {a:?} / warm {warm:?}", kind.name());
            let mut s = QpSolver::new(&qp, kind).unwrap();
            let sol = s.solve_warm(&vec![0.5; n], warm).unwrap().clone();
            assert_eq!(
                (sol.status, sol.start),
                (Status::Optimal, start),
                "{what}: {sol:?}"
            );
            if start == Start::WarmSet {
                assert_eq!(sol.iterations, 1, "{what}: {sol:?}");
            }
            for (x, w) in sol.x.iter().zip(&want) {
                assert!((x - w).abs() <= 1e-14, "{what}: {:?}", sol.x);
            }
            let mut held: Vec<(usize, Side, f64)> = sol
                .active
                .iter()
                .map(|c| (c.row, c.side, c.multiplier))
                .collect();
            held.sort_by_key(|h| h.0);
            let expect: Vec<usize> = (0..n).filter(|&j| a[j] > 1.0).collect();
            assert_eq!(
                held.iter().map(|h| h.0).collect::<Vec<_>>(),
                expect,
                "{what}"
            );
            for &(j, side, lam) in &held {
                assert_eq!(side, Side::Upper, "{what}");
                assert!((lam - (1.0 - a[j])).abs() <= 1e-13, "{what}: {held:?}");
            }
            let cold = QpSolver::new(&qp, kind).unwrap().solve().clone();
            assert_eq!(cold.x.len(), n);
            for (x, c) in sol.x.iter().zip(&cold.x) {
                assert!((x - c).abs() <= 1e-14, "{what}");
            }
        }
    }
}
