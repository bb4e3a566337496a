#!/usr/bin/env python3
"""Real-time factors of quadswarm and two peer simulators on this machine, in one run.

    python3 benches/peers.py --quadswarm target/release/quadswarm \
        --gym-pybullet-drones PATH/TO/gym-pybullet-drones [--counts 3,50,1000] [--seconds 10]

What each one simulates (so the comparison is honest):
- quadswarm: RK4 rigid-body plant at 500 Hz, attitude MPC at 100 Hz, position MPC at ~11 Hz,
  cooperative MPC planner at ~2.9 Hz with collision avoidance, collision monitor
  (`bench --scaling` case: grid formations crossing; logging off).
- gym-pybullet-drones (PyBullet physics at 240 Hz, DSLPIDControl per drone at 48 Hz; no
  planning, no avoidance): its CtrlAviary + DSLPIDControl loop of examples/pid.py, hovering to
  a fixed target. Needs `pip install pybullet gymnasium transforms3d scipy` and its source
  (it is not on the package index): pass the checkout with --gym-pybullet-drones.
- crazyflow (`pip install crazyflow`; JAX on the CPU, analytical/sys-id physics at 500 Hz,
  its state controller; no planning, no avoidance): Sim(n_drones=N).state_control + step.

Each peer runs in its own process; a peer that cannot be imported is reported as such
instead of a number. Wall time excludes set-up (model loading, JIT compilation: crazyflow
is stepped once before timing).
"""

import argparse
import json
import subprocess
import sys
import textwrap
import time

GPD = textwrap.dedent(
    """
    import sys, time, json
    import numpy as np
    sys.path.insert(0, {src!r})
    from gym_pybullet_drones.envs.CtrlAviary import CtrlAviary
    from gym_pybullet_drones.control.DSLPIDControl import DSLPIDControl
    from gym_pybullet_drones.utils.enums import DroneModel, Physics
    n, seconds = {n}, {seconds}
    side = int(np.ceil(np.sqrt(n)))
    xyz = np.array([[0.5 * (i % side), 0.5 * (i // side), 0.5] for i in range(n)])
    env = CtrlAviary(drone_model=DroneModel.CF2X, num_drones=n, initial_xyzs=xyz,
                     physics=Physics.PYB, pyb_freq=240, ctrl_freq=48, gui=False)
    ctrl = [DSLPIDControl(drone_model=DroneModel.CF2X) for _ in range(n)]
    action = np.zeros((n, 4))
    steps = int(seconds * env.CTRL_FREQ)
    start = time.perf_counter()
    for _ in range(steps):
        obs, *_ = env.step(action)
        for j in range(n):
            action[j, :], _, _ = ctrl[j].computeControlFromState(
                control_timestep=env.CTRL_TIMESTEP, state=obs[j],
                target_pos=xyz[j] + np.array([0.0, 0.0, 0.5]))
    wall = time.perf_counter() - start
    env.close()
    print(json.dumps({{"sim_s": steps / env.CTRL_FREQ, "wall_s": wall}}))
    """
)

CRAZYFLOW = textwrap.dedent(
    """
    import time, json
    import numpy as np
    from crazyflow.sim import Sim
    n, seconds = {n}, {seconds}
    sim = Sim(n_worlds=1, n_drones=n, control="state", freq=500, device="cpu")
    sim.reset()
    rate = getattr(sim, "control_freq", None) or getattr(sim, "state_freq", 100)
    per = sim.freq // rate
    for width in (16, 13):  # the state command's length differs between releases
        cmd = np.zeros((1, n, width))
        cmd[..., 2] = 0.5
        try:
            sim.state_control(cmd); sim.step(per)  # JIT compilation, not timed
            break
        except AssertionError:
            continue
    steps = int(seconds * rate)
    start = time.perf_counter()
    for _ in range(steps):
        sim.state_control(cmd)
        sim.step(per)
    np.asarray(sim.data.states.pos)  # wait for the device
    wall = time.perf_counter() - start
    print(json.dumps({{"sim_s": steps / rate, "wall_s": wall}}))
    """
)


def peer(code, timeout):
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"timed out after {timeout} s"
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or ["no output"])[-1]
        return f"unavailable ({last[:80]})"
    r = json.loads(out.stdout.strip().splitlines()[-1])
    return f"{r['sim_s'] / r['wall_s']:.2f}x"


def ours(binary, n, seconds):
    out = subprocess.run([binary, "bench", "--case", str(n), "--duration-s", str(seconds)],
                         capture_output=True, text=True, check=True)
    return f"{json.loads(out.stdout)['real_time_factor']:.2f}x"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quadswarm", required=True, help="path of the quadswarm binary")
    ap.add_argument("--gym-pybullet-drones", dest="gpd", help="checkout of its source")
    ap.add_argument("--counts", default="3,50,1000")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--timeout", type=float, default=1800.0)
    ap.add_argument("--skip-gym", action="store_true", help="run only quadswarm and crazyflow")
    a = ap.parse_args()
    counts = [int(c) for c in a.counts.split(",")]
    print("| vehicles | quadswarm (plant + MPC lower layer + MPC planner with avoidance) "
          "| gym-pybullet-drones (PyBullet + PID) | crazyflow (JAX, plant + state controller) |")
    print("|---|---|---|---|")
    for n in counts:
        t0 = time.time()
        q = ours(a.quadswarm, n, a.seconds)
        g = peer(GPD.format(src=a.gpd, n=n, seconds=a.seconds), a.timeout) \
            if a.gpd and not a.skip_gym else "not run"
        c = peer(CRAZYFLOW.format(n=n, seconds=a.seconds), a.timeout)
        print(f"| {n} | {q} | {g} | {c} |", flush=True)
        print(f"  ({time.time() - t0:.0f} s for this row)", file=sys.stderr)


if __name__ == "__main__":
    main()
