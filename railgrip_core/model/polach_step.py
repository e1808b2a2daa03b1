"""The whole vehicle's step under Polach's law: TR-BDF2 (L-stable, second order) with implicit Coulomb elements.

The model (docs/contact_models.md, "The step under Polach"):

    M_v v'   = sum_i 2 F_i - R(v)                 body; R = A + B|v| + C v^2, a Coulomb element of that magnitude
    J_i w_i' = M_i - 2 r_i F_i - M_opr,i           axle i; brake (M_i < 0) and M_opr a Coulomb element
    F_i      = F(r_i w_i - v, v; Q_i)              Polach's law (algebraic, `polach_rates.creep_force_rates`)

F is algebraic in the creep s = w / v and dF/domega ~ r kalker_slope / v is stiff at low speed, so the method is
implicit and L-stable: TR-BDF2 as the ESDIRK tableau (gamma = 2 - sqrt 2, d = gamma/2, w = sqrt(2)/4)

    stage 2 (trapezoidal over gamma h):  x_g   = x_n + h d (f_n + f_g)
    stage 3 (BDF2 to the step's end):    x_n+1 = x_n + h (w f_n + w f_g + d f_n+1)

where f is the smooth part (drive, contact forces).  The Coulomb elements (`solver._coulomb`, the ones the
paper's model uses) take, in each implicit stage, the impulse over that stage's interval from its start x_n:
bound gamma h |R| in stage 2, h |R| in stage 3 (exact while the element slides: its force is constant in
direction, and R's magnitude is the stages' quadrature w R_n + w R_g + d R_n+1, R_n+1 at v extrapolated from
v_n, v_g).  They hold a wheel or the body at rest, never drive it.

Each implicit stage is x = xhat + h d f(x) projected by the Coulomb elements: semismooth Newton on (omega_i, v),
whose Jacobian is diagonal plus one row and column through v (an arrowhead), solved in O(N) by eliminating the
wheels (the Schur complement on v, as `vehicle._CoupledStep` does for the paper's law).  Where Newton cycles
between the pieces of a Coulomb element (near rest, with a wheel or the body about to stop or start), the stage
is solved by nested bisection instead (`_stage_bracketed`: monotone residuals, brackets from the force bound).  Load transfer (Q_i from
the forces) is a fixed-point loop around each stage solve: c_i is small, so it contracts in two or three passes.

What the step returns (`vehicle.VehicleStepResult`): slip_distance = the stages' quadrature of w over the step
(so slip_velocity = w, averaged per sample), slipping = 1 while the end state is beyond the peak of the
creep-force curve (falling branch), events = onsets onto the falling branch, with their instant interpolated
on the peak indicator dF/dw (= d|F|/d|w|, F being odd in w).

References: Bank et al. 1985 and Hosea & Shampine 1996 (TR-BDF2 as an L-stable ESDIRK); Polach 2005.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from .polach_rates import creep_force_rates, falling
from .solver import _coulomb
from .vehicle import Vehicle, VehicleState, VehicleStepResult, load_shares

GAMMA = 2.0 - math.sqrt(2.0)  #: TR-BDF2's intermediate point, as a fraction of the step
D = GAMMA / 2.0  #: its diagonal coefficient (1 - 1/sqrt 2)
W = math.sqrt(2.0) / 4.0  #: its first two weights (the third is D)
#: Newton stops when no unknown changes by more than this many [m/s] (wheel rim speed r*omega, or v)
NEWTON_TOLERANCE = 1e-12
MAX_NEWTON = 60
MAX_LOAD_PASSES = 50


class _Axles:
    """The per-axle constants the stages read: r [m], J [kg·m²], M_opr [N·m] and the law's constants."""

    __slots__ = ("n", "r", "J", "m_opr", "law", "vmin")

    def __init__(self, vehicle: Vehicle, constants: Sequence[Any], min_speed: float):
        ps = [a.params for a in vehicle.axles]
        self.n = len(ps)
        self.r = [p.wheel_radius for p in ps]
        self.J = [p.inertia for p in ps]
        self.m_opr = [p.resistance_torque for p in ps]
        self.law = [(c.friction_decay, c.adhesion_reduction, c.slip_reduction, c.kappa) for c in constants]
        self.vmin = min_speed

    def forces(self, ws, v, bounds):
        """[(F, dF/dw, dF/dv)] per axle at wheel speeds ws [rad/s], body speed v [m/s], grips `bounds`."""
        vmin = self.vmin
        return [creep_force_rates(rr * w - v, v, p0, pinf, decay, ka, ks, kappa, vmin)
                for rr, w, (p0, pinf), (decay, ka, ks, kappa) in zip(self.r, ws, bounds, self.law)]


