//! `qp_core::mpc` (the condensing and the shift) and the `qp mpc` command:
//! closed loop, outputs, dumped QPs and the one-line errors.

use qp_core::mpc::{CondensedMpc, LtiSystem};
use qp_core::Side;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

#[path = "support/qp_cmd.rs"]
mod qp_cmd;
use qp_cmd::{qp, unique_temp_path, Run};

/// A fresh directory under the temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new() -> Self {
        let path = unique_temp_path("qp-mpc-test", "");
        std::fs::create_dir_all(&path).expect("create temp dir");
        TempDir(path)
    }

    fn join(&self, name: &str) -> String {
        self.0.join(name).to_str().expect("UTF-8 path").to_string()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn example(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name)
        .to_str()
        .expect("UTF-8 path")
        .to_string()
}

fn di_json() -> Value {
    serde_json::from_str(&std::fs::read_to_string(example("double_integrator.json")).unwrap())
        .unwrap()
}

/// The double integrator of the example, as a library system.
fn di_system(horizon: usize) -> LtiSystem {
    LtiSystem {
        nx: 2,
        nu: 1,
        a: vec![1.0, 0.1, 0.0, 1.0],
        b: vec![0.005, 0.1],
        q: vec![10.0, 0.0, 0.0, 1.0],
        r: vec![0.1],
        p: None,
        horizon,
        u_min: Some(vec![-1.0]),
        u_max: Some(vec![1.0]),
        x_min: Some(vec![-0.1, -1.0]),
        x_max: Some(vec![10.0, 1.0]),
    }
}

/// A 3-state, 2-input system with a terminal weight and one unbounded
/// state component.
fn chain_system() -> LtiSystem {
    LtiSystem {
        nx: 3,
        nu: 2,
        a: vec![0.9, 0.2, 0.0, -0.1, 1.0, 0.3, 0.05, 0.0, 1.1],
        b: vec![0.1, 0.0, 0.0, 0.2, 0.3, -0.1],
        q: vec![2.0, 0.5, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.5],
        r: vec![0.3, 0.1, 0.1, 0.2],
        p: Some(vec![5.0, 0.0, 1.0, 0.0, 4.0, 0.0, 1.0, 0.0, 3.0]),
        horizon: 5,
        u_min: Some(vec![-1.0, f64::NEG_INFINITY]),
        u_max: None,
        x_min: Some(vec![-2.0, f64::NEG_INFINITY, f64::NEG_INFINITY]),
        x_max: Some(vec![2.0, f64::INFINITY, 3.0]),
    }
}

fn quad(h: &[f64], x: &[f64]) -> f64 {
    let n = x.len();
    (0..n)
        .map(|i| x[i] * (0..n).map(|j| h[i * n + j] * x[j]).sum::<f64>())
        .sum()
}

/// The MPC cost of `u` from `x0` by stepping the model.
fn rollout_cost(sys: &LtiSystem, x0: &[f64], u: &[f64]) -> f64 {
    let (nx, nu) = (sys.nx, sys.nu);
    let p = sys.p.clone().unwrap_or_else(|| sys.q.clone());
    let mut x = x0.to_vec();
    let mut cost = 0.0;
    for k in 0..sys.horizon {
        let uk = &u[k * nu..(k + 1) * nu];
        cost += quad(&sys.r, uk);
        let next: Vec<f64> = (0..nx)
            .map(|i| {
                (0..nx).map(|j| sys.a[i * nx + j] * x[j]).sum::<f64>()
                    + (0..nu).map(|j| sys.b[i * nu + j] * uk[j]).sum::<f64>()
            })
            .collect();
        x = next;
        cost += quad(if k + 1 == sys.horizon { &p } else { &sys.q }, &x);
    }
    0.5 * cost
}

