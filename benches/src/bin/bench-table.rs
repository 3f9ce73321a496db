//! `bench-table [--quick] [--sections dense,walking,scaling]`: a short run
//! of every benchmark, printed as markdown tables (medians per QP, ratios to
//! clarabel and between variants, machine and date, the fitted scaling
//! exponents).
//!
//!     cargo run --release -p qp-benches --bin bench-table -- --quick

use qp_benches::walking::{
    clarabel_subset, loglog_slope, run_loop, scaling_scenario, Preview, RunStats, ScalingSolver,
    WalkLoop, SCALING_HORIZONS,
};
use qp_benches::{
    cost_sequence, machine, median, mode_name, random_qp, time_calls, ClarabelQp, Runner, BACKENDS,
    SIZES,
};
use qp_core::Mode;
use std::time::Instant;

const USAGE: &str = "usage: bench-table [--quick] [--sections dense,walking,scaling]";

fn main() {
    let mut quick = false;
    let mut sections = vec!["dense".to_string(), "walking".into(), "scaling".into()];
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--quick" => quick = true,
            "--sections" => {
                let Some(list) = args.next() else {
                    eprintln!("bench-table: --sections needs a list ({USAGE})");
                    std::process::exit(2);
                };
                sections = list.split(',').map(|s| s.trim().to_string()).collect();
                if let Some(bad) = sections
                    .iter()
                    .find(|s| !["dense", "walking", "scaling"].contains(&s.as_str()))
                {
                    eprintln!("bench-table: unknown section {bad} ({USAGE})");
                    std::process::exit(2);
                }
            }
            bad => {
                eprintln!("bench-table: unknown argument {bad} ({USAGE})");
                std::process::exit(2);
            }
        }
    }
    let started = Instant::now();
    let (nproc, cpu, date) = machine();
    println!(
        "{date}, {cpu}, nproc {nproc}, `bench-table{}` (release build).\n",
        if quick { " --quick" } else { "" }
    );
    if sections.iter().any(|s| s == "dense") {
        dense(quick, &date, &cpu, nproc);
    }
    if sections.iter().any(|s| s == "walking") {
        walking(quick);
    }
    if sections.iter().any(|s| s == "scaling") {
        scaling(quick);
    }
    eprintln!(
        "bench-table: done in {:.0} s",
        started.elapsed().as_secs_f64()
    );
}

