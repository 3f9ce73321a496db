//! The dense QP front end: offline change of variable, phase 1, warm start,
//! and the mapping of answers back to the QP.

use crate::active_set::{
    warm_side, Ldp, Mode, Outcome, Settings, Side, StartError, Status, Workspace,
};
use crate::backend::{
    axpy, dot, DenseRows, GramCholesky, GramSchmidt, PrecomputedGram, RangeSpace, RowMatrix,
};
use crate::dual::{DualStatus, DualWorkspace};
use crate::problem::{
    check_finite, check_finite_matrix, check_len, check_symmetrise, clean_bounds_into, objective,
    QpError, QpProblem, MAX_CONDITION_ESTIMATE,
};
use std::time::Instant;

/// A nonzero entry of a row of `A` below this ratio to the row's largest
/// entry is "wide" when its variable has an infinite bound. On a QP with a
/// wide entry [`QpSolver::solve`] never reports [`Status::Infeasible`]:
/// where phase 1 finds no point it reports [`Status::NumericalFailure`]
/// (no verdict). Through a wide entry a row can be satisfiable only far
/// out (an entry `1e-13` beside `5` and a bound gap of `1e-3` need
/// `x_j = 1e10`; a `cos(pi / 2) = 6e-17` beside `1` is such an entry too),
/// beyond what phase 1's elastic penalty reaches before its rounding
/// dominates, so not finding a point there proves nothing. Zero such
/// entries (or bound their variables) to get a verdict.
pub const WIDE_ROW_RATIO: f64 = 1e-10;

/// Which range-space backend a [`QpSolver`] uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendKind {
    /// Dense Cholesky of `M_W M_W'` with bordered append (eq. 22-23).
    #[default]
    Cholesky,
    /// Gram-Schmidt `M_W' = Q R` (Gill et al. 1984).
    GramSchmidt,
    /// Precomputed `G = M M'`, constraint-space iteration.
    Gram,
}

impl BackendKind {
    /// Parse `cholesky`, `gram-schmidt` or `gram`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "cholesky" => Some(BackendKind::Cholesky),
            "gram-schmidt" => Some(BackendKind::GramSchmidt),
            "gram" => Some(BackendKind::Gram),
            _ => None,
        }
    }

    /// The backend for a QP in `n` variables with `rows` rows (of `A` and
    /// simple bounds together): [`BackendKind::Gram`] when `rows <= 4 n` and
    /// `rows <= 3000`, else [`BackendKind::Cholesky`]. Forming `G = M M'`
    /// costs `rows^2 n / 2` flops at setup and then an iteration costs
    /// `O(rows m_a)` without `n`; for a few rows per variable that pays off
    /// even for one solve, beyond it Cholesky's `O(rows n)` iterations with
    /// nothing formed up front are faster.
    pub fn for_size(n: usize, rows: usize) -> Self {
        if rows <= 4 * n && rows <= 3000 {
            BackendKind::Gram
        } else {
            BackendKind::Cholesky
        }
    }

    /// The name `parse` accepts.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Cholesky => "cholesky",
            BackendKind::GramSchmidt => "gram-schmidt",
            BackendKind::Gram => "gram",
        }
    }
}

/// The runtime choice of backend: an enum (not a trait object), so that the
/// loop is monomorphised for each.
#[derive(Debug, Clone)]
enum Backend {
    Cholesky(GramCholesky<DenseRows>),
    GramSchmidt(GramSchmidt),
    Gram(GramCholesky<PrecomputedGram>),
}

impl Backend {
    fn new(kind: BackendKind, m: &RowMatrix) -> Self {
        match kind {
            BackendKind::Cholesky => {
                Backend::Cholesky(GramCholesky::new(DenseRows::new(m.clone())))
            }
            BackendKind::GramSchmidt => Backend::GramSchmidt(GramSchmidt::new(m.clone())),
            BackendKind::Gram => Backend::Gram(GramCholesky::new(PrecomputedGram::new(m))),
        }
    }

    /// New rows `M` of the same shape (a same-shape update), working set
    /// emptied; no allocation.
    fn reload(&mut self, m: &RowMatrix) {
        match self {
            Backend::Cholesky(b) => {
                b.clear();
                b.source_mut().matrix_mut().copy_from(m);
            }
            Backend::GramSchmidt(b) => {
                b.clear();
                b.matrix_mut().copy_from(m);
            }
            Backend::Gram(b) => {
                b.clear();
                b.source_mut().recompute(m);
            }
        }
    }

    /// The dual phase 1 on this backend.
    fn dual(
        &mut self,
        ws: &mut DualWorkspace,
        ldp: &Ldp<'_>,
        warm: &[(usize, Side)],
        tol: f64,
        max_iter: usize,
    ) -> (DualStatus, usize) {
        match self {
            Backend::Cholesky(b) => ws.solve(b, ldp, warm, tol, max_iter),
            Backend::GramSchmidt(b) => ws.solve(b, ldp, warm, tol, max_iter),
            Backend::Gram(b) => ws.solve(b, ldp, warm, tol, max_iter),
        }
    }

    /// Empty the working set (the start polish).
    fn clear(&mut self) {
        match self {
            Backend::Cholesky(b) => b.clear(),
            Backend::GramSchmidt(b) => b.clear(),
            Backend::Gram(b) => b.clear(),
        }
    }

    /// Append `row` to the working set; false if it is dependent.
    fn add(&mut self, row: usize) -> bool {
        match self {
            Backend::Cholesky(b) => b.add(row).is_ok(),
            Backend::GramSchmidt(b) => b.add(row).is_ok(),
            Backend::Gram(b) => b.add(row).is_ok(),
        }
    }

    /// The rows of the working set the factor holds.
    fn working_rows(&self) -> &[usize] {
        match self {
            Backend::Cholesky(b) => b.working_rows(),
            Backend::GramSchmidt(b) => b.working_rows(),
            Backend::Gram(b) => b.working_rows(),
        }
    }

    /// Solve with the factor of the current working set.
    fn solve_working(&mut self, rhs: &[f64], out: &mut [f64]) {
        match self {
            Backend::Cholesky(b) => b.solve(rhs, out),
            Backend::GramSchmidt(b) => b.solve(rhs, out),
            Backend::Gram(b) => b.solve(rhs, out),
        }
    }

    fn run(
        &mut self,
        ws: &mut Workspace,
        ldp: &Ldp<'_>,
        s0: &[f64],
        warm: &[(usize, Side)],
        settings: &Settings,
    ) -> Result<Outcome, StartError> {
        match self {
            Backend::Cholesky(b) => ws.solve(b, ldp, s0, warm, settings),
            Backend::GramSchmidt(b) => ws.solve(b, ldp, s0, warm, settings),
            Backend::Gram(b) => ws.solve(b, ldp, s0, warm, settings),
        }
    }
}

/// A constraint of the answer's working set, in the QP's numbering.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveConstraint {
    /// Rows of `A` first (`0..m`), then simple bounds (`m + j` for `x_j`).
    pub row: usize,
    /// The side held.
    pub side: Side,
    /// Multiplier: `H x + g = sum_i multiplier_i a_i` over the listed rows.
    pub multiplier: f64,
}

/// The answer of a solve. Storage is reused from solve to solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// How the solve ended.
    pub status: Status,
    /// The point (feasible unless the status is infeasible; then empty).
    pub x: Vec<f64>,
    /// `1/2 x'Hx + g'x` (NaN when infeasible).
    pub objective: f64,
    /// Iterations of the primal active-set method from its feasible start
    /// (at most `Settings::max_iter`).
    pub iterations: usize,
    /// Iterations phase 1 spent finding that start (cold solves whose
    /// unconstrained minimiser is infeasible); not in `iterations`. Where
    /// phase 1 could only give a start that misses a row (rows independent
    /// near double precision), an iteration-limited run from it that ended
    /// without a feasible answer counts here too, and the loop's run
    /// without the limit is `iterations`.
    pub phase1_iterations: usize,
    /// The working set with sides and multipliers.
    pub active: Vec<ActiveConstraint>,
    /// Where the solve started from.
    pub start: Start,
    /// With [`Status::Infeasible`] proven by the dual phase 1: the Farkas
    /// certificate, weights `y_i` on rows (output numbering) such that
    /// `sum_i y_i a_i = 0` (up to rounding, `a_i` the row of `A` or the unit
    /// vector of a bound) while `sum_i y_i b_i > 0`, with `b_i` the lower
    /// bound where `y_i > 0` and the upper where `y_i < 0`: no `x` can
    /// satisfy those rows. Empty otherwise (and for a verdict of the
    /// elastic fallback).
    pub certificate: Vec<(usize, f64)>,
}

/// Solve one QP: a [`QpSolver`] on the backend [`BackendKind::for_size`]
/// picks, with `settings`, solved cold. For a sequence of QPs that share
/// `H` and `A`, keep a [`QpSolver`] instead (its setup is most of the cost
/// of a one-shot solve).
///
/// ```
/// use qp_core::{solve_qp, QpProblem, RowMatrix, Settings, Status};
///
/// // min 1/2 ||x||^2 - x1 - x2  s.t.  x1 + x2 <= 1
/// let h = RowMatrix::from_row_major(2, 2, vec![1.0, 0.0, 0.0, 1.0]).unwrap();
/// let a = RowMatrix::from_row_major(1, 2, vec![1.0, 1.0]).unwrap();
/// let qp = QpProblem::new(h, vec![-1.0, -1.0])?
///     .with_constraints(a, vec![f64::NEG_INFINITY], vec![1.0])?;
/// let sol = solve_qp(&qp, &Settings::default())?;
/// assert_eq!(sol.status, Status::Optimal);
/// assert!((sol.x[0] - 0.5).abs() < 1e-12 && (sol.x[1] - 0.5).abs() < 1e-12);
/// # Ok::<(), qp_core::QpError>(())
/// ```
pub fn solve_qp(problem: &QpProblem, settings: &Settings) -> Result<Solution, QpError> {
    let rows = problem.m() + if problem.has_bounds() { problem.n() } else { 0 };
    let mut solver = QpSolver::new(problem, BackendKind::for_size(problem.n(), rows))?;
    solver.settings = *settings;
    solver.solve();
    Ok(solver.sol)
}

/// Where a solve started from (see [`QpSolver::solve_warm`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Start {
    /// [`QpSolver::solve`]: the unconstrained minimiser when it is
    /// feasible, else the point phase 1 finds.
    Cold,
    /// The caller's point and working set.
    Warm,
    /// The caller's point violated a row (or the loop refused it): the
    /// dual phase 1 started from the caller's working set instead.
    Repaired,
}

impl Solution {
    /// The working set to warm-start the next, similar QP, as the paper
    /// forms it before every warm start: a row is dropped when its
    /// multiplier has the wrong sign by more than `tol` times the largest
    /// multiplier magnitude (or `tol`, if all are below 1). An exact-mode
    /// optimum's signs are right up to rounding, so `1e-9` drops nothing of
    /// it and `0.0` drops rows whose multiplier is wrong by rounding only
    /// (they rejoin when they block); an add-only or iteration-limited
    /// answer can carry clearly wrong signs, which any small `tol` drops.
    /// The loop itself copes with either: a wrongly signed warm row leaves
    /// at its first full step.
    pub fn warm_start_set(&self, tol: f64) -> Vec<(usize, Side)> {
        let mut out = Vec::with_capacity(self.active.len());
        self.warm_start_set_into(tol, &mut out);
        out
    }

    /// [`Solution::warm_start_set`] into a caller's buffer (no allocation
    /// once it has the capacity).
    pub fn warm_start_set_into(&self, tol: f64, out: &mut Vec<(usize, Side)>) {
        let scale = self
            .active
            .iter()
            .fold(1.0f64, |a, r| a.max(r.multiplier.abs()));
        out.clear();
        out.extend(
            self.active
                .iter()
                .filter(|r| r.side.sign_ok(r.multiplier, tol * scale))
                .map(|r| (r.row, r.side)),
        );
    }
}

const NONE: usize = usize::MAX;

/// Restarts of the main loop when its optimum fails the certificate on a
/// row (see `QpSolver::run_main_checked`).
const MAX_RESTARTS: usize = 2;

/// Proximal subproblems at most per solve (semidefinite `H`); a solve that
/// needs more ends [`Status::IterationLimit`] with its feasible point.
const MAX_PROX: usize = 10_000;

