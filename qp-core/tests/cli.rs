//! The `qp` command against its contract (`qp_core::format`, `qp --help`): the answer
//! JSON, the exit statuses, and a one-line message naming the field for
//! every class of bad input.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "support/qp_cmd.rs"]
mod qp_cmd;
use qp_cmd::{qp, unique_temp_path, Run};

const BACKENDS: [&str; 3] = ["cholesky", "gram-schmidt", "gram"];
const MODES: [&str; 2] = ["exact", "add-only"];

impl Run {
    fn json(&self) -> Value {
        assert!(
            self.stderr.is_empty(),
            "unexpected stderr: {:?} (stdout {:?})",
            self.stderr,
            self.stdout
        );
        assert_eq!(
            self.stdout.trim_end().lines().count(),
            1,
            "one JSON object on one line: {:?}",
            self.stdout
        );
        serde_json::from_str(&self.stdout)
            .unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {:?}", self.stdout))
    }
}

/// A file under the temp dir with a name no other test (or process) uses,
/// removed on drop.
struct TempFile(PathBuf);

impl TempFile {
    fn new(contents: &[u8]) -> Self {
        let path = unique_temp_path("qp-cli-test", ".json");
        std::fs::write(&path, contents).expect("write temp problem");
        TempFile(path)
    }

    fn path(&self) -> &str {
        self.0.to_str().expect("temp path is UTF-8")
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn solve_text(text: &str, opts: &[&str]) -> Run {
    let f = TempFile::new(text.as_bytes());
    let mut args = vec!["solve", f.path()];
    args.extend_from_slice(opts);
    qp(&args)
}

fn solve(problem: &Value, opts: &[&str]) -> Run {
    solve_text(&problem.to_string(), opts)
}

fn example_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name)
}

fn example(name: &str) -> Value {
    let text = std::fs::read_to_string(example_path(name)).expect("read example");
    serde_json::from_str(&text).expect("example is JSON")
}

fn hand() -> Value {
    example("hand.json")
}

// ---------------------------------------------------------------------------
// Checking answers against the problem.

fn nums(v: &Value, inf: f64) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| match x.as_f64() {
            Some(f) if f.abs() < 1e20 => f,
            Some(f) => f.signum() * f64::INFINITY,
            None => inf,
        })
        .collect()
}

