//! `qp`: solve a dense convex QP given as a JSON file.
//!
//! The file format, the output and the exit statuses are the contract of
//! `problem-format.md`:
//!
//! * exit 0: `optimal` or `iteration_limit`, the answer as one JSON object on
//!   stdout;
//! * exit 1: `infeasible`, the JSON still printed;
//! * exit 2: anything invalid (file, JSON, data, options): one line on stderr
//!   starting with `qp: error: ` and naming the field, nothing on stdout.
//!
//! The JSON is read into a [`serde_json::Value`] and checked by hand, so that
//! each problem gets its own message naming the field. Nothing is printed on
//! stdout before the answer is complete, and a panic (a bug) is caught and
//! turned into a one-line error too.

use clap::error::ErrorKind;
use clap::{Args, Parser, Subcommand};
use qp_core::{BackendKind, Mode, QpProblem, QpSolver, RowMatrix, Status};
use serde::Serialize;
use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::Instant;

const FORMAT_HELP: &str = "\
Problem file (JSON object):
  H     [[...], ...]   n x n, symmetric positive definite (required)
  g     [...]          n (required)
  A     [[...], ...]   m x n, optional
  lb    [number|null]  m, null = -infinity (required with A)
  ub    [number|null]  m, null = +infinity (required with A)
  x_lb  [number|null]  n, optional simple bounds on x
  x_ub  [number|null]  n, optional
  x0    [...]          n, optional feasible start (else phase 1 finds one)
  name  string         optional
Solves min 1/2 x'Hx + g'x s.t. lb <= A x <= ub, x_lb <= x <= x_ub.
lb_i == ub_i is an equality; a bound of magnitude >= 1e20 is infinite.
A top-level null for an optional field counts as absent; unknown fields are
ignored.

Output (one JSON object on stdout):
  {\"status\": \"optimal\"|\"iteration_limit\"|\"infeasible\", \"x\": [...]|null,
   \"objective\": number|null, \"iterations\": k,
   \"active\": [{\"row\": i, \"side\": \"lower\"|\"upper\"|\"equal\", \"multiplier\": l}],
   \"solve_time_s\": t}
Rows are numbered rows of A first, then row m + j for the bound on x_j;
H x + g = sum_i multiplier_i a_i over the listed rows.

Exit status: 0 optimal or iteration_limit, 1 infeasible (JSON still
printed), 2 invalid input or options (one line on stderr, nothing on stdout).";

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
}

#[derive(Args, Debug)]
struct SolveArgs {
    /// The problem file (JSON; see `qp solve --help` for the format).
    #[arg(value_name = "FILE")]
    file: PathBuf,

    /// exact (classical active set, the answer satisfies KKT) or add-only
    /// (the paper: rows are never removed; feasible, possibly sub-optimal).
    /// [default: exact]
    #[arg(long, value_name = "MODE", allow_hyphen_values = true)]
    mode: Option<String>,

    /// Range-space backend: cholesky, gram-schmidt or gram [default: gram
    /// when the rows (A and bounds) number at most 4n and at most 3000,
    /// else cholesky]. gram forms G = M M' at setup (m^2 n / 2 flops) and
    /// then iterates in O(m m_a) without n; a cold solve takes about m_a
    /// phase-1 iterations, so for m up to a few n this is the fastest even
    /// for a single solve (measured: 100 x 200 rows, gram 9 ms, cholesky
    /// 37 ms). Beyond, forming G costs more than it saves and cholesky,
    /// O(m n) per iteration with nothing formed up front, is faster.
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

/// The validated options of `qp solve`.
struct Options {
    mode: Mode,
    backend: Option<BackendKind>,
    max_iter: Option<usize>,
    tol: Option<f64>,
}

/// The data of a problem file, checked for shape and numbers.
struct ProblemData {
    n: usize,
    h: Vec<f64>,
    g: Vec<f64>,
    /// `A`, `lb`, `ub`, if `A` has rows.
    constraints: Option<Constraints>,
    x_lb: Option<Vec<f64>>,
    x_ub: Option<Vec<f64>>,
    x0: Option<Vec<f64>>,
}

/// The rows `lb <= A x <= ub`: `A` row-major, `m x n`.
struct Constraints {
    m: usize,
    a: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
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
            "missing command: usage is 'qp solve FILE [OPTIONS]' (try 'qp --help')".to_string(),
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
    Outcome::Error(format!("{msg} (try 'qp solve --help')"))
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

    let h = RowMatrix::from_row_major(n, n, data.h).ok_or("H: wrong dimension")?;
    let mut qp = QpProblem::new(h, data.g).map_err(|e| e.to_string())?;
    let m = match data.constraints {
        Some(Constraints { m, a, lb, ub }) => {
            let a = RowMatrix::from_row_major(m, n, a).ok_or("A: wrong dimension")?;
            qp = qp.with_constraints(a, lb, ub).map_err(|e| e.to_string())?;
            m
        }
        None => 0,
    };
    qp = qp
        .with_bounds(data.x_lb, data.x_ub)
        .map_err(|e| e.to_string())?;

