"""The nonsmooth time stepper for eqs. (7a)-(7d): one pure step function and a fast loop that agrees with it
bit for bit.  The method is written out in docs/model.md; in short:

* Smooth terms (the tangential force in (7a), (7b), the creep terms of (7c)) are integrated with the
  trapezoidal rule: second order, no numerical damping of the lightly damped contact oscillation.
* The set-valued laws are implicit (evaluated at the end of the step), as in Moreau-Jean time stepping:
  the grip law T in Gamma(v_ss), and two Coulomb-type elements that the issue asks for: a brake torque
  (a negative command) and the resistances F_opr, M_opr oppose motion and can hold a wheel or a vehicle at rest
  but never drive it (T_w in -R_w Sign(omega), F in -F_opr Sign(v)).
* Selection rule for the non-unique stick/slip problem (falling friction): **the contact slips only when it
  must** -- stick whenever the stick solution has |T| <= T0; otherwise slip.  A step in which stick stops
  being admissible is split at the instant |T| reaches T0 (found to round-off).  With falling friction the
  slip there is an impulse: T jumps from +-T0 to +-T01 while the contact slips beta*(T0 - T01) in zero time
  (the dt -> 0 limit of the implicit slip, taken exactly), then the step goes on from adhesion.

Sign conventions: v, omega >= 0 forward; T > 0 drives the vehicle forward; torque M > 0 traction, M < 0 brake.
"""

from __future__ import annotations

import math

import numpy as np
from dataclasses import dataclass, field
from typing import NamedTuple

from .params import ModelParams
from .rootfind import illinois
from .timebase import rate_to_period_ns, steps_per_sample  # noqa: F401  (re-exported: the old import path)


class State(NamedTuple):
    """Wheelset state at one instant."""

    vehicle_speed: float  #: v [m/s]
    wheel_speed: float  #: omega [rad/s]
    tangential_force: float  #: T per wheel [N]


REST = State(0.0, 0.0, 0.0)


class StepResult(NamedTuple):
    """What happened inside one step, besides the new state."""

    slip_distance: float  #: frictional slip over the step, integral of v_ss dt [m]; exactly 0.0 in adhesion
    end_slip_velocity: float  #: v_ss at the end of the step [m/s]; 0.0 if the contact adheres at the end
    wheel_impulse: float  #: angular impulse of brake + rolling resistance on the wheel [N·m·s], opposing omega
    vehicle_impulse: float  #: impulse of the motion resistance on the vehicle [N·s], opposing v
    events: int  #: slip events that began in the step (adhesion -> slip)
    first_event_fraction: float  #: where in the step the first one began, in [0, 1]; -1.0 if none


def resistance_force(p: ModelParams, speed: float) -> float:
    """Magnitude of the motion resistance F_opr + B|v| + C v^2 [N] at vehicle speed v [m/s]."""
    s = abs(speed)
    return p.resistance_force + s * (p.resistance_force_per_speed + s * p.resistance_force_per_speed_squared)


def rolling_acceleration(p: ModelParams, drive: float, wheel_resist: float, force_resist: float, force: float) -> float:
    """d(r*omega + v)/dt [m/s^2] from (7a), (7b) for a wheel and vehicle moving forward."""
    r, J, m = p.wheel_radius, p.inertia, p.mass
    return r / J * (drive - wheel_resist - 2.0 * r * force) + (2.0 * force - force_resist) / m


def release(sign: float, magnitude: float, sliding_force: float, beta: float) -> tuple[float, float]:
    """The impulsive slip of falling friction (the paper's law, `lewandowski`; shared with the vehicle's step) from |T| = `magnitude` [N] in direction `sign`: the end force
    sign*T01 [N] and the slip beta (|T| - T01) [m] that (7c) integrated across the instant gives."""
    return sign * sliding_force, sign * beta * (magnitude - sliding_force)


def _coulomb(free: float, bound: float) -> float:
    """Implicit Coulomb element: the velocity after a step whose friction impulse is at most `bound` [same unit]."""
    if free > bound:
        return free - bound
    if free < -bound:
        return free + bound
    return 0.0


