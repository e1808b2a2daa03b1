"""The single-axle kernel (`lewandowski.SingleAxleKernel`) in `Plant.advance` as one compiled loop, when numba
is installed (optional).

A single-axle run keeps the arithmetic of `solver.py` (its bags pin it; `SingleAxleKernel`'s docstring says
why the coupled step of `vehicle.py` at N = 1 is not the same bits).  In pure Python the Plant takes such a run
one step at a time through `solver._fast_stick` and `solver._general_step` (~15 us a step).  `run_single_axle`
is the same steps as a loop over steps compiled by numba: the drive (`loop_parts.drive_step`), the closed stick
step of `solver._fast_stick` with the bookkeeping of `Plant._fast_stick`, and else `solver._general_step` in its
common case (the wheel and the vehicle keep moving forward in every stick solve of the step, falling friction:
the slips are impulses) with the bookkeeping of `Plant._general` (`loop_parts.book_step`), then the sampling
(`loop_parts.end_step`).  The loop stops at the first step it cannot take and `Plant.advance` takes that step in
Python: an axle near a track edge, a stick solve in which the wheel or the vehicle would stop or start (the
breakpoints of `_Step.stick_force`), a Coulomb slide (T01 = T0), a full onset buffer.

Compiled twin of those Python functions (same IEEE operations in the same order, numba without fast-math;
`solver._coulomb`, `solver.release` and `rootfind.illinois_bracket` are compiled as they are, not copied); tests/test_single_axle_loop.py
holds whole runs through it to the pure-Python Plant and to `solver.Simulator` bit for bit.  Without numba (or
with RAILGRIP_NUMBA=0) `compiled()` returns None and `Plant` runs the pure-Python steps.  The compiled code is
cached next to this file (numba's cache=True).

Arrays (float64): `axles` (1, AX_SIZE), the axle's row of `SingleAxleKernel.stick_constants` (the AX_* slots
below: its parameters with the body mass as m, then `solver._fast_constants` but r, beta, T0), `body` (dt [s],);
the state vector `sv` and the drive vector as in `stick_loop`.
"""

from __future__ import annotations

import math

import numpy as np

from .loop_parts import (I_COUNTDOWN, I_HAS_TRANSFER, I_K0, I_K1, I_K_OUT, I_RECORD, I_SAMPLE, I_STEP_BASE,
                         I_STEPS_PER_SAMPLE, S_MIN_EDGE, S_MIN_SHARE, S_PERIOD, S_SIMULTANEOUS, book_step,
                         compile_in, drive_step, end_step, packed_begin, packed_end, packed_views)
from .rootfind import illinois_bracket
from .solver import _coulomb, release

_COMPILED = None  # {name: compiled function} once built; {} when numba is missing or switched off

# the slots of the axle's row: r [m], J [kg·m²], m [kg] (the body mass), beta [m/N], alpha [1/N], M_opr [N·m],
# F_opr [N], B [N·s/m], C [N·s²/m²]; then `solver._Fast`'s fields but r, beta, t0, in its order
(AX_R, AX_J, AX_M, AX_BETA, AX_ALPHA, AX_M_OPR, AX_FA, AX_FB, AX_FC, AX_HALF_DT, AX_HALF_DT_ALPHA, AX_BASE,
 AX_DT_J, AX_DT_JR, AX_DT_M, AX_R_J, AX_C_FORCE, AX_C_RESIST, AX_SIZE) = range(19)


def _build() -> dict:
    global _COMPILED
    if _COMPILED is None:
        _COMPILED = compile_in(globals(), inlined=("_coulomb", "release", "illinois_bracket", "_resistance", "_setup", "_moving",
                                                   "_speeds", "_stick_force"),
                               called=("_moving_onset_time", "_onset_fraction", "_general_step", "_fast_stick",
                                       "run_single_axle"),
                               entries=("run_single_axle", "run_single_packed"))
    return _COMPILED


