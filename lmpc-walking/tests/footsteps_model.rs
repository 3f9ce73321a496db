//! The footstep model: the step cycle, the selection of feet, the bases
//! and rows against stepping the pendulum, the cost against its
//! definition, a hand check, and the per-phase precomputation against a
//! dense rebuild.

use faer::linalg::solvers::Solve;
use lmpc_walking::footsteps::dense::{cost_of, DenseFootQp};
use lmpc_walking::footsteps::model::{dense, FootWeights, TickLayout, TickRows, FIXED};
use lmpc_walking::footsteps::phase::FootCache;
use lmpc_walking::footsteps::schedule::{AutoWalkParams, Schedule};
use lmpc_walking::footsteps::structured::FootstepMpc;
use lmpc_walking::footsteps::walk::cold_exact;
use lmpc_walking::footsteps::walk::AutoScenario;
use lmpc_walking::footsteps::FootTickSolver;
use lmpc_walking::model::Lipm;
use qp_core::backend::GramSource;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn default_cache() -> std::sync::Arc<FootCache> {
    AutoScenario::default_walk().cache().unwrap()
}

/// Landed centres for ticks up to `tick`: the initial ones, then nominal steps.
fn centers_until(s: &Schedule, tick: usize) -> Vec<[f64; 2]> {
    let mut c = s.initial_centers();
    while c.len() < s.first_variable(tick) {
        let i = c.len();
        let o = s.nominal_offset(i);
        let p = c[i - 1];
        c.push([p[0] + o[0], p[1] + o[1]]);
    }
    c
}

#[test]
fn schedule_of_the_default_walk() {
    let s = AutoScenario::default_walk().schedule().unwrap();
    assert_eq!((s.ds_samples, s.step_samples), (50, 40));
    assert_eq!(s.support_of_sample(49), 0);
    assert_eq!(s.support_of_sample(50), 1);
    assert_eq!(s.support_of_sample(89), 1);
    assert_eq!(s.support_of_sample(90), 2);
    assert_eq!(s.start_sample(3), 130);
    assert_eq!(s.max_variable_feet(), 2);
    assert!((s.yaw(3) - 0.2).abs() < 1e-12);
    assert_eq!((s.side(1), s.side(2), s.side(3)), (1.0, -1.0, 1.0));
    // A right foot lands 0.15..0.4 m to the right of the left one.
    assert_eq!(s.reach(2), ([-0.2, -0.4], [0.3, -0.15]));
    assert_eq!(s.reach(3), ([-0.2, 0.15], [0.3, 0.4]));
    // The heading turns from the end of the double support on.
    assert_eq!(s.velocity_ref(10), [0.25, 0.0]);
    let v = s.velocity_ref(90);
    assert!((v[1].atan2(v[0]) - 0.1).abs() < 1e-12);
    assert!(Schedule::new(
        &AutoWalkParams {
            reach_lateral: [-0.1, 0.4],
            ..AutoWalkParams::default()
        },
        0.02,
        75
    )
    .is_err());
}

/// The selection of feet at every tick agrees with the schedule: a sample
/// is on variable foot `j` exactly when its support is `first_var + j`.
#[test]
fn selection_matches_the_schedule() {
    let cache = default_cache();
    let s = &cache.schedule;
    let mut lay = TickLayout::new(s);
    for tick in [0, 14, 15, 39, 40, 49, 50, 89, 90, 100, 129, 130, 333] {
        let centers = centers_until(s, tick);
        lay.fill(s, &centers, tick).unwrap();
        assert!(lay.k_var <= lay.kmax);
        for i in 0..lay.n {
            let sup = s.support_of_sample(tick + 1 + i);
            match lay.foot_of_sample[i] {
                FIXED => assert!(sup < lay.first_var, "tick {tick} sample {i}"),
                j => assert_eq!(sup, lay.first_var + j, "tick {tick} sample {i}"),
            }
        }
        let var_in_horizon = (lay.first_var..)
            .take_while(|&i| s.start_sample(i) <= tick + lay.n)
            .count();
        assert_eq!(lay.k_var, var_in_horizon, "tick {tick}");
        // The selection matrix has one 1 per variable sample.
        let u = dense::selection_feet(&lay.foot_of_sample, lay.kmax);
        for i in 0..lay.n {
            let ones: f64 = u.row(i).iter().sum();
            assert_eq!(
                ones,
                if lay.foot_of_sample[i] == FIXED {
                    0.0
                } else {
                    1.0
                }
            );
        }
    }
    // Too few landed feet is an error, not a panic.
    assert!(lay.fill(s, &s.initial_centers()[..1], 0).is_err());
}