/// Every `STALL_WINDOW` proximal subproblems the KKT residual must have
/// shrunk below `STALL_RATIO` times what it was: else the solve stops,
/// [`Status::IterationLimit`] with its feasible point.
const STALL_WINDOW: usize = 100;
const STALL_RATIO: f64 = 0.9;

/// A dense QP prepared for repeated solves.
///
/// `new` does all the offline work: `H = L L'`, `M = A L^-T` with its rows
/// normalised, the backend (and `G = M M'` for [`BackendKind::Gram`]), the
/// phase-1 problem and every buffer. Then [`QpSolver::set_linear_cost`] and
/// the `set_*bounds` methods change the QP in `O(n^2 + n m)` without
/// refactoring `H`, and [`QpSolver::solve`] / [`QpSolver::solve_warm`]
/// allocate nothing.
///
/// # Semidefinite and ill-conditioned `H`
///
/// When `H` is singular (positive semidefinite: its Cholesky factorisation
/// fails but no eigenvalue is below `-1e-10 ||H||_inf`), or its
/// condition estimate exceeds [`MAX_CONDITION_ESTIMATE`], the change of
/// variable uses `H + reg I` with `reg = PROX_REG max_i H_ii` ([`PROX_REG`] is
/// `1e-9`), and a solve runs proximal-point outer iterations: the
/// subproblem `min 1/2 x'(H + reg I)x + (g - reg x_k)'x` over the same rows,
/// centred at the last answer `x_k` and warm-started from its point and
/// working set, on the one factorisation. At a subproblem's optimum the KKT
/// residual of the QP itself is `reg ||x - x_k||`; the iterations stop when
/// it (and the duality gap it leaves, `|x'(H x + g - C'lam)|`) is below
/// `feas_tol / 10` or the rounding of `H x + g`. Once the working set
/// settles, each outer iteration is one primal iteration (one solve of eq.
/// 21 and a pass over the rows) plus `O(n^2 + n m)` for the new centre; the
/// public MPC set's semidefinite problems (n = 384) take 20-40 iterations
/// in all. A QP whose objective has no lower bound shows itself by steps
/// that settle on a direction `d` with `H d = 0`, `g'd < 0` that every row
/// allows: [`Status::Unbounded`]. At most 10 000 outer iterations (or the
/// iteration limit over all of them), and the residual must shrink by 10 %
/// every 100 (it does not when `H` spans more than double precision,
/// entries of 1e20 beside 1e2): else [`Status::IterationLimit`] with the
/// feasible point. An `H` with a clearly negative eigenvalue is refused
/// ([`QpError::NotPositiveDefinite`]).
///
/// # Infeasibility
///
/// Phase 1 is the dual active-set method (Goldfarb-Idnani) on the same
/// backend. When it stops at a violated row that no step can satisfy, its
/// ray of multipliers is a Farkas certificate; it is checked in x-space
/// (`sum_i y_i a_i = 0` up to rounding, `sum_i y_i b_i` positive beyond the
/// tolerance and beyond what `sum_i y_i a_i x` can reach within the bounds
/// of `x`) and returned in [`Solution::certificate`] with
/// [`Status::Infeasible`]. Only a verdict the certificate does not confirm
/// goes to the elastic phase 1 (two penalty solves).
#[derive(Debug, Clone)]
pub struct QpSolver {
    n: usize,
    /// Rows of A.
    m_a: usize,
    /// Output rows: m_a + (n if bounds are given).
    m_out: usize,
    has_bounds: bool,
    h: RowMatrix,
    /// `L` of `H + reg I = L L'`, row-major lower triangle.
    l: RowMatrix,
    /// `A` as given (a same-shape update may rebuild from it).
    a: RowMatrix,
    /// Scratch of `update_matrices`: the factorisation's stack, the next
    /// `H` and `L` (swapped in once accepted), a row and its LDP row.
    factoring: Factoring,
    h_next: RowMatrix,
    l_next: RowMatrix,
    srow: Vec<f64>,
    lrow: Vec<f64>,
    /// The proximal regularisation (0 for a well-conditioned positive
    /// definite `H`): see [`QpSolver`]'s section on semidefinite Hessians.
    reg: f64,
    /// The centre `x_k` of the current proximal subproblem.
    anchor: Vec<f64>,
    /// Scratch of the proximal iteration (length n).
    prox_d: Vec<f64>,
    /// LDP rows: normalised rows of `C L^-T`, `C = [A; I]`.
    mrows: RowMatrix,
    /// The same rows of `C`, normalised in x-space (phase 1, start values).
    xrows: RowMatrix,
    /// `M_i v = (xrows_i x) * x_to_v[i]` for `v = L' x`.
    x_to_v: Vec<f64>,
    /// LDP rows `0..n_general` come from `A`; the rest are the variable
    /// bounds, unit rows of `x` (`ldp_to_out[i] - m_a` the variable).
    n_general: usize,
    /// Per LDP row, for the x-space checks (`worst_row`): the bounds of
    /// the normalised row `xrows_i x` (kept with the bounds), its `H^-1`
    /// length `1 / x_to_v`, and the factor back to the row's own units.
    xlo: Vec<f64>,
    xhi: Vec<f64>,
    xhn: Vec<f64>,
    xunit: Vec<f64>,
    /// Variables with a wide entry in some row (see [`WIDE_ROW_RATIO`]);
    /// whether they are free depends on the current bounds.
    wide_cols: Vec<bool>,
    /// Phase-1 data of the current QP (x-space).
    p1: Phase1Data,
    /// Output row of each LDP row, and 1 / ||row of C L^-T||.
    ldp_to_out: Vec<usize>,
    out_to_ldp: Vec<usize>,
    inv_norm: Vec<f64>,
    /// Output rows that are zero in `A` (bounds checked directly).
    zero_rows: Vec<usize>,
    /// Their coefficients scaled to largest magnitude 1, one row each (for
    /// the start check and the certificate: a subnormal row is zero only at
    /// moderate `x`), and the scale (0 for a row that is exactly zero).
    zero_data: RowMatrix,
    zero_scale: Vec<f64>,
    // Per-QP data.
    g: Vec<f64>,
    g_prev: Vec<f64>,
    lb_out: Vec<f64>,
    ub_out: Vec<f64>,
    p: Vec<f64>,
    c: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    backend: Backend,
    /// A Gram-Schmidt backend over the same `M`, built the first time an
    /// answer of a Cholesky backend fails its certificate (see
    /// `QpSolver::run_main_checked`); kept for later solves.
    fallback: Option<Backend>,
    kind: BackendKind,
    ws: Workspace,
    dual: DualWorkspace,
    /// The elastic phase 1, built the first time a solve needs it (the dual
    /// phase 1 and its certificate decide almost every QP).
    phase1: Option<Box<Phase1>>,
    // Scratch.
    s0: Vec<f64>,
    v0: Vec<f64>,
    v: Vec<f64>,
    warm: Vec<(usize, Side)>,
    /// Rows of the start polish (`QpSolver::polish_start`).
    polish: Vec<(usize, Side)>,
    /// Whether phase 1 left a start that misses the certificate (see
    /// `QpSolver::run_main`), and that start's warm set.
    start_uncertified: bool,
    start_warm: Vec<(usize, Side)>,
    /// The working set the dual phase 1 starts from (LDP numbering; empty
    /// for a cold solve, the caller's warm set for a repaired warm start).
    hint: Vec<(usize, Side)>,
    refine_r: Vec<f64>,
    refine_d: Vec<f64>,
    refine_t: Vec<f64>,
    /// Scratch of length n (certificate).
    cert_v: Vec<f64>,
    /// Settings used by `solve`.
    pub settings: Settings,
    sol: Solution,
    /// Wall time of the last solve.
    last_time: f64,
}

impl QpSolver {
    /// Prepare `problem` for the given backend: factor `H`, form the LDP,
    /// size every buffer. Fails if `H` is not positive definite.
    pub fn new(problem: &QpProblem, kind: BackendKind) -> Result<Self, QpError> {
        let n = problem.n();
        let m_a = problem.m();
        let has_bounds = problem.has_bounds();
        let m_out = m_a + if has_bounds { n } else { 0 };
        let mut factoring = Factoring::new(n);
        let (l, reg) = factor_hessian(&problem.h, &mut factoring)?;

        // Rows of C = [A; I] (see `scaled_row` and `map_row`): zero rows,
        // and rows whose scale factors are not representable, never enter
        // the LDP: their bounds are checked directly.
        let mut zero_rows = Vec::new();
        let mut zero_data = Vec::new();
        let mut zero_scale = Vec::new();
        let mut ldp_to_out = Vec::with_capacity(m_out);
        let mut out_to_ldp = vec![NONE; m_out];
        let mut inv_norm = Vec::with_capacity(m_out);
        let mut data = Vec::with_capacity(m_out * n);
        let mut xdata = Vec::with_capacity(m_out * n);
        let mut x_to_v = Vec::with_capacity(m_out);
        let mut srow = vec![0.0; n];
        let mut lrow = vec![0.0; n];
        for r in 0..m_out {
            let mapped = scaled_row(&problem.a, r, &mut srow)
                .and_then(|pre| map_row(&l, &srow, pre, &mut lrow).map(|s| (pre, s)));
            let Some((pre, RowScale { xnorm, norm_scaled })) = mapped else {
                zero_rows.push(r);
                zero_data.resize(zero_data.len() + n, 0.0);
                let k = zero_scale.len();
                zero_scale.push(zero_row_into(&problem.a, r, &mut zero_data[k * n..]));
                continue;
            };
            xdata.extend(srow.iter().map(|x| x / xnorm));
            // (C x) / ||C_r L^-T|| = (C x / ||C_r||) * x_to_v
            x_to_v.push(xnorm / norm_scaled);
            // 1 / ||row of C L^-T||, maps bounds and multipliers.
            out_to_ldp[r] = ldp_to_out.len();
            ldp_to_out.push(r);
            inv_norm.push(pre / norm_scaled);
            data.extend(lrow.iter().map(|x| x / norm_scaled));
        }
        let mt = ldp_to_out.len();
        let mrows = RowMatrix::from_row_major(mt, n, data).expect("sized above");
        let xrows = RowMatrix::from_row_major(mt, n, xdata).expect("sized above");
        let zero_data =
            RowMatrix::from_row_major(zero_rows.len(), n, zero_data).expect("sized above");
        let backend = Backend::new(kind, &mrows);
        let cap = mt.min(n);
        let mut lb_out = problem.lb.clone();
        let mut ub_out = problem.ub.clone();
        if has_bounds {
            lb_out.extend_from_slice(problem.x_lb.as_deref().unwrap_or(&[]));
            ub_out.extend_from_slice(problem.x_ub.as_deref().unwrap_or(&[]));
        }
        let mut s = QpSolver {
            n,
            m_a,
            m_out,
            has_bounds,
            h: problem.h.clone(),
            l,
            reg,
            a: problem.a.clone(),
            factoring,
            h_next: RowMatrix::zeros(n, n),
            l_next: RowMatrix::zeros(n, n),
            srow,
            lrow,
            anchor: vec![0.0; n],
            prox_d: vec![0.0; n],
            ws: Workspace::new(mt, cap),
            dual: DualWorkspace::new(mt, cap),
            phase1: None,
            backend,
            fallback: None,
            kind,
            mrows,
            xrows,
            x_to_v,
            n_general: 0,
            xlo: vec![0.0; mt],
            xhi: vec![0.0; mt],
            xhn: vec![0.0; mt],
            xunit: vec![0.0; mt],
            wide_cols: vec![false; n],
            p1: Phase1Data {
                xc: vec![0.0; n],
                p: vec![0.0; n],
                c: vec![0.0; mt],
                lb: vec![0.0; mt],
                ub: vec![0.0; mt],
            },
            ldp_to_out,
            out_to_ldp,
            inv_norm,
            zero_rows,
            zero_data,
            zero_scale,
            g: problem.g.clone(),
            g_prev: problem.g.clone(),
            lb_out,
            ub_out,
            p: vec![0.0; n],
            c: vec![0.0; mt],
            lb: vec![0.0; mt],
            ub: vec![0.0; mt],
            s0: vec![0.0; mt],
            v0: vec![0.0; n],
            v: vec![0.0; n],
            warm: Vec::with_capacity(mt),
            polish: Vec::with_capacity(cap),
            start_uncertified: false,
            start_warm: Vec::with_capacity(mt),
            hint: Vec::with_capacity(mt),
            refine_r: vec![0.0; cap],
            refine_d: vec![0.0; cap],
            refine_t: vec![0.0; cap],
            cert_v: vec![0.0; n],
            settings: Settings::default(),
            sol: Solution {
                status: Status::Optimal,
                x: Vec::with_capacity(n),
                objective: f64::NAN,
                iterations: 0,
                phase1_iterations: 0,
                active: Vec::with_capacity(cap),
                start: Start::Cold,
                certificate: Vec::with_capacity(cap + 1),
            },
            last_time: 0.0,
        };
        s.refresh_row_data();
        s.refresh_cost()?;
        s.refresh_bounds();
        Ok(s)
    }

