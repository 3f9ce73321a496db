//! Input validation found by fuzzing (fuzz/artifacts/walking): states,
//! plans and pendulum/weights beyond the physical range get typed errors,
//! and every `Ok` answer is finite and feasible.

// Index loops over the two axes read like the equations.

use std::sync::Arc;

use lmpc_walking::cache::{
    check_state, CacheError, MpcCache, State, StateError, Weights, HEIGHT_RANGE, JERK_WEIGHT_RANGE,
    MAX_TRACKING_WEIGHT, PERIOD_RANGE,
};
use lmpc_walking::clarabel_mpc::{ClarabelError, ClarabelMpc};
use lmpc_walking::dense_mpc::{CholeskyMpc, GramSchmidtMpc};
use lmpc_walking::model::Lipm;
use lmpc_walking::plan::{FootstepPlan, PlanError, PlanTable, Support, MAX_COORDINATE};
use lmpc_walking::structured::StructuredMpc;
use lmpc_walking::tick::TickSolver;
use lmpc_walking::tick::{SolveError, SolveOptions, Start, TickOutput};
use qp_core::active_set::Mode;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn one_line(msg: &str) {
    assert!(!msg.is_empty() && !msg.contains('\n'), "{msg:?}");
}

fn options(start: Start, mode: Mode) -> SolveOptions {
    SolveOptions {
        start,
        mode,
        max_iter: None,
    }
}

fn single_support(center: [f64; 2], yaw: f64, half_size: [f64; 2]) -> FootstepPlan {
    FootstepPlan::new(vec![Support {
        center,
        yaw,
        half_size,
        start: 0.0,
    }])
    .unwrap()
}

/// Every solver of the crate on one tick.
fn solve_all(
    cache: &Arc<MpcCache>,
    table: &PlanTable,
    state: &State,
) -> Vec<Result<TickOutput, String>> {
    let mut out = Vec::new();
    for start in [Start::Cold, Start::Warm] {
        for mode in [Mode::Exact, Mode::AddOnly] {
            let o = options(start, mode);
            let mut s = StructuredMpc::new(cache.clone(), o);
            out.push(s.solve(table, 0, state).map_err(|e| e.to_string()));
            let mut c = CholeskyMpc::new(cache.clone(), o);
            out.push(c.solve(table, 0, state).map_err(|e| e.to_string()));
            let mut g = GramSchmidtMpc::new(cache.clone(), o);
            out.push(g.solve(table, 0, state).map_err(|e| e.to_string()));
        }
    }
    let mut cl = ClarabelMpc::new(cache.clone());
    out.push(cl.solve(table, 0, state).map_err(|e| e.to_string()));
    out
}

/// The active-set solvers only (clarabel, an interior-point method, may
/// call a 2e-9 m wide support infeasible at its 1e-10 tolerances).
fn solve_active_set(
    cache: &Arc<MpcCache>,
    table: &PlanTable,
    state: &State,
) -> Vec<Result<TickOutput, String>> {
    let mut out = solve_all(cache, table, state);
    out.pop();
    out
}

fn default_cache(n: usize) -> Arc<MpcCache> {
    Arc::new(MpcCache::new(Lipm::new(0.02, 0.8), n, Weights::default()).unwrap())
}

