//! The native half of the `qp_core` Python package (`qp_core._qp_core`).
//!
//! The Python half (`qp_core/__init__.py`) takes qpsolvers' arguments,
//! checks shapes and dtypes and builds `qpsolvers.Solution`s; this module
//! holds one [`QpSolver`] per [`NativeSolver`] and maps qpsolvers' problem
//!
//! ```text
//! min 1/2 x'Px + q'x  s.t.  G x <= h,  A x = b,  lb <= x <= ub
//! ```
//!
//! onto qp-core's, exactly as the `qp` command's JSON files do: `H = P`,
//! `g = q`, rows `[G; A]` with lower bounds `[-inf; b]` and upper bounds
//! `[h; b]`, simple bounds `lb`, `ub`. Output rows are numbered `G`, then
//! `A`, then the box, and qp-core's multipliers (`H x + g = sum_i lam_i
//! a_i`) become qpsolvers' (`P x + q + G'z + A'y + z_box = 0`) by a change
//! of sign: `z`, `y`, `z_box` are minus the multipliers of the `G` rows,
//! the `A` rows and the bounds, zero off the working set.
//!
//! Every error is a `qp_core.QpError` (a `ValueError`) whose message is
//! qp-core's, with the field named as the Python caller knows it (`P`, `q`,
//! `G`, `h`, `A`, `b`, `lb`, `ub`, `initvals`, `working_set`). Nothing here
//! panics on user data.

use numpy::ndarray::{ArrayView1, ArrayView2};
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use qp_core::{
    BackendKind, Mode, OneShot, QpError as CoreError, QpProblem, QpSolver, RowMatrix, Settings,
    Side, Solution, Status,
};
use std::time::{Duration, Instant};

pyo3::create_exception!(
    qp_core,
    QpError,
    PyValueError,
    "Invalid problem data, settings or warm start; the message names the field."
);

/// The sizes that map qp-core's row numbers back to qpsolvers' fields.
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
    m_g: usize,
    m_a: usize,
    has_box: bool,
}

impl Layout {
    fn rows(&self) -> usize {
        self.m_g + self.m_a + if self.has_box { self.n } else { 0 }
    }

    /// The field and index of stacked row `r` of `[G; A]`, by the name of
    /// the bound (`lb`/`ub` of the rows: `h` for `G`, `b` for `A`).
    fn row_field(&self, r: usize, matrix: bool) -> (&'static str, usize) {
        if r < self.m_g {
            (if matrix { "G" } else { "h" }, r)
        } else {
            (if matrix { "A" } else { "b" }, r - self.m_g)
        }
    }
}

fn qp_err(msg: String) -> PyErr {
    QpError::new_err(msg)
}

