//! The checks of an answer in x-space, where the user reads it: the
//! end-of-solve certificate of a point and its multipliers
//! ([`QpSolver::certify`]), and the Farkas certificate that confirms an
//! infeasibility verdict of the dual phase 1
//! ([`QpSolver::infeasibility_certified`]). Both measure rows on the scale
//! of [`super::map::LdpMap::worst_row`], which the start check of a warm
//! solve shares.

use crate::active_set::Side;
use crate::backend::{dot, dot_and_abs, norm2};

use super::{QpSolver, CERT_T, CERT_V, P};

impl QpSolver {
    /// Tolerance of the certificate and of the start check of
    /// [`QpSolver::solve_warm`]: `10 feas_tol`, relative to the scale of
    /// [`QpSolver::worst_row`].
    pub(super) fn cert_tol(&self) -> f64 {
        10.0 * self.settings.feas_tol
    }

    /// [`super::map::LdpMap::worst_row`] on the current bounds with the
    /// floor [`QpSolver::cert_tol`]: the most violated row at `x`, in
    /// x-space, `(output row, relative violation, violation in the row's
    /// units)`, exact when beyond the certificate's tolerance (below it,
    /// at most the tolerance).
    pub(super) fn worst_row(&self, x: &[f64]) -> (usize, f64, f64) {
        self.map
            .worst_row(x, &self.lb_out, &self.ub_out, self.cert_tol())
    }

    /// Whether the solution holds what its status promises, checked once at
    /// the end in x-space (`O(n m + n^2)`, no allocation): a finite `x`
    /// and objective, every row satisfied to [`QpSolver::cert_tol`], finite
    /// multipliers;
    /// with `kkt` (an
    /// exact-mode optimum) also the KKT conditions in the metric of the LDP:
    /// every working row at its bound, `||L'x + p - sum_i lam_i M_i||` within
    /// the tolerance of `||L'x|| + ||p|| + sum_i |lam_i|`, and no multiplier
    /// of the wrong sign with a weight beyond it.
    pub(super) fn certify(&mut self, kkt: bool) -> bool {
        let tol = self.cert_tol();
        let x = &self.sol.x;
        if x.len() != self.n || !x.iter().all(|v| v.is_finite()) {
            return false;
        }
        // An objective that overflows (x of 1e268 beside g of 1e300 came
        // out NaN) is no answer either.
        if !self.sol.objective.is_finite() {
            return false;
        }
        // Multipliers in the QP's units (those of the LDP over the length of
        // a tiny row can overflow).
        if !self.sol.active.iter().all(|a| a.multiplier.is_finite()) {
            return false;
        }
        let worst = self.map.worst_row_into(
            x,
            &self.lb_out,
            &self.ub_out,
            tol,
            self.scratch.get_mut(CERT_T),
            false,
        );
        if worst.1 > tol {
            return false;
        }
        if !kkt {
            return true;
        }
        let x = &self.sol.x;
        // r = L'x, formed with x (`QpSolver::finish`).
        let [_, _, w, r, cert_t, _] = self.scratch.parts_mut();
        let p = self.pv.get(P);
        let mut scale = scale_norm(r) + scale_norm(p);
        for (ri, pi) in r.iter_mut().zip(p) {
            *ri += pi;
        }
        // The gradient `v + p`: a wrongly signed multiplier is judged
        // against it (as the loop's sign test does), not against the sum of
        // the multipliers, whose large terms may cancel.
        let grad = scale_norm(r);
        let base = scale;
        let mut wrong = 0.0f64;
        for (p, a) in self.ws.active().iter().enumerate() {
            // The multiplier as reported (in the QP's units), back in the
            // LDP's: one that underflowed there no longer balances `g`.
            let lam = self
                .map
                .multiplier_ldp(a.row, self.sol.active[p].multiplier);
            scale += lam.abs();
            w[p] = -lam;
            let side = self.sol.active[p].side;
            if !side.sign_ok(lam, 0.0) {
                wrong = wrong.max(lam.abs());
            }
            // At its bound, on the scale of the feasibility check: first
            // with the row's value from the scan above and `|a x|` in place
            // of `sum_j |a_j x_j|` (no larger, up to rounding), which
            // passing settles; else on the row's own sums.
            let (lo, hi) = self.map.x_bounds(a.row);
            let b = match side {
                Side::Lower | Side::Equal => lo,
                Side::Upper => hi,
            };
            let floor = self.map.xrow_hnorm(a.row) + b.abs();
            let t = cert_t[a.row];
            if !((t - b).abs() <= tol * (floor + t.abs())) {
                let (t, sabs) = dot_and_abs(self.map.xrows.row(a.row), x);
                if !((t - b).abs() <= tol * (floor + sabs)) {
                    return false;
                }
            }
        }
        // r -= M_W' lam, in the order of the working set (the backend holds
        // it, as `ws.active()` lists it).
        let k = self.ws.active().len();
        let rows = self.backend.working_rows();
        debug_assert!(rows.iter().eq(self.ws.active().iter().map(|a| &a.row)));
        self.backend.rows().add_t_rows(&rows[..k], &w[..k], r);
        let stat = scale_norm(r);
        let limit = tol * scale + f64::MIN_POSITIVE;
        // `scale - base` is the sum of the multipliers' terms.
        let sign_limit = tol * grad.max(1e-3 * (scale - base)) + f64::MIN_POSITIVE;
        stat <= limit && wrong <= sign_limit
    }

