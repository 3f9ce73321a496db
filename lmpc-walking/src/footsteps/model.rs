//! The QP of one tick with the footstep positions as variables, in the
//! form both the dense reference and the structured solver read.
//!
//! # Variables and the selection of feet
//!
//! At tick `k` (state `x_hat`) the horizon holds samples `k + 1 ..= k + N`
//! (0-based `i = 0..N` in the horizon). The feet that start inside it and
//! have not landed are the variables `F_0 .. F_{K-1}` ([`super::schedule`]);
//! per axis the decision vector is
//!
//! ```text
//! x_ax = [U_ax (N jerks); F_ax (K_max foot coordinates)],   nb = N + K_max
//! ```
//!
//! padded to the largest count `K_max` of the cycle so that every tick has
//! the same size; a padding foot has cost `1/2 F^2`, no linear term and rows
//! without bounds, so it stays 0 and never meets a constraint.
//!
//! Sample `i` stands on foot `j(i)` (a variable) or on a fixed support with
//! centre `C_i`. With the selection matrix `U_f` (`N x K_max`, `U_f[i, j] =
//! 1` when sample `i` stands on variable foot `j`) and `C` (the fixed
//! centres, 0 on variable samples), the ZMP minus the centre of its support
//! is
//!
//! ```text
//! Z - Z_c = P_zs x_hat + P_zu U - C - U_f F = S x + f_S,   S = [P_zu, -U_f],   f_S = P_zs x_hat - C
//! ```
//!
//! # Bases and rows
//!
//! Every constraint reads one of `nb` *bases* per axis, affine in `x`:
//! `q_b = B_b x + f_b`,
//!
//! * `b = i < N`: `q_i = z_i - c_{j(i)}`, the ZMP in its support's frame
//!   origin (`B_i` = row `i` of `S`);
//! * `b = N + j`, `j < K`: `q = F_j - F_{j-1}` (`F_{-1}` the fixed foot
//!   before the first variable one, moved into `f`);
//! * `b = N + j`, `j >= K`: padding, `q = F_j`.
//!
//! and two rows per base, `r = 2 b + a`, coefficients `(dx_r, dy_r)` on
//! `(q_x, q_y)`: the rotation rows of the support's yaw (ZMP: bounds `+-`
//! the half sizes; the rectangle of a variable foot is linear in the jerks
//! and in that foot's position) or of the previous foot's yaw (reachable
//! region: forward and lateral ranges, [`super::schedule::Schedule::reach`]).
//! Both axes read the same `B`, so every Gram entry of the LDP is `(dx_r
//! dx_s + dy_r dy_s) Gamma[b_r, b_s]` with `Gamma = B H'^-1 B'` (see
//! [`super::phase`]).
//!
//! # Cost (Herdt et al. 2010)
//!
//! ```text
//! J = sum_ax alpha/2 |P_vs x_hat + P_vu U - V_ref|^2 + beta/2 |Z - Z_c|^2 + gamma/2 |U|^2
//!   = sum_ax 1/2 x' H' x + g' x + const
//! H' = gamma I_U + alpha [P_vu 0]'[P_vu 0] + beta S'S  (+ I on padding feet)
//! g  = alpha [P_vu' (P_vs x_hat - V_ref); 0] + beta S' f_S
//! ```
//!
//! `H'` is positive definite: `gamma > 0` on the jerks, and every variable
//! foot holds at least one sample.

use crate::cache::State;
use crate::model::Prediction;

use super::schedule::Schedule;
use super::FootstepError;

/// Marks a sample on a fixed support in [`TickLayout::foot_of_sample`].
pub const FIXED: usize = usize::MAX;

/// Weights of the cost of Herdt et al. 2010.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootWeights {
    /// `alpha`: CoM velocity to the reference.
    pub velocity: f64,
    /// `beta`: ZMP to the centre of its support.
    pub zmp: f64,
    /// `gamma`: jerk.
    pub jerk: f64,
}

