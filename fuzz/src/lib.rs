//! Fuzz target bodies for qp-core and lmpc-walking, shared by the
//! libFuzzer binaries in `fuzz_targets/` (nightly, `--features fuzzing`)
//! and by the stable `cargo test -p qp-fuzz` replay of `corpus/` and
//! `artifacts/`.
//!
//! Every body panics exactly when it finds a bug: a panic inside the
//! library, an answer that breaks the KKT conditions (at a tolerance scaled
//! the way the solver scales its own problem), an infeasible point returned
//! as feasible, a refusal whose typed error does not match the data, or two
//! backends that disagree.

#![warn(missing_docs)]

pub mod check;
pub mod text;
pub mod walking;

use check::{check_problem, Extra, Reached};
use qp_core::{QpError, QpProblem, RowMatrix};
use std::path::{Path, PathBuf};

/// Reads fuzz bytes as the pieces of a QP; past the end it yields zeros,
/// so every input decodes to some problem.
pub struct Bytes<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Bytes<'a> {
    /// A reader over `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Bytes { data, at: 0 }
    }

    /// The next byte (0 past the end).
    pub fn byte(&mut self) -> u8 {
        let b = self.data.get(self.at).copied().unwrap_or(0);
        self.at += 1;
        b
    }

    /// Whether bytes are left.
    pub fn is_empty(&self) -> bool {
        self.at >= self.data.len()
    }

    /// A number. Most bytes give a small value in `[-5, 5)` in steps of
    /// 1/16; the rest select the hostile ones: zero, negative zero, tiny,
    /// subnormal, huge, the 1e20 infinity threshold, infinities, NaN, raw
    /// bit patterns, and values a hair away from simple ones.
    pub fn value(&mut self) -> f64 {
        let t = self.byte();
        if t < 160 {
            return (f64::from(t) - 80.0) / 16.0;
        }
        match (t - 160) % 24 {
            0 => 0.0,
            1 => -0.0,
            2 => 1e-300,
            3 => -1e-300,
            4 => 5e-324,
            5 => 1e300,
            6 => -1e300,
            7 => 1e19,
            8 => 1e20,
            9 => -1e20,
            10 => f64::INFINITY,
            11 => f64::NEG_INFINITY,
            12 => f64::NAN,
            13 => {
                let mut b = [0u8; 8];
                for x in &mut b {
                    *x = self.byte();
                }
                f64::from_le_bytes(b)
            }
            14 => 1.0 + f64::EPSILON,
            15 => 1.0 - f64::EPSILON,
            16 => 1e-8 * (f64::from(self.byte()) - 128.0),
            17 => 1e8 * (f64::from(self.byte()) - 128.0),
            18 => 1e-150,
            19 => 1e150,
            20 => f64::MIN_POSITIVE,
            21 => f64::MAX,
            22 => 1e-12,
            _ => f64::from(self.byte() as i8),
        }
    }

    /// A finite number: non-finite values become 0.
    pub fn finite(&mut self) -> f64 {
        let v = self.value();
        if v.is_finite() {
            v
        } else {
            0.0
        }
    }
}

/// Target 1: a QP from arbitrary bytes (n <= 6, m <= 2n + 1) through
/// validation and every backend and mode; see [`check::check_problem`].
///
/// Layout: `n`, `m`, flags, a conditioning byte, then `H` (raw entries, or
/// the factor `B` of `H = B B' + d I`), `g`, the rows of `A` (each may be a
/// near-duplicate, exact duplicate or negation of the previous one), the
/// bounds (around a decoded point `xf` when the problem is feasible by
/// design, raw otherwise), simple bounds, and a start point and working set
/// for the warm-start checks.
pub fn qp_bytes(data: &[u8]) -> Reached {
    let (built, extra) = decode_qp_bytes(data);
    check_problem(built, &extra)
}

