"""The Python package over the engine: load and validate, step, numpy state and plans,
summaries equal to the command line's, recordings, sweeps equal to the CSV, bad input."""

import csv
import io
import json
import multiprocessing
import os
import subprocess
import threading
import time

import numpy as np
import pytest

import quadswarm

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
PAPER = os.path.join(ROOT, "scenarios", "paper_constraint.toml")
BIN = os.environ.get("QUADSWARM_BIN")
TIMING = ("wall_time", "real_time_factor", "time_us", "total_time_s")


def strip(v):
    if isinstance(v, dict):
        return {
            k: strip(x)
            for k, x in v.items()
            if not (k.startswith("wall_time") or k == "real_time_factor" or k.endswith("time_us") or k == "total_time_s")
        }
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v


def test_load_validates_and_describes_the_scenario():
    s = quadswarm.load(PAPER)
    assert s.name == "paper_constraint" and s.vehicles == 3 and s.duration_s == 80.0
    again = quadswarm.Scenario.from_toml(s.to_toml())
    assert again.vehicles == 3


@pytest.mark.parametrize(
    "text,key",
    [
        ("[quadrotor]\nmass_kg = -0.74\n", "quadrotor.mass_kg"),
        ("[sim]\ndt_s = nan\n", "sim.dt_s"),
        ("[[obstacles]]\ncenter_m = [1.0, 2.0, 3.0, 4.0]\nradius_m = 1.0\n", "center_m"),
        ("wings = 2\n", "wings"),
    ],
)
def test_bad_input_raises_scenario_error_naming_the_key(text, key):
    f = "[[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 2.0]\n"
    with pytest.raises(quadswarm.ScenarioError, match=key.replace("[", r"\[").replace("]", r"\]")):
        quadswarm.Scenario.from_toml(text + f)
    assert issubclass(quadswarm.ScenarioError, ValueError)


def test_bad_arguments_raise_scenario_error():
    s = quadswarm.load(PAPER)
    with pytest.raises(quadswarm.ScenarioError, match="duration_s"):
        quadswarm.Simulation(s, duration_s=-1.0)
    with pytest.raises(quadswarm.ScenarioError, match="threads"):
        quadswarm.Simulation(s, threads=0)
    with pytest.raises(quadswarm.ScenarioError):
        quadswarm.load(os.path.join(ROOT, "no-such-file.toml"))
    with pytest.raises(quadswarm.ScenarioError, match="seeds"):
        quadswarm.sweep(PAPER, seeds=[1, 5])
    with pytest.raises(quadswarm.ScenarioError):
        quadswarm.run(42)


def test_step_states_and_plans():
    sim = quadswarm.Simulation(quadswarm.load(PAPER), duration_s=3.0)
    assert sim.time_s == 0.0 and not sim.done
    assert np.isnan(sim.plans()).all(), "no plan before the first planner tick"
    sim.step()
    sim.step(n=199)
    assert abs(sim.time_s - 0.4) < 1e-12
    x = sim.states()
    assert x.dtype == np.float64 and x.shape == (3, 12)
    assert sim.vehicle_ids() == [0, 1, 2]
    assert np.isfinite(x).all()
    p = sim.plans()
    assert p.shape == (3, 5, 3) and np.isfinite(p).all()
    # The plan starts where the vehicle is and heads along the reference.
    assert np.linalg.norm(p[:, 0, :] - x[:, 0:3], axis=1).max() < 1.0
    sim.run()
    assert sim.done and abs(sim.time_s - 3.0) < 1e-12
    sim.step(10)  # past the end: nothing happens
    assert abs(sim.time_s - 3.0) < 1e-12


SWARM = os.path.join(ROOT, "scenarios", "swarm50.toml")


def _run_swarm(path):
    return quadswarm.run(path, duration_s=2.0)


def test_a_forked_child_runs_after_the_parent_started_the_worker_threads():
    # multiprocessing forks on Linux: the child has none of the parent's pool threads, and
    # must still finish (on one thread), with the parent's answer.
    parent = strip(_run_swarm(SWARM))
    with multiprocessing.get_context("fork").Pool(1) as pool:
        child = pool.apply_async(_run_swarm, (SWARM,)).get(timeout=120)
    assert strip(child) == parent


