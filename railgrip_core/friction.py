"""The friction law of the dynamic grip model: phi, its inverse, the set-valued Gamma, and the quasi-static
characteristic T(v_s) of Fig. 1.

All functions take scalars or numpy arrays.  Forces are per wheel [N], velocities [m/s].

References: Lewandowski et al. 2022, eqs. (5a), (5b), (7c), (8), (9).
"""

from __future__ import annotations

import math

import numpy as np

from .params import ModelParams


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


def quasi_static_force(slip_velocity, rolling_speed: float, p: ModelParams):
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
