//! The main-loop driver: one run of the primal loop
//! ([`crate::active_set::Workspace::solve`]) from a prepared start, the
//! answer formed from its point and mapped back to the QP (with one step of
//! iterative refinement on the working set), restarts when an optimum
//! fails the certificate on a row, the retry without the iteration limit
//! from an uncertified start, and the Gram-Schmidt fallback of the
//! Cholesky backends.

use crate::active_set::{Ldp, Mode, Outcome, Side, StartError, Status};
use crate::backend::{dot_and_abs, rows_dot_at};
use crate::problem::objective_with;

use super::dispatch::Backend;
use super::{
    ActiveConstraint, BackendKind, QpSolver, CERT_V, NONE, P, REFINE_D, ROW_LB, ROW_UB, V0,
};

/// Restarts of the main loop when its optimum fails the certificate on a
/// row (see `QpSolver::run_main_checked`).
const MAX_RESTARTS: usize = 2;

impl QpSolver {
    /// The primal loop from the feasible point `x0` and the warm set in
    /// `warm`: `v0 = L' x0`, `s0 = M v0` from `x0` directly (within the
    /// tolerance of a bound: held at it). A numerical failure on a Cholesky
    /// backend is tried once more on the Gram-Schmidt fallback, from the
    /// same start (and the warm set of the last attempt). False when the
    /// loop refused the start (nothing solved).
    /// `measured`: `s0` already holds `M v0` (from the start check).
    pub(super) fn run_from_point(&mut self, x0: &[f64], measured: bool) -> bool {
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

    /// The primal loop from the minimiser on the warm rows in `warm`, when
    /// that satisfies every row ([`crate::active_set::Workspace::solve_from_set`]):
    /// no start point is needed: `Ok(true)`. `Err`, with nothing solved
    /// (the backend keeps the warm rows' factor), when it does not; `Ok(false)`
    /// when the loop from it ends in a numerical failure (the caller's
    /// other start then decides either way).
    pub(super) fn run_from_set(&mut self) -> Result<bool, StartError> {
        self.start_uncertified = false;
        self.v0_of_x = false;
        self.run_main_from(false)?;
        Ok(self.sol.status != Status::NumericalFailure)
    }

    /// Run `f` with the Gram-Schmidt fallback as the backend, if the backend
    /// is a Cholesky one (which factors the Gram matrix `M_W M_W'` and so
    /// squares the conditioning of near-dependent working rows; QR of
    /// `M_W'` does not). Built (allocating) the first time it is needed.
    pub(super) fn on_fallback(&mut self, f: impl FnOnce(&mut Self)) {
        if matches!(self.backend, Backend::GramSchmidt(_)) {
            return;
        }
        let gs = match self.fallback.take() {
            Some(b) => b,
            None => Backend::new(BackendKind::GramSchmidt, self.backend.rows().clone()),
        };
        let primary = std::mem::replace(&mut self.backend, gs);
        f(self);
        self.fallback = Some(std::mem::replace(&mut self.backend, primary));
    }

    /// The main loop from the start in `v0`, `s0` and `warm`.
    ///
    /// A start that phase 1 could not certify (rows independent only near
    /// double precision: `polish_start` left it missing a row) is not
    /// feasible, and neither are the loop's iterates until the rows it
    /// misses join the working set: an iteration limit could then only end
    /// in a numerical failure. So when such a start's limited run ends
    /// without a certified answer, the loop runs once more from the same
    /// start without the limit. Both runs count as phase 1: they are what
    /// found the first feasible point, which is the answer, so the main
    /// phase reports no iterations of its own and `iterations <= max_iter`
    /// holds. A start that phase 1 certified, the usual case, keeps the
    /// limit exactly.
    ///
    /// From an uncertified start every run factors its warm set afresh
    /// (the backend is cleared first): on rows independent only near
    /// double precision, which rows a factor sets aside as dependent
    /// depends on how it was reached.
    pub(super) fn run_main(&mut self) {
        let retry = self.start_uncertified && self.settings.max_iter.is_some();
        if retry {
            self.start_warm.clear();
            self.start_warm.extend_from_slice(&self.warm);
        }
        if self.start_uncertified {
            self.backend.clear();
        }
        self.run_main_once();
        if retry && self.sol.status == Status::NumericalFailure {
            let limited = self.settings.max_iter.take();
            let spent = self.sol.iterations;
            self.warm.clear();
            self.warm.extend_from_slice(&self.start_warm);
            self.backend.clear();
            self.run_main_once();
            self.settings.max_iter = limited;
            if self.sol.status == Status::NumericalFailure {
                // No answer either way: the failure stands, its iterations
                // those of the limited run, the retry's spent in phase 1.
                self.sol.phase1_iterations += self.sol.iterations;
                self.sol.iterations = spent;
            } else {
                self.sol.phase1_iterations += spent + self.sol.iterations;
                self.sol.iterations = 0;
            }
        }
    }

    /// [`QpSolver::run_main_checked`], a refused start turned into a
    /// numerical failure.
    pub(super) fn run_main_once(&mut self) {
        // The start came from v0 = -p or phase 1, clamped into the bounds:
        // the loop refuses it only if it holds a NaN, which magnitudes beyond
        // double precision produce.
        if self.run_main_checked().is_err() {
            self.sol.discard_as_failure();
            self.sol.iterations = 0;
        }
    }

    /// The loop from `s0` and `warm`, restarted (at most `MAX_RESTARTS`
    /// times, within the iteration limit) while an optimum fails the
    /// certificate on a row; what still fails is a numerical failure. The
    /// first run's refusal of the start is the error.
    pub(super) fn run_main_checked(&mut self) -> Result<(), StartError> {
        self.run_main_from(true)
    }

    /// [`QpSolver::run_main_checked`] from `s0` (`measured`), or from the
    /// minimiser on the warm rows ([`crate::active_set::Workspace::solve_from_set`]).
    fn run_main_from(&mut self, measured: bool) -> Result<(), StartError> {
        let mut settings = self.settings;
        let mut used = 0usize;
        for attempt in 0..=MAX_RESTARTS {
            let [c, lb, ub, s0] = self.row_data.parts();
            let ldp = Ldp { c, lb, ub };
            let s0 = measured.then_some(s0);
            let run = self
                .backend
                .run(&mut self.ws, &ldp, s0, &self.warm, &settings);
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
                self.map.out_to_ldp[row]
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
            let t = self.map.row_s_of_x(i, &self.sol.x);
            let (lb, ub) = (self.row_data.get(ROW_LB), self.row_data.get(ROW_UB));
            let side = if lb[i] == ub[i] {
                Side::Equal
            } else if t < lb[i] {
                Side::Lower
            } else if t > ub[i] {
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
            // Factored afresh in this order (the backend's factor holds
            // the others first).
            self.backend.clear();
        }
        self.sol.discard_as_failure();
        Ok(())
    }

    /// The answer from the loop's state: `v`, `x`, the solution, and its
    /// certificate (an optimum that fails gets one more refinement step from
    /// its own `x`). Whether it passed.
    pub(super) fn form_answer(&mut self, out: Outcome) -> bool {
        // v = theta0 v0 - (1 - theta0) p + M' mu ; x = L^-T v (v0 only
        // when it has a weight: never after a full step).
        if self.ws.point().theta0 != 0.0 {
            self.ensure_v0();
        }
        let pt = self.ws.point();
        super::map::point(
            self.backend.rows(),
            pt.theta0,
            self.pv.get(V0),
            self.pv.get(P),
            pt.mu,
            &mut self.v,
        );
        let k = self.ws.active().len();
        let optimal = out.status == Status::Optimal;
        self.scratch.get_mut(REFINE_D)[..k]
            .iter_mut()
            .for_each(|d| *d = 0.0);
        if optimal && k > 0 {
            self.refine(k);
        }
        self.finish(out);
        // The certificate: the answer is checked in x-space, where the user
        // reads it.
        let kkt = optimal && self.settings.mode == Mode::Exact;
        let mut ok = self.certify(kkt);
        if !ok && optimal && k > 0 {
            self.map.v_of_x(&self.sol.x, &mut self.v);
            self.refine(k);
            self.finish(out);
            ok = self.certify(kkt);
        }
        ok
    }

    /// `x = L^-T v` and the solution from the loop's outcome (multipliers
    /// corrected by the refinement when optimal). Overwrites `v` with `x`,
    /// and `cert_v` with `r = L'x`, which the certificate's stationarity
    /// test reads. The objective is `1/2 x'Hx + g'x` from `H` itself: the
    /// shorter `1/2 ||r||^2 + p'r` cancels where `|p| |r|` dwarfs the
    /// objective (a tiny or iteration-limited answer) and loses it.
    pub(super) fn finish(&mut self, out: Outcome) {
        self.map.x_of_v(&mut self.v);
        self.sol.x.clear();
        self.sol.x.extend_from_slice(&self.v);
        self.sol.status = out.status;
        self.sol.iterations = out.iterations;
        self.map.v_of_x(&self.sol.x, self.scratch.get_mut(CERT_V));
        // `v` is scratch from here on.
        self.sol.objective = objective_with(&self.h, &self.g, &self.sol.x, &mut self.v);
        self.sol.active.clear();
        for (p, a) in self.ws.active().iter().enumerate() {
            let lam = if out.status == Status::Optimal {
                a.multiplier + self.scratch.get(REFINE_D)[p]
            } else {
                a.multiplier
            };
            let row = self.map.ldp_to_out[a.row];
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
                multiplier: self.map.multiplier_out(a.row, lam),
            });
        }
    }

