//! Cholesky factor of `M_W M_W'` with bordered append and removal.

use super::{DependentRow, FullStep, GramSource, RangeSpace};
use crate::scratch::Slab;

/// Floor of the Cholesky dependence test, `pivot^2 <= tol * G[e, e]`.
const CHOL_DEP_FLOOR: f64 = 1e-14;

/// The computed `pivot^2 = G[e,e] - l'l` carries an error of up to about
/// `eps * kappa^2 * G[e,e]`, `kappa` the ratio of the largest to the smallest
/// pivot of `L` (forward substitution amplifies rounding by `cond(L)`).
/// [`RangeSpace::add`] refuses rows whose pivot is within that error of zero,
/// so that a dependent row never makes `M_W M_W'` singular;
/// [`RangeSpace::add_relaxed`] only within `eps * kappa`, for a row the loop
/// knows it must hold (an ill-conditioned but independent working set).
const CHOL_DEP_KAPPA: f64 = 64.0 * f64::EPSILON;

/// Solve `L L' lam = rhs` (eq. 23b-c) with `L` the leading `k x k` block of
/// a row-major `cap x cap` lower triangle. The same memory read column-major
/// is an upper triangle `R = L'`, so Gram-Schmidt's `R'R lam = rhs` is this
/// very solve.
///
/// Written for short dependency chains: the `k` divisions first (they do not
/// depend on each other, so they overlap), then multiplications by the
/// reciprocals; the forward solve takes each row's dot product in four
/// partial sums, the backward solve goes by rows of `L` (`lam[..i] -= lam[i]
/// L[i, ..i]`: contiguous, no chain). The order of operations is fixed by
/// the code, not by the CPU. `recip` is scratch of at least `k`.
pub(crate) fn solve_llt(
    l: &[f64],
    cap: usize,
    k: usize,
    rhs: &[f64],
    lam: &mut [f64],
    recip: &mut [f64],
) {
    reciprocals(l, cap, k, recip);
    // L w2 = w1 (23b)
    lam[..k].copy_from_slice(&rhs[..k]);
    forward_rows(l, cap, 0, k, lam, recip);
    // L' lam = w2 (23c)
    backward_rows(l, cap, k, lam, recip);
}

crate::avx2_dispatch! {
    /// The two halves of [`RangeSpace::solve`] on the factor: rows
    /// `from..k` of the forward solution `fwd` (its rows `..from` kept),
    /// then `lam` from it by the backward solve (compiled for the
    /// baseline and with AVX2, the same bits).
    #[allow(clippy::too_many_arguments)]
    fn solve_rows(
        l: &[f64],
        cap: usize,
        from: usize,
        k: usize,
        rhs: &[f64],
        fwd: &mut [f64],
        lam: &mut [f64],
        recip: &[f64],
    ) {
        fwd[from..k].copy_from_slice(&rhs[from..k]);
        forward_rows(l, cap, from, k, fwd, recip);
        lam[..k].copy_from_slice(&fwd[..k]);
        backward_rows(l, cap, k, lam, recip);
    }
}

/// `recip[i] = 1 / L[i, i]` for `i < k`: independent divisions.
#[inline(always)]
fn reciprocals(l: &[f64], cap: usize, k: usize, recip: &mut [f64]) {
    for (i, r) in recip[..k].iter_mut().enumerate() {
        *r = 1.0 / l[i * cap + i];
    }
}

