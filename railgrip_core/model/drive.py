"""The traction drive of each axle: a torque demand becomes the applied axle torque.

A traction drive (inverter + motor + gear) does not apply the commanded torque at once and not without limit.
railgrip models it by two things, both per axle and both optional:

* **a first-order lag** of time constant tau [s] from the torque reference to the applied torque
  (the torque build-up of the current control loop and the motor's flux, lumped into one pole);
* **the motor envelope** |M_ref| <= min(max_torque, max_power / |omega|): a torque limit below the base speed
  omega_b = max_power / max_torque [rad/s], constant power above it.  Power is axle torque x axle speed: the
  gear is taken as lossless and the limits are stated on the axle side.

Where the limit sits.  In a real drive the inverter limits the torque *reference* (the current limit and the
field-weakening envelope act on the set point the current controller follows), and the applied torque then
follows the limited reference with the lag.  railgrip does the same: the demand is clipped to the envelope,
then lagged.  The lag state is the applied torque itself, so it stays consistent across steps whatever the
limit did.  Consequence, stated on purpose: at constant speed the applied torque never leaves the envelope
(it moves between its old value and a reference inside it); when the speed rises faster than the lag settles,
the applied torque can exceed max_power/|omega| for about one time constant, as it does in a real drive.

The envelope takes omega at the start of the physics step (one step explicit in omega): the drive is a
separate block evaluated before the contact step, so the solver's implicit step stays a function of a known
torque.  At omega = 0 the power limit is not active (only max_torque limits).

The lag is solved exactly for a reference held over the step, D:

    M(t + dt)   = D + (M - D) e^{-dt/tau}
    mean over the step = D + (M - D) (tau/dt) (1 - e^{-dt/tau})

and `Drive.step` returns the mean, because the solver treats the torque of a step as its mean over the step
(the trapezoidal rule on the impulse, like `TorqueProfile.step_means`).  Zero values mean "no lag" and
"no limit"; with all of them zero (`DriveSpec.ideal`) `Drive.step` returns the demand unchanged, bit for bit.

References: Lewandowski et al. 2022, section III (EMU with four 500 kW motors);
Bose, Modern Power Electronics and AC Drives (2002) (torque and field-weakening envelope of an
inverter-fed traction motor: constant torque up to the base speed, constant power above it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Sequence

from ..errors import ParameterError, ScenarioError
from .parsing import as_float, checked_mapping


@dataclass(frozen=True)
class DriveSpec:
    """Per-axle traction drive: lag and motor limits (axle side).  0 means no lag / no limit.

    Parameters
    ----------
    time_constant : float
        tau, first-order lag from torque reference to applied torque [s].
    max_power : float
        P_max, greatest mechanical power of the drive, axle torque x axle speed [W].
    max_torque : float
        M_max, greatest axle torque in magnitude [N·m].
    """

    time_constant: float = 0.0
    max_power: float = 0.0
    max_torque: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"drive.{f.name}", value, "must be a number")
            if not math.isfinite(value):
                raise ParameterError(f"drive.{f.name}", value, "must be finite (0 means no lag / no limit)")
            if value < 0.0:
                raise ParameterError(f"drive.{f.name}", value, "must be >= 0 (0 means no lag / no limit)")

    @property
    def ideal(self) -> bool:
        """True when the drive applies the demand at once and without limit (no lag, no envelope)."""
        return self.time_constant == 0.0 and self.max_power == 0.0 and self.max_torque == 0.0

    @property
    def base_speed(self) -> float:
        """omega_b = max_power / max_torque [rad/s]: constant torque below, constant power above (inf if no
        power limit, 0 if only a power limit)."""
        if self.max_power == 0.0:
            return math.inf
        if self.max_torque == 0.0:
            return 0.0
        return self.max_power / self.max_torque

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_mapping(cls, doc: Any, source: str) -> "DriveSpec":
        """The scenario key `drive: {time_constant: 0.02, max_power: 500000.0, max_torque: 30000.0}`.

        None (key absent or empty) is the ideal drive.  Unknown keys, non-numbers and negative values are a
        ScenarioError naming `drive.<field>`.
        """
        if doc is None:
            return cls()
        checked_mapping(doc, "drive", FIELDS, source)
        try:
            return cls(**{k: as_float(f"drive.{k}", v) for k, v in doc.items()})
        except ParameterError as err:
            raise ScenarioError(source, err.field, f"{err.reason}, got {err.value!r}") from None


FIELDS: tuple[str, ...] = tuple(f.name for f in fields(DriveSpec))


def torque_limit(spec: DriveSpec, omega: float) -> float:
    """The motor envelope min(max_torque, max_power/|omega|) [N·m] at axle speed omega [rad/s]; inf if none."""
    limit = spec.max_torque if spec.max_torque > 0.0 else math.inf
    speed = abs(omega)
    if spec.max_power > 0.0 and speed > 0.0:
        limit = min(limit, spec.max_power / speed)
    return limit


class Drive:
    """The drives of N axles (one spec for all): holds the applied torque of every axle between steps.

    `step(demand, omega, dt)` -> mean applied axle torque per axle over the step [N·m]; `torque` is the
    applied torque at the end of the last step (the lag state) [N·m].
    """

    def __init__(self, spec: DriveSpec, n_axles: int, initial_torque: Sequence[float] | None = None):
        if isinstance(n_axles, bool) or not isinstance(n_axles, int) or n_axles < 1:
            raise ParameterError("n_axles", n_axles, "must be a whole number >= 1")
        self.spec = spec
        self.n_axles = n_axles
        self._initial = [0.0] * n_axles if initial_torque is None else [float(m) for m in initial_torque]
        if len(self._initial) != n_axles:
            raise ParameterError("initial_torque", initial_torque, f"must have one value per axle ({n_axles})")
        self.torque: list[float] = list(self._initial)
        self._dt = math.nan  # dt the lag factors were computed for
        self._end_weight = 0.0  # e^{-dt/tau}: share of the old torque left at the end of the step
        self._mean_weight = 0.0  # (tau/dt)(1 - e^{-dt/tau}): share of the old torque in the step's mean
        self._ideal = spec.ideal
        self._limited = spec.max_power > 0.0 or spec.max_torque > 0.0
        self._m_max = spec.max_torque if spec.max_torque > 0.0 else math.inf

    def reset(self) -> None:
        """Back to the initial applied torques."""
        self.torque = list(self._initial)

    def _lag_weights(self, dt: float) -> None:
        if not dt > 0.0:
            raise ValueError(f"`dt` must be positive, got {dt!r}")
        tau = self.spec.time_constant
        if tau > 0.0:
            x = dt / tau
            self._end_weight = math.exp(-x)
            self._mean_weight = -math.expm1(-x) / x  # (1 - e^{-x}) / x without cancellation for small x
        else:
            self._end_weight = self._mean_weight = 0.0
        self._dt = dt

    def step_constants(self, dt: float) -> tuple[float, float, float, float, float, float]:
        """What `step` uses for steps of dt [s], for its compiled twin (stick_loop.run_sticking): (on,
        limited, M_max [N·m], P_max [W], end weight, mean weight), flags as 1.0/0.0."""
        if dt != self._dt:
            self._lag_weights(dt)
        return (0.0 if self._ideal else 1.0, 1.0 if self._limited else 0.0, self._m_max, self.spec.max_power,
                self._end_weight, self._mean_weight)

    def step(self, demand: Sequence[float], omega: Sequence[float], dt: float) -> list[float]:
        """Advance every axle's drive by one physics step.

        Parameters
        ----------
        demand : sequence of float
            torque demand per axle, held over the step [N·m].
        omega : sequence of float
            axle angular velocity at the start of the step [rad/s] (for the power limit).
        dt : float
            physics step [s].

        Returns
        -------
        list of float
            the mean applied axle torque over the step, per axle [N·m].  For an ideal spec: the demand, bit
            for bit.
        """
        if self._ideal:
            self.torque = list(demand)
            return list(demand)
        if dt != self._dt:
            self._lag_weights(dt)
        # One fused loop in plain floats: this runs at every physics step of every axle (N <= 8).
        m_max, p_max, limited = self._m_max, self.spec.max_power, self._limited
        end_w, mean_w = self._end_weight, self._mean_weight
        means: list[float] = []
        ends: list[float] = []
        for d, w, m in zip(demand, omega, self.torque):
            if limited:
                cap = m_max
                if p_max > 0.0:
                    speed = w if w >= 0.0 else -w
                    if speed > 0.0 and speed * cap > p_max:  # above the base speed: constant power
                        cap = p_max / speed
                if d > cap:
                    d = cap
                elif d < -cap:
                    d = -cap
            means.append(d + (m - d) * mean_w)
            ends.append(d + (m - d) * end_w)
        self.torque = ends
        return means
