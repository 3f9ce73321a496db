//! The `simulate` command as a library function: run every variant's
//! closed loop, summarise, write the outputs (the per-variant
//! orchestration, [`run_variants`], serves both footstep modes through
//! [`ModeRuns`]); and how its `--horizon` and
//! `--period` options become a horizon and a period
//! ([`horizon_and_period`]).

use std::io::{IsTerminal, Write as _};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::cache::{MpcCache, PERIOD_RANGE};
use crate::closed_loop::{self as sim, DumpRequest, DumpedQp, Scenario, VariantRun};
use crate::plan::PlanTable;
use crate::report::{self, SimulationResult, Summary};
use crate::variants::Variant;

/// Horizon `N` of the default scenario ([`Scenario::default_walk`]).
pub const DEFAULT_HORIZON: usize = 75;
/// Sample period `T` of the default scenario, s.
pub const DEFAULT_PERIOD_S: f64 = 0.02;
/// Preview `N T` of the default scenario, s: what `--horizon` or
/// `--period` alone keeps.
pub const DEFAULT_PREVIEW_S: f64 = 1.5;
/// Largest horizon `simulate` accepts. The offline cache holds several
/// `N x N` matrices and is built in `O(N^3)`: at N = 1000 that is about
/// 130 MB and 3 s, at 2000 about half a gigabyte and half a minute.
pub const MAX_HORIZON: usize = 2000;

/// Horizon and period of `simulate` from its optional `--horizon` and
/// `--period`: both given, both used; one alone, the other keeps the
/// default preview `N T` = [`DEFAULT_PREVIEW_S`] (`T = 1.5 s / N`, or
/// `N = round(1.5 s / T)`); neither, the default scenario's N = 75,
/// T = 20 ms. Errors for a non-positive period, a horizon of 0 or above
/// [`MAX_HORIZON`], and a derived period outside the cache's
/// [`PERIOD_RANGE`]. (An explicit period outside that range is refused by
/// the cache.)
pub fn horizon_and_period(
    horizon: Option<usize>,
    period: Option<f64>,
) -> Result<(usize, f64), String> {
    if let Some(t) = period {
        if !(t > 0.0 && t.is_finite()) {
            return Err("--period must be positive".into());
        }
    }
    let (n, t) = match (horizon, period) {
        (None, None) => (DEFAULT_HORIZON, DEFAULT_PERIOD_S),
        (Some(n), Some(t)) => (n, t),
        (Some(n), None) => {
            if n == 0 {
                return Err("--horizon must be at least 1".into());
            }
            let t = DEFAULT_PREVIEW_S / n as f64;
            let (lo, hi) = PERIOD_RANGE;
            if !(lo <= t && t <= hi) {
                return Err(format!(
                    "--horizon {n} alone sets T = {DEFAULT_PREVIEW_S} s / {n} = {t} s, \
                     outside the period range [{lo:e}, {hi}] s; give --period too"
                ));
            }
            (n, t)
        }
        (None, Some(t)) => {
            let exact = DEFAULT_PREVIEW_S / t;
            if !(exact.round() >= 1.0) {
                return Err(format!(
                    "--period {t} alone sets N = round({DEFAULT_PREVIEW_S} s / {t} s) = 0 \
                     samples; give --horizon too"
                ));
            }
            if !(exact.round() <= MAX_HORIZON as f64) {
                return Err(format!(
                    "--period {t} alone sets N = round({DEFAULT_PREVIEW_S} s / {t} s) = {:.0} \
                     samples, above the limit of {MAX_HORIZON}; use a longer --period or \
                     give a smaller --horizon too",
                    exact.round()
                ));
            }
            (exact.round() as usize, t)
        }
    };
    if n == 0 {
        return Err("--horizon must be at least 1".into());
    }
    if n > MAX_HORIZON {
        return Err(format!(
            "--horizon {n} is above the limit of {MAX_HORIZON} samples (the offline cache \
             grows as N^2 in memory and N^3 in time)"
        ));
    }
    Ok((n, t))
}

