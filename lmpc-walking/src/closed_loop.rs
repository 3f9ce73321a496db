//! Closed-loop simulation: the scenario, the one closed-loop stepper
//! ([`ClosedLoop`]: pushes, the timed solve, the LIPM step; generic over
//! the tick interface, [`TickInterface`], for both footstep modes) and a
//! variant's whole run with its untimed diagnostics ([`run_variant`]), each
//! tick compared with an exact solve of the very same QP. The variants
//! themselves are registered in [`crate::variants`].

use std::sync::Arc;
use std::time::Instant;

use qp_core::active_set::{ActiveRow, Mode};

use crate::cache::{MpcCache, State, Weights};
use crate::jerk_qp::DenseQp;
use crate::model::Lipm;
use crate::plan::{FootstepPlan, PlanTable, WalkParams};
use crate::structured::StructuredMpc;
use crate::tick::{
    shift_working_set, Diagnostics, SolveError, SolveOptions, Start, TickOutput, TickSolver,
};
use crate::variants::Variant;

/// A push: a velocity change of the CoM at a given time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// Time, s (applied at the first tick at or after it).
    pub time: f64,
    /// Velocity change `[vx, vy]`, m/s.
    pub dv: [f64; 2],
}

/// Everything that defines a closed-loop run.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Horizon `N`.
    pub horizon: usize,
    /// The pendulum (period `T`, height, gravity).
    pub lipm: Lipm,
    /// Cost weights.
    pub weights: Weights,
    /// Simulated time, s.
    pub duration: f64,
    /// Pushes.
    pub pushes: Vec<Push>,
    /// The footstep plan (must cover `duration + N T`).
    pub plan: FootstepPlan,
    /// A fall is declared when the capture point is farther than this from
    /// the current support rectangle, m.
    pub fall_margin: f64,
}

impl Scenario {
    /// The default scenario: N = 75, T = 20 ms, h = 0.8 m, 10 s, turning
    /// steps of `turn` rad, push of (0.1, 0.1) m/s at 3 s.
    pub fn default_walk() -> Self {
        Scenario::walk(75, 0.02, 10.0, WalkParams::default().turn_per_step)
    }

    /// The default plan and push with other horizon, period, duration, turn.
    pub fn walk(horizon: usize, period: f64, duration: f64, turn: f64) -> Self {
        let params = WalkParams {
            turn_per_step: turn,
            ..WalkParams::default()
        };
        let until = duration + horizon as f64 * period + params.step_duration;
        Scenario {
            horizon,
            lipm: Lipm::new(period, 0.80),
            weights: Weights::default(),
            duration,
            pushes: vec![Push {
                time: 3.0,
                dv: [0.1, 0.1],
            }],
            plan: FootstepPlan::straight_turning(&params, until),
            fall_margin: DEFAULT_FALL_MARGIN,
        }
    }

    /// Number of QPs (ticks) of a full run.
    pub fn ticks(&self) -> usize {
        (self.duration / self.lipm.period + 1e-9).floor() as usize
    }

    /// The plan sampled for this scenario.
    pub fn table(&self) -> PlanTable {
        PlanTable::new(
            &self.plan,
            self.lipm.period,
            self.ticks() + self.horizon + 2,
        )
    }
}

/// Default fall margin: the capture point 0.5 m outside the support. In the
/// default walk it stays within about 0.15 m of it.
pub const DEFAULT_FALL_MARGIN: f64 = 0.5;

