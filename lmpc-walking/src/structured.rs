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
//! | `G[:, W] lam` ([`WalkingGram::gram_times`]): row `k_r` of `Gamma` per working row, both axes, rows 4 at a time in registers (`a_x, a_y` stored once per 4 rows), vectorised along the samples | `2 N m_a` |
//! | per row `dx a_x[k] + dy a_y[k]`, fused with the loop's `M d = c + G[:,W] lam - s`, its noise scale and, when a full step is likely, the full-step check and `s + M d` ([`GramSource::direction`]) | `~4 m` (`~8 m` with the check) |
//! | after a blocked step or a check that fired: ratio test (step lengths, a scan of the rows within `1e-12` of the smallest), step `s += alpha M d` (the loop) | `~4 m` |
//! | append the blocking row (eq. 22): `m_a` O(1) Gram entries, forward substitution | `~3 m_a + m_a^2 / 2` |
//!
//! In total about `2 N m_a + 1.5 m_a^2 + 8 m`: for the default `N = 75`,
//! `m_a = 6`, some 2.1 kflop, against `n m = 22.5` kflop for the ratio test
//! alone of the dense backends. Nothing of size `n x n` or `n x m` is
//! touched. The passes over the rows and the product run as AVX2 copies
//! where the CPU has AVX2 (`qp_core::simd`: same bits as the baseline). A
//! warm start uses the loop's bulk join ([`WARM_BULK_JOIN`]):
//! after a push the rows the ZMP must now hold join in one step instead of
//! one blocked step each.
//!
//! ## Per tick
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
//! trajectory is recovered only when asked ([`StructuredMpc::zmp_trajectory`]).
//! No allocation after construction.

use std::sync::Arc;

use qp_core::active_set::{ActiveRow, Ldp, Mode, Settings, Side, StartError, Status, Workspace};
use qp_core::backend::{FullStep, GramCholesky, GramSource, RangeSpace};

use crate::cache::{check_state, MpcCache, State, StateError};
use crate::horizon::Horizon;
use crate::linalg::Mat;
use crate::plan::{FlatRows, PlanTable};

/// Gram entries and products of the walking constraints, in O(1) and
/// `O(N m_a + m)` from `Gamma` and the per-row `(sample, dx, dy)`.
#[derive(Debug, Clone)]
pub struct WalkingGram {
    n: usize,
    /// `Gamma`, `N x N` row-major (symmetric: row `k` is column `k`),
    /// shared: clones of a solver (and solvers from one cache) read the same
    /// copy.
    gamma: Arc<[f64]>,
    sample: Vec<usize>,
    dx: Vec<f64>,
    dy: Vec<f64>,
    /// Whether row `r` is on sample `r / 2` for every row (the walking
    /// layout; [`WalkingGram::set_row`] may break it).
    paired: bool,
    /// Scratch `a_x = Gamma D_x' lam`, `N`.
    ax: Vec<f64>,
    /// Scratch `a_y = Gamma D_y' lam`, `N`.
    ay: Vec<f64>,
}

impl WalkingGram {
    /// A source over the `N x N` matrix `gamma` with the walking layout:
    /// `2N` rows, rows `2k` and `2k + 1` on sample `k`, coefficients zero
    /// until set ([`WalkingGram::set_coefficients`] or [`WalkingGram::set_row`]).
    pub fn new(gamma: &Mat) -> Self {
        let n = gamma.rows();
        assert_eq!(n, gamma.cols(), "Gamma must be square");
        Self::shared(n, gamma.as_slice().into())
    }

    /// A source over `gamma` (`N x N` row-major) without copying it.
    ///
    /// # Panics
    ///
    /// If `gamma` does not have `n * n` entries.
    pub fn shared(n: usize, gamma: Arc<[f64]>) -> Self {
        assert_eq!(gamma.len(), n * n, "Gamma must be N x N");
        WalkingGram {
            n,
            gamma,
            sample: (0..2 * n).map(|r| r / 2).collect(),
            dx: vec![0.0; 2 * n],
            dy: vec![0.0; 2 * n],
            paired: true,
            ax: vec![0.0; n],
            ay: vec![0.0; n],
        }
    }

    /// Set every row's coefficients at once (`2N` each), keeping the samples.
    #[inline]
    pub fn set_coefficients(&mut self, dx: &[f64], dy: &[f64]) {
        self.dx.copy_from_slice(dx);
        self.dy.copy_from_slice(dy);
    }

    /// Exchange the coefficient buffers with `dx`, `dy` (`2N` each): the
    /// rows just written there become the source's, in O(1).
    #[inline]
    pub fn swap_coefficients(&mut self, dx: &mut Vec<f64>, dy: &mut Vec<f64>) {
        assert!(dx.len() == self.dx.len() && dy.len() == self.dy.len());
        std::mem::swap(&mut self.dx, dx);
        std::mem::swap(&mut self.dy, dy);
    }

