"""The all-adhering steps of `Plant.advance` as one compiled loop, when numba is installed (optional).

Most physics steps of a vehicle run are the closed form of `vehicle.stick_step`: every axle adheres, every
wheel and the body keep moving forward.  In pure Python that step costs ~7 us for four axles, ten times the
single-axle loop of `solver.Simulator.advance`.  `run_sticking` is the same step, the drive of `drive.Drive`
before it and the bookkeeping of `Plant._fast_stick` after it, as a loop over steps that numba compiles to
machine code (~0.05 us a step).  A step in which a contact passes its limit goes through `slip_step` (below) in
the same loop, with `Plant._general`'s bookkeeping (slip distance, flags, onsets with their times), so a slipping
axle costs no return to Python either (the wet patch's ~29 000 slipping steps cost 0.6 s of Python glue through
Python, 19x real time against ~80x in the loop).  The loop stops at the first step it cannot take (a wheel or the body that would stop, a
Coulomb slide, an axle near a track edge) and `Plant.advance` takes that step in Python.

Same bits as the pure-Python path: the loop does the same IEEE operations in the same order (numba compiles
without fast-math, so LLVM neither reorders nor fuses them); tests/test_vehicle.py holds the two paths against
each other bit for bit.  numba stays optional: without it (or with RAILGRIP_NUMBA=0 in the environment)
`compiled()` returns None and `Plant` runs the pure-Python path.  The compiled code is cached next to this file
(numba's cache=True), so a process pays the compilation (~1 s) once per machine and then only loads it.

State vector `sv` (float64): [v, x, body impulse, omega_1..N, T_1..N, angle_1..N, wheel impulse_1..N].
Drive vector `drive` (float64): [on, limited, M_max, P_max, end weight, mean weight] (`drive.Drive`).
"""

from __future__ import annotations

import math
import os

import numpy as np

from . import loop_parts
from .loop_parts import (I_COUNTDOWN, I_DT_NS, I_FIRST_STEP, I_FRESH, I_HAS_TRANSFER, I_K0, I_K1, I_K_OUT,  # noqa: F401
                         I_RECORD, I_SAMPLE, I_SIZE, I_STEP_BASE, I_STEPS_PER_SAMPLE, S_DT, S_MIN_EDGE,  # (the slots: Plant's)
                         S_MIN_SHARE, S_PERIOD, S_SIMULTANEOUS, S_SIZE, _pairwise_sum, book_step, drive_step,
                         end_step, packed_begin, packed_end, packed_views)
from .rootfind import illinois_bracket

_COMPILED = None  # {name: compiled function} once built; {} when numba is missing or switched off


def _build() -> dict:
    global _COMPILED
    if _COMPILED is None:
        _COMPILED = {}
        if os.environ.get("RAILGRIP_NUMBA", "1") != "0":
            try:
                import numba
            except ImportError:
                return _COMPILED
            jit = numba.njit(cache=True, nogil=True)
            globals().update(loop_parts.compiled_parts())  # the parts it shares with the other laws' loops
            # the helpers first: the compiled callers resolve them through this module's globals
            for name in ("illinois_bracket", "_limit", "_effort", "_rates", "_solve_moving", "_end_state", "_gap", "_onset", "slip_step",
                         "_stick_closed_form", "run_sticking"):
                globals()[name] = jit(globals()[name])
            _COMPILED = {"run_sticking": globals()["run_sticking"], "slip_step": globals()["slip_step"],
                         "run_packed": jit(run_packed)}
    return _COMPILED


def compiled():
    """The compiled `run_sticking`, or None when numba is not installed or RAILGRIP_NUMBA=0."""
    return _build().get("run_sticking")


def packed(loop):
    """The packed entry of a compiled loop (the same arguments, `Plant._run_loop`'s few arrays): `run_packed`
    for `run_sticking`, `single_axle_loop.run_single_packed` for `run_single_axle`; None for another loop."""
    if loop is None:
        return None
    table = _build()
    if loop is table.get("run_sticking"):
        return table.get("run_packed")
    from . import single_axle_loop
    return single_axle_loop.packed(loop)


def compiled_slip_step():
    """The compiled `slip_step`, or None when numba is not installed or RAILGRIP_NUMBA=0."""
    return _build().get("slip_step")


