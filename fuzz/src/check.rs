//! The oracle: what every solve of a fuzzed QP must satisfy.
//!
//! Tolerances are scaled the way the solver scales its own problem: in the
//! LDP variable `v = L'x` (`H = L L'`), where a row `a` has length
//! `||a||_{H^-1} = ||L^-1 a||`. A bound violation `viol` of row `a` is
//! accepted if `viol <= 1e-7 (||a||_{H^-1} + |b| + sum_j |a_j x_j|)`
//! (the solver works to 1e-9 of that); stationarity is checked as
//! `||v + p - sum_i lam_i L^-1 a_i|| <= 1e-7 (||v|| + ||p|| + sum_i |lam_i|
//! ||a_i||_{H^-1})`, and a wrongly signed multiplier counts by its weight
//! `|lam_i| ||a_i||_{H^-1}` against the same scale.

use crate::{Built, Raw};
use qp_core::{
    ActiveConstraint, BackendKind, Mode, QpError, QpProblem, QpSolver, Side, Solution, Start,
    Status,
};

/// Relative tolerance of the checks.
pub const TOL: f64 = 1e-7;
/// The largest condition number of `H` at which answers are KKT-checked.
pub const KKT_COND: f64 = 1e9;
/// Relative tolerance when two answers' objectives are compared.
pub const OBJ_TOL: f64 = 1e-6;

/// What the fuzz input adds to the QP: limits and starts.
#[derive(Debug, Clone, Default)]
pub struct Extra {
    /// Iteration limit for every solve.
    pub max_iter: Option<usize>,
    /// A start point (arbitrary: may be infeasible, non-finite, wrong length).
    pub x0: Vec<f64>,
    /// A warm-start set: (row, side byte: 0 lower, 1 upper, 2 equal).
    pub warm: Vec<(usize, u8)>,
    /// A new linear cost to solve for after the first round.
    pub new_g: Option<Vec<f64>>,
    /// A point known to satisfy every constraint (the QP was built around it).
    pub feasible_point: Option<Vec<f64>>,
}

/// `Settings::bulk_join` of the second warm solve from the fuzzed start.
const BULK_JOIN: usize = 4;

/// The backends, in the order they are run.
pub const BACKENDS: [BackendKind; 3] = [
    BackendKind::Cholesky,
    BackendKind::GramSchmidt,
    BackendKind::Gram,
];

/// `H = L L'` and the norms the tolerances use.
pub struct Metric {
    n: usize,
    l: Vec<f64>,
}

impl Metric {
    /// Own Cholesky of `H` with the library's pivot test (`l_ii^2 >
    /// 1e-14 h_ii`); `None` where it fails (the checks that need it are
    /// then skipped).
    pub fn new(qp: &QpProblem) -> Option<Metric> {
        let n = qp.n();
        let h = qp.h();
        let mut l = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..=i {
                let mut s = h.row(i)[j];
                for k in 0..j {
                    s -= l[i * n + k] * l[j * n + k];
                }
                if i == j {
                    if s.is_nan() || s <= 1e-14 * h.row(i)[i].abs() || !s.is_finite() {
                        return None;
                    }
                    l[i * n + i] = s.sqrt();
                } else {
                    l[i * n + j] = s / l[j * n + j];
                }
            }
        }
        l.iter().all(|x| x.is_finite()).then_some(Metric { n, l })
    }

    /// `L^-1 a`.
    pub fn solve_l(&self, a: &[f64]) -> Vec<f64> {
        let n = self.n;
        let mut x = a.to_vec();
        for i in 0..n {
            let s: f64 = (0..i).map(|k| self.l[i * n + k] * x[k]).sum();
            x[i] = (x[i] - s) / self.l[i * n + i];
        }
        x
    }

    /// `L' x`.
    pub fn lt_times(&self, x: &[f64]) -> Vec<f64> {
        let n = self.n;
        (0..n)
            .map(|i| (i..n).map(|j| self.l[j * n + i] * x[j]).sum())
            .collect()
    }

    /// The smallest pivot squared over the largest diagonal of `H`: a cheap
    /// lower estimate of how definite `H` is.
    pub fn definiteness(&self) -> f64 {
        let n = self.n;
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for i in 0..n {
            let d = self.l[i * n + i] * self.l[i * n + i];
            lo = lo.min(d);
            hi = hi.max(d);
        }
        lo / hi.max(f64::MIN_POSITIVE)
    }
}

fn norm(x: &[f64]) -> f64 {
    // Scaled to avoid overflow on huge entries.
    let s = x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if s == 0.0 || !s.is_finite() {
        return s;
    }
    s * x.iter().map(|v| (v / s) * (v / s)).sum::<f64>().sqrt()
}

/// The constraint rows of a QP in the output numbering: rows of `A`, then
/// simple bounds as unit rows.
pub struct Rows {
    /// Each row's coefficients, lower and upper bound (cleaned: infinities).
    pub rows: Vec<(Vec<f64>, f64, f64)>,
}

impl Rows {
    /// From the problem.
    pub fn new(qp: &QpProblem) -> Rows {
        let n = qp.n();
        let mut rows = Vec::new();
        for i in 0..qp.m() {
            rows.push((qp.a().row(i).to_vec(), qp.lb()[i], qp.ub()[i]));
        }
        if let (Some(lo), Some(hi)) = (qp.x_lb(), qp.x_ub()) {
            for j in 0..n {
                let mut e = vec![0.0; n];
                e[j] = 1.0;
                rows.push((e, lo[j], hi[j]));
            }
        }
        Rows { rows }
    }
}