    /// Whether the dual phase 1's ray (`DualWorkspace::ray`) proves, in
    /// x-space, that no point satisfies the rows. With `w` its weights on
    /// the rows of `C = [A; I]` normalised (`xrows`), every feasible `x`
    /// has `w'C x >= L = sum_i w_i b_i` (`b_i` the lower bound where
    /// `w_i > 0`, the upper where `w_i < 0`), while `w'C x = r'x` with
    /// `r = C'w`, which is zero up to rounding. The certificate holds when
    /// `L`, less every row's share of the certificate tolerance
    /// (`10 feas_tol (1 + |b_i|)` times `|w_i|`), still exceeds the largest
    /// `r'x` can be: `sum_j (|r_j| + rounding_j) X_j`, with `X_j` the
    /// larger magnitude of `x_j`'s bounds, or `1e10 (1 + max |b|)` for a
    /// variable without both. `O(k n)` for a ray of `k` rows.
    pub(super) fn infeasibility_certified(&mut self) -> bool {
        let tol = self.cert_tol();
        let n = self.n;
        let (r, rabs) = (self.scratch.get_mut(CERT_V), &mut self.v);
        r.iter_mut().for_each(|x| *x = 0.0);
        rabs.iter_mut().for_each(|x| *x = 0.0);
        let (mut lsum, mut slack, mut bmax) = (0.0f64, 0.0f64, 0.0f64);
        for &(i, y) in &self.dual.ray {
            let w = self.map.xrow_weight(i, y);
            if w == 0.0 {
                continue;
            }
            let out = self.map.ldp_to_out[i];
            let b = if w > 0.0 {
                self.map.x_bound(i, self.lb_out[out])
            } else {
                self.map.x_bound(i, self.ub_out[out])
            };
            if !b.is_finite() || !w.is_finite() {
                return false;
            }
            lsum += w * b;
            slack += w.abs() * tol * (1.0 + b.abs());
            bmax = bmax.max(b.abs());
            let row = self.map.xrows.row(i);
            for j in 0..n {
                r[j] += w * row[j];
                rabs[j] += (w * row[j]).abs();
            }
        }
        let wide = 1e10 * (1.0 + bmax);
        let terms = self.dual.ray.len() as f64;
        let mut sup = 0.0;
        for j in 0..n {
            let reach = if self.has_bounds {
                let (lo, hi) = (self.lb_out[self.m_a + j], self.ub_out[self.m_a + j]);
                if lo.is_finite() && hi.is_finite() {
                    lo.abs().max(hi.abs())
                } else {
                    wide
                }
            } else {
                wide
            };
            sup += (r[j].abs() + 4.0 * terms * f64::EPSILON * rabs[j]) * reach;
        }
        let net = lsum - slack;
        let proven = net > 0.0 && net.is_finite() && net > sup;
        if proven {
            // y'M v = sum_i y_i inv_norm_i (C_i x): the weights on C's rows.
            self.sol.certificate.clear();
            for &(i, y) in &self.dual.ray {
                if y != 0.0 {
                    self.sol
                        .certificate
                        .push((self.map.ldp_to_out[i], self.map.multiplier_out(i, y)));
                }
            }
        }
        proven
    }
}

/// `||x||` for the certificate's scales: the plain sum of squares when it
/// is finite and far from underflow (one pass, no division), else
/// [`norm2`], scaled. The two agree up to rounding.
fn scale_norm(x: &[f64]) -> f64 {
    let ss = dot(x, x);
    if ss.is_finite() && ss >= f64::MIN_POSITIVE / f64::EPSILON {
        ss.sqrt()
    } else {
        norm2(x)
    }
}
