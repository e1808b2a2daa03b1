"""The vehicle node over DDS: railgrip_sim with `vehicle_file` in its own process, driven by this test process.

A two-axle vehicle at 100 Hz publish (19 topics, ~1900 messages/s, light for the collector).  Every wait asks
whether a value was ever received (`RosTestNode.wait_seen`), never what the latest one is
(/work/shared/notes/ci-flake.md); what the sim did is judged from the values it sent.
"""

from __future__ import annotations

import pytest
import yaml

from conftest import PARAMS, needs_ros, output, wait_for
from railgrip_core.bagio.topics import joint_names, vehicle_topics

pytestmark = [needs_ros, pytest.mark.ros]

N = 2
PERIOD_NS = 10_000_000  # publish_rate 100 Hz
VEHICLE = {"vehicle": {"axles": [{"position": 0.0}, {"position": 2.5}]}}


@pytest.fixture
def vehicle_sim(ros_node, start_railgrip, tmp_path, request):
    ns = "v_" + "".join(c if c.isalnum() else "_" for c in request.node.name)[:40]
    path = tmp_path / "vehicle.yaml"
    path.write_text(yaml.safe_dump(VEHICLE))
    outputs = {t: m for t, m in vehicle_topics(N, with_commands=False).items() if t != "/clock"}
    keys = {t: f"/{ns}/{t}" for t in outputs}
    for t, m in outputs.items():
        ros_node.clear(keys[t])
        ros_node.collect(keys[t], m)
    from std_msgs.msg import Float64

    from railgrip_ros.conversions import COMMAND_QOS
    cmds = [ros_node.publisher(Float64, f"/{ns}/axle_{k}/torque_cmd", COMMAND_QOS) for k in (1, 2)]
    proc = start_railgrip("sim", "--params", PARAMS, "--ros-args", "-r", f"__ns:=/{ns}", "-p", "command_timeout:=0.0",
                          "-p", "publish_rate:=100.0", "-p", f"vehicle_file:={path}")
    wait_for(lambda: all(c.get_subscription_count() > 0 for c in cmds), "the sim's axle_<k>/torque_cmd subscriptions",
             proc=proc)
    proc.ns = ns
    return proc, keys, cmds


def test_publishes_every_vehicle_topic_and_stamped_joint_states(ros_node, vehicle_sim):
    proc, keys, _ = vehicle_sim
    for topic, key in keys.items():
        ros_node.wait_seen(key, lambda v: True, f"a message on {topic}", proc=proc)
    js = keys["joint_states"]
    ros_node.wait_seen(js, lambda m: m["header"]["stamp"]["sec"] >= 1, "joint_states stamped past 1 s", proc=proc)
    states = ros_node.values(js)
    stamps = [m["header"]["stamp"]["sec"] * 1_000_000_000 + m["header"]["stamp"]["nanosec"] for m in states]
    # sim time: whole publish periods, one per message, in order (the node's clock, not the wall)
    assert all(s % PERIOD_NS == 0 for s in stamps) and stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    assert all(list(m["name"]) == joint_names(N) and len(m["position"]) == len(m["velocity"]) == len(m["effort"]) == N
               for m in states)


def test_each_axle_takes_only_its_own_command(ros_node, vehicle_sim):
    from std_msgs.msg import Float64
    proc, keys, cmds = vehicle_sim
    cmds[0].publish(Float64(data=1500.0))
    cmds[1].publish(Float64(data=4500.0))
    one, two = keys["axle_1/applied_torque"], keys["axle_2/applied_torque"]
    ros_node.wait_seen(one, lambda v: v == 1500.0, "axle_1/applied_torque = 1500", proc=proc)
    ros_node.wait_seen(two, lambda v: v == 4500.0, "axle_2/applied_torque = 4500", proc=proc)
    assert 4500.0 not in ros_node.values(one) and 1500.0 not in ros_node.values(two)
    # and joint_states carries the same efforts, axle by axle
    ros_node.wait_seen(keys["joint_states"], lambda m: list(m["effort"]) == [1500.0, 4500.0],
                       "joint_states effort = [1500, 4500]", proc=proc)


