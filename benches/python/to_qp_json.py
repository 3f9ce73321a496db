#!/usr/bin/env python3
"""Convert the problems of a qpbenchmark test set to `qp solve`'s JSON format.

    python to_qp_json.py DIR OUT_DIR [--only NAME ...] [--ref clarabel]

DIR is a test-set directory such as a clone of qpsolvers/mpc_qpbenchmark
(see `load_problems` for the layouts understood). One OUT_DIR/NAME.json per
problem; with `--ref SOLVER`, also OUT_DIR/NAME.ref.json holding that
solver's high-accuracy optimum (objective, x, its residuals), as qpbenchmark
runs it, for tests to compare against.

Mapping of a qpsolvers problem (P, q, G, h, A, b, lb, ub) to the JSON:
H = P (dense), g = q, rows = [G; A] with lb = [-inf ...; b] and
ub = [h; b], x_lb = lb, x_ub = ub; infinite entries become null. Back from
`qp solve`'s answer (H x + g = sum_i multiplier_i a_i): z = -multiplier on
the G rows, y = -multiplier on the A rows, z_box = -multiplier on the
bounds, zero for rows not listed, so that P x + q + G'z + A'y + z_box = 0
as qpsolvers wants.

This file is also the library of mpc_success.py (loading, conversion,
high-accuracy settings).
"""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import json
import math
import sys
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional

import numpy as np
import qpbenchmark
import qpsolvers
import scipy.sparse as sp
from qpbenchmark import Problem

SETTINGS = "high_accuracy"


# ---------------------------------------------------------------- loading


def _find_test_set_class(directory: Path, module_file: Optional[Path]):
    """The qpbenchmark.TestSet subclass defined in DIR's Python file, or None.

    With `module_file` given, that file; else DIR/<basename of DIR>.py if it
    exists, else the only *.py of DIR that defines a TestSet subclass.
    """
    if module_file is not None:
        candidates = [module_file]
    else:
        own = directory / f"{directory.resolve().name}.py"
        candidates = [own] if own.is_file() else sorted(directory.glob("*.py"))
    found = []
    sys.path.insert(0, str(directory.resolve()))
    try:
        for path in candidates:
            name = path.stem
            spec = importlib.util.spec_from_file_location(name, path)
            if spec is None or spec.loader is None:
                continue
            module = importlib.util.module_from_spec(spec)
            sys.modules.setdefault(name, module)
            try:
                spec.loader.exec_module(module)
            except Exception as exn:  # a script that is not a test set
                if module_file is not None:
                    raise
                print(f"note: skipping {path.name}: {exn}", file=sys.stderr)
                continue
            for _, cls in inspect.getmembers(module, inspect.isclass):
                if (
                    issubclass(cls, qpbenchmark.TestSet)
                    and cls.__module__ == module.__name__
                    and not inspect.isabstract(cls)
                ):
                    found.append(cls)
    finally:
        sys.path.pop(0)
    if len(found) == 1:
        return found[0]
    if len(found) > 1 and module_file is None:
        names = ", ".join(c.__name__ for c in found)
        raise SystemExit(
            f"{directory}: several test sets ({names}); pick one with --test-set FILE.py"
        )
    if module_file is not None:
        raise SystemExit(f"{module_file}: no qpbenchmark.TestSet subclass in it")
    return None


class _DefaultSettings(qpbenchmark.TestSet):
    """qpbenchmark's own default tolerances and solver settings."""

    description = "defaults"
    title = "defaults"
    sparse_only = False

    def __iter__(self):
        return iter(())


def load_test_set(directory: str, module_file: Optional[str] = None):
    """(problems, test_set) of a test-set directory.

    Layouts: a Python file in DIR defining a qpbenchmark.TestSet subclass
    (the class is instantiated and iterated: it loads its own files), or,
    without one, DIR/data/*.npz or DIR/*.npz read with
    qpbenchmark.Problem.load (the .npz files hold pickled None for absent
    fields: never read them with a bare np.load). `test_set` is the
    instance whose settings and tolerances apply (qpbenchmark's defaults for
    the bare-files layout). Problems are sorted by name.
    """
    d = Path(directory)
    if not d.is_dir():
        raise SystemExit(f"{directory}: not a directory")
    cls = _find_test_set_class(d, Path(module_file) if module_file else None)
    if cls is not None:
        test_set = cls()
        problems = list(test_set)
    else:
        files = sorted((d / "data").glob("*.npz")) or sorted(d.glob("*.npz"))
        if not files:
            raise SystemExit(
                f"{directory}: no test-set class in a *.py file and no data/*.npz or *.npz"
            )
        test_set = _DefaultSettings()
        problems = [Problem.load(str(f)) for f in files]
    problems.sort(key=lambda p: _natural_key(p.name))
    return problems, test_set