def _scaled(grips, shares):
    return [(p0 * q, pinf * q) for (p0, pinf), q in zip(grips, shares)]


def _stage(ax: _Axles, w_hat, k, w_bound, v_hat, c_v, v_bound, bounds, ws, v):
    """Solve omega_i = Coulomb(w_hat_i - k_i F_i, w_bound_i), v = Coulomb(v_hat + c_v sum F_i, v_bound) for the
    grips `bounds`, from the guess (ws, v).  Semismooth Newton: the Coulomb element's slope is 1 while it slides
    and 0 while it holds; the arrowhead Jacobian is eliminated onto v.  Returns (ws, v, [F_i])."""
    n = ax.n
    r = ax.r
    ws = list(ws)
    for _ in range(MAX_NEWTON):
        rates = ax.forces(ws, v, bounds)
        sum_f = 0.0
        for F, _, _ in rates:
            sum_f += F
        z_v = v_hat + c_v * sum_f
        act_v = 1.0 if abs(z_v) > v_bound else 0.0
        g_v = v - _coulomb(z_v, v_bound)
        # Row i: g_i = omega_i - Coulomb(z_i), z_i = w_hat_i - k_i F_i(r omega_i - v, v)
        schur = 1.0  # dg_v/dv after eliminating the wheels
        rhs = -g_v
        elim = []
        for i in range(n):
            F, Fw, Fv = rates[i]
            z = w_hat[i] - k[i] * F
            act = 1.0 if abs(z) > w_bound[i] else 0.0
            g = ws[i] - _coulomb(z, w_bound[i])
            dF_domega = r[i] * Fw
            dF_dv = Fv - Fw
            a_ii = 1.0 + act * k[i] * dF_domega  # dg_i/domega_i
            a_iv = act * k[i] * dF_dv  # dg_i/dv
            a_vi = -act_v * c_v * dF_domega  # dg_v/domega_i
            schur -= act_v * c_v * dF_dv
            # omega step: d_i = (-g_i - a_iv dv) / a_ii; substitute into the v row
            schur -= a_vi * a_iv / a_ii
            rhs -= a_vi * (-g) / a_ii
            elim.append((g, a_ii, a_iv))
        dv = rhs / schur
        step = abs(dv)
        v += dv
        for i, (g, a_ii, a_iv) in enumerate(elim):
            d = (-g - a_iv * dv) / a_ii
            ws[i] += d
            step = max(step, abs(r[i] * d))
        if step <= NEWTON_TOLERANCE * (1.0 + abs(v)):
            break
    else:  # Newton cycles between the pieces of the Coulomb elements (near rest): the bracketing solve
        return _stage_bracketed(ax, w_hat, k, w_bound, v_hat, c_v, v_bound, bounds)
    # The unknowns' end values are the Coulomb projections at the converged forces (exact zeros while held).
    rates = ax.forces(ws, v, bounds)
    forces = [F for F, _, _ in rates]
    v_end = _coulomb(v_hat + c_v * sum(forces), v_bound)
    ws_end = [_coulomb(w_hat[i] - k[i] * forces[i], w_bound[i]) for i in range(n)]
    if ws_end != ws or v_end != v:  # a held element's exact zero: one more evaluation at it
        rates = ax.forces(ws_end, v_end, bounds)
        forces = [F for F, _, _ in rates]
    return ws_end, v_end, forces, rates


#: |F| <= (2 P / pi)(1/2 + pi/2) < 1.32 P for any k_A, k_S: the bracket of the bracketing solve [-]
FORCE_BOUND = 1.0 / math.pi + 1.0
BISECTIONS = 200


