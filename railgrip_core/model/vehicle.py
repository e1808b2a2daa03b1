"""Several driven wheelsets on one body: the coupled step of eqs. (7a)-(7d) for N axles.

The model (docs/model.md, "The whole vehicle"):

    M_v v'    = sum_i 2 T_i - F(v)                     body; F = sum_i F_opr,i + B|v| + C v^2
    J_i w_i'  = M_i - 2 r_i T_i - M_opr,i               axle i
    beta_i T_i' + alpha_i (r_i w_i + v) T_i + v_ss,i = r_i w_i - v,   T_i in Gamma_i(v_ss,i)

The axles are coupled only through v.  The step is the single-axle method of `solver.py` (trapezoidal smooth
terms, implicit set-valued laws, the contact slips only when it must, falling-friction slips as exact impulses)
with one change: the end forces of all adhering axles are solved *together* with the body speed.

* Stick on every axle, wheels and body moving forward, is a linear system whose matrix is diagonal plus a
  rank-one coupling through v':  a_i T_i' + c * sum_j T_j' = b_i.  Sherman-Morrison solves it in O(N):
  s = sum_j T_j' = (sum b_i/a_i) / (1 + c sum 1/a_i), then T_i' = (b_i - c s) / a_i.
* With a Coulomb element holding (a brake locks a wheel, resistance holds the body at rest), the problem is
  piecewise linear; it is solved on v' (a Schur complement): for a given v' every axle's stick force is the
  root of its own strictly increasing piecewise-linear residual, and v' - Coulomb(v'_free(v')) is strictly
  increasing in v', so an active-set iteration finds the exact root (bisection backs it up).
* An onset on one axle inside a step is located to round-off (regula falsi on the coupled sub-step), the jump
  T0 -> T01 applied there on that axle alone, and the rest of the step solved again for all axles.

N = 1 with M_v = m is the single-axle model of `solver.py`, equal to round-off: the same method, with the unknowns
eliminated in another order (v' first here, T' first there) and the onset located to another tolerance.  The
single-axle runs and their bags keep solver.py's arithmetic: their plant (`compose.single_axle_spec`) steps
with `lewandowski.SingleAxleKernel`.

References: Lewandowski et al. 2022, eqs. (7a)-(7d); Moreau-Jean time stepping (see docs/model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple, Sequence

from .params import ModelParams
from .rootfind import illinois
from .solver import _coulomb, release  # the implicit Coulomb element and the law's impulsive slip, shared with the single axle


@dataclass(frozen=True)
class Wheelset:
    """One driven wheelset: its own parameters (J, r, creep, grip, M_opr) and where it sits on the vehicle."""

    params: ModelParams
    position: float = 0.0  #: distance behind the leading axle [m]
    load_transfer: float = 0.0  #: c_i: wheel-load change per unit total tractive effort [N/N]


@dataclass(frozen=True)
class Vehicle:
    """Axles on one body of mass M_v [kg]; the body's resistance is the sum of the axles' F_opr, B, C."""

    body_mass: float  #: M_v [kg]
    axles: tuple[Wheelset, ...]

    def __post_init__(self) -> None:
        if not self.axles:
            raise ValueError("a vehicle needs at least one axle")
        if not (math.isfinite(self.body_mass) and self.body_mass > 0.0):
            raise ValueError(f"`vehicle.mass` must be a positive number of kg, got {self.body_mass!r}")

    @classmethod
    def single(cls, params: ModelParams) -> "Vehicle":
        """The paper's elementary vehicle: one axle carrying the mass m."""
        return cls(params.mass, (Wheelset(params),))

    @property
    def n_axles(self) -> int:
        return len(self.axles)

    @cached_property
    def resistance_coefficients(self) -> tuple[float, float, float]:
        """(A [N], B [N·s/m], C [N·s²/m²]) of the body's motion resistance F = A + B|v| + C v^2."""
        ps = [a.params for a in self.axles]
        return (sum(p.resistance_force for p in ps), sum(p.resistance_force_per_speed for p in ps),
                sum(p.resistance_force_per_speed_squared for p in ps))

    @cached_property
    def axle_constants(self) -> tuple[tuple[float, ...], ...]:
        """Per-axle columns the step reads at every call: (beta [m/N], r [m], J [kg·m²], alpha [1/N],
        M_opr [N·m]), each a tuple over the axles (cached: the vehicle is frozen)."""
        ps = [a.params for a in self.axles]
        return (tuple(p.creep_beta for p in ps), tuple(p.wheel_radius for p in ps), tuple(p.inertia for p in ps),
                tuple(p.creep_alpha for p in ps), tuple(p.resistance_torque for p in ps))


