"""The controller bags (bags/control/, bags/README.md) judged with the toolkit, the way a user tests a controller:
load the bag, take each axle's closed-loop metrics (railgrip_core.analysis.closed_loop_metrics), assert.  The bags were recorded
live (`railgrip run`: sim + driver + antislip node over DDS) and equal the in-process loop bit for bit.

Sensors are on in every bag (100-pulse tooth wheels, 1 % speed reference noise).  The criteria are those of
docs/control.md: sustained stick-slip = a vibration interval longer than 1.0 s inside the axle's over-limit
interval.  The claims are what the bags show (docs/control.md, whole-vehicle table), including what the
controllers do NOT achieve yet (xfail, strict: they fail the suite the day they start to pass, so the docs
get updated).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import pytest

from railgrip_core.analysis.closed_loop_metrics import run_closed_loop_metrics
from railgrip_core.testing import assert_matches_resimulation, load_run

BAGS = Path(__file__).resolve().parent.parent / "bags" / "control"
SUSTAINED = 1.0  # [s] docs/control.md
CONTROLLERS = ("reduce_on_slip", "slip_speed", "observer")


@lru_cache(maxsize=None)
def metrics(patch: str, controller: str):
    """Axle number -> the metrics of its one over-limit interval (the axle on the patch)."""
    run = load_run(BAGS / f"emu_{patch}_{controller}.mcap")
    out = run_closed_loop_metrics(run)
    assert all(len(intervals) <= 1 for intervals in out) and out[0], f"{patch}/{controller}: {out}"
    return {k: intervals[0] for k, intervals in enumerate(out, start=1) if intervals}


def paired(patch: str, controller: str):
    """(axle, controller's metrics, open loop's) for the axles on the patch in both runs."""
    ol = metrics(patch, "open_loop")
    return [(k, m, ol[k]) for k, m in metrics(patch, controller).items()]


@pytest.mark.parametrize("patch", ["wet", "leaves"])
def test_open_loop_stick_slips_on_the_patch_for_as_long_as_it_lasts(patch):
    assert len(metrics(patch, "open_loop")) == 4
    for k, m in metrics(patch, "open_loop").items():
        assert m.longest_vibration > SUSTAINED and m.longest_vibration >= 0.95 * m.duration, (k, m)
        assert m.readhesion_time != m.readhesion_time, (k, m)  # nan: it never re-adheres
        assert m.utilisation < 0.82, (k, m)  # (T0 + T01) / 2 T0 = 0.80 wet, 0.70 leaves


@pytest.mark.parametrize("patch,controller", [(p, c) for p in ("wet", "leaves") for c in CONTROLLERS])
def test_each_controller_bounds_the_slip_speed(patch, controller):
    """A quarter of open loop's peak r*omega - v at most, on every axle (open loop: 5.8-8.9 m/s wet,
    21-30 m/s leaves; the controllers: at most 0.98 m/s wet, 1.11 m/s leaves)."""
    for k, m, ol in paired(patch, controller):
        assert m.peak_slip_speed < 0.25 * ol.peak_slip_speed, (k, m, ol)


@pytest.mark.parametrize("controller", ["slip_speed", "observer"])
def test_no_sustained_stick_slip_on_the_wet_patch(controller):
    assert len(metrics("wet", controller)) == 4
    for k, m in metrics("wet", controller).items():
        assert m.longest_vibration <= SUSTAINED, (k, m)


def test_reduce_on_slip_holds_the_wet_patch_without_sustained_stick_slip_and_beats_open_loop():
    """With its hysteresis, re-cut and restore (config/scenarios/control/emu_wet_reduce_on_slip.yaml): longest
    stick-slip 0.56 / 0.53 / 0.54 / 0.45 s, 86.0-86.7 % of the available adhesion against open loop's 79.7-80.3 %
    (measured; asserted: <= 1 s, +4 points), 53-75 slip events per axle (each x1.02 release that reaches the limit
    is one slip, worked off within ~0.5 s).  Without them: 2.8 s of stick-slip and 69-80 % (docs/control.md)."""
    assert len(metrics("wet", "reduce_on_slip")) == 4
    for k, m, ol in paired("wet", "reduce_on_slip"):
        assert m.longest_vibration <= SUSTAINED, (k, m)
        assert m.utilisation > ol.utilisation + 0.04, (k, m.utilisation, ol.utilisation)


def test_the_observer_uses_95_percent_of_the_wet_patch_on_every_axle():
    """The issue's goal: >= 95 % of the available adhesion with the peak slip speed under 0.5 m/s, against open
    loop's 80 %.  Measured 95.38 / 96.01 / 95.19 / 95.57 % (open loop 79.7-80.3 %), peak 0.42-0.44 m/s (the
    creep slip at up to 16.8 m/s), 7-12 slip events per axle, none longer than 0.2 s: the observer dwelling at
    0.98 of the limit a probe found (docs/control.md, config/scenarios/control/emu_wet_observer.yaml)."""
    assert len(metrics("wet", "observer")) == 4
    for k, m, ol in paired("wet", "observer"):
        assert m.utilisation >= 0.95 and m.peak_slip_speed < 0.5, (k, m)
        assert m.utilisation > ol.utilisation + 0.14, (k, m.utilisation, ol.utilisation)


def test_the_observer_holds_the_leading_bogie_on_leaves():
    """Axles 1 and 2 (17 s on the leaf film): no stick-slip longer than 0.46 s and 83.2 / 80.5 % of the available
    adhesion against open loop's 69.6 / 69.9 % (measured; asserted: <= 1 s, +10 points)."""
    for k, m, ol in paired("leaves", "observer")[:2]:
        assert m.longest_vibration <= SUSTAINED, (k, m)
        assert m.utilisation > ol.utilisation + 0.10, (k, m.utilisation, ol.utilisation)


