//! Problems of the public MPC test set (qpsolvers/mpc_qpbenchmark, see
//! `tests/data/mpc_qpbenchmark/NOTICE.md`), judged the way qpbenchmark
//! judges a solver at "high accuracy": the qpsolvers primal residual, dual
//! residual and duality gap of the answer all at most 1e-9, plus the
//! objective within 1e-6 (relative, absolute below 1) of Clarabel's.
//!
//! Each fixture is read by `qp_core::format` (the `qp` command's parser)
//! and solved by [`QpSolver`] with the default backend in exact mode. The
//! residuals are recomputed here from `x` and the multipliers, in the
//! qpsolvers form `G x <= h`, `A x = b`, `lb <= x <= ub` with
//! `P x + q + G'z + A'y + z_box = 0`, mirroring `qpsolvers.Solution`
//! (4.13): `primal_residual`, `dual_residual`, `duality_gap`.

use qp_core::format::{read_problem, Constraints, ProblemData};
use qp_core::{BackendKind, Mode, QpProblem, QpSolver, RowMatrix, Side, Status};
use std::path::{Path, PathBuf};

/// qpbenchmark's high-accuracy tolerance on the three residuals.
const TOL: f64 = 1e-9;
/// Objective agreement with the Clarabel reference.
const OBJ_RTOL: f64 = 1e-6;
/// `|bound| >= 1e20` is infinite (the problem format's rule).
const INF: f64 = 1e20;

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mpc_qpbenchmark")
}

/// The fixtures this file tests, one `#[test]` each.
const FIXTURES: [&str; 5] = [
    "LIPMWALK10",
    "LIPMWALK12",
    "WHLIPBAL0",
    "WHLIPBAL29",
    "QUADCMPC3",
];

/// The qpsolvers view of a problem in the `qp` format: a row with a
/// finite `lb == ub` is an equality (`A x = b`), every finite side of any
/// other row an inequality of `G x <= h` (`-a x <= -lb` for a lower side).
struct QpsolversForm {
    n: usize,
    p: Vec<f64>,
    q: Vec<f64>,
    /// `(row of the qp problem, sign, h)`: `sign * a_row x <= h`.
    g_rows: Vec<(usize, f64, f64)>,
    /// `(row of the qp problem, b)`.
    a_rows: Vec<(usize, f64)>,
    /// Box bounds (infinite entries as `+-inf`).
    lb: Option<Vec<f64>>,
    ub: Option<Vec<f64>>,
    /// The rows of the qp problem, row-major `m x n`.
    rows: Vec<f64>,
}

fn finite(v: f64) -> bool {
    v.abs() < INF
}

impl QpsolversForm {
    fn new(d: &ProblemData) -> Self {
        let n = d.n;
        let mut g_rows = Vec::new();
        let mut a_rows = Vec::new();
        let mut rows = Vec::new();
        if let Some(c) = &d.constraints {
            rows = c.a.clone();
            for i in 0..c.m {
                let (l, u) = (c.lb[i], c.ub[i]);
                if finite(l) && l == u {
                    a_rows.push((i, l));
                    continue;
                }
                if finite(l) {
                    g_rows.push((i, -1.0, -l));
                }
                if finite(u) {
                    g_rows.push((i, 1.0, u));
                }
            }
        }
        let inf_of = |v: &Option<Vec<f64>>, s: f64| {
            v.as_ref().map(|b| {
                b.iter()
                    .map(|&x| if finite(x) { x } else { s * f64::INFINITY })
                    .collect::<Vec<f64>>()
            })
        };
        QpsolversForm {
            n,
            p: d.h.clone(),
            q: d.g.clone(),
            g_rows,
            a_rows,
            lb: inf_of(&d.x_lb, -1.0),
            ub: inf_of(&d.x_ub, 1.0),
            rows,
        }
    }

    fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let r = &self.rows[i * self.n..(i + 1) * self.n];
        r.iter().zip(x).map(|(a, b)| a * b).sum()
    }

    fn px(&self, x: &[f64]) -> Vec<f64> {
        (0..self.n)
            .map(|i| {
                self.p[i * self.n..(i + 1) * self.n]
                    .iter()
                    .zip(x)
                    .map(|(a, b)| a * b)
                    .sum()
            })
            .collect()
    }
}

/// qpsolvers' multipliers from the solver's working set
/// (`H x + g = sum_i multiplier_i a_i`): `z` per `g_rows` entry, `y` per
/// `a_rows` entry, `z_box` per variable; zero for rows not listed.
struct Duals {
    z: Vec<f64>,
    y: Vec<f64>,
    z_box: Vec<f64>,
}

fn duals(f: &QpsolversForm, m: usize, active: &[(usize, Side, f64)]) -> Duals {
    let mut d = Duals {
        z: vec![0.0; f.g_rows.len()],
        y: vec![0.0; f.a_rows.len()],
        z_box: vec![0.0; f.n],
    };
    for &(row, side, lam) in active {
        if row >= m {
            d.z_box[row - m] = -lam;
            continue;
        }
        if let Some(k) = f.a_rows.iter().position(|&(i, _)| i == row) {
            d.y[k] = -lam;
            continue;
        }
        // The G row of the side held (`sign * a x <= h`): z = -sign * lam.
        let want = if side == Side::Lower { -1.0 } else { 1.0 };
        let k = f
            .g_rows
            .iter()
            .position(|&(i, s, _)| i == row && s == want)
            .or_else(|| f.g_rows.iter().position(|&(i, _, _)| i == row))
            .unwrap_or_else(|| panic!("active row {row} is not a constraint"));
        d.z[k] = -f.g_rows[k].1 * lam;
    }
    d
}

/// `Solution.primal_residual()`: max(0, max(G x - h), max|A x - b|,
/// max(lb - x), max(x - ub)).
fn primal_residual(f: &QpsolversForm, x: &[f64]) -> f64 {
    let mut r: f64 = 0.0;
    for &(i, s, h) in &f.g_rows {
        r = r.max(s * f.row_dot(i, x) - h);
    }
    for &(i, b) in &f.a_rows {
        r = r.max((f.row_dot(i, x) - b).abs());
    }
    if let Some(lb) = &f.lb {
        for (l, xi) in lb.iter().zip(x) {
            r = r.max(l - xi);
        }
    }
    if let Some(ub) = &f.ub {
        for (u, xi) in ub.iter().zip(x) {
            r = r.max(xi - u);
        }
    }
    r
}