    /// Row coefficients `(dx, dy)`, `2N` each.
    #[inline]
    pub fn coefficients(&self) -> (&[f64], &[f64]) {
        (&self.dx, &self.dy)
    }

    /// Row `r` acts on the ZMP of sample `k` with coefficients `(dx, dy)`.
    #[inline]
    pub fn set_row(&mut self, r: usize, k: usize, dx: f64, dy: f64) {
        debug_assert!(k < self.n);
        self.sample[r] = k;
        self.paired = self.paired && k == r / 2;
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
        // Row j's data once; per working row three loads and one gather.
        let (kj, xj, yj) = (self.sample[j], self.dx[j], self.dy[j]);
        let n = self.n;
        for (o, &r) in out.iter_mut().zip(rows) {
            *o = (self.dx[r] * xj + self.dy[r] * yj) * self.gamma[self.sample[r] * n + kj];
        }
    }

    fn gram_times(&mut self, rows: &[usize], lam: &[f64], out: &mut [f64]) {
        self.product(rows, lam, None, out);
    }

    fn direction(
        &mut self,
        rows: &[usize],
        lam: &[f64],
        c: &[f64],
        s: &[f64],
        check: Option<FullStep<'_>>,
        out: &mut [f64],
    ) -> (f64, bool) {
        // The product's output pass, the loop's combine pass and its
        // full-step check in one.
        self.product(rows, lam, Some((c, s, check)), out)
    }
}

/// What [`gram_times_kernel`] does with `G[:, W] lam` besides returning it:
/// nothing (`None`: [`GramSource::gram_times`]), or the direction from `c`
/// and `s` with an optional full-step check ([`GramSource::direction`]).
type Combine<'a> = Option<(&'a [f64], &'a [f64], Option<FullStep<'a>>)>;

impl WalkingGram {
    /// [`gram_times_kernel`] on this source's fields.
    #[inline]
    fn product(
        &mut self,
        rows: &[usize],
        lam: &[f64],
        combine: Combine<'_>,
        out: &mut [f64],
    ) -> (f64, bool) {
        gram_times_kernel(
            self.n,
            &self.gamma,
            &self.sample,
            &self.dx,
            &self.dy,
            self.paired,
            rows,
            lam,
            &mut self.ax,
            &mut self.ay,
            combine,
            out,
        )
    }
}

qp_core::avx2_dispatch! {
    /// [`WalkingGram::gram_times`] on the source's fields; with `combine =
    /// Some((c, s, check))` it is [`GramSource::direction`] instead: `out = c
    /// + G[:, W] lam - s`, returning the largest of `|G[:, W] lam|, |c|, |s|`
    /// and the full-step check's answer (the values of
    /// `qp_core::backend::finish_direction`), else `(0, true)`. Compiled for
    /// the baseline and for AVX2 (see `qp_core::simd`).
    #[allow(clippy::too_many_arguments)]
    fn gram_times_kernel(
        n: usize,
        gamma: &[f64],
        sample: &[usize],
        dx: &[f64],
        dy: &[f64],
        paired: bool,
        rows: &[usize],
        lam: &[f64],
        ax: &mut [f64],
        ay: &mut [f64],
        combine: Combine<'_>,
        out: &mut [f64],
    ) -> (f64, bool) {
        // a_x = Gamma (D_x' lam), a_y = Gamma (D_y' lam): 2N flops per working
        // row, both axes in one pass. The rows are taken `GT_BLOCK` at a time
        // with the partial sums held in registers, so `a_x, a_y` are loaded
        // and stored once per block instead of once per row. Each entry still
        // adds the rows' terms in working-set order (starting from 0.0), so
        // the result is bit-identical to the row-by-row accumulation.
        let (ax, ay) = (&mut ax[..n], &mut ay[..n]);
        let k = rows.len().min(lam.len());
        let (rows, lam) = (&rows[..k], &lam[..k]);
        let mut first = true;
        let mut b = 0;
        while b < k {
            let len = (k - b).min(GT_BLOCK);
            let mut g: [&[f64]; GT_BLOCK] = [&[]; GT_BLOCK];
            let (mut wx, mut wy) = ([0.0; GT_BLOCK], [0.0; GT_BLOCK]);
            for j in 0..len {
                let (r, l) = (rows[b + j], lam[b + j]);
                let s = sample[r];
                g[j] = &gamma[s * n..(s + 1) * n];
                wx[j] = l * dx[r];
                wy[j] = l * dy[r];
            }
            match len {
                1 => accumulate::<1>(ax, ay, &g, &wx, &wy, first),
                2 => accumulate::<2>(ax, ay, &g, &wx, &wy, first),
                3 => accumulate::<3>(ax, ay, &g, &wx, &wy, first),
                _ => accumulate::<GT_BLOCK>(ax, ay, &g, &wx, &wy, first),
            }
            first = false;
            b += len;
        }
        if first {
            ax.fill(0.0);
            ay.fill(0.0);
        }
        // out_r = dx_r a_x[k_r] + dy_r a_y[k_r]: 2m flops.
        let m = sample.len();
        let out = &mut out[..m];
        let combine = match combine {
            #[cfg(target_arch = "x86_64")]
            Some((c, s, check)) if paired && qp_core::simd::avx2_enabled() => {
                // SAFETY: the CPU supports AVX2 (checked at run time).
                return unsafe { fused_direction_avx2(dx, dy, ax, ay, c, s, check, out) };
            }
            other => other,
        };
        // Separate passes: the product's output, then qp-core's combine and
        // full-step check.
        gram_out(sample, dx, dy, paired, ax, ay, out);
        match combine {
            None => (0.0, true),
            Some((c, s, check)) => qp_core::backend::finish_direction(out, c, s, check),
        }
    }
}

