//! Offline precomputation: everything that depends only on (N, T, h, weights).
//!
//! Per axis the cost is that of the authors' own walking code (jerk, CoM
//! velocity to a zero reference, CoM position to the ZMP reference `Z_ref`,
//! the centre of the planned support at each sample; [`Weights`]); both axes
//! share `Q'`, so `Q = blockdiag(Q', Q')` (eq. 12) and `L_Q` is one `N x N`
//! factor:
//!
//! ```text
//! 1/2 a ||U||^2 + 1/2 b ||P_vs x + P_vu U||^2 + 1/2 c ||P_ps x + P_pu U - Z_ref||^2
//!   = 1/2 U' Q' U + g' U + const,   Q' = a I + b P_vu' P_vu + c P_pu' P_pu
//!   g = G_s x + G_r Z_ref,          G_s = b P_vu' P_vs + c P_pu' P_ps,  G_r = -c P_pu'
//! ```
//!
//! With `Q' = L_Q L_Q'` and `v = L_Q' U` the QP becomes the LDP of the paper
//! (eq. 17-19) with constraint matrix `M = D blockdiag(R, R)`,
//! `R = P_zu L_Q^-T`, and Gram matrix `M M'` built from `Gamma = R R'`.
//! The unconstrained ZMP trajectory relative to the free response is
//! `P_zu U_unc = K_s x + K_r Z_ref` with `K_s = -P_zu Q'^-1 G_s`,
//! `K_r = -P_zu Q'^-1 G_r`.

use faer::linalg::solvers::DenseSolveCore;
use qp_core::RowMatrix;

use crate::model::{matrix, AxisState, Lipm, Prediction};

/// The full state of the walking model: `[x axis, y axis]`.
pub type State = [AxisState; 2];

/// Cost weights `a` (jerk), `b` (CoM velocity to 0), `c` (CoM position to the ZMP reference).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// `a`: jerk.
    pub jerk: f64,
    /// `b`: CoM velocity, reference 0.
    pub velocity: f64,
    /// `c`: CoM position to the centre of the planned support.
    pub position: f64,
}

impl Default for Weights {
    /// The authors' walking code: `a = 1, b = 200, c = 1000`.
    fn default() -> Self {
        Weights {
            jerk: 1.0,
            velocity: 200.0,
            position: 1000.0,
        }
    }
}

/// Largest accepted `|x|` of a state component, m (position).
pub const MAX_STATE_POSITION: f64 = 1e6;
/// Largest accepted `|x'|` of a state component, m/s.
pub const MAX_STATE_VELOCITY: f64 = 1e6;
/// Largest accepted `|x''|` of a state component, m/s^2.
pub const MAX_STATE_ACCELERATION: f64 = 1e6;

/// Accepted sample periods `T`, s (inclusive).
pub const PERIOD_RANGE: (f64, f64) = (1e-4, 0.25);
/// Accepted CoM heights `h`, m (inclusive).
pub const HEIGHT_RANGE: (f64, f64) = (1e-2, 1e2);
/// Accepted gravities `g`, m/s^2 (inclusive).
pub const GRAVITY_RANGE: (f64, f64) = (1e-2, 1e3);
/// Accepted jerk weights `a` (inclusive; `a > 0` keeps `Q'` positive definite).
pub const JERK_WEIGHT_RANGE: (f64, f64) = (1e-6, 1e6);
/// Largest accepted velocity and position weights `b`, `c` (`>= 0`).
pub const MAX_TRACKING_WEIGHT: f64 = 1e6;

/// A state component that is not finite or beyond the physical bounds
/// ([`MAX_STATE_POSITION`], [`MAX_STATE_VELOCITY`], [`MAX_STATE_ACCELERATION`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateError {
    /// Axis: 0 for `x`, 1 for `y`.
    pub axis: usize,
    /// Component: 0 position, 1 velocity, 2 acceleration.
    pub index: usize,
    /// The offending value.
    pub value: f64,
}