def run_sticking(axles, body, sv, demands, applied, drive, drive_torque, t0s, load_transfer, has_transfer,
                 min_share, min_edge, step_angle, record_angles, out_w, out_T, out_angle, out_M, out_adhesion,
                 out_slip, out_v, out_x, sample, steps_per_sample, countdown, k_out, k0, k1,
                 slips, axc, t01s, simultaneous, period, step_base, acc, totals, out_flags, onset_buf, n_onsets):
    """Take steps k0, k0+1, ... < k1 while each is the all-adhering closed form or, with `slips`, the common
    slipping step (`slip_step`); returns (the first step not taken (k1 if all were), countdown, k_out, n_onsets).
    For a step k < k1 returned, its drive has been stepped: its applied torque is in applied[k] and the caller
    takes the step itself.

    axles (N, 11), body (7,) as `vehicle.stick_constants`; demands, applied (n, N) [N·m]; t0s (N,) static
    adhesion limits [N]; load_transfer (N,) c_i/Q [1/N] used when has_transfer; min_edge: x [m] of the next
    track edge of any axle (inf if none); step_angle (n, N) filled when record_angles.
    Sampling (`Plant.advance`): `countdown` steps are left in the current period; when `sample` is true (the
    period so far had no step outside this loop) the loop writes the sample row k_out of every period it
    completes and counts k_out on; otherwise k1 is the end of the period and the caller samples.
    Slipping steps (`Plant._general` through `slip_step`): axc (N, 5) and t01s (N,) as `slip_step` takes them;
    acc (3, N) the period's slip distance [m], onsets and slip flags so far, totals (2, N) the run's slip
    distance and onsets (both as `Plant.advance` keeps them, synchronised by the caller); out_flags the
    samples' slip flags; each onset is written to onset_buf[n_onsets] = (axle, time [s]), the time computed
    as `Plant._general` does with the step number step_base + k; a step that could overflow onset_buf is left
    to the caller.
    The operations are those of `drive.Drive.step`, `vehicle.stick_step`, `Plant._fast_stick`,
    `Plant._general` and the sampling in `Plant.advance`, in order.
    """
    n_axles = axles.shape[0]
    M_v, a, b, c, dt, half_dt, kv = body[0], body[1], body[2], body[3], body[4], body[5], body[6]
    w0, t0, ang0, imp0 = 3, 3 + n_axles, 3 + 2 * n_axles, 3 + 3 * n_axles
    lin_n = np.empty(n_axles)
    lin_d = np.empty(n_axles)
    lin_x = np.empty(n_axles)
    lin_wb = np.empty(n_axles)
    forces = np.empty(n_axles)
    speeds = np.empty(n_axles)
    ws_in, Ts_in, torques = np.empty(n_axles), np.empty(n_axles), np.empty(n_axles)
    ws_o, Ts_o, slip_o, wimp_o, ev_o, first_o = (np.empty(n_axles), np.empty(n_axles), np.empty(n_axles),
                                                 np.empty(n_axles), np.empty(n_axles), np.empty(n_axles))
    scalars = np.empty(2)
    for k in range(k0, k1):
        # the drive: compiled twin of drive.Drive.step (tests/test_vehicle.py holds them bit for bit)
        drive_step(drive, demands, k, sv, applied, drive_torque)
        v = sv[0]
        # an axle may reach a track edge in this step: Plant._track_step splits it
        if sv[1] + dt * (2.0 * abs(v) + 1.0) >= min_edge:
            return k, countdown, k_out, n_onsets
        effort = _stick_closed_form(axles, body, sv, applied, k, t0s, load_transfer, has_transfer, min_share,
                                    lin_n, lin_d, lin_x, lin_wb, forces, speeds, scalars)
        if effort == effort:  # not nan: the step is the closed form; its bookkeeping (Plant._fast_stick)
            v_end, x_body = scalars[0], scalars[1]
            sv[0] = v_end
            sv[2] += M_v * (x_body - v_end)
            sv[1] += half_dt * (v + v_end)
            for i in range(n_axles):
                x = speeds[i]
                wb = lin_wb[i]
                w_end = x - wb
                sv[imp0 + i] += axles[i, 2] * (x - w_end)
                sv[ang0 + i] += half_dt * (sv[w0 + i] + w_end)
                sv[w0 + i] = w_end
                sv[t0 + i] = forces[i]
        else:
            # --- a slipping step (Plant._general with the compiled vehicle_step) ----------------------------------
            if not slips or n_onsets + n_axles > onset_buf.shape[0]:
                return k, countdown, k_out, n_onsets
            for i in range(n_axles):
                ws_in[i] = sv[w0 + i]
                Ts_in[i] = sv[t0 + i]
                torques[i] = applied[k, i]
            if not slip_step(axc, body, v, ws_in, Ts_in, torques, t0s, t01s, load_transfer, has_transfer,
                             min_share, simultaneous, dt, ws_o, Ts_o, slip_o, wimp_o, ev_o, first_o, scalars):
                return k, countdown, k_out, n_onsets  # it leaves slip_step's case: vehicle_step in Python
            # Plant._general's bookkeeping; a slip distance is the slip flag of this law
            n_onsets = book_step(sv, acc, onset_buf, n_onsets, step_base + k, dt, v, scalars, ws_in, ws_o, Ts_o,
                                 slip_o, wimp_o, ev_o, first_o, slip_o)
        countdown, k_out = end_step(sv, applied, k, k_out, countdown, sample, steps_per_sample, record_angles,
                                     step_angle, t0s, load_transfer, has_transfer, min_share, period, acc,
                                     totals, out_w, out_T, out_angle, out_M, out_adhesion, out_slip, out_flags,
                                     out_v, out_x)
    return k1, countdown, k_out, n_onsets


