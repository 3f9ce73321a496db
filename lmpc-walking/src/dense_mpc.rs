//! The walking MPC on qp-core's dense backends (Cholesky, Gram-Schmidt),
//! for comparison with the structured one.
//!
//! Each tick rebuilds `M = D blockdiag(R, R)` (m x n, `n m` flops) into the
//! backend's own matrix, forms `p = L_Q^-1 g`, `c = -M p` and `s0 = M v0`
//! (`n m` each), runs the same qp-core loop, and maps the point back with
//! `v = theta0 v0 - (1 - theta0) p + M' mu`, `U = L_Q^-T v`. This is the
//! paper's PLDP (dense Cholesky) and the Gill et al. Gram-Schmidt variant,
//! with everything a generic dense implementation has to do per QP.

use std::sync::Arc;

use qp_core::active_set::{ActiveRow, Ldp, Settings, Workspace};
use qp_core::backend::{DenseRows, GramCholesky, GramSchmidt, RangeSpace, RowMatrix};

use crate::cache::{check_state, MpcCache, State};
use crate::horizon::Horizon;
use crate::plan::PlanTable;
use crate::tick::{
    recombine, Diagnostics, SolveError, SolveOptions, Start, TickOutput, TickSolver, WarmChain,
};

/// A range-space backend that owns a dense `M` the caller may rewrite
/// between solves.
pub trait DenseBackend: RangeSpace {
    /// A backend over `m`.
    fn from_matrix(m: RowMatrix) -> Self;
    /// The matrix `M`.
    fn matrix(&self) -> &RowMatrix;
    /// The matrix `M`, mutable (only between solves).
    fn matrix_mut(&mut self) -> &mut RowMatrix;
}

impl DenseBackend for GramCholesky<DenseRows> {
    fn from_matrix(m: RowMatrix) -> Self {
        GramCholesky::new(DenseRows::new(m))
    }
    fn matrix(&self) -> &RowMatrix {
        self.source().matrix()
    }
    fn matrix_mut(&mut self) -> &mut RowMatrix {
        self.source_mut().matrix_mut()
    }
}

impl DenseBackend for GramSchmidt {
    fn from_matrix(m: RowMatrix) -> Self {
        GramSchmidt::new(m)
    }
    fn matrix(&self) -> &RowMatrix {
        GramSchmidt::matrix(self)
    }
    fn matrix_mut(&mut self) -> &mut RowMatrix {
        GramSchmidt::matrix_mut(self)
    }
}

/// The dense Cholesky backend of the paper (PLDP).
pub type CholeskyMpc = DenseMpc<GramCholesky<DenseRows>>;
/// The Gram-Schmidt backend.
pub type GramSchmidtMpc = DenseMpc<GramSchmidt>;

/// The walking MPC on a dense backend.
#[derive(Debug, Clone)]
pub struct DenseMpc<B> {
    cache: Arc<MpcCache>,
    options: SolveOptions,
    settings: Settings,
    backend: B,
    ws: Workspace,
    hz: Horizon,
    /// `p = L_Q^-1 g`, `[p_x; p_y]`.
    p: Vec<f64>,
    v0: Vec<f64>,
    v: Vec<f64>,
    c: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    s0: Vec<f64>,
    /// Jerks of the solution `[U_x; U_y]`.
    u: Vec<f64>,
    z0: [Vec<f64>; 2],
    z: [Vec<f64>; 2],
    scratch: Vec<f64>,
    warm: WarmChain,
}

impl<B: DenseBackend> DenseMpc<B> {
    /// Size every buffer once.
    pub fn new(cache: Arc<MpcCache>, options: SolveOptions) -> Self {
        let n = cache.n;
        let (m, nv) = (cache.num_rows(), cache.num_vars());
        let backend = B::from_matrix(RowMatrix::zeros(m, nv));
        let ws = Workspace::new(m, backend.capacity());
        DenseMpc {
            options,
            settings: options.settings(),
            backend,
            ws,
            hz: Horizon::new(n),
            p: vec![0.0; nv],
            v0: vec![0.0; nv],
            v: vec![0.0; nv],
            c: vec![0.0; m],
            lb: vec![0.0; m],
            ub: vec![0.0; m],
            s0: vec![0.0; m],
            u: vec![0.0; nv],
            z0: [vec![0.0; n], vec![0.0; n]],
            z: [vec![0.0; n], vec![0.0; n]],
            scratch: vec![0.0; n],
            warm: WarmChain::new(m),
            cache,
        }
    }

    /// Final working set of the last solve.
    pub fn active(&self) -> &[ActiveRow] {
        self.ws.active()
    }

    /// The matrix `M` of the last solve.
    pub fn matrix(&self) -> &RowMatrix {
        self.backend.matrix()
    }

    /// LDP data of the last solve: `(c, lb, ub, s0)`.
    pub fn ldp(&self) -> (&[f64], &[f64], &[f64], &[f64]) {
        (&self.c, &self.lb, &self.ub, &self.s0)
    }