/// Rows `from..k` of the forward solve `L y = rhs` in place (`y[from..k]`
/// holds `rhs[from..k]`, rows `..from` of `y` already solved), each row's
/// dot product in four partial sums.
#[inline(always)]
fn forward_rows(l: &[f64], cap: usize, from: usize, k: usize, y: &mut [f64], recip: &[f64]) {
    let row = |i: usize| &l[i * cap..i * cap + i];
    // Up to a multiple of four one row at a time, then four rows at once:
    // rows `4b..4b + 4` share the full chunks `..4b` of their sums (one
    // load of `y` for four rows), each into its own four lanes as `dot4`
    // forms them, then each row's tail in order (the same bits as `dot4`
    // row by row).
    let mut i = from;
    while i < k && i % 4 != 0 {
        y[i] = (y[i] - dot4(row(i), &y[..i])) * recip[i];
        i += 1;
    }
    while i + 4 <= k {
        let (l0, l1, l2, l3) = (row(i), row(i + 1), row(i + 2), row(i + 3));
        let mut acc = [[0.0f64; 4]; 4];
        for j0 in (0..i).step_by(4) {
            let yc = &y[j0..j0 + 4];
            for (r, lr) in [l0, l1, l2, l3].iter().enumerate() {
                let lc = &lr[j0..j0 + 4];
                for q in 0..4 {
                    acc[r][q] += lc[q] * yc[q];
                }
            }
        }
        let sum = |a: &[f64; 4]| (a[0] + a[1]) + (a[2] + a[3]);
        let y0 = (y[i] - sum(&acc[0])) * recip[i];
        acc[1][0] += l1[i] * y0;
        acc[2][0] += l2[i] * y0;
        acc[3][0] += l3[i] * y0;
        let y1 = (y[i + 1] - sum(&acc[1])) * recip[i + 1];
        acc[2][1] += l2[i + 1] * y1;
        acc[3][1] += l3[i + 1] * y1;
        let y2 = (y[i + 2] - sum(&acc[2])) * recip[i + 2];
        acc[3][2] += l3[i + 2] * y2;
        let y3 = (y[i + 3] - sum(&acc[3])) * recip[i + 3];
        (y[i], y[i + 1], y[i + 2], y[i + 3]) = (y0, y1, y2, y3);
        i += 4;
    }
    while i < k {
        y[i] = (y[i] - dot4(row(i), &y[..i])) * recip[i];
        i += 1;
    }
}

/// `L' x = y` in place, by rows of `L` (`x[..i] -= x[i] L[i, ..i]`).
///
/// Four rows at a time, from the last: their triangle first, then one
/// pass over the entries before them that subtracts the four rows' terms
/// in the order the rows one by one would (the same bits), so that `x` is
/// read and written once per four rows and the chain from one row's
/// result into the next row's entry is the triangle's alone.
#[inline(always)]
fn backward_rows(l: &[f64], cap: usize, k: usize, x: &mut [f64], recip: &[f64]) {
    let row = |i: usize| &l[i * cap..i * cap + i];
    let mut i = k;
    while i >= 4 {
        let (r0, r1, r2, r3) = (i - 1, i - 2, i - 3, i - 4);
        let (l0, l1, l2, l3) = (row(r0), row(r1), row(r2), row(r3));
        let x0 = x[r0] * recip[r0];
        x[r0] = x0;
        x[r1] -= l0[r1] * x0;
        let x1 = x[r1] * recip[r1];
        x[r1] = x1;
        x[r2] -= l0[r2] * x0;
        x[r2] -= l1[r2] * x1;
        let x2 = x[r2] * recip[r2];
        x[r2] = x2;
        x[r3] -= l0[r3] * x0;
        x[r3] -= l1[r3] * x1;
        x[r3] -= l2[r3] * x2;
        let x3 = x[r3] * recip[r3];
        x[r3] = x3;
        let cols = l0[..r3].iter().zip(&l1[..r3]).zip(&l2[..r3]).zip(&l3[..r3]);
        for (t, (((&a0, &a1), &a2), &a3)) in x[..r3].iter_mut().zip(cols) {
            *t = (((*t - a0 * x0) - a1 * x1) - a2 * x2) - a3 * x3;
        }
        i -= 4;
    }
    for i in (0..i).rev() {
        let li = row(i);
        let xi = x[i] * recip[i];
        x[i] = xi;
        for (t, &lij) in x[..i].iter_mut().zip(li) {
            *t -= lij * xi;
        }
    }
}

