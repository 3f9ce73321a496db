//! The structured Gram backend and the walking MPC built on it.
//!
//! Row `r` of the LDP's constraint matrix `M = D blockdiag(R, R)` belongs to
//! one sample `k_r` and has coefficients `(dx_r, dy_r)` on the ZMP there, so
//! `M_r = [dx_r R_{k_r}, dy_r R_{k_r}]` and
//!
//! ```text
//! M_r M_s' = (dx_r dx_s + dy_r dy_s) Gamma[k_r, k_s],      Gamma = R R'   (N x N, offline)
//! ```
//!
//! [`WalkingGram`] implements [`GramSource`] from that identity alone: it
//! never forms `M` (m x n) or `G = M M'` (m x m).
//!
//! ## Flops per iteration of the qp-core loop over `GramCholesky<WalkingGram>`
//!
//! With `N` samples, `m = 2N` rows and `m_a` working rows:
//!
//! | step                               | flops                    |
//! |------------------------------------|--------------------------|
//! | eq. 21: two triangular solves      | `m_a^2`                  |
//! | `G[:, W] lam` ([`WalkingGram::gram_times`]): one pass over row `k_r` of `Gamma` per working row, accumulating both axes | `2 N m_a` |
//! | combine per row: `dx a_x[k] + dy a_y[k]` | `2 m`             |
//! | `M d = c + G[:,W] lam - s`, ratio test, step `s += alpha M d` (the loop) | `~4 m` |
//! | append the blocking row (eq. 22): `m_a` O(1) Gram entries, forward substitution | `~3 m_a + m_a^2 / 2` |
//!
//! In total about `2 N m_a + 1.5 m_a^2 + 6 m`: for the default `N = 75`,
//! `m_a = 6`, some 1.9 kflop, against `n m = 22.5` kflop for the ratio test
//! alone of the dense backends. Nothing of size `n x n` or `n x m` is
//! touched.
//!
//! ## Per tick
//!
//! [`StructuredMpc::solve`] fills the rows from the plan (`O(N)`), the free
//! response and the unconstrained ZMP (`~12 N`), the LDP data `c`, bounds and
//! start in constraint space (`O(m)`), runs the qp-core loop, and recovers
//! the first jerk from the point combination in `O(m_touched)`; warm-started
//! solvers also recover the whole ZMP trajectory (`2 N m_touched`) for the
//! next start. No allocation after construction.

use std::sync::Arc;

use qp_core::active_set::{ActiveRow, Ldp, Mode, Settings, Side, StartError, Status, Workspace};
use qp_core::backend::{GramCholesky, GramSource, RangeSpace};

use crate::cache::{MpcCache, State};
use crate::horizon::Horizon;
use crate::linalg::Mat;
use crate::plan::PlanTable;

/// Gram entries and products of the walking constraints, in O(1) and
/// `O(N m_a + m)` from `Gamma` and the per-row `(sample, dx, dy)`.
#[derive(Debug, Clone)]
pub struct WalkingGram {
    n: usize,
    /// `Gamma`, `N x N` row-major (symmetric: row `k` is column `k`).
    gamma: Vec<f64>,
    sample: Vec<usize>,
    dx: Vec<f64>,
    dy: Vec<f64>,
    /// Scratch `a_x, a_y` interleaved, `2N`.
    acc: Vec<f64>,
}

impl WalkingGram {
    /// A source for `rows` constraint rows over the `N x N` matrix `gamma`
    /// (rows initially all on sample 0 with zero coefficients: call
    /// [`WalkingGram::set_row`]).
    pub fn new(gamma: &Mat, rows: usize) -> Self {
        let n = gamma.rows();
        assert_eq!(n, gamma.cols(), "Gamma must be square");
        WalkingGram {
            n,
            gamma: gamma.as_slice().to_vec(),
            sample: vec![0; rows],
            dx: vec![0.0; rows],
            dy: vec![0.0; rows],
            acc: vec![0.0; 2 * n],
        }
    }

    /// Row `r` acts on the ZMP of sample `k` with coefficients `(dx, dy)`.
    #[inline]
    pub fn set_row(&mut self, r: usize, k: usize, dx: f64, dy: f64) {
        debug_assert!(k < self.n);
        self.sample[r] = k;
        self.dx[r] = dx;
        self.dy[r] = dy;
    }

