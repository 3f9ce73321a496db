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

use crate::backend::RangeSpace;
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

/// How a solve ended. Every status but [`Status::Infeasible`] and
/// [`Status::NumericalFailure`] comes with a feasible point.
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
    /// phase; its phase 1 has its own guard.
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
    /// Dual tolerance, relative to the largest multiplier: a multiplier of
    /// the wrong sign smaller than this is accepted in exact mode.
    pub dual_tol: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            mode: Mode::Exact,
            max_iter: None,
            time_budget: None,
            feas_tol: 1e-9,
            dual_tol: 1e-9,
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
        Workspace {
            m,
            s: vec![0.0; m],
            md: vec![0.0; m],
            sides: Vec::with_capacity(capacity),
            pending: vec![false; m],
            pos: vec![NOT_IN_W; m],
            rhs: vec![0.0; capacity],
            lam: vec![0.0; capacity],
            ignored: vec![false; m],
            n_ignored: 0,
            theta0: 1.0,
            mu: vec![0.0; m],
            touched: Vec::with_capacity(m),
            is_touched: vec![false; m],
            active: Vec::with_capacity(capacity),
            noise: 0.0,
        }
    }

    /// Number of rows this workspace was sized for.
    pub fn num_rows(&self) -> usize {
        self.m
    }

    /// `s = M v` at the point reached.
    pub fn row_values(&self) -> &[f64] {
        &self.s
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
    pub fn solve<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &mut B,
        ldp: &Ldp<'_>,
        s0: &[f64],
        warm: &[(usize, Side)],
        settings: &Settings,
    ) -> Result<Outcome, StartError> {
        let started = settings.time_budget.map(|_| Instant::now());
        let m = self.m;
        check_len("backend rows", backend.num_rows(), m)?;
        check_len("c", ldp.c.len(), m)?;
        check_len("lb", ldp.lb.len(), m)?;
        check_len("ub", ldp.ub.len(), m)?;
        check_len("s0", s0.len(), m)?;
        let tol = settings.feas_tol;
        // One branch-free pass: start feasibility, the copy of s0, and the
        // problem scale (for the noise floor of direction components).
        // Only a refused start takes a second pass, to name the row.
        let mut ok = true;
        {
            let (lb, ub, s) = (&ldp.lb[..m], &ldp.ub[..m], &mut self.s[..m]);
            let s0 = &s0[..m];
            for j in 0..m {
                let v = s0[j];
                let t = tol * (1.0 + v.abs());
                ok &= (v >= lb[j] - t) & (v <= ub[j] + t);
                s[j] = v;
            }
        }
        if !ok {
            for j in 0..m {
                let v = s0[j];
                let t = tol * (1.0 + v.abs());
                if !((v >= ldp.lb[j] - t) & (v <= ldp.ub[j] + t)) {
                    let viol = (ldp.lb[j] - v).max(v - ldp.ub[j]);
                    return Err(StartError::InfeasibleStart {
                        row: j,
                        violation: if viol.is_nan() { f64::NAN } else { viol },
                    });
                }
            }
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
        for a in &self.active {
            self.pos[a.row] = NOT_IN_W;
            self.pending[a.row] = false;
        }
        backend.clear();
        self.sides.clear();
        self.clear_ignored();
        for &r in &self.touched {
            self.mu[r] = 0.0;
            self.is_touched[r] = false;
        }
        self.touched.clear();
        self.theta0 = 1.0;
        self.active.clear();

        // Warm start: factor the initial working set (at most m_a^3/3 flops).
        for &(row, side) in warm {
            if self.pos[row] != NOT_IN_W {
                continue;
            }
            let side = normalise_side(side, ldp.lb[row], ldp.ub[row]);
            if backend.add(row).is_ok() {
                self.pos[row] = self.sides.len();
                self.sides.push(side);
                let b = bound(ldp, row, side);
                if (self.s[row] - b).abs() <= tol * (1.0 + b.abs()) {
                    self.s[row] = b;
                } else {
                    self.pending[row] = true;
                }
            }
        }

        let max_iter = settings
            .max_iter
            .unwrap_or(10 * (m + backend.capacity()) + 100);

        let mut iterations = 0usize;
        // After a refused row the working set is unchanged, and so is v*:
        // the remaining direction is (1 - alpha) of the last one.
        let mut reuse_direction = false;
        let status = loop {
            if !reuse_direction {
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
            if !reuse_direction {
                self.compute_direction(backend, ldp);
                iterations += 1;
            }
            reuse_direction = false;

            // (2) Step length by the ratio test (26).
            let (alpha, blocking) = self.ratio_test(ldp);

            // (4) Step (24): s <- s + alpha M d, and the point combination.
            self.take_step(backend, ldp, alpha, k);

            if let Some((j, side)) = blocking {
                // (3) A row blocks: it joins the working set at its bound.
                self.s[j] = bound(ldp, j, side);
                match self.add_blocking(backend, j, side) {
                    Joined::Changed => {}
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
            match self.most_wrong_multiplier(k, settings.dual_tol) {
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

    /// Solve (21) for `lam` and fill `md = c + G[:, W] lam - s` (eq. 20, 25).
    fn compute_direction<B: RangeSpace + ?Sized>(&mut self, backend: &mut B, ldp: &Ldp<'_>) {
        let k = self.sides.len();
        for (p, &r) in backend.working_rows().iter().enumerate() {
            // b_W + M_W p = b_W - c_W
            self.rhs[p] = bound(ldp, r, self.sides[p]) - ldp.c[r];
        }
        if k > 0 {
            backend.solve(&self.rhs[..k], &mut self.lam[..k]);
            backend.gram_times(&self.lam[..k], &mut self.md);
        } else {
            self.md.iter_mut().for_each(|x| *x = 0.0);
        }
        let m = self.m;
        let (md, c, s) = (&mut self.md[..m], &ldp.c[..m], &self.s[..m]);
        // big = max |G[:, W] lam|, |c|, |s| over the rows, four independent
        // accumulators so that the pass vectorises.
        let (mut a0, mut a1, mut a2, mut a3) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let mut md4 = md.chunks_exact_mut(4);
        let (mut c4, mut s4) = (c.chunks_exact(4), s.chunks_exact(4));
        for ((d, c), s) in (&mut md4).zip(&mut c4).zip(&mut s4) {
            a0 = fmax(fmax(fmax(a0, d[0].abs()), c[0].abs()), s[0].abs());
            a1 = fmax(fmax(fmax(a1, d[1].abs()), c[1].abs()), s[1].abs());
            a2 = fmax(fmax(fmax(a2, d[2].abs()), c[2].abs()), s[2].abs());
            a3 = fmax(fmax(fmax(a3, d[3].abs()), c[3].abs()), s[3].abs());
            d[0] += c[0] - s[0];
            d[1] += c[1] - s[1];
            d[2] += c[2] - s[2];
            d[3] += c[3] - s[3];
        }
        for ((d, c), s) in md4
            .into_remainder()
            .iter_mut()
            .zip(c4.remainder())
            .zip(s4.remainder())
        {
            a0 = fmax(fmax(fmax(a0, d.abs()), c.abs()), s.abs());
            *d += c - s;
        }
        let big = a0.max(a1).max(a2).max(a3);
        // md_j is a difference of numbers of size `big`: below this it is
        // rounding, and such a row cannot block.
        self.noise = 1e-12 * big;
    }

    /// The first row hit along `d` (26), with the side it hits. Rows already
    /// past a bound by rounding count as being on it.
    fn ratio_test(&self, ldp: &Ldp<'_>) -> (f64, Option<(usize, Side)>) {
        let thr = self.noise.max(f64::MIN_POSITIVE);
        let mut alpha = 1.0;
        let mut blocking: Option<(usize, Side)> = None;
        let m = self.m;
        let (md, s, pos, ign) = (
            &self.md[..m],
            &self.s[..m],
            &self.pos[..m],
            &self.ignored[..m],
        );
        let (lb, ub) = (&ldp.lb[..m], &ldp.ub[..m]);
        // Compare gap <= alpha * d and divide only for a candidate. A row
        // already past its bound by rounding gives alpha = 0. Among rows
        // blocking at the same alpha (a degenerate vertex) the one with the
        // largest |M_j d| joins: the best-conditioned choice.
        let mut best = 0.0f64;
        for j in 0..m {
            let dj = md[j];
            if dj > thr {
                let gap = ub[j] - s[j];
                if gap <= alpha * dj && pos[j] == NOT_IN_W && !ign[j] {
                    let a = (gap / dj).max(0.0);
                    if a < alpha || dj > best {
                        alpha = a;
                        best = dj;
                        blocking = Some((j, Side::Upper));
                    }
                }
            } else if dj < -thr {
                let gap = lb[j] - s[j];
                if gap >= alpha * dj && pos[j] == NOT_IN_W && !ign[j] {
                    let a = (gap / dj).max(0.0);
                    if a < alpha || -dj > best {
                        alpha = a;
                        best = -dj;
                        blocking = Some((j, Side::Lower));
                    }
                }
            }
        }
        (
            alpha,
            blocking.map(|(j, side)| (j, normalise_side(side, ldp.lb[j], ldp.ub[j]))),
        )
    }

    fn take_step<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &B,
        ldp: &Ldp<'_>,
        alpha: f64,
        k: usize,
    ) {
        for j in 0..self.m {
            self.s[j] += alpha * self.md[j];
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
            self.sides.push(side);
        } else {
            self.ignored[j] = true;
            self.n_ignored += 1;
        }
        if dropped || joined {
            Joined::Changed
        } else {
            Joined::Ignored
        }
    }

    /// Position of the working row whose multiplier is most wrongly signed,
    /// beyond the tolerance relative to the largest multiplier.
    fn most_wrong_multiplier(&self, k: usize, dual_tol: f64) -> Option<usize> {
        let scale = self.lam[..k].iter().fold(1.0f64, |a, &x| a.max(x.abs()));
        let tol = dual_tol * scale;
        let mut worst = None;
        let mut worst_val = tol;
        for p in 0..k {
            let wrong = match self.sides[p] {
                Side::Lower => -self.lam[p],
                Side::Upper => self.lam[p],
                Side::Equal => continue,
            };
            if wrong > worst_val {
                worst_val = wrong;
                worst = Some(p);
            }
        }
        worst
    }

    fn clear_ignored(&mut self) {
        if self.n_ignored > 0 {
            self.ignored.iter_mut().for_each(|x| *x = false);
            self.n_ignored = 0;
        }
    }

    fn remove_at<B: RangeSpace + ?Sized>(&mut self, backend: &mut B, p: usize) {
        let r = backend.working_rows()[p];
        backend.remove(p);
        self.sides.remove(p);
        self.pos[r] = NOT_IN_W;
        self.pending[r] = false;
        for (q, &row) in backend.working_rows().iter().enumerate().skip(p) {
            self.pos[row] = q;
        }
        // Dependence may have changed: every row may block again.
        self.clear_ignored();
    }
}

/// `max(a, b)` as one compare-and-select (no NaN handling: a NaN `b` is
/// skipped, which is what a noise floor wants).
#[inline(always)]
fn fmax(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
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

fn normalise_side(side: Side, lb: f64, ub: f64) -> Side {
    if lb == ub {
        Side::Equal
    } else {
        side
    }
}

#[inline]
fn bound(ldp: &Ldp<'_>, j: usize, side: Side) -> f64 {
    match side {
        Side::Lower | Side::Equal => ldp.lb[j],
        Side::Upper => ldp.ub[j],
    }
}
