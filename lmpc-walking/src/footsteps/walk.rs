//! The closed loop with automatic footstep placement: the scenario, the
//! variants by name, the ground the crate's one stepper
//! ([`ClosedLoop`]) walks on, where each foot lands where the last QP
//! placed it ([`Landed`]), a variant's run with its untimed checks, and the
//! push limit of both modes by bisection.

use std::sync::Arc;

use qp_core::active_set::{Mode, Side};

use crate::cache::State;
use crate::closed_loop::{
    self as fixed, ClosedLoop, DumpedQp, Push, Scenario, TickInterface, TickRecord, Timing,
    VariantRun, DEFAULT_FALL_MARGIN,
};
use crate::model::Lipm;
use crate::plan::{FootstepPlan, Support};
use crate::tick::{SolveOptions, Start, TickOutput};
use crate::variants::Variant;

use super::dense::DenseFootQp;
use super::model::{FootWeights, TickLayout};
use super::phase::FootCache;
use super::schedule::{AutoWalkParams, Schedule};
use super::structured::{shift_working_set, FootstepMpc};
use super::{FootDiagnostics, FootTickOutput, FootTickSolver, FootstepError};

/// Everything that defines a closed-loop run with automatic footsteps.
#[derive(Debug, Clone)]
pub struct AutoScenario {
    /// Horizon `N`.
    pub horizon: usize,
    /// The pendulum.
    pub lipm: Lipm,
    /// Timing, feet, references, reachable region.
    pub params: AutoWalkParams,
    /// Cost weights.
    pub weights: FootWeights,
    /// Simulated time, s.
    pub duration: f64,
    /// Pushes.
    pub pushes: Vec<Push>,
    /// Capture point distance outside the support that counts as a fall, m.
    pub fall_margin: f64,
}

impl AutoScenario {
    /// The default: N = 75, T = 20 ms, h = 0.8 m, 10 s, the default
    /// reference (0.25 m/s, 0.125 rad/s), the fixed-step default's push of
    /// (0.1, 0.1) m/s at 3 s.
    pub fn default_walk() -> Self {
        AutoScenario::walk(75, 0.02, 10.0)
    }

    /// The default walk and push with other horizon, period and duration.
    pub fn walk(horizon: usize, period: f64, duration: f64) -> Self {
        AutoScenario {
            horizon,
            lipm: Lipm::new(period, 0.80),
            params: AutoWalkParams::default(),
            weights: FootWeights::default(),
            duration,
            pushes: vec![Push {
                time: 3.0,
                dv: [0.1, 0.1],
            }],
            fall_margin: DEFAULT_FALL_MARGIN,
        }
    }

    /// Number of QPs of a full run.
    pub fn ticks(&self) -> usize {
        (self.duration / self.lipm.period + 1e-9).floor() as usize
    }

    /// The step cycle.
    pub fn schedule(&self) -> Result<Schedule, FootstepError> {
        Schedule::new(&self.params, self.lipm.period, self.horizon)
    }

    /// The offline cache.
    pub fn cache(&self) -> Result<Arc<FootCache>, FootstepError> {
        FootCache::new(self.schedule()?, self.lipm, self.weights).map(Arc::new)
    }
}

/// The variants of `simulate --footsteps auto`, named as the fixed-step
/// ones (clarabel with the `clarabel` feature).
pub const AUTO_VARIANTS: &[Variant] = &[
    #[cfg(feature = "clarabel")]
    Variant::CLARABEL,
    Variant::STRUCTURED_COLD_EXACT,
    Variant::STRUCTURED_WARM_EXACT,
    Variant::STRUCTURED_WARM_2ITER,
];

/// The footstep solver of a variant ([`AUTO_VARIANTS`]; other variants
/// have no footstep solver).
pub fn solver_for(variant: Variant, cache: &Arc<FootCache>) -> Option<Box<dyn FootTickSolver>> {
    #[cfg(feature = "clarabel")]
    if variant == Variant::CLARABEL {
        return Some(Box::new(super::dense::DenseFootMpc::new(
            cache.clone(),
            super::dense::Reference::Clarabel,
        )));
    }
    if !AUTO_VARIANTS.contains(&variant) {
        return None;
    }
    let options = auto_options(variant)?;
    Some(Box::new(FootstepMpc::new(cache.clone(), options)))
}

