//! The runtime choice of range-space backend ([`Backend`]) and the few
//! working-set operations the front end calls on it between runs of the
//! loop (the start polish, the refinement of an answer).

use crate::active_set::{Ldp, Outcome, Settings, Side, StartError, Workspace};
use crate::backend::{
    DenseRows, GramCholesky, GramSchmidt, PrecomputedGram, RangeSpace, RowMatrix,
};
use crate::dual::{DualStatus, DualWorkspace};

use super::BackendKind;

/// The runtime choice of backend: an enum (not a trait object), so that the
/// loop is monomorphised for each. It owns the LDP's rows `M`, the one copy
/// of them ([`Backend::rows`]): inside the Cholesky and Gram-Schmidt
/// backends, beside `G` for the Gram one.
#[derive(Debug, Clone)]
pub(super) enum Backend {
    Cholesky(GramCholesky<DenseRows>),
    GramSchmidt(GramSchmidt),
    Gram(GramCholesky<PrecomputedGram>, RowMatrix),
}

impl Backend {
    pub(super) fn new(kind: BackendKind, m: RowMatrix) -> Self {
        match kind {
            BackendKind::Cholesky => Backend::Cholesky(GramCholesky::new(DenseRows::new(m))),
            BackendKind::GramSchmidt => Backend::GramSchmidt(GramSchmidt::new(m)),
            BackendKind::Gram => Backend::Gram(GramCholesky::new(PrecomputedGram::new(&m)), m),
        }
    }

    /// The LDP's rows `M`.
    pub(super) fn rows(&self) -> &RowMatrix {
        match self {
            Backend::Cholesky(b) => b.source().matrix(),
            Backend::GramSchmidt(b) => b.matrix(),
            Backend::Gram(_, m) => m,
        }
    }

    /// The rows, to be rewritten in place (same shape): the working set is
    /// emptied, and [`Backend::reload`] must follow before the next solve.
    pub(super) fn rows_mut(&mut self) -> &mut RowMatrix {
        match self {
            Backend::Cholesky(b) => {
                b.clear();
                b.source_mut().matrix_mut()
            }
            Backend::GramSchmidt(b) => {
                b.clear();
                b.matrix_mut()
            }
            Backend::Gram(b, m) => {
                b.clear();
                m
            }
        }
    }

    /// The backend of a single solve ([`super::QpSolver::for_one_shot`]):
    /// cholesky, whose rows form `G = M M'` once half as many products with
    /// `G` as there are rows have been made from `M`
    /// ([`DenseRows::with_lazy_gram`]): what forming `G` costs, `m^2 n /
    /// 2`, spent first on products from `M` (`m n` each), the rule that
    /// pays at most twice what the better choice in hindsight would.
    pub(super) fn one_shot(m: RowMatrix) -> Self {
        let after = m.rows() / 2;
        Backend::Cholesky(GramCholesky::new(DenseRows::with_lazy_gram(m, after)))
    }

    /// What follows from rows rewritten through [`Backend::rows_mut`]: the
    /// Gram matrix of the Gram backend; no allocation.
    pub(super) fn reload(&mut self) {
        if let Backend::Gram(b, m) = self {
            b.clear();
            b.source_mut().recompute(m);
        }
    }

    /// New rows `m` of the same shape copied in (the fallback's, after an
    /// update of the primary's), working set emptied; no allocation.
    pub(super) fn reload_from(&mut self, m: &RowMatrix) {
        self.rows_mut().copy_from(m);
        self.reload();
    }

    /// The dual phase 1 on this backend.
    pub(super) fn dual(
        &mut self,
        ws: &mut DualWorkspace,
        ldp: &Ldp<'_>,
        warm: &[(usize, Side)],
        tol: f64,
        max_iter: usize,
    ) -> (DualStatus, usize) {
        match self {
            Backend::Cholesky(b) => ws.solve(b, ldp, warm, tol, max_iter),
            Backend::GramSchmidt(b) => ws.solve(b, ldp, warm, tol, max_iter),
            Backend::Gram(b, _) => ws.solve(b, ldp, warm, tol, max_iter),
        }
    }

    /// Empty the working set (the start polish).
    pub(super) fn clear(&mut self) {
        match self {
            Backend::Cholesky(b) => b.clear(),
            Backend::GramSchmidt(b) => b.clear(),
            Backend::Gram(b, _) => b.clear(),
        }
    }

    /// Append `row` to the working set; false if it is dependent.
    pub(super) fn add(&mut self, row: usize) -> bool {
        match self {
            Backend::Cholesky(b) => b.add(row).is_ok(),
            Backend::GramSchmidt(b) => b.add(row).is_ok(),
            Backend::Gram(b, _) => b.add(row).is_ok(),
        }
    }

    /// The rows of the working set the factor holds.
    pub(super) fn working_rows(&self) -> &[usize] {
        match self {
            Backend::Cholesky(b) => b.working_rows(),
            Backend::GramSchmidt(b) => b.working_rows(),
            Backend::Gram(b, _) => b.working_rows(),
        }
    }

    /// Solve with the factor of the current working set.
    pub(super) fn solve_working(&mut self, rhs: &[f64], out: &mut [f64]) {
        match self {
            Backend::Cholesky(b) => b.solve(rhs, out),
            Backend::GramSchmidt(b) => b.solve(rhs, out),
            Backend::Gram(b, _) => b.solve(rhs, out),
        }
    }

    /// The primal loop on this backend: from the start `s0`, or with `None`
    /// from the minimiser on the warm rows
    /// ([`Workspace::solve_from_set`]).
    pub(super) fn run(
        &mut self,
        ws: &mut Workspace,
        ldp: &Ldp<'_>,
        s0: Option<&[f64]>,
        warm: &[(usize, Side)],
        settings: &Settings,
    ) -> Result<Outcome, StartError> {
        match self {
            Backend::Cholesky(b) => ws.run(b, ldp, s0, warm, settings),
            Backend::GramSchmidt(b) => ws.run(b, ldp, s0, warm, settings),
            Backend::Gram(b, _) => ws.run(b, ldp, s0, warm, settings),
        }
    }
}
