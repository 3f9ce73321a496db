//! The step cycle of automatic footstep placement: timing, orientations,
//! sides and reachable regions are given in advance; only the positions of
//! the feet that land inside the horizon are decided by the QP.
//!
//! Supports are numbered `i = 0, 1, 2, ...`:
//!
//! * `i = 0`: the initial double support, one fixed rectangle covering both
//!   feet (centre at the origin), from sample 0;
//! * `i = 1`: the left foot where it stands at the start (`(0, w/2)`),
//!   single support from the end of the double support: fixed;
//! * `i >= 2`: the swing foot's landings, right, left, right, ... one every
//!   `step_samples`; a decision variable from the tick its start enters the
//!   horizon until it lands (its start sample is the current tick or
//!   earlier), fixed afterwards.
//!
//! Foot `i >= 1` has the yaw `(i - 1) * yaw_rate * step_duration` (the
//! reference turning rate integrated over the steps), and foot `i >= 2`
//! must land in the rectangle `forward in reach_forward`, `side * lateral
//! in reach_lateral` of foot `i - 1`'s frame, `side = +1` for a left foot
//! (odd `i`), `-1` for a right one: the feet never cross.

use super::FootstepError;

/// Parameters of the walk with automatic footstep placement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutoWalkParams {
    /// Initial double support, s.
    pub initial_double_support: f64,
    /// Duration of each single support, s.
    pub step_duration: f64,
    /// Distance between the feet at the start, m.
    pub step_width: f64,
    /// Foot length and width, m.
    pub foot_size: [f64; 2],
    /// Reference speed along the heading, m/s.
    pub speed: f64,
    /// Reference turning rate, rad/s.
    pub yaw_rate: f64,
    /// Reachable forward offset of a new foot in the previous foot's frame, m.
    pub reach_forward: [f64; 2],
    /// Reachable lateral offset to the outside side, m (mirrored for a right foot).
    pub reach_lateral: [f64; 2],
}

impl Default for AutoWalkParams {
    /// The timing and feet of the fixed-step default walk (1.0 s double
    /// support, 0.8 s steps, width 0.2 m, foot 0.2 x 0.1 m); reference 0.25
    /// m/s and 0.125 rad/s (0.2 m and 0.1 rad per step, the fixed plan's
    /// pace); reachable region forward -0.2..0.3 m, lateral 0.15..0.4 m.
    fn default() -> Self {
        AutoWalkParams {
            initial_double_support: 1.0,
            step_duration: 0.8,
            step_width: 0.2,
            foot_size: [0.2, 0.1],
            speed: 0.25,
            yaw_rate: 0.125,
            reach_forward: [-0.2, 0.3],
            reach_lateral: [0.15, 0.4],
        }
    }
}

/// The step cycle sampled at period `T`: which support every sample stands
/// on, and each support's yaw, side, size and reachable region.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// The parameters.
    pub params: AutoWalkParams,
    /// Sample period `T`, s.
    pub period: f64,
    /// Horizon `N`.
    pub horizon: usize,
    /// Samples of the initial double support.
    pub ds_samples: usize,
    /// Samples of each single support.
    pub step_samples: usize,
}

impl Schedule {
    /// The cycle of `params` at period `period` over horizon `horizon`. The
    /// double support and step durations are rounded to whole samples (at
    /// least one).
    ///
    /// # Errors
    ///
    /// [`FootstepError::BadParameter`] for a non-finite or non-positive
    /// duration, size, or an empty or inverted reachable range, or a
    /// reachable region that lets a foot cross the other (lateral minimum
    /// not positive).
    pub fn new(
        params: &AutoWalkParams,
        period: f64,
        horizon: usize,
    ) -> Result<Self, FootstepError> {
        let bad = |field: &'static str, value: f64| FootstepError::BadParameter { field, value };
        let positive = [
            ("period", period),
            ("initial_double_support", params.initial_double_support),
            ("step_duration", params.step_duration),
            ("step_width", params.step_width),
            ("foot_length", params.foot_size[0]),
            ("foot_width", params.foot_size[1]),
        ];
        for (field, value) in positive {
            if !(value > 0.0 && value.is_finite()) {
                return Err(bad(field, value));
            }
        }
        for (field, value) in [("speed", params.speed), ("yaw_rate", params.yaw_rate)] {
            if !(value.abs() <= 10.0) {
                return Err(bad(field, value));
            }
        }
        let [f0, f1] = params.reach_forward;
        if !(f0.is_finite() && f1.is_finite() && f0 < f1) {
            return Err(bad("reach_forward", f1 - f0));
        }
        let [l0, l1] = params.reach_lateral;
        if !(l0 > 0.0 && l1.is_finite() && l0 < l1) {
            return Err(bad("reach_lateral", l0));
        }
        if horizon == 0 {
            return Err(bad("horizon", 0.0));
        }
        let samples = |d: f64| ((d / period).round() as usize).max(1);
        Ok(Schedule {
            params: *params,
            period,
            horizon,
            ds_samples: samples(params.initial_double_support),
            step_samples: samples(params.step_duration),
        })
    }

