//! Phase 1, finding a start for the main loop: the dual active-set method
//! on the main backend ([`QpSolver::phase1`]), the polish of a start that
//! misses the certificate, and the elastic phase 1 in x-space
//! ([`Phase1`], built the first time a solve needs it) that decides what
//! the dual leaves open.

use crate::active_set::{Ldp, Mode, Settings, Side, Workspace};
use crate::backend::{axpy, dot, max_abs, RowMatrix};
use crate::dual::DualStatus;
use crate::scratch::filled;

use super::dispatch::Backend;
use super::map::add_rows_t;
use super::{BackendKind, QpSolver, CERT_V, P, REFINE_R, ROW_C, ROW_LB, ROW_UB, V0};

/// How [`QpSolver::phase1`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Phase1End {
    /// A start in `v0`, `s0` and the warm set; `optimum`: the dual's
    /// optimum, which the backend holds factored (its multipliers in the
    /// dual workspace); `unchecked`: that optimum, not measured in x-space.
    Start { unchecked: bool, optimum: bool },
    /// The rows are infeasible (proven), after these iterations.
    Infeasible(usize),
    /// Phase 1 broke down: a numerical failure.
    Failed(usize),
    /// An infeasibility a Cholesky backend's dual could not certify,
    /// handed undecided to the Gram-Schmidt fallback.
    HandedOver(usize),
}

impl QpSolver {
    /// Phase 1: the dual method on the main backend (fast, and it ends at
    /// the optimum); when it gives no verdict, or to confirm an infeasible
    /// verdict, the elastic phase 1 in x-space. On success `v0`, `s0` and
    /// the warm set are ready for the main loop.
    ///
    /// The dual works to its tolerance in the LDP's units, and its optimum
    /// is the start. With `check`, that start is measured in x-space first
    /// (`O(n m)`) and replaced if it fails there (below). Without, it is
    /// taken as it is (`Start { unchecked: true }`): it is the answer when
    /// the end-of-solve certificate accepts it in x-space (no iteration of
    /// the main loop, which would end where it starts); else the main loop
    /// runs from it, and only when that answer fails too does
    /// `QpSolver::solve_cold` measure the start and, if it fails, run
    /// phase 1 again with the check (the dual is deterministic: the same
    /// start, then the same replacement as with `check` at once).
    pub(super) fn phase1(&mut self, tol: f64, check: bool) -> Phase1End {
        let [c, lb, ub, _] = self.row_data.parts();
        let ldp = Ldp { c, lb, ub };
        let guard = 10 * (c.len() + self.n) + 100;
        let (status, it) = self
            .backend
            .dual(&mut self.dual, &ldp, &self.hint, tol, guard);
        // The dual's verdict stands when its ray is a Farkas certificate in
        // x-space (see `infeasibility_certified`); only a verdict that is
        // not goes to the elastic problem.
        let wide =
            status == DualStatus::Infeasible && self.map.has_wide_entry(&self.lb_out, &self.ub_out);
        if status == DualStatus::Infeasible && !wide && self.infeasibility_certified() {
            return Phase1End::Infeasible(it);
        }
        // An infeasibility the Cholesky backends' dual cannot certify on
        // rows without wide entries: their factor of `M_W M_W'` squares the
        // conditioning of the working rows, which on an ill-conditioned LDP
        // (the proximal one of a semidefinite `H`, say) lets the dual
        // wander into a false verdict; the elastic problem and the main
        // loop on the same factor then fail too, after as many iterations
        // again. The whole solve goes to the Gram-Schmidt fallback instead
        // (`QpSolver::solve_cold_checked`), whose verdict then stands.
        if status == DualStatus::Infeasible
            && !wide
            && !matches!(self.backend, Backend::GramSchmidt(_))
        {
            return Phase1End::HandedOver(it);
        }
        if status == DualStatus::Optimal {
            // v0 = -p + M_W' lam over the dual's working set.
            let [p, v0] = self.pv.parts_mut();
            v0.iter_mut().zip(&*p).for_each(|(v, p)| *v = -p);
            self.v0_of_x = false;
            for (&(r, _), &l) in self.dual.warm.iter().zip(&self.dual.lam) {
                axpy(l, self.backend.rows().row(r), v0);
            }
            let [_, lb, ub, s0] = self.row_data.parts_mut();
            let s = self.dual.f.get(crate::dual::S);
            for i in 0..s0.len() {
                s0[i] = s[i].clamp(lb[i], ub[i]);
            }
            self.warm.clear();
            self.warm.extend_from_slice(&self.dual.warm);
            self.sol.phase1_iterations = it;
            if !check {
                return Phase1End::Start {
                    unchecked: true,
                    optimum: true,
                };
            }
            // The dual works to its tolerance in the LDP's units; the
            // answer is certified in x-space. A start that fails there
            // (an iteration-limited answer would inherit its violation)
            // is replaced by the elastic one, measured in x-space, if
            // that finds a start; else it is kept.
            let fails = self.start_fails_in_x();
            if fails {
                if let Some((it2, _)) = self.phase1_start(tol) {
                    self.sol.phase1_iterations += it2;
                } else {
                    self.sol.phase1_iterations += it;
                }
                // Neither start was certified: refine the one kept.
                self.polish_start();
            }
            return Phase1End::Start {
                unchecked: false,
                optimum: !fails,
            };
        }
        // Failed, or infeasible: the elastic problem decides (a feasible
        // point it finds overrules the dual's verdict).
        match self.phase1_start(tol) {
            None => {
                self.sol.phase1_iterations += it;
                self.polish_start();
                Phase1End::Start {
                    unchecked: false,
                    optimum: false,
                }
            }
            Some((it2, true)) => Phase1End::Infeasible(it + it2),
            Some((it2, false)) => Phase1End::Failed(it + it2),
        }
    }

