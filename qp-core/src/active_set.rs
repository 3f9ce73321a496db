//! The primal active-set loop (Algorithm 1 of Dimitrov et al. 2009), written
//! once, generic over the range-space backend.
//!
//! The loop solves the Least Distance Problem
//!
//! ```text
//! min 1/2 ||v + p||^2   s.t.   lb <= M v <= ub
//! ```
//!
//! entirely in constraint space. It is given `c = -M p` (the row values of
//! the unconstrained minimiser), the bounds and `s0 = M v0` of a feasible
//! start `v0`, and it keeps `s = M v` up to date with `alpha * M d`. The
//! point itself is the combination (see [`PrimalCombination`])
//!
//! ```text
//! v = theta0 * v0 - (1 - theta0) * p + M' mu
//! ```
//!
//! which a problem turns back into its own variables once, at the end.

use crate::backend::kernels::{finish_direction, fmax};
use crate::backend::{FullStep, RangeSpace};
use crate::scratch::filled;
use std::time::{Duration, Instant};

/// Which side of a row is held in the working set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// `M_j v = lb_j`; a correct multiplier is `>= 0`.
    Lower,
    /// `M_j v = ub_j`; a correct multiplier is `<= 0`.
    Upper,
    /// `lb_j == ub_j`; the multiplier may have either sign. Never dropped.
    Equal,
}

impl Side {
    /// Name used in JSON output: `lower`, `upper` or `equal`.
    pub fn as_str(self) -> &'static str {
        match self {
            Side::Lower => "lower",
            Side::Upper => "upper",
            Side::Equal => "equal",
        }
    }

    /// Whether `lam` is a correctly signed multiplier for this side, up to `tol`.
    pub fn sign_ok(self, lam: f64, tol: f64) -> bool {
        match self {
            Side::Lower => lam >= -tol,
            Side::Upper => lam <= tol,
            Side::Equal => true,
        }
    }
}

/// How the loop treats multipliers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Classical primal active set: at a full step, the row with the most
    /// wrongly signed multiplier leaves the working set. The answer satisfies
    /// the KKT conditions.
    #[default]
    Exact,
    /// The paper's choice: rows are only ever added within a solve. The
    /// answer is feasible and possibly slightly sub-optimal.
    AddOnly,
}

/// How a solve ended. Every status but [`Status::Infeasible`],
/// [`Status::Unbounded`] and [`Status::NumericalFailure`] comes with a
/// feasible point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Status {
    /// A full step was taken and, in exact mode, every multiplier has the
    /// right sign: the KKT point. In add-only mode: the paper's answer (the
    /// minimiser on its working set, feasible, possibly sub-optimal).
    Optimal,
    /// The iteration limit stopped the solve; the current iterate is feasible.
    IterationLimit,
    /// The time budget stopped the solve; the current iterate is feasible.
    TimeLimit,
    /// The constraints admit no point (reported by phase 1).
    Infeasible,
    /// The objective has no lower bound on the feasible set (a semidefinite
    /// `H`, dense front end): a direction `d` with `H d = 0`, `g'd < 0`
    /// that every row allows was found. No answer: the point is empty.
    Unbounded,
    /// Magnitudes beyond double precision produced a NaN, or (dense front
    /// end) the answer failed its end-of-solve certificate: a point that
    /// violates a row, or an exact-mode optimum whose KKT conditions do not
    /// hold, beyond the tolerance of [`Settings::feas_tol`], even after a
    /// refinement step, or phase 1 broke down without a verdict. No
    /// answer: the point is empty.
    NumericalFailure,
}

impl Status {
    /// Name used in JSON output.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Optimal => "optimal",
            Status::IterationLimit | Status::TimeLimit => "iteration_limit",
            Status::Infeasible => "infeasible",
            Status::Unbounded => "unbounded",
            Status::NumericalFailure => "numerical_failure",
        }
    }
}

/// Settings of one solve: one flat struct, every field documented.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Exact (KKT) or add-only (the paper).
    pub mode: Mode,
    /// Stop after this many iterations (one iteration = one solve of eq. 21
    /// and one step). `None`: a generous internal guard against cycling,
    /// `10 (m + capacity) + 100`. The dense front end applies it to the main
    /// phase; its phase 1 has its own guard. From a start phase 1 could not
    /// certify feasible, a limited run that ends without a feasible answer
    /// is followed by one without the limit, counted as phase 1 (see
    /// [`crate::Solution::phase1_iterations`]).
    pub max_iter: Option<usize>,
    /// Stop once this much time has passed since the solve began.
    pub time_budget: Option<Duration>,
    /// Primal tolerance: a start may violate a row by this much (scaled by
    /// `1 + |M_j v0|`), and a working row within it of its bound counts as
    /// reached. The dense front end ([`crate::QpSolver`]) checks a given
    /// start, and certifies every answer, in x-space at `10 feas_tol`
    /// relative to `||a||_{H^-1} + |b| + sum_j |a_j x_j|` for a row `a x`
    /// with bound `b`; an answer that fails is [`Status::NumericalFailure`].
    pub feas_tol: f64,
    /// Dual tolerance: in exact mode a multiplier of the wrong sign is
    /// accepted when its term `|lam_r| ||M_r||` is below this times the
    /// gradient `||v* + p||` (or `1e-3` of the sum of the terms, if larger).
    /// Relative, so invariant to the scaling of rows and of the problem.
    pub dual_tol: f64,
    /// Bulk join, for warm starts in exact mode: at the first blocked step
    /// of a solve, up to this many more rows join the working set with the
    /// blocking row: those the full step would have carried past a bound,
    /// smallest step first, as pending rows (not yet at their bound). The
    /// wrongly signed ones among them at the new working set's minimiser
    /// then leave again, most wrongly signed first, by solves of eq. 21
    /// alone (no pass over the rows, not counted as iterations), before the
    /// next step. The answer is the same KKT point (the end test is
    /// unchanged). A start near the answer that a disturbance moved (the
    /// walking push) then takes one step where it took one step per joining
    /// row; from a cold start the guess is poor and costs more than it
    /// saves. `0` (the default) turns it off; add-only mode ignores it.
    pub bulk_join: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            mode: Mode::Exact,
            max_iter: None,
            time_budget: None,
            feas_tol: 1e-9,
            dual_tol: 1e-9,
            bulk_join: 0,
        }
    }
}

