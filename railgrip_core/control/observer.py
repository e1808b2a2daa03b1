"""`observer`: an adhesion-force observer driving a peak-seeking law (an Ohishi-type disturbance observer
reduced to the axle; peak seeking by probing, as in the perturb-and-observe family).

Observer, per axle, from eq. (7b) with the torque the controller itself commanded over the last period:

    T_hat = (M_last - J * d omega_meas / dt) / (2 r)          tangential force per wheel [N]

(J and r are known to a real controller; M_opr is neglected.)  In adhesion T_hat is T; a frictional slip
shows as a sudden drop (railgrip's contact jumps from T0 to T01, 40 % of T0 for the paper's EMU).

Peak seeking, per axle:

    slip  <=>  T_hat < T_max - max(drop_fraction * T_max, min_drop) - (M_max - M_last) / (2 r),
               T_max, M_max the greatest T_hat and command over the last detection_window (a fall the
               command explains, e.g. the driver's, is not a slip);
               not while |v_ref| < min_speed (a tooth wheel with less than one edge per control period gives
               dips of T_hat as deep as a slip's);
           or  r*omega - v_ref exceeds its own low-pass (spin_mean_time) by more than spin_excess, outside a
               hold (a stick-slip that sets in gradually on a rising command: the 10 ms means of T_hat then
               sink below their recent peak too slowly for the window; 0 = off)
    on slip: remember M_peak := the command detection_delay before the detection (the command has risen on
             since the contact slipped; 0 = the command then), at most 2 r T_hat / slip_force_ratio if the
             slip came out of the demand (onto a patch: the limit is unknown and lies below the command);
             not when the slip comes while still settling from the last cut: that one says nothing about
             the peak.  A slip found on T_hat after probing for probe_confirm_time marks the limit itself
             ("found by a probe");
             cut:    command := min(backoff_factor * M_peak, force_backoff * 2 r * T_hat), or
                     dwell_backoff * M_peak after a slip out of a recovery or a probe when dwell_backoff > 0
             -- the contact re-adheres only below M* = 2 r (1 + J/(m r^2)) (T0 + T01)/2 ~ 0.8 of the limit
             (docs/model.md); T_hat just after the slip is about T01 or the stick-slip mean, so 2 r T_hat is
             below M* whatever the patch, while backoff_factor * M_peak suffices on the rail it came from;
             hold:   keep it for hold_time; no detection meanwhile (the contact's 3.5 Hz ringing after the
             cut moves T_hat as much as a slip);
             after the hold, if the measured slip speed r*omega - v_ref has grown by more than spin_growth
             since the cut, it still stick-slips (T_hat, a mean over the control period, no longer shows
             the jumps): cut again by the same rule from the held command (with recut_force_backoff instead of
             force_backoff when set: the spin sheds at r (2 r T_mean - M) / J + a, slowly with a cut near M*
             and the vehicle barely accelerating) and hold again, M_peak unchanged; while the
             slip speed still falls faster than settle_rate (the spin built up is being worked off), hold on;
    then:    raise at recovery_rate up to resume_fraction * M_peak, then probe upwards at probe_rate until the
             demand or the next slip: the peak is found again, and the time between slips is
             (1 - resume_fraction) * M_peak / probe_rate.  After a slip found by a probe the limit is known:
             probe_rate only up to dwell_fraction * M_peak, then dwell there, rising at dwell_probe_rate
             (the contact holds any T <= T0 in adhesion, so dwelling just below the limit costs
             1 - dwell_fraction and a slip only every (1 - dwell_fraction) M_peak / dwell_probe_rate).
    command = min(demand, that), >= 0 in traction (a demand <= 0 passes through unchanged).
    A recovery or probe that reaches the demand releases the law (the demand passes); with release_ends_probe the
    release also ends the probe, so the next slip, out of the demand (onto a patch), is not one a probe found.

v_ref is low-passed with speed_filter_time (or tracked, speed_tracking_time) before it enters r*omega - v_ref.
Until the first slip the law passes the demand (it has no peak to remember yet).  Below low_speed the slip
test is the shared low-speed one (low_speed.py) and a slip cuts to backoff_factor x the command.  The registered
defaults are the whole-vehicle settings with the dwell and the low-speed start (the benchmark family's,
docs/control.md); the named set `exact_sensor` is the law of the exact-sensor study (no dwell, every extra term
off), `family_2026_12_25` the registered defaults before release_ends_probe.  The parameters are chosen on
railgrip's model (docs/control.md), not taken from a source.
"""