    let t0 = Instant::now();
    let rows = m + if qp.has_bounds() { n } else { 0 };
    let kind = opts.backend.unwrap_or(default_backend(n, rows));
    let mut solver = QpSolver::new(&qp, kind).map_err(|e| e.to_string())?;
    solver.settings.mode = opts.mode;
    if let Some(k) = opts.max_iter {
        solver.settings.max_iter = Some(k);
    }
    if let Some(t) = opts.tol {
        solver.settings.feas_tol = t;
        solver.settings.dual_tol = t;
    }
    let sol = match &data.x0 {
        Some(x0) => solver.solve_warm(x0, &[]).map_err(|e| e.to_string())?,
        None => solver.solve(),
    };
    let solve_time_s = t0.elapsed().as_secs_f64();

    if sol.status == Status::NumericalFailure {
        return Err(
            "the solve produced a non-finite value; the magnitudes of H, g, A or the \
                    bounds are too large for double precision"
                .to_string(),
        );
    }
    let infeasible = sol.status == Status::Infeasible;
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

/// The backend `qp solve` uses when `--backend` is not given (see its help).
fn default_backend(n: usize, rows: usize) -> BackendKind {
    if rows <= 4 * n && rows <= 3000 {
        BackendKind::Gram
    } else {
        BackendKind::Cholesky
    }
}

// ---------------------------------------------------------------------------
// Reading and checking the problem file.

fn read_problem(path: &Path) -> Result<ProblemData, String> {
    let shown = path.display();
    let bytes = std::fs::read(path).map_err(|e| format!("{shown}: cannot read the file: {e}"))?;
    let root: Value = serde_json::from_slice(&bytes).map_err(|e| json_error(&bytes, &e, path))?;
    let obj = root.as_object().ok_or_else(|| {
        format!(
            "{shown}: the problem must be a JSON object, got {}",
            kind(&root)
        )
    })?;
    let present = |key: &str| obj.get(key).filter(|v| !v.is_null());

    if let Some(name) = present("name") {
        if !name.is_string() {
            return Err(format!("name: expected a string, got {}", kind(name)));
        }
    }

    // H fixes n.
    let hv = obj
        .get("H")
        .ok_or("H: missing (the n x n Hessian is required)")?;
    let hrows = hv
        .as_array()
        .ok_or_else(|| format!("H: expected an array of rows, got {}", kind(hv)))?;
    let n = hrows.len();
    if n == 0 {
        return Err("H: empty (the problem needs at least one variable)".to_string());
    }
    let h = matrix(hrows, "H", n, "H must be n x n with n = its number of rows")?;

    let gv = obj
        .get("g")
        .ok_or("g: missing (the linear cost is required)")?;
    let g = vector(gv, "g", n, "n, the size of H", None)?;

    let constraints = match present("A") {
        Some(av) => {
            let arows = av
                .as_array()
                .ok_or_else(|| format!("A: expected an array of rows, got {}", kind(av)))?;
            let m = arows.len();
            let a = matrix(arows, "A", n, "A must have n columns, n = the size of H")?;
            let bound = |key: &'static str, inf: f64| -> Result<Vec<f64>, String> {
                match present(key) {
                    Some(v) => vector(v, key, m, "m, the number of rows of A", Some(inf)),
                    None if m == 0 => Ok(Vec::new()),
                    None => Err(format!(
                        "{key}: missing (required with A; use null entries for rows without \
                         this bound)"
                    )),
                }
            };
            let lb = bound("lb", f64::NEG_INFINITY)?;
            let ub = bound("ub", f64::INFINITY)?;
            if m == 0 {
                None
            } else {
                Some(Constraints { m, a, lb, ub })
            }
        }
        None => {
            for key in ["lb", "ub"] {
                if let Some(v) = present(key) {
                    let empty = v.as_array().is_some_and(|a| a.is_empty());
                    if !empty {
                        return Err(format!(
                            "{key}: given without A (bounds on rows need the rows A)"
                        ));
                    }
                }
            }
            None
        }
    };

    let x_lb = present("x_lb")
        .map(|v| vector(v, "x_lb", n, "n, the size of H", Some(f64::NEG_INFINITY)))
        .transpose()?;
    let x_ub = present("x_ub")
        .map(|v| vector(v, "x_ub", n, "n, the size of H", Some(f64::INFINITY)))
        .transpose()?;
    let x0 = present("x0")
        .map(|v| vector(v, "x0", n, "n, the size of H", None))
        .transpose()?;

