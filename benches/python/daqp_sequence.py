#!/usr/bin/env python3
"""Compare an MPC loop of `qp mpc` with DAQP's persistent C workspace on the
same QPs.

    daqp_sequence.py DUMP_DIR TIMINGS_CSV --daqp-seq BIN [--reps 5] [--out FILE.bin]

DUMP_DIR holds the tick QPs `qp mpc ... --dump-qps DUMP_DIR` wrote
(`qp_TTTT.json`, the `qp solve` format; H and A the same at every tick, g and
the bounds changing). They are written as one sequence file in the layout of
the DAQP baseline's `daqp_seq` (native endianness: int32 n, m, ms, T; float64
H (n x n), A ((m - ms) x n), then T blocks of f (n), of bupper (m), of blower
(m); the first ms rows are the simple bounds on x_0..x_{ms-1}; |bound| >=
1e30 is infinite). `daqp_seq FILE REPS` is then run (build it with the
baseline's `build.sh`), and its per-tick warm and cold times are set beside
ours from TIMINGS_CSV (the `timings.csv` of a `qp mpc` run: `time_us` per
tick, warm or cold as that run was started). Prints mean, median, p99 and
max of both, and the ratios.
"""

import argparse
import csv
import json
import os
import statistics
import struct
import subprocess
import sys

BIG = 1e30


def load_ticks(dump_dir):
    names = sorted(f for f in os.listdir(dump_dir) if f.startswith("qp_") and f.endswith(".json"))
    if not names:
        sys.exit(f"{dump_dir}: no qp_TTTT.json files")
    return [json.load(open(os.path.join(dump_dir, f))) for f in names]


def bound(v, inf):
    return inf if v is None or abs(v) >= 1e20 else float(v)


def write_sequence(ticks, path):
    first = ticks[0]
    n = len(first["g"])
    rows = first.get("A") or []
    has_box = first.get("x_lb") is not None or first.get("x_ub") is not None
    ms = n if has_box else 0
    m = ms + len(rows)
    for t in ticks:
        if t["H"] != first["H"] or (t.get("A") or []) != rows:
            sys.exit("H or A changes over the sequence: not an LTI MPC dump")
    with open(path, "wb") as f:
        f.write(struct.pack("=4i", n, m, ms, len(ticks)))
        for row in first["H"]:
            f.write(struct.pack(f"={n}d", *row))
        for row in rows:
            f.write(struct.pack(f"={n}d", *row))
        for t in ticks:
            f.write(struct.pack(f"={n}d", *t["g"]))
        for key_box, key_rows, inf in (("x_ub", "ub", BIG), ("x_lb", "lb", -BIG)):
            for t in ticks:
                vals = []
                if has_box:
                    box = t.get(key_box) or [None] * n
                    vals += [bound(v, inf) for v in box]
                vals += [bound(v, inf) for v in (t.get(key_rows) or [])]
                f.write(struct.pack(f"={m}d", *vals))
    return n, m


def stats(xs):
    xs = sorted(xs)
    p99 = xs[min(len(xs) - 1, int(round(0.99 * (len(xs) - 1))))]
    return {"mean": statistics.fmean(xs), "median": statistics.median(xs), "p99": p99, "max": xs[-1]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dump_dir")
    ap.add_argument("timings_csv")
    ap.add_argument("--daqp-seq", required=True, help="the daqp_seq binary (daqp-baseline/build.sh)")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--out", default=None, help="where to write the sequence file")
    a = ap.parse_args()
    ticks = load_ticks(a.dump_dir)
    out = a.out or os.path.join(a.dump_dir, "sequence.bin")
    n, m = write_sequence(ticks, out)
    res = subprocess.run([a.daqp_seq, out, str(a.reps)], capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"daqp_seq failed ({res.returncode}): {res.stderr.strip()}")
    warm, cold, wit, cit = [], [], [], []
    for line in res.stdout.splitlines():
        parts = line.split()
        if len(parts) == 5 and parts[0].isdigit():
            warm.append(float(parts[1]))
            cold.append(float(parts[2]))
            wit.append(int(parts[3]))
            cit.append(int(parts[4]))
    ours, our_it = [], []
    with open(a.timings_csv) as f:
        for r in csv.DictReader(f):
            ours.append(float(r["time_us"]))
            our_it.append(int(r["iterations"]))
    if len(ours) != len(warm):
        sys.exit(f"{len(ours)} ticks in {a.timings_csv}, {len(warm)} from daqp_seq")
    so, sw, sc = stats(ours), stats(warm), stats(cold)
    print(f"n {n}, m {m} (bounds included), {len(ticks)} ticks")
    print("| | mean us | median us | p99 us | max us | mean iterations |")
    print("|---|---:|---:|---:|---:|---:|")
    print(f"| ours ({a.timings_csv}) | {so['mean']:.2f} | {so['median']:.2f} | {so['p99']:.2f} | {so['max']:.2f} | {statistics.fmean(our_it):.2f} |")
    print(f"| DAQP warm | {sw['mean']:.2f} | {sw['median']:.2f} | {sw['p99']:.2f} | {sw['max']:.2f} | {statistics.fmean(wit):.2f} |")
    print(f"| DAQP cold | {sc['mean']:.2f} | {sc['median']:.2f} | {sc['p99']:.2f} | {sc['max']:.2f} | {statistics.fmean(cit):.2f} |")
    for name, s in (("warm", sw), ("cold", sc)):
        print(f"DAQP {name} / ours: mean {s['mean'] / so['mean']:.2f}x, median {s['median'] / so['median']:.2f}x")


if __name__ == "__main__":
    main()