/// The problem and starts that [`qp_bytes`] decodes from `data`.
pub fn decode_qp_bytes(data: &[u8]) -> (Built, Extra) {
    let mut b = Bytes::new(data);
    let n = 1 + usize::from(b.byte()) % 6;
    let m = usize::from(b.byte()) % (2 * n + 2);
    let flags = b.byte();
    let raw_h = flags & 1 != 0;
    let simple_bounds = flags & 2 != 0;
    let by_design = flags & 4 != 0;
    let dup_rows = flags & 8 != 0;
    let max_iter = match (flags >> 4) & 3 {
        0 | 1 => None,
        2 => Some(usize::from(b.byte() % 4)),
        _ => Some(usize::from(b.byte())),
    };
    let new_cost = flags & 64 != 0;
    let cond = b.byte();

    // H.
    let mut h = vec![0.0; n * n];
    if raw_h {
        for x in h.iter_mut() {
            *x = b.value();
        }
        // Mostly symmetric: mirror the upper triangle unless told not to.
        if cond & 1 == 0 {
            for i in 0..n {
                for j in 0..i {
                    h[i * n + j] = h[j * n + i];
                }
            }
        }
    } else {
        let f: Vec<f64> = (0..n * n).map(|_| b.value()).collect();
        let d = 10f64.powi(-i32::from(cond % 13));
        for i in 0..n {
            for j in 0..n {
                let s: f64 = (0..n).map(|k| f[i * n + k] * f[j * n + k]).sum();
                h[i * n + j] = s + if i == j { d } else { 0.0 };
            }
        }
    }
    let g: Vec<f64> = (0..n).map(|_| b.value()).collect();

    // A, with near-duplicate rows.
    let mut a = vec![0.0; m * n];
    for i in 0..m {
        let kind = if dup_rows && i > 0 { b.byte() % 5 } else { 4 };
        for j in 0..n {
            let prev = if i > 0 { a[(i - 1) * n + j] } else { 0.0 };
            a[i * n + j] = match kind {
                0 => prev,
                1 => -prev,
                2 => prev * (1.0 + 1e-12),
                3 => prev + 1e-13 * f64::from(b.byte() % 3),
                _ => b.value(),
            };
        }
    }

    // Bounds.
    let xf: Vec<f64> = (0..n).map(|_| b.finite()).collect();
    let mut lb = vec![0.0; m];
    let mut ub = vec![0.0; m];
    for i in 0..m {
        if by_design {
            let ax: f64 = (0..n).map(|j| a[i * n + j] * xf[j]).sum();
            let kind = b.byte() % 5;
            let slack = b.finite().abs();
            (lb[i], ub[i]) = match kind {
                0 => (ax, ax),
                1 => (ax - slack, f64::INFINITY),
                2 => (f64::NEG_INFINITY, ax + slack),
                3 => (ax - slack, ax + slack),
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            };
        } else {
            lb[i] = b.value();
            ub[i] = b.value();
        }
    }
    let bounds = if simple_bounds {
        let mut lo = vec![0.0; n];
        let mut hi = vec![0.0; n];
        for j in 0..n {
            if by_design {
                let s = b.finite().abs();
                lo[j] = xf[j] - s;
                hi[j] = xf[j] + s;
            } else {
                lo[j] = b.value();
                hi[j] = b.value();
            }
        }
        Some((lo, hi))
    } else {
        None
    };

    let extra = Extra {
        max_iter,
        x0: (0..n).map(|_| b.value()).collect(),
        warm: (0..usize::from(b.byte() % 4))
            .map(|_| (usize::from(b.byte()), b.byte()))
            .collect(),
        new_g: if new_cost {
            Some((0..n).map(|_| b.value()).collect())
        } else {
            None
        },
        feasible_point: if by_design && xf.iter().all(|x| x.is_finite()) {
            Some(xf)
        } else {
            None
        },
    };

    (build(n, h, g, m, a, lb, ub, bounds), extra)
}

/// A QP from row-major pieces through the validating constructors; the
/// inputs travel along so that a refusal can be checked against them.
#[allow(clippy::too_many_arguments)]
pub fn build(
    n: usize,
    h: Vec<f64>,
    g: Vec<f64>,
    m: usize,
    a: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    bounds: Option<(Vec<f64>, Vec<f64>)>,
) -> Built {
    let raw = Raw {
        n,
        h: h.clone(),
        g: g.clone(),
        m,
        a: a.clone(),
        lb: lb.clone(),
        ub: ub.clone(),
        bounds: bounds.clone(),
    };
    let result = (|| {
        let hm = RowMatrix::from_row_major(n, n, h).expect("sized by the caller");
        let am = RowMatrix::from_row_major(m, n, a).expect("sized by the caller");
        let qp = QpProblem::new(hm, g)?.with_constraints(am, lb, ub)?;
        match bounds {
            Some((lo, hi)) => qp.with_bounds(Some(lo), Some(hi)),
            None => Ok(qp),
        }
    })();
    Built { raw, result }
}

/// The data a QP was built from.
#[derive(Debug, Clone)]
pub struct Raw {
    /// Variables.
    pub n: usize,
    /// `H`, row-major.
    pub h: Vec<f64>,
    /// `g`.
    pub g: Vec<f64>,
    /// Rows of `A`.
    pub m: usize,
    /// `A`, row-major.
    pub a: Vec<f64>,
    /// Row lower bounds.
    pub lb: Vec<f64>,
    /// Row upper bounds.
    pub ub: Vec<f64>,
    /// Simple bounds.
    pub bounds: Option<(Vec<f64>, Vec<f64>)>,
}

/// A QP, or the typed error that refused it, with the data it came from.
#[derive(Debug)]
pub struct Built {
    /// The inputs.
    pub raw: Raw,
    /// The outcome of validation.
    pub result: Result<QpProblem, QpError>,
}

/// Target 2: arbitrary text through the problem-file parser of
/// [`text::parse_problem`] (the contract of [`qp_core::format`], on the
/// library) and the solve path. Not a JSON problem: a one-line message.
/// `None`: the file was malformed (its message was checked).
pub fn qp_text(data: &[u8]) -> Option<Reached> {
    match text::parse_problem(data) {
        Err(msg) => {
            assert!(
                !msg.is_empty() && !msg.contains('\n'),
                "parser message must be one non-empty line: {msg:?}"
            );
            None
        }
        Ok(parsed) => Some(check_problem(parsed.built, &parsed.extra)),
    }
}

/// Files of `dir` (not recursing), sorted; none if it does not exist.
pub fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.is_file())
            .collect(),
        Err(_) => Vec::new(),
    };
    out.sort();
    out
}

/// Run `body` over every file of `dirs`, catching panics; the files that
/// failed, each with its panic message.
pub fn replay<T>(dirs: &[PathBuf], body: fn(&[u8]) -> T) -> (usize, Vec<(PathBuf, String)>) {
    let mut count = 0;
    let mut failed = Vec::new();
    for dir in dirs {
        for file in files_in(dir) {
            let data = std::fs::read(&file).expect("readable corpus file");
            count += 1;
            if let Err(e) = std::panic::catch_unwind(|| {
                body(&data);
            }) {
                let msg = e
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "non-string panic".to_string());
                failed.push((file, msg));
            }
        }
    }
    (count, failed)
}
