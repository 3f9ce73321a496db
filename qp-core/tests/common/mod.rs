//! Shared helpers of the qp-core verification tests: seeded random problems,
//! the clarabel reference solve, KKT residuals in the QP's own numbering and
//! a small dense linear solver.
//!
//! Sign convention checked everywhere (algorithm.md): `H x + g = sum_i
//! lam_i c_i` over the working rows `c_i` (rows of `A`, then unit rows of the
//! simple bounds), `lam_i >= 0` at a lower bound, `<= 0` at an upper bound,
//! free for an equality.

#![allow(dead_code)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};
use qp_core::{BackendKind, QpProblem, QpSolver, RowMatrix, Settings, Side, Solution};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The three backends a [`QpSolver`] offers.
pub const BACKENDS: [BackendKind; 3] = [
    BackendKind::Cholesky,
    BackendKind::GramSchmidt,
    BackendKind::Gram,
];

/// The seeded generator used by every test.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A standard normal sample (Box-Muller).
pub fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// A row-major matrix from nested rows.
pub fn mat(rows: &[&[f64]]) -> RowMatrix {
    let r = rows.len();
    let c = if r == 0 { 0 } else { rows[0].len() };
    let data: Vec<f64> = rows.iter().flat_map(|x| x.iter().copied()).collect();
    RowMatrix::from_row_major(r, c, data).expect("rectangular")
}

/// The `n x n` identity.
pub fn identity(n: usize) -> RowMatrix {
    let mut h = RowMatrix::zeros(n, n);
    for i in 0..n {
        h.row_mut(i)[i] = 1.0;
    }
    h
}

/// An `r x c` matrix of standard normal entries.
pub fn random_matrix(rng: &mut ChaCha8Rng, r: usize, c: usize) -> RowMatrix {
    let data = (0..r * c).map(|_| normal(rng)).collect();
    RowMatrix::from_row_major(r, c, data).expect("sized")
}

/// A random orthogonal `n x n` matrix (Gram-Schmidt on a normal matrix),
/// row-major.
pub fn random_orthogonal(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let mut q = vec![0.0; n * n];
    for j in 0..n {
        // column j stored as row j of qt
        let mut v: Vec<f64> = (0..n).map(|_| normal(rng)).collect();
        for _ in 0..2 {
            for k in 0..j {
                let qk = &q[k * n..(k + 1) * n];
                let c: f64 = qk.iter().zip(&v).map(|(a, b)| a * b).sum();
                for i in 0..n {
                    v[i] -= c * qk[i];
                }
            }
        }
        let nv = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        for i in 0..n {
            q[j * n + i] = v[i] / nv;
        }
    }
    q
}

/// A symmetric positive definite `n x n` matrix with eigenvalues spread
/// geometrically over `[1, cond]` (scaled by `scale`), random eigenvectors.
pub fn spd(rng: &mut ChaCha8Rng, n: usize, cond: f64, scale: f64) -> RowMatrix {
    let q = random_orthogonal(rng, n);
    let eig: Vec<f64> = (0..n)
        .map(|i| {
            let t = if n > 1 {
                i as f64 / (n - 1) as f64
            } else {
                0.0
            };
            scale * cond.powf(t)
        })
        .collect();
    let mut h = RowMatrix::zeros(n, n);
    for i in 0..n {
        for j in 0..=i {
            let mut v = 0.0;
            for k in 0..n {
                v += q[k * n + i] * eig[k] * q[k * n + j];
            }
            h.row_mut(i)[j] = v;
            h.row_mut(j)[i] = v;
        }
    }
    h
}

/// `y = A x`.
pub fn mul(a: &RowMatrix, x: &[f64]) -> Vec<f64> {
    (0..a.rows()).map(|i| dot(a.row(i), x)).collect()
}

/// `x . y`.
pub fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