/// The loop options of a footstep variant: those of the fixed-step variant
/// of the same name ([`Variant::options`]), except `structured-warm-2iter`,
/// which runs in exact mode (still at most 2 iterations per tick). The
/// paper's add-only mode adds at most one row per iteration; after the
/// lateral push of 0.25 m/s the footstep QP's working set changes by some
/// 60 rows, which two added rows per tick do not follow before the robot
/// falls (at 4.1 s). The exact mode's bulk join of warm starts
/// ([`crate::tick::WARM_BULK_JOIN`]) brings a push's rows in at once, and
/// the robot steps out of the push. `None` for clarabel.
pub fn auto_options(variant: Variant) -> Option<SolveOptions> {
    let mut o = variant.options()?;
    if variant == Variant::STRUCTURED_WARM_2ITER {
        o.mode = Mode::Exact;
    }
    Some(o)
}

/// The exact cold options, the reference of every comparison.
pub fn cold_exact() -> SolveOptions {
    SolveOptions {
        start: Start::Cold,
        mode: Mode::Exact,
        max_iter: None,
    }
}

/// The ground of a walk with automatic footsteps: the step cycle and the
/// centres of the supports landed so far. A [`ClosedLoop`] of footstep
/// solvers steps on it; after each step the driver lands the foot the
/// answer placed ([`Landed::land`]).
#[derive(Debug, Clone)]
pub struct Landed {
    schedule: Schedule,
    centers: Vec<[f64; 2]>,
}

impl Landed {
    /// The supports fixed from the start of `schedule`.
    pub fn new(schedule: &Schedule) -> Self {
        Landed {
            centers: schedule.initial_centers(),
            schedule: schedule.clone(),
        }
    }

    /// The centres of the supports landed so far.
    pub fn centers(&self) -> &[[f64; 2]] {
        &self.centers
    }

    /// The support `i` as a rectangle, if landed.
    pub fn support(&self, i: usize) -> Option<Support> {
        let c = *self.centers.get(i)?;
        Some(support_of(&self.schedule, i, c))
    }

    /// Land variable foot 0 of a tick's answer where it was placed, if it
    /// starts at the next sample (and has not landed yet).
    pub fn land(&mut self, out: &FootTickOutput) {
        if let Some((_, c)) = self.landing(out) {
            self.centers.push(c);
        }
    }

    /// The support `out` lands at the next sample, if not landed yet:
    /// `(index, centre)`.
    fn landing(&self, out: &FootTickOutput) -> Option<(usize, [f64; 2])> {
        (out.lands && self.centers.len() == out.first_var).then_some((out.first_var, out.feet[0]))
    }
}

impl TickInterface for Box<dyn FootTickSolver> {
    type Ground = Landed;
    type Output = FootTickOutput;
    type Error = FootstepError;

    fn solve_tick(
        &mut self,
        ground: &Landed,
        tick: usize,
        state: &State,
    ) -> Result<FootTickOutput, FootstepError> {
        self.solve(&ground.centers, tick, state)
    }

    fn copy(&self) -> Self {
        self.boxed_clone()
    }

    fn report(out: &FootTickOutput) -> TickOutput {
        out.report()
    }

    fn margins(
        ground: &Landed,
        out: &FootTickOutput,
        sample: usize,
        capture_point: [f64; 2],
        zmp: [f64; 2],
    ) -> (f64, f64) {
        let sup = ground.schedule.support_of_sample(sample);
        let landing = ground
            .landing(out)
            .filter(|&(i, _)| i == sup)
            .map(|(i, c)| support_of(&ground.schedule, i, c));
        match ground.support(sup).or(landing) {
            Some(r) => (r.distance_outside(capture_point), r.rows().violation(zmp)),
            None => (f64::INFINITY, f64::INFINITY),
        }
    }
}

/// The closed loop of a footstep solver.
pub type AutoLoop = ClosedLoop<Box<dyn FootTickSolver>>;

/// `solver`'s closed loop over `scn` from rest ([`ClosedLoop::with_pushes`]).
pub fn auto_loop(solver: Box<dyn FootTickSolver>, scn: &AutoScenario, repeats: usize) -> AutoLoop {
    ClosedLoop::with_pushes(solver, scn.lipm, &scn.pushes, repeats)
}

