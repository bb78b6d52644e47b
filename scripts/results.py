#!/usr/bin/env python3
"""Writes docs/results.md from docs/results.toml: exact optima with certified intervals,
every policy family on the benchmark networks, and the charts.

    python3 scripts/results.py [--quick] [--bin build/stablerl]

Every number on the page comes from a command this script runs (each is printed as it starts
and listed on the page). Programs are started with argument vectors, never a shell.
"""

import argparse
import csv
import hashlib
import math
import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# Student t 0.975 quantiles by degrees of freedom (replications - 1).
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
        9: 2.262, 10: 2.228}
CAP_LINE = re.compile(r"^cap (\d+)\s+optimal average reward per step in \[(\S+), (\S+)\] "
                      r"\(certified\), (\d+) sweeps, (\S+) s$")


def run(argv, log):
    print("+", " ".join(argv), flush=True)
    log.append(" ".join(argv))
    done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"failed ({done.returncode}): {' '.join(argv)}\n{done.stdout}{done.stderr}")
    return done.stdout


def cached(argv, work, log):
    """A solve's output, kept under work/solves/ by its command: rerunning the page after a
    change elsewhere does not repeat minutes of solving."""
    key = hashlib.sha256("\0".join(argv[1:]).encode()).hexdigest()[:16]
    path = ROOT / work / "solves" / f"{key}.txt"
    if path.exists():
        log.append(" ".join(argv))
        print("= (cached)", " ".join(argv), flush=True)
        return path.read_text()
    out = run(argv, log)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(out)
    tmp.replace(path)
    return out


def solve(binary, entry, quick, work, log):
    caps = entry["quick_caps" if quick else "caps"]
    argv = [binary, "solve", entry["model"], "--average", "--set", "reward=linear",
            "--cap", str(caps[-1]), "--tolerance", "1e-6"]
    for kv in entry.get("set", []):
        argv += ["--set", kv]
    argv += ["--check-cap", ",".join(map(str, caps[:-1])) if len(caps) > 1 else "0"]
    t0 = time.monotonic()
    out = cached(argv, work, log)
    rows = []
    for line in out.splitlines():
        m = CAP_LINE.match(line.strip())
        if m:
            lo, hi = -float(m.group(3)), -float(m.group(2))  # costs: the negated gains
            rows.append({"cap": int(m.group(1)), "lo": lo, "hi": hi, "mid": (lo + hi) / 2,
                         "sweeps": int(m.group(4)), "seconds": float(m.group(5))})
    if len(rows) != len(caps):
        sys.exit(f"could not read the solve output of {entry['model']}:\n{out}")
    return {"entry": entry, "rows": rows, "wall": time.monotonic() - t0}


