//! Criterion: every qp-core backend x mode, cold and warm, on seeded random
//! dense QPs (n in {20, 50, 150}, m in {n, 2n}), and clarabel on the same
//! problems. Each measured call solves the next QP of a cost sequence (only
//! `g` changes), so warm starts carry over from call to call.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use qp_benches::{cost_sequence, mode_name, random_qp, ClarabelQp, Runner, BACKENDS, SIZES};
use qp_core::Mode;
use std::hint::black_box;
use std::time::Duration;

const SEQUENCE: usize = 64;

fn dense(c: &mut Criterion) {
    for (n, m) in SIZES {
        let qp = random_qp(1000 + n as u64 * 7 + m as u64, n, m);
        let costs = cost_sequence(&qp, 17, SEQUENCE);
        let mut group = c.benchmark_group(format!("dense/n{n}_m{m}"));
        for kind in BACKENDS {
            for mode in [Mode::Exact, Mode::AddOnly] {
                let label = format!("{}-{}", kind.name(), mode_name(mode));
                let mut r = Runner::new(&qp, kind, mode);
                let mut k = 0;
                group.bench_function(BenchmarkId::new("cold", &label), |b| {
                    b.iter(|| {
                        k = (k + 1) % SEQUENCE;
                        black_box(r.cold(&costs[k]))
                    })
                });
                let mut r = Runner::new(&qp, kind, mode);
                group.bench_function(BenchmarkId::new("warm", &label), |b| {
                    b.iter(|| {
                        k = (k + 1) % SEQUENCE;
                        black_box(r.warm(&costs[k]))
                    })
                });
            }
        }
        let reference = ClarabelQp::new(&qp);
        let mut k = 0;
        group.bench_function(BenchmarkId::new("cold", "clarabel"), |b| {
            b.iter(|| {
                k = (k + 1) % SEQUENCE;
                black_box(reference.solve(&costs[k]))
            })
        });
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    targets = dense
}
criterion_main!(benches);
