//! The walking benchmarks: the QP sequence of `lmpc-walking simulate`'s
//! closed loops, per variant, and the scaling of the structured solver
//! with the horizon `N`, in two families ([`Preview`]): the default 1.5 s
//! preview at every N (`T = 1.5 s / N`, what `simulate --horizon N` runs),
//! and `T = 20 ms` at every N (the preview grows with N).
//!
//! A [`WalkLoop`] is one variant's closed loop run by the stepper `simulate`
//! runs (`lmpc_walking::closed_loop::ClosedLoop`): per tick, the scenario's
//! pushes, one solve from the current state (the timed online work, state
//! in, first jerk out), then the LIPM stepped with the first jerk. The
//! untimed diagnostics of `simulate` (exact reference solve,
//! sub-optimality) are left out; the closed-loop ZMP is checked against the
//! support after every tick, and the loop starts over after its last tick.

use lmpc_walking::cache::{MpcCache, State};
use lmpc_walking::closed_loop::{cache_for, ClosedLoop, Scenario};
use lmpc_walking::dense_mpc::CholeskyMpc;
use lmpc_walking::plan::PlanTable;
use lmpc_walking::structured::StructuredMpc;
use lmpc_walking::tick::{SolveOptions, Start, TickOutput, TickSolver};
use lmpc_walking::variants::Variant;
use qp_core::Mode;
use std::sync::Arc;
use std::time::Instant;

/// Horizons of the scaling sweep (`m = 2N` rows, `n = 2N` variables).
pub const SCALING_HORIZONS: [usize; 5] = [16, 32, 75, 150, 300];

/// How the sample period of a scaling row follows its horizon.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preview {
    /// The default scenario's preview `N T = 1.5 s` at every N:
    /// `T = 1.5 s / N`, exactly what `lmpc-walking simulate --horizon N`
    /// runs. The same walk at every N; N only sets the time resolution and
    /// the QP size.
    Constant,
    /// `T = 20 ms` at every N (the default scenario's period): the preview
    /// `N T` grows from 0.32 s (N = 16, too short to walk) to 6 s (N = 300,
    /// more future steps in view, more active rows).
    FixedPeriod,
}

impl Preview {
    /// Both, in table order (the primary family first).
    pub const ALL: [Preview; 2] = [Preview::Constant, Preview::FixedPeriod];

    /// Sample period of horizon `n` in this family, s.
    pub fn period(self, n: usize) -> f64 {
        match self {
            Preview::Constant => {
                lmpc_walking::simulate::horizon_and_period(Some(n), None)
                    .expect("scaling horizon within simulate's limits")
                    .1
            }
            Preview::FixedPeriod => lmpc_walking::simulate::DEFAULT_PERIOD_S,
        }
    }
}

/// The solvers of the scaling sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScalingSolver {
    /// `structured-warm-exact`.
    StructuredWarmExact,
    /// `structured-cold-exact`.
    StructuredColdExact,
    /// Dense Cholesky (qp-core's `GramCholesky<DenseRows>` on `M = D
    /// blockdiag(R, R)` rebuilt per tick), cold start, exact mode: the same
    /// QP and answer as the structured exact variants.
    CholeskyColdExact,
}

impl ScalingSolver {
    /// All three, in table order.
    pub const ALL: [ScalingSolver; 3] = [
        ScalingSolver::StructuredWarmExact,
        ScalingSolver::StructuredColdExact,
        ScalingSolver::CholeskyColdExact,
    ];

    /// Name in tables and bench ids.
    pub fn name(self) -> &'static str {
        match self {
            ScalingSolver::StructuredWarmExact => "structured-warm-exact",
            ScalingSolver::StructuredColdExact => "structured-cold-exact",
            ScalingSolver::CholeskyColdExact => "cholesky-cold-exact",
        }
    }
}

/// A per-tick solver of any variant: the one `simulate` runs.
pub type WalkSolver = Box<dyn TickSolver>;

/// The solver of a scaling row.
pub fn for_scaling(which: ScalingSolver, cache: &Arc<MpcCache>) -> WalkSolver {
    let exact = |start| SolveOptions {
        start,
        mode: Mode::Exact,
        max_iter: None,
    };
    let cache = cache.clone();
    match which {
        ScalingSolver::StructuredWarmExact => {
            Box::new(StructuredMpc::new(cache, exact(Start::Warm)))
        }
        ScalingSolver::StructuredColdExact => {
            Box::new(StructuredMpc::new(cache, exact(Start::Cold)))
        }
        ScalingSolver::CholeskyColdExact => Box::new(CholeskyMpc::new(cache, exact(Start::Cold))),
    }
}

