//! The one presolve of a single solve ([`super::solve_qp`]), exact in
//! floating point: rows of `A` that restate a variable bound become that
//! bound, and rows that are exact copies or negations of another row are
//! merged into that row, as one double-sided row.
//!
//! Test sets often write simple bounds as rows (`x_j <= u` as the row
//! `e_j`) and, for solvers that take `G x <= h`, a two-sided row `lb <= a x
//! <= ub` as the pair `a x <= ub`, `-a x <= -lb` (qpsolvers writes both):
//! half the rows are the other half negated, and the bounds sit among the
//! rows. The LDP carries double-sided rows and simple bounds natively, so
//! each becomes what it states again:
//!
//! - A row with one nonzero `v = +-2^k` (`|k| <= 64`) states `x_j in
//!   [lb/v, ub/v]` (the ends swapped for `v < 0`; exact: dividing by a
//!   power of two is exact unless the quotient underflows, and such a row
//!   stays a row). It tightens `x_j`'s bounds when the QP has simple
//!   bounds, or when such rows bound every variable (otherwise the `n`
//!   bound rows would cost more than the rows they replace).
//! - A row that is `+-1` times the row just before it (`a, -a`
//!   interleaved) or the row half the rows before it (`[A; -A]`) merges
//!   into it, with bounds the intersection of the two (negating a bound is
//!   exact). A candidate must have the row's shape (first nonzero
//!   column, one nonzero or more), then the two are compared in one pass
//!   that stops at the first entry that tells them apart.
//!
//! Every pass of the setup and the solve then reads fewer rows. The answer
//! is mapped back to the rows as given: a bound held on a merged row or on
//! a tightened variable bound is reported on the row (or bound) that
//! supplied it, with that row's side and multiplier (`lam / v`, `-lam` for
//! a negated copy, so that `H x + g = sum_i lam_i a_i` still holds over the
//! listed rows), and a Farkas certificate's weights likewise. Zero rows
//! are left to the solver (they never enter the LDP), and so is a row whose
//! bounds do not intersect the bounds it would join: the solver's
//! infeasibility verdict and certificate on the two stand as they are.

use crate::active_set::Side;
use crate::backend::{row_shapes, RowMatrix};
use crate::problem::QpProblem;
use crate::scratch::filled;

use super::{ActiveConstraint, Solution};

/// Where each bound of the merged problem came from, and how to map its
/// answer back.
#[derive(Debug)]
pub(super) struct RowMerge {
    /// Rows of `A` as given.
    m: usize,
    /// Rows of the merged `A`.
    m_merged: usize,
    /// Per merged row (`0..m_merged`, then the variable bounds when the
    /// merged problem has them): the given row (output numbering) its
    /// lower bound comes from, and the scale from the merged row's
    /// multiplier to that row's (`-1` for a negation, `1 / v` for a bound
    /// stated by a row `v e_j`; a negative scale swaps the sides).
    lo_src: Vec<(usize, f64)>,
    /// The same for its upper bound.
    hi_src: Vec<(usize, f64)>,
}

/// `Some(sign)` when row `r` is `sign` times row `c` (`sign = +-1`), entry
/// by entry (zero entries of either sign match); `None` when not, or when
/// both are zero. Both rows have the shape `shape` ([`row_shapes`]): their
/// first nonzero entry is in column `shape / 2` (`n` for zero rows), and
/// the comparison starts there.
fn row_multiple(a: &RowMatrix, r: usize, c: usize, shape: usize) -> Option<f64> {
    let (x, y) = (a.row(r), a.row(c));
    let k = shape / 2;
    if k >= x.len() {
        return None;
    }
    let sign = if x[k] == y[k] {
        1.0
    } else if x[k] == -y[k] {
        -1.0
    } else {
        return None;
    };
    // Four entries at a time without a branch between them.
    let (xs, ys) = (&x[k + 1..], &y[k + 1..]);
    let mut xc = xs.chunks_exact(4);
    let mut yc = ys.chunks_exact(4);
    for (p, q) in (&mut xc).zip(&mut yc) {
        let same = (p[0] == sign * q[0])
            & (p[1] == sign * q[1])
            & (p[2] == sign * q[2])
            & (p[3] == sign * q[3]);
        if !same {
            return None;
        }
    }
    let same = xc
        .remainder()
        .iter()
        .zip(yc.remainder())
        .all(|(&p, &q)| p == sign * q);
    same.then_some(sign)
}