def _stick_closed_form(axles, body, sv, applied, k, t0s, load_transfer, has_transfer, min_share, lin_n, lin_d,
                       lin_x, lin_wb, forces, speeds, scalars):
    """`vehicle.stick_step` for step k from the state vector: the end forces and wheel speeds (before the
    wheel bound) into forces and speeds, v' and the body's unbounded speed into scalars; returns the total
    effort 2 sum T' [N], or nan when the step is not the all-adhering closed form (nothing is changed)."""
    n_axles = axles.shape[0]
    M_v, a, b, c, dt, half_dt, kv = body[0], body[1], body[2], body[3], body[4], body[5], body[6]
    w0, t0 = 3, 3 + n_axles
    v = sv[0]
    s_v = abs(v)
    F = a + s_v * (b + s_v * c)
    sum_T = 0.0
    for i in range(n_axles):
        sum_T += sv[t0 + i]
    body_rate = (2.0 * sum_T - F) / M_v
    X = (v + dt * sum_T / M_v) - dt * F / M_v
    sum_nd = 0.0
    sum_inv = 0.0
    for i in range(n_axles):
        beta, rr, J, r_J, two_r = axles[i, 0], axles[i, 1], axles[i, 2], axles[i, 3], axles[i, 4]
        hd_alpha, kw, c_d, m_opr, resist0, wb0 = (axles[i, 5], axles[i, 6], axles[i, 7], axles[i, 8],
                                                  axles[i, 9], axles[i, 10])
        w = sv[w0 + i]
        T = sv[t0 + i]
        M = applied[k, i]
        drive_m = M if M > 0.0 else 0.0
        if M < 0.0:
            resist = m_opr + -M
            wb = dt * resist / J
        else:
            resist = resist0
            wb = wb0
        rw = rr * w
        h = hd_alpha * abs(rw + v + half_dt * (r_J * (drive_m - resist - two_r * T) + body_rate))
        Xw = w + dt * (drive_m - rr * T) / J
        n = beta * T - h * T + half_dt * ((rw - v) + rr * (Xw - wb))
        d = beta + h + c_d
        sum_nd += n / d
        sum_inv += 1.0 / d
        lin_n[i] = n
        lin_d[i] = d
        lin_x[i] = Xw
        lin_wb[i] = wb
    v_end = (X + kv * sum_nd) / (1.0 + kv * half_dt * sum_inv)
    if not v_end > 0.0:
        return math.nan
    sum_f = 0.0
    for i in range(n_axles):
        f = (lin_n[i] - half_dt * v_end) / lin_d[i]
        x = lin_x[i] - axles[i, 6] * f
        if not x > lin_wb[i]:
            return math.nan
        forces[i] = f
        speeds[i] = x
        sum_f += f
    effort = 2.0 * sum_f
    for i in range(n_axles):
        limit = t0s[i]
        if has_transfer:
            q = 1.0 + load_transfer[i] * effort
            limit = limit * (q if q > min_share else min_share)
        if not -limit <= forces[i] <= limit:
            return math.nan
    x_body = (v + dt * sum_T / M_v) + kv * sum_f
    if not x_body > dt * F / M_v:
        return math.nan
    scalars[0] = v_end
    scalars[1] = x_body
    return effort