    /// One step of iterative refinement on the final working set: the point
    /// `v = -p + M_W' lam` loses digits when `|p|` is much larger than `|v|`;
    /// project it back onto the working rows, `v += M_W' d` with
    /// `(M_W M_W') d = b_W - M_W v`, and correct the multipliers by `d`
    /// (accumulated in `REFINE_D`).
    pub(super) fn refine(&mut self, k: usize) {
        // The backend holds the final working set, in the order of
        // `ws.active()`: its rows' values at `v` four rows at a time.
        let (m, rows) = (self.backend.rows(), self.backend.working_rows());
        debug_assert!(rows.iter().eq(self.ws.active().iter().map(|a| &a.row)));
        let [res, acc, step, ..] = self.scratch.parts_mut();
        let (lb, ub) = (self.row_data.get(ROW_LB), self.row_data.get(ROW_UB));
        rows_dot_at(m.as_slice(), &rows[..k], &self.v, &mut res[..k]);
        // Residuals within a few roundings of `b` and of the terms of
        // `M_i v`: `v` is on the rows to working precision (the residual
        // is the product's own rounding), and a step would move it by
        // rounding only. Then no step (`REFINE_T` zero). `|M_i v|` bounds
        // the terms' sum `sum_j |M_ij v_j|` from below; that sum, formed
        // only where `|M_i v|` is too small a scale, settles a row at
        // `b = 0` whose terms cancel.
        let mut on_rows = true;
        for (p, a) in self.ws.active().iter().enumerate() {
            let b = match a.side {
                Side::Lower | Side::Equal => lb[a.row],
                Side::Upper => ub[a.row],
            };
            let t = res[p];
            res[p] = b - t;
            let within = |scale: f64| res[p].abs() <= 8.0 * f64::EPSILON * (b.abs() + scale);
            on_rows = on_rows && (within(t.abs()) || within(dot_and_abs(m.row(a.row), &self.v).1));
        }
        if on_rows {
            step[..k].iter_mut().for_each(|t| *t = 0.0);
            return;
        }
        self.backend.solve_working(&res[..k], &mut step[..k]);
        let (m, rows) = (self.backend.rows(), self.backend.working_rows());
        m.add_t_rows(&rows[..k], &step[..k], &mut self.v);
        for (d, t) in acc[..k].iter_mut().zip(&step[..k]) {
            *d += t;
        }
    }
}