/// Support `i` of `schedule` centred at `c`, as a plan rectangle.
pub fn support_of(schedule: &Schedule, i: usize, c: [f64; 2]) -> Support {
    Support {
        center: c,
        yaw: schedule.yaw(i),
        half_size: schedule.half_size(i),
        start: schedule.start_sample(i) as f64 * schedule.period,
    }
}

/// How far the landed feet lie outside their reachable regions (0 inside), m.
pub fn reach_violation(schedule: &Schedule, centers: &[[f64; 2]]) -> f64 {
    let mut v = 0.0f64;
    for i in 2..centers.len() {
        let (s, c) = schedule.yaw(i - 1).sin_cos();
        let d = [
            centers[i][0] - centers[i - 1][0],
            centers[i][1] - centers[i - 1][1],
        ];
        let local = [c * d[0] + s * d[1], -s * d[0] + c * d[1]];
        let (lo, hi) = schedule.reach(i);
        for a in 0..2 {
            v = v.max(lo[a] - local[a]).max(local[a] - hi[a]);
        }
    }
    v
}

/// A variant's closed loop with automatic footsteps, and what the fixed
/// mode's reports need.
#[derive(Debug, Clone)]
pub struct AutoRun {
    /// Records and the working sets, in the fixed mode's shape.
    pub run: VariantRun,
    /// Centres of the supports landed by the end.
    pub centers: Vec<[f64; 2]>,
    /// The landed feet and the planned ones at the first push (if any).
    pub feet_at_push: Vec<[f64; 2]>,
    /// Ticks whose final working set (rows and sides) differs from the
    /// cold exact one's (`None` for clarabel, which has none).
    pub active_set_mismatches: Option<usize>,
    /// Largest relative objective difference to the cold exact answer.
    pub objective_gap_max: f64,
    /// Largest distance of a landed foot outside its reachable region, m.
    pub reach_violation: f64,
    /// Mean CoM speed from the end of the first step to the end, m/s.
    pub mean_speed: f64,
    /// Largest number of QP variables and rows over the ticks, `2 (N +
    /// K_max)` each (jerks and feet on both axes; ZMP and reach rows).
    pub max_n_m: (usize, usize),
}

/// Run one variant with automatic footsteps, each tick checked against a
/// cold exact structured solve of the same QP (untimed). `dump_every`
/// dumps every k-th QP densely (those of the exact reference, returned
/// with the run).
pub fn run_auto(
    scn: &AutoScenario,
    cache: &Arc<FootCache>,
    variant: Variant,
    timing: Timing,
    dump_every: Option<usize>,
    progress: impl FnMut(usize),
) -> Result<(AutoRun, Vec<DumpedQp>), FootstepError> {
    let solver = solver_for(variant, cache).ok_or(FootstepError::NoFootstepSolver {
        variant: variant.name(),
    })?;
    Ok(run_auto_with(
        scn, cache, variant, solver, timing, dump_every, progress,
    ))
}

