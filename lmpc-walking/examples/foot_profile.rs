//! Where the time of one footstep tick goes: the default automatic-footstep
//! walk's closed loop with one structured variant, many times, without the
//! diagnostics of `simulate`, for `perf record`.
//!
//! `cargo run --release -p lmpc-walking --example foot_profile -- [warm|cold|2iter] [repeats] [tick]`
//!
//! With `tick`, that tick alone, `repeats * 100` times from the same state.

use std::time::Instant;

use lmpc_walking::footsteps::walk::{auto_loop, solver_for, AutoScenario, Landed};
use lmpc_walking::variants::Variant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let variant = match args.get(1).map(String::as_str) {
        Some("cold") => Variant::STRUCTURED_COLD_EXACT,
        Some("2iter") => Variant::STRUCTURED_WARM_2ITER,
        _ => Variant::STRUCTURED_WARM_EXACT,
    };
    let repeats: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let scn = AutoScenario::default_walk();
    let cache = scn.cache().expect("cache");
    let ticks = scn.ticks();
    if let Some(at) = args.get(3).and_then(|s| s.parse::<usize>().ok()) {
        // One tick alone, from the same solver state each time.
        let solver = solver_for(variant, &cache).expect("footstep variant");
        let mut lp = auto_loop(solver, &scn, 1);
        let mut ground = Landed::new(&cache.schedule);
        for _ in 0..at {
            let s = lp.step(&ground).expect("tick");
            ground.land(&s.out);
        }
        let (mut best, mut iters) = (f64::INFINITY, 0);
        for _ in 0..repeats * 100 {
            let mut trial = lp.clone();
            let s = trial.step(&ground).expect("tick");
            best = best.min(s.seconds);
            iters = s.out.iterations;
        }
        println!("tick {at}: {iters} iterations, best {:.3} us", best * 1e6);
        return;
    }
    let mut best = vec![f64::INFINITY; ticks];
    let t0 = Instant::now();
    for _ in 0..repeats {
        let solver = solver_for(variant, &cache).expect("footstep variant");
        let mut lp = auto_loop(solver, &scn, 1);
        let mut ground = Landed::new(&cache.schedule);
        for b in best.iter_mut() {
            let s = lp.step(&ground).expect("tick");
            ground.land(&s.out);
            *b = b.min(s.seconds);
        }
    }
    let wall = t0.elapsed().as_secs_f64() / (repeats * ticks) as f64;
    let mean = best.iter().sum::<f64>() / ticks as f64;
    let max = best.iter().cloned().fold(0.0, f64::max);
    println!(
        "{}: best per tick over {repeats} runs: mean {:.3} us, max {:.3} us; wall per tick {:.3} us",
        variant.name(),
        mean * 1e6,
        max * 1e6,
        wall * 1e6
    );
}