def test_a_grip_change_reaches_every_axle(ros_node, vehicle_sim):
    from rcl_interfaces.msg import Parameter as ParamMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParametersAtomically

    proc, keys, _ = vehicle_sim
    request = SetParametersAtomically.Request()
    for name, value in (("adhesion_force", 15000.0), ("sliding_force", 9000.0)):
        request.parameters.append(ParamMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                                           double_value=value)))
    response = ros_node.call(SetParametersAtomically, f"/{proc.ns}/railgrip_sim/set_parameters_atomically", request)
    assert response.result.successful, response.result.reason
    for k in (1, 2):  # T0 under each axle (no track, no load transfer: the new base value)
        ros_node.wait_seen(keys[f"axle_{k}/adhesion_force"], lambda v: v == 15000.0, f"axle_{k}/adhesion_force = 15000",
                           proc=proc)


@pytest.mark.parametrize("content, named", [
    ("vehicle: {axles: [{position: -2.0}]}\n", "vehicle.axles[0].position"),
    ("duration: 1.0\n", "holds none of the vehicle keys"),
    ("track: [{from: 9.0, to: 1.0, preset: wet}]\n", "track"),
])
def test_bad_vehicle_file_is_one_named_startup_line(railgrip, tmp_path, content, named):
    path = tmp_path / "bad.yaml"
    path.write_text(content)
    r = railgrip("sim", "--params", PARAMS, "--ros-args", "-p", f"vehicle_file:={path}", timeout=60)
    assert r.returncode == 2, r.stderr
    lines = [line for line in r.stderr.splitlines() if line.startswith("railgrip sim:")]
    assert len(lines) == 1 and "vehicle_file" in lines[0] and named in lines[0] and str(path) in lines[0], r.stderr


def test_missing_vehicle_file_is_a_startup_error(railgrip, tmp_path):
    r = railgrip("sim", "--params", PARAMS, "--ros-args", "-p", f"vehicle_file:={tmp_path / 'none.yaml'}",
                 timeout=60)
    assert r.returncode == 2 and "cannot be read" in r.stderr, r.stderr


def test_run_fast_of_a_vehicle_scenario_gives_each_axle_its_table_and_resimulates_bit_for_bit(railgrip, tmp_path):
    """`railgrip run --fast` (sim + driver over DDS, lock-step) on a two-axle scenario with one table per axle."""
    import numpy as np

    from railgrip_core.runs.scenario import load_scenario, simulate_vehicle
    from railgrip_core.testing import assert_matches_resimulation, load_run

    path = tmp_path / "two.yaml"
    path.write_text(yaml.safe_dump({
        "parameters": str(PARAMS), "duration": 0.3, "publish_rate": 1000.0, **VEHICLE,
        "drive": {"time_constant": 0.01},
        "torque_per_axle": [[[0.0, 0.0], [0.3, 9000.0]], [[0.0, 3000.0], [0.3, 3000.0]]]}))
    bag = tmp_path / "two.mcap"
    r = railgrip("run", path, "--out", bag, "--fast", timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "axle 1: no frictional slip" in r.stdout and "axle 2: no frictional slip" in r.stdout, r.stdout
    run = load_run(bag)
    assert run.layout == "vehicle" and run.n_axles == 2 and len(run) == 300
    scenario = load_scenario(path)
    t0 = np.round(np.arange(300) * 1e-3 * 1e9).astype(np.int64) * 1e-9
    for k, table in enumerate(scenario.torque_per_axle, start=1):
        expected = (table.integral(t0 + 1e-3) - table.integral(t0)) / 1e-3  # the driver's period means
        np.testing.assert_array_equal(np.asarray(run.axle(k).torque_cmd.values[:300], dtype=float), expected)
    assert assert_matches_resimulation(run, input="commands") == "commands"
    # the batch path applies per-step means instead of period means: on a ramp of slope s they differ by at most
    # s * P / 2 (15 N·m here; the drive lag smooths it further): bound s * P; the speeds follow to 1e-3
    batch, _ = simulate_vehicle(scenario)
    assert np.max(np.abs(run.axle(1).applied_torque - batch.applied_torque[:, 0])) <= 30000.0 * 1e-3
    np.testing.assert_allclose(run.vehicle_speed, batch.vehicle_speed, rtol=1e-3, atol=1e-6)
