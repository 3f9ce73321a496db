//! The variants `simulate` and the benchmarks compare, registered by name
//! in one table ([`REGISTRY`]): a new variant is one type implementing
//! [`TickSolver`] and one [`Spec`] here.

use std::sync::Arc;

use qp_core::active_set::Mode;

use crate::cache::MpcCache;
use crate::dense_mpc::{CholeskyMpc, GramSchmidtMpc};
use crate::structured::StructuredMpc;
use crate::tick::{SolveOptions, Start, TickSolver};

/// One registered variant: its command-line name and how its per-tick
/// solver is made.
#[derive(Debug, Clone, Copy)]
pub struct Spec {
    /// Command-line name (`simulate --variants`, the output files' rows).
    pub name: &'static str,
    /// What it is, in a line.
    pub about: &'static str,
    /// Which kind of solver, and its constructor.
    pub kind: Kind,
}

/// How a registered variant solves.
#[derive(Debug, Clone, Copy)]
pub enum Kind {
    /// qp-core's active-set loop with these options.
    ActiveSet {
        /// Start, mode, iteration limit.
        options: SolveOptions,
        /// The per-tick solver on a cache with `options`.
        solver: fn(Arc<MpcCache>, SolveOptions) -> Box<dyn TickSolver>,
    },
    /// A generic interior-point method: every QP solved to its tolerances
    /// (milliseconds per QP; `simulate` shows its progress and times it
    /// with its own repeat count).
    InteriorPoint {
        /// The per-tick solver on a cache.
        solver: fn(Arc<MpcCache>) -> Box<dyn TickSolver>,
    },
}

const fn active_set(
    start: Start,
    mode: Mode,
    max_iter: Option<usize>,
    solver: fn(Arc<MpcCache>, SolveOptions) -> Box<dyn TickSolver>,
) -> Kind {
    Kind::ActiveSet {
        options: SolveOptions {
            start,
            mode,
            max_iter,
        },
        solver,
    }
}

fn cholesky(cache: Arc<MpcCache>, options: SolveOptions) -> Box<dyn TickSolver> {
    Box::new(CholeskyMpc::new(cache, options))
}

fn gram_schmidt(cache: Arc<MpcCache>, options: SolveOptions) -> Box<dyn TickSolver> {
    Box::new(GramSchmidtMpc::new(cache, options))
}

fn structured(cache: Arc<MpcCache>, options: SolveOptions) -> Box<dyn TickSolver> {
    Box::new(StructuredMpc::new(cache, options))
}

#[cfg(feature = "clarabel")]
fn clarabel(cache: Arc<MpcCache>) -> Box<dyn TickSolver> {
    Box::new(crate::clarabel_mpc::ClarabelMpc::new(cache))
}

/// Every variant, in the order `simulate` runs and reports them.
pub const REGISTRY: &[Spec] = &[
    #[cfg(feature = "clarabel")]
    Spec {
        name: "clarabel",
        about: "generic interior point (clarabel), the role of QL in the paper",
        kind: Kind::InteriorPoint { solver: clarabel },
    },
    Spec {
        name: "cholesky-cold-add-only",
        about: "dense Cholesky, cold start, add-only: the paper's PLDP",
        kind: active_set(Start::Cold, Mode::AddOnly, None, cholesky),
    },
    Spec {
        name: "cholesky-warm-2iter",
        about: "dense Cholesky, warm start, add-only, at most 2 iterations: \
                the paper's real-time scheme",
        kind: active_set(Start::Warm, Mode::AddOnly, Some(2), cholesky),
    },
    Spec {
        name: "gram-schmidt-cold-add-only",
        about: "Gram-Schmidt (Gill et al.), cold start, add-only",
        kind: active_set(Start::Cold, Mode::AddOnly, None, gram_schmidt),
    },
    Spec {
        name: "structured-cold-exact",
        about: "structured Gram, cold start, exact",
        kind: active_set(Start::Cold, Mode::Exact, None, structured),
    },
    Spec {
        name: "structured-warm-exact",
        about: "structured Gram, warm start, exact",
        kind: active_set(Start::Warm, Mode::Exact, None, structured),
    },
    Spec {
        name: "structured-warm-2iter",
        about: "structured Gram, warm start, add-only, at most 2 iterations",
        kind: active_set(Start::Warm, Mode::AddOnly, Some(2), structured),
    },
];

