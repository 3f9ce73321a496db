//! Passes over many rows of a row-major matrix at once, for the front
//! end's per-solve work (the cost update `c = -M p`, the start values and
//! the x-space checks): four rows per sweep of `x`, so that the four rows'
//! sums are independent chains (a single row's dot product is
//! latency-bound at these lengths), with an AVX2 copy that runs where the
//! CPU has it. Each row's sum is formed in the order
//! [`super::dense::dot`] forms it (four lanes, `(l0 + l1) + (l2 + l3)`,
//! then the tail), in both copies: the results are bit-identical to
//! `dot`, row by row, on every CPU.

/// The body of [`rows_dot`] and [`rows_dot_at`] with the four-row kernel
/// `$dot4`: `out_p = scale * dot(row(p), x)` for `p < k`, `row` giving
/// the `p`-th row to sum.
macro_rules! rows_dot_by {
    ($dot4:expr, $row:expr, $k:expr, $x:expr, $scale:expr, $out:expr) => {{
        let (row, k) = ($row, $k);
        let (x, scale, out): (&[f64], f64, &mut [f64]) = ($x, $scale, $out);
        let full = k - k % 4;
        for (p, o) in (0..full).step_by(4).zip(out[..full].chunks_exact_mut(4)) {
            let t = $dot4([row(p), row(p + 1), row(p + 2), row(p + 3)], x);
            for r in 0..4 {
                o[r] = scale * t[r];
            }
        }
        if full < k {
            // The last rows in one sweep too, the last repeated in the
            // lanes past the end (their sums unused).
            let last = |r: usize| row((full + r).min(k - 1));
            let t = $dot4([last(0), last(1), last(2), last(3)], x);
            for (o, t) in out[full..k].iter_mut().zip(t) {
                *o = scale * t;
            }
        }
    }};
}

/// `dot(a_r, x)` for four rows at once, bit-identical to
/// [`super::dense::dot`] on each.
#[inline(always)]
fn dot4(a: [&[f64]; 4], x: &[f64]) -> [f64; 4] {
    let n = x.len();
    let a = [&a[0][..n], &a[1][..n], &a[2][..n], &a[3][..n]];
    let mut acc = [[0.0f64; 4]; 4];
    let full = n - n % 4;
    let mut j = 0;
    while j < full {
        let xc = &x[j..j + 4];
        for r in 0..4 {
            let ac = &a[r][j..j + 4];
            for k in 0..4 {
                acc[r][k] += ac[k] * xc[k];
            }
        }
        j += 4;
    }
    finish4(&acc, a, x, full)
}

/// The lanes of four rows' sums combined as `dot` combines them, and the
/// tail from column `full` on.
#[inline(always)]
fn finish4(acc: &[[f64; 4]; 4], a: [&[f64]; 4], x: &[f64], full: usize) -> [f64; 4] {
    let mut out = [0.0f64; 4];
    for r in 0..4 {
        let mut s = (acc[r][0] + acc[r][1]) + (acc[r][2] + acc[r][3]);
        for i in full..x.len() {
            s += a[r][i] * x[i];
        }
        out[r] = s;
    }
    out
}

