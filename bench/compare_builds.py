#!/usr/bin/env python3
"""Before/after timings of two builds of bench/stablerl_bench on a noisy machine.

Runs the two binaries alternately (A, B, A, B, ...) on the same core, each time the same
Google Benchmark filter, and reports per benchmark the median over rounds of the per-round
ratio B / A of the thread CPU time, with its range: the ratio of two runs a few seconds apart
survives the drift of the core's speed that makes absolute times from different minutes
incomparable.

    taskset -c 0 python3 bench/compare_builds.py OLD_BENCH NEW_BENCH --filter 'BM_GridOracle/'
"""

import argparse
import json
import statistics
import subprocess
import sys


def run(binary, pattern, min_time):
    # An argv vector, no shell.
    out = subprocess.run(
        [binary, f"--benchmark_filter={pattern}", f"--benchmark_min_time={min_time}",
         "--benchmark_format=json"],
        check=True, capture_output=True, text=True).stdout
    data = json.loads(out)
    return {b["name"]: b["cpu_time"] for b in data["benchmarks"] if b.get("run_type") != "aggregate"}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("before")
    p.add_argument("after")
    p.add_argument("--filter", default="BM_GridOracle")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--min-time", type=float, default=0.5, help="seconds per benchmark and run")
    args = p.parse_args()
    if args.rounds < 1:
        sys.exit(f"--rounds: got {args.rounds}, allowed: an integer >= 1")
    if not args.min_time > 0:
        sys.exit(f"--min-time: got {args.min_time}, allowed: a number > 0")
    before, after = {}, {}
    for _ in range(args.rounds):
        for store, binary in ((before, args.before), (after, args.after)):
            for name, t in run(binary, args.filter, args.min_time).items():
                store.setdefault(name, []).append(t)
    print(f"{'benchmark':48} {'before':>10} {'after':>10} {'after/before':>13} {'range':>14}")
    for name in before:
        if name not in after:
            continue
        ratios = [b / a for a, b in zip(before[name], after[name])]
        print(f"{name:48} {statistics.median(before[name]):10.4g} "
              f"{statistics.median(after[name]):10.4g} {statistics.median(ratios):13.3f} "
              f"{min(ratios):6.3f}-{max(ratios):.3f}")


if __name__ == "__main__":
    main()