class VehicleState(NamedTuple):
    """The dynamic state of the vehicle at one instant."""

    vehicle_speed: float  #: v [m/s]
    wheel_speed: tuple[float, ...]  #: omega_i [rad/s]
    tangential_force: tuple[float, ...]  #: T_i per wheel [N]


class VehicleStepResult(NamedTuple):
    slip_distance: tuple[float, ...]  #: frictional slip of each axle over the step [m]; exactly 0.0 in adhesion
    wheel_impulse: tuple[float, ...]  #: angular impulse of brake + M_opr on each wheel [N·m·s]
    vehicle_impulse: float  #: impulse of the motion resistance on the body [N·s]
    events: tuple[int, ...]  #: slip events (adhesion -> slip) per axle in the step
    first_event_fraction: tuple[float, ...]  #: where in the step each axle's first event began; -1.0 if none
    #: per axle 1 while the contact slips in its law's own sense (Polach: beyond the creep-force peak); None:
    #: the paper's law, whose slip flag is slip_distance != 0
    slipping: tuple[int, ...] | None = None


def rest_state(n_axles: int) -> VehicleState:
    return VehicleState(0.0, (0.0,) * n_axles, (0.0,) * n_axles)


class _StepRates:
    """The part of a (sub)step of the whole vehicle that does not depend on its length: one per (state, torques).

    Every per-axle quantity of `_CoupledStep` is affine in the sub-step length tau (the creep damping is
    tau/2 alpha |rolling(tau)| with rolling affine), so the rates are computed once and `at(tau)` builds the
    sub-step of length tau in a few flops per axle.  The onset search evaluates many sub-steps of one state.
    `at(tau)` does the operations the direct construction did, in the same order: the same bits.
    """

    __slots__ = ("n", "v", "T", "sum_T", "F", "body_mass", "beta", "r", "inertia", "alpha", "vs", "w", "q",
                 "resist", "roll0", "roll_rate")

    def __init__(self, vehicle: Vehicle, state: VehicleState, torques: Sequence[float]):
        v, ws, Ts = state
        self.n = vehicle.n_axles
        self.v = v
        self.T = Ts
        M_v = vehicle.body_mass
        a, b, c = vehicle.resistance_coefficients
        s_v = abs(v)
        self.F = F = a + s_v * (b + s_v * c)
        self.sum_T = sum_T = sum(Ts)
        body_rate = (2.0 * sum_T - F) / M_v
        self.body_mass = M_v
        self.beta, self.r, self.inertia, self.alpha = vehicle.axle_constants[:4]
        vs, q, resists, roll0, roll_rate = [], [], [], [], []
        for beta, rr, J, alpha, m_opr, w, T, M in zip(*vehicle.axle_constants, ws, Ts, torques):
            drive = M if M > 0.0 else 0.0
            resist = m_opr + (-M if M < 0.0 else 0.0)
            # creep damping at the predicted mid-step rolling speed (second order, as in solver._Step)
            roll0.append(rr * w + v)
            roll_rate.append(rr / J * (drive - resist - 2.0 * rr * T) + body_rate)
            vs.append(rr * w - v)
            q.append(drive - rr * T)
            resists.append(resist)
        self.w = ws
        self.vs, self.q, self.resist, self.roll0, self.roll_rate = vs, q, resists, roll0, roll_rate

    def at(self, dt: float) -> "_CoupledStep":
        """The sub-step of length dt [s] from this state under these torques."""
        return _CoupledStep(self, dt)