/// [`dot4`] with AVX2: one 4-lane register per row, the same multiplies
/// and adds lane by lane (no fused multiply-add), the lanes combined and
/// the tail added in registers in the order [`finish4`] uses. Only for
/// the AVX2 passes below, into which it is inlined (a call per four rows
/// would pass the rows and the sums through memory).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
///
/// # Safety
///
/// The CPU must support AVX2.
unsafe fn dot4_avx2(a: [&[f64]; 4], x: &[f64]) -> [f64; 4] {
    use std::arch::x86_64::*;
    let n = x.len();
    let a = [&a[0][..n], &a[1][..n], &a[2][..n], &a[3][..n]];
    let full = n - n % 4;
    // SAFETY: the caller guarantees AVX2; j + 4 <= n for x and every row
    // (all cut to n above); four lanes into four-element arrays.
    unsafe {
        let mut v = [_mm256_setzero_pd(); 4];
        let mut j = 0;
        while j < full {
            let xv = _mm256_loadu_pd(x.as_ptr().add(j));
            for r in 0..4 {
                let av = _mm256_loadu_pd(a[r].as_ptr().add(j));
                v[r] = _mm256_add_pd(v[r], _mm256_mul_pd(av, xv));
            }
            j += 4;
        }
        // Each row's lanes combined as `(l0 + l1) + (l2 + l3)` in
        // registers, the four rows' sums in the lanes of one register:
        // `hadd` pairs the lanes (its sums commute with `dot`'s), the
        // permutes line up the halves.
        let h01 = _mm256_hadd_pd(v[0], v[1]);
        let h23 = _mm256_hadd_pd(v[2], v[3]);
        let lo = _mm256_permute2f128_pd::<0x20>(h01, h23);
        let hi = _mm256_permute2f128_pd::<0x31>(h01, h23);
        let mut s = _mm256_add_pd(lo, hi);
        // The tail, one column of the four rows at a time, added in order.
        for i in full..n {
            let av = _mm256_set_pd(a[3][i], a[2][i], a[1][i], a[0][i]);
            s = _mm256_add_pd(s, _mm256_mul_pd(av, _mm256_set1_pd(x[i])));
        }
        let mut out = [0.0f64; 4];
        _mm256_storeu_pd(out.as_mut_ptr(), s);
        out
    }
}

/// `out_i = scale * dot(row_i, x)` for the first `out.len()` rows of the
/// row-major `rows` (`x.len()` columns), each row's sum as
/// [`super::dense::dot`] forms it.
pub(crate) fn rows_dot(rows: &[f64], x: &[f64], scale: f64, out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2_enabled() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        unsafe { rows_dot_avx2(rows, x, scale, out) };
        return;
    }
    let n = x.len();
    let row = |i: usize| &rows[i * n..(i + 1) * n];
    rows_dot_by!(dot4, row, out.len(), x, scale, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn rows_dot_avx2(rows: &[f64], x: &[f64], scale: f64, out: &mut [f64]) {
    let n = x.len();
    let row = |i: usize| &rows[i * n..(i + 1) * n];
    // SAFETY: this function runs only where the CPU has AVX2.
    rows_dot_by!(
        |a, x| unsafe { dot4_avx2(a, x) },
        row,
        out.len(),
        x,
        scale,
        out
    );
}

/// The body of [`rows_dot_len`] with the four-row kernel `$dot4`: rows `p..p + 4` (`p` a multiple of four)
/// summed over their first `$len(p)` columns, the last rows repeated in
/// the lanes past the end as in [`rows_dot`].
macro_rules! rows_dot_len_by {
    ($dot4:expr, $rows:expr, $x:expr, $out:expr, $len:expr) => {{
        let (rows, x, out): (&[f64], &[f64], &mut [f64]) = ($rows, $x, $out);
        let (n, k) = (x.len(), out.len());
        let mut p = 0;
        while p < k {
            let len: usize = $len(p);
            let row = |r: usize| {
                let i = (p + r).min(k - 1);
                &rows[i * n..i * n + len]
            };
            let t = $dot4([row(0), row(1), row(2), row(3)], &x[..len]);
            for (o, t) in out[p..(p + 4).min(k)].iter_mut().zip(t) {
                *o = t;
            }
            p += 4;
        }
    }};
}

/// `out_i = dot(row_i, x)` for the first `out.len()` rows of the
/// row-major lower-triangular `rows` (`x.len()` columns), each group of
/// four rows over the columns up to its last diagonal: the same values as
/// [`rows_dot`], bit for bit up to the sign of a zero sum (the columns
/// left out are zeros, which add nothing to a lane; a length that is a
/// multiple of four leaves no tail).
pub(crate) fn rows_dot_lower(rows: &[f64], x: &[f64], out: &mut [f64]) {
    let n = x.len();
    rows_dot_len(rows, x, out, |p| (p + 4).min(n));
}

/// [`rows_dot`] (scale 1) with each group of four rows starting at row
/// `p` summed over its first `len(p)` columns, on the kernel for this
/// CPU: the body of [`rows_dot_lower`] and [`rows_dot_spans`].
fn rows_dot_len(rows: &[f64], x: &[f64], out: &mut [f64], len: impl Fn(usize) -> usize) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2_enabled() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        unsafe { rows_dot_len_avx2(rows, x, out, len) };
        return;
    }
    rows_dot_len_by!(dot4, rows, x, out, len);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn rows_dot_len_avx2(rows: &[f64], x: &[f64], out: &mut [f64], len: impl Fn(usize) -> usize) {
    // SAFETY: this function runs only where the CPU has AVX2.
    rows_dot_len_by!(|a, x| unsafe { dot4_avx2(a, x) }, rows, x, out, len);
}

