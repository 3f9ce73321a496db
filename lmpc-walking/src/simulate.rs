//! The `simulate` command as a library function: run every variant's
//! closed loop, summarise, write the outputs; and how its `--horizon` and
//! `--period` options become a horizon and a period
//! ([`horizon_and_period`]).

use std::io::{IsTerminal, Write as _};
use std::path::PathBuf;

use crate::cache::PERIOD_RANGE;
use crate::closed_loop::{self as sim, DumpRequest, Scenario};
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

/// Run the variants' closed loops and summarise them (no files written).
pub fn run_all(
    scn: &Scenario,
    variants: &[Variant],
    dump: Option<(PathBuf, usize)>,
    timing: sim::Timing,
) -> Result<SimulationResult, String> {
    let cache = sim::cache_for(scn).map_err(|e| e.to_string())?;
    let table = scn.table();
    let ticks = scn.ticks();
    let dump_variant = variants
        .iter()
        .copied()
        .find(|v| v.is_exact() && !v.is_interior_point());
    let dump_variant = dump_variant.or(Some(Variant::STRUCTURED_COLD_EXACT));
    let mut runs = Vec::new();
    let mut reference = None;
    for &v in variants {
        let want_dump = dump.is_some() && Some(v) == dump_variant;
        let request = dump
            .as_ref()
            .filter(|_| want_dump)
            .map(|(_, every)| DumpRequest { every: *every });
        // An interior-point variant takes tens of milliseconds per QP: show
        // progress.
        let show = v.is_interior_point();
        let tty = std::io::stderr().is_terminal();
        let (run, dumps) = sim::run_variant(scn, &cache, &table, v, request, timing, |t| {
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
        });
        if show && tty {
            eprintln!();
        }
        if let Some((dir, _)) = dump.as_ref().filter(|_| want_dump) {
            report::write_dumps(dir, v.name(), &dumps)
                .map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        if v == Variant::STRUCTURED_COLD_EXACT {
            reference = Some(run.clone());
        }
        runs.push(run);
    }
    let reference = match reference {
        Some(r) => r,
        None => {
            // The exact path is the yardstick of every CoM deviation.
            let request = dump
                .as_ref()
                .filter(|_| {
                    !variants.contains(&Variant::STRUCTURED_COLD_EXACT)
                        && dump_variant == Some(Variant::STRUCTURED_COLD_EXACT)
                })
                .map(|(_, every)| DumpRequest { every: *every });
            let (run, dumps) = sim::run_variant(
                scn,
                &cache,
                &table,
                Variant::STRUCTURED_COLD_EXACT,
                request,
                timing,
                |_| {},
            );
            if let (Some((dir, _)), Some(_)) = (dump.as_ref(), request) {
                report::write_dumps(dir, Variant::STRUCTURED_COLD_EXACT.name(), &dumps)
                    .map_err(|e| format!("{}: {e}", dir.display()))?;
            }
            run
        }
    };
    let summary = Summary {
        qp_count: ticks,
        n: cache.num_vars(),
        m: cache.num_rows(),
        horizon: scn.horizon,
        period_s: scn.lipm.period,
        preview_s: scn.horizon as f64 * scn.lipm.period,
        duration_s: scn.duration,
        reference: Variant::STRUCTURED_COLD_EXACT.name().to_string(),
        variants: runs
            .iter()
            .map(|r| report::summarise(r, &reference))
            .collect(),
    };
    Ok(SimulationResult {
        summary,
        runs,
        reference,
    })
}

/// Run, write `summary.json`, `timings.csv`, `trace.csv`, `trajectory.csv`
/// and the plots into `config.out`; return the table for stdout, ending
/// with a line that names the files written and where.
pub fn simulate(scn: &Scenario, config: &SimulateConfig) -> Result<String, String> {
    let dump = config.dump_qps.clone().map(|d| (d, config.dump_every));
    let result = run_all(scn, &config.variants, dump, config.timing)?;
    let out = &config.out;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let io = |e: std::io::Error| format!("{}: {e}", out.display());
    let json = serde_json::to_string_pretty(&result.summary).map_err(|e| e.to_string())?;
    std::fs::write(out.join("summary.json"), json + "\n").map_err(io)?;
    report::write_timings(&out.join("timings.csv"), &result.runs).map_err(io)?;
    report::write_trace(&out.join("trace.csv"), &result.runs).map_err(io)?;
    report::write_trajectory(&out.join("trajectory.csv"), &result.runs, scn.lipm.period)
        .map_err(io)?;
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