/// [`run_auto`] with a given solver, reported under the name of `variant`
/// (which decides the timing repeats and the exactness checks).
pub fn run_auto_with(
    scn: &AutoScenario,
    cache: &Arc<FootCache>,
    variant: Variant,
    solver: Box<dyn FootTickSolver>,
    timing: Timing,
    dump_every: Option<usize>,
    mut progress: impl FnMut(usize),
) -> (AutoRun, Vec<DumpedQp>) {
    let schedule = &cache.schedule;
    let repeats = if variant.is_interior_point() {
        timing.reference_repeats
    } else {
        timing.repeats
    };
    let mut lp = auto_loop(solver, scn, repeats);
    let mut ground = Landed::new(schedule);
    let mut reference = FootstepMpc::new(cache.clone(), cold_exact());
    let n = cache.n();
    let ticks = scn.ticks();
    let mut records = Vec::with_capacity(ticks);
    let mut working_sets = Vec::with_capacity(ticks);
    let mut diag = FootDiagnostics::default();
    let mut diag_ref = FootDiagnostics::default();
    let (mut fell_at, mut error) = (None, None);
    let mut mismatches = 0;
    let mut gap_max = 0.0f64;
    let mut feet_at_push = Vec::new();
    let push_time = scn.pushes.first().map(|p| p.time);
    let mut dumps = Vec::new();
    let mut prev_exact: Vec<qp_core::active_set::ActiveRow> = Vec::new();
    let mut speed_from = None;
    let mut prev_first_var: Option<usize> = None;
    let t_first = schedule.start_sample(2) as f64 * schedule.period;
    let kmax = schedule.max_variable_feet();
    for tick in 0..ticks {
        let centers = ground.centers().to_vec();
        let step = match lp.step(&ground) {
            Ok(s) => s,
            Err(e) => {
                fell_at = Some(e.t);
                error = Some(e.to_string());
                break;
            }
        };
        ground.land(&step.out);
        let (t, state) = (step.t, step.from);
        lp.solver().diagnose(&centers, tick, &state, &mut diag);
        working_sets.push(
            diag.working_set
                .iter()
                .map(|a| (a.row, a.side))
                .collect::<Vec<(usize, Side)>>(),
        );
        let r = match reference.solve(&centers, tick, &state) {
            Ok(r) => r,
            Err(e) => {
                fell_at = Some(t);
                error = Some(format!("tick {tick}: exact reference: {e}"));
                break;
            }
        };
        reference.diagnose(&centers, tick, &state, &mut diag_ref);
        let j_star = diag_ref.objective;
        let sub = (diag.objective - j_star) / j_star.abs().max(1e-9);
        if variant.is_exact() {
            gap_max = gap_max.max(sub.abs());
        }
        if !variant.is_interior_point() {
            let mut a: Vec<(usize, Side)> = working_sets[tick].clone();
            let mut b: Vec<(usize, Side)> =
                reference.active().iter().map(|x| (x.row, x.side)).collect();
            a.sort_by_key(|x| x.0);
            b.sort_by_key(|x| x.0);
            if a != b {
                mismatches += 1;
            }
        }
        if push_time.is_some_and(|p| (t - p).abs() < 0.5 * scn.lipm.period) {
            feet_at_push = centers.clone();
            feet_at_push.extend_from_slice(&diag.feet);
        }
        if let Some(every) = dump_every {
            if tick % every.max(1) == 0 {
                let mut layout = TickLayout::new(schedule);
                if let Err(e) = layout.fill(schedule, &centers, tick) {
                    fell_at = Some(t);
                    error = Some(format!("tick {tick}: dump: {e}"));
                    break;
                }
                layout.fill_free(&cache.pred, &state);
                let layout = &layout;
                let qp = DenseFootQp::build(cache, layout, &state);
                let mut warm = Vec::new();
                if let Some(pf) = prev_first_var.filter(|_| tick > 0) {
                    let land = layout.first_var == pf + 1;
                    shift_working_set(&prev_exact, n, layout.k_var, land, &mut warm);
                }
                dumps.push(DumpedQp {
                    tick,
                    qp: dense_to_jerk_qp(cache, &qp, layout, &state),
                    warm_start: warm,
                    active: reference.active().to_vec(),
                });
            }
            prev_exact.clear();
            prev_exact.extend_from_slice(reference.active());
            prev_first_var = Some(reference.rows().first_var);
        }
        if speed_from.is_none() && t + 1e-9 >= t_first {
            speed_from = Some((t, [state[0][0], state[1][0]]));
        }
        records.push(TickRecord::of(
            &step,
            &step.out.report(),
            r.active,
            diag.violation,
            sub,
        ));
        progress(tick);
        if step.fell(scn.fall_margin) {
            fell_at = Some(t + scn.lipm.period);
            break;
        }
    }
    let mean_speed = match (speed_from, records.last()) {
        (Some((t0, p0)), Some(last)) if last.t + scn.lipm.period > t0 + 1e-9 => {
            let len = path_length(&records, t0, p0);
            len / (last.t + scn.lipm.period - t0)
        }
        _ => 0.0,
    };
    let centers = ground.centers().to_vec();
    let run = AutoRun {
        reach_violation: reach_violation(schedule, &centers),
        run: VariantRun {
            variant,
            records,
            fell_at,
            error,
            working_sets,
        },
        centers,
        feet_at_push,
        active_set_mismatches: (!variant.is_interior_point()).then_some(mismatches),
        objective_gap_max: gap_max,
        mean_speed,
        max_n_m: (2 * (n + kmax), 2 * (n + kmax)),
    };
    (run, dumps)
}