/// The output pass of [`WalkingGram::gram_times`]: `out_r = dx_r a_x[k_r] +
/// dy_r a_y[k_r]`, `2m` flops.
#[inline(always)]
fn gram_out(
    sample: &[usize],
    dx: &[f64],
    dy: &[f64],
    paired: bool,
    ax: &[f64],
    ay: &[f64],
    out: &mut [f64],
) {
    let m = sample.len();
    let out = &mut out[..m];
    if paired {
        // Rows 2k, 2k + 1 on sample k: a contiguous pass, no gather.
        let (dx, dy) = (&dx[..m], &dy[..m]);
        for ((((o, dx), dy), &x), &y) in out
            .chunks_exact_mut(2)
            .zip(dx.chunks_exact(2))
            .zip(dy.chunks_exact(2))
            .zip(ax.iter())
            .zip(ay.iter())
        {
            o[0] = dx[0] * x + dy[0] * y;
            o[1] = dx[1] * x + dy[1] * y;
        }
    } else {
        for (((o, &k), &dx), &dy) in out.iter_mut().zip(sample).zip(dx).zip(dy) {
            *o = dx * ax[k] + dy * ay[k];
        }
    }
}

/// [`WalkingGram`]'s fused direction pass for the paired layout (rows `2k`,
/// `2k + 1` on sample `k`), two samples (four rows) per step with AVX2: the
/// same operations as [`gram_out`] then `qp_core::backend::combine_direction`
/// (`t = dx x + dy y`, `out = t + (c - s)`, maximum of `|t|, |c|, |s|`), so
/// the same bits; with `check = Some(..)` also those of
/// `qp_core::backend::full_step` (`full = s + out`, and whether a row free
/// to block could stop a full step), else `true` for the latter.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
fn fused_direction_avx2(
    dx: &[f64],
    dy: &[f64],
    ax: &[f64],
    ay: &[f64],
    c: &[f64],
    s: &[f64],
    check: Option<FullStep<'_>>,
    out: &mut [f64],
) -> (f64, bool) {
    use qp_core::backend::{fmax, full_step_row, lanes_max_avx2};
    use std::arch::x86_64::*;
    let n = ax.len().min(ay.len());
    let m = 2 * n;
    let (dx, dy, c, s, out) = (&dx[..m], &dy[..m], &c[..m], &s[..m], &mut out[..m]);
    let mut acc = _mm256_setzero_pd();
    let two = n - n % 2;
    let Some(FullStep {
        lb,
        ub,
        blocked,
        full,
    }) = check
    else {
        let mut k = 0;
        while k < two {
            // SAFETY: k + 2 <= n and 2k + 4 <= m for every slice (cut above).
            let (o, a) = unsafe { fused4(dx, dy, ax, ay, c, s, k) };
            acc = _mm256_max_pd(a, acc);
            // SAFETY: as above.
            unsafe { _mm256_storeu_pd(out.as_mut_ptr().add(2 * k), o) };
            k += 2;
        }
        let mut big = lanes_max_avx2(acc);
        for k in two..n {
            for r in [2 * k, 2 * k + 1] {
                let t = dx[r] * ax[k] + dy[r] * ay[k];
                big = fmax(fmax(fmax(big, t.abs()), c[r].abs()), s[r].abs());
                out[r] = t + (c[r] - s[r]);
            }
        }
        return (big, true);
    };
    let (lb, ub, blocked, full) = (&lb[..m], &ub[..m], &blocked[..m], &mut full[..m]);
    let zero = _mm256_setzero_pd();
    let mut any = _mm256_setzero_pd();
    let mut k = 0;
    while k < two {
        let r = 2 * k;
        // SAFETY: k + 2 <= n and r + 4 <= m for every slice (cut above).
        unsafe {
            let (o, a) = fused4(dx, dy, ax, ay, c, s, k);
            acc = _mm256_max_pd(a, acc);
            _mm256_storeu_pd(out.as_mut_ptr().add(r), o);
            // full_step_row, four rows at a time (same compares).
            let sv = _mm256_loadu_pd(s.as_ptr().add(r));
            let lbv = _mm256_loadu_pd(lb.as_ptr().add(r));
            let ubv = _mm256_loadu_pd(ub.as_ptr().add(r));
            let bl = _mm256_loadu_pd(blocked.as_ptr().add(r));
            let up = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GT_OQ>(o, zero),
                _mm256_cmp_pd::<_CMP_LE_OQ>(_mm256_sub_pd(ubv, sv), o),
            );
            let down = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_LT_OQ>(o, zero),
                _mm256_cmp_pd::<_CMP_GE_OQ>(_mm256_sub_pd(lbv, sv), o),
            );
            let free = _mm256_cmp_pd::<_CMP_EQ_OQ>(bl, zero);
            any = _mm256_or_pd(any, _mm256_and_pd(_mm256_or_pd(up, down), free));
            _mm256_storeu_pd(full.as_mut_ptr().add(r), _mm256_add_pd(sv, o));
        }
        k += 2;
    }
    let mut big = lanes_max_avx2(acc);
    let mut may_block = _mm256_movemask_pd(any) != 0;
    for k in two..n {
        for r in [2 * k, 2 * k + 1] {
            let t = dx[r] * ax[k] + dy[r] * ay[k];
            big = fmax(fmax(fmax(big, t.abs()), c[r].abs()), s[r].abs());
            let o = t + (c[r] - s[r]);
            out[r] = o;
            may_block |= full_step_row(o, s[r], lb[r], ub[r], blocked[r]);
            full[r] = s[r] + o;
        }
    }
    (big, may_block)
}

