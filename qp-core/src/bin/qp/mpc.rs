//! `qp mpc`: a condensed linear MPC in closed loop on one persistent
//! solver (see `MPC_HELP` for the contract).

use super::MpcArgs;
use qp_core::format::{problem_json, read_system};
use qp_core::mpc::CondensedMpc;
use qp_core::{BackendKind, QpSolver, Side, Start, Status};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

struct Options {
    steps: Option<usize>,
    warm: bool,
    repeat: usize,
    backend: Option<BackendKind>,
}

fn positive(s: &str, flag: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(k) if k > 0 => Ok(k),
        _ => Err(format!("{flag}: expected a positive integer, got {s:?}")),
    }
}

fn parse_options(args: &MpcArgs) -> Result<Options, String> {
    let steps = args
        .steps
        .as_deref()
        .map(|s| positive(s, "--steps"))
        .transpose()?;
    let warm = match args.start.as_deref() {
        None | Some("warm") => true,
        Some("cold") => false,
        Some(other) => {
            return Err(format!(
                "--start: unknown start {other:?} (expected warm or cold)"
            ))
        }
    };
    let repeat = args
        .repeat
        .as_deref()
        .map(|s| positive(s, "--repeat"))
        .transpose()?
        .unwrap_or(5);
    let backend = match args.backend.as_deref() {
        None => None,
        Some(s) => Some(BackendKind::parse(s).ok_or_else(|| {
            format!("--backend: unknown backend {s:?} (expected cholesky, gram-schmidt or gram)")
        })?),
    };
    Ok(Options {
        steps,
        warm,
        repeat,
        backend,
    })
}

#[derive(Serialize)]
struct TimeStats {
    mean: f64,
    median: f64,
    p99: f64,
    max: f64,
}

#[derive(Serialize)]
struct IterStats {
    mean: f64,
    max: usize,
}

#[derive(Serialize)]
struct Summary {
    ticks: usize,
    n: usize,
    m: usize,
    start: &'static str,
    repeat: usize,
    backend: &'static str,
    optimal: usize,
    time_us: TimeStats,
    iterations: IterStats,
    final_state: Vec<f64>,
    stopped: Option<&'static str>,
}

fn start_name(s: Start) -> &'static str {
    match s {
        Start::Cold => "cold",
        Start::Warm => "warm",
        Start::WarmSet => "warm_set",
        _ => "repaired",
    }
}

fn time_stats(times: &[f64]) -> TimeStats {
    if times.is_empty() {
        return TimeStats {
            mean: 0.0,
            median: 0.0,
            p99: 0.0,
            max: 0.0,
        };
    }
    let mut s = times.to_vec();
    s.sort_by(f64::total_cmp);
    let k = s.len();
    let median = if k % 2 == 1 {
        s[k / 2]
    } else {
        0.5 * (s[k / 2 - 1] + s[k / 2])
    };
    // Nearest rank.
    let rank = ((0.99 * k as f64).ceil() as usize).clamp(1, k);
    TimeStats {
        mean: s.iter().sum::<f64>() / k as f64,
        median,
        p99: s[rank - 1],
        max: s[k - 1],
    }
}

fn create_dir(dir: &Path, flag: &str) -> Result<(), String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("{flag}: cannot create {}: {e}", dir.display()))
}

fn write_file(path: &Path, flag: &str, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{flag}: cannot write {}: {e}", path.display()))
}