class _Step:
    """The linear algebra of one (sub)step of length dt from a given state under a given mean torque.

    The end force T' is the unknown; the smooth terms use the weighted force (1-theta)*T + theta*T'
    (theta = 1/2: trapezoidal, for adhesion; theta = 1: implicit Euler, for the part of a step after a jump,
    where the force is T' from the jump's instant on).  The end speeds are piecewise-linear monotone functions
    of T', and `residual(T')` = beta(T'-T) + dt*alpha*|V|*T_theta - dt*v_s_theta (eq. 7c without its v_ss*dt)
    is strictly increasing, so the stick problem (slip = 0) has exactly one root.
    """

    __slots__ = ("p", "dt", "theta", "T", "drive", "wheel_bound", "vehicle_bound", "damping", "vs", "Xw", "Xv",
                 "kw", "kv", "slope", "offset")

    def __init__(self, p: ModelParams, state: State, torque: float, dt: float, theta: float = 0.5):
        v, w, T = state
        r = p.wheel_radius
        self.p, self.dt, self.theta, self.T = p, dt, theta, T
        self.drive = torque if torque > 0.0 else 0.0
        brake = -torque if torque < 0.0 else 0.0
        wheel_resist = p.resistance_torque + brake
        force_resist = resistance_force(p, v)
        self.wheel_bound = dt * wheel_resist / p.inertia  # [rad/s]
        self.vehicle_bound = dt * force_resist / p.mass  # [m/s]
        # creep damping alpha*|V| at the weighted time of the step, V = r*omega + v predicted from the
        # accelerations at its start: keeps the product alpha*V*T second order without an implicit V
        rolling = r * w + v + theta * dt * rolling_acceleration(p, self.drive, wheel_resist, force_resist, T)
        self.damping = dt * p.creep_alpha * abs(rolling)  # dt*alpha*|V| [m/N]
        self.vs = r * w - v
        # omega' = Xw - kw*T', v' = Xv + kv*T' before the Coulomb elements act
        self.Xw = w + dt * (self.drive - 2.0 * r * (1.0 - theta) * T) / p.inertia
        self.Xv = v + dt * 2.0 * (1.0 - theta) * T / p.mass
        self.kw = dt * 2.0 * theta * r / p.inertia
        self.kv = dt * 2.0 * theta / p.mass
        # residual(T') = slope*T' - offset on the piece where wheel and vehicle both keep moving forward
        self.slope = p.creep_beta + theta * (self.damping + dt * (r * self.kw + self.kv))
        self.offset = (p.creep_beta * T - (1.0 - theta) * self.damping * T
                       + dt * ((1.0 - theta) * self.vs
                               + theta * (r * (self.Xw - self.wheel_bound) - (self.Xv - self.vehicle_bound))))

    def moving(self, t_end: float) -> bool:
        """True if wheel and vehicle both keep moving forward through the step for end force T'."""
        return self.Xw - self.kw * t_end > self.wheel_bound and self.Xv + self.kv * t_end > self.vehicle_bound

    def speeds(self, t_end: float) -> tuple[float, float, float, float]:
        """(v', omega', vehicle impulse, wheel impulse) for end force T'."""
        p = self.p
        xw = self.Xw - self.kw * t_end
        xv = self.Xv + self.kv * t_end
        w_end, v_end = _coulomb(xw, self.wheel_bound), _coulomb(xv, self.vehicle_bound)
        return v_end, w_end, p.mass * (xv - v_end), p.inertia * (xw - w_end)

    def residual(self, t_end: float) -> float:
        """Slip distance that eq. (7c) leaves over the step for end force T', with the sign flipped [m]."""
        v_end, w_end, _, _ = self.speeds(t_end)
        vs_end = self.p.wheel_radius * w_end - v_end
        th = self.theta
        return (self.p.creep_beta * (t_end - self.T) + self.damping * ((1.0 - th) * self.T + th * t_end)
                - self.dt * ((1.0 - th) * self.vs + th * vs_end))

    def stick_force(self) -> float:
        """The unique root of `residual`: the end force if the contact adheres through the step [N]."""
        t_lin = self.offset / self.slope
        if self.moving(t_lin):
            return t_lin
        # Breakpoints of the piecewise-linear residual: where either Coulomb element starts or stops sliding.
        kw, km = self.kw, self.kv
        points = sorted({(self.Xw - self.wheel_bound) / kw, (self.Xw + self.wheel_bound) / kw,
                         (self.vehicle_bound - self.Xv) / km, (-self.vehicle_bound - self.Xv) / km})
        # Pick the linear piece where the residual crosses zero and solve it there.
        lo = points[0]
        r_lo = self.residual(lo)
        if r_lo >= 0.0:
            hi, r_hi = lo, r_lo
            lo = hi - 1.0e4 - abs(hi)
            r_lo = self.residual(lo)
        else:
            for hi in points[1:] + [points[-1] + 1.0e4 + abs(points[-1])]:
                r_hi = self.residual(hi)
                if r_hi >= 0.0:
                    break
                lo, r_lo = hi, r_hi
        if r_hi == r_lo:
            return lo
        return lo - r_lo * (hi - lo) / (r_hi - r_lo)

    def coulomb_slip_velocity(self, sign: float) -> float:
        """v_ss over the step when a Coulomb contact (T01 = T0, Fig. 3a) slides in direction `sign` [m/s].

        The end force is known, T' = sign*T0, so the slip is what (7c) leaves: dt*u = -sign*residual(sign*T0),
        u >= 0 because stick needed |T'| > T0.  (Falling friction never gets here: its slip is the impulse of
        `_general_step`.)
        """
        return max(0.0, -sign * self.residual(sign * self.p.adhesion_force)) / self.dt