/// qp-core's message for `e`, with the Python field names.
fn message(e: &CoreError, lay: &Layout) -> String {
    let rename = |f: &'static str| match f {
        "H" => "P",
        "g" => "q",
        "x_lb" => "lb",
        "x_ub" => "ub",
        "x0" => "initvals",
        "x_lb/x_ub" => "lb/ub",
        other => other,
    };
    match e {
        CoreError::Dimension {
            field,
            expected,
            got,
        } => format!(
            "{}: wrong dimension, expected {expected}, got {got}",
            rename(field)
        ),
        CoreError::NonFinite { field, row, col } => match *field {
            "A" => {
                let (f, r) = lay.row_field(*row, true);
                format!("{f}: non-finite number at [{r}][{col}]")
            }
            "lb" | "ub" => {
                let (f, r) = lay.row_field(*row, false);
                format!("{f}: NaN at index {r}")
            }
            "x_lb" | "x_ub" => format!("{}: NaN at index {row}", rename(field)),
            "g" | "x0" => format!("{}: non-finite number at index {row}", rename(field)),
            f => format!("{}: non-finite number at [{row}][{col}]", rename(f)),
        },
        CoreError::NotSymmetric { row, col } => {
            format!("P: not symmetric, P[{row}][{col}] != P[{col}][{row}]")
        }
        CoreError::NotPositiveDefinite { pivot } => format!(
            "P: not positive semidefinite (Cholesky pivot {pivot} is not positive, and P has a \
             negative eigenvalue beyond rounding)"
        ),
        CoreError::BoundsCrossed {
            field,
            index,
            lb,
            ub,
        } => {
            if *field == "lb/ub" {
                let (f, r) = lay.row_field(*index, false);
                if f == "h" {
                    format!(
                        "h: entry at index {r} is -infinity (|h| >= 1e20 counts as infinite): \
                         no x satisfies G x <= h"
                    )
                } else {
                    format!(
                        "b: entry at index {r} is infinite ({lb}, {ub}; |b| >= 1e20 counts as \
                         infinite): an equality needs a finite value"
                    )
                }
            } else if *lb == f64::INFINITY {
                format!(
                    "lb: lower bound at index {index} is +infinity (|bound| >= 1e20 counts as \
                     infinite)"
                )
            } else if *ub == f64::NEG_INFINITY {
                format!(
                    "ub: upper bound at index {index} is -infinity (|bound| >= 1e20 counts as \
                     infinite)"
                )
            } else {
                format!("lb/ub: lower bound {lb} > upper bound {ub} at index {index}")
            }
        }
        CoreError::Overflow { field } => format!(
            "{}: magnitudes too large for double precision (overflow in the change of variable)",
            rename(field)
        ),
        CoreError::BadWarmStart { row } => format!(
            "working_set: row {row} does not exist (rows are G, then A, then the box: {} in all)",
            lay.rows()
        ),
        other => other.to_string(),
    }
}

fn vec1(v: &ArrayView1<'_, f64>) -> Vec<f64> {
    match v.as_slice() {
        Some(s) => s.to_vec(),
        None => v.iter().copied().collect(),
    }
}

/// Row-major copy of a 2-D view of any strides (C order or not).
fn extend2(out: &mut Vec<f64>, v: &ArrayView2<'_, f64>) {
    match v.as_slice() {
        Some(s) => out.extend_from_slice(s),
        None => out.extend(v.iter().copied()),
    }
}

fn check_cols(field: &str, v: &ArrayView2<'_, f64>, n: usize) -> PyResult<()> {
    if v.ncols() != n {
        return Err(qp_err(format!(
            "{field}: wrong dimension, expected {n} columns, got {}",
            v.ncols()
        )));
    }
    Ok(())
}

fn check_len(field: &str, len: usize, n: usize) -> PyResult<()> {
    if len != n {
        return Err(qp_err(format!(
            "{field}: wrong dimension, expected {n}, got {len}"
        )));
    }
    Ok(())
}

fn parse_side(s: &str) -> Option<Side> {
    match s {
        "lower" => Some(Side::Lower),
        "upper" => Some(Side::Upper),
        "equal" => Some(Side::Equal),
        _ => None,
    }
}

fn status_name(s: Status) -> &'static str {
    match s {
        Status::Optimal => "optimal",
        Status::IterationLimit => "iteration_limit",
        Status::TimeLimit => "time_limit",
        Status::Infeasible => "infeasible",
        Status::Unbounded => "unbounded",
        Status::NumericalFailure => "numerical_failure",
        _ => "other",
    }
}

/// The answer of a solve as the Python half takes it: status, x (None
/// without a point), objective, iterations, phase-1 iterations, start,
/// solve time, z, y, z_box (None for an absent field or without a point).
type Answer<'py> = (
    &'static str,
    Option<Bound<'py, PyArray1<f64>>>,
    f64,
    usize,
    usize,
    &'static str,
    f64,
    Option<Bound<'py, PyArray1<f64>>>,
    Option<Bound<'py, PyArray1<f64>>>,
    Option<Bound<'py, PyArray1<f64>>>,
);

