//! The change of variable between the QP and its Least Distance Problem,
//! owned by one type, [`LdpMap`]: the factor `H + reg I = L L'`, the LDP
//! rows `M = C L^-T` of `C = [A; I]` (normalised; built here and kept, as
//! the one copy, by the backend that iterates on them, see
//! [`super::dispatch::Backend::rows`]), the same rows normalised in x-space
//! (where the answer is checked, in the user's units), the index
//! maps between the QP's rows and the LDP's, and the rows left out of the
//! LDP (zero, or not representable after scaling). Every conversion
//! between `x`, `v = L'x`, the row values `s = M v`, bounds and multipliers
//! is one method here, so that each is written once, and so are the
//! x-space row scan ([`LdpMap::worst_row`]; [`LdpMap::worst_row_into`], its
//! form over a buffer, for the start check and the certificate) and the
//! loop's point ([`point`]).

use super::factor::{factor_hessian, factor_hessian_into, Factoring};
use super::{NONE, WIDE_ROW_RATIO};
use crate::backend::{
    axpy, back_subst_t, dot, dot_and_abs, forward_subst, forward_subst_rows_unit, lt_times,
    max_abs, norm2, row_group_spans, rows_dot, rows_dot_lower, rows_dot_spans, RowMatrix,
};
use crate::problem::{QpError, QpProblem};
use crate::scratch::{filled, Slab};

/// The QP-to-LDP map of one `H` and `A` (see the module docs). Built by
/// [`LdpMap::new`]; a same-shape update refactors `H`
/// ([`LdpMap::refactor`]) and redoes the rows in place
/// ([`LdpMap::remap_rows`]) without allocating.
#[derive(Debug, Clone)]
pub(super) struct LdpMap {
    /// Rows of `A`.
    m_a: usize,
    /// Whether the QP has simple bounds (rows `m_a..m_a + n` of `C`).
    has_bounds: bool,
    /// `L` of `H + reg I = L L'`, row-major lower triangle.
    l: RowMatrix,
    /// `L^-1` (row-major, lower triangle, zeros above), room for it kept
    /// by a solver for a sequence of QPs of at most [`INVERSE_MAX_N`]
    /// variables, formed by [`LdpMap::use_inverse`]: the per-solve
    /// products `p = L^-1 g` and `x = L^-T v` are then matrix products,
    /// where a substitution at these sizes is bound by the latency of its
    /// chain of dependent operations (one row after the other). Empty
    /// otherwise.
    linv: RowMatrix,
    /// Scratch of length `n` for the products with `linv`, empty until
    /// `linv` holds `L^-1` (the substitutions are used until then).
    tri: Vec<f64>,
    /// The proximal regularisation (0 for a well-conditioned positive
    /// definite `H`): see [`super::QpSolver`]'s section on semidefinite
    /// Hessians.
    pub(super) reg: f64,
    /// The same rows of `C`, normalised in x-space (phase 1, start values).
    pub(super) xrows: RowMatrix,
    /// `M_i v = (xrows_i x) * x_to_v[i]` for `v = L' x`.
    pub(super) x_to_v: Vec<f64>,
    /// Per group of four general rows of `xrows`, the columns the x-space
    /// scan sums ([`row_group_spans`]: the rows of a condensed MPC are
    /// zero past the inputs they depend on), for a solver kept for a
    /// sequence ([`LdpMap::keep_update_scratch`]); empty (all columns)
    /// for one built for a single solve, whose one scan would not repay
    /// the pass that finds them.
    xspans: Vec<usize>,
    /// LDP rows `0..n_general` come from `A`; the rest are the variable
    /// bounds, unit rows of `x` (`ldp_to_out[i] - m_a` the variable).
    n_general: usize,
    /// Per LDP row, for the x-space checks (`worst_row`): the bounds of
    /// the normalised row `xrows_i x` (kept with the bounds), its `H^-1`
    /// length `1 / x_to_v`, and the factor back to the row's own units;
    /// the factor from the output row's units to the x-space row's
    /// (`inv_norm / x_to_v`, formed once for the bounds of every tick):
    /// `xlo`, `xhi`, `xhn`, `xunit`, `xinv`, one buffer each in this
    /// order, in one allocation.
    xs: Slab<f64, 5>,
    /// Variables with a wide entry in some row (see [`WIDE_ROW_RATIO`]);
    /// whether they are free depends on the current bounds.
    wide_cols: Vec<bool>,
    /// Number of LDP rows (the rows `M` themselves are the backend's).
    ldp_rows: usize,
    /// Output row of each LDP row, and 1 / ||row of C L^-T||.
    pub(super) ldp_to_out: Vec<usize>,
    pub(super) out_to_ldp: Vec<usize>,
    inv_norm: Vec<f64>,
    /// Output rows that are zero in `A` (bounds checked directly).
    zero_rows: Vec<usize>,
    /// Their coefficients scaled to largest magnitude 1, one row each (for
    /// the start check and the certificate: a subnormal row is zero only at
    /// moderate `x`), and the scale (0 for a row that is exactly zero).
    zero_data: RowMatrix,
    zero_scale: Vec<f64>,
    /// Scratch of the in-place rebuild: the factorisation's work matrix and
    /// stack (the change of variable's scratch too), the next `L` (swapped
    /// in once accepted; allocated by [`LdpMap::keep_update_scratch`]), a
    /// row and its LDP row.
    factoring: Factoring,
    l_next: RowMatrix,
    /// Scratch of the substitution, one entry per LDP row.
    order: Vec<usize>,
    srow: Vec<f64>,
    lrow: Vec<f64>,
    /// The scale of each LDP row's row of `C` (the in-place rebuild).
    pre: Vec<f64>,
}