/// `Solution.dual_residual()`: ||P x + q + G'z + A'y + z_box||_inf.
fn dual_residual(f: &QpsolversForm, x: &[f64], d: &Duals) -> f64 {
    let mut v = f.px(x);
    for (vi, qi) in v.iter_mut().zip(&f.q) {
        *vi += qi;
    }
    for (k, &(i, s, _)) in f.g_rows.iter().enumerate() {
        let row = &f.rows[i * f.n..(i + 1) * f.n];
        for (vj, aj) in v.iter_mut().zip(row) {
            *vj += s * aj * d.z[k];
        }
    }
    for (k, &(i, _)) in f.a_rows.iter().enumerate() {
        let row = &f.rows[i * f.n..(i + 1) * f.n];
        for (vj, aj) in v.iter_mut().zip(row) {
            *vj += aj * d.y[k];
        }
    }
    if f.lb.is_some() || f.ub.is_some() {
        for (vj, zj) in v.iter_mut().zip(&d.z_box) {
            *vj += zj;
        }
    }
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// `Solution.duality_gap()`: |x'Px + q'x + b'y + h'z + lb'z_box^- +
/// ub'z_box^+| over the finite bounds (the sign of `z_box`, not the side
/// held, picks the bound, as in qpsolvers).
fn duality_gap(f: &QpsolversForm, x: &[f64], d: &Duals) -> f64 {
    let xpx: f64 = f.px(x).iter().zip(x).map(|(a, b)| a * b).sum();
    let qx: f64 = f.q.iter().zip(x).map(|(a, b)| a * b).sum();
    let hz: f64 = f.g_rows.iter().zip(&d.z).map(|(&(_, _, h), z)| h * z).sum();
    let by: f64 = f.a_rows.iter().zip(&d.y).map(|(&(_, b), y)| b * y).sum();
    let mut box_term = 0.0;
    if let Some(lb) = &f.lb {
        for (l, z) in lb.iter().zip(&d.z_box) {
            if *l != f64::NEG_INFINITY {
                box_term += l * z.min(0.0);
            }
        }
    }
    if let Some(ub) = &f.ub {
        for (u, z) in ub.iter().zip(&d.z_box) {
            if *u != f64::INFINITY {
                box_term += u * z.max(0.0);
            }
        }
    }
    (xpx + qx + hz + by + box_term).abs()
}

/// The Clarabel reference objective of a fixture.
fn reference_objective(name: &str) -> f64 {
    let path = data_dir().join(format!("{name}.ref.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let v: serde_json::Value = serde_json::from_str(&text).expect("reference JSON");
    v["objective"].as_f64().expect("reference objective")
}

/// Read, solve, judge one fixture; `Err` with every check that failed.
fn judge(name: &str) -> Result<(), String> {
    let path = data_dir().join(format!("{name}.json"));
    let data = read_problem(&path)?;
    let form = QpsolversForm::new(&data);
    let n = data.n;
    let h = RowMatrix::from_row_major(n, n, data.h.clone()).map_err(|_| "H: wrong dimension")?;
    let mut qp = QpProblem::new(h, data.g.clone()).map_err(|e| format!("{name}: {e}"))?;
    let m = match &data.constraints {
        Some(Constraints { m, a, lb, ub }) => {
            let a =
                RowMatrix::from_row_major(*m, n, a.clone()).map_err(|_| "A: wrong dimension")?;
            qp = qp
                .with_constraints(a, lb.clone(), ub.clone())
                .map_err(|e| format!("{name}: {e}"))?;
            *m
        }
        None => 0,
    };
    qp = qp
        .with_bounds(data.x_lb.clone(), data.x_ub.clone())
        .map_err(|e| format!("{name}: {e}"))?;
    let mut solver =
        QpSolver::new(&qp, BackendKind::default()).map_err(|e| format!("{name}: {e}"))?;
    solver.settings.mode = Mode::Exact;
    let sol = solver.solve();
    if sol.status != Status::Optimal {
        return Err(format!("{name}: status {:?}, expected Optimal", sol.status));
    }
    let x = sol.x.clone();
    let active: Vec<(usize, Side, f64)> = sol
        .active
        .iter()
        .map(|a| (a.row, a.side, a.multiplier))
        .collect();
    let d = duals(&form, m, &active);
    let rp = primal_residual(&form, &x);
    let rd = dual_residual(&form, &x, &d);
    let rg = duality_gap(&form, &x, &d);
    let obj = sol.objective;
    let reference = reference_objective(name);
    let mut bad = Vec::new();
    for (what, v) in [
        ("primal residual", rp),
        ("dual residual", rd),
        ("duality gap", rg),
    ] {
        if !(v <= TOL) {
            bad.push(format!("{what} {v:.2e} > {TOL:e}"));
        }
    }
    if !((obj - reference).abs() <= OBJ_RTOL * reference.abs().max(1.0)) {
        bad.push(format!("objective {obj:.17e} vs Clarabel {reference:.17e}"));
    }
    if bad.is_empty() {
        Ok(())
    } else {
        Err(format!("{name}: {}", bad.join("; ")))
    }
}

macro_rules! fixture_tests {
    ($($test:ident => $name:literal),* $(,)?) => {
        $(
            #[test]
            fn $test() {
                if let Err(msg) = judge($name) {
                    panic!("{msg}");
                }
            }
        )*
    };
}

fixture_tests! {
    lipmwalk10_zero_rows => "LIPMWALK10",
    lipmwalk12_zero_rows => "LIPMWALK12",
    whlipbal0 => "WHLIPBAL0",
    whlipbal29 => "WHLIPBAL29",
    quadcmpc3_semidefinite => "QUADCMPC3",
}

/// Every `NAME.json` of the folder has its test above and a reference.
#[test]
fn every_fixture_is_tested() {
    let mut found: Vec<String> = std::fs::read_dir(data_dir())
        .expect("fixture folder")
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|f| f.ends_with(".json") && !f.ends_with(".ref.json"))
        .map(|f| f.trim_end_matches(".json").to_string())
        .collect();
    found.sort();
    let mut listed: Vec<String> = FIXTURES.iter().map(|s| s.to_string()).collect();
    listed.sort();
    assert_eq!(found, listed, "fixtures on disk vs FIXTURES");
    for name in FIXTURES {
        assert!(
            data_dir().join(format!("{name}.ref.json")).is_file(),
            "{name}: no reference"
        );
    }
}

/// The residual helpers on a hand-solved problem, in qpsolvers' signs.
#[test]
fn residual_helpers_by_hand() {
    // min 1/2 (x0^2 + x1^2) - x0 - x1  s.t.  x0 + x1 <= 1,  0 <= x0 = x1.
    // Optimum x = (1/2, 1/2), H x + g = (-1/2, -1/2) = lam (1, 1), lam = -1/2
    // (upper side), qpsolvers z = 1/2 >= 0.
    let text = br#"{"H": [[1, 0], [0, 1]], "g": [-1, -1],
        "A": [[1, 1], [1, -1]], "lb": [null, 0], "ub": [1, 0]}"#;
    let data = qp_core::format::parse_problem(text, "hand").unwrap();
    let f = QpsolversForm::new(&data);
    assert_eq!(f.g_rows.len(), 1);
    assert_eq!(f.a_rows.len(), 1);
    let x = [0.5, 0.5];
    let d = duals(&f, 2, &[(0, Side::Upper, -0.5), (1, Side::Equal, 0.0)]);
    assert_eq!(d.z, vec![0.5]);
    assert_eq!(primal_residual(&f, &x), 0.0);
    assert_eq!(dual_residual(&f, &x, &d), 0.0);
    // x'Px + q'x + h'z = 1/2 - 1 + 1/2 = 0.
    assert_eq!(duality_gap(&f, &x, &d), 0.0);
    // A wrong multiplier shows in the dual residual, a violation in the primal.
    let d_bad = duals(&f, 2, &[(0, Side::Upper, -0.25)]);
    assert!((dual_residual(&f, &x, &d_bad) - 0.25).abs() < 1e-15);
    assert!((primal_residual(&f, &[0.75, 0.75]) - 0.5).abs() < 1e-15);
}

#[test]
fn the_helpers_agree_with_clarabel_reference_residuals() {
    // Clarabel's x: the primal residual qpsolvers reported (stored in the
    // reference) recomputed by the helper, and the stored objective.
    for name in FIXTURES {
        let data = read_problem(&data_dir().join(format!("{name}.json"))).unwrap();
        let f = QpsolversForm::new(&data);
        let text = std::fs::read_to_string(data_dir().join(format!("{name}.ref.json"))).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let x: Vec<f64> = v["x"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e.as_f64().unwrap())
            .collect();
        let stored = v["primal_residual"].as_f64().unwrap();
        let ours = primal_residual(&f, &x);
        assert!(
            (ours - stored).abs() <= 1e-12 * (1.0 + stored.abs()),
            "{name}: primal residual {ours:e} vs qpsolvers' {stored:e}"
        );
        let obj: f64 = 0.5 * f.px(&x).iter().zip(&x).map(|(a, b)| a * b).sum::<f64>()
            + f.q.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>();
        let reference = v["objective"].as_f64().unwrap();
        assert!((obj - reference).abs() <= 1e-9 * reference.abs().max(1.0));
    }
}