/// The border's forward substitution `L l = G[W, e]` in place (`l` holds
/// `G[W, e]`): `l_i = (G_ie - sum_{j < i} L_ij l_j) / L_ii`, each row's
/// sum subtracted term by term in increasing `j`, then multiplied by the
/// reciprocal (not divided: each row's chain carries into the next).
///
/// Four rows at a time: their chains over the columns before the first
/// of them are independent, so they run side by side, then the triangle
/// of the four. Each row's operations are those of the row alone, in the
/// same order (the same bits); a single row's chain of subtractions is
/// latency-bound.
#[inline(always)]
fn forward_border(l: &[f64], cap: usize, k: usize, y: &mut [f64], recip: &[f64]) {
    let row = |i: usize| &l[i * cap..i * cap + i + 1];
    let mut i = 0;
    while i + 4 <= k {
        let (l0, l1, l2, l3) = (row(i), row(i + 1), row(i + 2), row(i + 3));
        let mut v = [y[i], y[i + 1], y[i + 2], y[i + 3]];
        for (j, &yj) in y[..i].iter().enumerate() {
            v[0] -= l0[j] * yj;
            v[1] -= l1[j] * yj;
            v[2] -= l2[j] * yj;
            v[3] -= l3[j] * yj;
        }
        let y0 = v[0] * recip[i];
        v[1] -= l1[i] * y0;
        v[2] -= l2[i] * y0;
        v[3] -= l3[i] * y0;
        let y1 = v[1] * recip[i + 1];
        v[2] -= l2[i + 1] * y1;
        v[3] -= l3[i + 1] * y1;
        let y2 = v[2] * recip[i + 2];
        v[3] -= l3[i + 2] * y2;
        let y3 = v[3] * recip[i + 3];
        (y[i], y[i + 1], y[i + 2], y[i + 3]) = (y0, y1, y2, y3);
        i += 4;
    }
    while i < k {
        let li = row(i);
        let mut v = y[i];
        for j in 0..i {
            v -= li[j] * y[j];
        }
        y[i] = v * recip[i];
        i += 1;
    }
}

/// `sqrt(a^2 + b^2)` for a rotation of the factor: the plain formula
/// where the squares can neither overflow nor lose the larger one to
/// underflow (the usual case: several times faster than `hypot`), else
/// `hypot`.
#[inline(always)]
fn rotation_norm(a: f64, b: f64) -> f64 {
    let big = a.abs().max(b.abs());
    if big > 1e-150 && big < 1e150 {
        (a * a + b * b).sqrt()
    } else {
        a.hypot(b)
    }
}