fn dense(quick: bool, date: &str, cpu: &str, nproc: usize) {
    // Per variant and size: `calls` QPs of a cost sequence, after `warmup`.
    let (calls, warmup, ref_calls) = if quick { (40, 5, 8) } else { (400, 20, 40) };
    println!("## Dense QPs: qp-core backends vs clarabel\n");
    println!(
        "{date}, {cpu}, nproc {nproc}, `bench-table{}` (release). Median wall time per QP \
         over a sequence of {calls} QPs in which only `g` changes (seeded random dense QPs, \
         `H = BB'/n + 0.1I`, 10% equalities); cold = `solve()` (phase 1 included), warm = \
         `solve_warm` from the previous answer's point and working set; clarabel = setup + \
         solve on the same QPs ({ref_calls} of them). `x clar` = clarabel median / this \
         median; `warm/cold` = warm median / cold median; `its` = mean iterations cold / warm; \
         `dobj` = largest relative objective gap to clarabel (exact mode; add-only is allowed \
         to be above the optimum).\n",
        if quick { " --quick" } else { "" }
    );
    println!("| n | m | backend | mode | cold us | warm us | x clar cold | x clar warm | warm/cold | its cold/warm | dobj |");
    println!("|---:|---:|---|---|---:|---:|---:|---:|---:|---:|---:|");
    let mut clar_rows = Vec::new();
    for (n, m) in SIZES {
        let qp = random_qp(1000 + n as u64 * 7 + m as u64, n, m);
        let costs = cost_sequence(&qp, 17, calls + warmup);
        let reference = ClarabelQp::new(&qp);
        let mut ref_obj = vec![f64::NAN; costs.len()];
        let mut ref_its = 0u64;
        let ref_times = time_calls(ref_calls, 1, |k| {
            let (obj, its) = reference.solve(&costs[k]);
            ref_obj[k] = obj;
            ref_its += u64::from(its);
        });
        // Reference objectives for every QP the comparisons look at.
        for k in 0..costs.len() {
            if ref_obj[k].is_nan() && k < warmup + ref_calls.max(10) {
                ref_obj[k] = reference.solve(&costs[k]).0;
            }
        }
        let clar = median(&ref_times);
        clar_rows.push((n, m, clar, ref_its as f64 / (ref_calls + 1) as f64));
        for kind in BACKENDS {
            for mode in [Mode::Exact, Mode::AddOnly] {
                let mut gap = 0.0f64;
                let run = |warm: bool, gap: &mut f64| {
                    let mut r = Runner::new(&qp, kind, mode);
                    let mut its = 0usize;
                    let mut objs = vec![f64::NAN; costs.len()];
                    let t = time_calls(calls, warmup, |k| {
                        its += if warm {
                            r.warm(&costs[k])
                        } else {
                            r.cold(&costs[k])
                        };
                        objs[k] = r.objective();
                    });
                    for (o, f) in objs.iter().zip(&ref_obj) {
                        if o.is_finite() && f.is_finite() {
                            let rel = (o - f) / (1.0 + f.abs());
                            let rel = if mode == Mode::Exact { rel.abs() } else { -rel };
                            *gap = gap.max(rel);
                        }
                    }
                    (median(&t), its as f64 / (calls + warmup) as f64)
                };
                let (cold, its_cold) = run(false, &mut gap);
                let (warm, its_warm) = run(true, &mut gap);
                println!(
                    "| {n} | {m} | {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.1} / {:.1} | {:.0e} |",
                    kind.name(),
                    mode_name(mode),
                    cold * 1e6,
                    warm * 1e6,
                    clar / cold,
                    clar / warm,
                    warm / cold,
                    its_cold,
                    its_warm,
                    gap
                );
            }
        }
    }
    println!("\n| n | m | clarabel us (setup + solve) | clarabel iterations |");
    println!("|---:|---:|---:|---:|");
    for (n, m, t, its) in clar_rows {
        println!("| {n} | {m} | {:.1} | {its:.1} |", t * 1e6);
    }
    println!();
}

fn us(s: f64) -> String {
    let u = s * 1e6;
    if u >= 100.0 {
        format!("{u:.0}")
    } else if u >= 10.0 {
        format!("{u:.1}")
    } else {
        format!("{u:.2}")
    }
}

