#!/usr/bin/env python3
"""One-shot time, qp-core against DAQP's own timers, on a qpbenchmark test set.

    python oneshot.py DIR --oneshot BIN [--repeat R] [--rounds K] [--backend NAME] [--only NAME ...] [--out FILE.md] [--infeasible]

DIR is a test-set directory (a clone of qpsolvers/mpc_qpbenchmark, say; the
layouts of to_qp_json.load_test_set). Every problem is written in `qp
solve`'s JSON format and timed twice, each the fastest of R runs in a warm
process:

* ours: `BIN` (qp-core's `oneshot` example, `cargo build --release -p
  qp-core --example oneshot`): `qp_core::solve_qp` (what `qp solve`
  runs), or with --backend NAME `QpSolver::new` + `solve` on that
  backend;
* DAQP: `daqp.solve` as qpsolvers calls it at qpbenchmark's high-accuracy
  settings, timed by DAQP's own `setup_time + solve_time` (qpsolvers'
  Python-side conversion excluded).

Prints (and with --out writes) a table of the shifted geometric mean
(shift 10 us) over the problems both end optimal on, and the per-family
ratios; with --infeasible, over the problems both call infeasible (the
cost of the verdict: families.py's INFEAS family, say). Success at 1e-9
is mpc_success.py's job; this is time only.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import daqp
import qpsolvers

sys.path.insert(0, str(Path(__file__).resolve().parent))
import to_qp_json as conv  # noqa: E402

SHIFT_US = 10.0
# DAQP's exit flag for a proven infeasible problem.
DAQP_INFEASIBLE = -1


def shgeom(times_us):
    logs = [math.log(t + SHIFT_US) for t in times_us]
    return math.exp(sum(logs) / len(logs)) - SHIFT_US


def daqp_own_time(problem, kwargs, reps):
    """Best of `reps` DAQP setup + solve (its own timers); found or not."""
    seen = {}
    real = daqp.solve

    def spy(*a, **k):
        out = real(*a, **k)
        seen["info"] = out[3]
        seen["exitflag"] = out[2]
        return out

    best = math.inf
    found = False
    infeasible = False
    daqp.solve = spy
    try:
        for _ in range(reps):
            sol = qpsolvers.solve_problem(problem, "daqp", **kwargs)
            info = seen["info"]
            best = min(best, float(info["setup_time"]) + float(info["solve_time"]))
            found = bool(sol.found)
            infeasible = int(seen["exitflag"]) == DAQP_INFEASIBLE
    finally:
        daqp.solve = real
    return best * 1e6, found, infeasible


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir", help="test-set directory")
    ap.add_argument("--oneshot", required=True, help="qp-core's oneshot example binary")
    ap.add_argument("--repeat", type=int, default=10, help="runs per problem, fastest kept")
    ap.add_argument(
        "--rounds",
        type=int,
        default=1,
        help="rounds of both sides one after the other, fastest per problem kept "
        "(on a shared machine both then meet the same loads)",
    )
    ap.add_argument("--only", nargs="+", help="only these problems")
    ap.add_argument("--out", help="write the table to this markdown file")
    ap.add_argument("--backend", help="ours on this backend instead of the one `qp solve` picks")
    ap.add_argument(
        "--infeasible",
        action="store_true",
        help="time the problems both call infeasible instead of those both solve",
    )
    a = ap.parse_args(argv)

    problems, test_set = conv.load_test_set(a.dir)
    problems = conv.select(problems, a.only)
    kwargs = conv.high_accuracy_settings(test_set, "daqp")
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for p in problems:
            f = Path(tmp) / f"{p.name}.json"
            f.write_text(conv.dumps_problem(conv.problem_to_json(p)))
            files.append(str(f))
        for _ in range(max(1, a.rounds)):
            out = subprocess.run(
                [
                    a.oneshot,
                    "--repeat",
                    str(a.repeat),
                    *(["--backend", a.backend] if a.backend else []),
                    *files,
                ],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
            for line in out.splitlines():
                name, status, _iters, t = line.split()[:4]
                r = rows.setdefault(name, {"ours_us": math.inf, "daqp_us": math.inf})
                r["ours_status"] = status
                r["ours_us"] = min(r["ours_us"], float(t))
            for p in problems:
                t, found, infeasible = daqp_own_time(p, kwargs, a.repeat)
                r = rows[p.name]
                r.update({"daqp_found": found, "daqp_infeasible": infeasible})
                r["daqp_us"] = min(r["daqp_us"], t)

    if a.infeasible:
        both = [
            r for r in rows.values() if r["ours_status"] == "Infeasible" and r["daqp_infeasible"]
        ]
    else:
        both = [r for r in rows.values() if r["ours_status"] == "Optimal" and r["daqp_found"]]
    verdict = "call infeasible" if a.infeasible else "end optimal"
    fam = {}
    for name, r in rows.items():
        if r in both:
            fam.setdefault(name.rstrip("0123456789"), []).append(r)
    lines = [
        "| problems | count | ours shgeom us | DAQP shgeom us | ours / DAQP |",
        "|---|---:|---:|---:|---:|",
    ]

    def line(label, rs):
        o = shgeom([r["ours_us"] for r in rs])
        d = shgeom([r["daqp_us"] for r in rs])
        lines.append(f"| {label} | {len(rs)} | {o:.1f} | {d:.1f} | {o / d:.2f} |")

    for f in sorted(fam):
        line(f, fam[f])
    line("all", both)
    text = "\n".join(lines)
    text += (
        f"\n\nBoth timed in a warm process, fastest of {a.repeat} in each of {max(1, a.rounds)} rounds; ours "
        + (f"`QpSolver::new` ({a.backend}) + `solve`" if a.backend else "`qp_core::solve_qp`")
        + ", DAQP its own setup_time + solve_time "
        f"(daqp {importlib.metadata.version('daqp')}, settings {kwargs}). "
        f"{len(both)} of {len(rows)} problems {verdict} in both.\n"
    )
    print(text)
    if a.out:
        Path(a.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