/// The largest number of variables for which a solver kept for a sequence
/// of QPs holds `L^-1` ([`LdpMap::keep_update_scratch`]): its `n^3 / 6`
/// multiply-adds, once per factorisation, and `n^2` entries buy products
/// that run at the machine's throughput. Beyond it the substitutions'
/// rows are long enough to keep the machine busy on their own.
const INVERSE_MAX_N: usize = 128;

/// Buffers of [`LdpMap::xs`].
const XLO: usize = 0;
const XHI: usize = 1;
const XHN: usize = 2;
const XUNIT: usize = 3;
const XINV: usize = 4;

impl LdpMap {
    /// Factor `H` and map every row of `C = [A; I]`: zero rows, and rows
    /// whose scale factors are not representable, never enter the LDP
    /// (their bounds are checked directly). The x-space bounds are zero
    /// until [`LdpMap::refresh_bounds`]. Returns the map and the LDP rows
    /// `M` (the backend keeps them).
    pub(super) fn new(problem: &QpProblem) -> Result<(Self, RowMatrix), QpError> {
        let n = problem.n();
        let m_a = problem.m();
        let has_bounds = problem.has_bounds();
        let m_out = m_a + if has_bounds { n } else { 0 };
        let mut factoring = Factoring::new(n);
        let (l, reg) = factor_hessian(&problem.h, &mut factoring)?;

        // Rows of C = [A; I] (see `scaled_row` and `scales_fit`): zero rows,
        // and rows whose scale factors are not representable, never enter
        // the LDP: their bounds are checked directly. The nonzero rows,
        // scaled to unit length, go through one substitution `C L^-T`
        // together.
        let mut zero_rows = Vec::new();
        let mut zero_data = Vec::new();
        let mut zero_scale = Vec::new();
        let mut push_zero = |r: usize, zero_rows: &mut Vec<usize>| {
            zero_rows.push(r);
            zero_data.resize(zero_data.len() + n, 0.0);
            let k = zero_scale.len();
            zero_scale.push(zero_row_into(&problem.a, r, &mut zero_data[k * n..]));
        };
        let mut wide_cols = filled(false, n);
        let mut xdata = Vec::with_capacity(m_out * n);
        // (row of C, its scale to largest entry 1, then the norm of that)
        let mut pre = Vec::with_capacity(m_out);
        let mut zero_a = Vec::new();
        unit_rows_of_a(
            &problem.a,
            &mut xdata,
            &mut pre,
            &mut wide_cols,
            &mut zero_a,
        );
        for &r in &zero_a {
            push_zero(r, &mut zero_rows);
        }
        for r in m_a..m_out {
            let k = xdata.len();
            xdata.resize(k + n, 0.0);
            xdata[k + r - m_a] = 1.0;
            pre.push((r, 1.0, 1.0));
        }
        let mut data = filled(0.0, xdata.len());
        let mut norms = filled(0.0, pre.len());
        let mut order = filled(0, pre.len());
        // The bounds' rows, `e_0..e_{n-1}`, come last.
        let units = if has_bounds { n } else { 0 };
        forward_subst_rows_unit(&l, &xdata, &mut data, &mut norms, &mut order, units);
        let mut ldp_to_out = Vec::with_capacity(pre.len());
        let mut out_to_ldp = filled(NONE, m_out);
        let mut inv_norm = Vec::with_capacity(pre.len());
        let mut x_to_v = Vec::with_capacity(pre.len());
        // Kept rows are moved up in place over the ones left out.
        let mut w = 0;
        for (q, &(r, p, xnorm)) in pre.iter().enumerate() {
            // ||C_r L^-T|| of the row scaled to largest entry 1.
            let norm_scaled = norms[q] * xnorm;
            if !scales_fit(xnorm, norm_scaled, p) {
                push_zero(r, &mut zero_rows);
                continue;
            }
            if w != q {
                xdata.copy_within(q * n..(q + 1) * n, w * n);
                data.copy_within(q * n..(q + 1) * n, w * n);
            }
            // (C x) / ||C_r L^-T|| = (C x / ||C_r||) * x_to_v
            x_to_v.push(xnorm / norm_scaled);
            // 1 / ||row of C L^-T||, maps bounds and multipliers.
            out_to_ldp[r] = ldp_to_out.len();
            ldp_to_out.push(r);
            inv_norm.push(p / norm_scaled);
            w += 1;
        }
        xdata.truncate(w * n);
        data.truncate(w * n);
        if w < pre.len() {
            // A row of A left out after all must not mark wide columns.
            wide_cols.iter_mut().for_each(|c| *c = false);
            for (q, &(r, _, xnorm)) in pre.iter().filter(|e| out_to_ldp[e.0] != NONE).enumerate() {
                if r < m_a {
                    mark_wide(&xdata[q * n..(q + 1) * n], xnorm, &mut wide_cols);
                }
            }
        }
        order.truncate(w);
        // The in-place rebuild's row scratch: made by `keep_update_scratch`.
        let (srow, lrow, pre) = (Vec::new(), Vec::new(), Vec::new());
        let mt = ldp_to_out.len();
        let mrows = RowMatrix::from_row_major(mt, n, data).expect("sized above");
        let ldp_rows = mt;
        let xrows = RowMatrix::from_row_major(mt, n, xdata).expect("sized above");
        let zero_data =
            RowMatrix::from_row_major(zero_rows.len(), n, zero_data).expect("sized above");
        let mut map = LdpMap {
            m_a,
            has_bounds,
            l,
            linv: RowMatrix::zeros(0, 0),
            tri: Vec::new(),
            reg,
            xrows,
            x_to_v,
            xspans: Vec::new(),
            n_general: 0,
            xs: Slab::new(0.0, [mt; 5]),
            wide_cols,
            ldp_rows,
            ldp_to_out,
            out_to_ldp,
            inv_norm,
            zero_rows,
            zero_data,
            zero_scale,
            factoring,
            l_next: RowMatrix::zeros(0, 0),
            order,
            srow,
            lrow,
            pre,
        };
        map.refresh_row_data();
        Ok((map, mrows))
    }

