#!/usr/bin/env python3
"""Does `qp solve` succeed on a qpbenchmark test set the way qpbenchmark judges?

    python mpc_success.py DIR [--qp PATH] [--solvers ours,daqp,quadprog,proxqp,piqp,clarabel]
                              [--out OUT_DIR] [--tol 1e-9] [--only NAME ...]

DIR is a test-set directory, e.g. a clone of qpsolvers/mpc_qpbenchmark (the
layouts are those of to_qp_json.load_test_set). For each problem:

* ours: the problem is written in qp's JSON format to a temporary file and
  solved by `PATH solve FILE`; the answer becomes a qpsolvers.Solution
  (x, z, y, z_box from the multipliers, found = status "optimal");
* each peer: qpsolvers.solve_problem with the keyword arguments qpbenchmark
  itself passes at "high_accuracy" (read from the test set's
  solver_settings, i.e. qpbenchmark's TestSet.define_solver_settings), timed
  by qpbenchmark.utils.time_solve_problem (perf_counter around the call).

Success is qpbenchmark's: found and Solution.primal_residual(),
dual_residual(), duality_gap() all < tol (qpbenchmark compares with a
strict "<"; its high-accuracy tolerance is 1e-9).

Writes OUT_DIR/results.csv and OUT_DIR/summary.md and prints the summary.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np
import qpbenchmark
import qpsolvers
from qpbenchmark.utils import time_solve_problem

sys.path.insert(0, str(Path(__file__).resolve().parent))
import to_qp_json as conv  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SOLVERS = "ours,daqp,quadprog,proxqp,piqp,clarabel"
SHIFT_S = 1e-5  # shift of the shifted geometric mean of runtimes: 10 us

FIELDS = [
    "problem",
    "solver",
    "n",
    "m_ineq",
    "m_eq",
    "box",
    "success",
    "found",
    "status",
    "primal_residual",
    "dual_residual",
    "duality_gap",
    "objective",
    "time_s",
    "wall_s",
    "iterations",
    "message",
]


def run_ours(problem, qp: str, timeout: float, extra: List[str]) -> Dict[str, Any]:
    """Solve with `qp solve`; the result row (without problem/solver/sizes)."""
    text = conv.dumps_problem(conv.problem_to_json(problem))
    with tempfile.TemporaryDirectory(prefix="mpc-success-") as tmp:
        path = os.path.join(tmp, f"{problem.name}.json")
        with open(path, "w") as f:
            f.write(text)
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(
                [qp, "solve", path, *extra],
                capture_output=True,
                text=True,
                timeout=timeout,
            )
        except subprocess.TimeoutExpired:
            wall = time.perf_counter() - t0
            sol = conv.solution_from_qp(problem, None)
            return _row(sol, "timeout", math.nan, wall, None, f"no answer in {timeout:g} s")
        wall = time.perf_counter() - t0
    answer = None
    message = ""
    if proc.stdout.strip():
        try:
            answer = json.loads(proc.stdout)
        except json.JSONDecodeError as exn:
            message = f"unparsable stdout: {exn}"
    if answer is None:
        err = proc.stderr.strip().splitlines()
        message = message or (err[-1] if err else f"exit {proc.returncode}, no output")
        message = message.removeprefix("qp: error: ")
        status = (
            "numerical_failure"
            if message.startswith("numerical failure")
            else f"invalid_input(exit {proc.returncode})"
        )
        sol = conv.solution_from_qp(problem, None)
        return _row(sol, status, math.nan, wall, None, message)
    sol = conv.solution_from_qp(problem, answer)
    return _row(
        sol,
        answer.get("status", "?"),
        float(answer.get("solve_time_s", math.nan)),
        wall,
        answer.get("iterations"),
        message,
    )


def run_peer(problem, solver: str, kwargs: Dict[str, Any]) -> Dict[str, Any]:
    """Solve with a qpsolvers backend as qpbenchmark does; the result row."""
    sol, runtime = time_solve_problem(problem, solver, **kwargs)
    status = "found" if sol.found else "not_found"
    iters = None
    info = sol.extras.get("info") if isinstance(sol.extras, dict) else None
    if info is not None and hasattr(info, "iter"):
        iters = getattr(info, "iter")
    return _row(sol, status, runtime, runtime, iters, "")


def _row(sol, status, time_s, wall_s, iterations, message) -> Dict[str, Any]:
    found = bool(sol.found)
    rp, rd, rg = conv.residuals(sol)
    obj = conv.objective(sol.problem, sol.x) if found and sol.x is not None else math.nan
    return {
        "found": found,
        "status": status,
        "primal_residual": rp,
        "dual_residual": rd,
        "duality_gap": rg,
        "objective": obj,
        "time_s": time_s,
        "wall_s": wall_s,
        "iterations": "" if iterations is None else iterations,
        "message": message,
    }


def judge(row: Dict[str, Any], tol: float) -> bool:
    """qpbenchmark's found_and_valid."""
    return bool(
        row["found"]
        and row["primal_residual"] < tol
        and row["dual_residual"] < tol
        and row["duality_gap"] < tol
    )


