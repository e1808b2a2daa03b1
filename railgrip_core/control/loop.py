"""The closed loop in-process: a plant (the Plant contract of railgrip_core.model.plant), a controller, the driver's
demand.

Timing (one control period P_c = k publish periods, k a whole number):

* Over control period j, [j P_c, (j+1) P_c], the plant is advanced once with the commands held constant
  (k publish samples of publish_rate; the samples are exactly the publish samples a node would send).
* At its end t, the controller gets a `Measurement` built from the last sample's `measured_wheel_speed` and
  `measured_vehicle_speed` only (never the ground-truth fields), the driver's demand for the period starting at
  t (`demand_fn(t)`), its own held commands and the wheel radius; what it returns is held over the next period.
* The first period holds `initial_command` (the controller has no measurement yet).
* A controller that raises, or returns a wrong number of commands or a non-finite one, is stopped: the run
  records a ControllerError naming it, the time and the value, and goes on as the node does when commands stop
  (railgrip_ros/sim_node.py): the last valid command is held until `command_timeout` [s] after it was given,
  then ramps to zero at `timeout_ramp_rate` [N·m/s], step by step.  The run finishes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..model.command_rule import accepted, hold_then_ramp, ramp_drop
from ..errors import ControllerError, ParameterError
from ..model.timebase import rate_to_period_ns
from ..model.vehicle_samples import VehicleSamples
from .base import Controller, Measurement

DemandFn = Callable[[float], "float | Sequence[float]"]


@dataclass(frozen=True)
class ClosedLoopRun:
    samples: VehicleSamples  #: what the plant published (its `demand` is the controller's command)
    driver_demand: np.ndarray  #: (n, N) the driver's demand in force over each sample's period [N·m]
    control_times: np.ndarray  #: (n_calls,) instants the controller was asked [s]
    error: ControllerError | None  #: why the controller was stopped, if it was


class ProfileDemand:
    """The driver's demand from a torque profile, as `railgrip drive` sends it: at t, the mean of the profile
    over [t, t + period] [N·m] (period = the driver's publish period [s]).  Called at one instant, or `at` many
    at once (the same numbers: the same elementwise operations on an array; the closed loop knows its control
    instants beforehand, and one call for all of them saves ~0.1 ms of numpy per control period)."""

    def __init__(self, profile, period: float):
        self.profile, self.period = profile, period

    def __call__(self, t: float) -> float:
        return float(self.profile.integral(t + self.period) - self.profile.integral(t)) / self.period

    def at(self, times: np.ndarray) -> np.ndarray:
        """The demand at each of `times` [s] [N·m]."""
        times = np.asarray(times, dtype=float)
        return (self.profile.integral(times + self.period) - self.profile.integral(times)) / self.period


def profile_demand(profile, period: float) -> ProfileDemand:
    """The driver's demand from a torque profile (`ProfileDemand`)."""
    return ProfileDemand(profile, period)


def control_steps(controller_rate: float, publish_rate: float) -> int:
    """Publish periods per control period; ParameterError unless the control rate divides the publish rate."""
    pub_ns = rate_to_period_ns(publish_rate, "publish_rate")
    try:
        ctrl_ns = rate_to_period_ns(controller_rate, "controller.rate")
    except ValueError:
        raise ParameterError("controller.rate", controller_rate,
                             "must be a positive rate [Hz] whose period is a whole number of ns") from None
    if ctrl_ns % pub_ns:
        raise ParameterError("controller.rate", controller_rate,
                             f"must divide the publish rate {publish_rate!r} Hz (a whole number of publish periods)")
    return ctrl_ns // pub_ns


def run_closed_loop(plant, controller: Controller, demand_fn: DemandFn, duration: float, publish_rate: float, *,
                    wheel_radius: float | Sequence[float] | None = None, initial_command: float = 0.0,
                    command_timeout: float = 0.5, timeout_ramp_rate: float = 50000.0,
                    after_period: Callable[[float], None] | None = None) -> ClosedLoopRun:
    """Close `controller` around `plant` for `duration` [s] (a whole number of publish periods).

    wheel_radius [m] (one for all axles or one per axle) defaults to the plant's `wheel_radius`.
    command_timeout [s] and timeout_ramp_rate [N·m/s] are the fallback after a controller error (the node's
    settings and defaults).  `after_period(t)` is called after each control period with its end t [s] (the
    bench's run budget: what it raises ends the run); it does not change the run."""
    n_axles = int(plant.n_axles)
    radius = _per_axle(wheel_radius if wheel_radius is not None else plant.wheel_radius, n_axles, "wheel_radius")
    dt_ns = int(round(plant.dt * 1e9))
    pub_ns = rate_to_period_ns(publish_rate, "publish_rate")
    if pub_ns % dt_ns:
        raise ParameterError("publish_rate", publish_rate, f"must divide the physics rate {1e9 / dt_ns!r} Hz evenly")
    per = pub_ns // dt_ns
    k = control_steps(controller.rate, publish_rate)
    n_pub = round(duration * 1e9 / pub_ns)
    if n_pub <= 0 or abs(n_pub * pub_ns - duration * 1e9) > 1e-6 * pub_ns:
        raise ParameterError("duration", duration, f"must be a positive whole number of publish periods ({pub_ns} ns)")
    name = controller.name or type(controller).__name__
    fallback = _Fallback(int(round(command_timeout * 1e9)), ramp_drop(timeout_ramp_rate, plant.dt))

    held = tuple(float(initial_command) for _ in range(n_axles))
    demand_of = _demands_at_instants(demand_fn, plant.step_count if hasattr(plant, "step_count") else None,
                                     plant.time_ns, dt_ns, per, k, n_pub)
    demand = _per_axle(demand_of(0, plant.time_ns * 1e-9), n_axles, "demand")
    fallback.commanded(held, plant.time_ns)
    parts, demands, calls = [], [], []
    error: ControllerError | None = None
    done = 0
    while done < n_pub:
        count = min(k, n_pub - done)
        if error is None:
            torques = np.empty((count * per, n_axles))
            torques[:] = held
        else:
            torques = fallback.torques(plant.time_ns, count * per, dt_ns)
        s = plant.advance(torques, per)
        parts.append(s)
        demands.append((demand, len(s)))
        done += count
        t = float(s.time_ns[-1]) * 1e-9
        demand = _per_axle(demand_of(len(parts), t), n_axles, "demand")
        if error is None and done < n_pub:
            m = Measurement(t=t, wheel_speed=tuple(float(x) for x in s.measured_wheel_speed[-1]),
                            vehicle_speed=float(s.measured_vehicle_speed[-1]), demand=demand,
                            last_command=held, wheel_radius=radius)
            calls.append(t)
            new, error = checked_command(controller, m, name)
            if error is None:
                held = new
                fallback.commanded(held, int(s.time_ns[-1]))
        if after_period is not None:
            after_period(t)
    driver = np.repeat(np.array([d for d, _ in demands], dtype=float), [n for _, n in demands], axis=0)
    return ClosedLoopRun(VehicleSamples.concat(parts), driver.reshape(-1, n_axles), np.asarray(calls), error)


def _demands_at_instants(demand_fn: DemandFn, step0, time0_ns: int, dt_ns: int, per: int, k: int, n_pub: int):
    """demand(j, t): the driver's demand at the start of control period j (at t [s]).  A `ProfileDemand` is
    evaluated at every control instant at once: instant j is the end of j periods of k publish periods of `per`
    steps, the same integer time the plant reports (step count times dt_ns), so the same t."""
    if not isinstance(demand_fn, ProfileDemand) or step0 is None or step0 * dt_ns != time0_ns:
        return lambda j, t: demand_fn(t)
    done = np.minimum(np.arange(0, n_pub + k, k, dtype=np.int64), n_pub)
    times = [float(x) * 1e-9 for x in (step0 + done * per) * dt_ns]
    values = demand_fn.at(np.array(times)).tolist()

    def demand(j: int, t: float) -> float:
        if times[j] != t:  # a plant whose clock is not step count x dt: ask at t
            return demand_fn(t)
        return values[j]
    return demand


def checked_command(controller: Controller, m: Measurement, name: str):
    """(commands, None), or (None, ControllerError) if the controller raised or returned a bad command."""
    try:
        out = controller.command(m)
    except Exception as err:  # any failure of user code stops the controller, never the run
        return None, ControllerError(name, m.t, f"raised {type(err).__name__}: {err}")
    try:
        values = tuple(float(x) for x in out)
    except (TypeError, ValueError):
        return None, ControllerError(name, m.t, f"returned {out!r}, not a sequence of numbers")
    if len(values) != m.n_axles:
        return None, ControllerError(name, m.t, f"returned {len(values)} commands for {m.n_axles} axles: {out!r}")
    bad = [v for v in values if not accepted(v)]  # the node's refusal (command_rule, rule 1)
    if bad:
        return None, ControllerError(name, m.t, f"returned a non-finite command {bad[0]!r} (all: {values!r})")
    return values, None


class _Fallback:
    """The node's command rule (railgrip_core.model.command_rule) after a controller error: the last valid command
    holds until `timeout_ns` after it was given, then each step lowers |M| by `drop` [N·m] to zero."""

    def __init__(self, timeout_ns: int, drop: float):
        self.timeout_ns, self.drop = timeout_ns, drop
        self._cmd: tuple[float, ...] = ()
        self._since = 0
        self._applied: list[float] = []

    def commanded(self, cmd: tuple[float, ...], t_ns: int) -> None:
        self._cmd, self._since, self._applied = cmd, t_ns, list(cmd)

    def torques(self, first_ns: int, n: int, dt_ns: int) -> np.ndarray:
        cols = [hold_then_ramp(c, self._since, x, first_ns, n, dt_ns, self.timeout_ns, self.drop)
                for c, x in zip(self._cmd, self._applied)]
        if n:
            self._applied = [col[-1] for col in cols]
        return np.array(cols, dtype=float).reshape(len(cols), n).T.copy()


def _per_axle(value, n_axles: int, what: str) -> tuple[float, ...]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (float(value),) * n_axles
    values = tuple(float(x) for x in value)
    if len(values) == 1 and n_axles > 1:
        return values * n_axles
    if len(values) != n_axles:
        raise ParameterError(what, value, f"must have one value per axle ({n_axles})")
    return values
