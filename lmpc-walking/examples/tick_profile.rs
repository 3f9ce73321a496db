//! Where the time of one tick goes: run a structured variant's closed loop
//! (default scenario) many times without any diagnostics, for `perf record`.
//!
//! `cargo run --release -p lmpc-walking --example tick_profile -- [warm|cold|2iter|assembly|push] [repeats]`
//!
//! `push` times the warm exact solve of the push tick (tick 150) alone,
//! `repeats * 500` times from the same solver state.

use std::time::Instant;

use lmpc_walking::closed_loop::Scenario;
use lmpc_walking::structured::StructuredMpc;
use lmpc_walking::tick::TickSolver;
use lmpc_walking::variants::Variant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let variant = match args.get(1).map(String::as_str) {
        Some("cold") => Variant::STRUCTURED_COLD_EXACT,
        Some("2iter") => Variant::STRUCTURED_WARM_2ITER,
        _ => Variant::STRUCTURED_WARM_EXACT,
    };
    let repeats: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let scn = Scenario::default_walk();
    let cache = lmpc_walking::closed_loop::cache_for(&scn).expect("cache");
    let table = scn.table();
    if args.get(1).map(String::as_str) == Some("assembly") {
        // The per-tick data work alone: rows from the plan, free response,
        // unconstrained ZMP.
        let mut hz = lmpc_walking::horizon::Horizon::new(cache.n);
        let state = [[0.01, 0.1, 0.2], [0.02, -0.1, 0.3]];
        let t0 = Instant::now();
        let mut acc = 0.0;
        for r in 0..repeats * 500 {
            hz.fill_rows(&table, r % 400);
            hz.fill_unconstrained_absolute(&cache, &state);
            acc += hz.zunc[0][3];
        }
        let dt = t0.elapsed().as_secs_f64() / (repeats * 500) as f64;
        println!("assembly: {:.3} us per tick ({acc:.1})", dt * 1e6);
        return;
    }
    let lipm = cache.lipm;
    if args.get(1).map(String::as_str) == Some("push") {
        let mut solver =
            StructuredMpc::new(cache.clone(), variant.options().expect("loop variant"));
        let mut state = [[0.0f64; 3]; 2];
        for tick in 0..150 {
            let out = solver.solve(&table, tick, &state).expect("solve");
            for ax in 0..2 {
                state[ax] = lipm.step(&state[ax], out.jerk[ax]);
            }
        }
        state[0][1] += 0.1;
        state[1][1] += 0.1;
        let mut best = f64::INFINITY;
        let mut total = 0.0;
        let mut iters = 0;
        let runs = repeats * 500;
        for _ in 0..runs {
            let mut trial = solver.clone();
            let t0 = Instant::now();
            let out = trial.solve(&table, 150, &state).expect("solve");
            let dt = t0.elapsed().as_secs_f64();
            best = best.min(dt);
            total += dt;
            iters = out.iterations;
        }
        println!(
            "push tick: {iters} iterations, best {:.3} us, mean {:.3} us",
            best * 1e6,
            total / runs as f64 * 1e6
        );
        return;
    }
    let mut solver = StructuredMpc::new(cache.clone(), variant.options().expect("loop variant"));
    let mut total = 0.0;
    let mut count = 0usize;
    for _ in 0..repeats {
        solver.reset();
        let mut state = [[0.0f64; 3]; 2];
        for tick in 0..scn.ticks() {
            if tick == 150 {
                state[0][1] += 0.1;
                state[1][1] += 0.1;
            }
            let t0 = Instant::now();
            let out = solver.solve(&table, tick, &state).expect("solve");
            total += t0.elapsed().as_secs_f64();
            count += 1;
            for ax in 0..2 {
                state[ax] = lipm.step(&state[ax], out.jerk[ax]);
            }
        }
    }
    println!(
        "{}: {} ticks, mean {:.3} us per tick",
        variant.name(),
        count,
        total / count as f64 * 1e6
    );
}
