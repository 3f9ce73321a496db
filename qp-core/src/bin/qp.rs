//! `qp`: solve a dense convex QP given as a JSON file (`qp solve`), or run
//! a condensed linear MPC of an LTI system in closed loop (`qp mpc`, see
//! `MPC_HELP` and `qp_core::mpc`).
//!
//! The file format ([`qp_core::format`]), the output and the exit statuses
//! are a contract that other tools rely on:
//!
//! * exit 0: `optimal` or `iteration_limit`, the answer as one JSON object on
//!   stdout;
//! * exit 1: `infeasible` or `unbounded`, the JSON still printed (`x` and
//!   `objective` null);
//! * exit 2: anything invalid (file, JSON, data, options): one line on stderr
//!   starting with `qp: error: ` and naming the field, nothing on stdout.
//!   Among the data refused: an `H` that is not symmetric or has a clearly
//!   negative eigenvalue (a semidefinite `H` is solved); and a solve whose
//!   answer fails the solver's end-of-solve certificate (`numerical
//!   failure: ...`, [`Status::NumericalFailure`]) exits 2 too.
//!
//! `x0`, when given, is a hint: the solve starts from it when it satisfies
//! every row, and repairs it (a start from the rows alone) when it does not.
//!
//! The file is read and checked by [`qp_core::format`] (shared with the
//! fuzz target), so that each problem gets its own message naming the field. Nothing is printed on
//! stdout before the answer is complete, and a panic (a bug) is caught and
//! turned into a one-line error too.

use clap::error::ErrorKind;
use clap::{Args, Parser, Subcommand};
use qp_core::format::{read_problem, Constraints};
use qp_core::{BackendKind, Mode, OneShot, QpProblem, QpSolver, RowMatrix, Settings, Status};
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::Instant;

#[path = "qp/mpc.rs"]
mod mpc;

const FORMAT_HELP: &str = "\
Problem file (JSON object):
  H     [[...], ...]   n x n, symmetric positive semidefinite (required)
  g     [...]          n (required)
  A     [[...], ...]   m x n, optional
  lb    [number|null]  m, null = -infinity (required with A)
  ub    [number|null]  m, null = +infinity (required with A)
  x_lb  [number|null]  n, optional simple bounds on x
  x_ub  [number|null]  n, optional
  x0    [...]          n, optional start hint (repaired if it violates a row)
  name  string         optional
Solves min 1/2 x'Hx + g'x s.t. lb <= A x <= ub, x_lb <= x <= x_ub.
lb_i == ub_i is an equality; a bound of magnitude >= 1e20 is infinite.
A top-level null for an optional field counts as absent; unknown fields are
ignored.

