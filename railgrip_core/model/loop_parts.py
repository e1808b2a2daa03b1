"""Parts that any compiled loop of `Plant.advance` runs around its contact law's step (numba-compilable).

`drive_step` is the compiled twin of `drive.Drive.step` for one physics step, `book_step` of `Plant._general`'s
bookkeeping after the law's step, `end_step` (with `write_sample`) of the wheel angles and the sampling at a period's end in `Plant.advance` (with `Plant.current_grips`' adhesion limit); the loops compile them with
numba (`polach_loop`), and tests/test_polach_loop.py holds the runs through them to the pure-Python path bit
for bit.  The arrays are those of `stick_loop`: the state vector sv = [v, x, body impulse, omega_1..N, T_1..N,
angle_1..N, wheel impulse_1..N] and the drive vector [on, limited, M_max, P_max, end weight, mean weight].
"""

from __future__ import annotations

import os

import numpy as np


def compile_in(namespace: dict, inlined, called, entries, borrowed=()) -> dict:
    """Compile a loop module's functions with numba in place: the PARTS, `inlined` (inlined into their
    callers) and `called` (compiled on their own) replaced in `namespace` (the module's globals, through which compiled callers
    resolve them), then {name: compiled} of `entries`.  {} when numba is missing or RAILGRIP_NUMBA=0 (the
    pure-Python path runs).  Compiled code is cached next to the module (numba's cache=True).

    `borrowed`: those of `called` that only read and write arrays their caller holds (they allocate none, and
    return or keep none, not even a view) compile without numba's reference counting (its `_nrt=False`):
    numba otherwise increments and decrements the count of every array argument and view at each call, an
    atomic operation each, ~30 % of a Polach step (docs/contact_models.md).  The floating-point operations
    are the same."""
    if os.environ.get("RAILGRIP_NUMBA", "1") == "0":
        return {}
    try:
        import numba
    except ImportError:
        return {}
    inline = numba.njit(cache=True, nogil=True, inline="always")
    jit = numba.njit(cache=True, nogil=True)
    namespace.update(compiled_parts())
    for name in inlined:
        namespace[name] = inline(namespace[name])
    unmanaged = numba.njit(cache=True, nogil=True, _nrt=False)
    for name in called:
        namespace[name] = (unmanaged if name in borrowed else jit)(namespace[name])
    return {name: namespace[name] if name in called else jit(namespace[name]) for name in entries}


PARTS = ("drive_step", "book_step", "write_sample", "end_step")
# the packed entries' parts: they return views or allocate, so they keep numba's reference counting
MANAGED_PARTS = ("_block_sum", "_pairwise_sum", "packed_views", "packed_begin", "packed_end")
_COMPILED_PARTS: dict = {}


def compiled_parts() -> dict:
    """{name: compiled} of this module's PARTS and MANAGED_PARTS, compiled once in this module's own globals,
    through which they call each other (`end_step` calls `write_sample`); a loop module puts them in its
    globals.  PARTS only read and write their callers' arrays: compiled without reference counts
    (`compile_in`'s `borrowed`)."""
    if not _COMPILED_PARTS:
        import numba

        unmanaged = numba.njit(cache=True, nogil=True, _nrt=False)
        managed = numba.njit(cache=True, nogil=True)
        for name in PARTS + MANAGED_PARTS:
            globals()[name] = (unmanaged if name in PARTS else managed)(globals()[name])
            _COMPILED_PARTS[name] = globals()[name]
    return _COMPILED_PARTS


def drive_step(drive, demands, k, sv, applied, drive_torque):
    """Fill applied[k] (the mean applied torque of step k [N·m]) from demands[k], and step the drive's state
    drive_torque: `drive.Drive.step` with omega of the state vector (power limit), or the demand when off."""
    n_axles = drive_torque.shape[0]
    if drive[0] != 0.0:
        limited, m_max, p_max, end_w, mean_w = drive[1] != 0.0, drive[2], drive[3], drive[4], drive[5]
        for i in range(n_axles):
            d = demands[k, i]
            if limited:
                cap = m_max
                if p_max > 0.0:
                    w = sv[3 + i]
                    speed = w if w >= 0.0 else -w
                    if speed > 0.0 and speed * cap > p_max:
                        cap = p_max / speed
                if d > cap:
                    d = cap
                elif d < -cap:
                    d = -cap
            m = drive_torque[i]
            applied[k, i] = d + (m - d) * mean_w
            drive_torque[i] = d + (m - d) * end_w
    else:
        for i in range(n_axles):
            applied[k, i] = demands[k, i]


