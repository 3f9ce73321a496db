//! The footstep QP of one tick, dense, and the two reference solvers on it:
//! qp-core's generic front end ([`qp_core::solve_qp`]) and clarabel.
//!
//! ```text
//! min 1/2 x' H x + g' x   s.t.  lb <= A x <= ub
//! x = [U_x; F_x; U_y; F_y]   (2 (N + K) variables, no padding)
//! H = blockdiag(H', H'),  A_r = [dx_r B_b, dy_r B_b],  bounds = row bounds - (dx_r f_x[b] + dy_r f_y[b])
//! ```
//!
//! Everything is rebuilt from the model ([`super::model::dense`]) without
//! the phase tables, so it also checks the offline precomputation.

use std::sync::Arc;

#[cfg(feature = "clarabel")]
use clarabel::algebra::CscMatrix;
#[cfg(feature = "clarabel")]
use clarabel::solver::{DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use qp_core::{QpProblem, RowMatrix};

use crate::cache::{check_state, State};

use super::model::{dense, TickLayout};
use super::phase::FootCache;
use super::{FootDiagnostics, FootTickOutput, FootTickSolver, FootstepError, MAX_FEET};

/// One tick's footstep QP, dense.
#[derive(Debug, Clone)]
pub struct DenseFootQp {
    /// Horizon `N`.
    pub n: usize,
    /// Variable feet `K`.
    pub k_var: usize,
    /// `H` (`2 (N + K)` square).
    pub h: RowMatrix,
    /// `g`.
    pub g: Vec<f64>,
    /// `A` (`2 (N + K)` rows).
    pub a: RowMatrix,
    /// Lower bounds.
    pub lb: Vec<f64>,
    /// Upper bounds.
    pub ub: Vec<f64>,
    /// The constant of the cost: `J = 1/2 x'Hx + g'x + constant`.
    pub constant: f64,
}

impl DenseFootQp {
    /// The QP of `layout` (filled, free offsets of `state` included).
    pub fn build(cache: &FootCache, layout: &TickLayout, state: &State) -> Self {
        let pred = &cache.pred;
        let (n, kmax, k) = (layout.n, layout.kmax, layout.k_var);
        let nbr = n + k;
        let nv = 2 * nbr;
        let hp = dense::hessian(pred, &cache.weights, &layout.foot_of_sample, k, kmax);
        let bases = dense::bases(pred, &layout.foot_of_sample, k, kmax);
        let mut h = RowMatrix::zeros(nv, nv);
        for i in 0..nbr {
            for j in 0..nbr {
                h.row_mut(i)[j] = hp.row(i)[j];
                h.row_mut(nbr + i)[nbr + j] = hp.row(i)[j];
            }
        }
        let mut g = vec![0.0; nv];
        let mut gax = vec![0.0; n + kmax];
        let mut constant = 0.0;
        for ax in 0..2 {
            constant += dense::linear_term(pred, &cache.weights, layout, &state[ax], ax, &mut gax);
            g[ax * nbr..(ax + 1) * nbr].copy_from_slice(&gax[..nbr]);
        }
        let m = 2 * nbr;
        let mut a = RowMatrix::zeros(m, nv);
        let (mut lb, mut ub) = (vec![0.0; m], vec![0.0; m]);
        for r in 0..m {
            let b = r / 2;
            let (dx, dy) = (layout.dx()[r], layout.dy()[r]);
            for j in 0..nbr {
                let v = bases.row(b)[j];
                a.row_mut(r)[j] = dx * v;
                a.row_mut(r)[nbr + j] = dy * v;
            }
            let free = dx * layout.free[0][b] + dy * layout.free[1][b];
            lb[r] = layout.lo()[r] - free;
            ub[r] = layout.hi()[r] - free;
        }
        DenseFootQp {
            n,
            k_var: k,
            h,
            g,
            a,
            lb,
            ub,
            constant,
        }
    }

    /// Variables per axis, `N + K`.
    pub fn per_axis(&self) -> usize {
        self.n + self.k_var
    }

    /// The full cost `J(x)`, constants included.
    pub fn cost(&self, x: &[f64]) -> f64 {
        let mut hx = vec![0.0; x.len()];
        self.h.mul_vec(x, &mut hx);
        let q: f64 = x.iter().zip(&hx).map(|(a, b)| a * b).sum();
        let l: f64 = x.iter().zip(&self.g).map(|(a, b)| a * b).sum();
        0.5 * q + l + self.constant
    }

    /// Largest violation of the rows by `x`.
    pub fn violation(&self, x: &[f64]) -> f64 {
        let mut ax = vec![0.0; self.a.rows()];
        self.a.mul_vec(x, &mut ax);
        ax.iter()
            .zip(self.lb.iter().zip(&self.ub))
            .fold(0.0f64, |v, (s, (l, u))| v.max(l - s).max(s - u))
    }

    /// The jerks per axis and the feet of `x`.
    pub fn split(&self, x: &[f64]) -> ([Vec<f64>; 2], Vec<[f64; 2]>) {
        let (n, k, nbr) = (self.n, self.k_var, self.per_axis());
        let u = [x[..n].to_vec(), x[nbr..nbr + n].to_vec()];
        let feet = (0..k).map(|j| [x[n + j], x[nbr + n + j]]).collect();
        (u, feet)
    }

    /// The QP as qp-core's problem type.
    pub fn problem(&self) -> Result<QpProblem, FootstepError> {
        QpProblem::new(self.h.clone(), self.g.clone())
            .and_then(|p| p.with_constraints(self.a.clone(), self.lb.clone(), self.ub.clone()))
            .map_err(|e| FootstepError::Reference(e.to_string()))
    }
}

/// A solved reference QP: the point, iterations, active rows.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceAnswer {
    /// The point.
    pub x: Vec<f64>,
    /// Iterations.
    pub iterations: usize,
    /// Active rows.
    pub active: usize,
}