#[test]
fn non_finite_and_huge_states_are_refused_by_every_solver() {
    let cache = default_cache(8);
    let plan = single_support([0.0, 0.0], 0.0, [0.1, 0.05]);
    let table = PlanTable::new(&plan, 0.02, 20);
    let mut rng = ChaCha8Rng::seed_from_u64(7_001);
    for value in [f64::NAN, f64::INFINITY, -f64::INFINITY, 5e17, 1e300, -2e6] {
        for _ in 0..4 {
            let (axis, index) = (rng.gen_range(0..2), rng.gen_range(0..3));
            let mut state: State = [[0.0; 3]; 2];
            for x in state.iter_mut().flatten() {
                *x = rng.gen_range(-0.05..0.05);
            }
            state[axis][index] = value;
            let e = check_state(&state).unwrap_err();
            assert_eq!((e.axis, e.index), (axis, index));
            assert_eq!(e.value.to_bits(), value.to_bits());
            for o in [
                options(Start::Cold, Mode::Exact),
                options(Start::Warm, Mode::AddOnly),
            ] {
                let mut s = StructuredMpc::new(cache.clone(), o);
                match s.solve(&table, 0, &state) {
                    Err(SolveError::BadState {
                        axis: a, index: i, ..
                    }) => {
                        assert_eq!((a, i), (axis, index));
                    }
                    other => panic!("structured: {other:?} for {state:?}"),
                }
                let mut c = CholeskyMpc::new(cache.clone(), o);
                assert!(matches!(
                    c.solve(&table, 0, &state),
                    Err(SolveError::BadState { .. })
                ));
                let mut g = GramSchmidtMpc::new(cache.clone(), o);
                assert!(matches!(
                    g.solve(&table, 0, &state),
                    Err(SolveError::BadState { .. })
                ));
            }
            let mut cl = ClarabelMpc::new(cache.clone());
            assert!(matches!(
                cl.solve(&table, 0, &state),
                Err(ClarabelError::BadState { .. })
            ));
            for msg in solve_all(&cache, &table, &state) {
                one_line(&msg.unwrap_err());
            }
        }
    }
    // Large but physical states are solved, finitely and feasibly.
    for mag in [1.0, 1e3, 1e6] {
        let state: State = [[mag, -mag, mag], [-mag, mag, -mag]];
        assert_eq!(check_state(&state), Ok(()));
        for out in solve_all(&cache, &table, &state) {
            let out = out.unwrap();
            assert!(out.jerk.iter().all(|j| j.is_finite()), "{out:?}");
            let lipm = cache.lipm;
            let next = [0, 1].map(|ax| lipm.step(&state[ax], out.jerk[ax]));
            let zmp = [lipm.zmp(&next[0]), lipm.zmp(&next[1])];
            assert!(table.rows_at(1).violation(zmp) <= 1e-7 * (1.0 + 10.0 * mag));
        }
    }
    let msg = StateError {
        axis: 1,
        index: 2,
        value: 5e17,
    }
    .to_string();
    one_line(&msg);
    assert!(msg.contains("acceleration"), "{msg}");
}

/// `crash-thin-support-sane-state-ok-nan-jerk`: the thin support was not the
/// cause; the input's jerk weight was `f64::MAX`, so `Q' = a I + ...` made
/// `Gamma = P_zu Q'^-1 P_zu'` underflow to ~1e-308 and the loop divided by
/// zero. The weight is now refused; the same thin support with sane weights
/// solves.
#[test]
fn thin_support_solves_and_absurd_jerk_weight_is_refused() {
    let plan = single_support([0.2, 0.2], -4.5, [0.150390625, 1e-9]);
    let state: State = [
        [-0.05, -0.09375, -0.25],
        [-0.19687500000000002, 0.05, -0.24375000000000002],
    ];
    let lipm = Lipm::new(0.02, 0.8);
    let hostile = Weights {
        jerk: f64::MAX,
        velocity: 0.9999999999999998,
        position: 0.9999999999999998,
    };
    match MpcCache::new(lipm, 8, hostile) {
        Err(e @ CacheError::BadWeights { field: "jerk", .. }) => one_line(&e.to_string()),
        other => panic!("{other:?}"),
    }
    let mut rng = ChaCha8Rng::seed_from_u64(7_002);
    for _ in 0..20 {
        let n = rng.gen_range(1..=16);
        let weights = Weights {
            jerk: 10f64.powf(rng.gen_range(-6.0..6.0)),
            velocity: rng.gen_range(0.0..1e3),
            position: rng.gen_range(0.0..1e3),
        };
        let cache = Arc::new(MpcCache::new(lipm, n, weights).unwrap());
        let table = PlanTable::new(&plan, lipm.period, n + 20);
        for out in solve_active_set(&cache, &table, &state) {
            let out = out.unwrap_or_else(|e| panic!("{e} for {weights:?}, N = {n}"));
            assert!(out.jerk.iter().all(|j| j.is_finite()), "{out:?}");
        }
        // A closed loop on the structured cold exact answer stays feasible.
        let mut mpc = StructuredMpc::new(cache.clone(), options(Start::Cold, Mode::Exact));
        let mut x = state;
        for tick in 0..8 {
            let out = mpc.solve(&table, tick, &x).unwrap();
            for ax in 0..2 {
                x[ax] = lipm.step(&x[ax], out.jerk[ax]);
            }
            let zmp = [lipm.zmp(&x[0]), lipm.zmp(&x[1])];
            assert!(table.rows_at(tick + 1).violation(zmp) <= 1e-7);
        }
    }
}

