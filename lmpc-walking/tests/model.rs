//! Prediction matrices against stepping A, B; the offline cache against its
//! definitions.

use faer::linalg::solvers::DenseSolveCore;
use lmpc_walking::cache::{MpcCache, Weights};
use lmpc_walking::model::{Lipm, Prediction};
use qp_core::RowMatrix;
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
                let row = |s: &RowMatrix, p: &RowMatrix| -> f64 {
                    let r = s.row(i);
                    r[0] * x0[0]
                        + r[1] * x0[1]
                        + r[2] * x0[2]
                        + (0..=i).map(|j| p.row(i)[j] * u[j]).sum::<f64>()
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
                    assert_eq!(pred.pu.row(i)[j], 0.0);
                    assert_eq!(pred.vu.row(i)[j], 0.0);
                    assert_eq!(pred.zu.row(i)[j], 0.0);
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

/// A row matrix as a faer matrix (the independent checks below use faer's
/// products and an LU inverse, not the cache's Cholesky path).
fn f(m: &RowMatrix) -> faer::Mat<f64> {
    faer::Mat::from_fn(m.rows(), m.cols(), |i, j| m.row(i)[j])
}

fn max_abs(a: &faer::Mat<f64>, b: &faer::Mat<f64>) -> f64 {
    let mut m = 0.0f64;
    for i in 0..a.nrows() {
        for j in 0..a.ncols() {
            m = m.max((a[(i, j)] - b[(i, j)]).abs());
        }
    }
    m
}

#[test]
fn cache_matches_definitions() {
    let lipm = Lipm::new(0.02, 0.8);
    let n = 40;
    let cache = MpcCache::new(lipm, n, Weights::default()).unwrap();
    // L_Q L_Q' = Q'.
    let (lq, q, zu) = (f(&cache.lq), f(&cache.q), f(&cache.pred.zu));
    let llt = &lq * lq.transpose();
    assert!(max_abs(&llt, &q) < 1e-9 * q[(0, 0)].abs().max(1.0));
    // R L_Q' = P_zu.
    let rl = &f(&cache.r) * lq.transpose();
    assert!(max_abs(&rl, &zu) < 1e-12);
    // Gamma = P_zu Q'^-1 P_zu'.
    let qinv = q.partial_piv_lu().inverse();
    let g2 = &zu * &qinv * zu.transpose();
    let gscale = cache
        .gamma
        .as_slice()
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()));
    let gamma = f(&cache.gamma);
    assert!(max_abs(&g2, &gamma) < 1e-10 * gscale);
    // Gamma symmetric.
    assert!(max_abs(&gamma, &gamma.transpose().to_owned()) < 1e-14 * gscale);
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