    /// `(sample, dx, dy)` of row `r`.
    pub fn row(&self, r: usize) -> (usize, f64, f64) {
        (self.sample[r], self.dx[r], self.dy[r])
    }

    /// Row `k` of `Gamma`.
    #[inline]
    pub fn gamma_row(&self, k: usize) -> &[f64] {
        &self.gamma[k * self.n..(k + 1) * self.n]
    }

    /// Horizon length `N`.
    pub fn samples(&self) -> usize {
        self.n
    }

    #[inline]
    fn entry(&self, r: usize, s: usize) -> f64 {
        (self.dx[r] * self.dx[s] + self.dy[r] * self.dy[s])
            * self.gamma[self.sample[r] * self.n + self.sample[s]]
    }
}

impl GramSource for WalkingGram {
    fn num_rows(&self) -> usize {
        self.sample.len()
    }

    fn num_vars(&self) -> usize {
        2 * self.n
    }

    fn diag(&self, i: usize) -> f64 {
        self.entry(i, i)
    }

    fn cross(&mut self, rows: &[usize], j: usize, out: &mut [f64]) {
        for (o, &r) in out.iter_mut().zip(rows) {
            *o = self.entry(r, j);
        }
    }

    fn gram_times(&mut self, rows: &[usize], lam: &[f64], out: &mut [f64]) {
        // a_x = Gamma (D_x' lam), a_y = Gamma (D_y' lam): one pass over a row
        // of Gamma per working row (2N flops), both axes at once.
        let n = self.n;
        self.acc.iter_mut().for_each(|a| *a = 0.0);
        for (&r, &l) in rows.iter().zip(lam) {
            let (wx, wy) = (l * self.dx[r], l * self.dy[r]);
            let g = &self.gamma[self.sample[r] * n..(self.sample[r] + 1) * n];
            for (acc, &gk) in self.acc.chunks_exact_mut(2).zip(g) {
                acc[0] += wx * gk;
                acc[1] += wy * gk;
            }
        }
        // out_i = dx_i a_x[k_i] + dy_i a_y[k_i]: 2m flops.
        for (i, o) in out.iter_mut().enumerate() {
            let k = self.sample[i];
            *o = self.dx[i] * self.acc[2 * k] + self.dy[i] * self.acc[2 * k + 1];
        }
    }
}

/// Where a solve starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// ZMP at the support centres (eq. 15), empty working set.
    Cold,
    /// The previous ZMP trajectory and working set shifted by one sample,
    /// wrongly signed rows dropped (paper IV-E). Falls back to cold on the
    /// first tick or after a gap.
    Warm,
}

/// How a walking solver runs the qp-core loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    /// Cold or warm start.
    pub start: Start,
    /// Exact (KKT) or add-only (the paper's PLDP).
    pub mode: Mode,
    /// Iteration limit (the paper's real-time scheme: 2).
    pub max_iter: Option<usize>,
}

impl SolveOptions {
    /// The loop settings these options mean.
    pub fn settings(&self) -> Settings {
        Settings {
            mode: self.mode,
            max_iter: self.max_iter,
            ..Settings::default()
        }
    }
}

/// What one tick's solve reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput {
    /// First jerk of the solution, `[x, y]`: the control to apply.
    pub jerk: [f64; 2],
    /// Iterations of the loop.
    pub iterations: usize,
    /// Size of the final working set.
    pub active: usize,
    /// How the loop ended.
    pub status: Status,
}

/// Relative tolerance on the multiplier sign when passing a working set on.
pub(crate) const WARM_SIGN_TOL: f64 = 1e-9;

/// Shift a working set one sample (two rows) towards the present, dropping
/// the rows of the sample that left the horizon and wrongly signed rows.
pub(crate) fn shift_working_set(active: &[ActiveRow], out: &mut Vec<(usize, Side)>) {
    out.clear();
    let scale = active
        .iter()
        .fold(0.0f64, |a, r| a.max(r.multiplier.abs()))
        .max(f64::MIN_POSITIVE);
    for a in active {
        if a.row >= 2 && a.side.sign_ok(a.multiplier, WARM_SIGN_TOL * scale) {
            out.push((a.row - 2, a.side));
        }
    }
}

