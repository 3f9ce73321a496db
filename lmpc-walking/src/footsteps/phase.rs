//! Offline precomputation per phase of the step cycle.
//!
//! Which samples stand on which variable foot depends on the tick only
//! through the horizon sample where the first variable foot starts (the
//! phase key, `0..=N`; [`super::model::pattern`]), so `H'`, `B` and
//! everything built from them repeat with the step cycle. Per phase, once:
//!
//! ```text
//! H' = L L'                  (Cholesky, nb x nb)
//! E  = B H'^-1               (nb x nb): unconstrained bases q_unc = f - E g
//! Gamma = B H'^-1 B' = E B'  (nb x nb): the Gram structure of the LDP
//! ```
//!
//! With `v = blockdiag(L, L)' x` the LDP rows are `M_r = [dx_r B_b L^-T,
//! dy_r B_b L^-T]` (`b = b_r`), so `M_r M_s' = (dx_r dx_s + dy_r dy_s)
//! Gamma[b_r, b_s]`: a tick picks its phase's `Gamma` and never factors.
//!
//! The unconstrained bases `q_unc = f - E g` are affine in the tick's data
//! (state `x`, reference velocities `V`, fixed centres `C`, the fixed foot
//! `F_-1` before the first variable one), per axis:
//!
//! ```text
//! q_unc = A_x x + A_v V + A_c C - F_-1 e_N          (e_N only with a variable foot)
//! A_x = [P_zs; 0] - E (alpha [P_vu' P_vs; 0] + beta S' P_zs)       (nb x 3)
//! A_v = alpha E [P_vu'; 0]                                        (nb x N)
//! A_c = -[I; 0] + beta E S'                                       (nb x N)
//! ```
//!
//! `C` is constant on each fixed support, so `A_c C` takes prefix sums of
//! the columns of `A_c` (`2 nb` flops per fixed support in the horizon).
//! Once the double support is over the reference turns at a constant rate,
//! `V_i = speed R(h_0) (cos(w T i), sin(w T i))`, so `A_v V` takes the two
//! columns `A_v cos`, `A_v sin` (`4 nb` flops per axis). A tick whose
//! horizon starts in the double support has a reference fixed by the
//! number of samples left before it turns (at most `N` distinct ones) and
//! its phase fixed by the same number, so its `A_v V` is precomputed per
//! such tick ([`FootCache::ds_velocity`], `nb` flops per axis online).

use std::sync::Arc;

use faer::linalg::solvers::DenseSolveCore;
use qp_core::RowMatrix;

use crate::model::Prediction;

use super::model::{dense, pattern, FootWeights, TickLayout, FIXED};
use super::schedule::Schedule;
use super::FootstepError;

/// What one phase of the cycle needs online.
#[derive(Debug, Clone)]
pub struct Phase {
    /// The phase key (horizon sample of the first variable foot's start, `N` if none).
    pub key: usize,
    /// Variable feet in this phase.
    pub k_var: usize,
    /// Variable foot of each sample, or [`FIXED`].
    pub foot_of_sample: Vec<usize>,
    /// `L`, lower Cholesky factor of `H'` (`nb x nb`).
    pub l: RowMatrix,
    /// `E = B H'^-1` (`nb x nb`).
    pub e: RowMatrix,
    /// `Gamma = B H'^-1 B'` (`nb x nb` row-major, symmetric), shared with the Gram source.
    pub gamma: Arc<[f64]>,
    /// `A_x'` (`3 x nb`): row `c` is the map of state component `c`.
    pub ax: RowMatrix,
    /// `A_v'` (`N x nb`): row `i` is column `i` of `A_v`.
    pub av: RowMatrix,
    /// `A_v cos(w T i)` and `A_v sin(w T i)` over `i` (`nb` each).
    pub av_turn: [Vec<f64>; 2],
    /// Prefix sums of the columns of `A_c` (`(N + 1) x nb`): row `j` is
    /// `sum_{i < j} A_c[:, i]`.
    pub ac_prefix: RowMatrix,
}

/// The phases of a schedule, indexed by key `0..=N`.
#[derive(Debug, Clone)]
pub struct PhaseTable {
    /// `nb = N + K_max`.
    pub nb: usize,
    /// One phase per key.
    pub phases: Vec<Phase>,
}

impl PhaseTable {
    /// Precompute every phase of `schedule` (`N + 1` of them, `O(nb^3)` each).
    ///
    /// # Errors
    ///
    /// [`FootstepError::BadParameter`] for weights out of range, and
    /// [`FootstepError::NotPositiveDefinite`] if a phase's `H'` has no
    /// Cholesky factor or a non-finite `Gamma`.
    pub fn new(
        schedule: &Schedule,
        pred: &Prediction,
        weights: &FootWeights,
    ) -> Result<Self, FootstepError> {
        weights.check()?;
        let n = schedule.horizon;
        let kmax = schedule.max_variable_feet();
        let nb = n + kmax;
        let mut phases = Vec::with_capacity(n + 1);
        let mut var_start = vec![n; kmax];
        for key in 0..=n {
            let mut foot_of_sample = vec![FIXED; n];
            let k_var = pattern(
                n,
                schedule.step_samples,
                key,
                &mut foot_of_sample,
                &mut var_start,
            );
            phases.push(Phase::new(
                schedule,
                pred,
                weights,
                key,
                k_var,
                foot_of_sample,
                kmax,
            )?);
        }
        Ok(PhaseTable { nb, phases })
    }