#[test]
fn condensing_matches_a_rollout() {
    let sys = chain_system();
    let mpc = CondensedMpc::new(&sys).unwrap();
    let (n, m, nx) = (mpc.n(), mpc.m(), sys.nx);
    assert_eq!(n, 10);
    assert_eq!(mpc.bounded_states(), &[0, 2]);
    assert_eq!(m, 10);
    let x0 = [0.7, -1.2, 0.4];
    let mut g = vec![0.0; n];
    mpc.linear_cost_into(&x0, &mut g);
    let (mut lb, mut ub) = (vec![0.0; m], vec![0.0; m]);
    mpc.row_bounds_into(&x0, &mut lb, &mut ub);
    let h = mpc.hessian();
    // H exactly symmetric and positive definite (Cholesky).
    for i in 0..n {
        for j in 0..n {
            assert_eq!(h[i * n + j], h[j * n + i]);
        }
    }
    let mut l = h.to_vec();
    for j in 0..n {
        let mut d = l[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        assert!(d > 1e-8, "H not positive definite (pivot {d})");
        let d = d.sqrt();
        l[j * n + j] = d;
        for i in j + 1..n {
            let mut s = l[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = s / d;
        }
    }
    let mut constant = None;
    for t in 0..6 {
        let u: Vec<f64> = (0..n)
            .map(|i| ((i * 7 + t * 3) % 11) as f64 / 5.0 - 1.0)
            .collect();
        // Predicted states against the rows: x_k,i = bound - row bound + a_r u.
        let mut xs = vec![0.0; sys.horizon * nx];
        mpc.predict_into(&x0, &u, &mut xs);
        let mut x = x0.to_vec();
        for k in 0..sys.horizon {
            let mut next = vec![0.0; nx];
            mpc.step(&x, &u[k * 2..k * 2 + 2], &mut next);
            assert_eq!(&xs[k * nx..(k + 1) * nx], &next[..]);
            x = next;
        }
        let rows = mpc.rows();
        for r in 0..m {
            let (k, c) = (r / 2, mpc.bounded_states()[r % 2]);
            let au: f64 = (0..n).map(|j| rows[r * n + j] * u[j]).sum();
            let xmin = sys.x_min.as_ref().unwrap()[c];
            let xmax = sys.x_max.as_ref().unwrap()[c];
            let xk = xs[k * nx + c];
            // a_r u - lb_r = x_k,c - x_min_c (and the same for ub).
            if xmin.is_finite() {
                assert!((au - lb[r] - (xk - xmin)).abs() < 1e-12, "row {r} lower");
            } else {
                assert_eq!(lb[r], f64::NEG_INFINITY);
            }
            if xmax.is_finite() {
                assert!((au - ub[r] - (xk - xmax)).abs() < 1e-12, "row {r} upper");
            } else {
                assert_eq!(ub[r], f64::INFINITY);
            }
        }
        // The QP objective differs from the rollout cost by a constant.
        let qp_obj = 0.5 * quad(h, &u) + g.iter().zip(&u).map(|(a, b)| a * b).sum::<f64>();
        let c = rollout_cost(&sys, &x0, &u) - qp_obj;
        match constant {
            None => constant = Some(c),
            Some(c0) => assert!((c - c0).abs() < 1e-10 * (1.0 + c0.abs()), "{c} vs {c0}"),
        }
    }
    // The variable bounds repeat the input bounds.
    let (lo, hi) = mpc.var_bounds().unwrap();
    assert_eq!(lo[..4], [-1.0, f64::NEG_INFINITY, -1.0, f64::NEG_INFINITY]);
    assert!(hi.iter().all(|x| *x == f64::INFINITY));
}

#[test]
fn condensing_by_hand() {
    // x+ = x + u (nx = nu = 1), Q = 2, P = 5, R = 1, N = 3, x0 = 1,
    // 0 <= u <= 4 and x <= 3.
    let sys = LtiSystem {
        nx: 1,
        nu: 1,
        a: vec![1.0],
        b: vec![1.0],
        q: vec![2.0],
        r: vec![1.0],
        p: Some(vec![5.0]),
        horizon: 3,
        u_min: Some(vec![0.0]),
        u_max: Some(vec![4.0]),
        x_min: None,
        x_max: Some(vec![3.0]),
    };
    let mpc = CondensedMpc::new(&sys).unwrap();
    // x1 = 1 + u0, x2 = 1 + u0 + u1, x3 = 1 + u0 + u1 + u2:
    // 2 x1^2 + 2 x2^2 + 5 x3^2 + u'u, halved.
    // H = [[2+2+5+1, 2+5, 5], [7, 2+5+1, 5], [5, 5, 5+1]].
    assert_eq!(
        mpc.hessian(),
        &[10.0, 7.0, 5.0, 7.0, 8.0, 5.0, 5.0, 5.0, 6.0]
    );
    let mut g = [0.0; 3];
    mpc.linear_cost_into(&[1.0], &mut g);
    assert_eq!(g, [9.0, 7.0, 5.0]);
    assert_eq!(mpc.rows(), &[1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0]);
    let (mut lb, mut ub) = ([0.0; 3], [0.0; 3]);
    mpc.row_bounds_into(&[1.0], &mut lb, &mut ub);
    assert_eq!(lb, [f64::NEG_INFINITY; 3]);
    assert_eq!(ub, [2.0; 3]);
    let (lo, hi) = mpc.var_bounds().unwrap();
    assert_eq!((lo, hi), (&[0.0; 3][..], &[4.0; 3][..]));
    let qp = mpc.problem(&[1.0]).unwrap();
    assert_eq!((qp.n(), qp.m()), (3, 3));
}

#[test]
fn bad_systems_are_refused_naming_the_field() {
    let mut s = di_system(5);
    s.b = vec![1.0];
    assert_eq!(CondensedMpc::new(&s).unwrap_err().field, "B");
    let mut s = di_system(5);
    s.r = vec![0.0];
    assert_eq!(CondensedMpc::new(&s).unwrap_err().field, "R");
    let mut s = di_system(5);
    s.q = vec![1.0, 2.0, 0.0, 1.0];
    assert_eq!(CondensedMpc::new(&s).unwrap_err().field, "Q");
    let mut s = di_system(5);
    s.x_min = Some(vec![11.0, 0.0]);
    assert_eq!(CondensedMpc::new(&s).unwrap_err().field, "x_min");
    let mut s = di_system(5);
    s.a[1] = f64::NAN;
    assert_eq!(CondensedMpc::new(&s).unwrap_err().field, "A");
    let mut s = di_system(0);
    s.horizon = 0;
    assert_eq!(CondensedMpc::new(&s).unwrap_err().field, "N");
}

#[test]
fn shift_moves_the_solution_and_the_working_set_one_sample() {
    let sys = chain_system();
    let mpc = CondensedMpc::new(&sys).unwrap();
    let (n, m) = (mpc.n(), mpc.m()); // 10, 10; 2 rows per step, nu = 2
    let u: Vec<f64> = (0..n).map(|i| i as f64).collect();
    // N = 5: the state rows of x_3..x_5 (the last TAIL_STEPS = 3 steps)
    // keep their step; those of x_2..x_3 shift.
    assert_eq!(qp_core::mpc::TAIL_STEPS, 3);
    let working = [
        (0, Side::Lower),     // x_1 row: dropped
        (1, Side::Upper),     // x_1 row: dropped
        (3, Side::Upper),     // x_2, component 2 -> row 1
        (5, Side::Upper),     // x_3, component 2 -> row 3, and stays: row 5
        (8, Side::Lower),     // x_5: stays, row 8
        (m, Side::Lower),     // u_0 bound: dropped
        (m + 1, Side::Lower), // u_0 bound: dropped
        (m + 2, Side::Lower), // u_1, first -> u_0: m
        (m + 9, Side::Upper), // u_4, second -> u_3: m + 7, and stays: m + 9
        (m + n, Side::Upper), // beyond the rows: dropped
    ];
    let mut u_out = vec![0.0; n];
    let mut warm = Vec::new();
    mpc.shift_into(&u, working, &mut u_out, &mut warm);
    assert_eq!(u_out, [2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 8.0, 9.0]);
    assert_eq!(
        warm,
        [
            (1, Side::Upper),
            (3, Side::Upper),
            (5, Side::Upper),
            (8, Side::Lower),
            (m, Side::Lower),
            (m + 7, Side::Upper),
            (m + 9, Side::Upper)
        ]
    );
}

#[test]
fn shifted_warm_start_solves_the_next_tick() {
    use qp_core::{BackendKind, QpSolver, Status};
    let sys = di_system(30);
    let mpc = CondensedMpc::new(&sys).unwrap();
    let x0 = [5.0, 0.0];
    let mut solver = QpSolver::new(&mpc.problem(&x0).unwrap(), BackendKind::Gram).unwrap();
    let sol = solver.solve().clone();
    assert_eq!(sol.status, Status::Optimal);
    let mut x1 = [0.0; 2];
    mpc.step(&x0, &sol.x[..1], &mut x1);
    let (mut g, mut lb, mut ub) = (vec![0.0; 30], vec![0.0; 60], vec![0.0; 60]);
    mpc.linear_cost_into(&x1, &mut g);
    mpc.row_bounds_into(&x1, &mut lb, &mut ub);
    let (mut u, mut warm) = (vec![0.0; 30], Vec::new());
    mpc.shift_into(
        &sol.x,
        sol.active.iter().map(|a| (a.row, a.side)),
        &mut u,
        &mut warm,
    );
    solver.set_linear_cost(&g).unwrap();
    solver.set_bounds(&lb, &ub).unwrap();
    let warm_sol = solver.solve_warm(&u, &warm).unwrap().clone();
    let mut cold = QpSolver::new(&mpc.problem(&x1).unwrap(), BackendKind::Gram).unwrap();
    let cold_sol = cold.solve();
    assert_eq!(warm_sol.status, Status::Optimal);
    assert!(
        (warm_sol.objective - cold_sol.objective).abs() < 1e-8 * (1.0 + cold_sol.objective.abs())
    );
    assert!(warm_sol.iterations + warm_sol.phase1_iterations < 10);
}

// ---------------------------------------------------------------------------
// The command.

struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Csv {
    fn read(path: &str) -> Csv {
        let text = std::fs::read_to_string(path).expect("timings.csv");
        let mut lines = text.lines();
        let header = lines.next().unwrap().split(',').map(String::from).collect();
        let rows = lines
            .map(|l| l.split(',').map(String::from).collect())
            .collect();
        Csv { header, rows }
    }

    fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}: {:?}", self.header))
    }

    fn f(&self, row: usize, name: &str) -> f64 {
        self.rows[row][self.col(name)].parse().unwrap()
    }

    fn s(&self, row: usize, name: &str) -> &str {
        &self.rows[row][self.col(name)]
    }
}

