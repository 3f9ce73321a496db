//! The problem file of problem-format.md, parsed on the library: the path
//! a `qp solve FILE` takes, up to the point where the binary prints.
//!
//! The `qp` binary keeps its own parser private (in `qp-core/src/bin/qp.rs`);
//! the test `tests/qp_cli.rs` drives the binary itself over the same corpus.

use crate::check::Extra;
use crate::{build, Built};
use serde_json::Value;

/// Largest problem the fuzz body accepts (keeps an execution short).
pub const MAX_N: usize = 40;
/// Largest number of rows of `A`.
pub const MAX_M: usize = 120;

/// A parsed problem file: the built QP (or its typed refusal) and its start.
pub struct Parsed {
    /// The QP or the library's refusal.
    pub built: Built,
    /// `x0` (zeros if the file has none) for the warm-start checks.
    pub extra: Extra,
}

fn number(v: &Value, field: &str, null_as: Option<f64>) -> Result<f64, String> {
    match v {
        Value::Number(x) => x
            .as_f64()
            .ok_or_else(|| format!("{field}: not a number: {x}")),
        Value::Null => null_as.ok_or_else(|| format!("{field}: null is not allowed here")),
        other => Err(format!("{field}: expected a number, got {}", kind(other))),
    }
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

fn vector(v: &Value, field: &str, null_as: Option<f64>) -> Result<Vec<f64>, String> {
    let arr = v
        .as_array()
        .ok_or_else(|| format!("{field}: expected an array, got {}", kind(v)))?;
    if arr.len() > MAX_M.max(MAX_N) {
        return Err(format!("{field}: too long for the fuzz body"));
    }
    arr.iter()
        .enumerate()
        .map(|(i, x)| number(x, &format!("{field}[{i}]"), null_as))
        .collect()
}

fn matrix(v: &Value, field: &str, cols: Option<usize>) -> Result<(usize, usize, Vec<f64>), String> {
    let arr = v
        .as_array()
        .ok_or_else(|| format!("{field}: expected an array of rows, got {}", kind(v)))?;
    let rows = arr.len();
    let mut data = Vec::new();
    let mut width = cols;
    for (i, r) in arr.iter().enumerate() {
        let row = vector(r, &format!("{field}[{i}]"), None)?;
        let w = *width.get_or_insert(row.len());
        if row.len() != w {
            return Err(format!("{field}[{i}]: {} entries, expected {w}", row.len()));
        }
        data.extend(row);
    }
    Ok((rows, width.unwrap_or(0), data))
}

/// Parse a problem file. `Err` is the one-line message of a malformed file
/// (not JSON, wrong types, ragged rows); data the library must judge
/// (dimensions of vectors, symmetry, definiteness, bounds) goes through the
/// library's validation in [`build`].
pub fn parse_problem(text: &[u8]) -> Result<Parsed, String> {
    let root: Value =
        serde_json::from_slice(text).map_err(|e| format!("not a JSON problem: {e}"))?;
    let obj = root
        .as_object()
        .ok_or_else(|| format!("the problem must be a JSON object, got {}", kind(&root)))?;
    let present = |k: &str| obj.get(k).filter(|v| !v.is_null());
    let hv = obj.get("H").ok_or("H: missing")?;
    let (n, hc, h) = matrix(hv, "H", None)?;
    if n == 0 || n > MAX_N {
        return Err(format!("H: {n} rows (1 to {MAX_N} here)"));
    }
    if hc != n {
        return Err(format!("H: {n} x {hc}, expected square"));
    }
    let g = vector(obj.get("g").ok_or("g: missing")?, "g", None)?;
    let (m, a, lb, ub) = match present("A") {
        Some(av) => {
            let (m, _, a) = matrix(av, "A", Some(n))?;
            if m > MAX_M {
                return Err(format!("A: {m} rows (at most {MAX_M} here)"));
            }
            let lb = match present("lb") {
                Some(v) => vector(v, "lb", Some(f64::NEG_INFINITY))?,
                None if m == 0 => Vec::new(),
                None => return Err("lb: missing (required with A)".into()),
            };
            let ub = match present("ub") {
                Some(v) => vector(v, "ub", Some(f64::INFINITY))?,
                None if m == 0 => Vec::new(),
                None => return Err("ub: missing (required with A)".into()),
            };
            (m, a, lb, ub)
        }
        None => (0, Vec::new(), Vec::new(), Vec::new()),
    };
    let x_lb = present("x_lb")
        .map(|v| vector(v, "x_lb", Some(f64::NEG_INFINITY)))
        .transpose()?;
    let x_ub = present("x_ub")
        .map(|v| vector(v, "x_ub", Some(f64::INFINITY)))
        .transpose()?;
    let bounds = match (x_lb, x_ub) {
        (None, None) => None,
        (lo, hi) => Some((
            lo.unwrap_or_else(|| vec![f64::NEG_INFINITY; n]),
            hi.unwrap_or_else(|| vec![f64::INFINITY; n]),
        )),
    };
    let x0 = match present("x0") {
        Some(v) => vector(v, "x0", None)?,
        None => vec![0.0; n],
    };
    let built = build(n, h, g, m, a, lb, ub, bounds);
    Ok(Parsed {
        built,
        extra: Extra {
            x0,
            ..Extra::default()
        },
    })
}
