//! The `lmpc-walking simulate` command: outputs, keys, dumps, errors.

use std::path::PathBuf;
use std::process::Command;

use faer::linalg::solvers::Solve;
use qp_core::RowMatrix;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lmpc-walking"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lmpc-walking-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn simulate_writes_summary_csv_plots_and_dumps() {
    let out = tmp("out");
    let dump = tmp("dump");
    let o = bin()
        .args([
            "simulate",
            "--variants",
            "structured-cold-exact,structured-warm-exact,structured-warm-2iter,cholesky-cold-add-only",
            "--duration",
            "1.0",
            "--push",
            "0.5,0.1,-0.1",
            "--repeat",
            "1",
            "--dump-every",
            "10",
        ])
        .arg("--out")
        .arg(&out)
        .arg("--dump-qps")
        .arg(&dump)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8(o.stdout).unwrap();
    let last = table.lines().last().unwrap();
    assert!(
        last.starts_with(
            "wrote summary.json, timings.csv, trace.csv, trajectory.csv, fig1_time.svg"
        ) && last.ends_with(&format!(" in {}", out.display())),
        "{last}"
    );
    for v in [
        "structured-cold-exact",
        "structured-warm-exact",
        "structured-warm-2iter",
        "cholesky-cold-add-only",
    ] {
        assert!(table.contains(v), "table lacks {v}:\n{table}");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["qp_count"], 50);
    assert_eq!(s["n"], 150);
    assert_eq!(s["m"], 150);
    // Neither --horizon nor --period: the default scenario, exactly.
    assert_eq!(s["horizon"], 75);
    assert_eq!(s["period_s"], 0.02);
    assert_eq!(s["preview_s"], 1.5);
    let vs = s["variants"].as_array().unwrap();
    assert_eq!(vs.len(), 4);
    for v in vs {
        for k in ["mean", "median", "p99", "max"] {
            assert!(v["time_us"][k].as_f64().unwrap() > 0.0);
        }
        for k in ["mean", "max"] {
            assert!(v["iterations"][k].is_number() && v["active"][k].is_number());
        }
        for k in ["min", "max", "mean"] {
            assert!(v["active_minus_exact"][k].is_number());
        }
        assert!(v["zmp_violation_max"].as_f64().unwrap() <= 1e-9);
        assert!(v["com_deviation_max_m"].is_number());
        assert!(v["suboptimality_max"].is_number());
        assert!(v["fell_at_s"].is_null());
        assert!(v["name"].is_string());
    }
    let timings = std::fs::read_to_string(out.join("timings.csv")).unwrap();
    assert!(timings.starts_with("variant,tick,t_s,time_us"));
    assert_eq!(timings.lines().count(), 1 + 4 * 50);
    let traj = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert_eq!(traj.lines().count(), 1 + 4 * 50);
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert!(trace.starts_with("variant,tick,iterations,active,jerk_x,jerk_y,working_set"));
    assert_eq!(trace.lines().count(), 1 + 4 * 50);
    // Every active-set variant's working set has as many rows as it reports.
    for line in trace.lines().skip(1).filter(|l| !l.starts_with("clarabel")) {
        let f: Vec<&str> = line.split(',').collect();
        let rows = f[6].split_whitespace().count();
        assert_eq!(rows.to_string(), f[3], "{line}");
    }
    for f in ["fig1_time.svg", "fig2_active.svg", "top_view.svg"] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(svg.contains("<svg") && svg.contains("<polyline"), "{f}");
    }

    // Dumps: ticks 0, 10, .., 40 of structured-cold-exact, problem-file format.
    let mut files: Vec<_> = std::fs::read_dir(&dump)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert_eq!(files.len(), 5);
    let mut active_seen = 0;
    for f in &files {
        let p: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(f).unwrap()).unwrap();
        active_seen += check_dumped_qp(&p);
    }
    assert!(active_seen > 0);
}

