//! The structured Gram backend against dense `M M'` and `M v`, and the
//! structured solver against the dense qp-core backends on the same QPs.

use std::sync::Arc;

use lmpc_walking::cache::{MpcCache, State, Weights};
use lmpc_walking::clarabel_mpc::ClarabelMpc;
use lmpc_walking::closed_loop::Scenario;
use lmpc_walking::dense_mpc::{CholeskyMpc, GramSchmidtMpc};
use lmpc_walking::jerk_qp::DenseQp;
use lmpc_walking::model::Lipm;
use lmpc_walking::plan::{FootstepPlan, PlanTable, Support};
use lmpc_walking::structured::StructuredMpc;
use lmpc_walking::tick::TickSolver;
use lmpc_walking::tick::{SolveOptions, Start};
use lmpc_walking::variants::Variant;
use qp_core::active_set::{Ldp, Mode, Settings, Workspace};
use qp_core::backend::{GramCholesky, GramSource, PrecomputedGram, RangeSpace, RowMatrix};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_plan(rng: &mut ChaCha8Rng, until: f64) -> FootstepPlan {
    let mut supports = Vec::new();
    let mut t = 0.0;
    let mut c = [0.0f64, 0.0];
    while t <= until {
        supports.push(Support {
            center: c,
            yaw: rng.gen_range(-3.1..3.1),
            half_size: [rng.gen_range(0.03..0.15), rng.gen_range(0.03..0.15)],
            start: t,
        });
        c[0] += rng.gen_range(-0.15..0.25);
        c[1] += rng.gen_range(-0.2..0.2);
        t += rng.gen_range(0.1..0.6);
    }
    FootstepPlan::new(supports).unwrap()
}

/// A state whose current ZMP lies in the first support (so the problem is
/// feasible: the centres are always feasible anyway).
fn random_state(rng: &mut ChaCha8Rng, c: [f64; 2]) -> State {
    [
        [
            c[0] + rng.gen_range(-0.05..0.05),
            rng.gen_range(-0.3..0.3),
            rng.gen_range(-1.0..1.0),
        ],
        [
            c[1] + rng.gen_range(-0.05..0.05),
            rng.gen_range(-0.3..0.3),
            rng.gen_range(-1.0..1.0),
        ],
    ]
}

fn exact_cold() -> SolveOptions {
    SolveOptions {
        start: Start::Cold,
        mode: Mode::Exact,
        max_iter: None,
    }
}

