"""qp_core: qp-core's primal active-set QP solver, in qpsolvers' conventions.

Solves the convex quadratic program

    minimize    1/2 x' P x + q' x
    subject to  G x <= h,  A x = b,  lb <= x <= ub

with the dense primal active-set method of qp-core (Rust; after Dimitrov,
Wieber, Stasse, Ferreau and Diedam, ICRA 2009). ``P`` may be positive
semidefinite. Arguments and answers follow qpsolvers: dense numpy arrays
(scipy sparse matrices are accepted and densified), ``inf`` entries of
``h``, ``lb``, ``ub`` for no bound, a 1-D ``G`` or ``A`` is one row, and
the multipliers satisfy

    P x + q + G' z + A' y + z_box = 0

(``z >= 0`` for ``G x <= h``, ``y`` for ``A x = b``, ``z_box`` negative at
an active lower bound and positive at an active upper bound).

Functions and classes:

- :func:`solve_qp`: one QP, returns ``x`` or ``None``;
- :func:`solve_problem`: one ``qpsolvers.Problem``, returns a
  ``qpsolvers.Solution`` (the signature qpsolvers calls);
- :class:`Solver`: a persistent solver for a sequence of QPs of the same
  shapes (update the data, warm-start from the last answer);
- :func:`register`: make ``solver="qp_core"`` available in qpsolvers;
- :class:`QpError`: bad input (a ``ValueError``); the message names the
  field.

Settings (keywords of every function and of :class:`Solver`):

- ``mode``: ``"exact"`` (default; the answer satisfies the KKT conditions)
  or ``"add_only"`` (the paper's: rows are only ever added; feasible,
  possibly slightly sub-optimal);
- ``backend``: ``"cholesky"``, ``"gram_schmidt"`` or ``"gram"`` (default:
  for :func:`solve_qp` and :func:`solve_problem` qp-core's one-shot solve,
  which first merges rows given as ``a x <= u`` beside ``-a x <= -l`` (how
  ``G x <= h`` writes a two-sided row) and takes rows ``+-2^k e_j`` as
  bounds, the answer and its multipliers on the rows as given, then
  solves on ``"cholesky"``, forming the Gram matrix once a solve has made
  as many products with it as half the rows (a long solve then iterates
  as ``"gram"``); for a
  :class:`Solver`, which amortises the Gram matrix over its solves,
  ``"gram"`` up to ``4 n`` rows and 3000);
- ``max_iter``: positive int, iteration limit (default: an internal guard);
- ``time_budget``: seconds (0 to 1e12), stop once spent (default: none);
- ``feas_tol``, ``dual_tol``: positive floats, the primal and dual
  tolerances (default ``1e-9`` both; relative, see qp-core's docs).

An unknown keyword is a :class:`QpError` that names it.
"""

from __future__ import annotations

import math
import numbers
import sys

import numpy as np

from ._qp_core import NativeSolver as _NativeSolver
from ._qp_core import OneShotSolver as _OneShotSolver
from ._qp_core import QpError

try:
    from importlib.metadata import version as _version

    __version__ = _version("qp-core")
except Exception:  # not installed as a distribution (a bare build tree)
    __version__ = "unknown"

__all__ = [
    "__version__",
    "QpError",
    "Solver",
    "register",
    "solve_problem",
    "solve_qp",
    "SETTINGS",
]

#: The settings and their defaults.
SETTINGS = {
    "mode": "exact",
    "backend": None,
    "max_iter": None,
    "time_budget": None,
    "feas_tol": 1e-9,
    "dual_tol": 1e-9,
}

_MODES = ("exact", "add_only")
_BACKENDS = ("cholesky", "gram_schmidt", "gram")
_SIDES = ("lower", "upper", "equal")
_F64 = np.dtype(np.float64)
_Solution = None


def _solution_class():
    global _Solution
    if _Solution is None:
        from qpsolvers import Solution

        _Solution = Solution
    return _Solution


# ------------------------------------------------------------ arguments


_DEFAULT_TUPLE = ("exact", None, None, None, 1e-9, 1e-9)