class _CoupledStep:
    """The linear algebra of one (sub)step of length dt of the whole vehicle, trapezoidal (theta = 1/2).

    Per axle: omega_i' = Coulomb(Xw_i - kw_i T_i', wb_i); body: v' = Coulomb(Xv + kv sum T_j', vb).
    residual_i(T_i', v') = beta(T_i' - T_i) + damp_i (T_i + T_i')/2 - dt/2 (vs_i + r_i omega_i' - v')
    is (7c) over the step without its slip, strictly increasing in T_i' and in v'.
    Built by `_StepRates.at(dt)`.
    """

    __slots__ = ("n", "dt", "T", "beta", "r", "hdamp", "half_dt", "vs", "Xw", "kw", "wb", "Xv", "kv", "vb",
                 "body_mass", "inertia")

    def __init__(self, rates: _StepRates, dt: float):
        self.n = rates.n
        self.dt = dt
        self.half_dt = half_dt = 0.5 * dt
        self.T = rates.T
        self.beta, self.r, self.inertia, self.vs = rates.beta, rates.r, rates.inertia, rates.vs
        self.hdamp = [half_dt * alpha * abs(r0 + half_dt * rate)
                      for alpha, r0, rate in zip(rates.alpha, rates.roll0, rates.roll_rate)]
        self.Xw = [w + dt * q / J for w, q, J in zip(rates.w, rates.q, rates.inertia)]
        self.kw = [dt * rr / J for rr, J in zip(rates.r, rates.inertia)]
        self.wb = [dt * resist / J for resist, J in zip(rates.resist, rates.inertia)]
        M_v = self.body_mass = rates.body_mass
        self.Xv = rates.v + dt * rates.sum_T / M_v
        self.kv = dt / M_v
        self.vb = dt * rates.F / M_v

    # --- one axle for a given body speed v' ----------------------------------------------------------------
    def _residual(self, i: int, t_end: float, v_end: float) -> float:
        w_end = _coulomb(self.Xw[i] - self.kw[i] * t_end, self.wb[i])
        return (self.beta[i] * (t_end - self.T[i]) + self.hdamp[i] * (self.T[i] + t_end)
                - self.half_dt * (self.vs[i] + self.r[i] * w_end - v_end))

    def _piece(self, i: int, t_end: float) -> tuple[float, float]:
        """(A, B) of the wheel's linear piece omega' = A - B T' at end force T'."""
        x = self.Xw[i] - self.kw[i] * t_end
        if x > self.wb[i]:
            return self.Xw[i] - self.wb[i], self.kw[i]
        if x < -self.wb[i]:
            return self.Xw[i] + self.wb[i], self.kw[i]
        return 0.0, 0.0

    def _linear(self, i: int, A: float, B: float) -> tuple[float, float]:
        """T_i' = (n - half_dt v') / d on the wheel piece (A, B): returns (n, d)."""
        beta, h, T = self.beta[i], self.hdamp[i], self.T[i]
        return (beta * T - h * T + self.half_dt * (self.vs[i] + self.r[i] * A),
                beta + h + self.half_dt * self.r[i] * B)

    def axle_stick_force(self, i: int, v_end: float) -> float:
        """The root of residual_i(., v'): axle i's end force if it adheres, the body ending at v' [N]."""
        kw, Xw, wb = self.kw[i], self.Xw[i], self.wb[i]
        lo_break, hi_break = (Xw - wb) / kw, (Xw + wb) / kw
        if self._residual(i, lo_break, v_end) >= 0.0:
            A, B = Xw - wb, kw
        elif self._residual(i, hi_break, v_end) >= 0.0:
            A, B = 0.0, 0.0
        else:
            A, B = Xw + wb, kw
        n, d = self._linear(i, A, B)
        return (n - self.half_dt * v_end) / d

    # --- the coupled solve ------------------------------------------------------------------------------------
    def solve(self, fixed: dict[int, float] | None = None) -> tuple[list[float], float]:
        """End forces of all axles and end body speed: adhering axles solved, `fixed` axles (index -> force,
        Coulomb sliding) held at their force.  Exact for the piecewise-linear problem."""
        n_axles = self.n
        if fixed:
            free = [i for i in range(n_axles) if i not in fixed]
            fixed_sum = sum(fixed.values())
        else:
            free, fixed_sum = range(n_axles), 0
        # First the common case: every wheel and the body moving forward (one linear solve, Sherman-Morrison).
        # The operations of _solve_on_pieces / axle_stick_force on the forward pieces, inlined.
        hd = self.half_dt
        beta, hdamp, T, vs, r, Xw, kw, wb = self.beta, self.hdamp, self.T, self.vs, self.r, self.Xw, self.kw, self.wb
        sum_nd = sum_inv = 0.0
        lin = []
        for i in free:
            b, h, t, rr = beta[i], hdamp[i], T[i], r[i]
            n = b * t - h * t + hd * (vs[i] + rr * (Xw[i] - wb[i]))
            d = b + h + hd * rr * kw[i]
            sum_nd += n / d
            sum_inv += 1.0 / d
            lin.append((n, d))
        v_end = (self.Xv - self.vb + self.kv * (sum_nd + fixed_sum)) / (1.0 + self.kv * hd * sum_inv)
        if v_end > 0.0:
            forces = [0.0] * n_axles
            if fixed:
                for i, f in fixed.items():
                    forces[i] = f
            moving = True
            for i, (n, d) in zip(free, lin):
                f = (n - hd * v_end) / d
                if not Xw[i] - kw[i] * f > wb[i]:
                    moving = False
                    break
                forces[i] = f
            if moving and self.Xv + self.kv * sum(forces) > self.vb:
                return forces, v_end
        return self._solve_general(free, fixed or {}, fixed_sum)

    def _solve_on_pieces(self, free, fixed_sum, pieces, X) -> float:
        """v' = X + kv (sum of forces) with each free axle on its given wheel piece (Sherman-Morrison)."""
        hd = self.half_dt
        sum_nd = sum_inv = 0.0
        for i, (A, B) in zip(free, pieces):
            n, d = self._linear(i, A, B)
            sum_nd += n / d
            sum_inv += 1.0 / d
        return (X + self.kv * (sum_nd + fixed_sum)) / (1.0 + self.kv * hd * sum_inv)

    def _forces(self, free, fixed, v_end) -> list[float]:
        forces = [0.0] * self.n
        for i, f in fixed.items():
            forces[i] = f
        for i in free:
            forces[i] = self.axle_stick_force(i, v_end)
        return forces

    def _body_residual(self, v_end: float, free, fixed) -> float:
        forces = self._forces(free, fixed, v_end)
        return v_end - _coulomb(self.Xv + self.kv * sum(forces), self.vb)

    def _solve_general(self, free, fixed, fixed_sum) -> tuple[list[float], float]:
        # h(v') = v' - Coulomb(Xv + kv sum T'(v'), vb) is strictly increasing: its root is unique.
        h0 = self._body_residual(0.0, free, fixed)
        if h0 == 0.0:
            return self._forces(free, fixed, 0.0), 0.0
        X = self.Xv - self.vb if h0 < 0.0 else self.Xv + self.vb  # body piece: moving forward / backward
        v_end = 0.0
        for _ in range(20):  # active set: the pieces at the guess, solve, until the pieces stay put
            pieces = [self._piece(i, self.axle_stick_force(i, v_end)) for i in free]
            nxt = self._solve_on_pieces(free, fixed_sum, pieces, X)
            if nxt == v_end or (nxt > 0.0) != (h0 < 0.0):
                break
            same = pieces == [self._piece(i, self.axle_stick_force(i, nxt)) for i in free]
            v_end = nxt
            if same:
                return self._forces(free, fixed, v_end), v_end
        # Backup: bisection on the monotone h (never needed in the tests; kept so no input can fail).
        lo, hi = (0.0, 1.0) if h0 < 0.0 else (-1.0, 0.0)
        while self._body_residual(hi, free, fixed) < 0.0:
            hi = 2.0 * hi + 1.0
        while self._body_residual(lo, free, fixed) > 0.0:
            lo = 2.0 * lo - 1.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            if self._body_residual(mid, free, fixed) < 0.0:
                lo = mid
            else:
                hi = mid
        v_end = 0.5 * (lo + hi)
        return self._forces(free, fixed, v_end), v_end

    def end_state(self, forces: Sequence[float], v_end: float) -> tuple[tuple[float, ...], float, list[float]]:
        """(wheel speeds, vehicle impulse, wheel impulses) for the solved end forces and body speed."""
        ws, impulses = [], []
        for i, f in enumerate(forces):
            x = self.Xw[i] - self.kw[i] * f
            w = _coulomb(x, self.wb[i])
            ws.append(w)
            impulses.append(self.inertia[i] * (x - w))
        x_body = self.Xv + self.kv * sum(forces)
        return tuple(ws), self.body_mass * (x_body - v_end), impulses

    def coulomb_slip(self, i: int, force: float, v_end: float) -> float:
        """Slip of a Coulomb-sliding axle over the step with end force `force` = +-T0 [m] (what (7c) leaves)."""
        sign = 1.0 if force > 0.0 else -1.0
        return sign * max(0.0, -sign * self._residual(i, force, v_end))


