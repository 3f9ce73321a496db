//! Closed-loop simulation: each variant runs its own loop over the same
//! scenario; per tick it is timed (state in, first jerk out) and compared
//! with an exact solve of the very same QP.

use std::sync::Arc;
use std::time::Instant;

use qp_core::active_set::{ActiveRow, Mode};

use crate::cache::{MpcCache, State, Weights};
use crate::dense::{CholeskyMpc, GramSchmidtMpc};
use crate::horizon::Horizon;
use crate::model::Lipm;
use crate::plan::{FootstepPlan, PlanTable, WalkParams};
use crate::reference::{ClarabelMpc, DenseQp};
use crate::structured::{shift_working_set, SolveOptions, Start, StructuredMpc, TickOutput};

/// The variants `simulate` compares, by their command-line names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variant {
    /// Generic interior point (clarabel), the role of QL in the paper.
    Clarabel,
    /// Dense Cholesky, cold start, add-only: the paper's PLDP.
    CholeskyColdAddOnly,
    /// Dense Cholesky, warm start, add-only, at most 2 iterations: the paper's real-time scheme.
    CholeskyWarm2Iter,
    /// Gram-Schmidt (Gill et al.), cold start, add-only.
    GramSchmidtColdAddOnly,
    /// Structured Gram, cold start, exact.
    StructuredColdExact,
    /// Structured Gram, warm start, exact.
    StructuredWarmExact,
    /// Structured Gram, warm start, add-only, at most 2 iterations.
    StructuredWarm2Iter,
}

impl Variant {
    /// Every variant, in the order of the issue.
    pub const ALL: [Variant; 7] = [
        Variant::Clarabel,
        Variant::CholeskyColdAddOnly,
        Variant::CholeskyWarm2Iter,
        Variant::GramSchmidtColdAddOnly,
        Variant::StructuredColdExact,
        Variant::StructuredWarmExact,
        Variant::StructuredWarm2Iter,
    ];

    /// Command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Clarabel => "clarabel",
            Variant::CholeskyColdAddOnly => "cholesky-cold-add-only",
            Variant::CholeskyWarm2Iter => "cholesky-warm-2iter",
            Variant::GramSchmidtColdAddOnly => "gram-schmidt-cold-add-only",
            Variant::StructuredColdExact => "structured-cold-exact",
            Variant::StructuredWarmExact => "structured-warm-exact",
            Variant::StructuredWarm2Iter => "structured-warm-2iter",
        }
    }

    /// The variant of a command-line name.
    pub fn from_name(s: &str) -> Option<Variant> {
        Variant::ALL.into_iter().find(|v| v.name() == s)
    }

    /// Loop options (none for clarabel).
    pub fn options(self) -> Option<SolveOptions> {
        let (start, mode, max_iter) = match self {
            Variant::Clarabel => return None,
            Variant::CholeskyColdAddOnly | Variant::GramSchmidtColdAddOnly => {
                (Start::Cold, Mode::AddOnly, None)
            }
            Variant::CholeskyWarm2Iter | Variant::StructuredWarm2Iter => {
                (Start::Warm, Mode::AddOnly, Some(2))
            }
            Variant::StructuredColdExact => (Start::Cold, Mode::Exact, None),
            Variant::StructuredWarmExact => (Start::Warm, Mode::Exact, None),
        };
        Some(SolveOptions {
            start,
            mode,
            max_iter,
        })
    }

    /// Whether the variant solves each QP exactly (its QPs are dumped).
    pub fn is_exact(self) -> bool {
        matches!(
            self,
            Variant::Clarabel | Variant::StructuredColdExact | Variant::StructuredWarmExact
        )
    }
}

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
    /// The notes' default: N = 75, T = 20 ms, h = 0.8 m, 10 s, turning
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