    /// What follows from the LDP rows alone: where the bounds' rows start,
    /// the x-space scales of `worst_row`, the wide columns.
    fn refresh_row_data(&mut self) {
        let m_a = self.m_a;
        self.n_general = self.ldp_to_out.iter().filter(|&&r| r < m_a).count();
        for (i, &t) in self.x_to_v.iter().enumerate() {
            self.xhn[i] = 1.0 / t;
            self.xunit[i] = 1.0 / (self.inv_norm[i] / t);
        }
        self.wide_cols.iter_mut().for_each(|w| *w = false);
        for i in 0..self.xrows.rows() {
            let row = self.xrows.row(i);
            let top = max_abs(row);
            for (w, &a) in self.wide_cols.iter_mut().zip(row) {
                *w |= a != 0.0 && a.abs() < WIDE_ROW_RATIO * top;
            }
        }
    }

    /// A new `H` and/or `A` of the same dimensions (time-varying MPC:
    /// linearised models, real-time iterations), `g` and every bound kept:
    /// the change of variable is redone in place, `O(n^3 / 3 + m n^2)` (plus
    /// `O(m^2 n)` for the gram backend's `G = M M'`), and nothing is
    /// allocated as long as the same rows of `A` stay zero (rows of entries
    /// near the limits of double precision are left out of the LDP like
    /// zero ones; a new `A` that changes which rows those are rebuilds the
    /// solver, which allocates). The elastic phase 1, if a solve had built
    /// it, is dropped and rebuilt by the next solve that needs it.
    ///
    /// `H` is checked as [`QpProblem::new`] checks it (finite, symmetric,
    /// then symmetrised; semidefinite goes the proximal way, indefinite is
    /// [`QpError::NotPositiveDefinite`]), `A` as
    /// [`QpProblem::with_constraints`] does; on any such error the solver is
    /// left as it was. The warm start of the next solve is the caller's
    /// (the previous answer stays readable through [`QpSolver::solution`]).
    ///
    /// ```
    /// use qp_core::{BackendKind, QpProblem, QpSolver, RowMatrix, Status};
    ///
    /// let h = RowMatrix::from_row_major(2, 2, vec![2.0, 0.0, 0.0, 2.0]).unwrap();
    /// let a = RowMatrix::from_row_major(1, 2, vec![1.0, 1.0]).unwrap();
    /// let qp = QpProblem::new(h, vec![-2.0, -2.0])?
    ///     .with_constraints(a, vec![f64::NEG_INFINITY], vec![1.0])?;
    /// let mut solver = QpSolver::new(&qp, BackendKind::Cholesky)?;
    /// assert!((solver.solve().x[0] - 0.5).abs() < 1e-12);
    /// // The model changed: x1 + 3 x2 <= 1 now.
    /// let a2 = RowMatrix::from_row_major(1, 2, vec![1.0, 3.0]).unwrap();
    /// solver.update_matrices(None, Some(&a2))?;
    /// let sol = solver.solve();
    /// assert_eq!(sol.status, Status::Optimal);
    /// assert!((sol.x[0] + 3.0 * sol.x[1] - 1.0).abs() < 1e-12);
    /// # Ok::<(), qp_core::QpError>(())
    /// ```
    pub fn update_matrices(
        &mut self,
        h: Option<&RowMatrix>,
        a: Option<&RowMatrix>,
    ) -> Result<(), QpError> {
        let n = self.n;
        if let Some(h) = h {
            for (got, field) in [(h.rows(), "H rows"), (h.cols(), "H columns")] {
                if got != n {
                    return Err(QpError::Dimension {
                        field,
                        expected: n,
                        got,
                    });
                }
            }
            self.h_next.copy_from(h);
            check_symmetrise(&mut self.h_next)?;
        }
        if let Some(a) = a {
            if a.rows() != self.m_a {
                return Err(QpError::Dimension {
                    field: "A rows",
                    expected: self.m_a,
                    got: a.rows(),
                });
            }
            if a.cols() != n && a.rows() > 0 {
                return Err(QpError::Dimension {
                    field: "A columns",
                    expected: n,
                    got: a.cols(),
                });
            }
            check_finite_matrix("A", a)?;
        }
        if h.is_some() {
            let reg = factor_hessian_into(&self.h_next, &mut self.l_next, &mut self.factoring)?;
            std::mem::swap(&mut self.h, &mut self.h_next);
            std::mem::swap(&mut self.l, &mut self.l_next);
            self.reg = reg;
        }
        if let Some(a) = a {
            if a.rows() > 0 {
                self.a.copy_from(a);
            }
        }
        if h.is_none() && a.is_none() {
            return Ok(());
        }
        if !self.remap_rows() {
            return self.rebuild();
        }
        self.refresh_row_data();
        self.backend.reload(&self.mrows);
        if let Some(f) = self.fallback.as_mut() {
            f.reload(&self.mrows);
        }
        self.phase1 = None;
        self.anchor.iter_mut().for_each(|x| *x = 0.0);
        self.refresh_bounds();
        self.refresh_cost()
    }

    /// The LDP rows of the current `L` and `A`, in place; false (part
    /// written) when a row would enter or leave the LDP.
    fn remap_rows(&mut self) -> bool {
        let n = self.n;
        for r in 0..self.m_out {
            let mapped = scaled_row(&self.a, r, &mut self.srow).and_then(|pre| {
                map_row(&self.l, &self.srow, pre, &mut self.lrow).map(|s| (pre, s))
            });
            let i = self.out_to_ldp[r];
            match (mapped, i == NONE) {
                (None, true) => {}
                (Some((pre, RowScale { xnorm, norm_scaled })), false) => {
                    self.xrows
                        .row_mut(i)
                        .iter_mut()
                        .zip(&self.srow)
                        .for_each(|(o, x)| *o = x / xnorm);
                    self.x_to_v[i] = xnorm / norm_scaled;
                    self.inv_norm[i] = pre / norm_scaled;
                    self.mrows
                        .row_mut(i)
                        .iter_mut()
                        .zip(&self.lrow)
                        .for_each(|(o, x)| *o = x / norm_scaled);
                }
                _ => return false,
            }
        }
        for (k, &r) in self.zero_rows.iter().enumerate() {
            self.zero_scale[k] = zero_row_into(&self.a, r, &mut self.zero_data.row_mut(k)[..n]);
        }
        true
    }

    /// A solver built afresh from the current data (`H`, `g`, `A`, every
    /// bound), the settings kept: when an update changes the LDP's rows.
    fn rebuild(&mut self) -> Result<(), QpError> {
        let m = self.m_a;
        let (x_lb, x_ub) = if self.has_bounds {
            (
                Some(self.lb_out[m..].to_vec()),
                Some(self.ub_out[m..].to_vec()),
            )
        } else {
            (None, None)
        };
        let problem = QpProblem {
            h: self.h.clone(),
            g: self.g.clone(),
            a: self.a.clone(),
            lb: self.lb_out[..m].to_vec(),
            ub: self.ub_out[..m].to_vec(),
            x_lb,
            x_ub,
        };
        let settings = self.settings;
        *self = QpSolver::new(&problem, self.kind)?;
        self.settings = settings;
        Ok(())
    }

    /// Number of variables.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of output rows: rows of `A`, then `n` bounds if any were given.
    pub fn num_rows(&self) -> usize {
        self.m_out
    }

    /// The backend in use.
    pub fn backend(&self) -> BackendKind {
        self.kind
    }

    /// Wall time of the last solve, in seconds.
    pub fn last_solve_time(&self) -> f64 {
        self.last_time
    }

    /// Replace `g` (length `n`, finite): `p = L^-1 g`, `c = -M p`.
    pub fn set_linear_cost(&mut self, g: &[f64]) -> Result<(), QpError> {
        check_len("g", g, self.n)?;
        check_finite("g", g)?;
        self.g_prev.copy_from_slice(&self.g);
        self.g.copy_from_slice(g);
        // `g` is judged on its own (centre 0); each solve sets its own
        // proximal centre.
        self.anchor.iter_mut().for_each(|x| *x = 0.0);
        if let Err(e) = self.refresh_cost() {
            // Leave the solver as it was.
            std::mem::swap(&mut self.g, &mut self.g_prev);
            self.refresh_cost().expect("the previous g was accepted");
            return Err(e);
        }
        Ok(())
    }

    /// Replace the bounds of the rows of `A`.
    pub fn set_bounds(&mut self, lb: &[f64], ub: &[f64]) -> Result<(), QpError> {
        let m = self.m_a;
        clean_bounds_into(
            ("lb", "ub", "lb/ub"),
            lb,
            ub,
            &mut self.lb_out[..m],
            &mut self.ub_out[..m],
        )?;
        self.refresh_bounds();
        Ok(())
    }

    /// Replace the simple bounds (only if the problem was built with them).
    pub fn set_var_bounds(&mut self, x_lb: &[f64], x_ub: &[f64]) -> Result<(), QpError> {
        if !self.has_bounds {
            return Err(QpError::Dimension {
                field: "x_lb",
                expected: 0,
                got: x_lb.len(),
            });
        }
        let m = self.m_a;
        clean_bounds_into(
            ("x_lb", "x_ub", "x_lb/x_ub"),
            x_lb,
            x_ub,
            &mut self.lb_out[m..],
            &mut self.ub_out[m..],
        )?;
        self.refresh_bounds();
        Ok(())
    }