def compiled():
    """The compiled `run_single_axle`, or None when numba is not installed or RAILGRIP_NUMBA=0."""
    return _build().get("run_single_axle")


def packed(loop):
    """The compiled `run_single_packed` if `loop` is the compiled `run_single_axle`, else None
    (`stick_loop.packed`)."""
    table = _build()
    return table.get("run_single_packed") if loop is not None and loop is table.get("run_single_axle") else None


# --- solver.py's step on one axle ------------------------------------------------------------------------------

def _resistance(ax, speed):
    """`solver.resistance_force`: F_opr + B|v| + C v^2 [N]."""
    s = abs(speed)
    return ax[AX_FA] + s * (ax[AX_FB] + s * ax[AX_FC])


def _setup(ax, v, w, T, torque, dt, theta):
    """`solver._Step.__init__`: (drive, wheel_bound, vehicle_bound, damping, vs, Xw, Xv, kw, kv, slope, offset)."""
    r = ax[AX_R]
    drive = torque if torque > 0.0 else 0.0
    brake = -torque if torque < 0.0 else 0.0
    wheel_resist = ax[AX_M_OPR] + brake
    force_resist = _resistance(ax, v)
    wheel_bound = dt * wheel_resist / ax[AX_J]
    vehicle_bound = dt * force_resist / ax[AX_M]
    # solver.rolling_acceleration
    acc = r / ax[AX_J] * (drive - wheel_resist - 2.0 * r * T) + (2.0 * T - force_resist) / ax[AX_M]
    rolling = r * w + v + theta * dt * acc
    damping = dt * ax[AX_ALPHA] * abs(rolling)
    vs = r * w - v
    Xw = w + dt * (drive - 2.0 * r * (1.0 - theta) * T) / ax[AX_J]
    Xv = v + dt * 2.0 * (1.0 - theta) * T / ax[AX_M]
    kw = dt * 2.0 * theta * r / ax[AX_J]
    kv = dt * 2.0 * theta / ax[AX_M]
    slope = ax[AX_BETA] + theta * (damping + dt * (r * kw + kv))
    offset = (ax[AX_BETA] * T - (1.0 - theta) * damping * T
              + dt * ((1.0 - theta) * vs + theta * (r * (Xw - wheel_bound) - (Xv - vehicle_bound))))
    return drive, wheel_bound, vehicle_bound, damping, vs, Xw, Xv, kw, kv, slope, offset


def _moving(s, t_end):
    """`_Step.moving`."""
    return s[5] - s[7] * t_end > s[1] and s[6] + s[8] * t_end > s[2]


def _speeds(ax, s, t_end):
    """`_Step.speeds`: (v', omega', vehicle impulse, wheel impulse)."""
    xw = s[5] - s[7] * t_end
    xv = s[6] + s[8] * t_end
    w_end, v_end = _coulomb(xw, s[1]), _coulomb(xv, s[2])
    return v_end, w_end, ax[AX_M] * (xv - v_end), ax[AX_J] * (xw - w_end)


def _stick_force(s):
    """`_Step.stick_force` on its linear piece (wheel and vehicle moving), or nan where a Coulomb element acts
    (the breakpoint search: the caller leaves the step to Python)."""
    t_lin = s[10] / s[9]
    if _moving(s, t_lin):
        return t_lin
    return math.nan


def _moving_onset_time(ax, s, T, dt, t_target):
    """`solver._moving_onset_time`."""
    r, J, m = ax[AX_R], ax[AX_J], ax[AX_M]
    k = r * r / J + 1.0 / m
    half_alpha_v = 0.5 * s[3] / dt
    drive_rate = r * s[0] / J - r * s[1] / dt + s[2] / dt - k * T
    a2 = 0.5 * (drive_rate - t_target * k)
    a1 = s[4] - half_alpha_v * T - t_target * half_alpha_v
    a0 = ax[AX_BETA] * (T - t_target)
    disc = a1 * a1 - 4.0 * a2 * a0
    if disc < 0.0:
        return -1.0
    q = -0.5 * (a1 + math.copysign(math.sqrt(disc), a1))
    x1 = (q / a2) if a2 != 0.0 else math.inf
    x2 = (a0 / q) if q != 0.0 else math.inf
    if x1 > 0.0:
        if x2 > 0.0:
            return x2 if x2 < x1 else x1  # min(roots)
        return x1
    if x2 > 0.0:
        return x2
    return -1.0