def _onset_fraction(p: ModelParams, state: State, torque: float, dt: float) -> float:
    """The fraction theta of the step at which the stick solution reaches |T| = T0 (Illinois regula falsi)."""
    t0 = p.adhesion_force
    full = _Step(p, state, torque, dt)
    sign = 1.0 if full.stick_force() > 0.0 else -1.0
    if full.moving(sign * t0) and full.moving(state.tangential_force):
        # The quadratic is exact but for the predicted creep damping; two secant steps on the exact stick
        # force take the rest.
        tau = _moving_onset_time(full, sign * t0)
        if 0.0 < tau <= dt and _Step(p, state, torque, tau).moving(sign * t0):
            g = lambda x: abs(_Step(p, state, torque, x).stick_force()) - t0
            a, fa = tau, g(tau)
            b = tau * (1.0 - 1e-7) if fa > 0.0 else min(dt, tau * (1.0 + 1e-7))
            fb = g(b)
            for _ in range(3):
                if fa == 0.0 or fa == fb:
                    break
                a, fa, b, fb = a - fa * (a - b) / (fa - fb), None, a, fa
                fa = g(a)
            if 0.0 < a <= dt:
                return a / dt
    a, fa = 0.0, abs(state.tangential_force) - t0  # < 0
    b, fb = 1.0, abs(_Step(p, state, torque, dt).stick_force()) - t0  # > 0
    return illinois(lambda c: (abs(_Step(p, state, torque, c * dt).stick_force()) - t0, None), a, fa, b, fb,
                    1e-9 * t0, 60)[0]


def _moving_onset_time(full: "_Step", t_target: float) -> float:
    """The substep length tau at which the stick force reaches t_target, with wheel and vehicle moving.

    On that piece the stick force is N(tau)/D(tau), both quadratic in tau, so N = t_target*D is a quadratic
    a2*tau^2 + a1*tau + a0 = 0 with a0 = beta*(T - t_target) of the opposite sign to the drive; its root in
    (0, dt] is the crossing.  Solved in the cancellation-free form.
    """
    p, dt, T = full.p, full.dt, full.T
    r, J, m = p.wheel_radius, p.inertia, p.mass
    k = r * r / J + 1.0 / m
    half_alpha_v = 0.5 * full.damping / dt  # alpha*|V|/2 [m/(s·N)]
    drive_rate = r * full.drive / J - r * full.wheel_bound / dt + full.vehicle_bound / dt - k * T  # G [m/s^2]
    a2 = 0.5 * (drive_rate - t_target * k)
    a1 = full.vs - half_alpha_v * T - t_target * half_alpha_v
    a0 = p.creep_beta * (T - t_target)
    disc = a1 * a1 - 4.0 * a2 * a0
    if disc < 0.0:
        return -1.0
    q = -0.5 * (a1 + math.copysign(math.sqrt(disc), a1))
    roots = [x for x in ((q / a2) if a2 != 0.0 else math.inf, (a0 / q) if q != 0.0 else math.inf) if x > 0.0]
    return min(roots) if roots else -1.0