# --- the step with slips, in its common case (`vehicle.vehicle_step` when nothing holds) -------------------------
#
# On the wet patch most of the time went into the steps in which an axle slips (~1500 impulsive slips per second
# per axle), each located by the onset search.  `slip_step` is `vehicle.vehicle_step` for the case that covers
# them: every wheel and the body keep moving forward in every sub-step and the slips are impulses (T01 < T0, no
# Coulomb slide).  It takes the same passes, sub-steps, searches and jumps with the same operations in the same
# order, and returns False whenever the step leaves that case (its outputs then mean nothing); the caller then
# takes `vehicle_step`.  Axle constants `axc` (N, 5): beta, r, J, alpha, M_opr; `body` (4,): M_v, A, B, C.

def _limit(t0, c_q, effort, has_transfer, min_share):
    """`vehicle._limits` of one axle: T0 at the load the total effort 2 sum T gives it [N]."""
    if has_transfer:
        q = 1.0 + c_q * effort
        return t0 * (q if q > min_share else min_share)
    return t0


def _effort(forces):
    total = 0.0
    for f in forces:
        total += f
    return 2.0 * total


def _rates(axc, body, v, ws, Ts, torques, roll0, roll_rate, vs, q, resist):
    """`vehicle._StepRates`: fills the per-axle rates; returns (sum_T, F)."""
    M_v, a, b, c = body[0], body[1], body[2], body[3]
    s_v = abs(v)
    F = a + s_v * (b + s_v * c)
    sum_T = 0.0
    for i in range(axc.shape[0]):
        sum_T += Ts[i]
    body_rate = (2.0 * sum_T - F) / M_v
    for i in range(axc.shape[0]):
        rr, J, m_opr = axc[i, 1], axc[i, 2], axc[i, 4]
        M = torques[i]
        drive = M if M > 0.0 else 0.0
        res = m_opr + (-M if M < 0.0 else 0.0)
        roll0[i] = rr * ws[i] + v
        roll_rate[i] = rr / J * (drive - res - 2.0 * rr * Ts[i]) + body_rate
        vs[i] = rr * ws[i] - v
        q[i] = drive - rr * Ts[i]
        resist[i] = res
    return sum_T, F


def _solve_moving(axc, body, v, ws, Ts, sum_T, F, roll0, roll_rate, vs, q, resist, dt, forces, Xw, kw, wb, den):
    """`_StepRates.at(dt).solve()` in its common case (every wheel and the body moving forward): fills the end
    forces and the sub-step's Xw, kw, wb; returns the end body speed, or -1.0 when the case does not hold."""
    M_v = body[0]
    half_dt = 0.5 * dt
    Xv = v + dt * sum_T / M_v
    kv = dt / M_v
    vb = dt * F / M_v
    sum_nd = 0.0
    sum_inv = 0.0
    for i in range(axc.shape[0]):
        beta, rr, J, alpha = axc[i, 0], axc[i, 1], axc[i, 2], axc[i, 3]
        h = half_dt * alpha * abs(roll0[i] + half_dt * roll_rate[i])
        Xw[i] = ws[i] + dt * q[i] / J
        kw[i] = dt * rr / J
        wb[i] = dt * resist[i] / J
        t = Ts[i]
        n = beta * t - h * t + half_dt * (vs[i] + rr * (Xw[i] - wb[i]))
        d = beta + h + half_dt * rr * kw[i]
        sum_nd += n / d
        sum_inv += 1.0 / d
        forces[i] = n
        den[i] = d
    v_end = (Xv - vb + kv * sum_nd) / (1.0 + kv * half_dt * sum_inv)
    if not v_end > 0.0:
        return -1.0
    sum_f = 0.0
    for i in range(axc.shape[0]):
        f = (forces[i] - half_dt * v_end) / den[i]
        if not Xw[i] - kw[i] * f > wb[i]:
            return -1.0
        forces[i] = f
        sum_f += f
    if not Xv + kv * sum_f > vb:
        return -1.0
    return v_end


