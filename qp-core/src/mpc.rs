//! Condensed linear MPC of a discrete-time LTI system.
//!
//! The system `x_{k+1} = A x_k + B u_k` (`nx` states, `nu` inputs) over a
//! horizon of `N` samples, with the inputs `U = (u_0, ..., u_{N-1})` as the
//! only variables (the states are eliminated, "condensed"):
//!
//! ```text
//! min 1/2 (sum_{k=1..N-1} x_k'Q x_k + x_N'P x_N + sum_{k=0..N-1} u_k'R u_k)
//! s.t. x_min <= x_k <= x_max  (k = 1..N, the components with a finite bound)
//!      u_min <= u_k <= u_max  (k = 0..N-1)
//! ```
//!
//! With `X = (x_1, ..., x_N) = Phi x_0 + Gamma U` the QP is
//! `min 1/2 U'HU + g'U`, `H = Gamma' Qbar Gamma + Rbar`, `g = F x_0`,
//! `F = Gamma' Qbar Phi`: `H` and the state rows (rows of `Gamma`) are fixed,
//! only `g` and the row bounds `x_min - (Phi x_0)_r`, `x_max - (Phi x_0)_r`
//! move with the measured state. [`CondensedMpc`] forms the fixed part once
//! ([`CondensedMpc::problem`] gives a [`QpProblem`] for a
//! [`QpSolver`](crate::QpSolver)), and writes the moving part for a given
//! `x_0` into caller buffers without allocating
//! ([`CondensedMpc::linear_cost_into`], [`CondensedMpc::row_bounds_into`]),
//! in `O(N nu nx + m nx)`.
//!
//! Row numbering (as [`crate::Solution::active`] gives it): state row
//! `(k - 1) nb + i` is the `i`-th bounded component of `x_k`
//! (`nb` = [`CondensedMpc::bounded_states`]`.len()`), then, when the inputs
//! are bounded, row `m + k nu + j` is the bound on component `j` of `u_k`.
//! [`CondensedMpc::shift_into`] moves a horizon solution and its working set
//! one sample on, the warm start of the next tick for
//! [`QpSolver::solve_warm`](crate::QpSolver::solve_warm).
//!
//! ```
//! use qp_core::mpc::{CondensedMpc, LtiSystem};
//! use qp_core::{BackendKind, QpSolver, Status};
//!
//! let sys = LtiSystem {
//!     nx: 2, nu: 1,
//!     a: vec![1.0, 0.1, 0.0, 1.0], b: vec![0.005, 0.1],
//!     q: vec![10.0, 0.0, 0.0, 1.0], r: vec![0.1], p: None,
//!     horizon: 10,
//!     u_min: Some(vec![-1.0]), u_max: Some(vec![1.0]),
//!     x_min: None, x_max: Some(vec![f64::INFINITY, 1.0]),
//! };
//! let mpc = CondensedMpc::new(&sys).unwrap();
//! let mut solver = QpSolver::new(&mpc.problem(&[1.0, 0.0]).unwrap(), BackendKind::Gram)?;
//! let (mut g, mut lb, mut ub) = (vec![0.0; mpc.n()], vec![0.0; mpc.m()], vec![0.0; mpc.m()]);
//! mpc.linear_cost_into(&[1.0, 0.0], &mut g);
//! mpc.row_bounds_into(&[1.0, 0.0], &mut lb, &mut ub);
//! solver.set_linear_cost(&g)?;
//! solver.set_bounds(&lb, &ub)?;
//! let sol = solver.solve();
//! assert_eq!(sol.status, Status::Optimal);
//! let (mut u, mut warm) = (vec![0.0; mpc.n()], Vec::new());
//! mpc.shift_into(&sol.x, sol.active.iter().map(|a| (a.row, a.side)), &mut u, &mut warm);
//! # Ok::<(), qp_core::QpError>(())
//! ```

use crate::{QpError, QpProblem, RowMatrix, Side};
use std::fmt;