def step(state: State, torque: float, p: ModelParams, dt: float) -> tuple[State, StepResult]:
    """Advance the wheelset by one physics step dt [s] under the mean axle torque over the step [N·m].

    A pure function of its arguments.  Guarantees: v_ss == 0.0 exactly while the contact adheres,
    |T| <= T0 always, T = phi(v_ss) while slipping (T01 = phi(inf) at an impulsive slip, T0 for Coulomb
    sliding), friction power T*v_ss >= 0,
    a brake (torque < 0) never reverses the wheel, resistances never move a vehicle at rest.
    """
    fast = _fast_stick(state, torque, p, dt)
    if fast is not None:
        return fast, StepResult(0.0, 0.0, dt * (p.resistance_torque + max(-torque, 0.0)),
                                dt * resistance_force(p, state.vehicle_speed), 0, -1.0)
    return _general_step(state, torque, p, dt)


class _Fast(NamedTuple):
    """Constants of the closed-form stick step for one (params, dt); see `_fast_stick`."""

    r: float
    beta: float
    t0: float
    half_dt: float
    half_dt_alpha: float
    base: float  #: beta + dt^2/2 * (r^2/J + 1/m) [m/N]
    dt_J: float
    dt_Jr: float
    dt_m: float
    r_J: float
    c_force: float  #: half_dt*(2/m - 2 r^2/J): how T changes the predicted rolling speed [m/(s·N)]
    c_resist: float  #: half_dt/m [s/kg]


def _fast_constants(p: ModelParams, dt: float) -> _Fast:
    r, J, m = p.wheel_radius, p.inertia, p.mass
    half_dt = 0.5 * dt
    return _Fast(r, p.creep_beta, p.adhesion_force, half_dt, half_dt * p.creep_alpha,
                 p.creep_beta + half_dt * dt * (r * r / J + 1.0 / m), dt / J, dt / J * r, dt / m, r / J,
                 half_dt * (2.0 / m - 2.0 * r * r / J), half_dt / m)


def _torque_split(torque, p: ModelParams):
    """(drive, wheel resistance) of a torque command [N·m]: a negative command is a brake, not a drive."""
    drive = np.maximum(torque, 0.0)
    return drive, p.resistance_torque + np.maximum(np.negative(torque), 0.0)


def _fast_stick(state: State, torque: float, p: ModelParams, dt: float) -> State | None:
    """Closed-form stick step for a wheel and vehicle that keep moving forward; None if that is not the case.

    It is the linear piece of `_Step.stick_force` where neither Coulomb element holds (theta = 1/2).
    `Simulator.advance` runs exactly these operations, in this order (the torque terms vectorised, which numpy
    rounds the same way), so both paths give identical bits.
    """
    k = _fast_constants(p, dt)
    v, w, T = state
    drive, resist = (float(x) for x in _torque_split(torque, p))
    P = k.dt_J * (drive - resist)
    Q = k.half_dt * (k.r_J * (drive - resist))
    F = resistance_force(p, v)
    V = k.r * w + v + Q + k.c_force * T - k.c_resist * F
    hdamp = k.half_dt_alpha * V
    Ww = w + P - k.dt_Jr * T
    Vv = v + k.dt_m * T - k.dt_m * F
    t_end = ((k.beta - hdamp) * T + k.half_dt * ((k.r * w - v) + k.r * Ww - Vv)) / (k.base + hdamp)
    w_end = Ww - k.dt_Jr * t_end
    v_end = Vv + k.dt_m * t_end
    if V >= 0.0 and w_end > 0.0 and v_end > 0.0 and -k.t0 <= t_end <= k.t0:
        return State(v_end, w_end, t_end)
    return None