/// One tick of one variant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    /// Tick index.
    pub tick: usize,
    /// Time of the QP, s.
    pub t: f64,
    /// Wall time of the online work (state in, first jerk out), microseconds.
    pub time_us: f64,
    /// Iterations (interior-point iterations for clarabel).
    pub iterations: usize,
    /// Active rows found.
    pub active: usize,
    /// Active rows of the exact solution of the same QP.
    pub active_exact: usize,
    /// Largest ZMP violation of the whole predicted trajectory of this QP's
    /// answer (the first sample is the closed-loop ZMP), m.
    pub zmp_violation: f64,
    /// `(J - J*) / max(J*, 1e-9)` with `J` the full MPC cost of the answer
    /// and `J*` that of the exact solution of the same QP.
    pub suboptimality: f64,
    /// CoM after applying the first jerk (time `t + T`).
    pub com: [f64; 2],
    /// ZMP after applying the first jerk.
    pub zmp: [f64; 2],
    /// Capture point after applying the first jerk.
    pub capture_point: [f64; 2],
    /// Distance of the capture point outside the support at `t + T`, m.
    pub capture_margin: f64,
    /// The applied jerk.
    pub jerk: [f64; 2],
}

impl TickRecord {
    /// The record of `step`, whose solver reported `out` (in the fixed
    /// mode's shape), with the untimed checks of its QP: the exact active
    /// count, the largest ZMP violation of the answer's trajectory (the
    /// closed-loop ZMP's counts too) and the sub-optimality.
    pub fn of<O>(
        step: &Step<O>,
        out: &TickOutput,
        active_exact: usize,
        zmp_violation: f64,
        suboptimality: f64,
    ) -> Self {
        TickRecord {
            tick: step.tick,
            t: step.t,
            time_us: step.seconds * 1e6,
            iterations: out.iterations,
            active: out.active,
            active_exact,
            zmp_violation: zmp_violation.max(step.zmp_violation).max(0.0),
            suboptimality,
            com: [step.state[0][0], step.state[1][0]],
            zmp: step.zmp,
            capture_point: step.capture_point,
            capture_margin: step.capture_margin,
            jerk: out.jerk,
        }
    }
}

/// A variant's whole closed loop.
#[derive(Debug, Clone)]
pub struct VariantRun {
    /// Which variant.
    pub variant: Variant,
    /// One record per QP solved.
    pub records: Vec<TickRecord>,
    /// Time of the fall, if the capture point left the support by the margin.
    pub fell_at: Option<f64>,
    /// A solver error that stopped the run, if any.
    pub error: Option<String>,
    /// Per record, the solver's final working set (rows and sides; empty
    /// for clarabel, which has none): the trace `simulate` writes to
    /// `trace.csv`.
    pub working_sets: Vec<Vec<(usize, qp_core::active_set::Side)>>,
}

/// A dumped QP with its warm-start information.
#[derive(Debug, Clone)]
pub struct DumpedQp {
    /// Tick.
    pub tick: usize,
    /// The QP.
    pub qp: DenseQp,
    /// Previous QP's exact active set shifted one sample (rows with sides).
    pub warm_start: Vec<(usize, qp_core::active_set::Side)>,
    /// Exact active set of this QP.
    pub active: Vec<ActiveRow>,
}

/// The tick interface a [`ClosedLoop`] drives: a solver that turns the
/// state of a tick into its first jerk, on the ground it walks on (the
/// sampled plan of fixed footsteps, [`PlanTable`]; the landed feet of
/// automatic ones, `crate::footsteps::walk::Landed`).
pub trait TickInterface: Sized {
    /// What the solver reads besides the tick and the state.
    type Ground: ?Sized;
    /// What a tick reports (the first jerk among it).
    type Output: Copy;
    /// Why a tick gave no answer.
    type Error;

    /// Solve the QP of tick `tick` from `state` on `ground`: the timed work.
    fn solve_tick(
        &mut self,
        ground: &Self::Ground,
        tick: usize,
        state: &State,
    ) -> Result<Self::Output, Self::Error>;

    /// A copy in the current state (the loop times repeated solves on copies).
    fn copy(&self) -> Self;

    /// A report in the fixed mode's shape: the first jerk `[x, y]` (the
    /// control applied), iterations, active rows, status.
    fn report(out: &Self::Output) -> TickOutput;