/// `a / s` and `s`, with `s` the largest magnitude of `a` (1 for a zero
/// row).
fn unit_row(a: &[f64]) -> (Vec<f64>, f64) {
    let s = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let s = if s > 0.0 && s.is_finite() { s } else { 1.0 };
    (a.iter().map(|v| v / s).collect(), s)
}

/// Scale of a row's feasibility tolerance at `x` for bound `b`.
fn row_scale(a: &[f64], x: &[f64], b: f64, hnorm: f64) -> f64 {
    let ax: f64 = a.iter().zip(x).map(|(u, v)| (u * v).abs()).sum();
    hnorm + if b.is_finite() { b.abs() } else { 0.0 } + ax
}

/// The largest scaled violation of any row at `x` (0 when feasible).
pub fn worst_violation(rows: &Rows, metric: Option<&Metric>, x: &[f64]) -> (f64, usize) {
    let mut worst = (0.0f64, usize::MAX);
    for (r, (a, lo, hi)) in rows.rows.iter().enumerate() {
        // Relative violations do not change when a row and its bounds are
        // scaled: scaled to largest entry 1, `a x` cannot overflow.
        let (a, rs) = unit_row(a);
        let (lo, hi) = (lo / rs, hi / rs);
        let ax: f64 = a.iter().zip(x).map(|(u, v)| u * v).sum();
        let hn = metric.map_or(0.0, |m| norm(&m.solve_l(&a)));
        for (viol, b) in [(lo - ax, lo), (ax - hi, hi)] {
            if !b.is_finite() {
                continue;
            }
            // A row that is exactly zero compares 0 with its bound, on the
            // scale `1 + |b|` the crate documents (`0 = 1e-12` holds).
            let scale = if a.iter().all(|&v| v == 0.0) {
                1.0 + b.abs()
            } else {
                row_scale(&a, x, b, hn).max(f64::MIN_POSITIVE)
            };
            let rel = if viol.is_nan() {
                f64::INFINITY
            } else {
                viol / scale
            };
            if rel > worst.0 {
                worst = (rel, r);
            }
        }
    }
    worst
}

/// The box of [`certificate_holds`]: for each variable the larger
/// magnitude of its bounds where both are finite, else ten times the
/// largest magnitude any answer gives it (at least 1).
fn certificate_reach<'a>(qp: &QpProblem, answers: impl Iterator<Item = &'a Solution>) -> Vec<f64> {
    let n = qp.n();
    let mut reach = vec![1.0f64; n];
    for sol in answers.filter(|s| s.x.len() == n) {
        for (r, x) in reach.iter_mut().zip(&sol.x) {
            if x.is_finite() {
                *r = r.max(10.0 * x.abs());
            }
        }
    }
    if let (Some(lo), Some(hi)) = (qp.x_lb(), qp.x_ub()) {
        for j in 0..n {
            if lo[j].is_finite() && hi[j].is_finite() {
                reach[j] = lo[j].abs().max(hi[j].abs());
            }
        }
    }
    reach
}

/// Whether a Farkas certificate (weights `y_i` on rows in the output
/// numbering, as [`Solution::certificate`] gives them) proves, from the
/// QP's own data and in exact arithmetic, that no `x` with `|x_j| <=
/// reach_j` satisfies its rows: every such `x` that did would have `r'x >=
/// L`, with `r = sum_i y_i a_i` and `L = sum_i y_i b_i` (`b_i` the lower
/// bound where `y_i > 0`, the upper where `y_i < 0`), while `|r'x| <=
/// sum_j (|r_j| + e_j) reach_j`, `e_j` the rounding bound of the computed
/// `r_j` (`gamma sum_i |y_i a_ij|`, `gamma` of as many terms as `r_j`,
/// `L` and that sum have together). Holds when `L`, less its own rounding
/// bound, exceeds that.
fn certificate_holds(rows: &Rows, cert: &[(usize, f64)], reach: &[f64]) -> bool {
    let n = reach.len();
    if cert.is_empty() {
        return false;
    }
    let (mut r, mut rabs) = (vec![0.0f64; n], vec![0.0f64; n]);
    let (mut l, mut labs) = (0.0f64, 0.0f64);
    for &(i, y) in cert {
        let Some((a, lo, hi)) = rows.rows.get(i) else {
            return false;
        };
        let b = if y > 0.0 {
            *lo
        } else if y < 0.0 {
            *hi
        } else {
            continue;
        };
        if !b.is_finite() || !y.is_finite() {
            return false;
        }
        l += y * b;
        labs += (y * b).abs();
        for j in 0..n {
            r[j] += y * a[j];
            rabs[j] += (y * a[j]).abs();
        }
    }
    // One bound for every rounding here: the `k` products and sums of each
    // `r_j` and of `L`, and the `n` terms of the bound on `r'x`.
    let k = (cert.len() + n + 2) as f64;
    let gamma = k * f64::EPSILON / (1.0 - k * f64::EPSILON);
    let sup: f64 = (0..n)
        .map(|j| (r[j].abs() + gamma * rabs[j]) * reach[j])
        .sum::<f64>()
        * (1.0 + gamma);
    let net = l - gamma * labs;
    net.is_finite() && sup.is_finite() && net > sup
}