fn run_mpc(system: &str, opts: &[&str], out: &TempDir) -> Run {
    let dir = out.join("out");
    let mut args = vec!["mpc", system, "--out", dir.as_str()];
    args.extend_from_slice(opts);
    let run = qp(&args);
    assert_eq!(run.code, Some(0), "stderr: {}", run.stderr);
    assert!(run.stderr.is_empty(), "stderr: {}", run.stderr);
    assert_eq!(run.stdout.lines().count(), 1, "one line: {:?}", run.stdout);
    run
}

#[test]
fn closed_loop_double_integrator() {
    let tmp = TempDir::new();
    run_mpc(&example("double_integrator.json"), &["--repeat", "1"], &tmp);
    let csv = Csv::read(&tmp.join("out/timings.csv"));
    assert_eq!(
        csv.header[..5],
        ["tick", "time_us", "iterations", "status", "start"]
    );
    assert_eq!(csv.rows.len(), 100);
    let tol = 1e-7;
    let mut norms = Vec::new();
    for t in 0..100 {
        assert_eq!(csv.s(t, "status"), "optimal", "tick {t}");
        assert_eq!(csv.f(t, "tick") as usize, t);
        if t == 0 {
            assert_eq!(csv.s(t, "start"), "cold");
        } else if csv.s(t, "start") == "cold" {
            // The unconstrained minimiser satisfied every row: solve_warm
            // takes it, without the start check and with no iteration of
            // the main loop.
            assert_eq!(csv.f(t, "iterations"), 0.0, "tick {t}");
        } else {
            assert!(
                ["warm", "warm_set", "repaired"].contains(&csv.s(t, "start")),
                "tick {t}"
            );
        }
        let (p, v, u) = (csv.f(t, "x_0"), csv.f(t, "x_1"), csv.f(t, "u_0"));
        assert!((-0.1 - tol..=10.0 + tol).contains(&p), "tick {t}: p = {p}");
        assert!((-1.0 - tol..=1.0 + tol).contains(&v), "tick {t}: v = {v}");
        assert!((-1.0 - tol..=1.0 + tol).contains(&u), "tick {t}: u = {u}");
        norms.push((p * p + v * v).sqrt());
    }
    // Toward the origin: from |x0| = 5 (at most 1 unit of speed) to a small
    // fraction of it.
    assert!(norms[30] < 0.7 * norms[0], "{norms:?}");
    assert!(norms[70] < 0.01 * norms[0], "{norms:?}");
    assert!(norms[99] < 1e-3, "{norms:?}");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.join("out/summary.json")).unwrap())
            .unwrap();
    let fs: Vec<f64> = summary["final_state"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(fs[0].hypot(fs[1]) < norms[99] + 1e-12);
}

