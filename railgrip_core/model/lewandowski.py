"""The paper's contact law (Lewandowski et al. 2022): elastic creep in series with unstable friction.

    beta T' + alpha (r omega + v) T + v_ss = r omega - v,    T in Gamma(v_ss)          (7c), (5a)
    phi(v_ss) = sign(v_ss) [T0 - (T0 - T01)(1 - exp(-|v_ss| / v0s))]                  (5b)

This module holds the law's functions (phi, its inverse, the set-valued Gamma, the quasi-static characteristic
T(v_s) of Fig. 1; scalars or numpy arrays, forces per wheel [N], velocities [m/s]) and `Lewandowski`, the law
behind the contract of `contact.ContactLaw`.  Its step is the nonsmooth stepper of `vehicle.py` (pure Python)
and `stick_loop.py` (its compiled twin); what that step needs of the law each step is small and lives here:

* the grip (T0, T01) per axle at static load (`grip`), which the track and load transfer scale;
* the admissibility of stick, |T'| <= T0 (the inclusion T in Gamma(0) = [-T0, T0]);
* the slip when stick is no longer admissible: with falling friction an impulse, T jumps from |T| to T01 while
  the contact slips beta (|T| - T01) in zero time (`release`; docs/model.md "The method"); with Coulomb
  friction (T01 = T0) a slide at T0.

phi's decay velocity v0s does not enter the step: the slip is the dt -> 0 limit of the implicit slip, which
leaves only T0, T01 and beta (docs/model.md).

References: Lewandowski et al. 2022, eqs. (5a), (5b), (7c), (8), (9).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .contact import ContactLaw
from .params import GRIP_FIELDS, MUTABLE_FIELDS, ModelParams
from .solver import release  # noqa: F401  (the law's impulsive slip, kept here by name too)

#: the grip constants of the law (ModelParams fields: the paper's), and those a run may change while it goes
#: (a wet patch)
PARAMETERS: tuple[str, ...] = GRIP_FIELDS
MUTABLE: frozenset[str] = MUTABLE_FIELDS


def phi(v_ss, adhesion_force: float, sliding_force: float, decay_velocity: float):
    """Unstable friction phi(v_ss) [N], eq. (5b): falls from T0 at v_ss -> 0+ to T01 as |v_ss| -> inf.

    phi(0) = 0 (sign(0) = 0); at v_ss = 0 the law is the set Gamma(0) = [-T0, T0], see `gamma`.
    """
    v = np.asarray(v_ss, dtype=float)
    magnitude = adhesion_force - (adhesion_force - sliding_force) * (1.0 - np.exp(-np.abs(v) / decay_velocity))
    result = magnitude * np.sign(v)
    return float(result) if result.ndim == 0 else result


def phi_scalar(u: float, t0: float, t01: float, v0s: float) -> float:
    """phi for one non-negative slip velocity u [m/s]; the solver's hot path (no numpy overhead)."""
    return t01 + (t0 - t01) * math.exp(-u / v0s)


def phi_inverse(force, adhesion_force: float, sliding_force: float, decay_velocity: float):
    """phi^-1(T) [m/s] for T01 < |T| <= T0, eq. (9); phi^-1(+-T0) = 0.

    The inverse exists only for falling friction (T01 < T0) and only on (T01, T0]; outside it raises ValueError.
    """
    if not sliding_force < adhesion_force:
        raise ValueError(f"phi has no inverse for Coulomb friction (sliding_force == adhesion_force == {adhesion_force!r})")
    t = np.asarray(force, dtype=float)
    magnitude = np.abs(t)
    if np.any(magnitude <= sliding_force) or np.any(magnitude > adhesion_force):
        raise ValueError(f"phi^-1 needs {sliding_force!r} < |T| <= {adhesion_force!r}, got {force!r}")
    result = np.sign(t) * decay_velocity * np.log((adhesion_force - sliding_force) / (magnitude - sliding_force))
    return float(result) if result.ndim == 0 else result