/// The KKT conditions of an exact-mode answer, scaled as the module says.
pub fn kkt(
    qp: &QpProblem,
    rows: &Rows,
    metric: &Metric,
    x: &[f64],
    active: &[ActiveConstraint],
) -> Result<(), String> {
    let (viol, r) = worst_violation(rows, Some(metric), x);
    if viol > TOL {
        return Err(format!(
            "infeasible answer: row {r} violated by {viol:e} (scaled)"
        ));
    }
    let v = metric.lt_times(x);
    let p = metric.solve_l(qp.g());
    let mut res: Vec<f64> = v.iter().zip(&p).map(|(a, b)| a + b).collect();
    let mut scale = norm(&v) + norm(&p);
    let mut weights = Vec::with_capacity(active.len());
    for c in active {
        let Some((a, lo, hi)) = rows.rows.get(c.row) else {
            return Err(format!("active row {} does not exist", c.row));
        };
        if !c.multiplier.is_finite() {
            return Err(format!("multiplier of row {} is {}", c.row, c.multiplier));
        }
        // In units of the row scaled to largest entry 1 (rows of entries
        // near f64::MAX would overflow `a x` and `L^-1 a` otherwise).
        let (a, rs) = unit_row(a);
        let (lo, hi) = (&(lo / rs), &(hi / rs));
        let lam = c.multiplier * rs;
        let ma = metric.solve_l(&a);
        let w = lam.abs() * norm(&ma);
        scale += w;
        weights.push(w);
        for (ri, mi) in res.iter_mut().zip(&ma) {
            *ri -= lam * mi;
        }
        let b = match c.side {
            Side::Lower => *lo,
            Side::Upper => *hi,
            Side::Equal => {
                if lo != hi {
                    return Err(format!("row {} held as equal but {lo} != {hi}", c.row));
                }
                *lo
            }
        };
        if !b.is_finite() {
            return Err(format!("row {} held at an infinite bound", c.row));
        }
        let ax: f64 = a.iter().zip(x).map(|(u, v)| u * v).sum();
        let tol = TOL * row_scale(&a, x, b, norm(&ma));
        if (ax - b).abs() > tol.max(f64::MIN_POSITIVE) {
            return Err(format!(
                "active row {} not at its bound: a x = {ax:e}, bound {b:e}",
                c.row
            ));
        }
    }
    let tiny = f64::MIN_POSITIVE;
    let stat = norm(&res);
    if stat.is_nan() || stat > TOL * scale + tiny {
        return Err(format!(
            "stationarity residual {stat:e} against scale {scale:e}"
        ));
    }
    for (c, w) in active.iter().zip(&weights) {
        let wrong = match c.side {
            Side::Lower => c.multiplier < 0.0,
            Side::Upper => c.multiplier > 0.0,
            Side::Equal => false,
        };
        if wrong && *w > TOL * scale + tiny {
            return Err(format!(
                "row {} at its {:?} bound has multiplier {:e} (weight {w:e}, scale {scale:e})",
                c.row, c.side, c.multiplier
            ));
        }
    }
    Ok(())
}

/// What the row tolerance lets an objective move to first order at an
/// answer: `sum_i |lam_i| TOL row_scale_i` over its working rows (rows
/// scaled to largest entry 1, the multiplier scaled inversely), the scale
/// taken at `x`. At the answer's own `x` it bounds what its rows' own
/// misses are worth; at another answer's `x` it bounds, by convexity,
/// how far below this answer's objective that one may lie:
/// `f(x') >= f(x) - sum_i |lam_i| viol_i(x')`, each `viol_i(x')` at most
/// `TOL row_scale_i(x')` for a point the row check accepted.
fn row_slack(rows: &Rows, metric: &Metric, sol: &Solution, x: &[f64]) -> f64 {
    let mut total = 0.0;
    for c in &sol.active {
        let Some((a, lo, hi)) = rows.rows.get(c.row) else {
            continue;
        };
        let (a, rs) = unit_row(a);
        let b = match c.side {
            Side::Lower | Side::Equal => lo / rs,
            Side::Upper => hi / rs,
        };
        let b = if b.is_finite() { b } else { 0.0 };
        let hn = norm(&metric.solve_l(&a));
        total += (c.multiplier * rs).abs() * TOL * row_scale(&a, x, b, hn);
    }
    total
}

/// Scale of objective comparisons: `(||v|| + ||p||)^2`.
fn obj_scale(qp: &QpProblem, metric: &Metric, x: &[f64]) -> f64 {
    let v = metric.lt_times(x);
    let p = metric.solve_l(qp.g());
    let s = norm(&v) + norm(&p);
    s * s
}

fn side_of(b: u8) -> Side {
    match b % 3 {
        0 => Side::Lower,
        1 => Side::Upper,
        _ => Side::Equal,
    }
}