/// Rows `2k .. 2k + 4` of [`fused_direction_avx2`]: `(t + (c - s), max(|t|,
/// |c|, |s|))` with `t = dx a_x + dy a_y`.
///
/// # Safety
///
/// AVX2, and `k + 2 <= ax.len(), ay.len()`, `2k + 4 <=` the other lengths.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn fused4(
    dx: &[f64],
    dy: &[f64],
    ax: &[f64],
    ay: &[f64],
    c: &[f64],
    s: &[f64],
    k: usize,
) -> (std::arch::x86_64::__m256d, std::arch::x86_64::__m256d) {
    use std::arch::x86_64::*;
    let r = 2 * k;
    // SAFETY: the caller's bounds.
    unsafe {
        let t = d_rows4(dx, dy, ax, ay, k);
        let cv = _mm256_loadu_pd(c.as_ptr().add(r));
        let sv = _mm256_loadu_pd(s.as_ptr().add(r));
        qp_core::backend::combine4_avx2(t, cv, sv)
    }
}

/// Working rows per register block of [`WalkingGram::gram_times`].
const GT_BLOCK: usize = 4;

/// `a_x += sum_j wx[j] g[j]`, `a_y += sum_j wy[j] g[j]` over the first `B`
/// rows of a block (from zero if `first`), terms added in order `j = 0..B`.
#[inline(always)]
fn accumulate<const B: usize>(
    ax: &mut [f64],
    ay: &mut [f64],
    g: &[&[f64]; GT_BLOCK],
    wx: &[f64; GT_BLOCK],
    wy: &[f64; GT_BLOCK],
    first: bool,
) {
    let n = ax.len().min(ay.len());
    let (ax, ay) = (&mut ax[..n], &mut ay[..n]);
    let g: [&[f64]; B] = std::array::from_fn(|j| &g[j][..n]);
    // Samples `LANES` at a time, so that the compiler vectorises along the
    // samples (one vector multiply-add per row and axis) rather than across
    // the two axes.
    const LANES: usize = 4;
    let full = n - n % LANES;
    for i0 in (0..full).step_by(LANES) {
        let (mut x, mut y) = if first {
            ([0.0; LANES], [0.0; LANES])
        } else {
            let (x, y): (&[f64; LANES], &[f64; LANES]) = (
                ax[i0..i0 + LANES].try_into().expect("lanes"),
                ay[i0..i0 + LANES].try_into().expect("lanes"),
            );
            (*x, *y)
        };
        for j in 0..B {
            let gj: &[f64; LANES] = g[j][i0..i0 + LANES].try_into().expect("lanes");
            for l in 0..LANES {
                x[l] += wx[j] * gj[l];
                y[l] += wy[j] * gj[l];
            }
        }
        ax[i0..i0 + LANES].copy_from_slice(&x);
        ay[i0..i0 + LANES].copy_from_slice(&y);
    }
    for i in full..n {
        let (mut x, mut y) = if first { (0.0, 0.0) } else { (ax[i], ay[i]) };
        for j in 0..B {
            x += wx[j] * g[j][i];
            y += wy[j] * g[j][i];
        }
        ax[i] = x;
        ay[i] = y;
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

/// [`Settings::bulk_join`] of warm starts: after a push the shifted
/// working set misses the rows of the samples the ZMP must now hold at an
/// edge, which a plain primal loop adds one blocked step at a time (the
/// default scenario's push tick: 8 rows, 9 iterations); with the bulk join
/// it takes 2. Chosen by `lmpc-walking simulate --variants
/// structured-warm-exact` over pushes `(0.1, 0.1)` (the default), `(0.2,
/// 0)`, `(0, 0.2)`, `(-0.15, 0.1)`, `(0.1, -0.2)` m/s: 8 was as good as or
/// better than 16 and `m` everywhere (16 raised the mean 30 % on the `(0.2,
/// 0)` push), and better than 0, 2 and 4 on the maximum. Cold starts do
/// not use it: from the support centres the full step passes dozens of
/// rows, and the guess costs more than it saves (cold exact mean 2.6 us ->
/// 3.4 us at 2, 7.2 us at 16).
pub const WARM_BULK_JOIN: usize = 8;

impl SolveOptions {
    /// The loop settings these options mean: a warm start uses the bulk
    /// join ([`WARM_BULK_JOIN`] rows; exact mode only).
    pub fn settings(&self) -> Settings {
        Settings {
            mode: self.mode,
            max_iter: self.max_iter,
            bulk_join: if self.start == Start::Warm {
                WARM_BULK_JOIN
            } else {
                0
            },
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

/// Why a per-tick solve (structured or dense) gave no answer.
#[derive(Debug, Clone, PartialEq)]
pub enum SolveError {
    /// A state component is not finite or beyond its physical bound
    /// ([`crate::cache::MAX_STATE_POSITION`] and siblings, 1e6 m, m/s, m/s^2).
    BadState {
        /// Axis: 0 for `x`, 1 for `y`.
        axis: usize,
        /// Component: 0 position, 1 velocity, 2 acceleration.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The qp-core loop refused its start.
    Start(StartError),
    /// The loop ended on a non-finite first jerk (numerical breakdown).
    NonFinite {
        /// The jerk `[x, y]`.
        jerk: [f64; 2],
    },
}

impl std::fmt::Display for SolveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SolveError::BadState { axis, index, value } => StateError {
                axis: *axis,
                index: *index,
                value: *value,
            }
            .fmt(f),
            SolveError::Start(e) => write!(f, "{e}"),
            SolveError::NonFinite { jerk } => {
                write!(f, "the solve ended on a non-finite jerk {jerk:?}")
            }
        }
    }
}

impl std::error::Error for SolveError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SolveError::Start(e) => Some(e),
            _ => None,
        }
    }
}