fn mat(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("matrix")
        .iter()
        .map(|r| nums(r, f64::NAN))
        .collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The rows of the output numbering: (a_i, lb_i, ub_i).
fn rows_of(p: &Value) -> Vec<(Vec<f64>, f64, f64)> {
    let n = p["g"].as_array().expect("g").len();
    let mut rows = Vec::new();
    if !p["A"].is_null() {
        let a = mat(&p["A"]);
        let lb = nums(&p["lb"], f64::NEG_INFINITY);
        let ub = nums(&p["ub"], f64::INFINITY);
        for i in 0..a.len() {
            rows.push((a[i].clone(), lb[i], ub[i]));
        }
    }
    if !p["x_lb"].is_null() || !p["x_ub"].is_null() {
        let lo = if p["x_lb"].is_null() {
            vec![f64::NEG_INFINITY; n]
        } else {
            nums(&p["x_lb"], f64::NEG_INFINITY)
        };
        let hi = if p["x_ub"].is_null() {
            vec![f64::INFINITY; n]
        } else {
            nums(&p["x_ub"], f64::INFINITY)
        };
        for j in 0..n {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            rows.push((e, lo[j], hi[j]));
        }
    }
    rows
}

fn objective(p: &Value, x: &[f64]) -> f64 {
    let h = mat(&p["H"]);
    let g = nums(&p["g"], f64::NAN);
    (0..x.len())
        .map(|i| x[i] * (0.5 * dot(&h[i], x) + g[i]))
        .sum()
}

fn assert_feasible(p: &Value, x: &[f64], tol: f64) {
    for (i, (a, lb, ub)) in rows_of(p).iter().enumerate() {
        let ax = dot(a, x);
        assert!(
            ax >= lb - tol * (1.0 + lb.abs()) && ax <= ub + tol * (1.0 + ub.abs()),
            "row {i}: {lb} <= {ax} <= {ub} violated"
        );
    }
}

/// The answer's x, checked for shape, feasibility and its objective.
fn answer_x(p: &Value, ans: &Value) -> Vec<f64> {
    let x = nums(&ans["x"], f64::NAN);
    assert_eq!(x.len(), p["g"].as_array().expect("g").len());
    assert!(x.iter().all(|v| v.is_finite()));
    assert_feasible(p, &x, 1e-8);
    let obj = ans["objective"].as_f64().expect("objective is a number");
    let want = objective(p, &x);
    assert!(
        (obj - want).abs() <= 1e-9 * (1.0 + want.abs()),
        "objective {obj} is not 1/2 x'Hx + g'x = {want}"
    );
    x
}

/// KKT of an exact answer: stationarity H x + g = sum mult_i a_i, listed
/// rows tight on their side, multiplier signs.
fn assert_kkt(p: &Value, ans: &Value, tol: f64) {
    let x = answer_x(p, ans);
    let rows = rows_of(p);
    let h = mat(&p["H"]);
    let g = nums(&p["g"], f64::NAN);
    let mut r: Vec<f64> = (0..x.len()).map(|i| dot(&h[i], &x) + g[i]).collect();
    let scale = 1.0 + r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    for a in ans["active"].as_array().expect("active") {
        let row = a["row"].as_u64().expect("row") as usize;
        let side = a["side"].as_str().expect("side");
        let lam = a["multiplier"].as_f64().expect("multiplier");
        let (ai, lb, ub) = &rows[row];
        let ax = dot(ai, &x);
        match side {
            "lower" => {
                assert!(lam >= -tol * scale, "row {row} lower, multiplier {lam}");
                assert!(
                    (ax - lb).abs() <= tol * (1.0 + lb.abs()),
                    "row {row} not at lb"
                );
            }
            "upper" => {
                assert!(lam <= tol * scale, "row {row} upper, multiplier {lam}");
                assert!(
                    (ax - ub).abs() <= tol * (1.0 + ub.abs()),
                    "row {row} not at ub"
                );
            }
            "equal" => {
                assert_eq!(lb, ub, "row {row} held as equal");
                assert!(
                    (ax - lb).abs() <= tol * (1.0 + lb.abs()),
                    "row {row} not at lb"
                );
            }
            other => panic!("unknown side {other:?}"),
        }
        for (rj, aj) in r.iter_mut().zip(ai) {
            *rj -= lam * aj;
        }
    }
    let worst = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(
        worst <= tol * scale,
        "stationarity residual {worst} (H x + g - sum multiplier_i a_i)"
    );
}

// ---------------------------------------------------------------------------
// Answers.

#[test]
fn hand_example_answer_and_multipliers() {
    let path = example_path("hand.json");
    let run = qp(&["solve", path.to_str().expect("path")]);
    assert_eq!(run.code, Some(0), "stderr: {}", run.stderr);
    let ans = run.json();
    let keys: Vec<&str> = ans
        .as_object()
        .expect("object")
        .keys()
        .map(String::as_str)
        .collect();
    for k in [
        "status",
        "x",
        "objective",
        "iterations",
        "active",
        "solve_time_s",
    ] {
        assert!(keys.contains(&k), "missing key {k} in {ans}");
    }
    assert_eq!(ans["status"], "optimal");
    let x = nums(&ans["x"], f64::NAN);
    assert!(
        (x[0] - 0.3).abs() < 1e-9 && (x[1] - 0.7).abs() < 1e-9,
        "{x:?}"
    );
    assert!((ans["objective"].as_f64().expect("objective") - 1.88).abs() < 1e-9);
    assert!(ans["iterations"].as_u64().is_some());
    assert!(ans["solve_time_s"].as_f64().expect("time") >= 0.0);
    // Active set: row 0 (x1 + x2 = 1) as an equality, row m + 1 = 2 (x2 <=
    // 0.7) at its upper bound; H x + g = (2.9, 2.7) = 2.9 (1, 1) - 0.2 (0, 1).
    let mut active: Vec<(u64, String, f64)> = ans["active"]
        .as_array()
        .expect("active")
        .iter()
        .map(|a| {
            (
                a["row"].as_u64().expect("row"),
                a["side"].as_str().expect("side").to_string(),
                a["multiplier"].as_f64().expect("multiplier"),
            )
        })
        .collect();
    active.sort_by_key(|a| a.0);
    assert_eq!(active.len(), 2, "{active:?}");
    assert_eq!((active[0].0, active[0].1.as_str()), (0, "equal"));
    assert_eq!((active[1].0, active[1].1.as_str()), (2, "upper"));
    assert!((active[0].2 - 2.9).abs() < 1e-9, "{active:?}");
    assert!((active[1].2 + 0.2).abs() < 1e-9, "{active:?}");
    assert_kkt(&hand(), &ans, 1e-9);
}

#[test]
fn mpc_example_is_optimal_and_satisfies_kkt() {
    let p = example("mpc.json");
    assert!(!p["x0"].is_null(), "the MPC example carries a start point");
    let rows = rows_of(&p);
    assert!(
        rows.iter()
            .any(|(_, lb, ub)| lb.is_finite() && ub.is_finite() && lb < ub),
        "the MPC example has double-sided rows"
    );
    let path = example_path("mpc.json");
    let run = qp(&["solve", path.to_str().expect("path")]);
    assert_eq!(run.code, Some(0), "stderr: {}", run.stderr);
    let ans = run.json();
    assert_eq!(ans["status"], "optimal");
    assert!(!ans["active"].as_array().expect("active").is_empty());
    assert_kkt(&p, &ans, 1e-8);
}

#[test]
fn infeasible_example_exits_1_with_null_x() {
    let path = example_path("infeasible.json");
    for backend in BACKENDS {
        for mode in MODES {
            let run = qp(&[
                "solve",
                path.to_str().expect("path"),
                "--backend",
                backend,
                "--mode",
                mode,
            ]);
            assert_eq!(run.code, Some(1), "{backend} {mode}: {}", run.stderr);
            let ans = run.json();
            assert_eq!(ans["status"], "infeasible");
            assert!(ans["x"].is_null());
            assert!(ans["objective"].is_null());
            assert!(ans["iterations"].as_u64().is_some());
            assert!(ans["active"].as_array().is_some());
            assert!(ans["solve_time_s"].as_f64().is_some());
        }
    }
}

#[test]
fn infeasible_zero_row_and_contradicting_equalities() {
    let zero_row = json!({
        "H": [[1, 0], [0, 1]], "g": [0, 0],
        "A": [[0, 0]], "lb": [1], "ub": [2]
    });
    let run = solve(&zero_row, &[]);
    assert_eq!(run.code, Some(1), "{}", run.stderr);
    assert_eq!(run.json()["status"], "infeasible");
    let equalities = json!({
        "H": [[2, 0], [0, 2]], "g": [1, -1],
        "A": [[1, 1], [1, 1]], "lb": [1, 2], "ub": [1, 2]
    });
    let run = solve(&equalities, &[]);
    assert_eq!(run.code, Some(1), "{}", run.stderr);
    assert_eq!(run.json()["status"], "infeasible");
}

/// A feasible random QP (seeded LCG): H = B'B + I, rows of every kind around
/// a known feasible point.
fn random_problem(n: usize, m: usize, seed: u64) -> Value {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
    };
    let b: Vec<Vec<f64>> = (0..n).map(|_| (0..n).map(|_| next()).collect()).collect();
    let mut h = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..n {
            h[i][j] =
                (0..n).map(|k| b[k][i] * b[k][j]).sum::<f64>() + if i == j { 1.0 } else { 0.0 };
        }
    }
    let g: Vec<f64> = (0..n).map(|_| 5.0 * next()).collect();
    let xf: Vec<f64> = (0..n).map(|_| 0.5 * next()).collect();
    let mut a = Vec::new();
    let mut lb = Vec::new();
    let mut ub = Vec::new();
    for i in 0..m {
        let row: Vec<f64> = (0..n).map(|_| next()).collect();
        let v = dot(&row, &xf);
        match i % 4 {
            0 => {
                lb.push(json!(v));
                ub.push(json!(v));
            }
            1 => {
                lb.push(json!(v - 0.1 - next().abs()));
                ub.push(Value::Null);
            }
            2 => {
                lb.push(Value::Null);
                ub.push(json!(v + 0.1 * next().abs()));
            }
            _ => {
                lb.push(json!(v - 0.2));
                ub.push(json!(v + 0.05));
            }
        }
        a.push(row);
    }
    json!({
        "H": h, "g": g, "A": a, "lb": lb, "ub": ub,
        "x_lb": vec![-1.0; n], "x_ub": vec![1.0; n],
        "x0": xf
    })
}

