"""`slip_speed`: regulate the slip speed r*omega - v_ref to a set point near the adhesion peak with a PI law;
the driver's demand is the upper limit (creep control, common industrial practice: Abouzeid et al. 2024,
arXiv 2406.13650).

Law, per axle, at each control instant (period h = 1/rate):

    v_s   = r*omega_meas - v_ref                              measured slip speed [m/s] (v_ref filtered:
                                                              speed_filter_time or speed_tracking_time)
    v_s*  = slip_speed_offset + slip_ratio * |v_ref|          set point [m/s]
    e     = v_s* - v_s
    u     = kp*e + I                                          unlimited PI output [N·m]
    M     = min(max(u, 0), demand)                            the command (a demand <= 0 passes through)
    I    += h * (ki*e + (M - u) / tracking_time)              back-calculation anti-windup

While the demand is below what the set point would allow, M = demand and the back-calculation keeps I at
M - kp*e, so the law takes over without a jump when the slip speed reaches the set point.

Where the set point sits: in adhesion railgrip's contact creeps at v_s = alpha*V*T (V = r*omega + v, eq. (7c)
with T' = 0), so the slip ratio v_s/v = 2 alpha T / (1 - alpha T) is a force: 4.50 % at T0 = 22 kN for the
paper's EMU (alpha = 1e-6 1/N).  A ratio of 4.2 % (`exact_sensor`) asks for T ~ 0.93 T0 there; the default
2.5 % asks for 0.95 T0 on the wet patch (T0 = 13.2 kN) and ~12 kN on dry rail.  A set point is therefore the
adhesion it may use: on good rail it leaves the rest unused (the cost the literature names), and on a patch
whose peak lies below the set point the contact stick-slips at the set point (docs/control.md).  The gains are
tuned here on the paper's EMU (loop gain dv_s/dM ~ alpha V / (2r(1 + J/(m r^2))) ~ 1e-6 V per N·m, contact
mode 3.5 Hz): they are not from a source.  Below low_speed the integral moves only when a new tooth-wheel
edge is read (low_speed.py).
"""

from __future__ import annotations

from .base import (FAMILY_2026_12_25, FIRST_FAMILY, LEGACY_DEFAULTS, SPEED_FILTER, SPEED_TRACKING, Controller,
                   Measurement, Param, clip_traction)
from .low_speed import LOW_SPEED, LOW_SPEED_ACCELERATION, LOW_SPEED_SLIP, LowSpeedSlip
from .signals import speed_reference_filter


class SlipSpeed(Controller):
    name = "slip_speed"
    PARAMETERS = {
        "slip_ratio": Param(0.025, '-',
            'speed-proportional set point of the slip speed',
            "0.025: under the wet patch's creep peak 2 alpha T0 = 2.6 % (0.95 of T0 there); on dry rail "
            "it limits T to ~12 kN; 0.042 (0.93 of the dry rail's 0.045) in exact_sensor"),
        "slip_speed_offset": Param(0.005, "m/s", "constant part of the slip speed set point",
                                   "small: at rest the creep slip is 0 at any force below T0, so without it the law never "
                                   "starts; with it the set point exceeds the creep peak 0.045 v only below 1.7 m/s"),
        "kp": Param(2.0e5, "N·m/(m/s)", "proportional gain", "tuned on the paper's EMU (docs/control.md)"),
        "ki": Param(2.0e6, "N·m/(m/s)/s", "integral gain", "tuned on the paper's EMU (docs/control.md)"),
        "tracking_time": Param(0.05, "s", "anti-windup back-calculation time constant",
                               "a few control periods (Astrom & Hagglund: between Ti and Td)", positive=True),
        "speed_filter_time": SPEED_FILTER,
        "speed_tracking_time": SPEED_TRACKING,
        "low_speed": LOW_SPEED,
        "low_speed_slip": LOW_SPEED_SLIP,
        "low_speed_acceleration": LOW_SPEED_ACCELERATION,
    }

    # every default as it was when the bags in bags/control/ were recorded (base.LEGACY_DEFAULTS): a recorded
    # mapping without `defaults` re-simulates with these, whatever the registered defaults are
    DEFAULT_SETS = {
        LEGACY_DEFAULTS: {"slip_ratio": 0.042, "slip_speed_offset": 0.005, "kp": 200000.0, "ki": 2000000.0,
            "tracking_time": 0.05, "speed_filter_time": 0.0, "speed_tracking_time": 0.0, "low_speed": 0.0},
        # the registered defaults of the first recordings that named `family` (base.FIRST_FAMILY)
        FIRST_FAMILY: {"slip_ratio": 0.025, "slip_speed_offset": 0.005, "kp": 200000.0, "ki": 2000000.0,
            "tracking_time": 0.05, "speed_filter_time": 0.0, "speed_tracking_time": 0.3, "low_speed": 5.0,
            "low_speed_slip": 0.3, "low_speed_acceleration": 1.0},
    }
    # the registered defaults of 2026-12-25 (base.FAMILY_2026_12_25): those of 2026-12-19, unchanged
    DEFAULT_SETS[FAMILY_2026_12_25] = DEFAULT_SETS[FIRST_FAMILY]

    def reset(self) -> None:
        self._integral: list[float] | None = None
        self._reference = speed_reference_filter(self.speed_filter_time, self.speed_tracking_time)
        self._edges: list[tuple[float, float]] = []  #: per axle (time [s], reading [rad/s]) of the last edge

    def command(self, m: Measurement) -> tuple[float, ...]:
        if self._integral is None:
            self._integral = list(m.last_command)  # bumpless: start where the held command is
            self._edges = [(m.t, w) for w in m.wheel_speed]
        v_ref = self._reference(m.t, m.vehicle_speed)
        return tuple(self._axle(m, k, v_ref) for k in range(m.n_axles))

    def integration_step(self, m: Measurement, k: int) -> float:
        """The time the integral moves over at this instant [s]: the control period; below low_speed, where
        the tooth wheel holds its reading between edges (low_speed.py), the time since the last edge at a new
        reading and 0 between (a held reading is no new error to integrate)."""
        if abs(m.vehicle_speed) >= self.low_speed:
            self._edges[k] = (m.t, m.wheel_speed[k])
            return self.period
        t_edge, reading = self._edges[k]
        if m.wheel_speed[k] == reading:
            return 0.0
        self._edges[k] = (m.t, m.wheel_speed[k])
        return m.t - t_edge

    def set_point(self, v_ref: float) -> float:
        return self.slip_speed_offset + self.slip_ratio * abs(v_ref)

    def _axle(self, m: Measurement, k: int, v_ref: float) -> float:
        demand = m.demand[k]
        e = self.set_point(v_ref) - (m.wheel_radius[k] * m.wheel_speed[k] - v_ref)
        u = self.kp * e + self._integral[k]
        out = clip_traction(u, demand)
        if demand <= 0.0:
            out_for_tracking = 0.0  # coasting or braking: the integrator unwinds to zero
        else:
            out_for_tracking = out
        # below low_speed the step is the time since the last edge, at most tracking_time (the back-calculation
        # of a longer step would overshoot)
        step = min(self.integration_step(m, k), self.tracking_time) if self.low_speed > 0.0 else self.period
        self._integral[k] += step * (self.ki * e + (out_for_tracking - u) / self.tracking_time)
        return out
