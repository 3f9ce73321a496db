//! One-shot time of `qp solve` problem files in a warm process: for each
//! file, `qp_core::solve_qp` (what `qp solve` runs), the
//! fastest of R runs, as a peer's own timers measure its setup + solve
//! inside a process that has already run it. One line per file:
//! `NAME status iterations time_us`.
//!
//! `cargo run --release -p qp-core --example oneshot -- [--repeat R]
//! [--backend NAME] FILE...` (`--backend`: `QpSolver::new` on `cholesky`,
//! `gram-schmidt` or `gram` instead).
use qp_core::format::{read_problem, Constraints};
use qp_core::{solve_qp, BackendKind, QpProblem, QpSolver, RowMatrix, Settings};
use std::time::Instant;

fn load(path: &std::path::Path) -> Result<QpProblem, String> {
    let data = read_problem(path).map_err(|e| e.to_string())?;
    let n = data.n;
    let h = RowMatrix::from_row_major(n, n, data.h).map_err(|e| e.to_string())?;
    let mut qp = QpProblem::new(h, data.g).map_err(|e| e.to_string())?;
    if let Some(Constraints { m, a, lb, ub }) = data.constraints {
        let a = RowMatrix::from_row_major(m, n, a).map_err(|e| e.to_string())?;
        qp = qp.with_constraints(a, lb, ub).map_err(|e| e.to_string())?;
    }
    qp.with_bounds(data.x_lb, data.x_ub)
        .map_err(|e| e.to_string())
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut reps = 10usize;
    let mut forced = None;
    while args.len() > 1 {
        match args[0].as_str() {
            "--repeat" => reps = args[1].parse().unwrap_or(10).max(1),
            "--backend" => match BackendKind::parse(&args[1]) {
                Some(k) => forced = Some(k),
                None => {
                    eprintln!("--backend: unknown backend {}", args[1]);
                    std::process::exit(2);
                }
            },
            _ => break,
        }
        args.drain(..2);
    }
    for file in &args {
        let path = std::path::Path::new(file);
        let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or(file);
        let qp = match load(path) {
            Ok(qp) => qp,
            Err(e) => {
                println!("{name} invalid 0 nan # {e}");
                continue;
            }
        };
        let mut best = f64::INFINITY;
        let mut last = None;
        for _ in 0..reps {
            let t0 = Instant::now();
            let sol = match forced {
                Some(kind) => QpSolver::new(&qp, kind).map(|mut s| {
                    let sol = s.solve();
                    (sol.status, sol.iterations + sol.phase1_iterations)
                }),
                None => solve_qp(&qp, &Settings::default())
                    .map(|sol| (sol.status, sol.iterations + sol.phase1_iterations)),
            };
            best = best.min(t0.elapsed().as_secs_f64());
            last = Some(sol);
        }
        match last {
            Some(Ok((status, iters))) => println!("{name} {status:?} {iters} {:.2}", best * 1e6),
            Some(Err(e)) => println!("{name} error 0 nan # {e}"),
            None => {}
        }
    }
}
