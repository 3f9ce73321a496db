//! The default closed loop for every variant, warm starts after pushes, and
//! fall detection.

use lmpc_walking::cache::State;
use lmpc_walking::closed_loop::{self as sim, Push, Scenario, Timing, VariantRun};
use lmpc_walking::dense_mpc::CholeskyMpc;
use lmpc_walking::report::{com_deviation, summarise};
use lmpc_walking::structured::StructuredMpc;
use lmpc_walking::tick::SolveError;
use lmpc_walking::tick::TickSolver;
use lmpc_walking::variants::Variant;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SINGLE: Timing = Timing {
    repeats: 1,
    reference_repeats: 1,
};

fn run(scn: &Scenario, v: Variant) -> VariantRun {
    let cache = sim::cache_for(scn).unwrap();
    let table = scn.table();
    sim::run_variant(scn, &cache, &table, v, None, SINGLE, |_| {}).0
}

#[test]
fn default_closed_loop_every_fast_variant() {
    let scn = Scenario::default_walk();
    let reference = run(&scn, Variant::STRUCTURED_COLD_EXACT);
    assert_eq!(reference.records.len(), 500);
    for v in Variant::all() {
        if v.is_interior_point() {
            continue;
        }
        let r = if v == Variant::STRUCTURED_COLD_EXACT {
            reference.clone()
        } else {
            run(&scn, v)
        };
        let s = summarise(&r, &reference);
        assert!(r.error.is_none(), "{}: {:?}", v.name(), r.error);
        assert_eq!(r.fell_at, None, "{} fell", v.name());
        assert_eq!(r.records.len(), 500, "{}", v.name());
        assert!(
            s.zmp_violation_max <= 1e-9,
            "{}: ZMP violation {}",
            v.name(),
            s.zmp_violation_max
        );
        assert!(
            s.com_deviation_max_m < 1e-2,
            "{}: CoM deviation {}",
            v.name(),
            s.com_deviation_max_m
        );
        match v {
            Variant::STRUCTURED_COLD_EXACT | Variant::STRUCTURED_WARM_EXACT => {
                // Exact solvers find the exact active set of every QP.
                assert_eq!(s.active_minus_exact.min, 0.0, "{}", v.name());
                assert_eq!(s.active_minus_exact.max, 0.0, "{}", v.name());
                assert!(
                    s.suboptimality_max < 1e-9,
                    "{}: {}",
                    v.name(),
                    s.suboptimality_max
                );
                assert!(s.com_deviation_max_m < 1e-9, "{}", v.name());
            }
            Variant::CHOLESKY_COLD_ADD_ONLY | Variant::GRAM_SCHMIDT_COLD_ADD_ONLY => {
                // Add-only over-activates by a few rows at most.
                assert!(
                    s.active_minus_exact.min >= -1.0 && s.active_minus_exact.max <= 8.0,
                    "{}: {:?}",
                    v.name(),
                    s.active_minus_exact
                );
                assert!(s.iterations.mean > 3.0 && s.iterations.mean < 12.0);
            }
            Variant::CHOLESKY_WARM_2ITER | Variant::STRUCTURED_WARM_2ITER => {
                assert!(s.iterations.max <= 2.0);
                assert!(
                    s.active_minus_exact.min >= -20.0 && s.active_minus_exact.max <= 4.0,
                    "{}: {:?}",
                    v.name(),
                    s.active_minus_exact
                );
            }
            _ => unreachable!("{v:?}"),
        }
        // Walking really activates rows; warm starts really save iterations.
        assert!(
            s.active.mean > 2.0 && s.active.max >= 8.0,
            "{}: {:?}",
            v.name(),
            s.active
        );
        if v == Variant::STRUCTURED_WARM_EXACT {
            assert!(
                s.iterations.mean < 2.0,
                "warm exact iterations {}",
                s.iterations.mean
            );
            // The push at 3 s (tick 150) moves 8 rows into the answer's
            // working set; the bulk join takes them in one step (without it,
            // one blocked step each: 9 iterations).
            let push = &r.records[150];
            assert!(
                push.iterations <= 3,
                "push tick: {} iterations",
                push.iterations
            );
        }
        if v == Variant::STRUCTURED_COLD_EXACT {
            assert!(
                s.iterations.mean > 4.0,
                "cold exact iterations {}",
                s.iterations.mean
            );
        }
    }
}