# Lowest wheel load kept under load transfer, as a share of the static load: a wheel cannot pull with a
# negative load, and T0 must stay > 0 for the grip law.
MIN_LOAD_SHARE = 0.01
# Onsets closer than this fraction of a step are one instant (identical axles reach T0 together).
SIMULTANEOUS = 1e-12


def load_shares(load_transfer: Sequence[float] | None, forces: Sequence[float]) -> list[float]:
    """Q_i / Q = 1 + c_i sum_j 2 T_j / Q for the forces T_j [N]; `load_transfer` holds c_i / Q [1/N]."""
    if load_transfer is None:
        return [1.0] * len(forces)
    effort = 2.0 * sum(forces)
    return [max(MIN_LOAD_SHARE, 1.0 + k * effort) for k in load_transfer]


def _limits(grips, load_transfer, forces) -> list[float]:
    """|T_i| <= T0_i Q_i/Q: the adhesion limit of every axle for the given forces [N]."""
    if load_transfer is None:
        return [g[0] for g in grips]
    return [g[0] * q for g, q in zip(grips, load_shares(load_transfer, forces))]


def _limit_gap_rate(rates: _StepRates, i: int, grips, load_transfer, fixed) -> float:
    """d/dt of |T_i| - limit_i at the start of the step [N/s]: from (7c) in adhesion, beta T_j' = vs_j -
    alpha_j |r_j omega_j + v| T_j for every adhering axle (the rate at which the sub-step's end force leaves
    T_j as its length goes to 0); Coulomb-sliding axles hold their force."""
    rates_T = [0.0 if j in fixed else (vs - alpha * abs(r0) * T) / beta
               for j, (vs, alpha, r0, T, beta) in enumerate(zip(rates.vs, rates.alpha, rates.roll0, rates.T,
                                                                  rates.beta))]
    T_i = rates.T[i]
    rate = rates_T[i] if T_i > 0.0 else -rates_T[i] if T_i < 0.0 else abs(rates_T[i])
    if load_transfer is not None:
        share = 1.0 + load_transfer[i] * 2.0 * sum(rates.T)
        if share > MIN_LOAD_SHARE:
            rate -= grips[i][0] * load_transfer[i] * 2.0 * sum(rates_T)
    return rate


