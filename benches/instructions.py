#!/usr/bin/env python3
"""Instructions a run executes, old and new binary side by side: a measure this VM's drift
(+-30 % in wall time between runs) does not move.

    python3 benches/instructions.py OLD_BIN NEW_BIN CASE [CASE ...] [--threads N]

CASE is a scenario file, or `scaling:N:SECONDS` for `bench --case N --duration-s SECONDS`.
Each binary runs each case once under `valgrind --tool=callgrind` (logging off, one thread
by default, so the count does not depend on how the vehicle pool's parts were claimed) and
the table gives the program's total instructions, scenario loading and app building
included, and new / old. A binary's count repeats to within a small fraction of a per cent,
so a change of a per cent shows; it says nothing of cache misses or of how the threads
overlap on the cores, which the wall-time benchmarks (`ab.py`, `speed_targets.py`) measure.
A paper run takes ~10 s under valgrind, the 64-swap ~45 s.
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile


def command(binary, case, threads):
    if case.startswith("scaling:"):
        _, n, seconds = case.split(":")
        return [binary, "bench", "--case", n, "--duration-s", seconds, "--threads", threads]
    return [binary, "run", case, "--quiet", "--threads", threads]


def instructions(binary, case, threads):
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "callgrind.out")
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}"]
                       + command(binary, case, threads),
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        with open(out) as f:
            for line in f:
                m = re.match(r"(?:summary|totals):\s+(\d+)", line)
                if m:
                    return int(m.group(1))
    raise RuntimeError(f"no instruction total for {binary} {case}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("cases", nargs="+")
    ap.add_argument("--threads", default="1")
    a = ap.parse_args()
    print("| case | old instructions | new instructions | new / old |")
    print("|---|---|---|---|")
    for case in a.cases:
        old = instructions(a.old, case, a.threads)
        new = instructions(a.new, case, a.threads)
        print(f"| {case} | {old / 1e6:,.1f} M | {new / 1e6:,.1f} M | {new / old:.4f} |")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
