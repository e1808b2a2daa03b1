"""Slip detection at low speed, where a tooth wheel gives less than one edge per control period: the one home of
the low-speed start the reference laws share.

Below v_edge = 2 pi r f_c / ppr (2.6 m/s for the EMU's 0.42 m wheel, 100 pulses, 100 Hz) the measured wheel
speed is a staircase: edge timing holds the speed of the last interval until the next edge (and lets it decay
once that edge is overdue, railgrip_core.model.sensors).  A slip *ratio* (r omega - v_ref) / v_ref is then 0/0 at the
start, and a rate taken between samples is 0 for most periods and (a jump over one period) for the next: a
spin-up of 10 m/s^2 or more out of a wheel that accelerates at 0.5 m/s^2.  Conventional slip/slide protection
does not use a ratio there: it compares the motored wheelset's speed with the train's as an absolute speed
difference and watches the wheel's acceleration against a threshold (wheel-slide protection: UIC 541-05 and
EN 15595 specify the speed-difference and deceleration criteria; traction anti-slip applies the same pair in
traction, the train speed from a trailer axle or radar).  Here, below `low_speed`:

    slip  <=>  r*omega_meas - v_ref > low_speed_slip                      (absolute speed difference [m/s])
          or   a_w - a_ref > low_speed_acceleration (when > 0)           (acceleration [m/s^2])

a_w the wheel's r d omega/dt taken *between edges*: over the time from the last change of the reading to this
one (a reading that did not change is the same edge), so a staircase gives its true slope, not 0 and a jump;
a_ref the rate of the filtered speed reference (its ramp tracker's rate, or its low-pass's).  Above
`low_speed` the law's own detection applies; `low_speed` = 0 turns this off.
"""

from __future__ import annotations

import math

from .base import Param

# the parameters every law with a low-speed start declares (defaults: docs/control.md, "The low-speed start")
LOW_SPEED = Param(5.0, "m/s", "below this measured vehicle speed, slips are detected from the absolute slip speed "
                  "and the wheel's acceleration between tooth-wheel edges (low_speed.py); 0 = off",
                  "above 2 pi r f_c / ppr = 2.6 m/s (EMU, 100 pulses, 100 Hz); 5 m/s covers 60 pulses at 100 Hz "
                  "(4.4 m/s) and 100 pulses at 200 Hz (5.3 m/s, nearly)")
LOW_SPEED_SLIP = Param(0.3, "m/s", "below low_speed, a slip when r*omega - v_ref exceeds this",
                       "above the creep slip at low speed (alpha 2v T0 < 0.05 m/s below 2 m/s), a tooth wheel's "
                       "staircase (r x one speed step) and 2 % radar noise; below the ~1 m/s a stick-slip spins "
                       "up within 0.5 s", positive=True)
LOW_SPEED_ACCELERATION = Param(1.0, "m/s^2", "below low_speed, a slip when the wheel's acceleration r d omega/dt "
                               "between edges exceeds the speed reference's by this; 0 = off",
                               "below the free wheel's 1.5-2.6 m/s^2 of a slip (2 r^2 (T0 - T01) / J on the "
                               "patches), above the body's own 0.1-0.6 m/s^2")


class EdgeRate:
    """r d omega/dt of a tooth-wheel reading taken between its changes [m/s^2] (0 until the second change);
    held while the reading holds; a reading of exactly 0 (none) starts it again."""

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self._x = math.nan
        self.value = 0.0

    def __call__(self, t: float, x: float) -> float:
        if x == 0.0:  # no reading (before the second edge, or stopped): no edge to take a rate from
            self.reset()
        elif self._t is None:
            self._t, self._x = t, x
        elif x != self._x and t > self._t:
            self.value = (x - self._x) / (t - self._t)
            self._t, self._x = t, x
        return self.value


class LowSpeedSlip:
    """The low-speed slip test of one axle (module docstring); `low_speed` etc. as the law's parameters."""

    def __init__(self, low_speed: float, slip: float, acceleration: float):
        self.low_speed, self.slip, self.acceleration = low_speed, slip, acceleration
        self.rate = EdgeRate()

    def reset(self) -> None:
        self.rate.reset()

    def active(self, v_ref: float) -> bool:
        """The low-speed regime: the measured vehicle speed below `low_speed` [m/s]."""
        return abs(v_ref) < self.low_speed

    def __call__(self, t: float, wheel_speed: float, spin: float, reference_rate: float) -> bool:
        """Slip at t [s]: `wheel_speed` r*omega_meas [m/s], `spin` r*omega_meas - v_ref [m/s], the speed
        reference's rate [m/s^2].  Call it every control period (the edge rate needs every reading)."""
        a_w = self.rate(t, wheel_speed)
        return spin > self.slip or (self.acceleration > 0.0 and a_w - reference_rate > self.acceleration)
