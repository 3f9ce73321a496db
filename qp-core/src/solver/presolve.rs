//! The one presolve of a single solve ([`super::solve_qp`]): rows of `A`
//! that are exact copies or exact negations of another row are merged into
//! that row, as one double-sided row.
//!
//! Solvers that take `G x <= h` see a two-sided row `lb <= a x <= ub` as
//! the pair `a x <= ub`, `-a x <= -lb` (qpsolvers writes both, and many
//! test sets are stored that way): half the rows of such a QP are the other
//! half negated. The LDP carries double-sided rows natively, so the pair
//! becomes one row again, with bounds the intersection of the two (exact:
//! negating a bound is exact). Every pass of the setup and the solve then
//! reads half the rows. The answer is mapped back to the rows as given:
//! a bound held on a merged row is reported on the row that supplied it,
//! with that row's side and multiplier (`-lam` for a negated copy, so that
//! `H x + g = sum_i lam_i a_i` still holds over the listed rows), and a
//! Farkas certificate's weights likewise.
//!
//! Partners are looked for where the two layouts put them: the row just
//! before (`a, -a` interleaved) and the row half the rows before (`[A;
//! -A]`), compared entry by entry, so the search costs `O(m)` comparisons
//! that mostly stop at the first entry. Zero rows are left to the solver
//! (they never enter the LDP), and so is a pair whose bounds do not
//! intersect: the solver's infeasibility verdict and certificate on the two
//! rows stand as they are.

use crate::active_set::Side;
use crate::backend::RowMatrix;
use crate::problem::QpProblem;

use super::{ActiveConstraint, Solution};

/// Where a row of the merged problem came from, and how to map its answer
/// back.
pub(super) struct RowMerge {
    /// Rows of `A` as given.
    m: usize,
    /// Rows of the merged `A`.
    m_merged: usize,
    /// Per merged row: the given row its lower bound comes from, and the
    /// sign from the merged row to that row (`-1` for a negation, whose
    /// side is then the other one).
    lo_src: Vec<(usize, f64)>,
    /// The same for its upper bound.
    hi_src: Vec<(usize, f64)>,
}

/// Whether row `r` is `sign` times row `c`, entry by entry (zero entries of
/// either sign match).
fn same_row(a: &RowMatrix, r: usize, c: usize, sign: f64) -> bool {
    a.row(r).iter().zip(a.row(c)).all(|(&x, &y)| x == sign * y)
}

/// The merged problem and its map back, or `None` when no row pairs up.
pub(super) fn merge_opposite_rows(problem: &QpProblem) -> Option<(QpProblem, RowMerge)> {
    let (m, n) = (problem.m(), problem.n());
    if m < 2 || n == 0 {
        return None;
    }
    let a = &problem.a;
    let (lb, ub) = (&problem.lb, &problem.ub);
    // Made at the first pair: which rows are merged away, and per kept
    // row its bounds so far and their sources.
    let mut taken: Vec<bool> = Vec::new();
    let (mut lo, mut hi) = (Vec::new(), Vec::new());
    let (mut lo_src, mut hi_src) = (Vec::new(), Vec::new());
    for r in 1..m {
        for c in [r - 1, r.wrapping_sub(m / 2)] {
            // Only into a kept row (so every partner is one step from it).
            if c >= r || taken.get(c).copied().unwrap_or(false) {
                continue;
            }
            let sign = if same_row(a, r, c, -1.0) {
                -1.0
            } else if same_row(a, r, c, 1.0) {
                1.0
            } else {
                continue;
            };
            if a.row(r).iter().all(|&v| v == 0.0) {
                break;
            }
            // `a_r x in [l, u]` is `a_c x in [l, u]`, or `[-u, -l]` for a
            // negation (the sides swap).
            let (l, u) = if sign < 0.0 {
                (-ub[r], -lb[r])
            } else {
                (lb[r], ub[r])
            };
            let (cl, cu) = if taken.is_empty() {
                (lb[c], ub[c])
            } else {
                (lo[c], hi[c])
            };
            if cl.max(l) > cu.min(u) {
                continue;
            }
            if taken.is_empty() {
                taken = vec![false; m];
                (lo, hi) = (lb.clone(), ub.clone());
                lo_src = (0..m).map(|k| (k, 1.0)).collect();
                hi_src = lo_src.clone();
            }
            taken[r] = true;
            if l > lo[c] {
                lo[c] = l;
                lo_src[c] = (r, sign);
            }
            if u < hi[c] {
                hi[c] = u;
                hi_src[c] = (r, sign);
            }
            break;
        }
    }
    if taken.is_empty() {
        return None;
    }
    let kept: Vec<usize> = (0..m).filter(|&r| !taken[r]).collect();
    let m_merged = kept.len();
    let mut data = Vec::with_capacity(m_merged * n);
    for &r in &kept {
        data.extend_from_slice(a.row(r));
    }
    let merged = QpProblem {
        h: problem.h.clone(),
        g: problem.g.clone(),
        a: RowMatrix::from_row_major(m_merged, n, data).expect("sized above"),
        lb: kept.iter().map(|&r| lo[r]).collect(),
        ub: kept.iter().map(|&r| hi[r]).collect(),
        x_lb: problem.x_lb.clone(),
        x_ub: problem.x_ub.clone(),
    };
    let map = RowMerge {
        m,
        m_merged,
        lo_src: kept.iter().map(|&r| lo_src[r]).collect(),
        hi_src: kept.iter().map(|&r| hi_src[r]).collect(),
    };
    Some((merged, map))
}