    /// Whether the start in `v0` violates a row in x-space beyond the
    /// certificate's tolerance (`x = L^-T v0` into `v`, then a scan of the
    /// rows).
    pub(super) fn start_fails_in_x(&mut self) -> bool {
        self.ensure_v0();
        self.v.copy_from_slice(self.pv.get(V0));
        self.map.x_of_v(&mut self.v);
        self.worst_row(&self.v).1 > self.cert_tol()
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
    pub(super) fn polish_start(&mut self) {
        if !self.start_fails_in_x() {
            return;
        }
        self.start_uncertified = true;
        self.backend.clear();
        let cap = self.scratch.get(REFINE_R).len();
        let mut rows = std::mem::take(&mut self.polish);
        rows.clear();
        for i in 0..self.row_data.get(ROW_LB).len() {
            if rows.len() >= cap {
                break;
            }
            let t = dot(self.backend.rows().row(i), self.pv.get(V0));
            let (lo, hi) = (self.row_data.get(ROW_LB)[i], self.row_data.get(ROW_UB)[i]);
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
                self.scratch.get_mut(REFINE_R)[rows.len()] = b - t;
                rows.push((i, side));
            }
        }
        let k = rows.len();
        if k > 0 {
            let [res, _, step, saved, ..] = self.scratch.parts_mut();
            self.backend.solve_working(&res[..k], &mut step[..k]);
            // Keep the unrefined start in `saved` until the refined one
            // passes.
            let v0 = self.pv.get_mut(V0);
            saved.copy_from_slice(v0);
            for (p, &(r, _)) in rows.iter().enumerate() {
                axpy(step[p], self.backend.rows().row(r), v0);
            }
            self.v.copy_from_slice(v0);
            self.map.x_of_v(&mut self.v);
            if self.worst_row(&self.v).1 <= self.cert_tol() {
                self.start_uncertified = false;
                let [_, lb, ub, s0] = self.row_data.parts_mut();
                for i in 0..s0.len() {
                    s0[i] = dot(self.backend.rows().row(i), self.pv.get(V0)).clamp(lb[i], ub[i]);
                }
                self.warm.clear();
                self.warm.extend_from_slice(&rows);
            } else {
                self.pv
                    .get_mut(V0)
                    .copy_from_slice(self.scratch.get(CERT_V));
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
    pub(super) fn phase1_start(&mut self, tol: f64) -> Option<(usize, bool)> {
        let mt = self.row_data.get(ROW_C).len();
        if self.p1.c.len() != mt || self.p1.xc.len() != self.n {
            // A solver built for one solve makes it on first use.
            self.p1 = Phase1Data::new(self.n, mt);
        }
        let d = &mut self.p1;
        // x_u = L^-T (-p)
        d.xc.iter_mut()
            .zip(self.pv.get(P))
            .for_each(|(x, p)| *x = -p);
        self.map.x_of_v(&mut d.xc);
        let mut bmax = 0.0f64;
        for (i, &r) in self.map.ldp_to_out.iter().enumerate() {
            d.lb[i] = self.map.x_bound(i, self.lb_out[r]);
            d.ub[i] = self.map.x_bound(i, self.ub_out[r]);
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
        self.map.xrows.mul_vec(&d.xc, &mut d.c);
        let xrows = &self.map.xrows;
        let elastic = self
            .phase1
            .get_or_insert_with(|| Box::new(Phase1::new(xrows)));
        match elastic.find(&d.p, &d.c, &d.lb, &d.ub, tol) {
            // Through a wide entry (WIDE_ROW_RATIO) a row can be
            // satisfiable only far out (QPs feasible only at x = 1e10 and
            // beyond exist), beyond the multipliers the elastic penalty
            // reaches before its rounding dominates: failing to find a
            // point there is no proof. No verdict.
            Phase1Result::Infeasible { iterations } => Some((
                iterations,
                !self.map.has_wide_entry(&self.lb_out, &self.ub_out),
            )),
            Phase1Result::Undecided { iterations } => Some((iterations, false)),
            Phase1Result::Feasible { iterations } => {
                // x0 = x_c + xrows' mu; v0 = L' x0; s0 from x0 directly.
                let x0 = &mut self.v;
                x0.copy_from_slice(&d.xc);
                add_rows_t(&self.map.xrows, &elastic.mu, x0);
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
}

/// Phase-1 data of one QP, in x-space.
#[derive(Debug, Clone)]
pub(super) struct Phase1Data {
    /// The point the elastic problem pulls towards.
    xc: Vec<f64>,
    /// `p = -x_c`.
    p: Vec<f64>,
    /// `c = xrows x_c`.
    c: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
}

impl Phase1Data {
    /// Zeroed data for `n` variables and `mt` LDP rows.
    pub(super) fn new(n: usize, mt: usize) -> Self {
        Phase1Data {
            xc: filled(0.0, n),
            p: filled(0.0, n),
            c: filled(0.0, mt),
            lb: filled(0.0, mt),
            ub: filled(0.0, mt),
        }
    }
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
pub(super) struct Phase1 {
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
            backend: Backend::new(BackendKind::Cholesky, e.clone()),
            confirm: Backend::new(BackendKind::GramSchmidt, e),
            ws: Workspace::new(rows, cap),
            c: filled(0.0, rows),
            lb: filled(0.0, rows),
            ub: filled(0.0, rows),
            s0: filled(0.0, rows),
            mu: filled(0.0, mt),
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
            let out = match backend.run(&mut self.ws, &ldp, Some(&self.s0), warm_rows, &settings) {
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
