#!/usr/bin/env python3
"""CPU time per thread of a run, sinks off and on: what recording asks of a 2-core machine.

    python3 benches/thread_cpu.py [--rounds 3] [--hz 2000] BINARY [SCENARIO ...]

Each variant (off, MCAP, rerun, both) runs under `perf record -e cpu-clock -F HZ` (no call
graphs, so perf itself costs little), `rounds` times, interleaved; the samples of each thread
are counted and turned into milliseconds (samples / HZ), median over the rounds. Threads are
grouped: the simulation (the main thread and the vehicle pool), the Foxglove writer, our
rerun logger, and rerun's own threads (chunk batcher, file writer, stream).

Two ratios follow. `sim/off`: the simulation thread's CPU against the run with sinks off
(its own recording work: the samples and the sends, plus this VM's drift between runs).
`floor`: the wall-time ratio against sinks off that these CPU demands force on `--cores`
cores however well the scheduler packs them: max(simulation thread, all threads / cores) /
simulation with sinks off. A measured ratio can only be above it (the rest is overlap lost:
the serial end of a run, set-up, threads waiting for a core); a target below the floor
needs less CPU, not better overlap.

`wall`: the summary's `wall_time_s` (the stepping, without set-up and the files' ends).
A fifth variant, `busy`, runs with sinks off while an unrelated process keeps the other
core busy (a Python loop): how much this machine slows the simulation thread when its
neighbour core works, whatever the work. On a virtual machine whose two vCPUs share a
physical core or its frequency budget, that alone sets a floor under any recording's
overhead: a writer thread that keeps the other core busy costs at least this much.
Needs `perf` (linux-perf) on the PATH.
"""

import argparse
import collections
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from recording_overhead import DEFAULT_SCENARIOS, VARIANTS  # noqa: E402 (same variants)

GROUPS = ["simulation", "foxglove writer", "rerun logger", "rerun threads"]


def group_of(comm, tid, pid):
    if tid == pid or comm.startswith("quadswarm-vehic"):
        return "simulation"
    if comm.startswith("quadswarm-foxgl"):
        return "foxglove writer"
    if comm.startswith("quadswarm-rerun"):
        return "rerun logger"
    return "rerun threads"


def measure(binary, scenario, args, tmp, hz, busy=False):
    if busy:
        neighbour = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        try:
            time.sleep(0.2)
            return measure(binary, scenario, args, tmp, hz)
        finally:
            neighbour.kill()
            neighbour.wait()
    data = f"{tmp}/perf.data"
    cmd = ["perf", "record", "-q", "-e", "cpu-clock", "-F", str(hz), "-o", data, "--"]
    cmd += [binary, "run", scenario, "--quiet", "--summary", f"{tmp}/summary.json"]
    cmd += [a.format(dir=tmp) for a in args]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    out = subprocess.run(
        ["perf", "script", "-i", data, "-F", "pid,tid,comm"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    ms = collections.Counter()
    for line in out.splitlines():
        parts = line.split()
        if len(parts) < 2:
            continue
        # "comm pid/tid" (comm may contain spaces)
        pid, tid = (int(x) for x in parts[-1].split("/"))
        comm = " ".join(parts[:-1])
        ms[group_of(comm, tid, pid)] += 1000.0 / hz
    with open(f"{tmp}/summary.json") as f:
        ms["wall"] = json.load(f)["wall_time_s"] * 1000.0
    return ms


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("binary")
    p.add_argument("scenarios", nargs="*", default=DEFAULT_SCENARIOS)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--hz", type=int, default=2000)
    p.add_argument("--cores", type=int, default=2)
    a = p.parse_args()
    os.chdir(ROOT)
    with tempfile.TemporaryDirectory() as tmp:
        for scenario in a.scenarios:
            runs = collections.defaultdict(list)
            for _ in range(a.rounds):
                for name, args in VARIANTS.items():
                    runs[name].append(measure(a.binary, scenario, args, tmp, a.hz))
                runs["busy"].append(measure(a.binary, scenario, [], tmp, a.hz, busy=True))
            med = {
                name: {g: statistics.median(r[g] for r in rs) for g in GROUPS + ["wall"]}
                for name, rs in runs.items()
            }
            off = med["off"]["simulation"]
            print(f"\n{os.path.basename(scenario)} ({a.rounds} rounds, CPU ms per thread group, median)")
            head = "variant " + "".join(f"{g:>17}" for g in GROUPS)
            head += f"{'all':>9}{'sim/off':>9}{'floor':>8}{'wall':>8}{'wall/off':>9}"
            print(head)
            for name, m in med.items():
                total = sum(m[g] for g in GROUPS)
                sim = m["simulation"]
                floor = max(sim, total / a.cores) / off
                cols = "".join(f"{m[g]:17.1f}" for g in GROUPS)
                wall = f"{m['wall']:8.1f}{m['wall'] / med['off']['wall']:8.2f}x"
                print(f"{name:8}{cols}{total:9.1f}{sim / off:8.2f}x{floor:7.2f}x{wall}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
