//! The `qp` command's problem file ([`qp_core::format`]), parsed on the library: the path
//! a `qp solve FILE` takes, up to the point where the binary prints.
//!
//! The parser is qp-core's own [`qp_core::format::parse_problem`], the one
//! the `qp` binary uses; this adds size limits and builds the QP. The test
//! `tests/qp_cli.rs` drives the binary itself over the same corpus.

use crate::check::Extra;
use crate::{build, Built};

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

/// Parse a problem file. `Err` is the one-line message of a malformed file
/// (not JSON, wrong types, ragged rows, wrong lengths) or one beyond the size
/// limits; what the library must judge (symmetry, definiteness, bounds) goes
/// through its validation in [`build`].
pub fn parse_problem(text: &[u8]) -> Result<Parsed, String> {
    let d = qp_core::format::parse_problem(text, "input")?;
    let n = d.n;
    if n > MAX_N {
        return Err(format!("H: {n} rows (1 to {MAX_N} here)"));
    }
    let (m, a, lb, ub) = match d.constraints {
        Some(c) if c.m > MAX_M => return Err(format!("A: {} rows (at most {MAX_M} here)", c.m)),
        Some(c) => (c.m, c.a, c.lb, c.ub),
        None => (0, Vec::new(), Vec::new(), Vec::new()),
    };
    let bounds = match (d.x_lb, d.x_ub) {
        (None, None) => None,
        (lo, hi) => Some((
            lo.unwrap_or_else(|| vec![f64::NEG_INFINITY; n]),
            hi.unwrap_or_else(|| vec![f64::INFINITY; n]),
        )),
    };
    let x0 = d.x0.unwrap_or_else(|| vec![0.0; n]);
    let built = build(n, d.h, d.g, m, a, lb, ub, bounds);
    Ok(Parsed {
        built,
        extra: Extra {
            x0,
            ..Extra::default()
        },
    })
}
