"""`railgrip drive` sends period k's command from a table computed once per run (TorqueProfile.period_means):
the same bytes as the mean it computed per period before (driver_node.period_mean), for every shipped scenario
and for tables with steps, corners between periods and times past the table's end."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import REPO
from railgrip_core.bagio import cdr
from railgrip_core.model.profiles import TorqueProfile
from railgrip_core.runs.scenario import load_scenario
from railgrip_ros.driver_node import axle_profiles, period_mean

SCENARIOS = sorted((REPO / "config" / "scenarios").rglob("*.yaml"))


def _same_bytes(profile: TorqueProfile, rate: float, duration: float) -> None:
    period = 1.0 / rate
    n = int(math.ceil(duration * rate)) + 1
    table = profile.period_means(period, n)
    # the driver's own period start: int(round(k * period * 1e9)) ns
    sent = b"".join(cdr.encode_float64(period_mean(profile, int(round(k * period * 1e9)), period)) for k in range(n))
    assert b"".join(cdr.encode_float64(float(m)) for m in table) == sent


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: str(p.relative_to(REPO / "config" / "scenarios")))
def test_every_shipped_scenario_gets_the_same_bytes(path):
    scenario = load_scenario(path)
    for profile in {id(p): p for p in axle_profiles(scenario)}.values():
        _same_bytes(profile, scenario.publish_rate, scenario.duration)


@pytest.mark.parametrize("rate", [1000.0, 500.0, 300.0, 1024.0])
def test_steps_and_corners_off_the_period_grid_get_the_same_bytes(rate):
    rng = np.random.default_rng(17)
    times = np.sort(rng.uniform(0.0, 2.0, 12))
    times[5] = times[4]  # a step
    profile = TorqueProfile(tuple(float(t) for t in times), tuple(float(m) for m in rng.uniform(-4e4, 6e4, 12)))
    _same_bytes(profile, rate, 2.5)  # past the last corner: held at the end value


def test_bad_table_arguments_are_named():
    with pytest.raises(ValueError, match="`period`"):
        TorqueProfile.constant(1.0).period_means(0.0, 3)
