"""Polach's law in `Plant.advance` as one compiled loop, when numba is installed (optional).

The reference step of Polach's law (`polach_step.polach_vehicle_step`: TR-BDF2, semismooth Newton on an
arrowhead Jacobian, the bracketing fallback, the load-transfer fixed point) costs ~0.5 ms a step for four axles
in pure Python, 200x the paper's law in `stick_loop`.  `run_polach` is that step, the drive of `drive.Drive`
before it and the bookkeeping of `Plant._general` after it, as a loop over steps compiled by numba.  It takes
every step but one that may reach a track edge (`Plant._track_step` splits that one in Python), so a run
leaves the loop only near an edge.

Compiled twin of `polach_step.polach_vehicle_step` (same IEEE operations in the same order, numba without
fast-math; the law's scalar function `polach_rates.creep_force_rates`, `solver._coulomb` and the drive and sampling
of `loop_parts` are compiled as they are, not copied); tests/test_polach_loop.py holds the twin to the reference bit for bit over whole runs.
numba stays optional: without it (or with RAILGRIP_NUMBA=0) `compiled()` returns None and `Plant` runs the
pure-Python step.  The compiled code is cached next to this file (numba's cache=True).

What a step costs (docs/contact_models.md, "The compiled loop"; `bench/bench_polach_loop.py --floor`): the law's
evaluations, ~6 per axle, are most of it.  Two things keep the rest small without changing a bit: the helpers
run without numba's reference counts (`loop_parts.compile_in`'s `borrowed`: numba would count the references of
every array argument and view at each call, an atomic operation each, ~30 % of a step), and a step's start
evaluation is the step before's end evaluation when its arguments are the same bits (`_start_rates`; the
reference evaluates it again).

Arrays (float64): `axles` (N, 7) per axle (r [m], J [kg·m²], M_opr [N·m], B [s/m], k_A, k_S, kappa [N]) and
`body` (M_v [kg], Davis A [N], B [N·s/m], C [N·s²/m²], dt [s], v_min [m/s]), both from
`polach.Polach.stick_constants`; the state vector `sv` and the drive vector as in `stick_loop`.
"""

from __future__ import annotations

import math

import numpy as np

from .loop_parts import book_step, compile_in, drive_step, end_step
from .polach_rates import creep_force_rates, falling
from .polach_step import BISECTIONS, D, FORCE_BOUND, GAMMA, MAX_LOAD_PASSES, MAX_NEWTON, NEWTON_TOLERANCE, W
from .solver import _coulomb

_COMPILED = None  # {name: compiled function} once built; {} when numba is missing or switched off

# Rows of the per-step scratch matrix (ROWS, N): one allocation per loop call, none per step.
(_F1, _FW1, _FV1, _F2, _FW2, _FV2, _F3, _FW3, _FV3, _W2, _W3, _WHAT2, _WHAT3, _WB2, _WB3, _K, _GUESS, _P0, _PINF,
 _SHARES, _NEW, _G, _AII, _AIV, _FMAX, _DRIVE, _RESIST, _EP0, _EPINF) = range(29)
_ROWS = 29


def _build() -> dict:
    global _COMPILED
    if _COMPILED is None:
        # the scalar leaves and `_rates` inlined by numba (~10 % and ~5 % faster); inlining the stages too
        # compiles for minutes.  The helpers come first: the compiled callers resolve them through this module's
        # globals.  All but the two entries, which allocate, run without reference counts (`borrowed`).
        _COMPILED = compile_in(globals(), inlined=("creep_force_rates", "falling", "_coulomb", "_resistance",
                                                   "_same", "_same_nonzero", "_rates"),
                               called=("_start_rates", "_shares", "_stage_newton",
                                       "_wheel_root", "_body_residual", "_stage_bracketed", "_stage",
                                       "_solve_with_load", "_step", "polach_step", "_run"),
                               entries=("run_polach", "polach_step"),
                               borrowed=("_start_rates", "_shares", "_stage_newton", "_wheel_root",
                                         "_body_residual", "_stage_bracketed", "_stage", "_solve_with_load",
                                         "_step", "_run"))
    return _COMPILED