def _onset_fraction(rates: _StepRates, dt: float, i: int, grips, load_transfer, fixed, f_full: float):
    """Fraction of the step of length dt at which axle i's stick force reaches its limit, given
    f_full = |T_i'| - limit_i > 0 of the whole step.  Returns (fraction, the sub-step there, its end forces,
    its end body speed): the caller continues from that very sub-step.

    The gap g(s) = |T_i'(s dt)| - limit_i is smooth and nearly quadratic in s: the quadratic through g(0),
    g'(0) (from (7c), `_limit_gap_rate`) and g(1) gives the first guess (as solver._moving_onset_time does for
    one axle), one or two Newton steps on that model's slope polish it (each an exact sub-step solve).  Illinois
    regula falsi on the bracket so far takes over whenever the model does not converge (kinks: a wheel or the
    body reaching a Coulomb bound inside the step).  Converged means |g| < 1e-11 T0_i.
    """
    def g(frac: float):
        sub = rates.at(frac * dt)
        forces, v_end = sub.solve(fixed)
        return abs(forces[i]) - _limits(grips, load_transfer, forces)[i], (sub, forces, v_end)

    limit = grips[i][0]
    tol = 1e-11 * limit
    a, fa = 0.0, abs(rates.T[i]) - _limits(grips, load_transfer, rates.T)[i]  # < 0
    b, fb = 1.0, f_full  # > 0
    slope = dt * _limit_gap_rate(rates, i, grips, load_transfer, fixed)
    curv = fb - fa - slope
    disc = slope * slope - 4.0 * curv * fa
    if disc >= 0.0 and math.isfinite(disc):
        q = -0.5 * (slope + math.copysign(math.sqrt(disc), slope))
        roots = [x for x in ((q / curv) if curv != 0.0 else math.inf, (fa / q) if q != 0.0 else math.inf)
                 if 0.0 < x < 1.0]
        s = roots[0] if roots else -1.0
        for _ in range(3):
            if not a < s < b:
                break
            fs, at_s = g(s)
            if abs(fs) < tol or fs == 0.0:
                return s, at_s
            if fs < 0.0:
                a, fa = s, fs
            else:
                b, fb = s, fs
            s -= fs / (slope + 2.0 * curv * s)  # Newton on the model's slope
    return illinois(g, a, fa, b, fb, tol, 100)