fn vec_of(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn mat_of(v: &serde_json::Value) -> RowMatrix {
    let rows: Vec<Vec<f64>> = v.as_array().unwrap().iter().map(vec_of).collect();
    let (r, c) = (rows.len(), rows[0].len());
    RowMatrix::from_row_major(r, c, rows.concat()).unwrap()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `v = S^-1 v` for a symmetric positive definite `S` (faer's Cholesky).
fn spd_solve(s: &faer::Mat<f64>, v: &mut [f64]) {
    let llt = s.llt(faer::Side::Lower).unwrap();
    let x = llt.solve(faer::Mat::from_fn(v.len(), 1, |i, _| v[i]));
    for (i, vi) in v.iter_mut().enumerate() {
        *vi = x[(i, 0)];
    }
}

/// x0 is feasible and the reported exact active set gives a KKT point.
fn check_dumped_qp(p: &serde_json::Value) -> usize {
    let h = mat_of(&p["H"]);
    let a = mat_of(&p["A"]);
    let g = vec_of(&p["g"]);
    let lb = vec_of(&p["lb"]);
    let ub = vec_of(&p["ub"]);
    let x0 = vec_of(&p["x0"]);
    let (n, m) = (h.rows(), a.rows());
    assert_eq!(
        (h.cols(), a.cols(), g.len(), lb.len(), ub.len(), x0.len()),
        (n, n, n, m, m, n)
    );
    let mut ax = vec![0.0; m];
    a.mul_vec(&x0, &mut ax);
    for r in 0..m {
        assert!(
            ax[r] >= lb[r] - 1e-9 && ax[r] <= ub[r] + 1e-9,
            "x0 violates row {r}"
        );
    }
    assert!(p["warm_start"].is_array() && p["tick"].is_number());
    // x = H^-1 (A_W' lam - g), (A_W H^-1 A_W') lam = b_W + A_W H^-1 g.
    let act = p["exact_active"].as_array().unwrap();
    let hf = faer::Mat::from_fn(n, n, |i, j| h.row(i)[j]);
    let hinv = |v: &mut [f64]| spd_solve(&hf, v);
    let rows: Vec<usize> = act
        .iter()
        .map(|x| x["row"].as_u64().unwrap() as usize)
        .collect();
    let sides: Vec<&str> = act.iter().map(|x| x["side"].as_str().unwrap()).collect();
    let k = rows.len();
    let mut hg = g.clone();
    hinv(&mut hg);
    let mut hat: Vec<Vec<f64>> = Vec::new();
    for &r in &rows {
        let mut c = a.row(r).to_vec();
        hinv(&mut c);
        hat.push(c);
    }
    let s = faer::Mat::from_fn(k, k, |i, j| dot(a.row(rows[i]), &hat[j]));
    let mut lam: Vec<f64> = (0..k)
        .map(|i| {
            let b = if sides[i] == "upper" {
                ub[rows[i]]
            } else {
                lb[rows[i]]
            };
            b + dot(a.row(rows[i]), &hg)
        })
        .collect();
    if k > 0 {
        spd_solve(&s, &mut lam);
    }
    let mut x: Vec<f64> = hg.iter().map(|v| -v).collect();
    for i in 0..k {
        for j in 0..n {
            x[j] += lam[i] * hat[i][j];
        }
    }
    a.mul_vec(&x, &mut ax);
    for r in 0..m {
        let tol = 1e-8 * (1.0 + lb[r].abs().max(ub[r].abs()));
        assert!(
            ax[r] >= lb[r] - tol && ax[r] <= ub[r] + tol,
            "KKT point violates row {r}"
        );
    }
    for i in 0..k {
        let ok = if sides[i] == "upper" {
            lam[i] <= 1e-9
        } else {
            lam[i] >= -1e-9
        };
        assert!(ok, "multiplier sign of row {}", rows[i]);
        let reported = act[i]["multiplier"].as_f64().unwrap();
        assert!((reported - lam[i]).abs() < 1e-6 * (1.0 + lam[i].abs()));
    }
    k
}

#[test]
fn strong_push_reports_a_fall() {
    let out = tmp("fall");
    let o = bin()
        .args([
            "simulate",
            "--variants",
            "structured-warm-exact",
            "--push",
            "3,0,0.25",
            "--repeat",
            "1",
            "--no-plots",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let t = s["variants"][0]["fell_at_s"].as_f64().expect("fall time");
    assert!(t > 3.0 && t < 5.0);
    let table = String::from_utf8(o.stdout).unwrap();
    assert!(!table.contains("NaN") && !table.contains("inf"));
}

#[test]
fn bad_options_exit_2() {
    for args in [
        vec!["simulate", "--variants", "nope"],
        vec!["simulate", "--horizon", "0"],
        vec!["simulate", "--push", "1,2"],
        vec!["simulate", "--period", "-1"],
        vec!["simulate", "--period", "0"],
        // T = 1.5 s / 5 = 0.3 s: beyond the largest period (0.25 s).
        vec!["simulate", "--horizon", "5"],
        // N = round(1.5 / 1e-4) = 15000 > MAX_HORIZON.
        vec!["simulate", "--period", "0.0001"],
        // N = round(1.5 / 4) = 0.
        vec!["simulate", "--period", "4"],
        vec!["simulate", "--horizon", "2001", "--period", "0.001"],
    ] {
        let o = bin().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(o.stdout.is_empty());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("lmpc-walking: ") || err.contains("error:"),
            "{err}"
        );
    }
}

/// `simulate` with `--horizon`, `--period`, both or neither, as options
/// become (N, T): the summary's `horizon`, `period_s`, `preview_s`, `n`,
/// `m` and `qp_count`, the table's header, the fall time of
/// `structured-warm-exact`.
fn run_horizon_period(name: &str, args: &[&str]) -> (serde_json::Value, String) {
    let out = tmp(name);
    let o = bin()
        .args([
            "simulate",
            "--variants",
            "structured-warm-exact",
            "--repeat",
            "1",
        ])
        .args(["--no-plots", "--push", "3,0.1,0.1"])
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    (s, String::from_utf8(o.stdout).unwrap())
}

#[test]
fn horizon_alone_keeps_the_default_preview() {
    // N = 16, T = 1.5 s / 16 = 93.75 ms: the same 1.5 s preview as the
    // default scenario, and the robot walks the whole 10 s, push included.
    let (s, table) = run_horizon_period("h16", &["--horizon", "16"]);
    assert_eq!(s["horizon"], 16);
    assert_eq!(s["n"], 32);
    assert_eq!(s["m"], 32);
    assert_eq!(s["period_s"], 0.09375);
    assert_eq!(s["preview_s"], 1.5);
    assert_eq!(s["qp_count"], 106); // floor(10 s / 93.75 ms)
    let v = &s["variants"][0];
    assert!(v["fell_at_s"].is_null(), "{v}");
    assert_eq!(v["qps_solved"], 106);
    assert!(v["error"].is_null());
    assert!(
        table.contains("n = 32, m = 32 (N = 16, T = 0.09375 s)"),
        "{table}"
    );

    // N = 300, T = 5 ms (1 s is enough to check the options).
    let (s, _) = run_horizon_period("h300", &["--horizon", "300", "--duration", "1"]);
    assert_eq!(
        (s["horizon"].as_u64(), s["n"].as_u64()),
        (Some(300), Some(600))
    );
    assert_eq!(s["period_s"], 0.005);
    assert_eq!(s["qp_count"], 200);
}

#[test]
fn horizon_and_period_together_are_used_as_given() {
    // N = 16 with T = 20 ms: a 0.32 s preview, too short to walk.
    let (s, table) = run_horizon_period("h16p", &["--horizon", "16", "--period", "0.02"]);
    assert_eq!(s["horizon"], 16);
    assert_eq!(s["n"], 32);
    assert_eq!(s["period_s"], 0.02);
    assert!((s["preview_s"].as_f64().unwrap() - 0.32).abs() < 1e-12);
    assert_eq!(s["qp_count"], 500);
    assert!(table.contains("(N = 16, T = 0.02 s)"), "{table}");
    let t = s["variants"][0]["fell_at_s"].as_f64().expect("a fall");
    assert!(t < 3.0, "fell at {t} s, before the push");
}

#[test]
fn period_alone_keeps_the_default_preview() {
    // N = round(1.5 s / 0.1 s) = 15 (the paper's T = 0.1 s).
    let (s, _) = run_horizon_period("p01", &["--period", "0.1"]);
    assert_eq!(s["horizon"], 15);
    assert_eq!(s["n"], 30);
    assert_eq!(s["period_s"], 0.1);
    assert_eq!(s["qp_count"], 100);
    assert!(s["variants"][0]["fell_at_s"].is_null());
    // N = round(1.5 / 0.007) = round(214.3) = 214.
    let (s, _) = run_horizon_period("p007", &["--period", "0.007", "--duration", "0.5"]);
    assert_eq!(s["horizon"], 214);
    assert_eq!(s["period_s"], 0.007);
}

#[test]
fn horizon_and_period_resolution() {
    use lmpc_walking::simulate::{horizon_and_period, MAX_HORIZON};
    assert_eq!(horizon_and_period(None, None), Ok((75, 0.02)));
    assert_eq!(horizon_and_period(Some(16), None), Ok((16, 0.09375)));
    assert_eq!(horizon_and_period(Some(300), None), Ok((300, 0.005)));
    assert_eq!(horizon_and_period(Some(16), Some(0.02)), Ok((16, 0.02)));
    assert_eq!(horizon_and_period(None, Some(0.1)), Ok((15, 0.1)));
    assert_eq!(horizon_and_period(None, Some(0.02)), Ok((75, 0.02)));
    // Round to nearest: 1.5 / 0.0061 = 245.9.
    assert_eq!(horizon_and_period(None, Some(0.0061)), Ok((246, 0.0061)));
    assert_eq!(
        horizon_and_period(Some(MAX_HORIZON), None),
        Ok((MAX_HORIZON, 1.5 / MAX_HORIZON as f64))
    );
    for (h, p) in [
        (Some(0), None),
        (Some(0), Some(0.02)),
        (Some(5), None),
        (Some(MAX_HORIZON + 1), None),
        (Some(MAX_HORIZON + 1), Some(0.02)),
        (None, Some(0.0001)),
        (None, Some(4.0)),
        (None, Some(0.0)),
        (None, Some(f64::NAN)),
        (Some(16), Some(-0.02)),
        (None, Some(f64::INFINITY)),
    ] {
        let e = horizon_and_period(h, p).expect_err(&format!("{h:?} {p:?}"));
        assert!(e.starts_with("--"), "{e}");
    }
    let e = horizon_and_period(Some(5), None).unwrap_err();
    assert!(e.contains("0.3 s") && e.contains("--period"), "{e}");
    let e = horizon_and_period(None, Some(0.0001)).unwrap_err();
    assert!(e.contains("15000") && e.contains("2000"), "{e}");
}

#[test]
fn user_plan_file() {
    let dir = tmp("plan");
    std::fs::create_dir_all(&dir).unwrap();
    let plan = dir.join("plan.json");
    std::fs::write(
        &plan,
        r#"{"supports": [
            {"center": [0.0, 0.0], "yaw": 0.0, "half_size": [0.1, 0.15], "start": 0.0},
            {"center": [0.05, 0.1], "yaw": 0.3, "half_size": [0.1, 0.05], "start": 0.6},
            {"center": [0.2, -0.05], "yaw": 0.6, "half_size": [0.1, 0.05], "start": 1.2},
            {"center": [0.3, 0.1], "yaw": 0.9, "half_size": [0.1, 0.15], "start": 1.8}
        ]}"#,
    )
    .unwrap();
    let o = bin()
        .args([
            "simulate",
            "--variants",
            "structured-warm-exact",
            "--duration",
            "2",
            "--push",
            "none",
            "--repeat",
            "1",
            "--no-plots",
        ])
        .arg("--plan")
        .arg(&plan)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(
        &plan,
        r#"{"supports": [{"center": [0,0], "yaw": 0, "half_size": [0.1, -1], "start": 0}]}"#,
    )
    .unwrap();
    let o = bin()
        .args(["simulate", "--no-plots"])
        .arg("--plan")
        .arg(&plan)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}
