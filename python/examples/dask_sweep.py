"""A sweep fanned out with Dask: one task per seed, each a quadswarm sweep of its own, the
rows gathered into one table. Locally (the default) Dask runs the tasks on a thread pool of
this machine; point `--scheduler` at a `dask-scheduler` address to use a cluster whose
workers have quadswarm installed.

    pip install "dask[distributed]"
    python python/examples/dask_sweep.py scenarios/paper_constraint.toml --seeds 1..8 \
        --set planner.max_speed_mps=1.5,2.0 [--scheduler tcp://host:8786]
"""

import argparse

import quadswarm


def parse_range(text):
    a, _, b = text.partition("..")
    return range(int(a), int(b or a) + 1)


def parse_set(items):
    out = {}
    for item in items:
        key, _, values = item.partition("=")
        out[key] = [float(v) for v in values.split(",")]
    return out


def one_seed(path, seed, sets):
    """One task: every `sets` combination for one seed (the rows of `quadswarm sweep`)."""
    return quadswarm.sweep(path, seeds=range(seed, seed + 1), set=sets, jobs=1)


def fan_out(path, seeds, sets, client):
    futures = [client.submit(one_seed, path, s, sets, pure=False) for s in seeds]
    rows = [r for f in client.gather(futures) for r in f]
    # Each task numbered its rows from 0; give them the single-machine sweep's order (seeds
    # fastest, then the first key, ..., the last key slowest) and its indices.
    rows.sort(key=lambda r: (tuple(r[k] for k in reversed(list(sets))), r["seed"]))
    for i, r in enumerate(rows):
        r["index"] = i
    return rows


def main():
    from dask.distributed import Client

    ap = argparse.ArgumentParser()
    ap.add_argument("scenario")
    ap.add_argument("--seeds", default="1..4")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--scheduler", default=None, help="address of a dask scheduler (default: local)")
    args = ap.parse_args()
    with Client(args.scheduler) if args.scheduler else Client(processes=False, n_workers=1, threads_per_worker=2) as client:
        rows = fan_out(args.scenario, parse_range(args.seeds), parse_set(args.set), client)
    for r in rows:
        print(r["seed"], {k: r[k] for k in parse_set(args.set)}, r["status"], r["min_vehicle_distance_m"])


if __name__ == "__main__":
    main()
