//! Closed loops with automatic footstep placement: the default reference
//! tracked, the lateral push survived by stepping (where fixed footsteps
//! fall), the warm exact variant on the cold exact active set every tick,
//! supports and reachable regions respected, the iteration-limited and
//! add-only variants feasible.

use lmpc_walking::closed_loop::{Push, Scenario, TickRecord, Timing};
use lmpc_walking::footsteps::structured::FootstepMpc;
use lmpc_walking::footsteps::walk::{
    run_auto, run_auto_with, survives_fixed, AutoRun, AutoScenario,
};
use lmpc_walking::tick::{SolveOptions, Start};
use lmpc_walking::variants::Variant;
use qp_core::Mode;

fn timing() -> Timing {
    Timing {
        repeats: 1,
        reference_repeats: 1,
    }
}

fn lateral_push() -> Vec<Push> {
    vec![Push {
        time: 3.0,
        dv: [0.0, 0.25],
    }]
}

fn run(scn: &AutoScenario, v: Variant) -> AutoRun {
    let cache = scn.cache().unwrap();
    run_auto(scn, &cache, v, timing(), None, |_| {}).unwrap().0
}

/// The largest `f` over the records (0 for none).
fn worst(records: &[TickRecord], f: impl Fn(&TickRecord) -> f64) -> f64 {
    records.iter().map(f).fold(0.0, f64::max)
}

fn check_feasible(r: &AutoRun) {
    let name = r.run.variant.name();
    assert_eq!(r.run.fell_at, None, "{name}: {:?}", r.run.error);
    assert_eq!(r.run.records.len(), 500, "{name}");
    let zv = worst(&r.run.records, |x| x.zmp_violation);
    assert!(zv <= 1e-9, "{name}: ZMP violation {zv:e}");
    assert!(
        r.reach_violation <= 1e-9,
        "{name}: reach {:e}",
        r.reach_violation
    );
    // The feet landed every 0.8 s: 2 fixed supports and 11 landings by 10 s.
    assert_eq!(r.centers.len(), 2 + 11, "{name}");
}

#[test]
fn default_walk_tracks_the_reference_speed() {
    let mut scn = AutoScenario::default_walk();
    scn.pushes.clear();
    let r = run(&scn, Variant::STRUCTURED_COLD_EXACT);
    check_feasible(&r);
    let err = (r.mean_speed - 0.25).abs() / 0.25;
    assert!(err < 0.1, "mean speed {} m/s", r.mean_speed);
    // Steps of about the reference's 0.2 m per 0.8 s.
    let c = &r.centers;
    let last = c.len() - 1;
    let stride = (c[last][0] - c[last - 2][0]).hypot(c[last][1] - c[last - 2][1]) / 2.0;
    assert!((stride - 0.2).abs() < 0.03, "stride {stride}");
    // The robot turned by about 0.125 rad/s over the run.
    let d = [c[last][0] - c[last - 2][0], c[last][1] - c[last - 2][1]];
    let heading = d[1].atan2(d[0]);
    assert!((heading - 0.125 * 8.6).abs() < 0.15, "heading {heading}");
}

#[test]
fn warm_exact_has_the_cold_exact_active_set_every_tick() {
    let mut scn = AutoScenario::default_walk();
    scn.pushes = lateral_push();
    let r = run(&scn, Variant::STRUCTURED_WARM_EXACT);
    check_feasible(&r);
    assert_eq!(r.active_set_mismatches, Some(0));
    assert!(r.objective_gap_max < 1e-9, "{:e}", r.objective_gap_max);
    let cold = run(&scn, Variant::STRUCTURED_COLD_EXACT);
    let warm_it: usize = r.run.records.iter().map(|x| x.iterations).sum();
    let cold_it: usize = cold.run.records.iter().map(|x| x.iterations).sum();
    assert!(warm_it * 2 < cold_it, "warm {warm_it} cold {cold_it}");
    for (a, b) in r.run.records.iter().zip(&cold.run.records) {
        assert!((a.com[0] - b.com[0]).hypot(a.com[1] - b.com[1]) < 1e-9);
    }
}