def compiled():
    """The compiled `run_polach`, or None when numba is not installed or RAILGRIP_NUMBA=0."""
    return _build().get("run_polach")


def compiled_step():
    """The compiled `polach_step` (one step, for the tests), or None without numba."""
    return _build().get("polach_step")


# --- one step: the twin of polach_step.polach_vehicle_step ------------------------------------------------------

def _rates(axles, ws, v, p0s, pinfs, vmin, F, Fw, Fv):
    """`polach_step._Axles.forces` into F, Fw, Fv."""
    for i in range(axles.shape[0]):
        F[i], Fw[i], Fv[i] = creep_force_rates(axles[i, 0] * ws[i] - v, v, p0s[i], pinfs[i], axles[i, 3],
                                               axles[i, 4], axles[i, 5], axles[i, 6], vmin)


def _same(a, b):
    """a and b are the same float64, bit for bit (0.0 and -0.0 differ; no NaN reaches here)."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


def _same_nonzero(a, b):
    """a == b and neither is zero: then the same bits, and the same as the argument `_stage` evaluated at (it
    keeps the end value of an unknown that equals it, and 0.0 == -0.0)."""
    return a == b and a != 0.0


def _start_rates(axles, w0, v, p0s, pinfs, vmin, F, Fw, Fv, wk, end):
    """`_rates` at a step's start, or the previous step's end evaluation (rows _F3, _FW3, _FV3 of wk) where it
    had the same arguments (_W3, end[1], _EP0, _EPINF), bit for bit: the same function of the same bits gives
    the same bits, so the copy is that evaluation.  end[0] = 1 if the rows hold one."""
    n = axles.shape[0]
    same = end[0] != 0.0 and _same_nonzero(v, end[1])
    for i in range(n):
        if not (_same_nonzero(w0[i], wk[_W3, i]) and _same(p0s[i], wk[_EP0, i]) and _same(pinfs[i], wk[_EPINF, i])):
            same = False
    if same:
        for i in range(n):
            F[i], Fw[i], Fv[i] = wk[_F3, i], wk[_FW3, i], wk[_FV3, i]
    else:
        _rates(axles, w0, v, p0s, pinfs, vmin, F, Fw, Fv)


def _stage_newton(axles, w_hat, k, wb, v_hat, c_v, vb, p0s, pinfs, vmin, ws, v, F, Fw, Fv, g_s, aii_s, aiv_s):
    """`polach_step._stage`'s Newton loop on ws (in place) from v; returns (v, converged)."""
    n = axles.shape[0]
    for _ in range(MAX_NEWTON):
        _rates(axles, ws, v, p0s, pinfs, vmin, F, Fw, Fv)
        sum_f = 0.0
        for i in range(n):
            sum_f += F[i]
        z_v = v_hat + c_v * sum_f
        act_v = 1.0 if abs(z_v) > vb else 0.0
        g_v = v - _coulomb(z_v, vb)
        schur = 1.0
        rhs = -g_v
        for i in range(n):
            z = w_hat[i] - k[i] * F[i]
            act = 1.0 if abs(z) > wb[i] else 0.0
            g = ws[i] - _coulomb(z, wb[i])
            dF_domega = axles[i, 0] * Fw[i]
            dF_dv = Fv[i] - Fw[i]
            a_ii = 1.0 + act * k[i] * dF_domega
            a_iv = act * k[i] * dF_dv
            a_vi = -act_v * c_v * dF_domega
            schur -= act_v * c_v * dF_dv
            schur -= a_vi * a_iv / a_ii
            rhs -= a_vi * (-g) / a_ii
            g_s[i], aii_s[i], aiv_s[i] = g, a_ii, a_iv
        dv = rhs / schur
        step = abs(dv)
        v += dv
        for i in range(n):
            d = (-g_s[i] - aiv_s[i] * dv) / aii_s[i]
            ws[i] += d
            x = abs(axles[i, 0] * d)
            if x > step:  # Python's max(step, x)
                step = x
        if step <= NEWTON_TOLERANCE * (1.0 + abs(v)):
            return v, True
    return v, False


