//! The data of one tick's QP, in ZMP coordinates, shared by every solver.
//!
//! At tick `k` (time `t_k = k T`, state `x_hat`) the horizon covers samples
//! `k + 1 ..= k + N`. Sample `i` (0-based in the horizon) has the support of
//! time `t_{k+i+1}` and two rows, numbered `2 i` (along the foot) and
//! `2 i + 1` (across it).

use crate::cache::{MpcCache, State};
use crate::plan::{PlanTable, Rows};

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
    /// Inverse of each sample's 2 x 2 row block, `[i00, i01, i10, i11]`.
    pub inv: Vec<[f64; 4]>,
    /// Free response `P_zs x_hat` per axis.
    pub zfree: [Vec<f64>; 2],
    /// Absolute unconstrained ZMP, `P_zs x + P_zu U_unc`, per axis.
    pub zunc: [Vec<f64>; 2],
    /// Scratch: the window's support segments `(end, centre)`, in order; a
    /// segment starts where the previous one ends (the first at 0), the
    /// last ends at `N`.
    segments: Vec<(usize, [f64; 2])>,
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
            inv: vec![[0.0; 4]; n],
            zfree: [vec![0.0; n], vec![0.0; n]],
            zunc: [vec![0.0; n], vec![0.0; n]],
            segments: Vec::with_capacity(n),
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

    /// Fill the rows and references of tick `tick` from the plan: `O(N)`
    /// (a window copy of the sampled plan; samples past its end repeat the
    /// last support).
    pub fn fill_rows(&mut self, table: &PlanTable, tick: usize) {
        self.tick = tick;
        let n = self.n;
        if let Some(w) = table.window(tick + 1, n) {
            self.fill_window(w);
            self.set_segments(table, tick + 1);
            return;
        }
        for k in 0..n {
            let j = tick + k + 1;
            self.support[k] = table.support_index(j);
            let sr = table.rows_at(j);
            self.center[0][k] = sr.center[0];
            self.center[1][k] = sr.center[1];
            for a in 0..2 {
                let r = 2 * k + a;
                self.dx[r] = sr.d[a][0];
                self.dy[r] = sr.d[a][1];
                self.lo[r] = sr.lo[a];
                self.hi[r] = sr.hi[a];
            }
            let det = sr.d[0][0] * sr.d[1][1] - sr.d[0][1] * sr.d[1][0];
            self.inv[k] = [
                sr.d[1][1] / det,
                -sr.d[0][1] / det,
                -sr.d[1][0] / det,
                sr.d[0][0] / det,
            ];
        }
        self.segments.clear();
        let mut a = 0;
        while a < n {
            let mut b = a + 1;
            while b < n && self.support[b] == self.support[a] {
                b += 1;
            }
            self.segments
                .push((b, [self.center[0][a], self.center[1][a]]));
            a = b;
        }
    }

    /// Copy the rows and references of a window of the sampled plan
    /// (everything [`Horizon::fill_rows`] fills but the support segments).
    fn fill_window(&mut self, w: Rows<'_>) {
        self.support.copy_from_slice(w.support);
        self.dx.copy_from_slice(w.dx);
        self.dy.copy_from_slice(w.dy);
        self.lo.copy_from_slice(w.lo);
        self.hi.copy_from_slice(w.hi);
        self.inv.copy_from_slice(w.inv);
        self.center[0].copy_from_slice(w.center[0]);
        self.center[1].copy_from_slice(w.center[1]);
    }

    /// This horizon's own copy of the rows, as the window type every solver reads.
    #[inline]
    pub fn rows(&self) -> Rows<'_> {
        Rows {
            support: &self.support,
            dx: &self.dx,
            dy: &self.dy,
            lo: &self.lo,
            hi: &self.hi,
            inv: &self.inv,
            center: [&self.center[0], &self.center[1]],
        }
    }

    /// Bounds of row `r` relative to this horizon's free response
    /// ([`Rows::bounds_relative_to`]).
    #[inline]
    pub fn relative_bounds(&self, r: usize) -> (f64, f64) {
        self.rows()
            .bounds_relative_to([&self.zfree[0], &self.zfree[1]], r)
    }

    /// The support segments of the window starting at sample `first` (inside
    /// the table), in `O(segments)`, for
    /// [`Horizon::fill_unconstrained_absolute`]: all it needs of the rows.
    pub(crate) fn set_segments(&mut self, table: &PlanTable, first: usize) {
        let n = self.n;
        self.segments.clear();
        let mut a = 0;
        while a < n {
            let j = first + a;
            let b = (table.segment_end(j) - first).min(n);
            let c = table.rows_at(j).center;
            self.segments.push((b, c));
            a = b;
        }
    }

    /// Fill everything of tick `tick` at `state`: the rows and references
    /// ([`Horizon::fill_rows`]) and the free response
    /// ([`Horizon::fill_free`]).
    pub fn fill(&mut self, cache: &MpcCache, table: &PlanTable, tick: usize, state: &State) {
        self.fill_rows(table, tick);
        self.fill_free(cache, state);
    }

    /// Fill the free response `P_zs x_hat` from the state: `3N` flops per axis.
    pub fn fill_free(&mut self, cache: &MpcCache, state: &State) {
        let [c0, c1, c2] = &cache.zs_cols;
        for (x, zf) in state.iter().zip(self.zfree.iter_mut()) {
            for (((z, a), b), c) in zf.iter_mut().zip(c0).zip(c1).zip(c2) {
                *z = a * x[0] + b * x[1] + c * x[2];
            }
        }
    }

    /// Fill the absolute unconstrained ZMP `Z_unc = (P_zs + K_s) x + K_r Z_ref`
    /// (`3N` per axis and `2N` per support in the horizon): all the state
    /// work the structured solver needs, as it runs on absolute row values.
    ///
    /// Uses the support segments [`Horizon::fill_rows`] found: the state
    /// part and one vector pass per segment (`(c_s - c_{s+1}) P[b_s]`, the
    /// telescoped sum of `c_s (P[b_s] - P[a_s])`) add up.
    pub fn fill_unconstrained_absolute(&mut self, cache: &MpcCache, state: &State) {
        let n = self.n;
        let [c0, c1, c2] = &cache.zunc_cols;
        let [ux, uy] = &mut self.zunc;
        unconstrained_kernel(
            n,
            [c0, c1, c2],
            cache.kr_prefix.as_slice(),
            &self.segments,
            state,
            ux,
            uy,
        );
    }

    /// Sample of row `r`.
    #[inline]
    pub fn sample_of(r: usize) -> usize {
        r / 2
    }

    /// Largest violation of the rows by the ZMP trajectory `z` (absolute
    /// coordinates, metres; 0 when inside).
    pub fn violation(&self, z: [&[f64]; 2]) -> f64 {
        self.rows().violation(z)
    }
}