def _bisect(g, lo: float, hi: float) -> float:
    """The root of the non-decreasing g on [lo, hi] with g(lo) <= 0 <= g(hi), to the last bit or 1e-15 relative."""
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi or hi - lo <= 1e-15 * (1.0 + abs(mid)):
            break
        if g(mid) > 0.0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def _stage_bracketed(ax: _Axles, w_hat, k, w_bound, v_hat, c_v, v_bound, bounds):
    """The stage of `_stage` by nested bisection, the fallback when its Newton does not converge.

    For a body speed v each wheel's residual omega - Coulomb(w_hat - k F(r omega - v, v)) is increasing in omega
    (F rises with omega on the rising branch; on the falling branch k r |dF/dw| << 1 at the step lengths used),
    and its root lies in Coulomb(w_hat -+ k F_max); the body's residual v - Coulomb(v_hat + c sum F_i) is then
    increasing in v (the forces fall as v rises), bracketed the same way.  F_max = FORCE_BOUND * P0."""
    r, n = ax.r, ax.n
    f_max = [FORCE_BOUND * max(p0, pinf) for p0, pinf in bounds]
    decay_ka_ks_kappa, vmin = ax.law, ax.vmin

    def force(i: int, w: float, v: float) -> float:
        p0, pinf = bounds[i]
        decay, ka, ks, kappa = decay_ka_ks_kappa[i]
        return creep_force_rates(r[i] * w - v, v, p0, pinf, decay, ka, ks, kappa, vmin)[0]

    def wheel(i: int, v: float) -> float:
        lo = _coulomb(w_hat[i] - k[i] * f_max[i], w_bound[i])
        hi = _coulomb(w_hat[i] + k[i] * f_max[i], w_bound[i])
        return _bisect(lambda w: w - _coulomb(w_hat[i] - k[i] * force(i, w, v), w_bound[i]), lo, hi)

    def body(v: float) -> float:
        total = sum(force(i, wheel(i, v), v) for i in range(n))
        return v - _coulomb(v_hat + c_v * total, v_bound)

    v_lo = _coulomb(v_hat - c_v * sum(f_max), v_bound)
    v_hi = _coulomb(v_hat + c_v * sum(f_max), v_bound)
    v = _bisect(body, v_lo, v_hi)
    ws = [wheel(i, v) for i in range(n)]
    rates = ax.forces(ws, v, bounds)
    forces = [F for F, _, _ in rates]
    v_end = _coulomb(v_hat + c_v * sum(forces), v_bound)
    ws_end = [_coulomb(w_hat[i] - k[i] * forces[i], w_bound[i]) for i in range(n)]
    if ws_end != ws or v_end != v:
        rates = ax.forces(ws_end, v_end, bounds)
        forces = [F for F, _, _ in rates]
    return ws_end, v_end, forces, rates


def _solve_with_load(ax, grips, load_transfer, solve, forces_guess):
    """Run `solve(bounds)` -> (..., forces, ...) with the grips at the loads of its own forces (fixed point)."""
    if load_transfer is None:
        return solve(grips)
    shares = load_shares(load_transfer, forces_guess)
    for _ in range(MAX_LOAD_PASSES):
        out = solve(_scaled(grips, shares))
        new = load_shares(load_transfer, out[2])
        if new == shares:
            return out
        shares = new
    return out  # the shares move by round-off only (c_i sum 2F/Q is a contraction of ratio ~ c_i dF/dQ)


def _resistance(vehicle: Vehicle, speed: float) -> float:
    a, b, c = vehicle.resistance_coefficients
    s = abs(speed)
    return a + s * (b + s * c)


