"""Onset detection, vibration intervals, dominant frequency and adhesion thresholds.

Works on sampled runs (a single-axle `Samples` of `scenario.simulate`, or arrays read from a bag): times [s],
the per-period slip flag, the tangential force [N] and the applied torque [N·m].

References: Lewandowski et al. 2022, eqs. (7a)-(7c) and section IV (M0 = 2*T0*r/z_p).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.params import ModelParams
from ..model.solver import resistance_force

# Two slip events closer than this belong to one vibration interval [s].  The slowest stick phase of a
# stick-slip cycle is T0-T01 of force rebuilt at the creep rate; on the paper run it lasts < 60 ms.
DEFAULT_MAX_GAP = 0.25


@dataclass(frozen=True)
class Onset:
    time: float  #: end of the first publish period in which the contact slipped [s]
    torque: float  #: applied axle torque then [N·m]
    force: float  #: tangential force at the end of that period [N]


@dataclass(frozen=True)
class VibrationInterval:
    start: float  #: end of the first slipping period [s]
    end: float  #: end of the last slipping period [s]
    events: int  #: slip events (runs of slipping periods separated by adhesion)
    events_per_second: float  #: [1/s]
    force_min: float  #: [N]
    force_max: float  #: [N]
    dominant_frequency: float  #: peak of the tangential-force spectrum in the interval [Hz]; nan if too short
    #: or if the interval is one slip event (then there is no vibration to have a frequency)

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def single_slip(self) -> bool:
        """One slip event without a stick phase: continuous sliding (e.g. Coulomb friction, T01 = T0, where
        the falling characteristic that drives stick-slip is absent), not a vibration."""
        return self.events < 2

    def describe(self) -> str:
        """The interval in one line, as the summaries of `run`, `simulate` and `inspect` print it."""
        force = f"T in [{self.force_min:.0f}, {self.force_max:.0f}] N"
        if self.single_slip:
            return (f"slip {self.start:.3f} s - {self.end:.3f} s: one slip event, {self.duration:.3f} s of continuous "
                    f"sliding (as under Coulomb friction: no stick phase, so no stick-slip vibration, event rate or "
                    f"frequency), {force}")
        return (f"vibrations {self.start:.3f} s - {self.end:.3f} s: {self.events} slip events "
                f"({self.events_per_second:.0f}/s), {force}, dominant frequency {self.dominant_frequency:.0f} Hz")


def slip_onset(t, slipped, torque, force=None) -> Onset | None:
    """The first slip of a run, or None if the contact adhered throughout."""
    slipped = np.asarray(slipped)
    idx = np.flatnonzero(slipped)
    if idx.size == 0:
        return None
    k = int(idx[0])
    f = float(np.asarray(force)[k]) if force is not None else float("nan")
    return Onset(float(np.asarray(t)[k]), float(np.asarray(torque)[k]), f)


def slip_events(slipped) -> np.ndarray:
    """Indices of the periods at which a slip event begins (adhesion -> slip)."""
    s = np.asarray(slipped).astype(bool)
    return np.flatnonzero(s & ~np.concatenate(([False], s[:-1])))


def vibration_intervals(t, slipped, force, max_gap: float = DEFAULT_MAX_GAP) -> list[VibrationInterval]:
    """Group slipping periods into vibration intervals: a gap of adhesion longer than max_gap [s] ends one."""
    t = np.asarray(t, dtype=float)
    force = np.asarray(force, dtype=float)
    idx = np.flatnonzero(np.asarray(slipped))
    if idx.size == 0:
        return []
    starts = slip_events(slipped)
    breaks = np.flatnonzero(np.diff(t[idx]) > max_gap)
    groups = np.split(idx, breaks + 1)
    out = []
    for g in groups:
        a, b = int(g[0]), int(g[-1])
        n_events = int(np.count_nonzero((starts >= a) & (starts <= b)))
        span = t[b] - t[a]
        seg = force[a:b + 1]
        vibrating = n_events > 1  # one event is a single slide: its spectrum peak would be 1/length, not a cycle
        out.append(VibrationInterval(
            start=float(t[a]), end=float(t[b]), events=n_events,
            events_per_second=(n_events - 1) / span if span > 0 and vibrating else float("nan"),
            force_min=float(seg.min()), force_max=float(seg.max()),
            dominant_frequency=dominant_frequency(t[a:b + 1], seg) if vibrating else float("nan"),
        ))
    return out


def dominant_frequency(t, x) -> float:
    """Frequency of the highest peak of the spectrum of x(t) without its mean and linear trend [Hz]."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.size < 8:
        return float("nan")
    dt = float(np.median(np.diff(t)))
    detrended = x - np.polyval(np.polyfit(t - t[0], x, 1), t - t[0])
    spectrum = np.abs(np.fft.rfft(detrended * np.hanning(x.size)))
    freqs = np.fft.rfftfreq(x.size, dt)
    spectrum[0] = 0.0
    return float(freqs[int(np.argmax(spectrum))])