/// A refusal must be true of the data it refused.
pub fn check_refusal(raw: &Raw, e: &QpError) {
    let msg = e.to_string();
    assert!(
        !msg.is_empty() && !msg.contains('\n'),
        "error message must be one line: {msg:?}"
    );
    let n = raw.n;
    match e {
        QpError::Dimension {
            field,
            expected,
            got,
        } => {
            let len = match *field {
                "g" => raw.g.len(),
                "lb" => raw.lb.len(),
                "ub" => raw.ub.len(),
                "x_lb" => raw.bounds.as_ref().map_or(0, |b| b.0.len()),
                "x_ub" => raw.bounds.as_ref().map_or(0, |b| b.1.len()),
                other => panic!("unexpected Dimension field {other}: {e:?}"),
            };
            let want = if matches!(*field, "lb" | "ub") {
                raw.m
            } else {
                n
            };
            assert!(
                *got == len && *expected == want && len != want,
                "untrue Dimension error {e:?}"
            );
        }
        QpError::NonFinite { field, row, col } => {
            let bad = match *field {
                "H" => !raw.h[row * n + col].is_finite(),
                "g" => !raw.g[*row].is_finite(),
                "A" => !raw.a[row * n + col].is_finite(),
                "lb" => raw.lb[*row].is_nan(),
                "ub" => raw.ub[*row].is_nan(),
                "x_lb" => raw.bounds.as_ref().is_some_and(|b| b.0[*row].is_nan()),
                "x_ub" => raw.bounds.as_ref().is_some_and(|b| b.1[*row].is_nan()),
                other => panic!("unexpected NonFinite field {other}: {e:?}"),
            };
            assert!(bad, "untrue NonFinite error {e:?}");
        }
        QpError::NotSymmetric { row, col } => {
            let (a, b) = (raw.h[row * n + col], raw.h[col * n + row]);
            assert!(a != b, "untrue NotSymmetric error {e:?}: {a} == {b}");
        }
        QpError::BoundsCrossed {
            field,
            index,
            lb,
            ub,
            ..
        } => {
            let clean = |v: f64| {
                if v.abs() >= 1e20 {
                    v.signum() * f64::INFINITY
                } else {
                    v
                }
            };
            let (lo, hi) = match *field {
                "lb/ub" => (raw.lb[*index], raw.ub[*index]),
                "x_lb/x_ub" => {
                    let b = raw.bounds.as_ref().expect("bounds were given");
                    (b.0[*index], b.1[*index])
                }
                other => panic!("unexpected BoundsCrossed field {other}: {e:?}"),
            };
            let (lo, hi) = (clean(lo), clean(hi));
            assert!(
                lo > hi || lo == f64::INFINITY || hi == f64::NEG_INFINITY,
                "untrue BoundsCrossed error {e:?}: {lo} <= {hi}"
            );
            assert!(
                lo.to_bits() == lb.to_bits() && hi.to_bits() == ub.to_bits(),
                "BoundsCrossed reports {lb}, {ub} for {lo}, {hi}"
            );
        }
        other => panic!("validation refused with a start error: {other:?}"),
    }
}

/// Validation passed: the data must have been clean.
fn check_accepted(raw: &Raw) {
    let n = raw.n;
    assert!(
        raw.h
            .iter()
            .chain(&raw.g)
            .chain(&raw.a)
            .all(|x| x.is_finite()),
        "non-finite H, g or A accepted"
    );
    let scale = raw.h.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    for i in 0..n {
        for j in 0..i {
            let (a, b) = (raw.h[i * n + j], raw.h[j * n + i]);
            assert!(
                (a - b).abs() <= 1e-9 * scale.max(f64::MIN_POSITIVE),
                "non-symmetric H accepted: H[{i}][{j}] = {a}, H[{j}][{i}] = {b}"
            );
        }
    }
    let mut pairs: Vec<(f64, f64)> = raw.lb.iter().copied().zip(raw.ub.iter().copied()).collect();
    if let Some((lo, hi)) = &raw.bounds {
        pairs.extend(lo.iter().copied().zip(hi.iter().copied()));
    }
    for (lo, hi) in pairs {
        assert!(!lo.is_nan() && !hi.is_nan(), "NaN bound accepted");
        let lo_inf = lo >= 1e20;
        let hi_inf = hi <= -1e20;
        assert!(
            lo <= hi && !lo_inf && !hi_inf,
            "crossed bounds accepted: {lo} > {hi}"
        );
    }
}

/// One answer of the first round, kept for the cross checks.
struct Answer {
    kind: BackendKind,
    mode: Mode,
    sol: Solution,
    kkt_ok: bool,
}

/// How far a fuzz input got (for tests that the decoders reach the solver).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reached {
    /// Validation refused the data (the error was checked).
    Refused,
    /// `H` was refused as not positive definite at setup.
    NotPositiveDefinite,
    /// Solved; how many of the six cold answers were KKT-verified optima.
    Solved {
        /// Exact-mode answers whose KKT conditions were checked and hold.
        verified: usize,
    },
}

