//! Summaries of a simulation: the stdout table, `summary.json`,
//! `timings.csv`, `trace.csv`, `trajectory.csv`, and the `--dump-qps`
//! problem files.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use serde::Serialize;

use crate::closed_loop::{DumpedQp, VariantRun};

/// Everything a simulation produced: the runs in the fixed mode's shape
/// by default, or a footstep mode's own runs (`R`).
#[derive(Debug, Clone)]
pub struct SimulationResult<R = VariantRun> {
    /// The summary (also written as `summary.json`).
    pub summary: Summary,
    /// Each variant's run, in order.
    pub runs: Vec<R>,
    /// The reference (exact) run.
    pub reference: R,
}

/// Mean, median, 99th percentile and maximum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimeStats {
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

impl TimeStats {
    /// Statistics of `xs` (all zero when empty).
    pub fn of(xs: &[f64]) -> Self {
        if xs.is_empty() {
            return TimeStats {
                mean: 0.0,
                median: 0.0,
                p99: 0.0,
                max: 0.0,
            };
        }
        let mut v = xs.to_vec();
        v.sort_by(|a, b| a.total_cmp(b));
        let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        TimeStats {
            mean: v.iter().sum::<f64>() / v.len() as f64,
            median: rank(0.5),
            p99: rank(0.99),
            max: v[v.len() - 1],
        }
    }
}

/// Mean and maximum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanMax {
    /// Mean.
    pub mean: f64,
    /// Maximum.
    pub max: f64,
}

/// Minimum, maximum and mean.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MinMaxMean {
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

/// One variant's line of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantSummary {
    /// Variant name.
    pub name: String,
    /// Per-QP wall time of the online work, microseconds.
    pub time_us: TimeStats,
    /// Iterations per QP.
    pub iterations: MeanMax,
    /// Active rows per QP.
    pub active: MeanMax,
    /// Active rows minus those of the exact solution of the same QP.
    pub active_minus_exact: MinMaxMean,
    /// Largest ZMP violation over every QP answer and the closed loop, m.
    pub zmp_violation_max: f64,
    /// Largest CoM distance from the exact variant's path, m.
    pub com_deviation_max_m: f64,
    /// Largest relative sub-optimality `(J - J*) / J*` over the QPs.
    pub suboptimality_max: f64,
    /// Time of the fall, s, or null.
    pub fell_at_s: Option<f64>,
    /// QPs solved by this variant (fewer than `qp_count` after a fall).
    pub qps_solved: usize,
    /// Solver error that stopped the run, if any.
    pub error: Option<String>,
}

/// The whole `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// QPs of a full run.
    pub qp_count: usize,
    /// LDP variables `2N`.
    pub n: usize,
    /// Constraint rows `2N`.
    pub m: usize,
    /// Horizon `N`.
    pub horizon: usize,
    /// Sample period, s.
    pub period_s: f64,
    /// Preview `N T`, s.
    pub preview_s: f64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Variant whose CoM path is the reference.
    pub reference: String,
    /// One entry per variant, in the order run.
    pub variants: Vec<VariantSummary>,
}

/// Largest CoM distance between two runs over their common ticks.
pub fn com_deviation(a: &VariantRun, reference: &VariantRun) -> f64 {
    a.records
        .iter()
        .zip(&reference.records)
        .map(|(x, y)| (x.com[0] - y.com[0]).hypot(x.com[1] - y.com[1]))
        .fold(0.0, f64::max)
}

/// Summarise a run against the reference run.
pub fn summarise(run: &VariantRun, reference: &VariantRun) -> VariantSummary {
    let r = &run.records;
    let times: Vec<f64> = r.iter().map(|x| x.time_us).collect();
    let count = r.len().max(1) as f64;
    let it_mean = r.iter().map(|x| x.iterations as f64).sum::<f64>() / count;
    let it_max = r.iter().map(|x| x.iterations).max().unwrap_or(0) as f64;
    let ac_mean = r.iter().map(|x| x.active as f64).sum::<f64>() / count;
    let ac_max = r.iter().map(|x| x.active).max().unwrap_or(0) as f64;
    let diffs: Vec<f64> = r
        .iter()
        .map(|x| x.active as f64 - x.active_exact as f64)
        .collect();
    let dmin = diffs.iter().copied().fold(f64::INFINITY, f64::min);
    let dmax = diffs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    VariantSummary {
        name: run.variant.name().to_string(),
        time_us: TimeStats::of(&times),
        iterations: MeanMax {
            mean: it_mean,
            max: it_max,
        },
        active: MeanMax {
            mean: ac_mean,
            max: ac_max,
        },
        active_minus_exact: MinMaxMean {
            min: if diffs.is_empty() { 0.0 } else { dmin },
            max: if diffs.is_empty() { 0.0 } else { dmax },
            mean: diffs.iter().sum::<f64>() / count,
        },
        zmp_violation_max: r.iter().map(|x| x.zmp_violation).fold(0.0, f64::max),
        com_deviation_max_m: com_deviation(run, reference),
        suboptimality_max: r.iter().map(|x| x.suboptimality).fold(0.0, f64::max),
        fell_at_s: run.fell_at,
        qps_solved: r.len(),
        error: run.error.clone(),
    }
}