/// The problem of the Python arguments (see [`NativeSolver`]), with the
/// rows' bounds and the layout that maps rows back to qpsolvers' fields.
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn convert(
    p: &PyReadonlyArray2<'_, f64>,
    q: &PyReadonlyArray1<'_, f64>,
    g: &Option<PyReadonlyArray2<'_, f64>>,
    h: &Option<PyReadonlyArray1<'_, f64>>,
    a: &Option<PyReadonlyArray2<'_, f64>>,
    b: &Option<PyReadonlyArray1<'_, f64>>,
    lb: &Option<PyReadonlyArray1<'_, f64>>,
    ub: &Option<PyReadonlyArray1<'_, f64>>,
) -> PyResult<(QpProblem, Vec<f64>, Vec<f64>, Layout)> {
    let (pv, qv) = (p.as_array(), q.as_array());
    let (gv, hv) = (
        g.as_ref().map(|x| x.as_array()),
        h.as_ref().map(|x| x.as_array()),
    );
    let (av, bv) = (
        a.as_ref().map(|x| x.as_array()),
        b.as_ref().map(|x| x.as_array()),
    );
    let (lbv, ubv) = (
        lb.as_ref().map(|x| x.as_array()),
        ub.as_ref().map(|x| x.as_array()),
    );
    let pair = |m: &Option<ArrayView2<'_, f64>>,
                v: &Option<ArrayView1<'_, f64>>,
                names: (&str, &str)|
     -> PyResult<usize> {
        match (m, v) {
            (Some(m), Some(_)) => Ok(m.nrows()),
            (None, None) => Ok(0),
            (Some(_), None) => Err(qp_err(format!(
                "{}: missing, {} is given",
                names.1, names.0
            ))),
            (None, Some(_)) => Err(qp_err(format!(
                "{}: missing, {} is given",
                names.0, names.1
            ))),
        }
    };
    let lay = Layout {
        n: qv.len(),
        m_g: pair(&gv, &hv, ("G", "h"))?,
        m_a: pair(&av, &bv, ("A", "b"))?,
        has_box: lbv.is_some() || ubv.is_some(),
    };
    let (qp, row_lo, row_hi) = build_problem(
        &pv,
        &qv,
        gv.as_ref().zip(hv.as_ref()),
        av.as_ref().zip(bv.as_ref()),
        lbv.as_ref(),
        ubv.as_ref(),
        &lay,
    )?;
    Ok((qp, row_lo, row_hi, lay))
}

/// qp-core's dense solver on one qpsolvers problem (see the module docs).
///
/// `NativeSolver(P, q, G, h, A, b, lb, ub, mode, backend, max_iter,
/// time_budget, feas_tol, dual_tol)`: `P` n x n, `q` n, `G` m_g x n with
/// `h`, `A` m_a x n with `b` (None for none), `lb`/`ub` n or None (at
/// least one given: the problem has a box), `mode` `"exact"` or
/// `"add_only"`, `backend` `"cholesky"`, `"gram_schmidt"`, `"gram"` or
/// None (qp-core's choice by size).
#[pyclass(module = "qp_core._qp_core")]
struct NativeSolver {
    solver: QpSolver,
    lay: Layout,
    setup_time: f64,
    /// The working set the next warm solve starts from (output rows).
    working: Vec<(usize, Side)>,
    /// Row bounds of the solver (lower `[-inf; b]`, upper `[h; b]`).
    row_lo: Vec<f64>,
    row_hi: Vec<f64>,
}

