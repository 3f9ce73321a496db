//! Walking with automatic footstep placement (Herdt, Diedam, Wieber,
//! Dimitrov, Mombaur, Diehl, Advanced Robotics 2010) on qp-core's one
//! primal active-set loop.
//!
//! The step timing and the feet's orientations are given in advance
//! ([`schedule`]); the positions of the feet that land inside the horizon
//! join the CoM jerks as decision variables ([`model`]). The ZMP stays in
//! the current foot until the switch and in the new foot after it, each
//! sample's rectangle linear in the jerks and in that foot's position; each
//! new foot lies in a reachable rectangle of the previous foot's frame. The
//! cost is the 2010 paper's: velocity to a reference, ZMP to the centre of
//! its foot, jerk.
//!
//! * [`schedule`]: the step cycle, yaws, sides, reachable regions, references.
//! * [`model`]: the QP of one tick: variables, selection matrices, bases,
//!   rows, cost.
//! * [`phase`]: the offline precomputation per phase of the step cycle.
//! * [`structured`]: the tick solver on the structured Gram source,
//!   through `qp_core::backend::GramSource` and qp-core's loop.
//! * [`dense`]: the same QP dense, solved by qp-core's generic
//!   [`qp_core::solve_qp`] and (feature `clarabel`) by clarabel: the
//!   references.
//! * [`walk`]: scenarios, the ground of landed feet that the crate's
//!   closed loop ([`crate::closed_loop::ClosedLoop`]) steps on, the
//!   variants, a variant's run, the push limit.
//! * `report` (feature `json`), `plots` (feature `cli`): `simulate
//!   --footsteps auto` and `push-limit`.

pub mod dense;
pub mod model;
pub mod phase;
#[cfg(feature = "cli")]
pub mod plots;
#[cfg(feature = "json")]
pub mod report;
pub mod schedule;
pub mod structured;
pub mod walk;

use qp_core::active_set::{ActiveRow, StartError, Status};

use crate::cache::{State, StateError};

/// Largest number of variable feet of one tick (a horizon of up to 8 steps).
pub const MAX_FEET: usize = 8;

/// Why footstep data or a footstep tick was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum FootstepError {
    /// A parameter is not finite or out of its range.
    BadParameter {
        /// Which one.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A state component is not finite or beyond its physical bound.
    BadState(StateError),
    /// The centre of a landed support was not given.
    MissingFoot {
        /// The support index missing.
        support: usize,
    },
    /// A phase's Hessian is not positive definite (or its Gram matrix not finite).
    NotPositiveDefinite {
        /// The phase key.
        phase: usize,
    },
    /// More variable feet in one horizon than [`MAX_FEET`].
    TooManyFeet {
        /// How many the schedule needs.
        feet: usize,
    },
    /// qp-core's loop refused its start.
    Start(StartError),
    /// The solve ended on a non-finite answer.
    NonFinite,
    /// A reference solver (qp-core's dense front end, clarabel) failed.
    Reference(String),
    /// The pendulum or horizon was refused.
    Model(crate::cache::CacheError),
    /// The variant has no footstep solver (see `walk::AUTO_VARIANTS`).
    NoFootstepSolver {
        /// Its name.
        variant: &'static str,
    },
}

impl std::fmt::Display for FootstepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FootstepError::BadParameter { field, value } => {
                write!(f, "footstep parameter {field} = {value} is out of range")
            }
            FootstepError::BadState(e) => e.fmt(f),
            FootstepError::MissingFoot { support } => {
                write!(f, "the centre of landed support {support} is missing")
            }
            FootstepError::NotPositiveDefinite { phase } => {
                write!(f, "the Hessian of phase {phase} is not positive definite")
            }
            FootstepError::TooManyFeet { feet } => {
                write!(f, "{feet} variable feet in one horizon, at most {MAX_FEET}")
            }
            FootstepError::Start(e) => e.fmt(f),
            FootstepError::NonFinite => write!(f, "the solve ended on a non-finite answer"),
            FootstepError::Reference(s) => write!(f, "reference solver: {s}"),
            FootstepError::Model(e) => e.fmt(f),
            FootstepError::NoFootstepSolver { variant } => {
                write!(f, "variant {variant} has no footstep solver")
            }
        }
    }
}

impl std::error::Error for FootstepError {}

impl From<StartError> for FootstepError {
    fn from(e: StartError) -> Self {
        FootstepError::Start(e)
    }
}

impl From<StateError> for FootstepError {
    fn from(e: StateError) -> Self {
        FootstepError::BadState(e)
    }
}

/// What one footstep tick reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootTickOutput {
    /// First jerk `[x, y]`: the control to apply.
    pub jerk: [f64; 2],
    /// The planned positions of the variable feet (`k_var` entries used).
    pub feet: [[f64; 2]; MAX_FEET],
    /// Variable feet of this tick.
    pub k_var: usize,
    /// Support index of variable foot 0.
    pub first_var: usize,
    /// Whether variable foot 0 starts at the next sample (it lands: the
    /// ground fixes it at `feet[0]`, `walk::Landed::land`).
    pub lands: bool,
    /// Iterations (interior-point iterations for clarabel).
    pub iterations: usize,
    /// Size of the final working set (active rows for the references).
    pub active: usize,
    /// How the loop ended.
    pub status: Status,
}

impl FootTickOutput {
    /// The report in the fixed mode's shape (jerk, iterations, active
    /// rows, status).
    pub fn report(&self) -> crate::tick::TickOutput {
        crate::tick::TickOutput {
            jerk: self.jerk,
            iterations: self.iterations,
            active: self.active,
            status: self.status,
        }
    }
}

/// What a footstep solve reports besides the jerk, untimed.
#[derive(Debug, Clone, Default)]
pub struct FootDiagnostics {
    /// The jerks per axis (`N` each).
    pub jerks: [Vec<f64>; 2],
    /// The planned feet.
    pub feet: Vec<[f64; 2]>,
    /// The predicted ZMP trajectory per axis.
    pub zmp: [Vec<f64>; 2],
    /// The full cost `J` of the answer (constants included).
    pub objective: f64,
    /// Largest violation of the tick's rows by the answer, m.
    pub violation: f64,
    /// The final working set (empty for the references).
    pub working_set: Vec<ActiveRow>,
}

/// One footstep MPC variant, tick by tick: the landed feet and the state
/// in, the first jerk and the planned feet out.
pub trait FootTickSolver {
    /// Solve the QP of tick `tick` from `state`; `centers[i]` is the centre
    /// of every landed support `i`. Any error forgets the warm start.
    ///
    /// # Errors
    ///
    /// [`FootstepError::BadState`], [`FootstepError::MissingFoot`], and the
    /// variant's own failures.
    fn solve(
        &mut self,
        centers: &[[f64; 2]],
        tick: usize,
        state: &State,
    ) -> Result<FootTickOutput, FootstepError>;

    /// Forget the warm start.
    fn reset(&mut self);

    /// The last solve (of the same arguments) in full; untimed.
    fn diagnose(&self, centers: &[[f64; 2]], tick: usize, state: &State, out: &mut FootDiagnostics);

    /// A copy in the current state.
    fn boxed_clone(&self) -> Box<dyn FootTickSolver>;
}

impl Clone for Box<dyn FootTickSolver> {
    fn clone(&self) -> Self {
        self.boxed_clone()
    }
}