/// Infinity norm.
pub fn norm_inf(x: &[f64]) -> f64 {
    x.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

/// Euclidean norm.
pub fn norm2(x: &[f64]) -> f64 {
    dot(x, x).sqrt()
}

/// A random LDP in constraint space, `min 1/2 ||v + p||^2` subject to
/// `lb <= M v <= ub`, with a feasible start `s0 = M v0` (`|v0_i| <= 0.2`)
/// far from the minimiser `-p` (`|p_i| <= p_max`); `c = -M p`. Rows by
/// `i % 3`: a lower bound, an upper bound, both, each within 0.5 of `s0`.
pub struct RandomLdp {
    pub m: RowMatrix,
    pub p: Vec<f64>,
    pub c: Vec<f64>,
    pub lb: Vec<f64>,
    pub ub: Vec<f64>,
    pub s0: Vec<f64>,
}

/// [`RandomLdp`] of `rows x n` from the seed.
pub fn random_ldp(seed: u64, rows: usize, n: usize, p_max: f64) -> RandomLdp {
    let mut rng = rng(seed);
    let data: Vec<f64> = (0..rows * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let m = RowMatrix::from_row_major(rows, n, data).unwrap();
    let v0: Vec<f64> = (0..n).map(|_| rng.gen_range(-0.2..0.2)).collect();
    let p: Vec<f64> = (0..n).map(|_| rng.gen_range(-p_max..p_max)).collect();
    let mut s0 = vec![0.0; rows];
    m.mul_vec(&v0, &mut s0);
    let mut c = vec![0.0; rows];
    m.mul_vec(&p, &mut c);
    c.iter_mut().for_each(|x| *x = -*x);
    let mut lb = vec![f64::NEG_INFINITY; rows];
    let mut ub = vec![f64::INFINITY; rows];
    for i in 0..rows {
        match i % 3 {
            0 => lb[i] = s0[i] - rng.gen_range(0.0..0.5),
            1 => ub[i] = s0[i] + rng.gen_range(0.0..0.5),
            _ => {
                lb[i] = s0[i] - rng.gen_range(0.0..0.5);
                ub[i] = s0[i] + rng.gen_range(0.0..0.5);
            }
        }
    }
    RandomLdp {
        m,
        p,
        c,
        lb,
        ub,
        s0,
    }
}

/// Solve the dense `n x n` system `a x = b` (row-major) by Gaussian
/// elimination with partial pivoting.
pub fn dense_solve(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = b.len();
    assert_eq!(a.len(), n * n);
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    for k in 0..n {
        let p = (k..n)
            .max_by(|&i, &j| a[i * n + k].abs().total_cmp(&a[j * n + k].abs()))
            .expect("non-empty");
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
            b.swap(k, p);
        }
        let piv = a[k * n + k];
        assert!(piv != 0.0, "singular system");
        for i in k + 1..n {
            let f = a[i * n + k] / piv;
            if f != 0.0 {
                for j in k..n {
                    a[i * n + j] -= f * a[k * n + j];
                }
                b[i] -= f * b[k];
            }
        }
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let mut v = b[i];
        for j in i + 1..n {
            v -= a[i * n + j] * x[j];
        }
        x[i] = v / a[i * n + i];
    }
    x
}

/// One constraint row of a QP in the output numbering of [`qp_core`]: rows
/// of `A` first, then the simple bounds (`m + j` for `x_j`).
#[derive(Debug, Clone)]
pub struct Row {
    /// The coefficients `c_i` (length `n`).
    pub c: Vec<f64>,
    /// Lower bound (`-inf` allowed).
    pub lb: f64,
    /// Upper bound (`+inf` allowed).
    pub ub: f64,
}

/// All rows of `qp` in the output numbering.
pub fn rows_of(qp: &QpProblem) -> Vec<Row> {
    let n = qp.n();
    let mut out = Vec::with_capacity(qp.m() + n);
    for i in 0..qp.m() {
        out.push(Row {
            c: qp.a().row(i).to_vec(),
            lb: qp.lb()[i],
            ub: qp.ub()[i],
        });
    }
    if qp.has_bounds() {
        let lo = qp.x_lb().expect("bounds");
        let hi = qp.x_ub().expect("bounds");
        for j in 0..n {
            let mut c = vec![0.0; n];
            c[j] = 1.0;
            out.push(Row {
                c,
                lb: lo[j],
                ub: hi[j],
            });
        }
    }
    out
}

/// Scale of a row's value at `x`: `1 + |bound| + ||c|| ||x||`.
fn row_scale(r: &Row, x: &[f64], bound: f64) -> f64 {
    1.0 + if bound.is_finite() { bound.abs() } else { 0.0 } + norm2(&r.c) * norm2(x)
}

/// Largest scaled violation of any row of `qp` at `x`.
pub fn max_violation(qp: &QpProblem, x: &[f64]) -> f64 {
    let mut worst = 0.0f64;
    for r in rows_of(qp) {
        let v = dot(&r.c, x);
        if r.lb.is_finite() {
            worst = worst.max((r.lb - v) / row_scale(&r, x, r.lb));
        }
        if r.ub.is_finite() {
            worst = worst.max((v - r.ub) / row_scale(&r, x, r.ub));
        }
    }
    worst
}

/// KKT residuals of a solution, each scaled (see the field docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kkt {
    /// `||H x + g - sum lam_i c_i||_inf / s`, with
    /// `s = 1 + ||H x||_inf + ||g||_inf + max_i |lam_i| ||c_i||_inf`.
    pub stationarity: f64,
    /// Largest scaled row violation ([`max_violation`]).
    pub primal: f64,
    /// Largest scaled distance of a working row from the bound of its side.
    pub complementarity: f64,
    /// Largest wrongly signed `|lam_i| ||c_i||_inf / s`.
    pub sign: f64,
    /// Whether every side is consistent (`Equal` exactly for `lb == ub`, no
    /// side held at an infinite bound, no row listed twice).
    pub sides_ok: bool,
}

