//! The dense references on the footstep QPs: qp-core's generic front end
//! and clarabel agree with the structured solver in objective (1e-6
//! relative) on the QPs of a pushed closed loop, and the qp-core dense
//! closed loop walks the same path and survives the lateral push.
#![cfg(feature = "clarabel")]

use lmpc_walking::closed_loop::Push;
use lmpc_walking::footsteps::dense::{
    solve_clarabel, solve_qp_core, DenseFootMpc, DenseFootQp, Reference,
};
use lmpc_walking::footsteps::model::TickLayout;
use lmpc_walking::footsteps::structured::FootstepMpc;
use lmpc_walking::footsteps::walk::{auto_loop, cold_exact, AutoScenario, Landed};
use lmpc_walking::footsteps::FootDiagnostics;

fn pushed() -> AutoScenario {
    let mut scn = AutoScenario::default_walk();
    scn.pushes = vec![Push {
        time: 3.0,
        dv: [0.0, 0.25],
    }];
    scn
}

#[test]
fn references_agree_in_objective_with_the_structured_solver() {
    let scn = pushed();
    let cache = scn.cache().unwrap();
    let solver = Box::new(FootstepMpc::new(cache.clone(), cold_exact()));
    let mut lp = auto_loop(solver, &scn, 1);
    let mut ground = Landed::new(&cache.schedule);
    let mut d = FootDiagnostics::default();
    let mut checked = 0;
    for tick in 0..scn.ticks() {
        let centers = ground.centers().to_vec();
        let step = lp.step(&ground).unwrap();
        ground.land(&step.out);
        assert!(!step.fell(scn.fall_margin));
        // Every 7th tick, and the ticks around the push and a landing.
        if !(tick % 7 == 0 || (148..156).contains(&tick) || (168..172).contains(&tick)) {
            continue;
        }
        lp.solver().diagnose(&centers, tick, &step.from, &mut d);
        let mut layout = TickLayout::new(&cache.schedule);
        layout.fill(&cache.schedule, &centers, tick).unwrap();
        layout.fill_free(&cache.pred, &step.from);
        let qp = DenseFootQp::build(&cache, &layout, &step.from);
        for (name, ans) in [
            ("qp-core", solve_qp_core(&qp)),
            ("clarabel", solve_clarabel(&qp)),
        ] {
            let ans = ans.unwrap_or_else(|e| panic!("{name} tick {tick}: {e}"));
            let j = qp.cost(&ans.x);
            let rel = (j - d.objective).abs() / d.objective.abs().max(1e-12);
            assert!(
                rel <= 1e-6,
                "{name} tick {tick}: J = {j} vs structured {}",
                d.objective
            );
            assert!(qp.violation(&ans.x) <= 1e-7, "{name} tick {tick}");
        }
        checked += 1;
    }
    assert!(checked > 70);
}

#[test]
fn qp_core_dense_closed_loop_survives_the_push() {
    let scn = pushed();
    let cache = scn.cache().unwrap();
    let mut dense = auto_loop(
        Box::new(DenseFootMpc::new(cache.clone(), Reference::QpCore)),
        &scn,
        1,
    );
    let mut structured = auto_loop(
        Box::new(FootstepMpc::new(cache.clone(), cold_exact())),
        &scn,
        1,
    );
    let (mut ga, mut gb) = (Landed::new(&cache.schedule), Landed::new(&cache.schedule));
    for tick in 0..scn.ticks() {
        let a = dense
            .step(&ga)
            .unwrap_or_else(|e| panic!("tick {tick}: {e}"));
        let b = structured.step(&gb).unwrap();
        ga.land(&a.out);
        gb.land(&b.out);
        assert!(!a.fell(scn.fall_margin), "tick {tick}");
        assert!(
            a.zmp_violation <= 1e-9,
            "tick {tick}: {:e}",
            a.zmp_violation
        );
        let dcom = (a.state[0][0] - b.state[0][0]).hypot(a.state[1][0] - b.state[1][0]);
        assert!(dcom < 1e-6, "tick {tick}: CoM paths {dcom:e} apart");
    }
    assert_eq!(ga.centers().len(), gb.centers().len());
}
