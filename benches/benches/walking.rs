//! Criterion: the walking QP sequence of the default scenario for every
//! `lmpc-walking simulate` variant, and the horizon scaling of the
//! structured solver (warm and cold exact) against dense Cholesky cold
//! exact, N in {16, 32, 75, 150, 300}, m = 2N, with the 1.5 s preview
//! (T = 1.5 s / N) and with T = 20 ms. Each measured call is the
//! next tick of the variant's own closed loop (pushes, solve, LIPM step;
//! the loop restarts from scratch after its last tick), so warm starts
//! carry over from call to call as in `simulate`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lmpc_walking::closed_loop::Scenario;
use lmpc_walking::variants::Variant;
use qp_benches::walking::{scaling_scenario, Preview, ScalingSolver, WalkLoop, SCALING_HORIZONS};
use std::hint::black_box;
use std::time::Duration;

fn sequence(c: &mut Criterion) {
    let mut group = c.benchmark_group("walking/default");
    for v in Variant::all() {
        let mut lp = WalkLoop::variant(Scenario::default_walk(), v);
        group.bench_function(v.name(), |b| b.iter(|| black_box(lp.step().out)));
    }
    group.finish();
}

fn scaling(c: &mut Criterion) {
    // `walking/scaling`: the constant 1.5 s preview (T = 1.5 s / N);
    // `walking/scaling-t20ms`: T = 20 ms at every N.
    for (preview, name) in [
        (Preview::Constant, "walking/scaling"),
        (Preview::FixedPeriod, "walking/scaling-t20ms"),
    ] {
        let mut group = c.benchmark_group(name);
        for n in SCALING_HORIZONS {
            for which in ScalingSolver::ALL {
                let mut lp = WalkLoop::scaling(scaling_scenario(n, preview, 10.0), which);
                group.bench_function(BenchmarkId::new(which.name(), n), |b| {
                    b.iter(|| black_box(lp.step().out))
                });
            }
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    targets = sequence, scaling
}
criterion_main!(benches);