def _wheel_root(axles, i, v, w_hat, k, wb, p0s, pinfs, vmin, f_max):
    """`_stage_bracketed`'s wheel(i, v): the root of omega - Coulomb(w_hat - k F) by `polach_step._bisect`."""
    r, decay, ka, ks, kappa = axles[i, 0], axles[i, 3], axles[i, 4], axles[i, 5], axles[i, 6]
    lo = _coulomb(w_hat[i] - k[i] * f_max[i], wb[i])
    hi = _coulomb(w_hat[i] + k[i] * f_max[i], wb[i])
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        if not (lo < mid and mid < hi) or hi - lo <= 1e-15 * (1.0 + abs(mid)):
            break
        f = creep_force_rates(r * mid - v, v, p0s[i], pinfs[i], decay, ka, ks, kappa, vmin)[0]
        if mid - _coulomb(w_hat[i] - k[i] * f, wb[i]) > 0.0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def _body_residual(axles, v, w_hat, k, wb, v_hat, c_v, vb, p0s, pinfs, vmin, f_max):
    total = 0.0
    for i in range(axles.shape[0]):
        w = _wheel_root(axles, i, v, w_hat, k, wb, p0s, pinfs, vmin, f_max)
        total += creep_force_rates(axles[i, 0] * w - v, v, p0s[i], pinfs[i], axles[i, 3], axles[i, 4],
                                   axles[i, 5], axles[i, 6], vmin)[0]
    return v - _coulomb(v_hat + c_v * total, vb)


def _stage_bracketed(axles, w_hat, k, wb, v_hat, c_v, vb, p0s, pinfs, vmin, ws, f_max):
    """`polach_step._stage_bracketed` up to its end projection: ws filled, returns v."""
    n = axles.shape[0]
    sum_max = 0.0
    for i in range(n):
        p0, pinf = p0s[i], pinfs[i]
        f_max[i] = FORCE_BOUND * (pinf if pinf > p0 else p0)  # Python's max(p0, pinf)
        sum_max += f_max[i]
    lo = _coulomb(v_hat - c_v * sum_max, vb)
    hi = _coulomb(v_hat + c_v * sum_max, vb)
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        if not (lo < mid and mid < hi) or hi - lo <= 1e-15 * (1.0 + abs(mid)):
            break
        if _body_residual(axles, mid, w_hat, k, wb, v_hat, c_v, vb, p0s, pinfs, vmin, f_max) > 0.0:
            hi = mid
        else:
            lo = mid
    v = 0.5 * (lo + hi)
    for i in range(n):
        ws[i] = _wheel_root(axles, i, v, w_hat, k, wb, p0s, pinfs, vmin, f_max)
    return v


def _stage(axles, w_hat, k, wb, v_hat, c_v, vb, p0s, pinfs, vmin, guess, v, ws, F, Fw, Fv, wk):
    """`polach_step._stage` (with its bracketing fallback): ws, F, Fw, Fv filled at the end; returns v."""
    n = axles.shape[0]
    for i in range(n):
        ws[i] = guess[i]
    v, converged = _stage_newton(axles, w_hat, k, wb, v_hat, c_v, vb, p0s, pinfs, vmin, ws, v, F, Fw, Fv,
                                 wk[_G], wk[_AII], wk[_AIV])
    if not converged:
        v = _stage_bracketed(axles, w_hat, k, wb, v_hat, c_v, vb, p0s, pinfs, vmin, ws, wk[_FMAX])
    # the Coulomb projections at the converged forces; one more evaluation if a held element's zero moved them
    _rates(axles, ws, v, p0s, pinfs, vmin, F, Fw, Fv)
    total = 0.0
    for i in range(n):
        total += F[i]
    v_end = _coulomb(v_hat + c_v * total, vb)
    moved = v_end != v
    for i in range(n):
        w_end = _coulomb(w_hat[i] - k[i] * F[i], wb[i])
        if w_end != ws[i]:
            moved = True
        ws[i] = w_end
    if moved:
        _rates(axles, ws, v_end, p0s, pinfs, vmin, F, Fw, Fv)
    return v_end


