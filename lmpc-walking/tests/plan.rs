//! Footstep plans and their constraint rows.

use lmpc_walking::plan::{FootstepPlan, PlanError, PlanTable, Support, WalkParams};

#[test]
fn default_plan_turns_and_alternates() {
    let p = WalkParams::default();
    let plan = FootstepPlan::straight_turning(&p, 10.0);
    let s = plan.supports();
    assert!(s.len() > 12);
    // Initial double support covers both feet.
    assert_eq!(s[0].start, 0.0);
    assert!((s[0].half_size[1] - (p.step_width / 2.0 + p.foot_size[1] / 2.0)).abs() < 1e-15);
    assert!((s[1].start - p.initial_double_support).abs() < 1e-12);
    for w in s[1..].windows(2) {
        assert!((w[1].start - w[0].start - p.step_duration).abs() < 1e-9);
        assert!((w[1].yaw - w[0].yaw - p.turn_per_step).abs() < 1e-12);
        // Feet alternate sides of the path: consecutive footprints are a
        // step width apart across the heading.
        let (sn, cs) = w[1].yaw.sin_cos();
        let d = [
            w[1].center[0] - w[0].center[0],
            w[1].center[1] - w[0].center[1],
        ];
        let lateral = (-sn * d[0] + cs * d[1]).abs();
        assert!(lateral > 0.5 * p.step_width, "lateral {lateral}");
    }
    assert!(plan.supports().last().unwrap().start >= 10.0 - p.step_duration);
}

#[test]
fn rows_describe_the_rectangle() {
    let s = Support {
        center: [0.3, -0.2],
        yaw: 0.7,
        half_size: [0.1, 0.05],
        start: 0.0,
    };
    let r = s.rows();
    // Corners are on the boundary, the centre strictly inside.
    for c in s.corners() {
        assert!(r.violation(c) < 1e-12);
        assert!(s.distance_outside(c) < 1e-12);
    }
    assert_eq!(r.violation(s.center), 0.0);
    // A point 0.2 m beyond the front edge along the foot axis.
    let (sn, cs) = s.yaw.sin_cos();
    let p = [s.center[0] + 0.3 * cs, s.center[1] + 0.3 * sn];
    assert!((r.violation(p) - 0.2).abs() < 1e-12);
    assert!((s.distance_outside(p) - 0.2).abs() < 1e-12);
    // Rows are orthonormal.
    let d = r.d;
    assert!((d[0][0] * d[1][0] + d[0][1] * d[1][1]).abs() < 1e-15);
}

#[test]
fn plan_lookup_and_table() {
    let plan = FootstepPlan::new(vec![
        Support {
            center: [0.0, 0.0],
            yaw: 0.0,
            half_size: [0.1, 0.1],
            start: 0.0,
        },
        Support {
            center: [0.1, 0.1],
            yaw: 0.5,
            half_size: [0.1, 0.05],
            start: 0.1,
        },
    ])
    .unwrap();
    assert_eq!(plan.index_at(0.0), 0);
    assert_eq!(plan.index_at(0.0999), 0);
    assert_eq!(plan.index_at(0.1), 1);
    assert_eq!(plan.index_at(5.0), 1);
    let t = PlanTable::new(&plan, 0.02, 10);
    assert_eq!(t.support_index(4), 0);
    assert_eq!(t.support_index(5), 1);
    assert_eq!(t.support_index(1000), 1);
    let w = t.window(3, 4).unwrap();
    let (sup, dx, dy) = (w.support, w.dx, w.dy);
    assert_eq!(sup, &[0, 0, 1, 1]);
    assert_eq!(dx.len(), 8);
    assert!((dy[4] - 0.5f64.sin()).abs() < 1e-15);
    assert!(t.window(8, 4).is_none());
}

#[test]
fn plan_validation() {
    assert_eq!(FootstepPlan::new(vec![]), Err(PlanError::Empty));
    let s = Support {
        center: [0.0, 0.0],
        yaw: 0.0,
        half_size: [0.1, 0.1],
        start: 0.5,
    };
    assert_eq!(
        FootstepPlan::new(vec![s]),
        Err(PlanError::FirstStart { start: 0.5 })
    );
    let a = Support { start: 0.0, ..s };
    let b = Support { start: 0.0, ..s };
    assert_eq!(
        FootstepPlan::new(vec![a, b]),
        Err(PlanError::NotIncreasing { index: 1 })
    );
    let c = Support {
        half_size: [0.0, 0.1],
        ..a
    };
    assert_eq!(
        FootstepPlan::new(vec![c]),
        Err(PlanError::BadSupport { index: 0 })
    );
    let json =
        r#"{"supports": [{"center": [0, 0], "yaw": 0.2, "half_size": [0.1, 0.1], "start": 0}]}"#;
    assert_eq!(FootstepPlan::from_json(json).unwrap().supports().len(), 1);
    assert!(FootstepPlan::from_json("{}").is_err());
}