/// The stdout table.
pub fn table(summary: &Summary) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} QPs per variant, n = {}, m = {} (N = {}, T = {} s); times in microseconds, state in to first jerk out",
        summary.qp_count, summary.n, summary.m, summary.horizon, summary.period_s
    );
    let _ = writeln!(
        s,
        "{:<27} {:>9} {:>9} {:>9} {:>9} {:>6} {:>5} {:>6} {:>4} {:>12} {:>9} {:>9} {:>9} {:>6}",
        "variant",
        "mean",
        "median",
        "p99",
        "max",
        "iter",
        "imax",
        "active",
        "amax",
        "act-exact",
        "zmp viol",
        "com dev",
        "subopt",
        "fell"
    );
    for v in &summary.variants {
        let fell = match v.fell_at_s {
            Some(t) => format!("{t:.2}s"),
            None => "-".to_string(),
        };
        let _ = writeln!(
            s,
            "{:<27} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>6.2} {:>5} {:>6.2} {:>4} {:>12} {:>9.1e} {:>9.1e} {:>9.1e} {:>6}",
            v.name,
            v.time_us.mean,
            v.time_us.median,
            v.time_us.p99,
            v.time_us.max,
            v.iterations.mean,
            v.iterations.max,
            v.active.mean,
            v.active.max,
            format!(
                "{:+}..{:+} {:+.2}",
                v.active_minus_exact.min, v.active_minus_exact.max, v.active_minus_exact.mean
            ),
            v.zmp_violation_max,
            v.com_deviation_max_m,
            v.suboptimality_max,
            fell
        );
        if let Some(e) = &v.error {
            let _ = writeln!(s, "    error: {e}");
        }
    }
    s
}

/// `timings.csv`: one line per variant and QP.
pub fn write_timings(path: &Path, runs: &[VariantRun]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        f,
        "variant,tick,t_s,time_us,iterations,active,active_exact,active_minus_exact,zmp_violation_m,suboptimality"
    )?;
    for run in runs {
        for r in &run.records {
            writeln!(
                f,
                "{},{},{:.4},{:.3},{},{},{},{},{:e},{:e}",
                run.variant.name(),
                r.tick,
                r.t,
                r.time_us,
                r.iterations,
                r.active,
                r.active_exact,
                r.active as i64 - r.active_exact as i64,
                r.zmp_violation,
                r.suboptimality
            )?;
        }
    }
    f.flush()
}

/// Write `trace.csv`: per variant and tick, what the solver did, to the
/// last bit (iterations, the final working set as `row` and side `l`/`u`/`e`, the applied
/// jerk as shortest round-trip decimals), for comparing two builds tick by
/// tick. No timings.
pub fn write_trace(path: &Path, runs: &[VariantRun]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        f,
        "variant,tick,iterations,active,jerk_x,jerk_y,working_set"
    )?;
    for run in runs {
        for (i, r) in run.records.iter().enumerate() {
            let ws: Vec<String> = run
                .working_sets
                .get(i)
                .map(|w| {
                    w.iter()
                        .map(|(row, side)| {
                            let s = match side {
                                qp_core::active_set::Side::Lower => "l",
                                qp_core::active_set::Side::Upper => "u",
                                qp_core::active_set::Side::Equal => "e",
                            };
                            format!("{row}{s}")
                        })
                        .collect()
                })
                .unwrap_or_default();
            writeln!(
                f,
                "{},{},{},{},{:?},{:?},{}",
                run.variant.name(),
                r.tick,
                r.iterations,
                r.active,
                r.jerk[0],
                r.jerk[1],
                ws.join(" ")
            )?;
        }
    }
    f.flush()
}

/// `trajectory.csv`: one line per variant and tick, the state after the tick.
pub fn write_trajectory(path: &Path, runs: &[VariantRun], period: f64) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        f,
        "variant,t_s,com_x,com_y,zmp_x,zmp_y,cp_x,cp_y,cp_outside_m,jerk_x,jerk_y"
    )?;
    for run in runs {
        for r in &run.records {
            writeln!(
                f,
                "{},{:.4},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.6},{:.9},{:.9}",
                run.variant.name(),
                r.t + period,
                r.com[0],
                r.com[1],
                r.zmp[0],
                r.zmp[1],
                r.capture_point[0],
                r.capture_point[1],
                r.capture_margin,
                r.jerk[0],
                r.jerk[1]
            )?;
        }
    }
    f.flush()
}

fn bound_json(x: f64) -> serde_json::Value {
    if x.is_finite() && x.abs() < 1e20 {
        serde_json::json!(x)
    } else {
        serde_json::Value::Null
    }
}

/// Write dumped QPs as problem files of the `qp` command (format in the
/// `qp_core` crate docs),
/// `DIR/qp_TTTT.json`, with the optional fields `tick`, `warm_start`
/// (previous exact active set shifted one sample) and `exact_active`.
pub fn write_dumps(dir: &Path, variant: &str, dumps: &[DumpedQp]) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    for d in dumps {
        let q = &d.qp;
        let rows = |m: &qp_core::RowMatrix| -> Vec<Vec<f64>> {
            (0..m.rows()).map(|i| m.row(i).to_vec()).collect()
        };
        let value = serde_json::json!({
            "name": format!("walking {variant} tick {}", d.tick),
            "H": rows(&q.h),
            "g": q.g,
            "A": rows(&q.a),
            "lb": q.lb.iter().map(|&x| bound_json(x)).collect::<Vec<_>>(),
            "ub": q.ub.iter().map(|&x| bound_json(x)).collect::<Vec<_>>(),
            "x0": q.x0,
            "tick": d.tick,
            "warm_start": d.warm_start.iter().map(|&(row, side)| serde_json::json!({
                "row": row, "side": side.as_str()
            })).collect::<Vec<_>>(),
            "exact_active": d.active.iter().map(|a| serde_json::json!({
                "row": a.row, "side": a.side.as_str(), "multiplier": a.multiplier
            })).collect::<Vec<_>>(),
        });
        let path = dir.join(format!("qp_{:04}.json", d.tick));
        let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
        serde_json::to_writer(&mut f, &value)?;
        f.flush()?;
    }
    Ok(())
}