def _shares(c_q, forces, min_share, out):
    """`vehicle.load_shares` into out."""
    total = 0.0
    for f in forces:
        total += f
    effort = 2.0 * total
    for i in range(c_q.shape[0]):
        q = 1.0 + c_q[i] * effort
        out[i] = q if q > min_share else min_share  # Python's max(MIN_LOAD_SHARE, q)


def _solve_with_load(axles, kind, w0, w_hat, k, wb, v_hat, c_v, vb, t0s, t01s, c_q, has_transfer, min_share,
                     vmin, guess, v_guess, forces_guess, ws, F, Fw, Fv, wk, end):
    """`polach_step._solve_with_load` around the start evaluation (kind 0: F at (w0, v_guess), `_start_rates`)
    or a stage (kind 1); returns the stage's v (v_guess for kind 0)."""
    if not has_transfer:
        if kind == 0:
            _start_rates(axles, w0, v_guess, t0s, t01s, vmin, F, Fw, Fv, wk, end)
            return v_guess
        return _stage(axles, w_hat, k, wb, v_hat, c_v, vb, t0s, t01s, vmin, guess, v_guess, ws, F, Fw, Fv, wk)
    n = axles.shape[0]
    shares, new, p0s, pinfs = wk[_SHARES], wk[_NEW], wk[_P0], wk[_PINF]
    _shares(c_q, forces_guess, min_share, shares)
    v = v_guess
    for _ in range(MAX_LOAD_PASSES):
        for i in range(n):
            p0s[i] = t0s[i] * shares[i]
            pinfs[i] = t01s[i] * shares[i]
        if kind == 0:
            _start_rates(axles, w0, v_guess, p0s, pinfs, vmin, F, Fw, Fv, wk, end)
        else:
            v = _stage(axles, w_hat, k, wb, v_hat, c_v, vb, p0s, pinfs, vmin, guess, v_guess, ws, F, Fw, Fv, wk)
        _shares(c_q, F, min_share, new)
        same = True
        for i in range(n):
            if new[i] != shares[i]:
                same = False
            shares[i] = new[i]
        if same:
            return v
    return v


def _resistance(body, speed):
    s = abs(speed)
    return body[1] + s * (body[2] + s * body[3])


def polach_step(axles, body, v0, w0, T0, torques, t0s, t01s, c_q, has_transfer, min_share, wk, ws_out, Ts_out,
                slip_out, wimp_out, ev_out, first_out, slipping_out, scalars):
    """`polach_step.polach_vehicle_step` for one step of dt = body[4]: the end state in ws_out, Ts_out and
    scalars[0] (v), the result in slip_out, wimp_out, ev_out, first_out, slipping_out and scalars[1] (the
    body's Coulomb impulse).  wk is the (ROWS, N) scratch matrix."""
    _step(axles, body, v0, w0, T0, torques, t0s, t01s, c_q, has_transfer, min_share, wk, np.zeros(2), ws_out,
          Ts_out, slip_out, wimp_out, ev_out, first_out, slipping_out, scalars)


