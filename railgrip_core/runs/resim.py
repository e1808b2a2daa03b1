"""Re-simulation of a recorded run: the core again from the bag's provenance, with the bag's own record of
the input, and what disagrees with the recording.

`resimulate` runs the core again from the bag's provenance
(parameters and their recorded changes, rates, initial state) with the bag's own record of the input:

* ``input="commands"``: the `torque_cmd` messages at their arrival sim time, each applied from the first physics
  step that starts at or after it (the node's rule), through the node's torque limit and command timeout.
  This rebuilds the exact per-step input, so the outputs must agree bit for bit; it is used only when the
  rebuilt input reproduces the recorded `applied_torque` at every period end exactly.
* ``input="applied_torque"``: the recorded `applied_torque` held over each publish period (zero-order hold).
  It is the torque of the period's *last* physics step.  The node holds a command over a whole period, so for
  its bags this is exact too (but for a timeout ramp); wherever the input changes inside a period (the
  batch path's per-step means of a ramp) it is off by up to one period of the input's change,
  and stick-slip, being a threshold phenomenon, then shifts slip events by a period or more.  The honest
  comparison is therefore not pointwise in the vibrations: see `ZOH_TOLERANCES`.
* ``input="auto"`` (default): "commands" when it is exact, else "applied_torque".
* ``input="scenario"``: the scenario's torque table (batch bags: the exact input of `railgrip simulate`).

A vehicle run (`railgrip_core.runs.vehicle_resim` rebuilds its Plant and input from the provenance) takes its
exact input only: ``"scenario"`` (closed again around a recorded controller) or ``"commands"`` (lock-step).

One path for N axles: the stepper is a `plant.Plant` (`dt_ns` [ns], `advance(inputs, steps_per_sample)`,
`set_axle_params(values)` for a recorded parameter change); the single axle's is the vehicle with N = 1 of
`compose.build_single_axle` (its kernel keeps the single-axle bags' arithmetic).  Only how the stepper and its
input are rebuilt differs by layout.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from .events import intervals_text, slip_events, slip_onset
from .events import vibration_intervals as _vibration_intervals
from ..errors import BagError, ParameterError
from ..model.command_rule import accepted, clamp, ramp_down, ramp_drop
from ..bagio.recording import recorded_parameter_changes, run_controller
from .run import Run, _float_or_none
from ..model.compose import build_single_axle
from ..model.solver import Samples
from ..model.timebase import rate_to_period_ns, steps_per_sample
from .vehicle_resim import closed_loop, plant_from_provenance, vehicle_demands, vehicle_differences
from ..model.vehicle_samples import VehicleSamples

__all__ = ["resimulate", "resimulate_vehicle", "resimulation_input", "input_used", "parameter_changes",
           "compare_resimulation", "ZOH_TOLERANCES"]

_TIME_SLACK = 0.5e-9  # [s]: event times are compared with this slack; sample times are whole ns


def _grid(run: Run) -> tuple[int, int]:
    """(physics steps per publish period, period [ns]) from the provenance, for either layout; the run's samples
    must be sim-time stamps at period ends from t = 0."""
    if run.params is None:  # every railgrip provenance record has them: without, nothing can be rebuilt
        raise BagError(run.path, "has no `railgrip` provenance record with `params`: cannot re-simulate")
    physics, publish = run.physics_rate, run.publish_rate
    if physics is None or publish is None:
        raise BagError(run.path, "provenance lacks `physics_rate`/`publish_rate`: cannot re-simulate")
    try:
        per = steps_per_sample(physics, publish)
        period_ns = rate_to_period_ns(publish, "publish_rate")
    except ValueError as err:
        raise BagError(run.path, f"provenance rates cannot be re-simulated: {err}") from None
    if len(run) == 0:
        raise BagError(run.path, "has no samples to re-simulate")
    if np.any(run.time_ns % period_ns) or run.time_ns[0] < period_ns:
        k = int(np.flatnonzero((run.time_ns % period_ns) | (run.time_ns < period_ns))[0])
        raise BagError(run.path, f"sample time {run.time_ns[k]} ns is not the end of a publish period "
                                 f"({period_ns} ns): not sim-time stamps from t = 0")
    return per, period_ns


def _single_axle_stepper(run: Run):
    """The single axle at the run's recorded parameters, rate and initial state (after `_grid`): the vehicle with
    N = 1 of `compose.build_single_axle`."""
    p = run.params
    state = run.initial_state
    if state is None:
        raise BagError(run.path, "provenance has no `initial_state` (nor a scenario with one): cannot re-simulate")
    try:
        return build_single_axle(p, run.physics_rate, state)
    except ValueError as err:
        raise BagError(run.path, f"provenance does not make a valid simulator: {err}") from None


def _advance_with_changes(stepper, inputs: np.ndarray, per: int, changes, path: str):
    """stepper.advance over all inputs, applying each recorded change at its sim time.  The node applies one
    between two ticks, so at a publish-period boundary: the steps are cut there (a change elsewhere is refused)."""
    parts, done = [], 0
    for t_ns, values in changes:
        step = min(max(int(t_ns // stepper.dt_ns), done), len(inputs))
        if step % per:
            raise BagError(path, f"parameter change at {t_ns} ns is not at a publish-period boundary")
        if step > done:
            parts.append(stepper.advance(inputs[done:step], per))
            done = step
        try:
            stepper.set_axle_params(values)
        except ParameterError as err:
            raise BagError(path, f"recorded parameter change at {t_ns * 1e-9:.4f} s is invalid: {err}") from None
    if done < len(inputs):
        parts.append(stepper.advance(inputs[done:], per))
    return _concat(parts)


def _concat(parts):
    """One samples block (`Samples` or `VehicleSamples`: dataclasses of per-period arrays) from its parts."""
    kind = type(parts[0])
    return kind(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in kind.__dataclass_fields__})


def _at_recorded_periods(full, run: Run, period_ns: int):
    """The rows of a samples block from t = 0 that the run recorded (a bag may lack some periods)."""
    k = run.time_ns // period_ns - 1  # recorded period k ends at (k+1)*period
    return type(full)(**{f: getattr(full, f)[k] for f in type(full).__dataclass_fields__})


def _node_settings(run: Run) -> dict[str, float]:
    """The node's input settings the provenance records (`settings`: max_torque [N·m], command_timeout [s],
    timeout_ramp_rate [N·m/s]); {} for a batch bag."""
    holder = run.provenance.get("settings")
    out = {}
    if isinstance(holder, Mapping):
        for key in ("max_torque", "command_timeout", "timeout_ramp_rate"):
            value = _float_or_none(holder.get(key))
            if value is not None and math.isfinite(value):
                out[key] = value
    return out


def _command_inputs(run: Run, n_steps: int, dt_ns: int) -> list[np.ndarray]:
    """Per-step torques rebuilt from the commands the node recorded, as railgrip_ros.sim_node applies them:
    a command recorded at sim time a (always a period boundary: commands are taken between ticks) holds from
    the first step starting at or after a; non-finite ones are ignored; the value is clamped to +-max_torque;
    `command_timeout` [s] after the last valid command the torque ramps to zero at `timeout_ramp_rate`
    [N·m/s], step by step as the node computes it.  In lockstep the k-th command holds over the k-th period
    whenever it arrived.  A second candidate applies each command one step later
    (for recorders with the other convention); the caller keeps whichever reproduces applied_torque."""
    cmd = run.torque_cmd
    if len(cmd) == 0:
        return []
    order = np.argsort(cmd.log_time_ns, kind="stable")
    arrive, values = cmd.log_time_ns[order], cmd.values[order]
    holder = run.provenance.get("settings")
    if isinstance(holder, Mapping) and holder.get("lockstep") is True:
        # lockstep (`railgrip run --fast`): commands are a queue, the k-th received is taken at the start of
        # the k-th period whenever it arrived, so its effective arrival is k periods
        period_ns = rate_to_period_ns(run.publish_rate, "publish_rate")
        arrive = np.arange(len(values), dtype=np.int64) * period_ns
    # the node's rule (railgrip_core.model.command_rule): refuse, clamp, hold, ramp after the timeout
    valid = np.array([accepted(v) for v in values.tolist()], dtype=bool)
    arrive, values = arrive[valid], values[valid]
    settings = _node_settings(run)
    limit = settings.get("max_torque")
    if limit is not None:
        values = np.array([clamp(v, limit) for v in values.tolist()], dtype=float)
    timeout_ns = int(round(settings.get("command_timeout", 0.0) * 1e9))
    drop = ramp_drop(settings.get("timeout_ramp_rate", 0.0), dt_ns * 1e-9)
    starts = np.arange(n_steps, dtype=np.int64) * dt_ns
    out = []
    for side in ("right", "left"):  # a <= start ; a < start
        k = np.searchsorted(arrive, starts, side=side) - 1
        torques = np.where(k >= 0, values[np.maximum(k, 0)], 0.0)
        if timeout_ns > 0 and len(arrive):
            late = (k >= 0) & (starts - arrive[np.maximum(k, 0)] >= timeout_ns)  # is_late, every step at once
            torques = torques.tolist()
            for j in np.flatnonzero(late).tolist():
                torques[j] = ramp_down(torques[j - 1] if j > 0 else 0.0, drop)
            torques = np.asarray(torques)
        out.append(torques)
    return out


def parameter_changes(run: Run) -> list[tuple[int, dict[str, float]]]:
    """Model parameters changed while the run went on (a wet patch), as the node records them: metadata
    records `railgrip.set_parameters@<sim time ns>`; [(time [ns], {name: value})] in time order."""
    return recorded_parameter_changes(run.path, run.metadata)


def resimulation_input(run: Run, input: str = "auto") -> tuple[np.ndarray, str]:
    """(mean axle torque per physics step [N·m], the input used: "commands", "applied_torque" or "scenario").

    Covers physics steps 0 ... up to the end of the last recorded period.  See the module docstring for what
    each input means and how exact it is.
    """
    if input not in ("auto", "commands", "applied_torque", "scenario"):
        raise ValueError(f"`input` must be 'auto', 'commands', 'applied_torque' or 'scenario', got {input!r}")
    if run.layout == "vehicle":
        raise BagError(run.path, f"is a vehicle-layout run ({run.n_axles} axles): resimulation_input rebuilds a "
                                 f"single axle's input; resimulate(run) rebuilds a vehicle's per axle")
    per, period_ns = _grid(run)
    dt_ns = period_ns // per
    n_periods = int(run.time_ns[-1] // period_ns)
    n_steps = n_periods * per
    period_index = run.time_ns // period_ns - 1  # recorded period k ends at (k+1)*period
    last_steps = period_index * per + per - 1
    if input in ("auto", "commands"):
        for torques in _command_inputs(run, n_steps, dt_ns):
            if np.array_equal(torques[last_steps], run.applied_torque):
                return torques, "commands"
        if input == "commands":
            why = ("has no torque_cmd messages" if len(run.torque_cmd) == 0 else
                   "has torque_cmd messages that do not reproduce the recorded applied_torque at the period "
                   "ends (a limit, timeout or lost command the bag does not record)")
            raise BagError(run.path, f"{why}: input='commands' is not exact; use input='applied_torque'")
    if input == "scenario":
        from ..model.profiles import TorqueProfile

        if run.scenario is None or "torque" not in run.scenario:
            raise BagError(run.path, "provenance has no scenario torque table: input='scenario' is unavailable")
        profile = TorqueProfile.from_pairs(run.scenario["torque"])
        return profile.step_means(n_steps, dt_ns * 1e-9), "scenario"
    # zero-order hold of the recorded applied torque; a period the bag lacks takes the next recorded value
    fill = np.searchsorted(period_index, np.arange(n_periods), side="left")
    held = run.applied_torque[np.minimum(fill, len(run) - 1)]
    return np.repeat(held, per), "applied_torque"


def _vehicle_input(run: Run, input: str) -> str:
    """The exact input of a vehicle run: its lock-step commands (node bags) or its scenario (batch bags)."""
    if input != "auto":
        return input
    has_commands = all(len(run.axle(k).torque_cmd) for k in range(1, run.n_axles + 1))
    return "commands" if has_commands else "scenario"


def input_used(run: Run, input: str = "auto") -> str:
    """Which input `resimulate(run, input)` takes: "auto" resolved to "commands", "applied_torque" or
    "scenario" (a vehicle run: "commands" or "scenario")."""
    if run.layout == "vehicle":
        return _vehicle_input(run, input)
    return resimulation_input(run, input)[1]


def resimulate(run: Run, input: str = "auto"):
    """Run the core again with the bag's parameters (and their recorded changes), rates, initial state and
    recorded input; returns the samples at the run's own sample times (arrays line up with run.t): `Samples`
    for the single-axle layout (input: see `resimulation_input`), `VehicleSamples` for a vehicle (exact input
    only: "scenario", closed again around a recorded controller, or "commands")."""
    per, period_ns = _grid(run)
    if run.layout == "vehicle":
        stepper = plant_from_provenance(run)
        used = _vehicle_input(run, input)
        n_periods = int(run.time_ns[-1] // period_ns)
        if used == "scenario" and run_controller(run) is not None:  # batch provenance or a live run's scenario
            return _at_recorded_periods(closed_loop(run, stepper, n_periods / run.publish_rate), run, period_ns)
        inputs = vehicle_demands(run, used, n_periods * per, per, stepper)
    else:
        stepper = _single_axle_stepper(run)
        inputs, _ = resimulation_input(run, input)
    full = _advance_with_changes(stepper, inputs, per, parameter_changes(run), run.path)
    if run.layout != "vehicle":
        full = Samples.of_axle(full)
    return _at_recorded_periods(full, run, period_ns)


def resimulate_vehicle(run: Run, input: str = "scenario") -> VehicleSamples:
    """`resimulate` of a vehicle run with its exact input "scenario" or "commands"."""
    if input not in ("scenario", "commands"):
        raise ValueError(f"`input` must be 'scenario' or 'commands' for a vehicle run, got {input!r}")
    return resimulate(run, input)


# Tolerances for input="applied_torque" (zero-order hold), 2-5x the worst measured on the four reference
# scenarios through the batch path (bags/README.md, "Re-simulation and its tolerances"):
#  * speeds: pointwise, relative to the run's peak |value|.  The hold leads a ramp by half a period on
#    average, which moves the speeds by ~2.5e-4 of their peak on the paper run;
#  * tangential force: pointwise only where both runs adhere and neither is within `force_guard` [s] of a
#    slip event (inside the vibrations the events are shifted, and T jumps by T0 - T01 at each);
#    relative to T0;
#  * events: onset time, vibration end, the number of vibration intervals and of slip events.
ZOH_TOLERANCES: dict[str, float] = {
    "wheel_speed": 1e-3,  # [-] of peak |ω|
    "vehicle_speed": 1e-3,  # [-] of peak |v|
    "tangential_force": 5e-3,  # [-] of T0, outside the vibrations
    "force_guard": 0.3,  # [s]
    "onset": 0.003,  # [s]
    "end": 0.05,  # [s]
    "events": 0.1,  # [-] relative difference of the number of slip events
}


def compare_resimulation(run: Run, sim: Samples, input_used: str, tolerances: Mapping[str, float] | None = None
                         ) -> list[str]:
    """What disagrees between a run and its re-simulation, worded for a failure message ([] if nothing).

    With the exact input ("commands", "scenario" on a batch bag) every field must be bit-identical unless
    `tolerances` say otherwise; with "applied_torque" `ZOH_TOLERANCES` apply (overridable key by key).  A
    vehicle run takes exact input only and is compared axle by axle (`vehicle_resim.vehicle_differences`).
    """
    if run.layout == "vehicle":
        if tolerances:
            raise ValueError(f"`tolerances` apply to a single-axle run's input='applied_torque'; a vehicle run "
                             f"is compared bit for bit, got {dict(tolerances)!r}")
        return vehicle_differences(run, sim)
    problems: list[str] = []
    fields = ("wheel_speed", "vehicle_speed", "tangential_force", "slip_velocity", "slip_state", "applied_torque")
    recorded = {f: np.asarray(getattr(run, f), dtype=float) for f in fields}
    resim = {f: np.asarray(getattr(sim, "slipped" if f == "slip_state" else f), dtype=float) for f in fields}
    if input_used != "applied_torque" and not tolerances:
        for f in fields:
            diff = recorded[f] != resim[f]
            if np.any(diff):
                k = int(np.flatnonzero(diff)[0])
                problems.append(f"{f} differs at {np.count_nonzero(diff)} of {len(run)} samples, first at "
                                f"{run.t[k]:.3f} s: recorded {recorded[f][k]!r}, re-simulated {resim[f][k]!r} "
                                f"(exact input {input_used!r}: bit-identical expected)")
        return problems

    tol = {**ZOH_TOLERANCES, **(tolerances or {})}
    unknown = sorted(set(tol) - set(ZOH_TOLERANCES))
    if unknown:
        raise ValueError(f"unknown tolerance {unknown[0]!r} (known: {', '.join(ZOH_TOLERANCES)})")
    for f in ("wheel_speed", "vehicle_speed"):
        scale = max(float(np.max(np.abs(recorded[f]))), 1e-12)
        err = np.abs(recorded[f] - resim[f])
        k = int(np.argmax(err))
        if err[k] > tol[f] * scale:
            problems.append(f"{f} off by {err[k]:.4g} at {run.t[k]:.3f} s = {err[k] / scale:.2e} of its peak "
                            f"{scale:.4g} (tolerance {tol[f]:g}): recorded {recorded[f][k]:.6g}, "
                            f"re-simulated {resim[f][k]:.6g}")
    p = run.params
    slipping = (recorded["slip_state"] > 0) | (resim["slip_state"] > 0)
    near = np.zeros(len(run), dtype=bool)
    if np.any(slipping):
        ts = run.t[slipping]
        k = np.clip(np.searchsorted(ts, run.t), 1, len(ts) - 1) if len(ts) > 1 else np.zeros(len(run), int)
        gap = np.minimum(np.abs(run.t - ts[k]), np.abs(run.t - ts[np.maximum(k - 1, 0)]))
        near = gap <= tol["force_guard"]
    calm = ~near
    err = np.where(calm, np.abs(recorded["tangential_force"] - resim["tangential_force"]), 0.0)
    if np.any(calm):
        k = int(np.argmax(err))
        if err[k] > tol["tangential_force"] * p.adhesion_force:
            problems.append(f"tangential_force off by {err[k]:.1f} N = {err[k] / p.adhesion_force:.2e} T0 at "
                            f"{run.t[k]:.3f} s, away from slip (tolerance {tol['tangential_force']:g} T0)")
    o_rec, o_sim = slip_onset(run.t, recorded["slip_state"], recorded["applied_torque"]), \
        slip_onset(sim.t, resim["slip_state"], resim["applied_torque"])
    if (o_rec is None) != (o_sim is None):
        problems.append(f"onset: recorded {o_rec.time if o_rec else 'none'}, re-simulated "
                        f"{o_sim.time if o_sim else 'none'}")
    elif o_rec is not None and abs(o_rec.time - o_sim.time) > tol["onset"] + _TIME_SLACK:
        problems.append(f"onset at {o_rec.time:.3f} s recorded, {o_sim.time:.3f} s re-simulated "
                        f"(tolerance {tol['onset']:g} s)")
    iv_rec = _vibration_intervals(run.t, recorded["slip_state"], recorded["tangential_force"])
    iv_sim = _vibration_intervals(sim.t, resim["slip_state"], resim["tangential_force"])
    if len(iv_rec) != len(iv_sim):
        problems.append(f"recorded {intervals_text(iv_rec)}; re-simulated {intervals_text(iv_sim)}")
    elif iv_rec and abs(iv_rec[-1].end - iv_sim[-1].end) > tol["end"] + _TIME_SLACK:
        problems.append(f"vibrations end at {iv_rec[-1].end:.3f} s recorded, {iv_sim[-1].end:.3f} s "
                        f"re-simulated (tolerance {tol['end']:g} s)")
    n_rec, n_sim = len(slip_events(recorded["slip_state"])), len(slip_events(resim["slip_state"]))
    if abs(n_rec - n_sim) > tol["events"] * max(n_rec, n_sim):
        problems.append(f"{n_rec} slip events recorded, {n_sim} re-simulated (tolerance {tol['events']:g} relative)")
    return problems