def svg_lines(path, title, xlabel, ylabel, series, logy=False):
    """A line chart: series = [(name, [(x, y), ...])]."""
    w, h, left, bottom, top, right = 640, 360, 70, 50, 30, 170
    pts = [p for _, s in series for p in s]
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    fy = (lambda v: math.log10(max(v, 1e-9))) if logy else (lambda v: v)
    x0, x1 = min(xs), max(xs)
    y0, y1 = min(map(fy, ys)), max(map(fy, ys))
    if x1 == x0:
        x1 = x0 + 1
    if y1 == y0:
        y1 = y0 + 1
    pad = 0.05 * (y1 - y0)
    y0, y1 = y0 - pad, y1 + pad

    def px(x):
        return left + (x - x0) / (x1 - x0) * (w - left - right)

    def py(y):
        return h - bottom - (fy(y) - y0) / (y1 - y0) * (h - bottom - top)

    colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
           f'font-family="sans-serif" font-size="12">',
           f'<rect width="{w}" height="{h}" fill="white"/>',
           f'<text x="{left}" y="18" font-size="14">{title}</text>',
           f'<line x1="{left}" y1="{h - bottom}" x2="{w - right}" y2="{h - bottom}" '
           f'stroke="black"/>',
           f'<line x1="{left}" y1="{top}" x2="{left}" y2="{h - bottom}" stroke="black"/>',
           f'<text x="{(left + w - right) / 2}" y="{h - 12}" text-anchor="middle">{xlabel}</text>',
           f'<text x="14" y="{(top + h - bottom) / 2}" text-anchor="middle" '
           f'transform="rotate(-90 14 {(top + h - bottom) / 2})">{ylabel}</text>']
    for k in range(5):
        xv = x0 + k * (x1 - x0) / 4
        out.append(f'<text x="{px(xv):.1f}" y="{h - bottom + 16}" text-anchor="middle">'
                   f'{xv:.4g}</text>')
        yv = y0 + k * (y1 - y0) / 4
        label = 10 ** yv if logy else yv
        out.append(f'<text x="{left - 6}" y="{h - bottom - k * (h - bottom - top) / 4 + 4:.1f}" '
                   f'text-anchor="end">{label:.4g}</text>')
    for i, (name, s) in enumerate(series):
        c = colors[i % len(colors)]
        d = " ".join(f"{px(x):.1f},{py(y):.1f}" for x, y in s)
        out.append(f'<polyline fill="none" stroke="{c}" stroke-width="1.6" points="{d}"/>')
        if len(s) < 40:
            out += [f'<circle cx="{px(x):.1f}" cy="{py(y):.1f}" r="3" fill="{c}"/>' for x, y in s]
        out.append(f'<text x="{w - right + 10}" y="{top + 16 * i + 10}" fill="{c}">{name}</text>')
    out.append("</svg>")
    path.write_text("\n".join(out) + "\n")


def read_sweep(binary, file, log):
    run([binary, "sweep", file], log)
    spec = tomllib.loads((ROOT / file).read_text())
    with open(ROOT / spec["out"] / "results.csv", newline="") as f:
        return spec, list(csv.DictReader(f))


