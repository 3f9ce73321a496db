//! The linear inverted pendulum with piecewise-constant jerk (paper eq. 1-8).
//!
//! Per axis the state is `(x, x', x'')`, the input the jerk held over one
//! sample of length `T`:
//!
//! ```text
//! x_{k+1} = A x_k + B u_k,   A = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]],   B = [T^3/6, T^2/2, T]
//! z_k     = x_k - (h/g) x''_k                                              (eq. 4)
//! ```

use qp_core::RowMatrix;

/// Standard gravity used by default, m/s^2.
pub const GRAVITY: f64 = 9.81;

/// The LIPM of one axis: sample period, CoM height and gravity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lipm {
    /// Sample period `T`, s.
    pub period: f64,
    /// CoM height `h`, m.
    pub height: f64,
    /// Gravity `g`, m/s^2.
    pub gravity: f64,
}

/// State of one axis: position, velocity, acceleration.
pub type AxisState = [f64; 3];

impl Lipm {
    /// A pendulum with standard gravity.
    pub fn new(period: f64, height: f64) -> Self {
        Lipm {
            period,
            height,
            gravity: GRAVITY,
        }
    }

    /// `A` of eq. (2).
    pub fn a(&self) -> [[f64; 3]; 3] {
        let t = self.period;
        [[1.0, t, t * t / 2.0], [0.0, 1.0, t], [0.0, 0.0, 1.0]]
    }

    /// `B` of eq. (2).
    pub fn b(&self) -> [f64; 3] {
        let t = self.period;
        [t * t * t / 6.0, t * t / 2.0, t]
    }

    /// Integrate one sample exactly with constant jerk `u`: `A x + B u`.
    pub fn step(&self, x: &AxisState, u: f64) -> AxisState {
        let a = self.a();
        let b = self.b();
        let mut out = [0.0; 3];
        for i in 0..3 {
            out[i] = a[i][0] * x[0] + a[i][1] * x[1] + a[i][2] * x[2] + b[i] * u;
        }
        out
    }

    /// ZMP of a state (eq. 4).
    pub fn zmp(&self, x: &AxisState) -> f64 {
        x[0] - self.height / self.gravity * x[2]
    }

    /// Natural frequency `omega = sqrt(g/h)`.
    pub fn omega(&self) -> f64 {
        (self.gravity / self.height).sqrt()
    }

    /// Capture point (divergent component of motion) `x + x'/omega`.
    pub fn capture_point(&self, x: &AxisState) -> f64 {
        x[0] + x[1] / self.omega()
    }
}

/// Prediction matrices over `N` samples (eq. 6): with `X_hat` the state at
/// the current sample and `U` the next `N` jerks, the positions, velocities
/// and ZMPs at samples `1..=N` are `P_*s x_hat + P_*u U`.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Horizon length `N`.
    pub n: usize,
    /// `P_ps` (N x 3).
    pub ps: RowMatrix,
    /// `P_pu` (N x N, lower triangular).
    pub pu: RowMatrix,
    /// `P_vs` (N x 3).
    pub vs: RowMatrix,
    /// `P_vu` (N x N, lower triangular).
    pub vu: RowMatrix,
    /// `P_zs` (N x 3).
    pub zs: RowMatrix,
    /// `P_zu` (N x N, lower triangular, invertible).
    pub zu: RowMatrix,
}

impl Prediction {
    /// The closed forms, row `i = 1..N`, column `j = 1..i` (lower
    /// triangular):
    ///
    /// ```text
    /// P_ps(i) = [1, iT, i^2 T^2/2]          P_pu(i,j) = (1 + 3(i-j) + 3(i-j)^2) T^3/6
    /// P_vs(i) = [0, 1, iT]                  P_vu(i,j) = (1 + 2(i-j)) T^2/2
    /// P_zs(i) = [1, iT, i^2 T^2/2 - h/g]    P_zu(i,j) = P_pu(i,j) - T h/g
    /// ```
    ///
    /// `P_zu` is invertible (diagonal `T^3/6 - T h/g`), so any ZMP
    /// trajectory has exactly one jerk sequence.
    pub fn new(lipm: &Lipm, n: usize) -> Self {
        let t = lipm.period;
        let hg = lipm.height / lipm.gravity;
        let ps = matrix(n, 3, |r, c| {
            let i = (r + 1) as f64;
            [1.0, i * t, i * i * t * t / 2.0][c]
        });
        let vs = matrix(n, 3, |r, c| {
            let i = (r + 1) as f64;
            [0.0, 1.0, i * t][c]
        });
        let zs = matrix(n, 3, |r, c| {
            let i = (r + 1) as f64;
            [1.0, i * t, i * i * t * t / 2.0 - hg][c]
        });
        let pu = matrix(n, n, |r, c| {
            if c > r {
                return 0.0;
            }
            let d = (r - c) as f64;
            (1.0 + 3.0 * d + 3.0 * d * d) * t * t * t / 6.0
        });
        let vu = matrix(n, n, |r, c| {
            if c > r {
                return 0.0;
            }
            let d = (r - c) as f64;
            (1.0 + 2.0 * d) * t * t / 2.0
        });
        let zu = matrix(n, n, |r, c| {
            if c > r {
                return 0.0;
            }
            pu.row(r)[c] - t * hg
        });
        Prediction {
            n,
            ps,
            pu,
            vs,
            vu,
            zs,
            zu,
        }
    }
}

/// The `rows x cols` matrix with entries `f(i, j)`.
pub(crate) fn matrix(
    rows: usize,
    cols: usize,
    mut f: impl FnMut(usize, usize) -> f64,
) -> RowMatrix {
    let mut data = Vec::with_capacity(rows * cols);
    for i in 0..rows {
        for j in 0..cols {
            data.push(f(i, j));
        }
    }
    RowMatrix::from_row_major(rows, cols, data).expect("rows * cols entries")
}