def test_the_paper_scenario_stepped_to_the_end_gives_the_command_lines_summary():
    sim = quadswarm.Simulation(quadswarm.load(PAPER), threads=2)
    while not sim.done:
        sim.step(1000)
    mine = strip(sim.summary())
    if BIN:
        out = subprocess.run(
            [BIN, "run", PAPER, "--quiet", "--summary", "-", "--threads", "2"],
            check=True,
            capture_output=True,
        )
        assert mine == strip(json.loads(out.stdout))
    assert mine["vehicles"] == 3 and mine["sim_time_s"] == 80.0 and mine["goal_reached"]
    assert strip(quadswarm.run(PAPER, threads=2)) == mine


def test_run_writes_the_recordings(tmp_path):
    rrd, mcap = tmp_path / "r.rrd", tmp_path / "r.mcap"
    s = quadswarm.run(PAPER, duration_s=2.0, rrd=rrd, mcap=mcap)
    assert s["sim_time_s"] == 2.0
    assert rrd.stat().st_size > 1000
    data = mcap.read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n", "finished MCAP"


def test_sweep_rows_equal_the_csv(tmp_path):
    rows = quadswarm.sweep(PAPER, seeds=range(1, 3), set={"sim.duration_s": [3.0, 4.0]}, jobs=2)
    assert [r["index"] for r in rows] == [0, 1, 2, 3]
    assert [r["seed"] for r in rows] == [1, 2, 1, 2]
    assert [r["sim.duration_s"] for r in rows] == [3.0, 3.0, 4.0, 4.0]
    assert all(r["status"] == "ok" and r["error"] is None for r in rows)
    if BIN:
        out = subprocess.run(
            [BIN, "sweep", PAPER, "--seeds", "1..2", "--set", "sim.duration_s=3.0,4.0", "--jobs", "2", "--quiet"],
            check=True,
            capture_output=True,
            text=True,
        )
        table = list(csv.DictReader(io.StringIO(out.stdout)))
        assert len(table) == len(rows)
        for mine, theirs in zip(rows, table):
            for k, v in theirs.items():
                if k in ("wall_time_s", "real_time_factor"):
                    continue
                assert mine[k] == quadswarm._cell(v), k


def test_the_gil_is_released_while_the_engine_steps():
    swarm = quadswarm.load(os.path.join(ROOT, "scenarios", "swarm50.toml"))
    sim = quadswarm.Simulation(swarm, duration_s=60.0, threads=1)
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(1)
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    time.sleep(0.05)
    before = len(ticks)
    started = time.perf_counter()
    # Step one 500-tick chunk (1 s of 50 vehicles) at a time until the engine has worked for
    # 0.1 s, however fast this machine is (a fixed number of ticks took under 20 ms once).
    calls = 0
    while time.perf_counter() - started < 0.1 and calls < 60:
        sim.step(500)
        calls += 1
    took = time.perf_counter() - started
    during = len(ticks) - before
    stop.set()
    t.join()
    assert abs(sim.time_s - calls * 1.0) < 1e-9
    # With the GIL held the counting thread could run only between the calls (about once
    # each); released, it counts about once a millisecond while the engine steps.
    assert during >= max(3 * calls, 0.2 * took / 0.0011), (during, calls, took)


class AltitudeCeiling:
    """The Python twin of examples/custom_cost_term.rs: z(k+s) <= max_m, soft."""

    name = "altitude_ceiling"

    def __init__(self, max_m, weight=1e4):
        self.max_m, self.weight = max_m, weight
        self.calls = 0

    def add_to(self, ctx, qp):
        self.calls += 1
        assert ctx.horizon == qp.horizon() and len(ctx.linearization) == ctx.horizon
        for s in range(1, qp.horizon() + 1):
            qp.add_soft_lower_bound("position", s, (0.0, 0.0, -1.0), -self.max_m, self.weight)