    /// The support the robot stands on at sample `sample` of `ground`
    /// once the tick that reported `out` is applied (a foot it lands
    /// included): the distance of `capture_point` outside it and the
    /// violation of its rows by `zmp`, m (infinite when there is no such
    /// support).
    fn margins(
        ground: &Self::Ground,
        out: &Self::Output,
        sample: usize,
        capture_point: [f64; 2],
        zmp: [f64; 2],
    ) -> (f64, f64);
}

impl TickInterface for Box<dyn TickSolver> {
    type Ground = PlanTable;
    type Output = TickOutput;
    type Error = SolveError;

    fn solve_tick(
        &mut self,
        table: &PlanTable,
        tick: usize,
        state: &State,
    ) -> Result<TickOutput, SolveError> {
        self.solve(table, tick, state)
    }

    fn copy(&self) -> Self {
        self.boxed_clone()
    }

    fn report(out: &TickOutput) -> TickOutput {
        *out
    }

    fn margins(
        table: &PlanTable,
        _out: &TickOutput,
        sample: usize,
        capture_point: [f64; 2],
        zmp: [f64; 2],
    ) -> (f64, f64) {
        (
            table
                .support_at_sample(sample)
                .distance_outside(capture_point),
            table.rows_at(sample).violation(zmp),
        )
    }
}

/// One closed loop of one solver over a scenario, a tick per
/// [`ClosedLoop::step`]: the scenario's pushes, the timed solve (state in,
/// first jerk out), the LIPM stepped exactly with the first jerk. What
/// `simulate` (both footstep modes) and the benchmarks run; generic over
/// the tick interface ([`TickInterface`]), fixed footsteps by default.
#[derive(Clone)]
pub struct ClosedLoop<S = Box<dyn TickSolver>> {
    solver: S,
    lipm: Lipm,
    pushes: Vec<Push>,
    pushes_done: Vec<bool>,
    state: State,
    tick: usize,
    repeats: usize,
}

/// What one tick of a [`ClosedLoop`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step<O = TickOutput> {
    /// The tick.
    pub tick: usize,
    /// Its time, s.
    pub t: f64,
    /// Wall time of the solve (best of the loop's repeats), s.
    pub seconds: f64,
    /// The state the QP was solved from (pushes applied).
    pub from: State,
    /// The solver's report.
    pub out: O,
    /// The state after the first jerk (time `t + T`).
    pub state: State,
    /// ZMP after the first jerk.
    pub zmp: [f64; 2],
    /// Capture point after the first jerk.
    pub capture_point: [f64; 2],
    /// Distance of the capture point outside the support at `t + T`, m.
    pub capture_margin: f64,
    /// How far the closed-loop ZMP lies outside the support at `t + T`, m.
    pub zmp_violation: f64,
}

impl<O> Step<O> {
    /// Whether the robot fell at this tick: a non-finite state, or the
    /// capture point farther than `margin` outside the support.
    pub fn fell(&self, margin: f64) -> bool {
        let finite = self.state.iter().flatten().all(|x| x.is_finite());
        !finite || self.capture_margin > margin
    }
}

/// A tick whose solve failed.
#[derive(Debug, Clone, PartialEq)]
pub struct StepError<E = SolveError> {
    /// The tick.
    pub tick: usize,
    /// Its time, s.
    pub t: f64,
    /// The solver's error.
    pub error: E,
}

impl<E: std::fmt::Display> std::fmt::Display for StepError<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "tick {}: {}", self.tick, self.error)
    }
}

impl<E: std::error::Error + 'static> std::error::Error for StepError<E> {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.error)
    }
}

impl ClosedLoop {
    /// `solver`'s loop over `scn` from rest at the origin, each QP timed as
    /// the best of `repeats` solves ([`ClosedLoop::with_pushes`]).
    pub fn new(solver: Box<dyn TickSolver>, scn: &Scenario, repeats: usize) -> Self {
        ClosedLoop::with_pushes(solver, scn.lipm, &scn.pushes, repeats)
    }
}