/// The walking MPC on the structured Gram backend: a constant
/// [`MpcCache`], then per tick `solve(plan, tick, state)` and the first jerk.
#[derive(Debug, Clone)]
pub struct StructuredMpc {
    cache: Arc<MpcCache>,
    options: SolveOptions,
    settings: Settings,
    backend: GramCholesky<WalkingGram>,
    ws: Workspace,
    hz: Horizon,
    c: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    s0: Vec<f64>,
    /// Start ZMP trajectory (absolute).
    z0: [Vec<f64>; 2],
    /// Solution ZMP trajectory (absolute), valid if `z_full`.
    z: [Vec<f64>; 2],
    z_full: bool,
    warm: Vec<(usize, Side)>,
    prev_tick: Option<usize>,
}

impl StructuredMpc {
    /// Size every buffer once.
    pub fn new(cache: Arc<MpcCache>, options: SolveOptions) -> Self {
        let n = cache.n;
        let m = cache.num_rows();
        let backend = GramCholesky::new(WalkingGram::new(&cache.gamma, m));
        let ws = Workspace::new(m, backend.capacity());
        StructuredMpc {
            options,
            settings: options.settings(),
            backend,
            ws,
            hz: Horizon::new(n),
            c: vec![0.0; m],
            lb: vec![0.0; m],
            ub: vec![0.0; m],
            s0: vec![0.0; m],
            z0: [vec![0.0; n], vec![0.0; n]],
            z: [vec![0.0; n], vec![0.0; n]],
            z_full: false,
            warm: Vec::with_capacity(m),
            prev_tick: None,
            cache,
        }
    }

    /// The options.
    pub fn options(&self) -> &SolveOptions {
        &self.options
    }

    /// Forget the warm start.
    pub fn reset(&mut self) {
        self.prev_tick = None;
        self.warm.clear();
    }

    /// The backend (tests compare its Gram entries with dense ones).
    pub fn backend(&self) -> &GramCholesky<WalkingGram> {
        &self.backend
    }

    /// The horizon data of the last solve.
    pub fn horizon(&self) -> &Horizon {
        &self.hz
    }

    /// LDP data of the last solve in constraint space: `(c, lb, ub, s0)`.
    pub fn ldp(&self) -> (&[f64], &[f64], &[f64], &[f64]) {
        (&self.c, &self.lb, &self.ub, &self.s0)
    }

    /// Final working set of the last solve, with multipliers.
    pub fn active(&self) -> &[ActiveRow] {
        self.ws.active()
    }

    /// The warm-start set the next tick will use (already shifted).
    pub fn next_warm_set(&self) -> &[(usize, Side)] {
        &self.warm
    }

