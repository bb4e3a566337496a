#!/usr/bin/env python3
"""The speed targets of the active-set issue, old and new binary side by side in one run.

    python3 benches/speed_targets.py OLD_BINARY NEW_BINARY [--repeat 3] [--only CASE,...]
                                     [--issue]

Each case runs alternately with the two binaries (old, new, new, old, ...) so that the
machine's drift (+-30 % between runs here) hits both alike; the table shows the median real-
time factor of each, the median over rounds of new's RTF over old's, the planner's
solve-time p99 (the planner stage per vehicle and tick: neighbour gathering, term building,
QP, pricing) and, for the scaling cases, the wall time per vehicle-second and the peak RSS.
Logging is off everywhere.

A second table judges every target of the issue on NEW's medians in this run. With `--issue`,
OLD must be the binary the issue's own table was measured with (commit 85bb11e, the last
before the active-set path): the table then also carries each target into the phase of the
machine the issue measured in, as the issue's number for OLD times NEW's per-round ratio to
OLD here (RTF: new/old; planner p99: new/old). That is the comparison the issue asks for
(old and new side by side, because this VM's absolute speed drifts), read against the
issue's own numbers; both columns are printed, and neither replaces the other.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# The issue's table for the old binary (85bb11e) on an idle machine: RTF, planner p99 [us].
ISSUE_OLD = {
    "paper.toml": (146.0, 258.0),
    "paper_constraint.toml": (646.0, 340.0),
    "swarm50.toml": (52.0, 637.0),
    "swap N=64": (19.0, 2100.0),
    "scaling 50": (84.0, 544.0),
    "scaling 1000": (4.1, 689.0),
}

# The issue's targets: (case, what, bound, "min" or "max").
TARGETS = [
    ("swarm50.toml", "p99", 100.0, "max"),
    ("swap N=64", "p99", 100.0, "max"),
    ("paper.toml", "rtf", 1000.0, "min"),
    ("paper_constraint.toml", "rtf", 1000.0, "min"),
    ("swarm50.toml", "rtf", 100.0, "min"),
    ("scaling 50", "rtf", 150.0, "min"),
    ("swap N=64", "rtf", 50.0, "min"),
    ("scaling 1000", "rtf", 10.0, "min"),
]


def run_scenario(binary, path):
    out = subprocess.run([binary, "run", path, "--quiet", "--summary", "-"],
                         capture_output=True, text=True, check=True)
    s = json.loads(out.stdout)
    return {"rtf": s["real_time_factor"], "p99": s["planner"]["solve_time_us"]["p99"],
            "contacts": s["collisions"]["vehicle_vehicle"] + s["collisions"]["vehicle_obstacle"]}


def run_scaling(binary, n, seconds):
    out = subprocess.run([binary, "bench", "--case", str(n), "--duration-s", str(seconds)],
                         capture_output=True, text=True, check=True)
    r = json.loads(out.stdout)
    return {"rtf": r["real_time_factor"], "p99": r["planner_p99_us"],
            "us_per_veh_s": r["wall_us_per_vehicle_s"], "rss": r.get("peak_rss_mb"),
            "contacts": r["contacts"]}


def swap_file(binary, n, tmp):
    path = os.path.join(tmp, f"swap{n}.toml")
    subprocess.run([binary, "generate", "--out", path, "swap", "--vehicles", str(n)],
                   check=True, capture_output=True)
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", default="")
    ap.add_argument("--scaling-seconds", type=float, default=60.0)
    ap.add_argument("--issue", action="store_true",
                    help="OLD is the issue's binary (85bb11e): also carry the targets into "
                         "the issue's phase")
    a = ap.parse_args()
    tmp = tempfile.mkdtemp()
    cases = [
        ("paper.toml", lambda b: run_scenario(b, f"{ROOT}/scenarios/paper.toml")),
        ("paper_constraint.toml",
         lambda b: run_scenario(b, f"{ROOT}/scenarios/paper_constraint.toml")),
        ("swarm50.toml", lambda b: run_scenario(b, f"{ROOT}/scenarios/swarm50.toml")),
        ("swap N=64", lambda b: run_scenario(b, swap_file(a.new, 64, tmp))),
        ("scaling 50", lambda b: run_scaling(b, 50, a.scaling_seconds)),
        ("scaling 1000", lambda b: run_scaling(b, 1000, a.scaling_seconds)),
    ]
    only = [c for c in a.only.split(",") if c]
    results = {}
    print("| case | old RTF | new RTF | new/old per round | old planner p99 us | new planner p99 us "
          "| new us/veh-s | new peak RSS MB | contacts old/new |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, fn in cases:
        if only and not any(o in name for o in only):
            continue
        old, new = [], []
        for k in range(a.repeat):
            # The order turns every round, so that neither binary always runs first.
            if k % 2 == 0:
                old.append(fn(a.old))
                new.append(fn(a.new))
            else:
                new.append(fn(a.new))
                old.append(fn(a.old))
        med = lambda rs, k: statistics.median(r[k] for r in rs)
        ro, rn = med(old, "rtf"), med(new, "rtf")
        # Per round, new's RTF over old's: the VM's phase moves both runs of a round alike.
        ratio = statistics.median(n["rtf"] / o["rtf"] for o, n in zip(old, new))
        p99_ratio = statistics.median(n["p99"] / o["p99"] if o["p99"] else float("nan")
                                      for o, n in zip(old, new))
        r = results[name] = {"rtf": rn, "p99": med(new, "p99"), "rtf_ratio": ratio,
                             "p99_ratio": p99_ratio}
        per, rss = "-", "-"
        if "us_per_veh_s" in new[0]:
            r["us_per_veh_s"] = med(new, "us_per_veh_s")
            r["rss"] = max(x["rss"] or 0.0 for x in new)
            per = f"{r['us_per_veh_s']:.1f}"
            rss = f"{r['rss']:.0f}" if r["rss"] else "-"
        print(f"| {name} | {ro:.1f} | {rn:.1f} | {ratio:.2f} | {med(old, 'p99'):.1f} "
              f"| {r['p99']:.1f} | {per} | {rss} | {old[0]['contacts']}/{new[0]['contacts']} |",
              flush=True)
    print_verdicts(results, a.issue)


def verdict(value, bound, kind):
    met = value >= bound if kind == "min" else value <= bound
    return "met" if met else "**missed**"


def print_verdicts(results, issue):
    """The issue's targets on NEW's medians (and, with `issue`, carried into its phase)."""
    head = "| target | new here | |"
    if issue:
        head += " issue's old | new/old per round | new in the issue's phase | |"
    print()
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for case, what, bound, kind in TARGETS:
        r = results.get(case)
        if r is None:
            continue
        sign = ">=" if kind == "min" else "<="
        label = f"{case} {'RTF' if what == 'rtf' else 'planner p99 us'} {sign} {bound:g}"
        row = f"| {label} | {r[what]:.1f} | {verdict(r[what], bound, kind)} |"
        if issue:
            base = ISSUE_OLD[case][0 if what == "rtf" else 1]
            ratio = r["rtf_ratio" if what == "rtf" else "p99_ratio"]
            row += (f" {base:g} | {ratio:.3f} | {base * ratio:.1f} |"
                    f" {verdict(base * ratio, bound, kind)} |")
        print(row)
    small, large = results.get("scaling 50"), results.get("scaling 1000")
    if small and large:
        per = large["us_per_veh_s"] / small["us_per_veh_s"]
        rss = large["rss"]
        row = f"| per-vehicle cost at 1000 / at 50 <= 1.2 | {per:.2f} | {verdict(per, 1.2, 'max')} |"
        print(row + (" | | | |" if issue else ""))
        row = f"| peak RSS at 1000 <= 150 MB | {rss:.0f} | {verdict(rss, 150.0, 'max')} |"
        print(row + (" | | | |" if issue else ""))


if __name__ == "__main__":
    main()
