"""`reduce_on_slip`: detect a slip, cut the torque fast, recover in stages (the family of EMU "reduce force"
anti-slip and of train simulators' re-adhesion devices).

Law, per axle, at each control instant t (a_s, v_s from the measurements only):

    v_s = r*omega_meas - v_ref                               measured slip speed [m/s] (v_ref low-passed
                                                             with speed_filter_time, a_s with slip_filter_time)
    a_s = d v_s / dt                                         its rate, backward difference [m/s^2]; with
                                                             slip_rate_from_rates = 1 instead
    a_s = d(r*omega_meas)/dt - a_ref                         the wheel's rate (backward difference, low-passed
                                                             with slip_filter_time) minus the rate state
                                                             a_ref of the speed reference's filter
    slip  <=>  a_s > slip_acceleration_threshold  or  v_s > slip_speed_threshold + slip_ratio_threshold*v_ref
    on slip: cap := max(reduction_factor * last_command, min_fraction * demand), again every
             update_interval while the slip lasts (the cut compounds);
    release: after release_interval without slip and with a_s <= stable_slip_acceleration (the spin built
             up is being worked off), cap := release_multiplier * cap, again every release_interval; the
             cap is gone once it reaches the demand;
    command = min(demand, cap), >= 0 in traction (a demand <= 0 passes through unchanged).

On by default, off in the `exact_sensor` set (release_slip_fraction = 1, restore_fraction = 0), for a contact
that re-adheres only below M* and once its spin is worked off (docs/model.md):

    hysteresis: a detected slip lasts until v_f <= release_slip_fraction * (slip_speed_threshold +
                slip_ratio_threshold*v_ref), v_f = v_s low-passed with release_filter_time; no release before;
    re-cut:     while it lasts but is no longer detected, cap := reduction_factor * last command again every
                update_interval as long as dv_f/dt > recut_slip_acceleration (the spin still grows: M > M*);
    restore:    the first release after it sets cap := max(release_multiplier * cap,
                restore_fraction * the command at which the slip was first detected).

This is OpenBVE's ReAdhesionDevice (leezer3/OpenBVE, `ReAdhesionDevice`: on slip the greatest acceleration is
set to the current one times a factor, raised stepwise after stable intervals, never below 0.025 of it) applied
to the axle torque.  Its presets (update interval / factor on slip / release interval / release multiplier):
A 1 s / 0 / 1 s / x8; B 0.1 s / 0.9935 / 4 s / x1.125; C 0.1 s / 0.965 / 2 s / x1.5; D 0.05 s / 0.935 / 0.3 s /
x2.0.  The defaults here are preset D's timing with a deeper cut and a gentler release: railgrip's contact
re-adheres only once the torque is below M* ~ 0.8 of the adhesion limit (docs/model.md, "What ends the
vibrations"), which a cut of 0.935 per 50 ms reaches only after several steps, and a release of x2 returns to a
demand above the limit at once (docs/control.md has the preset runs measured).  Open Rails' ReduceForce (cut to
0, restore only when the throttle returns to 0) is the limit reduction_factor = 0, release_multiplier = 1.

Detection thresholds: in adhesion the slip speed is the creep alpha*V*T (4.5 % of v at T0 = 22 kN for the
paper's EMU) and changes slowly; a frictional slip releases the wheel (T drops from T0 to T01), which then
accelerates at 2 r (T0 - T01) r / J ~ 2.6 m/s^2 more than in adhesion.  The defaults sit between the two.
Below low_speed (off by default) the slip test is the shared low-speed one (low_speed.py).

Why a_s from the rates: the ramp tracker of v_ref (signals.RampTracker, tau = speed_tracking_time) predicts
v + a_ref h and corrects the value by 2h/tau of the residual e and the rate a_ref by h/tau^2 of it, so the
backward difference of the tracked v_ref is the old a_ref + 2e/tau: before the low-pass the difference form is
the rates form plus e (2/tau - h/tau^2).  A radar error thus enters a_s at 6.6 m/s^2 per m/s of residual
(tau = 0.3 s, 100 Hz; 0.2 m/s gives 1.3 m/s^2, above the 1.0 m/s^2 test on rail that holds), the rate state
only by the 0.11 per period of it that it integrates: for white noise of 0.06 m/s (1 % at 6 m/s) the difference
has a standard deviation of 0.41 m/s^2, the rate state 0.018 m/s^2.  A slip is the wheel's own acceleration,
which both forms see whole.
"""