Output (one JSON object on stdout):
  status             \"optimal\" | \"iteration_limit\" | \"infeasible\" | \"unbounded\"
  x                  [...], the point (feasible unless infeasible/unbounded: null)
  objective          1/2 x'Hx + g'x of x (null when infeasible or unbounded)
  iterations         iterations of the primal active-set method (0 when
                     none was needed: the unconstrained minimiser, or
                     phase 1's end, is the optimum)
  phase1_iterations  iterations spent finding a feasible start (not in
                     iterations)
  active             [{\"row\": i, \"side\": \"lower\"|\"upper\"|\"equal\",
                       \"multiplier\": l}], the working set
  solve_time_s       wall time of setup and solve, in seconds
Rows are numbered rows of A first, then row m + j for the bound on x_j;
H x + g = sum_i multiplier_i a_i over the listed rows (lower side >= 0,
upper <= 0, equal either sign). A semidefinite H whose objective has no
lower bound on the feasible set gives \"unbounded\".

Exit status: 0 optimal or iteration_limit, 1 infeasible or unbounded (JSON
still printed), 2 invalid input or options (one line on stderr, nothing on
stdout).";

/// Solve dense convex QPs with a primal active-set method.
#[derive(Parser, Debug)]
#[command(name = "qp", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Solve the QP in a JSON problem file; print the answer as JSON.
    #[command(after_long_help = FORMAT_HELP)]
    Solve(SolveArgs),
    /// Run a condensed linear MPC of an LTI system in closed loop on one
    /// persistent solver; time every tick.
    #[command(after_long_help = MPC_HELP)]
    Mpc(MpcArgs),
}

const MPC_HELP: &str = "\
System file (JSON object):
  A      [[...], ...]   nx x nx, discrete-time state matrix (required)
  B      [[...], ...]   nx x nu, input matrix (required)
  Q      [[...], ...]   nx x nx, state weight, symmetric PSD (required)
  R      [[...], ...]   nu x nu, input weight, symmetric PD (required)
  P      [[...], ...]   nx x nx, terminal weight (optional, default Q)
  N      integer        horizon, >= 1 (required)
  x0     [...]          nx, initial state (required)
  u_min  [number|null]  nu, optional input bounds (null = unbounded)
  u_max  [number|null]  nu, optional
  x_min  [number|null]  nx, optional state bounds on x_1..x_N
  x_max  [number|null]  nx, optional
  steps  integer        closed-loop ticks (optional, default 100; --steps
                        overrides)
The QP of a tick, in U = (u_0..u_{N-1}) (n = N nu variables): minimise
1/2 (sum_{k=1..N-1} x_k'Q x_k + x_N'P x_N + sum_{k=0..N-1} u_k'R u_k) with
x_{k+1} = A x_k + B u_k from the measured x_0; the state bounds are general
rows (one per step and per component with a finite bound, m in all), the
input bounds the variable bounds. Each tick applies u_0 and steps the model
exactly. The solver is built once; per tick g and the row bounds change.
Warm ticks start from the previous answer shifted by one sample
(u_1..u_{N-1}, u_{N-1} repeated; its working set shifted the same way).

Timing: per tick, set_linear_cost + set_bounds + the solve (the condensing
of g and bounds excluded), the fastest of R runs of the whole closed loop,
each on a solver built afresh (the solver is deterministic: every run meets
the same QP from the same solver state at each tick).

Output:
  stdout               one line: ticks, start, n, m, time_us, iterations,
                       how many ticks were optimal, final_state
  DIR/summary.json     ticks (solved ticks), n (variables), m (general
                       rows, bounds not counted), start, repeat, backend,
                       optimal (ticks optimal), time_us {mean, median, p99,
                       max} (per-tick time in microseconds), iterations
                       {mean, max} (primal iterations + phase-1 iterations
                       per tick), final_state (the state after the last
                       tick), stopped (null, or the status of the tick that
                       ended the run early)
  DIR/timings.csv      one row per tick: tick, time_us, iterations, status
                       (optimal|iteration_limit|infeasible|unbounded|
                       numerical_failure), start (cold|warm|warm_set|
                       repaired: how the solve started), objective (1/2 U'HU + g'U of the
                       answer: the MPC cost less its constant in x_0),
                       x_0..x_{nx-1}
                       (the measured state), u_0..u_{nu-1} (the input applied)
  --dump-qps DIR       DIR/qp_TTTT.json, the QP of tick TTTT in the format of
                       qp solve (null for an infinite bound)

Exit status: 0 every tick solved (optimal or iteration_limit), 1 a tick had
no answer (infeasible, unbounded or a numerical failure: the run stops there,
the outputs are still written), 2 invalid input or options (one line on
stderr naming the field, nothing on stdout).";

#[derive(Args, Debug)]
struct SolveArgs {
    /// The problem file (JSON; see `qp solve --help` for the format), or `-`
    /// to read it from standard input.
    #[arg(value_name = "FILE")]
    file: PathBuf,

    /// exact (classical active set, the answer satisfies KKT) or add-only
    /// (the paper: rows are never removed; feasible, possibly sub-optimal).
    /// [default: exact]
    #[arg(long, value_name = "MODE", allow_hyphen_values = true)]
    mode: Option<String>,

    /// Range-space backend: cholesky, gram-schmidt or gram [default:
    /// cholesky, forming G = M M' once the solve has made m / 2 products
    /// with G]. gram forms G at setup (m^2 n / 2 flops) and then iterates
    /// in O(m m_a) without n; cholesky, O(m n) per iteration with nothing
    /// formed up front, is the faster solve of few iterations; the default
    /// starts as cholesky and forms G when the solve turns out long.
    /// gram-schmidt (an orthogonal factor, most robust on nearly dependent
    /// rows) gives the same answers at a cost close to cholesky's.
    #[arg(long, value_name = "BACKEND", allow_hyphen_values = true)]
    backend: Option<String>,

    /// Stop after K iterations (a positive integer); the iterate returned
    /// is feasible and the status is iteration_limit. [default: no limit
    /// beyond the solver's internal guard against cycling]
    #[arg(long = "max-iter", value_name = "K", allow_hyphen_values = true)]
    max_iter: Option<String>,

    /// Primal feasibility and dual (multiplier sign) tolerance, a positive
    /// finite number; sets both. [default: 1e-9]
    #[arg(long, value_name = "T", allow_hyphen_values = true)]
    tol: Option<String>,
}

#[derive(Args, Debug)]
struct MpcArgs {
    /// The system file (JSON; see `qp mpc --help` for the format), or `-`
    /// to read it from standard input.
    #[arg(value_name = "SYSTEM")]
    file: PathBuf,

    /// Number of closed-loop ticks, a positive integer. [default: the
    /// file's `steps`, else 100]
    #[arg(long, value_name = "K", allow_hyphen_values = true)]
    steps: Option<String>,

    /// warm: each tick starts from the previous answer and working set
    /// shifted by one sample (the first tick is cold); cold: every tick is
    /// solved cold. [default: warm]
    #[arg(long, value_name = "START", allow_hyphen_values = true)]
    start: Option<String>,

    /// Run the closed loop R times, each on a solver built afresh, and keep
    /// each tick's fastest time, a positive integer. [default: 5]
    #[arg(long, value_name = "R", allow_hyphen_values = true)]
    repeat: Option<String>,

    /// Write DIR/summary.json and DIR/timings.csv (DIR is created).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,

    /// Write the QP of every tick as DIR/qp_TTTT.json in the format of `qp
    /// solve` (DIR is created).
    #[arg(long = "dump-qps", value_name = "DIR")]
    dump_qps: Option<PathBuf>,

    /// Range-space backend: cholesky, gram-schmidt or gram [default: gram
    /// when the rows (A and bounds) number at most 4n and at most 3000,
    /// else cholesky: the persistent solver amortises G = M M' over the
    /// ticks].
    #[arg(long, value_name = "BACKEND", allow_hyphen_values = true)]
    backend: Option<String>,
}

/// The validated options of `qp solve`.
struct Options {
    mode: Mode,
    backend: Option<BackendKind>,
    max_iter: Option<usize>,
    tol: Option<f64>,
}

#[derive(Serialize)]
struct ActiveOut {
    row: usize,
    side: &'static str,
    multiplier: f64,
}

#[derive(Serialize)]
struct Output {
    status: &'static str,
    x: Option<Vec<f64>>,
    objective: Option<f64>,
    iterations: usize,
    /// Optional field (an extension of the contract): iterations of the
    /// phase-1 search for a feasible start, not counted in `iterations`.
    phase1_iterations: usize,
    active: Vec<ActiveOut>,
    solve_time_s: f64,
}

/// What `run` ends with: print the JSON and exit 0/1, or an error (exit 2).
enum Outcome {
    Answer { json: String, code: u8 },
    Help(String),
    Error(String),
}

static PANIC_MESSAGE: Mutex<Option<String>> = Mutex::new(None);

fn main() -> ExitCode {
    // A panic is a bug: keep the default multi-line report off stderr and
    // turn it into the one-line error of the contract.
    std::panic::set_hook(Box::new(|info| {
        let payload = info.payload();
        let text = if let Some(s) = payload.downcast_ref::<&str>() {
            (*s).to_string()
        } else if let Some(s) = payload.downcast_ref::<String>() {
            s.clone()
        } else {
            "unknown panic".to_string()
        };
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        if let Ok(mut slot) = PANIC_MESSAGE.lock() {
            *slot = Some(format!("{text}{at}"));
        }
    }));
    let outcome = match std::panic::catch_unwind(run) {
        Ok(o) => o,
        Err(_) => {
            let msg = PANIC_MESSAGE
                .lock()
                .ok()
                .and_then(|mut s| s.take())
                .unwrap_or_else(|| "unknown panic".to_string());
            Outcome::Error(format!("internal error (please report): {msg}"))
        }
    };
    match outcome {
        Outcome::Answer { json, code } => {
            let mut out = std::io::stdout().lock();
            match out
                .write_all(json.as_bytes())
                .and_then(|_| out.write_all(b"\n"))
                .and_then(|_| out.flush())
            {
                Ok(()) => ExitCode::from(code),
                Err(e) => fail(&format!("stdout: cannot write the answer: {e}")),
            }
        }
        Outcome::Help(mut text) => {
            if !text.ends_with('\n') {
                text.push('\n');
            }
            let mut out = std::io::stdout().lock();
            let _ = out.write_all(text.as_bytes()).and_then(|_| out.flush());
            ExitCode::SUCCESS
        }
        Outcome::Error(msg) => fail(&msg),
    }
}

/// Print `qp: error: MSG` on one line of stderr; exit status 2.
fn fail(msg: &str) -> ExitCode {
    let _ = writeln!(std::io::stderr(), "qp: error: {}", one_line(msg));
    ExitCode::from(2)
}

/// Control characters (newlines included) become spaces; runs of spaces
/// collapse: the message stays on one line whatever a path or key holds.
fn one_line(msg: &str) -> String {
    let mut out = String::with_capacity(msg.len());
    for c in msg.chars() {
        let c = if c.is_control() { ' ' } else { c };
        if c == ' ' && out.ends_with(' ') {
            continue;
        }
        out.push(c);
    }
    out.trim().to_string()
}

fn run() -> Outcome {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return clap_outcome(&e),
    };
    match cli.command {
        Command::Solve(args) => match solve(&args) {
            Ok((json, code)) => Outcome::Answer { json, code },
            Err(msg) => Outcome::Error(msg),
        },
        Command::Mpc(args) => match mpc::run(&args) {
            Ok((json, code)) => Outcome::Answer { json, code },
            Err(msg) => Outcome::Error(msg),
        },
    }
}

/// Help and version go to stdout (exit 0); a usage error becomes one line.
fn clap_outcome(e: &clap::Error) -> Outcome {
    let text = e.render().to_string();
    if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
        return Outcome::Help(text);
    }
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand | ErrorKind::MissingSubcommand
    ) {
        return Outcome::Error(
            "missing command: usage is 'qp solve FILE [OPTIONS]' or 'qp mpc SYSTEM [OPTIONS]' \
             (try 'qp --help')"
                .to_string(),
        );
    }
    let parts: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| {
            !l.is_empty() && !l.starts_with("Usage:") && !l.starts_with("For more information")
        })
        .collect();
    let joined = parts.join("; ");
    let msg = joined.strip_prefix("error: ").unwrap_or(&joined);
    let sub = match std::env::args().nth(1).as_deref() {
        Some("mpc") => "mpc",
        _ => "solve",
    };
    Outcome::Error(format!("{msg} (try 'qp {sub} --help')"))
}