def failed_residuals(row: Dict[str, Any], tol: float) -> List[str]:
    """Which of the three residuals are not below tol."""
    out = []
    for key, short in (
        ("primal_residual", "primal"),
        ("dual_residual", "dual"),
        ("duality_gap", "gap"),
    ):
        v = row[key]
        if not (v < tol):
            out.append(f"{short} {_fmt(v)}")
    return out


def classify_failure(row: Dict[str, Any], tol: float) -> str:
    """One line: the status, and which residual failed (or why there is none)."""
    if not row["found"] and row["status"] in ("optimal",):
        return "optimal?"  # not reached: found follows optimal
    if row["status"] != "optimal" and not math.isfinite(row["primal_residual"]):
        why = f": {row['message']}" if row["message"] else ""
        return f"{row['status']} (no solution judged){why}"
    bad = failed_residuals(row, tol)
    return f"{row['status']}; failed: {', '.join(bad) if bad else 'none?'}"


def _fmt(v) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf"
        return f"{v:.1e}"
    return str(v)


def _short(msg: str, width: int = 90) -> str:
    msg = msg.replace("|", "/")
    return msg if len(msg) <= width else msg[: width - 3] + "..."


def shgeom(values: List[float], shift: float) -> float:
    """Shifted geometric mean (qpbenchmark's formula, any shift > 0)."""
    v = np.asarray(values, dtype=float)
    return float(np.exp(np.sum(np.log(v + shift)) / len(v)) - shift)