from __future__ import annotations

import math
from dataclasses import replace

from .base import (FAMILY_2026_12_25, FIRST_FAMILY, LEGACY_DEFAULTS, SPEED_FILTER, SPEED_TRACKING, Measurement,
                   Param, PerAxleController, clip_traction, no_wheel_reading)
from .low_speed import LOW_SPEED, LOW_SPEED_ACCELERATION, LOW_SPEED_SLIP, LowSpeedSlip
from .signals import Derivative, LowPass, speed_reference_filter


class ReduceOnSlip(PerAxleController):
    name = "reduce_on_slip"
    PARAMETERS = {
        "slip_acceleration_threshold": Param(1.0, 'm/s^2',
            'slip when d(r*omega - v_ref)/dt exceeds this',
            '1.0 m/s^2 with the 50 ms slip_filter_time: between adhesion (< 0.3) and a slip (~1.5 on a '
            'wet patch); 1.5 in exact_sensor',
            positive=True),
        "slip_speed_threshold": Param(0.1, "m/s", "slip when r*omega - v_ref exceeds this plus the ratio term",
                                      "above the creep slip at T0 (0.045 v) below 6.7 m/s", positive=True),
        "slip_ratio_threshold": Param(0.045, '-',
            'speed-proportional part of the slip speed threshold',
            '0.045: above the dry creep of 3.3-3.4 % under 16 kN·m (the whole-vehicle scenarios); 0.06 in'
            ' exact_sensor'),
        "stable_slip_acceleration": Param(0.2, "m/s^2", "release only while d(r*omega - v_ref)/dt is below this",
                                          "a wheel whose spin still grows is not stable (OpenBVE: 'stable "
                                          "interval')", minimum=-1e9),
        "update_interval": Param(0.05, "s", "while slipping, cut again every this long", "OpenBVE preset D",
                                 positive=True),
        "reduction_factor": Param(0.8, "-", "cap := factor * last command on slip", "OpenBVE D has 0.935; "
                                  "deeper here: one cut reaches M* ~ 0.8 of the limit", maximum=1.0),
        "release_interval": Param(0.3, "s", "raise the cap after this long without slip", "OpenBVE preset D",
                                  positive=True),
        "release_multiplier": Param(1.02, "-", "cap := multiplier * cap at each release", "OpenBVE B-D have "
                                    "1.125-2.0; gentler here, see docs/control.md", minimum=1.0),
        "min_fraction": Param(0.025, "-", "the cap never falls below this fraction of the demand",
                              "OpenBVE (0.025)", maximum=1.0),
        "release_slip_fraction": Param(0.5, '-',
            'after a detected slip, release only once r*omega - v_ref has fallen below this fraction of '
            'the slip speed threshold (hysteresis)',
            '0.5: the spin must be worked off before the contact re-adheres (docs/model.md); 1 (no '
            'hysteresis, OpenBVE) in exact_sensor',
            positive=True, maximum=1.0),
        "release_filter_time": Param(0.1, 's',
            'low-pass time constant of r*omega - v_ref for the release and re-cut tests; 0 = none',
            '0.1 s against tooth-wheel and radar noise; 0 in exact_sensor'),
        "recut_slip_acceleration": Param(0.0, "m/s^2", "after a detected slip and until its spin is worked off "
                                         "(only with release_slip_fraction < 1), cut again every update_interval "
                                         "while the low-passed slip speed (release_filter_time) rises faster than "
                                         "this", "0: a spin still growing means M is above M* ~ 0.8 of the limit, "
                                         "where a first cut can leave it below the detection (docs/control.md)",
                                         minimum=-1e9),
        "restore_fraction": Param(0.8, '-',
            "the first release after a slip's spin is worked off raises the cap at once to this fraction "
            'of the command at which the slip was detected',
            '0.8: back near the limit the slip showed without x1.02 steps up from a deep cut; 0 '
            "(OpenBVE's plain staged release) in exact_sensor",
            maximum=1.0),
        "slip_filter_time": Param(0.05, 's',
            'low-pass time constant of the slip acceleration; 0 = none',
            "50 ms: a tooth wheel's edge timing at 26 ms per pulse at 1 m/s; 0 in exact_sensor"),
        "slip_rate_from_rates": Param(1.0, '-',
            'what the slip acceleration is made from: 1 = the wheel rate d(r*omega)/dt minus the speed '
            "reference filter's rate state; 0 = the backward difference of r*omega - v_ref",
            '1: a radar error enters the difference of the tracked v_ref as a rate of up to 2e/tau and fired the '
            'test on rail that holds (held-out family with 0: 25.0 % rolling onto wet, 49.5 % at 50 Hz control; '
            'with 1: 84.8 / 85.2 %); 0 in exact_sensor (docs/control.md)',
            choices=(0.0, 1.0)),
        "speed_filter_time": SPEED_FILTER,
        "speed_tracking_time": SPEED_TRACKING,
        "low_speed": replace(LOW_SPEED, default=0.0, source=(
            "off: with the tracked v_ref and the 50 ms slip_filter_time the law's own detection starts from rest "
            "(family: 80.3 % / 0.63 s from rest on wet, 68.7 % with 5 m/s); 5 m/s cut the far-above demands rolling "
            "at 4 m/s to 29 % against 64-76 % (docs/control.md)")),
        "low_speed_slip": LOW_SPEED_SLIP,
        "low_speed_acceleration": LOW_SPEED_ACCELERATION,
    }

    # every default as it was when the bags in bags/control/ were recorded (base.LEGACY_DEFAULTS): a recorded
    # mapping without `defaults` re-simulates with these, whatever the registered defaults are
    DEFAULT_SETS = {
        LEGACY_DEFAULTS: {"slip_acceleration_threshold": 1.5, "slip_speed_threshold": 0.1,
            "slip_ratio_threshold": 0.06, "stable_slip_acceleration": 0.2, "update_interval": 0.05,
            "reduction_factor": 0.8, "release_interval": 0.3, "release_multiplier": 1.02, "min_fraction": 0.025,
            "release_slip_fraction": 1.0, "release_filter_time": 0.0, "recut_slip_acceleration": 0.0,
            "restore_fraction": 0.0, "slip_filter_time": 0.0, "slip_rate_from_rates": 0.0, "speed_filter_time": 0.0,
            "speed_tracking_time": 0.0, "low_speed": 0.0},
        # the registered defaults before slip_rate_from_rates (base.FIRST_FAMILY)
        FIRST_FAMILY: {"slip_acceleration_threshold": 1.0, "slip_speed_threshold": 0.1, "slip_ratio_threshold": 0.045,
            "stable_slip_acceleration": 0.2, "update_interval": 0.05, "reduction_factor": 0.8, "release_interval": 0.3,
            "release_multiplier": 1.02, "min_fraction": 0.025, "release_slip_fraction": 0.5,
            "release_filter_time": 0.1, "recut_slip_acceleration": 0.0, "restore_fraction": 0.8,
            "slip_filter_time": 0.05, "slip_rate_from_rates": 0.0, "speed_filter_time": 0.0,
            "speed_tracking_time": 0.3, "low_speed": 0.0, "low_speed_slip": 0.3, "low_speed_acceleration": 1.0},
    }
    # the registered defaults of 2026-12-25 (base.FAMILY_2026_12_25): those of 2026-12-19 with the slip
    # acceleration from the rates
    DEFAULT_SETS[FAMILY_2026_12_25] = {**DEFAULT_SETS[FIRST_FAMILY], "slip_rate_from_rates": 1.0}

    def new_axle(self) -> "_AxleState":
        return _AxleState(Derivative(self.slip_filter_time),
                          speed_reference_filter(self.speed_filter_time, self.speed_tracking_time),
                          LowPass(self.release_filter_time),
                          LowSpeedSlip(self.low_speed, self.low_speed_slip, self.low_speed_acceleration))

    def slip_speed_limit(self, m: Measurement) -> float:
        """The slip speed threshold at the measured vehicle speed [m/s]."""
        return self.slip_speed_threshold + self.slip_ratio_threshold * abs(m.vehicle_speed)

    def slipping(self, m: Measurement, k: int, v_s: float, slip_rate: float) -> bool:
        return slip_rate > self.slip_acceleration_threshold or v_s > self.slip_speed_limit(m)

    def spin_worked_off(self, m: Measurement, v_s_filtered: float) -> bool:
        """The release test on the slip speed: below `release_slip_fraction` of the threshold (always true at 1,
        as the slip test has just said v_s is below the threshold)."""
        return (self.release_slip_fraction >= 1.0
                or v_s_filtered <= self.release_slip_fraction * self.slip_speed_limit(m))

    def cut(self, m: Measurement, k: int, a: "_AxleState") -> None:
        """cap := reduction_factor * the last command, never below min_fraction of the demand."""
        a.cap = max(self.reduction_factor * m.last_command[k], self.min_fraction * max(m.demand[k], 0.0))
        a.last_cut = m.t

    def axle_command(self, m: Measurement, k: int, a: "_AxleState") -> float:
        demand, t = m.demand[k], m.t
        v_s = m.wheel_radius[k] * m.wheel_speed[k] - a.reference(t, m.vehicle_speed)
        if a.no_reading:  # the last sample had no wheel speed: no rate across it
            a.slip_rate.reset()
        a.no_reading = no_wheel_reading(m, k)
        if self.slip_rate_from_rates:  # the wheel's rate minus the reference filter's rate state
            slip_rate = a.slip_rate(t, m.wheel_radius[k] * m.wheel_speed[k]) - a.reference.rate
        else:  # the backward difference of v_s, the tracked v_ref's correction steps in it
            slip_rate = a.slip_rate(t, v_s)
        v_s_filtered = a.release_speed(t, v_s)
        if a.low.active(m.vehicle_speed):
            # below the speed of one tooth-wheel edge per period: a rate between samples is a staircase's
            # (low_speed.py); the absolute slip speed and the rate between edges instead
            slipping = a.low(t, m.wheel_radius[k] * m.wheel_speed[k], v_s, a.reference.rate)
            slip_rate = a.low.rate.value - a.reference.rate
        else:
            slipping = self.slipping(m, k, v_s, slip_rate)
        if slipping:
            if not a.latched:  # a new slip: remember the command it happened at
                a.latched, a.slip_command = True, m.last_command[k]
            if a.cap is None or t - a.last_cut >= self.update_interval - 1e-9 * self.update_interval:
                self.cut(m, k, a)
            a.last_slip = a.last_release = t
        elif a.latched and not self.spin_worked_off(m, v_s_filtered):
            # no longer detected, but the spin is not worked off: a cut still above M* lets it grow slowly
            if (a.release_speed.rate > self.recut_slip_acceleration
                    and t - a.last_cut >= self.update_interval - 1e-9 * self.update_interval):
                self.cut(m, k, a)
        elif (a.cap is not None and slip_rate <= self.stable_slip_acceleration
              and self.spin_worked_off(m, v_s_filtered)
              and t - a.last_release >= self.release_interval - 1e-9 * self.release_interval):
            a.cap *= self.release_multiplier
            if self.restore_fraction > 0.0 and a.slip_command is not None:  # the first release after a slip
                a.cap = max(a.cap, self.restore_fraction * a.slip_command)
            a.latched, a.slip_command = False, None
            a.last_release = t
            if a.cap >= demand:
                a.cap = None
        if a.cap is None:
            return clip_traction(demand, demand)
        return clip_traction(a.cap, demand)


class _AxleState:
    def __init__(self, slip_rate: Derivative, reference, release_speed: LowPass, low: LowSpeedSlip):
        self.slip_rate, self.reference, self.release_speed = slip_rate, reference, release_speed
        self.low = low  #: the low-speed slip test
        self.no_reading = False  #: the last wheel speed was no reading (base.no_wheel_reading)
        self.cap: float | None = None  #: torque cap [N·m]; None = released (the demand passes)
        self.latched = False  #: a slip was detected and its spin is not yet worked off
        self.slip_command: float | None = None  #: the command when the latched slip was detected [N·m]
        self.last_cut = self.last_slip = self.last_release = -math.inf  #: [s]
