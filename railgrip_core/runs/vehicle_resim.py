"""What a vehicle-layout bag's provenance rebuilds for its re-simulation (`railgrip_core.runs.resim`), no scenario or
parameter file needed.

The provenance of a vehicle run (`batch.vehicle_provenance`, the node's equivalent) holds the body mass and
every axle's parameters, position and load-transfer coefficient, the track, drive and sensor settings as given,
the rates, the initial state and the scenario.  `plant_from_provenance` rebuilds exactly the Plant that ran;
`vehicle_demands` its input:

* ``input="scenario"``: the scenario's demand tables (`torque` or `torque_per_axle`): the exact input of
  `railgrip simulate`, so the outputs must agree bit for bit.  With a `controller` in the provenance the loop
  is closed again instead (`closed_loop`: railgrip_core.control.loop.run_closed_loop, the controller rebuilt
  from its recorded mapping, its physical constants from the recorded axles), as `railgrip simulate` closed it;
* ``input="commands"``: each axle's `torque_cmd` as recorded by the live node in lock-step (the k-th command
  of an axle is held over the k-th publish period): exact for `railgrip run` bags.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.compose import build_plant, spec_from_provenance, vehicle_from_record  # noqa: F401  (the old import path)
from ..errors import BagError, ScenarioError
from ..model.plant import Plant
from ..bagio.recording import run_controller
from ..model.profiles import TorqueProfile
from ..model.vehicle import VehicleState
from ..model.vehicle_samples import VehicleSamples


def plant_from_provenance(run) -> Plant:
    """The Plant a vehicle run was recorded with, at its initial state (compose.spec_from_provenance)."""
    prov = run.provenance
    if "vehicle" not in prov:
        raise BagError(run.path, "has no `vehicle` provenance: not a vehicle run, or recorded before it existed")
    try:
        spec = spec_from_provenance(prov, f"{run.path} (provenance)")
        v, w, T = run.initial_state
        n = spec.vehicle.n_axles
        return build_plant(spec, run.physics_rate, VehicleState(v, (w,) * n, (T,) * n))
    except (KeyError, TypeError, ValueError, ScenarioError) as err:
        raise BagError(run.path, f"vehicle provenance does not make a valid plant: {err}") from None


def _scenario_demands(run, n_steps: int, dt: float, n_axles: int) -> np.ndarray:
    scenario: Any = run.scenario or {}
    tables = scenario.get("torque_per_axle")
    if tables is None:
        if scenario.get("torque") is None:
            raise BagError(run.path, "provenance has no scenario torque table: use input='commands'")
        tables = [scenario["torque"]] * n_axles
    columns = [TorqueProfile.from_pairs(rows).step_means(n_steps, dt) for rows in tables]
    return np.column_stack(columns)


def _command_demands(run, n_steps: int, per: int, n_axles: int) -> np.ndarray:
    """Lock-step: the k-th command received on axle i's `torque_cmd` is its demand over period k."""
    out = np.empty((n_steps, n_axles))
    n_periods = n_steps // per
    for i in range(n_axles):
        commands = run.axle(i + 1).torque_cmd.values
        if len(commands) < n_periods:
            raise BagError(run.path, f"axle {i + 1} has {len(commands)} recorded commands for {n_periods} "
                                     f"periods: not a lock-step run, cannot rebuild its input")
        out[:, i] = np.repeat(np.asarray(commands[:n_periods], dtype=float), per)
    return out


def closed_loop(run, plant: Plant, duration: float) -> VehicleSamples:
    """The controlled run again: the recorded controller around the plant, driven by the scenario's `torque`."""
    from ..control import as_recorded, controller_from_mapping, with_physical_constants
    from ..control.loop import profile_demand, run_closed_loop
    from ..errors import ParameterError

    scenario: Any = run.scenario or {}
    if scenario.get("torque") is None:
        raise BagError(run.path, "provenance has a controller but no scenario torque table: use input='commands'")
    axle_params = [a.params for a in plant.vehicle.axles]
    try:
        # the unset parameters follow the defaults the bag was recorded with (control.as_recorded)
        controller = controller_from_mapping(with_physical_constants(as_recorded(run_controller(run)), axle_params))
    except ParameterError as err:
        raise BagError(run.path, f"recorded controller cannot be rebuilt: {err}") from None
    result = run_closed_loop(plant, controller, profile_demand(TorqueProfile.from_pairs(scenario["torque"]),
                                                               1.0 / run.publish_rate),
                             duration, run.publish_rate, wheel_radius=[p.wheel_radius for p in axle_params])
    return result.samples


def vehicle_demands(run, input: str, n_steps: int, per: int, plant: Plant) -> np.ndarray:
    """(n_steps, N) axle torque demands [N·m] per physics step: the scenario's tables or the lock-step commands."""
    if input == "scenario":
        return _scenario_demands(run, n_steps, plant.dt, plant.n_axles)
    if input == "commands":
        return _command_demands(run, n_steps, per, plant.n_axles)
    raise ValueError(f"`input` must be 'scenario' or 'commands' for a vehicle run, got {input!r}")


def vehicle_differences(run, sim: VehicleSamples) -> list[str]:
    """Every per-axle field that is not bit-identical between a vehicle run and its re-simulation."""
    problems = []
    pairs = [("vehicle_speed", run.vehicle_speed, sim.vehicle_speed),
             ("vehicle_position", run.vehicle_position, sim.vehicle_position)]
    for k in range(1, run.n_axles + 1):
        axle = run.axle(k)
        for name, sim_name in (("wheel_speed", "wheel_speed"), ("tangential_force", "tangential_force"),
                               ("slip_velocity", "slip_velocity"), ("slip_state", "slipped"),
                               ("applied_torque", "applied_torque"), ("adhesion_force", "adhesion_force")):
            pairs.append((f"axle {k} {name}", getattr(axle, name), getattr(sim, sim_name)[:, k - 1]))
    for name, recorded, resim in pairs:
        recorded, resim = np.asarray(recorded, dtype=float), np.asarray(resim, dtype=float)
        if recorded.shape != resim.shape or not np.array_equal(recorded, resim):
            bad = np.flatnonzero(recorded != resim) if recorded.shape == resim.shape else [0]
            problems.append(f"{name}: differs at {len(bad)} periods, first at t = {run.t[bad[0]]:.4f} s")
    return problems
