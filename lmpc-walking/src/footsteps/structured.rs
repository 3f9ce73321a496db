//! The footstep MPC on the structured Gram source: qp-core's one loop
//! (`Workspace::solve` over `GramCholesky<WalkingGram>`), the phase's
//! `Gamma` switched in per tick, no factorisation online.
//!
//! # The LDP of a tick
//!
//! With the phase's `H' = L L'` ([`super::phase`]) and `v = blockdiag(L,
//! L)' x`, row `r` (base `b`, coefficients `(dx, dy)`) has the Gram entries
//! `(dx_r dx_s + dy_r dy_s) Gamma[b_r, b_s]`, which is exactly the walking
//! Gram source's identity with the bases in place of the samples: the
//! crate's [`WalkingGram`] serves it, `2 nb` rows, two per base. The loop
//! is handed absolute row values (the loop only uses differences of row
//! values and bounds): `c = D q_unc` with the unconstrained bases
//! `q_unc = f - E g`, bounds straight from the layout, and a start:
//!
//! * cold: every ZMP at its foot's centre, every new foot at the centre of
//!   its reachable region (the bounds' midpoints);
//! * warm: the previous answer's row values shifted one sample (ZMP bases)
//!   and, when a foot has landed, one foot (reach bases); the new last
//!   sample and a foot new to the horizon start at their centres. The rows
//!   are on positions relative to the feet, which the shift keeps, so the
//!   start is feasible whatever the state did (push included). The working
//!   set is shifted the same way, wrongly signed rows dropped.
//!
//! The answer's first sample and its feet come back from their row values
//! by each base's 2 x 2 rotation (the other bases are not needed online),
//! the feet by summing the reach bases, the first jerk from the first
//! sample's ZMP (one division).
//!
//! # Flops per tick (default `N = 75`, `K_max = 2`, `nb = 77`, `m = 154`)
//!
//! | step                                                       | flops                |
//! |------------------------------------------------------------|----------------------|
//! | rows and bounds: the window slides one sample ([`TickRows::fill`]), the new last sample's 2 rows and, when the feet change, the `2 K_max` reach rows written | `~10 K_max` writes |
//! | `q_unc` per axis: state `5 nb`, fixed centres `3 nb` per fixed support, reference `4 nb` (`nb` in the double support, [`FootCache::ds_velocity`]) | `~2 * 12 nb` |
//! | `c = D q_unc`, start row values (shifted, `O(K_max)` cold)  | `~3 m`               |
//! | per iteration of the loop (as the fixed-step one)           | `2 nb m_a + 1.5 m_a^2 + 8 m` |
//!
//! so about 2.3 kflop per tick besides the iterations (about 2 kflop each
//! at `m_a = 6`), plus the copy of the `2 m` row coefficients into the Gram
//! source. Nothing of size `nb x nb` is factored, formed or multiplied
//! online (`H'`, `L`, `E`, `Gamma` and the affine maps are the phase's).
//! No allocation after construction.

use std::sync::Arc;

use qp_core::active_set::{ActiveRow, Ldp, Settings, Side, Workspace};
use qp_core::backend::{GramCholesky, RangeSpace};

use crate::cache::{check_state, State};
use crate::gram::{d_times_z, WalkingGram};
use crate::tick::{shift_rows, SolveOptions, Start};

use super::model::{TickLayout, TickRows};
use super::phase::FootCache;
use super::{FootDiagnostics, FootTickOutput, FootTickSolver, FootstepError, MAX_FEET};

/// What the warm start carries from the previous tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Previous {
    tick: usize,
    first_var: usize,
    k_var: usize,
}

/// The footstep MPC on the structured Gram backend.
#[derive(Debug, Clone)]
pub struct FootstepMpc {
    cache: Arc<FootCache>,
    options: SolveOptions,
    settings: Settings,
    backend: GramCholesky<WalkingGram>,
    ws: Workspace,
    rows: TickRows,
    /// The phase whose `Gamma` the Gram source holds.
    gamma_key: usize,
    prev: Option<Previous>,
    qunc: [Vec<f64>; 2],
    c: Vec<f64>,
    s0: Vec<f64>,
    warm: Vec<(usize, Side)>,
    feet: [[f64; 2]; MAX_FEET],
}

