//! The problem file of the `qp` command: reading and checking it.
//!
//! The file is one JSON object:
//!
//! ```text
//! {
//!   "name": "optional string",
//!   "H":  [[...], ...],      n x n, row-major, symmetric positive semidefinite
//!   "g":  [...],             n
//!   "A":  [[...], ...],      m x n, optional (no rows if absent)
//!   "lb": [number|null],     m, null = -infinity   (required with A)
//!   "ub": [number|null],     m, null = +infinity   (required with A)
//!   "x_lb": [number|null],   n, optional simple bounds on x
//!   "x_ub": [number|null],   n, optional
//!   "x0": [...]              n, optional start point (a hint: repaired if infeasible)
//! }
//! ```
//!
//! for `min 1/2 x'Hx + g'x  s.t.  lb <= A x <= ub,  x_lb <= x <= x_ub`.
//! `lb_i == ub_i` is an equality; a bound of magnitude `1e20` or more is
//! infinite; a top-level `null` for an optional field counts as absent and
//! unknown fields are ignored. The answer `qp solve` prints, its exit
//! statuses and its options are documented in `qp solve --help` (the
//! binary's `FORMAT_HELP`). The contract only grows by optional fields.
//!
//! Shared by the `qp` command and the fuzz target that feeds it arbitrary
//! text, so that both exercise the same parser. Values are checked by hand
//! from a [`serde_json::Value`], so each problem gets a one-line message
//! naming the field; the numerical checks (symmetry, definiteness, bound
//! order) are [`crate::QpProblem`]'s.

use serde_json::Value;
use std::path::Path;

/// The data of a problem file, checked for shape and numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct ProblemData {
    /// Number of variables.
    pub n: usize,
    /// `H`, row-major `n x n`.
    pub h: Vec<f64>,
    /// `g`.
    pub g: Vec<f64>,
    /// `A`, `lb`, `ub`, if `A` has rows.
    pub constraints: Option<Constraints>,
    /// Simple lower bounds (`null` entries are `-inf`).
    pub x_lb: Option<Vec<f64>>,
    /// Simple upper bounds (`null` entries are `+inf`).
    pub x_ub: Option<Vec<f64>>,
    /// The start point, if given.
    pub x0: Option<Vec<f64>>,
}

/// The rows `lb <= A x <= ub`: `A` row-major, `m x n`.
#[derive(Debug, Clone, PartialEq)]
pub struct Constraints {
    /// Number of rows.
    pub m: usize,
    /// `A`, row-major `m x n`.
    pub a: Vec<f64>,
    /// Row lower bounds (`null` entries are `-inf`).
    pub lb: Vec<f64>,
    /// Row upper bounds (`null` entries are `+inf`).
    pub ub: Vec<f64>,
}

/// Read and check the problem file at `path`, or standard input for `-`
/// (the file name, or "standard input", starts the messages about the file
/// itself).
pub fn read_problem(path: &Path) -> Result<ProblemData, String> {
    if path.as_os_str() == "-" {
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut std::io::stdin().lock(), &mut bytes)
            .map_err(|e| format!("standard input: cannot read it: {e}"))?;
        return parse_problem(&bytes, "standard input");
    }
    let bytes = std::fs::read(path)
        .map_err(|e| format!("{}: cannot read the file: {e}", path.display()))?;
    parse_problem(&bytes, &path.display().to_string())
}

/// Check the text of a problem file: JSON, shapes, numbers (`null` only in
/// bounds, `|bound| >= 1e20` left to [`crate::QpProblem`], which makes it
/// infinite). `source` names the text in messages about the JSON itself.
/// Every error is one line naming the field.
pub fn parse_problem(bytes: &[u8], source: &str) -> Result<ProblemData, String> {
    let shown = source;
    let root: Value = serde_json::from_slice(bytes).map_err(|e| json_error(bytes, &e, source))?;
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

/// A system file of `qp mpc`: the [`crate::mpc::LtiSystem`], the initial
/// state and the number of closed-loop steps.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemData {
    /// The system, its cost, horizon and bounds (checked for shape and
    /// numbers; [`crate::mpc::CondensedMpc::new`] checks the rest).
    pub system: crate::mpc::LtiSystem,
    /// The initial state `x0`, `nx`.
    pub x0: Vec<f64>,
    /// `steps`, if given (a positive integer).
    pub steps: Option<usize>,
}

/// Read and check the system file of `qp mpc` at `path` (`-`: standard
/// input), as [`read_problem`] does for a problem file.
pub fn read_system(path: &Path) -> Result<SystemData, String> {
    if path.as_os_str() == "-" {
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut std::io::stdin().lock(), &mut bytes)
            .map_err(|e| format!("standard input: cannot read it: {e}"))?;
        return parse_system(&bytes, "standard input");
    }
    let bytes = std::fs::read(path)
        .map_err(|e| format!("{}: cannot read the file: {e}", path.display()))?;
    parse_system(&bytes, &path.display().to_string())
}