impl StateError {
    /// The bound of component `index` (0 position, 1 velocity, 2 acceleration).
    pub fn bound(index: usize) -> f64 {
        [
            MAX_STATE_POSITION,
            MAX_STATE_VELOCITY,
            MAX_STATE_ACCELERATION,
        ][index.min(2)]
    }
}

impl std::fmt::Display for StateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let axis = ["x", "y"][self.axis.min(1)];
        let (what, unit) = [
            ("position", "m"),
            ("velocity", "m/s"),
            ("acceleration", "m/s^2"),
        ][self.index.min(2)];
        write!(
            f,
            "state {axis} {what} {} is not finite or beyond {:e} {unit}",
            self.value,
            StateError::bound(self.index)
        )
    }
}

impl std::error::Error for StateError {}

/// Check that every state component is finite and within its physical
/// bound; the first offending component (x axis first, then position,
/// velocity, acceleration) is reported.
pub fn check_state(state: &State) -> Result<(), StateError> {
    for (axis, x) in state.iter().enumerate() {
        for (index, &value) in x.iter().enumerate() {
            if !(value.abs() <= StateError::bound(index)) {
                return Err(StateError { axis, index, value });
            }
        }
    }
    Ok(())
}

/// Why a cache could not be built.
#[derive(Debug, Clone, PartialEq)]
pub enum CacheError {
    /// `N = 0`, or a non-positive (or NaN) period, height or gravity.
    BadDimensions,
    /// `Q'` is not positive definite (non-positive weights).
    NotPositiveDefinite,
    /// A positive period, height or gravity that is not finite or outside
    /// its documented range ([`PERIOD_RANGE`], [`HEIGHT_RANGE`],
    /// [`GRAVITY_RANGE`]).
    BadPendulum {
        /// `"period"`, `"height"` or `"gravity"`.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A weight that is not finite or outside its documented range
    /// ([`JERK_WEIGHT_RANGE`]; velocity and position in
    /// `[0, MAX_TRACKING_WEIGHT]`).
    BadWeights {
        /// `"jerk"`, `"velocity"` or `"position"`.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A precomputed matrix has a non-finite entry (an ill-conditioned
    /// pendulum and horizon).
    NonFinite {
        /// Name of the matrix (`"gamma"`, `"r"`, ...).
        matrix: &'static str,
    },
}

impl std::fmt::Display for CacheError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CacheError::BadDimensions => {
                write!(f, "horizon must be >= 1, period and height > 0")
            }
            CacheError::NotPositiveDefinite => write!(f, "Q' is not positive definite"),
            CacheError::BadPendulum { field, value } => {
                let (lo, hi, unit) = match *field {
                    "period" => (PERIOD_RANGE.0, PERIOD_RANGE.1, "s"),
                    "height" => (HEIGHT_RANGE.0, HEIGHT_RANGE.1, "m"),
                    _ => (GRAVITY_RANGE.0, GRAVITY_RANGE.1, "m/s^2"),
                };
                write!(f, "{field} {value} outside [{lo:e}, {hi:e}] {unit}")
            }
            CacheError::BadWeights { field, value } => {
                let (lo, hi) = if *field == "jerk" {
                    JERK_WEIGHT_RANGE
                } else {
                    (0.0, MAX_TRACKING_WEIGHT)
                };
                write!(f, "{field} weight {value} outside [{lo:e}, {hi:e}]")
            }
            CacheError::NonFinite { matrix } => {
                write!(f, "precomputed matrix {matrix} has a non-finite entry")
            }
        }
    }
}

impl std::error::Error for CacheError {}