#[test]
fn cold_and_warm_give_the_same_objective_every_tick() {
    for system in ["double_integrator.json", "spring_chain.json"] {
        let (warm_dir, cold_dir) = (TempDir::new(), TempDir::new());
        let sys = example(system);
        run_mpc(&sys, &["--repeat", "1", "--steps", "40"], &warm_dir);
        run_mpc(
            &sys,
            &["--repeat", "1", "--steps", "40", "--start", "cold"],
            &cold_dir,
        );
        let warm = Csv::read(&warm_dir.join("out/timings.csv"));
        let cold = Csv::read(&cold_dir.join("out/timings.csv"));
        assert_eq!(warm.rows.len(), 40);
        assert_eq!(cold.rows.len(), 40);
        for t in 0..40 {
            assert_eq!(cold.s(t, "start"), "cold");
            assert_eq!(warm.s(t, "status"), "optimal");
            assert_eq!(cold.s(t, "status"), "optimal");
            let (a, b) = (warm.f(t, "objective"), cold.f(t, "objective"));
            assert!(
                (a - b).abs() <= 1e-7 * (1.0 + a.abs()),
                "{system} tick {t}: warm {a} cold {b}"
            );
        }
    }
}

#[test]
fn summary_and_timings_agree() {
    let tmp = TempDir::new();
    let run = run_mpc(
        &example("spring_chain.json"),
        &["--repeat", "2", "--steps", "30"],
        &tmp,
    );
    assert!(run.stdout.starts_with("qp mpc: 30 ticks"), "{}", run.stdout);
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.join("out/summary.json")).unwrap())
            .unwrap();
    let csv = Csv::read(&tmp.join("out/timings.csv"));
    assert_eq!(s["ticks"], 30);
    assert_eq!(s["n"], 40);
    assert_eq!(s["m"], 60); // p1, p2, v1 bounded, 20 steps
    assert_eq!(s["repeat"], 2);
    assert_eq!(s["start"], "warm");
    assert_eq!(s["optimal"], 30);
    assert!(s["stopped"].is_null());
    let times: Vec<f64> = (0..30).map(|t| csv.f(t, "time_us")).collect();
    let iters: Vec<f64> = (0..30).map(|t| csv.f(t, "iterations")).collect();
    let tu = &s["time_us"];
    let get = |v: &Value| v.as_f64().unwrap();
    let mean = times.iter().sum::<f64>() / 30.0;
    assert!((get(&tu["mean"]) - mean).abs() < 1e-3 + 1e-9 * mean);
    let max = times.iter().cloned().fold(0.0, f64::max);
    assert!((get(&tu["max"]) - max).abs() < 1e-3);
    assert!(get(&tu["median"]) <= get(&tu["p99"]) && get(&tu["p99"]) <= get(&tu["max"]));
    assert!(get(&tu["median"]) > 0.0);
    let it = &s["iterations"];
    assert!((get(&it["mean"]) - iters.iter().sum::<f64>() / 30.0).abs() < 1e-12);
    assert_eq!(get(&it["max"]), iters.iter().cloned().fold(0.0, f64::max));
    // final_state: the last state of the CSV stepped by the last input.
    let sys = serde_json::from_str::<Value>(
        &std::fs::read_to_string(example("spring_chain.json")).unwrap(),
    )
    .unwrap();
    let mat = |k: &str| -> Vec<Vec<f64>> {
        sys[k]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                r.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect()
            })
            .collect()
    };
    let (a, b) = (mat("A"), mat("B"));
    let x: Vec<f64> = (0..4).map(|i| csv.f(29, &format!("x_{i}"))).collect();
    let u: Vec<f64> = (0..2).map(|j| csv.f(29, &format!("u_{j}"))).collect();
    for i in 0..4 {
        let next: f64 = (0..4).map(|j| a[i][j] * x[j]).sum::<f64>()
            + (0..2).map(|j| b[i][j] * u[j]).sum::<f64>();
        let fs = get(&s["final_state"][i]);
        assert!(
            (next - fs).abs() < 1e-12 * (1.0 + fs.abs()),
            "{i}: {next} vs {fs}"
        );
    }
}

