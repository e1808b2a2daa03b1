"""The single axle as a plant for the closed loop: the vehicle with N = 1 of `compose.build_single_axle` (the
`plant.Plant` contract: `advance(demands (n_steps, 1), steps_per_sample) -> VehicleSamples`, `n_axles`, `dt`,
`time_ns`) with exact sensors (the measured signals are the true values).

Positions (vehicle position, wheel angle) are integrated from the samples by the trapezoidal rule at the
publish rate, as the controller studies were computed (good enough for the distance metrics; the Plant's own,
integrated at the physics rate, differ from them at second order in the publish period).
`adhesion_changes` [(time [s], {parameter: value})] changes the contact (a patch by time, since one axle has no
track) at the start of the first `advance` that begins at or after the time.
"""

from __future__ import annotations

import numpy as np

from ..model.compose import build_single_axle
from ..model.params import ModelParams
from ..model.solver import REST, State
from ..model.vehicle_samples import VehicleSamples


class SingleAxlePlant:
    n_axles = 1

    def __init__(self, params: ModelParams, physics_rate: float = 10000.0, state: State = REST,
                 adhesion_changes: list[tuple[float, dict[str, float]]] | None = None):
        self.plant = build_single_axle(params, physics_rate, state)
        self._params = params
        self._changes = sorted(adhesion_changes or [], key=lambda c: c[0])
        self._position = 0.0
        self._angle = 0.0
        self._last_v, self._last_w = float(state[0]), float(state[1])

    @property
    def dt(self) -> float:
        return self.plant.dt

    @property
    def time_ns(self) -> int:
        return self.plant.time_ns

    @property
    def params(self) -> ModelParams:
        """The axle's parameters now (after the adhesion changes so far)."""
        return self._params

    @property
    def wheel_radius(self) -> tuple[float, ...]:
        return (self._params.wheel_radius,)

    def advance(self, demands, steps_per_sample: int) -> VehicleSamples:
        d = np.asarray(demands, dtype=float)
        if d.ndim != 2 or d.shape[1] != 1:
            raise ValueError(f"`demands` must have shape (n_steps, 1), got {d.shape}")
        while self._changes and self._changes[0][0] * 1e9 <= self.plant.time_ns + 0.5:
            change = self._changes.pop(0)[1]
            self._params = self._params.replace(**change)
            self.plant.set_axle_params(change)
        s = self.plant.advance(d, steps_per_sample)
        h = steps_per_sample * self.plant.dt
        x = self._position + _trapezoid_steps(self._last_v, s.vehicle_speed, h)
        a = self._angle + _trapezoid_steps(self._last_w, s.wheel_speed[:, 0], h)
        if len(s):
            self._position, self._angle = float(x[-1]), float(a[-1])
            self._last_v, self._last_w = float(s.vehicle_speed[-1]), float(s.wheel_speed[-1, 0])
        fields = {f: getattr(s, f) for f in s.__dataclass_fields__}
        fields.update(vehicle_position=x, wheel_angle=a.reshape(-1, 1))
        return VehicleSamples(**fields)


def _trapezoid_steps(first: float, values: np.ndarray, h: float) -> np.ndarray:
    """Running trapezoidal integral of samples `values` spaced h [s] apart, from a value `first` h before them."""
    return np.cumsum(0.5 * h * (np.concatenate(([first], values[:-1])) + values))
