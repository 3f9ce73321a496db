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

use std::sync::Arc;

use faer::linalg::solvers::DenseSolveCore;
use qp_core::RowMatrix;

use crate::model::Prediction;

use super::model::{dense, pattern, FootWeights, FIXED};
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
            phases.push(Phase::new(pred, weights, key, k_var, foot_of_sample, kmax)?);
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
    fn new(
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
        let finite = gamma.iter().chain(e.as_slice()).all(|x| x.is_finite());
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
}

impl FootCache {
    /// Precompute for `schedule`, pendulum `lipm` and `weights`.
    ///
    /// # Errors
    ///
    /// Those of [`PhaseTable::new`], [`FootstepError::TooManyFeet`] for a
    /// cycle with more than [`super::MAX_FEET`] steps in one horizon, and
    /// [`FootstepError::Model`] for a pendulum the fixed-step cache refuses
    /// (the same ranges).
    pub fn new(
        schedule: Schedule,
        lipm: crate::model::Lipm,
        weights: FootWeights,
    ) -> Result<Self, FootstepError> {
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
        Ok(FootCache {
            schedule,
            lipm,
            pred,
            weights,
            phases,
        })
    }

    /// Horizon `N`.
    pub fn n(&self) -> usize {
        self.schedule.horizon
    }
}