/// Every solve of `built` in every backend and mode, checked.
pub fn check_problem(built: Built, extra: &Extra) -> Reached {
    let qp = match built.result {
        Err(e) => {
            check_refusal(&built.raw, &e);
            return Reached::Refused;
        }
        Ok(qp) => qp,
    };
    check_accepted(&built.raw);
    // Feasibility is checked whatever H; KKT where this module's own
    // factorisation of H agrees with the solver's to within the tolerance:
    // they differ by about eps cond(H), 1e-7 at cond(H) = 1e9 (the issue
    // asks for correctness up to 1e8). Beyond, only: no panic, typed
    // errors, finite and feasible answers.
    let cond = condition_number(qp.h());
    let full_metric = Metric::new(&qp);
    let metric = Metric::new(&qp).filter(|_| cond <= KKT_COND);
    let rows = Rows::new(&qp);
    // Data of ordinary scale, H within the conditioning the issue asks
    // for (its true condition number, not the pivots' lower bound): the
    // solver must answer (a NumericalFailure there is a bug).
    // A numerical failure is also honest where the QP may be infeasible by
    // a hair (phase 1 finds a point within its tolerance that the end
    // certificate, stricter, refuses): so the solver must answer where the
    // QP is also known to be feasible (built around a point, or an answer
    // was KKT-verified; the latter is checked after the first round).
    let ordinary = well_scaled(&built.raw) && cond <= 1e8;

    let mut solvers = Vec::new();
    let mut refused = Vec::new();
    for kind in BACKENDS {
        match QpSolver::new(&qp, kind) {
            Ok(s) => solvers.push(s),
            Err(QpError::NotPositiveDefinite { .. }) => refused.push(kind),
            // Finite data whose change of variable overflows: a typed refusal
            // (it does not depend on the backend).
            Err(QpError::Overflow { .. }) => return Reached::Refused,
            Err(e) => panic!("{kind:?}: setup refused a validated QP with {e:?}"),
        }
    }
    assert!(
        refused.is_empty() || solvers.is_empty(),
        "backends disagree on H: {refused:?} refused it"
    );
    if solvers.is_empty() {
        if let Some(m) = &full_metric {
            assert!(
                m.definiteness() < 1e-10,
                "a clearly positive definite H was refused (pivot ratio {:e})",
                m.definiteness()
            );
        }
        return Reached::NotPositiveDefinite;
    }

    let feasible_known = metric.is_some()
        && extra
            .feasible_point
            .as_ref()
            .is_some_and(|xf| worst_violation(&rows, metric.as_ref(), xf).0 == 0.0);
    let must_answer = ordinary && feasible_known;

    // Round 1: cold solves.
    let mut answers = Vec::new();
    for s in solvers.iter_mut() {
        for mode in [Mode::Exact, Mode::AddOnly] {
            s.settings.mode = mode;
            s.settings.max_iter = extra.max_iter;
            let sol = s.solve().clone();
            let kind = s.backend();
            let kkt_ok = check_answer(
                &qp,
                &rows,
                (full_metric.as_ref(), metric.as_ref()),
                &sol,
                (kind, mode, must_answer),
                extra,
            );
            answers.push(Answer {
                kind,
                mode,
                sol,
                kkt_ok,
            });
        }
    }
    let verified = answers.iter().filter(|a| a.kkt_ok).count();
    // The one-shot `solve_qp` (its presolve merges rows that are copies or
    // negations of another, and maps the answer back to the rows as given),
    // judged as the backends' answers are; its multipliers and held rows
    // are those of the rows as given, so the KKT check covers the map.
    {
        let settings = qp_core::Settings {
            max_iter: extra.max_iter,
            ..qp_core::Settings::default()
        };
        let sol = qp_core::solve_qp(&qp, &settings).expect("a validated QP");
        let kind = BackendKind::Cholesky;
        let kkt_ok = check_answer(
            &qp,
            &rows,
            (full_metric.as_ref(), metric.as_ref()),
            &sol,
            (kind, Mode::Exact, must_answer),
            extra,
        );
        answers.push(Answer {
            kind,
            mode: Mode::Exact,
            sol,
            kkt_ok,
        });
    }
    // A KKT-verified answer satisfies the rows to the tolerance, whose
    // scale includes `sum_j |a_j x_j|`: a point of huge entries that
    // cancel can meet rows that no point meets exactly (parallel rows
    // with contradictory bounds). Where an infeasibility verdict's Farkas
    // certificate holds on the data around every answer, the QP is
    // infeasible in exact arithmetic and feasible only through the
    // tolerance: both verdicts are honest, and the QP is not known
    // feasible. A point it was built around is exact evidence and wins.
    let reach = certificate_reach(&qp, answers.iter().map(|a| &a.sol));
    let contradictory = answers.iter().any(|a| {
        a.sol.status == Status::Infeasible && certificate_holds(&rows, &a.sol.certificate, &reach)
    });
    assert!(
        !(feasible_known && contradictory),
        "an infeasibility certificate holds on a QP built around a feasible point"
    );
    let proven_feasible = feasible_known || (!contradictory && answers.iter().any(|a| a.kkt_ok));
    for a in &answers {
        assert!(
            !(proven_feasible && a.sol.status == Status::Infeasible),
            "{:?} {:?}: infeasible reported for a feasible QP",
            a.kind,
            a.mode
        );
        assert!(
            !(ordinary && proven_feasible && a.sol.status == Status::NumericalFailure),
            "{:?} {:?}: numerical failure on a well-scaled, well-conditioned feasible QP",
            a.kind,
            a.mode
        );
    }
    // The reference optimum, and how far another answer's objective may
    // be from it: OBJ_TOL of the objective's scale, plus what the
    // tolerance on the rows allows to first order (multiplier times the
    // violation the row may have), for the reference and for the answer.
    let mut reference: Option<(f64, f64)> = None;
    let slack =
        |sol: &Solution, x: &[f64]| metric.as_ref().map_or(0.0, |m| row_slack(&rows, m, sol, x));
    let mut reference_answer = None;
    if let Some(m) = &metric {
        if let Some(r) = answers.iter().find(|a| a.kkt_ok) {
            let tol = OBJ_TOL * obj_scale(&qp, m, &r.sol.x) + slack(&r.sol, &r.sol.x);
            reference = Some((r.sol.objective, tol + f64::MIN_POSITIVE));
            reference_answer = Some(r.sol.clone());
        }
    }
    // Two KKT points within the tolerance: each objective is bounded below
    // by the other's less its multipliers times the misses the tolerance
    // allows this one (`row_slack` at the other point).
    let allowed = |w: &Solution, scale: f64| {
        let cross = reference_answer
            .as_ref()
            .map_or(0.0, |r| slack(r, &w.x) + slack(w, &r.x));
        scale + slack(w, &w.x) + cross
    };
    if let Some((f, scale)) = reference {
        for a in &answers {
            if matches!(a.sol.status, Status::Infeasible | Status::NumericalFailure) {
                continue;
            }
            let d = a.sol.objective - f;
            if a.kkt_ok {
                assert!(
                    d.abs() <= allowed(&a.sol, scale),
                    "{:?}: optimal objective {} differs from {f} (tolerance {scale:e})",
                    a.kind,
                    a.sol.objective
                );
            } else {
                assert!(
                    d >= -scale,
                    "{:?} {:?} ({:?}): objective {} below the optimum {f}",
                    a.kind,
                    a.mode,
                    a.sol.status,
                    a.sol.objective
                );
            }
        }
    }

    // Round 2: warm starts from an exact answer, and from the fuzzed start.
    for s in solvers.iter_mut() {
        let kind = s.backend();
        s.settings.mode = Mode::Exact;
        s.settings.max_iter = extra.max_iter;
        if let Some(a) = answers
            .iter()
            .find(|a| a.kkt_ok && a.mode == Mode::Exact && a.kind == kind)
        {
            let warm = a.sol.warm_start_set(1e-9);
            let w = s
                .solve_warm(&a.sol.x, &warm)
                .unwrap_or_else(|e| panic!("{kind:?}: warm start from its own answer: {e}"))
                .clone();
            check_answer(
                &qp,
                &rows,
                (full_metric.as_ref(), metric.as_ref()),
                &w,
                (kind, Mode::Exact, ordinary),
                extra,
            );
            if let Some((f, scale)) = reference {
                if w.status == Status::Optimal {
                    assert!(
                        (w.objective - f).abs() <= allowed(&w, scale),
                        "{kind:?}: warm objective {} differs from {f}",
                        w.objective
                    );
                }
            }
        }
        let warm: Vec<(usize, Side)> = extra
            .warm
            .iter()
            .map(|&(r, b)| (r % (rows.rows.len() + 2), side_of(b)))
            .collect();
        // Without and with the bulk join (it changes the path, never the
        // answer).
        for bulk in [0, BULK_JOIN] {
            s.settings.bulk_join = bulk;
            match s.solve_warm(&extra.x0, &warm) {
                Ok(w) => {
                    let w = w.clone();
                    assert!(
                        extra.x0.iter().all(|x| x.is_finite()),
                        "{kind:?}: non-finite x0 accepted"
                    );
                    // x0 is a hint: a point that violates a row is
                    // repaired (a start from the working set alone), one
                    // that satisfies every row is used, unless the
                    // unconstrained minimiser satisfies every row (then
                    // that is taken at once: a cold start, no row active)
                    // or the minimiser on the warm rows does (the start is
                    // there, and the point is not needed).
                    let (viol, r) = worst_violation(&rows, metric.as_ref(), &extra.x0);
                    let unconstrained = w.start == Start::Cold;
                    let from_set = w.start == Start::WarmSet;
                    assert!(
                        !unconstrained || w.status != Status::Optimal || w.active.is_empty(),
                        "{kind:?}: a cold start from solve_warm must be the unconstrained minimiser"
                    );
                    assert!(
                        !from_set || !warm.is_empty(),
                        "{kind:?}: a start from the warm rows without warm rows"
                    );
                    assert!(
                        metric.is_none()
                            || viol <= 10.0 * TOL
                            || w.start == Start::Repaired
                            || unconstrained
                            || from_set,
                        "{kind:?}: infeasible x0 used as a start (row {r}, {viol:e} scaled)"
                    );
                    assert!(
                        w.status != Status::Infeasible || w.start == Start::Repaired,
                        "{kind:?}: infeasible status from a feasible x0"
                    );
                    let ok = check_answer(
                        &qp,
                        &rows,
                        (full_metric.as_ref(), metric.as_ref()),
                        &w,
                        // An answer is owed where x0 was used as the start
                        // (so the QP is feasible) or feasibility is known;
                        // a repaired start on a QP infeasible by a hair may
                        // honestly end without one.
                        (
                            kind,
                            Mode::Exact,
                            ordinary
                                && well_scaled_values(&extra.x0)
                                && (w.start != Start::Repaired || proven_feasible),
                        ),
                        extra,
                    );
                    if let (true, Some((f, scale))) = (ok, reference) {
                        assert!(
                            (w.objective - f).abs() <= allowed(&w, scale),
                            "{kind:?}: objective {} from x0 differs from {f}",
                            w.objective
                        );
                    }
                }
                Err(QpError::NonFinite {
                    field: "x0", row, ..
                }) => {
                    assert!(!extra.x0[row].is_finite(), "untrue NonFinite x0 at {row}");
                }
                Err(QpError::Dimension { field: "x0", .. }) => {
                    assert!(extra.x0.len() != qp.n(), "untrue x0 Dimension error");
                }
                Err(QpError::BadWarmStart { row }) => {
                    assert!(
                        warm.iter().any(|&(r, _)| r == row),
                        "{kind:?}: BadWarmStart names row {row}, not in {warm:?}"
                    );
                }
                Err(e) => panic!("{kind:?}: solve_warm refused with {e:?}"),
            }
        }
        s.settings.bulk_join = 0;
    }

    // Round 3: a new linear cost on the same factorisation.
    if let Some(g2) = &extra.new_g {
        let qp2 = QpProblem::new(qp.h().clone(), g2.clone()).and_then(|q| {
            let q = q.with_constraints(qp.a().clone(), qp.lb().to_vec(), qp.ub().to_vec())?;
            match (qp.x_lb(), qp.x_ub()) {
                (Some(lo), Some(hi)) => q.with_bounds(Some(lo.to_vec()), Some(hi.to_vec())),
                _ => Ok(q),
            }
        });
        for s in solvers.iter_mut() {
            let kind = s.backend();
            match (s.set_linear_cost(g2), &qp2) {
                (Ok(()), Ok(qp2)) => {
                    s.settings.max_iter = extra.max_iter;
                    let sol = s.solve().clone();
                    let full2 = Metric::new(qp2);
                    let metric2 = Metric::new(qp2).filter(|_| cond <= KKT_COND);
                    let metrics = (full2.as_ref(), metric2.as_ref());
                    let ord = ordinary && proven_feasible && well_scaled_values(g2);
                    check_answer(qp2, &rows, metrics, &sol, (kind, Mode::Exact, ord), extra);
                }
                (Err(QpError::NonFinite { field: "g", .. }), Err(_)) => {}
                // A finite g whose image L^-1 g overflows: refused the same
                // way by a solver set up afresh with it (`QpProblem::new`
                // does not factor H, so it cannot know).
                (Err(QpError::Overflow { field: "g" }), Ok(qp2)) => {
                    let fresh = QpSolver::new(qp2, kind).map(|_| ());
                    assert!(
                        fresh == Err(QpError::Overflow { field: "g" }),
                        "{kind:?}: set_linear_cost refused g as an overflow, QpSolver::new \
                         gave {fresh:?}"
                    );
                }
                (a, b) => panic!("{kind:?}: set_linear_cost gave {a:?}, QpProblem::new {b:?}"),
            }
        }
    }
    Reached::Solved { verified }
}

