"""bags/emu_full_wet_patch.mcap: the whole EMU (4 driven axles, 172 t) running onto a wet patch, recorded
through the live vehicle node by `railgrip run --fast` (bags/README.md).  Its bit-for-bit re-simulation from the
recorded per-axle commands is in tests/test_bags.py (every bag in bags/).  No ROS needed."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from railgrip_core import testing
from railgrip_core.runs.scenario import load_scenario, simulate_vehicle
from railgrip_core.testing import assert_slips_before, assert_vibration_onset, load_run

ROOT = Path(__file__).resolve().parent.parent
BAG = ROOT / "bags" / "emu_full_wet_patch.mcap"
SCENARIO = load_scenario(ROOT / "config" / "scenarios" / "emu_full_wet_patch.yaml")
MAX_BYTES = 8_000_000  # [B]: 16 s of 4 axles at 500 Hz is ~6.6 MB (bags/README.md)
PERIOD = 1.0 / SCENARIO.publish_rate  # [s]


@pytest.fixture(scope="module")
def run():
    return load_run(BAG)


def entry_times(run) -> list[float]:
    """When each axle's own position reaches the patch [s], from the recorded x(t) of the leading axle."""
    start = SCENARIO.track.segments[0].start
    return [float(np.interp(start + a.position, run.vehicle_position, run.t)) for a in SCENARIO.vehicle.axles]


def test_bag_is_small_enough_and_listed_with_its_command():
    assert BAG.stat().st_size < MAX_BYTES
    readme = (ROOT / "bags" / "README.md").read_text()
    assert re.search(r"railgrip run config/scenarios/emu_full_wet_patch\.yaml --out bags/emu_full_wet_patch\.mcap "
                     r"--fast", readme)


def test_recorded_by_the_live_vehicle_node_with_the_scenarios_setup(run):
    assert run.source == "railgrip_sim node" and run.layout == "vehicle" and run.n_axles == 4
    assert run.params == SCENARIO.params and run.initial_state == SCENARIO.initial_state
    assert (run.physics_rate, run.publish_rate) == (SCENARIO.physics_rate, SCENARIO.publish_rate)
    assert run.provenance["vehicle"]["mass"] == SCENARIO.vehicle.body_mass
    assert run.provenance["track"] == SCENARIO.raw["track"] and run.provenance["drive"] == SCENARIO.raw["drive"]
    assert run.provenance["scenario_file"].endswith("emu_full_wet_patch.yaml")
    assert len(run) == SCENARIO.n_samples() and not run.recovered


def test_each_axle_slips_in_the_period_its_position_reaches_the_patch(run):
    for k, entry in enumerate(entry_times(run), start=1):
        # the sample that first says "slipped" is the end of the period holding the entry
        found = assert_vibration_onset(run, between=(entry, entry + PERIOD), axle=k)
        assert found.time - PERIOD <= entry <= found.time
    for first, then in ((1, 2), (2, 3), (3, 4)):
        assert_slips_before(run, first=first, then=then)


def test_commands_are_the_drivers_period_means_of_the_scenario_table(run):
    # what the lock-step driver sends for period [t, t + P]: the mean of the table over it, the same for all axles
    t0 = np.round(np.arange(len(run)) * PERIOD * 1e9).astype(np.int64) * 1e-9  # railgrip_ros.driver_node, exactly
    torque = SCENARIO.torque
    expected = (torque.integral(t0 + PERIOD) - torque.integral(t0)) / PERIOD
    for k in range(1, 5):
        commands = np.asarray(run.axle(k).torque_cmd.values[:len(run)], dtype=float)
        np.testing.assert_array_equal(commands, expected)


def test_live_run_agrees_with_the_batch_run_within_the_input_sampling(run):
    """The batch path takes the table's mean per physics step, the live driver its mean per publish period: the
    inputs differ on the 0.5 s ramp only (by up to slope x P / 2 = 32 N·m) and by round-off after it.  So the same
    slip story: every axle's onset within one period, the speed within 1e-4 of its peak."""
    batch, _ = simulate_vehicle(SCENARIO)
    for k in range(1, 5):
        live_onset = testing.onset(run, axle=k).time
        idx = int(np.flatnonzero(batch.slipped[:, k - 1])[0])
        assert abs(live_onset - batch.t[idx]) <= PERIOD + 1e-9
    peak = float(np.max(np.abs(batch.vehicle_speed)))
    assert float(np.max(np.abs(run.vehicle_speed - batch.vehicle_speed))) <= 1e-4 * peak