def _onset_fraction(ax, v, w, T, torque, dt, t0):
    """`solver._onset_fraction`; nan when a stick solve of the search leaves the moving piece."""
    full = _setup(ax, v, w, T, torque, dt, 0.5)
    t_full = _stick_force(full)
    if t_full != t_full:
        return math.nan
    sign = 1.0 if t_full > 0.0 else -1.0
    if _moving(full, sign * t0) and _moving(full, T):
        tau = _moving_onset_time(ax, full, T, dt, sign * t0)
        if 0.0 < tau <= dt and _moving(_setup(ax, v, w, T, torque, tau, 0.5), sign * t0):
            g = _stick_force(_setup(ax, v, w, T, torque, tau, 0.5))
            if g != g:
                return math.nan
            a, fa = tau, abs(g) - t0
            if fa > 0.0:
                b = tau * (1.0 - 1e-7)
            else:
                b = tau * (1.0 + 1e-7)
                b = b if b < dt else dt  # min(dt, b)
            g = _stick_force(_setup(ax, v, w, T, torque, b, 0.5))
            if g != g:
                return math.nan
            fb = abs(g) - t0
            for _ in range(3):
                if fa == 0.0 or fa == fb:
                    break
                a, b, fb = a - fa * (a - b) / (fa - fb), a, fa
                g = _stick_force(_setup(ax, v, w, T, torque, a, 0.5))
                if g != g:
                    return math.nan
                fa = abs(g) - t0
            if 0.0 < a <= dt:
                return a / dt
    a, fa = 0.0, abs(T) - t0
    g = _stick_force(_setup(ax, v, w, T, torque, dt, 0.5))
    if g != g:
        return math.nan
    b, fb = 1.0, abs(g) - t0
    # rootfind.illinois with the tolerance 1e-9 t0 and 60 evaluations (its bracket rule compiled as it is)
    tol = 1e-9 * t0
    c, side = 1.0, 0
    for _ in range(60):
        c = (a * fb - b * fa) / (fb - fa)
        g = _stick_force(_setup(ax, v, w, T, torque, c * dt, 0.5))
        if g != g:
            return math.nan
        fc = abs(g) - t0
        if fc == 0.0 or b - a <= 1e-15 or abs(fc) < tol:
            return c
        a, fa, b, fb, side = illinois_bracket(a, fa, b, fb, c, fc, side)
    return c


