"""The anti-slip controller in the live loop: `railgrip run` with a scenario that names a controller starts the
antislip node between driver and sim, all three in lock-step over DDS; the run finishes, every axle gets one
command per period, the bag re-simulates bit for bit from the commands the sim received, and it equals the
in-process closed loop of `railgrip simulate` bit for bit (commands, wheel speeds, forces).

That last check failed in about 1 run in 3 on a loaded machine until the antislip node's initial commands
waited for the driver's first demand (railgrip_core.control.online): a driver that matched after the sim had
started sent period 5's demand first, and the controller counted it as period 0's.  A driver started 5 s late
reproduced it every time; with the wait, 2 of 2 such runs and every run since are bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

import subprocess

from conftest import PARAMS, REPO, _lock_domain, needs_ros, railgrip_cmd
from railgrip_core.control import CURRENT_DEFAULTS
from railgrip_core.runs.scenario import load_scenario
from railgrip_core.testing import assert_matches_resimulation, load_run

pytestmark = [needs_ros, pytest.mark.ros, pytest.mark.slow]

# Two axles entering a wet patch at 5 m from 3 m/s, above the patch's limit, tooth-wheel sensors on.
SCENARIO = {
    "parameters": str(PARAMS), "duration": 2.0, "publish_rate": 500.0,
    "initial_state": {"vehicle_speed": 3.0, "wheel_speed": 3.0 / 0.42},
    "vehicle": {"axles": [{"position": 0.0}, {"position": 2.5}]},
    "track": [{"from": 5.0, "to": 400.0, "factor": 0.6}],
    "sensors": {"pulses_per_rev": 100, "speed_noise": 0.01, "seed": 3},
    "torque": [[0.0, 0.0], [0.3, 16000.0], [9.0, 16000.0]],
}


_HELD: list = []  # domain locks of this module's runs


@pytest.fixture(scope="module", autouse=True)
def _release_domains():
    yield
    for lock in _HELD:
        lock.close()


@pytest.mark.parametrize("controller", ["slip_speed", "reduce_on_slip"])
def test_a_live_closed_loop_runs_in_lock_step_and_resimulates_from_its_commands(ros_env, tmp_path, controller):
    path = tmp_path / "closed_loop.yaml"
    path.write_text(yaml.safe_dump({**SCENARIO, "controller": {"type": controller, "rate": 100.0}}))
    bag = tmp_path / "live.mcap"
    # A domain of its own: the lock-step start matches publishers and subscriptions by count, and endpoints of
    # an earlier run's processes, not yet forgotten by DDS, would be counted too.  The lock is held to the end
    # of the module, so the next test gets another domain.
    domain, lock = _lock_domain()
    _HELD.append(lock)
    done = subprocess.run(railgrip_cmd("run", path, "--out", bag, "--fast"), env={**ros_env, "ROS_DOMAIN_ID": str(domain)},
                          capture_output=True, text=True, timeout=120, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert f"controller: {controller} at 100 Hz" in done.stdout, done.stdout + done.stderr
    run = load_run(bag)
    assert run.n_axles == 2 and len(run) == load_scenario(path).n_samples()
    for k in (1, 2):
        commands = run.axle(k).torque_cmd.values  # the answer to the last sample may come before the bag closed
        assert len(run) <= len(commands) <= len(run) + 1
        assert np.all(np.isfinite(commands)) and np.all(commands >= 0.0)
        assert np.all(commands <= 16000.0 + 1e-9), "a controller never asks for more than the driver's demand"
        assert np.any(commands[: len(run)] < 16000.0 - 1.0), "and it does cut on the patch"
    assert assert_matches_resimulation(run) == "commands"
    # The scenario leaves the controller's parameters unset: the bag names the set of defaults the antislip
    # node ran with, so closing the loop again around the recorded controller gives the same run.
    assert run.provenance["scenario"]["controller"]["defaults"] == CURRENT_DEFAULTS
    assert assert_matches_resimulation(run, input="scenario") == "scenario"
    batch_bag = tmp_path / "batch.mcap"
    done = subprocess.run(railgrip_cmd("simulate", path, "--out", batch_bag), capture_output=True, text=True,
                          timeout=120, cwd=REPO)
    assert done.returncode == 0, done.stderr
    batch = load_run(batch_bag)
    assert len(batch) == len(run)
    for k in (1, 2):
        live_axle, batch_axle = run.axle(k), batch.axle(k)
        for signal in ("applied_torque", "wheel_speed", "tangential_force", "slip_velocity"):
            np.testing.assert_array_equal(getattr(live_axle, signal), getattr(batch_axle, signal),
                                          err_msg=f"axle {k} {signal}: live lock-step != batch closed loop")