def _natural_key(name: str):
    head = name.rstrip("0123456789")
    tail = name[len(head):]
    return (head, int(tail) if tail else -1, name)


def select(problems: List[Problem], only: Optional[Iterable[str]]) -> List[Problem]:
    """The problems named in `only` (all when None); unknown names are an error."""
    if not only:
        return problems
    wanted = list(only)
    names = {p.name for p in problems}
    missing = [w for w in wanted if w not in names]
    if missing:
        raise SystemExit(f"--only: not in the test set: {', '.join(missing)}")
    return [p for p in problems if p.name in set(wanted)]


def high_accuracy_settings(test_set, solver: str) -> Dict[str, Any]:
    """The keyword arguments qpbenchmark passes to `solver` at high accuracy.

    Taken from the test set's own `solver_settings` (qpbenchmark's
    TestSet.define_solver_settings: set_eps_abs(1e-9), set_eps_rel(0),
    check_duality_gap for piqp and proxqp, the time limit where supported).
    """
    return dict(test_set.solver_settings[SETTINGS][solver])


def tolerances(test_set):
    """qpbenchmark's high-accuracy Tolerance (primal, dual, gap, runtime)."""
    return test_set.tolerances[SETTINGS]


# ------------------------------------------------------------- conversion


def _dense(M):
    if M is None:
        return None
    if sp.issparse(M):
        M = M.toarray()
    return np.asarray(M, dtype=float)


def _vec(v):
    return None if v is None else np.asarray(v, dtype=float).reshape(-1)


def _bound(v: float):
    return None if math.isinf(v) else float(v)


def problem_to_json(problem: Problem) -> Dict[str, Any]:
    """The `qp solve` problem object of a qpsolvers problem (see module doc)."""
    P, q, G, h, A, b, lb, ub = problem.unpack()
    P, G, A = _dense(P), _dense(G), _dense(A)
    q, h, b, lb, ub = _vec(q), _vec(h), _vec(b), _vec(lb), _vec(ub)
    n = q.shape[0]
    for label, v in (("q", q), ("P", P), ("G", G), ("A", A), ("b", b)):
        if v is not None and not np.isfinite(v).all():
            raise ValueError(f"{problem.name}: {label} has non-finite entries")
    rows, rlb, rub = [], [], []
    if G is not None and G.shape[0] > 0:
        rows.extend(G.tolist())
        rlb.extend([None] * G.shape[0])
        rub.extend(_bound(v) for v in h)
    if A is not None and A.shape[0] > 0:
        rows.extend(A.tolist())
        rlb.extend(float(v) for v in b)
        rub.extend(float(v) for v in b)
    out: Dict[str, Any] = {"name": problem.name, "H": P.tolist(), "g": q.tolist()}
    if rows:
        out["A"], out["lb"], out["ub"] = rows, rlb, rub
    if lb is not None:
        out["x_lb"] = [_bound(v) for v in lb]
    if ub is not None:
        out["x_ub"] = [_bound(v) for v in ub]
    assert len(out["H"]) == n
    return out


def dumps_problem(obj: Dict[str, Any]) -> str:
    """JSON text, one matrix row a line; floats round-trip exactly."""

    def num(v):
        return "null" if v is None else json.dumps(v, allow_nan=False)

    def vec(v):
        return "[" + ",".join(num(x) for x in v) + "]"

    parts = []
    for key, value in obj.items():
        if key in ("H", "A"):
            body = ",\n  ".join(vec(r) for r in value)
            parts.append(f'"{key}": [\n  {body}\n ]')
        elif isinstance(value, list):
            parts.append(f'"{key}": {vec(value)}')
        else:
            parts.append(f'"{key}": {json.dumps(value)}')
    return "{" + ",\n ".join(parts) + "\n}\n"


def row_counts(problem: Problem):
    """(n, rows of G, rows of A, whether there are bounds)."""
    P, q, G, h, A, b, lb, ub = problem.unpack()
    mg = 0 if G is None else G.shape[0]
    ma = 0 if A is None else A.shape[0]
    return len(q), mg, ma, (lb is not None or ub is not None)