impl From<StartError> for SolveError {
    fn from(e: StartError) -> Self {
        SolveError::Start(e)
    }
}

impl From<StateError> for SolveError {
    fn from(e: StateError) -> Self {
        SolveError::BadState {
            axis: e.axis,
            index: e.index,
            value: e.value,
        }
    }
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
        if a.row < 2 {
            continue;
        }
        // An equality (`lb == ub` at this tick) need not be one at the
        // next: pass it on as the side its multiplier's sign supports, which
        // qp-core turns back into an equality if the bounds still coincide.
        let side = match a.side {
            Side::Equal if a.multiplier >= 0.0 => Side::Lower,
            Side::Equal if a.multiplier < 0.0 => Side::Upper,
            Side::Equal => continue, // NaN multiplier
            s => s,
        };
        if side.sign_ok(a.multiplier, WARM_SIGN_TOL * scale) {
            out.push((a.row - 2, side));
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
    s0: Vec<f64>,
    /// State of the last solve (the free response is filled lazily from it).
    state: State,
    free_valid: bool,
    /// The sampled plan of the last solve (shared, not copied) and the first
    /// sample of its window, when the window lies inside the table; the
    /// rows are then read there in place and `hz`'s rows are filled only on
    /// demand ([`StructuredMpc::horizon`]). `None`: `hz` holds them.
    plan: Option<(Arc<FlatRows>, usize)>,
    /// Whether `hz`'s rows are those of the last solve.
    hz_rows: bool,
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
            state: [[0.0; 3]; 2],
            free_valid: false,
            plan: None,
            hz_rows: false,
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

    /// The horizon data of the last solve, free response included (filled
    /// here on demand: the solve itself does not need it).
    pub fn horizon(&mut self) -> &Horizon {
        self.ensure_free();
        &self.hz
    }

    fn ensure_free(&mut self) {
        if !self.hz_rows {
            if let Some((flat, first)) = &self.plan {
                if let Some(w) = flat.window(*first, self.cache.n) {
                    self.hz.fill_window(w);
                }
            }
            self.hz_rows = true;
        }
        if !self.free_valid {
            self.hz.fill_free(&self.cache, &self.state);
            self.free_valid = true;
        }
    }

    /// LDP data of the last solve, `(c, lb, ub, s0)`, in absolute row values
    /// `D Z`. The loop only ever uses differences of row values and bounds,
    /// so it is invariant to a per-row offset; the LDP of the paper (row
    /// values `M v = D (Z - Z_free)`) is this minus `D Z_free`.
    pub fn ldp(&self) -> (&[f64], &[f64], &[f64], &[f64]) {
        let r = rows_view(&self.plan, &self.hz, self.cache.n);
        (&self.c, r.lo, r.hi, &self.s0)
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
    ///
    /// # Errors
    ///
    /// [`SolveError::BadState`] for a state that is not finite or beyond
    /// 1e6 (m, m/s, m/s^2) (checked first; the warm start is then
    /// forgotten), [`SolveError::Start`] when the loop refuses its start,
    /// [`SolveError::NonFinite`] if the answer is not finite.
    pub fn solve(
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
        // sampled plan when the window lies inside it (the usual case: no
        // per-tick copy but the Gram source's coefficients), else copied
        // into `hz` with the last support repeated.
        let first = tick + 1;
        if table.window(first, n).is_some() {
            match &mut self.plan {
                Some((flat, f)) if Arc::ptr_eq(flat, table.flat()) => *f = first,
                slot => *slot = Some((table.flat().clone(), first)),
            }
            self.hz.set_segments(table.flat(), first);
            self.hz_rows = false;
        } else {
            self.plan = None;
            self.hz.fill_rows(table, tick);
            self.hz_rows = true;
        }
        self.hz.fill_unconstrained_absolute(&self.cache, state);
        self.state = *state;
        self.free_valid = false;

        let warm =
            self.options.start == Start::Warm && tick > 0 && self.prev_tick == Some(tick - 1);
        if !warm {
            self.warm.clear();
        }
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
        let rows = rows_view(&self.plan, &self.hz, n);
        let hz = &self.hz;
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
                [rows.cx, rows.cy],
                !warm,
                &mut self.c,
                &mut self.s0,
            );
            if warm {
                let (cx, cy) = (rows.cx[n - 1], rows.cy[n - 1]);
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
        let outcome = match self.ws.solve(
            &mut self.backend,
            &ldp,
            &self.s0,
            &self.warm,
            &self.settings,
        ) {
            Ok(o) => o,
            Err(e) => {
                self.reset();
                return Err(e.into());
            }
        };

        // The loop returns the row values s = D Z of its point, and each
        // sample's 2 x 2 block of D is invertible: Z comes back in O(1) per
        // sample, without touching Gamma. First jerk: P_zu(1,1) u_0 =
        // Z_0 - P_zs(1) x (one division).
        self.z_full = false;
        let z0 = self.row_values_to_zmp(0);
        let zs = self.cache.pred.zs.row(0);
        let zu00 = self.cache.pred.zu.get(0, 0);
        let mut jerk = [0.0; 2];
        for ax in 0..2 {
            let x = &state[ax];
            let free = zs[0] * x[0] + zs[1] * x[1] + zs[2] * x[2];
            jerk[ax] = (z0[ax] - free) / zu00;
        }
        if !(jerk[0].is_finite() && jerk[1].is_finite()) {
            self.reset();
            return Err(SolveError::NonFinite { jerk });
        }
        if self.options.start == Start::Warm {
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

    /// `Z_k` from the row values of sample `k`: solve the 2 x 2 block
    /// `[dx dy]` of rows `2k, 2k + 1`.
    #[inline]
    fn row_values_to_zmp(&self, k: usize) -> [f64; 2] {
        let s = self.ws.row_values();
        let i = &rows_view(&self.plan, &self.hz, self.cache.n).inv[k];
        let (s0, s1) = (s[2 * k], s[2 * k + 1]);
        [i[0] * s0 + i[1] * s1, i[2] * s0 + i[3] * s1]
    }

    /// Full ZMP trajectory of the last solution from the row values, `O(N)`.
    fn recover_trajectory(&mut self) {
        if self.z_full {
            return;
        }
        let [zx, zy] = &mut self.z;
        let inv = rows_view(&self.plan, &self.hz, self.cache.n).inv;
        zmp_from_rows_kernel(self.ws.row_values(), inv, zx, zy);
        self.z_full = true;
    }

    /// The ZMP trajectory of the last solution rebuilt from the point
    /// combination instead of the row values, `Z = theta0 Z0 + (1 - theta0)
    /// Z_unc + Gamma D' mu` (from `v = theta0 v0 - (1 - theta0) p + M' mu`,
    /// `Z = Z_free + R v`; `2 N` flops per touched row). The two must agree;
    /// tests check it.
    pub fn zmp_from_combination(&self) -> [Vec<f64>; 2] {
        let n = self.cache.n;
        let pt = self.ws.point();
        let src = self.backend.source();
        let mut z = [vec![0.0; n], vec![0.0; n]];
        let [zx, zy] = &mut z;
        let inv = rows_view(&self.plan, &self.hz, self.cache.n).inv;
        zmp_from_rows_kernel(&self.s0, inv, zx, zy);
        for (ax, zax) in z.iter_mut().enumerate() {
            for k in 0..n {
                zax[k] = pt.theta0 * zax[k] + (1.0 - pt.theta0) * self.hz.zunc[ax][k];
            }
        }
        for (r, &mu) in pt.mu.iter().enumerate() {
            if mu != 0.0 {
                let (k, dx, dy) = src.row(r);
                for (i, &g) in src.gamma_row(k).iter().enumerate() {
                    z[0][i] += mu * dx * g;
                    z[1][i] += mu * dy * g;
                }
            }
        }
        z
    }

    /// The predicted ZMP trajectory of the last solution (absolute).
    pub fn zmp_trajectory(&mut self) -> [&[f64]; 2] {
        self.recover_trajectory();
        [&self.z[0], &self.z[1]]
    }

    /// The jerks of the last solution (untimed diagnostics, `O(N^2)`).
    pub fn jerk_trajectory(&mut self, u: [&mut [f64]; 2]) {
        self.recover_trajectory();
        self.ensure_free();
        let [ux, uy] = u;
        self.cache.jerk_from_zmp(&self.z[0], &self.hz.zfree[0], ux);
        self.cache.jerk_from_zmp(&self.z[1], &self.hz.zfree[1], uy);
    }
}

/// The rows of the last solve's window: in the shared plan or in `hz`.
struct RowsView<'a> {
    dx: &'a [f64],
    dy: &'a [f64],
    lo: &'a [f64],
    hi: &'a [f64],
    inv: &'a [[f64; 4]],
    cx: &'a [f64],
    cy: &'a [f64],
}

#[inline]
fn rows_view<'a>(
    plan: &'a Option<(Arc<FlatRows>, usize)>,
    hz: &'a Horizon,
    n: usize,
) -> RowsView<'a> {
    if let Some((flat, first)) = plan {
        if let Some((_, dx, dy, lo, hi, inv, cx, cy)) = flat.window(*first, n) {
            return RowsView {
                dx,
                dy,
                lo,
                hi,
                inv,
                cx,
                cy,
            };
        }
    }
    RowsView {
        dx: &hz.dx,
        dy: &hz.dy,
        lo: &hz.lo,
        hi: &hz.hi,
        inv: &hz.inv,
        cx: &hz.center[0],
        cy: &hz.center[1],
    }
}

/// `c = D Z_unc` and, if `with_start`, `s0 = D Z0` over the 2-row blocks
/// of the `N` samples ([`d_times_z`]).
#[allow(clippy::too_many_arguments)]
fn ldp_rows_kernel(
    n: usize,
    dx: &[f64],
    dy: &[f64],
    unc: [&[f64]; 2],
    start: [&[f64]; 2],
    with_start: bool,
    c: &mut [f64],
    s0: &mut [f64],
) {
    d_times_z(n, dx, dy, unc, c);
    if with_start {
        d_times_z(n, dx, dy, start, s0);
    }
}

/// `out = D z`: `out_r = dx_r z_x[k] + dy_r z_y[k]` for the rows `2k, 2k +
/// 1` of each of the `N` samples; with AVX2 two samples (four rows) per
/// step, the same operations (so the same bits).
fn d_times_z(n: usize, dx: &[f64], dy: &[f64], z: [&[f64]; 2], out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if qp_core::simd::avx2_enabled() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        return unsafe { d_times_z_avx2(n, dx, dy, z, out) };
    }
    let m = 2 * n;
    let (dx, dy) = (&dx[..m], &dy[..m]);
    let z = z[0][..n].iter().zip(&z[1][..n]);
    for (((o, a), b), (&zx, &zy)) in out[..m]
        .chunks_exact_mut(2)
        .zip(dx.chunks_exact(2))
        .zip(dy.chunks_exact(2))
        .zip(z)
    {
        o[0] = a[0] * zx + b[0] * zy;
        o[1] = a[1] * zx + b[1] * zy;
    }
}