/// The condition number of the symmetric `H`, `|lambda|_max / |lambda|_min`,
/// from its eigenvalues by cyclic Jacobi rotations (`n <= 6` here; infinite
/// for a singular `H`).
pub fn condition_number(h: &qp_core::RowMatrix) -> f64 {
    let n = h.rows();
    let mut a: Vec<f64> = h.as_slice().to_vec();
    for _sweep in 0..50 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j] * a[i * n + j])
            .sum();
        let diag: f64 = (0..n).map(|i| a[i * n + i] * a[i * n + i]).sum();
        if !(off > 1e-32 * diag) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                // A <- J' A J on rows and columns p, q.
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
            }
        }
    }
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for i in 0..n {
        let d = a[i * n + i].abs();
        lo = lo.min(d);
        hi = hi.max(d);
    }
    if n == 0 {
        1.0
    } else {
        hi / lo
    }
}

/// Whether every number is 0, infinite (a missing bound) or of magnitude
/// in `[1e-6, 1e6]`.
fn well_scaled_values(v: &[f64]) -> bool {
    v.iter()
        .all(|x| *x == 0.0 || x.is_infinite() || (1e-6..=1e6).contains(&x.abs()))
}

/// Data of ordinary scale: `H`, `g`, `A` and the finite bounds are
/// [`well_scaled_values`] (bounds of magnitude 1e20 and more are infinite).
fn well_scaled(raw: &Raw) -> bool {
    let bound = |b: &f64| if b.abs() >= 1e20 { f64::INFINITY } else { *b };
    let mut bounds: Vec<f64> = raw.lb.iter().chain(&raw.ub).map(bound).collect();
    if let Some((lo, hi)) = &raw.bounds {
        bounds.extend(lo.iter().chain(hi).map(bound));
    }
    well_scaled_values(&raw.h)
        && well_scaled_values(&raw.g)
        && well_scaled_values(&raw.a)
        && well_scaled_values(&bounds)
}