impl FootstepMpc {
    /// Size every buffer once.
    pub fn new(cache: Arc<FootCache>, options: SolveOptions) -> Self {
        let rows = TickRows::new(&cache.schedule);
        let nb = rows.nb();
        let m = rows.m();
        let gamma_key = rows.key;
        let gamma = cache.phases.get(gamma_key).gamma.clone();
        let backend = GramCholesky::new(WalkingGram::shared(nb, gamma));
        let ws = Workspace::new(m, backend.capacity());
        FootstepMpc {
            options,
            settings: options.settings(),
            backend,
            ws,
            rows,
            gamma_key,
            prev: None,
            qunc: [vec![0.0; nb], vec![0.0; nb]],
            c: vec![0.0; m],
            s0: vec![0.0; m],
            warm: Vec::with_capacity(m),
            feet: [[0.0; 2]; MAX_FEET],
            cache,
        }
    }

    /// The options.
    pub fn options(&self) -> &SolveOptions {
        &self.options
    }

    /// The rows of the last solve (the full layout of a tick, per-sample
    /// data included, comes from [`TickLayout::fill`]).
    pub fn rows(&self) -> &TickRows {
        &self.rows
    }

    /// The LDP of the last solve in absolute row values: `(c, lb, ub, s0)`.
    pub fn ldp(&self) -> (&[f64], &[f64], &[f64], &[f64]) {
        (&self.c, self.rows.lo(), self.rows.hi(), &self.s0)
    }

    /// The loop's row values at the answer.
    pub fn row_values(&self) -> &[f64] {
        self.ws.row_values()
    }

    /// The final working set of the last solve, with multipliers.
    pub fn active(&self) -> &[ActiveRow] {
        self.ws.active()
    }

    /// The unconstrained bases `q_unc` of the last solve, per axis.
    pub fn unconstrained_bases(&self) -> [&[f64]; 2] {
        [&self.qunc[0], &self.qunc[1]]
    }

    /// The warm-start set of the last solve (after the shift).
    pub fn warm_set(&self) -> &[(usize, Side)] {
        &self.warm
    }

    /// The backend (tests compare its Gram entries with a dense rebuild).
    pub fn backend(&self) -> &GramCholesky<WalkingGram> {
        &self.backend
    }

    /// The shifted start of a warm tick: row values and working set from
    /// the previous answer (module docs); the rows not carried over start
    /// cold.
    fn shift(&mut self, prev: Previous) {
        let rows = &self.rows;
        let n = rows.n;
        let land = usize::from(rows.first_var == prev.first_var + 1);
        let sp = self.ws.row_values();
        self.s0[..2 * (n - 1)].copy_from_slice(&sp[2..2 * n]);
        for r in 2 * (n - 1)..2 * n {
            self.s0[r] = rows.cold_row(r);
        }
        for j in 0..rows.kmax {
            let src = j + land;
            let to = 2 * (n + j);
            if j < rows.k_var && src < prev.k_var {
                let from = 2 * (n + src);
                self.s0[to..to + 2].copy_from_slice(&sp[from..from + 2]);
            } else {
                for r in to..to + 2 {
                    self.s0[r] = rows.cold_row(r);
                }
            }
        }
        shift_working_set(self.ws.active(), n, rows.k_var, land == 1, &mut self.warm);
    }

    /// The unconstrained bases `q_unc = A_x x + A_v V + A_c C - F_-1 e_N`
    /// per axis from the phase's maps (`super::phase`): `O(nb)` per term.
    fn unconstrained(&mut self, centers: &[[f64; 2]], state: &State) {
        let cache = &*self.cache;
        let rows = &self.rows;
        let (n, nb) = (rows.n, rows.nb());
        let phase = cache.phases.get(rows.key);
        let speed = cache.schedule.params.speed;
        let turn = rows.turn_heading.map(|h| h.sin_cos());
        for ax in 0..2 {
            let q = &mut self.qunc[ax][..nb];
            affine3(
                q,
                [phase.ax.row(0), phase.ax.row(1), phase.ax.row(2)],
                &state[ax],
            );
            for &(first, end, sup) in &rows.fixed_segments {
                let c = centers[sup][ax];
                add_difference(q, c, phase.ac_prefix.row(end), phase.ac_prefix.row(first));
            }
            match turn {
                Some((s, c)) => {
                    // V_x = speed (c cos - s sin), V_y = speed (s cos + c sin).
                    let (kc, ks) = if ax == 0 {
                        (speed * c, -speed * s)
                    } else {
                        (speed * s, speed * c)
                    };
                    let [vc, vs] = &phase.av_turn;
                    add_two(q, kc, vc, ks, vs);
                }
                None => {
                    let t = rows.first_turning;
                    let v = &cache.ds_velocity.row(t - 1)[ax * nb..(ax + 1) * nb];
                    add_one(q, v);
                }
            }
            if rows.k_var > 0 {
                q[n] -= rows.prev_center[ax];
            }
        }
    }
}