    /// Allocate the spare `L` of [`LdpMap::refactor`] and the row scratch of
    /// [`LdpMap::remap_rows`] if they are not there yet (a solver built for
    /// one solve has none until an update).
    pub(super) fn keep_update_scratch(&mut self) {
        let n = self.l.rows();
        if self.l_next.rows() != n {
            self.l_next = RowMatrix::zeros(n, n);
        }
        self.srow.resize(n, 0.0);
        self.lrow.resize(n, 0.0);
        self.pre.resize(self.ldp_rows, 0.0);
        if n <= INVERSE_MAX_N && self.linv.rows() != n {
            self.linv = RowMatrix::zeros(n, n);
            self.tri.reserve_exact(n);
        }
        if self.xspans.is_empty() && self.n_general > 0 {
            self.refresh_spans();
        }
    }

    /// From now on, `p = L^-1 g` and `x = L^-T v` as products with `L^-1`
    /// (formed here, and again with each new `L`), if the room for it was
    /// kept ([`LdpMap::keep_update_scratch`]). Called by the first change
    /// of `g`: a solver's first solve has the bits of a solver built for
    /// one solve, and a sequence pays for the inverse once.
    pub(super) fn use_inverse(&mut self) {
        let n = self.l.rows();
        if self.tri.is_empty() && self.linv.rows() == n && n > 0 {
            invert_lower(&self.l, &mut self.linv);
            self.tri.resize(n, 0.0);
        }
    }

    /// Whether some row of the QP is left out of the LDP (zero, or not
    /// representable after scaling): its bounds are checked on their own.
    pub(super) fn has_rows_outside(&self) -> bool {
        !self.zero_rows.is_empty()
    }

    /// Number of LDP rows.
    pub(super) fn rows(&self) -> usize {
        self.ldp_rows
    }

    /// What follows from the LDP rows' scales: where the bounds' rows
    /// start, the x-space scales of `worst_row` (the wide columns are
    /// marked as the rows are normalised).
    fn refresh_row_data(&mut self) {
        let m_a = self.m_a;
        self.n_general = self.ldp_to_out.iter().filter(|&&r| r < m_a).count();
        if !self.xspans.is_empty() {
            self.refresh_spans();
        }
        let [_, _, xhn, xunit, xinv] = self.xs.parts_mut();
        for (i, &t) in self.x_to_v.iter().enumerate() {
            xhn[i] = 1.0 / t;
            xinv[i] = self.inv_norm[i] / t;
            xunit[i] = 1.0 / xinv[i];
        }
    }

    /// [`LdpMap::xspans`] of the current rows (no allocation once sized).
    fn refresh_spans(&mut self) {
        let (n, ng) = (self.xrows.cols(), self.n_general);
        self.xspans.resize(ng.div_ceil(4), 0);
        row_group_spans(&self.xrows.as_slice()[..ng * n], n, &mut self.xspans);
    }

    /// Factor a new `H` (checked and symmetrised by the caller) into the
    /// spare `L` and swap it in, no allocation; on an error the map is left
    /// as it was. The rows are stale until [`LdpMap::remap_rows`].
    pub(super) fn refactor(&mut self, h: &RowMatrix) -> Result<(), QpError> {
        self.keep_update_scratch();
        let reg = factor_hessian_into(h, &mut self.l_next, &mut self.factoring)?;
        std::mem::swap(&mut self.l, &mut self.l_next);
        self.reg = reg;
        if !self.tri.is_empty() {
            invert_lower(&self.l, &mut self.linv);
        }
        Ok(())
    }

    /// The LDP rows `m` of the current `L` and of `a` (the QP's `A`), in
    /// place, and what follows from them; false (part written) when a row
    /// would enter or leave the LDP: then the map must be built anew.
    pub(super) fn remap_rows(&mut self, a: &RowMatrix, m: &mut RowMatrix) -> bool {
        // The LDP rows are written in place: scaled into `xrows` (their
        // norms held in `inv_norm` meanwhile), then substituted together
        // into `m` (`forward_subst_rows_unit`, as in `new`, the norms into
        // `x_to_v`); a row kept out of the LDP is checked on its own.
        self.wide_cols.iter_mut().for_each(|w| *w = false);
        for r in 0..self.out_to_ldp.len() {
            let i = self.out_to_ldp[r];
            if i != NONE {
                match scaled_row(a, r, self.xrows.row_mut(i)) {
                    Some(p) => {
                        self.pre[i] = p;
                        let wide = (r < self.m_a).then_some(&mut self.wide_cols[..]);
                        self.inv_norm[i] = unit_x_row(self.xrows.row_mut(i), wide);
                    }
                    None => return false,
                }
            } else if let Some(p) = scaled_row(a, r, &mut self.srow) {
                if map_row(&self.l, &self.srow, p, &mut self.lrow) {
                    return false;
                }
            }
        }
        forward_subst_rows_unit(
            &self.l,
            self.xrows.as_slice(),
            m.as_mut_slice(),
            &mut self.x_to_v,
            &mut self.order,
            0,
        );
        for i in 0..m.rows() {
            let xnorm = self.inv_norm[i];
            let norm_scaled = self.x_to_v[i] * xnorm;
            if !scales_fit(xnorm, norm_scaled, self.pre[i]) {
                return false;
            }
            self.x_to_v[i] = xnorm / norm_scaled;
            self.inv_norm[i] = self.pre[i] / norm_scaled;
        }
        let n = self.l.rows();
        for (k, &r) in self.zero_rows.iter().enumerate() {
            self.zero_scale[k] = zero_row_into(a, r, &mut self.zero_data.row_mut(k)[..n]);
        }
        self.refresh_row_data();
        true
    }

