//! The walking QP in jerk space, as a generic solver sees it, and the
//! `clarabel` variant (interior point, the role QL plays in the paper).
//!
//! ```text
//! min 1/2 U' H U + g' U   s.t.  lb <= A U <= ub
//! H = blockdiag(Q', Q'),  A = D blockdiag(P_zu, P_zu),  lb/ub = support bounds - D P_zs x_hat
//! ```

use std::sync::Arc;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::cache::{check_state, MpcCache, State};
use crate::horizon::Horizon;
use crate::linalg::Mat;
use crate::plan::PlanTable;
use crate::structured::TickOutput;

/// One tick's QP in dense jerk-space form (the `qp` problem-file contents).
#[derive(Debug, Clone)]
pub struct DenseQp {
    /// `H = blockdiag(Q', Q')`, n x n.
    pub h: Mat,
    /// Linear term `[g_x; g_y]`.
    pub g: Vec<f64>,
    /// `A = D blockdiag(P_zu, P_zu)`, m x n.
    pub a: Mat,
    /// Lower bounds.
    pub lb: Vec<f64>,
    /// Upper bounds.
    pub ub: Vec<f64>,
    /// A feasible start: the jerks of eq. (15) (ZMP at the support centres).
    pub x0: Vec<f64>,
}

impl DenseQp {
    /// Build the QP of `hz` (rows and free response filled) at `state`.
    pub fn build(cache: &MpcCache, hz: &Horizon, state: &State) -> Self {
        let n = cache.n;
        let (nv, m) = (2 * n, 2 * n);
        let mut h = Mat::zeros(nv, nv);
        for i in 0..n {
            for j in 0..n {
                h.set(i, j, cache.q.get(i, j));
                h.set(n + i, n + j, cache.q.get(i, j));
            }
        }
        let mut g = vec![0.0; nv];
        for ax in 0..2 {
            cache.linear_term(&state[ax], &hz.center[ax], &mut g[ax * n..(ax + 1) * n]);
        }
        let mut a = Mat::zeros(m, nv);
        let mut lb = vec![0.0; m];
        let mut ub = vec![0.0; m];
        for r in 0..m {
            let k = r / 2;
            for j in 0..=k {
                let z = cache.pred.zu.get(k, j);
                a.set(r, j, hz.dx[r] * z);
                a.set(r, n + j, hz.dy[r] * z);
            }
            let free = hz.dx[r] * hz.zfree[0][k] + hz.dy[r] * hz.zfree[1][k];
            lb[r] = hz.lo[r] - free;
            ub[r] = hz.hi[r] - free;
        }
        let mut x0 = vec![0.0; nv];
        for ax in 0..2 {
            cache.jerk_from_zmp(&hz.center[ax], &hz.zfree[ax], &mut x0[ax * n..(ax + 1) * n]);
        }
        DenseQp {
            h,
            g,
            a,
            lb,
            ub,
            x0,
        }
    }

    /// `1/2 x'Hx + g'x`.
    pub fn objective(&self, x: &[f64]) -> f64 {
        let mut hx = vec![0.0; x.len()];
        self.h.mul_vec(x, &mut hx);
        0.5 * crate::linalg::dot(x, &hx) + crate::linalg::dot(&self.g, x)
    }
}

/// Why clarabel gave no usable answer.
#[derive(Debug, Clone, PartialEq)]
pub enum ClarabelError {
    /// Setup refused the data.
    Setup(String),
    /// The solve ended without a solution.
    Status(String),
    /// A state component is not finite or beyond its physical bound
    /// (1e6 m, m/s, m/s^2; see [`crate::cache::check_state`]).
    BadState {
        /// Axis: 0 for `x`, 1 for `y`.
        axis: usize,
        /// Component: 0 position, 1 velocity, 2 acceleration.
        index: usize,
        /// The offending value.
        value: f64,
    },
}

impl std::fmt::Display for ClarabelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ClarabelError::Setup(s) => write!(f, "clarabel setup failed: {s}"),
            ClarabelError::Status(s) => write!(f, "clarabel ended with status {s}"),
            ClarabelError::BadState { axis, index, value } => crate::cache::StateError {
                axis: *axis,
                index: *index,
                value: *value,
            }
            .fmt(f),
        }
    }
}

impl std::error::Error for ClarabelError {}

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
                nzval.push(cache.q.get(i, j));
            }
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(nv, nv, colptr, rowval, nzval);
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .build()
            .expect("valid clarabel settings");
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
        self.hz.fill_rows(table, tick);
        self.hz.fill_free(cache, state);
        for ax in 0..2 {
            cache.linear_term(
                &state[ax],
                &self.hz.center[ax],
                &mut self.q[ax * n..(ax + 1) * n],
            );
        }
        // Rows 0..m: A U <= ub; rows m..2m: -A U <= -lb.
        for r in 0..m {
            let k = r / 2;
            let free = self.hz.dx[r] * self.hz.zfree[0][k] + self.hz.dy[r] * self.hz.zfree[1][k];
            self.b[r] = self.hz.hi[r] - free;
            self.b[m + r] = -(self.hz.lo[r] - free);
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
                    let v = d[r] * cache.pred.zu.get(r / 2, j);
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