def _end_state(axc, body, v, sum_T, F, dt, forces, v_end, Xw, kw, wb, ws_out, wimp):
    """`_CoupledStep.end_state`: wheel speeds into ws_out, wheel impulses added to wimp; returns the body
    impulse [N·s]."""
    M_v = body[0]
    for i in range(axc.shape[0]):
        x = Xw[i] - kw[i] * forces[i]
        bound = wb[i]
        w = x - bound if x > bound else (x + bound if x < -bound else 0.0)
        ws_out[i] = w
        wimp[i] = wimp[i] + axc[i, 2] * (x - w)
    total = 0.0
    for f in forces:
        total += f
    x_body = (v + dt * sum_T / M_v) + (dt / M_v) * total
    return M_v * (x_body - v_end)


def _gap(i, forces, t0s, c_q, has_transfer, min_share):
    """|T_i| - limit_i for the end forces [N]."""
    effort = _effort(forces) if has_transfer else 0.0
    return abs(forces[i]) - _limit(t0s[i], c_q[i], effort, has_transfer, min_share)


def _onset(axc, body, v, ws, Ts, sum_T, F, roll0, roll_rate, vs, q, resist, dt, i, t0s, c_q, has_transfer,
           min_share, f_full, forces, Xw, kw, wb, den):
    """`vehicle._onset_fraction` (no Coulomb-sliding axle): the fraction, or -1.0 when a sub-step of the search
    leaves the common case.  Its last loop is rootfind.illinois (its bracket rule compiled as it is; held bit
    for bit by tests/test_vehicle.py)."""
    limit = t0s[i]
    tol = 1e-11 * limit
    a, fa = 0.0, _gap(i, Ts, t0s, c_q, has_transfer, min_share)
    b, fb = 1.0, f_full
    # vehicle._limit_gap_rate
    sum_rates = 0.0
    rate_i = 0.0
    for j in range(axc.shape[0]):
        r = (vs[j] - axc[j, 3] * abs(roll0[j]) * Ts[j]) / axc[j, 0]
        sum_rates += r
        if j == i:
            rate_i = r
    T_i = Ts[i]
    rate = rate_i if T_i > 0.0 else (-rate_i if T_i < 0.0 else abs(rate_i))
    if has_transfer:
        share = 1.0 + c_q[i] * 2.0 * sum_T
        if share > min_share:
            rate -= t0s[i] * c_q[i] * 2.0 * sum_rates
    slope = dt * rate
    curv = fb - fa - slope
    disc = slope * slope - 4.0 * curv * fa
    if disc >= 0.0 and math.isfinite(disc):
        qq = -0.5 * (slope + math.copysign(math.sqrt(disc), slope))
        r1 = (qq / curv) if curv != 0.0 else math.inf
        r2 = (fa / qq) if qq != 0.0 else math.inf
        s = r1 if 0.0 < r1 < 1.0 else (r2 if 0.0 < r2 < 1.0 else -1.0)
        for _ in range(3):
            if not a < s < b:
                break
            if _solve_moving(axc, body, v, ws, Ts, sum_T, F, roll0, roll_rate, vs, q, resist, s * dt, forces, Xw,
                             kw, wb, den) < 0.0:
                return -1.0
            fs = _gap(i, forces, t0s, c_q, has_transfer, min_share)
            if abs(fs) < tol or fs == 0.0:
                return s
            if fs < 0.0:
                a, fa = s, fs
            else:
                b, fb = s, fs
            s -= fs / (slope + 2.0 * curv * s)
    c, side = 1.0, 0
    for _ in range(100):
        c = (a * fb - b * fa) / (fb - fa)
        if _solve_moving(axc, body, v, ws, Ts, sum_T, F, roll0, roll_rate, vs, q, resist, c * dt, forces, Xw, kw,
                         wb, den) < 0.0:
            return -1.0
        fc = _gap(i, forces, t0s, c_q, has_transfer, min_share)
        if fc == 0.0 or b - a <= 1e-15 or abs(fc) < tol:
            return c
        a, fa, b, fb, side = illinois_bracket(a, fa, b, fb, c, fc, side)
    return c