    /// Solve the QP of tick `tick` (time `tick * T`) from `state`.
    pub fn solve(
        &mut self,
        table: &PlanTable,
        tick: usize,
        state: &State,
    ) -> Result<TickOutput, StartError> {
        let n = self.cache.n;
        let m = 2 * n;
        self.hz.fill_rows(table, tick);
        self.hz.fill_free(&self.cache, state);
        self.hz.fill_unconstrained(&self.cache, state);

        let warm =
            self.options.start == Start::Warm && tick > 0 && self.prev_tick == Some(tick - 1);
        // Start trajectory: shifted previous one, or the centres (eq. 15).
        for ax in 0..2 {
            if warm {
                self.z0[ax].copy_within_from(&self.z[ax], 1);
                self.z0[ax][n - 1] = self.hz.center[ax][n - 1];
            } else {
                self.z0[ax].copy_from_slice(&self.hz.center[ax]);
            }
        }
        if !warm {
            self.warm.clear();
        }

        // Rows into the Gram source; LDP data in constraint space, where a
        // row value is D_r (Z - Z_free).
        let src = self.backend.source_mut();
        let hz = &self.hz;
        for r in 0..m {
            let k = r / 2;
            let (dx, dy) = (hz.dx[r], hz.dy[r]);
            src.set_row(r, k, dx, dy);
            let free = dx * hz.zfree[0][k] + dy * hz.zfree[1][k];
            self.lb[r] = hz.lo[r] - free;
            self.ub[r] = hz.hi[r] - free;
            self.c[r] = dx * hz.zu[0][k] + dy * hz.zu[1][k];
            self.s0[r] = dx * self.z0[0][k] + dy * self.z0[1][k] - free;
        }
        let ldp = Ldp {
            c: &self.c,
            lb: &self.lb,
            ub: &self.ub,
        };
        let outcome = self.ws.solve(
            &mut self.backend,
            &ldp,
            &self.s0,
            &self.warm,
            &self.settings,
        )?;

        // First jerk: P_zu(1,1) u_0 = Z_0 - Z_free,0 (one division), Z from
        // the point combination v = theta0 v0 - (1 - theta0) p + M' mu,
        // i.e. Z - Z_free = theta0 (Z0 - Z_free) + (1 - theta0) P_zu U_unc + Gamma D' mu.
        self.z_full = false;
        let mut dz0 = [0.0; 2];
        {
            let pt = self.ws.point();
            let src = self.backend.source();
            for ax in 0..2 {
                dz0[ax] = pt.theta0 * (self.z0[ax][0] - self.hz.zfree[ax][0])
                    + (1.0 - pt.theta0) * self.hz.zu[ax][0];
            }
            for (r, &mu) in pt.mu.iter().enumerate() {
                if mu != 0.0 {
                    let (k, dx, dy) = src.row(r);
                    let g = src.gamma_row(k)[0];
                    dz0[0] += mu * dx * g;
                    dz0[1] += mu * dy * g;
                }
            }
        }
        let zu00 = self.cache.pred.zu.get(0, 0);
        let jerk = [dz0[0] / zu00, dz0[1] / zu00];
        if self.options.start == Start::Warm {
            self.recover_trajectory();
            shift_working_set(self.ws.active(), &mut self.warm);
            self.prev_tick = Some(tick);
        }
        Ok(TickOutput {
            jerk,
            iterations: outcome.iterations,
            active: self.ws.active().len(),
            status: outcome.status,
        })
    }

    /// Full ZMP trajectory of the last solution: `2 N` flops per touched row.
    fn recover_trajectory(&mut self) {
        if self.z_full {
            return;
        }
        let n = self.cache.n;
        let pt = self.ws.point();
        let src = self.backend.source();
        let keep = 1.0 - pt.theta0;
        for ax in 0..2 {
            let (z, z0, zf, zu) = (
                &mut self.z[ax],
                &self.z0[ax],
                &self.hz.zfree[ax],
                &self.hz.zu[ax],
            );
            for k in 0..n {
                z[k] = zf[k] + pt.theta0 * (z0[k] - zf[k]) + keep * zu[k];
            }
        }
        for (r, &mu) in pt.mu.iter().enumerate() {
            if mu != 0.0 {
                let (k, dx, dy) = src.row(r);
                let g = src.gamma_row(k);
                let [zx, zy] = &mut self.z;
                for i in 0..n {
                    zx[i] += mu * dx * g[i];
                    zy[i] += mu * dy * g[i];
                }
            }
        }
        self.z_full = true;
    }

    /// The predicted ZMP trajectory of the last solution (absolute).
    pub fn zmp_trajectory(&mut self) -> [&[f64]; 2] {
        self.recover_trajectory();
        [&self.z[0], &self.z[1]]
    }

    /// The jerks of the last solution (untimed diagnostics, `O(N^2)`).
    pub fn jerk_trajectory(&mut self, u: [&mut [f64]; 2]) {
        self.recover_trajectory();
        let [ux, uy] = u;
        self.cache.jerk_from_zmp(&self.z[0], &self.hz.zfree[0], ux);
        self.cache.jerk_from_zmp(&self.z[1], &self.hz.zfree[1], uy);
    }
}

/// `dst[k] = src[k + by]` for `k < len - by`.
trait CopyWithinFrom {
    fn copy_within_from(&mut self, src: &[f64], by: usize);
}

impl CopyWithinFrom for Vec<f64> {
    fn copy_within_from(&mut self, src: &[f64], by: usize) {
        let len = self.len();
        self[..len - by].copy_from_slice(&src[by..len]);
    }
}