/// Every `simulate` variant over the default scenario's QP sequence.
fn walking(quick: bool) {
    use lmpc_walking::closed_loop::Scenario;
    use lmpc_walking::variants::Variant;
    let scn = Scenario::default_walk();
    let every = if quick { 10 } else { 1 };
    let ticks = scn.ticks();
    println!("## Walking QP sequence: every `simulate` variant, default scenario\n");
    println!(
        "`Scenario::default_walk()` (`lmpc-walking simulate` without options): N = {}, \
         T = {} ms, n = m = {}, {} s, turning steps, push (0.1, 0.1) m/s at 3 s: {ticks} QPs. \
         Each variant runs its own closed loop as `simulate` does; a QP's time is the online \
         work from state in to first jerk out (one shot, no repeats), after an untimed \
         warm-up pass over the first 50 ticks. clarabel (setup + solve, tolerances 1e-10) is \
         timed on every {every}{} QP of the `structured-cold-exact` loop (same states; its \
         first jerk is checked against the exact one). `x clar` = clarabel median / this \
         median; `/ swe` = this median / `structured-warm-exact` median; `zmp viol` = largest \
         closed-loop ZMP violation over the run (m).\n",
        scn.horizon,
        scn.lipm.period * 1e3,
        2 * scn.horizon,
        scn.duration,
        if every == 1 { "st" } else { "th" }
    );
    let mut rows: Vec<(Variant, RunStats, f64)> = Vec::new();
    for v in Variant::all() {
        if v.is_interior_point() {
            let s = clarabel_subset(&scn, every);
            rows.push((v, RunStats::new(&s), f64::NAN));
        } else {
            let (s, viol, fell) = run_loop(WalkLoop::variant(scn.clone(), v), 50);
            assert!(fell.is_none(), "{}: fell at {fell:?} s", v.name());
            rows.push((v, RunStats::new(&s), viol));
        }
    }
    let clar = rows[0].1.median;
    let swe = rows
        .iter()
        .find(|r| r.0 == Variant::STRUCTURED_WARM_EXACT)
        .map(|r| r.1.median)
        .expect("every variant ran");
    println!("| variant | QPs | median us | mean us | p99 us | max us | x clar | / swe | iterations | active | zmp viol |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (v, st, viol) in &rows {
        println!(
            "| {} | {} | {} | {} | {} | {} | {:.1} | {:.2} | {:.1} | {:.1} | {} |",
            v.name(),
            st.count,
            us(st.median),
            us(st.mean),
            us(st.p99),
            us(st.max),
            clar / st.median,
            st.median / swe,
            st.iterations,
            st.active,
            if viol.is_nan() {
                "-".to_string()
            } else {
                format!("{viol:.0e}")
            }
        );
    }
    println!();
}

/// Structured warm/cold exact vs dense Cholesky cold exact over N, in
/// both families: the constant 1.5 s preview (primary), then T = 20 ms.
fn scaling(quick: bool) {
    // (b) stops at 4 s: after their fall (N = 16, 32) the loops diverge
    // (state beyond the cache's 1e6 bounds by 5 s).
    let duration = |p| match p {
        Preview::Constant => 10.0,
        Preview::FixedPeriod => 4.0,
    };
    let repeats = if quick { 3 } else { 5 };
    println!("## Scaling with the horizon N (m = 2N)\n");
    println!(
        "The default walk (turning steps, push (0.1, 0.1) m/s at 3 s) with horizon N, in two \
         families: (a) the default preview N T = 1.5 s at every N (T = 1.5 s / N, what \
         `lmpc-walking simulate --horizon N` runs: the same walk, N only sets the time \
         resolution and the QP size), over {} s; (b) T = 20 ms at every N (the preview grows \
         from 0.32 s to 6 s), over {} s (the loops that fell diverge later). Each solver runs its own closed loop; a QP's time is the \
         online work from state in to first jerk out, the best of {repeats} solves from the \
         same solver state (clones made outside the timed region, as `simulate --repeat`), \
         after an untimed warm-up pass over 20 ticks. `cholesky-cold-exact` is qp-core's \
         dense `GramCholesky` on `M = D blockdiag(R, R)` rebuilt per tick, cold, exact mode \
         (same QPs and answers as the structured exact solvers). Columns: medians per QP \
         (`warm mean` = mean), `active` = mean active rows of the warm loop, `warm / row` = \
         warm mean time / mean active rows. Exponents: least-squares slope of log(time) \
         against log N (1 = linear), over the five horizons and over N = 75..300. \
         `falls at`: when the capture point of the `structured-warm-exact` loop first left \
         the support by more than 0.5 m (`simulate` would stop that variant there; this \
         loop carries on, the ZMP still inside its supports).\n",
        duration(Preview::Constant),
        duration(Preview::FixedPeriod)
    );
    for preview in Preview::ALL {
        scaling_family(preview, duration(preview), repeats);
    }
}