def slip_step(axc, body, v, ws_in, Ts_in, torques, t0s, t01s, c_q, has_transfer, min_share, simultaneous, dt,
              ws, Ts, slip, wimp, events, first, out):
    """`vehicle.vehicle_step` in the common case (see above).  Inputs: state (v, ws_in, Ts_in), mean torques
    [N·m], grips T0, T01 at static load [N], c_q = c_i/Q [1/N].  Outputs (filled): end state (out[0] = v', ws,
    Ts), slip distance, wheel impulses, events (float counts), first-event fractions (-1.0 if none), out[1] =
    body impulse.  Returns False if the step left the common case."""
    n_axles = axc.shape[0]
    roll0, roll_rate, vs, q, resist = (np.empty(n_axles), np.empty(n_axles), np.empty(n_axles),
                                       np.empty(n_axles), np.empty(n_axles))
    forces, f_search, Xw, kw, wb, den = (np.empty(n_axles), np.empty(n_axles), np.empty(n_axles),
                                         np.empty(n_axles), np.empty(n_axles), np.empty(n_axles))
    fracs, gaps, signs = np.empty(n_axles), np.empty(n_axles), np.empty(n_axles)
    over = np.zeros(n_axles, dtype=np.bool_)
    jumping = np.zeros(n_axles, dtype=np.bool_)
    for i in range(n_axles):
        ws[i] = ws_in[i]
        Ts[i] = Ts_in[i]
        slip[i] = 0.0
        wimp[i] = 0.0
        events[i] = 0.0
        first[i] = -1.0
    veh_imp = 0.0
    done = 0.0
    for _ in range(1000 * n_axles):
        remaining = dt - done
        sum_T, F = _rates(axc, body, v, ws, Ts, torques, roll0, roll_rate, vs, q, resist)
        v_end = _solve_moving(axc, body, v, ws, Ts, sum_T, F, roll0, roll_rate, vs, q, resist, remaining, forces,
                              Xw, kw, wb, den)
        if v_end < 0.0:
            return False
        effort = _effort(forces) if has_transfer else 0.0
        n_over = 0
        for i in range(n_axles):
            limit = _limit(t0s[i], c_q[i], effort, has_transfer, min_share)
            over[i] = abs(forces[i]) > limit
            gaps[i] = abs(forces[i]) - limit
            if over[i]:
                n_over += 1
        if n_over == 0:
            veh_imp += _end_state(axc, body, v, sum_T, F, remaining, forces, v_end, Xw, kw, wb, ws, wimp)
            v = v_end
            for i in range(n_axles):
                Ts[i] = forces[i]
            out[0] = v
            out[1] = veh_imp
            return True
        effort_now = _effort(Ts) if has_transfer else 0.0
        n_at = 0
        for i in range(n_axles):
            jumping[i] = over[i] and abs(Ts[i]) >= _limit(t0s[i], c_q[i], effort_now, has_transfer, min_share)
            if jumping[i]:
                n_at += 1
        frac = 0.0
        part = -1
        if n_at == 0:
            frac = math.inf
            for i in range(n_axles):
                if over[i]:
                    fracs[i] = _onset(axc, body, v, ws, Ts, sum_T, F, roll0, roll_rate, vs, q, resist, remaining, i,
                                      t0s, c_q, has_transfer, min_share, gaps[i], f_search, Xw, kw, wb, den)
                    if fracs[i] < 0.0:
                        return False
                    if fracs[i] < frac:
                        frac = fracs[i]
            for i in range(n_axles):
                jumping[i] = over[i] and fracs[i] - frac <= simultaneous
                if part < 0 and over[i] and fracs[i] == frac:
                    part = i
        for i in range(n_axles):
            signs[i] = 1.0 if forces[i] > 0.0 else -1.0
        if frac > 0.0:
            # the sub-step at the onset: the search's last solve for the axle `part`, done again (same bits)
            v_part = _solve_moving(axc, body, v, ws, Ts, sum_T, F, roll0, roll_rate, vs, q, resist, frac * remaining,
                                   f_search, Xw, kw, wb, den)
            if v_part < 0.0:
                return False
            effort_p = _effort(f_search) if has_transfer else 0.0
            for k in range(n_axles):
                if jumping[k]:
                    share = 1.0
                    if has_transfer:
                        share = 1.0 + c_q[k] * effort_p
                        share = share if share > min_share else min_share
                    f_search[k] = signs[k] * t0s[k] * share
            veh_imp += _end_state(axc, body, v, sum_T, F, frac * remaining, f_search, v_part, Xw, kw, wb, ws, wimp)
            v = v_part
            for i in range(n_axles):
                Ts[i] = f_search[i]
        effort_s = _effort(Ts) if has_transfer else 0.0
        for k in range(n_axles):
            if not jumping[k]:
                continue
            share = 1.0
            if has_transfer:
                share = 1.0 + c_q[k] * effort_s
                share = share if share > min_share else min_share
            t0, t01 = t0s[k] * share, t01s[k] * share
            if not t01 < t0:
                return False  # a Coulomb slide: vehicle_step holds that axle in the rest of the step
            events[k] += 1.0
            if first[k] < 0.0:
                first[k] = (done + frac * remaining) / dt
            slip[k] += signs[k] * axc[k, 0] * (t0 - t01)
            f_search[k] = signs[k] * t01
        for k in range(n_axles):
            if jumping[k]:
                Ts[k] = f_search[k]
        done += frac * remaining
        if done >= dt:
            out[0] = v
            out[1] = veh_imp
            return True
    return False


