"""Test recorded runs with pytest, without ROS: load a bag into arrays, assert on the grip behaviour,
re-simulate it with its recorded inputs.

```python
from railgrip_core.testing import load_run, assert_vibration_onset, assert_vibrations_end

def test_paper_run():
    run = load_run("bags/paper_emu.mcap")
    assert_vibration_onset(run, between=(4.0, 4.5))     # [s]
    assert_vibrations_end(run, between=(5.7, 6.3))      # [s]
```

A vehicle bag (several driven wheelsets, `railgrip_core.bagio.topics.vehicle_topics`) is tested per axle; axle 1 leads:

```python
def test_leading_axle_meets_the_wet_patch_first():
    run = load_run("bags/emu_full_wet_patch.mcap")
    assert_slips_before(run, first=1, then=2)
    assert_vibration_onset(run, between=(6.2, 6.4), axle=1)   # where x(t) reaches the patch at 20 m
    assert_slips_before(run, first=3, then=4)
    print(run.axle(2).tangential_force, run.axle(2).adhesion_force)   # [N], per publish period
```

Without `axle`, a single-axle run means its one axle; on a vehicle `assert_vibration_onset` takes the first
slip on any axle and `assert_no_slip` means "no axle slips".

Times are sim time [s]: a bag's log time is the sim time at the end of each publish period
(`railgrip_core.bagio.recording`).  The loaded run is `railgrip_core.runs.run` (re-exported here), the analysis
`railgrip_core.runs.events`; this module only feeds it a run and words the failures so that they say what was
found instead.

Re-simulation (`resimulate`, `assert_matches_resimulation`) runs the core again from the bag's provenance with
the bag's own record of the input: `railgrip_core.runs.resim` (re-exported here) says which inputs are exact.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from .runs.events import DEFAULT_MAX_GAP, Onset, VibrationInterval, quasi_static_threshold, slip_onset
from .runs.events import dominant_frequency as _dominant_frequency
from .runs.events import intervals_text as _intervals_text
from .runs.events import vibration_intervals as _vibration_intervals
from .bagio.bag import BagRecoveryWarning
from .errors import BagError
from .runs.resim import (ZOH_TOLERANCES, compare_resimulation, input_used, parameter_changes, resimulate,
                         resimulation_input)
# the loaded run lives with bag reading; re-exported here so `from railgrip_core.testing import load_run` works
from .runs.run import Axle, Run, RunWarning, Series, load_run
from .runs.run import where as _where

__all__ = [
    "Run", "Axle", "Series", "RunWarning", "load_run", "onset", "onset_time", "onset_torque", "axle_onsets",
    "first_slipping_axle", "vibration_intervals", "vibrations_end", "dominant_frequency", "assert_vibration_onset",
    "assert_no_slip", "assert_slips_before", "assert_vibrations_end",
    "resimulate", "resimulation_input", "parameter_changes", "compare_resimulation", "assert_matches_resimulation",
    "ZOH_TOLERANCES",
    "BagError", "BagRecoveryWarning",
]

_TIME_SLACK = 0.5e-9  # [s]: window edges are inclusive; sample times are whole ns


# --- helpers -----------------------------------------------------------------------------------------
# Every helper takes `axle` (k = 1..N).  On a single-axle run (of either layout) None
# means that axle, as always.  On a vehicle of N > 1 axles None means "any axle" where that is well defined
# (the onset: the first slip on whichever axle) and is refused where it is not (intervals, end, frequency).

def _axle_or_only(run: Run, axle: int | None, what: str) -> Axle:
    if axle is not None:
        return run.axle(axle)
    if run.n_axles > 1:
        raise ValueError(f"{_where(run)} is a vehicle of {run.n_axles} axles: {what} needs axle=k (1..{run.n_axles})")
    return run.axle(1)


def _axle_onset(axle: Axle) -> Onset | None:
    return slip_onset(axle.t, axle.slip_state, axle.applied_torque, axle.tangential_force)


def axle_onsets(run: Run) -> dict[int, Onset | None]:
    """axle k -> its first frictional slip (or None), for every axle of the run."""
    return {k: _axle_onset(run.axle(k)) for k in range(1, run.n_axles + 1)}


def first_slipping_axle(run: Run) -> int | None:
    """The axle that slips first (the lowest number among those slipping in the same period); None if none."""
    found = [(o.time, k) for k, o in axle_onsets(run).items() if o is not None]
    return min(found)[1] if found else None


def onset(run: Run, axle: int | None = None) -> Onset | None:
    """The first frictional slip (`analysis.slip_onset`): time [s], applied torque [N·m], force [N]; or None.
    `axle=None` on a vehicle: the first slip on any axle (`first_slipping_axle` says which)."""
    if axle is None and run.n_axles > 1:
        k = first_slipping_axle(run)
        return None if k is None else _axle_onset(run.axle(k))
    return _axle_onset(run.axle(1 if axle is None else axle))


def onset_time(run: Run, axle: int | None = None) -> float | None:
    """End of the first publish period in which the contact (of `axle`; of any axle if None) slipped [s];
    None if it never slipped."""
    found = onset(run, axle)
    return None if found is None else found.time


def onset_torque(run: Run, axle: int | None = None) -> float | None:
    """Applied axle torque at the onset [N·m]; None if the contact never slipped."""
    found = onset(run, axle)
    return None if found is None else found.torque


def vibration_intervals(run: Run, max_gap: float = DEFAULT_MAX_GAP, axle: int | None = None
                        ) -> list[VibrationInterval]:
    """Runs of slip events with no adhesion gap longer than `max_gap` [s] (`analysis.vibration_intervals`),
    of `axle` (needed on a vehicle of several axles)."""
    a = _axle_or_only(run, axle, "vibration_intervals")
    return _vibration_intervals(a.t, a.slip_state, a.tangential_force, max_gap)


def vibrations_end(run: Run, max_gap: float = DEFAULT_MAX_GAP, axle: int | None = None) -> float | None:
    """End of the last vibration interval [s]; None if the contact never slipped.  Vibrations still going at
    the end of the recording (last slip within `max_gap` of the last sample) also give None: they have not
    ended in the run."""
    intervals = vibration_intervals(run, max_gap, axle)
    if not intervals or run.duration - intervals[-1].end <= max_gap:
        return None
    return intervals[-1].end


def dominant_frequency(run: Run, between: tuple[float, float] | None = None, axle: int | None = None) -> float:
    """Peak of the tangential-force spectrum [Hz] over `between` [s], by default over the first vibration
    interval; nan if the window holds fewer than 8 samples or the run has no vibration (no slip, or only one
    slip event)."""
    a = _axle_or_only(run, axle, "dominant_frequency")
    if between is None:
        intervals = vibration_intervals(run, axle=a.k)
        if not intervals or intervals[0].single_slip:  # one slide is not a vibration
            return float("nan")
        between = (intervals[0].start, intervals[0].end)
    lo, hi = _window(between)
    keep = (a.t >= lo - _TIME_SLACK) & (a.t <= hi + _TIME_SLACK)
    return _dominant_frequency(a.t[keep], a.tangential_force[keep])


def _window(between) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in between)
    except (TypeError, ValueError):
        raise ValueError(f"`between` must be a pair (t_start, t_end) [s], got {between!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a > b:
        raise ValueError(f"`between` must be finite with t_start <= t_end [s], got {between!r}")
    return a, b


def _inside(t: float, a: float, b: float) -> bool:
    return a - _TIME_SLACK <= t <= b + _TIME_SLACK



def _no_slip_detail(run: Run, axle: Axle | None = None) -> str:
    """"peak |T| was 20150 N = 0.92 T0 (at 4.500 s; peak |M| 21000 N·m, ...)" for messages."""
    a = axle or run.axle(1)
    if len(a) == 0:
        return "the run has no samples"
    k = int(np.argmax(np.abs(a.tangential_force)))
    peak = abs(float(a.tangential_force[k]))
    text = f"peak |T| was {peak:.0f} N"
    p = run.params
    # T0 under the axle at the peak (the track, load transfer, a recorded change); a Run built by hand may lack it
    t0 = float(a.adhesion_force[k]) if a.adhesion_force is not None else (p.adhesion_force if p is not None else None)
    if t0:
        text += f" = {peak / t0:.2f} T0"
    text += f" at {a.t[k]:.3f} s"
    m = float(np.max(np.abs(a.applied_torque)))
    text += f"; peak |M| was {m:.0f} N·m"
    if p is not None:
        text += f" (quasi-static threshold {quasi_static_threshold(p):.0f} N·m traction, " \
                f"{quasi_static_threshold(p, braking=True):.0f} N·m braking)"
    return text


def _torque_at(axle: Axle, t: float) -> float:
    k = int(np.clip(np.searchsorted(axle.t, t - _TIME_SLACK), 0, len(axle) - 1))
    return float(axle.applied_torque[k])


def _onset_text(found: Onset | None) -> str:
    if found is None:
        return "no slip"
    return f"onset at {found.time:.3f} s at M = {found.torque:.0f} N·m (T = {found.force:.0f} N)"


def _per_axle(run: Run, detail=None) -> str:
    """"axle 1: onset at 2.345 s at M = ... ; axle 2: no slip (peak |T| ...)" over every axle."""
    parts = []
    for a in map(run.axle, range(1, run.n_axles + 1)):
        found = _axle_onset(a)
        text = f"axle {a.k}: {_onset_text(found)}"
        if detail is not None:
            text += detail(a, found)
        parts.append(text)
    return "; ".join(parts)


def _slip_summary(a: Axle, found: Onset | None) -> str:
    if found is None:
        return ""
    intervals = _vibration_intervals(a.t, a.slip_state, a.tangential_force)
    return f", {int(np.count_nonzero(a.slip_state))} slipping periods in {_intervals_text(intervals)}"


# --- assertions --------------------------------------------------------------------------------------

def assert_vibration_onset(run: Run, between: tuple[float, float], axle: int | None = None) -> Onset:
    """The first frictional slip falls in `between` = (t_a, t_b) [s], edges included.  Returns the onset.

    `axle=k`: the first slip of axle k.  `axle=None`: of the only axle; on a vehicle of several axles, the first
    slip on *any* axle (the vehicle's onset, whichever axle it is on).  Failures list every axle's onset."""
    a, b = _window(between)
    if run.n_axles == 1:
        found = onset(run, axle)  # validates axle
        expected = f"{_where(run)}: expected vibration onset in [{a:g}, {b:g}] s"
        if found is None:
            raise AssertionError(f"{expected}, found no slip at all; {_no_slip_detail(run)}")
        if not _inside(found.time, a, b):
            raise AssertionError(f"{expected}, found onset at {found.time:.3f} s at M = {found.torque:.0f} N·m "
                                 f"(T = {found.force:.0f} N)")
        return found
    found = onset(run, axle)
    who = f"on axle {axle}" if axle is not None else f"on any of {run.n_axles} axles (the first slip)"
    expected = f"{_where(run)}: expected vibration onset {who} in [{a:g}, {b:g}] s"
    if found is not None and _inside(found.time, a, b):
        return found
    if found is None:
        detail = _no_slip_detail(run, run.axle(axle)) if axle is not None else "no axle slipped"
        head = f"found no slip at all{' on axle ' + str(axle) if axle is not None else ''}; {detail}"
    else:
        k = axle if axle is not None else first_slipping_axle(run)
        head = f"found axle {k}'s onset at {found.time:.3f} s at M = {found.torque:.0f} N·m (T = {found.force:.0f} N)"
    raise AssertionError(f"{expected}, {head}; per axle: {_per_axle(run)}")


def assert_no_slip(run: Run, axle: int | None = None) -> None:
    """The contact adhered in every publish period of the run: on axle k if given, else on every axle
    ("no axle slips")."""
    if run.n_axles == 1:
        found = onset(run, axle)  # validates axle
        if found is not None:
            intervals = vibration_intervals(run)
            raise AssertionError(
                f"{_where(run)}: expected no slip, found onset at {found.time:.3f} s at M = {found.torque:.0f} "
                f"N·m; {int(np.count_nonzero(run.slip_state))} slipping periods in {_intervals_text(intervals)}")
        return
    if axle is not None:
        a = run.axle(axle)
        found = _axle_onset(a)
        if found is not None:
            raise AssertionError(f"{_where(run)}: expected no slip on axle {axle}, found {_onset_text(found)}"
                                 f"{_slip_summary(a, found)}; per axle: {_per_axle(run)}")
        return
    if first_slipping_axle(run) is not None:
        raise AssertionError(f"{_where(run)}: expected no slip on any of {run.n_axles} axles, found "
                             f"{_per_axle(run, _slip_summary)}")


def assert_slips_before(run: Run, first: int, then: int) -> tuple[float, float | None]:
    """Axle `first` slips before axle `then`: its onset lies in an earlier publish period, or `then` never
    slips at all.  Returns (onset of `first`, onset of `then` or None) [s]."""
    a, b = run.axle(first), run.axle(then)
    if a.k == b.k:
        raise ValueError(f"`first` and `then` must be different axles, got {first!r} twice")
    o_a, o_b = _axle_onset(a), _axle_onset(b)
    expected = f"{_where(run)}: expected axle {a.k} to slip before axle {b.k}"
    if o_a is None:
        raise AssertionError(f"{expected}, found axle {a.k} never slipped ({_no_slip_detail(run, a)}); "
                             f"per axle: {_per_axle(run)}")
    if o_b is not None and o_b.time <= o_a.time + _TIME_SLACK:
        order = "in the same period" if abs(o_b.time - o_a.time) <= _TIME_SLACK else "first"
        raise AssertionError(f"{expected}, found axle {b.k} slipped {order}: axle {b.k} at {o_b.time:.3f} s, "
                             f"axle {a.k} at {o_a.time:.3f} s; per axle: {_per_axle(run)}")
    return o_a.time, None if o_b is None else o_b.time


def assert_vibrations_end(run: Run, between: tuple[float, float], max_gap: float = DEFAULT_MAX_GAP,
                          axle: int | None = None) -> float:
    """The last vibration interval ends in `between` [s] (and the contact adheres for the rest of the run).
    Returns the end time [s].  On a vehicle of several axles name the axle."""
    lo, hi = _window(between)
    a = _axle_or_only(run, axle, "assert_vibrations_end")
    on = f" on axle {a.k}" if run.n_axles > 1 else ""
    expected = f"{_where(run)}: expected vibrations{on} to end in [{lo:g}, {hi:g}] s"
    intervals = vibration_intervals(run, max_gap, a.k)
    if not intervals:
        raise AssertionError(f"{expected}, found no slip at all; {_no_slip_detail(run, a)}")
    last = intervals[-1]
    if run.duration - last.end <= max_gap:
        raise AssertionError(f"{expected}, found vibrations still going at the end of the run "
                             f"(last slip at {last.end:.3f} s, run ends at {run.duration:.3f} s); "
                             f"{_intervals_text(intervals)}")
    if not _inside(last.end, lo, hi):
        raise AssertionError(f"{expected}, found them ending at {last.end:.3f} s at M = "
                             f"{_torque_at(a, last.end):.0f} N·m; {_intervals_text(intervals)}")
    return last.end


# --- re-simulation (railgrip_core.runs.resim) ---------------------------------------------------------------

def assert_matches_resimulation(run: Run, input: str = "auto", tolerances: Mapping[str, float] | None = None
                                ) -> str:
    """Re-simulating the run's recorded input with its recorded parameters reproduces its recorded outputs.

    Exact input (the torque_cmd messages rebuild the per-step input, or input="scenario" on a batch bag):
    bit-identical.  Zero-order hold of applied_torque: within `ZOH_TOLERANCES` (override key by key with
    `tolerances`).  Returns the input used.
    """
    used = input_used(run, input)
    problems = compare_resimulation(run, resimulate(run, used), used, tolerances)
    if problems:
        raise AssertionError(f"{_where(run)}: re-simulation (input {used!r}) does not reproduce the recording:\n  "
                             + "\n  ".join(problems))
    return used