impl Default for FootWeights {
    /// `alpha = 1`, `beta = 3`, `gamma = 1e-5`. Velocity errors of
    /// centimetres per second, ZMP offsets of centimetres and jerks of a few
    /// m/s^3 then weigh about alike. A ZMP weight well above the velocity
    /// weight (10 and more) keeps the ZMP centred but lets the plan trade
    /// tracking for centring so much that the lateral push of 0.25 m/s at
    /// 3 s is no longer caught; well below (1) the ZMP rides the edges
    /// (some 40 active rows per QP instead of about 5). With these weights
    /// the default walk tracks 0.25 m/s to about 2 % after the first step.
    fn default() -> Self {
        FootWeights {
            velocity: 1.0,
            zmp: 3.0,
            jerk: 1e-5,
        }
    }
}

impl FootWeights {
    /// Check the weights: finite, `alpha, beta >= 0`, `gamma > 0`.
    pub fn check(&self) -> Result<(), FootstepError> {
        for (field, value, min) in [
            ("velocity weight", self.velocity, 0.0),
            ("zmp weight", self.zmp, 0.0),
            ("jerk weight", self.jerk, f64::MIN_POSITIVE),
        ] {
            if !(value >= min && value <= 1e9) {
                return Err(FootstepError::BadParameter { field, value });
            }
        }
        Ok(())
    }
}

/// Which samples stand on which variable foot, for a phase of the cycle:
/// the horizon sample where the first variable foot starts (`key < N`; `N`
/// when no foot starts inside the horizon). Fills `foot_of_sample` (`N`)
/// and `var_start` (`K_max`, unused entries `N`), returns `K`.
pub fn pattern(
    n: usize,
    step: usize,
    key: usize,
    foot_of_sample: &mut [usize],
    var_start: &mut [usize],
) -> usize {
    var_start.iter_mut().for_each(|v| *v = n);
    let mut k_var = 0;
    let mut start = key;
    while start < n && k_var < var_start.len() {
        var_start[k_var] = start;
        k_var += 1;
        start += step;
    }
    for (i, f) in foot_of_sample.iter_mut().enumerate() {
        *f = FIXED;
        for j in 0..k_var {
            if var_start[j] <= i {
                *f = j;
            }
        }
    }
    k_var
}

/// Bases of slack in [`TickRows`]' buffers per base of the window: the
/// window slides this many times its width before it is copied back.
const WINDOW_SLACK: usize = 8;

/// The rows of one tick's QP and the few numbers the solver reads: the
/// phase, the feet, the fixed supports, the reference's heading.
///
/// The rows of a sample depend only on its support (yaw, half sizes), and a
/// sample keeps its support from tick to tick, so the rows of tick `k + 1`
/// are those of tick `k` one sample on: [`TickRows::fill`] slides a window
/// over longer buffers by one base and writes only the new last sample's
/// two rows and the feet's rows (the same values a fill from scratch
/// writes). Every `WINDOW_SLACK` widths the window is copied back to the
/// buffers' start.
#[derive(Debug, Clone)]
pub struct TickRows {
    /// Horizon `N`.
    pub n: usize,
    /// Largest number of variable feet, `K_max`.
    pub kmax: usize,
    /// The tick filled.
    pub tick: usize,
    /// Variable feet at this tick, `K`.
    pub k_var: usize,
    /// Support index of variable foot 0.
    pub first_var: usize,
    /// The phase: horizon sample of variable foot 0's start (`N` if none).
    pub key: usize,
    /// Centre of the fixed foot before variable foot 0.
    pub prev_center: [f64; 2],
    /// Horizon samples before the reference starts turning (the end of the
    /// double support; 0 once it is past, at most `N`).
    pub first_turning: usize,
    /// The heading of the reference at sample 0 when the whole horizon is
    /// past the double support (the reference then turns at a constant
    /// rate from it), else `None`.
    pub turn_heading: Option<f64>,
    /// The runs of samples on fixed supports, `(first, end, support)`.
    pub fixed_segments: Vec<(usize, usize, usize)>,
    /// Whether the window holds the rows of `tick`.
    filled: bool,
    /// First base of the window in the buffers.
    off: usize,
    dx: Vec<f64>,
    dy: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    inv: Vec<[f64; 4]>,
    /// `(support, sin, cos)` of the yaw of the last sample's support.
    last_yaw: (usize, f64, f64),
}