from __future__ import annotations

import math
from collections import deque

from .base import (FAMILY_2026_12_25, FIRST_FAMILY, LEGACY_DEFAULTS, SPEED_FILTER, SPEED_TRACKING, Measurement,
                   Param, PerAxleController, clip_traction, no_wheel_reading)
from .low_speed import LOW_SPEED, LOW_SPEED_ACCELERATION, LOW_SPEED_SLIP, LowSpeedSlip
from .signals import Derivative, LowPass, speed_reference_filter


class ObserverPeakSeeking(PerAxleController):
    name = "observer"
    PARAMETERS = {
        "inertia": Param(None, "kg·m²", "wheelset + drive inertia reduced to the axle J (required: a physical "
                         "constant has no default)", "the vehicle's data", positive=True),
        "drop_fraction": Param(0.15, "-", "slip when T_hat falls this fraction below its recent peak",
                               "below the jump T0 -> T01 (0.4 of T0 on the paper's EMU)", positive=True,
                               maximum=1.0),
        "min_drop": Param(800.0, 'N',
            'and at least this much',
            "a tenth of T0 - T01 on the leaf film (2.5 kN); above T_hat's ripple with the 15 ms filter; "
            '2000 N in exact_sensor'),
        "detection_window": Param(0.03, "s", "the recent peak is taken over this long",
                                  "the drop spreads over <= 2 control periods of the derivative", positive=True),
        "backoff_factor": Param(0.75, "-", "command after a slip, fraction of the torque at the slip",
                                "below M*/M_th = 0.795 on the paper's EMU (docs/model.md)", maximum=1.0),
        "force_backoff": Param(0.8, '-',
            'and at most this fraction of 2 r T_hat at the slip',
            "0.8: 2 r T_hat of a slip onto the wet patch was up to 1.05 M* (measured on the bags' "
            'scenario); 1 in exact_sensor',
            positive=True, maximum=1.0),
        "dwell_backoff": Param(0.75, '-',
            'after a slip out of a recovery or a probe (the command near the limit), cut to this fraction'
            ' of the slip torque instead; 0 = the backoff_factor / force_backoff rule',
            '0.75: below M*/M_lim = 0.8 for T01 = 0.6 T0 and shallower than 2 r T_hat ~ 2 r T01 just '
            'after the slip; 0 (off) in exact_sensor',
            maximum=1.0),
        "detection_delay": Param(0.08, 's',
            'the slip torque remembered is the command this long before the detection; 0 = the command at'
            ' detection',
            '0.08 s: drive lag 0.02 s + filter_time + the drop below the threshold; a 20 kN·m/s recovery '
            'overshoots the limit by 1.8 kN·m at detection (measured); 0 in exact_sensor'),
        "slip_force_ratio": Param(0.85, '-',
            'after a slip out of the passing demand (onto a patch), take the limit as at most 2 r T_hat '
            'at the slip over this; 0 = off',
            '0.85: the slip is detected once T_hat is 0.85 of its peak (drop_fraction), T0; 0 (off) in '
            'exact_sensor',
            maximum=1.0),
        "probe_confirm_time": Param(0.15, 's',
            'a slip counts as found while probing once the probe has gone on this long',
            '0.15 s: a recovery slip is detected up to 0.1 s after the fast rise crossed the limit '
            '(measured); 0 in exact_sensor'),
        "recut_force_backoff": Param(0.2, '-',
            'a re-cut after a hold over which the spin grew (spin_growth) goes to at most this fraction '
            'of 2 r T_hat instead of force_backoff; 0 = force_backoff',
            '0.2: the spin sheds at r (2 r T_mean - M) / J + a, and with the whole vehicle on a leaf film'
            ' a ~ 0.2 m/s^2, so a re-cut to 0.8 x 2 r T_hat worked off 0.8 m/s of spin in ~2 s (measured,'
            ' rear bogie); on the family it ended the oil and factor-0.3 stick-slip (9.8 s -> 0.2 s); 0 '
            '(off) in exact_sensor',
            maximum=1.0),
        "hold_time": Param(0.2, 's',
            'hold the backed-off command this long',
            "0.2 s, two thirds of the 3.5 Hz contact mode's period (the whole-vehicle scenarios); 0.3 s "
            'in exact_sensor'),
        "spin_growth": Param(0.05, "m/s", "growth of r*omega - v_ref over a hold that means the slip goes on",
                             "a tenth of the growth over 0.3 s of stick-slip at 0.7 of T0 (measured: 0.35 m/s)",
                             positive=True),
        "settle_rate": Param(0.05, "m/s^2", "after the hold, wait while r*omega - v_ref falls faster than this",
                             "above the creep line's own change (alpha T dV/dt ~ 0.01 m/s^2 on the paper's EMU)",
                             positive=True),
        "settle_filter_time": Param(0.1, "s", "low-pass time constant of that rate",
                                    "a third of the 3.5 Hz contact mode's period, whose ringing it averages",
                                    positive=True),
        "recovery_rate": Param(20000.0, "N·m/s", "rate back up to resume_fraction of the slip torque",
                               "chosen on the model"),
        "resume_fraction": Param(0.85, '-',
            'fast recovery stops at this fraction of the slip torque',
            '0.85: the fast recovery stops short of the limit a slip marked, the probe takes the rest; '
            '0.95 in exact_sensor',
            maximum=1.0),
        "probe_rate": Param(5000.0, 'N·m/s',
            'slow rise above resume_fraction, probing for the peak',
            '5000 N·m/s: back to the limit within ~0.4 s of a cut at 13 kN·m (whole-vehicle scenarios); '
            '200 in exact_sensor'),
        "min_speed": Param(0.0, "m/s", "no slip detection from T_hat while the measured vehicle speed is below "
                           "this", "none needed with exact sensors; a 100-pulse tooth wheel gives less than one edge "
                           "per 10 ms control period below 2 pi r rate / pulses = 2.6 m/s (docs/control.md)"),
        "dwell_fraction": Param(0.98, '-',
            'after a slip found while probing, recovery goes up to this fraction of the slip torque',
            "0.98: a probe slip marks the limit to ~1 %, the limit moves ~2 % with the vehicle's "
            'acceleration (docs/control.md); 0.95 (no dwell) in exact_sensor',
            maximum=1.0),
        "dwell_probe_rate": Param(15.0, 'N·m/s',
            'probe rate above dwell_fraction after a slip found while probing',
            '15 N·m/s: one probe slip per ~17 s at 13 kN·m (docs/control.md); 200 in exact_sensor'),
        "release_ends_probe": Param(1.0, '-',
            'a release to the demand ends the probe that reached it (1), so the next slip, out of the demand, is '
            'not taken for one a probe found; 0 = the probe stays marked (the next slip sets the dwell)',
            '1: with the probe left marked, a slip onto a patch was taken for one a probe found, and the law '
            'dwelt at 0.98 of 2 r T_hat / slip_force_ratio, a limit without the inertia torque J a / r (~12 % '
            'of it at 0.5 m/s^2): 82.2 -> 90.0 % on the family base case (docs/control.md); 0 in exact_sensor '
            'and family_2026_12_25', choices=(0.0, 1.0)),
        "spin_excess": Param(0.1, 'm/s',
            'also a slip when r*omega - v_ref exceeds its own low-pass (spin_mean_time) by this much; 0 ='
            ' off',
            "0.1 m/s: above the creep's rise on a recovery (0.06 m/s at 12 m/s) and the tracked v_ref's "
            'noise (docs/control.md); 0 (off) in exact_sensor'),
        "spin_mean_time": Param(0.5, "s", "time constant of that low-pass", "longer than a recovery (0.15 s), "
                                "shorter than the vehicle's acceleration's change", positive=True),
        "filter_time": Param(0.015, 's',
            'low-pass time constant of d omega/dt; 0 = none',
            "15 ms against a tooth wheel's edge timing: 10 ms lets its ripple through as slips, 20 ms "
            "smooths a slip's own drop away (docs/control.md); 0 in exact_sensor"),
        "speed_filter_time": SPEED_FILTER,
        "speed_tracking_time": SPEED_TRACKING,
        "low_speed": LOW_SPEED,
        "low_speed_slip": LOW_SPEED_SLIP,
        "low_speed_acceleration": LOW_SPEED_ACCELERATION,
    }

    # every default as it was when the bags in bags/control/ were recorded (base.LEGACY_DEFAULTS): a recorded
    # mapping without `defaults` re-simulates with these, whatever the registered defaults are
    DEFAULT_SETS = {
        LEGACY_DEFAULTS: {"drop_fraction": 0.15, "min_drop": 2000.0, "detection_window": 0.03,
            "backoff_factor": 0.75, "force_backoff": 1.0, "dwell_backoff": 0.0, "detection_delay": 0.0,
            "slip_force_ratio": 0.0, "probe_confirm_time": 0.0, "recut_force_backoff": 0.0, "hold_time": 0.3,
            "spin_growth": 0.05, "settle_rate": 0.05, "settle_filter_time": 0.1, "recovery_rate": 20000.0,
            "resume_fraction": 0.95, "probe_rate": 200.0, "min_speed": 0.0, "dwell_fraction": 0.95,
            "dwell_probe_rate": 200.0, "release_ends_probe": 0.0, "spin_excess": 0.0, "spin_mean_time": 0.5,
            "filter_time": 0.0, "speed_filter_time": 0.0, "speed_tracking_time": 0.0, "low_speed": 0.0},
        # the registered defaults of the first recordings that named `family` (base.FIRST_FAMILY)
        FIRST_FAMILY: {"drop_fraction": 0.15, "min_drop": 800.0, "detection_window": 0.03, "backoff_factor": 0.75,
            "force_backoff": 0.8, "dwell_backoff": 0.75, "detection_delay": 0.08, "slip_force_ratio": 0.85,
            "probe_confirm_time": 0.15, "recut_force_backoff": 0.2, "hold_time": 0.2, "spin_growth": 0.05,
            "settle_rate": 0.05, "settle_filter_time": 0.1, "recovery_rate": 20000.0, "resume_fraction": 0.85,
            "probe_rate": 5000.0, "min_speed": 0.0, "dwell_fraction": 0.98, "dwell_probe_rate": 15.0,
            "release_ends_probe": 0.0, "spin_excess": 0.1, "spin_mean_time": 0.5, "filter_time": 0.015,
            "speed_filter_time": 0.0, "speed_tracking_time": 0.3, "low_speed": 5.0, "low_speed_slip": 0.3,
            "low_speed_acceleration": 1.0},
    }
    # the registered defaults of 2026-12-25 (base.FAMILY_2026_12_25): the values of 2026-12-19, release_ends_probe
    # off as then (it was added with its off value in the snapshot)
    DEFAULT_SETS[FAMILY_2026_12_25] = DEFAULT_SETS[FIRST_FAMILY]

    def new_axle(self) -> "_AxleState":
        return _AxleState(Derivative(self.filter_time), Derivative(self.settle_filter_time),
                          speed_reference_filter(self.speed_filter_time, self.speed_tracking_time),
                          LowPass(self.spin_mean_time),
                          LowSpeedSlip(self.low_speed, self.low_speed_slip, self.low_speed_acceleration))

    def force_estimate(self, m: Measurement, k: int, wheel_acceleration: float) -> float:
        return (m.last_command[k] - self.inertia * wheel_acceleration) / (2.0 * m.wheel_radius[k])

    def slipped(self, recent, radius: float) -> bool:
        peak = max(f for _, f, _ in recent)
        t_hat, command = recent[-1][1], recent[-1][2]
        explained = max(max(c for _, _, c in recent) - command, 0.0) / (2.0 * radius)  # the command's own fall
        return peak > 0.0 and t_hat < peak - explained - max(self.drop_fraction * peak, self.min_drop)

    def spinning(self, excess: float, a: "_AxleState") -> bool:
        """The wheel runs away from the vehicle: a stick-slip that sets in gradually on a rising command (the
        T_hat of a 10 ms period, a mean over several 11 Hz slips, then sinks below its recent peak too slowly
        for the window), seen on the slip speed instead.  Not while settling from a cut (the spin falls)."""
        return self.spin_excess > 0.0 and not a.holding and excess > self.spin_excess

    def _cut(self, a: "_AxleState", m: Measurement, k: int, torque: float, remember: bool = True,
             by_force: bool = True, recut: bool = False, low: bool = False) -> None:
        # 2 r T_hat at the slip [N·m]; below low_speed T_hat is a staircase's (low_speed.py): no bound from it
        held_force = math.inf if low else 2.0 * m.wheel_radius[k] * max(a.recent[-1][1], 0.0)
        if remember:
            # found by a probe on T_hat, the recovery's fast rise that far behind: the limit, closely
            a.found_probing = (a.probing and by_force and m.t - a.probe_since >= self.probe_confirm_time - 1e-9)
            a.slip_torque = min(torque, a.command_before(m.t - self.detection_delay))
            if a.level is None and self.slip_force_ratio > 0.0:  # out of the demand, onto a patch
                a.slip_torque = min(a.slip_torque, held_force / self.slip_force_ratio)
        a.probing = False
        if a.level is not None and remember and self.dwell_backoff > 0.0:
            a.level = self.dwell_backoff * a.slip_torque  # the limit is known: M* ~ 0.8 of it re-adheres
        else:
            force_backoff = self.recut_force_backoff if recut and self.recut_force_backoff > 0.0 else self.force_backoff
            a.level = min(self.backoff_factor * torque, force_backoff * held_force)
        a.hold_until = m.t + self.hold_time
        a.holding = True
        a.spin_at_cut = a.spin

    def rise_rate(self, a: "_AxleState") -> float:
        """Fast back to resume_fraction of the slip torque, probe_rate above; after a slip a probe found (the
        limit known), probe_rate only up to dwell_fraction and dwell_probe_rate above it [N·m/s]."""
        if not a.probing:
            return self.recovery_rate
        if a.found_probing and a.level >= self.dwell_fraction * a.slip_torque:
            return self.dwell_probe_rate
        return self.probe_rate

    def axle_command(self, m: Measurement, k: int, a: "_AxleState") -> float:
        demand, t, h = m.demand[k], m.t, self.period
        if a.no_reading:  # the last sample had no wheel speed: no rate across it, start the estimate again
            a.acceleration.reset()
            a.spin_rate.reset()
            a.recent.clear()
        a.no_reading = no_wheel_reading(m, k)
        first = not a.recent
        t_hat = self.force_estimate(m, k, a.acceleration(t, m.wheel_speed[k]))
        a.spin = m.wheel_radius[k] * m.wheel_speed[k] - a.reference(t, m.vehicle_speed)
        spin_rate = a.spin_rate(t, a.spin)
        spin_excess = a.spin - a.spin_mean.value if a.spin_mean._t is not None else 0.0  # against the mean so far
        a.spin_mean(t, a.spin)
        a.recent.append((t, t_hat, m.last_command[k]))
        a.commands.append((t, m.last_command[k]))
        while a.commands[0][0] < t - self.detection_delay - self.period - 1e-9:
            a.commands.popleft()
        while a.recent[0][0] < t - self.detection_window - 1e-9:
            a.recent.popleft()
        if first:  # the derivative needs two samples: no estimate yet
            return clip_traction(demand, demand)
        if demand <= 0.0:
            a.level = None
            return demand
        low = a.low.active(m.vehicle_speed)
        if low:  # a staircase's T_hat says nothing (low_speed.py): the absolute slip speed and the edge rate do
            low_slip = a.low(t, m.wheel_radius[k] * m.wheel_speed[k], a.spin, a.reference.rate)
            while len(a.recent) > 1:  # no T_hat peak from below low_speed is kept for the window above it
                a.recent.popleft()
        if low and t >= a.hold_until - 1e-9 and not a.holding and low_slip:
            self._cut(a, m, k, m.last_command[k], by_force=False, low=True)
        elif (not low and t >= a.hold_until - 1e-9 and abs(m.vehicle_speed) >= self.min_speed
                and (self.slipped(a.recent, m.wheel_radius[k]) or self.spinning(spin_excess, a))):
            # a slip out of adhesion marks the peak; one while still settling from the last cut does not.
            # Seen only on the spin (a slow onset), it came late: no probe's mark of the limit
            self._cut(a, m, k, m.last_command[k], remember=not a.holding,
                      by_force=self.slipped(a.recent, m.wheel_radius[k]))
            a.recent.clear()
            a.recent.append((t, -math.inf, m.last_command[k]))  # a new window starts after the slip
        elif a.holding and t >= a.hold_until - 1e-9 and a.spin > a.spin_at_cut + self.spin_growth:
            # the spin, not this torque, kept it slipping
            self._cut(a, m, k, a.level, remember=False, recut=True, low=low)
        elif a.holding and t >= a.hold_until - 1e-9 and spin_rate < -self.settle_rate:
            pass  # the spin built up is still being worked off: recovering now would slip again
        elif a.level is not None and t >= a.hold_until - 1e-9:
            a.holding = False
            if not a.probing and a.level >= self.resume_fraction * a.slip_torque:
                a.probe_since = t
            a.probing = a.level >= self.resume_fraction * a.slip_torque
            a.level += self.rise_rate(a) * h
            if a.level >= demand:
                a.level = None  # released: the demand passes until the next slip
                if self.release_ends_probe:  # the next slip comes out of the demand, not out of a probe
                    a.probing = False
        return clip_traction(demand if a.level is None else a.level, demand)