    /// The support of sample `j` (time `j T`).
    #[inline]
    pub fn support_of_sample(&self, j: usize) -> usize {
        if j < self.ds_samples {
            0
        } else {
            1 + (j - self.ds_samples) / self.step_samples
        }
    }

    /// First sample of support `i`.
    #[inline]
    pub fn start_sample(&self, i: usize) -> usize {
        if i == 0 {
            0
        } else {
            self.ds_samples + (i - 1) * self.step_samples
        }
    }

    /// The yaw of support `i`, rad.
    #[inline]
    pub fn yaw(&self, i: usize) -> f64 {
        if i == 0 {
            0.0
        } else {
            (i - 1) as f64 * self.params.yaw_rate * self.step_samples as f64 * self.period
        }
    }

    /// `+1` for a left foot (odd `i`), `-1` for a right foot, `0` for the
    /// double support.
    #[inline]
    pub fn side(&self, i: usize) -> f64 {
        match i {
            0 => 0.0,
            i if i % 2 == 1 => 1.0,
            _ => -1.0,
        }
    }

    /// Half sizes of support `i` along its own axes, m.
    #[inline]
    pub fn half_size(&self, i: usize) -> [f64; 2] {
        let [l, w] = self.params.foot_size;
        if i == 0 {
            [l / 2.0, self.params.step_width / 2.0 + w / 2.0]
        } else {
            [l / 2.0, w / 2.0]
        }
    }

    /// The reachable region of foot `i >= 2` in foot `i - 1`'s frame:
    /// `(lower, upper)` of `(forward, lateral)`.
    #[inline]
    pub fn reach(&self, i: usize) -> ([f64; 2], [f64; 2]) {
        let [f0, f1] = self.params.reach_forward;
        let [l0, l1] = self.params.reach_lateral;
        if self.side(i) > 0.0 {
            ([f0, l0], [f1, l1])
        } else {
            ([f0, -l1], [f1, -l0])
        }
    }

    /// Where a new foot `i >= 2` is first guessed relative to foot `i - 1`
    /// (world frame): the centre of its reachable region, rotated.
    pub fn nominal_offset(&self, i: usize) -> [f64; 2] {
        let (lo, hi) = self.reach(i);
        let local = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        let (s, c) = self.yaw(i - 1).sin_cos();
        [c * local[0] - s * local[1], s * local[0] + c * local[1]]
    }

    /// The centres of the supports that are fixed from the start: the
    /// double support and the standing left foot.
    pub fn initial_centers(&self) -> Vec<[f64; 2]> {
        vec![[0.0, 0.0], [0.0, self.params.step_width / 2.0]]
    }

    /// The first support that is a decision variable at tick `tick`: the
    /// first `i >= 2` starting after sample `tick`.
    #[inline]
    pub fn first_variable(&self, tick: usize) -> usize {
        let mut i = self.support_of_sample(tick) + 1;
        if i < 2 {
            i = 2;
        }
        i
    }

    /// Largest number of feet that are decision variables at one tick:
    /// starts inside `N` consecutive samples, `ceil(N / step_samples)`.
    pub fn max_variable_feet(&self) -> usize {
        self.horizon.div_ceil(self.step_samples)
    }

    /// The reference velocity at sample `j` in the world frame: `speed`
    /// along the heading `yaw_rate * (t - t_ds)` (0 before the end of the
    /// double support, `t_ds`).
    #[inline]
    pub fn velocity_ref(&self, j: usize) -> [f64; 2] {
        let t = j as f64 * self.period;
        let t_ds = self.ds_samples as f64 * self.period;
        let heading = self.params.yaw_rate * (t - t_ds).max(0.0);
        let (s, c) = heading.sin_cos();
        [self.params.speed * c, self.params.speed * s]
    }
}
