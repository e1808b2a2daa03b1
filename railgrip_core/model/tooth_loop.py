"""One tooth wheel's block of edge timing (`sensors.ToothWheel.measure_block`) as one loop numba compiles, when
numba is installed (optional).

Why: a closed loop measures once per control period, a block of ~100 physics steps with 0-3 edges in it.  The
numpy path costs ~15 array calls per wheel per block (~60 us for a wheel, a quarter of the closed loop's time at
100 Hz on four axles); this loop costs a few microseconds.  The numpy path stays the reference and the path
without numba (or with RAILGRIP_NUMBA=0, as `stick_loop`).

Same bits: the same IEEE operations in the same order as `ToothWheel._new_edges` and `ToothWheel._read`
(numba compiles without fast-math, so LLVM neither reorders nor fuses them).  The two searches of the numpy path
are sorted-array searches; the loops below find the same indices by scanning, since edges and samples come in
increasing order.  tests/test_sensors.py holds the two paths against each other bit for bit.
"""

from __future__ import annotations

import math
import os

import numpy as np

_COMPILED = None  # the compiled (`tooth_block`, `tooth_blocks`) once built; False when numba is missing or off

#: the columns of `tooth_blocks`' state, one row per wheel: ToothWheel's (t, angle, k, edges) with the count
#: of the kept edge times (0-2) and the times themselves; k as a float (an edge count, exact below 2**53)
STATE_T, STATE_ANGLE, STATE_K, STATE_N_EDGES, STATE_EDGES, STATE_SIZE = 0, 1, 2, 3, 4, 6


def _build():
    global _COMPILED
    if _COMPILED is None:
        _COMPILED = False
        if os.environ.get("RAILGRIP_NUMBA", "1") != "0":
            try:
                import numba
            except ImportError:
                return None
            jit = numba.njit(cache=True, nogil=True, error_model="numpy")  # x/0 = inf as numpy
            globals()["tooth_block"] = jit(tooth_block)  # what the compiled `tooth_blocks` calls
            _COMPILED = (globals()["tooth_block"], jit(tooth_blocks))
    return _COMPILED or None


def compiled():
    """The compiled `tooth_block`, or None when numba is not installed or RAILGRIP_NUMBA=0."""
    built = _build()
    return built[0] if built else None


def compiled_wheels():
    """The compiled `tooth_blocks`, or None when numba is not installed or RAILGRIP_NUMBA=0."""
    built = _build()
    return built[1] if built else None


def tooth_blocks(pitch, timeout, state, step_t, step_angle, sample_t, out, kept_edges):
    """`tooth_block` of every wheel of a vehicle in one call, wheel i on column i: state (N, STATE_SIZE) the
    wheels' states (rows as STATE_* say), updated in place; step_angle (n, N) [rad] at step_t (n,) [s]; out
    (m, N) receives the readings [rad/s] at sample_t (m,) [s]; kept_edges (2,) scratch."""
    for i in range(state.shape[0]):
        n_edges = int(state[i, STATE_N_EDGES])
        t, angle, k, n_kept = tooth_block(pitch, timeout, state[i, STATE_T], state[i, STATE_ANGLE],
                                          int(state[i, STATE_K]), state[i, STATE_EDGES:STATE_EDGES + n_edges],
                                          step_t, step_angle[:, i], sample_t, out[:, i], kept_edges)
        state[i, STATE_T] = t
        state[i, STATE_ANGLE] = angle
        state[i, STATE_K] = k
        state[i, STATE_N_EDGES] = n_kept
        for e in range(n_kept):
            state[i, STATE_EDGES + e] = kept_edges[e]


def tooth_block(pitch, timeout, t_prev, angle_prev, k_prev, edges, step_t, step_angle, sample_t, out, kept_edges):
    """Edges of one block and the readings at its samples, for one wheel.

    pitch [rad], timeout [s]; the wheel's state: time t_prev [s] and greatest angle angle_prev [rad] at the end of
    the last block, k_prev the index of the last edge passed, edges (0-2,) the times of the last edges [s].
    step_t, step_angle (n,) the block's step end times [s] and angles [rad]; sample_t (m,) the sample times [s];
    out (m,) receives the readings [rad/s].  Returns (t, angle, k, n_kept): the new state, with the times of the
    last n_kept (<= 2) edges written to kept_edges[:n_kept]."""
    n = len(step_t)
    count = len(edges)
    t_end, angle_end, k_end = t_prev, angle_prev, k_prev
    buf = edges.copy()
    if n > 0:
        # a backward rotation: no edges until the wheel is past its greatest angle (np.maximum.accumulate)
        monotone = step_angle[0] >= angle_prev
        for s in range(1, n):
            if not step_angle[s] >= step_angle[s - 1]:
                monotone = False
        angle = step_angle.copy()
        if not monotone:
            top = angle_prev
            for s in range(n):
                top = max(top, angle[s])
                angle[s] = top
        angle_end = angle[n - 1]
        k_end = math.floor(angle_end / pitch)  # ToothWheel._last_edge_index
        while (k_end + 1) * pitch <= angle_end:
            k_end += 1
        while k_end * pitch > angle_end:
            k_end -= 1
        buf = np.empty(count + max(k_end - k_prev, 0))
        buf[:count] = edges
        j = 0  # index into [t_prev, step_t...]: the first step end at or past each edge
        for edge_k in range(k_prev + 1, k_end + 1):
            edge_angle = edge_k * pitch
            while j < n + 1 and (angle_prev if j == 0 else angle[j - 1]) < edge_angle:
                j += 1
            a0 = angle_prev if j == 1 else angle[j - 2]
            t0 = t_prev if j == 1 else step_t[j - 2]
            a1, t1 = angle[j - 1], step_t[j - 1]
            buf[count] = t0 + (edge_angle - a0) * (t1 - t0) / (a1 - a0)
            count += 1
        t_end = step_t[n - 1]
    last = -1  # index of the last edge at or before the sample
    for s in range(len(sample_t)):
        while last + 1 < count and buf[last + 1] <= sample_t[s]:
            last += 1
        if last < 1:
            out[s] = 0.0
            continue
        interval_speed = pitch / (buf[last] - buf[last - 1])
        since = sample_t[s] - buf[last]
        cap = pitch / since if since > 0.0 else math.inf
        reading = min(interval_speed, cap)
        out[s] = 0.0 if since > timeout else reading
    kept = min(count, 2)
    for e in range(kept):
        kept_edges[e] = buf[count - kept + e]
    return t_end, angle_end, k_end, kept