@pytest.mark.parametrize("controller", [
    pytest.param(c, marks=pytest.mark.xfail(strict=True, reason="measured: on the leaf film (creep peak 0.84 % of v, "
                 "below the 1 % speed-reference noise) reduce_on_slip and slip_speed stick-slip for > 1 s on every "
                 "axle (docs/control.md)")) for c in ("reduce_on_slip", "slip_speed")] + ["observer"])
def test_no_sustained_stick_slip_on_leaves(controller):
    """The observer (config/scenarios/control/emu_leaves_observer.yaml): longest stick-slip 0.37 / 0.46 / 0.66 /
    0.81 s (measured; before its rear-bogie settings 1.93 / 1.96 s on axles 3 / 4, docs/control.md)."""
    assert len(metrics("leaves", controller)) == 4
    for k, m in metrics("leaves", controller).items():
        assert m.longest_vibration <= SUSTAINED, (k, m)


def test_the_observer_beats_open_loop_on_every_axle_on_leaves():
    """Measured 83.2 / 80.5 / 81.9 / 76.2 % of the available adhesion against open loop's 69.6 / 69.9 / 70.0 /
    70.6 %; asserted: +5 points on every axle."""
    for k, m, ol in paired("leaves", "observer"):
        assert m.utilisation > ol.utilisation + 0.05, (k, m.utilisation, ol.utilisation)


def test_slip_speed_uses_more_adhesion_than_open_loop_on_every_axle_of_the_wet_patch():
    """Measured +10.1 to +10.5 points (90.5-90.8 % against 79.7-80.3 %); the margin asserted is 7 points."""
    assert len(metrics("wet", "slip_speed")) == 4
    for k, m, ol in paired("wet", "slip_speed"):
        assert m.utilisation > ol.utilisation + 0.07, (k, m.utilisation, ol.utilisation)


def test_controllers_never_read_ground_truth_in_the_bags_they_made():
    """The live bags carry the measured signals the controllers used and the commands the sim received from
    the antislip node (the sim records its inputs, not the driver's `traction_demand`: the demand is the
    scenario's `torque` table, as the driver sent it)."""
    run = load_run(BAGS / "emu_wet_observer.mcap")
    assert "/sensors/vehicle_speed" in run.topics
    assert all(len(run.axle(k).torque_cmd) == len(run.t) + 1 for k in range(1, 5))  # one per period and at 0
    assert run.provenance["sensors"] == {"pulses_per_rev": 100, "seed": 1, "speed_noise": 0.01}
    assert run.scenario["controller"]["type"] == "observer"


@pytest.mark.parametrize("patch", ["wet", "leaves"])
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_a_live_controlled_bag_equals_the_in_process_loop_bit_for_bit(patch, controller):
    """Recorded by `railgrip run` (sim + driver + antislip node over DDS, lock-step); the re-simulation rebuilds
    the controller from the scenario the bag records and closes the loop in-process (`railgrip simulate`'s
    path): the same bag bit for bit.  It re-simulates from the commands the sim received too."""
    run = load_run(BAGS / f"emu_{patch}_{controller}.mcap")
    assert assert_matches_resimulation(run, input="scenario") == "scenario"
    assert assert_matches_resimulation(run, input="commands") == "commands"


@pytest.mark.parametrize("patch", ["wet", "leaves"])
def test_a_live_open_loop_bag_resimulates_from_its_commands(patch):
    assert assert_matches_resimulation(load_run(BAGS / f"emu_{patch}_open_loop.mcap"), input="commands") == "commands"
