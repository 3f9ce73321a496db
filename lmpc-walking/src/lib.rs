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
//! structured source [`gram::WalkingGram`] supplies them in O(1) and
//! the products `G[:, W] lam` in `O(N m_a + m)`, through
//! `qp_core::backend::GramSource`, under `qp_core::backend::GramCholesky` and
//! `qp_core::active_set::Workspace::solve` (never a copy of the loop).
//!
//! # Use
//!
//! A constant cache, then per tick: set the state, solve, apply the first
//! jerk. Every variant implements the same tick interface
//! ([`tick::TickSolver`]); [`closed_loop::ClosedLoop`] runs that loop with
//! pushes and timing.
//!
//! ```
//! use lmpc_walking::closed_loop::Scenario;
//! use lmpc_walking::structured::StructuredMpc;
//! use lmpc_walking::tick::TickSolver; // solve: state in, first jerk out
//! use lmpc_walking::variants::Variant;
//!
//! let scn = Scenario::default_walk(); // N = 75, T = 20 ms, turning steps
//! let cache = lmpc_walking::closed_loop::cache_for(&scn).unwrap(); // offline, once
//! let table = scn.table(); // the footstep plan, sampled
//! let lipm = cache.lipm;
//! let mut mpc = StructuredMpc::new(cache.clone(), Variant::STRUCTURED_WARM_EXACT.options().unwrap());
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
//! The `lmpc-walking simulate` command (`simulate`) runs that loop for
//! every variant of the paper's comparison and writes the table, JSON, CSV
//! and SVG figures described in this crate's README.
//!
//! # Features
//!
//! * `clarabel`: the interior-point reference variant (`clarabel_mpc`).
//! * `json`: footstep plan files (`FootstepPlan::from_json`) and the
//!   `simulate` command's outputs (`report`, `simulate`).
//! * `cli` (default): the `lmpc-walking` command; brings in the two above,
//!   the argument parser and the SVG plots (`plots`).
//!
//! With `default-features = false` the crate is the controller alone, on
//! qp-core and faer: the model, the plan, the cache, the active-set
//! variants, their registry and the closed loop.
//!
//! # Modules
//!
//! * [`model`]: LIPM, `A`, `B`, prediction matrices.
//! * [`plan`]: supports, footstep plans, their rows, the sampled plan, the
//!   window of rows every solver reads ([`plan::Rows`]).
//! * [`cache`]: the offline precomputation.
//! * [`horizon`]: one tick's rows, references and free response.
//! * [`tick`]: what the variants share per tick: options, output, errors,
//!   the warm-start shift and the tick interface [`tick::TickSolver`].
//! * [`gram`]: the structured Gram source and its kernels.
//! * [`structured`]: the MPC on the structured Gram backend (cold/warm starts).
//! * [`dense_mpc`]: the MPC on qp-core's dense Cholesky and Gram-Schmidt
//!   backends, for comparison.
//! * [`jerk_qp`]: the walking QP in jerk space, as a generic solver sees it.
//! * `clarabel_mpc` (feature `clarabel`): the clarabel (interior-point)
//!   variant.
//! * [`footsteps`]: walking with automatic footstep placement (Herdt et al.
//!   2010) on the same loop: `simulate --footsteps auto`, `push-limit`.
//! * [`variants`]: the variants by name, registered in one table
//!   ([`variants::REGISTRY`]).
//! * [`closed_loop`]: scenarios, the closed-loop stepper, a variant's run
//!   with diagnostics.
//! * `report`, `simulate` (feature `json`), `plots` (feature `cli`): the
//!   `simulate` command's outputs and driver.

pub mod cache;
#[cfg(feature = "clarabel")]
pub mod clarabel_mpc;
pub mod closed_loop;
pub mod dense_mpc;
pub mod footsteps;
pub mod gram;
pub mod horizon;
pub mod jerk_qp;
pub mod model;
pub mod plan;
#[cfg(feature = "cli")]
pub mod plots;
#[cfg(feature = "json")]
pub mod report;
#[cfg(feature = "json")]
pub mod simulate;
pub mod structured;
pub mod tick;
pub mod variants;