def polach_vehicle_step(vehicle: Vehicle, state: VehicleState, torques: Sequence[float], grips, dt: float,
                        load_transfer, constants: Sequence[Any], min_speed: float):
    """Advance the whole vehicle by dt [s] under Polach's law; the contract of `contact.ContactLaw.vehicle_step`.

    grips (mu0 Q_i, A mu0 Q_i) [N] at static load per axle, `load_transfer` c_i / Q [1/N] or None, `constants`
    one `polach.PolachConstants` per axle (their mu0, A are in the grips).  A pure
    function: the same arguments give the same bits."""
    ax = _Axles(vehicle, constants, min_speed)
    n = ax.n
    v0, w0, _ = state
    M = vehicle.body_mass
    drive = [m if m > 0.0 else 0.0 for m in torques]
    resist = [mo + (-m if m < 0.0 else 0.0) for mo, m in zip(ax.m_opr, torques)]
    r, J = ax.r, ax.J
    h = dt

    # Stage 1: the forces at the start (explicit), at the loads of those very forces.
    def start(bounds):
        rates = ax.forces(w0, v0, bounds)
        return None, None, [F for F, _, _ in rates], rates
    _, _, f1, rates1 = _solve_with_load(ax, grips, load_transfer, start, state.tangential_force)
    r1 = _resistance(vehicle, v0)

    # Stage 2: trapezoidal over gamma h.
    hg = GAMMA * h
    k2 = [2.0 * rr * D * h / JJ for rr, JJ in zip(r, J)]
    w_hat2 = [w + hg * m / JJ - kk * f for w, m, JJ, kk, f in zip(w0, drive, J, k2, f1)]
    wb2 = [hg * m / JJ for m, JJ in zip(resist, J)]
    c2 = 2.0 * D * h / M
    v_hat2 = v0 + c2 * sum(f1)
    vb2 = hg * r1 / M
    guess_w2 = [w + hg * (m - 2.0 * rr * f) / JJ for w, m, rr, f, JJ in zip(w0, drive, r, f1, J)]
    s2 = _solve_with_load(ax, grips, load_transfer,
                          lambda b: _stage(ax, w_hat2, k2, wb2, v_hat2, c2, vb2, b, guess_w2, v0), f1)
    w2, v2, f2, rates2 = s2
    r2 = _resistance(vehicle, v2)
    r3 = _resistance(vehicle, v2 + (1.0 - GAMMA) / GAMMA * (v2 - v0))  # extrapolated to the step's end

    # Stage 3: BDF2 to the end of the step; the Coulomb impulses over the whole step.
    k3 = [2.0 * rr * D * h / JJ for rr, JJ in zip(r, J)]
    w_hat3 = [w + h * m / JJ - 2.0 * rr * W * h * (fa + fb) / JJ
              for w, m, JJ, rr, fa, fb in zip(w0, drive, J, r, f1, f2)]
    wb3 = [h * m / JJ for m, JJ in zip(resist, J)]
    c3 = 2.0 * D * h / M
    v_hat3 = v0 + 2.0 * W * h * (sum(f1) + sum(f2)) / M
    vb3 = h * (W * r1 + W * r2 + D * r3) / M
    guess_w3 = [a + (b - a) / GAMMA for a, b in zip(w0, w2)]
    s3 = _solve_with_load(ax, grips, load_transfer,
                          lambda b: _stage(ax, w_hat3, k3, wb3, v_hat3, c3, vb3, b, guess_w3,
                                           v0 + (v2 - v0) / GAMMA), f2)
    w3, v3, f3, rates3 = s3

    slip, wheel_imp, events, first, slipping = [], [], [], [], []
    for i in range(n):
        c1 = r[i] * w0[i] - v0
        cg = r[i] * w2[i] - v2
        ce = r[i] * w3[i] - v3
        slip.append(h * (W * c1 + W * cg + D * ce))
        wheel_imp.append(J[i] * (w_hat3[i] - k3[i] * f3[i] - w3[i]))
        # The peak indicator dF/dw at fixed v (= d|F|/d|w|): > 0 on the rising branch, < 0 beyond the peak.
        g0, g3 = rates1[i][1], rates3[i][1]
        onset = not falling(c1, rates1[i][1]) and falling(ce, rates3[i][1])
        events.append(1 if onset else 0)
        first.append(g0 / (g0 - g3) if onset else -1.0)
        slipping.append(1 if falling(ce, rates3[i][1]) or falling(cg, rates2[i][1]) else 0)
    vehicle_imp = M * (v_hat3 + c3 * sum(f3) - v3)
    return (VehicleState(v3, tuple(w3), tuple(f3)),
            VehicleStepResult(tuple(slip), tuple(wheel_imp), vehicle_imp, tuple(events), tuple(first),
                              tuple(slipping)))
