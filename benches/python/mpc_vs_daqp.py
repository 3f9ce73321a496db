#!/usr/bin/env python3
"""`qp mpc` against DAQP's persistent workspace, interleaved.

    mpc_vs_daqp.py SYSTEM.json --qp BIN --daqp-seq BIN [--rounds 3] [--dir DIR]

On a loaded machine two timings taken one after the other can meet
different loads. This runs `qp mpc SYSTEM --dump-qps` once (the tick QPs),
then ROUNDS rounds of `qp mpc SYSTEM` (warm), `qp mpc SYSTEM --start cold`
and `daqp_seq` on the same QPs (as `daqp_sequence.py` does: 5 runs each),
and keeps each tick's fastest time of each over the rounds: both sides meet
the same loads. Prints one table (mean, median, p99, max, mean iterations)
and the ratios DAQP / ours, warm and cold.
"""

import argparse
import csv
import os
import statistics
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from daqp_sequence import load_ticks, stats, write_sequence  # noqa: E402


def our_run(qp, system, start, out):
    subprocess.run([qp, "mpc", system, "--start", start, "--out", out], check=True, stdout=subprocess.DEVNULL)
    with open(os.path.join(out, "timings.csv")) as f:
        rows = list(csv.DictReader(f))
    return [float(r["time_us"]) for r in rows], [int(r["iterations"]) for r in rows]


def daqp_run(daqp_seq, seq):
    res = subprocess.run([daqp_seq, seq, "5"], capture_output=True, text=True, check=True)
    cols = [[], [], [], []]
    for line in res.stdout.splitlines():
        parts = line.split()
        if len(parts) == 5 and parts[0].isdigit():
            for c, v, kind in zip(cols, parts[1:], (float, float, int, int)):
                c.append(kind(v))
    return cols


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("system")
    ap.add_argument("--qp", required=True, help="the qp binary")
    ap.add_argument("--daqp-seq", required=True, help="the daqp_seq binary (daqp-baseline/build.sh)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument(
        "--dir", default="out/mpc_vs_daqp", help="scratch folder (created; out/ is not tracked)"
    )
    a = ap.parse_args()
    os.makedirs(a.dir, exist_ok=True)
    dump = os.path.join(a.dir, "qps")
    subprocess.run([a.qp, "mpc", a.system, "--dump-qps", dump], check=True, stdout=subprocess.DEVNULL)
    seq = os.path.join(a.dir, "sequence.bin")
    n, m = write_sequence(load_ticks(dump), seq)
    best, iters = {}, {}
    for k in range(a.rounds):
        for start in ("warm", "cold"):
            t, it = our_run(a.qp, a.system, start, os.path.join(a.dir, f"{start}{k}"))
            key = f"ours {start}"
            best[key] = [min(x, y) for x, y in zip(best.get(key, t), t)]
            iters[key] = it
        w, c, wi, ci = daqp_run(a.daqp_seq, seq)
        for key, t, it in (("DAQP warm", w, wi), ("DAQP cold", c, ci)):
            best[key] = [min(x, y) for x, y in zip(best.get(key, t), t)]
            iters[key] = it
    if len({len(v) for v in best.values()}) != 1:
        sys.exit("the runs have different numbers of ticks")
    print(f"{a.system}: n {n}, m {m} (bounds included), {len(best['ours warm'])} ticks, "
          f"fastest of {a.rounds} interleaved rounds")
    print("| | mean us | median us | p99 us | max us | mean iterations |")
    print("|---|---:|---:|---:|---:|---:|")
    for key in ("ours warm", "DAQP warm", "ours cold", "DAQP cold"):
        s = stats(best[key])
        print(f"| {key} | {s['mean']:.2f} | {s['median']:.2f} | {s['p99']:.2f} | {s['max']:.2f} | "
              f"{statistics.fmean(iters[key]):.2f} |")
    for start in ("warm", "cold"):
        so, sd = stats(best[f"ours {start}"]), stats(best[f"DAQP {start}"])
        print(f"{start}: DAQP / ours mean {sd['mean'] / so['mean']:.2f}x, median {sd['median'] / so['median']:.2f}x")


if __name__ == "__main__":
    main()