impl RowMerge {
    /// A row of the merged problem in the given numbering (the variable
    /// bounds' rows follow the rows of `A` in both).
    fn bound_row(&self, row: usize) -> usize {
        row - self.m_merged + self.m
    }

    /// The source of merged row `i`'s bound on `side` (for `Equal`, the
    /// side the multiplier's sign says holds, when the two bounds come from
    /// different rows): given row, its side, the sign to it.
    fn source(&self, i: usize, side: Side, lam: f64) -> (usize, Side, f64) {
        // A negated row holds the merged row's lower bound at its upper
        // side, and the other way round.
        let lower =
            |(r, sign): (usize, f64)| (r, if sign < 0.0 { Side::Upper } else { Side::Lower }, sign);
        let upper =
            |(r, sign): (usize, f64)| (r, if sign < 0.0 { Side::Lower } else { Side::Upper }, sign);
        let (lo, hi) = (self.lo_src[i], self.hi_src[i]);
        match side {
            Side::Lower => lower(lo),
            Side::Upper => upper(hi),
            Side::Equal if lo.0 == hi.0 => (lo.0, Side::Equal, lo.1),
            Side::Equal if lam >= 0.0 => lower(lo),
            Side::Equal => upper(hi),
        }
    }

    /// The answer of the merged problem on the rows as given.
    pub(super) fn map_back(&self, sol: &mut Solution) {
        for a in sol.active.iter_mut() {
            if a.row >= self.m_merged {
                a.row = self.bound_row(a.row);
                continue;
            }
            let (row, side, sign) = self.source(a.row, a.side, a.multiplier);
            *a = ActiveConstraint {
                row,
                side,
                multiplier: sign * a.multiplier,
            };
        }
        for (row, y) in sol.certificate.iter_mut() {
            if *row >= self.m_merged {
                *row = self.bound_row(*row);
                continue;
            }
            // A positive weight uses the lower bound, a negative one the
            // upper: the row that supplied it, the weight times the sign.
            let side = if *y >= 0.0 { Side::Lower } else { Side::Upper };
            let (r, _, sign) = self.source(*row, side, *y);
            *row = r;
            *y *= sign;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let (merged, map) = merge_opposite_rows(&p).unwrap();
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
        let (merged, _) = merge_opposite_rows(&p).unwrap();
        // The copy is neither next to b nor half the rows after it: kept.
        assert_eq!(merged.m(), 3);
        // Crossed bounds (a x <= 1 and a x >= 2) and zero rows stay apart;
        // no pair, no merged problem.
        assert!(merge_opposite_rows(&qp(&[[1.0, 2.0], [-1.0, -2.0]], &[1.0, -2.0])).is_none());
        assert!(merge_opposite_rows(&qp(&[[0.0, 0.0], [0.0, 0.0]], &[1.0, 1.0])).is_none());
        assert!(merge_opposite_rows(&qp(&[[1.0, 2.0], [1.0, 2.5]], &[1.0, 1.0])).is_none());
    }
}