/// Length of the CoM path from `(t0, p0)` on, by straight segments between
/// ticks: along a turning path, the speed the reference asks for.
fn path_length(records: &[TickRecord], t0: f64, p0: [f64; 2]) -> f64 {
    let mut prev = p0;
    let mut len = 0.0;
    for r in records.iter().filter(|r| r.t + 1e-9 >= t0) {
        len += (r.com[0] - prev[0]).hypot(r.com[1] - prev[1]);
        prev = r.com;
    }
    len
}

/// A dense footstep QP in the problem-file shape of the fixed mode, with
/// the cold start (every ZMP at its foot's centre, every new foot at the
/// centre of its reachable region) as its feasible `x0`.
pub fn dense_to_jerk_qp(
    cache: &FootCache,
    qp: &DenseFootQp,
    layout: &TickLayout,
    state: &State,
) -> crate::jerk_qp::DenseQp {
    let mut s0 = vec![0.0; layout.m()];
    layout.cold_rows(&mut s0);
    let mut d = FootDiagnostics::default();
    super::structured::point_from_rows(cache, layout, state, &s0, &mut d);
    let mut x0 = Vec::with_capacity(2 * qp.per_axis());
    for ax in 0..2 {
        x0.extend_from_slice(&d.jerks[ax]);
        x0.extend(d.feet.iter().map(|f| f[ax]));
    }
    crate::jerk_qp::DenseQp {
        h: qp.h.clone(),
        g: qp.g.clone(),
        a: qp.a.clone(),
        lb: qp.lb.clone(),
        ub: qp.ub.clone(),
        x0,
    }
}

/// Whether the robot survives `scn` (no fall and no solver error within
/// its duration) with the structured warm exact solver.
pub fn survives_auto(scn: &AutoScenario, cache: &Arc<FootCache>) -> bool {
    let schedule = &cache.schedule;
    let solver = Box::new(FootstepMpc::new(
        cache.clone(),
        Variant::STRUCTURED_WARM_EXACT
            .options()
            .unwrap_or_else(cold_exact),
    ));
    let mut lp = auto_loop(solver, scn, 1);
    let mut ground = Landed::new(schedule);
    for _ in 0..scn.ticks() {
        match lp.step(&ground) {
            Ok(s) if !s.fell(scn.fall_margin) => ground.land(&s.out),
            _ => return false,
        }
    }
    true
}

/// Whether the robot survives the fixed-step `scn` with the structured warm
/// exact solver.
pub fn survives_fixed(scn: &Scenario) -> bool {
    let Ok(cache) = fixed::cache_for(scn) else {
        return false;
    };
    let table = scn.table();
    let solver = Variant::STRUCTURED_WARM_EXACT.solver(&cache);
    let mut lp = fixed::ClosedLoop::new(solver, scn, 1);
    for _ in 0..scn.ticks() {
        match lp.step(&table) {
            Ok(s) if !s.fell(scn.fall_margin) => {}
            _ => return false,
        }
    }
    true
}

/// The largest push `v` (m/s, to `resolution`) along `axis` (0 = x, 1 = y)
/// at time `at` that `survives(v)` within `[0, max]`, by bisection
/// (assuming survival is monotone in `v`). `None` if even no push falls.
pub fn bisect_push(
    mut survives: impl FnMut(f64) -> bool,
    max: f64,
    resolution: f64,
) -> Option<f64> {
    if !survives(0.0) {
        return None;
    }
    if survives(max) {
        return Some(max);
    }
    let (mut lo, mut hi) = (0.0f64, max);
    while hi - lo > resolution {
        let mid = 0.5 * (lo + hi);
        if survives(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(lo)
}

/// A push of `v` m/s along `axis` at `at` s.
pub fn push_along(axis: usize, at: f64, v: f64) -> Push {
    let mut dv = [0.0; 2];
    dv[axis.min(1)] = v;
    Push { time: at, dv }
}

/// The plan of the landed feet, for the fixed mode's top view.
pub fn landed_plan(schedule: &Schedule, centers: &[[f64; 2]]) -> Result<FootstepPlan, String> {
    let supports = centers
        .iter()
        .enumerate()
        .map(|(i, &c)| support_of(schedule, i, c))
        .collect();
    FootstepPlan::new(supports).map_err(|e| e.to_string())
}