/// The columns that [`rows_dot_spans`] sums for each group of four
/// consecutive rows of the row-major `rows` (`n` columns, a multiple of
/// `n` long), into `spans` (one entry per group): up to the last nonzero
/// entry of any of the group's rows, rounded up to a multiple of four
/// (or `n`), so that the columns left out are zeros in every one of them.
pub(crate) fn row_group_spans(rows: &[f64], n: usize, spans: &mut [usize]) {
    for (q, span) in spans.iter_mut().enumerate() {
        let group = rows.get(4 * q * n..).unwrap_or(&[]);
        let group = &group[..group.len().min(4 * n)];
        let last = group
            .chunks_exact(n.max(1))
            .filter_map(|row| row.iter().rposition(|&x| x != 0.0))
            .max()
            .map_or(0, |j| j + 1);
        *span = last.div_ceil(4).saturating_mul(4).min(n);
    }
}

/// [`rows_dot`] (scale 1) of the first `out.len()` rows over the columns
/// `..spans[q]` of each group `q` of four rows ([`row_group_spans`]): the
/// same values, bit for bit up to the sign of a zero sum, when the
/// columns left out are zeros and `x` is finite there (rows of a
/// condensed MPC, whose state at step `k` depends on the first `k`
/// inputs, are zero past them).
pub(crate) fn rows_dot_spans(rows: &[f64], x: &[f64], spans: &[usize], out: &mut [f64]) {
    rows_dot_len(rows, x, out, |p| spans[p / 4]);
}