/// What a solve reports, besides the state left in the [`Workspace`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outcome {
    /// How the solve ended.
    pub status: Status,
    /// Iterations taken (solves of eq. 21 followed by a step).
    pub iterations: usize,
}

/// The data of one LDP in constraint space. All slices have length `m`.
#[derive(Debug, Clone, Copy)]
pub struct Ldp<'a> {
    /// `c = -M p`: the row values at the unconstrained minimiser `v = -p`.
    pub c: &'a [f64],
    /// Lower bounds (`-inf` allowed).
    pub lb: &'a [f64],
    /// Upper bounds (`+inf` allowed); `lb == ub` is an equality.
    pub ub: &'a [f64],
}

/// Why the loop refused to start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StartError {
    /// Slice lengths do not match the backend's row count.
    Dimension {
        /// Which argument.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length it must have.
        expected: usize,
    },
    /// The start point violates a row by more than the tolerance.
    InfeasibleStart {
        /// The row.
        row: usize,
        /// By how much.
        violation: f64,
    },
    /// A warm-start row names a row that does not exist or a side whose
    /// bound is infinite.
    BadWarmRow {
        /// The row.
        row: usize,
    },
}

impl std::fmt::Display for StartError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StartError::Dimension {
                what,
                got,
                expected,
            } => {
                write!(f, "{what} has length {got}, expected {expected}")
            }
            StartError::InfeasibleStart { row, violation } => {
                write!(f, "start point violates row {row} by {violation:e}")
            }
            StartError::BadWarmRow { row } => write!(
                f,
                "warm-start row {row} does not exist or is held at an infinite bound"
            ),
        }
    }
}

impl std::error::Error for StartError {}

/// The point reached, as a combination the problem can map back:
/// `v = theta0 * v0 - (1 - theta0) * p + M' mu`.
#[derive(Debug, Clone, Copy)]
pub struct PrimalCombination<'a> {
    /// Weight of the start point `v0`.
    pub theta0: f64,
    /// Row weights, length `m` (zero outside the rows ever held).
    pub mu: &'a [f64],
}

/// Scratch and state of the solver loop, sized once for `m` rows and a
/// working set of at most `capacity` rows. [`Workspace::solve`] allocates
/// nothing.
#[derive(Debug, Clone)]
pub struct Workspace {
    m: usize,
    /// `s = M v` for every row.
    s: Vec<f64>,
    /// `M d` for every row, then scratch.
    md: Vec<f64>,
    /// Scratch of the ratio test: each row's step to its bound.
    ratio: Vec<f64>,
    /// `INFINITY` for rows that cannot block (working or ignored), else 0:
    /// the ratio test's mask, as a float so that its pass vectorises.
    blocked: Vec<f64>,
    /// Sides of the working rows, parallel to the backend's `working_rows`.
    sides: Vec<Side>,
    /// Working rows not yet at their bound (warm-start rows until the point
    /// reaches them). Every other working row is held exactly at its bound.
    pending: Vec<bool>,
    /// Position in the working set of each row, or `usize::MAX`.
    pos: Vec<usize>,
    rhs: Vec<f64>,
    lam: Vec<f64>,
    /// Rows refused as dependent at a point where nothing was pending; they
    /// sit out the ratio test until the next removal.
    ignored: Vec<bool>,
    n_ignored: usize,
    /// Point combination.
    theta0: f64,
    mu: Vec<f64>,
    touched: Vec<usize>,
    is_touched: Vec<bool>,
    /// Working rows with sides and multipliers, filled at the end.
    active: Vec<ActiveRow>,
    /// Direction components below this are rounding.
    noise: f64,
    /// Scratch of the bulk join: `(step length, row)` of its candidates.
    order: Vec<(f64, usize)>,
    /// See [`Workspace::set_keep_factor`].
    keep_factor: bool,
    /// Scratch of the warm start with `keep_factor`: each warm row's
    /// first position in the warm set, else `NOT_IN_W`.
    warm_at: Vec<usize>,
    /// The largest working set, and whether the buffers above are sized
    /// for `m` rows and it ([`Workspace::deferred`] leaves them empty
    /// until the first solve).
    capacity: usize,
    sized: bool,
}

/// A row of the final working set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveRow {
    /// Row index in `0..m`.
    pub row: usize,
    /// The side it is held at.
    pub side: Side,
    /// Its multiplier from the last solve of eq. 21.
    pub multiplier: f64,
}

const NOT_IN_W: usize = usize::MAX;

/// `wrong = WRONG_SIGN[side as usize] * lam` is positive for a wrongly
/// signed multiplier: a lower side wants `lam >= 0`, an upper `lam <= 0`
/// (an equality either: its entry is not used).
const WRONG_SIGN: [f64; 3] = [-1.0, 1.0, 0.0];
const _: () =
    assert!(Side::Lower as usize == 0 && Side::Upper as usize == 1 && Side::Equal as usize == 2);

/// What became of a blocking row.
enum Joined {
    /// The working set changed: the row joined, or working rows not yet at
    /// their bounds were dropped for it.
    Changed,
    /// It was dependent on rows at their bounds: it sits out until the
    /// next removal; the working set is unchanged.
    Ignored,
}

impl Workspace {
    /// A workspace for `m` rows and working sets of at most `capacity` rows.
    pub fn new(m: usize, capacity: usize) -> Self {
        let mut ws = Self::deferred(m, capacity);
        ws.size_buffers();
        ws
    }

    /// [`Workspace::new`] with the loop's buffers made by its first solve
    /// (a solve allocates then, once): for a solver built for one solve,
    /// whose answer may come without a run of the loop (the unconstrained
    /// minimiser or the dual phase 1's optimum, adopted with
    /// [`Workspace::adopt_optimum`]).
    pub(crate) fn deferred(m: usize, capacity: usize) -> Self {
        Workspace {
            m,
            s: Vec::new(),
            md: Vec::new(),
            ratio: Vec::new(),
            blocked: Vec::new(),
            sides: Vec::new(),
            pending: Vec::new(),
            pos: Vec::new(),
            rhs: Vec::new(),
            lam: Vec::new(),
            ignored: Vec::new(),
            n_ignored: 0,
            theta0: 1.0,
            mu: Vec::new(),
            touched: Vec::new(),
            is_touched: Vec::new(),
            active: Vec::new(),
            noise: 0.0,
            order: Vec::new(),
            keep_factor: false,
            warm_at: Vec::new(),
            capacity,
            sized: false,
        }
    }

