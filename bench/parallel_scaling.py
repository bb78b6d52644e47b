#!/usr/bin/env python3
"""Two-core scaling of the grid oracle, for one or more builds, on a machine whose cores move.

Runs each build's bench/stablerl_bench in turn, one process per build and round (A, B, A, B,
...), each time timing the sequential grid oracle, the parallel one on one thread and on two
(wall clock), and BM_LineBetweenCores, the round trip of a cache line between CPUs 0 and 1.
On this machine that round trip moves between about 100 and 350 ns from one minute to the
next (the hypervisor places the two virtual CPUs), and the two-thread figures move with it,
so the rounds are reported by the round trip measured in the same process, and ratios are
taken within a process.

    python3 bench/parallel_scaling.py OLD/bench/stablerl_bench build/bench/stablerl_bench
"""

import argparse
import json
import statistics
import subprocess
import sys

# (label, sequential benchmark, parallel benchmark with %d for the thread count)
POINTS = [
    ("lu_kumar (5, 3, 5, 3) (20, 10)", "BM_GridOracleLuKumar/20/10/1/1",
     "BM_GridOracleParallel/20/10/%d/1/real_time"),
    ("lu_kumar empty (20, 20)", "BM_GridOracleLuKumar/20/20/1/0",
     "BM_GridOracleParallel/20/20/%d/2/real_time"),
    ("two_queue (5, 3) (50, 30)", "BM_GridOracle/50/30/1",
     "BM_GridOracleParallel/50/30/%d/0/real_time"),
    ("two_queue (5, 3) (200, 40)", "BM_GridOracle/200/40/1",
     "BM_GridOracleParallel/200/40/%d/0/real_time"),
]
FILTER = ("BM_LineBetweenCores|BM_GridOracleLuKumar/20/(10/1/1|20/1/0)$|BM_GridOracleParallel/"
          "|BM_GridOracle/(50/30|200/40)/1$")


def run(binary, min_time):
    # An argv vector, no shell.
    out = subprocess.run(
        [binary, f"--benchmark_filter={FILTER}", f"--benchmark_min_time={min_time}",
         "--benchmark_format=json"],
        check=True, capture_output=True, text=True).stdout
    return {b["name"]: b["real_time"] for b in json.loads(out)["benchmarks"]}


def line(times):
    return next(t for name, t in times.items() if name.startswith("BM_LineBetweenCores"))


def report(binary, rounds, split):
    print(f"== {binary}")
    groups = [("all rounds", rounds)]
    if split is not None:
        groups = [(f"line round trip < {split:g} ns", [r for r in rounds if line(r) < split]),
                  (f"line round trip >= {split:g} ns", [r for r in rounds if line(r) >= split])]
    for title, group in groups:
        if not group:
            print(f"  {title}: no round")
            continue
        trips = [line(r) for r in group]
        print(f"  {title}: {len(group)} rounds, round trip {min(trips):.0f} to {max(trips):.0f} ns")
        print(f"  {'point':32} {'seq ms':>8} {'1 thr':>8} {'2 thr':>8} {'seq / 2 thr':>18} "
              f"{'1 thr / 2 thr':>18}")
        for label, seq, par in POINTS:
            s = [r[seq] for r in group]
            one = [r[par % 1] for r in group]
            two = [r[par % 2] for r in group]
            a = [x / y for x, y in zip(s, two)]
            b = [x / y for x, y in zip(one, two)]
            print(f"  {label:32} {statistics.median(s):8.3f} {statistics.median(one):8.3f} "
                  f"{statistics.median(two):8.3f} {statistics.median(a):6.2f} "
                  f"({min(a):.2f}-{max(a):.2f}) {statistics.median(b):6.2f} "
                  f"({min(b):.2f}-{max(b):.2f})")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("bench", nargs="+", help="stablerl_bench binaries, timed in turn")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--min-time", type=float, default=0.5, help="seconds per benchmark and run")
    p.add_argument("--split", type=float, default=200.0,
                   help="report rounds below and above this line round trip (ns); 0: all together")
    args = p.parse_args()
    if args.rounds < 1:
        sys.exit(f"--rounds: got {args.rounds}, allowed: an integer >= 1")
    if not args.min_time > 0:
        sys.exit(f"--min-time: got {args.min_time}, allowed: a number > 0")
    if not args.split >= 0:
        sys.exit(f"--split: got {args.split}, allowed: a number >= 0")
    results = {b: [] for b in args.bench}
    for _ in range(args.rounds):
        for b in args.bench:
            results[b].append(run(b, args.min_time))
    for b in args.bench:
        report(b, results[b], args.split if args.split > 0 else None)


if __name__ == "__main__":
    main()