/// One variant's closed loop over a scenario, one tick per call.
pub struct WalkLoop {
    /// The scenario.
    pub scn: Scenario,
    cache: Arc<MpcCache>,
    table: PlanTable,
    lp: ClosedLoop,
    fresh: WalkSolver,
    /// Largest closed-loop ZMP violation seen, m.
    pub zmp_violation: f64,
    /// First time the capture point left the support by more than the
    /// scenario's fall margin (`simulate` stops a variant there; this loop
    /// carries on), s.
    pub fell_at: Option<f64>,
    repeats: usize,
}

/// What one tick did.
#[derive(Debug, Clone, Copy)]
pub struct TickSample {
    /// The tick.
    pub tick: usize,
    /// State in to first jerk out, s.
    pub seconds: f64,
    /// The solver's report.
    pub out: TickOutput,
    /// The state the QP was solved from.
    pub state: State,
}

impl WalkLoop {
    /// A loop of `solver` over `scn` (cache and plan table built here).
    pub fn new(scn: Scenario, make: impl FnOnce(&Arc<MpcCache>) -> WalkSolver) -> WalkLoop {
        let cache = cache_for(&scn).expect("valid scenario");
        let table = scn.table();
        let solver = make(&cache);
        WalkLoop {
            lp: ClosedLoop::new(solver.clone(), &scn, 1),
            fresh: solver,
            cache,
            table,
            scn,
            zmp_violation: 0.0,
            fell_at: None,
            repeats: 1,
        }
    }

    /// Each tick's QP is solved this many times, `repeats - 1` of them on
    /// clones of the solver (made outside the timed region) and the last on
    /// the loop's own solver; the fastest time is reported (as
    /// `simulate --repeat`). 1 (the default) = single shot.
    pub fn repeats(&self) -> usize {
        self.repeats
    }

    /// The same loop, each QP timed as the best of `repeats` solves.
    pub fn with_repeats(mut self, repeats: usize) -> WalkLoop {
        self.repeats = repeats.max(1);
        self.lp = ClosedLoop::new(self.fresh.clone(), &self.scn, self.repeats);
        self
    }

    /// The loop of a `simulate` variant.
    pub fn variant(scn: Scenario, variant: Variant) -> WalkLoop {
        WalkLoop::new(scn, |c| variant.solver(c))
    }

    /// The loop of a scaling solver.
    pub fn scaling(scn: Scenario, which: ScalingSolver) -> WalkLoop {
        WalkLoop::new(scn, |c| for_scaling(which, c))
    }

    /// Number of QPs in a full run.
    pub fn ticks(&self) -> usize {
        self.scn.ticks()
    }

    /// The cache (for `n`, `m`).
    pub fn cache(&self) -> &MpcCache {
        &self.cache
    }

    /// Back to tick 0, initial state, a fresh solver (no warm start).
    pub fn restart(&mut self) {
        self.lp.restart(self.fresh.clone());
    }

    /// Run the next tick (restarting after the last one): pushes, the timed
    /// solve, then the LIPM step with the first jerk. Panics on a solver
    /// error or a closed-loop ZMP outside the support by more than 1e-9 m.
    pub fn step(&mut self) -> TickSample {
        if self.lp.tick() >= self.ticks() {
            self.restart();
        }
        let s = self.lp.step(&self.table).unwrap_or_else(|e| panic!("{e}"));
        let (tick, v) = (s.tick, s.zmp_violation);
        assert!(
            v <= 1e-9,
            "tick {tick}: closed-loop ZMP outside the support by {v:e}"
        );
        self.zmp_violation = self.zmp_violation.max(v);
        if self.fell_at.is_none() && s.capture_margin > self.scn.fall_margin {
            self.fell_at = Some(s.t + self.scn.lipm.period);
        }
        TickSample {
            tick,
            seconds: s.seconds,
            out: s.out,
            state: s.from,
        }
    }

    /// Solve tick `tick` from `state` with this loop's solver, timed,
    /// without advancing the loop (for clarabel on a subset of another
    /// loop's QPs).
    pub fn solve_at(&mut self, tick: usize, state: &State) -> (f64, TickOutput) {
        let solver = self.lp.solver_mut();
        let started = Instant::now();
        let out = solver.solve(&self.table, tick, state);
        let seconds = started.elapsed().as_secs_f64();
        (seconds, out.unwrap_or_else(|e| panic!("tick {tick}: {e}")))
    }
}