def gamma(v_ss: float, adhesion_force: float, sliding_force: float, decay_velocity: float) -> tuple[float, float]:
    """Gamma(v_ss) of eq. (5a) as a closed interval (low, high) [N]: [-T0, T0] at 0, the point phi(v_ss) else."""
    if v_ss == 0.0:
        return (-adhesion_force, adhesion_force)
    value = phi(v_ss, adhesion_force, sliding_force, decay_velocity)
    return (value, value)


def quasi_static_force(slip_velocity, rolling_speed: float, p: "ModelParams"):
    """Steady-state grip force T [N] for a total slip velocity v_s = r*omega - v [m/s], Fig. 1's shape.

    With dT/dt = 0, eq. (7c) reads v_s = alpha*V*T + v_ss with V = r*omega + v [m/s] and T in Gamma(v_ss):
    the line T = v_s/(alpha*V) (creep, the tangent "a" of Fig. 1) up to T0 at v_s = alpha*V*T0, then the falling
    branch T = phi(v_ss) with v_ss = v_s - alpha*V*T.  The falling branch is solved by bisection on v_ss, unique
    while alpha*V*(T0 - T01)/v0s < 1 (it is, for every published parameter set).
    """
    t0, t01, v0s = p.adhesion_force, p.sliding_force, p.friction_decay_velocity
    compliance = p.creep_alpha * abs(rolling_speed)  # [m/(s·N)]
    vs = np.atleast_1d(np.asarray(slip_velocity, dtype=float))
    out = np.empty_like(vs)
    for i, s in enumerate(vs):
        mag, sign = abs(s), math.copysign(1.0, s)
        if compliance * t0 >= mag:
            out[i] = s / compliance if compliance > 0 else sign * t0 * (mag > 0)
            continue
        lo, hi = 0.0, mag  # residual r(u) = u + compliance*phi(u) - mag changes sign on [0, mag]
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid + compliance * phi_scalar(mid, t0, t01, v0s) - mag > 0.0:
                hi = mid
            else:
                lo = mid
        out[i] = sign * phi_scalar(0.5 * (lo + hi), t0, t01, v0s)
    return float(out[0]) if np.ndim(slip_velocity) == 0 else out


class Lewandowski(ContactLaw):
    """The paper's dynamic grip: T is a state, stick is the set Gamma(0) = [-T0, T0], slips are impulses."""

    name = "lewandowski"
    parameters = PARAMETERS
    mutable = MUTABLE

    def __init__(self):
        # The kernels of vehicle.py, bound once: the plant calls them at every physics step.
        from . import vehicle
        self.vehicle_step = vehicle.vehicle_step
        self.stick_constants = vehicle.stick_constants
        self.stick_step = vehicle.stick_step

    def grip(self, params: "ModelParams") -> tuple[float, float]:
        """(T0, T01) at the axle's static load [N]."""
        return (params.adhesion_force, params.sliding_force)

    def regrip(self, force: float, grip: Sequence[float], beta: float) -> tuple[float, float, int]:
        """An adhering axle whose new T0 is below |T| slips at once to the new T01 (an onset)."""
        t0, t01 = grip[0], grip[1]
        if abs(force) > t0:
            new, slip = release(1.0 if force > 0.0 else -1.0, abs(force), t01, beta)
            return new, slip, 1
        return force, 0.0, 0

    def quasi_static_force(self, slip_velocity, rolling_speed: float, params: "ModelParams"):
        return quasi_static_force(slip_velocity, rolling_speed, params)

    def compiled(self):
        """(run_sticking, slip_step) compiled by numba, or None (stick_loop.compiled)."""
        from . import stick_loop
        loop = stick_loop.compiled()
        return None if loop is None else (loop, stick_loop.compiled_slip_step())