qp_core::avx2_dispatch! {
    /// `q = a[0] x[0] + a[1] x[1] + a[2] x[2]` (baseline and AVX2 builds,
    /// the same operations).
    fn affine3(q: &mut [f64], a: [&[f64]; 3], x: &[f64; 3]) {
        let n = q.len();
        let (a0, a1, a2) = (&a[0][..n], &a[1][..n], &a[2][..n]);
        for (((q, a0), a1), a2) in q.iter_mut().zip(a0).zip(a1).zip(a2) {
            *q = a0 * x[0] + a1 * x[1] + a2 * x[2];
        }
    }
}

qp_core::avx2_dispatch! {
    /// `q += c (e - a)`.
    fn add_difference(q: &mut [f64], c: f64, e: &[f64], a: &[f64]) {
        let n = q.len();
        for ((q, e), a) in q.iter_mut().zip(&e[..n]).zip(&a[..n]) {
            *q += c * (e - a);
        }
    }
}

qp_core::avx2_dispatch! {
    /// `q += kc vc + ks vs`.
    fn add_two(q: &mut [f64], kc: f64, vc: &[f64], ks: f64, vs: &[f64]) {
        let n = q.len();
        for ((q, vc), vs) in q.iter_mut().zip(&vc[..n]).zip(&vs[..n]) {
            *q += kc * vc + ks * vs;
        }
    }
}

qp_core::avx2_dispatch! {
    /// `q += v`.
    fn add_one(q: &mut [f64], v: &[f64]) {
        for (q, v) in q.iter_mut().zip(v) {
            *q += v;
        }
    }
}

impl FootTickSolver for FootstepMpc {
    fn solve(
        &mut self,
        centers: &[[f64; 2]],
        tick: usize,
        state: &State,
    ) -> Result<FootTickOutput, FootstepError> {
        if let Err(e) = check_state(state) {
            self.reset();
            return Err(e.into());
        }
        if let Err(e) = self.rows.fill(&self.cache.schedule, centers, tick) {
            self.prev = None;
            return Err(e);
        }
        self.unconstrained(centers, state);
        let nb = self.rows.nb();
        d_times_z(
            nb,
            self.rows.dx(),
            self.rows.dy(),
            [&self.qunc[0], &self.qunc[1]],
            &mut self.c,
        );

        let warm = match self.prev {
            Some(p) if self.options.start == Start::Warm && p.tick + 1 == tick => Some(p),
            _ => None,
        };
        match warm {
            Some(p) => self.shift(p),
            None => {
                self.rows.cold_rows(&mut self.s0);
                self.warm.clear();
            }
        }
        let rows = &self.rows;
        let src = self.backend.source_mut();
        if self.gamma_key != rows.key {
            src.set_gamma(self.cache.phases.get(rows.key).gamma.clone());
            self.gamma_key = rows.key;
        }
        src.set_coefficients(rows.dx(), rows.dy());
        let ldp = Ldp {
            c: &self.c,
            lb: rows.lo(),
            ub: rows.hi(),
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
                self.prev = None;
                return Err(e.into());
            }
        };