    /// `p = L^-1 g_k`, `c = -M p`, with `g_k = g - reg x_k` the cost of
    /// the current proximal subproblem (`g` itself without
    /// regularisation); refuses a `g` whose image overflows.
    fn refresh_cost(&mut self) -> Result<(), QpError> {
        self.p.copy_from_slice(&self.g);
        if self.reg > 0.0 {
            for (p, &x) in self.p.iter_mut().zip(&self.anchor) {
                *p -= self.reg * x;
            }
        }
        forward_subst(&self.l, &mut self.p);
        for (i, ci) in self.c.iter_mut().enumerate() {
            *ci = -dot(self.mrows.row(i), &self.p);
        }
        if self.p.iter().chain(&self.c).all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(QpError::Overflow { field: "g" })
        }
    }

    fn refresh_bounds(&mut self) {
        for (i, &r) in self.ldp_to_out.iter().enumerate() {
            // A finite bound stays finite even if scaling would overflow.
            self.lb[i] = scale_bound(self.lb_out[r], self.inv_norm[i]);
            self.ub[i] = scale_bound(self.ub_out[r], self.inv_norm[i]);
            let xinv = self.inv_norm[i] / self.x_to_v[i];
            self.xlo[i] = scale_bound(self.lb_out[r], xinv);
            self.xhi[i] = scale_bound(self.ub_out[r], xinv);
        }
    }

    /// Zero rows of `A` whose bounds exclude 0 make the problem infeasible.
    /// (Rows that are tiny but not zero, whose LDP row is not representable,
    /// are left to the certificate: feasible only at a huge `x`, they end in
    /// a numerical failure if the answer violates them.)
    fn zero_rows_infeasible(&self) -> bool {
        let tol = self.settings.feas_tol;
        self.zero_rows.iter().zip(&self.zero_scale).any(|(&r, &s)| {
            s == 0.0
                && (self.lb_out[r] > tol * (1.0 + self.lb_out[r].abs())
                    || self.ub_out[r] < -tol * (1.0 + self.ub_out[r].abs()))
        })
    }

    /// Solve from no start: from `x = -H^-1 g` if it is feasible, else from
    /// the point phase 1 finds; [`Status::Infeasible`] if there is none.
    pub fn solve(&mut self) -> &Solution {
        let t0 = Instant::now();
        self.hint.clear();
        if self.reg > 0.0 {
            self.anchor.iter_mut().for_each(|x| *x = 0.0);
            self.refresh_prox_cost();
        }
        self.solve_cold_checked();
        self.sol.start = Start::Cold;
        self.prox_iterate();
        self.last_time = t0.elapsed().as_secs_f64();
        &self.sol
    }

    /// [`QpSolver::solve_cold`], and as a last resort for the Cholesky
    /// backends the whole solve once more on the Gram-Schmidt fallback (see
    /// `on_fallback`). Only an answer is taken from the fallback: an
    /// infeasibility verdict that contradicts the first run's failure to
    /// decide stays a numerical failure.
    fn solve_cold_checked(&mut self) {
        self.solve_cold();
        if self.sol.status == Status::NumericalFailure {
            self.on_fallback(|s| s.solve_cold());
            if self.sol.status == Status::Infeasible {
                self.sol.status = Status::NumericalFailure;
            }
        }
    }

    /// The cold solve on the current backend: phase 1 if needed, the loop.
    fn solve_cold(&mut self) {
        self.sol.phase1_iterations = 0;
        self.start_uncertified = false;
        self.sol.certificate.clear();
        if self.zero_rows_infeasible() {
            self.set_infeasible(0);
        } else {
            // v0 = -p: s0 = c. Taken only if it is feasible exactly: a
            // tolerance here would be measured on normalised rows, and a row
            // of large norm would then be violated by much more in `A x`.
            let tol = self.settings.feas_tol;
            let feasible =
                (0..self.c.len()).all(|i| self.c[i] >= self.lb[i] && self.c[i] <= self.ub[i]);
            self.v0.iter_mut().zip(&self.p).for_each(|(v, p)| *v = -p);
            if feasible {
                self.s0.copy_from_slice(&self.c);
                self.warm.clear();
                self.run_main();
            } else {
                match self.phase1(tol) {
                    None => self.run_main(),
                    Some((iterations, true)) => self.set_infeasible(iterations),
                    Some((iterations, false)) => {
                        self.set_infeasible(iterations);
                        self.sol.status = Status::NumericalFailure;
                    }
                }
            }
        }
    }

    /// Phase 1: the dual method on the main backend (fast, and it ends at
    /// the optimum); when it gives no verdict, or to confirm an infeasible
    /// verdict, the elastic phase 1 in x-space. On success `v0`, `s0` and
    /// the warm set are ready for the main loop; else the iterations spent.
    /// `Some((iterations, proven))`: no start; `proven` when the rows are
    /// infeasible, else phase 1 broke down (a numerical failure).
    fn phase1(&mut self, tol: f64) -> Option<(usize, bool)> {
        let ldp = Ldp {
            c: &self.c,
            lb: &self.lb,
            ub: &self.ub,
        };
        let guard = 10 * (self.c.len() + self.n) + 100;
        let (status, it) = self
            .backend
            .dual(&mut self.dual, &ldp, &self.hint, tol, guard);
        // The dual's verdict stands when its ray is a Farkas certificate in
        // x-space (see `infeasibility_certified`); only a verdict that is
        // not goes to the elastic problem.
        if status == DualStatus::Infeasible
            && !self.has_wide_entry()
            && self.infeasibility_certified()
        {
            return Some((it, true));
        }
        if status == DualStatus::Optimal {
            // v0 = -p + M_W' lam over the dual's working set.
            self.v0.iter_mut().zip(&self.p).for_each(|(v, p)| *v = -p);
            for (&(r, _), &l) in self.dual.warm.iter().zip(&self.dual.lam) {
                axpy(l, self.mrows.row(r), &mut self.v0);
            }
            for i in 0..self.s0.len() {
                self.s0[i] = self.dual.s[i].clamp(self.lb[i], self.ub[i]);
            }
            self.warm.clear();
            self.warm.extend_from_slice(&self.dual.warm);
            self.sol.phase1_iterations = it;
            // The dual works to its tolerance in the LDP's units; the
            // answer is certified in x-space. A start that fails there
            // (an iteration-limited answer would inherit its violation)
            // is replaced by the elastic one, measured in x-space, if
            // that finds a start; else it is kept.
            self.v.copy_from_slice(&self.v0);
            back_subst_t(&self.l, &mut self.v);
            if self.worst_row(&self.v).1 > self.cert_tol() {
                if let Some((it2, _)) = self.phase1_start(tol) {
                    self.sol.phase1_iterations += it2;
                } else {
                    self.sol.phase1_iterations += it;
                }
                // Neither start was certified: refine the one kept.
                self.polish_start();
            }
            return None;
        }
        // Failed, or infeasible: the elastic problem decides (a feasible
        // point it finds overrules the dual's verdict).
        match self.phase1_start(tol) {
            None => {
                self.sol.phase1_iterations += it;
                self.polish_start();
                None
            }
            Some((it2, proven)) => Some((it + it2, proven)),
        }
    }

    /// Whether the dual phase 1's ray (`DualWorkspace::ray`) proves, in
    /// x-space, that no point satisfies the rows. With `w` its weights on
    /// the rows of `C = [A; I]` normalised (`xrows`), every feasible `x`
    /// has `w'C x >= L = sum_i w_i b_i` (`b_i` the lower bound where
    /// `w_i > 0`, the upper where `w_i < 0`), while `w'C x = r'x` with
    /// `r = C'w`, which is zero up to rounding. The certificate holds when
    /// `L`, less every row's share of the certificate tolerance
    /// (`10 feas_tol (1 + |b_i|)` times `|w_i|`), still exceeds the largest
    /// `r'x` can be: `sum_j (|r_j| + rounding_j) X_j`, with `X_j` the
    /// larger magnitude of `x_j`'s bounds, or `1e10 (1 + max |b|)` for a
    /// variable without both. `O(k n)` for a ray of `k` rows.
    fn infeasibility_certified(&mut self) -> bool {
        let tol = self.cert_tol();
        let n = self.n;
        let (r, rabs) = (&mut self.cert_v, &mut self.v);
        r.iter_mut().for_each(|x| *x = 0.0);
        rabs.iter_mut().for_each(|x| *x = 0.0);
        let (mut lsum, mut slack, mut bmax) = (0.0f64, 0.0f64, 0.0f64);
        for &(i, y) in &self.dual.ray {
            let w = y * self.x_to_v[i];
            if w == 0.0 {
                continue;
            }
            let out = self.ldp_to_out[i];
            let xinv = self.inv_norm[i] / self.x_to_v[i];
            let b = if w > 0.0 {
                scale_bound(self.lb_out[out], xinv)
            } else {
                scale_bound(self.ub_out[out], xinv)
            };
            if !b.is_finite() || !w.is_finite() {
                return false;
            }
            lsum += w * b;
            slack += w.abs() * tol * (1.0 + b.abs());
            bmax = bmax.max(b.abs());
            let row = self.xrows.row(i);
            for j in 0..n {
                r[j] += w * row[j];
                rabs[j] += (w * row[j]).abs();
            }
        }
        let wide = 1e10 * (1.0 + bmax);
        let terms = self.dual.ray.len() as f64;
        let mut sup = 0.0;
        for j in 0..n {
            let reach = if self.has_bounds {
                let (lo, hi) = (self.lb_out[self.m_a + j], self.ub_out[self.m_a + j]);
                if lo.is_finite() && hi.is_finite() {
                    lo.abs().max(hi.abs())
                } else {
                    wide
                }
            } else {
                wide
            };
            sup += (r[j].abs() + 4.0 * terms * f64::EPSILON * rabs[j]) * reach;
        }
        let net = lsum - slack;
        let proven = net > 0.0 && net.is_finite() && net > sup;
        if proven {
            // y'M v = sum_i y_i inv_norm_i (C_i x): the weights on C's rows.
            self.sol.certificate.clear();
            for &(i, y) in &self.dual.ray {
                if y != 0.0 {
                    self.sol
                        .certificate
                        .push((self.ldp_to_out[i], y * self.inv_norm[i]));
                }
            }
        }
        proven
    }

    /// A start from phase 1 that misses the certificate (rows independent
    /// only at 1e-7 relative: phase 1 works to its own tolerance, and the
    /// dual's or the elastic point then misses such rows by about 1e-7 in
    /// x-space, above the certificate's 1e-8) gets one step of iterative
    /// refinement onto the rows within 1e-6 of a bound, or past one, at it:
    /// `v0 += M_W' t`, `(M_W M_W') t = b_W - M_W v0` over those rows that
    /// the backend takes as independent. Kept (with `W` as the warm set of
    /// the main loop) only if the refined start passes; otherwise the start
    /// is left as it was. Without it an iteration-limited cold solve
    /// inherits the start's violation and ends a numerical failure. An
    /// optimum does not need it (its own refinement recovers the digits).
    /// `O(m n + k^3)`, no allocation.
    fn polish_start(&mut self) {
        self.v.copy_from_slice(&self.v0);
        back_subst_t(&self.l, &mut self.v);
        if !(self.worst_row(&self.v).1 > self.cert_tol()) {
            return;
        }
        self.start_uncertified = true;
        self.backend.clear();
        let cap = self.refine_r.len();
        let mut rows = std::mem::take(&mut self.polish);
        rows.clear();
        for i in 0..self.c.len() {
            if rows.len() >= cap {
                break;
            }
            let t = dot(self.mrows.row(i), &self.v0);
            let (lo, hi) = (self.lb[i], self.ub[i]);
            let near = |b: f64| (t - b).abs() <= 1e-6 * (1.0 + b.abs());
            let side = if lo == hi && (near(lo) || t < lo || t > hi) {
                Side::Equal
            } else if lo.is_finite() && (t < lo || near(lo)) {
                Side::Lower
            } else if hi.is_finite() && (t > hi || near(hi)) {
                Side::Upper
            } else {
                continue;
            };
            if self.backend.add(i) {
                let b = if side == Side::Upper { hi } else { lo };
                self.refine_r[rows.len()] = b - t;
                rows.push((i, side));
            }
        }
        let k = rows.len();
        if k > 0 {
            self.backend
                .solve_working(&self.refine_r[..k], &mut self.refine_t[..k]);
            // Keep the unrefined start in cert_v until the refined one passes.
            self.cert_v.copy_from_slice(&self.v0);
            for (p, &(r, _)) in rows.iter().enumerate() {
                axpy(self.refine_t[p], self.mrows.row(r), &mut self.v0);
            }
            self.v.copy_from_slice(&self.v0);
            back_subst_t(&self.l, &mut self.v);
            if self.worst_row(&self.v).1 <= self.cert_tol() {
                self.start_uncertified = false;
                for i in 0..self.s0.len() {
                    self.s0[i] = dot(self.mrows.row(i), &self.v0).clamp(self.lb[i], self.ub[i]);
                }
                self.warm.clear();
                self.warm.extend_from_slice(&rows);
            } else {
                self.v0.copy_from_slice(&self.cert_v);
            }
        }
        // Not refined: the start and warm set of phase 1 stand.
        self.polish = rows;
    }

    /// Phase 1 in x-space, where the rows are those of `C = [A; I]` and not of
    /// `C L^-T`: feasibility does not depend on `H`, and an ill-conditioned
    /// `H` would otherwise make the elastic penalty (and its rounding) huge.
    /// The elastic LDP pulls towards `x_c`, the unconstrained minimiser (or
    /// the origin when that is far out). On success `v0`, `s0` and an empty
    /// warm set are ready for the main phase; else the phase-1 iterations.
    fn phase1_start(&mut self, tol: f64) -> Option<(usize, bool)> {
        let d = &mut self.p1;
        // x_u = L^-T (-p)
        d.xc.iter_mut().zip(&self.p).for_each(|(x, p)| *x = -p);
        back_subst_t(&self.l, &mut d.xc);
        let mut bmax = 0.0f64;
        for (i, &r) in self.ldp_to_out.iter().enumerate() {
            let xinv = self.inv_norm[i] / self.x_to_v[i];
            d.lb[i] = scale_bound(self.lb_out[r], xinv);
            d.ub[i] = scale_bound(self.ub_out[r], xinv);
            for b in [d.lb[i], d.ub[i]] {
                if b.is_finite() {
                    bmax = bmax.max(b.abs());
                }
            }
        }
        if !(max_abs(&d.xc) <= 1e3 * (1.0 + bmax)) {
            d.xc.iter_mut().for_each(|x| *x = 0.0);
        }
        d.p.iter_mut().zip(&d.xc).for_each(|(p, x)| *p = -x);
        self.xrows.mul_vec(&d.xc, &mut d.c);
        let xrows = &self.xrows;
        let elastic = self
            .phase1
            .get_or_insert_with(|| Box::new(Phase1::new(xrows)));
        match elastic.find(&d.p, &d.c, &d.lb, &d.ub, tol) {
            // Through a wide entry (WIDE_ROW_RATIO) a row can be
            // satisfiable only far out (QPs feasible only at x = 1e10 and
            // beyond exist), beyond the multipliers the elastic penalty
            // reaches before its rounding dominates: failing to find a
            // point there is no proof. No verdict.
            Phase1Result::Infeasible { iterations } => Some((iterations, !self.has_wide_entry())),
            Phase1Result::Undecided { iterations } => Some((iterations, false)),
            Phase1Result::Feasible { iterations } => {
                // x0 = x_c + xrows' mu; v0 = L' x0; s0 from x0 directly.
                let x0 = &mut self.v;
                x0.copy_from_slice(&d.xc);
                for (i, &w) in elastic.mu.iter().enumerate() {
                    if w != 0.0 {
                        axpy(w, self.xrows.row(i), x0);
                    }
                }
                // Within phase 1's rounding of the bounds.
                let x0 = std::mem::take(&mut self.v);
                self.start_from_x(&x0);
                self.v = x0;
                self.warm.clear();
                self.sol.phase1_iterations = iterations;
                None
            }
        }
    }

    /// The loop's start from a point `x` in x-space: `v0 = L' x`, and
    /// `s0 = M v0` from `x` directly (`O(n m)`), held within the bounds (a
    /// start within the tolerance of a bound is put on it; a NaN stays, for
    /// the loop to refuse).
    fn start_from_x(&mut self, x: &[f64]) {
        let mut s0 = std::mem::take(&mut self.s0);
        for (i, s) in s0.iter_mut().enumerate() {
            *s = if i < self.n_general {
                dot(self.xrows.row(i), x)
            } else {
                x[self.ldp_to_out[i] - self.m_a]
            } * self.x_to_v[i];
        }
        self.s0 = s0;
        self.start_from_measured(x);
    }

    /// [`QpSolver::start_from_x`] with `s0` already holding `M v0`.
    fn start_from_measured(&mut self, x: &[f64]) {
        self.start_uncertified = false;
        lt_times(&self.l, x, &mut self.v0);
        for i in 0..self.s0.len() {
            self.s0[i] = self.s0[i].clamp(self.lb[i], self.ub[i]);
        }
    }

    /// Whether a row of `A` has a wide entry (see [`WIDE_ROW_RATIO`]) on a
    /// variable with an infinite bound (`O(n)`: the entries are found at
    /// setup, the bounds may have changed since).
    fn has_wide_entry(&self) -> bool {
        self.wide_cols.iter().enumerate().any(|(j, &w)| {
            w && (!self.has_bounds
                || !self.lb_out[self.m_a + j].is_finite()
                || !self.ub_out[self.m_a + j].is_finite())
        })
    }

    /// Solve from the point `x0` and the working set `warm` (rows in the
    /// output numbering, as [`Solution::active`] gives them; `x0` need not
    /// lie on them).
    ///
    /// `x0` is a hint. When it satisfies every row (within the certificate's
    /// tolerance) the primal loop starts from it ([`Start::Warm`]). When it
    /// does not, which is the normal case in MPC where the state bounds move
    /// with the measured state, the solve starts from the working set alone:
    /// the dual phase 1 from the minimiser on those rows, as a dual
    /// active-set solver warm-starts ([`Start::Repaired`]). Either way the
    /// answer is that of [`QpSolver::solve`]. Errors only for a `x0` of the
    /// wrong length or with a non-finite entry, and for a warm row that does
    /// not exist; warm rows held at a bound that is now infinite are
    /// dropped.
    ///
    /// ```
    /// use qp_core::{BackendKind, QpProblem, QpSolver, RowMatrix, Start, Status};
    ///
    /// // min 1/2 ||x||^2 - x1 - x2  s.t.  x1 + x2 <= 1, x1 >= lo (moving)
    /// let h = RowMatrix::from_row_major(2, 2, vec![1.0, 0.0, 0.0, 1.0]).unwrap();
    /// let a = RowMatrix::from_row_major(2, 2, vec![1.0, 1.0, 1.0, 0.0]).unwrap();
    /// let qp = QpProblem::new(h, vec![-1.0, -1.0])?
    ///     .with_constraints(a, vec![f64::NEG_INFINITY, 0.0], vec![1.0, f64::INFINITY])?;
    /// let mut solver = QpSolver::new(&qp, BackendKind::Cholesky)?;
    /// let sol = solver.solve().clone();
    /// assert!((sol.x[0] - 0.5).abs() < 1e-12);
    /// // The next tick: x1 >= 0.8 makes last tick's answer infeasible.
    /// solver.set_bounds(&[f64::NEG_INFINITY, 0.8], &[1.0, f64::INFINITY])?;
    /// let warm: Vec<_> = sol.active.iter().map(|a| (a.row, a.side)).collect();
    /// let next = solver.solve_warm(&sol.x, &warm)?;
    /// assert_eq!(next.status, Status::Optimal);
    /// assert_eq!(next.start, Start::Repaired);
    /// assert!((next.x[0] - 0.8).abs() < 1e-12 && (next.x[1] - 0.2).abs() < 1e-12);
    /// # Ok::<(), qp_core::QpError>(())
    /// ```
    pub fn solve_warm(&mut self, x0: &[f64], warm: &[(usize, Side)]) -> Result<&Solution, QpError> {
        let t0 = Instant::now();
        check_len("x0", x0, self.n)?;
        check_finite("x0", x0)?;
        self.sol.phase1_iterations = 0;
        self.sol.certificate.clear();
        self.warm.clear();
        for &(row, side) in warm {
            if !self.push_warm(row, side) {
                return Err(QpError::BadWarmStart { row });
            }
        }
        // The start check, in x-space on the scale of the certificate (so
        // that the solver's own answers are always accepted back), zero
        // rows included.
        let mut s0 = std::mem::take(&mut self.s0);
        let usable = !(self.worst_row_with(x0, Some(&mut s0)).1 > self.cert_tol());
        self.s0 = s0;
        let mut repaired = !usable;
        if self.reg > 0.0 {
            // The first proximal subproblem is centred at the hint.
            self.anchor.copy_from_slice(x0);
            self.refresh_prox_cost();
        }
        // The loop's own start test, in the LDP's units, may refuse what
        // x-space accepted: then start from the working set too.
        if usable && !self.run_from_point(x0, true) {
            repaired = true;
        }
        if repaired {
            self.hint.clear();
            self.hint.extend_from_slice(&self.warm);
            self.solve_cold_checked();
            self.hint.clear();
        }
        self.sol.start = if repaired {
            Start::Repaired
        } else {
            Start::Warm
        };
        self.prox_iterate();
        self.last_time = t0.elapsed().as_secs_f64();
        Ok(&self.sol)
    }

    /// Append the warm row `row` (output numbering) at `side` to `warm` in
    /// the LDP's numbering, at the side `warm_side` gives; false if the row
    /// does not exist. Zero rows are not in the LDP (their bounds are
    /// checked directly), and a side whose bound the new data made infinite
    /// cannot be held: both are left out.
    fn push_warm(&mut self, row: usize, side: Side) -> bool {
        if row >= self.m_out {
            return false;
        }
        let ldp = self.out_to_ldp[row];
        if ldp != NONE {
            if let Some(side) = warm_side(side, self.lb_out[row], self.ub_out[row]) {
                self.warm.push((ldp, side));
            }
        }
        true
    }

    /// The primal loop from the feasible point `x0` and the warm set in
    /// `warm`: `v0 = L' x0`, `s0 = M v0` from `x0` directly (within the
    /// tolerance of a bound: held at it). A numerical failure on a Cholesky
    /// backend is tried once more on the Gram-Schmidt fallback, from the
    /// same start (and the warm set of the last attempt). False when the
    /// loop refused the start (nothing solved).
    /// `measured`: `s0` already holds `M v0` (from the start check).
    fn run_from_point(&mut self, x0: &[f64], measured: bool) -> bool {
        if measured {
            self.start_from_measured(x0);
        } else {
            self.start_from_x(x0);
        }
        if self.run_main_checked().is_err() {
            return false;
        }
        if self.sol.status == Status::NumericalFailure {
            self.on_fallback(|s| s.run_main());
        }
        true
    }

    /// [`QpSolver::refresh_cost`] for a new proximal centre; its `g` was
    /// accepted, so only a centre beyond double precision can overflow:
    /// then the solve that follows reports a numerical failure.
    fn refresh_prox_cost(&mut self) {
        if self.refresh_cost().is_err() {
            self.p.iter_mut().for_each(|x| *x = f64::NAN);
        }
    }

    /// The proximal-point outer iterations for a semidefinite or
    /// ill-conditioned `H` (`reg > 0`; nothing otherwise). The solve just
    /// made is the first subproblem, `min 1/2 x'(H + reg I)x + (g - reg
    /// x_0)'x` over the rows; each next one is centred at the last answer
    /// and warm-started from its point and working set (feasible, so the
    /// primal loop starts at once; usually one iteration). At a subproblem's
    /// optimum `H x + g - C'lam = reg (x_k - x)`: the KKT residual of the
    /// QP itself is `reg ||x - x_k||`. Stops when that residual, and the
    /// duality gap it leaves (`|x'(H x + g - C'lam)|`), are below
    /// `feas_tol / 10` (or the rounding of `H x + g`); reports
    /// [`Status::Unbounded`] when the steps settle on a direction along
    /// which the objective decreases without bound
    /// ([`QpSolver::unbounded_direction`]). The iteration limit counts the
    /// subproblems' iterations together.
    fn prox_iterate(&mut self) {
        if self.reg == 0.0 {
            return;
        }
        let budget = self.settings.max_iter;
        let mut used = self.sol.iterations;
        let phase1 = self.sol.phase1_iterations;
        let tol = 0.1 * self.settings.feas_tol;
        let gtop = max_abs(&self.g);
        let mut prev_step = f64::INFINITY;
        let mut checkpoint = f64::INFINITY;
        let mut converged = false;
        for outer in 0..MAX_PROX {
            if self.sol.status != Status::Optimal {
                converged = true;
                break;
            }
            let x = &self.sol.x;
            for i in 0..self.n {
                self.prox_d[i] = x[i] - self.anchor[i];
            }
            let step = max_abs(&self.prox_d);
            let x1 = x.iter().map(|v| v.abs()).sum::<f64>();
            let floor = 1e3 * f64::EPSILON * (gtop + self.reg * max_abs(x));
            let residual = self.reg * step;
            if residual <= tol + floor && residual * x1 <= tol + floor * (1.0 + x1) {
                converged = true;
                self.refine_from_x();
                break;
            }
            if outer >= 2 && step >= 0.5 * prev_step && self.unbounded_direction() {
                self.sol.status = Status::Unbounded;
                self.sol.x.clear();
                self.sol.objective = f64::NEG_INFINITY;
                self.sol.active.clear();
                self.sol.iterations = used;
                self.sol.phase1_iterations = phase1;
                return;
            }
            prev_step = step;
            // Stagnation: the residual shrinks by a factor reg / (reg +
            // lambda) per iteration along a direction of curvature lambda;
            // when `H` spans more than double precision (a diagonal of 1e20
            // beside 1e2) that factor is 1 to the digits carried, and
            // waiting for it only costs time.
            if outer % STALL_WINDOW == 0 {
                if outer > 0 && residual > STALL_RATIO * checkpoint {
                    break;
                }
                checkpoint = residual;
            }
            if budget.is_some_and(|k| used >= k) {
                break;
            }
            // The next subproblem, centred at x, from x and its working set.
            self.anchor.copy_from_slice(&self.sol.x);
            self.refresh_prox_cost();
            self.warm.clear();
            for k in 0..self.sol.active.len() {
                let a = self.sol.active[k];
                self.push_warm(a.row, a.side);
            }
            self.settings.max_iter = budget.map(|k| k - used);
            let x0 = std::mem::take(&mut self.anchor);
            if !self.run_from_point(&x0, false) {
                self.sol.status = Status::NumericalFailure;
            }
            self.anchor = x0;
            self.settings.max_iter = budget;
            used += self.sol.iterations;
            self.sol.iterations = used;
        }
        self.sol.iterations = used;
        self.sol.phase1_iterations = phase1;
        if !converged && self.sol.status == Status::Optimal {
            // Feasible, not yet optimal to the tolerance.
            self.sol.status = Status::IterationLimit;
        }
    }

    /// One more refinement step of an optimum on its working set, its
    /// residual taken from `x` itself (`v = L'x`): `x = L^-T v` loses digits
    /// to the conditioning of `H + reg I`, and a working row then misses its
    /// bound by more than the rounding of `a x` (the duality gap counts that
    /// miss times the multiplier). Kept only if the refined answer passes
    /// the certificate. `O(n^2 + k n)`, no allocation.
    fn refine_from_x(&mut self) {
        let k = self.ws.active().len();
        // The factor must be the one of the answer's working set (after an
        // answer of the Gram-Schmidt fallback the primary backend holds the
        // working set of its own attempt).
        let same = self.backend.working_rows().len() == k
            && self
                .backend
                .working_rows()
                .iter()
                .zip(self.ws.active())
                .all(|(&r, a)| r == a.row);
        if k == 0 || !same || self.sol.status != Status::Optimal {
            return;
        }
        self.prox_d.copy_from_slice(&self.sol.x);
        lt_times(&self.l, &self.sol.x, &mut self.v);
        self.refine(k);
        let out = Outcome {
            status: self.sol.status,
            iterations: self.sol.iterations,
        };
        self.finish(out);
        let kkt = self.settings.mode == Mode::Exact;
        if !self.certify(kkt) {
            // Back to the answer as it was (the multipliers less the step).
            for p in 0..k {
                self.refine_d[p] -= self.refine_t[p];
            }
            lt_times(&self.l, &self.prox_d, &mut self.v);
            self.finish(out);
            self.sol.x.copy_from_slice(&self.prox_d);
            self.sol.objective = objective(&self.h, &self.g, &self.sol.x);
        }
    }

    /// Whether the last proximal step `d` (in `prox_d`) shows the QP to be
    /// unbounded below: `H d = 0` up to the rounding of the product, `g'd <
    /// 0` and every row allows `d` (`a d <= 0` where `a x` has a finite upper
    /// bound, `>= 0` where it has a finite lower one), those up to `1e-7`
    /// relative. Then `f(x + t d)` falls linearly in `t` along a feasible
    /// ray. `O(n^2 + n m)`.
    fn unbounded_direction(&self) -> bool {
        const REL: f64 = 1e-7;
        let d = &self.prox_d;
        let dn = max_abs(d);
        if !(dn > 0.0) || !dn.is_finite() {
            return false;
        }
        // `H d` must be zero up to the rounding of the product itself: an
        // `H` with eigenvalues of 1e-11 beside 1 is positive definite, and
        // the proximal steps along such an eigenvector only shrink slowly.
        let htop = max_abs(self.h.as_slice());
        let rounding = 1e2 * self.n as f64 * f64::EPSILON;
        for i in 0..self.n {
            if dot(self.h.row(i), d).abs() > rounding * htop * dn {
                return false;
            }
        }
        let (gd, gabs) = dot_and_abs(&self.g, d);
        if !(gd < -REL * gabs) {
            return false;
        }
        let gap = |t: f64, sabs: f64, lo: f64, hi: f64| {
            (hi.is_finite() && t > REL * sabs) || (lo.is_finite() && t < -REL * sabs)
        };
        for (i, &r) in self.ldp_to_out.iter().enumerate() {
            let (t, sabs) = dot_and_abs(self.xrows.row(i), d);
            if gap(t, sabs.max(1e-14 * dn), self.lb_out[r], self.ub_out[r]) {
                return false;
            }
        }
        true
    }

    /// Run `f` with the Gram-Schmidt fallback as the backend, if the backend
    /// is a Cholesky one (which factors the Gram matrix `M_W M_W'` and so
    /// squares the conditioning of near-dependent working rows; QR of
    /// `M_W'` does not). Built (allocating) the first time it is needed.
    fn on_fallback(&mut self, f: impl FnOnce(&mut Self)) {
        if matches!(self.backend, Backend::GramSchmidt(_)) {
            return;
        }
        let gs = match self.fallback.take() {
            Some(b) => b,
            None => Backend::new(BackendKind::GramSchmidt, &self.mrows),
        };
        let primary = std::mem::replace(&mut self.backend, gs);
        f(self);
        self.fallback = Some(std::mem::replace(&mut self.backend, primary));
    }

    ///
    /// A start that phase 1 could not certify (rows independent only near
    /// double precision: `polish_start` left it missing a row) is not
    /// feasible, and neither are the loop's iterates until the rows it
    /// misses join the working set: an iteration limit could then only end
    /// in a numerical failure. So when such a start's limited run ends
    /// without a certified answer, the loop runs once more from the same
    /// start without the limit; the limited run's iterations count as
    /// phase-1 iterations (spent finding a feasible point). A start that
    /// phase 1 certified, the usual case, keeps the limit exactly.
    fn run_main(&mut self) {
        let retry = self.start_uncertified && self.settings.max_iter.is_some();
        if retry {
            self.start_warm.clear();
            self.start_warm.extend_from_slice(&self.warm);
        }
        self.run_main_once();
        if retry && self.sol.status == Status::NumericalFailure {
            let limited = self.settings.max_iter.take();
            let spent = self.sol.iterations;
            self.warm.clear();
            self.warm.extend_from_slice(&self.start_warm);
            self.run_main_once();
            self.settings.max_iter = limited;
            if self.sol.status == Status::NumericalFailure {
                // No answer either way: the failure stands, its iterations
                // those of the limited run, the retry's spent in phase 1.
                self.sol.phase1_iterations += self.sol.iterations;
                self.sol.iterations = spent;
            } else {
                self.sol.phase1_iterations += spent;
            }
        }
    }

    fn run_main_once(&mut self) {
        // The start came from v0 = -p or phase 1, clamped into the bounds:
        // the loop refuses it only if it holds a NaN, which magnitudes beyond
        // double precision produce.
        if self.run_main_checked().is_err() {
            self.sol.status = Status::NumericalFailure;
            self.sol.x.clear();
            self.sol.objective = f64::NAN;
            self.sol.iterations = 0;
            self.sol.active.clear();
        }
    }

    fn run_main_checked(&mut self) -> Result<(), StartError> {
        let mut settings = self.settings;
        let mut used = 0usize;
        for attempt in 0..=MAX_RESTARTS {
            let ldp = Ldp {
                c: &self.c,
                lb: &self.lb,
                ub: &self.ub,
            };
            let run = self
                .backend
                .run(&mut self.ws, &ldp, &self.s0, &self.warm, &settings);
            // The first run's refusal is the caller's (a bad start or warm
            // set); a restart's is ours, and ends in a numerical failure.
            let mut out = match run {
                Ok(out) => out,
                Err(e) if attempt == 0 => return Err(e),
                Err(_) => break,
            };
            used += out.iterations;
            out.iterations = used;
            if self.form_answer(out) {
                return Ok(());
            }
            // An optimum that violates a row: near-dependent working rows
            // (rank-deficient equalities, say) let the loop step along a
            // row it had set aside as dependent. Restart from the same
            // start with that row first in the warm set (the row it is
            // nearly dependent on is then the one set aside), within what
            // is left of the iteration limit.
            if attempt == MAX_RESTARTS || out.status != Status::Optimal {
                break;
            }
            let (row, rel, _) = self.worst_row(&self.sol.x);
            let i = if row < self.m_out {
                self.out_to_ldp[row]
            } else {
                NONE
            };
            if !(rel > self.cert_tol()) || i == NONE {
                break;
            }
            settings.max_iter = match self.settings.max_iter {
                Some(k) if k <= used => break,
                Some(k) => Some(k - used),
                None => None,
            };
            // The side it violates, in LDP units.
            let t = dot(self.xrows.row(i), &self.sol.x) * self.x_to_v[i];
            let side = if self.lb[i] == self.ub[i] {
                Side::Equal
            } else if t < self.lb[i] {
                Side::Lower
            } else if t > self.ub[i] {
                Side::Upper
            } else {
                break;
            };
            self.warm.clear();
            self.warm.push((i, side));
            for a in self.ws.active() {
                if a.row != i {
                    self.warm.push((a.row, a.side));
                }
            }
        }
        self.sol.status = Status::NumericalFailure;
        self.sol.x.clear();
        self.sol.objective = f64::NAN;
        self.sol.active.clear();
        Ok(())
    }

    /// The answer from the loop's state: `v`, `x`, the solution, and its
    /// certificate (an optimum that fails gets one more refinement step from
    /// its own `x`). Whether it passed.
    fn form_answer(&mut self, out: Outcome) -> bool {
        // v = theta0 v0 - (1 - theta0) p + M' mu ; x = L^-T v.
        let pt = self.ws.point();
        let th = pt.theta0;
        for i in 0..self.n {
            self.v[i] = th * self.v0[i] - (1.0 - th) * self.p[i];
        }
        for (i, &w) in pt.mu.iter().enumerate() {
            if w != 0.0 {
                axpy(w, self.mrows.row(i), &mut self.v);
            }
        }
        let k = self.ws.active().len();
        let optimal = out.status == Status::Optimal;
        self.refine_d[..k].iter_mut().for_each(|d| *d = 0.0);
        if optimal && k > 0 {
            self.refine(k);
        }
        self.finish(out);
        // The certificate: the answer is checked in x-space, where the user
        // reads it.
        let kkt = optimal && self.settings.mode == Mode::Exact;
        let mut ok = self.certify(kkt);
        if !ok && optimal && k > 0 {
            lt_times(&self.l, &self.sol.x, &mut self.v);
            self.refine(k);
            self.finish(out);
            ok = self.certify(kkt);
        }
        ok
    }

    /// `x = L^-T v` and the solution from the loop's outcome (multipliers
    /// corrected by the refinement when optimal). Overwrites `v` with `x`.
    fn finish(&mut self, out: Outcome) {
        back_subst_t(&self.l, &mut self.v);
        self.sol.x.clear();
        self.sol.x.extend_from_slice(&self.v);
        self.sol.status = out.status;
        self.sol.iterations = out.iterations;
        self.sol.objective = objective(&self.h, &self.g, &self.sol.x);
        self.sol.active.clear();
        for (p, a) in self.ws.active().iter().enumerate() {
            let lam = if out.status == Status::Optimal {
                a.multiplier + self.refine_d[p]
            } else {
                a.multiplier
            };
            let row = self.ldp_to_out[a.row];
            // Scaling can make distinct tiny bounds equal: report the side.
            let side = match a.side {
                Side::Equal if self.lb_out[row] != self.ub_out[row] => {
                    if lam >= 0.0 {
                        Side::Lower
                    } else {
                        Side::Upper
                    }
                }
                side => side,
            };
            self.sol.active.push(ActiveConstraint {
                row,
                side,
                multiplier: lam * self.inv_norm[a.row],
            });
        }
    }

    /// One step of iterative refinement on the final working set: the point
    /// `v = -p + M_W' lam` loses digits when `|p|` is much larger than `|v|`;
    /// project it back onto the working rows, `v += M_W' d` with
    /// `(M_W M_W') d = b_W - M_W v`, and correct the multipliers by `d`
    /// (accumulated in `refine_d`).
    fn refine(&mut self, k: usize) {
        for (p, a) in self.ws.active().iter().enumerate() {
            let b = match a.side {
                Side::Lower | Side::Equal => self.lb[a.row],
                Side::Upper => self.ub[a.row],
            };
            self.refine_r[p] = b - dot(self.mrows.row(a.row), &self.v);
        }
        self.backend
            .solve_working(&self.refine_r[..k], &mut self.refine_t[..k]);
        for (p, a) in self.ws.active().iter().enumerate() {
            axpy(self.refine_t[p], self.mrows.row(a.row), &mut self.v);
            self.refine_d[p] += self.refine_t[p];
        }
    }

    /// Tolerance of the certificate and of the start check of
    /// [`QpSolver::solve_warm`]: `10 feas_tol`, relative to the scale of
    /// [`QpSolver::worst_row`].
    fn cert_tol(&self) -> f64 {
        10.0 * self.settings.feas_tol
    }

    /// The most violated row at `x`, in x-space: `(output row, violation
    /// relative to its scale, violation in the units of the row)`, the
    /// relative one `0` when `x` is feasible. A row `a` with bound `b` is
    /// violated by `viol` relative to `||a||_{H^-1} + |b| + sum_j |a_j x_j|`
    /// (the rounding scale of `a x` and of the LDP row `L^-1 a`); NaN counts
    /// as infinitely violated. `O(n m)`, no allocation.
    fn worst_row(&self, x: &[f64]) -> (usize, f64, f64) {
        self.worst_row_with(x, None)
    }

    /// [`QpSolver::worst_row`], also writing each LDP row's `M_i v` for
    /// `v = L'x` into `s` (the start values: one pass over the rows serves
    /// the start check and the start).
    fn worst_row_with(&self, x: &[f64], mut s: Option<&mut [f64]>) -> (usize, f64, f64) {
        let mut worst = (NONE, 0.0f64, 0.0f64);
        // Only a violation (or a NaN) can be the worst: the scale and the
        // division are paid for those rows alone.
        let mut judge = |r: usize, t: f64, sabs: f64, hn: f64, lo: f64, hi: f64, unit: f64| {
            for (viol, b) in [(lo - t, lo), (t - hi, hi)] {
                if viol <= 0.0 || !b.is_finite() {
                    continue;
                }
                let scale = (hn + b.abs() + sabs).max(f64::MIN_POSITIVE);
                let rel = if viol.is_nan() || t.is_nan() {
                    f64::INFINITY
                } else {
                    viol / scale
                };
                if rel > worst.1 {
                    worst = (r, rel, viol * unit);
                }
            }
        };
        for (i, &r) in self.ldp_to_out.iter().enumerate() {
            // The row normalised in x-space, a / ||a||: its bounds are
            // b / ||a|| and its H^-1 length is 1 / x_to_v. A bound's row is
            // the unit row of its variable.
            let (t, sabs) = if i < self.n_general {
                dot_and_abs(self.xrows.row(i), x)
            } else {
                let xj = x[r - self.m_a];
                (xj, xj.abs())
            };
            if let Some(s) = s.as_deref_mut() {
                s[i] = t * self.x_to_v[i];
            }
            judge(
                r,
                t,
                sabs,
                self.xhn[i],
                self.xlo[i],
                self.xhi[i],
                self.xunit[i],
            );
        }
        for (k, &r) in self.zero_rows.iter().enumerate() {
            let row = self.zero_data.row(k);
            let rs = self.zero_scale[k];
            // In units of the row scaled to largest entry 1.
            // A row that is exactly zero compares 0 with its bounds: judged,
            // like the loop's own start test, on the scale `1 + |b|` (a bound
            // of -2.8e-17 is 0 within any tolerance).
            let (lo, hi, unit, floor) = if rs > 0.0 {
                (self.lb_out[r] / rs, self.ub_out[r] / rs, rs, 0.0)
            } else {
                (self.lb_out[r], self.ub_out[r], 1.0, 1.0)
            };
            let (t, sabs) = dot_and_abs(row, x);
            judge(r, t, sabs, floor, lo, hi, unit);
        }
        worst
    }

    /// Whether the solution holds what its status promises, checked once at
    /// the end in x-space (`O(n m + n^2)`, no allocation): a finite `x`
    /// and objective, every row satisfied to [`QpSolver::cert_tol`], finite
    /// multipliers;
    /// with `kkt` (an
    /// exact-mode optimum) also the KKT conditions in the metric of the LDP:
    /// every working row at its bound, `||L'x + p - sum_i lam_i M_i||` within
    /// the tolerance of `||L'x|| + ||p|| + sum_i |lam_i|`, and no multiplier
    /// of the wrong sign with a weight beyond it.
    fn certify(&mut self, kkt: bool) -> bool {
        let tol = self.cert_tol();
        let x = &self.sol.x;
        if x.len() != self.n || !x.iter().all(|v| v.is_finite()) {
            return false;
        }
        // An objective that overflows (x of 1e268 beside g of 1e300 came
        // out NaN) is no answer either.
        if !self.sol.objective.is_finite() {
            return false;
        }
        // Multipliers in the QP's units (those of the LDP over the length of
        // a tiny row can overflow).
        if !self.sol.active.iter().all(|a| a.multiplier.is_finite()) {
            return false;
        }
        if self.worst_row(x).1 > tol {
            return false;
        }
        if !kkt {
            return true;
        }
        let x = &self.sol.x;
        let r = &mut self.cert_v;
        lt_times(&self.l, x, r);
        let mut scale = norm2(r) + norm2(&self.p);
        for (ri, pi) in r.iter_mut().zip(&self.p) {
            *ri += pi;
        }
        // The gradient `v + p`: a wrongly signed multiplier is judged
        // against it (as the loop's sign test does), not against the sum of
        // the multipliers, whose large terms may cancel.
        let grad = norm2(r);
        let base = scale;
        let mut wrong = 0.0f64;
        for (p, a) in self.ws.active().iter().enumerate() {
            // The multiplier as reported (in the QP's units), back in the
            // LDP's: one that underflowed there no longer balances `g`.
            let lam = self.sol.active[p].multiplier / self.inv_norm[a.row];
            scale += lam.abs();
            axpy(-lam, self.mrows.row(a.row), r);
            let side = self.sol.active[p].side;
            if !side.sign_ok(lam, 0.0) {
                wrong = wrong.max(lam.abs());
            }
            // At its bound, on the scale of the feasibility check.
            let r_out = self.ldp_to_out[a.row];
            let xinv = self.inv_norm[a.row] / self.x_to_v[a.row];
            let b = match side {
                Side::Lower | Side::Equal => scale_bound(self.lb_out[r_out], xinv),
                Side::Upper => scale_bound(self.ub_out[r_out], xinv),
            };
            let (t, sabs) = dot_and_abs(self.xrows.row(a.row), x);
            let scale_row = 1.0 / self.x_to_v[a.row] + b.abs() + sabs;
            if !((t - b).abs() <= tol * scale_row) {
                return false;
            }
        }
        let stat = norm2(r);
        let limit = tol * scale + f64::MIN_POSITIVE;
        // `scale - base` is the sum of the multipliers' terms.
        let sign_limit = tol * grad.max(1e-3 * (scale - base)) + f64::MIN_POSITIVE;
        stat <= limit && wrong <= sign_limit
    }

    fn set_infeasible(&mut self, iterations: usize) {
        self.sol.status = Status::Infeasible;
        self.sol.x.clear();
        self.sol.objective = f64::NAN;
        self.sol.iterations = 0;
        self.sol.phase1_iterations = iterations;
        self.sol.active.clear();
    }

    /// The last answer.
    pub fn solution(&self) -> &Solution {
        &self.sol
    }
}