fn parse_options(args: &SolveArgs) -> Result<Options, String> {
    let mode = match args.mode.as_deref() {
        None | Some("exact") => Mode::Exact,
        Some("add-only") => Mode::AddOnly,
        Some(other) => {
            return Err(format!(
                "--mode: unknown mode {other:?} (expected exact or add-only)"
            ))
        }
    };
    let backend = match args.backend.as_deref() {
        None => None,
        Some(s) => Some(BackendKind::parse(s).ok_or_else(|| {
            format!("--backend: unknown backend {s:?} (expected cholesky, gram-schmidt or gram)")
        })?),
    };
    let max_iter = match args.max_iter.as_deref() {
        None => None,
        Some(s) => match s.trim().parse::<usize>() {
            Ok(k) if k > 0 => Some(k),
            _ => {
                return Err(format!(
                    "--max-iter: expected a positive integer, got {s:?}"
                ))
            }
        },
    };
    let tol = match args.tol.as_deref() {
        None => None,
        Some(s) => match s.trim().parse::<f64>() {
            Ok(t) if t.is_finite() && t > 0.0 => Some(t),
            _ => {
                return Err(format!(
                    "--tol: expected a positive finite number, got {s:?}"
                ))
            }
        },
    };
    Ok(Options {
        mode,
        backend,
        max_iter,
        tol,
    })
}

