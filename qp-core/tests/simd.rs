//! The AVX2 copy of the loop gives bit-identical answers to the baseline
//! copy (`qp_core::simd`): same iterations, same working sets, same bits.
//!
//! Its own test binary: `force_baseline` is process-wide.

mod common;

use common::{random_feasible, rng, GenOptions, BACKENDS};
use qp_core::simd::{avx2_enabled, force_baseline};
use qp_core::{Mode, QpSolver, Settings, Solution};

fn bits(s: &Solution) -> (String, Vec<u64>, usize, Vec<(usize, u64)>) {
    (
        s.status.as_str().to_string(),
        s.x.iter().map(|v| v.to_bits()).collect(),
        s.iterations,
        s.active
            .iter()
            .map(|a| (a.row, a.multiplier.to_bits()))
            .collect(),
    )
}

#[test]
fn avx2_and_baseline_copies_agree_bit_for_bit() {
    force_baseline(false);
    let have_avx2 = avx2_enabled();
    if !have_avx2 {
        eprintln!("no AVX2 on this CPU: both runs take the baseline copy");
    }
    let mut compared = 0;
    for seed in 0..40u64 {
        let mut r = rng(0x51_3d00 + seed);
        let n = 8 + (seed as usize % 5) * 9;
        let mut o = GenOptions::plain(n, 2 * n);
        o.bounds = seed % 2 == 0;
        o.p_eq = if seed % 3 == 0 { 0.1 } else { 0.0 };
        o.p_dup = if seed % 4 == 0 { 0.1 } else { 0.0 };
        let (qp, _) = random_feasible(&mut r, &o);
        for kind in BACKENDS {
            for mode in [Mode::Exact, Mode::AddOnly] {
                let settings = Settings {
                    mode,
                    ..Settings::default()
                };
                let run = |baseline: bool| {
                    force_baseline(baseline);
                    let mut solver = QpSolver::new(&qp, kind).expect("valid problem");
                    solver.settings = settings;
                    let cold = bits(solver.solve());
                    let warm_set = solver.solution().warm_start_set(1e-9);
                    let x0 = solver.solution().x.clone();
                    let warm = bits(solver.solve_warm(&x0, &warm_set).expect("warm"));
                    (cold, warm)
                };
                let fast = run(false);
                let base = run(true);
                force_baseline(false);
                assert_eq!(fast, base, "seed {seed}, {kind:?}, {mode:?}");
                compared += 1;
            }
        }
    }
    assert_eq!(compared, 40 * BACKENDS.len() * 2);
}
