//! Prediction matrices against stepping A, B; the offline cache against its
//! definitions.

use lmpc_walking::cache::{MpcCache, Weights};
use lmpc_walking::linalg::{cholesky, Mat};
use lmpc_walking::model::{Lipm, Prediction};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn prediction_matches_stepping() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for &(n, t, h) in &[
        (1usize, 0.1, 0.8),
        (16, 0.1, 0.8),
        (75, 0.02, 0.8),
        (30, 0.05, 1.1),
    ] {
        let lipm = Lipm::new(t, h);
        let pred = Prediction::new(&lipm, n);
        for _ in 0..5 {
            let x0 = [
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-5.0..5.0),
            ];
            let u: Vec<f64> = (0..n).map(|_| rng.gen_range(-50.0..50.0)).collect();
            let mut x = x0;
            for i in 0..n {
                x = lipm.step(&x, u[i]);
                let row = |s: &Mat, p: &Mat| -> f64 {
                    let r = s.row(i);
                    r[0] * x0[0]
                        + r[1] * x0[1]
                        + r[2] * x0[2]
                        + (0..=i).map(|j| p.get(i, j) * u[j]).sum::<f64>()
                };
                let scale = 1.0 + x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                assert!(
                    (row(&pred.ps, &pred.pu) - x[0]).abs() < 1e-12 * scale,
                    "position N={n} i={i}"
                );
                assert!(
                    (row(&pred.vs, &pred.vu) - x[1]).abs() < 1e-12 * scale,
                    "velocity N={n} i={i}"
                );
                assert!(
                    (row(&pred.zs, &pred.zu) - lipm.zmp(&x)).abs() < 1e-12 * scale,
                    "zmp N={n} i={i}"
                );
            }
            // Upper triangles are zero.
            for i in 0..n {
                for j in i + 1..n {
                    assert_eq!(pred.pu.get(i, j), 0.0);
                    assert_eq!(pred.vu.get(i, j), 0.0);
                    assert_eq!(pred.zu.get(i, j), 0.0);
                }
            }
        }
    }
}

#[test]
fn stepping_matches_a_and_b() {
    let lipm = Lipm::new(0.02, 0.8);
    let (a, b) = (lipm.a(), lipm.b());
    let x = [0.3, -0.2, 1.5];
    let u = 7.0;
    let y = lipm.step(&x, u);
    for i in 0..3 {
        let e = a[i][0] * x[0] + a[i][1] * x[1] + a[i][2] * x[2] + b[i] * u;
        assert!((y[i] - e).abs() < 1e-15);
    }
    // Constant jerk integrated in closed form over T.
    let t = 0.02;
    assert!((y[0] - (x[0] + x[1] * t + x[2] * t * t / 2.0 + u * t * t * t / 6.0)).abs() < 1e-15);
}

fn max_abs(a: &Mat, b: &Mat) -> f64 {
    a.max_abs_diff(b)
}

#[test]
fn cache_matches_definitions() {
    let lipm = Lipm::new(0.02, 0.8);
    let n = 40;
    let cache = MpcCache::new(lipm, n, Weights::default()).unwrap();
    // L_Q L_Q' = Q'.
    let llt = cache.lq.mul(&cache.lq.transpose());
    assert!(max_abs(&llt, &cache.q) < 1e-9 * cache.q.get(0, 0).abs().max(1.0));
    // R L_Q' = P_zu.
    let rl = cache.r.mul(&cache.lq.transpose());
    assert!(max_abs(&rl, &cache.pred.zu) < 1e-12);
    // Gamma = P_zu Q'^-1 P_zu'.
    let l = cholesky(&cache.q).unwrap();
    let qinv = lmpc_walking::linalg::spd_inverse(&l);
    let g2 = cache.pred.zu.mul(&qinv).mul(&cache.pred.zu.transpose());
    let gscale = cache
        .gamma
        .as_slice()
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(max_abs(&g2, &cache.gamma) < 1e-10 * gscale);
    // Gamma symmetric.
    assert!(max_abs(&cache.gamma, &cache.gamma.transpose()) < 1e-14 * gscale);
}

#[test]
fn cache_rejects_bad_input() {
    let lipm = Lipm::new(0.02, 0.8);
    assert!(MpcCache::new(lipm, 0, Weights::default()).is_err());
    assert!(MpcCache::new(Lipm::new(-0.1, 0.8), 10, Weights::default()).is_err());
    let w = Weights {
        jerk: -1.0,
        velocity: 0.0,
        position: 0.0,
    };
    assert!(MpcCache::new(lipm, 10, w).is_err());
}
