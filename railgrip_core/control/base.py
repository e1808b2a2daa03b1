"""The controller interface: what an anti-slip controller may see (`Measurement`) and what it must do
(`Controller`).

A controller sees only what a real vehicle measures: the tooth-wheel wheel speed of each axle, the vehicle speed
reference (radar or a trailer axle), the driver's torque demand, its own last commands and the wheel radius
(geometry is known to a real controller).  It never sees the tangential force T, the frictional slip v_ss, the
adhesion limit T0 or the true vehicle speed: `Measurement` has no field for them, and the closed loop
(`railgrip_core.control.loop`) builds it from the plant's `measured_*` signals only.

A controller is deterministic and keeps its state in the object: the same measurements after `reset()` give
the same commands.  Parameters are declared once per class (`PARAMETERS`: default, unit, meaning, source) and
checked when the controller is built, with errors that name the field and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

from ..errors import ParameterError


# The named sets of defaults a `controller:` mapping can ask for with `defaults: NAME` (docs/control.md, "Which
# defaults a bag re-simulates with").  CURRENT_DEFAULTS is the registered defaults (Param.default);
# LEGACY_DEFAULTS the defaults every bag in bags/control/ was recorded with, which a recorded mapping without
# `defaults` follows on re-simulation (each class lists them whole in DEFAULT_SETS).
CURRENT_DEFAULTS = "family"
LEGACY_DEFAULTS = "exact_sensor"
# The registered defaults as they stood when recordings first named `family` (2026-12-19) but did not yet list
# the values it resolved to: a recorded mapping that names `family` without listing every parameter follows
# this snapshot on re-simulation (control.as_recorded), since the registered defaults have moved since.
FIRST_FAMILY = "family_2026_12_19"
# The registered defaults as they stood on 2026-12-25, before the observer's release_ends_probe was on: named so
# the law of that day's figures (docs/control.md) runs as it was (`defaults: family_2026_12_25`).  Recordings of
# that day list every value they ran with (to_record), so they need no set to re-simulate.
FAMILY_2026_12_25 = "family_2026_12_25"


@dataclass(frozen=True)
class Measurement:
    """What the controller gets at one control instant (all per-axle tuples have one entry per axle, leading
    axle first)."""

    t: float  #: sim time of the samples [s] (end of the publish period just completed)
    wheel_speed: tuple[float, ...]  #: measured wheel angular velocity omega_i [rad/s]
    vehicle_speed: float  #: measured vehicle speed reference v_ref [m/s]
    demand: tuple[float, ...]  #: the driver's axle torque demand for the coming period [N·m]
    last_command: tuple[float, ...]  #: the commands this controller gave last (held until now) [N·m]
    wheel_radius: tuple[float, ...]  #: wheel radius r_i [m]

    @property
    def n_axles(self) -> int:
        return len(self.wheel_speed)

    def slip_speed(self, k: int) -> float:
        """Measured slip speed of axle k, r_k*omega_k - v_ref [m/s] (creep plus frictional slip)."""
        return self.wheel_radius[k] * self.wheel_speed[k] - self.vehicle_speed


@dataclass(frozen=True)
class Param:
    """One controller parameter: default (None = required), unit, meaning, where the default comes from, and
    the admissible range (lower bound inclusive unless `positive`)."""

    default: float | None
    unit: str
    meaning: str
    source: str = ""
    minimum: float = 0.0
    maximum: float = math.inf
    positive: bool = False  #: strictly greater than `minimum`
    choices: tuple[float, ...] = ()  #: if given, the only admissible values (a switch: (0.0, 1.0))


class Controller:
    """Base class of the anti-slip controllers.  Subclasses set `name` and `PARAMETERS` and implement
    `command`; `reset` clears the state they keep (call `super().reset()`)."""

    name: ClassVar[str] = ""
    PARAMETERS: ClassVar[dict[str, Param]] = {}
    DEFAULT_RATE: ClassVar[float] = 100.0  #: control rate [Hz]
    #: named parameter sets other than the registered defaults (DEFAULT_SETS): name -> {parameter: value}
    DEFAULT_SETS: ClassVar[dict[str, dict[str, float]]] = {}

    def __init__(self, rate: float | None = None, defaults: str = CURRENT_DEFAULTS, **params: Any):
        self.rate = check_rate(self.DEFAULT_RATE if rate is None else rate, self.name)
        self.defaults = check_defaults(type(self), defaults)  #: the named set the unset parameters follow
        self.params = resolve_params(type(self), params, self.defaults)
        if self.params.get("speed_filter_time", 0.0) > 0.0 and "speed_tracking_time" not in params:
            self.params["speed_tracking_time"] = 0.0  # a low-pass asked for replaces the default tracker
        for key, value in self.params.items():
            setattr(self, key, value)
        if self.params.get("speed_filter_time", 0.0) > 0.0 and self.params.get("speed_tracking_time", 0.0) > 0.0:
            raise ParameterError("controller.speed_filter_time", self.params["speed_filter_time"],
                                 "must be 0 when speed_tracking_time is given (one filter on v_ref)")
        self.reset()

    @property
    def period(self) -> float:
        """Control period [s]."""
        return 1.0 / self.rate

    def reset(self) -> None:
        """Back to the state before the first command."""

    def command(self, m: Measurement) -> tuple[float, ...]:
        """Axle torque command per axle [N·m] for the coming control period."""
        raise NotImplementedError

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"{type(self).__name__}(rate={self.rate!r}, {args})"


class PerAxleController(Controller):
    """A controller that runs the same law on each axle with state of its own: subclasses give `new_axle()`
    (the state of one axle) and `axle_command(m, k, state)` (the command of axle k)."""

    def reset(self) -> None:
        self._axles: list | None = None

    def new_axle(self):
        raise NotImplementedError

    def axle_command(self, m: Measurement, k: int, state) -> float:
        raise NotImplementedError

    def command(self, m: Measurement) -> tuple[float, ...]:
        if self._axles is None:  # the number of axles is known at the first measurement
            self._axles = [self.new_axle() for _ in range(m.n_axles)]
        return tuple(self.axle_command(m, k, a) for k, a in enumerate(self._axles))


# the speed reference's filter, the same parameter wherever a law differentiates r*omega - v_ref
SPEED_FILTER = Param(0.0, "s", "low-pass time constant of the vehicle speed reference; 0 = none",
                     "none needed with exact sensors; a radar's noise wants ~0.1-0.3 s (docs/control.md)")
# ... or a second-order tracker of the same reference, which does not lag behind an accelerating vehicle
SPEED_TRACKING = Param(0.3, "s", "time constant (1/natural frequency) of a ramp-tracking filter of the vehicle "
                       "speed reference, instead of the low-pass (a speed_filter_time given replaces it); 0 = none",
                       "against 1-2 % radar noise on the EMU (docs/control.md, whole-vehicle runs and the family)")


def check_rate(rate: Any, name: str = "") -> float:
    field = "controller.rate"
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or rate <= 0:
        raise ParameterError(field, rate, f"must be a positive number of Hz{f' (controller `{name}`)' if name else ''}")
    return float(rate)


def check_defaults(cls: type[Controller], name: Any) -> str:
    """A known set name for `cls` (the current one, or one of its DEFAULT_SETS); ParameterError naming
    `controller.defaults` otherwise."""
    known = [CURRENT_DEFAULTS, *cls.DEFAULT_SETS]
    if name not in known:
        raise ParameterError("controller.defaults", name, f"is not a set of defaults of controller `{cls.name}` "
                             f"(known: {', '.join(known)})")
    return name


def resolve_params(cls: type[Controller], given: Mapping[str, Any],
                   defaults: str = CURRENT_DEFAULTS) -> dict[str, float]:
    """The class's parameters with the given values checked (unknown names, non-numbers, out of range and
    missing required ones are ParameterErrors naming `controller.<name>`); those not given follow the named
    set `defaults`."""
    spec = cls.PARAMETERS
    unknown = sorted(set(given) - set(spec))
    if unknown:
        known = ", ".join(["rate", "type", "defaults", *spec])
        raise ParameterError(f"controller.{unknown[0]}", given[unknown[0]],
                             f"is not a parameter of controller `{cls.name}` (known: {known})")
    preset = cls.DEFAULT_SETS.get(defaults, {}) if defaults != CURRENT_DEFAULTS else {}
    out = {}
    for key, p in spec.items():
        value = given.get(key, preset.get(key, p.default))
        field = f"controller.{key}"
        if value is None:
            raise ParameterError(field, value, f"is required by controller `{cls.name}` ({p.meaning} [{p.unit}])")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParameterError(field, value, f"must be a finite number [{p.unit}]")
        value = float(value)
        if p.choices and value not in p.choices:
            raise ParameterError(field, value, f"must be one of {', '.join(f'{c:g}' for c in p.choices)} [{p.unit}]"
                                 f" ({p.meaning})")
        if value < p.minimum or (p.positive and value == p.minimum) or value > p.maximum:
            low = ">" if p.positive else ">="
            high = f" and <= {p.maximum!r}" if math.isfinite(p.maximum) else ""
            raise ParameterError(field, value, f"must be {low} {p.minimum!r}{high} [{p.unit}]")
        out[key] = value
    return out


def no_wheel_reading(m: Measurement, k: int) -> bool:
    """Axle k's wheel speed reads exactly 0 while the speed reference says the vehicle moves: a tooth wheel
    without a reading (before its second edge, or after its standstill timeout; railgrip_core.model.sensors), not a
    wheel at rest.  A rate taken across such a reading (0 -> 2.4 rad/s in one period at 1 m/s) is no
    acceleration, so the laws restart their derivatives after one.  Exact sensors never give it in traction."""
    return m.wheel_speed[k] == 0.0 and m.vehicle_speed > 0.0


def clip_traction(value: float, demand: float) -> float:
    """A command in traction: at most the demand, never negative (a traction controller does not brake).
    A demand <= 0 (coasting, braking) is passed through: wheel-slide protection is not these controllers' job."""
    if demand <= 0.0:
        return demand
    return min(max(value, 0.0), demand)
