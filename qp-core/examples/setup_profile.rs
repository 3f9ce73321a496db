//! Where the one-shot time goes: `QpSolver::new` and the first `solve` of a
//! problem file, best of R runs each; beside them the same-shape update
//! `QpSolver::update_matrices(H, A)` of an existing solver (what a
//! time-varying MPC pays instead of a new solver). The first line is
//! `QpSolver::for_one_shot` and its solve: the solver `solve_qp` (and so
//! `qp solve`) builds, here on the rows as given, without `solve_qp`'s
//! merge of rows given twice as `a x <= u`, `-a x <= -l`.
//!
//! `cargo run --release -p qp-core --example setup_profile -- FILE [R]`
use qp_core::format::{read_problem, Constraints};
use qp_core::{BackendKind, QpProblem, QpSolver, RowMatrix};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = std::path::Path::new(&args[1]);
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let data = read_problem(path).expect("problem file");
    let n = data.n;
    let h = RowMatrix::from_row_major(n, n, data.h).expect("H");
    let mut qp = QpProblem::new(h, data.g).expect("QP");
    if let Some(Constraints { m, a, lb, ub }) = data.constraints {
        let a = RowMatrix::from_row_major(m, n, a).expect("A");
        qp = qp.with_constraints(a, lb, ub).expect("rows");
    }
    qp = qp.with_bounds(data.x_lb, data.x_ub).expect("bounds");
    let (mut setup, mut solve) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..reps {
        let t0 = Instant::now();
        let mut s = QpSolver::for_one_shot(&qp).expect("setup");
        let t1 = Instant::now();
        let _ = s.solve();
        let t2 = Instant::now();
        setup = setup.min((t1 - t0).as_secs_f64());
        solve = solve.min((t2 - t1).as_secs_f64());
    }
    println!(
        "one-shot: n {n} m {} setup {:.1} us, solve {:.1} us",
        qp.m(),
        setup * 1e6,
        solve * 1e6
    );
    for kind in [BackendKind::Cholesky, BackendKind::Gram] {
        let (mut setup, mut solve, mut update) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut kept = QpSolver::new(&qp, kind).expect("setup");
        for _ in 0..reps {
            let t0 = Instant::now();
            let mut s = QpSolver::new(&qp, kind).expect("setup");
            let t1 = Instant::now();
            let _ = s.solve();
            let t2 = Instant::now();
            kept.update_matrices(Some(qp.h()), Some(qp.a()))
                .expect("update");
            let t3 = Instant::now();
            setup = setup.min((t1 - t0).as_secs_f64());
            solve = solve.min((t2 - t1).as_secs_f64());
            update = update.min((t3 - t2).as_secs_f64());
        }
        println!(
            "{}: n {n} m {} setup {:.1} us, solve {:.1} us, update_matrices {:.1} us",
            kind.name(),
            qp.m(),
            setup * 1e6,
            solve * 1e6,
            update * 1e6
        );
    }
}
