//! What every walking MPC variant has in common per tick: where a solve
//! starts, how it runs the qp-core loop, what it reports, why it fails, the
//! warm start's working-set shift, and the tick interface
//! ([`TickSolver`]) that the closed loop ([`crate::closed_loop`]) drives.

use qp_core::active_set::{
    ActiveRow, Ldp, Mode, Outcome, Settings, Side, StartError, Status, Workspace,
};
use qp_core::backend::RangeSpace;

use crate::cache::{State, StateError};
use crate::horizon::Horizon;
use crate::plan::PlanTable;

/// Where a solve starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// ZMP at the support centres (eq. 15), empty working set.
    Cold,
    /// The previous ZMP trajectory and working set shifted by one sample,
    /// wrongly signed rows dropped (paper IV-E). Falls back to cold on the
    /// first tick or after a gap.
    Warm,
}

/// How a walking solver runs the qp-core loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    /// Cold or warm start.
    pub start: Start,
    /// Exact (KKT) or add-only (the paper's PLDP).
    pub mode: Mode,
    /// Iteration limit (the paper's real-time scheme: 2).
    pub max_iter: Option<usize>,
}

/// [`Settings::bulk_join`] of warm starts. After a push the shifted
/// working set misses the rows of the samples where the ZMP must now hold
/// an edge; a plain primal loop adds them one blocked step each (the
/// default scenario's push tick: 8 rows, 9 iterations), the bulk join in
/// one (2 iterations). 8 rows cover a push's new rows while a wrong guess
/// stays cheap. Cold starts do not use it: from the support centres the
/// full step passes dozens of rows, and guessing them costs more than the
/// blocked steps it saves.
pub const WARM_BULK_JOIN: usize = 8;

impl SolveOptions {
    /// The loop settings these options mean: a warm start uses the bulk
    /// join ([`WARM_BULK_JOIN`] rows; exact mode only).
    pub fn settings(&self) -> Settings {
        Settings {
            mode: self.mode,
            max_iter: self.max_iter,
            bulk_join: if self.start == Start::Warm {
                WARM_BULK_JOIN
            } else {
                0
            },
            ..Settings::default()
        }
    }
}

/// What one tick's solve reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput {
    /// First jerk of the solution, `[x, y]`: the control to apply.
    pub jerk: [f64; 2],
    /// Iterations of the loop.
    pub iterations: usize,
    /// Size of the final working set.
    pub active: usize,
    /// How the loop ended.
    pub status: Status,
}

/// Why a per-tick solve gave no answer.
#[derive(Debug, Clone, PartialEq)]
pub enum SolveError {
    /// A state component is not finite or beyond its physical bound
    /// ([`crate::cache::MAX_STATE_POSITION`] and siblings, 1e6 m, m/s, m/s^2).
    BadState {
        /// Axis: 0 for `x`, 1 for `y`.
        axis: usize,
        /// Component: 0 position, 1 velocity, 2 acceleration.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The qp-core loop refused its start.
    Start(StartError),
    /// The loop ended on a non-finite first jerk (numerical breakdown).
    NonFinite {
        /// The jerk `[x, y]`.
        jerk: [f64; 2],
    },
    /// clarabel refused the data or ended without a solution.
    Clarabel(ClarabelError),
}

impl std::fmt::Display for SolveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SolveError::BadState { axis, index, value } => StateError {
                axis: *axis,
                index: *index,
                value: *value,
            }
            .fmt(f),
            SolveError::Start(e) => write!(f, "{e}"),
            SolveError::NonFinite { jerk } => {
                write!(f, "the solve ended on a non-finite jerk {jerk:?}")
            }
            SolveError::Clarabel(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for SolveError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SolveError::Start(e) => Some(e),
            SolveError::Clarabel(e) => Some(e),
            _ => None,
        }
    }
}

/// Why clarabel (the reference variant, feature `clarabel`) gave no
/// usable answer.
#[derive(Debug, Clone, PartialEq)]
pub enum ClarabelError {
    /// Setup refused the data.
    Setup(String),
    /// The solve ended without a solution.
    Status(String),
    /// A state component is not finite or beyond its physical bound
    /// (1e6 m, m/s, m/s^2; see [`crate::cache::check_state`]).
    BadState {
        /// Axis: 0 for `x`, 1 for `y`.
        axis: usize,
        /// Component: 0 position, 1 velocity, 2 acceleration.
        index: usize,
        /// The offending value.
        value: f64,
    },
}

impl std::fmt::Display for ClarabelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ClarabelError::Setup(s) => write!(f, "clarabel setup failed: {s}"),
            ClarabelError::Status(s) => write!(f, "clarabel ended with status {s}"),
            ClarabelError::BadState { axis, index, value } => StateError {
                axis: *axis,
                index: *index,
                value: *value,
            }
            .fmt(f),
        }
    }
}

