#!/usr/bin/env python3
"""The speed targets of the active-set issue, old and new binary side by side in one run.

    python3 benches/speed_targets.py OLD_BINARY NEW_BINARY [--repeat 3] [--only CASE,...]

Each case runs alternately with the two binaries (old, new, new, old, ...) so that the
machine's drift (+-30 % between runs here) hits both alike; the table shows the median real-
time factor of each, the median over rounds of new's RTF over old's, the planner's
solve-time p99 (the planner stage per vehicle and tick: neighbour gathering, term building,
QP, pricing) and, for the scaling cases, the wall time per vehicle-second and the peak RSS.
Logging is off everywhere.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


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
        per = f"{med(new, 'us_per_veh_s'):.1f}" if "us_per_veh_s" in new[0] else "-"
        rss = f"{max(r['rss'] for r in new):.0f}" if new[0].get("rss") else "-"
        print(f"| {name} | {ro:.1f} | {rn:.1f} | {ratio:.2f} | {med(old, 'p99'):.1f} "
              f"| {med(new, 'p99'):.1f} | {per} | {rss} | {old[0]['contacts']}/{new[0]['contacts']} |",
              flush=True)


if __name__ == "__main__":
    main()