def book_step(sv, acc, onset_buf, n_onsets, step, dt, v, scalars, ws_in, ws_o, Ts_o, slip_o, wimp_o, ev_o,
              first_o, slipping_o):
    """`Plant._general`'s bookkeeping of a full step (number `step`) for a law with its own slip flag: the
    period's slip distance, flags and onsets (each onset's (axle, time [s]) into onset_buf), the impulses, the
    wheel angles and x (trapezoidal), and the end state (scalars = [v_end, body impulse]); returns n_onsets."""
    n_axles = ws_in.shape[0]
    w0, t0, ang0, imp0 = 3, 3 + n_axles, 3 + 2 * n_axles, 3 + 3 * n_axles
    v_end = scalars[0]
    for i in range(n_axles):
        acc[0, i] += slip_o[i]
        if slipping_o[i] != 0.0:
            acc[2, i] = 1.0
        if ev_o[i] != 0.0:
            acc[1, i] += ev_o[i]
            onset_buf[n_onsets, 0] = i
            onset_buf[n_onsets, 1] = (step + 0.0 + first_o[i] * dt / dt) * dt
            n_onsets += 1
        sv[imp0 + i] += wimp_o[i]
        sv[ang0 + i] += 0.5 * dt * (ws_in[i] + ws_o[i])
        sv[w0 + i] = ws_o[i]
        sv[t0 + i] = Ts_o[i]
    sv[2] += scalars[1]
    sv[1] += 0.5 * dt * (v + v_end)
    sv[0] = v_end
    return n_onsets


def write_sample(sv, applied, k, k_out, t0s, load_transfer, has_transfer, min_share, period, acc, totals,
                 out_w, out_T, out_angle, out_M, out_adhesion, out_slip, out_flags, out_v, out_x):
    """Row k_out of the samples at the end of step k (the period's last), and the period's accumulators acc
    (slip distance [m], onsets, flags) moved into the run's totals."""
    n_axles = t0s.shape[0]
    w0, t0, ang0 = 3, 3 + n_axles, 3 + 2 * n_axles
    total = 0.0
    for i in range(n_axles):
        total += sv[t0 + i]
    effort = 2.0 * total
    for i in range(n_axles):
        out_w[k_out, i] = sv[w0 + i]
        out_T[k_out, i] = sv[t0 + i]
        out_angle[k_out, i] = sv[ang0 + i]
        out_M[k_out, i] = applied[k, i]
        limit = t0s[i]  # Plant.current_grips: T0 at the load of the end forces
        if has_transfer:
            q = 1.0 + load_transfer[i] * effort
            limit = limit * (q if q > min_share else min_share)
        out_adhesion[k_out, i] = limit
        out_slip[k_out, i] = acc[0, i] / period
        if acc[2, i] != 0.0:
            out_flags[k_out, i] = 1
        totals[0, i] += acc[0, i]
        totals[1, i] += acc[1, i]
        acc[0, i] = 0.0
        acc[1, i] = 0.0
        acc[2, i] = 0.0
    out_v[k_out] = sv[0]
    out_x[k_out] = sv[1]


def end_step(sv, applied, k, k_out, countdown, sample, steps_per_sample, record_angles, step_angle, t0s,
             load_transfer, has_transfer, min_share, period, acc, totals, out_w, out_T, out_angle, out_M,
             out_adhesion, out_slip, out_flags, out_v, out_x):
    """The end of step k in a loop: the wheel angles for the tooth wheels (`record_angles`), and at a period's
    end, when the loop samples (`sample`), sample row k_out (`write_sample`); returns (countdown, k_out)."""
    if record_angles:
        ang0 = 3 + 2 * t0s.shape[0]
        for i in range(t0s.shape[0]):
            step_angle[k, i] = sv[ang0 + i]
    countdown -= 1
    if countdown == 0 and sample:
        write_sample(sv, applied, k, k_out, t0s, load_transfer, has_transfer, min_share, period, acc, totals,
                     out_w, out_T, out_angle, out_M, out_adhesion, out_slip, out_flags, out_v, out_x)
        k_out += 1
        countdown = steps_per_sample
    return countdown, k_out


# --- a packed call: the loop's arrays in a few (Plant._run_loop) ---------------------------------------------

# ints of a packed entry (`stick_loop.run_packed`, `single_axle_loop.run_single_packed`): what each slot holds
# (Plant._run_loop fills them in this order)
I_HAS_TRANSFER, I_RECORD, I_SAMPLE, I_STEPS_PER_SAMPLE, I_COUNTDOWN, I_K_OUT, I_K0, I_K1, I_STEP_BASE, \
    I_FRESH, I_FIRST_STEP, I_DT_NS, I_SIZE = range(13)