/// The lateral push that fixed footsteps cannot take: with automatic
/// placement the robot steps out of it, and the steps after the push are
/// wider than before.
#[test]
fn lateral_push_is_survived_by_stepping() {
    let mut scn = AutoScenario::default_walk();
    scn.pushes = lateral_push();
    let r = run(&scn, Variant::STRUCTURED_WARM_EXACT);
    check_feasible(&r);
    let mut calm = AutoScenario::default_walk();
    calm.pushes.clear();
    let c = run(&calm, Variant::STRUCTURED_WARM_EXACT);
    // The left foot landing at 4.2 s (support 5) is placed farther left
    // than without the push.
    assert!(
        r.centers[5][1] > c.centers[5][1] + 0.05,
        "{:?} vs {:?}",
        r.centers[5],
        c.centers[5]
    );
    assert!(!r.feet_at_push.is_empty());

    let mut fixed = Scenario::default_walk();
    fixed.pushes = lateral_push();
    assert!(!survives_fixed(&fixed), "fixed footsteps survived the push");
}

#[test]
fn iteration_limited_variant_survives_the_push() {
    let mut scn = AutoScenario::default_walk();
    scn.pushes = lateral_push();
    let r = run(&scn, Variant::STRUCTURED_WARM_2ITER);
    check_feasible(&r);
    assert!(r.run.records.iter().all(|x| x.iterations <= 2));
    let sub = worst(&r.run.records, |x| x.suboptimality);
    assert!(sub >= 0.0, "sub-optimality {sub}");
    // Away from the push the answers are (nearly) exact.
    let calm = worst(&r.run.records[..140], |x| x.suboptimality);
    assert!(calm < 1e-2, "sub-optimality before the push {calm}");
}

/// The paper's add-only mode (warm, no iteration limit) on the default
/// push: feasible, slightly sub-optimal, never fewer rows than needed.
#[test]
fn add_only_variant_stays_feasible() {
    let scn = AutoScenario::default_walk();
    let cache = scn.cache().unwrap();
    let options = SolveOptions {
        start: Start::Warm,
        mode: Mode::AddOnly,
        max_iter: None,
    };
    let solver = Box::new(FootstepMpc::new(cache.clone(), options));
    let r = run_auto_with(
        &scn,
        &cache,
        Variant::STRUCTURED_WARM_2ITER,
        solver,
        timing(),
        None,
        |_| {},
    )
    .0;
    check_feasible(&r);
    let sub = worst(&r.run.records, |x| x.suboptimality);
    assert!((0.0..0.05).contains(&sub), "sub-optimality {sub}");
}

/// Bad data is refused with typed errors, and a refused tick forgets the
/// warm start (the next tick solves cold and agrees with a cold solver).
#[test]
fn errors_are_typed() {
    use lmpc_walking::footsteps::{FootTickSolver, FootstepError};
    let scn = AutoScenario::default_walk();
    let cache = scn.cache().unwrap();
    assert!(matches!(
        run_auto(
            &scn,
            &cache,
            Variant::CHOLESKY_COLD_ADD_ONLY,
            timing(),
            None,
            |_| {}
        ),
        Err(FootstepError::NoFootstepSolver { .. })
    ));
    let mut mpc = FootstepMpc::new(
        cache.clone(),
        lmpc_walking::footsteps::walk::auto_options(Variant::STRUCTURED_WARM_EXACT).unwrap(),
    );
    let centers = cache.schedule.initial_centers();
    let mut state = [[0.0; 3]; 2];
    assert!(mpc.solve(&centers, 0, &state).is_ok());
    state[1][2] = f64::NAN;
    assert!(matches!(
        mpc.solve(&centers, 1, &state),
        Err(FootstepError::BadState(_))
    ));
    state[1][2] = 0.0;
    assert!(matches!(
        mpc.solve(&centers[..1], 2, &state),
        Err(FootstepError::MissingFoot { support: 1 })
    ));
    // Past the first landing, the landed foot must be given.
    assert!(matches!(
        mpc.solve(&centers, 95, &state),
        Err(FootstepError::MissingFoot { support: 2 })
    ));
    let out = mpc.solve(&centers, 3, &state).unwrap();
    let mut cold = FootstepMpc::new(cache.clone(), lmpc_walking::footsteps::walk::cold_exact());
    let want = cold.solve(&centers, 3, &state).unwrap();
    assert_eq!(out.jerk, want.jerk);
    // Parameters out of range.
    let mut bad = AutoScenario::default_walk();
    bad.weights.jerk = 0.0;
    assert!(matches!(
        bad.cache(),
        Err(FootstepError::BadParameter { .. })
    ));
    let bad = AutoScenario::walk(301, 0.01, 1.0);
    assert!(matches!(
        bad.cache(),
        Err(FootstepError::BadParameter {
            field: "horizon",
            ..
        })
    ));
    let mut bad = AutoScenario::default_walk();
    bad.params.step_duration = f64::NAN;
    assert!(matches!(
        bad.cache(),
        Err(FootstepError::BadParameter { .. })
    ));
}
