//! The `lmpc-walking simulate` command: outputs, keys, dumps, errors.

// Numerical kernels index several arrays in step; index loops read better
// there. `!(x > 0.0)` is used on purpose: it also rejects NaN.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use std::path::PathBuf;
use std::process::Command;

use lmpc_walking::linalg::{cholesky, solve_lower, solve_lower_t, Mat};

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

fn mat_of(v: &serde_json::Value) -> Mat {
    let rows: Vec<Vec<f64>> = v.as_array().unwrap().iter().map(vec_of).collect();
    Mat::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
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
    let l = cholesky(&h).unwrap();
    let hinv = |v: &mut [f64]| {
        solve_lower(&l, v);
        solve_lower_t(&l, v);
    };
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
    let s = Mat::from_fn(k, k, |i, j| {
        lmpc_walking::linalg::dot(a.row(rows[i]), &hat[j])
    });
    let mut lam: Vec<f64> = (0..k)
        .map(|i| {
            let b = if sides[i] == "upper" {
                ub[rows[i]]
            } else {
                lb[rows[i]]
            };
            b + lmpc_walking::linalg::dot(a.row(rows[i]), &hg)
        })
        .collect();
    if k > 0 {
        let ls = cholesky(&s).unwrap();
        solve_lower(&ls, &mut lam);
        solve_lower_t(&ls, &mut lam);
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
    ] {
        let o = bin().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(o.stdout.is_empty());
    }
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