    /// The bounds `lb_out`, `ub_out` of the QP's rows (output numbering)
    /// into the LDP's `lb`, `ub`, and into the x-space bounds of
    /// `worst_row`.
    pub(super) fn refresh_bounds(
        &mut self,
        lb_out: &[f64],
        ub_out: &[f64],
        lb: &mut [f64],
        ub: &mut [f64],
    ) {
        self.refresh_bounds_of(0..self.ldp_to_out.len(), lb_out, ub_out, lb, ub);
    }

    /// [`LdpMap::refresh_bounds`] for the rows of `A` alone (the LDP's
    /// first rows; the variable bounds' rows are left as they are).
    pub(super) fn refresh_row_bounds(
        &mut self,
        lb_out: &[f64],
        ub_out: &[f64],
        lb: &mut [f64],
        ub: &mut [f64],
    ) {
        self.refresh_bounds_of(0..self.n_general, lb_out, ub_out, lb, ub);
    }

    fn refresh_bounds_of(
        &mut self,
        rows: std::ops::Range<usize>,
        lb_out: &[f64],
        ub_out: &[f64],
        lb: &mut [f64],
        ub: &mut [f64],
    ) {
        // Two passes: the output rows' bounds gathered into `lb`, `ub`,
        // then each row scaled from there (contiguous: it vectorises).
        let rows = rows.start..rows.end.min(lb.len()).min(ub.len());
        for i in rows.clone() {
            let r = self.ldp_to_out[i];
            (lb[i], ub[i]) = (lb_out[r], ub_out[r]);
        }
        let (lb, ub) = (&mut lb[rows.clone()], &mut ub[rows.clone()]);
        let [xlo, xhi, _, _, xinv] = self.xs.parts_mut();
        let (inv, xinv) = (&self.inv_norm[rows.clone()], &xinv[rows.clone()]);
        let (xlo, xhi) = (&mut xlo[rows.clone()], &mut xhi[rows]);
        scale_bounds([lb, ub, xlo, xhi], inv, xinv);
    }

    /// A bound `b` of LDP row `i`'s output row, for its x-space row
    /// `xrows_i` (normalised in x-space).
    pub(super) fn x_bound(&self, i: usize, b: f64) -> f64 {
        scale_bound(b, self.xinv(i))
    }

    /// The bounds of LDP row `i`'s x-space row as [`LdpMap::x_bound`] gives
    /// them for the current bounds (kept by [`LdpMap::refresh_bounds`]).
    pub(super) fn x_bounds(&self, i: usize) -> (f64, f64) {
        (self.xs.get(XLO)[i], self.xs.get(XHI)[i])
    }

    /// The factor from the units of LDP row `i`'s output row to those of
    /// its x-space row: `inv_norm / x_to_v`.
    fn xinv(&self, i: usize) -> f64 {
        self.xs.get(XINV)[i]
    }

    /// The `H^-1` length `1 / x_to_v` of LDP row `i`'s x-space row (part
    /// of the rounding scale of the x-space checks).
    pub(super) fn xrow_hnorm(&self, i: usize) -> f64 {
        self.xs.get(XHN)[i]
    }

    /// A multiplier of LDP row `i` in the QP's units (its output row).
    pub(super) fn multiplier_out(&self, i: usize, lam: f64) -> f64 {
        lam * self.inv_norm[i]
    }

    /// A multiplier of LDP row `i`'s output row, in the QP's units, back
    /// in the LDP's.
    pub(super) fn multiplier_ldp(&self, i: usize, lam: f64) -> f64 {
        lam / self.inv_norm[i]
    }

    /// A weight `y` on LDP row `M_i` (the dual's ray weighs those) as the
    /// weight on its x-space row `xrows_i`: `y M_i v = (y x_to_v) xrows_i x`.
    pub(super) fn xrow_weight(&self, i: usize, y: f64) -> f64 {
        y * self.x_to_v[i]
    }

    /// `v = L'x`.
    pub(super) fn v_of_x(&self, x: &[f64], v: &mut [f64]) {
        lt_times(&self.l, x, v);
    }

    /// `x = L^-T v`, in place: `x = sum_i v_i (L^-1)_i` with the kept
    /// inverse (rows four at a time, [`lt_times`]), else by substitution.
    pub(super) fn x_of_v(&mut self, v: &mut [f64]) {
        if self.tri.is_empty() {
            back_subst_t(&self.l, v);
        } else {
            self.tri.copy_from_slice(v);
            lt_times(&self.linv, &self.tri, v);
            if !all_finite(v) {
                // The product's terms overflow where the substitution's
                // cancel (entries near the largest double): that decides.
                v.copy_from_slice(&self.tri);
                back_subst_t(&self.l, v);
            }
        }
    }

    /// `p = L^-1 g`, in place (the LDP's linear term of a cost `g`): the
    /// rows of the kept inverse times `g`, else by substitution.
    pub(super) fn p_of_g(&mut self, g: &mut [f64]) {
        if self.tri.is_empty() {
            forward_subst(&self.l, g);
        } else {
            self.tri.copy_from_slice(g);
            rows_dot_lower(self.linv.as_slice(), &self.tri, g);
            if !all_finite(g) {
                // As in `x_of_v`: a solver built afresh with this `g`
                // refuses it exactly when the substitution overflows.
                g.copy_from_slice(&self.tri);
                forward_subst(&self.l, g);
            }
        }
    }

    /// The LDP row values `s = M v` for `v = L'x`, from `x` directly
    /// (`O(n m)`): a bound's row reads its variable.
    pub(super) fn s_of_x(&self, x: &[f64], s: &mut [f64]) {
        for (i, s) in s.iter_mut().enumerate() {
            *s = if i < self.n_general {
                dot(self.xrows.row(i), x)
            } else {
                x[self.ldp_to_out[i] - self.m_a]
            } * self.x_to_v[i];
        }
    }