/// A discrete-time LTI system with a quadratic cost and box bounds: the
/// data of a condensed MPC. Matrices are row-major; bounds have one entry
/// per component, `+-infinity` for none (`None` = no bound at all).
#[derive(Debug, Clone, PartialEq)]
pub struct LtiSystem {
    /// Number of states.
    pub nx: usize,
    /// Number of inputs.
    pub nu: usize,
    /// `A`, `nx x nx`.
    pub a: Vec<f64>,
    /// `B`, `nx x nu`.
    pub b: Vec<f64>,
    /// State weight `Q`, `nx x nx`, symmetric positive semidefinite.
    pub q: Vec<f64>,
    /// Input weight `R`, `nu x nu`, symmetric positive definite.
    pub r: Vec<f64>,
    /// Terminal weight `P`, `nx x nx` (`None`: `Q`).
    pub p: Option<Vec<f64>>,
    /// Horizon `N >= 1`.
    pub horizon: usize,
    /// Lower input bounds, `nu`.
    pub u_min: Option<Vec<f64>>,
    /// Upper input bounds, `nu`.
    pub u_max: Option<Vec<f64>>,
    /// Lower state bounds, `nx` (on `x_1..x_N`).
    pub x_min: Option<Vec<f64>>,
    /// Upper state bounds, `nx`.
    pub x_max: Option<Vec<f64>>,
}

/// An invalid [`LtiSystem`]: the field and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MpcError {
    /// The field (`A`, `B`, `Q`, `R`, `P`, `N`, `x0`, `u_min`, ...).
    pub field: &'static str,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for MpcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

impl std::error::Error for MpcError {}

fn err(field: &'static str, message: impl Into<String>) -> MpcError {
    MpcError {
        field,
        message: message.into(),
    }
}

/// A bound magnitude at or beyond which a bound counts as infinite (as in
/// [`QpProblem`]).
const INF_BOUND: f64 = 1e20;

/// The condensed MPC of an [`LtiSystem`]: `H`, the state rows, and the maps
/// from `x_0` to `g` and to the row bounds. Built once; per tick only
/// [`CondensedMpc::linear_cost_into`] and [`CondensedMpc::row_bounds_into`].
#[derive(Debug, Clone)]
pub struct CondensedMpc {
    nx: usize,
    nu: usize,
    horizon: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    /// `H`, `n x n`, `n = N nu`, exactly symmetric.
    h: Vec<f64>,
    /// `F = Gamma' Qbar Phi`, `n x nx`: `g = F x0`.
    f: Vec<f64>,
    /// State rows (rows of `Gamma`), `m x n`.
    rows: Vec<f64>,
    /// `(A^k)_{i,:}` of each state row, `m x nx`.
    phi_rows: Vec<f64>,
    /// Row bounds before the shift by `Phi x0`.
    row_lo: Vec<f64>,
    row_hi: Vec<f64>,
    bounded: Vec<usize>,
    /// Variable bounds (`None` when the inputs are unbounded).
    var_lo: Option<Vec<f64>>,
    var_hi: Option<Vec<f64>>,
}

fn check_len(field: &'static str, v: &[f64], len: usize, what: &str) -> Result<(), MpcError> {
    if v.len() != len {
        return Err(err(
            field,
            format!(
                "wrong dimension, expected {len} entries ({what}), got {}",
                v.len()
            ),
        ));
    }
    Ok(())
}

fn check_finite(field: &'static str, v: &[f64]) -> Result<(), MpcError> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(err(field, format!("entry {i} is not a finite number")));
    }
    Ok(())
}

fn check_symmetric(field: &'static str, v: &[f64], n: usize) -> Result<(), MpcError> {
    for i in 0..n {
        for j in 0..i {
            let (x, y) = (v[i * n + j], v[j * n + i]);
            if (x - y).abs() > 1e-12 * (1.0 + x.abs().max(y.abs())) {
                return Err(err(
                    field,
                    format!("not symmetric, {field}[{i}][{j}] = {x} != {field}[{j}][{i}] = {y}"),
                ));
            }
        }
    }
    Ok(())
}