/// Per-QP statistics of a run.
#[derive(Debug, Clone, Copy)]
pub struct RunStats {
    /// QPs timed.
    pub count: usize,
    /// Median, s.
    pub median: f64,
    /// Mean, s.
    pub mean: f64,
    /// 99th percentile (nearest rank), s.
    pub p99: f64,
    /// Maximum, s.
    pub max: f64,
    /// Mean iterations.
    pub iterations: f64,
    /// Mean active-set size.
    pub active: f64,
}

impl RunStats {
    /// From per-QP times and outputs.
    pub fn new(samples: &[(f64, TickOutput)]) -> RunStats {
        let mut t: Vec<f64> = samples.iter().map(|s| s.0).collect();
        t.sort_by(|a, b| a.total_cmp(b));
        let count = t.len();
        let k = count.max(1) as f64;
        let rank = |q: f64| t[((q * count as f64).ceil() as usize).clamp(1, count) - 1];
        RunStats {
            count,
            median: crate::median(&t),
            mean: t.iter().sum::<f64>() / k,
            p99: rank(0.99),
            max: *t.last().unwrap_or(&f64::NAN),
            iterations: samples.iter().map(|s| s.1.iterations as f64).sum::<f64>() / k,
            active: samples.iter().map(|s| s.1.active as f64).sum::<f64>() / k,
        }
    }
}

/// A whole closed loop, after an untimed pass over its first `warmup` ticks
/// (then restarted from scratch): per-QP samples, the largest closed-loop
/// ZMP violation and the fall time, if any.
pub fn run_loop(mut lp: WalkLoop, warmup: usize) -> (Vec<(f64, TickOutput)>, f64, Option<f64>) {
    for _ in 0..warmup.min(lp.ticks()) {
        lp.step();
    }
    lp.restart();
    lp.fell_at = None;
    let samples = (0..lp.ticks())
        .map(|_| {
            let s = lp.step();
            (s.seconds, s.out)
        })
        .collect();
    (samples, lp.zmp_violation, lp.fell_at)
}

/// clarabel on every `every`-th QP of the `structured-cold-exact` loop of
/// `scn` (the same QPs, states included, as the exact variant's loop).
pub fn clarabel_subset(scn: &Scenario, every: usize) -> Vec<(f64, TickOutput)> {
    let mut exact = WalkLoop::variant(scn.clone(), Variant::STRUCTURED_COLD_EXACT);
    let mut clar = WalkLoop::variant(scn.clone(), Variant::CLARABEL);
    let mut out = Vec::new();
    for _ in 0..exact.ticks() {
        let s = exact.step();
        if s.tick.is_multiple_of(every.max(1)) {
            let (secs, o) = clar.solve_at(s.tick, &s.state);
            // Same QP: the same first jerk, to the reference's accuracy.
            for ax in 0..2 {
                let d = (o.jerk[ax] - s.out.jerk[ax]).abs();
                assert!(
                    d <= 1e-4 * (1.0 + s.out.jerk[ax].abs()),
                    "tick {}: clarabel jerk {:?} vs exact {:?}",
                    s.tick,
                    o.jerk,
                    s.out.jerk
                );
            }
            out.push((secs, o));
        }
    }
    out
}

/// Least-squares slope of `log y` against `log x`.
pub fn loglog_slope(points: &[(f64, f64)]) -> f64 {
    let pts: Vec<(f64, f64)> = points.iter().map(|(x, y)| (x.ln(), y.ln())).collect();
    let k = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / k;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / k;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    sxy / sxx
}

/// The scenario of a scaling row: the default walk (turning steps, push
/// at 3 s) with horizon `n` and the period `preview` gives it, over
/// `duration` s.
pub fn scaling_scenario(n: usize, preview: Preview, duration: f64) -> Scenario {
    let default = Scenario::default_walk();
    let mut scn = Scenario::walk(n, preview.period(n), duration, 0.1);
    scn.pushes = default.pushes;
    scn
}

#[cfg(test)]
mod tests {
    use super::*;
    use lmpc_walking::closed_loop::{run_variant, Timing};