    /// The loop's buffers for `m` rows and `capacity` working rows, if
    /// they are not there yet. Until then none of them holds anything to
    /// reset (the reported rows of an adopted optimum are not in them).
    fn size_buffers(&mut self) {
        if self.sized {
            return;
        }
        let (m, capacity) = (self.m, self.capacity);
        self.s = filled(0.0, m);
        self.md = filled(0.0, m);
        self.ratio = filled(0.0, m);
        self.blocked = filled(0.0, m);
        self.sides
            .reserve_exact(capacity.saturating_sub(self.sides.len()));
        self.pending = filled(false, m);
        self.pos = filled(NOT_IN_W, m);
        self.rhs = filled(0.0, capacity);
        self.lam = filled(0.0, capacity);
        self.ignored = filled(false, m);
        self.mu = filled(0.0, m);
        self.touched.reserve_exact(m);
        self.is_touched = filled(false, m);
        self.active
            .reserve_exact(capacity.saturating_sub(self.active.len()));
        self.order.reserve_exact(m);
        self.warm_at = filled(NOT_IN_W, m);
        self.sized = true;
    }

    /// With `on`, [`Workspace::solve`] keeps what the backend's factor
    /// already holds of the warm set: the longest leading run of its
    /// working rows that are all warm rows (all of them after a dual phase
    /// 1 on the same backend; in MPC, the rows a shifted working set
    /// shares with the last one). Those rows stay factored and join first,
    /// the backend's other rows leave, and the remaining warm rows are
    /// factored in after them, in their order. The same working set as
    /// without it (up to which of two dependent rows is set aside), by
    /// other updates of the factor (so not bit-identical). The backend
    /// must hold the rows of the same matrix as the last solve. Off by
    /// default.
    pub fn set_keep_factor(&mut self, on: bool) {
        self.keep_factor = on;
    }

    /// Number of rows this workspace was sized for.
    pub fn num_rows(&self) -> usize {
        self.m
    }

    /// `s = M v` at the point reached.
    pub fn row_values(&self) -> &[f64] {
        &self.s
    }

    /// Take the optimum of another method on the same backend as this
    /// workspace's last solve, as [`Workspace::active`] and
    /// [`Workspace::point`] report it: the point is the caller's start
    /// `v0` itself (`theta0 = 1`, no row weights), the working set `rows`
    /// at their sides with multipliers `lam`, in the backend's order
    /// (`backend_rows`, which must hold the same rows: false, and nothing
    /// changed, when not). The next solve starts afresh as after any
    /// other.
    pub(crate) fn adopt_optimum(
        &mut self,
        backend_rows: &[usize],
        rows: &[(usize, Side)],
        lam: &[f64],
    ) -> bool {
        let same = rows.len() == backend_rows.len()
            && lam.len() >= rows.len()
            && rows
                .iter()
                .zip(backend_rows)
                .all(|(a, &b)| a.0 == b && b < self.m);
        if !same {
            return false;
        }
        self.forget_rows();
        self.clear_point();
        for (&(row, side), &multiplier) in rows.iter().zip(lam) {
            self.sides.push(side);
            self.active.push(ActiveRow {
                row,
                side,
                multiplier,
            });
        }
        true
    }

    /// The final working set, in the order rows joined, with multipliers.
    pub fn active(&self) -> &[ActiveRow] {
        &self.active
    }