    Ok(ProblemData {
        n,
        h,
        g,
        constraints,
        x_lb,
        x_ub,
        x0,
    })
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// A finite number; `null` only where `null_as` says what it stands for.
fn number(v: &Value, field: &dyn Fn() -> String, null_as: Option<f64>) -> Result<f64, String> {
    match v {
        Value::Number(x) => match x.as_f64() {
            Some(f) if f.is_finite() => Ok(f),
            _ => Err(format!("{}: {x} is not a finite number", field())),
        },
        Value::Null => null_as.ok_or_else(|| {
            format!(
                "{}: expected a number, got null (null is allowed only in lb, ub, x_lb, x_ub)",
                field()
            )
        }),
        Value::String(s) if looks_non_finite(s) => Err(format!(
            "{}: non-finite number {s:?} (the problem must be finite; use null for an infinite \
             bound)",
            field()
        )),
        other => Err(format!(
            "{}: expected a number, got {}",
            field(),
            kind(other)
        )),
    }
}

fn looks_non_finite(s: &str) -> bool {
    let t = s.trim().trim_start_matches(['+', '-']).to_ascii_lowercase();
    matches!(t.as_str(), "nan" | "inf" | "infinity")
}

/// A vector of `len` numbers.
fn vector(
    v: &Value,
    field: &'static str,
    len: usize,
    why: &str,
    null_as: Option<f64>,
) -> Result<Vec<f64>, String> {
    let arr = v
        .as_array()
        .ok_or_else(|| format!("{field}: expected an array of numbers, got {}", kind(v)))?;
    if arr.len() != len {
        return Err(format!(
            "{field}: wrong length, expected {len} ({why}), got {}",
            arr.len()
        ));
    }
    arr.iter()
        .enumerate()
        .map(|(i, x)| number(x, &|| format!("{field}[{i}]"), null_as))
        .collect()
}

/// Rows of `cols` numbers each, row-major.
fn matrix(rows: &[Value], field: &'static str, cols: usize, why: &str) -> Result<Vec<f64>, String> {
    let mut data = Vec::with_capacity(rows.len().saturating_mul(cols));
    for (i, row) in rows.iter().enumerate() {
        let r = row.as_array().ok_or_else(|| {
            format!(
                "{field}[{i}]: expected a row (an array of numbers), got {}",
                kind(row)
            )
        })?;
        if r.len() != cols {
            return Err(format!(
                "{field}[{i}]: wrong row length, expected {cols} ({why}), got {}",
                r.len()
            ));
        }
        for (j, x) in r.iter().enumerate() {
            data.push(number(x, &|| format!("{field}[{i}][{j}]"), None)?);
        }
    }
    Ok(data)
}

/// A one-line message for a JSON syntax error, naming the top-level field
/// it lies in when there is one.
fn json_error(text: &[u8], e: &serde_json::Error, path: &Path) -> String {
    let offset = byte_offset(text, e.line(), e.column());
    let field = top_level_key(text, offset);
    let token = token_at(text, offset);
    let where_ = match &field {
        Some(k) => format!("{k}: "),
        None => format!("{}: ", path.display()),
    };
    if looks_non_finite(&token) {
        return format!(
            "{where_}non-finite number {token} at line {} column {} (JSON has no NaN or \
             infinity; the problem must be finite, use null for an infinite bound)",
            e.line(),
            e.column()
        );
    }
    if e.to_string().starts_with("number out of range") {
        return format!(
            "{where_}number out of range at line {} column {} (not a finite double)",
            e.line(),
            e.column()
        );
    }
    let what = match e.classify() {
        serde_json::error::Category::Eof => "malformed JSON (unexpected end of file)",
        serde_json::error::Category::Io => "cannot read the file",
        _ => "malformed JSON",
    };
    format!("{where_}{what}: {e}")
}

/// Byte offset of a 1-based line and column (serde_json counts bytes).
fn byte_offset(text: &[u8], line: usize, column: usize) -> usize {
    let mut start = 0;
    let mut l = 1;
    while l < line {
        match text[start..].iter().position(|&b| b == b'\n') {
            Some(p) => start += p + 1,
            None => return text.len(),
        }
        l += 1;
    }
    (start + column.saturating_sub(1)).min(text.len())
}

/// The identifier-like token around `offset` (for NaN/Infinity detection).
fn token_at(text: &[u8], offset: usize) -> String {
    let is_tok = |b: u8| b.is_ascii_alphanumeric() || matches!(b, b'+' | b'-' | b'.');
    let mut s = offset.min(text.len());
    while s > 0 && is_tok(text[s - 1]) {
        s -= 1;
    }
    let mut e = offset.min(text.len());
    while e < text.len() && is_tok(text[e]) {
        e += 1;
    }
    String::from_utf8_lossy(&text[s..e]).into_owned()
}

/// The key of the top-level object member that contains `offset`, if any.
fn top_level_key(text: &[u8], offset: usize) -> Option<String> {
    let end = offset.min(text.len());
    let mut depth = 0usize;
    let mut key: Option<(usize, usize)> = None;
    let mut last_string: Option<(usize, usize)> = None;
    let mut i = 0;
    while i < end {
        match text[i] {
            b'"' => {
                let start = i + 1;
                i += 1;
                while i < end && text[i] != b'"' {
                    if text[i] == b'\\' {
                        i += 1;
                    }
                    i += 1;
                }
                if depth == 1 {
                    last_string = Some((start, i.min(end)));
                }
            }
            b':' if depth == 1 => key = last_string.take(),
            b',' if depth == 1 => key = None,
            b'{' | b'[' => depth += 1,
            b'}' | b']' => depth = depth.saturating_sub(1),
            _ => {}
        }
        i += 1;
    }
    if depth == 0 {
        return None;
    }
    key.map(|(s, e)| String::from_utf8_lossy(&text[s..e]).into_owned())
}
