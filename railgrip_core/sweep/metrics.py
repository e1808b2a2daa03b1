"""Per-run metrics of a sweep: a registry of named functions of one run's samples.

Every metric is a float in SI units; `nan` means "does not apply to this run" (no slip: no onset time),
`inf` for `vibration_end` / `vibration_duration` means the vibrations had not ended when the run did.
The analysis behind them is `railgrip_core.runs.events` (onset, slip events, vibration intervals).

| metric | unit | meaning |
|---|---|---|
| `onset_time` | s | end of the first publish period in which the contact slipped; nan if it never did |
| `onset_torque` | N·m | applied axle torque M in that period; nan if no slip |
| `vibration_end` | s | end of the last slipping period of the last vibration interval; nan if no slip; inf if the run ends while it still vibrates (last slip within `analysis.DEFAULT_MAX_GAP` = 0.25 s of the end) |
| `vibration_duration` | s | `vibration_end` - `onset_time` (nan, inf likewise) |
| `slip_events` | - | number of slip events (adhesion -> slip transitions) in the run |
| `peak_spin` | m/s | greatest wheel spin \\|r·ω - v\\| over the run (creep plus the slip built up) |
| `adhesion_utilisation` | - | mean \\|T\\| / T0 over the run: how much of the available adhesion the run used |

Add one with the decorator; it receives a `RunView` (samples, parameters, onset and intervals computed once):

```python
@metric("mean_speed", "m/s", "mean vehicle speed over the run")
def _mean_speed(run: RunView) -> float:
    return float(np.mean(run.samples.vehicle_speed))
```
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import numpy as np

from ..runs.events import DEFAULT_MAX_GAP, Onset, VibrationInterval, slip_events, slip_onset, vibration_intervals
from ..model.params import ModelParams
from ..model.solver import Samples

NAN = float("nan")
INF = float("inf")


@dataclass(frozen=True)
class Metric:
    name: str
    unit: str  #: SI unit, "-" for a ratio or a count
    meaning: str
    compute: Callable[["RunView"], float]


METRICS: dict[str, Metric] = {}


def metric(name: str, unit: str, meaning: str):
    """Register a metric function under `name` (decorator)."""
    def register(func: Callable[["RunView"], float]) -> Callable[["RunView"], float]:
        if name in METRICS:
            raise ValueError(f"metric {name!r} is registered twice")
        METRICS[name] = Metric(name, unit, meaning, func)
        return func
    return register


@dataclass(frozen=True, eq=False)
class RunView:
    """One run's samples and parameters, with the analysis several metrics share computed once."""

    samples: Samples
    params: ModelParams

    @cached_property
    def t(self) -> np.ndarray:
        return self.samples.t

    @cached_property
    def onset(self) -> Onset | None:
        s = self.samples
        return slip_onset(self.t, s.slipped, s.applied_torque, s.tangential_force)

    @cached_property
    def intervals(self) -> list[VibrationInterval]:
        return vibration_intervals(self.t, self.samples.slipped, self.samples.tangential_force)

    @property
    def duration(self) -> float:
        """Sim time of the last sample [s]."""
        return float(self.t[-1]) if len(self.samples) else 0.0


def compute(samples, params: ModelParams, names: list[str] | tuple[str, ...] | None = None,
            axle_params: list[ModelParams] | None = None) -> dict[str, float]:
    """The named metrics (all registered ones by default) of one run, in the order asked.

    A whole-vehicle run (`VehicleSamples`) is measured axle by axle (`axle_params`: each axle's parameters)
    and summed up as the vehicle: the first onset over the axles (and its torque), the last vibration end,
    the slip events of all axles, the greatest spin, the mean utilisation (`VEHICLE_AGGREGATES`)."""
    names = list(names or METRICS)
    if not isinstance(samples, Samples):
        return _vehicle_metrics(samples, axle_params or [params] * samples.n_axles, names)
    view = RunView(samples, params)
    return {name: float(METRICS[name].compute(view)) for name in names}


# How a vehicle's metric follows from its axles' (metrics not listed: the mean over the axles).
VEHICLE_AGGREGATES: dict[str, Callable[[list[float]], float]] = {
    "onset_time": lambda xs: min((x for x in xs if x == x), default=NAN),
    "vibration_end": lambda xs: max((x for x in xs if x == x), default=NAN),
    "slip_events": sum,
    "peak_spin": max,
}


def _vehicle_metrics(samples, axle_params: list[ModelParams], names: list[str]) -> dict[str, float]:
    views = [RunView(Samples.of_axle(samples, i), p) for i, p in enumerate(axle_params)]
    per_axle = {name: [float(METRICS[name].compute(v)) for v in views] for name in METRICS}
    out = {}
    for name in names:
        values = per_axle[name]
        if name == "onset_torque":  # the torque of the axle that slipped first
            onsets = per_axle["onset_time"]
            first = min(range(len(onsets)), key=lambda i: onsets[i] if onsets[i] == onsets[i] else INF)
            out[name] = values[first] if onsets[first] == onsets[first] else NAN
        elif name == "vibration_duration":
            out[name] = VEHICLE_AGGREGATES["vibration_end"](per_axle["vibration_end"]) - \
                VEHICLE_AGGREGATES["onset_time"](per_axle["onset_time"])
        else:
            out[name] = float(VEHICLE_AGGREGATES.get(name, lambda xs: float(np.mean(xs)))(values))
    return out


@metric("onset_time", "s", "end of the first publish period in which the contact slipped; nan: no slip")
def _onset_time(run: RunView) -> float:
    return NAN if run.onset is None else run.onset.time


@metric("onset_torque", "N·m", "applied axle torque in the first slipping period; nan: no slip")
def _onset_torque(run: RunView) -> float:
    return NAN if run.onset is None else run.onset.torque


@metric("vibration_end", "s", "end of the last vibration interval; nan: no slip; inf: still vibrating at the end")
def _vibration_end(run: RunView) -> float:
    if not run.intervals:
        return NAN
    end = run.intervals[-1].end
    return INF if run.duration - end <= DEFAULT_MAX_GAP else end


@metric("vibration_duration", "s", "vibration_end - onset_time; nan: no slip; inf: still vibrating at the end")
def _vibration_duration(run: RunView) -> float:
    return _vibration_end(run) - _onset_time(run)


@metric("slip_events", "-", "number of slip events (adhesion -> slip transitions)")
def _slip_events(run: RunView) -> float:
    return float(slip_events(run.samples.slipped).size)


@metric("peak_spin", "m/s", "greatest wheel spin |r*omega - v| over the run")
def _peak_spin(run: RunView) -> float:
    s = run.samples
    if not len(s):
        return NAN
    return float(np.max(np.abs(run.params.wheel_radius * s.wheel_speed - s.vehicle_speed)))


@metric("adhesion_utilisation", "-", "mean |T| / T0 over the run")
def _adhesion_utilisation(run: RunView) -> float:
    if not len(run.samples):
        return NAN
    return float(np.mean(np.abs(run.samples.tangential_force)) / run.params.adhesion_force)