impl Kkt {
    /// The largest of the four residuals.
    pub fn max(&self) -> f64 {
        self.stationarity
            .max(self.primal)
            .max(self.complementarity)
            .max(self.sign)
    }
}

/// KKT residuals of `sol` for `qp` (the working set with its multipliers is
/// the whole dual: rows not listed have multiplier 0).
pub fn kkt(qp: &QpProblem, sol: &Solution) -> Kkt {
    let x = &sol.x;
    let n = qp.n();
    let rows = rows_of(qp);
    let hx = mul(qp.h(), x);
    let mut r: Vec<f64> = hx.iter().zip(qp.g()).map(|(a, b)| a + b).collect();
    let mut lam_scale = 0.0f64;
    let mut complementarity = 0.0f64;
    let mut sides_ok = true;
    let mut seen = vec![false; rows.len()];
    for a in &sol.active {
        if a.row >= rows.len() || seen[a.row] {
            sides_ok = false;
            continue;
        }
        seen[a.row] = true;
        let row = &rows[a.row];
        for j in 0..n {
            r[j] -= a.multiplier * row.c[j];
        }
        lam_scale = lam_scale.max(a.multiplier.abs() * norm_inf(&row.c));
        let b = match a.side {
            Side::Lower => row.lb,
            Side::Upper => row.ub,
            Side::Equal => {
                if row.lb != row.ub {
                    sides_ok = false;
                }
                row.lb
            }
        };
        if !b.is_finite() || (a.side != Side::Equal && row.lb == row.ub) {
            sides_ok = false;
            continue;
        }
        let gap = (dot(&row.c, x) - b).abs() / row_scale(row, x, b);
        complementarity = complementarity.max(gap);
    }
    let s = 1.0 + norm_inf(&hx) + norm_inf(qp.g()) + lam_scale;
    let mut sign = 0.0f64;
    for a in &sol.active {
        if a.row >= rows.len() {
            continue;
        }
        let c = norm_inf(&rows[a.row].c);
        let wrong = match a.side {
            Side::Lower => (-a.multiplier).max(0.0),
            Side::Upper => a.multiplier.max(0.0),
            Side::Equal => 0.0,
        };
        sign = sign.max(wrong * c / s);
    }
    Kkt {
        stationarity: norm_inf(&r) / s,
        primal: max_violation(qp, x).max(0.0),
        complementarity,
        sign,
        sides_ok,
    }
}

/// What a Farkas certificate (`Solution::certificate`) shows on the rows
/// of `qp` as given: `||sum_i y_i c_i||_inf`, `sum_i y_i b_i` (`b_i` the
/// lower bound where `y_i > 0`, the upper where `y_i < 0`) and the scale
/// `sum_i |y_i| (1 + |b_i|) max(1, ||c_i||_inf)` to judge both by. Panics
/// on a certificate row that does not exist or a weight on an infinite
/// bound.
#[derive(Debug, Clone, Copy)]
pub struct Farkas {
    pub r_norm: f64,
    pub lsum: f64,
    pub scale: f64,
}

