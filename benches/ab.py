#!/usr/bin/env python3
"""One case, several binaries, interleaved rounds: the median real-time factor of each.

    python3 benches/ab.py ROUNDS CASE BINARY [BINARY ...]

CASE is a scenario file, or `scaling:N:SECONDS` for the `bench --case N` scaling case. Each
round runs every binary once, in turn, so the VM's drift hits them alike; the output is the
median and range of the real-time factors per binary. Logging is off.
"""

import collections
import json
import statistics
import subprocess
import sys


def rtf(binary, case):
    if case.startswith("scaling:"):
        _, n, seconds = case.split(":")
        cmd = [binary, "bench", "--case", n, "--duration-s", seconds]
    else:
        cmd = [binary, "run", case, "--quiet", "--summary", "-"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return json.loads(out)["real_time_factor"]


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    rounds, case, binaries = int(sys.argv[1]), sys.argv[2], sys.argv[3:]
    got = collections.defaultdict(list)
    for _ in range(rounds):
        for b in binaries:
            got[b].append(rtf(b, case))
    for b in binaries:
        v = got[b]
        print(f"{case} {b}: median {statistics.median(v):.2f}  range {min(v):.2f}-{max(v):.2f}")


if __name__ == "__main__":
    main()
