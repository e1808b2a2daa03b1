"""The reference runs: what each must show, and that re-simulating its recorded input with its recorded
parameters reproduces its recorded outputs (a regression test against drift of the model).

Every check runs on two sets of bags: the reference bags in bags/ (recorded through the live node over DDS;
bags/README.md has the command of each), and the same four scenarios written by the batch path into a
temporary folder, so a change of the model that the committed bags no longer reflect shows up as a
disagreement between the two.  No ROS needed.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from railgrip_core import testing
from railgrip_core.runs.events import quasi_static_threshold
from railgrip_core.runs.batch import run_to_bag
from railgrip_core.model.params import adhesion_preset
from railgrip_core.runs.scenario import load_scenario
from railgrip_core.testing import (assert_matches_resimulation, assert_no_slip, assert_vibration_onset,
                                   assert_vibrations_end, load_run)

ROOT = Path(__file__).resolve().parent.parent
BAGS = ROOT / "bags"
SCENARIOS = ROOT / "config" / "scenarios"
NAMES = ("paper_emu", "below_threshold", "braking", "wet_rail")
MAX_BAG_BYTES = 3_000_000  # [B]: small enough for git (the paper run, 13.7 s at 1 kHz, is 2.6 MB; see bags/README.md)


@pytest.fixture(scope="session")
def batch_bags(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("batch_reference")
    out = {}
    for name in NAMES:
        out[name] = folder / f"{name}.mcap"
        run_to_bag(load_scenario(SCENARIOS / f"{name}.yaml"), out[name])
    return out


@pytest.fixture(scope="session")
def runs(batch_bags) -> dict[tuple[str, str], testing.Run]:
    """(origin, scenario name) -> Run, origin "reference" (bags/, when present) or "batch"."""
    out = {("batch", name): load_run(path) for name, path in batch_bags.items()}
    for name in NAMES:
        if (BAGS / f"{name}.mcap").exists():
            out[("reference", name)] = load_run(BAGS / f"{name}.mcap")
    return out


ORIGINS = ("reference", "batch")


def get(runs, origin: str, name: str) -> testing.Run:
    if (origin, name) not in runs:
        pytest.skip(f"bags/{name}.mcap is not there (yet)")
    return runs[(origin, name)]


# --- the reference bags themselves --------------------------------------------------------------------------

def test_every_reference_bag_is_there_small_and_listed_with_its_command():
    readme = (BAGS / "README.md").read_text()
    for name in NAMES:
        path = BAGS / f"{name}.mcap"
        assert path.exists(), f"reference bag {path} is missing"
        assert path.stat().st_size < MAX_BAG_BYTES, f"{path} is {path.stat().st_size} B, over {MAX_BAG_BYTES} B"
        assert re.search(rf"railgrip run \S*config/scenarios/{name}\.yaml .*--out \S*bags/{name}\.mcap", readme), \
            f"bags/README.md gives no `railgrip run ... {name}.yaml ... --out bags/{name}.mcap` command"


@pytest.mark.parametrize("name", NAMES)
def test_reference_bag_was_recorded_through_the_live_node_with_full_provenance(runs, name):
    run = get(runs, "reference", name)
    assert run.source == "railgrip_sim node", f"{name}: recorded by {run.source!r}, not the live node"
    assert run.railgrip_version and run.params is not None and run.initial_state is not None
    assert run.scenario is not None and "torque" in run.scenario
    assert run.provenance["scenario_file"].endswith(f"{name}.yaml")
    assert len(run.torque_cmd) > 0, "the commands the node received are part of the record"
    assert not run.recovered


@pytest.mark.parametrize("name", NAMES)
def test_reference_bag_was_recorded_with_the_parameters_of_its_scenario(runs, name):
    run = get(runs, "reference", name)
    scenario = load_scenario(SCENARIOS / f"{name}.yaml")
    assert run.params == scenario.params
    assert (run.physics_rate, run.publish_rate) == (scenario.physics_rate, scenario.publish_rate)
    assert run.initial_state == scenario.initial_state
    assert abs(run.duration - scenario.duration) <= 1.5 / scenario.publish_rate


# --- what each run shows --------------------------------------------------------------------------------------

@pytest.mark.parametrize("origin", ORIGINS)
def test_paper_run_slips_in_the_papers_window_and_stops_vibrating_near_t2(runs, origin):
    run = get(runs, origin, "paper_emu")
    found = assert_vibration_onset(run, between=(4.0, 4.5))  # Lewandowski et al. 2022: t1 ~ 4.25 s
    # the onset is where the model's own threshold is crossed, not the paper's M0 (docs/model.md, "Thresholds")
    assert found.torque == pytest.approx(quasi_static_threshold(run.params), rel=0.01)
    end = assert_vibrations_end(run, between=(6.0 - 0.3, 6.0 + 0.3))  # t2 = 6 s
    assert run.applied_torque[np.searchsorted(run.t, end)] < found.torque  # after the torque has fallen
    assert len(testing.vibration_intervals(run)) == 1
    assert 100.0 < testing.dominant_frequency(run) < 300.0  # [Hz] stick-slip of the contact


@pytest.mark.parametrize("origin", ORIGINS)
def test_below_threshold_run_never_slips(runs, origin):
    run = get(runs, origin, "below_threshold")
    assert_no_slip(run)
    peak = np.max(np.abs(run.tangential_force)) / run.params.adhesion_force
    assert 0.8 < peak < 0.95  # close to the limit, so the test would see a lowered threshold


@pytest.mark.parametrize("origin", ORIGINS)
def test_braking_run_slips_backwards_past_the_braking_threshold_and_regains_grip(runs, origin):
    run = get(runs, origin, "braking")
    found = assert_vibration_onset(run, between=(1.85, 2.15))
    assert found.torque < quasi_static_threshold(run.params, braking=True) < 0.0
    intervals = testing.vibration_intervals(run)
    assert len(intervals) == 1 and intervals[0].force_max < 0.0  # braking force throughout the vibrations
    assert_vibrations_end(run, between=(2.9, 3.4))
    assert np.all(np.diff(run.vehicle_speed) <= 0.0) and run.vehicle_speed[-1] > 0.0  # decelerating, still rolling


@pytest.mark.parametrize("origin", ORIGINS)
def test_wet_rail_run_uses_polachs_wet_set_and_slips_at_its_higher_limit(runs, origin):
    run = get(runs, origin, "wet_rail")
    wet = adhesion_preset("wet", run.params.wheel_load)
    for key, value in wet.items():
        assert getattr(run.params, key) == pytest.approx(value, rel=1e-12), key
    found = assert_vibration_onset(run, between=(4.7, 5.0))
    assert found.torque == pytest.approx(quasi_static_threshold(run.params), rel=0.01)
    assert_vibrations_end(run, between=(6.8, 7.4))
    assert np.max(np.abs(run.tangential_force)) <= run.params.adhesion_force


# --- re-simulation: regression against drift of the model --------------------------------------------------------

@pytest.mark.railgrip_bags("bags/*.mcap")
def test_every_reference_bag_is_reproduced_bit_for_bit_from_its_recorded_commands(railgrip_bag):
    # The node applies a command from the first physics step of the next publish period and records it at
    # that sim time (railgrip_ros.sim_node), so the torque_cmd messages rebuild the exact per-step input:
    # every output must come out bit for bit.  A failure names the first field and sample that differ.
    assert assert_matches_resimulation(railgrip_bag) == "commands"
    if railgrip_bag.layout == "vehicle":  # a vehicle's drive lags its demand: applied_torque is not its input
        return
    # and since a command holds over a whole period, the hold of applied_torque is exact too for the node
    held = testing.resimulate(railgrip_bag, input="applied_torque")
    assert testing.compare_resimulation(railgrip_bag, held, "applied_torque held (node bag)") == []


@pytest.mark.parametrize("name", NAMES)
def test_batch_bag_is_reproduced_bit_for_bit_from_its_scenario(runs, name):
    assert assert_matches_resimulation(runs[("batch", name)], input="scenario") == "scenario"


@pytest.mark.parametrize("origin", ORIGINS)
@pytest.mark.parametrize("name", NAMES)
def test_zero_order_hold_of_applied_torque_reproduces_within_the_stated_tolerances(runs, origin, name):
    # The fallback for bags without usable commands (testing.ZOH_TOLERANCES, bags/README.md "Tolerances").
    assert assert_matches_resimulation(get(runs, origin, name), input="applied_torque") == "applied_torque"


@pytest.mark.parametrize("name", NAMES)
def test_reference_and_batch_runs_agree_on_their_events(runs, name):
    """The live node (driven over DDS) and the batch path run the same scenario: same slip story, within what
    the driver's sampling of the torque table changes (the batch path takes exact step means)."""
    ref, batch = get(runs, "reference", name), runs[("batch", name)]
    o_ref, o_batch = testing.onset(ref), testing.onset(batch)
    assert (o_ref is None) == (o_batch is None)
    if o_ref is not None:
        assert abs(o_ref.time - o_batch.time) <= 0.01, (o_ref, o_batch)
        assert abs(testing.vibration_intervals(ref)[-1].end - testing.vibration_intervals(batch)[-1].end) <= 0.05
    n = min(len(ref), len(batch))
    peak = np.max(np.abs(batch.vehicle_speed))
    assert np.max(np.abs(ref.vehicle_speed[:n] - batch.vehicle_speed[:n])) <= 2e-3 * peak