impl TickRows {
    /// Buffers for `schedule`.
    pub fn new(schedule: &Schedule) -> Self {
        let n = schedule.horizon;
        let kmax = schedule.max_variable_feet();
        let cap = WINDOW_SLACK * (n + kmax);
        TickRows {
            n,
            kmax,
            tick: 0,
            k_var: 0,
            first_var: 2,
            key: n,
            prev_center: [0.0; 2],
            first_turning: n,
            turn_heading: None,
            fixed_segments: Vec::with_capacity(n),
            filled: false,
            off: 0,
            dx: vec![0.0; 2 * cap],
            dy: vec![0.0; 2 * cap],
            lo: vec![0.0; 2 * cap],
            hi: vec![0.0; 2 * cap],
            inv: vec![[1.0, 0.0, 0.0, 1.0]; cap],
            last_yaw: (usize::MAX, 0.0, 1.0),
        }
    }

    /// Bases per axis, `nb = N + K_max`.
    #[inline]
    pub fn nb(&self) -> usize {
        self.n + self.kmax
    }

    /// Rows, `m = 2 nb` (padding included).
    #[inline]
    pub fn m(&self) -> usize {
        2 * self.nb()
    }

    /// Row coefficients on `q_x` (`2 nb`).
    #[inline]
    pub fn dx(&self) -> &[f64] {
        self.window(&self.dx)
    }

    /// Row coefficients on `q_y` (`2 nb`).
    #[inline]
    pub fn dy(&self) -> &[f64] {
        self.window(&self.dy)
    }

    /// Lower bounds of the rows (`2 nb`; `-inf` on padding).
    #[inline]
    pub fn lo(&self) -> &[f64] {
        self.window(&self.lo)
    }

    /// Upper bounds of the rows (`2 nb`; `+inf` on padding).
    #[inline]
    pub fn hi(&self) -> &[f64] {
        self.window(&self.hi)
    }