/// `(j, v)` when row `r` of `a`, of shape `shape` ([`row_shapes`]), is
/// `v e_j` with `v = +-2^k`, `|k| <= MAX_BOUND_EXPONENT` (a range that
/// leaves out zero, subnormals, infinities and NaN by their exponents).
fn bound_row(a: &RowMatrix, r: usize, shape: usize) -> Option<(usize, f64)> {
    let j = shape / 2;
    if shape % 2 == 1 || j >= a.cols() {
        return None;
    }
    let v = a.row(r)[j];
    const MANTISSA: u64 = (1 << 52) - 1;
    let k = ((v.to_bits() >> 52) & 0x7ff) as i64 - 1023;
    (v.to_bits() & MANTISSA == 0 && k.abs() <= MAX_BOUND_EXPONENT).then_some((j, v))
}

/// Rows `+-2^k e_j` become bounds only for `|k|` up to this: the bound's
/// multiplier maps back to the row's as `lam / v`, which a coefficient
/// near the ends of the exponent range would overflow or underflow (a
/// row `2^-1022 x = -5 2^-1022` has a multiplier of 1e309 where the bound
/// has 130). Such rows stay rows, as the solver takes them.
const MAX_BOUND_EXPONENT: i64 = 64;

/// `b / v` when it is exact (`v` a power of two; a quotient that
/// underflows is not), infinite bounds staying infinite.
fn exact_quotient(b: f64, v: f64) -> Option<f64> {
    let q = b / v;
    (b.is_infinite() || q * v == b).then_some(q)
}

/// Bounds and their sources as the presolve tightens them, for the merged
/// rows (`0..m`) and then the variable bounds.
struct Merging {
    /// Rows taken out of `A` (merged into another, or a variable bound).
    taken: Vec<bool>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    lo_src: Vec<(usize, f64)>,
    hi_src: Vec<(usize, f64)>,
}

impl Merging {
    fn new(problem: &QpProblem, with_bounds: bool) -> Self {
        let (m, n) = (problem.m(), problem.n());
        let nb = if with_bounds { n } else { 0 };
        let mut lo = Vec::with_capacity(m + nb);
        let mut hi = Vec::with_capacity(m + nb);
        lo.extend_from_slice(&problem.lb);
        hi.extend_from_slice(&problem.ub);
        if with_bounds {
            match (&problem.x_lb, &problem.x_ub) {
                (Some(l), Some(u)) => {
                    lo.extend_from_slice(l);
                    hi.extend_from_slice(u);
                }
                _ => {
                    lo.resize(m + n, f64::NEG_INFINITY);
                    hi.resize(m + n, f64::INFINITY);
                }
            }
        }
        let lo_src: Vec<(usize, f64)> = (0..m + nb).map(|k| (k, 1.0)).collect();
        Merging {
            taken: filled(false, m),
            lo,
            hi,
            hi_src: lo_src.clone(),
            lo_src,
        }
    }

    /// Join `[l, u]`, stated by given row `r` with multiplier scale
    /// `scale`, into entry `c`; false (nothing changed) when the two do
    /// not intersect.
    fn join(&mut self, c: usize, r: usize, scale: f64, l: f64, u: f64) -> bool {
        if self.lo[c].max(l) > self.hi[c].min(u) {
            return false;
        }
        self.taken[r] = true;
        if l > self.lo[c] {
            self.lo[c] = l;
            self.lo_src[c] = (r, scale);
        }
        if u < self.hi[c] {
            self.hi[c] = u;
            self.hi_src[c] = (r, scale);
        }
        true
    }
}