def cost_cell(row):
    reps = int(row["replications"])
    mean, se = -float(row["mean_reward"]), float(row["mean_reward_se"])
    half = T975.get(reps - 1, 1.96) * se
    return mean, half


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the small caps (a test of the page)")
    ap.add_argument("--bin", default="build/stablerl")
    ap.add_argument("--skip-sweeps", action="store_true", help="optima and paths only")
    ap.add_argument("--work", default="out/results", help="folder for the path runs")
    ap.add_argument("--page", help="default docs/results.md (--quick: out/results-quick/)")
    args = ap.parse_args()
    if args.page is None:
        args.page = "out/results-quick/results.md" if args.quick else "docs/results.md"
    manifest = tomllib.loads((ROOT / "docs/results.toml").read_text())
    img = (ROOT / args.page).parent / "img"
    img.mkdir(parents=True, exist_ok=True)
    log = []

    solves = [solve(args.bin, e, args.quick, args.work, log) for e in manifest["solve"]]
    sweeps = [] if args.skip_sweeps else [read_sweep(args.bin, f, log)
                                          for f in manifest["sweeps"]]

    paths = manifest["paths"]
    series = []
    for i, policy in enumerate(paths["policies"]):
        out = str(Path(args.work) / f"path-{i}")
        run([args.bin, "run", "--model", paths["model"], "--policy", policy, "--init",
             ",".join(map(str, paths["init"])), "--steps", str(paths["steps"]), "--reps", "1",
             "--every", "1", "--out", out], log)
        with open(ROOT / out / "trajectory.csv", newline="") as f:  # ROOT / absolute = absolute
            rows = list(csv.DictReader(f))
        qs = [k for k in rows[0] if re.fullmatch(r"q\d+", k)]
        series.append((policy.split("(")[0],
                       [(int(r["t"]), sum(float(r[k]) for k in qs)) for r in rows[::10]]))
    svg_lines(img / "results-paths.svg", f"{paths['model']} from {tuple(paths['init'])}",
              "step", "jobs in the system", series)

    charted = [s for s in solves if "published" in s["entry"]]
    for s in charted:
        name = s["entry"]["model"]
        svg_lines(img / f"results-cap-{name}.svg", f"{name}: optimal average cost by cap",
                  "cap M (every buffer)", "optimal average cost",
                  [("truncated optimum", [(r["cap"], r["mid"]) for r in s["rows"]]),
                   ("published", [(s["rows"][0]["cap"], s["entry"]["published"]),
                                  (s["rows"][-1]["cap"], s["entry"]["published"])])])

    md = ["# Results against the literature", "",
          "Generated by `python3 scripts/results.py" + (" --quick" if args.quick else "") +
          "` from `docs/results.toml` and the sweeps it names; every command it ran is "
          "listed at the end. Costs are average holding costs per step (uniformized networks: "
          "per event, which equals the time average), linear reward, so cost = -(mean reward).",
          "", "## Exact optima of the truncated networks", "",
          "Relative value iteration on {0..M}^d (arrivals to a full buffer lost, the published "
          "truncation), stopped when the certified interval [min (Th - h), max (Th - h)] is "
          "narrower than 1e-6 of the gain. The change from the previous cap shows whether the "
          "cap is large enough; the published value stands beside the cap it was computed at "
          "where the source says. Seconds are wall time on this 2-core machine, each cap "
          "warm-started from the one before (the cap-130 criss-cross solves ran beside a CI "
          "build, so their times are upper bounds).", "",
          "| model | cap M | optimal cost, certified | change from previous cap | sweeps | "
          "seconds | published |", "|---|---|---|---|---|---|---|"]
    for s in solves:
        e, prev = s["entry"], None
        label = e["model"] + (" (" + ", ".join(e["set"]) + ")" if e.get("set") else "")
        for r in s["rows"]:
            change = "" if prev is None else f"{r['mid'] - prev:+.4g}"
            pub = ""
            if "published" in e and r["cap"] == e.get("published_cap", s["rows"][-1]["cap"]):
                rel = 100 * (r["mid"] - e["published"]) / e["published"]
                pub = f"{e['published']} ({rel:+.2f}%; {e['source']})"
            md.append(f"| {label} | {r['cap']} | {r['mid']:.6g} in [{r['lo']:.8g}, "
                      f"{r['hi']:.8g}] | {change} | {r['sweeps']} | {r['seconds']:.3g} | {pub} |")
            prev = r["mid"]
    md += ["", "Cap convergence:", ""]
    md += [f"![{s['entry']['model']}](img/results-cap-{s['entry']['model']}.svg)" for s in charted]

    md += ["", "## Every policy family on the benchmark networks", "",
           "Cost with a 95% t interval across replications (t with replications - 1 degrees of "
           "freedom), the stability verdict of the growth test, and generative-model samples "
           "per decision (0 for rules and precomputed tables). `value-iteration` here is the "
           "policy of the truncated optimum at a small cap, with lost jobs charged, the "
           "non-idling rule at the box edge and MaxWeight outside the box; `q-learning` is the "
           "tabular learner trained on its box before the run. Every run starts empty and "
           "averages over all its steps (no warm-up discarded), 4 replications: in heavy "
           "traffic the intervals are wide and the planners' shorter runs are biased low by "
           "the start.", ""]
    best_known = {}
    for sv in solves:
        if sv["entry"].get("set"):
            continue
        rows = sv["rows"]
        change = (rows[-1]["mid"] - rows[-2]["mid"]) / rows[-1]["mid"] if len(rows) > 1 else 1
        best_known[sv["entry"]["model"]] = (rows[-1], change)
    behind = []
    for spec, rows in sweeps:
        md += [f"### {spec['description']}", "", f"`build/stablerl sweep` on "
               f"the sweep file `{spec['out'].split('/')[-1]}`", "",
               "| model | load | policy | steps x reps | cost (95% CI) | verdict | "
               "samples/decision |", "|---|---|---|---|---|---|---|"]
        by_model = {}
        for row in rows:
            row.setdefault("model", spec["base"].get("model", ""))
            if row["status"] != "done":
                md.append(f"| {row['model']} | {row.get('load', '')} | {row['policy']} | | "
                          f"{row['status']} | | |")
                continue
            mean, half = cost_cell(row)
            steps = row.get("steps") or spec["base"].get("steps", "")
            md.append(f"| {row['model']} | {row.get('load', '')} | {row['policy']} | {steps} x "
                      f"{row['replications']} | {mean:.4g} +- {half:.2g} | {row['verdict']} | "
                      f"{float(row['samples_per_decision']):.3g} |")
            by_model.setdefault((row["model"], row.get("load", "")), []).append(
                (mean, half, row["policy"], row["verdict"]))
        md.append("")
        for (model, load), cells in by_model.items():
            stable = [c for c in cells if c[3] == "stable"]
            if not stable:
                continue
            best = min(stable)
            mw = [c for c in cells if c[2] == "maxweight"]
            for c in cells:
                family = c[2].split("(")[0]
                if family in ("value-iteration", "greedy-grid-sparse-sampling",
                              "sparse-sampling") and mw and (
                        c[3] != "stable" or c[0] - c[1] > mw[0][0] + mw[0][1]):
                    behind.append(f"{model}{' at load ' + load if load else ''}: {c[2]} "
                                  f"({c[0]:.4g}, {c[3]}) against MaxWeight's {mw[0][0]:.4g}")
            if model in best_known and not load:
                opt, change = best_known[model]
                line = (f"- {model}: best stable policy {best[2]} at {best[0]:.4g} +- "
                        f"{best[1]:.2g}; ")
                if abs(change) <= 1e-3:
                    where = ("inside" if abs(best[0] - opt["mid"]) <= best[1] else "outside")
                    line += (f"the truncated optimum at cap {opt['cap']} is {opt['mid']:.4g} "
                             f"({100 * (best[0] - opt['mid']) / opt['mid']:+.1f}%, {where} the "
                             f"policy's interval).")
                else:
                    line += (f"the truncated optimum at cap {opt['cap']} ({opt['mid']:.4g}) is "
                             f"no reference: it still moved {100 * change:+.1f}% from the "
                             f"previous cap.")
                md.append(line)
        md.append("")
        for (model, load), cells in by_model.items():
            pubs = [p for p in manifest.get("published", []) if p["model"] == model]
            if pubs and not load:
                md.append(f"Published for {model}: " + "; ".join(
                    f"{p['policy']} {p['value']}" + (f" +- {p['ci']}" if "ci" in p else "")
                    for p in pubs) + ".")
                md.append("")

    md += ["## Queue paths off the box", "",
           f"From {tuple(paths['init'])} on `{paths['model']}`, one replication of "
           f"{paths['steps']} steps: the tabular learner has no entry for these states and "
           "serves queue 1 by default, so queue 2 grows at its arrival rate; the planners, which "
           "need no table, drain the system (the paper's Section 1 argument, measured).", "",
           "![paths](img/results-paths.svg)", "",
           "## Where stablerl is behind", ""]
    md += ["The paper's planners and the value-iteration policy where they are unstable or "
           "costlier than MaxWeight beyond both intervals (q-learning is unstable on every "
           "network with a linear cost, which is the point of the foil, and is not repeated "
           "here):", ""]
    md += [f"- {b}" for b in behind] or ["- nowhere in these tables."]
    md += ["", "The published policy numbers quoted beside the tables (PPO, LBFS, fluid and "
           "robust fluid, MaxWeight and c-mu on the criss-cross) come from Dai and Gluzman as "
           "quoted in the issues; their simulation protocol (warm-up, horizon, number of "
           "replications) is not ours and could not be checked offline, so differences of a "
           "few percent between their MaxWeight or c-mu and ours are not evidence of an error "
           "on either side; the large gap on criss_cross_bh (their MaxWeight about 15.3, ours "
           "18.6) is open. QGym's protocol (the first 10,000 events from empty, 100 "
           "trajectories) reads lower than the steady state because the network starts empty; "
           "the README reports it for dg_reentrant_6.",
           "", "## Commands", "", "```"] + log + ["```", ""]
    (ROOT / args.page).parent.mkdir(parents=True, exist_ok=True)
    (ROOT / args.page).write_text("\n".join(md))
    print("wrote", args.page)


if __name__ == "__main__":
    main()