impl<S: TickInterface> ClosedLoop<S> {
    /// `solver`'s loop on pendulum `lipm` with `pushes`, from rest at the
    /// origin, each QP timed as the best of `repeats` solves: `repeats - 1`
    /// of them on copies of the solver (made outside the timed region), the
    /// last on the loop's own, so that repeats do not change the loop.
    /// Filters preemption on a shared machine; 1 = single shot.
    pub fn with_pushes(solver: S, lipm: Lipm, pushes: &[Push], repeats: usize) -> Self {
        ClosedLoop {
            solver,
            lipm,
            pushes: pushes.to_vec(),
            pushes_done: vec![false; pushes.len()],
            state: [[0.0; 3]; 2],
            tick: 0,
            repeats: repeats.max(1),
        }
    }

    /// The next tick to run.
    pub fn tick(&self) -> usize {
        self.tick
    }

    /// The current state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The solver (for its untimed diagnostics after a step).
    pub fn solver(&self) -> &S {
        &self.solver
    }

    /// The solver, mutable (to solve a QP outside the loop).
    pub fn solver_mut(&mut self) -> &mut S {
        &mut self.solver
    }

    /// Back to tick 0 and rest at the origin with `solver`.
    pub fn restart(&mut self, solver: S) {
        self.solver = solver;
        self.state = [[0.0; 3]; 2];
        self.tick = 0;
        self.pushes_done.iter_mut().for_each(|d| *d = false);
    }

    /// Run the next tick on `ground`: pushes, the timed solve, the LIPM step.
    ///
    /// # Errors
    ///
    /// The solver's error, with the tick; the loop does not advance.
    pub fn step(&mut self, ground: &S::Ground) -> Result<Step<S::Output>, StepError<S::Error>> {
        let tick = self.tick;
        let lipm = self.lipm;
        let t = tick as f64 * lipm.period;
        for (p, done) in self.pushes.iter().zip(self.pushes_done.iter_mut()) {
            if !*done && t + 1e-9 >= p.time {
                self.state[0][1] += p.dv[0];
                self.state[1][1] += p.dv[1];
                *done = true;
            }
        }
        let state = self.state;
        let mut best = f64::INFINITY;
        for _ in 1..self.repeats {
            let mut trial = self.solver.copy();
            let started = Instant::now();
            let out = trial.solve_tick(ground, tick, &state);
            let dt = started.elapsed().as_secs_f64();
            std::hint::black_box(&out);
            best = best.min(dt);
        }
        let started = Instant::now();
        let out = self.solver.solve_tick(ground, tick, &state);
        let seconds = best.min(started.elapsed().as_secs_f64());
        let out = out.map_err(|error| StepError { tick, t, error })?;
        let jerk = S::report(&out).jerk;
        for ax in 0..2 {
            self.state[ax] = lipm.step(&self.state[ax], jerk[ax]);
        }
        let s = &self.state;
        let zmp = [lipm.zmp(&s[0]), lipm.zmp(&s[1])];
        let capture_point = [lipm.capture_point(&s[0]), lipm.capture_point(&s[1])];
        let (capture_margin, zmp_violation) =
            S::margins(ground, &out, tick + 1, capture_point, zmp);
        self.tick += 1;
        Ok(Step {
            tick,
            t,
            seconds,
            from: state,
            out,
            state: self.state,
            zmp,
            capture_point,
            capture_margin,
            zmp_violation,
        })
    }
}

/// What to dump while running a variant.
#[derive(Debug, Clone, Copy)]
pub struct DumpRequest {
    /// Dump every `every`-th QP (tick 0, every, 2 every, ...).
    pub every: usize,
}

/// How each QP is timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    /// Each QP of the active-set variants is solved this many times from
    /// the same solver state (clones made outside the timed region) and the
    /// fastest is kept: on a shared machine this filters out preemption and
    /// interrupts, which are not solver work. 1 = single shot.
    pub repeats: usize,
    /// The same for clarabel (its times are milliseconds: 1 by default).
    pub reference_repeats: usize,
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            repeats: 5,
            reference_repeats: 1,
        }
    }
}