/// Everything computed offline, shared by every solver of a simulation.
#[derive(Debug, Clone)]
pub struct MpcCache {
    /// The pendulum.
    pub lipm: Lipm,
    /// Horizon `N`.
    pub n: usize,
    /// The weights.
    pub weights: Weights,
    /// Prediction matrices.
    pub pred: Prediction,
    /// `Q'` (N x N).
    pub q: RowMatrix,
    /// `L_Q`, lower Cholesky factor of `Q'`.
    pub lq: RowMatrix,
    /// `R = P_zu L_Q^-T` (N x N).
    pub r: RowMatrix,
    /// `Gamma = R R' = P_zu Q'^-1 P_zu'` (N x N, symmetric).
    pub gamma: RowMatrix,
    /// `Gamma`'s entries (row-major), shared by every structured solver
    /// built on this cache.
    pub gamma_shared: std::sync::Arc<[f64]>,
    /// `G_s` (N x 3): linear cost term from the state.
    pub gs: RowMatrix,
    /// `G_r` (N x N): linear cost term from the ZMP reference.
    pub gr: RowMatrix,
    /// `K_s` (N x 3): unconstrained ZMP minus free response, from the state.
    pub ks: RowMatrix,
    /// `K_r` (N x N): unconstrained ZMP minus free response, from the reference.
    pub kr: RowMatrix,
    /// Prefix sums of the columns of `K_r`, `(N + 1) x N` row-major: row `j`
    /// is `sum_{i < j} K_r[:, i]`. A piecewise-constant reference then costs
    /// `O(N)` per constant segment instead of `O(N^2)`.
    pub kr_prefix: RowMatrix,
    /// Columns of `P_zs` (for vectorised `P_zs x`).
    pub zs_cols: [Vec<f64>; 3],
    /// Columns of `P_zs + K_s`: the absolute unconstrained ZMP from the state.
    pub zunc_cols: [Vec<f64>; 3],
}