# --- thresholds ----------------------------------------------------------------------------------------------

def paper_threshold_motor(p: ModelParams) -> float:
    """The paper's M0 = 2*T0*r/z_p, a motor-side torque [N·m] (section IV)."""
    return 2.0 * p.adhesion_force * p.wheel_radius / p.gear_ratio


def paper_threshold_axle(p: ModelParams) -> float:
    """The paper's M0 expressed at the axle, 2*T0*r [N·m]: the torque the contact alone can hold."""
    return 2.0 * p.adhesion_force * p.wheel_radius


def quasi_static_threshold(p: ModelParams, vehicle_speed: float = 0.0, braking: bool = False) -> float:
    """Axle torque [N·m] at which a slow ramp in adhesion brings |T| to T0, derived from (7a)-(7c).

    In adhesion v_ss = 0; a slow ramp keeps dT/dt -> 0, so (7c) leaves the creep law r*omega - v = alpha*V*T
    (V = r*omega + v) and its derivative v_s' = alpha*T*V'.  With (7a), (7b) for the accelerations and
    T = +-T0 this is linear in the net wheel torque; solved:

        M = M_opr + 2 r T + J (2T - F)(1 + alpha T) / (r m (1 - alpha T)),   T = +T0 (traction) or -T0 (braking)

    F = F_opr + B v + C v^2 at the given speed [m/s].  Unlike M0 it counts the torque that accelerates the
    wheelset's own inertia J alongside the vehicle (the J/(m r^2) term, 16 % for the paper's EMU) and the creep
    growth as the vehicle speeds up (the alpha terms, 0.6 %).
    """
    t = -p.adhesion_force if braking else p.adhesion_force
    r, J, m, a = p.wheel_radius, p.inertia, p.mass, p.creep_alpha
    f = resistance_force(p, vehicle_speed)
    wheel_net = 2.0 * r * t + J * (2.0 * t - f) * (1.0 + a * t) / (r * m * (1.0 - a * t))
    return p.resistance_torque + wheel_net


# --- closed-loop metrics (docs/control.md has the definitions) ------------------------------------------------
# All take arrays of publish samples, one per period, taken at the period's end; per-axle arrays are one axle's
# column.  They read ground truth (T, T0, true speeds, the slip flag): they judge a controller, which must not.


@dataclass(frozen=True)
class AxleMetrics:
    """One axle over one interval in which the demand exceeds what its contact can hold."""

    start: float  #: first sample of the interval [s]
    end: float  #: last sample of the interval [s]
    utilisation: float  #: sum T / sum T0 over the interval's samples [-]
    mean_force: float  #: mean T [N]
    mean_available: float  #: mean T0 [N]
    peak_slip_speed: float  #: max of r*omega - v [m/s] (creep + frictional slip)
    rms_slip_speed: float  #: root mean square of r*omega - v [m/s]
    peak_slip_velocity: float  #: max frictional slip over a period (slip distance / period) [m/s]
    slip_events: int  #: adhesion -> slip transitions in the interval
    longest_vibration: float  #: duration of the longest vibration interval inside it [s] (0 for single events)
    readhesion_time: float  #: from the interval's start to re-adhesion [s]; nan if it never re-adheres

    @property
    def duration(self) -> float:
        return self.end - self.start


def holding_torque(p: ModelParams, adhesion_force, vehicle_speed=0.0):
    """The axle torque [N·m] a contact with grip limit T0 = `adhesion_force` [N] (scalar or array) holds on a slow
    ramp: `quasi_static_threshold` with T0 replaced, at the vehicle speed [m/s].  `p.mass` is the vehicle mass
    carried by the axle (the body mass over the number of driven axles when all pull alike)."""
    t = np.asarray(adhesion_force, dtype=float)
    r, J, m, a = p.wheel_radius, p.inertia, p.mass, p.creep_alpha
    s = np.abs(np.asarray(vehicle_speed, dtype=float))
    f = p.resistance_force + s * (p.resistance_force_per_speed + s * p.resistance_force_per_speed_squared)
    return p.resistance_torque + 2.0 * r * t + J * (2.0 * t - f) * (1.0 + a * t) / (r * m * (1.0 - a * t))


def over_limit_intervals(demand, hold) -> list[tuple[int, int]]:
    """Index ranges [i, j) of the runs of samples in which the demand [N·m] exceeds the holding torque [N·m]."""
    above = np.asarray(demand, dtype=float) > np.asarray(hold, dtype=float)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], above.astype(np.int8), [0]))))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def adhesion_utilisation(force, available) -> float:
    """Sum of T over sum of T0 [-] over the given samples (equally spaced: the ratio of the means)."""
    total = float(np.sum(available))
    return float(np.sum(force)) / total if total > 0 else float("nan")


