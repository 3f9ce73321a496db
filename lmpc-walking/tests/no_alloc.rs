//! Allocation proof for the structured walking solve (the per-tick
//! `StructuredMpc::solve`): after setup, a whole closed loop of ticks (solve,
//! read the jerk, step the LIPM), a push included, makes no heap allocation,
//! from the first tick on, cold and warm, exact and iteration-limited.
//! `QP_ALLOC_TRACE=1` prints a backtrace of the first allocations.

use lmpc_walking::closed_loop::{cache_for, Scenario};
use lmpc_walking::structured::StructuredMpc;
use lmpc_walking::tick::TickSolver;
use lmpc_walking::tick::{SolveOptions, Start};
use qp_core::{Mode, Status};

#[path = "../../qp-core/tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count_allocs;

fn check_walking(options: SolveOptions) {
    let scn = Scenario::default_walk();
    let cache = cache_for(&scn).expect("default scenario");
    let table = scn.table();
    let lipm = scn.lipm;
    let mut mpc = StructuredMpc::new(cache, options);
    let mut state = [[0.0f64; 3]; 2];
    let ticks = 300.min(scn.ticks());
    let mut worst = 0;
    let mut iterations = 0;
    for tick in 0..ticks {
        if tick == 150 {
            // A push: the warm start then has to remove and add rows.
            state[0][1] += 0.1;
            state[1][1] += 0.1;
        }
        let (out, count) = count_allocs(|| mpc.solve(&table, tick, &state));
        let out = out.unwrap_or_else(|e| panic!("{options:?} tick {tick}: {e}"));
        assert!(
            matches!(out.status, Status::Optimal | Status::IterationLimit),
            "{options:?} tick {tick}: {:?}",
            out.status
        );
        worst = worst.max(count);
        assert_eq!(
            count, 0,
            "{options:?} tick {tick}: solve allocated {count} times"
        );
        iterations += out.iterations;
        for (st, jerk) in state.iter_mut().zip(out.jerk) {
            *st = lipm.step(st, jerk);
        }
    }
    assert_eq!(worst, 0);
    assert!(
        iterations >= ticks,
        "{options:?}: only {iterations} iterations in {ticks} ticks"
    );
}

#[test]
fn no_alloc_walking_structured_cold_exact() {
    check_walking(SolveOptions {
        start: Start::Cold,
        mode: Mode::Exact,
        max_iter: None,
    });
}

#[test]
fn no_alloc_walking_structured_warm_exact() {
    check_walking(SolveOptions {
        start: Start::Warm,
        mode: Mode::Exact,
        max_iter: None,
    });
}

#[test]
fn no_alloc_walking_structured_warm_2iter() {
    check_walking(SolveOptions {
        start: Start::Warm,
        mode: Mode::AddOnly,
        max_iter: Some(2),
    });
}