/// `M = A L_Q^-T` from the jerk-space QP, independent of the crate's `R`.
fn independent_m(cache: &MpcCache, qp: &DenseQp) -> RowMatrix {
    let n = cache.n;
    let mut m = RowMatrix::zeros(2 * n, 2 * n);
    for r in 0..2 * n {
        for half in 0..2 {
            let mut y: Vec<f64> = qp.a.row(r)[half * n..(half + 1) * n].to_vec();
            cache.solve_lq(&mut y);
            m.row_mut(r)[half * n..(half + 1) * n].copy_from_slice(&y);
        }
    }
    m
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[test]
fn structured_gram_equals_dense_on_random_rotated_plans() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    for &(n, t) in &[(16usize, 0.1), (40, 0.02), (75, 0.02)] {
        let cache = Arc::new(MpcCache::new(Lipm::new(t, 0.8), n, Weights::default()).unwrap());
        for trial in 0..3 {
            let plan = random_plan(&mut rng, (n as f64 + 20.0) * t);
            let table = PlanTable::new(&plan, t, n + 20);
            let tick = rng.gen_range(0..10);
            let state = random_state(&mut rng, plan.support_at(tick as f64 * t).center);
            let mut s = StructuredMpc::new(cache.clone(), exact_cold());
            s.solve(&table, tick, &state).unwrap();
            let mut d = CholeskyMpc::new(cache.clone(), exact_cold());
            d.solve(&table, tick, &state).unwrap();
            let qp = DenseQp::build(&cache, &s.horizon(&table, tick, &state), &state);
            let m = independent_m(&cache, &qp);
            let rows = 2 * n;
            let gscale = (0..rows)
                .map(|i| dot(m.row(i), m.row(i)))
                .fold(0.0f64, f64::max);

            // The dense path's M equals the independent one.
            let md = d.matrix();
            for i in 0..rows {
                for j in 0..rows {
                    assert!((md.row(i)[j] - m.row(i)[j]).abs() < 1e-9 * gscale.sqrt());
                }
            }

            // Entries: diag and cross against dot products of rows of M.
            let mut src = s.backend().source().clone();
            let all: Vec<usize> = (0..rows).collect();
            let mut out = vec![0.0; rows];
            for j in 0..rows {
                assert!(
                    (src.diag(j) - dot(m.row(j), m.row(j))).abs() < 1e-10 * gscale,
                    "N={n} trial {trial}: diag {j}"
                );
                src.cross(&all, j, &mut out);
                for i in 0..rows {
                    let e = dot(m.row(i), m.row(j));
                    assert!((out[i] - e).abs() < 1e-10 * gscale, "N={n}: G[{i},{j}]");
                }
            }

            // Products G[:, W] lam = M (M_W' lam) on a random working set.
            let k = rng.gen_range(1..12);
            let w: Vec<usize> = (0..k).map(|_| rng.gen_range(0..rows)).collect();
            let lam: Vec<f64> = (0..k).map(|_| rng.gen_range(-2.0..2.0)).collect();
            let mut y = vec![0.0; 2 * n];
            for (&r, &l) in w.iter().zip(&lam) {
                for (yj, &mj) in y.iter_mut().zip(m.row(r)) {
                    *yj += l * mj;
                }
            }
            src.gram_times(&w, &lam, &mut out);
            for i in 0..rows {
                let e = dot(m.row(i), &y);
                assert!(
                    (out[i] - e).abs() < 1e-10 * gscale * 4.0 * k as f64,
                    "N={n}: (G lam)[{i}]"
                );
            }

            // Row values M v: the structured LDP data (c = -M p, s0 = M v0,
            // bounds) against the dense path, which forms them as M times
            // vectors. The structured LDP runs on absolute row values D Z:
            // the paper's M v is that minus D Z_free.
            let hz = s.horizon(&table, tick, &state);
            let (c1, lb1, ub1, s01) = s.ldp(&table, tick);
            let (c2, lb2, ub2, s02) = d.ldp();
            for r in 0..rows {
                let k = r / 2;
                let free = hz.dx[r] * hz.zfree[0][k] + hz.dy[r] * hz.zfree[1][k];
                let sc = 1.0 + c2[r].abs();
                assert!((c1[r] - free - c2[r]).abs() < 1e-9 * sc, "c[{r}]");
                assert!(
                    (s01[r] - free - s02[r]).abs() < 1e-9 * (1.0 + s02[r].abs()),
                    "s0[{r}]"
                );
                assert!((lb1[r] - free - lb2[r]).abs() < 1e-12, "lb[{r}]");
                assert!((ub1[r] - free - ub2[r]).abs() < 1e-12, "ub[{r}]");
            }
        }
    }
}

/// Solve the same QPs with every backend, exact mode: answers within 1e-9.
#[test]
fn structured_solver_equals_dense_backends() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let scn = Scenario::default_walk();
    let cache = lmpc_walking::closed_loop::cache_for(&scn).unwrap();
    let table = scn.table();
    let n = cache.n;
    let mut s = StructuredMpc::new(cache.clone(), exact_cold());
    let mut chol = CholeskyMpc::new(cache.clone(), exact_cold());
    let mut gs = GramSchmidtMpc::new(cache.clone(), exact_cold());
    let mut total_active = 0;
    let mut u = vec![0.0; 2 * n];
    // States from the default closed loop, perturbed to activate more rows.
    let lipm = cache.lipm;
    let mut state: State = [[0.0; 3]; 2];
    for tick in 0..300 {
        let out = s.solve(&table, tick, &state).unwrap();
        let mut probe = state;
        if tick % 10 == 0 {
            for ax in 0..2 {
                probe[ax][1] += rng.gen_range(-0.15..0.15);
                probe[ax][2] += rng.gen_range(-0.5..0.5);
            }
        }
        if tick % 5 == 0 {
            let a = s.solve(&table, tick, &probe).unwrap();
            let (ux, uy) = u.split_at_mut(n);
            s.jerk_trajectory(&table, tick, &probe, [ux, uy]);
            let b = chol.solve(&table, tick, &probe).unwrap();
            let c = gs.solve(&table, tick, &probe).unwrap();
            let scale = 1.0 + u.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for j in 0..2 * n {
                assert!(
                    (u[j] - chol.jerks()[j]).abs() < 1e-9 * scale,
                    "tick {tick} cholesky U[{j}]"
                );
                assert!(
                    (u[j] - gs.jerks()[j]).abs() < 1e-9 * scale,
                    "tick {tick} gram-schmidt U[{j}]"
                );
            }
            let mut ra: Vec<usize> = s.active().iter().map(|r| r.row).collect();
            let mut rb: Vec<usize> = chol.active().iter().map(|r| r.row).collect();
            ra.sort_unstable();
            rb.sort_unstable();
            assert_eq!(ra, rb, "tick {tick}: active sets");
            assert_eq!(a.active, b.active);
            assert_eq!(a.active, c.active);
            total_active += a.active;

            // The precomputed-Gram backend of qp-core on the same LDP.
            let (cc, lb, ub, s0) = chol.ldp();
            let m =
                RowMatrix::from_row_major(2 * n, 2 * n, chol.matrix().as_slice().to_vec()).unwrap();
            let mut pg = GramCholesky::new(PrecomputedGram::new(&m));
            let mut ws = Workspace::new(2 * n, pg.capacity());
            ws.solve(
                &mut pg,
                &Ldp { c: cc, lb, ub },
                s0,
                &[],
                &Settings::default(),
            )
            .unwrap();
            let sv = ws.row_values();
            // Row values of the structured answer: D (Z - Z_free).
            let z = s.zmp_trajectory(&table, tick);
            let hz = s.horizon(&table, tick, &probe);
            for r in 0..2 * n {
                let k = r / 2;
                let e =
                    hz.dx[r] * (z[0][k] - hz.zfree[0][k]) + hz.dy[r] * (z[1][k] - hz.zfree[1][k]);
                assert!(
                    (sv[r] - e).abs() < 1e-9 * (1.0 + e.abs()),
                    "tick {tick}: precomputed gram row {r}"
                );
            }
        }
        let _ = s.solve(&table, tick, &state).unwrap();
        for ax in 0..2 {
            state[ax] = lipm.step(&state[ax], out.jerk[ax]);
        }
    }
    assert!(
        total_active > 100,
        "the compared QPs must have active rows ({total_active})"
    );
}