/// Bases, rows and cost against stepping the pendulum with random jerks
/// and random feet.
#[test]
fn bases_and_cost_against_stepping_the_model() {
    let cache = default_cache();
    let s = &cache.schedule;
    let lipm = cache.lipm;
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let mut lay = TickLayout::new(s);
    for tick in [0, 20, 45, 60, 95, 131] {
        let centers = centers_until(s, tick);
        lay.fill(s, &centers, tick).unwrap();
        let state = [
            [
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-0.5..0.5),
                rng.gen_range(-1.0..1.0),
            ],
            [
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-0.5..0.5),
                rng.gen_range(-1.0..1.0),
            ],
        ];
        lay.fill_free(&cache.pred, &state);
        let (n, k) = (lay.n, lay.k_var);
        let u: [Vec<f64>; 2] = [0, 1].map(|_| {
            (0..n)
                .map(|_| rng.gen_range(-5.0..5.0))
                .collect::<Vec<f64>>()
        });
        let feet: Vec<[f64; 2]> = (0..k)
            .map(|_| [rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)])
            .collect();
        // Stepping the model.
        let mut x = state;
        let mut zmp = [vec![0.0; n], vec![0.0; n]];
        let mut vel = [vec![0.0; n], vec![0.0; n]];
        for i in 0..n {
            for ax in 0..2 {
                x[ax] = lipm.step(&x[ax], u[ax][i]);
                zmp[ax][i] = lipm.zmp(&x[ax]);
                vel[ax][i] = x[ax][1];
            }
        }
        // The bases as the dense QP's rows see them: q = B x + f.
        let qp = DenseFootQp::build(&cache, &lay, &state);
        let nbr = n + k;
        let mut xv = vec![0.0; 2 * nbr];
        for ax in 0..2 {
            xv[ax * nbr..ax * nbr + n].copy_from_slice(&u[ax]);
            for j in 0..k {
                xv[ax * nbr + n + j] = feet[j][ax];
            }
        }
        let mut ax_rows = vec![0.0; qp.a.rows()];
        qp.a.mul_vec(&xv, &mut ax_rows);
        for r in 0..qp.a.rows() {
            let b = r / 2;
            let q = if b < n {
                let c = lay.center_of_sample(b, &feet);
                [zmp[0][b] - c[0], zmp[1][b] - c[1]]
            } else {
                let j = b - n;
                let prev = if j == 0 { lay.prev_center } else { feet[j - 1] };
                [feet[j][0] - prev[0], feet[j][1] - prev[1]]
            };
            let want = lay.dx()[r] * q[0] + lay.dy()[r] * q[1];
            let free = lay.dx()[r] * lay.free[0][b] + lay.dy()[r] * lay.free[1][b];
            let got = ax_rows[r] + free;
            assert!(
                (got - want).abs() < 1e-9 * (1.0 + want.abs()),
                "tick {tick} row {r}: {got} {want}"
            );
        }
        // The cost, three ways.
        let mut want = 0.0;
        let w = cache.weights;
        for ax in 0..2 {
            for i in 0..n {
                let c = lay.center_of_sample(i, &feet)[ax];
                let dv = vel[ax][i] - lay.vref[ax][i];
                let dz = zmp[ax][i] - c;
                want +=
                    0.5 * (w.velocity * dv * dv + w.zmp * dz * dz + w.jerk * u[ax][i] * u[ax][i]);
            }
        }
        let j1 = qp.cost(&xv);
        let j2 = cost_of(&cache, &lay, &state, &u, &feet);
        assert!((j1 - want).abs() < 1e-9 * want, "{j1} {want}");
        assert!((j2 - want).abs() < 1e-9 * want, "{j2} {want}");
    }
}

