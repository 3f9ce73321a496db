//! The dense QP front end: the public solver ([`QpSolver`], [`solve_qp`],
//! [`Solution`], [`Start`], [`ActiveConstraint`], [`BackendKind`]) and its
//! setup, updates, cold and warm solves. The work is split by concern:
//!
//! - `map`: the change of variable `H + reg I = L L'`, `v = L'x`,
//!   `M = C L^-T`, `p = L^-1 g` and back (`LdpMap`: the scaled rows, their
//!   norms and index maps, the rows left out of the LDP, every conversion
//!   between `x`, `v`, row values, bounds and multipliers, and the x-space
//!   row scan that the start check and the certificate share);
//! - `factor`: the factorisation of `H` behind it (faer, in place);
//! - `dispatch`: the runtime choice of range-space backend, one enum;
//! - `phase1`: the dual phase 1, the polish of its start, and the elastic
//!   phase 1 in x-space;
//! - `driver`: the main loop from a start, restarts, the answer mapped
//!   back, and the Gram-Schmidt fallback;
//! - `certificate`: the end-of-solve certificate and the Farkas
//!   certificate of an infeasibility verdict;
//! - `prox`: the proximal-point iterations for semidefinite `H` and the
//!   unbounded-direction test.

use crate::active_set::{warm_side, Outcome, Settings, Side, StartError, Status, Workspace};
use crate::backend::{rows_dot, RowMatrix};
use crate::dual::DualWorkspace;
use crate::problem::{
    check_finite, check_finite_matrix, check_len, check_symmetrise, clean_bounds_into, QpError,
    QpProblem,
};
use crate::scratch::{filled, Slab};
use dispatch::Backend;
use map::LdpMap;
use phase1::{Phase1, Phase1Data, Phase1End};
use std::borrow::Cow;
use std::time::Instant;

mod certificate;
mod dispatch;
mod driver;
mod factor;
mod map;
mod phase1;
mod presolve;
mod prox;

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
    /// (at most `Settings::max_iter`); 0 when the answer needed none: the
    /// unconstrained minimiser `-H^-1 g` satisfies every row, or phase 1's
    /// dual method ended at the optimum, and the certificate accepted it
    /// there.
    pub iterations: usize,
    /// Iterations phase 1 spent finding that start (cold solves whose
    /// unconstrained minimiser is infeasible); not in `iterations`. Where
    /// phase 1 could only give a start that misses a row (rows independent
    /// near double precision) and an iteration-limited run from it ended
    /// without a feasible answer, that run and the loop's run without the
    /// limit that found the answer count here too (`iterations` is then 0).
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

/// Solve one QP: a [`QpSolver::for_one_shot`] with `settings`, solved
/// cold. For a sequence of QPs that share
/// `H` and `A`, keep a [`QpSolver`] instead (its setup is most of the cost
/// of a one-shot solve).
///
/// Rows of `A` are first put back into the form they state, exactly: a
/// row `v e_j` with `v = +-2^k`, `|k| <= 64` (a simple bound written as a
/// row) tightens `x_j`'s bounds, when the QP has simple bounds or such
/// rows bound every variable, and a row that is an exact copy or negation of
/// another (the `G x <= h` form of a two-sided row, `a x <= u` beside `-a x
/// <= -l`, next to each other or stacked as `[A; -A]`) merges into that row
/// as one row with both bounds. A row whose bounds exclude the ones it
/// would join is left as it is, for the solver's infeasibility verdict.
/// The answer is on the rows as given: a held bound is reported on the row
/// that supplied it, with that row's side and multiplier, and so are the
/// weights of a Farkas certificate.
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
    Ok(OneShot::new(problem, settings)?.solve())
}

