//! Shared pieces of the benchmarks: seeded random dense QPs, the sequences
//! of linear costs that warm starts run over, clarabel on the same
//! problems, and the walking QP sequences and horizon scaling ([`walking`]). Used by the criterion benches (`benches/`) and by the
//! `bench-table` command.

#![warn(missing_docs)]

pub mod walking;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use qp_core::{BackendKind, Mode, QpProblem, QpSolver, RowMatrix, Side, Status};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Problem sizes of the dense benches: n in {20, 50, 150}, m in {n, 2n}.
pub const SIZES: [(usize, usize); 6] = [
    (20, 20),
    (20, 40),
    (50, 50),
    (50, 100),
    (150, 150),
    (150, 300),
];

/// The backends, with their names.
pub const BACKENDS: [BackendKind; 3] = [
    BackendKind::Cholesky,
    BackendKind::GramSchmidt,
    BackendKind::Gram,
];

/// Mode name (`exact`, `add-only`).
pub fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Exact => "exact",
        Mode::AddOnly => "add-only",
    }
}

/// A seeded random dense QP: `H = B B'/n + 0.1 I`, rows of `A` in
/// `[-1, 1]`, bounds around a random point (a tenth equalities, the rest
/// one- and two-sided), `g` large enough that the unconstrained minimiser
/// is infeasible and about a fifth to a half of the rows end up active.
pub fn random_qp(seed: u64, n: usize, m: usize) -> QpProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let b: Vec<f64> = (0..n * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..n).map(|k| b[i * n + k] * b[j * n + k]).sum::<f64>() / n as f64;
            h[i * n + j] = s + if i == j { 0.1 } else { 0.0 };
            h[j * n + i] = h[i * n + j];
        }
    }
    let g: Vec<f64> = (0..n).map(|_| rng.gen_range(-3.0..3.0)).collect();
    let a: Vec<f64> = (0..m * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let xf: Vec<f64> = (0..n).map(|_| rng.gen_range(-0.3..0.3)).collect();
    let mut lb = vec![f64::NEG_INFINITY; m];
    let mut ub = vec![f64::INFINITY; m];
    for i in 0..m {
        let ax: f64 = (0..n).map(|j| a[i * n + j] * xf[j]).sum();
        match rng.gen_range(0..10) {
            0 => {
                lb[i] = ax;
                ub[i] = ax;
            }
            1..=3 => lb[i] = ax - rng.gen_range(0.0..1.0),
            4..=6 => ub[i] = ax + rng.gen_range(0.0..1.0),
            _ => {
                lb[i] = ax - rng.gen_range(0.0..1.0);
                ub[i] = ax + rng.gen_range(0.0..1.0);
            }
        }
    }
    QpProblem::new(RowMatrix::from_row_major(n, n, h).expect("n x n"), g)
        .expect("symmetric")
        .with_constraints(RowMatrix::from_row_major(m, n, a).expect("m x n"), lb, ub)
        .expect("valid bounds")
}

/// `k` linear costs near the problem's `g` (each step moves `g` by a few
/// percent), as in a receding-horizon loop: only `g` changes.
pub fn cost_sequence(qp: &QpProblem, seed: u64, k: usize) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = qp.g().to_vec();
    let scale = g.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    (0..k)
        .map(|_| {
            for gi in g.iter_mut() {
                *gi += 0.05 * scale * rng.gen_range(-1.0..1.0);
            }
            g.clone()
        })
        .collect()
}

/// A qp-core solver that runs a cost sequence cold or warm.
pub struct Runner {
    /// The solver.
    pub solver: QpSolver,
    warm: Vec<(usize, Side)>,
    x: Vec<f64>,
    have_start: bool,
}

impl Runner {
    /// Set up `qp` for `kind` in `mode`.
    pub fn new(qp: &QpProblem, kind: BackendKind, mode: Mode) -> Runner {
        let mut solver = QpSolver::new(qp, kind).expect("positive definite");
        solver.settings.mode = mode;
        let rows = solver.num_rows();
        Runner {
            solver,
            warm: Vec::with_capacity(rows),
            x: Vec::with_capacity(qp.n()),
            have_start: false,
        }
    }

    /// Solve for cost `g` from scratch (phase 1 as needed); iterations, phase 1's
    /// included.
    pub fn cold(&mut self, g: &[f64]) -> usize {
        self.solver.set_linear_cost(g).expect("finite g");
        let s = self.solver.solve();
        assert_ne!(s.status, Status::Infeasible);
        s.iterations + s.phase1_iterations
    }

    /// Solve for cost `g` from the previous answer's point and working set
    /// (wrong-sign rows dropped); cold the first time. Iterations.
    pub fn warm(&mut self, g: &[f64]) -> usize {
        if !self.have_start {
            let it = self.cold(g);
            self.remember();
            return it;
        }
        self.solver.set_linear_cost(g).expect("finite g");
        let it = self
            .solver
            .solve_warm(&self.x, &self.warm)
            .expect("the previous answer is feasible")
            .iterations;
        self.remember();
        it
    }

    fn remember(&mut self) {
        let sol = self.solver.solution();
        sol.warm_start_set_into(1e-9, &mut self.warm);
        self.x.clear();
        self.x.extend_from_slice(&sol.x);
        self.have_start = true;
    }

    /// The last objective.
    pub fn objective(&self) -> f64 {
        self.solver.solution().objective
    }
}

