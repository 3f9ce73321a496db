//! `lmpc-walking simulate`: the closed-loop walking comparison of the paper.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use lmpc_walking::closed_loop::{Push, Scenario};
use lmpc_walking::footsteps::report::{simulate_auto, FootstepMode, PushLimit};
use lmpc_walking::footsteps::walk::AutoScenario;
use lmpc_walking::footsteps::walk::AUTO_VARIANTS;
use lmpc_walking::plan::FootstepPlan;
use lmpc_walking::simulate::{horizon_and_period, simulate, SimulateConfig};
use lmpc_walking::variants::Variant;

#[derive(Parser, Debug)]
#[command(
    name = "lmpc-walking",
    version,
    about = "Walking-pattern linear MPC on qp-core"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the closed-loop walking simulation for several solver variants.
    Simulate(SimulateArgs),
    /// Find by bisection the largest push the walk survives (no fall within
    /// the duration), with fixed or automatic footsteps.
    PushLimit(PushLimitArgs),
}

#[derive(clap::Args, Debug)]
struct PushLimitArgs {
    /// Footstep mode: `fixed` (the planned steps) or `auto` (automatic
    /// placement); both are reported when omitted.
    #[arg(long)]
    footsteps: Option<String>,
    /// Time of the push, s.
    #[arg(long, default_value_t = 3.0)]
    at: f64,
    /// Axis of the push: x or y.
    #[arg(long, default_value = "y")]
    axis: String,
    /// Walking time that counts as survival, s.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Largest push tried, m/s.
    #[arg(long, default_value_t = 2.0)]
    max: f64,
}

#[derive(clap::Args, Debug)]
struct SimulateArgs {
    // The help lists `lmpc_walking::variants::REGISTRY`'s names.
    #[arg(long, value_delimiter = ',', help = variants_help())]
    variants: Option<Vec<String>>,
    /// Horizon N (samples, 1..=2000). Alone, it keeps the default 1.5 s
    /// preview: T = 1.5 s / N. Default: 75, or round(1.5 s / T) with
    /// --period alone.
    #[arg(long)]
    horizon: Option<usize>,
    /// Sample period T, s. Alone, it keeps the default 1.5 s preview:
    /// N = round(1.5 s / T). Default: 0.02, or 1.5 s / N with --horizon
    /// alone. Both options given: both used as given.
    #[arg(long, allow_hyphen_values = true)]
    period: Option<f64>,
    /// Simulated time, s.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Push `T,VX,VY` (s, m/s, m/s), repeatable; `none` for no push.
    /// Default: 3,0.1,0.1.
    #[arg(long, allow_hyphen_values = true)]
    push: Vec<String>,
    /// Heading change per step, rad.
    #[arg(long, default_value_t = 0.1, allow_hyphen_values = true)]
    turn: f64,
    /// A footstep plan file (JSON `{"supports": [{"center", "yaw", "half_size", "start"}]}`)
    /// instead of the default straight-and-turning walk.
    #[arg(long)]
    plan: Option<PathBuf>,
    /// Capture point distance outside the support that counts as a fall, m.
    #[arg(long, default_value_t = lmpc_walking::closed_loop::DEFAULT_FALL_MARGIN)]
    fall_margin: f64,
    /// Output directory (summary.json, timings.csv, trajectory.csv, SVG plots).
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Dump the QPs of the first exact variant's loop as problem files into this directory.
    #[arg(long)]
    dump_qps: Option<PathBuf>,
    /// With --dump-qps: dump every K-th QP.
    #[arg(long, default_value_t = 1)]
    dump_every: usize,
    /// Solve each QP of the active-set variants R times from the same state
    /// and keep the fastest (filters preemption on a shared machine); 1 = single shot.
    #[arg(long, default_value_t = 5)]
    repeat: usize,
    /// The same for clarabel.
    #[arg(long, default_value_t = 1)]
    reference_repeat: usize,
    /// Do not draw the SVG plots.
    #[arg(long)]
    no_plots: bool,
    /// Footstep mode: `fixed` (the planned steps, the default) or `auto`
    /// (automatic placement, Herdt et al. 2010; variants clarabel,
    /// structured-cold-exact, structured-warm-exact, structured-warm-2iter;
    /// the reference turning rate is --turn per 0.8 s step).
    #[arg(long, default_value = "fixed")]
    footsteps: String,
}

/// `--variants`' help: every registered name, in order.
fn variants_help() -> String {
    let names: Vec<&str> = Variant::all().map(Variant::name).collect();
    format!(
        "Comma-separated variants (default: all): {}",
        names.join(", ")
    )
}