def _step(axles, body, v0, w0, T0, torques, t0s, t01s, c_q, has_transfer, min_share, wk, end, ws_out, Ts_out,
          slip_out, wimp_out, ev_out, first_out, slipping_out, scalars):
    """`polach_step`.  end = [1 if the rows _F3, _FW3, _FV3 of wk hold the end evaluation of the step before
    (0 at a loop call's first step), its v]: the start evaluation reuses it where its arguments are the same
    bits (`_start_rates`), and this step leaves its own there."""
    n = axles.shape[0]
    M, h, vmin = body[0], body[4], body[5]
    drive, resist = wk[_DRIVE], wk[_RESIST]
    for i in range(n):
        m = torques[i]
        drive[i] = m if m > 0.0 else 0.0
        resist[i] = axles[i, 2] + (-m if m < 0.0 else 0.0)
    F1, Fw1, Fv1 = wk[_F1], wk[_FW1], wk[_FV1]
    F2, Fw2, Fv2 = wk[_F2], wk[_FW2], wk[_FV2]
    F3, Fw3, Fv3 = wk[_F3], wk[_FW3], wk[_FV3]
    w2, w3, k, guess = wk[_W2], wk[_W3], wk[_K], wk[_GUESS]
    w_hat2, w_hat3, wb2, wb3 = wk[_WHAT2], wk[_WHAT3], wk[_WB2], wk[_WB3]

    # Stage 1: the forces at the start, at the loads of those very forces.
    _solve_with_load(axles, 0, w0, w_hat2, k, wb2, 0.0, 0.0, 0.0, t0s, t01s, c_q, has_transfer, min_share, vmin,
                     guess, v0, T0, w2, F1, Fw1, Fv1, wk, end)
    r1 = _resistance(body, v0)
    sum_f1 = 0.0
    for i in range(n):
        sum_f1 += F1[i]

    # Stage 2: trapezoidal over gamma h.
    hg = GAMMA * h
    for i in range(n):
        rr, JJ = axles[i, 0], axles[i, 1]
        k[i] = 2.0 * rr * D * h / JJ
        w_hat2[i] = w0[i] + hg * drive[i] / JJ - k[i] * F1[i]
        wb2[i] = hg * resist[i] / JJ
        guess[i] = w0[i] + hg * (drive[i] - 2.0 * rr * F1[i]) / JJ
    c2 = 2.0 * D * h / M
    v_hat2 = v0 + c2 * sum_f1
    vb2 = hg * r1 / M
    v2 = _solve_with_load(axles, 1, w0, w_hat2, k, wb2, v_hat2, c2, vb2, t0s, t01s, c_q, has_transfer, min_share,
                          vmin, guess, v0, F1, w2, F2, Fw2, Fv2, wk, end)
    r2 = _resistance(body, v2)
    r3 = _resistance(body, v2 + (1.0 - GAMMA) / GAMMA * (v2 - v0))
    sum_f2 = 0.0
    for i in range(n):
        sum_f2 += F2[i]

    # Stage 3: BDF2 to the end of the step.
    for i in range(n):
        rr, JJ = axles[i, 0], axles[i, 1]
        w_hat3[i] = w0[i] + h * drive[i] / JJ - 2.0 * rr * W * h * (F1[i] + F2[i]) / JJ
        wb3[i] = h * resist[i] / JJ
        guess[i] = w0[i] + (w2[i] - w0[i]) / GAMMA
    c3 = 2.0 * D * h / M
    v_hat3 = v0 + 2.0 * W * h * (sum_f1 + sum_f2) / M
    vb3 = h * (W * r1 + W * r2 + D * r3) / M
    v3 = _solve_with_load(axles, 1, w0, w_hat3, k, wb3, v_hat3, c3, vb3, t0s, t01s, c_q, has_transfer, min_share,
                          vmin, guess, v0 + (v2 - v0) / GAMMA, F2, w3, F3, Fw3, Fv3, wk,
                          end)

    sum_f3 = 0.0
    for i in range(n):
        rr = axles[i, 0]
        c1 = rr * w0[i] - v0
        cg = rr * w2[i] - v2
        ce = rr * w3[i] - v3
        slip_out[i] = h * (W * c1 + W * cg + D * ce)
        wimp_out[i] = axles[i, 1] * (w_hat3[i] - k[i] * F3[i] - w3[i])
        g0, g3 = Fw1[i], Fw3[i]
        onset = not falling(c1, g0) and falling(ce, g3)
        ev_out[i] = 1.0 if onset else 0.0
        first_out[i] = g0 / (g0 - g3) if onset else -1.0
        slipping_out[i] = 1.0 if falling(ce, g3) or falling(cg, Fw2[i]) else 0.0
        ws_out[i] = w3[i]
        Ts_out[i] = F3[i]
        sum_f3 += F3[i]
    scalars[0] = v3
    scalars[1] = M * (v_hat3 + c3 * sum_f3 - v3)
    for i in range(n):  # the grips of F3, Fw3, Fv3 (w3 and v3 are their other arguments)
        wk[_EP0, i] = wk[_P0, i] if has_transfer else t0s[i]
        wk[_EPINF, i] = wk[_PINF, i] if has_transfer else t01s[i]
    end[0], end[1] = 1.0, v3


