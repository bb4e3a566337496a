#!/usr/bin/env python3
"""The planner's per-vehicle solve-time p99 and the real-time factor of one scenario, several
binaries in alternating rounds (the VM drifts by +-30 %, so they share its phases).

    python3 benches/planner_p99.py ROUNDS SCENARIO [--threads N] BINARY [BINARY ...]

The p99 is the summary's `planner.solve_time_us.p99` (a vehicle's planner tick: neighbour
gathering, term building, the QP with its fallback; pricing the terms afterwards is not in
it). Prints the median and range of each per binary, and the planner stage's total time
(`planner.total_time_s`, the sum of those ticks: finer than the p99's histogram buckets,
~4 % apart) with its median ratio to the first binary's in the same round. Logging is off.
"""

import json
import statistics
import subprocess
import sys


def main():
    args = sys.argv[1:]
    threads = []
    if "--threads" in args:
        i = args.index("--threads")
        threads = ["--threads", args[i + 1]]
        del args[i:i + 2]
    if len(args) < 3:
        sys.exit(__doc__)
    rounds, scenario, binaries = int(args[0]), args[1], args[2:]
    got = {b: [] for b in binaries}
    for _ in range(rounds):
        for b in binaries:
            cmd = [b, "run", scenario, "--quiet", "--summary", "-"] + threads
            s = json.loads(subprocess.run(cmd, capture_output=True, text=True,
                                          check=True).stdout)
            planner = s["planner"]
            got[b].append((planner["solve_time_us"]["p99"], s["real_time_factor"],
                           planner["total_time_s"]))
    first = [x[2] for x in got[binaries[0]]]
    for b in binaries:
        p = [x[0] for x in got[b]]
        r = [x[1] for x in got[b]]
        t = [x[2] * 1e3 for x in got[b]]
        ratio = statistics.median(x[2] / f for x, f in zip(got[b], first))
        print(f"{b}: planner p99 median {statistics.median(p):.1f} us "
              f"({min(p):.0f}-{max(p):.0f}), RTF median {statistics.median(r):.1f} "
              f"({min(r):.1f}-{max(r):.1f}), planner total median "
              f"{statistics.median(t):.1f} ms ({min(t):.1f}-{max(t):.1f}), "
              f"{ratio:.3f}x the first binary's")


if __name__ == "__main__":
    main()
