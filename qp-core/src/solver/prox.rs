//! The proximal-point outer iterations for a semidefinite or
//! ill-conditioned `H` (the change of variable then factors `H + reg I`):
//! the subproblems centred at the last answer, the final refinement from
//! `x`, and the test for an objective unbounded below.

use crate::active_set::{Mode, Outcome, Status};
use crate::backend::{dot, dot_and_abs, max_abs};
use crate::problem::objective_with;

use super::{QpSolver, P};

/// Proximal subproblems at most per solve (semidefinite `H`); a solve that
/// needs more ends [`Status::IterationLimit`] with its feasible point.
const MAX_PROX: usize = 10_000;

/// Every `STALL_WINDOW` proximal subproblems the KKT residual must have
/// shrunk below `STALL_RATIO` times what it was: else the solve stops,
/// [`Status::IterationLimit`] with its feasible point.
const STALL_WINDOW: usize = 100;
const STALL_RATIO: f64 = 0.9;

impl QpSolver {
    /// [`QpSolver::refresh_cost`] for a new proximal centre; its `g` was
    /// accepted, so only a centre beyond double precision can overflow:
    /// then the solve that follows reports a numerical failure.
    pub(super) fn refresh_prox_cost(&mut self) {
        if self.refresh_cost().is_err() {
            self.pv.get_mut(P).iter_mut().for_each(|x| *x = f64::NAN);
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
    pub(super) fn prox_iterate(&mut self) {
        if self.map.reg == 0.0 {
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
            let floor = 1e3 * f64::EPSILON * (gtop + self.map.reg * max_abs(x));
            let residual = self.map.reg * step;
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
    pub(super) fn refine_from_x(&mut self) {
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
        self.map.v_of_x(&self.sol.x, &mut self.v);
        self.refine(k);
        let out = Outcome {
            status: self.sol.status,
            iterations: self.sol.iterations,
        };
        self.finish(out);
        let kkt = self.settings.mode == Mode::Exact;
        if !self.certify(kkt) {
            // Back to the answer as it was (the multipliers less the step).
            let [_, acc, step, ..] = self.scratch.parts_mut();
            for p in 0..k {
                acc[p] -= step[p];
            }
            self.map.v_of_x(&self.prox_d, &mut self.v);
            self.finish(out);
            self.sol.x.copy_from_slice(&self.prox_d);
            self.sol.objective = objective_with(&self.h, &self.g, &self.sol.x, &mut self.v);
        }
    }

    /// Whether the last proximal step `d` (in `prox_d`) shows the QP to be
    /// unbounded below: `H d = 0` up to the rounding of the product, `g'd <
    /// 0` and every row allows `d` (`a d <= 0` where `a x` has a finite upper
    /// bound, `>= 0` where it has a finite lower one), those up to `1e-7`
    /// relative. Then `f(x + t d)` falls linearly in `t` along a feasible
    /// ray. `O(n^2 + n m)`.
    pub(super) fn unbounded_direction(&self) -> bool {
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
        for (i, &r) in self.map.ldp_to_out.iter().enumerate() {
            let (t, sabs) = dot_and_abs(self.map.xrows.row(i), d);
            if gap(t, sabs.max(1e-14 * dn), self.lb_out[r], self.ub_out[r]) {
                return false;
            }
        }
        true
    }
}
