//! The structured Gram source of the walking constraints and its kernels.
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
//! warm start uses the loop's bulk join ([`crate::tick::WARM_BULK_JOIN`]):
//! after a push the rows the ZMP must now hold join in one step instead of
//! one blocked step each.

use std::sync::Arc;

use qp_core::backend::{FullStep, GramSource};

use qp_core::RowMatrix;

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
    pub fn new(gamma: &RowMatrix) -> Self {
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

    /// Replace `Gamma` by another matrix of the same size, in O(1): the
    /// footstep solver's Gram structure changes with the phase of the step
    /// cycle ([`crate::footsteps::phase`]), each phase's `Gamma` computed
    /// offline.
    ///
    /// # Panics
    ///
    /// If `gamma` does not have `N * N` entries.
    #[inline]
    pub fn set_gamma(&mut self, gamma: Arc<[f64]>) {
        assert_eq!(gamma.len(), self.n * self.n, "Gamma must be N x N");
        self.gamma = gamma;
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
    /// `qp_core::backend::kernels::finish_direction`), else `(0, true)`. Compiled for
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
            Some((c, s, check)) => qp_core::backend::kernels::finish_direction(out, c, s, check),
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
/// same operations as [`gram_out`] then `qp_core::backend::kernels::combine_direction`
/// (`t = dx x + dy y`, `out = t + (c - s)`, maximum of `|t|, |c|, |s|`), so
/// the same bits; with `check = Some(..)` also those of
/// `qp_core::backend::kernels::full_step` (`full = s + out`, and whether a
/// row free to block could stop a full step), else `true` for the latter.
/// The rows of an odd last sample go through qp-core's own passes.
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
    use qp_core::backend::kernels::{combine_direction, fmax, full_step, lanes_max_avx2};
    use std::arch::x86_64::*;
    let n = ax.len().min(ay.len());
    let m = 2 * n;
    let (dx, dy, c, s, out) = (&dx[..m], &dy[..m], &c[..m], &s[..m], &mut out[..m]);
    let mut check = check.map(|fs| FullStep {
        lb: &fs.lb[..m],
        ub: &fs.ub[..m],
        blocked: &fs.blocked[..m],
        full: &mut fs.full[..m],
    });
    let mut acc = _mm256_setzero_pd();
    let mut any = _mm256_setzero_pd();
    let two = n - n % 2;
    let mut k = 0;
    while k < two {
        let r = 2 * k;
        // SAFETY: k + 2 <= n and r + 4 <= m for every slice (cut above).
        unsafe {
            let (o, a) = fused4(dx, dy, ax, ay, c, s, k);
            acc = _mm256_max_pd(a, acc);
            _mm256_storeu_pd(out.as_mut_ptr().add(r), o);
            if let Some(fs) = &mut check {
                any = _mm256_or_pd(any, full_step4(o, s, fs, r));
            }
        }
        k += 2;
    }
    // The odd last sample: its two rows' `t`, then qp-core's passes.
    let tail = 2 * two;
    for k in two..n {
        for r in [2 * k, 2 * k + 1] {
            out[r] = dx[r] * ax[k] + dy[r] * ay[k];
        }
    }
    let big = fmax(
        lanes_max_avx2(acc),
        combine_direction(&mut out[tail..], &c[tail..], &s[tail..]),
    );
    let Some(fs) = check else {
        return (big, true);
    };
    let tail_step = FullStep {
        lb: &fs.lb[tail..],
        ub: &fs.ub[tail..],
        blocked: &fs.blocked[tail..],
        full: &mut fs.full[tail..],
    };
    let may_block = _mm256_movemask_pd(any) != 0;
    (
        big,
        full_step(&out[tail..], &s[tail..], tail_step) | may_block,
    )
}

/// Rows `r .. r + 4` of `qp_core::backend::full_step` with AVX2, on the
/// direction `o` of those rows: `full = s + o` stored, and the lanes of the
/// rows free to block that a full step would reach or pass a bound on
/// (`full_step_row`'s compares).
///
/// # Safety
///
/// AVX2, and `r + 4 <=` every length.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn full_step4(
    o: std::arch::x86_64::__m256d,
    s: &[f64],
    fs: &mut FullStep<'_>,
    r: usize,
) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    // SAFETY: the caller's bounds.
    unsafe {
        let zero = _mm256_setzero_pd();
        let sv = _mm256_loadu_pd(s.as_ptr().add(r));
        let lbv = _mm256_loadu_pd(fs.lb.as_ptr().add(r));
        let ubv = _mm256_loadu_pd(fs.ub.as_ptr().add(r));
        let bl = _mm256_loadu_pd(fs.blocked.as_ptr().add(r));
        let up = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GT_OQ>(o, zero),
            _mm256_cmp_pd::<_CMP_LE_OQ>(_mm256_sub_pd(ubv, sv), o),
        );
        let down = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_LT_OQ>(o, zero),
            _mm256_cmp_pd::<_CMP_GE_OQ>(_mm256_sub_pd(lbv, sv), o),
        );
        let free = _mm256_cmp_pd::<_CMP_EQ_OQ>(bl, zero);
        _mm256_storeu_pd(fs.full.as_mut_ptr().add(r), _mm256_add_pd(sv, o));
        _mm256_and_pd(_mm256_or_pd(up, down), free)
    }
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
        qp_core::backend::kernels::combine4_avx2(t, cv, sv)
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

/// `c = D Z_unc` and, if `with_start`, `s0 = D Z0` over the 2-row blocks
/// of the `N` samples ([`d_times_z`]).
#[allow(clippy::too_many_arguments)]
pub(crate) fn ldp_rows_kernel(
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
pub(crate) fn d_times_z(n: usize, dx: &[f64], dy: &[f64], z: [&[f64]; 2], out: &mut [f64]) {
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
    pub(crate) fn zmp_from_rows_kernel(s: &[f64], inv: &[[f64; 4]], zx: &mut [f64], zy: &mut [f64]) {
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