def _general_step(state: State, torque: float, p: ModelParams, dt: float) -> tuple[State, StepResult]:
    """The reference step: stick if admissible; else adhere up to the instant |T| = T0 and slip from there.

    Falling friction (T01 < T0): the slip is an impulse.  At |T| = T0 with the drive still pushing, no force in
    Gamma balances (7c) but the one the spring releases to: T jumps to +-T01 = phi(+-inf) while the contact slips
    beta*(T0 - T01) in zero time (7c integrated across the instant; every other term is bounded), and the rest
    of the step starts again from adhesion.  This is the dt -> 0 limit of the implicit slip solution, taken
    exactly, so no result depends on dt through the slip.
    Coulomb friction (T01 = T0): the contact slides with T = +-T0 and a finite v_ss, implicit over the rest.
    """
    if state == REST and torque <= p.resistance_torque:
        # Nothing can move: the wheel is held (by M_opr, or by a brake), so the contact stays unloaded.  Exact,
        # and it spares a standing node the breakpoint search below.
        return REST, StepResult(0.0, 0.0, dt * max(torque, 0.0), 0.0, 0, -1.0)
    t0, t01 = p.adhesion_force, p.sliding_force
    slip = wheel_impulse = vehicle_impulse = 0.0
    events, first_fraction, end_velocity = 0, -1.0, 0.0
    done = 0.0  # part of the step already taken [s]
    for _ in range(1000):  # each pass either finishes the step or ends at an impulsive slip
        remaining = dt - done
        sub = _Step(p, state, torque, remaining)
        t_stick = sub.stick_force()
        if abs(t_stick) <= t0:
            v, w, pv, pw = sub.speeds(t_stick)
            state = State(v, w, t_stick)
            wheel_impulse += pw
            vehicle_impulse += pv
            break
        sign = 1.0 if t_stick > 0.0 else -1.0
        theta = 0.0
        if abs(state.tangential_force) < t0:
            # Adhesion ends inside the rest of the step: adhere up to the instant |T| = T0.
            theta = _onset_fraction(p, state, torque, remaining)
            v, w, pv, pw = _Step(p, state, torque, theta * remaining).speeds(sign * t0)
            state = State(v, w, sign * t0)
            wheel_impulse += pw
            vehicle_impulse += pv
        if first_fraction < 0.0:
            first_fraction = (done + theta * remaining) / dt
        events += 1
        done += theta * remaining
        if t01 < t0:
            force, jump = release(sign, t0, t01, p.creep_beta)
            slip += jump
            state = State(state.vehicle_speed, state.wheel_speed, force)
            if done >= dt:
                break
            continue
        rest = dt - done
        if rest <= 0.0:
            break
        sub = _Step(p, state, torque, rest, theta=1.0)
        u = sub.coulomb_slip_velocity(sign)
        v, w, pv, pw = sub.speeds(sign * t0)
        state = State(v, w, sign * t0)
        slip += sign * u * rest
        end_velocity = sign * u
        wheel_impulse += pw
        vehicle_impulse += pv
        break
    else:
        raise RuntimeError(f"step did not finish after 1000 slip events in dt = {dt!r} s from {state!r}")
    return state, StepResult(slip, end_velocity, wheel_impulse, vehicle_impulse, events, first_fraction)


@dataclass
class StepCounters:
    """Running totals a Simulator keeps (for momentum checks, diagnostics and the onset summary)."""

    steps: int = 0
    slip_steps: int = 0  #: steps in which the contact slipped
    onsets: int = 0  #: slip events (adhesion -> slip transitions)
    wheel_impulse: float = 0.0  #: total angular impulse of brake + rolling resistance [N·m·s]
    vehicle_impulse: float = 0.0  #: total impulse of the motion resistance [N·s]
    drive_impulse: float = 0.0  #: total integral of the applied torque, brakes counted as 0 [N·m·s]
    slip_distance: float = 0.0  #: total frictional slip [m]
    onset_times: list = field(default_factory=list)  #: sim time of every adhesion -> slip transition [s]


