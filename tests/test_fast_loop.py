"""The closed loop's fast paths give the same bits as the reference paths they replace: the compiled tooth-wheel
block (railgrip_core.model.tooth_loop) against `ToothWheel`'s numpy path, the driver's demand at all control instants
at once (`ProfileDemand.at`) against one instant at a time, and a whole closed loop with both against it
without them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from railgrip_core.control.loop import profile_demand
from railgrip_core.model.profiles import TorqueProfile
from railgrip_core.runs.scenario import load_scenario, simulate_vehicle
from railgrip_core.model.sensors import Sensors, SensorSpec, ToothWheel


def _compiled_or_skip():
    pytest.importorskip("numba")
    from railgrip_core.model import tooth_loop
    if tooth_loop.compiled() is None:
        pytest.skip("the compiled loop is switched off (RAILGRIP_NUMBA=0)")


def _angles(rng, n_steps: int, dt: float) -> np.ndarray:
    """A wheel angle that accelerates, stands, turns back a little and runs again [rad]."""
    w = np.concatenate([np.linspace(0.0, 40.0, n_steps // 4), np.zeros(n_steps // 8),
                        np.full(n_steps // 16, -3.0), rng.uniform(0.0, 60.0, n_steps - n_steps // 4
                                                                  - n_steps // 8 - n_steps // 16)])
    return np.cumsum(w) * dt


@pytest.mark.parametrize("ppr,block", [(60, 7), (100, 100), (300, 33), (100, 1)])
def test_the_compiled_tooth_wheel_reads_the_same_bits_as_the_numpy_path(ppr, block):
    _compiled_or_skip()
    rng = np.random.default_rng(ppr + block)
    dt, n = 1e-4, 24000
    t = np.arange(1, n + 1) * dt
    angle = _angles(rng, n, dt)
    readings = []
    for compiled in (True, False):
        wheel = ToothWheel(ppr, timeout=0.05, initial_time=0.0, initial_angle=0.01)
        wheel.use_compiled = compiled
        out = []
        for start in range(0, n, block):
            sl = slice(start, start + block)
            samples = t[sl][::5]
            out.append(wheel.measure_block(t[sl], angle[sl], samples))
        readings.append((np.concatenate(out), wheel._t, wheel._angle, wheel._k, wheel._edges.tolist()))
    fast, slow = readings
    assert np.array_equal(fast[0], slow[0]) and fast[1:] == slow[1:]
    assert (fast[0] == 0.0).any() and (fast[0] > 0.0).sum() > 0.5 * len(fast[0])  # standstill and running


def _sensor_readings(n_axles: int, ppr: int, per: int, seed: int, compiled_at) -> list[np.ndarray]:
    """(wheel, speed) readings of `n_axles` tooth wheels over 6000 steps in blocks of `per`, block j through the
    compiled path where `compiled_at(j)`."""
    rng = np.random.default_rng(seed)
    dt, n = 1e-4, 6000
    t = np.arange(1, n + 1) * dt
    angles = np.column_stack([_angles(rng, n, dt) for _ in range(n_axles)])
    sensors = Sensors(SensorSpec(pulses_per_rev=ppr, speed_noise=0.01, seed=seed), n_axles)
    blocks = []
    for j, s in enumerate(range(0, n, per)):
        for w in sensors.wheels:
            w.use_compiled = compiled_at(j)
        blocks.append(sensors.measure_block(t[s:s + per], angles[s:s + per], t[s + per - 1:s + per],
                                            np.zeros((1, n_axles)), np.ones(1)))
    return [np.concatenate([b[i] for b in blocks]) for i in (0, 1)]


def test_sensors_of_four_axles_read_the_same_bits_compiled_and_not():
    _compiled_or_skip()
    fast, slow = (_sensor_readings(4, 100, 50, 3, lambda j, c=compiled: c) for compiled in (True, False))
    assert all(np.array_equal(a, b) for a, b in zip(fast, slow))


def test_sensors_switching_between_the_all_wheel_kernel_and_the_numpy_path_keep_the_bits():
    """The wheels' states live in one array while the compiled all-wheel block takes them and go back to each
    wheel for its numpy path: switching every few blocks reads what the numpy path alone reads."""
    _compiled_or_skip()
    switching = _sensor_readings(3, 60, 10, 5, lambda j: (j // 3) % 2 == 0)
    slow = _sensor_readings(3, 60, 10, 5, lambda j: False)
    assert all(np.array_equal(a, b) for a, b in zip(switching, slow))
    assert (slow[0] > 0.0).any()


def test_the_demand_at_all_instants_at_once_equals_one_at_a_time():
    profile = TorqueProfile.from_pairs([[0.0, 0.0], [0.5, 16000.0], [3.0, 16000.0], [3.0, 2000.0], [7.3, 21000.0]])
    demand = profile_demand(profile, 1.0 / 200.0)
    times = np.array([float(k * 5_000_000) * 1e-9 for k in range(2400)])  # past the table's end too
    assert demand.at(times).tolist() == [demand(t) for t in times]


def test_a_closed_loop_with_the_fast_paths_equals_one_without(monkeypatch):
    """The demand asked per instant (a plain function) and the tooth wheels' numpy path give the same run."""
    _compiled_or_skip()
    scenario = dataclasses.replace(load_scenario("config/scenarios/control/emu_wet_observer.yaml"), duration=3.0)
    fast, _ = simulate_vehicle(scenario)
    monkeypatch.setattr(ToothWheel, "use_compiled", False)
    from railgrip_core.control import loop
    monkeypatch.setattr(loop, "profile_demand", lambda p, period: (lambda t: loop.ProfileDemand(p, period)(t)))
    slow, _ = simulate_vehicle(scenario)
    for field in fast.__dataclass_fields__:
        assert np.array_equal(getattr(fast, field), getattr(slow, field)), field