/// The same QP for clarabel: `P` (upper triangle of `H`), `A x + s = b`
/// with `s` in the zero cone for equalities and the non-negative cone for
/// each finite side of every other row.
pub struct ClarabelQp {
    p: CscMatrix<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

impl ClarabelQp {
    /// Translate `qp` (rows of `A` only: the benches have no simple bounds).
    pub fn new(qp: &QpProblem) -> ClarabelQp {
        let n = qp.n();
        let h = qp.h();
        let mut colptr = vec![0];
        let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
        for j in 0..n {
            for i in 0..=j {
                let v = h.row(i)[j];
                if v != 0.0 {
                    rowval.push(i);
                    nzval.push(v);
                }
            }
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(n, n, colptr, rowval, nzval);
        // Rows: equalities first (zero cone), then inequalities (>= 0).
        let mut rows: Vec<(Vec<f64>, f64)> = Vec::new();
        let mut neq = 0;
        for i in 0..qp.m() {
            let (lo, hi) = (qp.lb()[i], qp.ub()[i]);
            if lo == hi {
                rows.push((qp.a().row(i).to_vec(), hi));
                neq += 1;
            }
        }
        for i in 0..qp.m() {
            let (lo, hi) = (qp.lb()[i], qp.ub()[i]);
            if lo == hi {
                continue;
            }
            if hi.is_finite() {
                rows.push((qp.a().row(i).to_vec(), hi));
            }
            if lo.is_finite() {
                rows.push((qp.a().row(i).iter().map(|x| -x).collect(), -lo));
            }
        }
        let mrows = rows.len();
        let mut colptr = vec![0];
        let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
        for j in 0..n {
            for (i, (r, _)) in rows.iter().enumerate() {
                if r[j] != 0.0 {
                    rowval.push(i);
                    nzval.push(r[j]);
                }
            }
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(mrows, n, colptr, rowval, nzval);
        let b = rows.iter().map(|r| r.1).collect();
        let mut cones = Vec::new();
        if neq > 0 {
            cones.push(SupportedConeT::ZeroConeT(neq));
        }
        if mrows > neq {
            cones.push(SupportedConeT::NonnegativeConeT(mrows - neq));
        }
        ClarabelQp { p, a, b, cones }
    }

    /// Set up and solve for cost `g` (clarabel has no warm start: every
    /// solve is cold, its setup included). Objective and iterations.
    pub fn solve(&self, g: &[f64]) -> (f64, u32) {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .build()
            .expect("valid settings");
        let mut s = DefaultSolver::new(&self.p, g, &self.a, &self.b, &self.cones, settings)
            .expect("valid problem");
        s.solve();
        assert!(
            matches!(
                s.solution.status,
                SolverStatus::Solved | SolverStatus::AlmostSolved
            ),
            "clarabel: {:?}",
            s.solution.status
        );
        (s.solution.obj_val, s.solution.iterations)
    }
}

/// Per-call times of `f(k)` for `k` in `0..calls`, after `warmup` untimed
/// calls, in seconds.
pub fn time_calls(calls: usize, warmup: usize, mut f: impl FnMut(usize)) -> Vec<f64> {
    for k in 0..warmup {
        f(k);
    }
    (0..calls)
        .map(|k| {
            let t = Instant::now();
            f(k);
            t.elapsed().as_secs_f64()
        })
        .collect()
}

/// Median of `v` (sorted copy).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    if s.is_empty() {
        return f64::NAN;
    }
    let k = s.len() / 2;
    if s.len() % 2 == 1 {
        s[k]
    } else {
        0.5 * (s[k - 1] + s[k])
    }
}

/// `nproc`, the CPU model from `/proc/cpuinfo`, and the date (UTC) as
/// `YYYY-MM-DD`.
pub fn machine() -> (usize, String, String) {
    let nproc = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".to_string());
    let days = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() / 86_400) as i64;
    (nproc, cpu, civil_date(days))
}

/// Days since 1970-01-01 to `YYYY-MM-DD` (proleptic Gregorian).
pub fn civil_date(days: i64) -> String {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_date_known_days() {
        assert_eq!(civil_date(0), "1970-01-01");
        assert_eq!(civil_date(19_723), "2024-01-01");
        assert_eq!(civil_date(11_016), "2000-02-29");
    }

    #[test]
    fn backends_match_clarabel_on_a_bench_problem() {
        let qp = random_qp(3, 20, 40);
        let costs = cost_sequence(&qp, 4, 3);
        let reference = ClarabelQp::new(&qp);
        for kind in BACKENDS {
            let mut r = Runner::new(&qp, kind, Mode::Exact);
            for g in &costs {
                r.warm(g);
                let (obj, _) = reference.solve(g);
                let rel = (r.objective() - obj).abs() / (1.0 + obj.abs());
                assert!(rel < 1e-6, "{kind:?}: {} vs clarabel {obj}", r.objective());
            }
        }
    }

    #[test]
    fn bench_problems_need_work() {
        let qp = random_qp(1, 50, 100);
        let mut r = Runner::new(&qp, BackendKind::Cholesky, Mode::Exact);
        let it = r.cold(qp.g());
        let s = r.solver.solution();
        assert!(
            it >= 10,
            "cold solve took only {it} iterations: {:?} p1 {} active {}",
            s.status,
            s.phase1_iterations,
            s.active.len()
        );
        let active = r.solver.solution().active.len();
        assert!((5..=50).contains(&active), "{active} active rows");
    }
}