    /// LDP row `i`'s value `M_i v` for `v = L'x`, from `x` by its x-space
    /// row (`O(n)`).
    pub(super) fn row_s_of_x(&self, i: usize, x: &[f64]) -> f64 {
        dot(self.xrows.row(i), x) * self.x_to_v[i]
    }

    /// Whether a row of `A` has a wide entry (see [`WIDE_ROW_RATIO`]) on a
    /// variable with an infinite bound (`O(n)`: the entries are found at
    /// setup, the bounds may have changed since).
    pub(super) fn has_wide_entry(&self, lb_out: &[f64], ub_out: &[f64]) -> bool {
        self.wide_cols.iter().enumerate().any(|(j, &w)| {
            w && (!self.has_bounds
                || !lb_out[self.m_a + j].is_finite()
                || !ub_out[self.m_a + j].is_finite())
        })
    }

    /// Zero rows of `A` whose bounds exclude 0 make the problem infeasible.
    /// (Rows that are tiny but not zero, whose LDP row is not representable,
    /// are left to the certificate: feasible only at a huge `x`, they end in
    /// a numerical failure if the answer violates them.)
    pub(super) fn zero_rows_infeasible(&self, lb_out: &[f64], ub_out: &[f64], tol: f64) -> bool {
        self.zero_rows.iter().zip(&self.zero_scale).any(|(&r, &s)| {
            s == 0.0
                && (lb_out[r] > tol * (1.0 + lb_out[r].abs())
                    || ub_out[r] < -tol * (1.0 + ub_out[r].abs()))
        })
    }

    /// The most violated row at `x`, in x-space: `(output row, violation
    /// relative to its scale, violation in the units of the row)`. A row
    /// `a` with bound `b` is violated by `viol` relative to
    /// `||a||_{H^-1} + |b| + sum_j |a_j x_j|` (the rounding scale of `a x`
    /// and of the LDP row `L^-1 a`); NaN counts as infinitely violated.
    /// Rows violated by no more than `floor` times `||a||_{H^-1} + |b|`
    /// (so by no more than `floor` relative) are not judged: the answer is
    /// exact when its relative violation exceeds `floor`, and it exceeds
    /// `floor` exactly when some row's does (else it is at most `floor`,
    /// `0` when no row is judged). `lb_out`, `ub_out` are the QP's bounds
    /// (the zero rows' are read there). `O(n m)`, no allocation.
    pub(super) fn worst_row(
        &self,
        x: &[f64],
        lb_out: &[f64],
        ub_out: &[f64],
        floor: f64,
    ) -> (usize, f64, f64) {
        let mut worst = (NONE, 0.0f64, 0.0f64);
        let rows = self.scan_rows(x, floor);
        let (n, ng) = (x.len(), self.n_general);
        for i in 0..self.rows() {
            let t = if i < ng {
                dot(&rows.xrows[i * n..(i + 1) * n], x)
            } else {
                x[self.ldp_to_out[i] - self.m_a]
            };
            scan_one(&rows, i, t, i < ng, &mut worst);
        }
        self.judge_zero_rows(x, lb_out, ub_out, &mut worst);
        worst
    }

    /// [`LdpMap::worst_row`] in two passes over a buffer `t` (one entry
    /// per LDP row), for a finite `x`: the rows' x-space values `a x` (the
    /// rows of `A` four at a time, summed as `dot` sums them, each group
    /// over the columns where one of its rows is nonzero when
    /// [`LdpMap::xspans`] says which), then one pass without
    /// branches over all rows for any beyond the floor, which only then are
    /// looked for and judged, on `dot_and_abs`; the same answer as
    /// [`LdpMap::worst_row`]. With `to_s`, `t` then holds the start values
    /// `s_i = M_i v` (`v = L'x`).
    pub(super) fn worst_row_into(
        &self,
        x: &[f64],
        lb_out: &[f64],
        ub_out: &[f64],
        floor: f64,
        t: &mut [f64],
        to_s: bool,
    ) -> (usize, f64, f64) {
        let (n, mt, ng) = (x.len(), self.rows(), self.n_general);
        let t = &mut t[..mt];
        let general = &self.xrows.as_slice()[..ng * n];
        if self.xspans.is_empty() {
            rows_dot(general, x, 1.0, &mut t[..ng]);
        } else {
            rows_dot_spans(general, x, &self.xspans, &mut t[..ng]);
        }
        for i in ng..mt {
            t[i] = x[self.ldp_to_out[i] - self.m_a];
        }
        let (lo, hi, hn) = (
            &self.xs.get(XLO)[..mt],
            &self.xs.get(XHI)[..mt],
            &self.xs.get(XHN)[..mt],
        );
        let mut within = true;
        for i in 0..mt {
            // As `scan_one` tests it (NaN fails).
            let (flo, fhi) = (lo[i] - t[i], t[i] - hi[i]);
            within &=
                (flo <= floor * (hn[i] + lo[i].abs())) & (fhi <= floor * (hn[i] + hi[i].abs()));
        }
        let mut worst = (NONE, 0.0f64, 0.0f64);
        if !within {
            let rows = self.scan_rows(x, floor);
            for i in 0..mt {
                scan_one(&rows, i, t[i], i < ng, &mut worst);
            }
        }
        self.judge_zero_rows(x, lb_out, ub_out, &mut worst);
        if to_s {
            for (t, &f) in t.iter_mut().zip(&self.x_to_v) {
                *t *= f;
            }
        }
        worst
    }

    /// The LDP rows' data of a scan at `x` with floor `floor`.
    fn scan_rows<'a>(&'a self, x: &'a [f64], floor: f64) -> ScanRows<'a> {
        ScanRows {
            xrows: self.xrows.as_slice(),
            x,
            ldp_to_out: &self.ldp_to_out,
            xhn: self.xs.get(XHN),
            xlo: self.xs.get(XLO),
            xhi: self.xs.get(XHI),
            xunit: self.xs.get(XUNIT),
            floor,
        }
    }