/// Check the text of a system file: `A` (`nx x nx`, fixes `nx`), `B`
/// (`nx x nu`, fixes `nu`), `Q` (`nx x nx`), `R` (`nu x nu`), optional `P`
/// (`nx x nx`), `N` (a positive integer), `x0` (`nx`), optional `u_min`,
/// `u_max` (`nu`), `x_min`, `x_max` (`nx`; `null` entries unbounded) and
/// `steps` (a positive integer). Every error is one line naming the field.
pub fn parse_system(bytes: &[u8], source: &str) -> Result<SystemData, String> {
    let root: Value = serde_json::from_slice(bytes).map_err(|e| json_error(bytes, &e, source))?;
    let obj = root.as_object().ok_or_else(|| {
        format!(
            "{source}: the system must be a JSON object, got {}",
            kind(&root)
        )
    })?;
    let present = |key: &str| obj.get(key).filter(|v| !v.is_null());
    let rows_of = |key: &'static str, what: &str| -> Result<&Vec<Value>, String> {
        let v = present(key).ok_or_else(|| format!("{key}: missing ({what} is required)"))?;
        v.as_array()
            .ok_or_else(|| format!("{key}: expected an array of rows, got {}", kind(v)))
    };
    let count = |key: &'static str| -> Result<Option<usize>, String> {
        match present(key) {
            None => Ok(None),
            Some(v) => match v.as_u64() {
                Some(k) if k > 0 && k <= 1_000_000_000 => Ok(Some(k as usize)),
                _ => Err(format!("{key}: expected a positive integer, got {v}")),
            },
        }
    };

    let arows = rows_of("A", "the nx x nx state matrix")?;
    let nx = arows.len();
    if nx == 0 {
        return Err("A: empty (the system needs at least one state)".to_string());
    }
    let a = matrix(
        arows,
        "A",
        nx,
        "A must be nx x nx with nx = its number of rows",
    )?;
    let brows = rows_of("B", "the nx x nu input matrix")?;
    if brows.len() != nx {
        return Err(format!(
            "B: wrong number of rows, expected {nx} (nx, the size of A), got {}",
            brows.len()
        ));
    }
    let nu = match brows[0].as_array() {
        Some(r) if !r.is_empty() => r.len(),
        Some(_) => return Err("B[0]: empty (the system needs at least one input)".to_string()),
        None => {
            return Err(format!(
                "B[0]: expected a row (an array of numbers), got {}",
                kind(&brows[0])
            ))
        }
    };
    let b = matrix(brows, "B", nu, "nu, the length of B[0]")?;
    let square = |key: &'static str, size: usize, what: &str, rows: &Vec<Value>| {
        if rows.len() != size {
            return Err(format!(
                "{key}: wrong number of rows, expected {size} ({what}), got {}",
                rows.len()
            ));
        }
        matrix(rows, key, size, what)
    };
    let q = square(
        "Q",
        nx,
        "nx, the size of A",
        rows_of("Q", "the nx x nx state weight")?,
    )?;
    let r = square(
        "R",
        nu,
        "nu, the columns of B",
        rows_of("R", "the nu x nu input weight")?,
    )?;
    let p = match present("P") {
        None => None,
        Some(_) => Some(square("P", nx, "nx, the size of A", rows_of("P", "")?)?),
    };
    let horizon = count("N")?.ok_or("N: missing (the horizon, a positive integer, is required)")?;
    let x0v = present("x0").ok_or("x0: missing (the initial state is required)")?;
    let x0 = vector(x0v, "x0", nx, "nx, the size of A", None)?;
    let inf = f64::INFINITY;
    let bound = |key: &'static str, len: usize, what: &str, null_as: f64| {
        present(key)
            .map(|v| vector(v, key, len, what, Some(null_as)))
            .transpose()
    };
    let u_min = bound("u_min", nu, "nu, the columns of B", -inf)?;
    let u_max = bound("u_max", nu, "nu, the columns of B", inf)?;
    let x_min = bound("x_min", nx, "nx, the size of A", -inf)?;
    let x_max = bound("x_max", nx, "nx, the size of A", inf)?;
    let steps = count("steps")?;
    Ok(SystemData {
        system: crate::mpc::LtiSystem {
            nx,
            nu,
            a,
            b,
            q,
            r,
            p,
            horizon,
            u_min,
            u_max,
            x_min,
            x_max,
        },
        x0,
        steps,
    })
}

/// The problem file (this module's format) of `qp`, as one JSON object:
/// infinite bounds are `null`, `x_lb`/`x_ub` only when it has bounds, `x0`
/// and `name` when given. What `qp solve` reads back as the same problem.
pub fn problem_json(qp: &crate::QpProblem, name: Option<&str>, x0: Option<&[f64]>) -> String {
    let num = |x: f64| -> Value {
        if x.is_finite() {
            serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
        } else {
            Value::Null
        }
    };
    let vec_of = |v: &[f64]| Value::Array(v.iter().map(|&x| num(x)).collect());
    let mat_of =
        |m: &crate::RowMatrix| Value::Array((0..m.rows()).map(|i| vec_of(m.row(i))).collect());
    let mut obj = serde_json::Map::new();
    if let Some(name) = name {
        obj.insert("name".into(), Value::String(name.to_string()));
    }
    obj.insert("H".into(), mat_of(qp.h()));
    obj.insert("g".into(), vec_of(qp.g()));
    if qp.m() > 0 {
        obj.insert("A".into(), mat_of(qp.a()));
        obj.insert("lb".into(), vec_of(qp.lb()));
        obj.insert("ub".into(), vec_of(qp.ub()));
    }
    if let (Some(lo), Some(hi)) = (qp.x_lb(), qp.x_ub()) {
        obj.insert("x_lb".into(), vec_of(lo));
        obj.insert("x_ub".into(), vec_of(hi));
    }
    if let Some(x0) = x0 {
        obj.insert("x0".into(), vec_of(x0));
    }
    Value::Object(obj).to_string()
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
fn json_error(text: &[u8], e: &serde_json::Error, source: &str) -> String {
    let offset = byte_offset(text, e.line(), e.column());
    let field = top_level_key(text, offset);
    let token = token_at(text, offset);
    // The field as written, escaped if it holds a control character (an
    // unterminated key can run past a line end): the message stays one
    // line.
    let where_ = match &field {
        Some(k) if k.chars().any(char::is_control) => format!("{}: ", k.escape_debug()),
        Some(k) => format!("{k}: "),
        None => format!("{source}: "),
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
