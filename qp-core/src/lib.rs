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
//! ```
//! use qp_core::{BackendKind, QpProblem, QpSolver, RowMatrix, Status};
//!
//! // min 1/2 x'[[4,1],[1,2]]x + [1,1]'x  s.t.  x1 + x2 = 1,  0 <= x <= 0.7
//! let h = RowMatrix::from_row_major(2, 2, vec![4.0, 1.0, 1.0, 2.0]).unwrap();
//! let a = RowMatrix::from_row_major(1, 2, vec![1.0, 1.0]).unwrap();
//! let qp = QpProblem::new(h, vec![1.0, 1.0])?
//!     .with_constraints(a, vec![1.0], vec![1.0])?
//!     .with_bounds(Some(vec![0.0, 0.0]), Some(vec![0.7, 0.7]))?;
//! let mut solver = QpSolver::new(&qp, BackendKind::Cholesky)?;
//! let sol = solver.solve();
//! assert_eq!(sol.status, Status::Optimal);
//! assert!((sol.x[0] - 0.3).abs() < 1e-12 && (sol.x[1] - 0.7).abs() < 1e-12);
//! assert!((sol.objective - 1.88).abs() < 1e-12);
//! # Ok::<(), qp_core::QpError>(())
//! ```

#![warn(missing_docs)]

pub mod active_set;
pub mod backend;
mod dual;
pub mod format;
pub mod problem;
pub mod simd;
pub mod solver;

pub use active_set::{Mode, Settings, Side, Status};
pub use backend::RowMatrix;
pub use problem::{QpError, QpProblem, MAX_CONDITION_ESTIMATE};
pub use solver::{
    ActiveConstraint, BackendKind, QpSolver, Solution, Start, PROX_REG, WIDE_ROW_RATIO,
};

/// The examples of the workspace README, compiled as doctests.
#[cfg(doctest)]
#[doc = include_str!("../../README.md")]
mod readme_doctests {}