def vehicle_step(vehicle: Vehicle, state: VehicleState, torques: Sequence[float],
                 grips: Sequence[tuple[float, float]], dt: float,
                 load_transfer: Sequence[float] | None = None) -> tuple[VehicleState, VehicleStepResult]:
    """Advance the whole vehicle by one physics step dt [s] under the mean axle torques over the step [N·m],
    with the grip (T0_i, T01_i) [N] under each axle at its static load.  A pure function of its arguments.

    Load transfer (`load_transfer` = c_i / Q [1/N] per axle, or None) is solved in the step: the limit of
    axle i is T0_i Q_i/Q with the loads of the very forces being tested, so an onset is located where
    |T_i| = T0_i Q_i(T)/Q holds, and the jump goes to T01_i Q_i/Q at that instant.

    Guarantees per axle, as for the single axle (`solver.step`): v_ss == 0.0 exactly while adhering,
    |T_i| <= T0_i, slips of falling friction are impulses T0 -> T01 with slip beta (T0 - T01), friction power
    T_i v_ss,i >= 0; the body momentum balance holds to round-off (the contact forces cancel exactly).
    """
    n = vehicle.n_axles
    slip = [0.0] * n
    events = [0] * n
    first = [-1.0] * n
    wheel_imp = [0.0] * n
    veh_imp = 0.0
    fixed: dict[int, float] = {}  # Coulomb-sliding axles (T01 == T0) and their force for the rest of the step
    done = 0.0
    for _ in range(1000 * n):  # each pass finishes the step or ends at one axle's onset
        remaining = dt - done
        rates = _StepRates(vehicle, state, torques)
        sub = rates.at(remaining)
        forces, v_end = sub.solve(fixed)
        limits = _limits(grips, load_transfer, forces)
        over = [i for i in range(n) if i not in fixed and abs(forces[i]) > limits[i]]
        if not over:
            ws, pv, pw = sub.end_state(forces, v_end)
            for i, f in fixed.items():
                slip[i] += sub.coulomb_slip(i, f, v_end)
            state = VehicleState(v_end, ws, tuple(forces))
            veh_imp += pv
            wheel_imp = [a + b for a, b in zip(wheel_imp, pw)]
            break
        # The earliest onset among the axles whose stick force passes their limit; axles that reach their
        # limit at the same instant (identical axles, to round-off) jump together, as symmetry demands.
        start_limits = _limits(grips, load_transfer, state.tangential_force)
        at_limit = [i for i in over if abs(state.tangential_force[i]) >= start_limits[i]]
        part = None
        if at_limit:
            jumping, frac = at_limit, 0.0
        else:
            found = {i: _onset_fraction(rates, remaining, i, grips, load_transfer, fixed,
                                        abs(forces[i]) - limits[i]) for i in over}
            frac = min(f for f, _ in found.values())
            jumping = [i for i, (f, _) in found.items() if f - frac <= SIMULTANEOUS]
            part = next(at for f, at in found.values() if f == frac)  # the sub-step of length frac * remaining
        signs = {k: 1.0 if forces[k] > 0.0 else -1.0 for k in jumping}
        if frac > 0.0:
            part, f_part, v_part = part
            f_part = list(f_part)
            shares = load_shares(load_transfer, f_part)
            for k in jumping:
                f_part[k] = signs[k] * grips[k][0] * shares[k]
            ws, pv, pw = part.end_state(f_part, v_part)
            for i, f in fixed.items():
                slip[i] += part.coulomb_slip(i, f, v_part)
            state = VehicleState(v_part, ws, tuple(f_part))
            veh_imp += pv
            wheel_imp = [a + b for a, b in zip(wheel_imp, pw)]
        shares = load_shares(load_transfer, state.tangential_force)
        forces_now = list(state.tangential_force)
        for k in jumping:
            t0, t01 = grips[k][0] * shares[k], grips[k][1] * shares[k]
            sign = signs[k]
            if not (frac == 0.0 and t01 >= t0):  # a Coulomb slide going on from the last step is no new event
                events[k] += 1
                if first[k] < 0.0:
                    first[k] = (done + frac * remaining) / dt
            if t01 < t0:
                # The exact impulse: the spring releases from T0 to T01 while the contact slips beta (T0 - T01).
                forces_now[k], jump = release(sign, t0, t01, vehicle.axles[k].params.creep_beta)
                slip[k] += jump
            else:
                forces_now[k] = sign * t0
                fixed[k] = sign * t0
        done += frac * remaining
        state = VehicleState(state.vehicle_speed, state.wheel_speed, tuple(forces_now))
        if done >= dt:
            break
    else:
        raise RuntimeError(f"vehicle step did not finish in dt = {dt!r} s from {state!r}")
    return state, VehicleStepResult(tuple(slip), tuple(wheel_imp), veh_imp, tuple(events), tuple(first))