    /// The window's rows of a row buffer.
    #[inline]
    fn window<'a>(&self, v: &'a [f64]) -> &'a [f64] {
        &v[2 * self.off..2 * (self.off + self.nb())]
    }

    /// Per base `[i00, i01, i10, i11]`: `[q_x; q_y] = I [s_2b; s_2b+1]`.
    #[inline]
    pub fn inv(&self) -> &[[f64; 4]] {
        &self.inv[self.off..self.off + self.nb()]
    }

    /// Fill the rows of tick `tick`; `centers[i]` is the centre of every
    /// support `i` that has landed (at least up to the one before the first
    /// variable foot). After tick `tick - 1` the window slides (`O(K_max)`
    /// writes), else every row is written (`O(N)`, one `sin_cos` per
    /// support). No allocation.
    ///
    /// # Errors
    ///
    /// [`FootstepError::MissingFoot`] if `centers` is too short.
    pub fn fill(
        &mut self,
        schedule: &Schedule,
        centers: &[[f64; 2]],
        tick: usize,
    ) -> Result<(), FootstepError> {
        let n = self.n;
        let first_var = schedule.first_variable(tick);
        if centers.len() < first_var {
            return Err(FootstepError::MissingFoot {
                support: centers.len(),
            });
        }
        let next = self.filled && tick == self.tick + 1;
        let (old_first, old_k) = (self.first_var, self.k_var);
        self.tick = tick;
        self.first_var = first_var;
        let start = schedule.start_sample(first_var);
        self.key = (start - (tick + 1)).min(n);
        self.k_var = if self.key < n {
            ((n - 1 - self.key) / schedule.step_samples + 1).min(self.kmax)
        } else {
            0
        };
        let feet_kept = next && first_var == old_first && self.k_var == old_k;
        self.prev_center = centers[first_var - 1];
        self.fixed_segments.clear();
        let mut i = 0;
        let mut sup = schedule.support_of_sample(tick + 1);
        while i < n && sup < first_var {
            let end = (schedule.start_sample(sup + 1) - (tick + 1)).min(n);
            self.fixed_segments.push((i, end, sup));
            i = end;
            sup += 1;
        }
        let ds = schedule.ds_samples;
        self.first_turning = ds.saturating_sub(tick + 1).min(n);
        self.turn_heading = (self.first_turning == 0)
            .then(|| schedule.params.yaw_rate * ((tick + 1 - ds) as f64 * schedule.period));

        let nb = self.nb();
        if next {
            if (self.off + 1 + nb) * 2 > self.dx.len() {
                self.rewind();
            }
            self.off += 1;
            // The feet's rows move one base on with the window when the
            // feet are the same; the new last sample's rows go before them.
            if feet_kept {
                let (from, to) = (2 * (self.off + n - 1), 2 * (self.off + n));
                for v in [&mut self.dx, &mut self.dy, &mut self.lo, &mut self.hi] {
                    v.copy_within(from..from + 2 * self.kmax, to);
                }
                let (from, to) = (self.off + n - 1, self.off + n);
                self.inv.copy_within(from..from + self.kmax, to);
            }
            let sup = schedule.support_of_sample(tick + n);
            self.support_rows(schedule, sup, n - 1..n);
        } else {
            self.off = 0;
            let mut i = 0;
            while i < n {
                let sup = schedule.support_of_sample(tick + 1 + i);
                let end = (schedule.start_sample(sup + 1) - (tick + 1)).min(n);
                self.support_rows(schedule, sup, i..end);
                i = end;
            }
        }
        if !feet_kept {
            for j in 0..self.kmax {
                let b = n + j;
                if j < self.k_var {
                    let foot = first_var + j;
                    let (s, c) = schedule.yaw(foot - 1).sin_cos();
                    let (lo, hi) = schedule.reach(foot);
                    self.set_bases(b..b + 1, s, c, lo, hi);
                } else {
                    self.set_bases(
                        b..b + 1,
                        0.0,
                        1.0,
                        [f64::NEG_INFINITY; 2],
                        [f64::INFINITY; 2],
                    );
                }
            }
        }
        self.filled = true;
        Ok(())
    }

    /// Copy the window back to the start of the buffers.
    fn rewind(&mut self) {
        let (off, nb) = (self.off, self.nb());
        for v in [&mut self.dx, &mut self.dy, &mut self.lo, &mut self.hi] {
            v.copy_within(2 * off..2 * (off + nb), 0);
        }
        self.inv.copy_within(off..off + nb, 0);
        self.off = 0;
    }

    /// The rows of the samples `samples` on support `sup`: its rectangle.
    fn support_rows(&mut self, schedule: &Schedule, sup: usize, samples: std::ops::Range<usize>) {
        if self.last_yaw.0 != sup {
            let (s, c) = schedule.yaw(sup).sin_cos();
            self.last_yaw = (sup, s, c);
        }
        let (_, s, c) = self.last_yaw;
        let h = schedule.half_size(sup);
        self.set_bases(samples, s, c, [-h[0], -h[1]], h);
    }

    /// The window's bases `bases`, all alike: the rotation by `(sin, cos)`,
    /// bounds `lo, hi`.
    fn set_bases(
        &mut self,
        bases: std::ops::Range<usize>,
        s: f64,
        c: f64,
        lo: [f64; 2],
        hi: [f64; 2],
    ) {
        let bases = bases.start + self.off..bases.end + self.off;
        let rows = 2 * bases.start..2 * bases.end;
        let pairs = |v: &mut [f64], p: [f64; 2]| {
            for x in v.chunks_exact_mut(2) {
                x.copy_from_slice(&p);
            }
        };
        pairs(&mut self.dx[rows.clone()], [c, -s]);
        pairs(&mut self.dy[rows.clone()], [s, c]);
        pairs(&mut self.lo[rows.clone()], lo);
        pairs(&mut self.hi[rows], hi);
        // A rotation: its inverse is its transpose.
        self.inv[bases].fill([c, -s, s, c]);
    }

    /// Base `b` from the row values `s` (`2 nb`): `[q_x, q_y]`.
    #[inline]
    pub fn base_from_rows(&self, s: &[f64], b: usize) -> [f64; 2] {
        let i = &self.inv()[b];
        let (s0, s1) = (s[2 * b], s[2 * b + 1]);
        [i[0] * s0 + i[1] * s1, i[2] * s0 + i[3] * s1]
    }

    /// The bases from the row values `s` (`2 nb`): `q[ax][b]`.
    pub fn bases_from_rows(&self, s: &[f64], q: [&mut [f64]; 2]) {
        let [qx, qy] = q;
        for b in 0..self.nb() {
            [qx[b], qy[b]] = self.base_from_rows(s, b);
        }
    }

    /// The variable feet from the bases: `F_j = F_{j-1} + q_{N+j}`, into
    /// `feet` (`K` entries written).
    pub fn feet_from_bases(&self, q: [&[f64]; 2], feet: &mut [[f64; 2]]) {
        let mut prev = self.prev_center;
        for j in 0..self.k_var {
            for ax in 0..2 {
                prev[ax] += q[ax][self.n + j];
            }
            feet[j] = prev;
        }
    }

    /// The variable feet straight from the row values `s` (the reach
    /// bases' rows alone), into `feet` (`K` entries written).
    pub fn feet_from_rows(&self, s: &[f64], feet: &mut [[f64; 2]]) {
        let mut prev = self.prev_center;
        for j in 0..self.k_var {
            let q = self.base_from_rows(s, self.n + j);
            for ax in 0..2 {
                prev[ax] += q[ax];
            }
            feet[j] = prev;
        }
    }

    /// The centre of sample 0's support, given the variable feet and the
    /// centres of the landed supports.
    #[inline]
    pub fn center_of_first(&self, feet: &[[f64; 2]], centers: &[[f64; 2]]) -> [f64; 2] {
        match self.fixed_segments.first() {
            Some(&(0, _, sup)) => centers[sup],
            _ => feet[0],
        }
    }

    /// The start row value of row `r` cold: the midpoint of its bounds, 0
    /// on padding.
    #[inline]
    pub fn cold_row(&self, r: usize) -> f64 {
        let (lo, hi) = (self.lo()[r], self.hi()[r]);
        if lo.is_finite() && hi.is_finite() {
            0.5 * (lo + hi)
        } else {
            0.0
        }
    }

    /// The row values of the cold start: every ZMP at its support's centre
    /// and every new foot at the centre of its reachable region (eq. 15 with
    /// feet): the midpoint of every bounded row, 0 on padding.
    pub fn cold_rows(&self, s0: &mut [f64]) {
        for (r, v) in s0[..self.m()].iter_mut().enumerate() {
            *v = self.cold_row(r);
        }
    }

    /// Largest violation of the rows by the row values `s` (padding skipped).
    pub fn violation(&self, s: &[f64]) -> f64 {
        let (lo, hi) = (self.lo(), self.hi());
        let mut v = 0.0f64;
        for r in 0..self.m() {
            v = v.max(lo[r] - s[r]).max(s[r] - hi[r]);
        }
        v
    }
}

