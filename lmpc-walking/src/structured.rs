//! The walking MPC on the structured Gram backend ([`WalkingGram`]).
//!
//! [`StructuredMpc::solve`] reads the plan window in place (the sampled
//! plan is shared, not copied; only the row coefficients are copied into
//! the Gram source, `2 m` words), fills the absolute unconstrained ZMP
//! `Z_unc = (P_zs + K_s) x + K_r Z_ref` (`6 N` flops for the state, `2 N`
//! per support segment in the window for `K_r Z_ref` by prefix sums), and
//! hands the loop the LDP in *absolute* row values `D Z`: `c = D Z_unc`,
//! `s0 = D Z0`, bounds straight from the plan (`4 m` flops). The loop only
//! uses differences of row values and bounds, so this per-row offset of the
//! paper's `M v = D (Z - Z_free)` changes nothing but saves the per-tick
//! bound shift. A warm start's `s0` is the previous answer's row values
//! shifted by two rows (one sample) and the new last sample at its centre:
//! no trajectory round trip. The first jerk comes from the row values of
//! sample 0 through its 2 x 2 row block (one division); the whole ZMP
//! trajectory is recovered only by the untimed diagnostics
//! ([`StructuredMpc::zmp_trajectory`], [`TickSolver::diagnose`]).
//! No allocation after construction.

use qp_core::active_set::{ActiveRow, Ldp, Settings, Side, Workspace};
use qp_core::backend::{GramCholesky, RangeSpace};

use crate::cache::{check_state, MpcCache, State};
use crate::gram::{ldp_rows_kernel, zmp_from_rows_kernel, WalkingGram};
use crate::horizon::Horizon;
use crate::plan::{PlanTable, Rows};
use crate::tick::{
    recombine, Diagnostics, SolveError, SolveOptions, TickOutput, TickSolver, WarmChain,
};
use std::sync::Arc;

/// The walking MPC on the structured Gram backend: a constant
/// [`MpcCache`], then per tick `solve(plan, tick, state)` and the first jerk.
#[derive(Debug, Clone)]
pub struct StructuredMpc {
    cache: Arc<MpcCache>,
    options: SolveOptions,
    settings: Settings,
    backend: GramCholesky<WalkingGram>,
    ws: Workspace,
    /// The tick's support segments and unconstrained ZMP; its rows are
    /// filled only for a window that reaches past the sampled plan (else
    /// they are read in place there).
    hz: Horizon,
    c: Vec<f64>,
    s0: Vec<f64>,
    warm: WarmChain,
}

/// The rows of tick `tick`'s window: in place in the sampled plan when the
/// window lies inside it (the usual case), else `hz`'s copy (filled by
/// [`StructuredMpc::solve`], the last support repeated).
#[inline]
fn window<'a>(table: &'a PlanTable, hz: &'a Horizon, tick: usize, n: usize) -> Rows<'a> {
    table.window(tick + 1, n).unwrap_or_else(|| hz.rows())
}

impl StructuredMpc {
    /// Size every buffer once.
    pub fn new(cache: Arc<MpcCache>, options: SolveOptions) -> Self {
        let n = cache.n;
        let m = cache.num_rows();
        let backend = GramCholesky::new(WalkingGram::shared(n, cache.gamma_shared.clone()));
        let ws = Workspace::new(m, backend.capacity());
        StructuredMpc {
            options,
            settings: options.settings(),
            backend,
            ws,
            hz: Horizon::new(n),
            c: vec![0.0; m],
            s0: vec![0.0; m],
            warm: WarmChain::new(m),
            cache,
        }
    }

    /// The options.
    pub fn options(&self) -> &SolveOptions {
        &self.options
    }

    /// The backend (tests compare its Gram entries with dense ones).
    pub fn backend(&self) -> &GramCholesky<WalkingGram> {
        &self.backend
    }