/// `max_i l_ii^2 / min_i l_ii^2` for `H = L L'`: the ratio of the extreme
/// pivots, a lower bound on `cond(H)` (see [`MAX_CONDITION_ESTIMATE`]).
fn condition_estimate(l: &RowMatrix) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for i in 0..l.rows() {
        let d = l.row(i)[i];
        lo = lo.min(d);
        hi = hi.max(d);
    }
    if l.rows() == 0 {
        return 1.0;
    }
    let r = hi / lo;
    r * r
}

/// `(a x, sum_j |a_j x_j|)`: a row's value and the scale of its rounding.
fn dot_and_abs(a: &[f64], x: &[f64]) -> (f64, f64) {
    // Four lanes: the sums are latency-bound otherwise.
    let (mut t, mut sabs) = ([0.0f64; 4], [0.0f64; 4]);
    let (ac, xc) = (a.chunks_exact(4), x.chunks_exact(4));
    let (ar, xr) = (ac.remainder(), xc.remainder());
    for (ca, cx) in ac.zip(xc) {
        for k in 0..4 {
            let y = ca[k] * cx[k];
            t[k] += y;
            sabs[k] += y.abs();
        }
    }
    for (k, (aj, xj)) in ar.iter().zip(xr).enumerate() {
        let y = aj * xj;
        t[k] += y;
        sabs[k] += y.abs();
    }
    (
        (t[0] + t[1]) + (t[2] + t[3]),
        (sabs[0] + sabs[1]) + (sabs[2] + sabs[3]),
    )
}