# floats of a packed entry
S_MIN_SHARE, S_MIN_EDGE, S_SIMULTANEOUS, S_PERIOD, S_DT, S_SIZE = range(6)



def packed_views(f, n):
    """The parts of the work vector f (`stick_loop.work_layout`) a loop takes: (sv, drive torque, the period's
    accumulators acc (3, n), the run's totals (2, n), T0s, T01s) as views."""
    o = 0
    sv = f[o:o + 3 + 4 * n]
    o += 3 + 4 * n
    drive_torque = f[o:o + n]
    o += n
    acc = f[o:o + 3 * n].reshape((3, n))
    o += 3 * n
    totals = f[o:o + 2 * n].reshape((2, n))
    o += 2 * n
    t0s = f[o:o + n]
    o += n
    t01s = f[o:o + n]
    return sv, drive_torque, acc, totals, t0s, t01s


def packed_begin(f, n, ints, out, demands, times):
    """A packed call's start.  With ints[I_FRESH] (the first run of a call): the period accumulators are zeroed,
    the demand rows of the samples and the sample times [ns] are written (`Plant.advance`'s
    `demands[per - 1::per]` and `(first + per * (1..n)) * dt_ns`).  out (7, n_samples, N): wheel speed, wheel
    angle, tangential force, adhesion force, slip velocity, applied torque, demand; times (n_samples,) int64."""
    per = ints[I_STEPS_PER_SAMPLE]
    if ints[I_FRESH] != 0:
        for i in range(3 * n):
            f[3 + 5 * n + i] = 0.0
        for j in range(out.shape[1]):
            for i in range(n):
                out[6, j, i] = demands[(j + 1) * per - 1, i]
            times[j] = (ints[I_FIRST_STEP] + per * (j + 1)) * ints[I_DT_NS]


def packed_end(f, n, k, demands, applied, scal):
    """A packed call's end: when the steps reached the end of the call (k == len(demands)), the call's drive
    impulse dt * sum(max(applied, 0)) is added to the work vector's drive impulses with numpy's summation order
    (`_pairwise_sum`), as `Plant.advance` adds it.  Returns whether it was added."""
    n_steps = demands.shape[0]
    if k != n_steps:
        return False
    drive_impulse = f[3 + 12 * n:3 + 13 * n]
    dt = scal[S_DT]
    column = np.empty(n_steps)
    for i in range(n):
        for j in range(n_steps):
            m = applied[j, i]
            column[j] = m if m > 0.0 or m != m else 0.0  # np.maximum(m, 0.0): nan stays, -0.0 is 0.0
        drive_impulse[i] += dt * (0.0 + _pairwise_sum(column, 0, n_steps))
    return True


def _pairwise_sum(a, start, n):
    """numpy's sum of a[start:start + n] (a contiguous float64 row): its pairwise summation, in its order
    (halves at multiples of 8 down to blocks of at most 128, eight accumulators in a block; numpy's
    loops_utils.h.src).  Compiled twin of `np.sum` on a row, held bit for bit by tests/test_advance_period.py.
    The halving is walked with an explicit stack: numba's cache does not load recursive functions safely."""
    if n <= 128:
        return _block_sum(a, start, n)
    starts = np.empty(64, dtype=np.int64)
    sizes = np.empty(64, dtype=np.int64)
    lefts = np.empty(64)
    right_pending = np.zeros(64, dtype=np.bool_)  # the frame's left half is summed, into lefts
    top = 0
    starts[0], sizes[0] = start, n
    while True:
        m = sizes[top]
        if m > 128:  # descend into the left half
            half = m // 2
            half -= half % 8
            top += 1
            starts[top], sizes[top], right_pending[top] = starts[top - 1], half, False
            continue
        result = _block_sum(a, starts[top], m)
        while True:  # hand the result up
            if top == 0:
                return result
            top -= 1
            if not right_pending[top]:  # it was the left half: now the right one
                lefts[top] = result
                right_pending[top] = True
                half = sizes[top] // 2
                half -= half % 8
                top += 1
                starts[top], sizes[top], right_pending[top] = starts[top - 1] + half, sizes[top - 1] - half, False
                break
            result = lefts[top] + result  # both halves summed


def _block_sum(a, start, n):
    """numpy's pairwise_sum for n <= 128: sequential below 8, else eight accumulators and the rest."""
    if n < 8:
        res = 0.0
        for i in range(start, start + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[start + i]
        r1 += a[start + i + 1]
        r2 += a[start + i + 2]
        r3 += a[start + i + 3]
        r4 += a[start + i + 4]
        r5 += a[start + i + 5]
        r6 += a[start + i + 6]
        r7 += a[start + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[start + i]
        i += 1
    return res