/// [`solve_qp`] in two steps, for a caller that times its setup apart or
/// starts from a point: [`OneShot::new`] runs the presolve and builds the
/// solver, [`OneShot::solve`] or [`OneShot::solve_from`] solves once and
/// maps the answer back to the rows as given. It is consumed by the solve:
/// the merged rows cannot take the persistent solver's updates (a row's
/// new bounds could undo a merge). For a sequence of QPs keep a
/// [`QpSolver`].
///
/// ```
/// use qp_core::{OneShot, QpProblem, RowMatrix, Settings, Start, Status};
///
/// // x1 + x2 <= 1 written as two rows (`G x <= h` of a two-sided row):
/// // they merge; the answer names the row that holds.
/// let h = RowMatrix::from_row_major(2, 2, vec![1.0, 0.0, 0.0, 1.0]).unwrap();
/// let a = RowMatrix::from_row_major(2, 2, vec![1.0, 1.0, -1.0, -1.0]).unwrap();
/// let inf = f64::INFINITY;
/// let qp = QpProblem::new(h, vec![-1.0, -1.0])?
///     .with_constraints(a, vec![-inf, -inf], vec![1.0, 0.5])?;
/// let solver = OneShot::new(&qp, &Settings::default())?;
/// assert_eq!(solver.rows(), 1);
/// let sol = solver.solve_from(&[0.0, 0.0])?;
/// assert_eq!((sol.status, sol.start), (Status::Optimal, Start::Warm));
/// assert_eq!(sol.active[0].row, 0);
/// assert!((sol.x[0] - 0.5).abs() < 1e-12);
/// # Ok::<(), qp_core::QpError>(())
/// ```
#[derive(Debug)]
pub struct OneShot {
    solver: Box<QpSolver>,
    merge: Option<presolve::RowMerge>,
}

impl OneShot {
    /// The presolve of [`solve_qp`] and [`QpSolver::for_one_shot`] on its
    /// result, with `settings`.
    pub fn new(problem: &QpProblem, settings: &Settings) -> Result<Self, QpError> {
        let (mut solver, merge) = match presolve::merge_rows(problem) {
            Some((qp, map)) => (
                QpSolver::build(Cow::Owned(qp), BackendKind::Cholesky, true)?,
                Some(map),
            ),
            None => (
                QpSolver::build(Cow::Borrowed(problem), BackendKind::Cholesky, true)?,
                None,
            ),
        };
        solver.settings = *settings;
        Ok(OneShot { solver, merge })
    }

    /// Rows of `A` the solver holds after the presolve (the given number
    /// when nothing merged).
    pub fn rows(&self) -> usize {
        self.solver.m_a
    }

    /// The backend the solve runs on.
    pub fn backend(&self) -> BackendKind {
        self.solver.backend()
    }

    /// Solve cold ([`QpSolver::solve`]).
    pub fn solve(mut self) -> Solution {
        self.solver.solve();
        self.answer()
    }

    /// Solve from the point `x0`, with no working set
    /// ([`QpSolver::solve_warm`]: a hint, repaired when it violates a row).
    /// Errors for a `x0` of the wrong length or with a non-finite entry.
    pub fn solve_from(mut self, x0: &[f64]) -> Result<Solution, QpError> {
        self.solver.solve_warm(x0, &[])?;
        Ok(self.answer())
    }

    /// The solver's answer on the rows as given.
    fn answer(self) -> Solution {
        let mut sol = self.solver.sol;
        if let Some(map) = &self.merge {
            map.map_back(&mut sol);
        }
        sol
    }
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
    /// The caller's working set alone: the minimiser on its rows (or on
    /// them and the one row that minimiser missed most) satisfied every row
    /// and the primal loop started there (the caller's point was not
    /// needed).
    WarmSet,
    /// The caller's point violated a row (or the loop refused it): the
    /// dual phase 1 started from the caller's working set instead.
    Repaired,
}

