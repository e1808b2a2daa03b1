"""Torque profiles: piecewise-linear tables (ramps and steps are special cases), evaluated exactly.

A profile gives the axle torque M(t) [N·m].  The solver takes the *mean* torque over each physics step, which
for a piecewise-linear M is exact (the integral of M is piecewise quadratic), so a step that straddles a
corner of the table gets the right impulse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TorqueProfile:
    """Piecewise-linear M(t) through (times[i], torques[i]); held constant before the first and after the last."""

    times: tuple[float, ...]  #: [s], non-decreasing; a repeated time is a step
    torques: tuple[float, ...]  #: [N·m]

    def __post_init__(self) -> None:
        if len(self.times) != len(self.torques) or not self.times:
            raise ValueError(f"`torque` needs one or more [time, torque] pairs, got {len(self.times)} times and {len(self.torques)} torques")
        for i, (t, m) in enumerate(zip(self.times, self.torques)):
            if not (math.isfinite(t) and math.isfinite(m)):
                raise ValueError(f"`torque[{i}]` must be finite numbers, got [{t!r}, {m!r}]")
            if i and t < self.times[i - 1]:
                raise ValueError(f"`torque[{i}]` time {t!r} s is before the previous one ({self.times[i - 1]!r} s)")
        if self.times[0] < 0.0:
            raise ValueError(f"`torque[0]` time must be >= 0, got {self.times[0]!r}")

    @classmethod
    def from_pairs(cls, pairs) -> "TorqueProfile":
        rows = [tuple(row) for row in pairs]
        if any(len(row) != 2 for row in rows):
            raise ValueError(f"`torque` rows must be [time, torque] pairs, got {pairs!r}")
        return cls(tuple(float(t) for t, _ in rows), tuple(float(m) for _, m in rows))

    @classmethod
    def ramp(cls, t_start: float, t_end: float, m_start: float, m_end: float) -> "TorqueProfile":
        return cls((t_start, t_end), (m_start, m_end))

    @classmethod
    def constant(cls, torque: float) -> "TorqueProfile":
        return cls((0.0,), (torque,))

    def __call__(self, t):
        """M(t) [N·m], held at the end values outside the table."""
        out = np.interp(np.asarray(t, dtype=float), self.times, self.torques)
        return float(out) if out.ndim == 0 else out

    def integral(self, t):
        """Integral of M from 0 to t [N·m·s], exact for the piecewise-linear table."""
        t = np.asarray(t, dtype=float)
        knots = np.asarray((0.0,) + self.times + (max(self.times[-1], float(np.max(t, initial=0.0))) + 1.0,))
        vals = np.asarray((self.torques[0],) + self.torques + (self.torques[-1],))
        seg = np.diff(knots) * 0.5 * (vals[1:] + vals[:-1])
        cum = np.concatenate(([0.0], np.cumsum(seg)))
        k = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
        span = knots[k + 1] - knots[k]
        frac = np.where(span > 0, (t - knots[k]) / np.where(span > 0, span, 1.0), 0.0)
        inside = (t - knots[k]) * (vals[k] + 0.5 * frac * (vals[k + 1] - vals[k]))
        out = cum[k] + inside
        return float(out) if out.ndim == 0 else out

    def period_means(self, period: float, n_periods: int) -> np.ndarray:
        """Mean torque over each period [t_k, t_k + period] from t_k = round(k * period * 1e9) ns, k = 0 ...
        n_periods - 1 [N·m]: what `railgrip drive` sends for period k, element for element the same float as
        `(integral(t_k + period) - integral(t_k)) / period` of t_k alone (the table is computed once per run).

        Bit for bit because `integral` is elementwise apart from its last knot, which only ever meets a zero
        slope (tests/test_driver_table.py holds the table against the scalar values)."""
        if n_periods < 0 or not period > 0:
            raise ValueError(f"`period` must be > 0 s and `n_periods` >= 0, got {period!r} s and {n_periods!r}")
        t = np.rint(np.arange(n_periods, dtype=float) * period * 1e9).astype(np.int64) * 1e-9
        return (self.integral(t + period) - self.integral(t)) / period

    def step_means(self, n_steps: int, dt: float, first_step: int = 0) -> np.ndarray:
        """Mean torque over each physics step [k*dt, (k+1)*dt), k = first_step ... [N·m]."""
        edges = (np.arange(first_step, first_step + n_steps + 1, dtype=float)) * dt
        return np.diff(self.integral(edges)) / dt