/// Rows `2k .. 2k + 4` of `D z` (the walking layout, rows `2k, 2k + 1` on
/// sample `k`): `dx_r z_x[k_r] + dy_r z_y[k_r]`, two samples at a time,
/// each sample's value broadcast to both of its rows (`[z_k, z_k, z_k+1,
/// z_k+1]`); the operations of the scalar `dx * x + dy * y`.
///
/// # Safety
///
/// AVX2, `k + 2 <= zx.len(), zy.len()` and `2k + 4 <= dx.len(), dy.len()`.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn d_rows4(
    dx: &[f64],
    dy: &[f64],
    zx: &[f64],
    zy: &[f64],
    k: usize,
) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    debug_assert!(k + 2 <= zx.len().min(zy.len()) && 2 * k + 4 <= dx.len().min(dy.len()));
    let r = 2 * k;
    // SAFETY: the caller's bounds.
    unsafe {
        let dup = |a: &[f64]| {
            _mm256_permute4x64_pd::<0b01_01_00_00>(_mm256_castpd128_pd256(_mm_loadu_pd(
                a.as_ptr().add(k),
            )))
        };
        _mm256_add_pd(
            _mm256_mul_pd(_mm256_loadu_pd(dx.as_ptr().add(r)), dup(zx)),
            _mm256_mul_pd(_mm256_loadu_pd(dy.as_ptr().add(r)), dup(zy)),
        )
    }
}