/// Parse, validate, run the loop, write the outputs; the summary line and
/// the exit status.
pub(crate) fn run(args: &MpcArgs) -> Result<(String, u8), String> {
    let opts = parse_options(args)?;
    let data = read_system(&args.file)?;
    let mpc = CondensedMpc::new(&data.system).map_err(|e| e.to_string())?;
    let steps = opts.steps.or(data.steps).unwrap_or(100);
    let (n, m, nx, nu) = (mpc.n(), mpc.m(), mpc.nx(), mpc.nu());
    if let Some(dir) = &args.out {
        create_dir(dir, "--out")?;
    }
    if let Some(dir) = &args.dump_qps {
        create_dir(dir, "--dump-qps")?;
    }

    let qp0 = mpc
        .problem(&data.x0)
        .map_err(|e| format!("the condensed QP (from A, B, Q, R, P, N): {e}"))?;
    let rows = m + if qp0.has_bounds() { n } else { 0 };
    let kind = opts.backend.unwrap_or(BackendKind::for_size(n, rows));
    let mut x_next = vec![0.0; nx];
    let mut g = vec![0.0; n];
    let (mut lb, mut ub) = (vec![0.0; m], vec![0.0; m]);
    let mut u_warm = vec![0.0; n];
    let mut warm: Vec<(usize, Side)> = Vec::with_capacity(m + n);
    let mut times: Vec<f64> = Vec::with_capacity(steps);
    let mut iters = Vec::with_capacity(steps);
    let mut optimal = 0;
    let mut stopped = None;
    let mut csv_rows: Vec<String> = Vec::with_capacity(steps);
    let mut x = data.x0.clone();
    // The whole closed loop R times, each on a solver built afresh: every
    // run meets the same QPs from the same solver state (the solver is
    // deterministic), and each tick keeps its fastest time. The first run
    // gives the answers; the later ones must give the same.
    for rep in 0..opts.repeat {
        let mut solver = QpSolver::new(&qp0, kind).map_err(|e| format!("the condensed QP: {e}"))?;
        x.copy_from_slice(&data.x0);
        let mut have_prev = false;
        for tick in 0..steps {
            if rep > 0 && tick >= times.len() {
                break;
            }
            mpc.linear_cost_into(&x, &mut g);
            mpc.row_bounds_into(&x, &mut lb, &mut ub);
            if let (0, Some(dir)) = (rep, &args.dump_qps) {
                let qp = mpc
                    .problem(&x)
                    .map_err(|e| format!("tick {tick}: the condensed QP: {e}"))?;
                let name = format!("qp mpc {} tick {tick}", args.file.display());
                let path = dir.join(format!("qp_{tick:04}.json"));
                write_file(&path, "--dump-qps", &problem_json(&qp, Some(&name), None))?;
            }
            let use_warm = opts.warm && have_prev;
            let t0 = Instant::now();
            solver
                .set_linear_cost(&g)
                .map_err(|e| format!("tick {tick}: {e}"))?;
            if m > 0 {
                solver
                    .set_bounds(&lb, &ub)
                    .map_err(|e| format!("tick {tick}: {e}"))?;
            }
            if use_warm {
                solver
                    .solve_warm(&u_warm, &warm)
                    .map_err(|e| format!("tick {tick}: {e}"))?;
            } else {
                solver.solve();
            }
            let dt = t0.elapsed().as_secs_f64() * 1e6;
            let sol = solver.solution();
            let it = sol.iterations + sol.phase1_iterations;
            let solved = matches!(
                sol.status,
                Status::Optimal | Status::IterationLimit | Status::TimeLimit
            ) && sol.x.len() == n;
            if rep == 0 {
                times.push(dt);
                iters.push(it);
                // The row after `tick,time_us,` (the time is the fastest
                // over the runs).
                let mut row = format!(
                    "{it},{},{},{}",
                    sol.status.as_str(),
                    start_name(sol.start),
                    if solved { sol.objective } else { f64::NAN }
                );
                for v in &x {
                    let _ = write!(row, ",{v}");
                }
                if solved {
                    for v in &sol.x[..nu] {
                        let _ = write!(row, ",{v}");
                    }
                } else {
                    for _ in 0..nu {
                        row.push_str(",nan");
                    }
                }
                csv_rows.push(row);
                if !solved {
                    stopped = Some(sol.status.as_str());
                    break;
                }
                if sol.status == Status::Optimal {
                    optimal += 1;
                }
            } else {
                if it != iters[tick] {
                    return Err(format!(
                        "internal error (please report): tick {tick} took {it} iterations in \
                         repeat {rep}, {} in the first",
                        iters[tick]
                    ));
                }
                times[tick] = times[tick].min(dt);
                if !solved {
                    break;
                }
            }
            mpc.step(&x, &sol.x[..nu], &mut x_next);
            std::mem::swap(&mut x, &mut x_next);
            mpc.shift_into(
                &sol.x,
                sol.active.iter().map(|a| (a.row, a.side)),
                &mut u_warm,
                &mut warm,
            );
            have_prev = true;
        }
    }
    let mut csv = String::from("tick,time_us,iterations,status,start,objective");
    for i in 0..nx {
        let _ = write!(csv, ",x_{i}");
    }
    for j in 0..nu {
        let _ = write!(csv, ",u_{j}");
    }
    csv.push('\n');
    for (tick, (row, t)) in csv_rows.iter().zip(&times).enumerate() {
        let _ = writeln!(csv, "{tick},{t:.3},{row}");
    }

    let ticks = times.len();
    let t = time_stats(&times);
    let it_mean = if ticks > 0 {
        iters.iter().sum::<usize>() as f64 / ticks as f64
    } else {
        0.0
    };
    let it_max = iters.iter().copied().max().unwrap_or(0);
    let start = if opts.warm { "warm" } else { "cold" };
    let line = format!(
        "qp mpc: {ticks} ticks ({start}, best of {}), n {n}, m {m}, {} backend: time_us mean \
         {:.2} median {:.2} p99 {:.2} max {:.2}; iterations mean {:.2} max {it_max}; \
         {optimal} optimal{}; final_state {:?}",
        opts.repeat,
        kind.name(),
        t.mean,
        t.median,
        t.p99,
        t.max,
        it_mean,
        match stopped {
            Some(s) => format!("; stopped at tick {}: {s}", ticks - 1),
            None => String::new(),
        },
        x
    );
    if let Some(dir) = &args.out {
        let summary = Summary {
            ticks,
            n,
            m,
            start,
            repeat: opts.repeat,
            backend: kind.name(),
            optimal,
            time_us: t,
            iterations: IterStats {
                mean: it_mean,
                max: it_max,
            },
            final_state: x.clone(),
            stopped,
        };
        let json = serde_json::to_string_pretty(&summary)
            .map_err(|e| format!("internal error (please report): cannot write JSON: {e}"))?;
        write_file(&dir.join("summary.json"), "--out", &(json + "\n"))?;
        write_file(&dir.join("timings.csv"), "--out", &csv)?;
    }
    Ok((line, if stopped.is_some() { 1 } else { 0 }))
}
