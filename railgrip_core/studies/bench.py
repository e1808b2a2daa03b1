"""The anti-slip bench: a controller on every case of a benchmark family (railgrip_core.sweep.family), one row per
case, and the spread over the family.

Each case runs three times besides the controller: open loop (the driver's demand straight to the drive), and the
ideal controller (railgrip_core.studies.ideal: 0.98 of the holding torque of the true T0 ahead), the yardstick of
the distance.  Figures per case and controller (ground truth, as docs/control.md judges; the controller never
sees it):

| figure | unit | meaning |
|---|---|---|
| `utilisation` | - | the worst axle's sum T / sum T0 over the samples in which the driver's demand exceeds what its contact holds (`analysis.holding_torque` of the T0 under it) |
| `mean_utilisation` | - | the same over all axles' over-limit samples together |
| `peak_slip_speed` | m/s | max of r*omega - v over those samples, any axle (creep + frictional slip) |
| `rms_slip_speed` | m/s | root mean square of r*omega - v over them |
| `longest_stick_slip` | s | the longest vibration interval (`analysis.vibration_intervals`) inside an over-limit interval, any axle |
| `readhesion_time` | s | the longest time from an over-limit interval's start to re-adhesion, any axle; inf if one never re-adheres |
| `distance_lost` | m | the ideal controller's distance over the run minus this one's |
| `contact_energy` | J | energy dissipated in the contacts: the integral of sum_i 2 T_i (r omega_i - v) dt (creep + slip) |
| `slip_events` | - | adhesion -> slip transitions inside the over-limit intervals, all axles |

A case without an over-limit sample (the controller kept the demand below no limit: it never happens in the
families) has nan utilisation and slip speeds.  The spread of each figure over the family: median, worst, and the
10 % tail (the 10th percentile of a figure where higher is better, the 90th where lower is better).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, fields
from typing import Any, Mapping, Sequence

import numpy as np

from ..runs.events import axle_metrics, holding_torque
from ..errors import ParameterError
from ..runs.scenario import simulate_vehicle
from ..sweep.family import BenchCase
from ..control.loop import profile_demand, run_closed_loop

OPEN_LOOP = "open_loop"
IDEAL = "ideal"
HIGHER_IS_BETTER = {"utilisation", "mean_utilisation"}
FIGURES = ("utilisation", "mean_utilisation", "peak_slip_speed", "rms_slip_speed", "longest_stick_slip",
           "readhesion_time", "distance_lost", "contact_energy", "slip_events")


@dataclass(frozen=True)
class BenchRow:
    case: str
    controller: str  #: the controller's label, `open_loop` or `ideal`
    utilisation: float
    mean_utilisation: float
    peak_slip_speed: float
    rms_slip_speed: float
    longest_stick_slip: float
    readhesion_time: float
    distance: float  #: distance run [m]
    contact_energy: float
    slip_events: int
    distance_lost: float = math.nan  #: filled against the case's ideal run [m]
    error: str = ""  #: the ControllerError that stopped the controller, if one did

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


DEFAULT_CPU_BUDGET = 120.0  #: CPU seconds one run may take [s] (a family case takes ~0.5-2 s; 2026-12-19)
DEFAULT_WALL_BUDGET = 900.0  #: wall-clock seconds one run may take [s] (a controller that waits uses no CPU)


class RunTimedOut(RuntimeError):
    """A bench run went over its budget: the bench marks it "timed out" and goes on with the next."""


class RunBudget:
    """The CPU (this thread's) and wall-clock time one run may take, checked between control periods (or
    one-second blocks, open loop): `check(t)` raises RunTimedOut naming the sim time t [s] reached."""

    def __init__(self, cpu_seconds: float = DEFAULT_CPU_BUDGET, wall_seconds: float = DEFAULT_WALL_BUDGET):
        for field, value in (("cpu_budget", cpu_seconds), ("wall_budget", wall_seconds)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise ParameterError(field, value, "must be a positive number of seconds")
        self.cpu_seconds, self.wall_seconds = float(cpu_seconds), float(wall_seconds)
        self._cpu0, self._wall0 = time.thread_time(), time.perf_counter()

    def check(self, t: float) -> None:
        cpu, wall = time.thread_time() - self._cpu0, time.perf_counter() - self._wall0
        if cpu > self.cpu_seconds or wall > self.wall_seconds:
            raise RunTimedOut(f"timed out at t = {t:.2f} s of the run after {cpu:.1f} s CPU / {wall:.1f} s wall "
                              f"(budget {self.cpu_seconds:g} s CPU / {self.wall_seconds:g} s wall)")


@dataclass(frozen=True)
class BenchTask:
    """One run of the bench: a case and what closes its loop (a `controller:` mapping, OPEN_LOOP or IDEAL),
    and the run's budget [s] (RunBudget)."""

    case: BenchCase
    label: str
    controller: Mapping[str, Any] | str
    cpu_budget: float = DEFAULT_CPU_BUDGET
    wall_budget: float = DEFAULT_WALL_BUDGET