class SingleAxleKernel(Lewandowski):
    """The same law on one axle through the single-axle stepper of `solver.py` (`_fast_stick`,
    `_general_step`): the N = 1 specialisation that reproduces `solver.Simulator` bit for bit.

    The coupled step of `vehicle.py` at N = 1 is the same method but eliminates the unknowns in another order
    (the body speed first, Sherman-Morrison, so that it stays O(N)); the single-axle step eliminates to one
    scalar equation in T'.  Both are exact algebra and differ by round-off, and their onset searches stop at
    different tolerances (1e-9 T0 against 1e-11 T0), so the two disagree by up to ~1e-4 N in T on the shipped
    scenarios.  Shipped bags of both layouts pin both orders, so no single arithmetic can serve both: a
    single-axle run keeps this kernel (tests/test_contact.py holds it against `Simulator` bit for bit and
    against the coupled step to round-off).  Its compiled loop is `single_axle_loop.run_single_axle`.
    """

    def __init__(self):  # not Lewandowski's: its kernels are the coupled step's, these methods solver.py's
        self._params: dict = {}

    def _axle(self, vehicle, grips):
        """The axle's ModelParams with the body mass and the grip under it now (cached per grip)."""
        if vehicle.n_axles != 1:
            raise ValueError(f"the single-axle kernel takes one axle, got {vehicle.n_axles}")
        t0, t01 = grips[0]
        key = (id(vehicle), t0, t01)  # the vehicle is kept in the entry, so its id is not reused while cached
        found = self._params.get(key)
        if found is None:
            found = self._params[key] = (vehicle, vehicle.axles[0].params.replace(
                mass=vehicle.body_mass, adhesion_force=t0, sliding_force=t01))
        return found[1]

    def vehicle_step(self, vehicle, state, torques, grips, dt, load_transfer):
        from . import solver, vehicle as kinds
        (v, w, T), res = solver._general_step(solver.State(state.vehicle_speed, state.wheel_speed[0],
                                                           state.tangential_force[0]),
                                              torques[0], self._axle(vehicle, grips), dt)
        return (kinds.VehicleState(v, (w,), (T,)),
                kinds.VehicleStepResult((res.slip_distance,), (res.wheel_impulse,), res.vehicle_impulse,
                                        (res.events,), (res.first_event_fraction,)))

    def stick_constants(self, vehicle, dt: float):
        """The compiled loop's (axles, body) rows (`single_axle_loop`: the axle's parameters with the body mass,
        then `solver._fast_constants` but r, beta, T0; (dt,)), carrying the vehicle and dt for `stick_step`."""
        p = self._axle(vehicle, (self.grip(vehicle.axles[0].params),))
        from . import solver
        fast = solver._fast_constants(p, dt)
        row = (p.wheel_radius, p.inertia, p.mass, p.creep_beta, p.creep_alpha, p.resistance_torque,
               p.resistance_force, p.resistance_force_per_speed, p.resistance_force_per_speed_squared,
               *(getattr(fast, name) for name in fast._fields if name not in ("r", "beta", "t0")))
        return _SingleAxleConstants((row,), (dt,), vehicle, dt)

    def stick_step(self, constants, state, torques, grips, load_transfer):
        from . import solver
        vehicle, dt = constants.vehicle, constants.dt
        p = self._axle(vehicle, grips)
        torque = torques[0]
        done = solver._fast_stick(solver.State(state.vehicle_speed, state.wheel_speed[0], state.tangential_force[0]),
                                  torque, p, dt)
        if done is None:
            return None
        v, w, T = done
        return (v, (w,), (T,), [dt * (p.resistance_torque + max(-torque, 0.0))],
                dt * solver.resistance_force(p, state.vehicle_speed))

    def compiled(self):
        """(single_axle_loop.run_single_axle, None) compiled by numba, or None without numba.  No compiled
        slipping step: the loop takes the common slipping steps itself, `vehicle_step` the rest in Python."""
        from . import single_axle_loop
        loop = single_axle_loop.compiled()
        return None if loop is None else (loop, None)


class _SingleAxleConstants(tuple):
    """`SingleAxleKernel.stick_constants`: the pair (axles, body) the Plant hands to the compiled loop, with the
    vehicle and dt [s] that the Python closed form (`solver._fast_stick`) takes."""

    def __new__(cls, axles, body, vehicle, dt: float):
        self = super().__new__(cls, (axles, body))
        self.vehicle, self.dt = vehicle, dt
        return self

    def __reduce__(self):  # a copy of the plant (the node's warm-up) or a pickle
        return (type(self), (self[0], self[1], self.vehicle, self.dt))
