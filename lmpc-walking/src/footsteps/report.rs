//! `simulate --footsteps auto` and `push-limit` as library functions: the
//! variants' closed loops with automatic footsteps, written in the fixed
//! mode's formats (`summary.json` with the same keys, `timings.csv`,
//! `trace.csv`, `trajectory.csv`, `--dump-qps` problem files, the figures),
//! plus `footsteps.json` (the landed feet, the plan at the push, the
//! footstep checks) and `footsteps_top_view.svg`.

use std::path::Path;
use std::sync::Arc;

use serde::Serialize;

use crate::closed_loop::{DumpedQp, Scenario, Timing, VariantRun};
use crate::report::{self, SimulationResult};
use crate::simulate::{run_variants, write_outputs, ModeRuns, SimulateConfig};
use crate::variants::Variant;

use super::phase::FootCache;

use super::walk::{
    bisect_push, push_along, run_auto, survives_auto, survives_fixed, AutoRun, AutoScenario,
    AUTO_VARIANTS,
};

/// The footstep checks of one variant, in `footsteps.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FootstepSummary {
    /// Variant name.
    pub name: String,
    /// Mean CoM speed after the first step, m/s.
    pub mean_speed: f64,
    /// Ticks whose final working set differs from the cold exact one's
    /// (null for clarabel).
    pub active_set_mismatches: Option<usize>,
    /// Largest relative objective difference to the cold exact answer
    /// (exact variants; 0 for the others).
    pub objective_gap_max: f64,
    /// Largest distance of a landed foot outside its reachable region, m.
    pub reach_violation_max: f64,
    /// Supports landed by the end (the two initial ones included).
    pub supports: usize,
    /// Their centres.
    pub centers: Vec<[f64; 2]>,
    /// The landed and planned feet at the first push.
    pub feet_at_push: Vec<[f64; 2]>,
}

/// What `simulate --footsteps auto` produced.
#[derive(Debug, Clone)]
pub struct AutoResult {
    /// Summary and runs in the fixed mode's shape.
    pub result: SimulationResult,
    /// Per variant, the footstep checks.
    pub footsteps: Vec<FootstepSummary>,
    /// The reference run's landed feet and the plan at the push.
    pub reference: AutoRun,
}

fn footstep_summary(r: &AutoRun) -> FootstepSummary {
    FootstepSummary {
        name: r.run.variant.name().to_string(),
        mean_speed: r.mean_speed,
        active_set_mismatches: r.active_set_mismatches,
        objective_gap_max: r.objective_gap_max,
        reach_violation_max: r.reach_violation,
        supports: r.centers.len(),
        centers: r.centers.clone(),
        feet_at_push: r.feet_at_push.clone(),
    }
}

/// The automatic-footstep mode of `simulate`: the scenario and its cache.
struct AutoMode<'a> {
    scn: &'a AutoScenario,
    cache: Arc<FootCache>,
}

impl ModeRuns for AutoMode<'_> {
    type Run = AutoRun;

    fn run(
        &self,
        variant: Variant,
        every: Option<usize>,
        timing: Timing,
        progress: &mut dyn FnMut(usize),
    ) -> Result<(AutoRun, Vec<DumpedQp>), String> {
        run_auto(self.scn, &self.cache, variant, timing, every, progress).map_err(|e| e.to_string())
    }

    fn variant_run(run: &AutoRun) -> &VariantRun {
        &run.run
    }

    fn size(&self, runs: &[&AutoRun]) -> (usize, usize) {
        runs.iter()
            .fold((0, 0), |(n, m), r| (n.max(r.max_n_m.0), m.max(r.max_n_m.1)))
    }

    fn header(&self) -> (usize, usize, f64, f64) {
        let scn = self.scn;
        (scn.ticks(), scn.horizon, scn.lipm.period, scn.duration)
    }
}

/// Run the variants (each of [`AUTO_VARIANTS`]) with automatic footsteps
/// ([`run_variants`]); with `dump = (dir, every)` the QPs of the first
/// exact structured variant's loop are written to `dir`.
pub fn run_all_auto(
    scn: &AutoScenario,
    variants: &[Variant],
    dump: Option<(&Path, usize)>,
    timing: Timing,
) -> Result<AutoResult, String> {
    if let Some(v) = variants.iter().find(|v| !AUTO_VARIANTS.contains(v)) {
        let names: Vec<&str> = AUTO_VARIANTS.iter().map(|v| v.name()).collect();
        return Err(format!(
            "variant {} has no footstep solver; with --footsteps auto use {}",
            v.name(),
            names.join(", ")
        ));
    }
    let mode = AutoMode {
        scn,
        cache: scn.cache().map_err(|e| e.to_string())?,
    };
    let SimulationResult {
        summary,
        runs,
        reference,
    } = run_variants(&mode, variants, dump, timing)?;
    Ok(AutoResult {
        footsteps: runs.iter().map(footstep_summary).collect(),
        result: SimulationResult {
            summary,
            runs: runs.into_iter().map(|r| r.run).collect(),
            reference: reference.run.clone(),
        },
        reference,
    })
}