pub fn farkas(qp: &QpProblem, sol: &Solution, what: &str) -> Farkas {
    let rows = rows_of(qp);
    let mut r = vec![0.0; qp.n()];
    let (mut lsum, mut scale) = (0.0, 0.0);
    for &(i, y) in &sol.certificate {
        assert!(
            i < rows.len(),
            "{what}: certificate row {i} of {}",
            rows.len()
        );
        let row = &rows[i];
        for (rj, cj) in r.iter_mut().zip(&row.c) {
            *rj += y * cj;
        }
        let b = if y > 0.0 { row.lb } else { row.ub };
        assert!(
            b.is_finite(),
            "{what}: weight {y} on an infinite side of row {i}"
        );
        lsum += y * b;
        scale += y.abs() * (1.0 + b.abs()) * norm_inf(&row.c).max(1.0);
    }
    Farkas {
        r_norm: norm_inf(&r),
        lsum,
        scale,
    }
}

/// Panic with a description unless `sol` is a KKT point of `qp` at `tol`.
pub fn assert_kkt(qp: &QpProblem, sol: &Solution, tol: f64, what: &str) {
    let k = kkt(qp, sol);
    assert!(
        k.max() <= tol && k.sides_ok && sol.x.iter().all(|v| v.is_finite()),
        "{what}: not a KKT point at tol {tol:e}: {k:?}\nsolution: {sol:?}"
    );
}

/// The clarabel answer in our conventions.
#[derive(Debug, Clone)]
pub struct Reference {
    /// Clarabel's status.
    pub status: SolverStatus,
    /// Its point.
    pub x: Vec<f64>,
    /// Its primal objective `1/2 x'Hx + g'x`.
    pub objective: f64,
    /// Multiplier per output row, in our convention (`H x + g = sum lam_i
    /// c_i`, `>= 0` at a lower bound).
    pub multipliers: Vec<f64>,
}

impl Reference {
    /// Solved (or solved to reduced accuracy).
    pub fn solved(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
    }

    /// Proven primal infeasible (or to reduced accuracy).
    pub fn infeasible(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
        )
    }
}

/// Where an output row went in clarabel's stacked `A`.
enum Placed {
    Eq(usize),
    Ineq {
        upper: Option<usize>,
        lower: Option<usize>,
    },
}

/// Solve `qp` with clarabel: `P` = upper triangle of `H`, `q = g`, rows
/// stacked as `A x + s = b` with a zero cone for the equalities and the
/// nonnegative orthant for `c x <= ub` and `-c x <= -lb`.
pub fn clarabel_solve(qp: &QpProblem) -> Reference {
    clarabel_solve_with(
        qp,
        DefaultSettings {
            verbose: false,
            max_iter: 400,
            tol_gap_abs: 1e-10,
            tol_gap_rel: 1e-10,
            tol_feas: 1e-10,
            tol_ktratio: 1e-8,
            presolve_enable: false,
            ..DefaultSettings::default()
        },
    )
}

/// The second reference, for a QP on which [`clarabel_solve`] stops short
/// (`InsufficientProgress` on small semidefinite problems): clarabel again
/// without equilibration, with more iterations and tolerances of `1e-9`.
pub fn clarabel_solve_second(qp: &QpProblem) -> Reference {
    clarabel_solve_with(
        qp,
        DefaultSettings {
            verbose: false,
            max_iter: 2000,
            tol_gap_abs: 1e-9,
            tol_gap_rel: 1e-9,
            tol_feas: 1e-9,
            equilibrate_enable: false,
            presolve_enable: false,
            ..DefaultSettings::default()
        },
    )
}