    /// The phase of `key`.
    #[inline]
    pub fn get(&self, key: usize) -> &Phase {
        &self.phases[key.min(self.phases.len() - 1)]
    }
}

impl Phase {
    #[allow(clippy::too_many_arguments)]
    fn new(
        schedule: &Schedule,
        pred: &Prediction,
        weights: &FootWeights,
        key: usize,
        k_var: usize,
        foot_of_sample: Vec<usize>,
        kmax: usize,
    ) -> Result<Self, FootstepError> {
        let h = dense::hessian(pred, weights, &foot_of_sample, k_var, kmax);
        let b = dense::bases(pred, &foot_of_sample, k_var, kmax);
        let nb = h.rows();
        let hf = faer::Mat::from_fn(nb, nb, |i, j| h.row(i)[j]);
        let bf = faer::Mat::from_fn(nb, nb, |i, j| b.row(i)[j]);
        let llt = hf
            .llt(faer::Side::Lower)
            .map_err(|_| FootstepError::NotPositiveDefinite { phase: key })?;
        let lf = llt.L();
        let ef = &bf * llt.inverse();
        let gf = &ef * bf.transpose();
        let l = matrix(nb, |i, j| if j <= i { lf[(i, j)] } else { 0.0 });
        let e = matrix(nb, |i, j| ef[(i, j)]);
        // Exactly symmetric: the Gram source reads row k as column k.
        let gamma: Vec<f64> = (0..nb * nb)
            .map(|x| {
                let (i, j) = (x / nb, x % nb);
                if j <= i {
                    gf[(i, j)]
                } else {
                    gf[(j, i)]
                }
            })
            .collect();
        // The affine maps of the unconstrained bases (module docs).
        let n = pred.n;
        let (wv, wz) = (weights.velocity, weights.zmp);
        let sf = faer::Mat::from_fn(n, nb, |i, j| {
            if j < n {
                pred.zu.row(i)[j]
            } else if foot_of_sample[i] == j - n {
                -1.0
            } else {
                0.0
            }
        });
        let vu = faer::Mat::from_fn(n, n, |i, j| pred.vu.row(i)[j]);
        let vs = faer::Mat::from_fn(n, 3, |i, j| pred.vs.row(i)[j]);
        let zs = faer::Mat::from_fn(n, 3, |i, j| pred.zs.row(i)[j]);
        // G_x = alpha [P_vu' P_vs; 0] + beta S' P_zs (nb x 3).
        let vtv = vu.transpose() * &vs;
        let stz = sf.transpose() * &zs;
        let gx = faer::Mat::from_fn(nb, 3, |i, j| {
            let v = if i < n { wv * vtv[(i, j)] } else { 0.0 };
            v + wz * stz[(i, j)]
        });
        let egx = &ef * &gx;
        let mut ax = RowMatrix::zeros(3, nb);
        for c in 0..3 {
            for b in 0..nb {
                let f = if b < n { pred.zs.row(b)[c] } else { 0.0 };
                ax.row_mut(c)[b] = f - egx[(b, c)];
            }
        }
        // A_v = alpha E [P_vu'; 0]: E[:, :N] P_vu'.
        let e_u = faer::Mat::from_fn(nb, n, |i, j| ef[(i, j)]);
        let avf = &e_u * vu.transpose();
        let mut av = RowMatrix::zeros(n, nb);
        for i in 0..n {
            for b in 0..nb {
                av.row_mut(i)[b] = wv * avf[(b, i)];
            }
        }
        let w_t = schedule.params.yaw_rate * schedule.period;
        let mut av_turn = [vec![0.0; nb], vec![0.0; nb]];
        for i in 0..n {
            let (sn, cs) = (w_t * i as f64).sin_cos();
            for b in 0..nb {
                av_turn[0][b] += cs * av.row(i)[b];
                av_turn[1][b] += sn * av.row(i)[b];
            }
        }
        // A_c = -[I; 0] + beta E S'.
        let esf = &ef * sf.transpose();
        let mut ac_prefix = RowMatrix::zeros(n + 1, nb);
        for i in 0..n {
            for b in 0..nb {
                let a = wz * esf[(b, i)] - if b == i { 1.0 } else { 0.0 };
                let v = ac_prefix.row(i)[b] + a;
                ac_prefix.row_mut(i + 1)[b] = v;
            }
        }
        let finite = gamma
            .iter()
            .chain(e.as_slice())
            .chain(ax.as_slice())
            .chain(av.as_slice())
            .chain(ac_prefix.as_slice())
            .all(|x| x.is_finite());
        if !finite {
            return Err(FootstepError::NotPositiveDefinite { phase: key });
        }
        Ok(Phase {
            key,
            k_var,
            foot_of_sample,
            l,
            e,
            gamma: gamma.into(),
            ax,
            av,
            av_turn,
            ac_prefix,
        })
    }
}