def summarize(
    rows: List[Dict[str, Any]],
    solvers: List[str],
    problems: List[str],
    tol: float,
    qp: str,
    directory: str,
    settings: Dict[str, Dict[str, Any]],
) -> str:
    by = {(r["problem"], r["solver"]): r for r in rows}
    total = len(problems)
    common = [p for p in problems if all(by[(p, s)]["success"] for s in solvers)]
    means = {}
    for s in solvers:
        if common:
            means[s] = shgeom([by[(p, s)]["time_s"] for p in common], SHIFT_S)
    best = min(means.values()) if means else math.nan

    lines = [
        f"# qpbenchmark-style success on `{Path(directory).resolve().name}`",
        "",
        f"Success: found and primal residual, dual residual, duality gap all < {tol:g} "
        "(qpsolvers.Solution; qpbenchmark high accuracy). "
        f"Time: shifted geometric mean (shift {SHIFT_S * 1e6:g} us) over the "
        f"{len(common)} problems every listed solver solves; ours is `solve_time_s` "
        "(setup and solve inside `qp`, no JSON parsing), peers are perf_counter "
        "around qpsolvers.solve_problem.",
        "",
        "| solver | success % | solved / total | shgeom time (us) | relative |",
        "|---|---:|---:|---:|---:|",
    ]
    for s in solvers:
        ok = sum(1 for p in problems if by[(p, s)]["success"])
        pct = 100.0 * ok / total if total else math.nan
        t = means.get(s, math.nan)
        rel = t / best if best and not math.isnan(t) else math.nan
        lines.append(f"| {s} | {pct:.1f} | {ok} / {total} | {t * 1e6:.1f} | {rel:.2f} |")
    if "ours" in solvers and common:
        wall = shgeom([by[(p, "ours")]["wall_s"] for p in common], SHIFT_S)
        lines += [
            "",
            f"Ours, wall time of the whole `qp solve` subprocess (start, JSON parse, "
            f"solve, output) on the same problems: {wall * 1e6:.0f} us (shgeom).",
        ]
    if "ours" in solvers:
        fails = [by[(p, "ours")] for p in problems if not by[(p, "ours")]["success"]]
        lines += ["", f"## Failures of ours ({len(fails)})", ""]
        if fails:
            lines += [
                "| problem | n | rows | status | primal | dual | gap | failed | message |",
                "|---|---:|---:|---|---:|---:|---:|---|---|",
            ]
            for r in fails:
                bad = ", ".join(failed_residuals(r, tol)) if r["found"] or math.isfinite(
                    r["primal_residual"]
                ) else "no solution"
                lines.append(
                    f"| {r['problem']} | {r['n']} | {r['m_ineq'] + r['m_eq']} | {r['status']} "
                    f"| {_fmt(r['primal_residual'])} | {_fmt(r['dual_residual'])} "
                    f"| {_fmt(r['duality_gap'])} | {bad} | {_short(r['message'])} |"
                )
        else:
            lines.append("none")
    for s in solvers:
        if s == "ours":
            continue
        fails = [by[(p, s)] for p in problems if not by[(p, s)]["success"]]
        if fails:
            lines += ["", f"Failures of {s}: " + "; ".join(
                f"{r['problem']} ({classify_failure(r, tol)})" for r in fails
            )]
    lines += ["", "## Run", ""]
    if "ours" in solvers:
        lines.append(f"- ours: `{qp} solve FILE`")
    for s in solvers:
        if s != "ours":
            lines.append(f"- {s} {conv._version(s)} settings: `{settings[s]}`")
    lines.append(
        f"- qpsolvers {qpsolvers.__version__}, qpbenchmark {conv._version('qpbenchmark')}"
    )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description="qpbenchmark-style success rate of `qp solve` and peer solvers."
    )
    parser.add_argument("dir", help="test-set directory (e.g. a clone of qpsolvers/mpc_qpbenchmark)")
    parser.add_argument(
        "--qp",
        default=str(REPO_ROOT / "target" / "release" / "qp"),
        help="the qp binary (default: target/release/qp of this repository)",
    )
    parser.add_argument("--solvers", default=DEFAULT_SOLVERS, help=f"comma-separated (default {DEFAULT_SOLVERS})")
    parser.add_argument("--out", default="out/mpc-success", help="output directory (default out/mpc-success)")
    parser.add_argument("--tol", type=float, default=None, help="success tolerance (default: the test set's high-accuracy tolerance, 1e-9)")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="only these problems")
    parser.add_argument("--test-set", metavar="FILE.py", help="the test-set module to load (default: found in DIR)")
    parser.add_argument(
        "--repeat",
        type=int,
        default=1,
        metavar="K",
        help="solve each problem K times per solver and keep the fastest time "
        "(success is judged on the first run; default 1, one call as qpbenchmark)",
    )
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds per `qp solve` (default 60)")
    parser.add_argument(
        "--qp-arg",
        action="append",
        default=[],
        metavar="ARG",
        help="extra argument for `qp solve` (repeatable, e.g. --qp-arg=--backend --qp-arg=cholesky)",
    )
    args = parser.parse_args(argv)

    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
    if args.repeat < 1:
        raise SystemExit("--repeat: expected a positive integer")
    problems, test_set = conv.load_test_set(args.dir, args.test_set)
    problems = conv.select(problems, args.only)
    tol_def = conv.tolerances(test_set)
    tol = args.tol if args.tol is not None else tol_def.primal
    if args.tol is None and not (tol_def.primal == tol_def.dual == tol_def.gap):
        print("note: the test set's tolerances differ; using the primal one for all", file=sys.stderr)
    settings = {}
    for s in solvers:
        if s == "ours":
            continue
        if s not in qpsolvers.available_solvers:
            raise SystemExit(f"--solvers: {s} is not available in qpsolvers ({qpsolvers.available_solvers})")
        settings[s] = conv.high_accuracy_settings(test_set, s)
    if "ours" in solvers:
        qp = str(Path(args.qp))
        if not os.access(qp, os.X_OK):
            raise SystemExit(f"--qp: {qp} is not an executable (build it: cargo build --release -p qp-core --bin qp)")

    rows: List[Dict[str, Any]] = []
    for k, problem in enumerate(problems):
        n, mg, ma, box = conv.row_counts(problem)
        for s in solvers:
            def once():
                if s == "ours":
                    return run_ours(problem, args.qp, args.timeout, args.qp_arg)
                return run_peer(problem, s, settings[s])

            r = once()
            for _ in range(args.repeat - 1):
                again = once()
                for key in ("time_s", "wall_s"):
                    if not (r[key] <= again[key]):
                        r[key] = again[key]
            r.update(problem=problem.name, solver=s, n=n, m_ineq=mg, m_eq=ma, box=box)
            r["success"] = judge(r, tol)
            rows.append(r)
        mark = " ".join(
            f"{s}:{'ok' if r['success'] else 'FAIL'}"
            for s, r in zip(solvers, rows[-len(solvers):])
        )
        print(f"[{k + 1}/{len(problems)}] {problem.name}: {mark}", file=sys.stderr, flush=True)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in ((k, r[k]) for k in FIELDS)})
    names = [p.name for p in problems]
    summary = summarize(rows, solvers, names, tol, args.qp, args.dir, settings)
    (out / "summary.md").write_text(summary)
    print(summary)
    if "ours" in solvers:
        print("Failure classification (ours):")
        for r in rows:
            if r["solver"] == "ours" and not r["success"]:
                print(f"  {r['problem']}: {classify_failure(r, tol)}")
    print(f"wrote {out / 'results.csv'} and {out / 'summary.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
