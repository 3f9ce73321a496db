#!/usr/bin/env python3
"""qpbenchmark's own run and report on a test set, with qp_core beside the field.

    python qpbenchmark_qp_core.py DIR [--out OUT_DIR] [--settings S,...]
                                  [--solvers a,b,...] [--test-set FILE.py]
                                  [--rerun] [--author NAME]

DIR is a qpbenchmark test-set directory holding its TestSet class (e.g. a
clone of https://github.com/qpsolvers/mpc_qpbenchmark). The script

1. registers qp_core with qpsolvers (`qp_core.register()`: its
   `solve_function`, `available_solvers`, `dense_solvers`) and with
   qpbenchmark (`SolverSettings.IMPLEMENTED_SOLVERS`: a test set skips the
   solvers whose settings it does not know);
2. loads the test set (its class is instantiated after 1, so qp_core is
   among its solvers beside every solver qpsolvers finds and qpbenchmark
   implements) and gives qp_core its settings in every settings group
   (see `configure`);
3. runs `qpbenchmark.run.run` (each problem, solver and settings group
   once, timed by qpbenchmark: perf_counter around
   `qpsolvers.solve_problem`) into OUT_DIR/results.csv, and writes
   qpbenchmark's report (`qpbenchmark.report.Report`: success rates,
   shifted geometric means of runtime and residuals) to OUT_DIR/<test set>.md;
4. writes OUT_DIR/summary.md: per settings group, each solver's success
   rate and runtime shifted geometric mean as qpbenchmark computes them
   (shift 10 s, a solver that found no solution counted at the time limit;
   relative to the best, and in absolute time), plus the shifted geometric
   mean with a 10 us shift over the problems every solver solves.

How qpbenchmark's `eps_abs` maps onto qp_core: qpbenchmark asks for absolute
primal and dual residuals and duality gap below eps_abs (1e-9 high, 1e-6
mid, 1e-3 low; no tolerance in "default"). qp_core's `feas_tol` and
`dual_tol` are relative tolerances of the working-set decisions and of the
end-of-solve certificate, not a stopping accuracy: an active-set answer is
exact up to rounding whatever they are, and loosening them buys no speed,
only residuals closer to eps_abs. So `feas_tol = dual_tol = min(eps_abs,
1e-9)` (1e-9, qp_core's default, in every group of the standard
settings), and `time_budget` = the group's time limit (qpbenchmark's
`set_time_limit` for the solvers that have one).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
from pathlib import Path
from typing import Dict, List

import numpy as np
import qpsolvers
from qpbenchmark.report import Report
from qpbenchmark.results import Results
from qpbenchmark.run import run
from qpbenchmark.shgeom import shgeom
from qpbenchmark.solver_settings import SolverSettings
from qpbenchmark.utils import get_cpu_info_summary, get_solver_versions

import qp_core

sys.path.insert(0, str(Path(__file__).resolve().parent))
import to_qp_json as conv  # noqa: E402

SOLVER = "qp_core"
DEFAULT_TOL = 1e-9
SHIFT_COMMON_S = 1e-5  # 10 us, for the common-problems mean


def _shgeom(v, shift: float) -> float:
    """The shifted geometric mean for any shift > 0 (qpbenchmark's refuses
    shifts below 1)."""
    v = np.asarray(v, dtype=float)
    return float(np.exp(np.mean(np.log(v + shift))) - shift)


def register() -> None:
    """qp_core in qpsolvers and in qpbenchmark's known solvers."""
    qp_core.register()
    SolverSettings.IMPLEMENTED_SOLVERS.add(SOLVER)


def configure(test_set) -> Dict[str, Dict[str, float]]:
    """Give qp_core its settings in every settings group of `test_set`.

    The group's eps_abs is read back from what qpbenchmark's
    `set_eps_abs` wrote for DAQP (`primal_tol`), so that a test set with
    its own groups is followed too.
    """
    out = {}
    for name, settings in test_set.solver_settings.items():
        eps = settings.get_param("daqp", "primal_tol", None)
        tol = DEFAULT_TOL if eps is None else min(float(eps), DEFAULT_TOL)
        settings.set_param(SOLVER, "feas_tol", tol)
        settings.set_param(SOLVER, "dual_tol", tol)
        settings.set_param(SOLVER, "time_budget", float(test_set.tolerances[name].runtime))
        out[name] = dict(settings[SOLVER])
    return out


def load_test_set(directory: str, module_file: str | None):
    cls = conv._find_test_set_class(Path(directory), Path(module_file) if module_file else None)
    if cls is None:
        raise SystemExit(f"{directory}: no qpbenchmark.TestSet subclass in its *.py files")
    return cls()