fn matrix(nb: usize, f: impl Fn(usize, usize) -> f64) -> RowMatrix {
    let mut m = RowMatrix::zeros(nb, nb);
    for i in 0..nb {
        for j in 0..nb {
            m.row_mut(i)[j] = f(i, j);
        }
    }
    m
}

/// [`FootCache::ds_velocity`]: per tick of the double support (by the
/// samples left before the reference turns), `A_v V` of its phase and its
/// reference (the layout's, [`TickLayout::fill`]).
fn ds_velocity(schedule: &Schedule, phases: &PhaseTable) -> RowMatrix {
    let (n, nb) = (schedule.horizon, phases.nb);
    let ds = schedule.ds_samples;
    let rows = n.min(ds.saturating_sub(1));
    let mut out = RowMatrix::zeros(rows, 2 * nb);
    let mut layout = TickLayout::new(schedule);
    let centers = schedule.initial_centers();
    for t in 1..=rows {
        if layout.fill(schedule, &centers, ds - 1 - t).is_err() {
            continue;
        }
        debug_assert_eq!(layout.first_turning, t);
        let phase = phases.get(layout.key);
        for ax in 0..2 {
            let row = &mut out.row_mut(t - 1)[ax * nb..(ax + 1) * nb];
            for i in 0..n {
                let v = layout.vref[ax][i];
                for (o, a) in row.iter_mut().zip(phase.av.row(i)) {
                    *o += v * a;
                }
            }
        }
    }
    out
}

/// Largest horizon of a footstep walk. The offline work is one phase per
/// horizon sample, each `O(nb^3)`, so `O(N^4)` in all: well under a second
/// at the default N = 75, some 3 s at N = 200 and 15 s at N = 300 on one
/// core.
pub const MAX_FOOTSTEP_HORIZON: usize = 300;

/// Everything computed offline for a footstep walk, shared by every solver
/// of a simulation: the cycle, the pendulum's prediction matrices, the
/// weights and the phases.
#[derive(Debug, Clone)]
pub struct FootCache {
    /// The step cycle.
    pub schedule: Schedule,
    /// The pendulum.
    pub lipm: crate::model::Lipm,
    /// Prediction matrices over the horizon.
    pub pred: Prediction,
    /// The cost weights.
    pub weights: FootWeights,
    /// The phases.
    pub phases: PhaseTable,
    /// `A_v V` of the ticks whose horizon starts in the double support: row
    /// `t - 1` for `t` samples before the reference turns (`t = 1 ..=
    /// min(N, ds - 1)`), `[x (nb); y (nb)]`.
    pub ds_velocity: RowMatrix,
}

impl FootCache {
    /// Precompute for `schedule`, pendulum `lipm` and `weights`.
    ///
    /// # Errors
    ///
    /// Those of [`PhaseTable::new`], [`FootstepError::BadParameter`] for a
    /// horizon beyond [`MAX_FOOTSTEP_HORIZON`], [`FootstepError::TooManyFeet`] for a
    /// cycle with more than [`super::MAX_FEET`] steps in one horizon, and
    /// [`FootstepError::Model`] for a pendulum the fixed-step cache refuses
    /// (the same ranges).
    pub fn new(
        schedule: Schedule,
        lipm: crate::model::Lipm,
        weights: FootWeights,
    ) -> Result<Self, FootstepError> {
        if schedule.horizon > MAX_FOOTSTEP_HORIZON {
            return Err(FootstepError::BadParameter {
                field: "horizon",
                value: schedule.horizon as f64,
            });
        }
        let feet = schedule.max_variable_feet();
        if feet > super::MAX_FEET {
            return Err(FootstepError::TooManyFeet { feet });
        }
        if lipm.period != schedule.period {
            return Err(FootstepError::BadParameter {
                field: "period",
                value: lipm.period,
            });
        }
        for (field, value, (lo, hi)) in [
            ("period", lipm.period, crate::cache::PERIOD_RANGE),
            ("height", lipm.height, crate::cache::HEIGHT_RANGE),
            ("gravity", lipm.gravity, crate::cache::GRAVITY_RANGE),
        ] {
            if !(lo <= value && value <= hi) {
                return Err(FootstepError::Model(
                    crate::cache::CacheError::BadPendulum { field, value },
                ));
            }
        }
        let pred = Prediction::new(&lipm, schedule.horizon);
        let phases = PhaseTable::new(&schedule, &pred, &weights)?;
        let ds_velocity = ds_velocity(&schedule, &phases);
        Ok(FootCache {
            schedule,
            lipm,
            pred,
            weights,
            phases,
            ds_velocity,
        })
    }

    /// Horizon `N`.
    pub fn n(&self) -> usize {
        self.schedule.horizon
    }
}
