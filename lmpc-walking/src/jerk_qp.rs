//! The walking QP in jerk space, as a generic solver sees it (what
//! `simulate --dump-qps` writes and the clarabel variant solves).
//!
//! ```text
//! min 1/2 U' H U + g' U   s.t.  lb <= A U <= ub
//! H = blockdiag(Q', Q'),  A = D blockdiag(P_zu, P_zu),  lb/ub = support bounds - D P_zs x_hat
//! ```

use crate::cache::{MpcCache, State};
use crate::horizon::Horizon;
use qp_core::RowMatrix;

/// One tick's QP in dense jerk-space form (the `qp` problem-file contents).
#[derive(Debug, Clone)]
pub struct DenseQp {
    /// `H = blockdiag(Q', Q')`, n x n.
    pub h: RowMatrix,
    /// Linear term `[g_x; g_y]`.
    pub g: Vec<f64>,
    /// `A = D blockdiag(P_zu, P_zu)`, m x n.
    pub a: RowMatrix,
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
        let mut h = RowMatrix::zeros(nv, nv);
        for i in 0..n {
            for j in 0..n {
                h.row_mut(i)[j] = cache.q.row(i)[j];
                h.row_mut(n + i)[n + j] = cache.q.row(i)[j];
            }
        }
        let mut g = vec![0.0; nv];
        for ax in 0..2 {
            cache.linear_term(&state[ax], &hz.center[ax], &mut g[ax * n..(ax + 1) * n]);
        }
        let mut a = RowMatrix::zeros(m, nv);
        let mut lb = vec![0.0; m];
        let mut ub = vec![0.0; m];
        for r in 0..m {
            let k = r / 2;
            for j in 0..=k {
                let z = cache.pred.zu.row(k)[j];
                a.row_mut(r)[j] = hz.dx[r] * z;
                a.row_mut(r)[n + j] = hz.dy[r] * z;
            }
            (lb[r], ub[r]) = hz.relative_bounds(r);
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
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
        0.5 * dot(x, &hx) + dot(&self.g, x)
    }
}