qp_core::avx2_dispatch! {
    /// The passes of [`Horizon::fill_unconstrained_absolute`]: the state
    /// part, then one pass per support segment (compiled for the baseline and
    /// for AVX2, see `qp_core::simd`).
    fn unconstrained_kernel(
        n: usize,
        cols: [&[f64]; 3],
        prefix: &[f64],
        segments: &[(usize, [f64; 2])],
        state: &State,
        ux: &mut [f64],
        uy: &mut [f64],
    ) {
        let [x, y] = state;
        let (c0, c1, c2) = (&cols[0][..n], &cols[1][..n], &cols[2][..n]);
        let (ux, uy) = (&mut ux[..n], &mut uy[..n]);
        // The segments tile 0..N in order (segment s spans b_{s-1}..b_s,
        // b_{-1} = 0), and row 0 of the prefix sums is zero, so sum_s c_s
        // (P[b_s] - P[b_{s-1}]) telescopes into sum_s (c_s - c_{s+1}) P[b_s]
        // (c_S = 0): one row of P per segment instead of two.
        let term = |j: usize| {
            let (b, [cx, cy]) = segments[j];
            let [nx, ny] = segments.get(j + 1).map_or([0.0, 0.0], |s| s.1);
            (&prefix[b * n..(b + 1) * n], cx - nx, cy - ny)
        };
        // The state part, with the first segment's term in the same pass.
        let (p, wx, wy) = if segments.is_empty() {
            (&prefix[..n], 0.0, 0.0)
        } else {
            term(0)
        };
        for i in 0..n {
            ux[i] = (c0[i] * x[0] + c1[i] * x[1] + c2[i] * x[2]) + wx * p[i];
            uy[i] = (c0[i] * y[0] + c1[i] * y[1] + c2[i] * y[2]) + wy * p[i];
        }
        for j in 1..segments.len() {
            let (p, wx, wy) = term(j);
            for i in 0..n {
                ux[i] += wx * p[i];
                uy[i] += wy * p[i];
            }
        }
    }
}