def solution_from_qp(problem: Problem, answer: Optional[Dict[str, Any]]) -> qpsolvers.Solution:
    """A qpsolvers.Solution from `qp solve`'s JSON answer (None: no answer).

    found is True only for status "optimal"; multipliers as in the module doc.
    """
    sol = qpsolvers.Solution(problem)
    sol.found = False
    if answer is None or answer.get("x") is None:
        return sol
    n, mg, ma, has_box = row_counts(problem)
    x = np.asarray(answer["x"], dtype=float)
    z = np.zeros(mg) if mg else None
    y = np.zeros(ma) if ma else None
    z_box = np.zeros(n) if has_box else None
    for a in answer.get("active", []):
        i, lam = int(a["row"]), float(a["multiplier"])
        if i < mg:
            z[i] = -lam
        elif i < mg + ma:
            y[i - mg] = -lam
        else:
            j = i - mg - ma
            if z_box is None or not 0 <= j < n:
                raise ValueError(f"{problem.name}: active row {i} out of range")
            z_box[j] = -lam
    sol.x, sol.z, sol.y, sol.z_box = x, z, y, z_box
    sol.obj = answer.get("objective")
    sol.found = answer.get("status") == "optimal"
    return sol


def objective(problem: Problem, x) -> float:
    """1/2 x'Px + q'x."""
    P = _dense(problem.P)
    x = np.asarray(x, dtype=float)
    return float(0.5 * x.dot(P.dot(x)) + _vec(problem.q).dot(x))


def residuals(sol: qpsolvers.Solution):
    """(primal_residual, dual_residual, duality_gap) as qpsolvers computes them."""
    return (
        float(sol.primal_residual()),
        float(sol.dual_residual()),
        float(sol.duality_gap()),
    )


# -------------------------------------------------------------------- CLI


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description="Convert a qpbenchmark test set to qp solve's JSON problems."
    )
    parser.add_argument("dir", help="test-set directory (e.g. a clone of qpsolvers/mpc_qpbenchmark)")
    parser.add_argument("out_dir", help="where to write NAME.json (created)")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="convert only these problems")
    parser.add_argument("--test-set", metavar="FILE.py", help="the test-set module to load (default: found in DIR)")
    parser.add_argument(
        "--ref",
        metavar="SOLVER",
        help="also write NAME.ref.json: SOLVER's optimum at qpbenchmark's high accuracy",
    )
    args = parser.parse_args(argv)

    problems, test_set = load_test_set(args.dir, args.test_set)
    problems = select(problems, args.only)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for problem in problems:
        text = dumps_problem(problem_to_json(problem))
        path = out / f"{problem.name}.json"
        path.write_text(text)
        line = f"{path}  {len(text) / 1e6:.2f} MB"
        if args.ref:
            kwargs = high_accuracy_settings(test_set, args.ref)
            sol = qpsolvers.solve_problem(_as_qpbenchmark_passes(problem, args.ref), solver=args.ref, **kwargs)
            if not sol.found or sol.x is None:
                raise SystemExit(f"{problem.name}: {args.ref} found no solution")
            rp, rd, rg = residuals(sol)
            ref = {
                "name": problem.name,
                "solver": args.ref,
                "solver_version": _version(args.ref),
                "settings": {k: v for k, v in kwargs.items() if _jsonable(v)},
                "objective": objective(problem, sol.x),
                "primal_residual": rp,
                "dual_residual": rd,
                "duality_gap": rg,
                "x": [float(v) for v in sol.x],
            }
            (out / f"{problem.name}.ref.json").write_text(json.dumps(ref, indent=1) + "\n")
            line += f"  ref {args.ref}: objective {ref['objective']:.17g} (residuals {rp:.1e} {rd:.1e} {rg:.1e})"
        print(line)
    return 0


def _as_qpbenchmark_passes(problem: Problem, solver: str) -> Problem:
    """Sparse matrices for sparse-only solvers, as qpbenchmark's time_solve_problem."""
    if solver in qpsolvers.sparse_solvers and solver not in qpsolvers.dense_solvers:
        return problem.to_sparse()
    return problem


def _jsonable(v) -> bool:
    try:
        json.dumps(v, allow_nan=False)
        return True
    except (TypeError, ValueError):
        return False


def _version(solver: str) -> str:
    from importlib import metadata

    dist = {"proxqp": "proxsuite"}.get(solver, solver)
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "unknown"


if __name__ == "__main__":
    sys.exit(main())