/// The layout of one tick's QP: its rows ([`TickRows`], through `Deref`)
/// and, per sample, the supports, variable feet, fixed centres and
/// reference velocities that the dense reference and the diagnostics read
/// (the structured solver reads the rows alone).
#[derive(Debug, Clone)]
pub struct TickLayout {
    /// The rows and the tick's numbers.
    pub rows: TickRows,
    /// Horizon sample where each variable foot starts (`K_max`; `N` unused).
    pub var_start: Vec<usize>,
    /// Variable foot of each sample, or [`FIXED`] (`N`).
    pub foot_of_sample: Vec<usize>,
    /// Support index of each sample (`N`).
    pub support: Vec<usize>,
    /// Centre of each sample's fixed support, 0 on variable samples, per axis (`N`).
    pub fixed_center: [Vec<f64>; 2],
    /// Reference velocity per sample, per axis (`N`).
    pub vref: [Vec<f64>; 2],
    /// Free offsets `f` of the bases per axis (`nb`), from [`TickLayout::fill_free`].
    pub free: [Vec<f64>; 2],
}

impl std::ops::Deref for TickLayout {
    type Target = TickRows;
    fn deref(&self) -> &TickRows {
        &self.rows
    }
}

impl TickLayout {
    /// Buffers for `schedule`.
    pub fn new(schedule: &Schedule) -> Self {
        let rows = TickRows::new(schedule);
        let (n, kmax) = (rows.n, rows.kmax);
        let nb = n + kmax;
        TickLayout {
            rows,
            var_start: vec![n; kmax],
            foot_of_sample: vec![FIXED; n],
            support: vec![0; n],
            fixed_center: [vec![0.0; n], vec![0.0; n]],
            vref: [vec![0.0; n], vec![0.0; n]],
            free: [vec![0.0; nb], vec![0.0; nb]],
        }
    }