/// Check one answer; returns whether it is a KKT-verified optimum.
fn check_answer(
    qp: &QpProblem,
    rows: &Rows,
    (feas_metric, metric): (Option<&Metric>, Option<&Metric>),
    sol: &Solution,
    (kind, mode, must_answer): (BackendKind, Mode, bool),
    extra: &Extra,
) -> bool {
    let tag = format!("{kind:?} {mode:?} {:?}", sol.status);
    if let Some(k) = extra.max_iter {
        assert!(
            sol.iterations <= k + sol.phase1_iterations,
            "{tag}: {} iterations over the limit {k}",
            sol.iterations
        );
    }
    match sol.status {
        Status::Infeasible => {
            assert!(sol.x.is_empty(), "{tag}: a point with an infeasible status");
            return false;
        }
        Status::NumericalFailure => {
            // The solver's certificate refused its own answer: honest only
            // where double precision cannot carry the problem (or it may be
            // infeasible by a hair: see `ordinary` in `check_problem`).
            assert!(
                !must_answer,
                "{tag}: numerical failure on a well-scaled, well-conditioned feasible QP"
            );
            assert!(
                sol.x.is_empty() && sol.objective.is_nan() && sol.active.is_empty(),
                "{tag}: a numerical failure must come without an answer"
            );
            return false;
        }
        Status::Unbounded => {
            // Only where H is singular to this module's own factorisation
            // within the conditioning it checks KKT at: a positive definite
            // H bounds the objective.
            assert!(
                metric.is_none(),
                "{tag}: unbounded verdict on a well-conditioned positive definite H"
            );
            assert!(
                sol.x.is_empty() && sol.objective == f64::NEG_INFINITY && sol.active.is_empty(),
                "{tag}: an unbounded verdict must come without an answer"
            );
            return false;
        }
        Status::Optimal | Status::IterationLimit | Status::TimeLimit => {}
        other => panic!("{tag}: unknown status {other:?}"),
    }
    assert_eq!(sol.x.len(), qp.n(), "{tag}: x has the wrong length");
    assert!(
        sol.x.iter().all(|x| x.is_finite()),
        "{tag}: non-finite x {:?}",
        sol.x
    );
    let f = qp.objective(&sol.x);
    assert!(
        sol.objective.to_bits() == f.to_bits() || (sol.objective - f).abs() <= 1e-9 * f.abs(),
        "{tag}: objective {} but 1/2 x'Hx + g'x = {f}",
        sol.objective
    );
    if !f.is_finite() {
        // The problem's numbers overflow f64 at its answer (e.g. g ~ 1e300):
        // nothing is checkable beyond a finite x.
        return false;
    }
    // Feasibility is checked whatever the conditioning of H (with the row
    // lengths ||a||_{H^-1} of the solver's own scaling), KKT only where H is
    // reasonably conditioned.
    if let Some(fm) = feas_metric {
        let (viol, r) = worst_violation(rows, Some(fm), &sol.x);
        assert!(
            viol <= TOL,
            "{tag}: infeasible answer, row {r} violated by {viol:e} (scaled); x = {:?}",
            sol.x
        );
    }
    let Some(metric) = metric else {
        return false;
    };
    if mode == Mode::Exact && sol.status == Status::Optimal {
        if let Err(msg) = kkt(qp, rows, metric, &sol.x, &sol.active) {
            panic!("{tag}: KKT fails: {msg}; x = {:?}", sol.x);
        }
        true
    } else {
        let (viol, r) = worst_violation(rows, Some(metric), &sol.x);
        assert!(
            viol <= TOL,
            "{tag}: infeasible answer, row {r} violated by {viol:e} (scaled)"
        );
        false
    }
}