    /// The point reached, as a combination of start, unconstrained minimiser
    /// and rows.
    pub fn point(&self) -> PrimalCombination<'_> {
        PrimalCombination {
            theta0: self.theta0,
            mu: &self.mu,
        }
    }

    /// Solve the LDP from the feasible start `s0 = M v0` and the warm-start
    /// working set `warm` (may be empty; the start need not lie on it).
    ///
    /// Warm rows that are linearly dependent on earlier ones are skipped;
    /// duplicates are skipped. Returns how the solve ended; the point, the
    /// working set and the multipliers stay in the workspace.
    ///
    /// The loop's passes over the rows are compiled for the baseline and
    /// with AVX2, the AVX2 copy running where the CPU has it (bit-identical
    /// results, see [`crate::simd`]).
    pub fn solve<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &mut B,
        ldp: &Ldp<'_>,
        s0: &[f64],
        warm: &[(usize, Side)],
        settings: &Settings,
    ) -> Result<Outcome, StartError> {
        self.run(backend, ldp, Some(s0), warm, settings)
    }

    /// Solve the LDP from the minimiser on the warm-start working set's
    /// rows, when that point satisfies every row: the loop's first
    /// iteration, its direction from the unconstrained minimiser `s = c`,
    /// is then the start, and no start point is needed (what a dual
    /// active-set solver's warm start does, with the primal loop
    /// continuing from there).
    ///
    /// When the minimiser on the warm rows violates a row by more than the
    /// tolerance, the solve refuses with
    /// [`StartError::InfeasibleStart`], naming the first such row and by
    /// how much. No working set is reported then ([`Workspace::active`] is
    /// empty, [`Workspace::row_values`] hold no answer), and the backend
    /// holds the factor of the warm rows, so that a [`Workspace::solve`]
    /// with the same warm set and [`Workspace::set_keep_factor`] keeps it.
    /// Otherwise the outcome
    /// is that of [`Workspace::solve`], the first iteration included in
    /// its count; that iteration is taken whatever the limits of
    /// `settings` (without it there is no feasible point to report).
    pub fn solve_from_set<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &mut B,
        ldp: &Ldp<'_>,
        warm: &[(usize, Side)],
        settings: &Settings,
    ) -> Result<Outcome, StartError> {
        self.run(backend, ldp, None, warm, settings)
    }

    /// [`Workspace::solve`] from `Some(s0)`, [`Workspace::solve_from_set`]
    /// from `None`: the loop's copy for this CPU.
    #[inline(always)]
    pub(crate) fn run<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &mut B,
        ldp: &Ldp<'_>,
        s0: Option<&[f64]>,
        warm: &[(usize, Side)],
        settings: &Settings,
    ) -> Result<Outcome, StartError> {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::avx2_enabled() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            return unsafe { self.solve_avx2(backend, ldp, s0, warm, settings) };
        }
        self.solve_body(backend, ldp, s0, warm, settings)
    }

    /// [`Workspace::solve`] compiled with AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn solve_avx2<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &mut B,
        ldp: &Ldp<'_>,
        s0: Option<&[f64]>,
        warm: &[(usize, Side)],
        settings: &Settings,
    ) -> Result<Outcome, StartError> {
        self.solve_body(backend, ldp, s0, warm, settings)
    }

    /// The loop itself (one body for both copies of [`Workspace::solve`]).
    #[inline(always)]
    fn solve_body<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &mut B,
        ldp: &Ldp<'_>,
        s0: Option<&[f64]>,
        warm: &[(usize, Side)],
        settings: &Settings,
    ) -> Result<Outcome, StartError> {
        let started = settings.time_budget.map(|_| Instant::now());
        let m = self.m;
        self.size_buffers();
        check_len("backend rows", backend.num_rows(), m)?;
        check_len("c", ldp.c.len(), m)?;
        check_len("lb", ldp.lb.len(), m)?;
        check_len("ub", ldp.ub.len(), m)?;
        let tol = settings.feas_tol;
        // From the warm set's minimiser: the first direction starts at the
        // unconstrained minimiser `s = c`, and its full step is the start.
        let from_set = s0.is_none();
        match s0 {
            Some(s0) => {
                check_len("s0", s0.len(), m)?;
                self.s[..m].copy_from_slice(&s0[..m]);
                if let Some((row, violation)) = first_outside(&self.s[..m], ldp, tol) {
                    return Err(StartError::InfeasibleStart { row, violation });
                }
            }
            None => self.s[..m].copy_from_slice(&ldp.c[..m]),
        }
        for &(row, side) in warm {
            let ok = row < m
                && match side {
                    Side::Lower => ldp.lb[row].is_finite(),
                    Side::Upper => ldp.ub[row].is_finite(),
                    Side::Equal => ldp.lb[row].is_finite() && ldp.lb[row] == ldp.ub[row],
                };
            if !ok {
                return Err(StartError::BadWarmRow { row });
            }
        }

        // Reset state: only what the last solve set.
        self.forget_rows();
        // With `keep_factor`, the longest leading run of the backend's rows
        // that are all warm rows stays factored (the factor of a leading
        // run of rows is the leading block of the factor), the rest leave.
        let mut kept = 0;
        if self.keep_factor {
            for (q, &(row, _)) in warm.iter().enumerate() {
                if self.warm_at[row] == NOT_IN_W {
                    self.warm_at[row] = q;
                }
            }
            let rows = backend.working_rows();
            while kept < rows.len() && self.warm_at[rows[kept]] != NOT_IN_W {
                kept += 1;
            }
            if self.removal_is_cheaper(rows, kept) {
                for p in (kept..rows.len()).rev() {
                    if self.warm_at[backend.working_rows()[p]] == NOT_IN_W {
                        backend.remove(p);
                    }
                }
                kept = backend.working_rows().len();
            } else {
                backend.truncate(kept);
            }
        }
        if kept == 0 {
            backend.clear();
        }
        self.clear_point();

        // Warm start: the rows kept factored (at the sides the warm set
        // names), then the other warm rows factored in (at most m_a^3/3
        // flops).
        for p in 0..kept {
            let row = backend.working_rows()[p];
            let side = warm[self.warm_at[row]].1;
            self.join_warm(ldp, row, side, tol);
        }
        if self.keep_factor {
            for &(row, _) in warm {
                self.warm_at[row] = NOT_IN_W;
            }
        }
        for &(row, side) in warm {
            if self.pos[row] != NOT_IN_W {
                continue;
            }
            if backend.add(row).is_ok() {
                self.join_warm(ldp, row, side, tol);
            }
        }

        let max_iter = settings
            .max_iter
            .unwrap_or(10 * (m + backend.capacity()) + 100);

        let mut iterations = 0usize;
        // After a refused row the working set is unchanged, and so is v*:
        // the remaining direction is (1 - alpha) of the last one.
        let mut reuse_direction = false;
        let mut last_blocked = false;
        // Bulk join still to do (at most once per solve).
        let mut bulk = settings.bulk_join > 0 && settings.mode == Mode::Exact;
        let status = loop {
            // The start from the warm set's minimiser takes its first
            // iteration whatever the limits: it is what finds the point.
            let first_from_set = from_set && iterations == 0;
            if !reuse_direction && !first_from_set {
                if iterations >= max_iter {
                    break Status::IterationLimit;
                }
                if let (Some(budget), Some(t0)) = (settings.time_budget, started) {
                    if t0.elapsed() >= budget {
                        break Status::TimeLimit;
                    }
                }
            }
            let k = self.sides.len();

            // (1) Multipliers (21) and direction (20, 25), in row space.
            // When a full step is likely (not right after a blocked step),
            // the same pass checks whether anything could stop it and writes
            // its row values.
            let mut certain_full = false;
            if !reuse_direction {
                certain_full = self.compute_direction(backend, ldp, !last_blocked);
                iterations += 1;
                if first_from_set {
                    // The full step's row values (in `ratio`) are the
                    // minimiser on the warm rows: the start, if every row
                    // holds there.
                    let full = &self.ratio[..m];
                    if let Some((row, violation)) = first_outside(full, ldp, tol) {
                        self.release_warm(backend);
                        return Err(StartError::InfeasibleStart { row, violation });
                    }
                    certain_full = true;
                }
            }
            reuse_direction = false;

            // (2) Step length by the ratio test (26), unless the check
            // found no row that could block.
            let (alpha, blocking, stepped) = if certain_full {
                std::mem::swap(&mut self.s, &mut self.ratio);
                (1.0, None, true)
            } else {
                let (alpha, blocking) = self.ratio_test(ldp);
                (alpha, blocking, false)
            };
            last_blocked = blocking.is_some();

            // (4) Step (24): s <- s + alpha M d (unless the full-step check
            // already did it), and the point combination.
            self.take_step(backend, ldp, alpha, k, stepped);

            if let Some((j, side)) = blocking {
                // (3) A row blocks: it joins the working set at its bound.
                self.s[j] = bound(ldp, j, side);
                match self.add_blocking(backend, j, side) {
                    Joined::Changed => {
                        if bulk && self.pos[j] != NOT_IN_W {
                            bulk = false;
                            self.bulk_join(backend, ldp, j, settings.bulk_join, settings.dual_tol);
                        }
                    }
                    Joined::Ignored => {
                        let keep = 1.0 - alpha;
                        self.md.iter_mut().for_each(|x| *x *= keep);
                        reuse_direction = true;
                    }
                }
                continue;
            }

            // Full step: the working rows are at their bounds.
            for (p, &r) in backend.working_rows().iter().enumerate() {
                self.s[r] = bound(ldp, r, self.sides[p]);
                self.pending[r] = false;
            }
            if settings.mode == Mode::AddOnly {
                break Status::Optimal;
            }
            match self.most_wrong_multiplier(backend, 0, k, settings.dual_tol) {
                None => break Status::Optimal,
                Some(p) => self.remove_at(backend, p),
            }
        };

        // Report the working set with the multipliers of the last solve.
        // After a blocked last step they belong to the previous set: solve
        // once more so that the multipliers match the rows reported.
        let k = self.sides.len();
        if status != Status::Optimal && k > 0 {
            for (p, &r) in backend.working_rows().iter().enumerate() {
                self.rhs[p] = bound(ldp, r, self.sides[p]) - ldp.c[r];
            }
            backend.solve(&self.rhs[..k], &mut self.lam[..k]);
        }
        for (p, &r) in backend.working_rows().iter().enumerate() {
            self.active.push(ActiveRow {
                row: r,
                side: self.sides[p],
                multiplier: self.lam[p],
            });
        }
        Ok(Outcome { status, iterations })
    }

    /// Whether taking the backend's rows that are not warm rows out of the
    /// factor one by one (from the last; each removal at position `p` of
    /// `k` rows costs about `(k - p)^2` plane rotations) is cheaper than
    /// truncating it to the leading run of `kept` warm rows and appending
    /// the warm rows after it again (an append at size `i` costs about
    /// `i^2 / 2` multiply-adds). A rotation weighs `REMOVAL_WEIGHT`
    /// multiply-adds (timed on the shipped MPC examples: with removal
    /// always, the ticks with 15 to 23 rows ran 4-7 % slower, those with
    /// 29 and 30 rows 6-16 % faster).
    fn removal_is_cheaper(&self, rows: &[usize], kept: usize) -> bool {
        let (mut k, mut removal, mut append) = (rows.len(), 0usize, 0usize);
        let mut size = kept;
        for (p, &r) in rows.iter().enumerate().skip(kept).rev() {
            if self.warm_at[r] == NOT_IN_W {
                removal += (k - p) * (k - p);
                k -= 1;
            }
        }
        for &r in &rows[kept..] {
            if self.warm_at[r] != NOT_IN_W {
                append += size * size / 2;
                size += 1;
            }
        }
        REMOVAL_WEIGHT * removal < append
    }

    /// Undo what joining the warm rows set (the working set is not
    /// reported): the rows leave the workspace's state, the backend keeps
    /// their factor.
    fn release_warm<B: RangeSpace + ?Sized>(&mut self, backend: &B) {
        for &r in backend.working_rows() {
            self.pos[r] = NOT_IN_W;
            self.blocked[r] = 0.0;
            self.pending[r] = false;
        }
        self.sides.clear();
    }

    /// After [`Workspace::solve_from_set`] refused its start: the row its
    /// minimiser on the warm rows violates most, by distance in the LDP's
    /// units (rows are normalised), and the side it violates (`Equal` for
    /// an equality): the row a dual active-set step would add. `None`
    /// when no row is beyond `tol` there. After any other outcome the
    /// answer names a row of no meaning.
    pub(crate) fn most_violated_at_refusal(
        &self,
        lb: &[f64],
        ub: &[f64],
        tol: f64,
    ) -> Option<(usize, Side)> {
        let m = self.m;
        let (full, lb, ub) = (&self.ratio[..m], &lb[..m], &ub[..m]);
        let mut best = None;
        let mut worst = 0.0;
        for j in 0..m {
            if !outside(full[j], lb[j], ub[j], tol) {
                continue;
            }
            let (viol, side) = if full[j] < lb[j] {
                (lb[j] - full[j], Side::Lower)
            } else {
                (full[j] - ub[j], Side::Upper)
            };
            if viol > worst {
                worst = viol;
                best = Some((j, if lb[j] == ub[j] { Side::Equal } else { side }));
            }
        }
        best
    }

    /// Warm row `row`, just appended to the backend's working set, at
    /// `side`: held at its bound if the start is on it, else pending.
    #[inline(always)]
    fn join_warm(&mut self, ldp: &Ldp<'_>, row: usize, side: Side, tol: f64) {
        let side = normalise_side(side, ldp.lb[row], ldp.ub[row]);
        self.pos[row] = self.sides.len();
        self.blocked[row] = f64::INFINITY;
        self.sides.push(side);
        let b = bound(ldp, row, side);
        if (self.s[row] - b).abs() <= tol * (1.0 + b.abs()) {
            self.s[row] = b;
        } else {
            self.pending[row] = true;
        }
    }

    /// Solve (21) for `lam` and fill `md = c + G[:, W] lam - s` (eq. 20, 25).
    /// With `check`, also the full-step check ([`crate::backend::kernels::full_step`]):
    /// `true` when no row can stop a full step, whose row values are then
    /// in `ratio`.
    #[inline(always)]
    fn compute_direction<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &mut B,
        ldp: &Ldp<'_>,
        check: bool,
    ) -> bool {
        let k = self.sides.len();
        for (p, &r) in backend.working_rows().iter().enumerate() {
            // b_W + M_W p = b_W - c_W
            self.rhs[p] = bound(ldp, r, self.sides[p]) - ldp.c[r];
        }
        let m = self.m;
        let (c, s) = (&ldp.c[..m], &self.s[..m]);
        let check = check.then(|| FullStep {
            lb: &ldp.lb[..m],
            ub: &ldp.ub[..m],
            blocked: &self.blocked[..m],
            full: &mut self.ratio[..m],
        });
        let md = &mut self.md[..m];
        let (big, may_block) = if k > 0 {
            backend.solve(&self.rhs[..k], &mut self.lam[..k]);
            backend.direction(&self.lam[..k], c, s, check, md)
        } else {
            md.iter_mut().for_each(|x| *x = 0.0);
            finish_direction(md, c, s, check)
        };
        // md_j is a difference of numbers of size `big`: below this it is
        // rounding, and such a row cannot block.
        self.noise = 1e-12 * big;
        !may_block
    }

    /// The first row hit along `d` (26), with the side it hits. Rows already
    /// past a bound by rounding count as being on it.
    ///
    /// Compare `gap <= alpha d` and divide only for a candidate. A row
    /// already past its bound by rounding gives alpha = 0. Among rows
    /// blocking at the same alpha (a degenerate vertex) the one with the
    /// largest `|M_j d|` joins: the best-conditioned choice. That is the
    /// sequential scan [`Scan`]; it runs only over the rows whose step
    /// is within a relative `1e-12` of the smallest, which a branch-free pass
    /// that vectorises finds first. Rows farther away can never be the last
    /// one the scan takes (each of them, if taken, leaves a step larger than
    /// a later candidate's), so the answer is the full scan's.
    #[inline(always)]
    fn ratio_test(&mut self, ldp: &Ldp<'_>) -> (f64, Option<(usize, Side)>) {
        let thr = self.noise.max(f64::MIN_POSITIVE);
        let m = self.m;
        let (lb, ub) = (&ldp.lb[..m], &ldp.ub[..m]);
        let (md, s, blocked, ratio) = (
            &self.md[..m],
            &self.s[..m],
            &self.blocked[..m],
            &mut self.ratio[..m],
        );
        // Pass 1 (branch-free, explicit vectors where the CPU has AVX2):
        // each row's step to the bound it moves to if it is a candidate for
        // a full step (INFINITY otherwise), and the smallest.
        let amin = step_lengths(md, s, lb, ub, blocked, thr, ratio);
        if amin == f64::INFINITY {
            return (1.0, None);
        }
        let cut = amin * (1.0 + 1e-12);
        // The rows within the cut, looked for four at a time (one branch per
        // four rows; usually a single row passes), scanned in order.
        let mut scan = Scan::new(thr);
        let full = m - m % 4;
        let mut j0 = 0;
        while j0 < full {
            let r = &ratio[j0..j0 + 4];
            if (r[0] <= cut) | (r[1] <= cut) | (r[2] <= cut) | (r[3] <= cut) {
                for j in j0..j0 + 4 {
                    if ratio[j] <= cut {
                        scan.row(j, md, s, lb, ub);
                    }
                }
            }
            j0 += 4;
        }
        for j in full..m {
            if ratio[j] <= cut {
                scan.row(j, md, s, lb, ub);
            }
        }
        let (alpha, blocking) = (scan.alpha, scan.blocking);
        (
            alpha,
            blocking.map(|(j, side)| (j, normalise_side(side, ldp.lb[j], ldp.ub[j]))),
        )
    }

    #[inline(always)]
    fn take_step<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &B,
        ldp: &Ldp<'_>,
        alpha: f64,
        k: usize,
        stepped: bool,
    ) {
        if !stepped {
            for j in 0..self.m {
                self.s[j] += alpha * self.md[j];
            }
        }
        // Working rows at their bound stay there exactly: along d they move
        // by rounding only, which would otherwise accumulate.
        for (p, &r) in backend.working_rows()[..k].iter().enumerate() {
            if !self.pending[r] {
                self.s[r] = bound(ldp, r, self.sides[p]);
            }
        }
        // v <- (1 - alpha) v + alpha (-p + M_W' lam)
        let keep = 1.0 - alpha;
        self.theta0 *= keep;
        for &r in &self.touched {
            self.mu[r] *= keep;
        }
        for (p, &r) in backend.working_rows()[..k].iter().enumerate() {
            if !self.is_touched[r] {
                self.is_touched[r] = true;
                self.touched.push(r);
            }
            self.mu[r] += alpha * self.lam[p];
        }
    }

    /// Append the blocking row; if it is dependent on the working set, drop
    /// the working rows not yet at their bounds (only a warm start has them)
    /// and try again, else let it sit out until the next removal.
    fn add_blocking<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &mut B,
        j: usize,
        side: Side,
    ) -> Joined {
        if backend.add(j).is_ok() {
            self.pos[j] = self.sides.len();
            self.blocked[j] = f64::INFINITY;
            self.sides.push(side);
            return Joined::Changed;
        }
        let mut dropped = false;
        let mut p = self.sides.len();
        while p > 0 {
            p -= 1;
            let r = backend.working_rows()[p];
            if self.pending[r] {
                self.remove_at(backend, p);
                dropped = true;
            }
        }
        // Every working row is now at its bound, so a row dependent on them
        // would not move along d: it blocked, so it is independent enough.
        let joined = backend.add(j).is_ok() || backend.add_relaxed(j).is_ok();
        if joined {
            self.pos[j] = self.sides.len();
            self.blocked[j] = f64::INFINITY;
            self.sides.push(side);
        } else {
            self.ignored[j] = true;
            self.blocked[j] = f64::INFINITY;
            self.n_ignored += 1;
        }
        if dropped || joined {
            Joined::Changed
        } else {
            Joined::Ignored
        }
    }

    /// [`Settings::bulk_join`] after row `j` blocked and joined: the other
    /// rows with a finite step length in this iteration's ratio test (a
    /// full step carries them past a bound), at most `count`, smallest step
    /// first, join as pending rows; then, solve by solve, the most wrongly
    /// signed of them leaves until none is.
    fn bulk_join<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &mut B,
        ldp: &Ldp<'_>,
        j: usize,
        count: usize,
        dual_tol: f64,
    ) {
        self.order.clear();
        for r in 0..self.m {
            // Working and ignored rows have an infinite step.
            if r != j && self.ratio[r] != f64::INFINITY {
                self.order.push((self.ratio[r], r));
            }
        }
        // In place, no allocation.
        self.order
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let first = self.sides.len();
        for &(_, r) in self.order.iter().take(count) {
            let side = if self.md[r] > 0.0 {
                Side::Upper
            } else {
                Side::Lower
            };
            if backend.add(r).is_ok() {
                self.pos[r] = self.sides.len();
                self.blocked[r] = f64::INFINITY;
                self.sides.push(normalise_side(side, ldp.lb[r], ldp.ub[r]));
                self.pending[r] = true;
            }
        }
        while self.sides.len() > first {
            let k = self.sides.len();
            for (p, &r) in backend.working_rows().iter().enumerate() {
                self.rhs[p] = bound(ldp, r, self.sides[p]) - ldp.c[r];
            }
            backend.solve(&self.rhs[..k], &mut self.lam[..k]);
            match self.most_wrong_multiplier(backend, first, k, dual_tol) {
                None => break,
                Some(p) => self.remove_at(backend, p),
            }
        }
    }

    /// Position in `from..k` of the working row whose multiplier is most
    /// wrongly signed, beyond the tolerance.
    ///
    /// A multiplier is weighed by its row's norm, `|lam_r| ||M_r||` (what it
    /// contributes to the gradient `v* + p = M_W' lam`), and judged against
    /// the gradient itself, `||v* + p|| = sqrt(lam' (b_W - c_W))`, not
    /// against the largest multiplier: when large terms of `M_W' lam`
    /// cancel (rows of scale 1e10 beside rows of scale 1), a multiplier
    /// small beside the largest can still be worth a large part of the
    /// objective. So that rounding in such a cancellation is not read as a
    /// sign, the scale is at least `1e-3` of the sum of the terms. The
    /// `k` working rows' `rhs` and `lam` must be those of one solve.
    fn most_wrong_multiplier<B: RangeSpace + ?Sized>(
        &self,
        backend: &B,
        from: usize,
        k: usize,
        dual_tol: f64,
    ) -> Option<usize> {
        let (lam, rhs) = (&self.lam[..k], &self.rhs[..k]);
        // Usually every sign is right: then no row norm is needed.
        let any_wrong = lam[from..]
            .iter()
            .zip(&self.sides[from..k])
            .fold(false, |a, (&l, &side)| {
                a | ((WRONG_SIGN[side as usize] * l > 0.0) & (side != Side::Equal))
            });
        if !any_wrong {
            return None;
        }
        // One pass: the scales, and the most wrongly signed term in
        // `from..k` (compare-and-selects: a NaN never wins; equalities
        // never), judged at the end.
        let rows = &backend.working_rows()[..k];
        let (mut gross, mut net2) = (0.0f64, 0.0f64);
        let (mut worst, mut worst_val) = (usize::MAX, 0.0f64);
        for (p, ((&l, &b), (&r, &side))) in lam
            .iter()
            .zip(rhs)
            .zip(rows.iter().zip(&self.sides[..k]))
            .enumerate()
        {
            let norm = backend.row_norm2(r).sqrt();
            gross += l.abs() * norm;
            net2 += l * b;
            let wrong = WRONG_SIGN[side as usize] * l * norm;
            let better = (wrong > worst_val) & (side != Side::Equal) & (p >= from);
            worst_val = if better { wrong } else { worst_val };
            worst = if better { p } else { worst };
        }
        // `net2` is `||v* + p||^2` up to rounding (it may come out
        // negative, or NaN on overflow: then the gross scale stands).
        let net = if net2 > 0.0 { net2.sqrt() } else { 0.0 };
        let scale = fmax(fmax(net, 1e-3 * gross), f64::MIN_POSITIVE);
        (worst != usize::MAX && worst_val > dual_tol * scale).then_some(worst)
    }

    /// The per-row marks of the last solve's working rows (position,
    /// blocking mask, pending) back to those of a row outside the set.
    fn forget_rows(&mut self) {
        if !self.sized {
            return;
        }
        for a in &self.active {
            self.pos[a.row] = NOT_IN_W;
            self.blocked[a.row] = 0.0;
            self.pending[a.row] = false;
        }
    }

    /// The point back to the start (`theta0 = 1`, no row weights), no row
    /// ignored, no sides and no reported rows; after [`Workspace::forget_rows`].
    fn clear_point(&mut self) {
        self.sides.clear();
        self.clear_ignored();
        for &r in &self.touched {
            self.mu[r] = 0.0;
            self.is_touched[r] = false;
        }
        self.touched.clear();
        self.theta0 = 1.0;
        self.active.clear();
    }

    fn clear_ignored(&mut self) {
        if self.n_ignored > 0 {
            self.ignored.iter_mut().for_each(|x| *x = false);
            for (b, &p) in self.blocked.iter_mut().zip(&self.pos) {
                *b = if p == NOT_IN_W { 0.0 } else { f64::INFINITY };
            }
            self.n_ignored = 0;
        }
    }

    fn remove_at<B: RangeSpace + ?Sized>(&mut self, backend: &mut B, p: usize) {
        let r = backend.working_rows()[p];
        backend.remove(p);
        self.sides.remove(p);
        self.pos[r] = NOT_IN_W;
        self.blocked[r] = 0.0;
        self.pending[r] = false;
        for (q, &row) in backend.working_rows().iter().enumerate().skip(p) {
            self.pos[row] = q;
        }
        // Dependence may have changed: every row may block again.
        self.clear_ignored();
    }
}