/// [`clarabel_solve`] with the given settings.
pub fn clarabel_solve_with(qp: &QpProblem, settings: DefaultSettings<f64>) -> Reference {
    let n = qp.n();
    let rows = rows_of(qp);
    // P: upper triangle, column by column.
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..=j {
            let v = qp.h().row(i)[j];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(n, n, colptr, rowval, nzval);
    // Stacked rows: equalities first, then one-sided parts.
    let mut stacked: Vec<(Vec<f64>, f64)> = Vec::new();
    let mut placed = Vec::with_capacity(rows.len());
    for r in &rows {
        if r.lb == r.ub {
            placed.push(Placed::Eq(stacked.len()));
            stacked.push((r.c.clone(), r.lb));
        } else {
            placed.push(Placed::Ineq {
                upper: None,
                lower: None,
            });
        }
    }
    let n_eq = stacked.len();
    for (r, pl) in rows.iter().zip(placed.iter_mut()) {
        if let Placed::Ineq { upper, lower } = pl {
            if r.ub.is_finite() {
                *upper = Some(stacked.len());
                stacked.push((r.c.clone(), r.ub));
            }
            if r.lb.is_finite() {
                *lower = Some(stacked.len());
                stacked.push((r.c.iter().map(|v| -v).collect(), -r.lb));
            }
        }
    }
    let ms = stacked.len();
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for j in 0..n {
        for (i, (c, _)) in stacked.iter().enumerate() {
            if c[j] != 0.0 {
                rowval.push(i);
                nzval.push(c[j]);
            }
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(ms, n, colptr, rowval, nzval);
    let b: Vec<f64> = stacked.iter().map(|(_, b)| *b).collect();
    let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
    if n_eq > 0 {
        cones.push(ZeroConeT(n_eq));
    }
    if ms > n_eq {
        cones.push(NonnegativeConeT(ms - n_eq));
    }
    let mut solver =
        DefaultSolver::new(&p, qp.g(), &a, &b, &cones, settings).expect("clarabel setup");
    solver.solve();
    let sol = &solver.solution;
    // P x + q + A' z = 0  =>  H x + g = -A' z: an equality or upper part
    // contributes -z c, a lower part (row -c) contributes +z c.
    let multipliers = placed
        .iter()
        .map(|pl| match *pl {
            Placed::Eq(k) => -sol.z[k],
            Placed::Ineq { upper, lower } => {
                lower.map_or(0.0, |k| sol.z[k]) - upper.map_or(0.0, |k| sol.z[k])
            }
        })
        .collect();
    Reference {
        status: sol.status,
        x: sol.x.clone(),
        objective: qp.objective(&sol.x),
        multipliers,
    }
}

/// Objective tolerance: `rel * (1 + |f_ref|)`.
pub fn obj_tol(f_ref: f64, rel: f64) -> f64 {
    rel * (1.0 + f_ref.abs())
}

/// A solver for `qp` with `kind` and `settings`, solved cold; the answer
/// is cloned out.
pub fn solve_with(qp: &QpProblem, kind: BackendKind, settings: Settings) -> Solution {
    let mut s = QpSolver::new(qp, kind).expect("setup");
    s.settings = settings;
    s.solve().clone()
}

/// Cold exact solve with default settings.
pub fn solve(qp: &QpProblem, kind: BackendKind) -> Solution {
    solve_with(qp, kind, Settings::default())
}

/// Options of [`random_feasible`].
#[derive(Debug, Clone, Copy)]
pub struct GenOptions {
    /// Variables.
    pub n: usize,
    /// Rows of `A`.
    pub m: usize,
    /// Probability that a row is an equality (at most `n - 1` independent
    /// equalities are made).
    pub p_eq: f64,
    /// Probability that a row is a multiple of an earlier row.
    pub p_dup: f64,
    /// Probability that a row is a combination of two earlier rows.
    pub p_dep: f64,
    /// Probability that a row is zero.
    pub p_zero: f64,
    /// Probability that a finite bound passes exactly through `A x_feas`.
    pub p_tight: f64,
    /// Add simple bounds on `x`.
    pub bounds: bool,
    /// Condition number of `H`.
    pub cond: f64,
    /// How far the unconstrained minimiser is pushed away from `x_feas`.
    pub push: f64,
}

impl GenOptions {
    /// Plain options: no equalities, duplicates or zero rows.
    pub fn plain(n: usize, m: usize) -> Self {
        GenOptions {
            n,
            m,
            p_eq: 0.0,
            p_dup: 0.0,
            p_dep: 0.0,
            p_zero: 0.0,
            p_tight: 0.0,
            bounds: false,
            cond: 10.0,
            push: 3.0,
        }
    }
}

/// A random QP feasible by construction: a point `x_feas` is drawn and every
/// bound is placed around `A x_feas`. Returns the problem and `x_feas`.
pub fn random_feasible(rng: &mut ChaCha8Rng, o: &GenOptions) -> (QpProblem, Vec<f64>) {
    let n = o.n;
    let h = spd(rng, n, o.cond, 1.0);
    let x_feas: Vec<f64> = (0..n).map(|_| normal(rng)).collect();
    // g = -H x_target with x_target away from x_feas: rows will be active.
    let target: Vec<f64> = x_feas.iter().map(|x| x + o.push * normal(rng)).collect();
    let g: Vec<f64> = mul(&h, &target).iter().map(|v| -v).collect();
    let mut a = RowMatrix::zeros(o.m, n);
    let mut eq_rows = 0usize;
    let mut lb = vec![f64::NEG_INFINITY; o.m];
    let mut ub = vec![f64::INFINITY; o.m];
    for i in 0..o.m {
        let u: f64 = rng.gen();
        let mut derived = false;
        if i > 0 && u < o.p_dup {
            let k = rng.gen_range(0..i);
            let s = [1.0, -1.0, 2.5, -0.3][rng.gen_range(0..4)];
            let src: Vec<f64> = a.row(k).iter().map(|v| s * v).collect();
            a.row_mut(i).copy_from_slice(&src);
            derived = true;
        } else if i > 1 && u < o.p_dup + o.p_dep {
            let k1 = rng.gen_range(0..i);
            let k2 = rng.gen_range(0..i);
            let (w1, w2) = (normal(rng), normal(rng));
            let src: Vec<f64> = (0..n)
                .map(|j| w1 * a.row(k1)[j] + w2 * a.row(k2)[j])
                .collect();
            a.row_mut(i).copy_from_slice(&src);
            derived = true;
        } else if u < o.p_dup + o.p_dep + o.p_zero {
            derived = true; // stays zero
        } else {
            for j in 0..n {
                a.row_mut(i)[j] = normal(rng);
            }
        }
        let r = dot(a.row(i), &x_feas);
        let kind = rng.gen_range(0..10);
        let want_eq = rng.gen::<f64>() < o.p_eq;
        if want_eq && (derived || eq_rows + 1 < n) {
            if !derived {
                eq_rows += 1;
            }
            lb[i] = r;
            ub[i] = r;
            continue;
        }
        let side = |rng: &mut ChaCha8Rng| -> f64 {
            if rng.gen::<f64>() < o.p_tight {
                0.0
            } else {
                rng.gen_range(0.0..2.0)
            }
        };
        match kind {
            0..=2 => lb[i] = r - side(rng),
            3..=5 => ub[i] = r + side(rng),
            6..=8 => {
                lb[i] = r - side(rng);
                ub[i] = r + side(rng);
            }
            _ => {} // free row
        }
    }
    let mut qp = QpProblem::new(h, g)
        .expect("valid H")
        .with_constraints(a, lb, ub)
        .expect("valid rows");
    if o.bounds {
        let mut lo = vec![f64::NEG_INFINITY; n];
        let mut hi = vec![f64::INFINITY; n];
        for j in 0..n {
            let t = rng.gen_range(0..4);
            let d1 = if rng.gen::<f64>() < o.p_tight {
                0.0
            } else {
                rng.gen_range(0.0..1.0)
            };
            let d2 = rng.gen_range(0.0..1.0);
            if t != 1 {
                lo[j] = x_feas[j] - d1;
            }
            if t != 2 {
                hi[j] = x_feas[j] + d2;
            }
        }
        qp = qp.with_bounds(Some(lo), Some(hi)).expect("valid bounds");
    }
    (qp, x_feas)
}

/// A random QP whose constraints contradict: a feasible problem plus rows
/// `a_k x >= b_k` (k in a random set) and `(sum w_k a_k) x <= sum w_k b_k -
/// gap` with positive weights, or an equality on `sum x_j` beyond the simple
/// bounds.
pub fn random_infeasible(rng: &mut ChaCha8Rng, o: &GenOptions) -> QpProblem {
    let n = o.n;
    let (qp, x_feas) = random_feasible(rng, o);
    let m = qp.m();
    let kinds = if o.bounds { 3 } else { 2 };
    let kind = rng.gen_range(0..kinds);
    let mut rows: Vec<Vec<f64>> = (0..m).map(|i| qp.a().row(i).to_vec()).collect();
    let mut lb = qp.lb().to_vec();
    let mut ub = qp.ub().to_vec();
    let gap = rng.gen_range(0.1..2.0);
    match kind {
        0 => {
            // Two rows on the same direction with disjoint ranges.
            let d: Vec<f64> = (0..n).map(|_| normal(rng)).collect();
            let r = dot(&d, &x_feas);
            let s = [1.0, -2.0, 0.5][rng.gen_range(0..3)];
            rows.push(d.clone());
            lb.push(r);
            ub.push(r + rng.gen_range(0.0..1.0));
            rows.push(d.iter().map(|v| s * v).collect());
            if s > 0.0 {
                lb.push(s * (r - gap) - 10.0);
                ub.push(s * (r - gap));
            } else {
                lb.push(s * (r - gap));
                ub.push(f64::INFINITY);
            }
        }
        1 => {
            // A positive combination of k fresh lower-bounded rows, bounded
            // above below the sum of their bounds.
            let k = rng.gen_range(1..=n.clamp(1, 4));
            let mut comb = vec![0.0; n];
            let mut bsum = 0.0;
            for _ in 0..k {
                let d: Vec<f64> = (0..n).map(|_| normal(rng)).collect();
                let b = dot(&d, &x_feas) - rng.gen_range(0.0..1.0);
                let w = rng.gen_range(0.2..3.0);
                for j in 0..n {
                    comb[j] += w * d[j];
                }
                bsum += w * b;
                rows.push(d);
                lb.push(b);
                ub.push(f64::INFINITY);
            }
            rows.push(comb);
            lb.push(f64::NEG_INFINITY);
            ub.push(bsum - gap);
        }
        _ => {
            // sum x = more than the upper bounds allow (some bound may be
            // infinite: then tighten all bounds first).
            let mut hi: Vec<f64> = qp.x_ub().expect("bounds").to_vec();
            let mut lo: Vec<f64> = qp.x_lb().expect("bounds").to_vec();
            for j in 0..n {
                if !hi[j].is_finite() {
                    hi[j] = x_feas[j] + 1.0;
                }
                if lo[j] > hi[j] {
                    lo[j] = hi[j];
                }
            }
            let total: f64 = hi.iter().sum();
            rows.push(vec![1.0; n]);
            lb.push(total + gap);
            ub.push(total + gap);
            let data: Vec<f64> = rows.concat();
            let a = RowMatrix::from_row_major(rows.len(), n, data).expect("sized");
            return QpProblem::new(qp.h().clone(), qp.g().to_vec())
                .expect("valid")
                .with_constraints(a, lb, ub)
                .expect("valid")
                .with_bounds(Some(lo), Some(hi))
                .expect("valid");
        }
    }
    let data: Vec<f64> = rows.concat();
    let a = RowMatrix::from_row_major(rows.len(), n, data).expect("sized");
    let mut out = QpProblem::new(qp.h().clone(), qp.g().to_vec())
        .expect("valid")
        .with_constraints(a, lb, ub)
        .expect("valid");
    if qp.has_bounds() {
        out = out
            .with_bounds(
                Some(qp.x_lb().expect("bounds").to_vec()),
                Some(qp.x_ub().expect("bounds").to_vec()),
            )
            .expect("valid");
    }
    out
}

/// Check that `sol` is a feasible answer (no NaN) whose objective is not
/// below `f_opt` beyond the tolerance.
pub fn assert_feasible_not_better(
    qp: &QpProblem,
    sol: &Solution,
    f_opt: f64,
    feas_tol: f64,
    obj_rel: f64,
    what: &str,
) {
    assert_eq!(sol.x.len(), qp.n(), "{what}: no point: {sol:?}");
    assert!(
        sol.x.iter().all(|v| v.is_finite()) && sol.objective.is_finite(),
        "{what}: non-finite answer {sol:?}"
    );
    let viol = max_violation(qp, &sol.x);
    assert!(
        viol <= feas_tol,
        "{what}: infeasible answer, scaled violation {viol:e}: {sol:?}"
    );
    assert!(
        sol.objective >= f_opt - obj_tol(f_opt, obj_rel),
        "{what}: objective {} below the optimum {f_opt}",
        sol.objective
    );
}
