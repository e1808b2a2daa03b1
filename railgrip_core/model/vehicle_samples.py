"""Output samples of the whole vehicle (several driven wheelsets on one body), one per publish period.

The contract between the vehicle simulation (`railgrip_core.model.plant`), the bag layout (`railgrip_core.bagio.recording`),
the node and the toolkit.  Per-axle arrays have shape (n_samples, n_axles), axle index 0 is the leading axle
(topic prefix `axle_1/`).  Every value is taken at the end of its publish period, like `solver.Samples`.

The exact outputs are the fields written below; after them come the sensors' readings, one field
`measured_<name>` per entry of `sensors.Readings`, in its order (`measured` gives them as that one mapping by
name).  An output a plant may not compute has the default `optional()`: NaN where a plant leaves it out.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from functools import cache
from operator import itemgetter

import numpy as np

from .sensors import Readings

#: the fields with one value per period (shape (n,)); every other field is (n, N), one column per axle.  A
#: reading has the shape of the exact output of its name.
VEHICLE_FIELDS = frozenset(("time_ns", "vehicle_speed", "vehicle_position"))

def optional():
    """The default of an output a plant may leave out (`name: np.ndarray = optional()`): it reads NaN there."""
    return field(default=None, kw_only=True)


def reading_field(name: str) -> str:
    """The `VehicleSamples` field of sensor reading `name`: `measured_wheel_speed`."""
    return "measured_" + name


class VehicleSamples:
    time_ns: np.ndarray  #: (n,) int64 sim time at the end of each period [ns]
    vehicle_speed: np.ndarray  #: (n,) true vehicle speed v [m/s]
    vehicle_position: np.ndarray  #: (n,) position of the leading axle along the track x [m]
    wheel_speed: np.ndarray  #: (n, N) true wheel angular velocity omega_i [rad/s]
    wheel_angle: np.ndarray  #: (n, N) wheel angle, integral of omega_i [rad]
    tangential_force: np.ndarray  #: (n, N) T_i per wheel [N]
    adhesion_force: np.ndarray  #: (n, N) T0_i under axle i at the end of the period (track, load transfer) [N]
    slip_velocity: np.ndarray  #: (n, N) slip distance over the period / period [m/s]; 0.0 in adhesion
    slipped: np.ndarray  #: (n, N) uint8: 1 if axle i slipped at any physics step of the period
    applied_torque: np.ndarray  #: (n, N) axle torque the drive applied in the period's last step [N·m]
    demand: np.ndarray  #: (n, N) torque demand (command) of the period's last step [N·m]
    # then, added below: measured_wheel_speed (n, N) tooth-wheel reading [rad/s], measured_vehicle_speed (n,)
    # speed reference reading [m/s], ... (`sensors.Readings`; the exact values when sensors are off)

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        cls.__post_init__ = _nan_for_absent  # a subclass may declare `optional()` outputs

    @classmethod
    def of(cls, readings: Readings | None, exact: tuple[np.ndarray, ...], **optional: np.ndarray) -> "VehicleSamples":
        """The samples of the exact outputs `exact` (in the order of `EXACT_FIELDS`; the `optional()` ones by
        name) and the sensors' `readings`; None: no sensor model, each reading is the exact output of its name
        (the same array)."""
        return cls(*exact, *(_exact_readings(exact) if readings is None else readings), **optional)

    @classmethod
    def without_sensors(cls, **exact: np.ndarray) -> "VehicleSamples":
        """`of(None, ...)` with every exact output by name."""
        return cls.of(None, tuple(exact.pop(name) for name in EXACT_FIELDS), **exact)

    @property
    def measured(self) -> Readings:
        """The sensors' readings, one entry per sensor by name (`Readings`)."""
        return Readings(*(getattr(self, reading_field(name)) for name in Readings._fields))

    def shape_of(self, name: str) -> tuple[int, ...]:
        """The shape field `name` has: (n,) for `VEHICLE_FIELDS` and their readings, else (n, N)."""
        output = _READING_FIELDS.get(name, name)
        return (len(self.time_ns),) if output in VEHICLE_FIELDS else (len(self.time_ns), self.n_axles)

    @property
    def t(self) -> np.ndarray:
        """Sample times [s]."""
        return self.time_ns * 1e-9

    @property
    def n_axles(self) -> int:
        return self.wheel_speed.shape[1]

    def __len__(self) -> int:
        return len(self.time_ns)

    @classmethod
    def concat(cls, parts: list["VehicleSamples"]) -> "VehicleSamples":
        return cls(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in cls.__dataclass_fields__})


def _nan_for_absent(self) -> None:
    """__post_init__ of a samples class with `optional()` outputs: NaN where the plant left one out."""
    for name in _optional_fields(type(self)):
        if getattr(self, name) is None:
            object.__setattr__(self, name, np.full(self.shape_of(name), np.nan))


_READING_FIELDS = {reading_field(name): name for name in Readings._fields}  # field -> the output it measures
VehicleSamples.__annotations__.update({f: "np.ndarray" for f in _READING_FIELDS})
if any(getattr(value, "kw_only", False) is True for value in vars(VehicleSamples).values()):
    VehicleSamples.__post_init__ = _nan_for_absent  # (only then: it costs every block its call)
VehicleSamples = dataclass(frozen=True)(VehicleSamples)


#: the exact outputs every plant gives, in field order (the positional arguments of `VehicleSamples.of`)
EXACT_FIELDS = tuple(f.name for f in fields(VehicleSamples) if not f.kw_only and f.name not in _READING_FIELDS)
# reading X is the exact output X: `_exact_readings(exact)` picks them out of the exact outputs in field order
_READING_SOURCES = tuple(EXACT_FIELDS.index(name) for name in Readings._fields)
_exact_readings = (itemgetter(*_READING_SOURCES) if len(_READING_SOURCES) > 1 else
                   lambda exact: tuple(exact[i] for i in _READING_SOURCES))


@cache
def _optional_fields(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls) if f.kw_only)