#[test]
fn every_backend_and_mode_works() {
    let mut problems = vec![hand(), example("mpc.json")];
    for seed in 0..3 {
        let p = random_problem(8, 12, seed);
        let mut cold = p.clone();
        cold.as_object_mut().expect("object").remove("x0");
        problems.push(p);
        problems.push(cold);
    }
    for (k, p) in problems.iter().enumerate() {
        let mut best = None::<f64>;
        for backend in BACKENDS {
            let run = solve(p, &["--backend", backend, "--mode", "exact"]);
            assert_eq!(run.code, Some(0), "problem {k} {backend}: {}", run.stderr);
            let ans = run.json();
            assert_eq!(ans["status"], "optimal", "problem {k} {backend}");
            assert_kkt(p, &ans, 1e-7);
            let obj = ans["objective"].as_f64().expect("objective");
            match best {
                None => best = Some(obj),
                Some(b) => assert!(
                    (obj - b).abs() <= 1e-8 * (1.0 + b.abs()),
                    "problem {k}: {backend} objective {obj} vs {b}"
                ),
            }
        }
        let best = best.expect("solved");
        for backend in BACKENDS {
            let run = solve(p, &["--backend", backend, "--mode", "add-only"]);
            assert_eq!(run.code, Some(0), "problem {k} {backend}: {}", run.stderr);
            let ans = run.json();
            let status = ans["status"].as_str().expect("status");
            assert!(
                status == "optimal" || status == "iteration_limit",
                "problem {k} {backend} add-only: {status}"
            );
            answer_x(p, &ans);
            let obj = ans["objective"].as_f64().expect("objective");
            assert!(
                obj >= best - 1e-8 * (1.0 + best.abs()),
                "problem {k} {backend}: add-only {obj} beats the optimum {best}"
            );
        }
    }
}