@dataclass(frozen=True)
class Samples:
    """Output samples, one per publish period, taken at the end of the period (the interface's meaning)."""

    time_ns: "np.ndarray"  #: sim time at the end of each period [ns]
    wheel_speed: "np.ndarray"  #: omega [rad/s]
    vehicle_speed: "np.ndarray"  #: v [m/s]
    tangential_force: "np.ndarray"  #: T per wheel [N]
    applied_torque: "np.ndarray"  #: torque of the period's last physics step [N·m]
    slip_velocity: "np.ndarray"  #: slip distance over the period / period [m/s]; 0.0 if adhesion throughout
    slipped: "np.ndarray"  #: uint8: 1 if the contact slipped at any physics step of the period

    @property
    def t(self) -> "np.ndarray":
        """Sample times [s]."""
        return self.time_ns * 1e-9

    def __len__(self) -> int:
        return len(self.time_ns)

    @classmethod
    def of_axle(cls, samples, i: int = 0) -> "Samples":
        """Axle i of a `VehicleSamples` block as the single-axle columns (the body's speed is every axle's)."""
        col = np.ascontiguousarray
        return cls(samples.time_ns, col(samples.wheel_speed[:, i]), samples.vehicle_speed,
                   col(samples.tangential_force[:, i]), col(samples.applied_torque[:, i]),
                   col(samples.slip_velocity[:, i]), col(samples.slipped[:, i]))