impl Solution {
    /// A numerical failure: no point, objective or working set (what the
    /// solve found is not an answer).
    pub(super) fn discard_as_failure(&mut self) {
        self.status = Status::NumericalFailure;
        self.x.clear();
        self.objective = f64::NAN;
        self.active.clear();
    }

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
/// condition estimate exceeds
/// [`MAX_CONDITION_ESTIMATE`](crate::MAX_CONDITION_ESTIMATE), the change of
/// variable uses `H + reg I` with `reg = r max_i H_ii` (`r` is
/// [`PROX_REG_SEMIDEFINITE`], `1e-7`, for a semidefinite `H`, and
/// [`PROX_REG`], `1e-9`, for an ill-conditioned one; why those values: at
/// each), and a solve runs proximal-point outer iterations: the
/// subproblem `min 1/2 x'(H + reg I)x + (g - reg x_k)'x` over the same rows,
/// centred at the last answer `x_k` and warm-started from its point and
/// working set, on the one factorisation. At a subproblem's optimum the KKT
/// residual of the QP itself is `reg ||x - x_k||`; the iterations stop when
/// it (and the duality gap it leaves, `|x'(H x + g - C'lam)|`) is below
/// `feas_tol / 10` or the rounding of `H x + g`. Once the working set
/// settles, each outer iteration is one primal iteration (one solve of eq.
/// 21 and a pass over the rows) plus `O(n^2 + n m)` for the new centre; the
/// public MPC set's semidefinite problems (n = 384) take 39 and 73
/// iterations in all. A QP whose objective has no lower bound shows itself by steps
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
    /// `A` as given (a same-shape update may rebuild from it).
    a: RowMatrix,
    /// Scratch of `update_matrices`: the next `H` (swapped in once
    /// accepted).
    h_next: RowMatrix,
    /// The change of variable: `L`, `reg`, the LDP rows and their maps.
    map: LdpMap,
    /// The centre `x_k` of the current proximal subproblem.
    anchor: Vec<f64>,
    /// Scratch of the proximal iteration (length n).
    prox_d: Vec<f64>,
    /// Phase-1 data of the current QP (x-space).
    p1: Phase1Data,
    // Per-QP data.
    g: Vec<f64>,
    g_prev: Vec<f64>,
    lb_out: Vec<f64>,
    ub_out: Vec<f64>,
    /// The LDP's linear term `p = L^-1 g` (`P`) and the loop's start `v0`
    /// (`V0`, scratch), `n` each, in one allocation.
    pv: Slab<f64, 2>,
    /// The LDP's `c`, `lb`, `ub` and the loop's start `s0` (scratch), one
    /// entry per LDP row each, in one allocation (`ROW_*`).
    row_data: Slab<f64, 4>,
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
    /// Whether `v0 = L'x` is still to be formed from a start given as a
    /// point `x` (a warm start, phase 1's elastic point), kept in
    /// `X_START`. The loop's point weighs `v0` by `theta0`, which a full
    /// step makes 0: an optimum never needs it (see `QpSolver::ensure_v0`).
    v0_of_x: bool,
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
    /// Scratch in one allocation, in this order: the refinement's
    /// residual, accumulated correction and step (one entry per working
    /// row), the certificate's vector of length `n` and its row scan (one
    /// entry per LDP row), and the start point (`X_START`).
    scratch: Slab<f64, 6>,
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
        Self::build(Cow::Borrowed(problem), kind, false).map(|s| *s)
    }

    /// The solver for a single solve of `problem`, the one [`solve_qp`]
    /// uses: the [`BackendKind::Cholesky`] backend (no Gram matrix at
    /// setup), whose rows form `G = M M'` once the solve has made half as
    /// many products with `G` as there are rows (then each iteration
    /// costs `O(m |W|)` instead of `O(n m)`; see
    /// [`crate::backend::DenseRows::with_lazy_gram`]). A solve of few
    /// iterations never forms `G`; a long one pays at most about what a
    /// solver on [`BackendKind::Gram`] would have. Forming `G` allocates,
    /// once: a solver kept for a sequence of QPs is better built by
    /// [`QpSolver::new`] with [`BackendKind::for_size`]. Nor does it keep
    /// the scratch of [`QpSolver::update_matrices`] (two `n x n` matrices)
    /// nor what a solve may never need (the elastic phase 1's data, the
    /// proximal anchor of a definite `H`): their first use allocates them.
    pub fn for_one_shot(problem: &QpProblem) -> Result<Self, QpError> {
        Self::build(Cow::Borrowed(problem), BackendKind::Cholesky, true).map(|s| *s)
    }

    /// The solver of `problem`; an owned problem's data are moved in, a
    /// borrowed one's copied. Boxed: a one-shot solve hands it on by
    /// pointer ([`OneShot`]), not as the few kilobytes of the struct.
    fn build(
        problem: Cow<'_, QpProblem>,
        kind: BackendKind,
        one_shot: bool,
    ) -> Result<Box<Self>, QpError> {
        let n = problem.n();
        let m_a = problem.m();
        let has_bounds = problem.has_bounds();
        let m_out = m_a + if has_bounds { n } else { 0 };
        let (map, mrows) = LdpMap::new(&problem)?;
        let mt = map.rows();
        let backend = if one_shot {
            Backend::one_shot(mrows)
        } else {
            Backend::new(kind, mrows)
        };
        let cap = mt.min(n);
        // What a solve may never need is not built for a single solve: the
        // elastic phase 1's data, the proximal anchor of a definite `H`,
        // the capacity of the restart lists (made by their first use).
        let lazy = |len: usize| if one_shot { 0 } else { len };
        let prox = if map.reg > 0.0 { n } else { lazy(n) };
        let QpProblem {
            h,
            g,
            a,
            lb: mut lb_out,
            ub: mut ub_out,
            x_lb,
            x_ub,
        } = problem.into_owned();
        if has_bounds {
            lb_out.extend_from_slice(x_lb.as_deref().unwrap_or(&[]));
            ub_out.extend_from_slice(x_ub.as_deref().unwrap_or(&[]));
        }
        let mut s = Box::new(QpSolver {
            n,
            m_a,
            m_out,
            has_bounds,
            h,
            a,
            // The update's scratch: kept by a solver for a sequence, made
            // by the first update of one built for a single solve.
            h_next: RowMatrix::zeros(if one_shot { 0 } else { n }, n),
            anchor: filled(0.0, prox),
            prox_d: filled(0.0, prox),
            // The main loop after the dual phase 1 starts from the dual's
            // working set, which the backend holds factored.
            ws: {
                let mut ws = if one_shot {
                    Workspace::deferred(mt, cap)
                } else {
                    Workspace::new(mt, cap)
                };
                ws.set_keep_factor(true);
                ws
            },
            dual: if one_shot {
                DualWorkspace::deferred(mt, cap)
            } else {
                DualWorkspace::new(mt, cap)
            },
            phase1: None,
            backend,
            fallback: None,
            kind,
            map,
            p1: Phase1Data::new(lazy(n), lazy(mt)),
            // Only `set_linear_cost` needs it (to undo a refused `g`).
            g_prev: if one_shot { Vec::new() } else { g.clone() },
            g,
            lb_out,
            ub_out,
            pv: Slab::new(0.0, [n; 2]),
            row_data: Slab::new(0.0, [mt; 4]),
            v0_of_x: false,
            v: filled(0.0, n),
            warm: Vec::with_capacity(mt),
            polish: Vec::with_capacity(lazy(cap)),
            start_uncertified: false,
            start_warm: Vec::with_capacity(lazy(mt)),
            hint: Vec::with_capacity(lazy(mt)),
            scratch: Slab::new(0.0, [cap, cap, cap, n, mt, n]),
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
        });
        if !one_shot {
            s.map.keep_update_scratch();
        }
        s.refresh_cost()?;
        s.refresh_bounds();
        Ok(s)
    }

    /// A new `H` and/or `A` of the same dimensions (time-varying MPC:
    /// linearised models, real-time iterations), `g` and every bound kept:
    /// the change of variable is redone in place, `O(n^3 / 3 + m n^2)` (plus
    /// `O(m^2 n)` for the gram backend's `G = M M'`), and nothing is
    /// allocated as long as the same rows of `A` stay zero (rows of entries
    /// near the limits of double precision are left out of the LDP like
    /// zero ones; a new `A` that changes which rows those are rebuilds the
    /// solver, which allocates). From 64 variables on, the substitution and
    /// the Gram product are faer's blocked kernels, whose scratch faer sets
    /// up once per thread (the solver's setup did, on its thread). The
    /// elastic phase 1, if a solve had built it, is dropped and rebuilt by
    /// the next solve that needs it.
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
        if self.h_next.rows() != n {
            // A solver built for one solve: what a sequence keeps, now.
            self.h_next = RowMatrix::zeros(n, n);
            self.map.keep_update_scratch();
            self.anchor.resize(n, 0.0);
            self.prox_d.resize(n, 0.0);
        }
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
            self.map.refactor(&self.h_next)?;
            std::mem::swap(&mut self.h, &mut self.h_next);
        }
        if let Some(a) = a {
            if a.rows() > 0 {
                self.a.copy_from(a);
            }
        }
        if h.is_none() && a.is_none() {
            return Ok(());
        }
        if !self.map.remap_rows(&self.a, self.backend.rows_mut()) {
            return self.rebuild();
        }
        self.backend.reload();
        if let Some(f) = self.fallback.as_mut() {
            f.reload_from(self.backend.rows());
        }
        self.phase1 = None;
        self.anchor.iter_mut().for_each(|x| *x = 0.0);
        self.refresh_bounds();
        self.refresh_cost()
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
    ///
    /// On a solver built by [`QpSolver::new`] with at most 128 variables,
    /// the first call also forms `L^-1` (`n^3 / 6` multiply-adds, no
    /// allocation): from then on `p` and each answer's `x = L^-T v` are
    /// matrix products instead of substitutions, whose chains of dependent
    /// operations bound their speed at these sizes. The answers agree to
    /// rounding, not bit for bit, with those of a solver without it.
    pub fn set_linear_cost(&mut self, g: &[f64]) -> Result<(), QpError> {
        check_len("g", g, self.n)?;
        check_finite("g", g)?;
        self.map.use_inverse();
        self.g_prev.clear();
        self.g_prev.extend_from_slice(&self.g);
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
        let [_, ldp_lb, ldp_ub, _] = self.row_data.parts_mut();
        self.map
            .refresh_row_bounds(&self.lb_out, &self.ub_out, ldp_lb, ldp_ub);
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
        let p = self.pv.get_mut(P);
        p.copy_from_slice(&self.g);
        if self.map.reg > 0.0 {
            for (p, &x) in p.iter_mut().zip(&self.anchor) {
                *p -= self.map.reg * x;
            }
        }
        self.map.p_of_g(p);
        let c = self.row_data.get_mut(ROW_C);
        rows_dot(self.backend.rows().as_slice(), p, -1.0, c);
        // Without an early exit, so that the test vectorises.
        let finite = |v: &[f64]| v.iter().fold(true, |a, x| a & x.is_finite());
        if finite(p) & finite(c) {
            Ok(())
        } else {
            Err(QpError::Overflow { field: "g" })
        }
    }

    /// The bounds into the LDP's units and the map's x-space ones.
    fn refresh_bounds(&mut self) {
        let [_, lb, ub, _] = self.row_data.parts_mut();
        self.map.refresh_bounds(&self.lb_out, &self.ub_out, lb, ub);
    }

    /// Solve from no start: from `x = -H^-1 g` if it is feasible, else from
    /// the point phase 1 finds; [`Status::Infeasible`] if there is none.
    pub fn solve(&mut self) -> &Solution {
        let t0 = Instant::now();
        self.solve_from_nothing();
        self.last_time = t0.elapsed().as_secs_f64();
        &self.sol
    }

    /// The body of [`QpSolver::solve`] (and of [`QpSolver::solve_warm`]
    /// when the unconstrained minimiser is the answer): no hint, the
    /// proximal centre at 0, the cold solve, the proximal iterations.
    fn solve_from_nothing(&mut self) {
        self.hint.clear();
        if self.map.reg > 0.0 {
            self.anchor.iter_mut().for_each(|x| *x = 0.0);
            self.refresh_prox_cost();
        }
        self.solve_cold_checked();
        self.sol.start = Start::Cold;
        self.prox_iterate();
    }

    /// [`QpSolver::solve_cold`], and as a last resort for the Cholesky
    /// backends the whole solve once more on the Gram-Schmidt fallback (see
    /// `on_fallback`). Only an answer is taken from the fallback: an
    /// infeasibility verdict that contradicts the first run's failure to
    /// decide stays a numerical failure. A solve whose dual phase 1 handed
    /// its uncertified verdict over (`QpSolver::phase1`) decided nothing:
    /// there the fallback's verdict stands, whatever it is.
    fn solve_cold_checked(&mut self) {
        let handed_over = self.solve_cold();
        if self.sol.status == Status::NumericalFailure {
            self.on_fallback(|s| {
                s.solve_cold();
            });
            if self.sol.status == Status::Infeasible && !handed_over {
                self.sol.status = Status::NumericalFailure;
            }
        }
    }

    /// The cold solve on the current backend: phase 1 if needed, the loop.
    /// True when phase 1 handed the solve to the Gram-Schmidt fallback
    /// undecided ([`Phase1End::HandedOver`]).
    fn solve_cold(&mut self) -> bool {
        self.sol.phase1_iterations = 0;
        self.start_uncertified = false;
        self.sol.certificate.clear();
        if self
            .map
            .zero_rows_infeasible(&self.lb_out, &self.ub_out, self.settings.feas_tol)
        {
            self.set_infeasible(0);
        } else {
            // v0 = -p: s0 = c, taken only if it is feasible exactly.
            let tol = self.settings.feas_tol;
            let feasible = self.unconstrained_feasible();
            let [p, v0] = self.pv.parts_mut();
            v0.iter_mut().zip(&*p).for_each(|(v, p)| *v = -p);
            self.v0_of_x = false;
            if feasible {
                self.warm.clear();
                if !self.answer_at_unconstrained() {
                    // The loop's start `s0 = c`, needed only here.
                    let [c, _, _, s0] = self.row_data.parts_mut();
                    s0.copy_from_slice(c);
                    self.run_main();
                }
            } else {
                let end = self.phase1(tol, false);
                self.run_phase1_start(end);
                // An answer from the dual's start that fails: the start is
                // measured in x-space now, and if it misses a row phase 1
                // runs again with the check, which replaces it.
                if matches!(
                    end,
                    Phase1End::Start {
                        unchecked: true,
                        ..
                    }
                ) && self.sol.status == Status::NumericalFailure
                    && self.start_fails_in_x()
                {
                    let end = self.phase1(tol, true);
                    self.run_phase1_start(end);
                }
                return matches!(end, Phase1End::HandedOver(_));
            }
        }
        false
    }

    /// Whether the unconstrained minimiser `v0 = -p` (`s0 = c`) satisfies
    /// every LDP row exactly: a tolerance here would be measured on
    /// normalised rows, and a row of large norm would then be violated by
    /// much more in `A x`.
    fn unconstrained_feasible(&self) -> bool {
        let [c, lb, ub, _] = self.row_data.parts();
        (0..c.len()).all(|i| c[i] >= lb[i] && c[i] <= ub[i])
    }

    /// The main loop from phase 1's start, or the verdict phase 1 gave.
    fn run_phase1_start(&mut self, end: Phase1End) {
        match end {
            // The dual's optimum is the answer when it passes the
            // certificate: the main loop from it would end where it starts
            // after one iteration (a direction, a pass over the rows and
            // the multipliers) at the point the certificate measures anyway.
            Phase1End::Start { optimum: true, .. } if self.answer_at_dual_optimum() => {}
            Phase1End::Start { .. } => self.run_main(),
            Phase1End::Infeasible(iterations) => self.set_infeasible(iterations),
            Phase1End::Failed(iterations) | Phase1End::HandedOver(iterations) => {
                self.set_infeasible(iterations);
                self.sol.status = Status::NumericalFailure;
            }
        }
    }

    /// The answer at the dual phase 1's optimum (`v0`, the dual's working
    /// set and multipliers, the backend's factor), taken when it passes
    /// the certificate; false, and the main loop's start left as it is,
    /// when not. No iterations of the main loop.
    fn answer_at_dual_optimum(&mut self) -> bool {
        if !self
            .ws
            .adopt_optimum(self.backend.working_rows(), &self.dual.warm, &self.dual.lam)
        {
            return false;
        }
        self.form_answer(Outcome {
            status: Status::Optimal,
            iterations: 0,
        })
    }

    /// The answer at the unconstrained minimiser `v0 = -p`, which
    /// satisfies every row ([`QpSolver::unconstrained_feasible`]), with no
    /// working rows (the backend's factor cleared, as a loop from an empty
    /// warm set clears it), taken when it passes the certificate; false,
    /// and the main loop's start left as it is, when not. No iterations of
    /// the main loop: its one iteration would find a zero direction.
    fn answer_at_unconstrained(&mut self) -> bool {
        self.backend.clear();
        let adopted = self.ws.adopt_optimum(&[], &[], &[]);
        debug_assert!(adopted, "an empty working set matches an empty factor");
        self.form_answer(Outcome {
            status: Status::Optimal,
            iterations: 0,
        })
    }

    /// The loop's start from a point `x` in x-space: `v0 = L' x`, and
    /// `s0 = M v0` from `x` directly (`O(n m)`), held within the bounds (a
    /// start within the tolerance of a bound is put on it; a NaN stays, for
    /// the loop to refuse).
    fn start_from_x(&mut self, x: &[f64]) {
        self.map.s_of_x(x, self.row_data.get_mut(ROW_S0));
        self.start_from_measured(x);
    }

    /// [`QpSolver::start_from_x`] with `s0` already holding `M v0`; `v0`
    /// itself is formed when needed ([`QpSolver::ensure_v0`]).
    fn start_from_measured(&mut self, x: &[f64]) {
        self.start_uncertified = false;
        self.scratch.get_mut(X_START).copy_from_slice(x);
        self.v0_of_x = true;
        // Selects (a NaN compares false and stays), so that the pass
        // vectorises.
        let [_, lb, ub, s0] = self.row_data.parts_mut();
        let m = s0.len();
        let (lb, ub) = (&lb[..m], &ub[..m]);
        for (i, s) in s0.iter_mut().enumerate() {
            let v = *s;
            let v = if v < lb[i] { lb[i] } else { v };
            *s = if v > ub[i] { ub[i] } else { v };
        }
    }

    /// `v0 = L'x` of a start given as a point, if not formed yet.
    pub(super) fn ensure_v0(&mut self) {
        if self.v0_of_x {
            self.map
                .v_of_x(self.scratch.get(X_START), self.pv.get_mut(V0));
            self.v0_of_x = false;
        }
    }

    /// Solve from the point `x0` and the working set `warm` (rows in the
    /// output numbering, as [`Solution::active`] gives them; `x0` need not
    /// lie on them).
    ///
    /// `x0` is a hint. When the unconstrained minimiser `-H^-1 g` satisfies
    /// every row, that is the answer and the solve takes it as
    /// [`QpSolver::solve`] does ([`Start::Cold`]; one test of the rows, no
    /// pass over `x0`), except under a proximal regularisation or with
    /// rows kept out of the LDP. With the same exceptions, when the
    /// minimiser on the warm rows satisfies every row, the primal loop
    /// starts there ([`Start::WarmSet`]: the loop's first iteration finds
    /// it, and `x0` is not read; the usual tick of an MPC whose working set
    /// holds); when it misses rows, the row it misses most joins the warm
    /// rows and the minimiser on them is tried the same way once more.
    /// Else, when `x0` satisfies every row (within the certificate's
    /// tolerance) the primal loop starts from it
    /// ([`Start::Warm`]; the warm rows stay factored from the try). When it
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
    /// // The next tick: x1 >= 0.8 makes last tick's answer infeasible. The
    /// // minimiser on the warm row misses x1 >= 0.8, which joins it: the
    /// // minimiser on both is the answer, and the point is not needed.
    /// solver.set_bounds(&[f64::NEG_INFINITY, 0.8], &[1.0, f64::INFINITY])?;
    /// let warm: Vec<_> = sol.active.iter().map(|a| (a.row, a.side)).collect();
    /// let next = solver.solve_warm(&sol.x, &warm)?;
    /// assert_eq!(next.status, Status::Optimal);
    /// assert_eq!((next.start, next.iterations), (Start::WarmSet, 1));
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
        self.sol.start = self.solve_warm_checked(x0);
        self.last_time = t0.elapsed().as_secs_f64();
        Ok(&self.sol)
    }

    /// The body of [`QpSolver::solve_warm`] once its arguments are checked
    /// (the warm set in `warm`): the solve from the first start that
    /// applies, and that start.
    fn solve_warm_checked(&mut self, x0: &[f64]) -> Start {
        // The unconstrained minimiser `x = -H^-1 g` (`s = c`), when it
        // satisfies every row, is the answer whatever the start: the cold
        // start takes it at the cost of one test of the rows, without the
        // start check's pass over them (the usual tick of an MPC whose
        // constraints are all inactive). Not under a proximal
        // regularisation, whose first subproblem is centred at `x0`.
        let plain = self.map.reg == 0.0 && !self.map.has_rows_outside();
        if plain && self.unconstrained_feasible() {
            self.solve_from_nothing();
            return Start::Cold;
        }
        // The minimiser on the warm rows, when it satisfies every row, is
        // a start that needs no pass over `x0` (the usual tick of an MPC
        // whose working set holds): the loop's first iteration finds it.
        // When it misses rows, the row it misses most joins the warm rows
        // and their minimiser is tried once more: one step of a dual
        // active-set method, with one row appended to the factor (the MPC
        // tick whose shifted working set lacks the row that the new
        // horizon end makes active). When that misses rows too, the
        // factor of the warm rows stays for the start from `x0`. Not
        // under a limit of no iterations: finding that start is one.
        if plain && !self.warm.is_empty() && self.settings.max_iter != Some(0) {
            match self.run_from_set() {
                Ok(true) => return Start::WarmSet,
                Err(StartError::InfeasibleStart { .. }) => {
                    let (lb, ub) = (self.row_data.get(ROW_LB), self.row_data.get(ROW_UB));
                    let tol = self.settings.feas_tol;
                    let room = self.warm.len() < self.warm.capacity();
                    let extra = self.ws.most_violated_at_refusal(lb, ub, tol);
                    if let (Some(extra), true) = (extra, room) {
                        self.warm.push(extra);
                        if self.run_from_set() == Ok(true) {
                            return Start::WarmSet;
                        }
                        self.warm.pop();
                    }
                }
                // A loop that failed, or another refusal (not expected: the
                // warm rows are checked as they are read), leaves no
                // minimiser to read.
                Ok(false) | Err(_) => {}
            }
        }
        // The start check, in x-space on the scale of the certificate (so
        // that the solver's own answers are always accepted back), zero
        // rows included.
        let tol = self.cert_tol();
        let worst = self.map.worst_row_into(
            x0,
            &self.lb_out,
            &self.ub_out,
            tol,
            self.row_data.get_mut(ROW_S0),
            true,
        );
        let usable = !(worst.1 > self.cert_tol());
        let mut repaired = !usable;
        if self.map.reg > 0.0 {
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
        self.prox_iterate();
        if repaired {
            Start::Repaired
        } else {
            Start::Warm
        }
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
        let ldp = self.map.out_to_ldp[row];
        if ldp != NONE {
            if let Some(side) = warm_side(side, self.lb_out[row], self.ub_out[row]) {
                self.warm.push((ldp, side));
            }
        }
        true
    }

    /// The answer of an infeasible QP, after `iterations` of phase 1.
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

/// Buffers of [`QpSolver::pv`].
const P: usize = 0;
const V0: usize = 1;

/// Buffers of [`QpSolver::row_data`].
const ROW_C: usize = 0;
const ROW_LB: usize = 1;
const ROW_UB: usize = 2;
const ROW_S0: usize = 3;

/// Buffers of [`QpSolver::scratch`].
const REFINE_R: usize = 0;
const REFINE_D: usize = 1;
const CERT_V: usize = 3;
const CERT_T: usize = 4;
const X_START: usize = 5;

/// The proximal regularisation of an ill-conditioned, positive definite
/// `H` (its condition estimate beyond
/// [`MAX_CONDITION_ESTIMATE`](crate::MAX_CONDITION_ESTIMATE)), relative to
/// the largest diagonal entry: `reg = PROX_REG max_i H_ii` (see
/// [`QpSolver`]). A semidefinite `H` takes [`PROX_REG_SEMIDEFINITE`].
///
/// Small, because a proximal subproblem moves `x` along an eigenvector of
/// `H` of eigenvalue `d` by the fraction `d / (d + reg)` of the way left:
/// `H = diag(1, 1e-11)` converges in the outer iterations at `1e-9` and
/// stalls at `1e-7` (10 % less residual per 100 subproblems is the rule).
pub const PROX_REG: f64 = 1e-9;

/// The proximal regularisation of a semidefinite `H` (its Cholesky
/// factorisation fails; an LP's `H = 0` too), relative to the largest
/// diagonal entry: `reg = PROX_REG_SEMIDEFINITE max_i H_ii` (`reg =
/// PROX_REG_SEMIDEFINITE` for `H = 0`).
///
/// The value trades the conditioning of the LDP against the number of
/// proximal subproblems. On the null space of `H` a subproblem reaches
/// the rows that bound it, whatever `reg`; but `L` of `H + reg I` spans
/// `sqrt(max_i H_ii / reg)`, and the Cholesky backends factor Gram
/// matrices `M_W M_W'`, whose condition is the square of that of `M_W =
/// C_W L^-T`. A hundred times smaller a value leaves a span of `1e9` in
/// them: on a rank-deficient `H` (n = 49, rank 10) the dual phase 1 then
/// stops at a verdict of infeasibility that its ray does not certify, and
/// the solve runs a second time on the Gram-Schmidt backend, at five
/// times DAQP's time; at `1e-7` it solves at once. Larger values cost
/// subproblems: the semidefinite problems of the public MPC set (n = 384)
/// take 39 and 73 iterations in all at `1e-7`, 52 and 96 at `1e-6`.
pub const PROX_REG_SEMIDEFINITE: f64 = 1e-7;
