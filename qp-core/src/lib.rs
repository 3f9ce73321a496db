//! # qp-core
//!
//! A primal active-set solver for convex quadratic programs, after
//! Dimitrov, Wieber, Stasse, Ferreau and Diedam, *An Optimized Linear Model
//! Predictive Control Solver for Online Walking Motion Generation* (ICRA 2009).
//!
//! The QP
//!
//! ```text
//! min 1/2 x'Hx + g'x   s.t.   lb <= A x <= ub,   x_lb <= x <= x_ub
//! ```
//!
//! becomes, after the offline change of variable `H = L L'`, `v = L'x`,
//! `M = A L^-T`, `p = L^-1 g`, the Least Distance Problem
//!
//! ```text
//! min 1/2 ||v + p||^2   s.t.   lb <= M v <= ub
//! ```
//!
//! which one solver loop ([`active_set::Workspace::solve`], the paper's
//! Algorithm 1) solves over a pluggable range-space backend
//! ([`backend::RangeSpace`]): dense Cholesky, Gram-Schmidt, or a
//! precomputed Gram matrix, plus any structured [`backend::GramSource`] a
//! problem brings (the walking LMPC does).
//!
//! # One QP
//!
//! [`solve_qp`] builds the change of variable, solves cold and returns the
//! [`Solution`] (status, `x`, objective, the working set with its
//! multipliers, an infeasibility certificate when there is one):
//!
//! ```
//! use qp_core::{solve_qp, QpProblem, RowMatrix, Settings, Status};
//!
//! // min 1/2 x'[[4,1],[1,2]]x + [1,1]'x  s.t.  x1 + x2 = 1,  0 <= x <= 0.7
//! let h = RowMatrix::from_row_major(2, 2, vec![4.0, 1.0, 1.0, 2.0])?;
//! let a = RowMatrix::from_row_major(1, 2, vec![1.0, 1.0])?;
//! let qp = QpProblem::new(h, vec![1.0, 1.0])?
//!     .with_constraints(a, vec![1.0], vec![1.0])?
//!     .with_bounds(Some(vec![0.0, 0.0]), Some(vec![0.7, 0.7]))?;
//! let sol = solve_qp(&qp, &Settings::default())?;
//! assert_eq!(sol.status, Status::Optimal);
//! assert!((sol.x[0] - 0.3).abs() < 1e-12 && (sol.x[1] - 0.7).abs() < 1e-12);
//! assert!((sol.objective - 1.88).abs() < 1e-12);
//! # Ok::<(), qp_core::QpError>(())
//! ```
//!
//! Its solver ([`QpSolver::for_one_shot`]) forms no Gram matrix at setup:
//! a short solve never pays for one, a long one forms it part way. Rows
//! given twice, as `a x <= u` and `-a x <= -l` (how `G x <= h` writes a
//! two-sided row), are solved as one, and rows `+-2^k e_j` (simple bounds
//! written as rows) as bounds; the answer names the rows as given.
//! [`OneShot`] is the same in two steps (setup, then one solve, cold or
//! from a point).
//!
//! # A sequence of QPs (MPC)
//!
//! When `H` and `A` stay and only `g` and the bounds change, keep one
//! [`QpSolver`]: the factorisation and the change of variable are paid
//! once, each solve after allocates nothing, and a solve can start warm
//! from the previous answer and working set (shifted for a receding
//! horizon). A time-varying model changes `H` or `A` in place with
//! [`QpSolver::update_matrices`].
//!
//! ```
//! use qp_core::{BackendKind, QpProblem, QpSolver, RowMatrix, Status};
//!
//! let h = RowMatrix::from_row_major(2, 2, vec![4.0, 1.0, 1.0, 2.0])?;
//! let a = RowMatrix::from_row_major(1, 2, vec![1.0, 1.0])?;
//! let qp = QpProblem::new(h, vec![1.0, 1.0])?
//!     .with_constraints(a, vec![1.0], vec![1.0])?
//!     .with_bounds(Some(vec![0.0, 0.0]), Some(vec![0.7, 0.7]))?;
//! let kind = BackendKind::for_size(qp.n(), qp.m() + qp.n());
//! let mut solver = QpSolver::new(&qp, kind)?;
//! let first = solver.solve().clone();
//! // Next tick: a new cost, the same rows; warm from the last answer.
//! solver.set_linear_cost(&[1.0, 2.0])?;
//! let warm = first.warm_start_set(1e-9);
//! let sol = solver.solve_warm(&first.x, &warm)?;
//! assert_eq!(sol.status, Status::Optimal);
//! assert!((sol.x[0] + sol.x[1] - 1.0).abs() < 1e-12);
//! # Ok::<(), qp_core::QpError>(())
//! ```
//!
//! For linear MPC, [`mpc::CondensedMpc`] condenses a discrete-time LTI
//! system into the QP of a tick (fixed `H` and rows, `g` and the row bounds
//! written from the measured state without allocating) and shifts a horizon
//! solution and its working set into the next tick's warm start; the `qp
//! mpc` command runs it in closed loop.
//!
//! # Structure: the plug-in traits
//!
//! A problem whose rows have structure supplies the Gram entries `M_i
//! M_j'` and products `G[:, W] lam` itself ([`backend::GramSource`], wrapped
//! by [`backend::GramCholesky`] into a [`backend::RangeSpace`]) and runs the
//! same loop on its own LDP ([`active_set::Workspace::solve`] with an
//! [`active_set::Ldp`]); [`backend::kernels`] holds the direction and
//! step kernels a source that fuses its passes reuses. The walking LMPC
//! (the `lmpc-walking` crate) is such a user: `O(1)` Gram entries from a
//! small offline matrix, no `M` or `G` ever formed.
//!
//! # Modes, limits, warm starts
//!
//! `QpSolver::settings` holds the mode (`Mode::Exact`, KKT; `Mode::AddOnly`,
//! the paper's), `max_iter`, `time_budget` and `bulk_join`. Every status but
//! `Infeasible` and `NumericalFailure` comes with a feasible `x`.
//!
//! The bulk join (`settings.bulk_join = k`, exact mode, off by default) is
//! for warm starts: at the first blocked step of a solve, up to `k` more rows
//! that the full step passes join at once, nearest first, and the wrongly
//! signed ones leave again by eq. 21 solves alone before the next step. The
//! answer is the same KKT point; a warm start that a disturbance moved takes
//! one step where it took one per joining row (the walking push tick: 9
//! iterations become 2). From a cold start the guess is poor (from the
//! support centres the full step passes dozens of rows), so it is a
//! warm-start option.
//!
//! The loop's passes over the rows are compiled twice, for the target's
//! baseline (SSE2 on x86-64) and with AVX2, and the AVX2 copy runs where the
//! CPU has it (checked once at run time; [`simd`]). Both copies give the
//! same bits (no FMA, no reordering). `QP_CORE_NO_AVX2=1` forces the
//! baseline.
//!
//! # Numerical limits
//!
//! The solver works in double precision on the LDP form `v = L'x`, and says
//! so when a problem is beyond it instead of returning a wrong answer:
//!
//! - An `H` that is semidefinite, or whose condition number estimate (the
//!   ratio of the largest to the smallest squared Cholesky pivot, a lower
//!   bound on `cond(H)`) exceeds [`MAX_CONDITION_ESTIMATE`] `= 1e10`, is
//!   solved by proximal-point iterations on `H + reg I` (see [`QpSolver`]);
//!   an unbounded objective is `Status::Unbounded`. An `H` with a clearly
//!   negative eigenvalue (below `-1e-10 ||H||_inf`) is refused (`QpError::NotPositiveDefinite`).
//! - Rows that are zero (or vanish in the change of variable) are judged
//!   against their bounds like every other row, with the feasibility
//!   tolerance on the scale `1 + |b|`: `0 <= -2.8e-17` holds.
//! - Every answer of the dense solver is certified once at the end, in
//!   x-space (`O(n m + n^2)`, no allocation): `x` and the objective finite,
//!   every row `a x` within `10 feas_tol` of its bounds relative to
//!   `||a||_{H^-1} + |b| + sum_j |a_j x_j|`, and for an exact-mode optimum
//!   the KKT conditions: working rows at their bounds, stationarity
//!   `||L'x + L^-1 g - sum_i lam_i L^-1 a_i||` within the same tolerance of
//!   `||L'x|| + ||L^-1 g|| + sum_i |lam_i| ||a_i||_{H^-1}`, and wrongly
//!   signed multipliers, `|lam_i| ||a_i||_{H^-1}`, within it of the gradient
//!   `||L'x + L^-1 g||` or of `1e-3 sum_i |lam_i| ||a_i||_{H^-1}`, whichever
//!   is larger. The loop's exact-mode sign test weighs and judges them the
//!   same way, so that a multiplier small beside a large one, whose terms
//!   cancel, still counts when it is worth much of the objective.
//! - Fallbacks, in order: an optimum that fails the certificate gets one more
//!   refinement step; one that violates a row is re-solved (at most twice,
//!   within the iteration limit) from the same start with that row first in
//!   the warm set. On the Cholesky backends (which factor `M_W M_W'` and so
//!   square the conditioning of near-dependent working rows) a solve that
//!   still fails is run once more on a Gram-Schmidt backend over the same
//!   `M` (a QR of `M_W'`, built the first time it is needed; the reported
//!   iterations are those of the run that answered). Gram-Schmidt holds
//!   working rows independent down to 1e-9 relative (a row's remainder after
//!   orthogonalisation), which equalities independent only at 1e-6 need.
//!   What still fails is `Status::NumericalFailure`, with an empty `x`; so
//!   is a phase 1 that breaks down (a NaN) without a verdict.
//! - `Status::Infeasible` comes from the dual phase 1's ray, checked in
//!   x-space as a Farkas certificate and returned in
//!   `Solution::certificate`. A verdict the certificate does not confirm
//!   goes to the elastic problem in x-space (`min ||x - x_c||^2 + tau^2 +
//!   rho tau` with every row relaxed by `tau`, `rho` raised until `tau`
//!   stalls above zero), and stands only once the same rounds, run again on
//!   a Gram-Schmidt backend, agree: on Cholesky, near-parallel rows can make
//!   `tau` grow with `rho` by rounding on a feasible QP.
//! - No infeasibility verdict is given on a QP with a "wide" entry (nonzero,
//!   below [`WIDE_ROW_RATIO`] `= 1e-10` times its row's largest, on a variable
//!   with an infinite bound): through it a row can be satisfiable only far
//!   out (at `x` of order 1e9 or beyond), where phase 1 cannot reach, so such a QP
//!   where phase 1 finds no point is `Status::NumericalFailure`. Zero such
//!   entries (a `cos(pi/2) = 6e-17`, say) or bound their variables to get a
//!   verdict.
//! - A start given to `solve_warm` is checked with the same measure, so an
//!   answer of the solver is always accepted back as a start; a start that
//!   violates a row is repaired (the dual phase 1 from the given working
//!   set), never refused.
//!
//! # The `qp` command and its problem file
//!
//! `qp solve FILE [--mode exact|add-only] [--backend
//! cholesky|gram-schmidt|gram] [--max-iter K] [--tol T]` reads one JSON
//! object (read and checked by [`format`](mod@format)):
//!
//! ```text
//! {
//!   "name": "optional string",
//!   "H":  [[...], ...],      n x n, row-major, symmetric positive semidefinite
//!   "g":  [...],             n
//!   "A":  [[...], ...],      m x n, optional (no rows if absent)
//!   "lb": [number|null],     m, null = -infinity   (required with A)
//!   "ub": [number|null],     m, null = +infinity   (required with A)
//!   "x_lb": [number|null],   n, optional simple bounds on x
//!   "x_ub": [number|null],   n, optional
//!   "x0": [...]              n, optional start point (a hint: repaired if infeasible)
//! }
//! ```
//!
//! The problem is `min 1/2 x'Hx + g'x s.t. lb <= A x <= ub, x_lb <= x <=
//! x_ub`; `lb_i == ub_i` is an equality, and a bound of magnitude 1e20 or more
//! counts as infinite. The default backend is [`QpSolver::for_one_shot`]'s
//! (`cholesky`, forming the Gram matrix once the solve turns out long). On
//! success it
//! prints one JSON object on stdout: `status` (`optimal`, `iteration_limit`,
//! `infeasible`, `unbounded`), `x` and `objective` (null when infeasible or
//! unbounded), `iterations` (0 when none was needed: the unconstrained
//! minimiser, or phase 1's end, is the optimum),
//! `phase1_iterations` (the iterations spent finding a start, not bounded
//! by `--max-iter`), `active` (`row`, `side`
//! `lower`/`upper`/`equal`, `multiplier`; rows of `A` first, then row `m + j`
//! for the bound on `x_j`; `H x + g = sum_i multiplier_i a_i`, lower side
//! `>= 0`, upper `<= 0`) and `solve_time_s` (setup included). Exit status 0
//! for optimal or iteration_limit, 1 for infeasible or unbounded (the JSON
//! still printed), 2 for anything invalid (unreadable or malformed file,
//! wrong dimensions, non-finite numbers, `H` not symmetric or not positive
//! semidefinite, `lb > ub`, bad options, a numerical
//! failure): one line on stderr naming the field, nothing on stdout.

#![warn(missing_docs)]

pub mod active_set;
pub mod backend;
mod dual;
#[cfg(feature = "cli")]
pub mod format;
pub mod mpc;
pub mod problem;
mod scratch;
pub mod simd;
pub mod solver;

pub use active_set::{Mode, Settings, Side, Status};
pub use backend::RowMatrix;
pub use problem::{QpError, QpProblem, MAX_CONDITION_ESTIMATE};
pub use solver::{
    solve_qp, ActiveConstraint, BackendKind, OneShot, QpSolver, Solution, Start, PROX_REG,
    PROX_REG_SEMIDEFINITE, WIDE_ROW_RATIO,
};

/// The examples of the workspace README, compiled as doctests.
#[cfg(doctest)]
#[doc = include_str!("../../README.md")]
mod readme_doctests {}