/// `x` with 3 decimals, trailing zeros dropped (93.75, 46.875, 20).
fn trim(x: f64) -> String {
    let s = format!("{x:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn scaling_family(preview: Preview, duration: f64, repeats: usize) {
    match preview {
        Preview::Constant => {
            println!("### (a) Constant preview N T = 1.5 s (T = 1.5 s / N)\n")
        }
        Preview::FixedPeriod => println!("### (b) Fixed period T = 20 ms (preview N T grows)\n"),
    }
    println!("| N | m | T ms | preview s | QPs | structured-warm-exact us | warm mean us | structured-cold-exact us | cholesky-cold-exact us | cold / warm | cholesky / warm | its warm / cold | active | warm / row us | falls at |");
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    // Per solver: (N, median), (N, mean); then warm mean per active row.
    let mut medians: Vec<Vec<(f64, f64)>> = vec![Vec::new(); 3];
    let mut means: Vec<Vec<(f64, f64)>> = vec![Vec::new(); 3];
    let mut per_row = Vec::new();
    let mut fell = Vec::new();
    let mut active = Vec::new();
    for n in SCALING_HORIZONS {
        let scn = scaling_scenario(n, preview, duration);
        let period = scn.lipm.period;
        let mut st = Vec::new();
        let mut falls = None;
        for (i, which) in ScalingSolver::ALL.into_iter().enumerate() {
            let lp = WalkLoop::scaling(scn.clone(), which).with_repeats(repeats);
            let (s, _, f) = run_loop(lp, 20);
            if i == 0 {
                falls = f;
            }
            let r = RunStats::new(&s);
            medians[i].push((n as f64, r.median));
            means[i].push((n as f64, r.mean));
            st.push(r);
        }
        let row = st[0].mean / st[0].active.max(1.0);
        per_row.push((n as f64, row));
        active.push(st[0].active);
        if let Some(t) = falls {
            fell.push((n, n as f64 * period, t));
        }
        println!(
            "| {n} | {} | {} | {:.2} | {} | {} | {} | {} | {} | {:.2} | {:.1} | {:.1} / {:.1} | {:.1} | {:.3} | {} |",
            2 * n,
            trim(period * 1e3),
            n as f64 * period,
            st[0].count,
            us(st[0].median),
            us(st[0].mean),
            us(st[1].median),
            us(st[2].median),
            st[1].median / st[0].median,
            st[2].median / st[0].median,
            st[0].iterations,
            st[1].iterations,
            st[0].active,
            row * 1e6,
            falls.map_or("-".to_string(), |t| format!("{t:.2} s"))
        );
    }
    println!();
    println!("| solver | medians, N = 16..300 | means, N = 16..300 | medians, N = 75..300 | means, N = 75..300 |");
    println!("|---|---:|---:|---:|---:|");
    for (i, which) in ScalingSolver::ALL.into_iter().enumerate() {
        println!(
            "| {} | {:.2} | {:.2} | {:.2} | {:.2} |",
            which.name(),
            loglog_slope(&medians[i]),
            loglog_slope(&means[i]),
            loglog_slope(&medians[i][2..]),
            loglog_slope(&means[i][2..])
        );
    }
    println!(
        "| structured-warm-exact per active row (mean / active) | - | {:.2} | - | {:.2} |",
        loglog_slope(&per_row),
        loglog_slope(&per_row[2..])
    );
    println!();
    let list = |xs: &[f64]| {
        xs.iter()
            .map(|a| format!("{a:.1}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if fell.is_empty() {
        println!(
            "No fall at any N. Mean active rows of the warm loop over N = 16..300: {}.\n",
            list(&active)
        );
    } else {
        let which: Vec<String> = fell
            .iter()
            .map(|(n, p, t)| format!("N = {n} (preview {p:.2} s, falls at {t:.2} s)"))
            .collect();
        println!(
            "Falls: {}: a preview that short cannot keep the robot up, and the QPs after the \
             fall are saturated ones with more active rows and iterations, which flattens \
             the five-point fit. Mean active rows of the warm loop over N = 16..300: {}.\n",
            which.join(", "),
            list(&active)
        );
    }
}
