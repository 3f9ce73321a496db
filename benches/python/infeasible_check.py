#!/usr/bin/env python3
"""Are infeasible problems reported infeasible, by `qp solve` and by clarabel?

    python infeasible_check.py DIR [--qp PATH] [--out OUT_DIR] [--only NAME ...]

DIR holds problems that are infeasible by construction (e.g. the INFEAS
family of families.py, OUT_DIR/infeasible), in any layout of
to_qp_json.load_test_set. mpc_success.py would count them as failures for
every solver (no solution found), so they are checked here instead:

* ours passes when `PATH solve FILE` prints status "infeasible" and exits
  with code 1;
* clarabel (qpsolvers.solve_problem at qpbenchmark's high-accuracy
  settings) passes when it finds no solution (found is False); its
  status (e.g. PrimalInfeasible) is reported.

Prints one line per problem and the counts; with --out, writes
OUT_DIR/infeasible.csv. Exit code 0 when every problem passes for ours, 1
otherwise.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any, Dict, List

import qpsolvers

sys.path.insert(0, str(Path(__file__).resolve().parent))
import to_qp_json as conv  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parents[2]
FIELDS = ["problem", "n", "m_ineq", "m_eq", "ours_ok", "ours_status", "ours_exit",
          "ours_message", "clarabel_ok", "clarabel_found", "clarabel_status"]


def run_ours(problem, qp: str, timeout: float) -> Dict[str, Any]:
    text = conv.dumps_problem(conv.problem_to_json(problem))
    with tempfile.TemporaryDirectory(prefix="infeasible-check-") as tmp:
        path = os.path.join(tmp, f"{problem.name}.json")
        with open(path, "w") as f:
            f.write(text)
        try:
            proc = subprocess.run([qp, "solve", path], capture_output=True, text=True,
                                  timeout=timeout)
        except subprocess.TimeoutExpired:
            return dict(ours_status="timeout", ours_exit="", ours_message="", ours_ok=False)
    status, message = "", ""
    if proc.stdout.strip():
        try:
            status = json.loads(proc.stdout).get("status", "?")
        except json.JSONDecodeError as exn:
            message = f"unparsable stdout: {exn}"
    else:
        err = proc.stderr.strip().splitlines()
        message = err[-1] if err else "no output"
    ok = status == "infeasible" and proc.returncode == 1
    return dict(ours_status=status or "none", ours_exit=proc.returncode,
                ours_message=message, ours_ok=ok)


def run_clarabel(problem, kwargs: Dict[str, Any]) -> Dict[str, Any]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            sol = qpsolvers.solve_problem(problem, solver="clarabel", **kwargs)
        except Exception as exn:  # noqa: BLE001 - a refusal is "no solution"
            return dict(clarabel_found=False, clarabel_status=f"error: {exn}",
                        clarabel_ok=True)
    status = sol.extras.get("status") if isinstance(sol.extras, dict) else None
    status = str(status).split(".")[-1] if status is not None else "?"
    return dict(clarabel_found=bool(sol.found), clarabel_status=status,
                clarabel_ok=not sol.found)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Check that infeasible QPs are reported infeasible.")
    parser.add_argument("dir")
    parser.add_argument("--qp", default=str(REPO_ROOT / "target" / "release" / "qp"))
    parser.add_argument("--out", help="write OUT/infeasible.csv")
    parser.add_argument("--only", nargs="+", metavar="NAME")
    parser.add_argument("--test-set", metavar="FILE.py")
    parser.add_argument("--timeout", type=float, default=60.0)
    args = parser.parse_args(argv)
    if not os.access(args.qp, os.X_OK):
        raise SystemExit(f"--qp: {args.qp} is not an executable")
    problems, test_set = conv.load_test_set(args.dir, args.test_set)
    problems = conv.select(problems, args.only)
    kwargs = conv.high_accuracy_settings(test_set, "clarabel")

    rows: List[Dict[str, Any]] = []
    for p in problems:
        n, mg, ma, _ = conv.row_counts(p)
        r: Dict[str, Any] = dict(problem=p.name, n=n, m_ineq=mg, m_eq=ma)
        r.update(run_ours(p, args.qp, args.timeout))
        r.update(run_clarabel(p, kwargs))
        rows.append(r)
        print(f"{p.name}: ours {'ok' if r['ours_ok'] else 'FAIL'} "
              f"(status {r['ours_status']}, exit {r['ours_exit']}"
              f"{', ' + r['ours_message'] if r['ours_message'] else ''}); "
              f"clarabel {'ok' if r['clarabel_ok'] else 'FAIL'} "
              f"(found {r['clarabel_found']}, {r['clarabel_status']})", flush=True)
    total = len(rows)
    ours = sum(r["ours_ok"] for r in rows)
    clar = sum(r["clarabel_ok"] for r in rows)
    print(f"ours: {ours} / {total} reported infeasible with exit code 1")
    print(f"clarabel: {clar} / {total} found no solution")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "infeasible.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=FIELDS)
            w.writeheader()
            w.writerows(rows)
        print(f"wrote {out / 'infeasible.csv'}")
    return 0 if ours == total else 1


if __name__ == "__main__":
    sys.exit(main())