    #[test]
    fn loglog_slope_recovers_exponents() {
        let pts: Vec<(f64, f64)> = [16.0, 32.0, 75.0, 150.0, 300.0]
            .iter()
            .map(|&n: &f64| (n, 3e-7 * n.powf(1.3)))
            .collect();
        assert!((loglog_slope(&pts) - 1.3).abs() < 1e-12);
        let flat: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, 2.0)).collect();
        assert!(loglog_slope(&flat).abs() < 1e-12);
    }

    #[test]
    fn walk_loop_matches_simulate() {
        // The bench loop must be the loop `simulate` runs: the same jerks,
        // iterations and active sets tick by tick, push included.
        // (A horizon of 20 samples falls at 2.2 s: too short to walk.)
        let scn = Scenario::walk(50, 0.02, 3.4, 0.1);
        assert_eq!(scn.pushes[0].time, 3.0);
        let cache = cache_for(&scn).unwrap();
        let table = scn.table();
        for v in [
            Variant::STRUCTURED_WARM_EXACT,
            Variant::CHOLESKY_WARM_2ITER,
            Variant::GRAM_SCHMIDT_COLD_ADD_ONLY,
        ] {
            let timing = Timing {
                repeats: 1,
                reference_repeats: 1,
            };
            let (run, _) = run_variant(&scn, &cache, &table, v, None, timing, |_| {});
            assert!(
                run.error.is_none() && run.fell_at.is_none(),
                "{v:?}: {:?} {:?}",
                run.error,
                run.fell_at
            );
            let mut lp = WalkLoop::variant(scn.clone(), v);
            assert_eq!(lp.ticks(), run.records.len());
            for rec in &run.records {
                let s = lp.step();
                assert_eq!(s.tick, rec.tick);
                assert_eq!(s.out.jerk, rec.jerk, "{v:?} tick {}", rec.tick);
                assert_eq!(s.out.iterations, rec.iterations);
                assert_eq!(s.out.active, rec.active);
            }
            // And it starts over, from scratch, after the last tick.
            let again = lp.step();
            assert_eq!(again.tick, 0);
            assert_eq!(again.out.jerk, run.records[0].jerk);
        }
    }

    #[test]
    fn clarabel_subset_agrees_with_the_exact_loop() {
        let scn = Scenario::walk(16, 0.02, 0.4, 0.1);
        let s = clarabel_subset(&scn, 5);
        assert_eq!(s.len(), 4);
        let stats = RunStats::new(&s);
        assert!(stats.iterations >= 3.0, "{stats:?}");
    }

    #[test]
    fn scaling_scenarios_have_m_2n() {
        for n in SCALING_HORIZONS {
            for preview in Preview::ALL {
                let scn = scaling_scenario(n, preview, 0.1);
                let lp = WalkLoop::scaling(scn, ScalingSolver::StructuredWarmExact);
                assert_eq!(lp.cache().num_rows(), 2 * n);
                assert_eq!(lp.cache().num_vars(), 2 * n);
            }
        }
    }

    #[test]
    fn scaling_families_set_the_period() {
        let default = Scenario::default_walk();
        for n in SCALING_HORIZONS {
            let c = scaling_scenario(n, Preview::Constant, 10.0);
            assert!(
                (c.horizon as f64 * c.lipm.period - 1.5).abs() < 1e-12,
                "N = {n}"
            );
            let f = scaling_scenario(n, Preview::FixedPeriod, 10.0);
            assert_eq!(f.lipm.period, default.lipm.period);
            for scn in [c, f] {
                assert_eq!(scn.horizon, n);
                assert_eq!(scn.pushes, default.pushes);
            }
        }
        // N = 75 is the default scenario in both families.
        let c = scaling_scenario(75, Preview::Constant, 10.0);
        assert_eq!(c.lipm.period, default.lipm.period);
        assert_eq!(c.ticks(), default.ticks());
        // The same period as `simulate --horizon 16`: 93.75 ms.
        assert_eq!(Preview::Constant.period(16), 0.09375);
    }

    #[test]
    fn repeats_time_clones_and_leave_the_loop_unchanged() {
        // Best-of-3 timing must run the same closed loop as single shots:
        // the same jerks, iterations and active sets tick by tick (a warm
        // solver solving twice on itself would change its warm start).
        let scn = scaling_scenario(32, Preview::Constant, 3.5);
        for which in ScalingSolver::ALL {
            let mut one = WalkLoop::scaling(scn.clone(), which);
            let mut three = WalkLoop::scaling(scn.clone(), which).with_repeats(3);
            assert_eq!(three.repeats(), 3);
            for _ in 0..one.ticks() {
                let (a, b) = (one.step(), three.step());
                assert_eq!(a.tick, b.tick);
                assert_eq!(a.out.jerk, b.out.jerk, "{which:?} tick {}", a.tick);
                assert_eq!(a.out.iterations, b.out.iterations);
                assert_eq!(a.out.active, b.out.active);
                assert!(b.seconds > 0.0 && b.seconds.is_finite());
            }
            assert!(one.fell_at.is_none() && three.fell_at.is_none());
        }
    }
}
