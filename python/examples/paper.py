"""The paper scenario from Python: fly it, then plot the top view and the inter-vehicle
distances with matplotlib (an optional dependency: pip install matplotlib).

    python python/examples/paper.py [scenarios/paper_constraint.toml] [--out paper.png]
"""

import argparse
import itertools

import numpy as np

import quadswarm

ap = argparse.ArgumentParser()
ap.add_argument("scenario", nargs="?", default="scenarios/paper_constraint.toml")
ap.add_argument("--out", default="paper.png")
args = ap.parse_args()

sim = quadswarm.Simulation(quadswarm.load(args.scenario))
times, states = [], []
while not sim.done:
    sim.step(25)  # sample every 50 ms
    times.append(sim.time_s)
    states.append(sim.states())
x = np.stack(states)  # (T, N, 12)
print({k: sim.summary()[k] for k in ("collisions", "min_vehicle_distance_m", "goal_reached")})

import matplotlib  # noqa: E402 - optional, only for the figure

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, (top, dist) = plt.subplots(1, 2, figsize=(12, 5))
for i, vid in enumerate(sim.vehicle_ids()):
    top.plot(x[:, i, 0], x[:, i, 1], label=f"vehicle {vid}")
top.set(xlabel="x [m]", ylabel="y [m]", title="top view", aspect="equal")
top.legend()
for i, j in itertools.combinations(range(x.shape[1]), 2):
    dist.plot(times, np.linalg.norm(x[:, i, :3] - x[:, j, :3], axis=1), label=f"{i}-{j}")
dist.set(xlabel="t [s]", ylabel="distance [m]", title="inter-vehicle distances")
dist.legend()
fig.savefig(args.out, dpi=100)
print("wrote", args.out)