/// [`d_times_z`] with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn d_times_z_avx2(n: usize, dx: &[f64], dy: &[f64], z: [&[f64]; 2], out: &mut [f64]) {
    use std::arch::x86_64::*;
    let m = 2 * n;
    let (dx, dy, zx, zy, out) = (&dx[..m], &dy[..m], &z[0][..n], &z[1][..n], &mut out[..m]);
    let two = n - n % 2;
    let mut k = 0;
    while k < two {
        let r = 2 * k;
        // SAFETY: k + 2 <= n and r + 4 <= m for every slice (cut above).
        unsafe {
            _mm256_storeu_pd(out.as_mut_ptr().add(r), d_rows4(dx, dy, zx, zy, k));
        }
        k += 2;
    }
    for k in two..n {
        for r in [2 * k, 2 * k + 1] {
            out[r] = dx[r] * zx[k] + dy[r] * zy[k];
        }
    }
}

qp_core::avx2_dispatch! {
    /// `Z` from the row values `s = D Z` by each sample's inverted 2 x 2
    /// block (compiled for the baseline and for AVX2).
    fn zmp_from_rows_kernel(s: &[f64], inv: &[[f64; 4]], zx: &mut [f64], zy: &mut [f64]) {
        for (((zx, zy), i), s) in zx
            .iter_mut()
            .zip(zy.iter_mut())
            .zip(inv)
            .zip(s.chunks_exact(2))
        {
            *zx = i[0] * s[0] + i[1] * s[1];
            *zy = i[2] * s[0] + i[3] * s[1];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row held as an equality at one tick (`lb == ub` there) is passed on
    /// as the side its multiplier's sign supports, never as `Equal`: the
    /// next tick's bounds may differ, and qp-core refuses an `Equal` warm row
    /// whose bounds do not coincide (`BadWarmRow`).
    #[test]
    fn shift_maps_equalities_to_signed_sides() {
        let row = |row, side, multiplier| ActiveRow {
            row,
            side,
            multiplier,
        };
        let active = [
            row(0, Side::Equal, 1.0),
            row(3, Side::Equal, 2.0),
            row(4, Side::Equal, -0.5),
            row(5, Side::Equal, 0.0),
            row(6, Side::Lower, 1.0),
            row(7, Side::Upper, 1.0),
            row(8, Side::Equal, f64::NAN),
        ];
        let mut out = Vec::new();
        shift_working_set(&active, &mut out);
        assert_eq!(
            out,
            vec![
                (1, Side::Lower),
                (2, Side::Upper),
                (3, Side::Lower),
                (4, Side::Lower),
            ]
        );
        assert!(out.iter().all(|(_, s)| *s != Side::Equal));
    }
}
