//! Walking pattern generation by linear MPC (Dimitrov, Wieber, Stasse,
//! Ferreau, Diedam, ICRA 2009) on the `qp-core` primal active-set loop.
//!
//! # The problem
//!
//! A linear inverted pendulum with piecewise-constant jerk `U` over `N`
//! samples of length `T` ([`model`]); per axis, with `Q' = a I + b P_vu'P_vu +
//! c P_pu'P_pu` ([`cache`]):
//!
//! ```text
//! min_U  1/2 U'(blockdiag(Q', Q'))U + g'U
//! s.t.   lb <= D blockdiag(P_zu, P_zu) U <= ub        (ZMP inside the support, eq. 9, 14)
//! ```
//!
//! `D` has two non-zeros per row: each sample's support rectangle, rotated,
//! gives two double-sided rows ([`plan`]). With `Q' = L_Q L_Q'`,
//! `R = P_zu L_Q^-T` and `Gamma = R R'` computed once, the LDP the loop
//! solves has Gram entries `(dx_r dx_s + dy_r dy_s) Gamma[k_r, k_s]`: the
//! structured backend [`structured::WalkingGram`] supplies them in O(1) and
//! the products `G[:, W] lam` in `O(N m_a + m)`, through
//! `qp_core::backend::GramSource`, under `qp_core::backend::GramCholesky` and
//! `qp_core::active_set::Workspace::solve` (never a copy of the loop).
//!
//! # Use
//!
//! A constant cache, then per tick: set the state, solve, apply the first jerk.
//!
//! ```
//! use lmpc_walking::sim::{Scenario, Variant};
//! use lmpc_walking::structured::StructuredMpc;
//!
//! let scn = Scenario::default_walk(); // N = 75, T = 20 ms, turning steps
//! let cache = lmpc_walking::sim::cache_for(&scn).unwrap(); // offline, once
//! let table = scn.table(); // the footstep plan, sampled
//! let lipm = cache.lipm;
//! let mut mpc = StructuredMpc::new(cache.clone(), Variant::StructuredWarmExact.options().unwrap());
//! let mut state = [[0.0; 3]; 2]; // (x, x', x''), (y, y', y'')
//! for tick in 0..100 {
//!     let out = mpc.solve(&table, tick, &state).unwrap();
//!     for ax in 0..2 {
//!         state[ax] = lipm.step(&state[ax], out.jerk[ax]);
//!     }
//!     let zmp = [lipm.zmp(&state[0]), lipm.zmp(&state[1])];
//!     assert!(table.rows_at(tick + 1).violation(zmp) <= 1e-9);
//! }
//! ```
//!
//! The `lmpc-walking simulate` command ([`simulate`]) runs that loop for
//! every variant of the paper's comparison and writes the table, JSON, CSV
//! and SVG figures described in this crate's README.
//!
//! # Modules
//!
//! * [`model`]: LIPM, `A`, `B`, prediction matrices.
//! * [`plan`]: supports, footstep plans, their rows, the sampled plan.
//! * [`cache`]: the offline precomputation.
//! * [`horizon`]: one tick's rows, references and free response.
//! * [`structured`]: the structured Gram backend and its MPC (cold/warm starts).
//! * [`dense`]: the dense Cholesky and Gram-Schmidt paths for comparison.
//! * [`reference`](mod@reference): the jerk-space QP and the clarabel variant.
//! * [`sim`], [`report`], [`plots`], [`simulate`]: the closed-loop comparison.

// Numerical kernels index several arrays in step; index loops read better
// there. `!(x > 0.0)` is used on purpose: it also rejects NaN.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod cache;
pub mod dense;
pub mod horizon;
pub mod linalg;
pub mod model;
pub mod plan;
pub mod plots;
pub mod reference;
pub mod report;
pub mod sim;
pub mod simulate;
pub mod structured;