/// The merged problem and its map back, or `None` when no row merges.
pub(super) fn merge_rows(problem: &QpProblem) -> Option<(QpProblem, RowMerge)> {
    let (m, n) = (problem.m(), problem.n());
    if m == 0 || n == 0 {
        return None;
    }
    let a = &problem.a;
    let (lb, ub) = (&problem.lb, &problem.ub);
    // Rows that state a variable bound, and whether they are taken as
    // bounds (see the module docs).
    let shapes = row_shapes(a);
    // Counted first, then collected into room for all (collected from
    // the filter, the list grows by doubling: six allocations for a
    // hundred rows of bounds; none when there are none).
    let single = |r: usize| bound_row(a, r, shapes[r]).map(|(j, v)| (r, j, v));
    let count = (0..m).filter(|&r| single(r).is_some()).count();
    let mut singles: Vec<(usize, usize, f64)> = Vec::with_capacity(count);
    singles.extend((0..m).filter_map(single));
    let to_bounds = !singles.is_empty()
        && (problem.has_bounds() || {
            let mut covered = filled(false, n);
            singles.iter().for_each(|&(_, j, _)| covered[j] = true);
            covered.iter().all(|&c| c)
        });
    let mut work: Option<Merging> = None;
    if to_bounds {
        let w = work.get_or_insert_with(|| Merging::new(problem, true));
        for &(r, j, v) in &singles {
            let (Some(p), Some(q)) = (exact_quotient(lb[r], v), exact_quotient(ub[r], v)) else {
                continue;
            };
            let (l, u) = if v > 0.0 { (p, q) } else { (q, p) };
            w.join(m + j, r, 1.0 / v, l, u);
        }
    }
    for r in 1..m {
        if work.as_ref().is_some_and(|w| w.taken[r]) {
            continue;
        }
        for c in [r - 1, r.wrapping_sub(m / 2)] {
            // Only into a kept row (so every partner is one step from it).
            if c >= r || shapes[c] != shapes[r] || work.as_ref().is_some_and(|w| w.taken[c]) {
                continue;
            }
            let Some(sign) = row_multiple(a, r, c, shapes[r]) else {
                continue;
            };
            // `a_r x in [l, u]` is `a_c x in [l, u]`, or `[-u, -l]` for a
            // negation (the sides swap).
            let (l, u) = if sign < 0.0 {
                (-ub[r], -lb[r])
            } else {
                (lb[r], ub[r])
            };
            let w = work.get_or_insert_with(|| Merging::new(problem, to_bounds));
            if w.join(c, r, sign, l, u) {
                break;
            }
        }
    }
    let mut w = work?;
    if !w.taken.iter().any(|&t| t) {
        return None;
    }
    // The kept rows moved up in place over the taken ones, the variable
    // bounds (if any) after them: bounds and sources are then the merged
    // problem's as they stand.
    let m_merged = w.taken.iter().filter(|&&t| !t).count();
    let mut data = Vec::with_capacity(m_merged * n);
    let mut k = 0;
    for r in 0..m {
        if !w.taken[r] {
            data.extend_from_slice(a.row(r));
            w.lo[k] = w.lo[r];
            w.hi[k] = w.hi[r];
            w.lo_src[k] = w.lo_src[r];
            w.hi_src[k] = w.hi_src[r];
            k += 1;
        }
    }
    let tail = w.lo.len();
    w.lo.copy_within(m..tail, k);
    w.hi.copy_within(m..tail, k);
    w.lo_src.copy_within(m..tail, k);
    w.hi_src.copy_within(m..tail, k);
    let len = k + tail - m;
    w.lo.truncate(len);
    w.hi.truncate(len);
    w.lo_src.truncate(len);
    w.hi_src.truncate(len);
    // Bounds tightened by rows, or the QP's own.
    let (x_lb, x_ub) = if tail > m {
        (Some(w.lo.split_off(k)), Some(w.hi.split_off(k)))
    } else {
        (problem.x_lb.clone(), problem.x_ub.clone())
    };
    let merged = QpProblem {
        h: problem.h.clone(),
        g: problem.g.clone(),
        a: RowMatrix::from_row_major(m_merged, n, data).expect("sized above"),
        lb: w.lo,
        ub: w.hi,
        x_lb,
        x_ub,
    };
    let map = RowMerge {
        m,
        m_merged,
        lo_src: w.lo_src,
        hi_src: w.hi_src,
    };
    Some((merged, map))
}