/// What `simulate` runs and where it writes.
#[derive(Debug, Clone)]
pub struct SimulateConfig {
    /// Variants, in order.
    pub variants: Vec<Variant>,
    /// Output directory.
    pub out: PathBuf,
    /// Dump directory for the first exact variant's QPs.
    pub dump_qps: Option<PathBuf>,
    /// Dump every K-th QP.
    pub dump_every: usize,
    /// Draw the SVG plots.
    pub plots: bool,
    /// How QPs are timed.
    pub timing: sim::Timing,
}

/// One footstep mode of `simulate` as [`run_variants`] drives it: a
/// variant's whole run, and what the summary needs of the mode.
pub trait ModeRuns {
    /// A variant's run in this mode.
    type Run: Clone;

    /// Run `variant`'s closed loop, dumping every `every`-th QP when
    /// given; `progress` is called after every tick with its index.
    /// Returns the run and its dumped QPs.
    fn run(
        &self,
        variant: Variant,
        every: Option<usize>,
        timing: sim::Timing,
        progress: &mut dyn FnMut(usize),
    ) -> Result<(Self::Run, Vec<DumpedQp>), String>;

    /// The run in the fixed mode's shape (records, fall, working sets).
    fn variant_run(run: &Self::Run) -> &VariantRun;

    /// The summary's numbers of QP variables and rows, over `runs`.
    fn size(&self, runs: &[&Self::Run]) -> (usize, usize);

    /// The summary's header: QPs per variant, horizon, period, duration.
    fn header(&self) -> (usize, usize, f64, f64);
}

/// The per-variant orchestration of `simulate`, for either footstep mode:
/// each variant's run in order (progress on stderr for the interior-point
/// reference), the QPs of the first exact structured variant (else of
/// `structured-cold-exact`, run for it) dumped to `dump = (dir, every)`,
/// the `structured-cold-exact` run as the reference of every summary line
/// (run once more if not among `variants`), and the summary.
pub fn run_variants<M: ModeRuns>(
    mode: &M,
    variants: &[Variant],
    dump: Option<(&Path, usize)>,
    timing: sim::Timing,
) -> Result<SimulationResult<M::Run>, String> {
    let (ticks, horizon, period, duration) = mode.header();
    let dump_variant = variants
        .iter()
        .copied()
        .find(|v| v.is_exact() && !v.is_interior_point())
        .unwrap_or(Variant::STRUCTURED_COLD_EXACT);
    let write = |v: Variant, dumps: &[DumpedQp]| match dump {
        Some((dir, _)) if v == dump_variant => {
            report::write_dumps(dir, v.name(), dumps).map_err(|e| format!("{}: {e}", dir.display()))
        }
        _ => Ok(()),
    };
    let every = |v: Variant| dump.filter(|_| v == dump_variant).map(|(_, e)| e);
    let mut runs = Vec::new();
    let mut reference = None;
    for &v in variants {
        // An interior-point variant takes tens of milliseconds per QP: show
        // progress.
        let show = v.is_interior_point();
        let tty = std::io::stderr().is_terminal();
        let mut progress = |t: usize| {
            if show && tty && (t % 5 == 0 || t + 1 == ticks) {
                let done = (t + 1) * 30 / ticks.max(1);
                eprint!(
                    "\r{} [{:<30}] QP {}/{}",
                    v.name(),
                    "#".repeat(done),
                    t + 1,
                    ticks
                );
                let _ = std::io::stderr().flush();
            } else if show && !tty && ((t + 1) % 100 == 0 || t + 1 == ticks) {
                eprintln!("{}: QP {}/{}", v.name(), t + 1, ticks);
            }
        };
        let (run, dumps) = mode.run(v, every(v), timing, &mut progress)?;
        if show && tty {
            eprintln!();
        }
        write(v, &dumps)?;
        if v == Variant::STRUCTURED_COLD_EXACT {
            reference = Some(run.clone());
        }
        runs.push(run);
    }
    let reference = match reference {
        Some(r) => r,
        None => {
            // The exact path is the yardstick of every CoM deviation.
            let v = Variant::STRUCTURED_COLD_EXACT;
            let (run, dumps) = mode.run(v, every(v), timing, &mut |_| {})?;
            write(v, &dumps)?;
            run
        }
    };
    let all: Vec<&M::Run> = runs.iter().chain(std::iter::once(&reference)).collect();
    let (n, m) = mode.size(&all);
    let summary = Summary {
        qp_count: ticks,
        n,
        m,
        horizon,
        period_s: period,
        preview_s: horizon as f64 * period,
        duration_s: duration,
        reference: Variant::STRUCTURED_COLD_EXACT.name().to_string(),
        variants: runs
            .iter()
            .map(|r| report::summarise(M::variant_run(r), M::variant_run(&reference)))
            .collect(),
    };
    Ok(SimulationResult {
        summary,
        runs,
        reference,
    })
}