/// `out = L' x`.
fn lt_times(l: &RowMatrix, x: &[f64], out: &mut [f64]) {
    let n = x.len();
    for i in 0..n {
        let mut acc = 0.0;
        for j in i..n {
            acc += l.row(j)[i] * x[j];
        }
        out[i] = acc;
    }
}

/// Euclidean norm, scaled so that it neither overflows nor underflows.
fn norm2(x: &[f64]) -> f64 {
    let s = max_abs(x);
    if s == 0.0 || !s.is_finite() {
        return s;
    }
    s * x.iter().map(|v| (v / s) * (v / s)).sum::<f64>().sqrt()
}

/// Append `a / max|a|` to `data` and `max|a|` to `scale` (a zero row as it
/// is, with scale 0).
/// Row `r` of `C = [A; I]` scaled by its largest entry into `out`, and
/// that factor; `None` for a row of `A` that is zero (or subnormal).
fn scaled_row(a: &RowMatrix, r: usize, out: &mut [f64]) -> Option<f64> {
    let m_a = a.rows();
    if r < m_a {
        let row = a.row(r);
        let top = max_abs(row);
        if top < f64::MIN_POSITIVE {
            return None;
        }
        let p = 1.0 / top;
        out.iter_mut().zip(row).for_each(|(o, x)| *o = x * p);
        Some(p)
    } else {
        out.iter_mut().for_each(|o| *o = 0.0);
        out[r - m_a] = 1.0;
        Some(1.0)
    }
}