#[test]
fn default_options_are_exact_and_the_documented_backend() {
    // 9 rows for n = 6: at most 4 n, so the default backend is gram.
    let p = random_problem(6, 9, 7);
    let default = solve(&p, &[]).json();
    let explicit = solve(&p, &["--mode", "exact", "--backend", "gram"]).json();
    assert_eq!(default["x"], explicit["x"]);
    assert_eq!(default["active"], explicit["active"]);
    assert_kkt(&p, &default, 1e-7);
}

#[test]
fn max_iter_1_returns_a_feasible_iterate() {
    // Every upper bound is active at the optimum (x = 1), and each
    // iteration adds at most one row: one iteration cannot finish.
    let n = 6;
    let mut h = vec![vec![0.0; n]; n];
    for (i, row) in h.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let warm = json!({
        "H": h, "g": vec![-10.0; n],
        "A": [[1, 1, 1, 1, 1, 1], [1, -1, 0, 0, 0, 0]], "lb": [null, -3], "ub": [100, 3],
        "x_lb": vec![0.0; n], "x_ub": vec![1.0; n],
        "x0": vec![0.0; n]
    });
    let mut cold = warm.clone();
    cold.as_object_mut().expect("object").remove("x0");
    for p in [&warm, &cold] {
        for backend in BACKENDS {
            for mode in MODES {
                let run = solve(
                    p,
                    &["--max-iter", "1", "--backend", backend, "--mode", mode],
                );
                assert_eq!(run.code, Some(0), "{backend} {mode}: {}", run.stderr);
                let ans = run.json();
                if p == &warm {
                    assert_eq!(ans["status"], "iteration_limit", "{backend} {mode}: {ans}");
                } else {
                    let s = ans["status"].as_str().expect("status");
                    assert!(s == "iteration_limit" || s == "optimal", "{s}");
                }
                answer_x(p, &ans);
            }
        }
        // Without the limit the same problem is solved.
        let ans = solve(p, &[]).json();
        assert_eq!(ans["status"], "optimal");
        assert_kkt(p, &ans, 1e-9);
        let x = nums(&ans["x"], f64::NAN);
        assert!(x.iter().all(|v| (v - 1.0).abs() < 1e-9), "{x:?}");
    }
}

#[test]
fn tol_option_is_accepted() {
    for tol in ["1e-6", "0.001", "1e-12"] {
        let run = solve(&hand(), &["--tol", tol]);
        assert_eq!(run.code, Some(0), "{tol}: {}", run.stderr);
        assert_kkt(&hand(), &run.json(), 1e-6);
    }
}

#[test]
fn null_and_huge_bounds_are_infinite() {
    // Unconstrained minimiser of 1/2 x'x - (1, 2)'x is (1, 2); every bound
    // here is infinite.
    let p = json!({
        "name": "all bounds infinite",
        "H": [[1, 0], [0, 1]], "g": [-1, -2],
        "A": [[1, 1], [1, -1]], "lb": [null, -1e20], "ub": [1e20, 1e300],
        "x_lb": [null, -1e25], "x_ub": [1e20, null]
    });
    let ans = solve(&p, &[]).json();
    assert_eq!(ans["status"], "optimal");
    let x = nums(&ans["x"], f64::NAN);
    assert!(
        (x[0] - 1.0).abs() < 1e-12 && (x[1] - 2.0).abs() < 1e-12,
        "{x:?}"
    );
    assert!(ans["active"].as_array().expect("active").is_empty());
    // Only one of x_lb / x_ub, and top-level nulls for optional fields.
    let p = json!({
        "H": [[1, 0], [0, 1]], "g": [-1, -2], "A": null, "lb": null, "ub": null,
        "x_ub": [0.5, null], "x0": null, "name": null
    });
    let ans = solve(&p, &[]).json();
    let x = nums(&ans["x"], f64::NAN);
    assert!(
        (x[0] - 0.5).abs() < 1e-12 && (x[1] - 2.0).abs() < 1e-12,
        "{x:?}"
    );
    assert_kkt(&p, &ans, 1e-9);
    // Empty A with empty bounds, and no constraints at all.
    for p in [
        json!({"H": [[2]], "g": [-2], "A": [], "lb": [], "ub": []}),
        json!({"H": [[2]], "g": [-2], "A": []}),
        json!({"H": [[2]], "g": [-2]}),
    ] {
        let ans = solve(&p, &[]).json();
        assert_eq!(ans["status"], "optimal");
        let x = nums(&ans["x"], f64::NAN);
        assert!(x.len() == 1 && (x[0] - 1.0).abs() < 1e-12, "{p}: {x:?}");
    }
}