/// One row's step length for [`step_lengths`]: `max(gap / d, 0)` if the
/// row moves toward a bound (`|d| > thr`) within a full step and may block
/// (`blocked == 0`), else `INFINITY`. Written as the compare-and-selects the
/// AVX2 copy does, so that both give the same bits.
#[inline(always)]
fn step_length(d: f64, sj: f64, lb: f64, ub: f64, blocked: f64, thr: f64) -> f64 {
    let (up, down) = (d > thr, d < -thr);
    let gap = if up { ub - sj } else { lb - sj };
    let within = (up & (gap <= d)) | (down & (gap >= d));
    let q = gap / d;
    let q = if q > 0.0 { q } else { 0.0 };
    let r = if within { q } else { f64::INFINITY };
    if blocked > r {
        blocked
    } else {
        r
    }
}

/// Fill `ratio` with [`step_length`] of every row and return the smallest
/// (`INFINITY` if no row blocks a full step). The values are never NaN, so
/// the minimum does not depend on the order it is taken in.
#[inline]
fn step_lengths(
    md: &[f64],
    s: &[f64],
    lb: &[f64],
    ub: &[f64],
    blocked: &[f64],
    thr: f64,
    ratio: &mut [f64],
) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2_enabled() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        return unsafe { step_lengths_avx2(md, s, lb, ub, blocked, thr, ratio) };
    }
    let m = md.len();
    let (s, lb, ub, blocked, ratio) = (&s[..m], &lb[..m], &ub[..m], &blocked[..m], &mut ratio[..m]);
    let mut amin = f64::INFINITY;
    for j in 0..m {
        let r = step_length(md[j], s[j], lb[j], ub[j], blocked[j], thr);
        ratio[j] = r;
        amin = if r < amin { r } else { amin };
    }
    amin
}