# --- the loop ---------------------------------------------------------------------------------------------------

def run_polach(axles, body, sv, demands, applied, drive, drive_torque, t0s, load_transfer, has_transfer,
               min_share, min_edge, step_angle, record_angles, out_w, out_T, out_angle, out_M, out_adhesion,
               out_slip, out_v, out_x, sample, steps_per_sample, countdown, k_out, k0, k1,
               slips, axc, t01s, simultaneous, period, step_base, acc, totals, out_flags, onset_buf, n_onsets):
    """Take steps k0, k0+1, ... < k1 under Polach's law; returns (the first step not taken (k1 if all were),
    countdown, k_out, n_onsets).  The call of `stick_loop.run_sticking` (its arguments and their meaning; `axles`
    and `body` are Polach's, above; `axc`, `slips` and `simultaneous` are not used): a step that may reach a
    track edge, or whose onsets could overflow onset_buf, is left to the caller with its drive stepped.
    The operations are those of `drive.Drive.step`, `polach_vehicle_step`, `Plant._general` and the sampling
    in `Plant.advance`, in order (`loop_parts`)."""
    n_axles = axles.shape[0]
    return _run(axles, body, sv, demands, applied, drive, drive_torque, t0s, load_transfer, has_transfer, min_share,
                min_edge, step_angle, record_angles, out_w, out_T, out_angle, out_M, out_adhesion, out_slip, out_v,
                out_x, sample, steps_per_sample, countdown, k_out, k0, k1, t01s, period, step_base, acc, totals,
                out_flags, onset_buf, n_onsets, np.empty((_ROWS, n_axles)), np.empty((10, n_axles)), np.zeros(4))


def _run(axles, body, sv, demands, applied, drive, drive_torque, t0s, load_transfer, has_transfer, min_share,
         min_edge, step_angle, record_angles, out_w, out_T, out_angle, out_M, out_adhesion, out_slip, out_v, out_x,
         sample, steps_per_sample, countdown, k_out, k0, k1, t01s, period, step_base, acc, totals, out_flags,
         onset_buf, n_onsets, wk, io, scal):
    """`run_polach`'s loop on the scratch it allocated: wk (ROWS, N), io (10, N) the step's inputs and outputs,
    scal [v_end, body impulse, `_step`'s end]."""
    n_axles = axles.shape[0]
    dt = body[4]
    w0, t0 = 3, 3 + n_axles
    ws_in, Ts_in, torques, ws_o, Ts_o, slip_o, wimp_o, ev_o, first_o, slipping_o = (
        io[0], io[1], io[2], io[3], io[4], io[5], io[6], io[7], io[8], io[9])
    scalars, end = scal[0:2], scal[2:4]
    for k in range(k0, k1):
        drive_step(drive, demands, k, sv, applied, drive_torque)
        v = sv[0]
        if sv[1] + dt * (2.0 * abs(v) + 1.0) >= min_edge or n_onsets + n_axles > onset_buf.shape[0]:
            return k, countdown, k_out, n_onsets
        for i in range(n_axles):
            ws_in[i] = sv[w0 + i]
            Ts_in[i] = sv[t0 + i]
            torques[i] = applied[k, i]
        _step(axles, body, v, ws_in, Ts_in, torques, t0s, t01s, load_transfer, has_transfer, min_share, wk, end,
              ws_o, Ts_o, slip_o, wimp_o, ev_o, first_o, slipping_o, scalars)
        n_onsets = book_step(sv, acc, onset_buf, n_onsets, step_base + k, dt, v, scalars, ws_in, ws_o, Ts_o,
                             slip_o, wimp_o, ev_o, first_o, slipping_o)
        countdown, k_out = end_step(sv, applied, k, k_out, countdown, sample, steps_per_sample, record_angles,
                                     step_angle, t0s, load_transfer, has_transfer, min_share, period, acc,
                                     totals, out_w, out_T, out_angle, out_M, out_adhesion, out_slip, out_flags,
                                     out_v, out_x)
    return k1, countdown, k_out, n_onsets