def summarize(results: Results, test_set, groups: List[str], command: str, qp_settings) -> str:
    df = results.df.copy()
    df = df.fillna(value=np.nan)
    lines = [
        f"# qpbenchmark on `{type(test_set).__name__}` with qp_core",
        "",
        f"Command: `{command}`",
        "",
        f"Machine: {get_cpu_info_summary()}, {platform.system()} {platform.machine()}, "
        f"Python {platform.python_version()}",
        "",
        "Success: found, primal residual, dual residual and duality gap below the group's "
        "tolerances (qpbenchmark). Runtime: qpbenchmark's shifted geometric mean (shift 10 s, "
        "not found counted at the time limit), relative to the best and absolute; "
        f"`common` is the shifted geometric mean with a {SHIFT_COMMON_S * 1e6:g} us shift over "
        "the problems every listed solver solves in that group.",
    ]
    for group in groups:
        tol = test_set.tolerances[group]
        g = df[df["settings"] == group]
        if g.empty:
            continue
        ok = (
            g["found"].astype(bool)
            & (g["primal_residual"] < tol.primal)
            & (g["dual_residual"] < tol.dual)
            & (g["duality_gap"] < tol.gap)
        )
        g = g.assign(success=ok)
        solvers = sorted(set(g["solver"]))
        problems = sorted(set(g["problem"]))
        absolute = {}
        for s in solvers:
            gs = g[g["solver"] == s]
            v = np.where(gs["found"].astype(bool), gs["runtime"], tol.runtime)
            absolute[s] = shgeom(np.asarray(v, dtype=float), 10.0)
        best = min(absolute.values())
        common = [
            p for p in problems if all(g[(g["solver"] == s) & (g["problem"] == p)]["success"].all() for s in solvers)
        ]
        lines += [
            "",
            f"## {group} (primal {tol.primal:g}, dual {tol.dual:g}, gap {tol.gap:g}, "
            f"time limit {tol.runtime:g} s)",
            "",
            f"| solver | success % | solved | runtime (shgeom, relative) | runtime (shgeom, us) | "
            f"common {len(common)} (us) |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for s in solvers:
            gs = g[g["solver"] == s]
            n_ok = int(gs["success"].sum())
            com = g[(g["solver"] == s) & g["problem"].isin(common)]["runtime"].to_numpy(dtype=float)
            com_mean = _shgeom(com, SHIFT_COMMON_S) * 1e6 if len(com) else math.nan
            lines.append(
                f"| {s} | {100.0 * n_ok / len(gs):.1f} | {n_ok} / {len(gs)} | "
                f"{absolute[s] / best:.2f} | {absolute[s] * 1e6:.1f} | {com_mean:.1f} |"
            )
        fails = g[(g["solver"] == SOLVER) & ~g["success"]]
        if len(fails):
            lines += ["", f"qp_core failures: " + ", ".join(
                f"{r.problem} (found {bool(r.found)}, primal {r.primal_residual:.1e}, "
                f"dual {r.dual_residual:.1e}, gap {r.duality_gap:.1e})"
                for r in fails.itertuples()
            )]
    versions = get_solver_versions(sorted(set(df["solver"])))
    lines += [
        "",
        "## Versions and settings",
        "",
        "Solvers: " + ", ".join(f"{s} {v}" for s, v in sorted(versions.items())) + ".",
        f"qpsolvers {qpsolvers.__version__}, qpbenchmark {conv._version('qpbenchmark')}, "
        f"numpy {np.__version__}.",
        "",
        "qp_core settings per group: "
        + "; ".join(f"{k}: `{v}`" for k, v in qp_settings.items())
        + ".",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dir", help="test-set directory (e.g. a clone of qpsolvers/mpc_qpbenchmark)")
    parser.add_argument("--out", default="out/qpbenchmark", help="output directory (default out/qpbenchmark)")
    parser.add_argument(
        "--settings",
        default=None,
        help="comma-separated settings groups (default: all of the test set's: "
        "default, high_accuracy, low_accuracy, mid_accuracy)",
    )
    parser.add_argument("--solvers", default=None, help="comma-separated (default: qp_core and every solver qpsolvers finds)")
    parser.add_argument("--test-set", metavar="FILE.py", help="the test-set module (default: found in DIR)")
    parser.add_argument("--rerun", action="store_true", help="rerun instances already in OUT_DIR/results.csv")
    parser.add_argument("--author", default="qp-core", help="author line of qpbenchmark's report")
    args = parser.parse_args(argv)

    register()
    test_set = load_test_set(args.dir, args.test_set)
    if args.solvers:
        wanted = {s.strip() for s in args.solvers.split(",") if s.strip()}
        missing = wanted - set(test_set.solvers)
        if missing:
            raise SystemExit(f"--solvers: not available: {', '.join(sorted(missing))} (have {sorted(test_set.solvers)})")
        test_set.solvers = wanted
    groups = list(test_set.solver_settings)
    if args.settings:
        groups = [s.strip() for s in args.settings.split(",") if s.strip()]
        unknown = [s for s in groups if s not in test_set.solver_settings]
        if unknown:
            raise SystemExit(f"--settings: unknown group(s) {unknown} (have {list(test_set.solver_settings)})")
        # qpbenchmark's report covers every group of the test set: keep the chosen ones.
        test_set.solver_settings = {g: test_set.solver_settings[g] for g in groups}
    qp_settings = configure(test_set)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = Results(out / "results.csv", test_set)
    for group in groups:
        run(test_set, results, only_settings=group, rerun=args.rerun)
    name = (Path(args.test_set).stem if args.test_set else type(test_set).__module__)
    Report(args.author, results).write(str(out / f"{name}.md"))
    command = " ".join(["python", *sys.argv]) if argv is None else " ".join(argv)
    summary = summarize(results, test_set, groups, command, qp_settings)
    (out / "summary.md").write_text(summary)
    print(summary)
    print(f"wrote {out / 'results.csv'}, {out / (name + '.md')} and {out / 'summary.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