#[test]
fn structured_solver_matches_clarabel_on_a_few_qps() {
    let scn = Scenario::default_walk();
    let cache = lmpc_walking::closed_loop::cache_for(&scn).unwrap();
    let table = scn.table();
    let n = cache.n;
    let mut s = StructuredMpc::new(cache.clone(), exact_cold());
    let mut cl = ClarabelMpc::new(cache.clone());
    let mut u = vec![0.0; 2 * n];
    for (tick, state) in [
        (30usize, [[0.01, 0.05, 0.2], [0.03, 0.2, -0.4]]),
        (80, [[0.05, 0.1, 0.0], [0.08, -0.1, 0.3]]),
    ] {
        s.solve(&table, tick, &state).unwrap();
        let (ux, uy) = u.split_at_mut(n);
        s.jerk_trajectory(&table, tick, &state, [ux, uy]);
        let out = cl.solve(&table, tick, &state).unwrap();
        let scale = 1.0 + u.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for j in 0..2 * n {
            assert!(
                (u[j] - cl.jerks()[j]).abs() < 1e-5 * scale,
                "tick {tick}: U[{j}]"
            );
        }
        assert_eq!(out.active, s.active().len());
        // Multiplier signs agree with clarabel's duals (lower side >= 0).
        for a in s.active() {
            let d = cl.multipliers()[a.row];
            assert!(
                (a.multiplier - d).abs() < 1e-3 * (1.0 + d.abs()) && a.multiplier * d > 0.0,
                "row {}: {} vs {}",
                a.row,
                a.multiplier,
                d
            );
        }
    }
}

#[test]
fn point_combination_equals_row_values() {
    let scn = Scenario::default_walk();
    let cache = lmpc_walking::closed_loop::cache_for(&scn).unwrap();
    let table = scn.table();
    let opts = Variant::STRUCTURED_WARM_EXACT.options().unwrap();
    let mut s = StructuredMpc::new(cache.clone(), opts);
    let lipm = cache.lipm;
    let mut state: State = [[0.0; 3]; 2];
    for tick in 0..200 {
        if tick == 150 {
            state[0][1] += 0.1;
            state[1][1] += 0.1;
        }
        let out = s.solve(&table, tick, &state).unwrap();
        let zc = s.zmp_from_combination(&table, tick);
        let z = s.zmp_trajectory(&table, tick);
        for ax in 0..2 {
            for k in 0..cache.n {
                assert!(
                    (zc[ax][k] - z[ax][k]).abs() < 1e-9,
                    "tick {tick} axis {ax} sample {k}"
                );
            }
        }
        for ax in 0..2 {
            state[ax] = lipm.step(&state[ax], out.jerk[ax]);
        }
    }
}