# --- the closed-form step when every axle adheres (the fast path of `plant.Plant`) ------------------------------

def stick_constants(vehicle: Vehicle, dt: float):
    """What `stick_step` needs of the vehicle for steps of length dt [s]: per axle (beta, r, J, r/J, 2r,
    dt/2 alpha, kw = dt r/J, dt/2 r kw, M_opr, M_opr + 0, wheel bound at zero torque), and for the body
    (M_v, A, B, C, dt, dt/2, dt/M_v).  Each constant is the very product `_CoupledStep` forms, so the bits agree."""
    half_dt = 0.5 * dt
    axles = []
    for beta, rr, J, alpha, m_opr in zip(*vehicle.axle_constants):
        kw = dt * rr / J
        resist0 = m_opr + 0.0
        axles.append((beta, rr, J, rr / J, 2.0 * rr, half_dt * alpha, kw, half_dt * rr * kw, m_opr, resist0,
                      dt * resist0 / J))
    a, b, c = vehicle.resistance_coefficients
    return tuple(axles), (vehicle.body_mass, a, b, c, dt, half_dt, dt / vehicle.body_mass)


def stick_step(constants, state: VehicleState, torques: Sequence[float], grips, load_transfer):
    """One step of length dt in closed form when every axle adheres within its limit and every wheel and the
    body keep moving forward: (v', omega', T', wheel impulses, body impulse), or None when that is not so.

    `constants` = (axles, body) from `stick_constants`; grips (T0_i, T01_i) at static load [N]; `load_transfer` c_i/Q or
    None.  The operations are exactly those of `_StepRates`/`_CoupledStep.solve`/`end_state` for that case, in
    the same order, so the result is `vehicle_step`'s to the bit (tests/test_vehicle.py holds it).
    """
    axles, body = constants
    M_v, a, b, c, dt, half_dt, kv = body
    v, ws, Ts = state
    s_v = abs(v)
    F = a + s_v * (b + s_v * c)
    sum_T = sum(Ts)
    body_rate = (2.0 * sum_T - F) / M_v
    X = (v + dt * sum_T / M_v) - dt * F / M_v
    sum_nd = sum_inv = 0.0
    lin = []
    for (beta, rr, J, r_J, two_r, hd_alpha, kw, c_d, m_opr, resist0, wb0), w, T, M in zip(axles, ws, Ts, torques):
        drive = M if M > 0.0 else 0.0
        if M < 0.0:
            resist = m_opr + -M
            wb = dt * resist / J
        else:
            resist, wb = resist0, wb0
        rw = rr * w
        h = hd_alpha * abs(rw + v + half_dt * (r_J * (drive - resist - two_r * T) + body_rate))
        Xw = w + dt * (drive - rr * T) / J
        n = beta * T - h * T + half_dt * ((rw - v) + rr * (Xw - wb))
        d = beta + h + c_d
        sum_nd += n / d
        sum_inv += 1.0 / d
        lin.append((n, d, Xw, kw, wb, J))
    v_end = (X + kv * sum_nd) / (1.0 + kv * half_dt * sum_inv)
    if not v_end > 0.0:
        return None
    forces, speeds, impulses = [], [], []
    for n, d, Xw, kw, wb, J in lin:
        f = (n - half_dt * v_end) / d
        x = Xw - kw * f
        if not x > wb:
            return None
        forces.append(f)
        speeds.append(x - wb)
        impulses.append(J * (x - (x - wb)))
    if load_transfer is None:
        for f, (t0, _) in zip(forces, grips):
            if not -t0 <= f <= t0:
                return None
    else:
        for f, (t0, _), q in zip(forces, grips, load_shares(load_transfer, forces)):
            t0 = t0 * q
            if not -t0 <= f <= t0:
                return None
    x_body = (v + dt * sum_T / M_v) + kv * sum(forces)
    if not x_body > dt * F / M_v:
        return None
    return v_end, tuple(speeds), tuple(forces), impulses, M_v * (x_body - v_end)


# --- the scenario key `vehicle` ---------------------------------------------------------------------------------

_VEHICLE_KEYS = {"mass", "axles", "load_transfer"}
_AXLE_KEYS = {"position", "contact"}  # besides per-axle model parameters; `contact`: contact.contact_for_vehicle
# Sum of the load-transfer coefficients that counts as zero (they come from h/b ratios written with a few digits).
LOAD_TRANSFER_TOLERANCE = 1e-9