class _AxleState:
    def __init__(self, acceleration: Derivative, spin_rate: Derivative, reference, spin_mean: LowPass,
                 low: LowSpeedSlip):
        self.acceleration, self.spin_rate, self.reference = acceleration, spin_rate, reference
        self.low = low  #: the low-speed slip test
        self.spin_mean = spin_mean  #: low-pass of the measured slip speed [m/s]
        self.no_reading = False  #: the last wheel speed was no reading (base.no_wheel_reading)
        self.spin = 0.0  #: measured slip speed r*omega - v_ref (v_ref low-passed) [m/s]
        self.commands: deque = deque()  #: (t [s], command [N·m]) over the detection delay
        self.recent: deque = deque()  #: (t [s], T_hat [N], command [N·m]) over the detection window
        self.level: float | None = None  #: torque the law allows [N·m]; None = the demand passes
        self.slip_torque = 0.0  #: command at the last detected slip [N·m]
        self.hold_until = -math.inf  #: [s]
        self.holding = False  #: in a hold after a cut (until its first recovery step)
        self.spin_at_cut = 0.0  #: measured slip speed at the cut [m/s]
        self.probing = False  #: rising at the probe rate (above the resume fraction)
        self.probe_since = -math.inf  #: when the probe started [s]
        self.found_probing = False  #: the last slip remembered was found while probing

    def command_before(self, t: float) -> float:
        """The command held over the period that ended at the last instant <= t (the oldest kept if none)."""
        before = [c for tc, c in self.commands if tc <= t + 1e-9]
        return before[-1] if before else self.commands[0][1]