fn parse_push(s: &str) -> Result<Push, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("--push {s}: expected T,VX,VY"));
    }
    let nums: Result<Vec<f64>, _> = parts.iter().map(|p| p.parse::<f64>()).collect();
    let nums = nums.map_err(|e| format!("--push {s}: {e}"))?;
    if nums.iter().any(|x| !x.is_finite()) {
        return Err(format!("--push {s}: numbers must be finite"));
    }
    Ok(Push {
        time: nums[0],
        dv: [nums[1], nums[2]],
    })
}

fn run(args: SimulateArgs) -> Result<(), String> {
    let auto = match args.footsteps.as_str() {
        "fixed" => false,
        "auto" => true,
        other => return Err(format!("--footsteps {other}: expected fixed or auto")),
    };
    let (horizon, period) = horizon_and_period(args.horizon, args.period)?;
    if !(args.duration > 0.0 && args.duration.is_finite()) {
        return Err("--duration must be positive".into());
    }
    if !args.turn.is_finite() {
        return Err("--turn must be finite".into());
    }
    let variants = match &args.variants {
        None if auto => AUTO_VARIANTS.to_vec(),
        None => Variant::all().collect(),
        Some(names) => names
            .iter()
            .map(|n| {
                Variant::from_name(n.trim()).ok_or_else(|| {
                    let all: Vec<&str> = Variant::all().map(Variant::name).collect();
                    format!("unknown variant {n}; expected one of {}", all.join(", "))
                })
            })
            .collect::<Result<Vec<_>, _>>()?,
    };
    let mut scn = Scenario::walk(horizon, period, args.duration, args.turn);
    scn.fall_margin = args.fall_margin;
    if !args.push.is_empty() {
        scn.pushes.clear();
        for p in &args.push {
            if p.trim() != "none" {
                scn.pushes.push(parse_push(p)?);
            }
        }
    }
    if let Some(path) = &args.plan {
        let text =
            std::fs::read_to_string(path).map_err(|e| format!("--plan {}: {e}", path.display()))?;
        scn.plan = FootstepPlan::from_json(&text)
            .map_err(|e| format!("--plan {}: {e}", path.display()))?;
    }
    let config = SimulateConfig {
        variants,
        out: args.out,
        dump_qps: args.dump_qps,
        dump_every: args.dump_every.max(1),
        plots: !args.no_plots,
        timing: lmpc_walking::closed_loop::Timing {
            repeats: args.repeat.max(1),
            reference_repeats: args.reference_repeat.max(1),
        },
    };
    let table = if auto {
        if args.plan.is_some() {
            return Err(
                "--plan gives fixed footsteps; it does not go with --footsteps auto".into(),
            );
        }
        let mut a = AutoScenario::walk(horizon, period, args.duration);
        a.params.yaw_rate = args.turn / a.params.step_duration;
        a.pushes = scn.pushes.clone();
        a.fall_margin = scn.fall_margin;
        simulate_auto(&a, &config)?
    } else {
        simulate(&scn, &config)?
    };
    print!("{table}");
    Ok(())
}

fn push_limit(args: PushLimitArgs) -> Result<(), String> {
    let modes = match args.footsteps.as_deref() {
        None => vec![FootstepMode::Fixed, FootstepMode::Auto],
        Some("fixed") => vec![FootstepMode::Fixed],
        Some("auto") => vec![FootstepMode::Auto],
        Some(other) => return Err(format!("--footsteps {other}: expected fixed or auto")),
    };
    let axis = match args.axis.as_str() {
        "x" => 0,
        "y" => 1,
        other => return Err(format!("--axis {other}: expected x or y")),
    };
    if !(args.at >= 0.0 && args.at.is_finite()) {
        return Err("--at must be a time >= 0".into());
    }
    if !(args.duration > args.at && args.duration.is_finite() && args.duration <= 1e3) {
        return Err("--duration must be finite, at most 1000 s and after --at".into());
    }
    if !(args.max > 0.0 && args.max <= 100.0) {
        return Err("--max must be in (0, 100] m/s".into());
    }
    for mode in modes {
        let q = PushLimit {
            at: args.at,
            axis,
            duration: args.duration,
            max: args.max,
            ..PushLimit::new(mode)
        };
        let name = match mode {
            FootstepMode::Fixed => "fixed",
            FootstepMode::Auto => "auto",
        };
        match q.run()? {
            Some(v) => println!(
                "footsteps {name}: largest {} push at {} s survived: {v:.2} m/s (bisection to {} m/s)",
                args.axis, args.at, q.resolution
            ),
            None => println!("footsteps {name}: falls without a push"),
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Simulate(args) => match run(args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("lmpc-walking: {e}");
                ExitCode::from(2)
            }
        },
        Command::PushLimit(args) => match push_limit(args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("lmpc-walking: {e}");
                ExitCode::from(2)
            }
        },
    }
}
