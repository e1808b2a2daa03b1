"""The compiled single-axle loop (railgrip_core.model.single_axle_loop) in the Plant with
`lewandowski.SingleAxleKernel`: bit for bit against the same Plant's pure-Python steps (every sample field and
every counter) and against the independent reference `solver.Simulator` (its sample fields), over whole runs.

The runs: every single-axle scenario of config/scenarios, and hand-made cases for what the loop hands back to
Python or re-enters from: a start from rest (the resting shortcut, then the wheel starting), a brake to a stop,
torque reversing (the force changes sign), grip changes mid-run (`set_axle_params`, `Simulator.set_params`),
Coulomb friction (T01 = T0: its slides are Python's), and runs advanced one publish period per call.
"""

from pathlib import Path

import numpy as np
import pytest

import railgrip_core.model.solver as solver
from railgrip_core.model.lewandowski import SingleAxleKernel
from railgrip_core.model.plant import Plant
from railgrip_core.model.vehicle import Vehicle, VehicleState, Wheelset
from railgrip_core.runs.scenario import load_scenario

pytest.importorskip("numba")

SCENARIOS = sorted(str(p) for p in Path("config/scenarios").rglob("*.yaml")
                   if load_scenario(p).vehicle is None)
SIM_FIELDS = ("time_ns", "vehicle_speed", "wheel_speed", "tangential_force", "applied_torque", "slip_velocity",
              "slipped")
COUNTERS = ("position", "angles", "onsets", "onset_times", "slip_distance", "drive_impulse", "wheel_impulse",
            "vehicle_impulse", "step_count")


def test_the_scenarios_cover_the_single_axle_layout():
    assert {Path(s).stem for s in SCENARIOS} >= {"paper_emu", "braking", "below_threshold", "wet_rail"}


def _run(params, rate, state, blocks, per, compiled, monkeypatch):
    """Samples of each block (demands (n, 1), then {param: value} to set after it or None) and the plant; the
    number of steps solver._general_step took in Python."""
    calls = []
    general = solver._general_step
    monkeypatch.setattr(solver, "_general_step", lambda *a: calls.append(1) or general(*a))
    plant = Plant(Vehicle(params.mass, (Wheelset(params),)), rate, VehicleState(state[0], (state[1],), (state[2],)),
                  contact=SingleAxleKernel())
    plant.use_compiled = compiled
    out = []
    for demands, change in blocks:
        out.append(plant.advance(demands, per))
        if change:
            plant.set_axle_params(change)
    monkeypatch.setattr(solver, "_general_step", general)
    return out, plant, len(calls)


def _simulator(params, rate, state, blocks, per):
    sim = solver.Simulator(params, rate, solver.State(*state))
    out = []
    for demands, change in blocks:
        out.append(sim.advance(demands[:, 0], per))
        if change:
            sim.set_params(sim.params.replace(**change))
    return out


def _check(params, rate, state, blocks, per, monkeypatch):
    """The three runs agree bit for bit; returns (Python general steps of the compiled run, of the pure run)."""
    fast, fast_plant, fast_calls = _run(params, rate, state, blocks, per, True, monkeypatch)
    slow, slow_plant, slow_calls = _run(params, rate, state, blocks, per, False, monkeypatch)
    reference = _simulator(params, rate, state, blocks, per)
    for a, b, ref in zip(fast, slow, reference):
        for field in a.__dataclass_fields__:
            assert np.array_equal(getattr(a, field), getattr(b, field), equal_nan=True), field
        for field in SIM_FIELDS:
            ours = getattr(a, field)
            assert np.array_equal(ours[:, 0] if ours.ndim == 2 else ours, getattr(ref, field)), field
    for name in COUNTERS:
        assert getattr(fast_plant, name) == getattr(slow_plant, name), name
    assert fast_plant.state == slow_plant.state
    return fast_calls, slow_calls


@pytest.mark.parametrize("path", SCENARIOS)
def test_every_single_axle_scenario_is_the_python_plant_and_the_simulator_bit_for_bit(path, monkeypatch):
    scenario = load_scenario(path)
    per = scenario.steps_per_sample
    n = scenario.n_samples() * per
    demands = scenario.torque.step_means(n, 1.0 / scenario.physics_rate)[:, None]
    fast_calls, slow_calls = _check(scenario.params, scenario.physics_rate, scenario.initial_state,
                                    [(demands, None)], per, monkeypatch)
    assert fast_calls <= slow_calls // 10  # the loop took the slipping steps itself


def _paper():
    return load_scenario("config/scenarios/paper_emu.yaml").params


def _ramp(times_torques, seconds, rate=10000.0):
    """Per-step demands (n, 1) of a piecewise-linear torque [s, N·m], at each step's start."""
    t = np.arange(int(round(seconds * rate))) / rate
    xs, ys = zip(*times_torques)
    return np.interp(t, xs, ys)[:, None]


def test_from_rest_the_resting_steps_and_the_start(monkeypatch):
    p = _paper()
    demands = _ramp([(0.0, 0.0), (0.05, 0.0), (0.3, 40000.0)], 0.4)
    fast, slow = _check(p, 10000.0, (0.0, 0.0, 0.0), [(demands, None)], 10, monkeypatch)
    assert slow > fast  # the resting steps (and the slips) are the loop's