impl RowMerge {
    /// The source of merged row `i`'s bound on `side` (for `Equal`, the
    /// side the multiplier's sign says holds, when the two bounds come from
    /// different rows): given row, its side, the scale to its multiplier.
    fn source(&self, i: usize, side: Side, lam: f64) -> (usize, Side, f64) {
        // A negative scale (a negated row, a bound stated by `v e_j` with
        // `v < 0`) holds the merged row's lower bound at its upper side,
        // and the other way round.
        let lower = |(r, s): (usize, f64)| (r, if s < 0.0 { Side::Upper } else { Side::Lower }, s);
        let upper = |(r, s): (usize, f64)| (r, if s < 0.0 { Side::Lower } else { Side::Upper }, s);
        let (lo, hi) = (self.lo_src[i], self.hi_src[i]);
        match side {
            Side::Lower => lower(lo),
            Side::Upper => upper(hi),
            Side::Equal if lo.0 == hi.0 => (lo.0, Side::Equal, lo.1),
            Side::Equal if lam >= 0.0 => lower(lo),
            Side::Equal => upper(hi),
        }
    }

    /// A merged row's index in the given numbering when it has no source
    /// of its own (a variable bound the merged problem carries only
    /// because it has simple bounds: the given problem has them too).
    fn shifted(&self, row: usize) -> usize {
        row - self.m_merged + self.m
    }

    /// The answer of the merged problem on the rows as given. Every
    /// multiplier and weight maps exactly (scales are powers of two within
    /// [`MAX_BOUND_EXPONENT`]) unless it is beyond double precision in the
    /// given rows' units: then the answer is [`crate::Status::NumericalFailure`],
    /// as the certificate of the unmerged solve would make it.
    pub(super) fn map_back(&self, sol: &mut Solution) {
        self.map_rows(sol);
        let finite = sol.active.iter().all(|a| a.multiplier.is_finite())
            && sol.certificate.iter().all(|(_, y)| y.is_finite());
        if !finite {
            sol.discard_as_failure();
            sol.certificate.clear();
        }
    }