impl std::error::Error for ClarabelError {}

impl From<StartError> for SolveError {
    fn from(e: StartError) -> Self {
        SolveError::Start(e)
    }
}

impl From<StateError> for SolveError {
    fn from(e: StateError) -> Self {
        SolveError::BadState {
            axis: e.axis,
            index: e.index,
            value: e.value,
        }
    }
}

/// Relative tolerance on the multiplier sign when passing a working set on.
pub(crate) const WARM_SIGN_TOL: f64 = 1e-9;

/// What a variant on qp-core's loop carries from tick to tick: the working
/// set of its last solve, shifted one sample, and the tick it came from.
#[derive(Debug, Clone)]
pub(crate) struct WarmChain {
    /// The warm set of the next tick (empty for a cold start).
    pub(crate) set: Vec<(usize, Side)>,
    prev_tick: Option<usize>,
}

impl WarmChain {
    /// An empty chain with room for `m` rows.
    pub(crate) fn new(m: usize) -> Self {
        WarmChain {
            set: Vec::with_capacity(m),
            prev_tick: None,
        }
    }

    /// Whether tick `tick` starts warm: warm starts are asked for and the
    /// last solve was of the tick before. If not, the warm set is emptied.
    pub(crate) fn begin(&mut self, start: Start, tick: usize) -> bool {
        let warm = start == Start::Warm && tick > 0 && self.prev_tick == Some(tick - 1);
        if !warm {
            self.set.clear();
        }
        warm
    }

    /// qp-core's loop on `backend` from the start row values `s0` and this
    /// chain's warm set; a start the loop refuses resets the chain.
    pub(crate) fn run<B: RangeSpace + ?Sized>(
        &mut self,
        ws: &mut Workspace,
        backend: &mut B,
        ldp: &Ldp<'_>,
        s0: &[f64],
        settings: &Settings,
    ) -> Result<Outcome, SolveError> {
        ws.solve(backend, ldp, s0, &self.set, settings)
            .map_err(|e| {
                self.reset();
                e.into()
            })
    }

    /// The end of tick `tick`'s solve: the answer's first `jerk`, checked
    /// finite ([`SolveError::NonFinite`] resets the chain), and with warm
    /// starts the loop's final working set shifted on for the next tick.
    pub(crate) fn finish(
        &mut self,
        start: Start,
        tick: usize,
        jerk: [f64; 2],
        outcome: Outcome,
        active: &[ActiveRow],
    ) -> Result<TickOutput, SolveError> {
        if !(jerk[0].is_finite() && jerk[1].is_finite()) {
            self.reset();
            return Err(SolveError::NonFinite { jerk });
        }
        if start == Start::Warm {
            shift_working_set(active, &mut self.set);
            self.prev_tick = Some(tick);
        }
        Ok(TickOutput {
            jerk,
            iterations: outcome.iterations,
            active: active.len(),
            status: outcome.status,
        })
    }

    /// Forget the last solve: the next tick starts cold.
    pub(crate) fn reset(&mut self) {
        self.prev_tick = None;
        self.set.clear();
    }
}

/// Shift a working set one sample (two rows) towards the present, dropping
/// the rows of the sample that left the horizon and wrongly signed rows.
pub(crate) fn shift_working_set(active: &[ActiveRow], out: &mut Vec<(usize, Side)>) {
    shift_rows(active, |r| r.checked_sub(2), out);
}

/// Pass a working set on to the next tick: row `r` becomes row `map(r)`
/// (`None`: it leaves), wrongly signed rows are dropped (relative to the
/// largest multiplier, [`WARM_SIGN_TOL`]), and an equality goes on as the
/// side its multiplier's sign supports.
pub(crate) fn shift_rows(
    active: &[ActiveRow],
    map: impl Fn(usize) -> Option<usize>,
    out: &mut Vec<(usize, Side)>,
) {
    out.clear();
    let scale = active
        .iter()
        .fold(0.0f64, |a, r| a.max(r.multiplier.abs()))
        .max(f64::MIN_POSITIVE);
    for a in active {
        let Some(to) = map(a.row) else {
            continue;
        };
        // An equality (`lb == ub` at this tick) need not be one at the
        // next: pass it on as the side its multiplier's sign supports, which
        // qp-core turns back into an equality if the bounds still coincide.
        let side = match a.side {
            Side::Equal if a.multiplier >= 0.0 => Side::Lower,
            Side::Equal if a.multiplier < 0.0 => Side::Upper,
            Side::Equal => continue, // NaN multiplier
            s => s,
        };
        if side.sign_ok(a.multiplier, WARM_SIGN_TOL * scale) {
            out.push((to, side));
        }
    }
}

