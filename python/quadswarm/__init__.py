"""quadswarm: cooperative formation flight of quadrotor swarms under hierarchical MPC.

The same engine as the ``quadswarm`` command line (Rust, bevy_ecs, clarabel), driven from
Python: scenarios validated exactly as on the command line, simulations stepped with the GIL
released, states and plans as numpy arrays, summaries and sweep rows as plain dicts.

>>> import quadswarm
>>> sim = quadswarm.Simulation(quadswarm.load("scenarios/paper.toml"), duration_s=5.0)
>>> sim.run()
>>> sim.states().shape
(3, 12)
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Union

import numpy as np

from ._quadswarm import QpBuilder, Scenario, ScenarioError, TermContext, load
from ._quadswarm import Simulation as _Simulation
from ._quadswarm import _run, _sweep

__all__ = [
    "QpBuilder",
    "Scenario",
    "ScenarioError",
    "Simulation",
    "STATE_COLUMNS",
    "load",
    "run",
    "sweep",
    "TermContext",
]

#: The columns of :meth:`Simulation.states`: position [m], velocity [m/s], roll, pitch,
#: yaw [rad] and body rates p, q, r [rad/s] (ENU, z up).
STATE_COLUMNS = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r")


class Simulation(_Simulation):
    """One scenario in the engine.

    ``Simulation(scenario, threads=None, duration_s=None)``: ``threads`` workers for the
    per-vehicle loops (default: all cores; the pool is process-wide, the first simulation
    fixes it), ``duration_s`` overrides the scenario's. Bad values raise
    :class:`ScenarioError`.
    """

    def states(self) -> np.ndarray:
        """Every vehicle's state, float64 of shape (N, 12), rows in :meth:`vehicle_ids`
        order, columns :data:`STATE_COLUMNS`."""
        return np.asarray(self._states(), dtype=np.float64).reshape(-1, 12)

    def plans(self) -> np.ndarray:
        """Every vehicle's last planned positions p(k+s|k), s = 1..horizon: float64 of shape
        (N, horizon, 3); NaN for a vehicle without a plan (before the first planner tick,
        or lost)."""
        flat, horizon = self._plans()
        return np.asarray(flat, dtype=np.float64).reshape(-1, horizon, 3)

    def summary(self) -> Dict[str, Any]:
        """The run's summary so far: the same fields and values as the JSON summary of
        ``quadswarm run`` (non-finite values are None)."""
        return json.loads(self._summary_json())


def _scenario(path_or_scenario: Union[str, os.PathLike, Scenario]) -> Scenario:
    if isinstance(path_or_scenario, Scenario):
        return path_or_scenario
    if isinstance(path_or_scenario, (str, os.PathLike)):
        return load(os.fspath(path_or_scenario))
    raise ScenarioError(
        f"scenario must be a path or a quadswarm.Scenario, got {type(path_or_scenario).__name__}"
    )


def run(
    path_or_scenario: Union[str, os.PathLike, Scenario],
    duration_s: Optional[float] = None,
    threads: Optional[int] = None,
    rrd: Optional[Union[str, os.PathLike]] = None,
    mcap: Optional[Union[str, os.PathLike]] = None,
) -> Dict[str, Any]:
    """Runs a scenario to its end and returns its summary dict; ``rrd`` / ``mcap`` write the
    rerun and MCAP recordings exactly as ``quadswarm run --rrd/--mcap`` (finished even when
    the run is interrupted with Ctrl-C)."""
    s = _scenario(path_or_scenario)
    text = _run(
        s,
        duration_s,
        threads,
        None if rrd is None else os.fspath(rrd),
        None if mcap is None else os.fspath(mcap),
    )
    return json.loads(text)


def _literal(key: str, v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float, np.integer, np.floating)):
        return repr(float(v)) if isinstance(v, (float, np.floating)) else str(int(v))
    if isinstance(v, str):
        return json.dumps(v)
    raise ScenarioError(f"set[{key!r}] values must be numbers, booleans or strings, got {v!r}")


def _seed_range(seeds: Iterable[int]) -> "tuple[int, int]":
    values = sorted(int(s) for s in seeds)
    if not values:
        raise ScenarioError("seeds must not be empty")
    if values[0] < 0 or values != list(range(values[0], values[-1] + 1)):
        raise ScenarioError(
            f"seeds must be consecutive non-negative integers (a range), got {list(seeds)!r}"
        )
    return values[0], values[-1]


def _cell(v: str) -> Any:
    if v == "":
        return None
    if v in ("true", "false"):
        return v == "true"
    for cast in (int, float):
        try:
            return cast(v)
        except ValueError:
            pass
    return v


def sweep(
    path: Union[str, os.PathLike],
    seeds: Iterable[int] = range(1, 9),
    set: Optional[Mapping[str, Sequence[Any]]] = None,  # noqa: A002 - the CLI's name
    jobs: Optional[int] = None,
) -> List[Dict[str, Any]]:
    """Runs every combination of the seeds and the ``set`` values (dotted scenario keys to
    lists of values) as its own simulation, ``jobs`` in parallel, and returns one dict per
    run: the rows of ``quadswarm sweep``'s CSV, numbers as numbers (``pandas.DataFrame(rows)``
    makes the table)."""
    sets = [(k, [_literal(k, v) for v in vs]) for k, vs in (set or {}).items()]
    header, rows = _sweep(os.fspath(path), _seed_range(seeds), sets, jobs)
    return [{h: _cell(c) for h, c in zip(header, r)} for r in rows]