def _settings(kwargs) -> tuple:
    """(mode, backend, max_iter, time_budget, feas_tol, dual_tol), checked."""
    if not kwargs:
        return _DEFAULT_TUPLE
    unknown = [k for k in kwargs if k not in SETTINGS]
    if unknown:
        s = "s" if len(unknown) > 1 else ""
        raise QpError(
            f"unknown setting{s}: {', '.join(sorted(unknown))} "
            f"(known: {', '.join(SETTINGS)})"
        )
    get = kwargs.get
    mode = get("mode", "exact")
    if mode not in _MODES:
        raise QpError(f"mode: expected one of {', '.join(map(repr, _MODES))}, got {mode!r}")
    backend = get("backend")
    if backend is not None and backend not in _BACKENDS:
        raise QpError(
            f"backend: expected one of {', '.join(map(repr, _BACKENDS))} or None, got {backend!r}"
        )
    max_iter = get("max_iter")
    if max_iter is not None:
        if isinstance(max_iter, bool) or not isinstance(max_iter, numbers.Integral) or max_iter < 1:
            raise QpError(f"max_iter: expected a positive integer or None, got {max_iter!r}")
        # No solve reaches 2^63 iterations: a larger limit is that one.
        max_iter = min(int(max_iter), sys.maxsize)
    time_budget = get("time_budget")
    if time_budget is not None:
        time_budget = _real("time_budget", time_budget, allow_zero=True)
        if time_budget > 1e12:
            raise QpError(
                f"time_budget: expected at most 1e12 seconds (None for no limit), got {time_budget:g}"
            )
    feas_tol = _real("feas_tol", get("feas_tol", 1e-9))
    dual_tol = _real("dual_tol", get("dual_tol", 1e-9))
    return mode, backend, max_iter, time_budget, feas_tol, dual_tol


def _one_shot(data, settings):
    """The native solver of a single solve: without a backend given,
    qp-core's one-shot solve (``qp_core::OneShot``: ``solve_qp``'s presolve,
    which merges rows given as ``a x <= u`` beside ``-a x <= -l`` and takes
    rows ``+-2^k e_j`` as bounds, then cholesky, forming the Gram matrix
    once the solve turns out long); with one, the persistent solver on it."""
    if settings[1] is not None:
        return _native(data, settings)
    mode, _, max_iter, time_budget, feas_tol, dual_tol = settings
    return _OneShotSolver(*data, mode, max_iter, time_budget, feas_tol, dual_tol)


def _real(name, v, allow_zero=False) -> float:
    ok = type(v) is float or (isinstance(v, numbers.Real) and not isinstance(v, bool))
    f = float(v) if ok else math.nan
    if not (math.isfinite(f) and (f > 0 or (allow_zero and f == 0))):
        what = "a finite number >= 0" if allow_zero else "a positive finite number"
        raise QpError(f"{name}: expected {what}, got {v!r}")
    return f


def _as_f64(name, v):
    """`v` as a float64 ndarray (no copy when it is one); sparse densified."""
    if type(v) is not np.ndarray:
        if hasattr(v, "toarray") and hasattr(v, "nnz"):  # scipy.sparse
            v = v.toarray()
        else:
            try:
                v = np.asarray(v)
            except (ValueError, TypeError) as e:
                raise QpError(f"{name}: not an array of numbers ({e})") from None
    if v.dtype is not _F64 and v.dtype != _F64:
        if v.dtype.kind not in "biuf":
            raise QpError(f"{name}: expected real numbers, got dtype {v.dtype}")
        v = v.astype(np.float64)
    return v


def _matrix(name, v):
    """A 2-D float64 array; a 1-D one is one row (qpsolvers' convention)."""
    v = _as_f64(name, v)
    if v.ndim == 2:
        return v
    if v.ndim == 1 and name != "P":
        return v.reshape(1, -1)
    raise QpError(f"{name}: expected a 2-D array, got shape {v.shape}")


def _vector(name, v):
    """A 1-D float64 array; an (n, 1) or (1, n) one is flattened (qpsolvers)."""
    v = _as_f64(name, v)
    if v.ndim == 1:
        return v
    if v.ndim == 2 and (v.shape[0] == 1 or v.shape[1] == 1):
        return v.reshape(-1)
    raise QpError(f"{name}: expected a 1-D array, got shape {v.shape}")


def _data(P, q, G, h, A, b, lb, ub) -> tuple:
    """The problem's arrays, converted and checked for rank and dtype
    (sizes and values are checked by the native module)."""
    if P is None:
        raise QpError("P: missing")
    if q is None:
        raise QpError("q: missing")
    return (
        _matrix("P", P),
        _vector("q", q),
        None if G is None else _matrix("G", G),
        None if h is None else _vector("h", h),
        None if A is None else _matrix("A", A),
        None if b is None else _vector("b", b),
        None if lb is None else _vector("lb", lb),
        None if ub is None else _vector("ub", ub),
    )