def readhesion_time(t, slipped, start_index: int, settle: float = DEFAULT_MAX_GAP) -> float:
    """Time [s] from sample `start_index` to re-adhesion: the end of the last slipping period before the first
    stretch of at least `settle` [s] of adhesion (0 if the contact does not slip within `settle` of the start;
    nan if the samples end before such a stretch)."""
    t = np.asarray(t, dtype=float)
    t_start = t[start_index]
    idx = start_index + np.flatnonzero(np.asarray(slipped)[start_index:])
    last = t_start
    for k in idx.tolist():
        if t[k] - last > settle:
            break
        last = t[k]
    if t[-1] - last < settle:
        return float("nan")
    return float(last - t_start)


def patch_entries(t, adhesion_force) -> np.ndarray:
    """Times [s] of the samples at which the grip limit T0 under the axle falls (the axle enters a patch)."""
    f = np.asarray(adhesion_force, dtype=float)
    return np.asarray(t, dtype=float)[1:][np.diff(f) < 0.0]


def axle_metrics(t, demand, hold, force, available, slipped, slip_speed, slip_velocity,
                 settle: float = DEFAULT_MAX_GAP) -> list[AxleMetrics]:
    """Metrics of one axle over each interval in which `demand` [N·m] (the driver's, not the controller's)
    exceeds `hold` [N·m] (`holding_torque` of the T0 under the axle).  force T [N], available T0 [N],
    slip_speed r*omega - v [m/s] and slip_velocity (frictional, per period) [m/s] are ground truth."""
    t = np.asarray(t, dtype=float)
    force, available = np.asarray(force, dtype=float), np.asarray(available, dtype=float)
    slipped, slip_speed = np.asarray(slipped), np.asarray(slip_speed, dtype=float)
    slip_velocity = np.asarray(slip_velocity, dtype=float)
    out = []
    for a, b in over_limit_intervals(demand, hold):
        vib = vibration_intervals(t[a:b], slipped[a:b], force[a:b], max_gap=settle)
        out.append(AxleMetrics(
            start=float(t[a]), end=float(t[b - 1]), utilisation=adhesion_utilisation(force[a:b], available[a:b]),
            mean_force=float(force[a:b].mean()), mean_available=float(available[a:b].mean()),
            peak_slip_speed=float(slip_speed[a:b].max()),
            rms_slip_speed=float(np.sqrt(np.mean(slip_speed[a:b] ** 2))),
            peak_slip_velocity=float(slip_velocity[a:b].max()),
            slip_events=int(slip_events(slipped[a:b]).size),
            longest_vibration=max((v.duration for v in vib), default=0.0),
            readhesion_time=readhesion_time(t, slipped, a, settle)))
    return out


def time_to_speed(t, vehicle_speed, target: float) -> float:
    """First time [s] at which the vehicle speed reaches `target` [m/s], linear between samples; nan if never."""
    t, v = np.asarray(t, dtype=float), np.asarray(vehicle_speed, dtype=float)
    idx = np.flatnonzero(v >= target)
    if idx.size == 0:
        return float("nan")
    k = int(idx[0])
    if k == 0 or v[k] == v[k - 1]:
        return float(t[k])
    return float(t[k - 1] + (target - v[k - 1]) / (v[k] - v[k - 1]) * (t[k] - t[k - 1]))


def distance_to_speed(t, vehicle_speed, position, target: float) -> float:
    """Position [m] at `time_to_speed` (linear between samples), from the first sample's position; nan if never."""
    t, x = np.asarray(t, dtype=float), np.asarray(position, dtype=float)
    when = time_to_speed(t, vehicle_speed, target)
    if not np.isfinite(when):
        return float("nan")
    return float(np.interp(when, t, x) - x[0])


def tractive_energy(t, force, vehicle_speed) -> float:
    """Work of the contacts on the body, integral of sum_i 2 T_i v dt [J] (trapezoidal over the samples, from
    the first sample); force (n,) or (n, N) per wheel [N]."""
    f = np.asarray(force, dtype=float)
    power = 2.0 * (f.sum(axis=1) if f.ndim == 2 else f) * np.asarray(vehicle_speed, dtype=float)
    return _trapezoid(t, power)


def drive_energy(t, torque, wheel_speed) -> float:
    """Work of the drives, integral of sum_i M_i omega_i dt [J] (trapezoidal; torque, wheel_speed (n,) or (n, N))."""
    power = np.asarray(torque, dtype=float) * np.asarray(wheel_speed, dtype=float)
    return _trapezoid(t, power.sum(axis=1) if power.ndim == 2 else power)


def _trapezoid(t, y) -> float:
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def intervals_text(intervals: list[VibrationInterval]) -> str:
    """"2 vibration intervals: 4.110-5.960 s (37 events), ..." (the first four), for messages."""
    shown = ", ".join(f"{iv.start:.3f}-{iv.end:.3f} s ({iv.events} events)" for iv in intervals[:4])
    more = f" and {len(intervals) - 4} more" if len(intervals) > 4 else ""
    return f"{len(intervals)} vibration interval{'s' if len(intervals) != 1 else ''}: {shown}{more}"