# --- one call of `Plant.advance` through few arguments -------------------------------------------------------
#
# numba's dispatcher unboxes every argument of every call (~0.2 us an array, ~0.1 us a scalar here), and
# `run_sticking`'s 39 arguments cost more per one-period call of the live loop than its ten steps.  `run_packed`
# takes the same arguments gathered into a few arrays that `Plant` keeps between calls (`work_layout`), slices
# them into `run_sticking`'s views inside the compiled code and calls it there, so the arithmetic is
# `run_sticking`'s own (the same function, the same bits).

def work_layout(n_axles: int) -> dict:
    """Offsets of the parts of `Plant`'s persistent float64 work vector `f` for N axles (each `start, length`):
    sv (3 + 4N, the state vector above), drive_torque (N), acc (3N: the period's slip distance, onsets, flags),
    totals (2N: the run's slip distance and onsets), t0s (N), t01s (N), drive_impulse (N) [N·m·s]."""
    n = n_axles
    parts = (("sv", 3 + 4 * n), ("drive_torque", n), ("acc", 3 * n), ("totals", 2 * n), ("t0s", n), ("t01s", n),
             ("drive_impulse", n))
    layout, start = {}, 0
    for name, length in parts:
        layout[name] = (start, length)
        start += length
    layout["size"] = (0, start)
    return layout


def run_packed(axles, body, axc, drive, transfer, f, ints, scal, demands, applied, step_angle, out, out_vx,
               out_flags, onset_buf, times):
    """`run_sticking` over `Plant`'s packed arrays (`loop_parts.packed_views`, the slots I_*, S_* there);
    returns what it returns, plus whether the call's drive impulse was added (`loop_parts.packed_end`)."""
    n = axles.shape[0]
    sv, drive_torque, acc, totals, t0s, t01s = packed_views(f, n)
    packed_begin(f, n, ints, out, demands, times)
    per = ints[I_STEPS_PER_SAMPLE]
    k, countdown, k_out, n_onsets = run_sticking(
        axles, body, sv, demands, applied, drive, drive_torque, t0s, transfer, ints[I_HAS_TRANSFER] != 0,
        scal[S_MIN_SHARE], scal[S_MIN_EDGE], step_angle, ints[I_RECORD] != 0, out[0], out[2], out[1], out[5],
        out[3], out[4], out_vx[0], out_vx[1], ints[I_SAMPLE] != 0, per, ints[I_COUNTDOWN], ints[I_K_OUT],
        ints[I_K0], ints[I_K1], True, axc, t01s, scal[S_SIMULTANEOUS], scal[S_PERIOD], ints[I_STEP_BASE], acc,
        totals, out_flags, onset_buf, 0)
    return k, countdown, k_out, n_onsets, packed_end(f, n, k, demands, applied, scal)