def _native(data, settings) -> _NativeSolver:
    return _NativeSolver(*data, *settings)


def _solution(problem, native, answer, verbose):
    status, x, obj, iters, p1, start, solve_time, z, y, z_box = answer
    sol = _solution_class()(problem)
    sol.found = status == "optimal"
    if x is not None:
        sol.x, sol.obj, sol.z, sol.y, sol.z_box = x, obj, z, y, z_box
    setup_time = native.setup_time
    sol.build_time = setup_time
    sol.solve_time = solve_time
    sol.extras = {
        "status": status,
        "iterations": iters,
        "phase1_iterations": p1,
        "start": start,
        "backend": native.backend,
        "setup_time": setup_time,
        "solve_time": solve_time,
    }
    if verbose:
        _report(status, iters, p1, start, native.backend, setup_time, solve_time)
    return sol


def _report(status, iters, p1, start, backend, setup_time, solve_time):
    print(
        f"qp_core: {status}, {iters} iterations (+{p1} phase 1), start {start}, "
        f"backend {backend}, setup {setup_time * 1e6:.1f} us, solve {solve_time * 1e6:.1f} us",
        file=sys.stdout,
    )


def _solve_native(native, initvals):
    if initvals is None:
        return native.solve()
    return native.solve_warm(_vector("initvals", initvals))


# ----------------------------------------------------------------- API


def solve_qp(
    P,
    q,
    G=None,
    h=None,
    A=None,
    b=None,
    lb=None,
    ub=None,
    initvals=None,
    verbose=False,
    **settings,
):
    """Solve ``min 1/2 x'Px + q'x  s.t.  Gx <= h, Ax = b, lb <= x <= ub``.

    Parameters follow ``qpsolvers.solve_qp``: ``P`` (n x n, symmetric
    positive semidefinite), ``q`` (n), ``G`` (m x n, or 1-D for one row)
    with ``h`` (m, ``inf`` for no bound), ``A`` (p x n, or 1-D) with ``b``
    (p), ``lb``/``ub`` (n, ``-inf``/``inf`` for no bound; either may be
    None). Dense numpy arrays of any real dtype and memory layout, or scipy
    sparse matrices (densified). ``initvals`` is a start point (a hint: a
    start that violates a constraint is repaired). ``verbose`` prints one
    line per solve. ``settings``: ``mode``, ``backend``, ``max_iter``,
    ``time_budget``, ``feas_tol``, ``dual_tol`` (see the module docs).

    Returns the solution ``x`` (a numpy array), or ``None`` when no optimum
    was found (infeasible, unbounded, iteration or time limit, numerical
    failure; :func:`solve_problem` says which).

    Raises :class:`QpError` (a ``ValueError``) on invalid data or settings,
    with a message naming the field.
    """
    native = _one_shot(_data(P, q, G, h, A, b, lb, ub), _settings(settings))
    answer = _solve_native(native, initvals)
    if verbose:
        status, _, _, iters, p1, start, solve_time = answer[:7]
        _report(status, iters, p1, start, native.backend, native.setup_time, solve_time)
    return answer[1] if answer[0] == "optimal" else None


def solve_problem(problem, initvals=None, verbose=False, **settings):
    """Solve a ``qpsolvers.Problem``; return a ``qpsolvers.Solution``.

    The signature qpsolvers calls for a registered solver (see
    :func:`register`). The solution has ``x``, ``obj``, ``found`` (True
    for an optimum only), the multipliers ``z`` (``G x <= h``), ``y``
    (``A x = b``) and ``z_box`` (the box) with ``P x + q + G'z + A'y +
    z_box = 0`` (None for an absent constraint, all None without an
    answer), ``build_time`` and ``solve_time`` (qp-core's setup and solve,
    in seconds), and ``extras``: ``status`` (``"optimal"``,
    ``"iteration_limit"``, ``"time_limit"``, ``"infeasible"``,
    ``"unbounded"``, ``"numerical_failure"``), ``iterations``,
    ``phase1_iterations`` (spent finding a feasible start), ``start``
    (``"cold"``, ``"warm"``, ``"warm_set"``, ``"repaired"``), ``backend``,
    ``setup_time``,
    ``solve_time``. With ``iteration_limit`` and ``time_limit`` the point
    ``x`` is feasible but ``found`` is False.

    ``initvals``, ``verbose`` and ``settings`` as in :func:`solve_qp`.
    """
    data = _data(problem.P, problem.q, problem.G, problem.h, problem.A, problem.b, problem.lb, problem.ub)
    native = _one_shot(data, _settings(settings))
    return _solution(problem, native, _solve_native(native, initvals), verbose)