/// One per-tick solver of any variant, for closed loops (this one's and the
/// benchmarks').
#[derive(Clone)]
pub enum Solver {
    /// The structured Gram backend.
    Structured(StructuredMpc),
    /// Dense Cholesky, `M` rebuilt per tick.
    Cholesky(CholeskyMpc),
    /// Dense Gram-Schmidt, `M` rebuilt per tick.
    GramSchmidt(GramSchmidtMpc),
    /// clarabel (setup and solve per QP).
    Clarabel(ClarabelMpc),
}

impl Solver {
    /// The solver `simulate` runs for `variant`.
    pub fn new(variant: Variant, cache: &Arc<MpcCache>) -> Self {
        match (variant, variant.options()) {
            (Variant::Clarabel, _) | (_, None) => Solver::Clarabel(ClarabelMpc::new(cache.clone())),
            (Variant::CholeskyColdAddOnly | Variant::CholeskyWarm2Iter, Some(o)) => {
                Solver::Cholesky(CholeskyMpc::new(cache.clone(), o))
            }
            (Variant::GramSchmidtColdAddOnly, Some(o)) => {
                Solver::GramSchmidt(GramSchmidtMpc::new(cache.clone(), o))
            }
            (_, Some(o)) => Solver::Structured(StructuredMpc::new(cache.clone(), o)),
        }
    }

    /// Solve tick `tick` from `state` (errors as one-line text).
    #[inline]
    pub fn solve(
        &mut self,
        table: &PlanTable,
        tick: usize,
        state: &State,
    ) -> Result<TickOutput, String> {
        match self {
            Solver::Structured(s) => s.solve(table, tick, state).map_err(|e| e.to_string()),
            Solver::Cholesky(s) => s.solve(table, tick, state).map_err(|e| e.to_string()),
            Solver::GramSchmidt(s) => s.solve(table, tick, state).map_err(|e| e.to_string()),
            Solver::Clarabel(s) => s.solve(table, tick, state).map_err(|e| e.to_string()),
        }
    }

    /// Jerks `[U_x; U_y]` of the last solve (untimed).
    fn jerks(&mut self, n: usize, out: &mut [f64]) {
        match self {
            Solver::Structured(s) => {
                let (ux, uy) = out.split_at_mut(n);
                s.jerk_trajectory([ux, uy]);
            }
            Solver::Cholesky(s) => out.copy_from_slice(s.jerks()),
            Solver::GramSchmidt(s) => out.copy_from_slice(s.jerks()),
            Solver::Clarabel(s) => out.copy_from_slice(s.jerks()),
        }
    }

    /// Final working set of the last solve (empty for clarabel).
    fn working_set(&self, out: &mut Vec<(usize, qp_core::active_set::Side)>) {
        out.clear();
        let active = match self {
            Solver::Structured(s) => s.active(),
            Solver::Cholesky(s) => s.active(),
            Solver::GramSchmidt(s) => s.active(),
            Solver::Clarabel(_) => &[],
        };
        out.extend(active.iter().map(|a| (a.row, a.side)));
    }