/// A registered variant, by name: a handle on its [`Spec`] in
/// [`REGISTRY`].
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Variant(&'static str);

impl std::fmt::Debug for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}

impl std::fmt::Display for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}

const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

impl Variant {
    /// The interior-point reference.
    #[cfg(feature = "clarabel")]
    pub const CLARABEL: Variant = Variant::named("clarabel");
    /// Dense Cholesky, cold start, add-only.
    pub const CHOLESKY_COLD_ADD_ONLY: Variant = Variant::named("cholesky-cold-add-only");
    /// Dense Cholesky, warm start, add-only, at most 2 iterations.
    pub const CHOLESKY_WARM_2ITER: Variant = Variant::named("cholesky-warm-2iter");
    /// Gram-Schmidt, cold start, add-only.
    pub const GRAM_SCHMIDT_COLD_ADD_ONLY: Variant = Variant::named("gram-schmidt-cold-add-only");
    /// Structured Gram, cold start, exact: the yardstick of `simulate`'s
    /// CoM deviations.
    pub const STRUCTURED_COLD_EXACT: Variant = Variant::named("structured-cold-exact");
    /// Structured Gram, warm start, exact.
    pub const STRUCTURED_WARM_EXACT: Variant = Variant::named("structured-warm-exact");
    /// Structured Gram, warm start, add-only, at most 2 iterations.
    pub const STRUCTURED_WARM_2ITER: Variant = Variant::named("structured-warm-2iter");

    /// The registered variant `name`; a name not in [`REGISTRY`] fails
    /// at compile time.
    const fn named(name: &str) -> Variant {
        let mut i = 0;
        while i < REGISTRY.len() {
            if same(REGISTRY[i].name, name) {
                return Variant(REGISTRY[i].name);
            }
            i += 1;
        }
        panic!("not a registered variant")
    }

    /// Every registered variant, in [`REGISTRY`] order.
    pub fn all() -> impl Iterator<Item = Variant> + Clone {
        REGISTRY.iter().map(|s| Variant(s.name))
    }

    /// The variant of a command-line name.
    pub fn from_name(name: &str) -> Option<Variant> {
        Variant::all().find(|v| v.0 == name)
    }

    /// Command-line name.
    pub fn name(self) -> &'static str {
        self.0
    }

    /// Its entry in [`REGISTRY`].
    pub fn spec(self) -> &'static Spec {
        REGISTRY
            .iter()
            .find(|s| s.name == self.0)
            .expect("a Variant is registered")
    }

    /// Loop options (none for an interior-point variant).
    pub fn options(self) -> Option<SolveOptions> {
        match self.spec().kind {
            Kind::ActiveSet { options, .. } => Some(options),
            Kind::InteriorPoint { .. } => None,
        }
    }

    /// Whether it is an interior-point variant.
    pub fn is_interior_point(self) -> bool {
        matches!(self.spec().kind, Kind::InteriorPoint { .. })
    }

    /// Whether the variant solves each QP exactly (its QPs are dumped):
    /// interior point, or the exact loop without an iteration limit.
    pub fn is_exact(self) -> bool {
        match self.options() {
            None => true,
            Some(o) => o.mode == Mode::Exact && o.max_iter.is_none(),
        }
    }

    /// The per-tick solver of this variant, on `cache`.
    pub fn solver(self, cache: &Arc<MpcCache>) -> Box<dyn TickSolver> {
        match self.spec().kind {
            Kind::ActiveSet { options, solver } => solver(cache.clone(), options),
            Kind::InteriorPoint { solver } => solver(cache.clone()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_round_trip() {
        for (i, s) in REGISTRY.iter().enumerate() {
            assert!(REGISTRY[..i].iter().all(|t| t.name != s.name), "{}", s.name);
            let v = Variant::from_name(s.name).expect("registered");
            assert_eq!(v.name(), s.name);
            assert_eq!(v.spec().name, s.name);
        }
        assert_eq!(Variant::all().count(), REGISTRY.len());
        assert_eq!(Variant::from_name("no-such-variant"), None);
    }
}