/// Parse, validate, solve; the JSON answer and the exit status.
fn solve(args: &SolveArgs) -> Result<(String, u8), String> {
    let opts = parse_options(args)?;
    let data = read_problem(&args.file)?;
    let n = data.n;

    let h = RowMatrix::from_row_major(n, n, data.h).map_err(|_| "H: wrong dimension")?;
    let mut qp = QpProblem::new(h, data.g).map_err(|e| e.to_string())?;
    let m = match data.constraints {
        Some(Constraints { m, a, lb, ub }) => {
            let a = RowMatrix::from_row_major(m, n, a).map_err(|_| "A: wrong dimension")?;
            qp = qp.with_constraints(a, lb, ub).map_err(|e| e.to_string())?;
            m
        }
        None => 0,
    };
    qp = qp
        .with_bounds(data.x_lb, data.x_ub)
        .map_err(|e| e.to_string())?;

    let mut settings = Settings {
        mode: opts.mode,
        ..Settings::default()
    };
    if let Some(k) = opts.max_iter {
        settings.max_iter = Some(k);
    }
    if let Some(t) = opts.tol {
        settings.feas_tol = t;
        settings.dual_tol = t;
    }
    let t0 = Instant::now();
    // The default is `solve_qp`'s presolve and one-shot solver (from the
    // hint when there is one); a backend asks for a solver of one's own.
    let owned;
    let mut solver;
    let sol = match opts.backend {
        None => {
            let one = OneShot::new(&qp, &settings).map_err(|e| e.to_string())?;
            owned = match &data.x0 {
                Some(x0) => one.solve_from(x0).map_err(|e| e.to_string())?,
                None => one.solve(),
            };
            &owned
        }
        Some(kind) => {
            solver = QpSolver::new(&qp, kind).map_err(|e| e.to_string())?;
            solver.settings = settings;
            match &data.x0 {
                Some(x0) => solver.solve_warm(x0, &[]).map_err(|e| e.to_string())?,
                None => solver.solve(),
            }
        }
    };
    let solve_time_s = t0.elapsed().as_secs_f64();

    if sol.status == Status::NumericalFailure {
        return Err(
            "numerical failure: the solve produced a non-finite value, or an answer that \
             fails its end-of-solve check (a violated row or KKT condition beyond the \
             tolerance); the magnitudes of H, g, A or the bounds are beyond double precision"
                .to_string(),
        );
    }
    let infeasible = matches!(sol.status, Status::Infeasible | Status::Unbounded);
    let output = if infeasible {
        Output {
            status: sol.status.as_str(),
            x: None,
            objective: None,
            iterations: sol.iterations,
            phase1_iterations: sol.phase1_iterations,
            active: Vec::new(),
            solve_time_s,
        }
    } else {
        if sol.x.len() != n {
            return Err(format!(
                "internal error (please report): the solver returned {} values for n = {n}",
                sol.x.len()
            ));
        }
        if let Some(j) = sol.x.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "x[{j}]: the solve produced a non-finite value; the magnitudes of H, g, A or \
                 the bounds are too large for double precision"
            ));
        }
        if !sol.objective.is_finite() {
            return Err(
                "objective: the solve produced a non-finite value; the magnitudes of \
                        H, g, A or the bounds are too large for double precision"
                    .to_string(),
            );
        }
        let rows = m + if qp.has_bounds() { n } else { 0 };
        let mut active = Vec::with_capacity(sol.active.len());
        for a in &sol.active {
            if a.row >= rows {
                return Err(format!(
                    "internal error (please report): active row {} out of range (m + n = {rows})",
                    a.row
                ));
            }
            if !a.multiplier.is_finite() {
                return Err(format!(
                    "active: the multiplier of row {} is non-finite; the magnitudes of H, g, A \
                     or the bounds are too large for double precision",
                    a.row
                ));
            }
            active.push(ActiveOut {
                row: a.row,
                side: a.side.as_str(),
                multiplier: a.multiplier,
            });
        }
        Output {
            status: sol.status.as_str(),
            x: Some(sol.x.clone()),
            objective: Some(sol.objective),
            iterations: sol.iterations,
            phase1_iterations: sol.phase1_iterations,
            active,
            solve_time_s: if solve_time_s.is_finite() {
                solve_time_s
            } else {
                0.0
            },
        }
    };
    let json = serde_json::to_string(&output)
        .map_err(|e| format!("internal error (please report): cannot write JSON: {e}"))?;
    Ok((json, if infeasible { 1 } else { 0 }))
}