def failed_row(case: str, label: str, error: str) -> BenchRow:
    """The row of a run that gave no samples (timed out, or raised on a worker): every figure nan."""
    nan = math.nan
    return BenchRow(case, label, nan, nan, nan, nan, nan, nan, nan, nan, 0, nan, error)


def timed_out(row: BenchRow) -> bool:
    return row.error.startswith("timed out")


def _closed_loop(scenario, plant, controller, budget: RunBudget):
    """The in-process closed loop as `simulate_vehicle` runs it (the same call: the same bits), within budget."""
    controller.reset()
    return run_closed_loop(plant, controller, profile_demand(scenario.torque, 1.0 / scenario.publish_rate),
                           scenario.n_samples() / scenario.publish_rate, scenario.publish_rate,
                           wheel_radius=[a.params.wheel_radius for a in scenario.vehicle.axles],
                           after_period=budget.check)


def run_bench_task(task: BenchTask) -> BenchRow:
    """Run one case with one controller in-process and measure it (the function a Dask worker runs); a run
    over its budget gives a row "timed out" instead of hanging the bench."""
    budget = RunBudget(task.cpu_budget, task.wall_budget)
    try:
        return _run_and_measure(task, budget)
    except RunTimedOut as err:
        return failed_row(task.case.name, task.label, str(err))


def _run_and_measure(task: BenchTask, budget: RunBudget) -> BenchRow:
    scenario, samples, driver, error = run_task(task, budget)
    return measure(task.case.name, task.label, [a.params for a in scenario.vehicle.axles], samples, driver, error)


def run_task(task: BenchTask, budget: RunBudget | None = None):
    """One bench run: (scenario, VehicleSamples, the driver's demand (n, N) [N·m], controller error or "");
    RunTimedOut past the budget (the task's own if none is given)."""
    from ..runs.scenario import make_plant
    budget = budget or RunBudget(task.cpu_budget, task.wall_budget)
    case = task.case
    if task.controller == OPEN_LOOP:
        scenario = case.scenario()
        duration = scenario.n_samples() / scenario.publish_rate
        samples, _ = simulate_vehicle(scenario, progress=lambda done: budget.check(done * duration))
        period = 1.0 / scenario.publish_rate
        driver = profile_demand(scenario.torque, period).at(samples.t - period)
        driver = np.column_stack([driver] * samples.n_axles)
        error = ""
    else:
        if task.controller == IDEAL:
            from .ideal import IdealController
            scenario = case.scenario()
            plant = make_plant(scenario)
            controller = IdealController(plant, case.axes["controller_rate"])
        else:
            scenario = case.scenario(task.controller)
            plant = make_plant(scenario)
            controller = scenario.controller
        run = _closed_loop(scenario, plant, controller, budget)
        samples, driver, error = run.samples, run.driver_demand, str(run.error or "")
    return scenario, samples, driver, error


