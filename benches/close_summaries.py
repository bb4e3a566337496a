#!/usr/bin/env python3
"""Whether two binaries give the same outcomes and summaries within a relative tolerance.

    python3 benches/close_summaries.py [--rel TOL] [--abs TOL] OLD NEW SCENARIO [SCENARIO ...]

For a change that moves results by rounding (the solver's path changes, its answers agree to
its tolerance). Runs every scenario once with each binary (logging off) and compares the
JSON summaries without what a clock measures:
- outcomes must be equal: contacts, goal flags and counts, lost vehicles, non-finite
  states, solver failures, fallbacks and rescues, clarabel's share, the events;
- every other number must agree within `--rel` (default 1e-6) of the larger of the two, or
  within `--abs` (default 1e-9: a cost that is zero up to rounding);
- counts that follow the solver's path (iterations, how many QPs took each path, slack
  ticks) are listed when they differ, not failed.
Prints per scenario the largest relative difference and where, and the exit code is the
number of scenarios that fail.
"""

import argparse
import sys

from same_summaries import summary

OUTCOMES = (
    "collisions",
    "goal_reached",
    "vehicles_at_goal",
    "vehicles_lost",
    "nonfinite_states",
    "failures",
    "fallbacks",
    "qp_clarabel",
    "qp_rescued",
    "events",
    "vehicles",
    "scenario",
)
PATH_COUNTS = ("iterations", "closed_form", "constrained", "qp_active_set", "ticks", "solves")


def leaves(v, path=""):
    if isinstance(v, dict):
        for k in sorted(v):
            yield from leaves(v[k], f"{path}.{k}")
    elif isinstance(v, list) and not any(isinstance(x, (dict, list)) for x in v):
        yield path, v
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from leaves(x, f"{path}[{i}]")
    else:
        yield path, v


def compare(a, b, rel, tol_abs):
    """(failures, path-count differences, (largest relative difference, where))."""
    fails, counts, worst = [], [], (0.0, "")
    la, lb = dict(leaves(a)), dict(leaves(b))
    for path in sorted(set(la) | set(lb)):
        x, y = la.get(path), lb.get(path)
        if x == y:
            continue
        if any(o in path for o in OUTCOMES):
            fails.append(f"{path}: {x} != {y} (an outcome)")
        elif isinstance(x, int) and isinstance(y, int) and not isinstance(x, bool):
            (counts if any(c in path for c in PATH_COUNTS) else fails).append(f"{path}: {x} != {y}")
        elif isinstance(x, (int, float)) and isinstance(y, (int, float)) and not isinstance(x, bool):
            d = abs(x - y) / max(abs(x), abs(y))
            if d > worst[0]:
                worst = (d, f"{path}: {x} -> {y}")
            if d > rel and abs(x - y) > tol_abs:
                fails.append(f"{path}: {x} != {y} (relative {d:.2e})")
        else:
            fails.append(f"{path}: {x} != {y}")
    return fails, counts, worst


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rel", type=float, default=1e-6)
    ap.add_argument("--abs", type=float, default=1e-9, dest="tol_abs")
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("scenarios", nargs="+")
    args = ap.parse_args()
    failed = 0
    for s in args.scenarios:
        fails, counts, (d, where) = compare(
            summary(args.old, s), summary(args.new, s), args.rel, args.tol_abs
        )
        verdict = "FAIL" if fails else ("identical" if d == 0 and not counts else "within tolerance")
        print(f"{s}: {verdict}; largest relative difference {d:.2e} {where}")
        for line in fails[:10]:
            print("    fails:", line)
        for line in counts[:10]:
            print("    path count:", line)
        failed += bool(fails)
    sys.exit(failed)


if __name__ == "__main__":
    main()