#[allow(clippy::too_many_arguments)]
fn build_problem(
    p: &ArrayView2<'_, f64>,
    q: &ArrayView1<'_, f64>,
    g: Option<(&ArrayView2<'_, f64>, &ArrayView1<'_, f64>)>,
    a: Option<(&ArrayView2<'_, f64>, &ArrayView1<'_, f64>)>,
    lb: Option<&ArrayView1<'_, f64>>,
    ub: Option<&ArrayView1<'_, f64>>,
    lay: &Layout,
) -> PyResult<(QpProblem, Vec<f64>, Vec<f64>)> {
    let n = lay.n;
    let err = |e: CoreError| qp_err(message(&e, lay));
    if p.nrows() != n || p.ncols() != n {
        return Err(qp_err(format!(
            "P: wrong shape, expected ({n}, {n}), got ({}, {})",
            p.nrows(),
            p.ncols()
        )));
    }
    let mut hdata = Vec::with_capacity(n * n);
    extend2(&mut hdata, p);
    let h =
        RowMatrix::from_row_major(n, n, hdata).map_err(|_| qp_err("P: wrong dimension".into()))?;
    let mut qp = QpProblem::new(h, vec1(q)).map_err(err)?;
    let m = lay.m_g + lay.m_a;
    let mut rows = Vec::with_capacity(m * n);
    let mut lo = Vec::with_capacity(m);
    let mut hi = Vec::with_capacity(m);
    if let Some((gm, hv)) = g {
        check_cols("G", gm, n)?;
        check_len("h", hv.len(), gm.nrows())?;
        extend2(&mut rows, gm);
        lo.extend(std::iter::repeat_n(f64::NEG_INFINITY, gm.nrows()));
        hi.extend(hv.iter().copied());
    }
    if let Some((am, bv)) = a {
        check_cols("A", am, n)?;
        check_len("b", bv.len(), am.nrows())?;
        extend2(&mut rows, am);
        lo.extend(bv.iter().copied());
        hi.extend(bv.iter().copied());
    }
    if m > 0 {
        let c = RowMatrix::from_row_major(m, n, rows)
            .map_err(|_| qp_err("G/A: wrong dimension".into()))?;
        qp = qp
            .with_constraints(c, lo.clone(), hi.clone())
            .map_err(err)?;
    }
    if lay.has_box {
        if let Some(v) = lb {
            check_len("lb", v.len(), n)?;
        }
        if let Some(v) = ub {
            check_len("ub", v.len(), n)?;
        }
        qp = qp.with_bounds(lb.map(vec1), ub.map(vec1)).map_err(err)?;
    }
    Ok((qp, lo, hi))
}

/// The backends under their Python names (what `parse_backend` reads).
const BACKENDS: [BackendKind; 3] = [
    BackendKind::Cholesky,
    BackendKind::GramSchmidt,
    BackendKind::Gram,
];

/// The Python name of a backend.
fn backend_name(kind: BackendKind) -> &'static str {
    match kind {
        BackendKind::Cholesky => "cholesky",
        BackendKind::GramSchmidt => "gram_schmidt",
        BackendKind::Gram => "gram",
    }
}

fn parse_backend(backend: Option<&str>, lay: &Layout) -> PyResult<BackendKind> {
    let Some(name) = backend else {
        return Ok(BackendKind::for_size(lay.n, lay.rows()));
    };
    BACKENDS
        .into_iter()
        .find(|&k| backend_name(k) == name)
        .ok_or_else(|| {
            qp_err(format!(
                "backend: unknown backend {name:?} (expected \"cholesky\", \"gram_schmidt\" or \
                 \"gram\")"
            ))
        })
}

/// `base` with the Python arguments' settings, checked (the fields Python
/// does not set are `base`'s).
fn settings_of(
    base: Settings,
    mode: &str,
    max_iter: Option<usize>,
    time_budget: Option<f64>,
    feas_tol: f64,
    dual_tol: f64,
) -> PyResult<Settings> {
    let mode = match mode {
        "exact" => Mode::Exact,
        "add_only" => Mode::AddOnly,
        other => {
            return Err(qp_err(format!(
                "mode: unknown mode {other:?} (expected \"exact\" or \"add_only\")"
            )))
        }
    };
    if max_iter == Some(0) {
        return Err(qp_err(
            "max_iter: expected a positive integer, got 0".into(),
        ));
    }
    let time_budget = match time_budget {
        None => None,
        Some(t) => Some(Duration::try_from_secs_f64(t).map_err(|_| {
            qp_err(format!(
                "time_budget: expected a finite number of seconds >= 0, got {t}"
            ))
        })?),
    };
    for (name, t) in [("feas_tol", feas_tol), ("dual_tol", dual_tol)] {
        if !(t.is_finite() && t > 0.0) {
            return Err(qp_err(format!(
                "{name}: expected a positive finite number, got {t}"
            )));
        }
    }
    Ok(Settings {
        mode,
        max_iter,
        time_budget,
        feas_tol,
        dual_tol,
        ..base
    })
}