def register() -> None:
    """Make ``solver="qp_core"`` available in qpsolvers (idempotent).

    Adds :func:`solve_problem` to ``qpsolvers.solvers.solve_function`` and
    ``"qp_core"`` to ``qpsolvers.available_solvers`` and
    ``qpsolvers.dense_solvers``, so that
    ``qpsolvers.solve_qp(P, q, ..., solver="qp_core")`` and
    ``qpsolvers.solve_problem(problem, solver="qp_core")`` call qp_core.
    """
    import qpsolvers
    import qpsolvers.solvers

    qpsolvers.solvers.solve_function["qp_core"] = solve_problem
    for names in (qpsolvers.available_solvers, qpsolvers.dense_solvers):
        if "qp_core" not in names:
            names.append("qp_core")


class Solver:
    """A persistent qp-core solver for a sequence of QPs of fixed shapes.

    ``Solver(P, q, G=None, h=None, A=None, b=None, lb=None, ub=None,
    **settings)`` does the offline work once (the factorisation of ``P``,
    the change of variable); :meth:`update` changes the data (same shapes),
    :meth:`solve` solves, by default warm-started from the last answer's
    point and working set.

    The working set (:attr:`working_set`) is a list of ``(row, side)``
    pairs, rows numbered ``G`` first (``0..m``), then ``A`` (``m..m+p``),
    then the box (``m+p+j`` for ``x_j``); sides ``"lower"``, ``"upper"``,
    ``"equal"``. After a solve it is the answer's; setting it chooses the
    rows the next warm solve starts from.
    """

    def __init__(self, P, q, G=None, h=None, A=None, b=None, lb=None, ub=None, **settings):
        self._settings = _settings(settings)
        self._data = list(_data(P, q, G, h, A, b, lb, ub))
        self._native = _native(self._data, self._settings)
        self._problem = None
        self._x = None
        #: The last answer (a ``qpsolvers.Solution``), None before a solve.
        self.solution = None

    # -- data

    @property
    def problem(self):
        """The current QP as a ``qpsolvers.Problem``."""
        if self._problem is None:
            from qpsolvers import Problem

            self._problem = Problem(*self._data)
        return self._problem

    @property
    def n(self) -> int:
        """Number of variables."""
        return self._native.layout[0]

    @property
    def backend(self) -> str:
        """The range-space backend in use."""
        return self._native.backend

    @property
    def setup_time(self) -> float:
        """Seconds the last (re)build of the native solver took."""
        return self._native.setup_time

    def set_settings(self, **settings) -> None:
        """Replace the settings (the defaults for those not given); the
        backend cannot change after construction."""
        s = _settings(settings)
        if s[1] is not None and s[1] != self._native.backend:
            raise QpError(
                f"backend: fixed at construction ({self._native.backend!r}); build a new Solver"
            )
        mode, _, max_iter, time_budget, feas_tol, dual_tol = s
        self._native.set_settings(mode, max_iter, time_budget, feas_tol, dual_tol)
        self._settings = (mode, self._settings[1]) + s[2:]

    def update(self, P=None, q=None, G=None, h=None, A=None, b=None, lb=None, ub=None) -> None:
        """Replace some of the data; every array keeps its shape.

        ``None`` keeps the current value. ``lb``/``ub`` can be given only
        if the solver was built with a box (``-inf``/``inf`` entries for no
        bound). A change of ``P``, ``G`` or ``A`` redoes the factorisation
        and the change of variable in place (qp-core's same-shape update,
        no new solver); ``q``, ``h``, ``b``, ``lb``, ``ub`` are updated in
        place. The last
        point and working set are kept for the next warm start. On error
        nothing changes.
        """
        names = ("P", "q", "G", "h", "A", "b", "lb", "ub")
        given = (P, q, G, h, A, b, lb, ub)
        conv = (_matrix, _vector, _matrix, _vector, _matrix, _vector, _vector, _vector)
        new = list(self._data)
        changed = []
        for i, (name, v, f) in enumerate(zip(names, given, conv)):
            if v is None:
                continue
            v = f(name, v)
            old = self._data[i]
            if old is None and name in ("lb", "ub"):
                other = self._data[7 if name == "lb" else 6]
                if other is None:
                    raise QpError(f"{name}: the solver was built without a box; build a new Solver")
                old = other
            if old is None:
                pair = {"G": "G/h", "h": "G/h", "A": "A/b", "b": "A/b"}[name]
                raise QpError(f"{name}: the solver was built without {pair}; build a new Solver")
            if v.shape != old.shape:
                raise QpError(f"{name}: wrong shape, expected {old.shape}, got {v.shape}")
            new[i] = v
            changed.append(name)
        if not changed:
            return
        if any(c in ("P", "G", "A") for c in changed):
            self._update_matrices(new, changed)
        else:
            self._update_vectors(new, changed)
        self._data = new
        self._problem = None

    def _update_matrices(self, new, changed) -> None:
        """Apply a change of P, G or A (and whatever else changed), all or
        nothing.

        The matrices go through qp-core's same-shape update
        (``QpSolver::update_matrices``: the change of variable redone in
        place, no new solver); the vectors as ``_update_vectors`` does, and
        back to their old values if the matrices are refused.
        """
        vectors = [c for c in changed if c not in ("P", "G", "A")]
        if vectors:
            self._update_vectors(new, vectors)
        rows = any(c in ("G", "A") for c in changed)
        try:
            self._native.set_matrices(
                new[0] if "P" in changed else None,
                new[2] if rows else None,
                new[4] if rows else None,
            )
        except Exception:
            if vectors:
                self._update_vectors(self._data, vectors)
            raise

    def _update_vectors(self, new, changed) -> None:
        """Apply a change of q, h, b, lb, ub in place (all or nothing)."""
        native, old = self._native, self._data
        done = []
        try:
            if "q" in changed:
                native.set_q(new[1])
                done.append("q")
            if "h" in changed or "b" in changed:
                native.set_row_bounds(new[3], new[5])
                done.append("rows")
            if "lb" in changed or "ub" in changed:
                native.set_box(*self._box(new))
        except Exception:
            if "q" in done:
                native.set_q(old[1])
            if "rows" in done:
                native.set_row_bounds(old[3], old[5])
            raise

    @staticmethod
    def _box(data):
        n = data[1].shape[0]
        lb = data[6] if data[6] is not None else np.full(n, -np.inf)
        ub = data[7] if data[7] is not None else np.full(n, np.inf)
        return lb, ub

    # -- solving

    def solve(self, warm=True, initvals=None, verbose=False):
        """Solve the current QP; return a ``qpsolvers.Solution`` (as
        :func:`solve_problem`'s).

        ``warm=True`` starts from ``initvals`` if given, else from the last
        answer's point, with the current :attr:`working_set` (a start that
        violates a constraint is repaired, never refused); the first solve,
        or ``warm=False``, is cold (``initvals`` alone still gives a start
        point). The answer's working set becomes :attr:`working_set`.
        """
        native = self._native
        x0 = initvals if initvals is not None else (self._x if warm else None)
        if x0 is None and warm and native.get_working_set():
            x0 = np.zeros(self.n)
        if not warm and initvals is None:
            answer = native.solve()
        elif x0 is None:
            answer = native.solve()
        else:
            if not warm:
                native.set_working_set([])
            answer = native.solve_warm(_vector("initvals", x0))
        sol = _solution(self.problem, native, answer, verbose)
        if answer[1] is not None:
            self._x = answer[1]
        self.solution = sol
        return sol

    @property
    def working_set(self):
        """The working set as ``[(row, side), ...]`` (see the class docs)."""
        return self._native.get_working_set()

    @working_set.setter
    def working_set(self, pairs) -> None:
        try:
            items = [(r, s) for r, s in pairs]
        except (TypeError, ValueError):
            raise QpError("working_set: expected a sequence of (row, side) pairs") from None
        checked = []
        for k, (r, s) in enumerate(items):
            if isinstance(r, bool) or not isinstance(r, numbers.Integral) or r < 0:
                raise QpError(f"working_set[{k}]: row {r!r} is not a row number (an int >= 0)")
            if s not in _SIDES:
                raise QpError(
                    f"working_set[{k}]: unknown side {s!r} (expected \"lower\", \"upper\" or \"equal\")"
                )
            checked.append((int(r), s))
        self._native.set_working_set(checked)