#[test]
fn plan_coordinates_beyond_the_physical_range_are_refused() {
    let ok = Support {
        center: [0.1, -0.1],
        yaw: 0.3,
        half_size: [0.1, 0.05],
        start: 0.0,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(7_003);
    for value in [1e303, -1e303, 1.5e6, -MAX_COORDINATE * 1.0001] {
        for _ in 0..4 {
            let field = rng.gen_range(0..4);
            let mut bad = Support { start: 0.5, ..ok };
            match field {
                0 | 1 => bad.center[field] = value,
                _ => bad.half_size[field - 2] = value.abs(),
            }
            let e = FootstepPlan::new(vec![ok, bad]).unwrap_err();
            let want = if field < 2 { value } else { value.abs() };
            assert_eq!(
                e,
                PlanError::OutOfRange {
                    index: 1,
                    value: want
                }
            );
            one_line(&e.to_string());
        }
    }
    // At the bound: accepted.
    let edge = Support {
        center: [MAX_COORDINATE, -MAX_COORDINATE],
        half_size: [MAX_COORDINATE, 0.1],
        ..ok
    };
    assert!(FootstepPlan::new(vec![edge]).is_ok());
    // Non-finite numbers stay BadSupport.
    let nan = Support {
        center: [f64::NAN, 0.0],
        ..ok
    };
    assert_eq!(
        FootstepPlan::new(vec![nan]),
        Err(PlanError::BadSupport { index: 0 })
    );
}

#[test]
fn cache_refuses_non_physical_pendulums_and_weights() {
    let w = Weights::default();
    let bad_pendulum = [
        (Lipm::new(0.02, 1e300), "height"),
        (Lipm::new(0.02, f64::INFINITY), "height"),
        (Lipm::new(0.5, 0.8), "period"),
        (Lipm::new(f64::INFINITY, 0.8), "period"),
        (Lipm::new(1e-300, 0.8), "period"),
        (
            Lipm {
                gravity: 1e300,
                ..Lipm::new(0.02, 0.8)
            },
            "gravity",
        ),
    ];
    for (lipm, field) in bad_pendulum {
        match MpcCache::new(lipm, 8, w) {
            Err(e @ CacheError::BadPendulum { field: f, .. }) if f == field => {
                one_line(&e.to_string())
            }
            other => panic!("{lipm:?}: {other:?}"),
        }
    }
    for lipm in [
        Lipm::new(0.0, 0.8),
        Lipm::new(-0.02, 0.8),
        Lipm::new(f64::NAN, 0.8),
        Lipm::new(0.02, f64::NAN),
    ] {
        assert_eq!(
            MpcCache::new(lipm, 8, w).unwrap_err(),
            CacheError::BadDimensions
        );
    }
    let lipm = Lipm::new(0.02, 0.8);
    let bad_weights = [
        (Weights { jerk: -1.0, ..w }, "jerk"),
        (Weights { jerk: 0.0, ..w }, "jerk"),
        (
            Weights {
                jerk: f64::NAN,
                ..w
            },
            "jerk",
        ),
        (
            Weights {
                jerk: f64::MAX,
                ..w
            },
            "jerk",
        ),
        (
            Weights {
                velocity: -1.0,
                ..w
            },
            "velocity",
        ),
        (
            Weights {
                velocity: f64::INFINITY,
                ..w
            },
            "velocity",
        ),
        (
            Weights {
                position: -1e-3,
                ..w
            },
            "position",
        ),
        (Weights { position: 1e7, ..w }, "position"),
    ];
    for (weights, field) in bad_weights {
        match MpcCache::new(lipm, 8, weights) {
            Err(e @ CacheError::BadWeights { field: f, .. }) if f == field => {
                one_line(&e.to_string())
            }
            other => panic!("{weights:?}: {other:?}"),
        }
    }
    one_line(&CacheError::NonFinite { matrix: "gamma" }.to_string());
}

/// Over the documented ranges (horizons of the fuzzer, 1..=16), the cache is
/// either refused with a typed error or finite, and a zero state then solves
/// to a finite, feasible answer.
#[test]
fn accepted_caches_are_finite_and_solve_at_rest() {
    let mut rng = ChaCha8Rng::seed_from_u64(7_004);
    let plan = single_support([0.0, 0.0], 0.2, [0.1, 0.05]);
    let log =
        |r: (f64, f64), rng: &mut ChaCha8Rng| 10f64.powf(rng.gen_range(r.0.log10()..=r.1.log10()));
    let mut corners = vec![];
    for period in [PERIOD_RANGE.0, 0.02, PERIOD_RANGE.1] {
        for height in [HEIGHT_RANGE.0, 0.8, HEIGHT_RANGE.1] {
            for weights in [
                Weights::default(),
                Weights {
                    jerk: JERK_WEIGHT_RANGE.0,
                    velocity: MAX_TRACKING_WEIGHT,
                    position: MAX_TRACKING_WEIGHT,
                },
                Weights {
                    jerk: JERK_WEIGHT_RANGE.1,
                    velocity: 0.0,
                    position: 0.0,
                },
            ] {
                corners.push((Lipm::new(period, height), weights));
            }
        }
    }
    for _ in 0..60 {
        let weights = Weights {
            jerk: log(JERK_WEIGHT_RANGE, &mut rng),
            velocity: log((1e-3, MAX_TRACKING_WEIGHT), &mut rng),
            position: log((1e-3, MAX_TRACKING_WEIGHT), &mut rng),
        };
        let lipm = Lipm::new(log(PERIOD_RANGE, &mut rng), log(HEIGHT_RANGE, &mut rng));
        corners.push((lipm, weights));
    }
    for (lipm, weights) in corners {
        for n in [1, 2, 8, 16] {
            let cache = match MpcCache::new(lipm, n, weights) {
                Ok(c) => Arc::new(c),
                Err(e) => {
                    assert!(matches!(e, CacheError::NonFinite { .. }), "{e:?}");
                    continue;
                }
            };
            for m in [&cache.gamma, &cache.r, &cache.lq, &cache.kr] {
                assert!(m.as_slice().iter().all(|x| x.is_finite()));
            }
            let table = PlanTable::new(&plan, lipm.period, n + 4);
            let state: State = [[0.0; 3]; 2];
            for out in solve_all(&cache, &table, &state) {
                let out = out.unwrap_or_else(|e| panic!("{e}: {lipm:?} {weights:?} N = {n}"));
                assert!(out.jerk.iter().all(|j| j.is_finite()));
                let next = [0, 1].map(|ax| lipm.step(&state[ax], out.jerk[ax]));
                let zmp = [lipm.zmp(&next[0]), lipm.zmp(&next[1])];
                let v = table.rows_at(1).violation(zmp);
                assert!(
                    v <= 1e-6,
                    "ZMP outside by {v:e}: {lipm:?} {weights:?} N = {n}"
                );
            }
        }
    }
}
