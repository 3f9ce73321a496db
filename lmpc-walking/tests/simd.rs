//! The AVX2 copies of the walking kernels and of qp-core's loop give the
//! same closed loop, bit for bit, as the baseline copies (`qp_core::simd`).
//!
//! Its own test binary: `force_baseline` is process-wide.

use lmpc_walking::closed_loop::{cache_for, Scenario};
use lmpc_walking::structured::StructuredMpc;
use lmpc_walking::tick::TickSolver;
use lmpc_walking::variants::Variant;
use qp_core::simd::{avx2_enabled, force_baseline};

/// Per tick: jerk bits, iterations, active rows.
type Ticks = Vec<(u64, u64, usize, usize)>;

/// The closed loop's ticks and the final ZMP plan's bits.
fn closed_loop(variant: Variant, baseline: bool) -> (Ticks, Vec<u64>) {
    force_baseline(baseline);
    let scn = Scenario::default_walk();
    let cache = cache_for(&scn).expect("cache");
    let table = scn.table();
    let lipm = cache.lipm;
    let mut mpc = StructuredMpc::new(cache.clone(), variant.options().expect("loop variant"));
    let mut state = [[0.0f64; 3]; 2];
    let mut ticks = Vec::new();
    for tick in 0..scn.ticks() {
        if tick == 150 {
            state[0][1] += 0.1;
            state[1][1] += 0.1;
        }
        let out = mpc.solve(&table, tick, &state).expect("solve");
        ticks.push((
            out.jerk[0].to_bits(),
            out.jerk[1].to_bits(),
            out.iterations,
            out.active,
        ));
        for (x, u) in state.iter_mut().zip(out.jerk) {
            *x = lipm.step(x, u);
        }
    }
    let z = mpc.zmp_trajectory(&table, scn.ticks() - 1);
    let zbits = z[0].iter().chain(&z[1]).map(|v| v.to_bits()).collect();
    force_baseline(false);
    (ticks, zbits)
}

#[test]
fn avx2_and_baseline_walks_agree_bit_for_bit() {
    force_baseline(false);
    if !avx2_enabled() {
        eprintln!("no AVX2 on this CPU: both runs take the baseline copy");
    }
    for variant in [
        Variant::STRUCTURED_COLD_EXACT,
        Variant::STRUCTURED_WARM_EXACT,
        Variant::STRUCTURED_WARM_2ITER,
    ] {
        let fast = closed_loop(variant, false);
        let base = closed_loop(variant, true);
        assert_eq!(fast.0.len(), 500);
        assert_eq!(fast, base, "{variant:?}");
    }
}