        // The feet from the reach bases' rows, the first sample's ZMP from
        // its rows and its support's centre, the first jerk.
        let s = self.ws.row_values();
        rows.feet_from_rows(s, &mut self.feet);
        let q0 = rows.base_from_rows(s, 0);
        let centre = rows.center_of_first(&self.feet, centers);
        let cache = &*self.cache;
        let zs = cache.pred.zs.row(0);
        let zu00 = cache.pred.zu.row(0)[0];
        let mut jerk = [0.0; 2];
        for ax in 0..2 {
            let x = &state[ax];
            let z0 = q0[ax] + centre[ax];
            jerk[ax] = (z0 - (zs[0] * x[0] + zs[1] * x[1] + zs[2] * x[2])) / zu00;
        }
        let finite = jerk.iter().all(|j| j.is_finite())
            && self.feet[..rows.k_var]
                .iter()
                .flatten()
                .all(|v| v.is_finite());
        if !finite {
            self.prev = None;
            return Err(FootstepError::NonFinite);
        }
        self.prev = Some(Previous {
            tick,
            first_var: rows.first_var,
            k_var: rows.k_var,
        });
        Ok(FootTickOutput {
            jerk,
            feet: self.feet,
            k_var: rows.k_var,
            first_var: rows.first_var,
            lands: rows.k_var > 0 && rows.key == 0,
            iterations: outcome.iterations,
            active: self.ws.active().len(),
            status: outcome.status,
        })
    }

    fn reset(&mut self) {
        self.prev = None;
        self.warm.clear();
    }

    fn diagnose(
        &self,
        centers: &[[f64; 2]],
        tick: usize,
        state: &State,
        out: &mut FootDiagnostics,
    ) {
        let schedule = &self.cache.schedule;
        let mut layout = TickLayout::new(schedule);
        if layout.fill(schedule, centers, tick).is_err() {
            return;
        }
        point_from_rows(&self.cache, &layout, state, self.ws.row_values(), out);
        out.violation = layout.violation(self.ws.row_values());
        out.working_set.clear();
        out.working_set.extend_from_slice(self.ws.active());
    }

    fn boxed_clone(&self) -> Box<dyn FootTickSolver> {
        Box::new(self.clone())
    }
}

/// Shift the working set `active` of the previous tick one sample (ZMP
/// rows) and, when `land`, one foot (reach rows), for a tick of `k_var`
/// variable feet and horizon `n`: the rows of the sample that left and of
/// the foot that landed go, wrongly signed rows go, an equality is passed
/// on as the side its multiplier supports.
pub fn shift_working_set(
    active: &[ActiveRow],
    n: usize,
    k_var: usize,
    land: bool,
    out: &mut Vec<(usize, Side)>,
) {
    let land = usize::from(land);
    shift_rows(
        active,
        |r| {
            let (b, half) = (r / 2, r % 2);
            if b < n {
                b.checked_sub(1).map(|b| 2 * b + half)
            } else {
                let j = (b - n).checked_sub(land)?;
                (j < k_var).then_some(2 * (n + j) + half)
            }
        },
        out,
    );
}

/// The point of the row values `s` of `layout`'s LDP at `state`: bases,
/// feet, ZMP trajectory, and the jerks by forward substitution of
/// `P_zu U = Z - P_zs x_hat` (`O(N^2)`, untimed), into `out` (objective and
/// violation included).
pub fn point_from_rows(
    cache: &FootCache,
    layout: &TickLayout,
    state: &State,
    s: &[f64],
    out: &mut FootDiagnostics,
) {
    let n = layout.n;
    let nb = layout.nb();
    let mut q = [vec![0.0; nb], vec![0.0; nb]];
    let mut feet = [[0.0; 2]; MAX_FEET];
    {
        let [qx, qy] = &mut q;
        layout.bases_from_rows(s, [qx, qy]);
        layout.feet_from_bases([qx, qy], &mut feet);
    }
    out.feet.clear();
    out.feet.extend_from_slice(&feet[..layout.k_var]);
    for ax in 0..2 {
        out.zmp[ax].resize(n, 0.0);
        out.jerks[ax].resize(n, 0.0);
        for i in 0..n {
            out.zmp[ax][i] = q[ax][i] + layout.center_of_sample(i, &feet)[ax];
        }
        let x = &state[ax];
        for i in 0..n {
            let zs = cache.pred.zs.row(i);
            let zu = cache.pred.zu.row(i);
            let mut v = out.zmp[ax][i] - (zs[0] * x[0] + zs[1] * x[1] + zs[2] * x[2]);
            for j in 0..i {
                v -= zu[j] * out.jerks[ax][j];
            }
            out.jerks[ax][i] = v / zu[i];
        }
    }
    out.objective = super::dense::cost_of(cache, layout, state, &out.jerks, &out.feet);
    out.violation = layout.violation(s);
}
