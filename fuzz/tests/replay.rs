//! Replays every corpus file and crash reproducer through the fuzz bodies
//! on stable, plus seeded random inputs, so CI runs them without nightly.

use qp_fuzz::check::Reached;
use qp_fuzz::walking::{walking, WalkReached};
use qp_fuzz::{qp_bytes, qp_text, replay};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

fn dirs(target: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    vec![
        root.join("corpus").join(target),
        root.join("artifacts").join(target),
    ]
}

fn run<T>(target: &str, body: fn(&[u8]) -> T, min_files: usize) {
    let (count, failed) = replay(&dirs(target), body);
    for (file, msg) in &failed {
        eprintln!("{}: {msg}", file.display());
    }
    assert!(
        count >= min_files,
        "{target}: only {count} corpus files (expected at least {min_files})"
    );
    assert!(
        failed.is_empty(),
        "{target}: {} of {count} inputs fail",
        failed.len()
    );
}

/// Reproducers of bugs that are known and not fixed yet live in
/// `fuzz/known-bugs/<target>/` (each listed in `fuzz/known-bugs/README.md`):
/// this replays them and fails while any still fails. It is ignored so that
/// CI stays green on what is fixed; run it with
/// `cargo test -p qp-fuzz --test replay -- --ignored`. A fixed reproducer
/// moves to `fuzz/artifacts/<target>/`, where the tests above keep it fixed.
#[test]
#[ignore = "open bugs: see fuzz/known-bugs/README.md"]
fn replay_known_bugs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("known-bugs");
    let mut failing = 0;
    let (n1, f1) = replay(&[root.join("qp_bytes")], qp_bytes);
    let (n2, f2) = replay(&[root.join("walking")], walking);
    for (file, msg) in f1.iter().chain(&f2) {
        eprintln!("{}: {msg}", file.display());
        failing += 1;
    }
    assert_eq!(
        failing,
        0,
        "{failing} of {} known-bug reproducers still fail",
        n1 + n2
    );
}

#[test]
fn replay_qp_bytes_corpus() {
    run("qp_bytes", qp_bytes, 10);
}

#[test]
fn replay_qp_text_corpus() {
    run("qp_text", qp_text, 10);
}

#[test]
fn qp_bytes_seeded_random_inputs() {
    let mut rng = ChaCha8Rng::seed_from_u64(20_240_917);
    let (mut solved, mut all_verified) = (0, 0);
    for _ in 0..3000 {
        let len = rng.gen_range(0..200);
        // Well-scaled, well-conditioned problems only (value bytes < 160 decode to [-5, 5)):
        // this regime must always pass; the hostile values are the corpus's
        // and the fuzzer's job.
        let data: Vec<u8> = (0..len)
            .map(|i| match i {
                // H = B B' + d I with d >= 1e-3: well conditioned.
                2 => rng.gen::<u8>() & !1,
                3 => rng.gen_range(0..4),
                0 | 1 => rng.gen(),
                _ => rng.gen_range(0..160),
            })
            .collect();
        match std::panic::catch_unwind(|| qp_bytes(&data)) {
            Ok(Reached::Solved { verified }) => {
                solved += 1;
                all_verified += verified;
            }
            Ok(_) => {}
            Err(_) => {
                let hex: String = data.iter().map(|b| format!("{b:02x}")).collect();
                panic!("qp_bytes fails on input {hex}");
            }
        }
    }
    // The decoder must reach the solver often, and the KKT check must run.
    assert!(
        solved >= 300,
        "only {solved} of 3000 inputs reached the solver"
    );
    assert!(
        all_verified >= 300,
        "only {all_verified} KKT-verified answers"
    );
}

#[test]
fn qp_bytes_decodes_solvable_problems() {
    // Built around a point (flags 4), H = B B' + I, small values only: every
    // backend must give a KKT-verified optimum (3 exact answers).
    let data: Vec<u8> = [3u8, 5, 4, 0]
        .into_iter()
        .chain((0..200).map(|i| ((i * 37 + 11) % 160) as u8))
        .collect();
    assert_eq!(qp_bytes(&data), Reached::Solved { verified: 3 });
}

#[test]
fn qp_text_refuses_with_typed_errors() {
    let text = br#"{"H": [[1, 2], [0, 1]], "g": [0, 0]}"#;
    assert_eq!(qp_text(text), Some(Reached::Refused));
    let text = br#"{"H": [[1, 0], [0, -1]], "g": [0, 0]}"#;
    assert_eq!(qp_text(text), Some(Reached::NotPositiveDefinite));
    let text = br#"{"H": [[4, 1], [1, 2]], "g": [1, 1], "A": [[1, 1]], "lb": [1], "ub": [1],
                   "x_lb": [0, 0], "x_ub": [0.7, 0.7]}"#;
    assert_eq!(qp_text(text), Some(Reached::Solved { verified: 3 }));
    assert_eq!(qp_text(b"{\"H\": 3"), None);
}

#[test]
fn replay_walking_corpus() {
    run("walking", walking, 10);
}

#[test]
fn walking_seeded_random_inputs() {
    // Sane plans, states and pendulums (no raw or hostile flags, value bytes
    // < 160): the solver must be reached often, and answer every tick.
    let mut rng = ChaCha8Rng::seed_from_u64(20_241_213);
    let (mut solved, mut ticks, mut compared) = (0, 0, 0);
    for _ in 0..300 {
        let len = rng.gen_range(4..120);
        let data: Vec<u8> = (0..len)
            .map(|i| match i {
                // flags: only the dense options and pushes.
                1 => rng.gen::<u8>() & 0x70,
                0 | 2 | 3 => rng.gen(),
                _ => rng.gen_range(0..160),
            })
            .collect();
        match std::panic::catch_unwind(|| walking(&data)) {
            Ok(WalkReached::Solved {
                ticks_ok,
                compared: c,
                refused,
            }) => {
                assert_eq!(refused, 0, "a sane input was refused: {data:02x?}");
                solved += 1;
                ticks += ticks_ok;
                compared += c;
            }
            Ok(_) => {}
            Err(_) => panic!("walking fails on input {data:02x?}"),
        }
    }
    assert!(
        solved >= 60,
        "only {solved} of 300 inputs reached the solver"
    );
    assert!(ticks >= 600, "only {ticks} ticks solved");
    assert!(compared >= 300, "only {compared} ticks compared");
}

#[test]
fn walking_seeds_reach_every_outcome() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus/walking");
    let read = |name: &str| std::fs::read(dir.join(name)).expect("seed file");
    match walking(&read("default-like")) {
        WalkReached::Solved {
            ticks_ok,
            compared,
            refused,
        } => {
            assert_eq!((ticks_ok, refused), (24, 0));
            assert_eq!(compared, 24);
        }
        other => panic!("default-like: {other:?}"),
    }
    assert_eq!(walking(&read("empty-plan")), WalkReached::PlanRefused);
    assert_eq!(walking(&read("repeated-start")), WalkReached::PlanRefused);
    assert_eq!(walking(&read("raw-nan-center")), WalkReached::PlanRefused);
    assert_eq!(walking(&read("hostile-period")), WalkReached::CacheRefused);
    assert_eq!(
        walking(&read("negative-weights")),
        WalkReached::CacheRefused
    );
}