    /// The rows kept out of the LDP, judged into `worst` (see
    /// [`LdpMap::worst_row`]).
    fn judge_zero_rows(
        &self,
        x: &[f64],
        lb_out: &[f64],
        ub_out: &[f64],
        worst: &mut (usize, f64, f64),
    ) {
        for (k, &r) in self.zero_rows.iter().enumerate() {
            let row = self.zero_data.row(k);
            let rs = self.zero_scale[k];
            // In units of the row scaled to largest entry 1.
            // A row that is exactly zero compares 0 with its bounds: judged,
            // like the loop's own start test, on the scale `1 + |b|` (a bound
            // of -2.8e-17 is 0 within any tolerance).
            let (lo, hi, unit, floor) = if rs > 0.0 {
                (lb_out[r] / rs, ub_out[r] / rs, rs, 0.0)
            } else {
                (lb_out[r], ub_out[r], 1.0, 1.0)
            };
            let (t, sabs) = dot_and_abs(row, x);
            judge(worst, r, t, sabs, floor, lo, hi, unit);
        }
    }
}

/// The LDP rows' data of one x-space scan ([`LdpMap::worst_row`]).
#[derive(Clone, Copy)]
struct ScanRows<'a> {
    xrows: &'a [f64],
    x: &'a [f64],
    ldp_to_out: &'a [usize],
    xhn: &'a [f64],
    xlo: &'a [f64],
    xhi: &'a [f64],
    xunit: &'a [f64],
    /// See [`LdpMap::worst_row`].
    floor: f64,
}

/// Row `r` (output numbering) at `t` with rounding scale `sabs`, its
/// `H^-1` length `hn`, bounds `lo`, `hi` (the row's x-space units) and the
/// factor `unit` back to its own units, into `worst` if it is the most
/// violated so far. Only a violation (or a NaN) can be the worst: the
/// scale and the division are paid for those rows alone.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn judge(
    worst: &mut (usize, f64, f64),
    r: usize,
    t: f64,
    sabs: f64,
    hn: f64,
    lo: f64,
    hi: f64,
    unit: f64,
) {
    for (viol, b) in [(lo - t, lo), (t - hi, hi)] {
        if viol <= 0.0 || !b.is_finite() {
            continue;
        }
        let scale = (hn + b.abs() + sabs).max(f64::MIN_POSITIVE);
        let rel = if viol.is_nan() || t.is_nan() {
            f64::INFINITY
        } else {
            viol / scale
        };
        if rel > worst.1 {
            *worst = (r, rel, viol * unit);
        }
    }
}

/// Row `i` of a scan at `t = a x` (x-space), judged on `dot_and_abs` if it
/// lies outside its bounds by more than the floor allows (or is NaN).
#[inline(always)]
fn scan_one(rows: &ScanRows<'_>, i: usize, t: f64, general: bool, worst: &mut (usize, f64, f64)) {
    let (lo, hi, hn) = (rows.xlo[i], rows.xhi[i], rows.xhn[i]);
    // Within `floor` of the scale's lower bound `hn + |b|` on both sides
    // (an infinite bound never counts): not judged.
    let (f, flo, fhi) = (rows.floor, lo - t, t - hi);
    if !(flo <= f * (hn + lo.abs()) && fhi <= f * (hn + hi.abs())) {
        let n = rows.x.len();
        let (t, sabs) = if general {
            dot_and_abs(&rows.xrows[i * n..(i + 1) * n], rows.x)
        } else {
            (t, t.abs())
        };
        judge(
            worst,
            rows.ldp_to_out[i],
            t,
            sabs,
            hn,
            lo,
            hi,
            rows.xunit[i],
        );
    }
}

/// Whether every entry is finite (no early exit: the test vectorises).
#[inline]
fn all_finite(v: &[f64]) -> bool {
    v.iter().fold(true, |a, x| a & x.is_finite())
}

/// `out += m' w` over the rows of `m` with a nonzero weight (a zero weight
/// adds nothing, not even the `0 * inf` of a huge row), in increasing
/// order, four rows per pass over `out` (the same bits as one [`axpy`]
/// per row).
pub(super) fn add_rows_t(m: &RowMatrix, w: &[f64], out: &mut [f64]) {
    let (mut idx, mut wv, mut k) = ([0usize; 4], [0.0f64; 4], 0);
    for (i, &w) in w.iter().enumerate() {
        if w != 0.0 {
            (idx[k], wv[k]) = (i, w);
            k += 1;
            if k == 4 {
                m.add_t_rows(&idx, &wv, out);
                k = 0;
            }
        }
    }
    for q in 0..k {
        axpy(wv[q], m.row(idx[q]), out);
    }
}

/// The loop's point `v = theta v0 - (1 - theta) p + M' mu` (the combination
/// the primal loop carries, see [`crate::active_set::PrimalCombination`])
/// into `v`, for the LDP rows `m` ([`super::dispatch::Backend::rows`]).
/// With `theta == 0` (after any full step) `v0` is not read.
pub(super) fn point(m: &RowMatrix, theta: f64, v0: &[f64], p: &[f64], mu: &[f64], v: &mut [f64]) {
    if theta == 0.0 {
        v.iter_mut().zip(p).for_each(|(v, p)| *v = -p);
    } else {
        for i in 0..v.len() {
            v[i] = theta * v0[i] - (1.0 - theta) * p[i];
        }
    }
    add_rows_t(m, mu, v);
}

