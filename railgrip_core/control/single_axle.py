"""A bridge, for tests and studies until the whole-vehicle plant exists: the single-axle
`railgrip_core.model.solver.Simulator` behind the Plant contract (`advance(demands (n_steps, N), steps_per_sample)
-> VehicleSamples`, `n_axles`, `dt`, `time_ns`) with N = 1 and exact sensors (the measured signals are the true
values).  `railgrip_core.model.plant.Plant` replaces it.

Positions (vehicle position, wheel angle) are integrated from the samples by the trapezoidal rule at the
publish rate: good enough for the distance metrics, not the solver's own quantity.  `adhesion_changes`
[(time [s], {parameter: value})] changes the contact (a patch by time, since one axle has no track) at the
start of the first `advance` that begins at or after the time.
"""

from __future__ import annotations

import numpy as np

from ..model.params import ModelParams
from ..model.solver import REST, Simulator, State
from ..model.vehicle_samples import VehicleSamples


class SingleAxlePlant:
    n_axles = 1

    def __init__(self, params: ModelParams, physics_rate: float = 10000.0, state: State = REST,
                 adhesion_changes: list[tuple[float, dict[str, float]]] | None = None):
        self.sim = Simulator(params, physics_rate, state)
        self._changes = sorted(adhesion_changes or [], key=lambda c: c[0])
        self._position = 0.0
        self._angle = 0.0
        self._last_v, self._last_w = self.sim.state.vehicle_speed, self.sim.state.wheel_speed

    @property
    def dt(self) -> float:
        return self.sim.dt

    @property
    def time_ns(self) -> int:
        return self.sim.time_ns

    @property
    def params(self) -> ModelParams:
        return self.sim.params

    @property
    def wheel_radius(self) -> tuple[float, ...]:
        return (self.sim.params.wheel_radius,)

    def advance(self, demands, steps_per_sample: int) -> VehicleSamples:
        d = np.asarray(demands, dtype=float)
        if d.ndim != 2 or d.shape[1] != 1:
            raise ValueError(f"`demands` must have shape (n_steps, 1), got {d.shape}")
        while self._changes and self._changes[0][0] * 1e9 <= self.sim.time_ns + 0.5:
            self.sim.set_params(self.sim.params.replace(**self._changes.pop(0)[1]))
        s = self.sim.advance(d[:, 0], steps_per_sample)
        h = steps_per_sample * self.sim.dt
        x = self._position + _trapezoid_steps(self._last_v, s.vehicle_speed, h)
        a = self._angle + _trapezoid_steps(self._last_w, s.wheel_speed, h)
        if len(s):
            self._position, self._angle = float(x[-1]), float(a[-1])
            self._last_v, self._last_w = float(s.vehicle_speed[-1]), float(s.wheel_speed[-1])
        col = lambda arr: np.asarray(arr).reshape(-1, 1)  # noqa: E731
        n = len(s)
        exact = dict(
            time_ns=s.time_ns, vehicle_speed=s.vehicle_speed, vehicle_position=x,
            wheel_speed=col(s.wheel_speed), wheel_angle=col(a), tangential_force=col(s.tangential_force),
            adhesion_force=np.full((n, 1), self.sim.params.adhesion_force), slip_velocity=col(s.slip_velocity),
            slipped=col(s.slipped), applied_torque=col(s.applied_torque),
            demand=col(d[steps_per_sample - 1::steps_per_sample, 0]))
        return VehicleSamples.without_sensors(**exact)


def _trapezoid_steps(first: float, values: np.ndarray, h: float) -> np.ndarray:
    """Running trapezoidal integral of samples `values` spaced h [s] apart, from a value `first` h before them."""
    return np.cumsum(0.5 * h * (np.concatenate(([first], values[:-1])) + values))
