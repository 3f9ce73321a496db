//! Allocation proof of the footstep tick (`FootstepMpc::solve`): after
//! setup, a closed loop with a lateral push and every landing makes no heap
//! allocation, cold and warm, exact and iteration-limited.

use lmpc_walking::footsteps::structured::FootstepMpc;
use lmpc_walking::footsteps::walk::AutoScenario;
use lmpc_walking::footsteps::FootTickSolver;
use lmpc_walking::tick::{SolveOptions, Start};
use qp_core::{Mode, Status};

#[path = "../../qp-core/tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count_allocs;

fn check(options: SolveOptions) {
    let scn = AutoScenario::default_walk();
    let cache = scn.cache().unwrap();
    let lipm = scn.lipm;
    let mut mpc = FootstepMpc::new(cache.clone(), options);
    let mut centers = cache.schedule.initial_centers();
    centers.reserve(64);
    let mut state = [[0.0f64; 3]; 2];
    let mut iterations = 0;
    for tick in 0..400 {
        if tick == 150 {
            state[1][1] += 0.25;
        }
        let (out, count) = count_allocs(|| mpc.solve(&centers, tick, &state));
        let out = out.unwrap_or_else(|e| panic!("{options:?} tick {tick}: {e}"));
        assert!(matches!(
            out.status,
            Status::Optimal | Status::IterationLimit
        ));
        assert_eq!(count, 0, "{options:?} tick {tick}: {count} allocations");
        iterations += out.iterations;
        for (st, jerk) in state.iter_mut().zip(out.jerk) {
            *st = lipm.step(st, jerk);
        }
        if out.lands {
            centers.push(out.feet[0]);
        }
    }
    assert!(centers.len() >= 2 + 8);
    assert!(iterations >= 400);
}

#[test]
fn no_alloc_footsteps_cold_exact() {
    check(SolveOptions {
        start: Start::Cold,
        mode: Mode::Exact,
        max_iter: None,
    });
}

#[test]
fn no_alloc_footsteps_warm_exact() {
    check(SolveOptions {
        start: Start::Warm,
        mode: Mode::Exact,
        max_iter: None,
    });
}

#[test]
fn no_alloc_footsteps_warm_2iter() {
    check(SolveOptions {
        start: Start::Warm,
        mode: Mode::Exact,
        max_iter: Some(2),
    });
}

#[test]
fn no_alloc_footsteps_warm_add_only() {
    check(SolveOptions {
        start: Start::Warm,
        mode: Mode::AddOnly,
        max_iter: None,
    });
}
