#!/usr/bin/env python3
"""Time DAQP on the QPs dumped by `lmpc-walking simulate --dump-qps`.

Usage:
    lmpc-walking simulate --out OUT --dump-qps DUMP --dump-every 1
    python3 lmpc-walking/scripts/daqp_compare.py DUMP OUT/timings.csv [--repeat R]

Each dump file is a problem file of the `qp` command (format in the qp_core crate docs) with
the optional fields `tick`, `warm_start` (the previous QP's exact active set
shifted one sample) and `exact_active`. For every QP DAQP runs

* cold: no active set given;
* warm: `sense` = 1 for rows of `warm_start` held at the upper bound, 3 at
  the lower bound (DAQP's ACTIVE | LOWER bits).

The time taken is DAQP's own `solve_time` (its setup, which factors H and
forms its constraint matrix, is excluded), the minimum over R repetitions
of the same solve, the same rule `simulate --repeat R` uses for our
variants. Our per-QP times are read from timings.csv at the same ticks.
Requires `pip install daqp numpy`.
"""

import argparse
import csv
import glob
import json
import os
import sys

import numpy as np

try:
    import daqp
except ImportError:  # pragma: no cover
    sys.exit("daqp is not installed: pip install daqp")


def stats(xs):
    xs = np.sort(np.asarray(xs, dtype=float))
    if len(xs) == 0:
        return dict(mean=float("nan"), median=float("nan"), p99=float("nan"), max=float("nan"))
    rank = lambda q: xs[min(len(xs), max(1, int(np.ceil(q * len(xs))))) - 1]
    return dict(mean=float(xs.mean()), median=float(rank(0.5)), p99=float(rank(0.99)), max=float(xs[-1]))


def load(path):
    with open(path) as f:
        d = json.load(f)
    big = 1e20
    H = np.ascontiguousarray(np.array(d["H"], dtype=np.float64))
    g = np.array(d["g"], dtype=np.float64)
    A = np.ascontiguousarray(np.array(d["A"], dtype=np.float64))
    lb = np.array([-big if x is None else x for x in d["lb"]], dtype=np.float64)
    ub = np.array([big if x is None else x for x in d["ub"]], dtype=np.float64)
    return d, H, g, A, lb, ub


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dump_dir")
    ap.add_argument("timings_csv")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", help="write the numbers to this file")
    args = ap.parse_args()

    files = sorted(glob.glob(os.path.join(args.dump_dir, "qp_*.json")))
    if not files:
        sys.exit(f"no qp_*.json in {args.dump_dir}")

    ours = {}
    with open(args.timings_csv) as f:
        for row in csv.DictReader(f):
            ours.setdefault(row["variant"], {})[int(row["tick"])] = float(row["time_us"])

    cold, warm, ticks = [], [], []
    bad = dict(cold_flag=0, warm_flag=0, cold_active=0, warm_active=0, objective=0)
    it_cold, it_warm = [], []
    for path in files:
        d, H, g, A, lb, ub = load(path)
        m = A.shape[0]
        exact = len(d.get("exact_active", []))
        sense_w = np.zeros(m, dtype=np.int32)
        for w in d.get("warm_start", []):
            sense_w[w["row"]] = 1 if w["side"] == "upper" else 3
        best_c = best_w = float("inf")
        for _ in range(max(1, args.repeat)):
            x, f_c, flag, info = daqp.solve(H, g, A, ub, lb, np.zeros(m, dtype=np.int32))
            best_c = min(best_c, info["solve_time"])
            x2, f_w, flag2, info2 = daqp.solve(H, g, A, ub, lb, sense_w.copy())
            best_w = min(best_w, info2["solve_time"])
        bad["cold_flag"] += flag != 1
        bad["warm_flag"] += flag2 != 1
        lam_c = np.asarray(info["lam"]);
        lam_w = np.asarray(info2["lam"])
        bad["cold_active"] += int(np.sum(np.abs(lam_c) > 1e-9)) != exact
        bad["warm_active"] += int(np.sum(np.abs(lam_w) > 1e-9)) != exact
        bad["objective"] += abs(f_c - f_w) > 1e-6 * (1 + abs(f_c))
        it_cold.append(info["iterations"])
        it_warm.append(info2["iterations"])
        cold.append(best_c * 1e6)
        warm.append(best_w * 1e6)
        ticks.append(int(d["tick"]))

    rows = [("daqp-cold", cold, np.mean(it_cold)), ("daqp-warm-shifted", warm, np.mean(it_warm))]
    print(f"{len(files)} QPs from {args.dump_dir}; DAQP solve time only (setup excluded), "
          f"min of {args.repeat} runs per QP; microseconds")
    print(f"{'solver':<28} {'mean':>9} {'median':>9} {'p99':>9} {'max':>9} {'iter':>6}")
    for name, xs, it in rows:
        s = stats(xs)
        print(f"{name:<28} {s['mean']:9.2f} {s['median']:9.2f} {s['p99']:9.2f} {s['max']:9.2f} {it:6.2f}")
    out = dict(qps=len(files), repeat=args.repeat, daqp_cold=stats(cold), daqp_warm=stats(warm),
               daqp_iterations_cold=float(np.mean(it_cold)), daqp_iterations_warm=float(np.mean(it_warm)),
               disagreements=bad, variants={})
    for name in sorted(ours):
        xs = [ours[name][t] for t in ticks if t in ours[name]]
        if len(xs) != len(ticks):
            continue
        s = stats(xs)
        print(f"{name:<28} {s['mean']:9.2f} {s['median']:9.2f} {s['p99']:9.2f} {s['max']:9.2f}")
        out["variants"][name] = s
    print()
    print("ratios, DAQP time / ours (same QPs):")
    # Targets (mean, max): warm exact at least 10x DAQP warm on the mean
    # and 5x on the max, cold exact 5x DAQP cold on both.
    pairs = [("structured-warm-exact", "daqp-warm-shifted", warm, (10.0, 5.0)),
             ("structured-cold-exact", "daqp-cold", cold, (5.0, 5.0)),
             ("structured-warm-2iter", "daqp-warm-shifted", warm, None),
             ("cholesky-cold-add-only", "daqp-cold", cold, None)]
    out["ratios"] = {}
    for ours_name, daqp_name, xs, target in pairs:
        if ours_name not in out["variants"]:
            continue
        o = out["variants"][ours_name]
        dq = stats(xs)
        rm, rx = dq["mean"] / o["mean"], dq["max"] / o["max"]
        verdict = "" if target is None else ("  (target mean %gx, max %gx: %s)" % (
            target[0], target[1], "met" if rm >= target[0] and rx >= target[1] else "NOT met"))
        print(f"  {daqp_name} / {ours_name}: mean {rm:.1f}x, max {rx:.1f}x{verdict}")
        out["ratios"][f"{daqp_name}/{ours_name}"] = dict(mean=rm, max=rx)
    print(f"DAQP answers: exit flags != 1: cold {bad['cold_flag']}, warm {bad['warm_flag']}; "
          f"active-set size != exact: cold {bad['cold_active']}, warm {bad['warm_active']}; "
          f"cold/warm objective mismatch: {bad['objective']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
