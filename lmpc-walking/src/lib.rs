//! Walking pattern generation by linear MPC (Dimitrov et al. 2009) on qp-core.
//!
//! (crate docs: see the end of this file's module list)

pub mod cache;
pub mod horizon;
pub mod linalg;
pub mod model;
pub mod plan;
pub mod structured;