/// Run, write the outputs into `config.out`, return the table for stdout.
pub fn simulate_auto(scn: &AutoScenario, config: &SimulateConfig) -> Result<String, String> {
    let dump = config.dump_qps.as_deref().map(|d| (d, config.dump_every));
    let auto = run_all_auto(scn, &config.variants, dump, config.timing)?;
    let out = &config.out;
    let result = &auto.result;
    write_outputs(out, result, scn.lipm.period)?;
    let io = |e: std::io::Error| format!("{}: {e}", out.display());
    let json = serde_json::to_string_pretty(&auto.footsteps).map_err(|e| e.to_string())?;
    std::fs::write(out.join("footsteps.json"), json + "\n").map_err(io)?;
    #[cfg_attr(not(feature = "cli"), allow(unused_mut))]
    let mut files = vec![
        "summary.json",
        "footsteps.json",
        "timings.csv",
        "trace.csv",
        "trajectory.csv",
    ];
    if config.plots {
        #[cfg(feature = "cli")]
        {
            let schedule = scn.schedule().map_err(|e| e.to_string())?;
            let fixed = Scenario {
                horizon: scn.horizon,
                lipm: scn.lipm,
                weights: crate::cache::Weights::default(),
                duration: scn.duration,
                pushes: scn.pushes.clone(),
                plan: super::walk::landed_plan(&schedule, &auto.reference.centers)?,
                fall_margin: scn.fall_margin,
            };
            crate::plots::write_all(out, &fixed, result).map_err(|e| format!("plots: {e}"))?;
            super::plots::top_view(
                &out.join("footsteps_top_view.svg"),
                &schedule,
                &auto.reference,
            )
            .map_err(|e| format!("plots: {e}"))?;
            files.extend([
                "fig1_time.svg",
                "fig2_active.svg",
                "top_view.svg",
                "footsteps_top_view.svg",
            ]);
        }
        #[cfg(not(feature = "cli"))]
        return Err("plots: lmpc-walking was built without its `cli` feature".into());
    }
    let mut text = report::table(&result.summary);
    text.push_str("footsteps: variant, mean speed after the first step, ticks off the cold exact active set, objective gap, reach violation, supports landed\n");
    for f in &auto.footsteps {
        text.push_str(&format!(
            "  {:<24} {:.4} m/s  {:>4}  {:.1e}  {:.1e} m  {}\n",
            f.name,
            f.mean_speed,
            f.active_set_mismatches
                .map_or("-".to_string(), |k| k.to_string()),
            f.objective_gap_max,
            f.reach_violation_max,
            f.supports
        ));
    }
    text.push_str(&format!(
        "wrote {} in {}\n",
        files.join(", "),
        out.display()
    ));
    Ok(text)
}

/// Which footstep mode `push-limit` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FootstepMode {
    /// The planned footsteps of the default walk (structured warm exact).
    Fixed,
    /// Automatic footstep placement (structured warm exact).
    Auto,
}

/// A `push-limit` query: the largest push along `axis` (0 = x, 1 = y) at
/// `at` s that the default walk of `mode` survives (no fall within
/// `duration` s), by bisection to `resolution` m/s in `[0, max]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushLimit {
    /// Fixed or automatic footsteps.
    pub mode: FootstepMode,
    /// Horizon `N`.
    pub horizon: usize,
    /// Sample period, s.
    pub period: f64,
    /// Walking time that counts as survival, s.
    pub duration: f64,
    /// Time of the push, s.
    pub at: f64,
    /// Axis of the push: 0 for x, 1 for y.
    pub axis: usize,
    /// Largest push tried, m/s.
    pub max: f64,
    /// Resolution of the bisection, m/s.
    pub resolution: f64,
}

impl PushLimit {
    /// The default walk's query: N = 75, T = 20 ms, 10 s, a push at 3 s
    /// along y, up to 2 m/s, to 0.01 m/s.
    pub fn new(mode: FootstepMode) -> Self {
        PushLimit {
            mode,
            horizon: 75,
            period: 0.02,
            duration: 10.0,
            at: 3.0,
            axis: 1,
            max: 2.0,
            resolution: 0.01,
        }
    }

    /// The limit, m/s (`None` if the walk falls without a push).
    pub fn run(&self) -> Result<Option<f64>, String> {
        let (axis, at) = (self.axis, self.at);
        match self.mode {
            FootstepMode::Auto => {
                let mut scn = AutoScenario::walk(self.horizon, self.period, self.duration);
                let cache = scn.cache().map_err(|e| e.to_string())?;
                Ok(bisect_push(
                    |v| {
                        scn.pushes = vec![push_along(axis, at, v)];
                        survives_auto(&scn, &cache)
                    },
                    self.max,
                    self.resolution,
                ))
            }
            FootstepMode::Fixed => {
                let mut scn = Scenario::walk(self.horizon, self.period, self.duration, 0.1);
                crate::closed_loop::cache_for(&scn).map_err(|e| e.to_string())?;
                Ok(bisect_push(
                    |v| {
                        scn.pushes = vec![push_along(axis, at, v)];
                        survives_fixed(&scn)
                    },
                    self.max,
                    self.resolution,
                ))
            }
        }
    }
}