    /// Fill the layout of tick `tick` ([`TickRows::fill`], then the
    /// per-sample data). `O(N)`, no allocation.
    ///
    /// # Errors
    ///
    /// [`FootstepError::MissingFoot`] if `centers` is too short.
    pub fn fill(
        &mut self,
        schedule: &Schedule,
        centers: &[[f64; 2]],
        tick: usize,
    ) -> Result<(), FootstepError> {
        self.rows.fill(schedule, centers, tick)?;
        let n = self.rows.n;
        let k_var = pattern(
            n,
            schedule.step_samples,
            self.rows.key,
            &mut self.foot_of_sample,
            &mut self.var_start,
        );
        debug_assert_eq!(k_var, self.rows.k_var);
        let first_var = self.rows.first_var;
        let mut i = 0;
        while i < n {
            let sup = schedule.support_of_sample(tick + 1 + i);
            let end = (schedule.start_sample(sup + 1) - (tick + 1)).min(n);
            self.support[i..end].fill(sup);
            for ax in 0..2 {
                let v = if sup < first_var {
                    centers[sup][ax]
                } else {
                    0.0
                };
                self.fixed_center[ax][i..end].fill(v);
            }
            i = end;
        }
        // The reference: `speed` along the heading, which turns at
        // `yaw_rate` once the double support is over (a rotation per sample).
        let ds = schedule.ds_samples;
        let speed = schedule.params.speed;
        let (ws, wc) = (schedule.params.yaw_rate * schedule.period).sin_cos();
        let first_turning = self.rows.first_turning;
        for i in 0..first_turning {
            self.vref[0][i] = speed;
            self.vref[1][i] = 0.0;
        }
        if first_turning < n {
            let h0 = schedule.params.yaw_rate
                * ((tick + 1 + first_turning - ds) as f64 * schedule.period);
            let (s, c) = h0.sin_cos();
            let mut v = [speed * c, speed * s];
            for i in first_turning..n {
                self.vref[0][i] = v[0];
                self.vref[1][i] = v[1];
                v = [wc * v[0] - ws * v[1], ws * v[0] + wc * v[1]];
            }
        }
        Ok(())
    }

    /// The free offsets `f` of the bases at `state`: `P_zs x_hat - C` on the
    /// samples, `-F_{-1}` on foot 0's reach base, 0 elsewhere. `O(N)`.
    pub fn fill_free(&mut self, pred: &Prediction, state: &State) {
        let n = self.rows.n;
        for ax in 0..2 {
            let x = &state[ax];
            let f = &mut self.free[ax];
            for i in 0..n {
                let zs = pred.zs.row(i);
                f[i] = zs[0] * x[0] + zs[1] * x[1] + zs[2] * x[2] - self.fixed_center[ax][i];
            }
            f[n..].iter_mut().for_each(|v| *v = 0.0);
            if self.rows.k_var > 0 {
                f[n] = -self.rows.prev_center[ax];
            }
        }
    }

    /// The centre of sample `i`'s support, given the variable feet.
    #[inline]
    pub fn center_of_sample(&self, i: usize, feet: &[[f64; 2]]) -> [f64; 2] {
        match self.foot_of_sample[i] {
            FIXED => [self.fixed_center[0][i], self.fixed_center[1][i]],
            j => feet[j],
        }
    }
}