#[test]
fn help_and_version_go_to_stdout() {
    for args in [&["--help"][..], &["solve", "--help"], &["--version"]] {
        let run = qp(args);
        assert_eq!(run.code, Some(0), "{args:?}");
        assert!(!run.stdout.is_empty() && run.stderr.is_empty(), "{args:?}");
    }
    let help = qp(&["solve", "--help"]).stdout;
    for word in [
        "--mode",
        "--backend",
        "--max-iter",
        "--tol",
        "cholesky",
        "gram",
    ] {
        assert!(help.contains(word), "help mentions {word}");
    }
}

// ---------------------------------------------------------------------------
// Bad input: exit 2, nothing on stdout, one line on stderr naming the field.

fn assert_refused(run: &Run, field: &str, what: &str) {
    assert_eq!(
        run.code,
        Some(2),
        "{what}: exit status (stdout {:?}, stderr {:?})",
        run.stdout,
        run.stderr
    );
    assert!(run.stdout.is_empty(), "{what}: stdout {:?}", run.stdout);
    assert!(
        run.stderr.starts_with("qp: error: ") && run.stderr.ends_with('\n'),
        "{what}: stderr {:?}",
        run.stderr
    );
    assert_eq!(
        run.stderr.matches('\n').count(),
        1,
        "{what}: one line, got {:?}",
        run.stderr
    );
    assert!(
        run.stderr.contains(field),
        "{what}: message {:?} should name {field:?}",
        run.stderr
    );
    assert!(!run.stderr.contains("panick"), "{what}: {:?}", run.stderr);
}

/// `hand.json` with `key` replaced (or removed, for `None`).
fn hand_with(key: &str, value: Option<Value>) -> Value {
    let mut p = hand();
    let obj = p.as_object_mut().expect("object");
    match value {
        Some(v) => {
            obj.insert(key.to_string(), v);
        }
        None => {
            obj.remove(key);
        }
    }
    p
}