/// Solve with qp-core's generic front end (cold, exact).
pub fn solve_qp_core(qp: &DenseFootQp) -> Result<ReferenceAnswer, FootstepError> {
    let problem = qp.problem()?;
    let sol = qp_core::solve_qp(&problem, &qp_core::Settings::default())
        .map_err(|e| FootstepError::Reference(e.to_string()))?;
    if sol.status != qp_core::Status::Optimal {
        return Err(FootstepError::Reference(format!(
            "qp-core ended with status {}",
            sol.status.as_str()
        )));
    }
    Ok(ReferenceAnswer {
        x: sol.x.clone(),
        iterations: sol.iterations,
        active: sol.active.len(),
    })
}

/// Relative dual threshold above which clarabel's multiplier marks a row active.
#[cfg(feature = "clarabel")]
const ACTIVE_DUAL_TOL: f64 = 1e-6;

/// Solve with clarabel (interior point, tolerances 1e-10; feature `clarabel`).
#[cfg(feature = "clarabel")]
pub fn solve_clarabel(qp: &DenseFootQp) -> Result<ReferenceAnswer, FootstepError> {
    let nv = qp.h.rows();
    let m = qp.a.rows();
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for j in 0..nv {
        for i in 0..=j {
            let v = qp.h.row(i)[j];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(nv, nv, colptr, rowval, nzval);
    // Rows 0..m: A x <= ub; rows m..2m: -A x <= -lb.
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for j in 0..nv {
        for (offset, sign) in [(0, 1.0), (m, -1.0)] {
            for r in 0..m {
                let v = qp.a.row(r)[j];
                if v != 0.0 {
                    rowval.push(offset + r);
                    nzval.push(sign * v);
                }
            }
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(2 * m, nv, colptr, rowval, nzval);
    let mut b = vec![0.0; 2 * m];
    for r in 0..m {
        b[r] = qp.ub[r];
        b[m + r] = -qp.lb[r];
    }
    let settings = crate::clarabel_mpc::reference_settings();
    let cones = [SupportedConeT::NonnegativeConeT(2 * m)];
    let mut solver = DefaultSolver::new(&p, &qp.g, &a, &b, &cones, settings)
        .map_err(|e| FootstepError::Reference(format!("clarabel setup: {e}")))?;
    solver.solve();
    let sol = &solver.solution;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        s => {
            return Err(FootstepError::Reference(format!(
                "clarabel ended with {s:?}"
            )))
        }
    }
    let zmax = sol.z.iter().fold(0.0f64, |a, &z| a.max(z.abs()));
    let thr = ACTIVE_DUAL_TOL * zmax.max(1.0);
    let active = (0..m)
        .filter(|&r| sol.z[r] > thr || sol.z[m + r] > thr)
        .count();
    Ok(ReferenceAnswer {
        x: sol.x.clone(),
        iterations: sol.iterations as usize,
        active,
    })
}

/// Which reference solver a [`DenseFootMpc`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reference {
    /// [`solve_qp_core`].
    QpCore,
    /// `solve_clarabel` (feature `clarabel`).
    #[cfg(feature = "clarabel")]
    Clarabel,
}

/// The footstep MPC on a dense reference solver: per tick, build the dense
/// QP and solve it from scratch.
#[derive(Debug, Clone)]
pub struct DenseFootMpc {
    cache: Arc<FootCache>,
    reference: Reference,
    layout: TickLayout,
    qp: Option<DenseFootQp>,
    x: Vec<f64>,
}

impl DenseFootMpc {
    /// A solver on `cache`.
    pub fn new(cache: Arc<FootCache>, reference: Reference) -> Self {
        DenseFootMpc {
            layout: TickLayout::new(&cache.schedule),
            cache,
            reference,
            qp: None,
            x: Vec::new(),
        }
    }

    /// The QP of the last solve.
    pub fn qp(&self) -> Option<&DenseFootQp> {
        self.qp.as_ref()
    }

    /// The layout of the last solve.
    pub fn layout(&self) -> &TickLayout {
        &self.layout
    }
}

impl FootTickSolver for DenseFootMpc {
    fn solve(
        &mut self,
        centers: &[[f64; 2]],
        tick: usize,
        state: &State,
    ) -> Result<FootTickOutput, FootstepError> {
        check_state(state)?;
        self.layout.fill(&self.cache.schedule, centers, tick)?;
        self.layout.fill_free(&self.cache.pred, state);
        let qp = DenseFootQp::build(&self.cache, &self.layout, state);
        let ans = match self.reference {
            Reference::QpCore => solve_qp_core(&qp)?,
            #[cfg(feature = "clarabel")]
            Reference::Clarabel => solve_clarabel(&qp)?,
        };
        if !ans.x.iter().all(|v| v.is_finite()) {
            return Err(FootstepError::NonFinite);
        }
        let nbr = qp.per_axis();
        let mut feet = [[0.0; 2]; MAX_FEET];
        for j in 0..qp.k_var {
            feet[j] = [ans.x[qp.n + j], ans.x[nbr + qp.n + j]];
        }
        let out = FootTickOutput {
            jerk: [ans.x[0], ans.x[nbr]],
            feet,
            k_var: qp.k_var,
            first_var: self.layout.first_var,
            lands: qp.k_var > 0 && self.layout.key == 0,
            iterations: ans.iterations,
            active: ans.active,
            status: qp_core::Status::Optimal,
        };
        self.x = ans.x;
        self.qp = Some(qp);
        Ok(out)
    }

    fn reset(&mut self) {}

    fn diagnose(
        &self,
        _centers: &[[f64; 2]],
        _tick: usize,
        state: &State,
        out: &mut FootDiagnostics,
    ) {
        let Some(qp) = &self.qp else { return };
        let (u, feet) = qp.split(&self.x);
        fill_zmp(&self.cache, state, &u, out);
        out.jerks = u;
        out.feet = feet;
        out.objective = qp.cost(&self.x);
        out.violation = qp.violation(&self.x);
        out.working_set.clear();
    }

    fn boxed_clone(&self) -> Box<dyn FootTickSolver> {
        Box::new(self.clone())
    }
}

/// The predicted ZMP of jerks `u` from `state`: `Z = P_zs x + P_zu U`.
pub(crate) fn fill_zmp(
    cache: &FootCache,
    state: &State,
    u: &[Vec<f64>; 2],
    out: &mut FootDiagnostics,
) {
    let n = cache.n();
    let pred = &cache.pred;
    for ax in 0..2 {
        let x = &state[ax];
        out.zmp[ax].resize(n, 0.0);
        for i in 0..n {
            let zs = pred.zs.row(i);
            let mut z = zs[0] * x[0] + zs[1] * x[1] + zs[2] * x[2];
            for j in 0..=i {
                z += pred.zu.row(i)[j] * u[ax][j];
            }
            out.zmp[ax][i] = z;
        }
    }
}

/// The full cost `J` of jerks `u` and variable feet `feet` at the layout's
/// tick from `state`, straight from its definition (module docs of
/// [`super::model`]), `O(N^2)`.
pub fn cost_of(
    cache: &FootCache,
    layout: &TickLayout,
    state: &State,
    u: &[Vec<f64>; 2],
    feet: &[[f64; 2]],
) -> f64 {
    let pred = &cache.pred;
    let w = &cache.weights;
    let n = layout.n;
    let mut total = 0.0;
    for ax in 0..2 {
        let x = &state[ax];
        for i in 0..n {
            let (vs, zs) = (pred.vs.row(i), pred.zs.row(i));
            let mut v = vs[0] * x[0] + vs[1] * x[1] + vs[2] * x[2] - layout.vref[ax][i];
            let mut z = zs[0] * x[0] + zs[1] * x[1] + zs[2] * x[2];
            for j in 0..=i {
                v += pred.vu.row(i)[j] * u[ax][j];
                z += pred.zu.row(i)[j] * u[ax][j];
            }
            let e = z - layout.center_of_sample(i, feet)[ax];
            total += 0.5 * (w.velocity * v * v + w.zmp * e * e + w.jerk * u[ax][i] * u[ax][i]);
        }
    }
    total
}