    /// [`RowMerge::map_back`]'s renumbering and scaling.
    fn map_rows(&self, sol: &mut Solution) {
        for a in sol.active.iter_mut() {
            if a.row >= self.lo_src.len() {
                a.row = self.shifted(a.row);
                continue;
            }
            let (row, side, scale) = self.source(a.row, a.side, a.multiplier);
            *a = ActiveConstraint {
                row,
                side,
                multiplier: scale * a.multiplier,
            };
        }
        for (row, y) in sol.certificate.iter_mut() {
            if *row >= self.lo_src.len() {
                *row = self.shifted(*row);
                continue;
            }
            // A positive weight uses the lower bound, a negative one the
            // upper: the row that supplied it, the weight times the scale.
            let side = if *y >= 0.0 { Side::Lower } else { Side::Upper };
            let (r, _, scale) = self.source(*row, side, *y);
            *row = r;
            *y *= scale;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::active_set::Status;

    fn qp(rows: &[[f64; 2]], ub: &[f64]) -> QpProblem {
        let h = RowMatrix::from_row_major(2, 2, vec![1.0, 0.0, 0.0, 1.0]).unwrap();
        let m = rows.len();
        let a = RowMatrix::from_row_major(m, 2, rows.concat()).unwrap();
        QpProblem::new(h, vec![1.0, -1.0])
            .unwrap()
            .with_constraints(a, vec![f64::NEG_INFINITY; m], ub.to_vec())
            .unwrap()
    }

    #[test]
    fn pairs_found_in_both_layouts() {
        // Interleaved: a, -a, b, -b.
        let p = qp(
            &[[1.0, 2.0], [-1.0, -2.0], [0.0, 3.0], [-0.0, -3.0]],
            &[1.0, 1.0, 2.0, 1.0],
        );
        let (merged, map) = merge_rows(&p).unwrap();
        assert_eq!(merged.m(), 2);
        assert_eq!(
            (merged.lb.clone(), merged.ub.clone()),
            (vec![-1.0, -1.0], vec![1.0, 2.0])
        );
        assert_eq!(map.lo_src[0], (1, -1.0));
        assert_eq!(map.hi_src[1], (2, 1.0));
        assert_eq!(map.source(0, Side::Lower, 0.0), (1, Side::Upper, -1.0));
        assert_eq!(map.source(1, Side::Upper, 0.0), (2, Side::Upper, 1.0));
        // Stacked: a, b, -a, -b, and an exact copy of b with a tighter bound.
        let p = qp(
            &[
                [1.0, 2.0],
                [0.0, 3.0],
                [-1.0, -2.0],
                [-0.0, -3.0],
                [0.0, 3.0],
            ],
            &[1.0, 2.0, 1.0, 1.0, 1.5],
        );
        let (merged, _) = merge_rows(&p).unwrap();
        // The copy is neither next to b nor half the rows after it: kept.
        assert_eq!(merged.m(), 3);
        // Crossed bounds (a x <= 1 and a x >= 2) and zero rows stay apart;
        // no pair, no merged problem.
        assert!(merge_rows(&qp(&[[1.0, 2.0], [-1.0, -2.0]], &[1.0, -2.0])).is_none());
        assert!(merge_rows(&qp(&[[0.0, 0.0], [0.0, 0.0]], &[1.0, 1.0])).is_none());
        assert!(merge_rows(&qp(&[[1.0, 2.0], [1.0, 2.5]], &[1.0, 1.0])).is_none());
    }

    #[test]
    fn rows_that_state_bounds_become_bounds() {
        let inf = f64::INFINITY;
        let with = |rows: &[[f64; 2]], lb: &[f64], ub: &[f64], bounds: bool| {
            let h = RowMatrix::from_row_major(2, 2, vec![1.0, 0.0, 0.0, 1.0]).unwrap();
            let a = RowMatrix::from_row_major(rows.len(), 2, rows.concat()).unwrap();
            let p = QpProblem::new(h, vec![1.0, -1.0])
                .unwrap()
                .with_constraints(a, lb.to_vec(), ub.to_vec())
                .unwrap();
            if bounds {
                p.with_bounds(Some(vec![-1.0; 2]), Some(vec![1.0; 2]))
                    .unwrap()
            } else {
                p
            }
        };
        // 2 x0 <= 1; -x1 <= 0.25; 3 x0 <= 1 (not a power of two: a row);
        // 0.5 x1 <= 2 (looser than x1 <= 1); x0 >= 5 (crosses x0 <= 0.5:
        // left to the solver's verdict).
        let rows = [[2.0, 0.0], [0.0, -1.0], [3.0, 0.0], [0.0, 0.5], [1.0, 0.0]];
        let p = with(
            &rows,
            &[-inf, -inf, -inf, -inf, 5.0],
            &[1.0, 0.25, 1.0, 2.0, inf],
            true,
        );
        let (merged, map) = merge_rows(&p).unwrap();
        assert_eq!(merged.m(), 2);
        assert_eq!(merged.a.row(0), &[3.0, 0.0]);
        assert_eq!(merged.x_lb, Some(vec![-1.0, -0.25]));
        assert_eq!(merged.x_ub, Some(vec![0.5, 1.0]));
        // Bound rows of the merged problem are 2 (x0) and 3 (x1); of the
        // given one, 5 and 6.
        assert_eq!(map.source(2, Side::Upper, -1.0), (0, Side::Upper, 0.5));
        assert_eq!(map.source(3, Side::Lower, 1.0), (1, Side::Upper, -1.0));
        assert_eq!(map.source(3, Side::Upper, -1.0), (6, Side::Upper, 1.0));
        assert_eq!(map.source(2, Side::Lower, 1.0), (5, Side::Lower, 1.0));
        // Without simple bounds, rows bounding only some variables stay
        // rows; rows bounding all of them become the bounds.
        assert!(merge_rows(&with(&[[1.0, 0.0]], &[-1.0], &[1.0], false)).is_none());
        let p = with(
            &[[0.0, -4.0], [1.0, 0.0]],
            &[-1.0, -inf],
            &[1.0, 2.0],
            false,
        );
        let (merged, map) = merge_rows(&p).unwrap();
        assert_eq!(merged.m(), 0);
        assert_eq!(merged.x_lb, Some(vec![-inf, -0.25]));
        assert_eq!(merged.x_ub, Some(vec![2.0, 0.25]));
        assert_eq!(map.source(1, Side::Upper, -1.0), (0, Side::Lower, -0.25));
        // An exact quotient only: 2^-1074 / 2 underflows.
        assert_eq!(exact_quotient(f64::from_bits(1), 2.0), None);
        assert_eq!(exact_quotient(-inf, -0.5), Some(inf));
        // Shapes: one nonzero at column 1; dense; zero.
        let rows = vec![0.0, -0.25, 0.0, 1.0, 0.0, 1e-300, 0.0, 0.0, 0.0];
        let rows = RowMatrix::from_row_major(3, 3, rows).unwrap();
        let shapes = row_shapes(&rows);
        assert_eq!(shapes, vec![2, 1, 6]);
        assert_eq!(bound_row(&rows, 0, shapes[0]), Some((1, -0.25)));
        assert_eq!(bound_row(&rows, 1, shapes[1]), None);
        assert_eq!(bound_row(&rows, 2, shapes[2]), None);
        // Powers of two within 2^+-64 only.
        for (v, want) in [
            (2f64.powi(64), true),
            (2f64.powi(65), false),
            (2f64.powi(-1022), false),
        ] {
            let rows = RowMatrix::from_row_major(1, 1, vec![v]).unwrap();
            assert_eq!(
                bound_row(&rows, 0, row_shapes(&rows)[0]).is_some(),
                want,
                "{v:e}"
            );
        }
        // A multiplier beyond double precision in the given row's units is
        // a numerical failure, not an infinite multiplier.
        let map = RowMerge {
            m: 1,
            m_merged: 0,
            lo_src: vec![(0, 2f64.powi(64))],
            hi_src: vec![(0, 2f64.powi(64))],
        };
        let mut sol = Solution {
            status: Status::Optimal,
            x: vec![1.0],
            objective: 0.0,
            iterations: 1,
            phase1_iterations: 0,
            active: vec![ActiveConstraint {
                row: 0,
                side: Side::Lower,
                multiplier: 1e300,
            }],
            start: super::super::Start::Cold,
            certificate: Vec::new(),
        };
        map.map_back(&mut sol);
        assert_eq!(sol.status, Status::NumericalFailure);
        assert!(sol.x.is_empty() && sol.active.is_empty());
        // 3 is not a power of two.
        let rows = RowMatrix::from_row_major(1, 2, vec![0.0, 3.0]).unwrap();
        assert_eq!(bound_row(&rows, 0, row_shapes(&rows)[0]), None);
    }
}