/// A hand check on a tiny horizon: N = 2, T = 0.1 s, one variable foot
/// on sample 1 only.
#[test]
fn hand_check_of_the_hessian_and_a_rotated_row() {
    let params = AutoWalkParams {
        initial_double_support: 0.1,
        step_duration: 0.1,
        ..AutoWalkParams::default()
    };
    let s = Schedule::new(&params, 0.1, 2).unwrap();
    let lipm = Lipm::new(0.1, 0.8);
    let w = FootWeights {
        velocity: 2.0,
        zmp: 3.0,
        jerk: 0.5,
    };
    let cache = FootCache::new(s.clone(), lipm, w).unwrap();
    let mut lay = TickLayout::new(&s);
    // Tick 0: sample 1 (horizon 0) on the left foot (fixed), sample 2
    // (horizon 1) on foot 2, variable.
    lay.fill(&s, &s.initial_centers(), 0).unwrap();
    assert_eq!((lay.kmax, lay.k_var, lay.first_var), (2, 1, 2));
    assert_eq!(&lay.foot_of_sample[..], &[FIXED, 0]);
    let h = dense::hessian(&cache.pred, &w, &lay.foot_of_sample, lay.k_var, lay.kmax);
    let (t, hg) = (0.1f64, 0.8 / 9.81);
    let zu = |d: f64| (1.0 + 3.0 * d + 3.0 * d * d) * t * t * t / 6.0 - t * hg;
    let vu = |d: f64| (1.0 + 2.0 * d) * t * t / 2.0;
    // H'[u0, u0] = gamma + alpha (vu(0)^2 + vu(1)^2) + beta (zu(0)^2 + zu(1)^2).
    let h00 =
        0.5 + 2.0 * (vu(0.0).powi(2) + vu(1.0).powi(2)) + 3.0 * (zu(0.0).powi(2) + zu(1.0).powi(2));
    assert!((h.row(0)[0] - h00).abs() < 1e-14);
    // H'[u0, F0] = -beta zu(1) (sample 1 stands on foot 0); H'[u1, F0] = -beta zu(0).
    assert!((h.row(0)[2] + 3.0 * zu(1.0)).abs() < 1e-14);
    assert!((h.row(1)[2] + 3.0 * zu(0.0)).abs() < 1e-14);
    // H'[F0, F0] = beta * 1 sample; the padding foot has 1.
    assert_eq!(h.row(2)[2], 3.0);
    assert_eq!(h.row(3)[3], 1.0);
    assert_eq!(h.row(2)[3], 0.0);

    // Rows of the default walk's foot 3 (left, yaw 0.2): a ZMP at the
    // foot's front-left corner sits on both upper bounds.
    let d = default_cache();
    let mut lay = TickLayout::new(&d.schedule);
    let centers = centers_until(&d.schedule, 140);
    // Tick 100: foot 2 (right, yaw 0.1) is the current support, feet 3
    // and 4 are variables.
    lay.fill(&d.schedule, &centers[..3], 100).unwrap();
    let i = (0..lay.n).find(|&i| lay.support[i] == 3).unwrap();
    let (sn, cs) = 0.2f64.sin_cos();
    assert!((d.schedule.yaw(3) - 0.2).abs() < 1e-15);
    let (hx, hy) = (0.1, 0.05);
    let corner = [cs * hx - sn * hy, sn * hx + cs * hy]; // relative to the centre
    for a in 0..2 {
        let r = 2 * i + a;
        let v = lay.dx()[r] * corner[0] + lay.dy()[r] * corner[1];
        assert!(
            (v - lay.hi()[r]).abs() < 1e-15,
            "row {a}: {v} {}",
            lay.hi()[r]
        );
    }
    // The reach rows of foot 3 (left, after right foot 2 of yaw 0.1):
    // forward -0.2..0.3, lateral 0.15..0.4, in foot 2's frame.
    let r = 2 * (lay.n + (3 - lay.first_var));
    assert_eq!(
        (lay.lo()[r], lay.hi()[r], lay.lo()[r + 1], lay.hi()[r + 1]),
        (-0.2, 0.3, 0.15, 0.4)
    );
    let (s1, c1) = 0.1f64.sin_cos();
    assert_eq!(
        (lay.dx()[r], lay.dy()[r], lay.dx()[r + 1], lay.dy()[r + 1]),
        (c1, s1, -s1, c1)
    );
}