impl MpcCache {
    /// Precompute for horizon `n`, pendulum `lipm` and `weights`.
    pub fn new(lipm: Lipm, n: usize, weights: Weights) -> Result<Self, CacheError> {
        if n == 0 || !(lipm.period > 0.0) || !(lipm.height > 0.0) || !(lipm.gravity > 0.0) {
            return Err(CacheError::BadDimensions);
        }
        for (field, value, (lo, hi)) in [
            ("period", lipm.period, PERIOD_RANGE),
            ("height", lipm.height, HEIGHT_RANGE),
            ("gravity", lipm.gravity, GRAVITY_RANGE),
        ] {
            if !(lo <= value && value <= hi) {
                return Err(CacheError::BadPendulum { field, value });
            }
        }
        for (field, value, (lo, hi)) in [
            ("jerk", weights.jerk, JERK_WEIGHT_RANGE),
            ("velocity", weights.velocity, (0.0, MAX_TRACKING_WEIGHT)),
            ("position", weights.position, (0.0, MAX_TRACKING_WEIGHT)),
        ] {
            if !(lo <= value && value <= hi) {
                return Err(CacheError::BadWeights { field, value });
            }
        }
        let pred = Prediction::new(&lipm, n);
        let (a, b, c) = (weights.jerk, weights.velocity, weights.position);
        // The dense algebra by faer (products, Cholesky, inverse), stored as
        // qp-core row matrices.
        let (pu, vu, ps, vs, zu) = (
            to_faer(&pred.pu),
            to_faer(&pred.vu),
            to_faer(&pred.ps),
            to_faer(&pred.vs),
            to_faer(&pred.zu),
        );
        let vtv = vu.transpose() * &vu;
        let ptp = pu.transpose() * &pu;
        let qf = faer::Mat::from_fn(n, n, |i, j| {
            let id = if i == j { a } else { 0.0 };
            id + b * vtv[(i, j)] + c * ptp[(i, j)]
        });
        let llt = qf
            .llt(faer::Side::Lower)
            .map_err(|_| CacheError::NotPositiveDefinite)?;
        let lf = llt.L();
        // R L_Q' = P_zu: R' = L_Q^-1 P_zu'.
        let mut rt = zu.transpose().to_owned();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            lf,
            rt.as_mut(),
            faer::Par::Seq,
        );
        let rf = rt.transpose().to_owned();
        let gf = &rf * rf.transpose();
        // Gamma exactly symmetric (the Gram source reads row k as column k).
        let gamma = matrix(n, n, |i, j| if j <= i { gf[(i, j)] } else { gf[(j, i)] });
        let vts = vu.transpose() * &vs;
        let pts = pu.transpose() * &ps;
        let gsf = faer::Mat::from_fn(n, 3, |i, j| b * vts[(i, j)] + c * pts[(i, j)]);
        let grf = faer::Mat::from_fn(n, n, |i, j| -c * pu[(j, i)]);
        let zq = &zu * llt.inverse();
        let ksf = -(&zq * &gsf);
        let krf = -(&zq * &grf);
        let (q, r, gs, gr, ks, kr) = (
            from_faer(qf.as_ref()),
            from_faer(rf.as_ref()),
            from_faer(gsf.as_ref()),
            from_faer(grf.as_ref()),
            from_faer(ksf.as_ref()),
            from_faer(krf.as_ref()),
        );
        let lq = matrix(n, n, |i, j| if j <= i { lf[(i, j)] } else { 0.0 });
        let mut kr_prefix = RowMatrix::zeros(n + 1, n);
        for j in 0..n {
            for i in 0..n {
                let v = kr_prefix.row(j)[i] + kr.row(i)[j];
                kr_prefix.row_mut(j + 1)[i] = v;
            }
        }
        let cols = |a: &RowMatrix| -> [Vec<f64>; 3] {
            [0, 1, 2].map(|j| (0..n).map(|i| a.row(i)[j]).collect())
        };
        let zs_cols = cols(&pred.zs);
        let zunc_cols = cols(&matrix(n, 3, |i, j| pred.zs.row(i)[j] + ks.row(i)[j]));
        let finite = |m: &RowMatrix| m.as_slice().iter().all(|x| x.is_finite());
        for (matrix, m) in [
            ("pred.zu", &pred.zu),
            ("pred.zs", &pred.zs),
            ("q", &q),
            ("lq", &lq),
            ("r", &r),
            ("gamma", &gamma),
            ("gs", &gs),
            ("gr", &gr),
            ("ks", &ks),
            ("kr", &kr),
            ("kr_prefix", &kr_prefix),
        ] {
            if !finite(m) {
                return Err(CacheError::NonFinite { matrix });
            }
        }
        if !zunc_cols.iter().flatten().all(|x| x.is_finite()) {
            return Err(CacheError::NonFinite { matrix: "zunc" });
        }
        Ok(MpcCache {
            zunc_cols,
            zs_cols,
            lipm,
            n,
            weights,
            pred,
            q,
            lq,
            r,
            gamma_shared: gamma.as_slice().into(),
            gamma,
            gs,
            gr,
            ks,
            kr,
            kr_prefix,
        })
    }

    /// Number of LDP variables `n = 2N`.
    pub fn num_vars(&self) -> usize {
        2 * self.n
    }

    /// Number of constraint rows `m = 2N`.
    pub fn num_rows(&self) -> usize {
        2 * self.n
    }

    /// Jerks from a ZMP trajectory: solve `P_zu U = Z - Z_free` (one axis).
    pub fn jerk_from_zmp(&self, z: &[f64], zfree: &[f64], u: &mut [f64]) {
        for k in 0..self.n {
            u[k] = z[k] - zfree[k];
        }
        forward_substitution(&self.pred.zu, &mut u[..self.n]);
    }

    /// ZMP trajectory from jerks: `Z = P_zs x + P_zu U` (one axis).
    pub fn zmp_from_jerk(&self, x: &AxisState, u: &[f64], z: &mut [f64]) {
        for k in 0..self.n {
            let zs = self.pred.zs.row(k);
            let zu = &self.pred.zu.row(k)[..=k];
            z[k] = zs[0] * x[0]
                + zs[1] * x[1]
                + zs[2] * x[2]
                + zu.iter().zip(&u[..=k]).map(|(a, b)| a * b).sum::<f64>();
        }
    }

    /// Linear cost term `g = G_s x + G_r Z_ref` (one axis), `O(N^2)`.
    pub fn linear_term(&self, x: &AxisState, zref: &[f64], g: &mut [f64]) {
        for k in 0..self.n {
            let gsr = self.gs.row(k);
            g[k] = gsr[0] * x[0]
                + gsr[1] * x[1]
                + gsr[2] * x[2]
                + self
                    .gr
                    .row(k)
                    .iter()
                    .zip(zref)
                    .map(|(a, b)| a * b)
                    .sum::<f64>();
        }
    }

    /// The full MPC cost of jerks `u` (both axes, constants included):
    /// `sum_axes 1/2 a|U|^2 + 1/2 b|P_vs x + P_vu U|^2 + 1/2 c|P_ps x + P_pu U - Z_ref|^2`.
    /// Untimed diagnostics, `O(N^2)`.
    pub fn full_cost(&self, state: &State, zref: [&[f64]; 2], u: [&[f64]; 2]) -> f64 {
        let n = self.n;
        let w = self.weights;
        let mut total = 0.0;
        for ax in 0..2 {
            let x = &state[ax];
            let mut jerk = 0.0;
            let mut vel = 0.0;
            let mut pos = 0.0;
            for k in 0..n {
                jerk += u[ax][k] * u[ax][k];
                let vs = self.pred.vs.row(k);
                let ps = self.pred.ps.row(k);
                let mut v = vs[0] * x[0] + vs[1] * x[1] + vs[2] * x[2];
                let mut p = ps[0] * x[0] + ps[1] * x[1] + ps[2] * x[2] - zref[ax][k];
                for j in 0..=k {
                    v += self.pred.vu.row(k)[j] * u[ax][j];
                    p += self.pred.pu.row(k)[j] * u[ax][j];
                }
                vel += v * v;
                pos += p * p;
            }
            total += 0.5 * (w.jerk * jerk + w.velocity * vel + w.position * pos);
        }
        total
    }
}