fn settings_into(
    solver: &mut QpSolver,
    mode: &str,
    max_iter: Option<usize>,
    time_budget: Option<f64>,
    feas_tol: f64,
    dual_tol: f64,
) -> PyResult<()> {
    solver.settings = settings_of(
        solver.settings,
        mode,
        max_iter,
        time_budget,
        feas_tol,
        dual_tol,
    )?;
    Ok(())
}

/// A solution as the Python half reads it (qpsolvers' multipliers `z`,
/// `y`, `z_box`; see the module docs).
fn answer_of<'py>(py: Python<'py>, sol: &Solution, lay: &Layout, solve_time: f64) -> Answer<'py> {
    let has_x = sol.x.len() == lay.n
        && !matches!(
            sol.status,
            Status::Infeasible | Status::Unbounded | Status::NumericalFailure
        );
    let start = match sol.start {
        qp_core::Start::Cold => "cold",
        qp_core::Start::Warm => "warm",
        qp_core::Start::WarmSet => "warm_set",
        qp_core::Start::Repaired => "repaired",
        _ => "other",
    };
    let status = status_name(sol.status);
    if !has_x {
        return (
            status,
            None,
            f64::NAN,
            sol.iterations,
            sol.phase1_iterations,
            start,
            solve_time,
            None,
            None,
            None,
        );
    }
    let mut z = vec![0.0; lay.m_g];
    let mut y = vec![0.0; lay.m_a];
    let mut zb = vec![0.0; if lay.has_box { lay.n } else { 0 }];
    for c in &sol.active {
        let r = c.row;
        if r < lay.m_g {
            z[r] = -c.multiplier;
        } else if r < lay.m_g + lay.m_a {
            y[r - lay.m_g] = -c.multiplier;
        } else if let Some(v) = zb.get_mut(r - lay.m_g - lay.m_a) {
            *v = -c.multiplier;
        }
    }
    let opt = |v: Vec<f64>, present: bool| present.then(|| PyArray1::from_vec(py, v));
    (
        status,
        Some(PyArray1::from_slice(py, &sol.x)),
        sol.objective,
        sol.iterations,
        sol.phase1_iterations,
        start,
        solve_time,
        opt(z, lay.m_g > 0),
        opt(y, lay.m_a > 0),
        opt(zb, lay.has_box),
    )
}

impl NativeSolver {
    fn answer<'py>(&self, py: Python<'py>) -> Answer<'py> {
        answer_of(
            py,
            self.solver.solution(),
            &self.lay,
            self.solver.last_solve_time(),
        )
    }

    /// After a solve: the answer's working set is the next warm start.
    fn keep_working_set(&mut self) {
        let sol = self.solver.solution();
        self.working.clear();
        self.working
            .extend(sol.active.iter().map(|c| (c.row, c.side)));
    }
}

