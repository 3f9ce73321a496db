//! The `clarabel` variant: the jerk-space QP ([`crate::jerk_qp`]) solved by
//! a generic interior-point method, the role QL plays in the paper.

use std::sync::Arc;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::cache::{check_state, MpcCache, State};
use crate::horizon::Horizon;
use crate::plan::PlanTable;
pub use crate::tick::ClarabelError;

/// The settings of every clarabel reference solve (the fixed-step and the
/// footstep variants): quiet, gap and feasibility tolerances 1e-10.
pub fn reference_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .expect("the builder's fields are all set")
}
use crate::tick::{Diagnostics, SolveError, TickOutput, TickSolver};

/// Relative dual threshold above which clarabel's multiplier marks a row active.
const ACTIVE_DUAL_TOL: f64 = 1e-6;

/// The walking MPC on clarabel: per tick, assemble the sparse QP (P constant,
/// A of the tick, two one-sided cones per double-sided row), set up and solve.
#[derive(Clone)]
pub struct ClarabelMpc {
    cache: Arc<MpcCache>,
    settings: DefaultSettings<f64>,
    p: CscMatrix<f64>,
    hz: Horizon,
    q: Vec<f64>,
    b: Vec<f64>,
    u: Vec<f64>,
    dual: Vec<f64>,
}

impl std::fmt::Debug for ClarabelMpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClarabelMpc").finish_non_exhaustive()
    }
}

impl ClarabelMpc {
    /// Tolerances tightened to 1e-10 so that ZMP violations stay at the
    /// 1e-9 level the other variants reach.
    pub fn new(cache: Arc<MpcCache>) -> Self {
        let n = cache.n;
        let nv = 2 * n;
        // Upper triangle of blockdiag(Q', Q'), column by column.
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        for col in 0..nv {
            let (ax, j) = (col / n, col % n);
            for i in 0..=j {
                rowval.push(ax * n + i);
                nzval.push(cache.q.row(i)[j]);
            }
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(nv, nv, colptr, rowval, nzval);
        let settings = reference_settings();
        ClarabelMpc {
            settings,
            p,
            hz: Horizon::new(n),
            q: vec![0.0; nv],
            b: vec![0.0; 4 * n],
            u: vec![0.0; nv],
            dual: vec![0.0; 2 * n],
            cache,
        }
    }

    /// Assemble and solve the QP of tick `tick`.
    pub fn solve(
        &mut self,
        table: &PlanTable,
        tick: usize,
        state: &State,
    ) -> Result<TickOutput, ClarabelError> {
        if let Err(e) = check_state(state) {
            return Err(ClarabelError::BadState {
                axis: e.axis,
                index: e.index,
                value: e.value,
            });
        }
        let cache = &*self.cache;
        let n = cache.n;
        let (nv, m) = (2 * n, 2 * n);
        self.hz.fill(cache, table, tick, state);
        for ax in 0..2 {
            cache.linear_term(
                &state[ax],
                &self.hz.center[ax],
                &mut self.q[ax * n..(ax + 1) * n],
            );
        }
        // Rows 0..m: A U <= ub; rows m..2m: -A U <= -lb.
        for r in 0..m {
            let (lo, hi) = self.hz.relative_bounds(r);
            self.b[r] = hi;
            self.b[m + r] = -lo;
        }
        // A column by column: column (ax, j) has P_zu[k, j] d_ax(r) on rows with k >= j.
        let mut colptr = Vec::with_capacity(nv + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for col in 0..nv {
            let (ax, j) = (col / n, col % n);
            let d = if ax == 0 { &self.hz.dx } else { &self.hz.dy };
            for sign in [1.0, -1.0] {
                let offset = if sign > 0.0 { 0 } else { m };
                for r in 2 * j..m {
                    let v = d[r] * cache.pred.zu.row(r / 2)[j];
                    if v != 0.0 {
                        rowval.push(offset + r);
                        nzval.push(sign * v);
                    }
                }
            }
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(2 * m, nv, colptr, rowval, nzval);
        let cones = [SupportedConeT::NonnegativeConeT(2 * m)];
        let mut solver =
            DefaultSolver::new(&self.p, &self.q, &a, &self.b, &cones, self.settings.clone())
                .map_err(|e| ClarabelError::Setup(e.to_string()))?;
        solver.solve();
        let sol = &solver.solution;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            s => return Err(ClarabelError::Status(format!("{s:?}"))),
        }
        self.u.copy_from_slice(&sol.x);
        // Multiplier of row r in the sign convention of qp-core: lower side
        // positive, upper side negative.
        let zmax = sol.z.iter().fold(0.0f64, |a, &z| a.max(z.abs()));
        // Relative to the largest multiplier, absolute below 1 (when nothing is
        // active every z is interior-point noise).
        let thr = ACTIVE_DUAL_TOL * zmax.max(1.0);
        let mut active = 0;
        for r in 0..m {
            self.dual[r] = sol.z[m + r] - sol.z[r];
            if sol.z[r] > thr || sol.z[m + r] > thr {
                active += 1;
            }
        }
        Ok(TickOutput {
            jerk: [self.u[0], self.u[n]],
            iterations: sol.iterations as usize,
            active,
            status: qp_core::active_set::Status::Optimal,
        })
    }

    /// Jerks of the last solution `[U_x; U_y]`.
    pub fn jerks(&self) -> &[f64] {
        &self.u
    }

    /// Row multipliers of the last solution (lower side positive).
    pub fn multipliers(&self) -> &[f64] {
        &self.dual
    }

    /// The horizon data of the last solve.
    pub fn horizon(&self) -> &Horizon {
        &self.hz
    }
}

impl TickSolver for ClarabelMpc {
    fn solve(
        &mut self,
        table: &PlanTable,
        tick: usize,
        state: &State,
    ) -> Result<TickOutput, SolveError> {
        ClarabelMpc::solve(self, table, tick, state).map_err(|e| match e {
            ClarabelError::BadState { axis, index, value } => {
                SolveError::BadState { axis, index, value }
            }
            e => SolveError::Clarabel(e),
        })
    }

    /// Nothing to forget: every tick is set up from scratch.
    fn reset(&mut self) {}

    fn diagnose(&self, table: &PlanTable, tick: usize, state: &State, out: &mut Diagnostics) {
        out.horizon.fill(&self.cache, table, tick, state);
        out.jerks.copy_from_slice(&self.u);
        out.working_set.clear();
    }

    fn boxed_clone(&self) -> Box<dyn TickSolver> {
        Box::new(self.clone())
    }
}