#[test]
fn unreadable_and_malformed_files() {
    let missing =
        std::env::temp_dir().join(format!("qp-cli-test-missing-{}.json", std::process::id()));
    let run = qp(&["solve", missing.to_str().expect("path")]);
    assert_refused(&run, "qp-cli-test-missing", "missing file");
    let odd =
        std::env::temp_dir().join(format!("qp-cli-test-new\nline-{}.json", std::process::id()));
    let run = qp(&["solve", odd.to_str().expect("path")]);
    assert_refused(&run, "cannot read", "a file name with a newline");
    let dir = std::env::temp_dir();
    let run = qp(&["solve", dir.to_str().expect("path")]);
    assert_refused(&run, dir.to_str().expect("path"), "a directory");

    let cases: &[(&str, &[u8], &str)] = &[
        ("empty file", b"", "malformed JSON"),
        ("truncated", br#"{"H": [[1]], "g": [1]"#, "malformed JSON"),
        (
            "trailing garbage",
            br#"{"H": [[1]], "g": [1]} extra"#,
            "malformed JSON",
        ),
        ("bad token in g", br#"{"H": [[1]], "g": [1, x]}"#, "g"),
        ("not an object", br#"[[1]]"#, "JSON object"),
        ("a bare number", b"3", "JSON object"),
        ("not UTF-8", b"{\"H\": [[1]], \"g\": [\xff]}", "g"),
        (
            "raw newline in a key",
            b"{\"H\n\": [[1]], \"g\": [1]}",
            "malformed JSON",
        ),
        (
            "a bad escape in a key, then a line end",
            b"{\"H\\u\n\": [[1]], \"g\": [1]}",
            "malformed JSON",
        ),
        (
            "bad token in ub",
            b"{\"H\": [[1]], \"g\": [1], \"A\": [[1]], \"lb\": [1], \"ub\": [x]}",
            "ub",
        ),
    ];
    for (what, text, field) in cases {
        let f = TempFile::new(text);
        let run = qp(&["solve", f.path()]);
        assert_refused(&run, field, what);
    }
}

#[test]
fn missing_fields_and_unpaired_bounds() {
    let cases: Vec<(&str, Value, &str)> = vec![
        ("missing H", hand_with("H", None), "H"),
        ("missing g", hand_with("g", None), "g"),
        ("null H", hand_with("H", Some(Value::Null)), "H"),
        ("null g", hand_with("g", Some(Value::Null)), "g"),
        ("A without lb", hand_with("lb", None), "lb"),
        ("A without ub", hand_with("ub", None), "ub"),
        (
            "lb without A",
            json!({"H": [[1]], "g": [1], "lb": [0]}),
            "lb",
        ),
        (
            "ub without A",
            json!({"H": [[1]], "g": [1], "ub": [0]}),
            "ub",
        ),
        (
            "lb and ub without A",
            json!({"H": [[1]], "g": [1], "lb": [0], "ub": [1]}),
            "lb",
        ),
        ("empty H", json!({"H": [], "g": []}), "H"),
        (
            "name not a string",
            hand_with("name", Some(json!(3))),
            "name",
        ),
    ];
    for (what, p, field) in cases {
        assert_refused(&solve(&p, &[]), field, what);
    }
}

#[test]
fn wrong_dimensions() {
    let cases: Vec<(&str, Value, &str)> = vec![
        (
            "ragged H",
            hand_with("H", Some(json!([[4, 1], [1]]))),
            "H[1]",
        ),
        (
            "H not square",
            hand_with("H", Some(json!([[4, 1, 0], [1, 2, 0]]))),
            "H[0]",
        ),
        ("H a vector", hand_with("H", Some(json!([4, 1]))), "H[0]"),
        ("g too short", hand_with("g", Some(json!([1]))), "g"),
        ("g too long", hand_with("g", Some(json!([1, 1, 1]))), "g"),
        (
            "A wrong columns",
            hand_with("A", Some(json!([[1, 1, 1]]))),
            "A[0]",
        ),
        (
            "ragged A",
            json!({"H": [[1, 0], [0, 1]], "g": [0, 0], "A": [[1, 1], [1]], "lb": [0, 0], "ub": [1, 1]}),
            "A[1]",
        ),
        (
            "lb wrong length",
            hand_with("lb", Some(json!([1, 1]))),
            "lb",
        ),
        ("ub wrong length", hand_with("ub", Some(json!([]))), "ub"),
        (
            "x_lb wrong length",
            hand_with("x_lb", Some(json!([0]))),
            "x_lb",
        ),
        (
            "x_ub wrong length",
            hand_with("x_ub", Some(json!([1, 1, 1]))),
            "x_ub",
        ),
        ("x0 wrong length", hand_with("x0", Some(json!([0.5]))), "x0"),
        ("lb not an array", hand_with("lb", Some(json!(1))), "lb"),
        (
            "A not an array",
            hand_with("A", Some(json!({"rows": 1}))),
            "A",
        ),
    ];
    for (what, p, field) in cases {
        assert_refused(&solve(&p, &[]), field, what);
    }
}

#[test]
fn non_numbers_and_nulls() {
    let cases: Vec<(&str, Value, &str)> = vec![
        (
            "string in H",
            hand_with("H", Some(json!([[4, "1"], [1, 2]]))),
            "H[0][1]",
        ),
        ("bool in g", hand_with("g", Some(json!([1, true]))), "g[1]"),
        (
            "object in A",
            hand_with("A", Some(json!([[1, {}]]))),
            "A[0][1]",
        ),
        ("array in lb", hand_with("lb", Some(json!([[1]]))), "lb[0]"),
        ("string in ub", hand_with("ub", Some(json!(["1"]))), "ub[0]"),
        (
            "string in x_lb",
            hand_with("x_lb", Some(json!([0, "0"]))),
            "x_lb[1]",
        ),
        (
            "bool in x_ub",
            hand_with("x_ub", Some(json!([false, 1]))),
            "x_ub[0]",
        ),
        (
            "string in x0",
            hand_with("x0", Some(json!(["0.3", 0.7]))),
            "x0[0]",
        ),
        (
            "null in H",
            hand_with("H", Some(json!([[4, null], [1, 2]]))),
            "H[0][1]",
        ),
        ("null in g", hand_with("g", Some(json!([null, 1]))), "g[0]"),
        (
            "null in A",
            hand_with("A", Some(json!([[1, null]]))),
            "A[0][1]",
        ),
        (
            "null in x0",
            hand_with("x0", Some(json!([0.3, null]))),
            "x0[1]",
        ),
    ];
    for (what, p, field) in cases {
        assert_refused(&solve(&p, &[]), field, what);
    }
}

#[test]
fn non_finite_numbers() {
    let base = r#"{"H": [[4, 1], [1, 2]], "g": [1, 1], "A": [[1, 1]], "lb": [1], "ub": [1],
                  "x_lb": [0, 0], "x_ub": [0.7, 0.7]"#;
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "1e400 in H",
            base.replace("[[4, 1]", "[[1e400, 1]") + "}",
            "H",
        ),
        (
            "-1e999 in g",
            base.replace("[1, 1]", "[1, -1e999]") + "}",
            "g",
        ),
        (
            "NaN literal in g",
            base.replace("[1, 1]", "[NaN, 1]") + "}",
            "g",
        ),
        (
            "Infinity literal in A",
            base.replace("[[1, 1]]", "[[Infinity, 1]]") + "}",
            "A",
        ),
        (
            "-Infinity literal in lb",
            base.replace("\"lb\": [1]", "\"lb\": [-Infinity]") + "}",
            "lb",
        ),
        (
            "1e400 in ub",
            base.replace("\"ub\": [1]", "\"ub\": [1e400]") + "}",
            "ub",
        ),
        (
            "\"inf\" string in x_ub",
            base.replace("[0.7, 0.7]", "[\"inf\", 0.7]") + "}",
            "x_ub[0]",
        ),
        (
            "\"NaN\" string in H",
            base.replace("[[4, 1]", "[[\"NaN\", 1]") + "}",
            "H[0][0]",
        ),
        (
            "1e400 in x0",
            base.to_string() + r#", "x0": [1e400, 0]}"#,
            "x0",
        ),
    ];
    for (what, text, field) in cases {
        assert_refused(&solve_text(&text, &[]), field, what);
    }
}

#[test]
fn bad_hessians_and_bounds() {
    let cases: Vec<(&str, Value, &str)> = vec![
        (
            "H not symmetric",
            hand_with("H", Some(json!([[4, 1], [2, 2]]))),
            "H",
        ),
        (
            "H indefinite",
            hand_with("H", Some(json!([[1, 2], [2, 1]]))),
            "H",
        ),
        (
            "H indefinite by a small eigenvalue",
            hand_with("H", Some(json!([[1, 0], [0, -1e-6]]))),
            "H",
        ),
        (
            "H negative definite",
            hand_with("H", Some(json!([[-4, 1], [1, -2]]))),
            "H",
        ),
        (
            "lb > ub",
            json!({"H": [[1]], "g": [0], "A": [[1]], "lb": [2], "ub": [1]}),
            "lb",
        ),
        (
            "x_lb > x_ub",
            hand_with("x_lb", Some(json!([0, 0.8]))),
            "x_lb",
        ),
        (
            "lb at +1e20",
            json!({"H": [[1]], "g": [0], "A": [[1]], "lb": [1e20], "ub": [null]}),
            "lb",
        ),
        (
            "x_ub at -1e25",
            hand_with("x_ub", Some(json!([-1e25, 1]))),
            "x_ub",
        ),
    ];
    for (what, p, field) in cases {
        assert_refused(&solve(&p, &[]), field, what);
    }
}

#[test]
fn semidefinite_hessians_are_solved() {
    // Singular H on the hand problem's rows: x1 + x2 = 1, 0 <= x <= 0.7.
    // min 1/2 (x1 + x2)^2 + x1 + x2 is constant on the equality: every
    // feasible point is optimal; the answer must be feasible and KKT.
    for (what, h, g, obj) in [
        ("H singular", json!([[1, 1], [1, 1]]), json!([1, 1]), 1.5),
        (
            "H zero (an LP)",
            json!([[0, 0], [0, 0]]),
            json!([1, 2]),
            1.3,
        ),
        (
            "H rank one",
            json!([[1, 0], [0, 0]]),
            json!([0, -1]),
            -0.655,
        ),
    ] {
        let mut p = hand_with("H", Some(h));
        p["g"] = g;
        for backend in BACKENDS {
            let ans = solve(&p, &["--backend", backend]).json();
            assert_eq!(ans["status"], "optimal", "{what} on {backend}: {ans}");
            assert_kkt(&p, &ans, 1e-9);
            let got = ans["objective"].as_f64().expect("objective");
            assert!(
                (got - obj).abs() <= 1e-9,
                "{what} on {backend}: objective {got}, want {obj}"
            );
        }
    }
}

#[test]
fn unbounded_problems_exit_1_with_null_x() {
    // min -x1 + 1/2 x2^2 with x1 free: unbounded; with x1 <= 3 it is not.
    let p = json!({"H": [[0, 0], [0, 1]], "g": [-1, 0], "A": [[0, 1]], "lb": [-1], "ub": [1]});
    for backend in BACKENDS {
        let run = solve(&p, &["--backend", backend]);
        assert_eq!(run.code, Some(1), "{backend}: {}", run.stderr);
        let ans = run.json();
        assert_eq!(ans["status"], "unbounded", "{backend}: {ans}");
        assert!(ans["x"].is_null() && ans["objective"].is_null(), "{ans}");
    }
    let bounded =
        json!({"H": [[0, 0], [0, 1]], "g": [-1, 0], "A": [[1, 0]], "lb": [null], "ub": [3]});
    let ans = solve(&bounded, &[]).json();
    assert_eq!(ans["status"], "optimal", "{ans}");
    assert_kkt(&bounded, &ans, 1e-9);
}

#[test]
fn infeasible_start_hints_are_repaired() {
    let cases: Vec<(&str, Value)> = vec![
        (
            "x0 off the equality",
            hand_with("x0", Some(json!([0.3, 0.3]))),
        ),
        (
            "x0 outside the bounds",
            hand_with("x0", Some(json!([-0.5, 1.5]))),
        ),
    ];
    for (what, p) in cases {
        for backend in BACKENDS {
            let run = solve(&p, &["--backend", backend]);
            assert_eq!(run.code, Some(0), "{what} on {backend}: {}", run.stderr);
            let ans = run.json();
            assert_eq!(ans["status"], "optimal", "{what} on {backend}");
            assert_kkt(&p, &ans, 1e-9);
            let got = ans["objective"].as_f64().expect("objective");
            assert!((got - 1.88).abs() <= 1e-12, "{what} on {backend}: {got}");
        }
    }
    // A hint on an infeasible problem: the verdict, exit 1.
    let p = json!({"H": [[1]], "g": [0], "A": [[1], [1]], "lb": [1, null], "ub": [null, 0], "x0": [0.5]});
    for backend in BACKENDS {
        let run = solve(&p, &["--backend", backend]);
        assert_eq!(run.code, Some(1), "{backend}: {}", run.stderr);
        assert_eq!(run.json()["status"], "infeasible");
    }
    // A feasible x0 is accepted.
    let ans = solve(&hand_with("x0", Some(json!([0.5, 0.5]))), &[]).json();
    assert_kkt(&hand(), &ans, 1e-9);
}

#[test]
fn bad_options() {
    let cases: &[(&[&str], &str)] = &[
        (&["--mode", "fast"], "--mode"),
        (&["--mode", ""], "--mode"),
        (&["--backend", "lu"], "--backend"),
        (&["--backend", "Cholesky"], "--backend"),
        (&["--max-iter", "0"], "--max-iter"),
        (&["--max-iter", "-3"], "--max-iter"),
        (&["--max-iter", "1.5"], "--max-iter"),
        (&["--max-iter", "many"], "--max-iter"),
        (&["--max-iter", "99999999999999999999999"], "--max-iter"),
        (&["--tol", "0"], "--tol"),
        (&["--tol", "-1e-6"], "--tol"),
        (&["--tol", "nan"], "--tol"),
        (&["--tol", "inf"], "--tol"),
        (&["--tol", "1e-400"], "--tol"),
        (&["--tol", "small"], "--tol"),
        (&["--tol"], "--tol"),
        (&["--max-iter"], "--max-iter"),
        (&["--mode"], "--mode"),
        (&["--colour"], "--colour"),
        (&["extra-file.json"], "extra-file.json"),
    ];
    let f = TempFile::new(hand().to_string().as_bytes());
    for (opts, field) in cases {
        let mut args = vec!["solve", f.path()];
        args.extend_from_slice(opts);
        assert_refused(&qp(&args), field, &format!("{opts:?}"));
    }
    // Options are checked even when the file is fine or absent.
    assert_refused(&qp(&[]), "qp solve", "no command");
    assert_refused(&qp(&["solve"]), "FILE", "no file");
    assert_refused(&qp(&["optimise", f.path()]), "optimise", "unknown command");
    assert_refused(
        &qp(&["solve", "/nonexistent/qp.json", "--mode", "fast"]),
        "--mode",
        "bad option and bad file",
    );
}

/// `qp ARGS` with `input` on standard input.
fn qp_stdin(args: &[&str], input: &[u8]) -> Run {
    use std::io::Write;
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_qp"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run qp");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(input)
        .expect("write stdin");
    let out = child.wait_with_output().expect("wait qp");
    Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

#[test]
fn problem_from_standard_input() {
    let text = std::fs::read(example_path("hand.json")).expect("read example");
    let run = qp_stdin(&["solve", "-"], &text);
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let ans = run.json();
    assert_kkt(&hand(), &ans, 1e-9);
    assert!((ans["objective"].as_f64().unwrap() - 1.88).abs() < 1e-12);
    // Malformed input on stdin: exit 2, one line that says so.
    let run = qp_stdin(&["solve", "-"], b"{\"H\": [[1]]");
    assert_eq!(run.code, Some(2));
    assert!(run.stdout.is_empty());
    let err = &run.stderr;
    assert!(
        err.starts_with("qp: error: ")
            && err.contains("malformed JSON")
            && err.lines().count() == 1,
        "{err}"
    );
}