def _general_step(ax, v, w, T, torque, dt, t0, t01, out):
    """`solver._general_step` in its common case: fills out = (v', omega', T', slip [m], wheel impulse [N·m·s],
    vehicle impulse [N·s], events, first-event fraction) and returns True, or False when the step leaves the
    common case (out then means nothing)."""
    if v == 0.0 and w == 0.0 and T == 0.0 and torque <= ax[AX_M_OPR]:  # state == REST
        out[0], out[1], out[2], out[3] = 0.0, 0.0, 0.0, 0.0
        out[4] = dt * (0.0 if 0.0 > torque else torque)  # max(torque, 0.0)
        out[5], out[6], out[7] = 0.0, 0.0, -1.0
        return True
    slip = wheel_impulse = vehicle_impulse = 0.0
    events, first_fraction = 0.0, -1.0
    done = 0.0
    for _ in range(1000):
        remaining = dt - done
        sub = _setup(ax, v, w, T, torque, remaining, 0.5)
        t_stick = _stick_force(sub)
        if t_stick != t_stick:
            return False
        if abs(t_stick) <= t0:
            v, w, pv, pw = _speeds(ax, sub, t_stick)
            T = t_stick
            wheel_impulse += pw
            vehicle_impulse += pv
            out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7] = (
                v, w, T, slip, wheel_impulse, vehicle_impulse, events, first_fraction)
            return True
        sign = 1.0 if t_stick > 0.0 else -1.0
        theta = 0.0
        if abs(T) < t0:
            theta = _onset_fraction(ax, v, w, T, torque, remaining, t0)
            if theta != theta:
                return False
            v, w, pv, pw = _speeds(ax, _setup(ax, v, w, T, torque, theta * remaining, 0.5), sign * t0)
            T = sign * t0
            wheel_impulse += pw
            vehicle_impulse += pv
        if first_fraction < 0.0:
            first_fraction = (done + theta * remaining) / dt
        events += 1.0
        done += theta * remaining
        if not t01 < t0:
            return False  # a Coulomb slide: solver._general_step in Python
        T, jump = release(sign, t0, t01, ax[AX_BETA])
        slip += jump
        if done >= dt:
            out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7] = (
                v, w, T, slip, wheel_impulse, vehicle_impulse, events, first_fraction)
            return True
    return False  # (solver._general_step raises here)


def _fast_stick(ax, v, w, T, torque, t0, out):
    """`solver._fast_stick` (fills out = (v', omega', T')) and returns True, or False when it returns None."""
    drive = torque if torque > 0.0 or torque != torque else 0.0  # np.maximum(torque, 0.0): nan stays, -0.0 is 0.0
    neg = -torque
    resist = ax[AX_M_OPR] + (neg if neg > 0.0 or neg != neg else 0.0)
    P = ax[AX_DT_J] * (drive - resist)
    Q = ax[AX_HALF_DT] * (ax[AX_R_J] * (drive - resist))
    F = _resistance(ax, v)
    r, half_dt, dt_Jr, dt_m = ax[AX_R], ax[AX_HALF_DT], ax[AX_DT_JR], ax[AX_DT_M]
    V = r * w + v + Q + ax[AX_C_FORCE] * T - ax[AX_C_RESIST] * F
    hdamp = ax[AX_HALF_DT_ALPHA] * V
    Ww = w + P - dt_Jr * T
    Vv = v + dt_m * T - dt_m * F
    t_end = ((ax[AX_BETA] - hdamp) * T + half_dt * ((r * w - v) + r * Ww - Vv)) / (ax[AX_BASE] + hdamp)
    w_end = Ww - dt_Jr * t_end
    v_end = Vv + dt_m * t_end
    if V >= 0.0 and w_end > 0.0 and v_end > 0.0 and -t0 <= t_end <= t0:
        out[0], out[1], out[2] = v_end, w_end, t_end
        return True
    return False


# --- the loop ----------------------------------------------------------------------------------------------------