PENALTY = os.path.join(ROOT, "scenarios", "paper.toml")
TERMS = "".join(
    f'\n[[planner.terms]]\nname = "{n}"\n'
    for n in ("leader_tracking", "slot_tracking", "acceleration_effort", "obstacle_avoidance", "vehicle_avoidance")
)


def test_a_python_term_changes_the_plan_exactly_as_its_rust_twin():
    # paper.toml (penalties) climbs to ~10 m over the obstacles; a 4 m ceiling binds.
    text = open(PENALTY).read()
    free = quadswarm.Simulation(quadswarm.Scenario.from_toml(text), duration_s=30.0)
    free.run()
    py = quadswarm.Simulation(quadswarm.Scenario.from_toml(text), duration_s=30.0)
    term = AltitudeCeiling(4.0)
    py.add_term(term)
    py.run()
    rust = quadswarm.Simulation(
        quadswarm.Scenario.from_toml(text + TERMS + '[[planner.terms]]\nname = "altitude_band"\nmax_m = 4.0\nweight = 1e4\n'),
        duration_s=30.0,
    )
    rust.run()
    assert term.calls > 0
    top = lambda sim: sim.summary()  # noqa: E731
    a, b, f = strip(py.summary()), strip(rust.summary()), strip(free.summary())
    assert np.array_equal(py.states(), rust.states()), "the same rows give the same flight"
    for k in ("collisions", "min_vehicle_distance_m", "formation_error_max_m", "max_tilt_deg", "slack"):
        assert a[k] == b[k], k
    assert a["planner_terms"][-1]["name"] == "altitude_ceiling"
    assert a["max_tilt_deg"] != f["max_tilt_deg"] and a["slack"]["other"]["ticks"] > 0


def test_python_term_errors_surface_and_bad_terms_are_refused():
    class Broken:
        name = "broken"

        def add_to(self, ctx, qp):
            qp.add_linear("position", 99, (1.0, 0.0, 0.0))

    sim = quadswarm.Simulation(quadswarm.load(PAPER), duration_s=2.0)
    sim.add_term(Broken())
    with pytest.raises(quadswarm.ScenarioError, match="s must be in 1..=5"):
        sim.run()
    with pytest.raises(quadswarm.ScenarioError, match="name"):
        quadswarm.Simulation(quadswarm.load(PAPER)).add_term(object())
    started = quadswarm.Simulation(quadswarm.load(PAPER), duration_s=2.0)
    started.step()
    with pytest.raises(quadswarm.ScenarioError, match="before the first step"):
        started.add_term(AltitudeCeiling(4.0))

    kept = []

    class Keeper:
        name = "keeper"

        def add_to(self, ctx, qp):
            kept.append(qp)

    sim = quadswarm.Simulation(quadswarm.load(PAPER), duration_s=1.0)
    sim.add_term(Keeper())
    sim.run()
    with pytest.raises(RuntimeError, match="finished add_to"):
        kept[0].add_linear("position", 1, (1.0, 0.0, 0.0))


def _example(name):
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, os.path.join(ROOT, "python", "examples", f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_dask_example_fans_a_sweep_out_and_gets_the_same_rows():
    distributed = pytest.importorskip("dask.distributed")
    ex = _example("dask_sweep")
    sets = {"planner.max_speed_mps": [1.5, 2.0], "sim.duration_s": [4.0, 5.0]}
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2) as client:
        rows = ex.fan_out(PAPER, range(1, 3), sets, client)
    local = quadswarm.sweep(PAPER, seeds=range(1, 3), set=sets, jobs=2)
    drop = ("wall_time_s", "real_time_factor")
    assert [{k: v for k, v in r.items() if k not in drop} for r in rows] == [
        {k: v for k, v in r.items() if k not in drop} for r in local
    ]


def test_the_paper_example_draws_its_figure(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "paper.png"
    subprocess.run(
        [os.sys.executable, os.path.join(ROOT, "python", "examples", "paper.py"), PAPER, "--out", str(out)],
        check=True,
        cwd=ROOT,
        capture_output=True,
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
