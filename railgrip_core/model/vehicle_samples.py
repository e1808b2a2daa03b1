"""Output samples of the whole vehicle (several driven wheelsets on one body), one per publish period.

The contract between the vehicle simulation (`railgrip_core.model.plant`), the bag layout (`railgrip_core.bagio.recording`),
the node and the toolkit.  Per-axle arrays have shape (n_samples, n_axles), axle index 0 is the leading axle
(topic prefix `axle_1/`).  Every value is taken at the end of its publish period, like `solver.Samples`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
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
    measured_wheel_speed: np.ndarray  #: (n, N) tooth-wheel sensor reading [rad/s] (exact when sensors are off)
    measured_vehicle_speed: np.ndarray  #: (n,) speed reference reading [m/s] (exact when sensors are off)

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
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in cls.__dataclass_fields__))