def run_single_axle(axles, body, sv, demands, applied, drive, drive_torque, t0s, load_transfer, has_transfer,
                    min_share, min_edge, step_angle, record_angles, out_w, out_T, out_angle, out_M, out_adhesion,
                    out_slip, out_v, out_x, sample, steps_per_sample, countdown, k_out, k0, k1,
                    slips, axc, t01s, simultaneous, period, step_base, acc, totals, out_flags, onset_buf,
                    n_onsets):
    """`stick_loop.run_sticking`'s contract (its arguments; `axc`, `simultaneous` unused) for the one axle of
    the single-axle kernel; returns (the first step not taken (k1 if all were), countdown, k_out, n_onsets)."""
    ax = axles[0]
    dt = body[0]
    half_dt = 0.5 * dt
    t0, t01 = t0s[0], t01s[0]
    res = np.empty(8)
    scalars = np.empty(2)
    ws_in, ws_o, Ts_o, slip_o, wimp_o, ev_o, first_o = (np.empty(1), np.empty(1), np.empty(1), np.empty(1),
                                                        np.empty(1), np.empty(1), np.empty(1))
    for k in range(k0, k1):
        drive_step(drive, demands, k, sv, applied, drive_torque)
        v, w, T = sv[0], sv[3], sv[4]
        # an axle may reach a track edge in this step: Plant._track_step splits it
        if sv[1] + dt * (2.0 * abs(v) + 1.0) >= min_edge:
            return k, countdown, k_out, n_onsets
        torque = applied[k, 0]
        if _fast_stick(ax, v, w, T, torque, t0, res):
            # SingleAxleKernel.stick_step's impulses and Plant._fast_stick's bookkeeping
            neg = -torque
            sv[6] += dt * (ax[AX_M_OPR] + (0.0 if 0.0 > neg else neg))  # max(-torque, 0.0)
            sv[5] += half_dt * (w + res[1])
            sv[2] += dt * _resistance(ax, v)
            sv[1] += half_dt * (v + res[0])
            sv[0], sv[3], sv[4] = res[0], res[1], res[2]
        else:
            if not slips or n_onsets + 1 > onset_buf.shape[0]:
                return k, countdown, k_out, n_onsets
            if not _general_step(ax, v, w, T, torque, dt, t0, t01, res):
                return k, countdown, k_out, n_onsets  # solver._general_step in Python
            # Plant._general's bookkeeping; a slip distance is the slip flag of this law
            ws_in[0] = w
            ws_o[0], Ts_o[0], slip_o[0], wimp_o[0], ev_o[0], first_o[0] = res[1], res[2], res[3], res[4], res[6], res[7]
            scalars[0], scalars[1] = res[0], res[5]
            n_onsets = book_step(sv, acc, onset_buf, n_onsets, step_base + k, dt, v, scalars, ws_in, ws_o, Ts_o,
                                 slip_o, wimp_o, ev_o, first_o, slip_o)
        countdown, k_out = end_step(sv, applied, k, k_out, countdown, sample, steps_per_sample, record_angles,
                                    step_angle, t0s, load_transfer, has_transfer, min_share, period, acc,
                                    totals, out_w, out_T, out_angle, out_M, out_adhesion, out_slip, out_flags,
                                    out_v, out_x)
    return k1, countdown, k_out, n_onsets


def run_single_packed(axles, body, axc, drive, transfer, f, ints, scal, demands, applied, step_angle, out, out_vx,
                      out_flags, onset_buf, times):
    """`run_single_axle` over `Plant`'s packed arrays, as `stick_loop.run_packed` runs `run_sticking`: one
    call of 16 arguments instead of 39 (numba checks each argument's type at a call from Python, so the live
    loop's one-period call costs about half)."""
    n = axles.shape[0]
    sv, drive_torque, acc, totals, t0s, t01s = packed_views(f, n)
    packed_begin(f, n, ints, out, demands, times)
    k, countdown, k_out, n_onsets = run_single_axle(
        axles, body, sv, demands, applied, drive, drive_torque, t0s, transfer, ints[I_HAS_TRANSFER] != 0,
        scal[S_MIN_SHARE], scal[S_MIN_EDGE], step_angle, ints[I_RECORD] != 0, out[0], out[2], out[1], out[5],
        out[3], out[4], out_vx[0], out_vx[1], ints[I_SAMPLE] != 0, ints[I_STEPS_PER_SAMPLE], ints[I_COUNTDOWN],
        ints[I_K_OUT], ints[I_K0], ints[I_K1], True, axc, t01s, scal[S_SIMULTANEOUS], scal[S_PERIOD],
        ints[I_STEP_BASE], acc, totals, out_flags, onset_buf, 0)
    return k, countdown, k_out, n_onsets, packed_end(f, n, k, demands, applied, scal)
