#!/usr/bin/env python3
"""What the Python bridge costs above qp-core's own setup and solve.

    python bridge_overhead.py DIR [--repeat K] [--only NAME ...] [--warm-steps S]

For each problem of the test set in DIR (a qpbenchmark test-set directory,
see to_qp_json.load_test_set), best of K calls:

* one-shot: wall time of `qpsolvers.solve_problem(problem, solver="qp_core")`
  (qp_core registered), of `qp_core.solve_problem(problem)` directly, and
  the native setup + solve times the answer reports
  (`extras["setup_time"]`, `extras["solve_time"]`, measured in Rust: array
  copies, checks, `QpSolver::new`, the solve). Overhead = wall - setup - solve;
* persistent: a `qp_core.Solver` on the problem, then S rounds of
  `update(q=...)` + `solve()` (warm) with q perturbed by 1 %: wall of
  update + solve - the Rust solve time (so it includes qp-core's own
  `set_linear_cost`, O(n^2 + n m)); and S calls of `solve()` alone (warm
  from its own answer): wall - the Rust solve time, the bridge alone.

Prints per-problem rows and the medians over the set (microseconds).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import qpsolvers

import qp_core

sys.path.insert(0, str(Path(__file__).resolve().parent))
import to_qp_json as conv  # noqa: E402


def best_of(k, f):
    best = None
    for _ in range(k):
        t0 = time.perf_counter()
        sol = f()
        wall = time.perf_counter() - t0
        if best is None or wall < best[0]:
            best = (wall, sol)
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dir")
    parser.add_argument("--repeat", type=int, default=20, metavar="K")
    parser.add_argument("--warm-steps", type=int, default=20, metavar="S")
    parser.add_argument("--only", nargs="+", metavar="NAME")
    parser.add_argument("--test-set", metavar="FILE.py")
    args = parser.parse_args(argv)
    qp_core.register()
    problems, _ = conv.load_test_set(args.dir, args.test_set)
    problems = conv.select(problems, args.only)
    rng = np.random.default_rng(0)
    rows = []
    print("problem  n  rows | via qpsolvers  direct  setup  solve  overhead(qpsolvers) overhead(direct) "
          "| persistent: update+solve  solve  overhead | solve() alone: wall  solve  overhead   (us)")
    for p in problems:
        n, mg, ma, box = conv.row_counts(p)
        w_qps, s_qps = best_of(args.repeat, lambda: qpsolvers.solve_problem(p, solver="qp_core"))
        w_dir, s_dir = best_of(args.repeat, lambda: qp_core.solve_problem(p))
        setup, solve = s_dir.extras["setup_time"], s_dir.extras["solve_time"]
        ov_qps = w_qps - s_qps.extras["setup_time"] - s_qps.extras["solve_time"]
        ov_dir = w_dir - setup - solve
        solver = qp_core.Solver(p.P, p.q, p.G, p.h, p.A, p.b, p.lb, p.ub)
        solver.solve()
        q0 = np.asarray(p.q, dtype=float)
        pers = []
        for _ in range(args.warm_steps):
            q = q0 * (1.0 + 0.01 * rng.standard_normal(q0.shape))
            t0 = time.perf_counter()
            solver.update(q=q)
            sol = solver.solve()
            wall = time.perf_counter() - t0
            pers.append((wall, sol.extras["solve_time"]))
        pw, ps = min(pers)
        # solve() alone, warm from its own answer (nothing changed)
        alone = []
        for _ in range(args.warm_steps):
            t0 = time.perf_counter()
            sol = solver.solve()
            alone.append((time.perf_counter() - t0, sol.extras["solve_time"]))
        aw, as_ = min(alone)
        rows.append((ov_qps, ov_dir, pw - ps, aw - as_))
        print(
            f"{p.name} {n} {mg + ma + (n if box else 0)} | {w_qps * 1e6:.1f} {w_dir * 1e6:.1f} "
            f"{setup * 1e6:.1f} {solve * 1e6:.1f} {ov_qps * 1e6:.1f} {ov_dir * 1e6:.1f} "
            f"| {pw * 1e6:.1f} {ps * 1e6:.1f} {(pw - ps) * 1e6:.1f} | {aw * 1e6:.1f} {as_ * 1e6:.1f} "
            f"{(aw - as_) * 1e6:.1f}",
            flush=True,
        )
    med = [statistics.median(r[i] for r in rows) * 1e6 for i in range(4)]
    print(
        f"median overhead over {len(rows)} problems: one-shot via qpsolvers {med[0]:.1f} us, "
        f"one-shot direct {med[1]:.1f} us, persistent update(q)+solve {med[2]:.1f} us "
        f"(includes qp-core's set_linear_cost), persistent solve() alone {med[3]:.1f} us"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