/// Norms of a row of `C` (scaled to largest entry 1) and of its LDP row.
struct RowScale {
    /// `||c||`.
    xnorm: f64,
    /// `||L^-1 c||`.
    norm_scaled: f64,
}

/// The LDP row `L^-1 c` of a scaled row `c` (its scale `pre`) into `lrow`,
/// with its norms; `None` when the scale factors between x-space, the LDP
/// and the QP's units are not representable (a row of entries near
/// `f64::MIN_POSITIVE`, say): such a row is left, like a zero row, to the
/// start check and the certificate. `n^2 / 2` flops.
fn map_row(l: &RowMatrix, row: &[f64], pre: f64, lrow: &mut [f64]) -> Option<RowScale> {
    lrow.copy_from_slice(row);
    forward_subst(l, lrow);
    let xnorm = dot(row, row).sqrt();
    let big = max_abs(lrow);
    let norm_scaled = big * (dot(lrow, lrow) / (big * big)).sqrt();
    let representable = |v: f64| v > 0.0 && v.is_finite() && (1.0 / v).is_finite();
    let fits = norm_scaled > 0.0
        && norm_scaled.is_finite()
        && representable(xnorm / norm_scaled)
        && representable(pre / norm_scaled)
        && representable(pre / xnorm);
    fits.then_some(RowScale { xnorm, norm_scaled })
}

/// Row `r` of `C = [A; I]` kept out of the LDP, scaled to largest entry 1,
/// into `out`; returns the scale (0 for a row that is exactly zero or not
/// finite-scaled, whose entries are copied as they are).
fn zero_row_into(a: &RowMatrix, r: usize, out: &mut [f64]) -> f64 {
    let n = out.len();
    if r >= a.rows() {
        out[..n].iter_mut().for_each(|o| *o = 0.0);
        out[r - a.rows()] = 1.0;
        return 1.0;
    }
    let row = a.row(r);
    let s = max_abs(row);
    if s > 0.0 && s.is_finite() {
        out[..n].iter_mut().zip(row).for_each(|(o, x)| *o = x / s);
        s
    } else {
        out[..n].copy_from_slice(row);
        0.0
    }
}

fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

fn scale_bound(b: f64, inv: f64) -> f64 {
    if b.is_infinite() {
        b
    } else {
        (b * inv).clamp(-f64::MAX, f64::MAX)
    }
}

/// The proximal regularisation relative to the largest diagonal entry of
/// `H`: `reg = PROX_REG max_i H_ii` (see [`QpSolver`]).
pub const PROX_REG: f64 = 1e-9;

/// An eigenvalue of `H` below `-PSD_TOL ||H||_inf` makes `H` indefinite
/// ([`QpError::NotPositiveDefinite`]); above, it is rounding of a
/// semidefinite `H`.
const PSD_TOL: f64 = 1e-10;

/// The factor the change of variable uses, and its regularisation: `H = L
/// L'` for a positive definite `H` whose condition estimate is within
/// [`MAX_CONDITION_ESTIMATE`] (`reg = 0`); else, for a semidefinite or
/// ill-conditioned `H`, `H + reg I = L L'` with `reg = PROX_REG max_i H_ii`
/// (or `PROX_REG` for `H = 0`). An `H` with a clearly negative eigenvalue
/// is refused.
fn factor_hessian(h: &RowMatrix, f: &mut Factoring) -> Result<(RowMatrix, f64), QpError> {
    let mut l = RowMatrix::zeros(h.rows(), h.rows());
    let reg = factor_hessian_into(h, &mut l, f)?;
    Ok((l, reg))
}