/// The cost's matrices for one axis and one phase, dense (offline and for
/// the reference solvers).
pub mod dense {
    use super::*;
    use qp_core::RowMatrix;

    /// `H'` of the phase (`nb x nb`), padding feet with unit cost.
    pub fn hessian(
        pred: &Prediction,
        w: &super::FootWeights,
        foot_of_sample: &[usize],
        k_var: usize,
        kmax: usize,
    ) -> RowMatrix {
        let n = pred.n;
        let nb = n + kmax;
        let s = selection_s(pred, foot_of_sample, kmax);
        let mut h = RowMatrix::zeros(nb, nb);
        for a in 0..nb {
            for b in 0..=a {
                let mut v = 0.0;
                for i in 0..n {
                    v += w.zmp * s.row(i)[a] * s.row(i)[b];
                }
                if a < n && b < n {
                    for i in 0..n {
                        v += w.velocity * pred.vu.row(i)[a] * pred.vu.row(i)[b];
                    }
                    if a == b {
                        v += w.jerk;
                    }
                }
                if a == b && a >= n + k_var {
                    v += 1.0;
                }
                h.row_mut(a)[b] = v;
                h.row_mut(b)[a] = v;
            }
        }
        h
    }

    /// `S = [P_zu, -U_f]` (`N x nb`).
    pub fn selection_s(pred: &Prediction, foot_of_sample: &[usize], kmax: usize) -> RowMatrix {
        let n = pred.n;
        let mut s = RowMatrix::zeros(n, n + kmax);
        for i in 0..n {
            s.row_mut(i)[..n].copy_from_slice(pred.zu.row(i));
            if foot_of_sample[i] != FIXED {
                s.row_mut(i)[n + foot_of_sample[i]] = -1.0;
            }
        }
        s
    }

    /// The selection matrix `U_f` (`N x K_max`).
    pub fn selection_feet(foot_of_sample: &[usize], kmax: usize) -> RowMatrix {
        let n = foot_of_sample.len();
        let mut u = RowMatrix::zeros(n, kmax);
        for (i, &j) in foot_of_sample.iter().enumerate() {
            if j != FIXED {
                u.row_mut(i)[j] = 1.0;
            }
        }
        u
    }

    /// `B` (`nb x nb`): the bases' rows (module docs).
    pub fn bases(
        pred: &Prediction,
        foot_of_sample: &[usize],
        k_var: usize,
        kmax: usize,
    ) -> RowMatrix {
        let n = pred.n;
        let nb = n + kmax;
        let s = selection_s(pred, foot_of_sample, kmax);
        let mut b = RowMatrix::zeros(nb, nb);
        for i in 0..n {
            b.row_mut(i).copy_from_slice(s.row(i));
        }
        for j in 0..kmax {
            b.row_mut(n + j)[n + j] = 1.0;
            if j > 0 && j < k_var {
                b.row_mut(n + j)[n + j - 1] = -1.0;
            }
        }
        b
    }

    /// `g` of one axis (`nb`) and the constant of the cost, at the layout's
    /// free offsets and references.
    pub fn linear_term(
        pred: &Prediction,
        w: &super::FootWeights,
        layout: &TickLayout,
        x: &[f64; 3],
        ax: usize,
        g: &mut [f64],
    ) -> f64 {
        let n = pred.n;
        let f = &layout.free[ax];
        g.iter_mut().for_each(|v| *v = 0.0);
        let mut cst = 0.0;
        for i in 0..n {
            let vs = pred.vs.row(i);
            let ev = vs[0] * x[0] + vs[1] * x[1] + vs[2] * x[2] - layout.vref[ax][i];
            cst += 0.5 * (w.velocity * ev * ev + w.zmp * f[i] * f[i]);
            for j in 0..=i {
                g[j] += w.velocity * pred.vu.row(i)[j] * ev + w.zmp * pred.zu.row(i)[j] * f[i];
            }
            if layout.foot_of_sample[i] != FIXED {
                g[n + layout.foot_of_sample[i]] -= w.zmp * f[i];
            }
        }
        cst
    }
}
