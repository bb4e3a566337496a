#!/usr/bin/env python3
"""Recording overhead, sinks off and on, old and new binary side by side.

    python3 benches/recording_overhead.py --rounds 9 [--record-hz HZ] OLD_BIN NEW_BIN [SCENARIO ...]

Each round runs every variant once, interleaved (off, MCAP, rerun, both; old binary then
new, and new then old in the next round), so the ±30 % drift of this VM hits all variants
alike. Reports, per scenario and binary, the median and the minimum of the process wall
time (the whole run: set-up, stepping, finishing the files) and the ratio of medians against
sinks off, and the file sizes per simulated minute. A binary without a flag (an older build)
is left out of the variants it cannot run. `--record-hz` passes the sample rate to every run
that records.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DEFAULT_SCENARIOS = ["scenarios/paper.toml", "scenarios/swarm50.toml"]
VARIANTS = {
    "off": [],
    "mcap": ["--mcap", "{dir}/run.mcap"],
    "rerun": ["--rrd", "{dir}/run.rrd"],
    "both": ["--rrd", "{dir}/run.rrd", "--mcap", "{dir}/run.mcap"],
}


def run(binary, scenario, args, tmp, record_hz):
    cmd = [binary, "run", scenario, "--quiet", "--summary", f"{tmp}/summary.json"]
    cmd += [a.format(dir=tmp) for a in args]
    if args and record_hz is not None:
        cmd += ["--record-hz", str(record_hz)]
    started = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - started
    with open(f"{tmp}/summary.json") as f:
        sim_s = json.load(f)["sim_time_s"]
    sizes = {
        ext: os.path.getsize(f"{tmp}/run.{ext}")
        for ext in ("mcap", "rrd")
        if os.path.exists(f"{tmp}/run.{ext}")
    }
    for ext in sizes:
        os.remove(f"{tmp}/run.{ext}")
    return wall, sim_s, sizes


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("old")
    p.add_argument("new")
    p.add_argument("scenarios", nargs="*", default=DEFAULT_SCENARIOS)
    p.add_argument("--rounds", type=int, default=9)
    p.add_argument("--record-hz", type=int, default=None,
                   help="sample rate of the sinks (default: the binary's, 50 Hz)")
    a = p.parse_args()
    bins = {"old": a.old, "new": a.new}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for scenario in a.scenarios:
            path = scenario if os.path.isabs(scenario) else os.path.join(ROOT, scenario)
            times = {(b, v): [] for b in bins for v in VARIANTS}
            sizes = {}
            sim_s = None
            for r in range(a.rounds + 1):  # round 0 warms the page cache, not counted
                # The binaries take turns going first, so an order effect (the second run of
                # a pair finding the machine warmer or busier) hits both alike.
                order = list(bins.items())
                if r % 2:
                    order.reverse()
                for b, binary in order:
                    for v, args in VARIANTS.items():
                        wall, sim_s, sz = run(binary, path, args, tmp, a.record_hz)
                        if r > 0:
                            times[(b, v)].append(wall)
                            for ext, n in sz.items():
                                sizes[(b, ext)] = n
            name = os.path.basename(scenario)
            hz = f", sinks at {a.record_hz} Hz" if a.record_hz else ""
            print(f"\n{name} ({sim_s:g} s simulated, {a.rounds} interleaved rounds{hz})")
            print(f"{'binary':<6} {'variant':<6} {'median s':>9} {'min s':>7} {'median/off':>10}")
            for b in bins:
                off = statistics.median(times[(b, "off")])
                for v in VARIANTS:
                    t = times[(b, v)]
                    med = statistics.median(t)
                    print(f"{b:<6} {v:<6} {med:9.3f} {min(t):7.3f} {med / off:10.2f}")
                    out[f"{name}/{b}/{v}"] = {"median_s": med, "min_s": min(t), "ratio": med / off}
            for (b, ext), n in sorted(sizes.items()):
                per_min = n / 1e6 * 60.0 / sim_s
                print(f"{b:<6} .{ext} {n / 1e6:.1f} MB, {per_min:.1f} MB per simulated minute")
                out[f"{name}/{b}/{ext}_mb_per_min"] = per_min
    json.dump(out, sys.stderr, indent=1)
    print(file=sys.stderr)


if __name__ == "__main__":
    main()
