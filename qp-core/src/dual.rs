//! Phase 1 by the dual active-set method of Goldfarb and Idnani (1983) on
//! the same LDP and the same range-space backend as the primal loop.
//!
//! Starting from the unconstrained minimiser `v = -p` (dual feasible,
//! `lam = 0`), the most violated row is added; on the way, working rows whose
//! multiplier would change sign leave. It needs no feasible start, ends at
//! the LDP's optimum, and proves infeasibility when a violated row can be
//! satisfied neither by a primal nor by a dual step. The primal loop then
//! confirms that point in one iteration (and is what every warm start and
//! every iteration-limited solve uses).
//!
//! An iteration (one step towards adding a row) costs what a primal one
//! does: `G[:, j]`, one solve of eq. 21's system and one `G[:, W] r`.

use crate::active_set::{bound, warm_side, Ldp, Side};
use crate::backend::RangeSpace;
use crate::scratch::Slab;

/// How the dual phase ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum DualStatus {
    /// Every row satisfied: the LDP optimum.
    Optimal,
    /// A violated row that no step can satisfy: no feasible point.
    Infeasible,
    /// The iteration guard or a numerical refusal stopped it: no verdict.
    Failed,
}

/// Buffers of [`DualWorkspace::f`].
pub(crate) const S: usize = 0;
const RHS: usize = 3;

/// Scratch of the dual phase, sized once.
#[derive(Debug, Clone)]
pub(crate) struct DualWorkspace {
    m: usize,
    /// Row values `s = c + G[:, W] lam` (buffer `S`), then the scratch
    /// `G[:, j]`, `z` (`m` each), `rhs` and `r` (`cap` each), in one
    /// allocation.
    pub(crate) f: Slab<f64, 5>,
    /// Multipliers of the working rows, in backend order.
    pub(crate) lam: Vec<f64>,
    pub(crate) sides: Vec<Side>,
    /// Per row: in the working set (buffer 0); its violation is rounding
    /// that no step can fix (buffer 1).
    flags: Slab<bool, 2>,
    /// Working set at the end, for the primal loop's warm start.
    pub(crate) warm: Vec<(usize, Side)>,
    /// After [`DualStatus::Infeasible`]: the dual ray that proved it, as
    /// `(row, weight)` pairs. With `y` these weights (zero elsewhere),
    /// `M'y = 0` up to the rounding of the dependence test, and `y` has
    /// the sign of each row's side (`> 0` at a lower bound, `< 0` at an
    /// upper), so that `sum_i y_i b_i > 0` over those sides contradicts
    /// `y' M v = 0`: a Farkas certificate, checked by the caller in x-space.
    pub(crate) ray: Vec<(usize, f64)>,
    /// The largest working set, and whether the buffers are sized
    /// ([`DualWorkspace::deferred`] leaves them to the first solve).
    cap: usize,
    sized: bool,
}

impl DualWorkspace {
    pub(crate) fn new(m: usize, cap: usize) -> Self {
        let mut dual = Self::deferred(m, cap);
        dual.size_buffers();
        dual
    }

    /// [`DualWorkspace::new`] with the buffers made by the first solve (a
    /// solver built for one solve, whose answer may need no phase 1).
    pub(crate) fn deferred(m: usize, cap: usize) -> Self {
        DualWorkspace {
            m,
            f: Slab::new(0.0, [0; 5]),
            lam: Vec::new(),
            sides: Vec::new(),
            flags: Slab::new(false, [0; 2]),
            warm: Vec::new(),
            ray: Vec::new(),
            cap,
            sized: false,
        }
    }

    fn size_buffers(&mut self) {
        if self.sized {
            return;
        }
        let (m, cap) = (self.m, self.cap);
        self.f = Slab::new(0.0, [m, m, m, cap, cap]);
        self.lam.reserve_exact(cap + 1);
        self.sides.reserve_exact(cap + 1);
        self.flags = Slab::new(false, [m, m]);
        self.warm.reserve_exact(cap);
        self.ray.reserve_exact(cap + 1);
        self.sized = true;
    }

