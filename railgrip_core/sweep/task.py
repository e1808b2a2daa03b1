"""What a worker does with one run: simulate it exactly as `railgrip simulate` does, then its metrics.

Pure Python + numpy (no Dask, no ROS): the function a Dask worker executes, and the benchmark's plain loop.
The samples come from `scenario.simulate` (with `--bags`, from `batch.run_to_bag`, which writes the same bag
`railgrip simulate` writes), so a row's metrics are those of `railgrip simulate` on the same scenario, bit for bit.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from .. import __version__
from ..runs.batch import run_to_bag
from ..runs.scenario import Scenario, simulate, simulate_vehicle
from .metrics import compute

OK = "ok"
FAILED = "failed"


@dataclass(frozen=True)
class RunTask:
    run_id: int
    scenario: Scenario
    metrics: tuple[str, ...]
    bag_path: str | None = None  #: write the run's bag here (a path the worker can reach)


@dataclass(frozen=True)
class RunResult:
    run_id: int
    status: str  #: "ok" or "failed"
    metrics: dict[str, float] = field(default_factory=dict)
    error: str = ""  #: one line; "" if ok
    wall_time: float = 0.0  #: [s] wall time of the simulation and the metrics on the worker


def failed(run_id: int, err: BaseException | str, wall_time: float = 0.0) -> RunResult:
    text = err if isinstance(err, str) else f"{type(err).__name__}: {err}"
    return RunResult(run_id, FAILED, {}, " ".join(text.split()), wall_time)


def run_task(task: RunTask) -> RunResult:
    """Simulate one run and compute its metrics; an exception becomes a failed result, never a crash."""
    start = time.perf_counter()
    try:
        if task.bag_path:
            samples, _ = run_to_bag(task.scenario, task.bag_path)
        elif task.scenario.is_vehicle:
            samples, _ = simulate_vehicle(task.scenario)
        else:
            samples, _ = simulate(task.scenario)
        axles = [a.params for a in task.scenario.vehicle.axles] if task.scenario.is_vehicle else None
        values = compute(samples, task.scenario.params, task.metrics, axles)
    except Exception as err:  # noqa: BLE001 -- a run's failure is its row; the sweep goes on
        return failed(task.run_id, err, time.perf_counter() - start)
    return RunResult(task.run_id, OK, values, "", time.perf_counter() - start)


def worker_ready() -> str:
    """Run on every worker before the sweep: unpickling it imports this module (and the simulator) there
    once, up front, and a worker without railgrip fails here, before any run.  Returns its railgrip version."""
    return __version__