/// One walking MPC variant, tick by tick: state in, first jerk out.
///
/// [`TickSolver::solve`] is the timed online work and nothing else; what a
/// comparison wants to know besides the jerk (the whole trajectory, the
/// rows, the working set) comes from [`TickSolver::diagnose`], called
/// outside the timed region, which reads the solver without changing it. A
/// new variant is one type implementing this trait, registered by name in
/// [`crate::variants::REGISTRY`].
pub trait TickSolver {
    /// Solve the QP of tick `tick` (time `tick * T`, horizon samples
    /// `tick + 1 ..= tick + N` of `table`) from `state`. Any error forgets
    /// the warm start.
    ///
    /// # Errors
    ///
    /// [`SolveError::BadState`] for a state that is not finite or beyond
    /// 1e6 (m, m/s, m/s^2) (checked first), and the variant's own failures
    /// ([`SolveError::Start`], [`SolveError::NonFinite`],
    /// [`SolveError::Clarabel`]).
    fn solve(
        &mut self,
        table: &PlanTable,
        tick: usize,
        state: &State,
    ) -> Result<TickOutput, SolveError>;

    /// Forget the warm start.
    fn reset(&mut self);

    /// The last successful solve of tick `tick` from `state` (the same
    /// arguments), in full: rows and free response of the tick, the jerk
    /// trajectory, the working set. Untimed; the solver is not changed.
    fn diagnose(&self, table: &PlanTable, tick: usize, state: &State, out: &mut Diagnostics);

    /// A copy of this solver in its current state (the closed loop times
    /// repeated solves on copies).
    fn boxed_clone(&self) -> Box<dyn TickSolver>;
}

impl Clone for Box<dyn TickSolver> {
    fn clone(&self) -> Self {
        self.boxed_clone()
    }
}

/// What [`TickSolver::diagnose`] reports of a solve.
#[derive(Debug, Clone)]
pub struct Diagnostics {
    /// The tick's rows, references and free response.
    pub horizon: Horizon,
    /// The jerks of the answer, `[U_x; U_y]` (`2N`).
    pub jerks: Vec<f64>,
    /// The final working set with multipliers (empty for clarabel, which
    /// has none).
    pub working_set: Vec<ActiveRow>,
    /// Scratch: the ZMP trajectory per axis.
    pub(crate) zmp: [Vec<f64>; 2],
}

impl Diagnostics {
    /// Buffers for horizon `n`.
    pub fn new(n: usize) -> Self {
        Diagnostics {
            horizon: Horizon::new(n),
            jerks: vec![0.0; 2 * n],
            working_set: Vec::new(),
            zmp: [vec![0.0; n], vec![0.0; n]],
        }
    }

    /// The jerks per axis, `[U_x, U_y]`.
    pub fn jerks(&self) -> [&[f64]; 2] {
        let n = self.jerks.len() / 2;
        [&self.jerks[..n], &self.jerks[n..]]
    }
}

/// The loop's answer as a point: `out = theta v0 + (1 - theta) v_unc(j) +
/// sum_r mu_r m_r`, that is `v = theta v0 - (1 - theta) p + M' mu` with the
/// unconstrained point `v_unc = -p` (qp-core's `Point`), in whatever
/// coordinates `v0`, `v_unc` and the rows are given: `add_row(r, mu_r, out)`
/// adds `mu_r m_r` for each row with a non-zero multiplier.
pub(crate) fn recombine(
    theta: f64,
    v0: &[f64],
    v_unc: impl Fn(usize) -> f64,
    mu: &[f64],
    out: &mut [f64],
    mut add_row: impl FnMut(usize, f64, &mut [f64]),
) {
    for (j, o) in out.iter_mut().enumerate() {
        *o = theta * v0[j] + (1.0 - theta) * v_unc(j);
    }
    for (r, &m) in mu.iter().enumerate() {
        if m != 0.0 {
            add_row(r, m, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row held as an equality at one tick (`lb == ub` there) is passed on
    /// as the side its multiplier's sign supports, never as `Equal`: the
    /// next tick's bounds may differ, and qp-core refuses an `Equal` warm row
    /// whose bounds do not coincide (`BadWarmRow`).
    #[test]
    fn shift_maps_equalities_to_signed_sides() {
        let row = |row, side, multiplier| ActiveRow {
            row,
            side,
            multiplier,
        };
        let active = [
            row(0, Side::Equal, 1.0),
            row(3, Side::Equal, 2.0),
            row(4, Side::Equal, -0.5),
            row(5, Side::Equal, 0.0),
            row(6, Side::Lower, 1.0),
            row(7, Side::Upper, 1.0),
            row(8, Side::Equal, f64::NAN),
        ];
        let mut out = Vec::new();
        shift_working_set(&active, &mut out);
        assert_eq!(
            out,
            vec![
                (1, Side::Lower),
                (2, Side::Upper),
                (3, Side::Lower),
                (4, Side::Lower),
            ]
        );
        assert!(out.iter().all(|(_, s)| *s != Side::Equal));
    }
}
