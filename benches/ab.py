#!/usr/bin/env python3
"""One case, several binaries, interleaved rounds: the median real-time factor of each.

    python3 benches/ab.py ROUNDS CASE BINARY [BINARY ...]

CASE is a scenario file, or `scaling:N:SECONDS` for the `bench --case N` scaling case. Each
round runs every binary once, in turn (the order turning each round), so the VM's drift
hits them alike; the output is the median and range of the real-time factors per binary,
and the median over rounds of its RTF over the first binary's. Logging is off.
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
    for k in range(rounds):
        # The order turns every round, so that no binary always runs first after a pause.
        for b in binaries[k % len(binaries):] + binaries[:k % len(binaries)]:
            got[b].append(rtf(b, case))
    first = got[binaries[0]]
    for b in binaries:
        v = got[b]
        # Per round, this binary's RTF over the first's: the VM's phase, which moves both
        # runs of a round alike, cancels; its median is finer than the medians' ratio.
        ratio = statistics.median(x / y for x, y in zip(v, first))
        print(f"{case} {b}: median {statistics.median(v):.2f}  range {min(v):.2f}-{max(v):.2f}"
              f"  per-round ratio to the first {ratio:.3f}")


if __name__ == "__main__":
    main()