/// Row `r` of `C = [A; I]` scaled by its largest entry into `out`, and
/// that factor; `None` for a row of `A` that is zero (or subnormal).
fn scaled_row(a: &RowMatrix, r: usize, out: &mut [f64]) -> Option<f64> {
    let m_a = a.rows();
    if r < m_a {
        let row = a.row(r);
        let p = top_scale(row)?;
        out.iter_mut().zip(row).for_each(|(o, x)| *o = x * p);
        Some(p)
    } else {
        out.iter_mut().for_each(|o| *o = 0.0);
        out[r - m_a] = 1.0;
        Some(1.0)
    }
}

/// The factor that scales `row` to largest magnitude 1, `None` for a zero
/// (or subnormal) row, which stays out of the LDP.
#[inline(always)]
fn top_scale(row: &[f64]) -> Option<f64> {
    let top = max_abs(row);
    if top < f64::MIN_POSITIVE {
        None
    } else {
        Some(1.0 / top)
    }
}

crate::avx2_dispatch! {
    /// The rows of `A` scaled to largest magnitude 1, then to unit length
    /// ([`unit_x_row`], wide columns marked), appended to `xdata`, with
    /// `(row, scale to largest magnitude 1, norm at that scale)` appended
    /// to `pre`; the zero (or subnormal) rows into `zero` instead.
    fn unit_rows_of_a(
        a: &RowMatrix,
        xdata: &mut Vec<f64>,
        pre: &mut Vec<(usize, f64, f64)>,
        wide: &mut [bool],
        zero: &mut Vec<usize>,
    ) {
        for r in 0..a.rows() {
            let row = a.row(r);
            let Some(p) = top_scale(row) else {
                zero.push(r);
                continue;
            };
            let k = xdata.len();
            xdata.extend(row.iter().map(|&x| x * p));
            pre.push((r, p, unit_x_row(&mut xdata[k..], Some(&mut *wide))));
        }
    }
}

/// A row `c` of `C` scaled to largest magnitude 1, to unit length in
/// place (by the reciprocal of its norm, which is in `[1, sqrt(n)]`);
/// returns that norm. With `wide`, the same pass marks the columns of
/// `c`'s wide entries (nonzero below [`WIDE_ROW_RATIO`] times its largest,
/// 1).
#[inline(always)]
fn unit_x_row(row: &mut [f64], wide: Option<&mut [bool]>) -> f64 {
    // Four lanes of the sum of squares; the wide entries counted first,
    // marked only if there are any.
    let (mut ss, mut count) = ([0.0f64; 4], 0usize);
    let chunks = row.chunks_exact(4);
    let rest = chunks.remainder();
    let is_wide = |x: f64| ((x != 0.0) & (x.abs() < WIDE_ROW_RATIO)) as usize;
    for c in chunks {
        for k in 0..4 {
            ss[k] += c[k] * c[k];
            count += is_wide(c[k]);
        }
    }
    for (k, &x) in rest.iter().enumerate() {
        ss[k] += x * x;
        count += is_wide(x);
    }
    if let (Some(wide), true) = (wide, count > 0) {
        for (&x, w) in row.iter().zip(wide) {
            *w |= is_wide(x) == 1;
        }
    }
    let xnorm = ((ss[0] + ss[1]) + (ss[2] + ss[3])).sqrt();
    if xnorm != 1.0 {
        let inv = 1.0 / xnorm;
        row.iter_mut().for_each(|x| *x *= inv);
    }
    xnorm
}

/// The wide columns of a unit-length row `row` of `A` whose norm scaled to
/// largest entry 1 was `xnorm` (as [`unit_x_row`] marks them).
fn mark_wide(row: &[f64], xnorm: f64, wide: &mut [bool]) {
    for (x, w) in row.iter().zip(wide) {
        *w |= (*x != 0.0) & ((x * xnorm).abs() < WIDE_ROW_RATIO);
    }
}

/// Whether a scaled row `c` of `C` (its scale `pre`) would enter the LDP:
/// its LDP row `L^-1 c` goes into `lrow`, and its norms must pass
/// [`scales_fit`] (a row of entries near `f64::MIN_POSITIVE`, say, does
/// not: such a row is left, like a zero row, to the start check and the
/// certificate). `n^2 / 2` flops.
fn map_row(l: &RowMatrix, row: &[f64], pre: f64, lrow: &mut [f64]) -> bool {
    lrow.copy_from_slice(row);
    forward_subst(l, lrow);
    let xnorm = dot(row, row).sqrt();
    // Rescaled by the largest entry, as the change of variable takes the
    // norm near the ends of the exponent range (`forward_subst_rows_unit`):
    // the same rows fit here as there.
    scales_fit(xnorm, norm2(lrow), pre)
}

/// Whether the scale factors between x-space, the LDP and the QP's units
/// of a row are representable: `xnorm = ||c||` of the row `c` of `C`
/// scaled to largest entry 1 (scale `pre`), `norm_scaled = ||L^-1 c||`.
fn scales_fit(xnorm: f64, norm_scaled: f64, pre: f64) -> bool {
    // `xnorm` is in [1, sqrt(n)] (the row's largest entry is 1): with the
    // other two factors within 1e+-150, every ratio is representable.
    let moderate = |v: f64| v > 1e-150 && v < 1e150;
    let representable = |v: f64| v > 0.0 && v.is_finite() && (1.0 / v).is_finite();
    (moderate(norm_scaled) && moderate(pre))
        || (norm_scaled > 0.0
            && norm_scaled.is_finite()
            && representable(xnorm / norm_scaled)
            && representable(pre / norm_scaled)
            && representable(pre / xnorm))
}