/// Whether the symmetric `n x n` matrix `v` is positive definite
/// (`semi`: semidefinite up to rounding), by a Cholesky factorisation of
/// `v + shift I`.
fn positive(v: &[f64], n: usize, semi: bool) -> bool {
    let scale = (0..n).fold(0.0f64, |s, i| s.max(v[i * n + i].abs()));
    let shift = if semi { 1e-10 * scale.max(1e-300) } else { 0.0 };
    let mut l = v.to_vec();
    for i in 0..n {
        l[i * n + i] += shift;
    }
    for j in 0..n {
        let mut d = l[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        l[j * n + j] = d;
        for i in j + 1..n {
            let mut s = l[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = s / d;
        }
    }
    true
}

/// Bounds of one kind, `len` entries, `None` = all `inf` (of `sign`).
fn bounds(
    field: &'static str,
    v: &Option<Vec<f64>>,
    len: usize,
    what: &str,
    inf: f64,
) -> Result<Vec<f64>, MpcError> {
    match v {
        None => Ok(vec![inf; len]),
        Some(v) => {
            check_len(field, v, len, what)?;
            if let Some(i) = v.iter().position(|x| x.is_nan()) {
                return Err(err(field, format!("entry {i} is NaN")));
            }
            Ok(v.iter()
                .map(|&x| {
                    if x.abs() >= INF_BOUND {
                        inf.abs() * x.signum()
                    } else {
                        x
                    }
                })
                .collect())
        }
    }
}

/// `c = a b`, `a` `r x k`, `b` `k x c` (row-major).
fn matmul(a: &[f64], b: &[f64], r: usize, k: usize, c: usize) -> Vec<f64> {
    let mut out = vec![0.0; r * c];
    for i in 0..r {
        for l in 0..k {
            let x = a[i * k + l];
            if x != 0.0 {
                for j in 0..c {
                    out[i * c + j] += x * b[l * c + j];
                }
            }
        }
    }
    out
}

/// The number of steps at the end of the horizon whose state rows keep
/// their own step in [`CondensedMpc::shift_into`]. On the three systems
/// that `qp mpc` ships (double integrator, quadrotor axis, spring chain),
/// warm solves take 1.55, 1.69 and 1.18 iterations per tick with 3,
/// against 1.69, 2.00 and 1.18 with a plain shift (0) and 1.57, 1.73 and
/// 1.18 with 2; on the first two, 1.60 and 1.76 with 6, and 2.76 and 3.29
/// with every step kept (the working set not shifted at all).
pub const TAIL_STEPS: usize = 3;

impl CondensedMpc {
    /// Condense `sys`; checks every field (dimensions, finite entries, `Q`,
    /// `R`, `P` symmetric, `R` positive definite, `Q`, `P` positive
    /// semidefinite, `min <= max`).
    pub fn new(sys: &LtiSystem) -> Result<Self, MpcError> {
        let (nx, nu, nh) = (sys.nx, sys.nu, sys.horizon);
        if nx == 0 {
            return Err(err("A", "empty (the system needs at least one state)"));
        }
        if nu == 0 {
            return Err(err("B", "no columns (the system needs at least one input)"));
        }
        if nh == 0 {
            return Err(err("N", "the horizon must be at least 1"));
        }
        check_len("A", &sys.a, nx * nx, "nx x nx")?;
        check_len("B", &sys.b, nx * nu, "nx x nu")?;
        check_len("Q", &sys.q, nx * nx, "nx x nx")?;
        check_len("R", &sys.r, nu * nu, "nu x nu")?;
        for (field, v) in [("A", &sys.a), ("B", &sys.b), ("Q", &sys.q), ("R", &sys.r)] {
            check_finite(field, v)?;
        }
        check_symmetric("Q", &sys.q, nx)?;
        check_symmetric("R", &sys.r, nu)?;
        if !positive(&sys.q, nx, true) {
            return Err(err("Q", "not positive semidefinite"));
        }
        if !positive(&sys.r, nu, false) {
            return Err(err("R", "not positive definite"));
        }
        let p = match &sys.p {
            Some(p) => {
                check_len("P", p, nx * nx, "nx x nx")?;
                check_finite("P", p)?;
                check_symmetric("P", p, nx)?;
                if !positive(p, nx, true) {
                    return Err(err("P", "not positive semidefinite"));
                }
                p.clone()
            }
            None => sys.q.clone(),
        };
        let inf = f64::INFINITY;
        let x_lo = bounds("x_min", &sys.x_min, nx, "nx, one per state", -inf)?;
        let x_hi = bounds("x_max", &sys.x_max, nx, "nx, one per state", inf)?;
        let u_lo = bounds("u_min", &sys.u_min, nu, "nu, one per input", -inf)?;
        let u_hi = bounds("u_max", &sys.u_max, nu, "nu, one per input", inf)?;
        for (lo, hi, field, lo_name) in [
            (&x_lo, &x_hi, "x_min", "x_max"),
            (&u_lo, &u_hi, "u_min", "u_max"),
        ] {
            for i in 0..lo.len() {
                if lo[i] > hi[i] || lo[i] == inf || hi[i] == -inf {
                    return Err(err(
                        field,
                        format!("entry {i} is {} > {lo_name}[{i}] = {}", lo[i], hi[i]),
                    ));
                }
            }
        }

        let n = nh * nu;
        let ny = nh * nx;
        // Phi = (A, A^2, ..., A^N) stacked (ny x nx); Gamma (ny x n):
        // block (k, j) = A^{k-j} B for j <= k (block rows k = 0 for x_1).
        let mut phi = vec![0.0; ny * nx];
        phi[..nx * nx].copy_from_slice(&sys.a);
        for k in 1..nh {
            let next = matmul(&sys.a, &phi[(k - 1) * nx * nx..k * nx * nx], nx, nx, nx);
            phi[k * nx * nx..(k + 1) * nx * nx].copy_from_slice(&next);
        }
        // A^d B for d = 0..N-1.
        let mut apb = vec![0.0; nh * nx * nu];
        apb[..nx * nu].copy_from_slice(&sys.b);
        for d in 1..nh {
            let next = matmul(&sys.a, &apb[(d - 1) * nx * nu..d * nx * nu], nx, nx, nu);
            apb[d * nx * nu..(d + 1) * nx * nu].copy_from_slice(&next);
        }
        let mut gamma = vec![0.0; ny * n];
        for k in 0..nh {
            for j in 0..=k {
                let blk = &apb[(k - j) * nx * nu..(k - j + 1) * nx * nu];
                for i in 0..nx {
                    for c in 0..nu {
                        gamma[(k * nx + i) * n + j * nu + c] = blk[i * nu + c];
                    }
                }
            }
        }
        // W = Qbar Gamma, V = Qbar Phi (block diagonal Qbar).
        let mut w = vec![0.0; ny * n];
        let mut v = vec![0.0; ny * nx];
        for k in 0..nh {
            let wk = if k + 1 == nh { &p } else { &sys.q };
            let gk = matmul(wk, &gamma[k * nx * n..(k + 1) * nx * n], nx, nx, n);
            w[k * nx * n..(k + 1) * nx * n].copy_from_slice(&gk);
            let pk = matmul(wk, &phi[k * nx * nx..(k + 1) * nx * nx], nx, nx, nx);
            v[k * nx * nx..(k + 1) * nx * nx].copy_from_slice(&pk);
        }
        // H = Gamma' W + Rbar, F = Gamma' V.
        let mut h = vec![0.0; n * n];
        let mut f = vec![0.0; n * nx];
        for r in 0..ny {
            let grow = &gamma[r * n..(r + 1) * n];
            let wrow = &w[r * n..(r + 1) * n];
            let vrow = &v[r * nx..(r + 1) * nx];
            for (i, &gi) in grow.iter().enumerate() {
                if gi == 0.0 {
                    continue;
                }
                for (hj, &wj) in h[i * n..(i + 1) * n].iter_mut().zip(wrow) {
                    *hj += gi * wj;
                }
                for (fj, &vj) in f[i * nx..(i + 1) * nx].iter_mut().zip(vrow) {
                    *fj += gi * vj;
                }
            }
        }
        for k in 0..nh {
            for i in 0..nu {
                for j in 0..nu {
                    h[(k * nu + i) * n + k * nu + j] += sys.r[i * nu + j];
                }
            }
        }
        for i in 0..n {
            for j in 0..i {
                let s = 0.5 * (h[i * n + j] + h[j * n + i]);
                h[i * n + j] = s;
                h[j * n + i] = s;
            }
        }

        let bounded: Vec<usize> = (0..nx)
            .filter(|&i| x_lo[i].is_finite() || x_hi[i].is_finite())
            .collect();
        let m = nh * bounded.len();
        let mut rows = Vec::with_capacity(m * n);
        let mut phi_rows = Vec::with_capacity(m * nx);
        let mut row_lo = Vec::with_capacity(m);
        let mut row_hi = Vec::with_capacity(m);
        for k in 0..nh {
            for &i in &bounded {
                let r = k * nx + i;
                rows.extend_from_slice(&gamma[r * n..(r + 1) * n]);
                phi_rows.extend_from_slice(&phi[r * nx..(r + 1) * nx]);
                row_lo.push(x_lo[i]);
                row_hi.push(x_hi[i]);
            }
        }
        let has_var = u_lo.iter().chain(&u_hi).any(|x| x.is_finite());
        let (var_lo, var_hi) = if has_var {
            let rep = |b: &[f64]| (0..nh).flat_map(|_| b.iter().copied()).collect::<Vec<_>>();
            (Some(rep(&u_lo)), Some(rep(&u_hi)))
        } else {
            (None, None)
        };
        Ok(CondensedMpc {
            nx,
            nu,
            horizon: nh,
            a: sys.a.clone(),
            b: sys.b.clone(),
            h,
            f,
            rows,
            phi_rows,
            row_lo,
            row_hi,
            bounded,
            var_lo,
            var_hi,
        })
    }

    /// Number of QP variables, `N nu`.
    pub fn n(&self) -> usize {
        self.horizon * self.nu
    }

    /// Number of general rows (state bounds), `N` times the number of
    /// bounded state components.
    pub fn m(&self) -> usize {
        self.row_lo.len()
    }

    /// Number of states.
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// Number of inputs.
    pub fn nu(&self) -> usize {
        self.nu
    }

    /// The horizon `N`.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The state components with a finite bound (the rows of each step).
    pub fn bounded_states(&self) -> &[usize] {
        &self.bounded
    }

    /// `H`, row-major `n x n`.
    pub fn hessian(&self) -> &[f64] {
        &self.h
    }

    /// The state rows, row-major `m x n`.
    pub fn rows(&self) -> &[f64] {
        &self.rows
    }

    /// The variable bounds `(lower, upper)`, `n` each, or `None` when the
    /// inputs are unbounded. Fixed: they do not depend on `x_0`.
    pub fn var_bounds(&self) -> Option<(&[f64], &[f64])> {
        match (&self.var_lo, &self.var_hi) {
            (Some(l), Some(u)) => Some((l, u)),
            _ => None,
        }
    }

    /// `g = F x0` into `g` (length `n`). Panics on wrong lengths.
    pub fn linear_cost_into(&self, x0: &[f64], g: &mut [f64]) {
        assert_eq!(x0.len(), self.nx, "x0: length nx");
        assert_eq!(g.len(), self.n(), "g: length n");
        for (gi, frow) in g.iter_mut().zip(self.f.chunks_exact(self.nx)) {
            *gi = frow.iter().zip(x0).map(|(a, b)| a * b).sum();
        }
    }

    /// The bounds of the state rows for `x0` into `lb`, `ub` (length `m`):
    /// `x_min_i - (A^k x0)_i` and `x_max_i - (A^k x0)_i` (infinite stays
    /// infinite). Panics on wrong lengths.
    pub fn row_bounds_into(&self, x0: &[f64], lb: &mut [f64], ub: &mut [f64]) {
        assert_eq!(x0.len(), self.nx, "x0: length nx");
        assert_eq!(lb.len(), self.m(), "lb: length m");
        assert_eq!(ub.len(), self.m(), "ub: length m");
        for (r, prow) in self.phi_rows.chunks_exact(self.nx).enumerate() {
            let free: f64 = prow.iter().zip(x0).map(|(a, b)| a * b).sum();
            lb[r] = self.row_lo[r] - free;
            ub[r] = self.row_hi[r] - free;
        }
    }

    /// The QP of the tick at `x0` (allocates: for building the solver once,
    /// or for writing a tick's QP out).
    pub fn problem(&self, x0: &[f64]) -> Result<QpProblem, QpError> {
        let (n, m) = (self.n(), self.m());
        let mut g = vec![0.0; n];
        self.linear_cost_into(x0, &mut g);
        let h = RowMatrix::from_row_major(n, n, self.h.clone())?;
        let mut qp = QpProblem::new(h, g)?;
        if m > 0 {
            let (mut lb, mut ub) = (vec![0.0; m], vec![0.0; m]);
            self.row_bounds_into(x0, &mut lb, &mut ub);
            let a = RowMatrix::from_row_major(m, n, self.rows.clone())?;
            qp = qp.with_constraints(a, lb, ub)?;
        }
        if let Some((lo, hi)) = self.var_bounds() {
            qp = qp.with_bounds(Some(lo.to_vec()), Some(hi.to_vec()))?;
        }
        Ok(qp)
    }

    /// The predicted states `x_1..x_N` of the inputs `u` from `x0`, into
    /// `out` (length `N nx`), by stepping the model.
    pub fn predict_into(&self, x0: &[f64], u: &[f64], out: &mut [f64]) {
        let (nx, nu) = (self.nx, self.nu);
        assert_eq!(u.len(), self.n(), "u: length n");
        assert_eq!(out.len(), self.horizon * nx, "out: length N nx");
        for k in 0..self.horizon {
            let (done, rest) = out.split_at_mut(k * nx);
            let prev = if k == 0 { x0 } else { &done[(k - 1) * nx..] };
            self.step(prev, &u[k * nu..(k + 1) * nu], &mut rest[..nx]);
        }
    }

    /// One exact step of the model: `next = A x + B u`.
    pub fn step(&self, x: &[f64], u: &[f64], next: &mut [f64]) {
        let (nx, nu) = (self.nx, self.nu);
        assert_eq!(x.len(), nx, "x: length nx");
        assert_eq!(u.len(), nu, "u: length nu");
        assert_eq!(next.len(), nx, "next: length nx");
        for i in 0..nx {
            let ax: f64 = (0..nx).map(|j| self.a[i * nx + j] * x[j]).sum();
            let bu: f64 = (0..nu).map(|j| self.b[i * nu + j] * u[j]).sum();
            next[i] = ax + bu;
        }
    }

    /// Shift a horizon solution and its working set by one sample, the warm
    /// start of the next tick (`QpSolver::solve_warm(u_out, warm_out)`):
    /// `u_out = (u_1, ..., u_{N-1}, u_{N-1})`. Sides are kept, and:
    ///
    /// * a state row of step `k + 1` becomes the same row of step `k` (the
    ///   rows of `x_1` are dropped), except near the end of the horizon:
    ///   the rows of the last [`TAIL_STEPS`] steps keep the steps they had
    ///   (a row of step `N - TAIL_STEPS + 1` gives both). Those steps sit
    ///   in the new horizon where they sat in the old one, at the same
    ///   distance from the terminal cost, and a row held there by it is
    ///   likely held there again;
    /// * a bound on `u_{k+1}` becomes the same bound on `u_k` (those of
    ///   `u_0` are dropped), and a bound on `u_{N-1}` also stays, as
    ///   `u_out` repeats `u_{N-1}`.
    ///
    /// The shifted point need not be feasible (`solve_warm` repairs it).
    /// `warm_out` gets at most `m + n` entries, and no allocation once it
    /// has that capacity. Panics if `u` or `u_out` is not of length `n`;
    /// rows beyond `m + n` are dropped.
    pub fn shift_into(
        &self,
        u: &[f64],
        working: impl IntoIterator<Item = (usize, Side)>,
        u_out: &mut [f64],
        warm_out: &mut Vec<(usize, Side)>,
    ) {
        let (n, m, nu) = (self.n(), self.m(), self.nu);
        assert_eq!(u.len(), n, "u: length n");
        assert_eq!(u_out.len(), n, "u_out: length n");
        u_out[..n - nu].copy_from_slice(&u[nu..]);
        u_out[n - nu..].copy_from_slice(&u[n - nu..]);
        let nb = self.bounded.len();
        let has_var = self.var_lo.is_some();
        warm_out.clear();
        // State rows from here on are in the last `TAIL_STEPS` steps.
        let tail = m.saturating_sub(TAIL_STEPS * nb);
        for (row, side) in working {
            if row < m {
                if row >= nb && row < tail + nb {
                    warm_out.push((row - nb, side));
                }
                if row >= tail {
                    warm_out.push((row, side));
                }
            } else if has_var && row < m + n {
                if row - m >= nu {
                    warm_out.push((row - nu, side));
                }
                if row + nu >= m + n {
                    warm_out.push((row, side));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_horizon_two() {
        // x+ = 2x + u, Q = 1, P = 3, R = 1, N = 2.
        let sys = LtiSystem {
            nx: 1,
            nu: 1,
            a: vec![2.0],
            b: vec![1.0],
            q: vec![1.0],
            r: vec![1.0],
            p: Some(vec![3.0]),
            horizon: 2,
            u_min: None,
            u_max: None,
            x_min: Some(vec![-1.0]),
            x_max: None,
        };
        let mpc = CondensedMpc::new(&sys).unwrap();
        // x1 = 2 x0 + u0, x2 = 4 x0 + 2 u0 + u1.
        // H = [[1 + 1 + 3*4, 3*2], [6, 1 + 3]] = [[14, 6], [6, 4]].
        assert_eq!(mpc.hessian(), &[14.0, 6.0, 6.0, 4.0]);
        let mut g = [0.0; 2];
        mpc.linear_cost_into(&[1.0], &mut g);
        // g = Gamma' Qbar Phi x0 = [1*2 + 2*3*4, 3*4] = [26, 12].
        assert_eq!(g, [26.0, 12.0]);
        let (mut lb, mut ub) = ([0.0; 2], [0.0; 2]);
        mpc.row_bounds_into(&[1.0], &mut lb, &mut ub);
        assert_eq!(lb, [-3.0, -5.0]);
        assert_eq!(ub, [f64::INFINITY; 2]);
        assert_eq!(mpc.rows(), &[1.0, 0.0, 2.0, 1.0]);
    }
}