/// Run one variant's closed loop. `progress` is called after every tick
/// with the tick index. Dumped QPs are returned when `dump` is given.
pub fn run_variant(
    scn: &Scenario,
    cache: &Arc<MpcCache>,
    table: &PlanTable,
    variant: Variant,
    dump: Option<DumpRequest>,
    timing: Timing,
    mut progress: impl FnMut(usize),
) -> (VariantRun, Vec<DumpedQp>) {
    let n = cache.n;
    let repeats = if variant.is_interior_point() {
        timing.reference_repeats
    } else {
        timing.repeats
    };
    let mut lp = ClosedLoop::new(variant.solver(cache), scn, repeats);
    let mut reference = StructuredMpc::new(
        cache.clone(),
        SolveOptions {
            start: Start::Cold,
            mode: Mode::Exact,
            max_iter: None,
        },
    );
    let ticks = scn.ticks();
    let mut records = Vec::with_capacity(ticks);
    let mut working_sets = Vec::with_capacity(ticks);
    let mut dumps = Vec::new();
    let mut diag = Diagnostics::new(n);
    let mut diag_ref = Diagnostics::new(n);
    let mut z = [vec![0.0; n], vec![0.0; n]];
    let mut prev_exact: Vec<ActiveRow> = Vec::new();
    let mut warm_set = Vec::new();
    let mut fell_at = None;
    let mut error = None;

    for tick in 0..ticks {
        let step = match lp.step(table) {
            Ok(s) => s,
            Err(e) => {
                fell_at = Some(e.t);
                error = Some(e.to_string());
                break;
            }
        };
        let (t, state) = (step.t, step.from);

        // Untimed diagnostics: the answer's whole trajectory, the exact
        // solution of the same QP, sub-optimality.
        lp.solver().diagnose(table, tick, &state, &mut diag);
        working_sets.push(diag.working_set.iter().map(|a| (a.row, a.side)).collect());
        let u = diag.jerks();
        for ax in 0..2 {
            cache.zmp_from_jerk(&state[ax], u[ax], &mut z[ax]);
        }
        let hz = &diag.horizon;
        let zmp_violation = hz.violation([&z[0], &z[1]]);
        let (active_exact, j_star) = match reference.solve(table, tick, &state) {
            Ok(r) => {
                reference.diagnose(table, tick, &state, &mut diag_ref);
                let zr = &diag_ref.horizon.center;
                (
                    r.active,
                    cache.full_cost(&state, [&zr[0], &zr[1]], diag_ref.jerks()),
                )
            }
            Err(e) => {
                error = Some(format!("tick {tick}: exact reference: {e}"));
                fell_at = Some(t);
                break;
            }
        };
        let zr = &hz.center;
        let j = cache.full_cost(&state, [&zr[0], &zr[1]], u);
        let suboptimality = (j - j_star) / j_star.max(1e-9);

        if let Some(d) = dump {
            if tick % d.every.max(1) == 0 {
                let qp = DenseQp::build(cache, &diag_ref.horizon, &state);
                shift_working_set(&prev_exact, &mut warm_set);
                dumps.push(DumpedQp {
                    tick,
                    qp,
                    warm_start: warm_set.clone(),
                    active: reference.active().to_vec(),
                });
            }
            prev_exact.clear();
            prev_exact.extend_from_slice(reference.active());
        }

        records.push(TickRecord::of(
            &step,
            &step.out,
            active_exact,
            zmp_violation,
            suboptimality,
        ));
        progress(tick);
        if step.fell(scn.fall_margin) {
            fell_at = Some(t + scn.lipm.period);
            break;
        }
    }
    (
        VariantRun {
            variant,
            records,
            fell_at,
            error,
            working_sets,
        },
        dumps,
    )
}

/// Build the cache of a scenario.
pub fn cache_for(scn: &Scenario) -> Result<Arc<MpcCache>, crate::cache::CacheError> {
    MpcCache::new(scn.lipm, scn.horizon, scn.weights).map(Arc::new)
}