    /// The horizon data of the last solve of tick `tick` from `state`,
    /// free response included (untimed diagnostics: a copy).
    pub fn horizon(&self, table: &PlanTable, tick: usize, state: &State) -> Horizon {
        let mut hz = Horizon::new(self.cache.n);
        hz.fill(&self.cache, table, tick, state);
        hz
    }

    /// LDP data of the last solve (of tick `tick`), `(c, lb, ub, s0)`, in
    /// absolute row values `D Z`. The loop only ever uses differences of
    /// row values and bounds, so it is invariant to a per-row offset; the
    /// LDP of the paper (row values `M v = D (Z - Z_free)`) is this minus
    /// `D Z_free`.
    pub fn ldp<'a>(
        &'a self,
        table: &'a PlanTable,
        tick: usize,
    ) -> (&'a [f64], &'a [f64], &'a [f64], &'a [f64]) {
        let r = window(table, &self.hz, tick, self.cache.n);
        (&self.c, r.lo, r.hi, &self.s0)
    }

    /// Final working set of the last solve, with multipliers.
    pub fn active(&self) -> &[ActiveRow] {
        self.ws.active()
    }

    /// The warm-start set the next tick will use (already shifted).
    pub fn next_warm_set(&self) -> &[(usize, Side)] {
        &self.warm.set
    }

    /// The predicted ZMP trajectory (absolute) of the last solve of tick
    /// `tick`, from the loop's row values, `O(N)`.
    pub fn zmp_trajectory(&self, table: &PlanTable, tick: usize) -> [Vec<f64>; 2] {
        let n = self.cache.n;
        let mut z = [vec![0.0; n], vec![0.0; n]];
        let [zx, zy] = &mut z;
        let inv = window(table, &self.hz, tick, n).inv;
        zmp_from_rows_kernel(self.ws.row_values(), inv, zx, zy);
        z
    }

    /// The ZMP trajectory of the last solution rebuilt from the point
    /// combination instead of the row values, `Z = theta0 Z0 + (1 - theta0)
    /// Z_unc + Gamma D' mu` (from `v = theta0 v0 - (1 - theta0) p + M' mu`,
    /// `Z = Z_free + R v`; `2 N` flops per touched row). The two must agree;
    /// tests check it.
    pub fn zmp_from_combination(&self, table: &PlanTable, tick: usize) -> [Vec<f64>; 2] {
        let n = self.cache.n;
        let pt = self.ws.point();
        let src = self.backend.source();
        let mut z0 = vec![0.0; 2 * n];
        {
            let (zx, zy) = z0.split_at_mut(n);
            let inv = window(table, &self.hz, tick, n).inv;
            zmp_from_rows_kernel(&self.s0, inv, zx, zy);
        }
        let zunc = &self.hz.zunc;
        let mut z = vec![0.0; 2 * n];
        recombine(
            pt.theta0,
            &z0,
            |j| zunc[j / n][j % n],
            pt.mu,
            &mut z,
            |r, mu, z| {
                let (k, dx, dy) = src.row(r);
                let (zx, zy) = z.split_at_mut(n);
                for (i, &g) in src.gamma_row(k).iter().enumerate() {
                    zx[i] += mu * dx * g;
                    zy[i] += mu * dy * g;
                }
            },
        );
        let zy = z.split_off(n);
        [z, zy]
    }

    /// The jerks of the last solve of tick `tick` from `state` (untimed
    /// diagnostics, `O(N^2)`).
    pub fn jerk_trajectory(
        &self,
        table: &PlanTable,
        tick: usize,
        state: &State,
        u: [&mut [f64]; 2],
    ) {
        let mut d = Diagnostics::new(self.cache.n);
        self.diagnose(table, tick, state, &mut d);
        let [ux, uy] = u;
        let [jx, jy] = d.jerks();
        ux.copy_from_slice(jx);
        uy.copy_from_slice(jy);
    }
}