def test_a_brake_to_a_stop_and_on(monkeypatch):
    p = _paper()
    demands = _ramp([(0.0, 0.0), (0.05, -30000.0), (0.6, -30000.0)], 0.6)
    _check(p, 10000.0, (0.5, 0.5 / p.wheel_radius, 0.0), [(demands, None)], 10, monkeypatch)


def test_reversing_torque(monkeypatch):
    p = _paper()
    v = 10.0
    demands = _ramp([(0.0, 30000.0), (0.2, 30000.0), (0.25, -30000.0), (0.45, -30000.0), (0.5, 30000.0)], 0.6)
    fast, slow = _check(p, 10000.0, (v, v / p.wheel_radius, 0.0), [(demands, None)], 10, monkeypatch)
    assert slow > 0


def test_grip_changes_mid_run_and_one_period_per_call(monkeypatch):
    p = _paper()
    v = 10.0
    demands = _ramp([(0.0, 0.0), (0.1, 25000.0), (1.0, 25000.0)], 0.6)
    blocks = [(demands[:1000], None), (demands[1000:2000], {"adhesion_force": 0.6 * p.adhesion_force,
                                                            "sliding_force": 0.6 * p.sliding_force}),
              (demands[2000:4000], {"adhesion_force": p.adhesion_force, "sliding_force": p.sliding_force}),
              (demands[4000:], None)]
    # the grip falls below |T| at the first change (the force is clipped to the new limit), then returns
    _check(p, 10000.0, (v, v / p.wheel_radius, 0.0), blocks, 10, monkeypatch)
    periods = [(demands[i:i + 10], None) for i in range(0, len(demands), 10)]
    _check(p, 10000.0, (v, v / p.wheel_radius, 0.0), periods, 10, monkeypatch)


def test_coulomb_friction_slides_in_python(monkeypatch):
    p = _paper().replace(sliding_force=_paper().adhesion_force)
    v = 10.0
    demands = _ramp([(0.0, 0.0), (0.1, 40000.0), (0.4, 40000.0)], 0.4)
    fast, slow = _check(p, 10000.0, (v, v / p.wheel_radius, 0.0), [(demands, None)], 10, monkeypatch)
    assert fast > 0  # the slides were Python's


def test_a_copy_and_a_pickle_of_the_plant_go_on_with_the_same_bits():
    """The node steps a copy first (its warm-up) and the sweep pickles: the kernel and its constants copy."""
    import copy
    import pickle

    from railgrip_core.model.compose import build_single_axle
    p = _paper()
    demands = _ramp([(0.0, 0.0), (0.1, 30000.0), (0.3, 30000.0)], 0.3)
    plant = build_single_axle(p, 10000.0, (10.0, 10.0 / p.wheel_radius, 0.0))
    plant.advance(demands[:1000], 10)
    copies = [copy.deepcopy(plant), pickle.loads(pickle.dumps(plant))]
    ours = plant.advance(demands[1000:], 10)
    for other in copies:
        theirs = other.advance(demands[1000:], 10)
        for field in ours.__dataclass_fields__:
            assert np.array_equal(getattr(ours, field), getattr(theirs, field)), field


@pytest.mark.parametrize("path", SCENARIOS)
def test_the_nodes_one_period_call_is_the_simulator_bit_for_bit(path):
    """The live loop's call, `Plant.advance_period` one publish period at a time (its kept arrays, the packed
    entry `single_axle_loop.run_single_packed`), taken to the single-axle columns as the node takes it, against
    `Simulator.advance` period by period: the same bits every period, the same onsets."""
    from railgrip_core.model import stick_loop
    from railgrip_core.model.compose import build_single_axle
    scenario = load_scenario(path)
    per = scenario.steps_per_sample
    n = scenario.n_samples() * per
    demands = scenario.torque.step_means(n, 1.0 / scenario.physics_rate)[:, None]
    plant = build_single_axle(scenario.params, scenario.physics_rate, scenario.initial_state)
    sim = solver.Simulator(scenario.params, scenario.physics_rate, solver.State(*scenario.initial_state))
    assert stick_loop.packed(plant._kernels()[0]) is not None
    for k in range(0, n, per):
        ours = solver.Samples.of_axle(plant.advance_period(demands[k:k + per]))
        theirs = sim.advance(demands[k:k + per, 0], per)
        for field in SIM_FIELDS:
            assert np.array_equal(getattr(ours, field), getattr(theirs, field)), (field, k // per)
    assert plant.onsets[0] == sim.counters.onsets
    if Path(path).stem == "paper_emu":
        assert plant.onsets[0] > 0  # the run slips: the loop's slipping steps are in it
    assert plant.state.wheel_speed[0] == sim.state.wheel_speed


def test_a_mass_change_mid_run_is_the_vehicles_as_in_simulator(monkeypatch):
    """In the single-axle layout `mass` is the vehicle's (the one axle carries it all): a run-time change of it
    (the node's `-p mass:=...`, a recorded set_parameters) moves the body's mass, as `Simulator.set_params` does."""
    p = _paper()
    v = 10.0
    demands = _ramp([(0.0, 0.0), (0.1, 25000.0), (1.0, 25000.0)], 0.6)
    blocks = [(demands[:2000], {"mass": 0.5 * p.mass}), (demands[2000:], None)]
    _check(p, 10000.0, (v, v / p.wheel_radius, 0.0), blocks, 10, monkeypatch)