/// [`factor_hessian`] into `l` (`n x n`), no allocation: `Ok(reg)`.
fn factor_hessian_into(
    h: &RowMatrix,
    l: &mut RowMatrix,
    f: &mut Factoring,
) -> Result<f64, QpError> {
    match cholesky_into(h, 0.0, l, f) {
        Ok(()) if condition_estimate(l) <= MAX_CONDITION_ESTIMATE => return Ok(0.0),
        Ok(()) => {}
        Err(QpError::NotPositiveDefinite { pivot }) => {
            // Semidefinite: `H + PSD_TOL ||H||_inf I` has a factor (`||H||_inf`,
            // the largest absolute row sum, bounds the largest eigenvalue's
            // magnitude), i.e. no eigenvalue below `-PSD_TOL ||H||_inf`.
            let n = h.rows();
            let norm = (0..n).fold(0.0f64, |a, i| a.max(h.row(i).iter().map(|x| x.abs()).sum()));
            if !(norm == 0.0 || cholesky_into(h, PSD_TOL * norm, l, f).is_ok()) {
                return Err(QpError::NotPositiveDefinite { pivot });
            }
        }
        Err(e) => return Err(e),
    }
    let n = h.rows();
    let top = (0..n).fold(0.0f64, |a, i| a.max(h.row(i)[i]));
    let reg = PROX_REG * if top > 0.0 { top } else { 1.0 };
    cholesky_into(h, reg, l, f)?;
    Ok(reg)
}

/// Scratch of the factorisation of `H`: a column-major `n x n` matrix
/// (faer's native layout) and faer's stack for `n`.
#[derive(Debug, Clone)]
struct Factoring {
    work: Vec<f64>,
    stack: Vec<std::mem::MaybeUninit<u8>>,
}

impl Factoring {
    fn new(n: usize) -> Self {
        let req = faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
            n,
            faer::Par::Seq,
            Default::default(),
        );
        Factoring {
            work: vec![0.0; n * n],
            stack: vec![std::mem::MaybeUninit::new(0); req.size_bytes() + req.align_bytes()],
        }
    }
}

/// `H + shift I = L L'` into `l` by faer, in place (no allocation); a
/// pivot that is not positive, or numerically zero against the diagonal,
/// means `H + shift I` is not positive definite. The upper triangle of `l`
/// is zero.
fn cholesky_into(
    h: &RowMatrix,
    shift: f64,
    l: &mut RowMatrix,
    f: &mut Factoring,
) -> Result<(), QpError> {
    let n = h.rows();
    // Column-major copy: `H` is symmetric, so its row-major data serve.
    f.work.copy_from_slice(h.as_slice());
    for i in 0..n {
        f.work[i * n + i] += shift;
    }
    {
        let view = faer::MatMut::from_column_major_slice_mut(&mut f.work, n, n);
        let stack = faer::dyn_stack::MemStack::new(&mut f.stack);
        faer::linalg::cholesky::llt::factor::cholesky_in_place(
            view,
            Default::default(),
            faer::Par::Seq,
            stack,
            Default::default(),
        )
        .map_err(|e| match e {
            faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => {
                QpError::NotPositiveDefinite { pivot: index }
            }
        })?;
    }
    for i in 0..n {
        let hii = h.row(i)[i] + shift;
        let row = l.row_mut(i);
        for (j, x) in row.iter_mut().enumerate() {
            *x = if j <= i { f.work[j * n + i] } else { 0.0 };
        }
        let lii = row[i];
        if !(lii > 0.0) || !(lii * lii > 1e-14 * hii.abs()) || !lii.is_finite() {
            return Err(QpError::NotPositiveDefinite { pivot: i });
        }
    }
    Ok(())
}

/// `x <- L^-1 x`.
fn forward_subst(l: &RowMatrix, x: &mut [f64]) {
    for i in 0..x.len() {
        let li = l.row(i);
        let s = dot(&li[..i], &x[..i]);
        x[i] = (x[i] - s) / li[i];
    }
}

/// `x <- L^-T x`.
fn back_subst_t(l: &RowMatrix, x: &mut [f64]) {
    let n = x.len();
    for i in (0..n).rev() {
        let xi = x[i] / l.row(i)[i];
        x[i] = xi;
        for j in 0..i {
            x[j] -= l.row(i)[j] * xi;
        }
    }
}

/// Phase-1 data of one QP, in x-space.
#[derive(Debug, Clone)]
struct Phase1Data {
    /// The point the elastic problem pulls towards.
    xc: Vec<f64>,
    /// `p = -x_c`.
    p: Vec<f64>,
    /// `c = xrows x_c`.
    c: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
}

enum Phase1Result {
    Feasible {
        iterations: usize,
    },
    /// Neither a start nor a proof: the numbers broke down.
    Undecided {
        iterations: usize,
    },
    Infeasible {
        iterations: usize,
    },
}

/// Phase 1: the elastic LDP in `(v, tau)`
///
/// ```text
/// min 1/2 ||v + p||^2 + 1/2 tau^2 + rho tau
/// s.t. M_i v - tau <= ub_i,  M_i v + tau >= lb_i,  tau >= 0
/// ```
///
/// started at `v = -p`, `tau` = the largest violation, which is feasible at
/// once. `tau* = 0` gives a feasible start (for `rho` above the multipliers'
/// 1-norm it is even the optimum: an exact penalty); `tau* > 0` that does
/// not shrink as `rho` grows proves the constraints infeasible.
///
/// The rounds run on a Cholesky backend; an infeasibility verdict is
/// confirmed by running them again on a Gram-Schmidt one. Factoring the
/// Gram matrix squares the conditioning of near-parallel working rows, and
/// on such rows (duplicated equalities, rows 1e-2 apart) the Cholesky
/// rounds' rounding grows with the penalty until `tau` stalls above zero
/// on a feasible QP; QR of the rows does not square it.
#[derive(Debug, Clone)]
struct Phase1 {
    backend: Backend,
    /// The Gram-Schmidt backend that confirms an infeasibility verdict.
    confirm: Backend,
    ws: Workspace,
    c: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    s0: Vec<f64>,
    /// Row weights on the original LDP rows: v = -p + M' mu.
    mu: Vec<f64>,
    /// Working set carried from one penalty round to the next.
    warm: Vec<(usize, Side)>,
}

impl Phase1 {
    fn new(m: &RowMatrix) -> Self {
        let (mt, n) = (m.rows(), m.cols());
        let rows = 2 * mt + 1;
        let mut e = RowMatrix::zeros(rows, n + 1);
        for i in 0..mt {
            e.row_mut(2 * i)[..n].copy_from_slice(m.row(i));
            e.row_mut(2 * i)[n] = -1.0;
            e.row_mut(2 * i + 1)[..n].copy_from_slice(m.row(i));
            e.row_mut(2 * i + 1)[n] = 1.0;
        }
        e.row_mut(2 * mt)[n] = 1.0;
        let cap = rows.min(n + 1);
        Phase1 {
            backend: Backend::new(BackendKind::Cholesky, &e),
            confirm: Backend::new(BackendKind::GramSchmidt, &e),
            ws: Workspace::new(rows, cap),
            c: vec![0.0; rows],
            lb: vec![0.0; rows],
            ub: vec![0.0; rows],
            s0: vec![0.0; rows],
            mu: vec![0.0; mt],
            warm: Vec::with_capacity(cap),
        }
    }

    fn find(&mut self, p: &[f64], c: &[f64], lb: &[f64], ub: &[f64], tol: f64) -> Phase1Result {
        match self.rounds(false, p, c, lb, ub, tol) {
            Phase1Result::Infeasible { iterations } => match self.rounds(true, p, c, lb, ub, tol) {
                Phase1Result::Infeasible { iterations: i2 } => Phase1Result::Infeasible {
                    iterations: iterations + i2,
                },
                Phase1Result::Feasible { iterations: i2 } => Phase1Result::Feasible {
                    iterations: iterations + i2,
                },
                Phase1Result::Undecided { iterations: i2 } => Phase1Result::Undecided {
                    iterations: iterations + i2,
                },
            },
            r => r,
        }
    }

    /// The penalty rounds on the Cholesky backend, or on the Gram-Schmidt
    /// one when `confirm`.
    fn rounds(
        &mut self,
        confirm: bool,
        p: &[f64],
        c: &[f64],
        lb: &[f64],
        ub: &[f64],
        tol: f64,
    ) -> Phase1Result {
        let mt = c.len();
        let tau_row = 2 * mt;
        let mut tau0 = 0.0f64;
        let mut bscale = 1.0f64;
        for i in 0..mt {
            tau0 = tau0.max(lb[i] - c[i]).max(c[i] - ub[i]);
            for b in [lb[i], ub[i]] {
                if b.is_finite() {
                    bscale = bscale.max(b.abs());
                }
            }
        }
        let pnorm = dot(p, p).sqrt();
        let scale = 1.0 + pnorm + bscale;
        tau0 *= 1.0 + 1e-12;
        for i in 0..mt {
            self.ub[2 * i] = ub[i];
            self.lb[2 * i] = f64::NEG_INFINITY;
            self.lb[2 * i + 1] = lb[i];
            self.ub[2 * i + 1] = f64::INFINITY;
            self.s0[2 * i] = c[i] - tau0;
            self.s0[2 * i + 1] = c[i] + tau0;
        }
        self.lb[tau_row] = 0.0;
        self.ub[tau_row] = f64::INFINITY;
        self.s0[tau_row] = tau0;
        let settings = Settings {
            mode: Mode::Exact,
            max_iter: Some(20 * (2 * mt + 1 + p.len()) + 200),
            time_budget: None,
            feas_tol: 1e-7,
            dual_tol: 1e-9,
            ..Settings::default()
        };
        let mut rho = 10.0 * scale;
        let mut iterations = 0;
        let mut prev_tau = f64::INFINITY;
        let mut warm_len = 0usize;
        self.mu.iter_mut().for_each(|x| *x = 0.0);
        let backend = if confirm {
            &mut self.confirm
        } else {
            &mut self.backend
        };
        for round in 0..7 {
            // c_e = -M_e p_e with p_e = (p, rho).
            for i in 0..mt {
                self.c[2 * i] = c[i] + rho;
                self.c[2 * i + 1] = c[i] - rho;
            }
            self.c[tau_row] = -rho;
            let ldp = Ldp {
                c: &self.c,
                lb: &self.lb,
                ub: &self.ub,
            };
            // Warm: the rows of the previous round (held in self.warm as
            // elastic rows while rounds go on).
            let warm_rows: &[(usize, Side)] = &self.warm[..warm_len];
            let out = match backend.run(&mut self.ws, &ldp, &self.s0, warm_rows, &settings) {
                Ok(o) => o,
                // The elastic start refused: a NaN from magnitudes beyond
                // double precision. No verdict.
                Err(_) => return Phase1Result::Undecided { iterations },
            };
            iterations += out.iterations;
            // The v part of the point: this round started at
            // v_start = -p + M' mu (mu = 0 in round 0), and the loop's
            // combination gives v = theta0 v_start - (1 - theta0) p + M' mu_e,
            // so v = -p + M' (theta0 mu + mu_U + mu_L).
            let pt = self.ws.point();
            for i in 0..mt {
                self.mu[i] = pt.theta0 * self.mu[i] + pt.mu[2 * i] + pt.mu[2 * i + 1];
            }
            let s = self.ws.row_values();
            let tau = s[tau_row];
            let tau_active = self.ws.active().iter().any(|a| a.row == tau_row);
            if tau_active || tau <= tol * scale * 1e-3 {
                return Phase1Result::Feasible { iterations };
            }
            // For a feasible problem tau* reaches 0 once rho exceeds the
            // multipliers' 1-norm; for an infeasible one it tends to the
            // smallest achievable violation. Call it infeasible once tau*
            // stops shrinking with rho already large.
            let stalled = round >= 2 && tau >= 0.9 * prev_tau;
            // Stalled within the tolerance: feasible up to rounding (a larger
            // penalty would only amplify the rounding of the elastic rows).
            if stalled && tau <= tol * scale {
                return Phase1Result::Feasible { iterations };
            }
            if stalled && tau > 1e-6 * scale {
                return Phase1Result::Infeasible { iterations };
            }
            prev_tau = tau;
            // Next round from here (feasible up to rounding), with a larger
            // penalty.
            for (j, x) in self.s0.iter_mut().enumerate() {
                *x = s[j].clamp(self.lb[j], self.ub[j]);
            }
            self.warm.clear();
            for a in self.ws.active() {
                self.warm.push((a.row, a.side));
            }
            warm_len = self.warm.len();
            rho *= 100.0;
        }
        Phase1Result::Infeasible { iterations }
    }
}