/// [`step_lengths`] four rows at a time with AVX2: the same IEEE operations
/// and selects lane by lane (`max_pd(a, b)` is `a > b ? a : b`, `min_pd(a,
/// b)` is `a < b ? a : b`, ordered compares are false on NaN, as in Rust).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn step_lengths_avx2(
    md: &[f64],
    s: &[f64],
    lb: &[f64],
    ub: &[f64],
    blocked: &[f64],
    thr: f64,
    ratio: &mut [f64],
) -> f64 {
    use std::arch::x86_64::*;
    let m = md.len();
    let (s, lb, ub, blocked, ratio) = (&s[..m], &lb[..m], &ub[..m], &blocked[..m], &mut ratio[..m]);
    let full = m - m % 4;
    let mut acc = _mm256_set1_pd(f64::INFINITY);
    let (thr_v, mthr_v) = (_mm256_set1_pd(thr), _mm256_set1_pd(-thr));
    let (zero, inf) = (_mm256_setzero_pd(), _mm256_set1_pd(f64::INFINITY));
    let mut j = 0;
    while j < full {
        // SAFETY: j + 4 <= m for every slice (all cut to m above).
        unsafe {
            let d = _mm256_loadu_pd(md.as_ptr().add(j));
            let sv = _mm256_loadu_pd(s.as_ptr().add(j));
            let lbv = _mm256_loadu_pd(lb.as_ptr().add(j));
            let ubv = _mm256_loadu_pd(ub.as_ptr().add(j));
            let bl = _mm256_loadu_pd(blocked.as_ptr().add(j));
            let up = _mm256_cmp_pd::<_CMP_GT_OQ>(d, thr_v);
            let down = _mm256_cmp_pd::<_CMP_LT_OQ>(d, mthr_v);
            let gap = _mm256_blendv_pd(_mm256_sub_pd(lbv, sv), _mm256_sub_pd(ubv, sv), up);
            let within = _mm256_or_pd(
                _mm256_and_pd(up, _mm256_cmp_pd::<_CMP_LE_OQ>(gap, d)),
                _mm256_and_pd(down, _mm256_cmp_pd::<_CMP_GE_OQ>(gap, d)),
            );
            // Most rows are not within a full step of a bound: divide only
            // for four rows of which one is.
            let r = if _mm256_movemask_pd(within) == 0 {
                inf
            } else {
                let q = _mm256_max_pd(_mm256_div_pd(gap, d), zero);
                _mm256_max_pd(bl, _mm256_blendv_pd(inf, q, within))
            };
            _mm256_storeu_pd(ratio.as_mut_ptr().add(j), r);
            acc = _mm256_min_pd(r, acc);
        }
        j += 4;
    }
    let mut lanes = [0.0f64; 4];
    // SAFETY: four lanes into a four-element array.
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), acc) };
    let mut amin = lanes
        .iter()
        .fold(f64::INFINITY, |a, &x| if x < a { x } else { a });
    for j in full..m {
        let r = step_length(md[j], s[j], lb[j], ub[j], blocked[j], thr);
        ratio[j] = r;
        amin = if r < amin { r } else { amin };
    }
    amin
}