#[pymethods]
impl NativeSolver {
    #[new]
    #[pyo3(signature = (p, q, g, h, a, b, lb, ub, mode, backend, max_iter, time_budget, feas_tol, dual_tol))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        p: PyReadonlyArray2<'_, f64>,
        q: PyReadonlyArray1<'_, f64>,
        g: Option<PyReadonlyArray2<'_, f64>>,
        h: Option<PyReadonlyArray1<'_, f64>>,
        a: Option<PyReadonlyArray2<'_, f64>>,
        b: Option<PyReadonlyArray1<'_, f64>>,
        lb: Option<PyReadonlyArray1<'_, f64>>,
        ub: Option<PyReadonlyArray1<'_, f64>>,
        mode: &str,
        backend: Option<&str>,
        max_iter: Option<usize>,
        time_budget: Option<f64>,
        feas_tol: f64,
        dual_tol: f64,
    ) -> PyResult<Self> {
        let t0 = Instant::now();
        let (qp, row_lo, row_hi, lay) = convert(&p, &q, &g, &h, &a, &b, &lb, &ub)?;
        let kind = parse_backend(backend, &lay)?;
        let mut solver = py
            .detach(|| QpSolver::new(&qp, kind))
            .map_err(|e| qp_err(message(&e, &lay)))?;
        settings_into(&mut solver, mode, max_iter, time_budget, feas_tol, dual_tol)?;
        let setup_time = t0.elapsed().as_secs_f64();
        Ok(NativeSolver {
            solver,
            lay,
            setup_time,
            working: Vec::new(),
            row_lo,
            row_hi,
        })
    }

    /// Seconds spent building the solver (conversion, checks, qp-core's
    /// setup: the factorisation of P and the change of variable).
    #[getter]
    fn setup_time(&self) -> f64 {
        self.setup_time
    }

    /// `(n, m_g, m_a, has_box)`.
    #[getter]
    fn layout(&self) -> (usize, usize, usize, bool) {
        let l = &self.lay;
        (l.n, l.m_g, l.m_a, l.has_box)
    }

    /// The backend in use: `"cholesky"`, `"gram_schmidt"` or `"gram"`.
    #[getter]
    fn backend(&self) -> &'static str {
        backend_name(self.solver.backend())
    }

    /// Change the settings (same meaning as the constructor's).
    #[pyo3(signature = (mode, max_iter, time_budget, feas_tol, dual_tol))]
    fn set_settings(
        &mut self,
        mode: &str,
        max_iter: Option<usize>,
        time_budget: Option<f64>,
        feas_tol: f64,
        dual_tol: f64,
    ) -> PyResult<()> {
        settings_into(
            &mut self.solver,
            mode,
            max_iter,
            time_budget,
            feas_tol,
            dual_tol,
        )
    }

    /// Solve from no start (qp-core's `QpSolver::solve`).
    fn solve<'py>(&mut self, py: Python<'py>) -> Answer<'py> {
        let solver = &mut self.solver;
        py.detach(|| {
            solver.solve();
        });
        self.keep_working_set();
        self.answer(py)
    }

    /// Solve from the point `x0` and the current working set
    /// (`QpSolver::solve_warm`; a start that violates a row is repaired).
    fn solve_warm<'py>(
        &mut self,
        py: Python<'py>,
        x0: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Answer<'py>> {
        let x0 = vec1(&x0.as_array());
        check_len("initvals", x0.len(), self.lay.n)?;
        let (solver, warm) = (&mut self.solver, &self.working);
        let res = py.detach(|| solver.solve_warm(&x0, warm).map(|_| ()));
        res.map_err(|e| qp_err(message(&e, &self.lay)))?;
        self.keep_working_set();
        Ok(self.answer(py))
    }

    /// The working set of the last answer (or the one set since), as
    /// `(row, side)` pairs: rows numbered G, then A, then the box; sides
    /// `"lower"`, `"upper"`, `"equal"`.
    fn get_working_set(&self) -> Vec<(usize, &'static str)> {
        self.working.iter().map(|&(r, s)| (r, s.as_str())).collect()
    }

    /// Replace the working set the next warm solve starts from.
    fn set_working_set(&mut self, pairs: Vec<(usize, String)>) -> PyResult<()> {
        let rows = self.lay.rows();
        let mut out = Vec::with_capacity(pairs.len());
        for (k, (row, side)) in pairs.iter().enumerate() {
            if *row >= rows {
                return Err(qp_err(format!(
                    "working_set[{k}]: row {row} does not exist (rows are G, then A, then the \
                     box: {rows} in all)"
                )));
            }
            let side = parse_side(side).ok_or_else(|| {
                qp_err(format!(
                    "working_set[{k}]: unknown side {side:?} (expected \"lower\", \"upper\" or \
                     \"equal\")"
                ))
            })?;
            out.push((*row, side));
        }
        self.working = out;
        Ok(())
    }

    /// Replace `q` (length n).
    fn set_q(&mut self, q: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        let q = vec1(&q.as_array());
        check_len("q", q.len(), self.lay.n)?;
        self.solver
            .set_linear_cost(&q)
            .map_err(|e| qp_err(message(&e, &self.lay)))
    }

    /// Replace `h` and/or `b` (same lengths; None keeps the current one).
    #[pyo3(signature = (h=None, b=None))]
    fn set_row_bounds(
        &mut self,
        h: Option<PyReadonlyArray1<'_, f64>>,
        b: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<()> {
        let (mg, ma) = (self.lay.m_g, self.lay.m_a);
        let mut lo = self.row_lo.clone();
        let mut hi = self.row_hi.clone();
        if let Some(h) = h {
            let h = h.as_array();
            check_len("h", h.len(), mg)?;
            for (d, &v) in hi[..mg].iter_mut().zip(h.iter()) {
                *d = v;
            }
        }
        if let Some(b) = b {
            let b = b.as_array();
            check_len("b", b.len(), ma)?;
            for (i, &v) in b.iter().enumerate() {
                lo[mg + i] = v;
                hi[mg + i] = v;
            }
        }
        self.solver
            .set_bounds(&lo, &hi)
            .map_err(|e| qp_err(message(&e, &self.lay)))?;
        self.row_lo = lo;
        self.row_hi = hi;
        Ok(())
    }

    /// Replace `P` and/or the rows `[G; A]` (same shapes) in place, by
    /// qp-core's same-shape update `QpSolver::update_matrices`: `q` and
    /// every bound kept; on error nothing changes. With either of `g`, `a`
    /// given, both must be (the stacked rows are replaced together).
    #[pyo3(signature = (p=None, g=None, a=None))]
    fn set_matrices(
        &mut self,
        p: Option<PyReadonlyArray2<'_, f64>>,
        g: Option<PyReadonlyArray2<'_, f64>>,
        a: Option<PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<()> {
        let lay = self.lay;
        let n = lay.n;
        let h = match p {
            Some(p) => {
                let p = p.as_array();
                if p.nrows() != n || p.ncols() != n {
                    return Err(qp_err(format!(
                        "P: wrong shape, expected ({n}, {n}), got ({}, {})",
                        p.nrows(),
                        p.ncols()
                    )));
                }
                let mut d = Vec::with_capacity(n * n);
                extend2(&mut d, &p);
                Some(
                    RowMatrix::from_row_major(n, n, d)
                        .map_err(|_| qp_err("P: wrong dimension".into()))?,
                )
            }
            None => None,
        };
        let rows = if g.is_some() || a.is_some() {
            let m = lay.m_g + lay.m_a;
            let mut d = Vec::with_capacity(m * n);
            for (field, v, want) in [("G", g, lay.m_g), ("A", a, lay.m_a)] {
                if want == 0 {
                    continue;
                }
                let Some(v) = v else {
                    return Err(qp_err(format!(
                        "{field}: needed with a change of the other constraint matrix"
                    )));
                };
                let v = v.as_array();
                check_cols(field, &v, n)?;
                if v.nrows() != want {
                    return Err(qp_err(format!(
                        "{field}: wrong shape, expected ({want}, {n}), got ({}, {})",
                        v.nrows(),
                        v.ncols()
                    )));
                }
                extend2(&mut d, &v);
            }
            Some(
                RowMatrix::from_row_major(m, n, d)
                    .map_err(|_| qp_err("G/A: wrong dimension".into()))?,
            )
        } else {
            None
        };
        self.solver
            .update_matrices(h.as_ref(), rows.as_ref())
            .map_err(|e| qp_err(message(&e, &lay)))
    }

    /// Replace the box (both full vectors; -inf/+inf for no bound).
    fn set_box(
        &mut self,
        lb: PyReadonlyArray1<'_, f64>,
        ub: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<()> {
        let n = self.lay.n;
        if !self.lay.has_box {
            return Err(qp_err(
                "lb/ub: the solver was built without a box".to_string(),
            ));
        }
        let (lb, ub) = (vec1(&lb.as_array()), vec1(&ub.as_array()));
        check_len("lb", lb.len(), n)?;
        check_len("ub", ub.len(), n)?;
        self.solver
            .set_var_bounds(&lb, &ub)
            .map_err(|e| qp_err(message(&e, &self.lay)))
    }
}

/// qp-core's one-shot solve (`qp_core::OneShot`: `solve_qp`'s presolve,
/// then one solve), the default of the one-shot functions.
///
/// `OneShotSolver(P, q, G, h, A, b, lb, ub, mode, max_iter, time_budget,
/// feas_tol, dual_tol)`, arguments as [`NativeSolver`]'s; `solve()` or
/// `solve_warm(x0)` once.
#[pyclass(module = "qp_core._qp_core")]
struct OneShotSolver {
    /// The solver until its one solve.
    one: Option<OneShot>,
    lay: Layout,
    setup_time: f64,
    backend: &'static str,
}

impl OneShotSolver {
    fn run<'py>(&mut self, py: Python<'py>, x0: Option<Vec<f64>>) -> PyResult<Answer<'py>> {
        let one = self
            .one
            .take()
            .ok_or_else(|| qp_err("solve: this one-shot solver has solved already".into()))?;
        let (sol, solve_time) = py.detach(|| {
            let t0 = Instant::now();
            let sol = match &x0 {
                Some(x0) => one.solve_from(x0),
                None => Ok(one.solve()),
            };
            (sol, t0.elapsed().as_secs_f64())
        });
        let sol: Solution = sol.map_err(|e| qp_err(message(&e, &self.lay)))?;
        Ok(answer_of(py, &sol, &self.lay, solve_time))
    }
}