#[test]
fn dumped_qps_are_read_by_qp_solve_with_the_same_objective() {
    let tmp = TempDir::new();
    let dump = tmp.join("qps");
    run_mpc(
        &example("double_integrator.json"),
        &[
            "--repeat",
            "1",
            "--steps",
            "12",
            "--dump-qps",
            dump.as_str(),
        ],
        &tmp,
    );
    let csv = Csv::read(&tmp.join("out/timings.csv"));
    for t in [0usize, 1, 5, 11] {
        let file = format!("{dump}/qp_{t:04}.json");
        let text = std::fs::read_to_string(&file).expect("dumped QP");
        let v: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["H"].as_array().unwrap().len(), 30);
        assert_eq!(v["A"].as_array().unwrap().len(), 60);
        let run = qp(&["solve", &file]);
        assert_eq!(run.code, Some(0), "{}", run.stderr);
        let ans: Value = serde_json::from_str(&run.stdout).unwrap();
        assert_eq!(ans["status"], "optimal");
        let (a, b) = (ans["objective"].as_f64().unwrap(), csv.f(t, "objective"));
        assert!(
            (a - b).abs() <= 1e-7 * (1.0 + a.abs()),
            "tick {t}: {a} vs {b}"
        );
    }
    assert!(!Path::new(&format!("{dump}/qp_0012.json")).exists());
}