/// The fixed-footstep mode of `simulate`: the scenario, its cache and its
/// sampled plan.
struct FixedMode<'a> {
    scn: &'a Scenario,
    cache: Arc<MpcCache>,
    table: PlanTable,
}

impl ModeRuns for FixedMode<'_> {
    type Run = VariantRun;

    fn run(
        &self,
        variant: Variant,
        every: Option<usize>,
        timing: sim::Timing,
        progress: &mut dyn FnMut(usize),
    ) -> Result<(VariantRun, Vec<DumpedQp>), String> {
        let request = every.map(|every| DumpRequest { every });
        Ok(sim::run_variant(
            self.scn,
            &self.cache,
            &self.table,
            variant,
            request,
            timing,
            progress,
        ))
    }

    fn variant_run(run: &VariantRun) -> &VariantRun {
        run
    }

    fn size(&self, _runs: &[&VariantRun]) -> (usize, usize) {
        (self.cache.num_vars(), self.cache.num_rows())
    }

    fn header(&self) -> (usize, usize, f64, f64) {
        let scn = self.scn;
        (scn.ticks(), scn.horizon, scn.lipm.period, scn.duration)
    }
}

/// Run the variants' closed loops and summarise them (no files written).
pub fn run_all(
    scn: &Scenario,
    variants: &[Variant],
    dump: Option<(PathBuf, usize)>,
    timing: sim::Timing,
) -> Result<SimulationResult, String> {
    let mode = FixedMode {
        scn,
        cache: sim::cache_for(scn).map_err(|e| e.to_string())?,
        table: scn.table(),
    };
    let dump = dump.as_ref().map(|(d, e)| (d.as_path(), *e));
    run_variants(&mode, variants, dump, timing)
}

/// Write the outputs both footstep modes share into `out`: `summary.json`,
/// `timings.csv`, `trace.csv`, `trajectory.csv` (sample period `period`).
pub fn write_outputs(out: &Path, result: &SimulationResult, period: f64) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let io = |e: std::io::Error| format!("{}: {e}", out.display());
    let json = serde_json::to_string_pretty(&result.summary).map_err(|e| e.to_string())?;
    std::fs::write(out.join("summary.json"), json + "\n").map_err(io)?;
    report::write_timings(&out.join("timings.csv"), &result.runs).map_err(io)?;
    report::write_trace(&out.join("trace.csv"), &result.runs).map_err(io)?;
    report::write_trajectory(&out.join("trajectory.csv"), &result.runs, period).map_err(io)?;
    Ok(())
}

/// Run, write `summary.json`, `timings.csv`, `trace.csv`, `trajectory.csv`
/// and the plots into `config.out`; return the table for stdout, ending
/// with a line that names the files written and where.
pub fn simulate(scn: &Scenario, config: &SimulateConfig) -> Result<String, String> {
    let dump = config.dump_qps.clone().map(|d| (d, config.dump_every));
    let result = run_all(scn, &config.variants, dump, config.timing)?;
    let out = &config.out;
    write_outputs(out, &result, scn.lipm.period)?;
    if config.plots {
        #[cfg(feature = "cli")]
        crate::plots::write_all(out, scn, &result).map_err(|e| format!("plots: {e}"))?;
        #[cfg(not(feature = "cli"))]
        return Err("plots: lmpc-walking was built without its `cli` feature".into());
    }
    let mut files = vec!["summary.json", "timings.csv", "trace.csv", "trajectory.csv"];
    if config.plots {
        files.extend(["fig1_time.svg", "fig2_active.svg", "top_view.svg"]);
    }
    Ok(format!(
        "{}wrote {} in {}\n",
        report::table(&result.summary),
        files.join(", "),
        out.display()
    ))
}