/// `out_p = dot(row_{idx[p]}, x)` for the listed rows of the row-major
/// `data` (`x.len()` columns), four rows per sweep of `x`, each sum as
/// [`super::dense::dot`] forms it (the same bits).
pub(crate) fn rows_dot_at(data: &[f64], idx: &[usize], x: &[f64], out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2_enabled() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        unsafe { rows_dot_at_avx2(data, idx, x, out) };
        return;
    }
    let (n, k) = (x.len(), idx.len().min(out.len()));
    let row = |p: usize| &data[idx[p] * n..(idx[p] + 1) * n];
    // Times 1: the same bits as the sums themselves.
    rows_dot_by!(dot4, row, k, x, 1.0, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn rows_dot_at_avx2(data: &[f64], idx: &[usize], x: &[f64], out: &mut [f64]) {
    let (n, k) = (x.len(), idx.len().min(out.len()));
    let row = |p: usize| &data[idx[p] * n..(idx[p] + 1) * n];
    // SAFETY: this function runs only where the CPU has AVX2.
    rows_dot_by!(|a, x| unsafe { dot4_avx2(a, x) }, row, k, x, 1.0, out);
}

#[cfg(test)]
mod tests {
    use super::super::dense::dot;
    use super::*;

    #[test]
    fn four_rows_match_one_by_one() {
        for baseline in [true, false] {
            crate::simd::force_baseline(baseline);
            for n in [0usize, 1, 3, 4, 5, 8, 30, 31] {
                for m in [0usize, 1, 2, 4, 6, 7, 9] {
                    let rows: Vec<f64> = (0..m * n)
                        .map(|k| ((k * 7919 % 113) as f64 - 56.0) / 7.0 + 1e-3 * k as f64)
                        .collect();
                    let x: Vec<f64> = (0..n).map(|j| (j as f64 * 0.37).sin() * 3.0).collect();
                    let mut out = vec![0.0; m];
                    rows_dot(&rows, &x, -1.0, &mut out);
                    for i in 0..m {
                        let row = &rows[i * n..(i + 1) * n];
                        assert_eq!(out[i].to_bits(), (-dot(row, &x)).to_bits());
                    }
                }
            }
        }
        crate::simd::force_baseline(false);
    }

    #[test]
    fn lower_rows_match_the_full_sums() {
        for baseline in [true, false] {
            crate::simd::force_baseline(baseline);
            for n in [0usize, 1, 3, 4, 5, 8, 9, 30, 31] {
                // Lower triangular, zeros above the diagonal.
                let rows: Vec<f64> = (0..n * n)
                    .map(|k| {
                        let (i, j) = (k / n, k % n);
                        if j > i {
                            0.0
                        } else {
                            ((k * 7919 % 113) as f64 - 56.0) / 7.0 + 1e-3 * k as f64
                        }
                    })
                    .collect();
                let x: Vec<f64> = (0..n).map(|j| (j as f64 * 0.37).sin() * 3.0).collect();
                let mut out = vec![0.0; n];
                rows_dot_lower(&rows, &x, &mut out);
                for i in 0..n {
                    let row = &rows[i * n..(i + 1) * n];
                    assert_eq!(out[i].to_bits(), dot(row, &x).to_bits(), "n {n} row {i}");
                }
            }
        }
        crate::simd::force_baseline(false);
    }

    #[test]
    fn spanned_rows_match_the_full_sums() {
        for baseline in [true, false] {
            crate::simd::force_baseline(baseline);
            for n in [0usize, 1, 3, 4, 5, 8, 9, 30, 31] {
                // Rows of a condensed MPC: row `i` is zero past column
                // `i * n / m`, some rows all zero, one dense.
                let m = 11;
                let rows: Vec<f64> = (0..m * n)
                    .map(|k| {
                        let (i, j) = (k / n.max(1), k % n.max(1));
                        let end = if i == 7 { n } else { i * n / m };
                        if j >= end {
                            0.0
                        } else {
                            ((k * 7919 % 113) as f64 - 56.0) / 7.0 + 1e-3 * k as f64
                        }
                    })
                    .collect();
                let x: Vec<f64> = (0..n).map(|j| (j as f64 * 0.37).sin() * 3.0).collect();
                let mut spans = vec![0; m.div_ceil(4)];
                row_group_spans(&rows, n, &mut spans);
                for (q, &span) in spans.iter().enumerate() {
                    assert!(
                        span <= n && (span % 4 == 0 || span == n),
                        "n {n}: {spans:?}"
                    );
                    for i in 4 * q..(4 * q + 4).min(m) {
                        assert!(rows[i * n + span..(i + 1) * n].iter().all(|&v| v == 0.0));
                    }
                }
                for k in [m, 9, 4, 1, 0] {
                    let mut out = vec![f64::NAN; k];
                    rows_dot_spans(&rows, &x, &spans, &mut out);
                    for i in 0..k {
                        let row = &rows[i * n..(i + 1) * n];
                        let full = dot(row, &x);
                        assert!(
                            out[i] == full && (full == 0.0 || out[i].to_bits() == full.to_bits()),
                            "n {n} row {i}: {} against {full}",
                            out[i]
                        );
                    }
                }
            }
        }
        crate::simd::force_baseline(false);
    }

    #[test]
    fn listed_rows_match_one_by_one() {
        for baseline in [true, false] {
            crate::simd::force_baseline(baseline);
            for n in [0usize, 1, 3, 4, 5, 30, 31] {
                let m = 9;
                let rows: Vec<f64> = (0..m * n)
                    .map(|k| ((k * 7919 % 113) as f64 - 56.0) / 7.0 + 1e-3 * k as f64)
                    .collect();
                let x: Vec<f64> = (0..n).map(|j| (j as f64 * 0.37).sin() * 3.0).collect();
                for idx in [
                    &[][..],
                    &[3],
                    &[8, 0, 4, 4, 1],
                    &[5, 2],
                    &[6, 1, 6],
                    &[8, 0, 4, 4, 1, 7],
                    &[2, 7, 1, 6, 0, 5, 3, 8, 4],
                ] {
                    let mut out = vec![0.0; idx.len()];
                    rows_dot_at(&rows, idx, &x, &mut out);
                    for (p, &i) in idx.iter().enumerate() {
                        let row = &rows[i * n..(i + 1) * n];
                        assert_eq!(out[p].to_bits(), dot(row, &x).to_bits());
                    }
                }
            }
        }
        crate::simd::force_baseline(false);
    }
}