    /// Solve the LDP from the minimiser on the rows of `warm` (from `v = -p`
    /// when it is empty). Warm rows that are dependent, duplicated or held
    /// at an infinite bound are skipped, and rows whose multiplier has the
    /// wrong sign there leave, most wrongly signed first, until the start is
    /// dual feasible. `tol` is the primal tolerance (relative to each
    /// bound's magnitude); `max_iter` guards against cycling.
    pub(crate) fn solve<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &mut B,
        ldp: &Ldp<'_>,
        warm: &[(usize, Side)],
        tol: f64,
        max_iter: usize,
    ) -> (DualStatus, usize) {
        let m = self.m;
        self.size_buffers();
        backend.clear();
        self.f.get_mut(S).copy_from_slice(ldp.c);
        self.lam.clear();
        self.sides.clear();
        self.flags.get_mut(0).iter_mut().for_each(|x| *x = false);
        self.flags.get_mut(1).iter_mut().for_each(|x| *x = false);
        self.warm.clear();
        self.ray.clear();
        let mut iterations = 0usize;
        if !warm.is_empty() {
            self.start_from(backend, ldp, warm);
        }
        let [s, gcol, z, rhs, rw] = self.f.parts_mut();
        let [in_w, skip] = self.flags.parts_mut();
        loop {
            // The most violated row not in W, by its distance in the LDP
            // (rows normalised): the row a dual active-set solver adds.
            // Scaled by its bound instead, a far row with a small bound
            // can win over the nearest, and the path takes more steps.
            let mut best = None;
            let mut best_viol = 0.0;
            for j in 0..m {
                if in_w[j] || skip[j] {
                    continue;
                }
                let (lo, hi, v) = (ldp.lb[j], ldp.ub[j], s[j]);
                let (viol, side) = if v < lo {
                    (lo - v, Side::Lower)
                } else if v > hi {
                    (v - hi, Side::Upper)
                } else {
                    continue;
                };
                let b = if side == Side::Lower { lo } else { hi };
                if viol <= tol * (1.0 + b.abs()) {
                    continue;
                }
                if viol > best_viol {
                    best_viol = viol;
                    best = Some((j, if lo == hi { Side::Equal } else { side }));
                }
            }
            let Some((j, side)) = best else {
                break;
            };
            // sigma: the sign of j's multiplier (+ at a lower bound).
            let b = if s[j] < ldp.lb[j] {
                ldp.lb[j]
            } else {
                ldp.ub[j]
            };
            let sigma = if s[j] < b { 1.0 } else { -1.0 };
            let mut lam_j = 0.0;
            loop {
                if iterations >= max_iter {
                    return (DualStatus::Failed, iterations);
                }
                iterations += 1;
                let k = backend.working_rows().len();
                // z = G[:, j] - G[:, W] r,  r = G_WW^-1 G[W, j]
                backend.gram_column(j, gcol);
                for (p, &w) in backend.working_rows().iter().enumerate() {
                    rhs[p] = gcol[w];
                }
                if k > 0 {
                    backend.solve(&rhs[..k], &mut rw[..k]);
                    backend.gram_times(&rw[..k], z);
                } else {
                    z.iter_mut().for_each(|x| *x = 0.0);
                }
                for i in 0..m {
                    z[i] = gcol[i] - z[i];
                }
                let gjj = gcol[j];
                let zj = z[j];
                // Primal step: s_j reaches b at t1, if j can join: the
                // factor itself decides (it is appended now, and taken out
                // again if a dual step comes first).
                let joined =
                    zj > 1e-12 * gjj && (backend.add(j).is_ok() || backend.add_relaxed(j).is_ok());
                let t1 = if joined {
                    ((b - s[j]) / (sigma * zj)).max(0.0)
                } else {
                    f64::INFINITY
                };
                // Dual step: a working multiplier reaches zero at t2.
                let mut t2 = f64::INFINITY;
                let mut leave = None;
                for p in 0..k {
                    let dl = -sigma * rw[p];
                    let t = match self.sides[p] {
                        Side::Lower if dl < 0.0 => (self.lam[p] / -dl).max(0.0),
                        Side::Upper if dl > 0.0 => (-self.lam[p] / dl).max(0.0),
                        _ => continue,
                    };
                    if t < t2 {
                        t2 = t;
                        leave = Some(p);
                    }
                }
                if t1.is_infinite() && t2.is_infinite() {
                    // j joined the factor with a step beyond the range of
                    // doubles (its `z_j` tiny against `b - s_j`): it
                    // leaves again, and the working set is the one the
                    // multipliers belong to.
                    if joined {
                        backend.remove(k);
                    }
                    // No step can satisfy j. A violation within rounding of
                    // the working rows (j dependent on them, as at a vertex
                    // of an ill-conditioned problem) is noise: j sits out.
                    let viol = (b - s[j]).abs();
                    if viol <= 1e-6 * (1.0 + b.abs()) {
                        skip[j] = true;
                        break;
                    }
                    // The ray: lam_j grows by sigma, the working
                    // multipliers by -sigma r, and no sign breaks.
                    self.ray.push((j, sigma));
                    for (p, &w) in backend.working_rows().iter().enumerate() {
                        self.ray.push((w, -sigma * rw[p]));
                    }
                    return (DualStatus::Infeasible, iterations);
                }
                let t = t1.min(t2);
                for i in 0..m {
                    s[i] += sigma * t * z[i];
                }
                for p in 0..k {
                    self.lam[p] -= sigma * t * rw[p];
                }
                lam_j += sigma * t;
                if t2 < t1 {
                    // Partial step: the row whose multiplier hit zero leaves.
                    if joined {
                        backend.remove(k);
                    }
                    let p = leave.expect("t2 finite");
                    let row = backend.working_rows()[p];
                    backend.remove(p);
                    self.lam.remove(p);
                    self.sides.remove(p);
                    in_w[row] = false;
                    continue;
                }
                // Full step: j, already appended, is at its bound.
                s[j] = b;
                self.lam.push(lam_j);
                self.sides.push(side);
                in_w[j] = true;
                break;
            }
        }
        for (p, &r) in backend.working_rows().iter().enumerate() {
            self.warm.push((r, self.sides[p]));
        }
        (DualStatus::Optimal, iterations)
    }

    /// The dual start on the rows of `warm`: factor them, then drop the
    /// most wrongly signed multiplier until every sign is right; the row
    /// values `s = c + G[:, W] lam` of that minimiser.
    fn start_from<B: RangeSpace + ?Sized>(
        &mut self,
        backend: &mut B,
        ldp: &Ldp<'_>,
        warm: &[(usize, Side)],
    ) {
        let [in_w, _] = self.flags.parts_mut();
        for &(row, side) in warm {
            if row >= self.m || in_w[row] {
                continue;
            }
            let Some(side) = warm_side(side, ldp.lb[row], ldp.ub[row]) else {
                continue;
            };
            if backend.add(row).is_ok() {
                in_w[row] = true;
                self.sides.push(side);
            }
        }
        let rhs = self.f.get_mut(RHS);
        loop {
            let k = self.sides.len();
            if k == 0 {
                return;
            }
            for (p, &r) in backend.working_rows().iter().enumerate() {
                rhs[p] = bound(ldp, r, self.sides[p]) - ldp.c[r];
            }
            self.lam.resize(k, 0.0);
            backend.solve(&rhs[..k], &mut self.lam[..k]);
            let mut worst = None;
            let mut worst_val = 0.0;
            for p in 0..k {
                let wrong = match self.sides[p] {
                    Side::Lower => -self.lam[p],
                    Side::Upper => self.lam[p],
                    Side::Equal => continue,
                };
                if wrong > worst_val {
                    worst_val = wrong;
                    worst = Some(p);
                }
            }
            let Some(p) = worst else {
                break;
            };
            let row = backend.working_rows()[p];
            backend.remove(p);
            self.sides.remove(p);
            in_w[row] = false;
        }
        let k = self.sides.len();
        let [s, _, z, _, _] = self.f.parts_mut();
        backend.gram_times(&self.lam[..k], z);
        for i in 0..self.m {
            s[i] = ldp.c[i] + z[i];
        }
        for (p, &r) in backend.working_rows().iter().enumerate() {
            s[r] = bound(ldp, r, self.sides[p]);
        }
    }
}