    fn horizon(&mut self) -> &Horizon {
        match self {
            Solver::Structured(s) => s.horizon(),
            Solver::Cholesky(s) => s.horizon(),
            Solver::GramSchmidt(s) => s.horizon(),
            Solver::Clarabel(s) => s.horizon(),
        }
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
    let lipm = cache.lipm;
    let mut solver = Solver::new(variant, cache);
    let mut reference = StructuredMpc::new(
        cache.clone(),
        SolveOptions {
            start: Start::Cold,
            mode: Mode::Exact,
            max_iter: None,
        },
    );
    let ticks = scn.ticks();
    let mut state: State = [[0.0; 3]; 2];
    let mut records = Vec::with_capacity(ticks);
    let mut dumps = Vec::new();
    let mut u = vec![0.0; 2 * n];
    let mut u_ref = vec![0.0; 2 * n];
    let mut z = [vec![0.0; n], vec![0.0; n]];
    let mut prev_exact: Vec<ActiveRow> = Vec::new();
    let mut warm_set = Vec::new();
    let mut fell_at = None;
    let mut error = None;
    let period = lipm.period;
    let mut pushes_done = vec![false; scn.pushes.len()];
    let mut working_sets = Vec::with_capacity(ticks);

    for tick in 0..ticks {
        let t = tick as f64 * period;
        for (p, done) in scn.pushes.iter().zip(pushes_done.iter_mut()) {
            if !*done && t + 1e-9 >= p.time {
                state[0][1] += p.dv[0];
                state[1][1] += p.dv[1];
                *done = true;
            }
        }

        let repeats = if variant == Variant::Clarabel {
            timing.reference_repeats
        } else {
            timing.repeats
        };
        let mut best = f64::INFINITY;
        for _ in 1..repeats.max(1) {
            let mut trial = solver.clone();
            let started = Instant::now();
            let out = trial.solve(table, tick, &state);
            let dt = started.elapsed().as_secs_f64();
            std::hint::black_box(&out);
            best = best.min(dt);
        }
        let started = Instant::now();
        let out = solver.solve(table, tick, &state);
        let elapsed = best.min(started.elapsed().as_secs_f64());
        let out = match out {
            Ok(o) => o,
            Err(e) => {
                error = Some(format!("tick {tick}: {e}"));
                fell_at = Some(t);
                break;
            }
        };

        // Untimed diagnostics: the answer's whole trajectory, the exact
        // solution of the same QP, sub-optimality.
        let mut ws = Vec::new();
        solver.working_set(&mut ws);
        working_sets.push(ws);
        solver.jerks(n, &mut u);
        let hz = solver.horizon();
        for ax in 0..2 {
            cache.zmp_from_jerk(&state[ax], &u[ax * n..(ax + 1) * n], &mut z[ax]);
        }
        let zmp_violation = hz.violation([&z[0], &z[1]]);
        let (active_exact, j_star) = match reference.solve(table, tick, &state) {
            Ok(r) => {
                let (ux, uy) = u_ref.split_at_mut(n);
                reference.jerk_trajectory([ux, uy]);
                let zr = &reference.horizon().center;
                (
                    r.active,
                    cache.full_cost(&state, [&zr[0], &zr[1]], [&u_ref[..n], &u_ref[n..]]),
                )
            }
            Err(e) => {
                error = Some(format!("tick {tick}: exact reference: {e}"));
                fell_at = Some(t);
                break;
            }
        };
        let zr = &hz.center;
        let j = cache.full_cost(&state, [&zr[0], &zr[1]], [&u[..n], &u[n..]]);
        let suboptimality = (j - j_star) / j_star.max(1e-9);

        if let Some(d) = dump {
            if tick % d.every.max(1) == 0 {
                let qp = DenseQp::build(cache, reference.horizon(), &state);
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

        // Apply the first jerk: exact integration.
        for ax in 0..2 {
            state[ax] = lipm.step(&state[ax], out.jerk[ax]);
        }
        let com = [state[0][0], state[1][0]];
        let zmp = [lipm.zmp(&state[0]), lipm.zmp(&state[1])];
        let cp = [lipm.capture_point(&state[0]), lipm.capture_point(&state[1])];
        let support = table.support_at_sample(tick + 1);
        let capture_margin = support.distance_outside(cp);
        let closed_loop_violation = table.rows_at(tick + 1).violation(zmp);
        records.push(TickRecord {
            tick,
            t,
            time_us: elapsed * 1e6,
            iterations: out.iterations,
            active: out.active,
            active_exact,
            zmp_violation: zmp_violation.max(closed_loop_violation).max(0.0),
            suboptimality,
            com,
            zmp,
            capture_point: cp,
            capture_margin,
            jerk: out.jerk,
        });
        progress(tick);
        let finite = state.iter().flatten().all(|x| x.is_finite());
        if !finite || capture_margin > scn.fall_margin {
            fell_at = Some(t + period);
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