/// Row `r` of `C = [A; I]` kept out of the LDP, scaled to largest entry 1,
/// into `out`; returns the scale (0 for a row that is exactly zero or not
/// finite-scaled, whose entries are copied as they are).
fn zero_row_into(a: &RowMatrix, r: usize, out: &mut [f64]) -> f64 {
    let n = out.len();
    if r >= a.rows() {
        out[..n].iter_mut().for_each(|o| *o = 0.0);
        out[r - a.rows()] = 1.0;
        return 1.0;
    }
    let row = a.row(r);
    let s = max_abs(row);
    if s > 0.0 && s.is_finite() {
        out[..n].iter_mut().zip(row).for_each(|(o, x)| *o = x / s);
        s
    } else {
        out[..n].copy_from_slice(row);
        0.0
    }
}

crate::avx2_dispatch! {
    /// Each row's bounds (in `lb`, `ub`) into the LDP's units (`inv`, in
    /// place) and the x-space row's (`xinv`, into `xlo`, `xhi`), by
    /// [`scale_bound`]: a finite bound stays finite even if scaling would
    /// overflow. All slices of one length.
    fn scale_bounds(out: [&mut [f64]; 4], inv: &[f64], xinv: &[f64]) {
        let [lb, ub, xlo, xhi] = out;
        let n = lb.len();
        let (ub, xlo, xhi, inv, xinv) = (&mut ub[..n], &mut xlo[..n], &mut xhi[..n], &inv[..n], &xinv[..n]);
        for i in 0..n {
            let (lo, hi) = (lb[i], ub[i]);
            lb[i] = scale_bound(lo, inv[i]);
            ub[i] = scale_bound(hi, inv[i]);
            xlo[i] = scale_bound(lo, xinv[i]);
            xhi[i] = scale_bound(hi, xinv[i]);
        }
    }
}

/// A bound times a scale factor: an infinite bound stays as it is, a
/// finite one stays finite even if the product would overflow.
/// Written as selects (no branch), so that a pass of them vectorises.
#[inline(always)]
fn scale_bound(b: f64, inv: f64) -> f64 {
    let y = (b * inv).clamp(-f64::MAX, f64::MAX);
    if b.is_infinite() {
        b
    } else {
        y
    }
}

/// `inv <- L^-1` for the lower triangular `l` (both `n x n`, row-major;
/// zeros above the diagonal of `inv`), row by row: `(L^-1)_i = (e_i -
/// sum_{k < i} L_ik (L^-1)_k) / L_ii`, each row a sum of the rows before
/// it (vectorised) rather than a substitution per column.
fn invert_lower(l: &RowMatrix, inv: &mut RowMatrix) {
    let n = l.rows();
    for i in 0..n {
        let (done, rest) = inv.as_mut_slice().split_at_mut(i * n);
        let row = &mut rest[..n];
        row.iter_mut().for_each(|x| *x = 0.0);
        let li = l.row(i);
        for (k, &lik) in li[..i].iter().enumerate() {
            if lik != 0.0 {
                axpy(-lik, &done[k * n..k * n + k + 1], &mut row[..k + 1]);
            }
        }
        row[i] = 1.0;
        let d = 1.0 / li[i];
        row[..=i].iter_mut().for_each(|x| *x *= d);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_fits_here_as_in_the_change_of_variable() {
        // `L = diag(1e-160, 1)`: `L^-1 e_0` has the entry 1e160, whose
        // square overflows. The substitution of the change of variable
        // takes that row in (its norm rescaled); so does `map_row`.
        let l = RowMatrix::from_row_major(2, 2, vec![1e-160, 0.0, 0.0, 1.0]).unwrap();
        for row in [[1.0, 0.0], [1.0, 0.5], [0.0, 1.0]] {
            let mut data = vec![0.0; 2];
            let (mut norms, mut order) = (vec![0.0; 1], vec![0; 1]);
            crate::backend::forward_subst_rows_unit(&l, &row, &mut data, &mut norms, &mut order, 0);
            let xnorm = dot(&row, &row).sqrt();
            let want = scales_fit(xnorm, norms[0], 1.0);
            let mut lrow = vec![0.0; 2];
            assert_eq!(map_row(&l, &row, 1.0, &mut lrow), want, "{row:?}");
            assert!(want, "{row:?}: the LDP takes it");
        }
    }

    #[test]
    fn products_with_the_kept_inverse_match_the_substitutions() {
        // A seeded SPD `H` of n = 20 with a spread of scales; its map
        // without and with the inverse.
        let n = 20;
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let b: Vec<f64> = (0..n * n).map(|_| rnd()).collect();
        let mut h = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                let s: f64 = (0..n).map(|k| b[i * n + k] * b[j * n + k]).sum();
                h[i * n + j] = s + if i == j { 1e-3 * (1.0 + i as f64) } else { 0.0 };
            }
        }
        let h = RowMatrix::from_row_major(n, n, h).unwrap();
        let qp = QpProblem::new(h, vec![0.0; n]).unwrap();
        let (plain, _) = LdpMap::new(&qp).unwrap();
        let mut kept = plain.clone();
        kept.keep_update_scratch();
        kept.use_inverse();
        assert!(!kept.tri.is_empty(), "n = {n} keeps the inverse");
        // L L^-1 = I.
        for i in 0..n {
            for j in 0..n {
                let s: f64 = (0..n).map(|k| kept.l.row(i)[k] * kept.linv.row(k)[j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((s - want).abs() < 1e-10, "(L L^-1)[{i}, {j}] = {s}");
            }
        }
        let close = |a: &[f64], b: &[f64], what: &str| {
            let scale = max_abs(a);
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() <= 1e-12 * scale, "{what}: {x} against {y}");
            }
        };
        let mut plain = plain;
        for _ in 0..5 {
            let g: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let (mut a, mut b) = (g.clone(), g.clone());
            plain.p_of_g(&mut a);
            kept.p_of_g(&mut b);
            close(&a, &b, "p");
            let (mut a, mut b) = (g.clone(), g);
            plain.x_of_v(&mut a);
            kept.x_of_v(&mut b);
            close(&a, &b, "x");
        }
    }
}