#[test]
fn clarabel_closed_loop_on_a_subset() {
    let mut scn = Scenario::default_walk();
    scn.duration = 1.2;
    scn.pushes = vec![Push {
        time: 0.6,
        dv: [0.1, 0.1],
    }];
    let reference = run(&scn, Variant::STRUCTURED_COLD_EXACT);
    let r = run(&scn, Variant::CLARABEL);
    let s = summarise(&r, &reference);
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.records.len(), 60);
    assert!(
        s.zmp_violation_max <= 1e-9,
        "clarabel ZMP violation {}",
        s.zmp_violation_max
    );
    assert!(
        s.com_deviation_max_m < 1e-6,
        "clarabel CoM deviation {}",
        s.com_deviation_max_m
    );
    assert_eq!(s.active_minus_exact.min, 0.0);
    assert_eq!(s.active_minus_exact.max, 0.0);
    assert!(s.active.max >= 4.0);
}

/// Every warm start is feasible for its QP, whatever the pushes did.
#[test]
fn warm_start_feasible_after_pushes() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let scn = Scenario::default_walk();
    let cache = sim::cache_for(&scn).unwrap();
    let table = scn.table();
    let lipm = cache.lipm;
    for v in [
        Variant::STRUCTURED_WARM_EXACT,
        Variant::STRUCTURED_WARM_2ITER,
        Variant::CHOLESKY_WARM_2ITER,
    ] {
        let opts = v.options().unwrap();
        let mut s = StructuredMpc::new(cache.clone(), opts);
        let mut d = CholeskyMpc::new(cache.clone(), opts);
        let mut state: State = [[0.0; 3]; 2];
        let mut pushes = 0;
        for tick in 0..400 {
            if tick > 20 && rng.gen_bool(0.03) {
                state[0][1] += rng.gen_range(-0.12..0.12);
                state[1][1] += rng.gen_range(-0.12..0.12);
                pushes += 1;
            }
            let out = if v == Variant::CHOLESKY_WARM_2ITER {
                d.solve(&table, tick, &state)
            } else {
                s.solve(&table, tick, &state)
            };
            // A 2-iteration loop may fall after a push; once the state is
            // beyond the physical range (1e6) the solve refuses it.
            let out = match out {
                Err(SolveError::BadState { .. }) => break,
                o => o.unwrap(),
            };
            let (_, lb, ub, s0) = if v == Variant::CHOLESKY_WARM_2ITER {
                d.ldp()
            } else {
                s.ldp(&table, tick)
            };
            for r in 0..lb.len() {
                let tol = 1e-10 * (1.0 + lb[r].abs().max(ub[r].abs()));
                assert!(
                    s0[r] >= lb[r] - tol && s0[r] <= ub[r] + tol,
                    "{} tick {tick}: start violates row {r}",
                    v.name()
                );
            }
            for ax in 0..2 {
                state[ax] = lipm.step(&state[ax], out.jerk[ax]);
            }
        }
        assert!(pushes >= 5, "{pushes} pushes");
        // The next warm set only holds shifted, correctly signed rows.
        for &(row, _) in s.next_warm_set() {
            assert!(row + 2 < 2 * cache.n);
        }
    }
}

/// A 0.25 m/s lateral push cannot be recovered with fixed footsteps: the
/// run must stop with a fall time, every number finite.
#[test]
fn strong_lateral_push_is_a_fall() {
    let mut scn = Scenario::default_walk();
    scn.pushes = vec![Push {
        time: 3.0,
        dv: [0.0, 0.25],
    }];
    for v in [
        Variant::STRUCTURED_WARM_EXACT,
        Variant::STRUCTURED_WARM_2ITER,
        Variant::CHOLESKY_COLD_ADD_ONLY,
    ] {
        let r = run(&scn, v);
        let t = r
            .fell_at
            .unwrap_or_else(|| panic!("{}: no fall reported", v.name()));
        assert!(t > 3.0 && t < 5.0, "{}: fell at {t}", v.name());
        assert!(r.error.is_none());
        assert!(r.records.len() < 500);
        for rec in &r.records {
            assert!(rec
                .com
                .iter()
                .chain(&rec.zmp)
                .chain(&rec.capture_point)
                .all(|x| x.is_finite()));
            assert!(
                rec.zmp_violation <= 1e-9,
                "{}: ZMP left the support before the fall",
                v.name()
            );
        }
    }
    // The default push does not cause a fall, and the margin is not close.
    let ok = run(&Scenario::default_walk(), Variant::STRUCTURED_WARM_EXACT);
    assert!(ok.fell_at.is_none());
    let worst = ok
        .records
        .iter()
        .map(|r| r.capture_margin)
        .fold(0.0, f64::max);
    assert!(
        worst < 0.5 * sim::DEFAULT_FALL_MARGIN,
        "capture point {worst} m outside"
    );
    let _ = com_deviation(&ok, &ok);
}