class Simulator:
    """Holds the state and counters around `step`; `advance` is its loop.  The tests' independent reference for
    the single-axle layout, which runs as the Plant with N = 1 (`compose.single_axle_spec`, the kernel
    `lewandowski.SingleAxleKernel` and its compiled loop `single_axle_loop`): the tests hold that Plant to this
    loop bit for bit.

    Sim time is an integer count of physics steps times dt_ns, so it advances exactly one dt per step.
    """

    def __init__(self, params: ModelParams, physics_rate: float = 10000.0, state: State = REST):
        self.dt_ns = rate_to_period_ns(physics_rate, "physics_rate")
        self.dt = self.dt_ns * 1e-9
        self.params = params
        self.state = check_state(state, params)
        self.step_count = 0
        self.counters = StepCounters()

    @property
    def time_ns(self) -> int:
        return self.step_count * self.dt_ns

    def set_params(self, params: ModelParams) -> None:
        """New parameters from the next step on (a wet patch); the state must stay admissible (|T| <= T0)."""
        v, w, T = self.state
        if abs(T) > params.adhesion_force:  # the grip fell below the current force: the contact slips at once
            T = math.copysign(params.adhesion_force, T)
        self.params = params
        self.state = State(v, w, T)

    def reset(self, state: State = REST) -> None:
        self.state = check_state(state, self.params)
        self.step_count = 0
        self.counters = StepCounters()

    def advance(self, torques, steps_per_sample: int) -> Samples:
        """Run len(torques) physics steps (torques = mean axle torque per step [N·m]), sampling every
        `steps_per_sample` steps; len(torques) must be a multiple of it."""
        n = len(torques)
        if steps_per_sample <= 0 or n % steps_per_sample:
            raise ValueError(f"`steps_per_sample` must divide the number of steps ({n}), got {steps_per_sample}")
        n_samples = n // steps_per_sample
        out_w = np.empty(n_samples)
        out_v = np.empty(n_samples)
        out_T = np.empty(n_samples)
        out_M = np.empty(n_samples)
        out_slip = np.empty(n_samples)
        out_flag = np.zeros(n_samples, dtype=np.uint8)
        p, dt = self.params, self.dt
        torque_arr = np.asarray(torques, dtype=float)
        drive_arr, resist_arr = _torque_split(torque_arr, p)
        k = _fast_constants(p, dt)
        # torque terms of every step at once (see _fast_stick for the same operations on scalars)
        P_list = (k.dt_J * (drive_arr - resist_arr)).tolist()
        Q_list = (k.half_dt * (k.r_J * (drive_arr - resist_arr))).tolist()
        torque_list = torque_arr.tolist()
        r, beta, t0, half_dt, half_dt_alpha, base = k.r, k.beta, k.t0, k.half_dt, k.half_dt_alpha, k.base
        dt_Jr, dt_m, c_force, c_resist = k.dt_Jr, k.dt_m, k.c_force, k.c_resist
        fa, fb, fc = p.resistance_force, p.resistance_force_per_speed, p.resistance_force_per_speed_squared
        c = self.counters
        # impulses: the fast path's are dt*resist and dt*F; the general steps add what differs from that
        wheel_extra = veh_extra = slip_total = 0.0
        force_sum = 0.0
        slip_steps = onsets = 0
        v, w, T = self.state
        period_slip = 0.0
        period_flag = 0
        countdown = steps_per_sample
        k_out = 0
        i = -1
        for M, P, Q in zip(torque_list, P_list, Q_list):
            i += 1
            # --- the fast path: exactly the operations of _fast_stick -------------------------------------
            F = fa + abs(v) * (fb + abs(v) * fc)
            V = r * w + v + Q + c_force * T - c_resist * F
            hdamp = half_dt_alpha * V
            Ww = w + P - dt_Jr * T
            Vv = v + dt_m * T - dt_m * F
            t_end = ((beta - hdamp) * T + half_dt * ((r * w - v) + r * Ww - Vv)) / (base + hdamp)
            w_end = Ww - dt_Jr * t_end
            v_end = Vv + dt_m * t_end
            if V >= 0.0 and w_end > 0.0 and v_end > 0.0 and -t0 <= t_end <= t0:
                w, v, T = w_end, v_end, t_end
                force_sum += F
            else:
                # --- everything else: the reference step --------------------------------------------------
                (v, w, T), res = _general_step(State(v, w, T), M, p, dt)
                wheel_extra += res.wheel_impulse - dt * float(resist_arr[i])
                veh_extra += res.vehicle_impulse
                if res.slip_distance != 0.0:
                    period_slip += res.slip_distance
                    period_flag = 1
                    slip_steps += 1
                if res.events:
                    onsets += res.events
                    c.onset_times.append((self.step_count + i + res.first_event_fraction) * dt)
            countdown -= 1
            if countdown == 0:
                out_w[k_out], out_v[k_out], out_T[k_out], out_M[k_out] = w, v, T, M
                out_slip[k_out] = period_slip / (steps_per_sample * dt)
                out_flag[k_out] = period_flag
                slip_total += period_slip
                period_slip = 0.0
                period_flag = 0
                countdown = steps_per_sample
                k_out += 1
        wheel_imp = dt * float(np.sum(resist_arr)) + wheel_extra
        veh_imp = dt * force_sum + veh_extra
        drive_imp = dt * float(np.sum(drive_arr))
        self.state = State(v, w, T)
        first = self.step_count
        self.step_count += n
        c.steps += n
        c.slip_steps += slip_steps
        c.onsets += onsets
        c.wheel_impulse += wheel_imp
        c.vehicle_impulse += veh_imp
        c.drive_impulse += drive_imp
        c.slip_distance += slip_total
        times = (first + steps_per_sample * np.arange(1, n_samples + 1, dtype=np.int64)) * self.dt_ns
        return Samples(times, out_w, out_v, out_T, out_M, out_slip, out_flag)


def check_state(state, p: ModelParams) -> State:
    """An initial state, checked: finite, forward running (v, omega >= 0), |T| <= T0."""
    state = State(*(float(x) for x in state))
    for name, value in zip(State._fields, state):
        if not math.isfinite(value):
            raise ValueError(f"initial `{name}` must be finite, got {value!r}")
    if state.vehicle_speed < 0.0 or state.wheel_speed < 0.0:
        raise ValueError(f"initial `vehicle_speed` and `wheel_speed` must be >= 0 (forward running), got {state.vehicle_speed!r}, {state.wheel_speed!r}")
    if p.adhesion_force is not None and abs(state.tangential_force) > p.adhesion_force:  # None: the law derives T0
        raise ValueError(f"initial `tangential_force` must satisfy |T| <= adhesion_force = {p.adhesion_force!r}, got {state.tangential_force!r}")
    return state