/// The sequential ratio scan (26), fed the rows in increasing order (all
/// free to join: not working, not ignored).
struct Scan {
    thr: f64,
    alpha: f64,
    best: f64,
    blocking: Option<(usize, Side)>,
}

impl Scan {
    #[inline(always)]
    fn new(thr: f64) -> Self {
        Scan {
            thr,
            alpha: 1.0,
            best: 0.0,
            blocking: None,
        }
    }

    #[inline(always)]
    fn row(&mut self, j: usize, md: &[f64], s: &[f64], lb: &[f64], ub: &[f64]) {
        let dj = md[j];
        if dj > self.thr {
            let gap = ub[j] - s[j];
            if gap <= self.alpha * dj {
                let a = (gap / dj).max(0.0);
                if a < self.alpha || dj > self.best {
                    self.alpha = a;
                    self.best = dj;
                    self.blocking = Some((j, Side::Upper));
                }
            }
        } else if dj < -self.thr {
            let gap = lb[j] - s[j];
            if gap >= self.alpha * dj {
                let a = (gap / dj).max(0.0);
                if a < self.alpha || -dj > self.best {
                    self.alpha = a;
                    self.best = -dj;
                    self.blocking = Some((j, Side::Lower));
                }
            }
        }
    }
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), StartError> {
    if got == expected {
        Ok(())
    } else {
        Err(StartError::Dimension {
            what,
            got,
            expected,
        })
    }
}

