#!/usr/bin/env python3
"""What recording costs in instructions, per thread group: a measure that this VM's drift
(+-30 % in wall time between runs) does not move, beside `recording_overhead.py`'s wall time.

    python3 benches/recording_instructions.py OLD_BIN NEW_BIN [SCENARIO] [--duration-s S]

Each binary runs the scenario (default scenarios/paper.toml) once per variant (sinks off,
MCAP, rerun, both) under `valgrind --tool=callgrind --separate-threads=yes`, and each
thread's instruction count is put in a group by the code the thread ran: the simulation
(the main thread and the vehicle pool), the Foxglove writer, our rerun logger, rerun's own
threads (batcher, file writer, stream), and the rest. Instruction counts of
one binary repeat to within a fraction of a per cent between runs (timing-dependent paths
aside), so a change of a per cent or two shows. They say nothing of how well the threads
overlap on the cores: that is what the wall-time benchmark measures. Needs valgrind; a
paper run takes ~10 s per variant under it.
"""

import argparse
import glob
import os
import re
import subprocess
import tempfile

VARIANTS = {
    "off": [],
    "mcap": ["--mcap", "{dir}/run.mcap"],
    "rerun": ["--rrd", "{dir}/run.rrd"],
    "both": ["--rrd", "{dir}/run.rrd", "--mcap", "{dir}/run.mcap"],
}
GROUPS = ["simulation", "foxglove writer", "rerun logger", "rerun's threads", "other"]
# The first group whose code a thread's profile names (thread 1 is the simulation's).
PATTERNS = [
    ("foxglove writer", re.compile(r"quadswarm::recording::foxglove::")),
    ("rerun logger", re.compile(r"quadswarm::recording::rerun_(logger|columns)::")),
    ("rerun's threads", re.compile(r"re_log_encoding|re_chunk|re_sdk")),
    ("simulation", re.compile(r"quadswarm::parallel::")),
]


def group_of(path, text):
    if path.endswith("-01"):
        return "simulation"
    for name, pattern in PATTERNS:
        if pattern.search(text):
            return name
    return "other"


def measure(binary, scenario, args, tmp, duration):
    for f in glob.glob(f"{tmp}/cg.*"):
        os.remove(f)
    # Names written out in full in every thread's file (compressed, each is written once,
    # in whichever file first needs it).
    cmd = ["valgrind", "--tool=callgrind", "--separate-threads=yes", "--compress-strings=no",
           f"--callgrind-out-file={tmp}/cg.%p", binary, "run", scenario, "--quiet"]
    cmd += [a.format(dir=tmp) for a in args]
    if duration is not None:
        cmd += ["--duration-s", str(duration)]
    subprocess.run(cmd, check=True, capture_output=True)
    totals = dict.fromkeys(GROUPS, 0)
    for path in glob.glob(f"{tmp}/cg.*-*"):
        with open(path, errors="replace") as f:
            text = f.read()
        m = re.search(r"^summary: (\d+)", text, re.M)
        if m:
            totals[group_of(path, text)] += int(m.group(1))
    for f in glob.glob(f"{tmp}/run.*"):
        os.remove(f)
    return totals


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("scenario", nargs="?", default="scenarios/paper.toml")
    ap.add_argument("--duration-s", type=float, default=None)
    a = ap.parse_args()
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for variant, args in VARIANTS.items():
            for label, binary in (("old", a.old), ("new", a.new)):
                rows[(label, variant)] = measure(binary, a.scenario, args, tmp, a.duration_s)
    print(f"{a.scenario}: instructions [M] per thread group (callgrind)")
    head = ["binary", "variant"] + GROUPS + ["all", "simulation ÷ off"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for (label, variant), t in rows.items():
        off = rows[(label, "off")]["simulation"]
        cells = [label, variant] + [f"{t[g] / 1e6:.1f}" for g in GROUPS]
        cells += [f"{sum(t.values()) / 1e6:.1f}", f"{t['simulation'] / off:.3f}"]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
