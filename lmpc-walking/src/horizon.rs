//! The data of one tick's QP, in ZMP coordinates, shared by every solver.
//!
//! At tick `k` (time `t_k = k T`, state `x_hat`) the horizon covers samples
//! `k + 1 ..= k + N`. Sample `i` (0-based in the horizon) has the support of
//! time `t_{k+i+1}` and two rows, numbered `2 i` (along the foot) and
//! `2 i + 1` (across it).

use crate::cache::{MpcCache, State};
use crate::plan::PlanTable;

/// Rows, bounds, references and free responses of one tick.
#[derive(Debug, Clone)]
pub struct Horizon {
    n: usize,
    /// The tick this horizon was filled for.
    pub tick: usize,
    /// Support index of each sample.
    pub support: Vec<usize>,
    /// ZMP reference (support centres) per axis, length `N`.
    pub center: [Vec<f64>; 2],
    /// Row coefficient on `z_x`, length `m = 2N`.
    pub dx: Vec<f64>,
    /// Row coefficient on `z_y`.
    pub dy: Vec<f64>,
    /// Lower bounds on the absolute ZMP row values `dx z_x + dy z_y`.
    pub lo: Vec<f64>,
    /// Upper bounds on the absolute ZMP row values.
    pub hi: Vec<f64>,
    /// Free response `P_zs x_hat` per axis.
    pub zfree: [Vec<f64>; 2],
    /// Unconstrained ZMP minus free response, `P_zu U_unc`, per axis.
    pub zu: [Vec<f64>; 2],
}

impl Horizon {
    /// Buffers for horizon `n`.
    pub fn new(n: usize) -> Self {
        let m = 2 * n;
        Horizon {
            n,
            tick: 0,
            support: vec![0; n],
            center: [vec![0.0; n], vec![0.0; n]],
            dx: vec![0.0; m],
            dy: vec![0.0; m],
            lo: vec![0.0; m],
            hi: vec![0.0; m],
            zfree: [vec![0.0; n], vec![0.0; n]],
            zu: [vec![0.0; n], vec![0.0; n]],
        }
    }

    /// Horizon length `N`.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the horizon is empty (never, for a valid cache).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Fill the rows and references of tick `tick` from the plan: `O(N)`.
    pub fn fill_rows(&mut self, table: &PlanTable, tick: usize) {
        self.tick = tick;
        for k in 0..self.n {
            let j = tick + k + 1;
            self.support[k] = table.support_index(j);
            let rows = table.rows_at(j);
            self.center[0][k] = rows.center[0];
            self.center[1][k] = rows.center[1];
            for a in 0..2 {
                let r = 2 * k + a;
                self.dx[r] = rows.d[a][0];
                self.dy[r] = rows.d[a][1];
                self.lo[r] = rows.lo[a];
                self.hi[r] = rows.hi[a];
            }
        }
    }

    /// Fill the free response `P_zs x_hat` from the state: `3N` flops per axis.
    pub fn fill_free(&mut self, cache: &MpcCache, state: &State) {
        for (ax, x) in state.iter().enumerate() {
            for k in 0..self.n {
                let zs = cache.pred.zs.row(k);
                self.zfree[ax][k] = zs[0] * x[0] + zs[1] * x[1] + zs[2] * x[2];
            }
        }
    }

    /// Fill the unconstrained ZMP minus free response, `K_s x + K_r Z_ref`:
    /// `3N` flops per axis for `K_s x` and `2N` per constant segment of the
    /// reference for `K_r Z_ref` (prefix sums of the columns of `K_r`), so
    /// about `12 N` flops for the 2-3 supports of a 1.5 s horizon instead of
    /// the `2 N^2` of a dense product. Call after [`Horizon::fill_rows`].
    pub fn fill_unconstrained(&mut self, cache: &MpcCache, state: &State) {
        let n = self.n;
        for (ax, x) in state.iter().enumerate() {
            for k in 0..n {
                let ks = cache.ks.row(k);
                self.zu[ax][k] = ks[0] * x[0] + ks[1] * x[1] + ks[2] * x[2];
            }
        }
        let mut a = 0;
        while a < n {
            let mut b = a + 1;
            while b < n && self.support[b] == self.support[a] {
                b += 1;
            }
            let (cx, cy) = (self.center[0][a], self.center[1][a]);
            let hi = cache.kr_prefix.row(b);
            let lo = cache.kr_prefix.row(a);
            let [zx, zy] = &mut self.zu;
            for i in 0..n {
                let w = hi[i] - lo[i];
                zx[i] += cx * w;
                zy[i] += cy * w;
            }
            a = b;
        }
    }

    /// Sample of row `r`.
    #[inline]
    pub fn sample_of(r: usize) -> usize {
        r / 2
    }

    /// Largest violation of the rows by the ZMP trajectory `z` (absolute
    /// coordinates, metres; 0 when inside).
    pub fn violation(&self, z: [&[f64]; 2]) -> f64 {
        let mut v = 0.0f64;
        for r in 0..2 * self.n {
            let k = r / 2;
            let val = self.dx[r] * z[0][k] + self.dy[r] * z[1][k];
            v = v.max(self.lo[r] - val).max(val - self.hi[r]);
        }
        v
    }
}