    /// The jerks of the last solution, `[U_x; U_y]`.
    pub fn jerks(&self) -> &[f64] {
        &self.u
    }

    /// The horizon data of the last solve.
    pub fn horizon(&self) -> &Horizon {
        &self.hz
    }
}

impl<B: DenseBackend + Clone + 'static> TickSolver for DenseMpc<B> {
    /// See [`TickSolver::solve`]: [`SolveError::Start`] when the loop refuses
    /// its start, [`SolveError::NonFinite`] if the answer is not finite.
    fn solve(
        &mut self,
        table: &PlanTable,
        tick: usize,
        state: &State,
    ) -> Result<TickOutput, SolveError> {
        if let Err(e) = check_state(state) {
            self.reset();
            return Err(e.into());
        }
        let cache = &*self.cache;
        let n = cache.n;
        let m = 2 * n;
        self.hz.fill(cache, table, tick, state);

        // M = D blockdiag(R, R): row r = [dx R_k, dy R_k].
        let mat = self.backend.matrix_mut();
        for r in 0..m {
            let k = r / 2;
            let (dx, dy) = (self.hz.dx[r], self.hz.dy[r]);
            let rk = cache.r.row(k);
            let row = mat.row_mut(r);
            let (left, right) = row.split_at_mut(n);
            for j in 0..n {
                left[j] = dx * rk[j];
                right[j] = dy * rk[j];
            }
        }

        // p = L_Q^-1 g per axis, g = G_s x + G_r Z_ref.
        for ax in 0..2 {
            let p = &mut self.p[ax * n..(ax + 1) * n];
            cache.linear_term(&state[ax], &self.hz.center[ax], p);
            cache.solve_lq(p);
        }

        // Start: Z0 (centres, or shifted), U0 = P_zu^-1 (Z0 - Z_free), v0 = L_Q' U0.
        let warm = self.warm.begin(self.options.start, tick);
        for ax in 0..2 {
            if warm {
                let len = n;
                self.z0[ax][..len - 1].copy_from_slice(&self.z[ax][1..]);
                self.z0[ax][n - 1] = self.hz.center[ax][n - 1];
            } else {
                self.z0[ax].copy_from_slice(&self.hz.center[ax]);
            }
            cache.jerk_from_zmp(&self.z0[ax], &self.hz.zfree[ax], &mut self.scratch);
            cache.mul_lq_t(&self.scratch, &mut self.v0[ax * n..(ax + 1) * n]);
        }

        // c = -M p, s0 = M v0, bounds shifted by the free response.
        let mat = self.backend.matrix();
        mat.mul_vec(&self.p, &mut self.c);
        self.c.iter_mut().for_each(|x| *x = -*x);
        mat.mul_vec(&self.v0, &mut self.s0);
        for r in 0..m {
            (self.lb[r], self.ub[r]) = self.hz.relative_bounds(r);
        }

        let ldp = Ldp {
            c: &self.c,
            lb: &self.lb,
            ub: &self.ub,
        };
        let outcome = self.warm.run(
            &mut self.ws,
            &mut self.backend,
            &ldp,
            &self.s0,
            &self.settings,
        )?;

        // v = theta0 v0 - (1 - theta0) p + M' mu, U = L_Q^-T v.
        let pt = self.ws.point();
        let mat = self.backend.matrix();
        let p = &self.p;
        recombine(
            pt.theta0,
            &self.v0,
            |j| -p[j],
            pt.mu,
            &mut self.v,
            |r, mu, v| {
                for (vj, &mj) in v.iter_mut().zip(mat.row(r)) {
                    *vj += mu * mj;
                }
            },
        );
        self.u.copy_from_slice(&self.v);
        for ax in 0..2 {
            cache.solve_lq_t(&mut self.u[ax * n..(ax + 1) * n]);
        }
        let jerk = [self.u[0], self.u[n]];
        if self.options.start == Start::Warm {
            // The next warm start's ZMP (used only if this tick's jerk is
            // finite: else `finish` resets the chain).
            for ax in 0..2 {
                cache.zmp_from_jerk(&state[ax], &self.u[ax * n..(ax + 1) * n], &mut self.z[ax]);
            }
        }
        self.warm
            .finish(self.options.start, tick, jerk, outcome, self.ws.active())
    }

    fn reset(&mut self) {
        self.warm.reset();
    }

    fn diagnose(&self, table: &PlanTable, tick: usize, state: &State, out: &mut Diagnostics) {
        out.horizon.fill(&self.cache, table, tick, state);
        out.jerks.copy_from_slice(&self.u);
        out.working_set.clear();
        out.working_set.extend_from_slice(self.ws.active());
    }

    fn boxed_clone(&self) -> Box<dyn TickSolver> {
        Box::new(self.clone())
    }
}
