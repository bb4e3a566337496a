#!/usr/bin/env python3
"""Whether two binaries give the same summaries, minus the wall-clock fields.

    python3 benches/same_summaries.py OLD NEW SCENARIO [SCENARIO ...]

Runs every scenario once with each binary (logging off) and compares the JSON summaries
field by field, leaving out what a clock measures (wall time, real-time factor, solve times
and their totals). Prints `identical` or the first differing fields per scenario; the exit
code is the number of scenarios that differ. This is the proof a behaviour-keeping change
(a refactor, a speed-up) gives: every summary identical before and after.
"""

import json
import subprocess
import sys

CLOCK = ("wall", "total_time_s", "real_time_factor", "_us", "per_vehicle_second")


def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if not any(c in k for c in CLOCK)}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v


def diff(a, b, path=""):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            yield from diff(a.get(k), b.get(k), f"{path}.{k}")
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            yield from diff(x, y, f"{path}[{i}]")
    elif a != b:
        yield f"{path}: {a} != {b}"


def summary(binary, scenario):
    cmd = [binary, "run", scenario, "--quiet", "--summary", "-"]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode:
        sys.exit(f"{binary} {scenario}: exit {out.returncode}: {out.stderr[-400:]}")
    return strip(json.loads(out.stdout))


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    old, new, scenarios = sys.argv[1], sys.argv[2], sys.argv[3:]
    differ = 0
    for s in scenarios:
        d = list(diff(summary(old, s), summary(new, s)))
        print(f"{s}: {'identical' if not d else f'{len(d)} fields differ'}")
        for line in d[:8]:
            print("   ", line)
        differ += bool(d)
    sys.exit(differ)


if __name__ == "__main__":
    main()