impl MpcCache {
    /// `x = L_Q^-1 x` in place (forward substitution, one axis).
    pub fn solve_lq(&self, x: &mut [f64]) {
        forward_substitution(&self.lq, x);
    }

    /// `x = L_Q^-T x` in place (back substitution, one axis).
    pub fn solve_lq_t(&self, x: &mut [f64]) {
        let l = &self.lq;
        for i in (0..l.rows()).rev() {
            let xi = x[i] / l.row(i)[i];
            x[i] = xi;
            // Column i of L' is row i of L.
            for (xj, &lij) in x[..i].iter_mut().zip(&l.row(i)[..i]) {
                *xj -= lij * xi;
            }
        }
    }

    /// `out = L_Q' x` (one axis).
    pub fn mul_lq_t(&self, x: &[f64], out: &mut [f64]) {
        let l = &self.lq;
        let n = l.rows();
        out[..n].iter_mut().for_each(|o| *o = 0.0);
        for (i, &xi) in x.iter().enumerate().take(n) {
            for (o, &lij) in out[..=i].iter_mut().zip(&l.row(i)[..=i]) {
                *o += lij * xi;
            }
        }
    }
}

/// `x = L^-1 x` in place for lower-triangular `L`: the per-tick
/// triangular solves on the cached factors (no allocation).
fn forward_substitution(l: &RowMatrix, x: &mut [f64]) {
    for i in 0..l.rows() {
        let row = l.row(i);
        let s = x[i]
            - row[..i]
                .iter()
                .zip(&x[..i])
                .map(|(a, b)| a * b)
                .sum::<f64>();
        x[i] = s / row[i];
    }
}

fn to_faer(m: &RowMatrix) -> faer::Mat<f64> {
    faer::Mat::from_fn(m.rows(), m.cols(), |i, j| m.row(i)[j])
}

fn from_faer(m: faer::MatRef<'_, f64>) -> RowMatrix {
    matrix(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}