#[pymethods]
impl OneShotSolver {
    #[new]
    #[pyo3(signature = (p, q, g, h, a, b, lb, ub, mode, max_iter, time_budget, feas_tol, dual_tol))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        p: PyReadonlyArray2<'_, f64>,
        q: PyReadonlyArray1<'_, f64>,
        g: Option<PyReadonlyArray2<'_, f64>>,
        h: Option<PyReadonlyArray1<'_, f64>>,
        a: Option<PyReadonlyArray2<'_, f64>>,
        b: Option<PyReadonlyArray1<'_, f64>>,
        lb: Option<PyReadonlyArray1<'_, f64>>,
        ub: Option<PyReadonlyArray1<'_, f64>>,
        mode: &str,
        max_iter: Option<usize>,
        time_budget: Option<f64>,
        feas_tol: f64,
        dual_tol: f64,
    ) -> PyResult<Self> {
        let t0 = Instant::now();
        let (qp, _, _, lay) = convert(&p, &q, &g, &h, &a, &b, &lb, &ub)?;
        let settings = settings_of(
            Settings::default(),
            mode,
            max_iter,
            time_budget,
            feas_tol,
            dual_tol,
        )?;
        let one = py
            .detach(|| OneShot::new(&qp, &settings))
            .map_err(|e| qp_err(message(&e, &lay)))?;
        let backend = backend_name(one.backend());
        Ok(OneShotSolver {
            one: Some(one),
            lay,
            setup_time: t0.elapsed().as_secs_f64(),
            backend,
        })
    }

    /// Seconds spent on the setup (conversion, checks, the presolve, the
    /// factorisation of P and the change of variable).
    #[getter]
    fn setup_time(&self) -> f64 {
        self.setup_time
    }

    /// The backend the solve runs on.
    #[getter]
    fn backend(&self) -> &'static str {
        self.backend
    }

    /// Solve from no start.
    fn solve<'py>(&mut self, py: Python<'py>) -> PyResult<Answer<'py>> {
        self.run(py, None)
    }

    /// Solve from the point `x0` (a hint: repaired when it violates a row).
    fn solve_warm<'py>(
        &mut self,
        py: Python<'py>,
        x0: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Answer<'py>> {
        let x0 = vec1(&x0.as_array());
        check_len("initvals", x0.len(), self.lay.n)?;
        self.run(py, Some(x0))
    }
}

/// The native module, `qp_core._qp_core`.
#[pymodule]
fn _qp_core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("QpError", m.py().get_type::<QpError>())?;
    m.add_class::<NativeSolver>()?;
    m.add_class::<OneShotSolver>()?;
    Ok(())
}
