//! Time of an infeasibility verdict: seeded random dense QPs (`H = B B' + I`,
//! rows in bands around a random point) made infeasible by one row, a copy
//! of the first shifted out of its band; best of 30 cold solves per backend.
//! A verdict is the dual phase 1's, confirmed by its Farkas certificate (the
//! elastic phase 1 runs only when the certificate fails; the line says
//! which).
//!
//! `cargo run --release -p qp-core --example infeasible_timing`
use qp_core::{BackendKind, QpProblem, QpSolver, RowMatrix, Status};
use std::time::Instant;

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

fn main() {
    for &(n, m) in &[(20usize, 40usize), (50, 100), (100, 200)] {
        let mut r = Lcg(7 + n as u64);
        let mut b = RowMatrix::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                b.row_mut(i)[j] = r.next();
            }
        }
        let mut h = RowMatrix::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                let mut s = if i == j { 1.0 } else { 0.0 };
                for k in 0..n {
                    s += b.row(i)[k] * b.row(j)[k];
                }
                h.row_mut(i)[j] = s;
            }
        }
        let g: Vec<f64> = (0..n).map(|_| 10.0 * r.next()).collect();
        let xf: Vec<f64> = (0..n).map(|_| r.next()).collect();
        let mut a = RowMatrix::zeros(m, n);
        let (mut lb, mut ub) = (vec![0.0; m], vec![0.0; m]);
        for i in 0..m {
            for j in 0..n {
                a.row_mut(i)[j] = r.next();
            }
            let t: f64 = (0..n).map(|j| a.row(i)[j] * xf[j]).sum();
            lb[i] = t - 0.1;
            ub[i] = t + 0.1;
        }
        // The last row: the first row shifted out of its band (infeasible).
        let first: Vec<f64> = a.row(0).to_vec();
        a.row_mut(m - 1).copy_from_slice(&first);
        lb[m - 1] = ub[0] + 0.5;
        ub[m - 1] = ub[0] + 1.0;
        let qp = QpProblem::new(h, g)
            .unwrap()
            .with_constraints(a, lb, ub)
            .unwrap();
        for kind in [
            BackendKind::Cholesky,
            BackendKind::GramSchmidt,
            BackendKind::Gram,
        ] {
            let mut s = QpSolver::new(&qp, kind).unwrap();
            let mut best = f64::INFINITY;
            let mut st = Status::Optimal;
            for _ in 0..30 {
                let t0 = Instant::now();
                st = s.solve().status;
                best = best.min(t0.elapsed().as_secs_f64());
            }
            println!(
                "n {n} m {m} {:?}: {st:?} best {:.1} us, phase1 its {}, {}",
                kind,
                best * 1e6,
                s.solution().phase1_iterations,
                if s.solution().certificate.is_empty() {
                    "elastic verdict"
                } else {
                    "Farkas certificate"
                }
            );
        }
    }
}