/// Run `qp mpc` on a modified double integrator; expect exit 2, one line
/// naming `field`, nothing on stdout.
fn refused(edit: impl FnOnce(&mut Value), opts: &[&str], field: &str) {
    let mut sys = di_json();
    edit(&mut sys);
    let tmp = TempDir::new();
    let file = tmp.join("sys.json");
    std::fs::write(&file, sys.to_string()).unwrap();
    refused_file(&file, opts, field);
}

fn refused_file(file: &str, opts: &[&str], field: &str) {
    let mut args = vec!["mpc", file, "--steps", "2"];
    args.extend_from_slice(opts);
    let run = qp(&args);
    assert_eq!(
        run.code,
        Some(2),
        "{field}: {} / {}",
        run.stdout,
        run.stderr
    );
    assert!(run.stdout.is_empty(), "{field}: stdout {:?}", run.stdout);
    assert_eq!(run.stderr.lines().count(), 1, "{field}: {:?}", run.stderr);
    let line = run.stderr.trim_end();
    assert!(line.starts_with("qp: error: "), "{line}");
    assert!(line.contains(field), "expected {field:?} in {line:?}");
}

#[test]
fn bad_systems_exit_2_naming_the_field() {
    for key in ["A", "B", "Q", "R", "N", "x0"] {
        refused(
            |s| {
                s.as_object_mut().unwrap().remove(key);
            },
            &[],
            &format!("{key}: missing"),
        );
    }
    refused(
        |s| s["B"] = json!([[0.005]]),
        &[],
        "B: wrong number of rows",
    );
    refused(|s| s["B"] = json!([[0.005], [0.1, 2]]), &[], "B[1]");
    refused(|s| s["A"] = json!([[1, 0.1, 0], [0, 1]]), &[], "A[0]");
    refused(|s| s["Q"] = json!([[1]]), &[], "Q:");
    refused(|s| s["R"] = json!([[0.1, 0]]), &[], "R[0]");
    refused(|s| s["P"] = json!([[1, 0]]), &[], "P:");
    refused(|s| s["x0"] = json!([1, 2, 3]), &[], "x0: wrong length");
    refused(|s| s["u_max"] = json!([1, 1]), &[], "u_max: wrong length");
    refused(|s| s["x_min"] = json!([0]), &[], "x_min: wrong length");
    refused(|s| s["x0"] = json!(["NaN", 0]), &[], "x0[0]");
    refused(|s| s["A"][0][0] = json!("inf"), &[], "A[0][0]");
    refused(|s| s["Q"][1][1] = json!(null), &[], "Q[1][1]");
    refused(|s| s["N"] = json!(0), &[], "N:");
    refused(|s| s["N"] = json!(2.5), &[], "N:");
    refused(|s| s["steps"] = json!(-1), &[], "steps:");
    refused(|s| s["R"] = json!([[-1]]), &[], "R: not positive definite");
    refused(
        |s| s["Q"] = json!([[1, 2], [0, 1]]),
        &[],
        "Q: not symmetric",
    );
    refused(|s| s["x_min"] = json!([11, null]), &[], "x_min");
    refused(|s| s["u_min"] = json!([2]), &[], "u_min");
    // A number JSON cannot hold: the parser's error names the field.
    let tmp = TempDir::new();
    let file = tmp.join("sys.json");
    let text = di_json()
        .to_string()
        .replace("\"x0\":[5,0]", "\"x0\":[5,1e999]");
    assert!(text.contains("1e999"));
    std::fs::write(&file, text).unwrap();
    refused_file(&file, &[], "x0");
}

#[test]
fn bad_options_exit_2_naming_the_option() {
    let di = example("double_integrator.json");
    refused_file(&di, &["--start", "hot"], "--start");
    refused_file(&di, &["--repeat", "0"], "--repeat");
    refused_file(&di, &["--steps", "-3"], "--steps");
    refused_file(&di, &["--backend", "lu"], "--backend");
    refused_file(&di, &["--bogus"], "--bogus");
    refused_file("/nonexistent/system.json", &[], "/nonexistent/system.json");
}

#[test]
fn help_describes_the_options_and_outputs() {
    let run = qp(&["mpc", "--help"]);
    assert_eq!(run.code, Some(0));
    for word in [
        "--steps",
        "--start",
        "--repeat",
        "--out",
        "--dump-qps",
        "--backend",
        "summary.json",
        "timings.csv",
        "time_us",
        "iterations",
        "final_state",
        "x_min",
        "u_max",
        "qp_TTTT.json",
    ] {
        assert!(
            run.stdout.contains(word),
            "{word} missing from qp mpc --help"
        );
    }
    let top = qp(&["--help"]);
    assert!(top.stdout.contains("mpc"));
}