/// The side a warm-start row named at `side` is held at, for bounds `lb`,
/// `ub`: an equality is held as one whatever side is named, `Equal` on a
/// row that is not an equality means its lower bound; `None` when the bound
/// of that side is infinite (the row cannot be held).
pub(crate) fn warm_side(side: Side, lb: f64, ub: f64) -> Option<Side> {
    let side = match side {
        _ if lb == ub => Side::Equal,
        Side::Equal => Side::Lower,
        side => side,
    };
    let finite = match side {
        Side::Lower | Side::Equal => lb.is_finite(),
        Side::Upper => ub.is_finite(),
    };
    finite.then_some(side)
}

fn normalise_side(side: Side, lb: f64, ub: f64) -> Side {
    if lb == ub {
        Side::Equal
    } else {
        side
    }
}

/// The bound row `j` is held at on `side`.
#[inline]
pub(crate) fn bound(ldp: &Ldp<'_>, j: usize, side: Side) -> f64 {
    match side {
        Side::Lower | Side::Equal => ldp.lb[j],
        Side::Upper => ldp.ub[j],
    }
}

/// Multiply-adds one plane rotation of a removal from the factor weighs
/// against an append's (see `Workspace::removal_is_cheaper`).
const REMOVAL_WEIGHT: usize = 3;

/// Whether `v` (row values) is outside row `j`'s bounds by more than the
/// start's tolerance `tol (1 + |v|)` (NaN is outside).
#[inline(always)]
fn outside(v: f64, lb: f64, ub: f64, tol: f64) -> bool {
    let t = tol * (1.0 + v.abs());
    !((v >= lb - t) & (v <= ub + t))
}

/// The first row of `s` outside its bounds (see [`outside`]), with its
/// violation (NaN for a NaN value). One branch-free pass first: only a
/// refusal looks for the row.
#[inline(always)]
fn first_outside(s: &[f64], ldp: &Ldp<'_>, tol: f64) -> Option<(usize, f64)> {
    let m = s.len();
    let (lb, ub) = (&ldp.lb[..m], &ldp.ub[..m]);
    let mut bad = 0u64;
    for j in 0..m {
        bad += outside(s[j], lb[j], ub[j], tol) as u64;
    }
    if bad == 0 {
        return None;
    }
    let j = (0..m).find(|&j| outside(s[j], lb[j], ub[j], tol))?;
    let viol = (lb[j] - s[j]).max(s[j] - ub[j]);
    Some((j, if viol.is_nan() { f64::NAN } else { viol }))
}