#[cfg(test)]
mod tests {
    use super::{certificate_holds, condition_number, Rows};
    use qp_core::RowMatrix;

    #[test]
    fn farkas_certificates_checked_from_the_data() {
        // s (x1 + ... + x4) = s and s (x1 + ... + x4) in [-2, 2.94]: the
        // same row, contradictory bounds, y = (1, -1) sums it to zero.
        let s = 1.21e10;
        let row = vec![s; 4];
        let rows = Rows {
            rows: vec![(row.clone(), s, s), (row.clone(), -2.0, 2.94)],
        };
        let cert = [(0, 1.0), (1, -1.0)];
        assert!(certificate_holds(&rows, &cert, &[1e11; 4]));
        // Overlapping bounds: no contradiction.
        let open = Rows {
            rows: vec![(row.clone(), s, s), (row.clone(), -2.0, 2.0 * s)],
        };
        assert!(!certificate_holds(&open, &cert, &[1e11; 4]));
        // Rows 1e-12 apart: the combination leaves `r` of 1e-2 per entry,
        // which a reach of 1e12 makes larger than `L` (4.8e10 against 1.2e10).
        let tilted: Vec<f64> = row.iter().map(|v| v * (1.0 + 1e-12)).collect();
        let near = Rows {
            rows: vec![(row.clone(), s, s), (tilted, -2.0, 2.94)],
        };
        assert!(certificate_holds(&near, &cert, &[1.0; 4]));
        assert!(!certificate_holds(&near, &cert, &[1e12; 4]));
        // Wrong sign (the upper bound of the first row with the lower of
        // the second), unknown rows, an empty certificate: no proof.
        assert!(!certificate_holds(&rows, &[(0, -1.0), (1, 1.0)], &[1.0; 4]));
        assert!(!certificate_holds(&rows, &[(0, 1.0), (7, -1.0)], &[1.0; 4]));
        assert!(!certificate_holds(&rows, &[], &[1.0; 4]));
    }

    #[test]
    fn condition_number_of_known_matrices() {
        // R diag(2, 2e-8, 1) R' with R a rotation in the (0, 1) plane.
        let (c, s) = (0.6f64, 0.8f64);
        let (d0, d1) = (2.0, 2e-8);
        let h = vec![
            c * c * d0 + s * s * d1,
            c * s * (d0 - d1),
            0.0,
            c * s * (d0 - d1),
            s * s * d0 + c * c * d1,
            0.0,
            0.0,
            0.0,
            1.0,
        ];
        let k = condition_number(&RowMatrix::from_row_major(3, 3, h).unwrap());
        assert!((k / 1e8 - 1.0).abs() < 1e-6, "{k:e}");
        // A fuzz-found H = B B' + 1e-7 I whose pivots spread by 4.8e7 only.
        let h = vec![
            62.9921876,
            2.375000000001,
            17.125,
            -5.4375,
            -8.3125,
            2.375000000001,
            4.0000001,
            -9.4999999999965,
            -13.999999999997126,
            -14.0,
            17.125,
            -9.4999999999965,
            50.0000001,
            43.3125,
            33.25,
            -5.4375,
            -13.999999999997126,
            43.3125,
            57.2656251,
            49.0,
            -8.3125,
            -14.0,
            33.25,
            49.0,
            49.0000001,
        ];
        let k = condition_number(&RowMatrix::from_row_major(5, 5, h).unwrap());
        assert!((k / 1.4004717e9 - 1.0).abs() < 1e-4, "{k:e}");
    }
}