/// `a . b` in four interleaved partial sums, added as `(s0 + s1) + (s2 + s3)`.
#[inline(always)]
pub(crate) fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let full = n - n % 4;
    for j0 in (0..full).step_by(4) {
        for l in 0..4 {
            acc[l] += a[j0 + l] * b[j0 + l];
        }
    }
    for j in full..n {
        acc[j - full] += a[j] * b[j];
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Buffer of [`GramCholesky::v`] holding the reciprocal pivots.
const RECIP: usize = 3;

/// `L L' = M_W M_W'`, kept as the working set changes one row at a time,
/// over any [`GramSource`].
///
/// * append (eq. 22): `L l = G[W, e]`, new pivot `sqrt(G[e, e] - l'l)`:
///   `m_a^2 / 2` flops plus the source's cost for `G[W, e]`;
/// * removal: delete the row and restore the trailing block with a rank-one
///   update, `O((m_a - pos)^2)`;
/// * solve (eq. 23b-c): two triangular solves, `m_a^2` flops.
#[derive(Debug, Clone)]
pub struct GramCholesky<S> {
    source: S,
    cap: usize,
    /// Row-major `cap x cap`, lower triangle used; as long as the largest
    /// working set has been (its room is reserved: a row is zeroed when a
    /// working set first reaches it).
    l: Vec<f64>,
    rows: Vec<usize>,
    /// `cap` each, in one allocation: the removal's scratch; the forward
    /// solution `y = L^-1 rhs` of the last solve and that `rhs`, valid for
    /// their first `fwd_valid` rows as long as those rows of `L` and of
    /// `rhs` are unchanged (an append keeps them, a removal at `pos` keeps
    /// `..pos`: the primal loop solves with the same right-hand side on a
    /// working set that grew by one row, so the forward half costs `O(m_a)`
    /// then); `1 / L[i, i]` for the working rows.
    v: Slab<f64, 4>,
    fwd_valid: usize,
    /// Smallest and largest `L[i, i]` of the working rows (`INFINITY`, 0
    /// when empty).
    piv_lo: f64,
    piv_hi: f64,
    /// Dependence test of the current `add` call.
    relaxed: bool,
}

impl<S: GramSource> GramCholesky<S> {
    /// Storage for working sets of up to `min(m, n)` rows.
    pub fn new(source: S) -> Self {
        let cap = source.num_rows().min(source.num_vars());
        Self::with_capacity(source, cap)
    }

    /// Storage for working sets of up to `cap` rows.
    pub fn with_capacity(source: S, cap: usize) -> Self {
        GramCholesky {
            source,
            cap,
            l: Vec::with_capacity(cap * cap),
            rows: Vec::with_capacity(cap),
            v: Slab::new(0.0, [cap; 4]),
            fwd_valid: 0,
            piv_lo: f64::INFINITY,
            piv_hi: 0.0,
            relaxed: false,
        }
    }

    /// The Gram source.
    pub fn source(&self) -> &S {
        &self.source
    }

    /// The Gram source, mutable (clear the working set before its data changes).
    pub fn source_mut(&mut self) -> &mut S {
        &mut self.source
    }

    /// The factor as a dense `k x k` lower-triangular row-major vector (tests).
    pub fn factor(&self) -> Vec<f64> {
        let k = self.rows.len();
        let mut out = vec![0.0; k * k];
        for i in 0..k {
            out[i * k..i * k + i + 1].copy_from_slice(&self.l[i * self.cap..i * self.cap + i + 1]);
        }
        out
    }
}

impl<S: GramSource> RangeSpace for GramCholesky<S> {
    fn num_rows(&self) -> usize {
        self.source.num_rows()
    }

    fn capacity(&self) -> usize {
        self.cap
    }

    fn working_rows(&self) -> &[usize] {
        &self.rows
    }

    fn clear(&mut self) {
        self.rows.clear();
        self.fwd_valid = 0;
        (self.piv_lo, self.piv_hi) = (f64::INFINITY, 0.0);
    }

    fn add(&mut self, row: usize) -> Result<(), DependentRow> {
        let k = self.rows.len();
        if k >= self.cap {
            return Err(DependentRow { row });
        }
        let cap = self.cap;
        if self.l.len() < (k + 1) * cap {
            self.l.resize((k + 1) * cap, 0.0);
        }
        // Border column G[W, e], then forward substitution L l = G[W, e].
        let (head, tail) = self.l.split_at_mut(k * cap);
        let new_row = &mut tail[..cap];
        self.source.cross(&self.rows, row, &mut new_row[..k]);
        // Pivot range of L (kept up to date), against the new row's own
        // scale: computed before the substitution so that it overlaps it.
        let ee = self.source.diag(row);
        let se = ee.sqrt();
        let kappa = se.max(self.piv_hi) / se.min(self.piv_lo);
        // The last solve's forward solution `L^-1 rhs`, if its right-hand
        // side was this border (the dual phase 1 solves with `G[W, e]`
        // just before it appends `e`: that halves the triangular work of
        // its iterations), else the substitution.
        let [_, fwd, fwd_rhs, recip] = self.v.parts();
        let border = &mut new_row[..k];
        if self.fwd_valid >= k
            && border
                .iter()
                .zip(&fwd_rhs[..k])
                .all(|(a, b)| a.to_bits() == b.to_bits())
        {
            border.copy_from_slice(&fwd[..k]);
        } else {
            forward_border(head, cap, k, border, &recip[..k]);
        }
        let ll: f64 = new_row[..k].iter().map(|x| x * x).sum();
        let piv2 = ee - ll;
        let tol = if self.relaxed {
            CHOL_DEP_FLOOR.max(CHOL_DEP_KAPPA * kappa)
        } else {
            CHOL_DEP_FLOOR.max(CHOL_DEP_KAPPA * kappa * kappa)
        };
        if !(piv2 > tol * ee) || !piv2.is_finite() {
            return Err(DependentRow { row });
        }
        let piv = piv2.sqrt();
        new_row[k] = piv;
        self.v.get_mut(RECIP)[k] = 1.0 / piv;
        self.piv_lo = self.piv_lo.min(piv);
        self.piv_hi = self.piv_hi.max(piv);
        self.rows.push(row);
        Ok(())
    }

    fn add_relaxed(&mut self, row: usize) -> Result<(), DependentRow> {
        self.relaxed = true;
        let r = self.add(row);
        self.relaxed = false;
        r
    }

    fn remove(&mut self, pos: usize) {
        let k = self.rows.len();
        if pos >= k {
            return;
        }
        self.fwd_valid = self.fwd_valid.min(pos);
        let cap = self.cap;
        // Trailing block rank-one update with x = old column `pos` below it.
        let r = k - pos - 1;
        let [scratch, _, _, recip] = self.v.parts_mut();
        for i in 0..r {
            scratch[i] = self.l[(pos + 1 + i) * cap + pos];
        }
        for c in 0..r {
            let kk = (pos + 1 + c) * cap + (pos + 1 + c);
            let lkk = self.l[kk];
            let xk = scratch[c];
            let rr = rotation_norm(lkk, xk);
            // Divisions once per column: the rows below multiply.
            let (cs, inv_cs, sn) = (rr / lkk, lkk / rr, xk / lkk);
            self.l[kk] = rr;
            for i in c + 1..r {
                let idx = (pos + 1 + i) * cap + (pos + 1 + c);
                let lik = (self.l[idx] + sn * scratch[i]) * inv_cs;
                self.l[idx] = lik;
                scratch[i] = cs * scratch[i] - sn * lik;
            }
        }
        // Shift rows up and delete column `pos`: two contiguous moves a row.
        for i in pos + 1..k {
            let (dst, src) = ((i - 1) * cap, i * cap);
            self.l.copy_within(src..src + pos, dst);
            self.l.copy_within(src + pos + 1..src + i + 1, dst + pos);
        }
        self.rows.remove(pos);
        // The diagonal from `pos` on changed: its reciprocals and the pivot
        // range anew (O(k), beside the O(k^2) above).
        let k = k - 1;
        reciprocals(&self.l, cap, k, recip);
        (self.piv_lo, self.piv_hi) = (0..k).fold((f64::INFINITY, 0.0f64), |(lo, hi), i| {
            let d = self.l[i * cap + i];
            (lo.min(d), hi.max(d))
        });
    }

    fn truncate(&mut self, k: usize) {
        if k >= self.rows.len() {
            return;
        }
        // The leading block, its reciprocals and the forward solution's
        // leading rows stay as they are; the pivot range is that of the
        // rows kept (what removing the last rows one by one gives).
        self.rows.truncate(k);
        self.fwd_valid = self.fwd_valid.min(k);
        (self.piv_lo, self.piv_hi) = (0..k).fold((f64::INFINITY, 0.0f64), |(lo, hi), i| {
            let d = self.l[i * self.cap + i];
            (lo.min(d), hi.max(d))
        });
    }

    fn solve(&mut self, rhs: &[f64], lam: &mut [f64]) {
        let (k, cap) = (self.rows.len(), self.cap);
        let rhs = &rhs[..k];
        // Reuse the forward solution's leading rows where the right-hand
        // side is unchanged (bit for bit: the result is the one a full solve
        // gives).
        let mut from = 0;
        let valid = self.fwd_valid.min(k);
        let [_, fwd, fwd_rhs, recip] = self.v.parts_mut();
        while from < valid && rhs[from].to_bits() == fwd_rhs[from].to_bits() {
            from += 1;
        }
        fwd_rhs[from..k].copy_from_slice(&rhs[from..k]);
        solve_rows(&self.l, cap, from, k, rhs, fwd, lam, recip);
        self.fwd_valid = k;
    }

    fn gram_times(&mut self, lam: &[f64], out: &mut [f64]) {
        self.source.gram_times(&self.rows, lam, out);
    }

    fn direction(
        &mut self,
        lam: &[f64],
        c: &[f64],
        s: &[f64],
        check: Option<FullStep<'_>>,
        out: &mut [f64],
    ) -> (f64, bool) {
        self.source.direction(&self.rows, lam, c, s, check, out)
    }

    fn row_norm2(&self, r: usize) -> f64 {
        self.source.diag(r)
    }

    fn gram_column(&mut self, j: usize, out: &mut [f64]) {
        self.source.gram_times(&[j], &[1.0], out);
    }
}