/// Per phase, `Gamma` against `M M'` of the dense QP's LDP (`M = A L^-T`
/// from a fresh Cholesky of the dense `H`), the Gram source's entries, and
/// the unconstrained bases against a dense solve.
#[test]
fn phase_precomputation_against_a_dense_rebuild() {
    let cache = default_cache();
    let s = &cache.schedule;
    let mut lay = TickLayout::new(s);
    let state = [[0.05, 0.2, -0.3], [0.1, -0.1, 0.4]];
    for tick in [3, 20, 48, 49, 51, 70, 91, 110, 400] {
        let centers = centers_until(s, tick);
        lay.fill(s, &centers, tick).unwrap();
        lay.fill_free(&cache.pred, &state);
        let qp = DenseFootQp::build(&cache, &lay, &state);
        let nv = qp.h.rows();
        let hf = faer::Mat::from_fn(nv, nv, |i, j| qp.h.row(i)[j]);
        let af = faer::Mat::from_fn(qp.a.rows(), nv, |i, j| qp.a.row(i)[j]);
        let llt = hf.llt(faer::Side::Lower).unwrap();
        // M' = L^-1 A'.
        let mut mt = af.transpose().to_owned();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            llt.L(),
            mt.as_mut(),
            faer::Par::Seq,
        );
        let g = mt.transpose() * &mt;
        let phase = cache.phases.get(lay.key);
        assert_eq!(phase.k_var, lay.k_var);
        let nb = lay.nb();
        let mut src = lmpc_walking::gram::WalkingGram::shared(nb, phase.gamma.clone());
        src.set_coefficients(lay.dx(), lay.dy());
        let m = qp.a.rows();
        let rows: Vec<usize> = (0..m).collect();
        let mut col = vec![0.0; m];
        let scale = (0..m).map(|i| g[(i, i)]).fold(0.0f64, f64::max);
        for j in 0..m {
            src.cross(&rows, j, &mut col);
            for i in 0..m {
                let want = g[(i, j)];
                assert!(
                    (col[i] - want).abs() < 1e-9 * scale,
                    "tick {tick} G[{i},{j}] = {} vs {want}",
                    col[i]
                );
            }
            assert!((src.diag(j) - g[(j, j)]).abs() < 1e-9 * scale);
        }
        // Unconstrained: x = -H^-1 g, bases B x + f against f - E g.
        let gv = faer::Mat::from_fn(nv, 1, |i, _| -qp.g[i]);
        let xu = llt.solve(&gv);
        let mut au = vec![0.0; m];
        let xs: Vec<f64> = (0..nv).map(|i| xu[(i, 0)]).collect();
        qp.a.mul_vec(&xs, &mut au);
        let mut gax = vec![0.0; nb];
        // The structured solver's unconstrained bases, from the phase's
        // affine maps, against the same dense solve.
        let mut mpc = FootstepMpc::new(cache.clone(), cold_exact());
        mpc.solve(&centers, tick, &state).unwrap();
        let qs = mpc.unconstrained_bases();
        for r in 0..m {
            let b = r / 2;
            let mut q = [0.0; 2];
            for ax in 0..2 {
                dense::linear_term(&cache.pred, &cache.weights, &lay, &state[ax], ax, &mut gax);
                let e: f64 = phase.e.row(b).iter().zip(&gax).map(|(a, b)| a * b).sum();
                q[ax] = -e;
            }
            let want = au[r];
            let got = lay.dx()[r] * q[0] + lay.dy()[r] * q[1];
            assert!(
                (got - want).abs() < 1e-9 * (1.0 + want.abs()),
                "tick {tick} row {r}"
            );
            let free = lay.dx()[r] * lay.free[0][b] + lay.dy()[r] * lay.free[1][b];
            let got = lay.dx()[r] * qs[0][b] + lay.dy()[r] * qs[1][b];
            assert!(
                (got - (want + free)).abs() < 1e-9 * (1.0 + want.abs()),
                "tick {tick} row {r}: structured {got} dense {}",
                want + free
            );
        }
    }
}

/// The rows filled tick after tick (the window sliding, copied back once
/// past its slack) against the rows of each tick filled from scratch, bit
/// for bit, and against the full layout's per-sample data.
#[test]
fn sliding_rows_equal_rows_filled_from_scratch() {
    let cache = default_cache();
    let s = &cache.schedule;
    let mut sliding = TickRows::new(s);
    let centers = centers_until(s, 1400);
    for tick in (0..1400).chain([5, 6, 900, 901]) {
        sliding.fill(s, &centers, tick).unwrap();
        let mut fresh = TickLayout::new(s);
        fresh.fill(s, &centers, tick).unwrap();
        assert_eq!(sliding.dx(), fresh.dx(), "tick {tick}");
        assert_eq!(sliding.dy(), fresh.dy(), "tick {tick}");
        assert_eq!(sliding.lo(), fresh.lo(), "tick {tick}");
        assert_eq!(sliding.hi(), fresh.hi(), "tick {tick}");
        assert_eq!(sliding.inv(), fresh.inv(), "tick {tick}");
        assert_eq!(
            (
                sliding.key,
                sliding.k_var,
                sliding.first_var,
                sliding.first_turning
            ),
            (fresh.key, fresh.k_var, fresh.first_var, fresh.first_turning)
        );
        assert_eq!(sliding.fixed_segments, fresh.fixed_segments);
        assert_eq!(sliding.turn_heading, fresh.turn_heading);
        // The fixed segments and the first sample's centre as the
        // per-sample data say.
        let feet = [[7.0, 8.0]; 8];
        assert_eq!(
            sliding.center_of_first(&feet, &centers),
            fresh.center_of_sample(0, &feet)
        );
        for i in 0..fresh.n {
            let on_fixed = sliding
                .fixed_segments
                .iter()
                .any(|&(a, e, sup)| (a..e).contains(&i) && fresh.support[i] == sup);
            assert_eq!(
                on_fixed,
                fresh.foot_of_sample[i] == FIXED,
                "tick {tick} sample {i}"
            );
        }
    }
}