def vehicle_from_mapping(doc, params: ModelParams, source: str) -> Vehicle:
    """The scenario key `vehicle: {mass, axles: [{position, <model parameter overrides>}, ...], load_transfer}`.

    `params` is the parameter file's model (per drive axle, as in the paper); each axle may override any of its
    fields.  Default body mass: number of axles x `mass`.  Errors are ScenarioErrors naming the field.
    """
    from ..errors import ParameterError, ScenarioError
    from .params import FIELD_NAMES
    from .parsing import as_float

    if doc is None:
        return Vehicle.single(params)
    if not isinstance(doc, dict):
        raise ScenarioError(source, "vehicle", f"must be a mapping, got {doc!r}")
    unknown = sorted(set(doc) - _VEHICLE_KEYS)
    if unknown:
        raise ScenarioError(source, f"vehicle.{unknown[0]}", f"is not a vehicle key (known: {', '.join(sorted(_VEHICLE_KEYS))})")
    rows = doc.get("axles", [{}])
    if not isinstance(rows, list) or not rows:
        raise ScenarioError(source, "vehicle.axles", f"must be a non-empty list of axles, got {rows!r}")
    n = len(rows)
    coeffs = doc.get("load_transfer", [0.0] * n)
    if not isinstance(coeffs, list) or len(coeffs) != n:
        raise ScenarioError(source, "vehicle.load_transfer", f"must be a list of {n} coefficients (one per axle), got {coeffs!r}")
    try:
        coeffs = [as_float(f"vehicle.load_transfer[{i}]", c) for i, c in enumerate(coeffs)]
    except ParameterError as err:
        raise ScenarioError(source, err.field, f"must be a number, got {err.value!r}") from None
    if any(not math.isfinite(c) for c in coeffs):
        raise ScenarioError(source, "vehicle.load_transfer", f"must be finite, got {coeffs!r}")
    if abs(sum(coeffs)) > LOAD_TRANSFER_TOLERANCE * max(1.0, max(abs(c) for c in coeffs)):
        raise ScenarioError(source, "vehicle.load_transfer", f"must sum to 0 (load moves between axles, the total stays), got sum {sum(coeffs)!r}")
    axles = []
    previous = -math.inf
    for i, row in enumerate(rows):
        where = f"vehicle.axles[{i}]"
        if row is None:
            row = {}
        if not isinstance(row, dict):
            raise ScenarioError(source, where, f"must be a mapping, got {row!r}")
        bad = sorted(set(row) - _AXLE_KEYS - set(FIELD_NAMES))
        if bad:
            raise ScenarioError(source, f"{where}.{bad[0]}", "is neither `position` nor a model parameter")
        try:
            position = as_float(f"{where}.position", row.get("position", 0.0 if i == 0 else None))
        except ParameterError as err:
            raise ScenarioError(source, f"{where}.position", f"must be a number, got {err.value!r}") from None
        if not math.isfinite(position) or position < 0.0:
            raise ScenarioError(source, f"{where}.position", f"must be >= 0 m behind the leading axle, got {position!r}")
        if position < previous:
            raise ScenarioError(source, f"{where}.position", f"axles go front to back: {position!r} m is ahead of the axle before ({previous!r} m)")
        previous = position
        overrides = {k: v for k, v in row.items() if k not in _AXLE_KEYS}
        try:
            axle_params = params.replace(**overrides) if overrides else params
        except ParameterError as err:
            raise ScenarioError(source, f"{where}.{err.field}", f"{err.reason}, got {err.value!r}") from None
        axles.append(Wheelset(axle_params, position, coeffs[i]))
    mass = doc.get("mass", n * params.mass)
    try:
        mass = as_float("vehicle.mass", mass)
    except ParameterError:
        raise ScenarioError(source, "vehicle.mass", f"must be a number of kg, got {mass!r}") from None
    if not math.isfinite(mass) or mass <= 0.0:
        raise ScenarioError(source, "vehicle.mass", f"must be a positive number of kg, got {mass!r}")
    return Vehicle(mass, tuple(axles))


def vehicle_as_dict(vehicle: Vehicle) -> dict:
    """The vehicle for provenance: body mass, and per axle its position, load transfer and parameters."""
    return {"mass": vehicle.body_mass,
            "axles": [{"position": a.position, "load_transfer": a.load_transfer, "params": a.params.as_dict()}
                      for a in vehicle.axles]}