def measure(case: str, label: str, axle_params: Sequence[Any], s, driver: np.ndarray, error: str = "") -> BenchRow:
    """The bench's figures of one run: samples `s` (VehicleSamples) and the driver's demand (n, N) [N·m]."""
    t, v = s.t, s.vehicle_speed
    spin = np.column_stack([p.wheel_radius * s.wheel_speed[:, k] - v for k, p in enumerate(axle_params)])
    worst, forces, limits, spins = math.inf, 0.0, 0.0, []
    longest, readhesion, events = 0.0, 0.0, 0
    for k, p in enumerate(axle_params):
        hold = holding_torque(p, s.adhesion_force[:, k], v)
        over = driver[:, k] > hold
        if not over.any():
            continue
        f, a = float(np.sum(s.tangential_force[over, k])), float(np.sum(s.adhesion_force[over, k]))
        worst = min(worst, f / a)
        forces, limits = forces + f, limits + a
        spins.append(spin[over, k])
        for m in axle_metrics(t, driver[:, k], hold, s.tangential_force[:, k], s.adhesion_force[:, k],
                              s.slipped[:, k], spin[:, k], s.slip_velocity[:, k]):
            longest = max(longest, m.longest_vibration)
            readhesion = max(readhesion, m.readhesion_time if math.isfinite(m.readhesion_time) else math.inf)
            events += m.slip_events
    over_spin = np.concatenate(spins) if spins else np.empty(0)
    power = 2.0 * np.sum(s.tangential_force * spin, axis=1)
    energy = float(np.sum(power)) * (float(t[1] - t[0]) if len(t) > 1 else 0.0)
    nan = math.nan
    return BenchRow(case, label, worst if spins else nan, forces / limits if spins else nan,
                    float(over_spin.max()) if spins else nan, float(np.sqrt(np.mean(over_spin ** 2))) if spins else nan,
                    longest, readhesion if spins else nan, float(s.vehicle_position[-1] - s.vehicle_position[0]),
                    energy, events, nan, error)


def tasks_for(cases: Sequence[BenchCase], controllers: Mapping[str, Mapping[str, Any]],
              yardsticks: bool = True, cpu_budget: float = DEFAULT_CPU_BUDGET,
              wall_budget: float = DEFAULT_WALL_BUDGET) -> list[BenchTask]:
    """Every (case, controller) run, with the open-loop and ideal runs of each case first when `yardsticks`,
    each with the budget given [s]."""
    out = []
    for case in cases:
        runs = [(OPEN_LOOP, OPEN_LOOP), (IDEAL, IDEAL)] if yardsticks else []
        runs += list(controllers.items())
        out += [BenchTask(case, label, doc, cpu_budget, wall_budget) for label, doc in runs]
    return out


def with_distance_lost(rows: Sequence[BenchRow]) -> list[BenchRow]:
    """The rows with `distance_lost` against their case's ideal run (nan without one)."""
    from dataclasses import replace
    ideal = {r.case: r.distance for r in rows if r.controller == IDEAL}
    return [replace(r, distance_lost=ideal.get(r.case, math.nan) - r.distance) for r in rows]


def bench_rows(cases: Sequence[BenchCase], controllers: Mapping[str, Mapping[str, Any]], client=None,
               cpu_budget: float = DEFAULT_CPU_BUDGET, wall_budget: float = DEFAULT_WALL_BUDGET) -> list[BenchRow]:
    """Every case with every controller (label -> `controller:` mapping) and the yardsticks, rows in task order
    with `distance_lost`: on the Dask `client` (through the sweep's runner), or one after the other here without
    one (the form for a user's pytest: `bench_rows(load_family(path).cases[:3], {"mine": {"type": "pkg:Mine"}})`).
    A run over its budget [s] (RunBudget) is a row "timed out"."""
    RunBudget(cpu_budget, wall_budget)  # checked before anything runs
    tasks = tasks_for(cases, controllers, cpu_budget=cpu_budget, wall_budget=wall_budget)
    if client is None:
        return with_distance_lost([run_bench_task(t) for t in tasks])
    from ..sweep.runner import run_on_cluster
    rows: list[BenchRow] = []

    def failed(i: int, err: BaseException) -> BenchRow:
        return failed_row(tasks[i].case.name, tasks[i].label, f"{type(err).__name__}: {' '.join(str(err).split())}")
    run_on_cluster(client, tasks, rows.append, run_bench_task, failed)
    order = {(t.case.name, t.label): i for i, t in enumerate(tasks)}
    return with_distance_lost(sorted(rows, key=lambda r: order[(r.case, r.controller)]))


def spread(rows: Sequence[BenchRow], figure: str) -> dict[str, float]:
    """median, worst and the 10 % tail of one figure over the rows (nan ones left out)."""
    if figure not in FIGURES:
        raise ParameterError("figure", figure, f"is not a bench figure (known: {', '.join(FIGURES)})")
    values = np.array([getattr(r, figure) for r in rows], dtype=float)
    values = values[~np.isnan(values)]
    if values.size == 0:
        return {"median": math.nan, "worst": math.nan, "tail10": math.nan}
    higher = figure in HIGHER_IS_BETTER
    return {"median": float(np.median(values)), "worst": float(values.min() if higher else values.max()),
            "tail10": float(np.percentile(values, 10 if higher else 90))}


ROW_FIELDS = tuple(f.name for f in fields(BenchRow))