impl TickSolver for StructuredMpc {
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
        let n = self.cache.n;
        // The rows of samples tick + 1 ..= tick + N: read in place in the
        // sampled plan when the window lies inside it (no per-tick copy but
        // the Gram source's coefficients), else copied into `hz` with the
        // last support repeated.
        let first = tick + 1;
        if table.window(first, n).is_some() {
            self.hz.set_segments(table, first);
        } else {
            self.hz.fill_rows(table, tick);
        }
        self.hz.fill_unconstrained_absolute(&self.cache, state);

        let warm = self.warm.begin(self.options.start, tick);
        let m = 2 * n;
        if warm {
            // Start: the previous solution shifted one sample. The rows are
            // on absolute ZMP positions of a fixed plan, so its row values
            // `D Z` shifted by two rows are this tick's start row values,
            // feasible whatever the state did; the new last sample starts at
            // its support centre (below).
            self.s0[..m - 2].copy_from_slice(&self.ws.row_values()[2..m]);
        }

        // Rows into the Gram source; LDP data in absolute row values D Z
        // (bounds straight from the plan, no per-tick work): O(m), one pass
        // over the 2-row blocks.
        let hz = &self.hz;
        let rows = window(table, hz, tick, n);
        let src = self.backend.source_mut();
        src.set_coefficients(rows.dx, rows.dy);
        {
            let (dx, dy) = (rows.dx, rows.dy);
            // c = D Z_unc, and for a cold start s0 = D Z0 with Z0 at the
            // support centres (eq. 15).
            ldp_rows_kernel(
                n,
                dx,
                dy,
                [&hz.zunc[0], &hz.zunc[1]],
                rows.center,
                !warm,
                &mut self.c,
                &mut self.s0,
            );
            if warm {
                let (cx, cy) = (rows.center[0][n - 1], rows.center[1][n - 1]);
                for r in m - 2..m {
                    self.s0[r] = dx[r] * cx + dy[r] * cy;
                }
            }
        }
        let ldp = Ldp {
            c: &self.c,
            lb: rows.lo,
            ub: rows.hi,
        };
        let outcome = self.warm.run(
            &mut self.ws,
            &mut self.backend,
            &ldp,
            &self.s0,
            &self.settings,
        )?;

        // The loop returns the row values s = D Z of its point, and each
        // sample's 2 x 2 block of D is invertible: Z comes back in O(1) per
        // sample, without touching Gamma. First jerk: P_zu(1,1) u_0 =
        // Z_0 - P_zs(1) x (one division).
        let z0 = {
            let s = self.ws.row_values();
            let i = &rows.inv[0];
            [i[0] * s[0] + i[1] * s[1], i[2] * s[0] + i[3] * s[1]]
        };
        let zs = self.cache.pred.zs.row(0);
        let zu00 = self.cache.pred.zu.row(0)[0];
        let mut jerk = [0.0; 2];
        for ax in 0..2 {
            let x = &state[ax];
            let free = zs[0] * x[0] + zs[1] * x[1] + zs[2] * x[2];
            jerk[ax] = (z0[ax] - free) / zu00;
        }
        self.warm
            .finish(self.options.start, tick, jerk, outcome, self.ws.active())
    }

    fn reset(&mut self) {
        self.warm.reset();
    }

    fn diagnose(&self, table: &PlanTable, tick: usize, state: &State, out: &mut Diagnostics) {
        let n = self.cache.n;
        out.horizon.fill(&self.cache, table, tick, state);
        let [zx, zy] = &mut out.zmp;
        zmp_from_rows_kernel(self.ws.row_values(), &out.horizon.inv, zx, zy);
        let (ux, uy) = out.jerks.split_at_mut(n);
        let hz = &out.horizon;
        self.cache.jerk_from_zmp(&out.zmp[0], &hz.zfree[0], ux);
        self.cache.jerk_from_zmp(&out.zmp[1], &hz.zfree[1], uy);
        out.working_set.clear();
        out.working_set.extend_from_slice(self.ws.active());
    }

    fn boxed_clone(&self) -> Box<dyn TickSolver> {
        Box::new(self.clone())
    }
}
