"""The node runs Polach's law on its single axle from the read-only parameter `contact` (DDS, marked ros).

The sim records itself (wait_for_command, then as fast as possible to stop_time); the test sends one command.
The bag's provenance names the law with its resolved constants, and the bag re-simulates bit for bit from the
bag alone.  A bad `contact` value is one named start-up line.
"""

from __future__ import annotations

import json

import pytest
import yaml

from conftest import PARAMS, needs_ros, output, wait_for

pytestmark = [needs_ros, pytest.mark.ros]

CONTACT = "{model: polach, preset: wet, contact_stiffness: 2.08575e13, semi_axes: [0.006, 0.006]}"


def settings_file(tmp_path, **values):
    path = tmp_path / "settings.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": values}}))  # any namespace
    return path


def test_the_node_runs_polach_from_its_contact_parameter_and_the_bag_resimulates(ros_node, start_railgrip,
                                                                                 tmp_path):
    from std_msgs.msg import Float64

    from railgrip_core.testing import assert_matches_resimulation, load_run
    from railgrip_ros.conversions import COMMAND_QOS

    bag = tmp_path / "polach.mcap"
    ns = "polach_node"
    extra = settings_file(tmp_path, contact=CONTACT, record_path=str(bag), lockstep=True, real_time_factor=0.0,
                          stop_time=0.3, command_timeout=0.0, publish_rate=1000.0, initial_vehicle_speed=5.0,
                          initial_wheel_speed=5.0 / 0.42)
    ros_node.clear("/clock")
    ros_node.collect("/clock", "rosgraph_msgs/msg/Clock")
    proc = start_railgrip("sim", "--params", PARAMS, "--ros-args", "-r", f"__ns:=/{ns}", "--params-file", extra)
    cmd = ros_node.publisher(Float64, f"/{ns}/torque_cmd", COMMAND_QOS)
    wait_for(lambda: cmd.get_subscription_count() > 0, "the sim's torque_cmd subscription", proc=proc)
    # lock-step: one command per 1 ms period, 50 at a time (the command queue holds 100); the k-th is held
    # over the k-th period whenever it arrives.  Above the wet set's peak (2 T0 r = 21 kN·m): a spin-up.
    for done in range(50, 301, 50):
        for k in range(50):
            cmd.publish(Float64(data=25000.0 + 20.0 * (done - 50 + k)))
        if done < 300:
            ros_node.wait_seen("/clock", lambda ns_, n=done: ns_ >= n * 1_000_000,  # sim time [ns]
                               f"/clock at {done} ms", proc=proc)
    proc.wait(timeout=120)
    assert proc.returncode == 0, output(proc)
    run = load_run(bag)
    assert run.n_axles == 1 and len(run) == 300
    contact = json.loads(run.metadata["railgrip"]["contact"])  # the resolved constants, per axle
    assert contact["model"] == "polach" and contact["axles"][0]["friction_coefficient"] == 0.30
    assert contact["axles"][0]["contact_stiffness"] == 2.08575e13
    assert run.axle(1).slip_state.any()  # past the peak: Polach's slip_state
    assert assert_matches_resimulation(run, input="commands") == "commands"


@pytest.mark.parametrize("value, named", [
    ("{model: kalker}", "contact.model"),
    ("{model: polach, preset: wet}", "contact.contact_stiffness"),
])
def test_a_bad_contact_parameter_is_one_named_startup_line(railgrip, tmp_path, value, named):
    r = railgrip("sim", "--params", PARAMS, "--ros-args", "--params-file", settings_file(tmp_path, contact=value))
    assert r.returncode == 2 and named in r.stderr, r.stdout + r.stderr
