"""The all-axle topics over DDS: the sim driven in lock-step through `commands` alone, with both its per-axle
topics and its arrays on; refused arrays; and `railgrip run --arrays`, open loop and around a controller.

Every wait asks whether a value was ever received (`RosTestNode.wait_seen`), never what the latest one is; the
lock-step sim runs a period only when every axle has its command, so the test paces it message by message."""

from __future__ import annotations

import math
import signal
import struct
import subprocess

import numpy as np
import pytest
import yaml

from conftest import PARAMS, REPO, _lock_domain, needs_ros, output, railgrip_cmd, wait_for
from railgrip_core.runs.scenario import load_scenario
from railgrip_core.testing import assert_matches_resimulation, load_run
from railgrip_core.bagio.topics import AXLE_TOPICS, vehicle_topics

pytestmark = [needs_ros, pytest.mark.ros]

N = 2
VEHICLE = {"vehicle": {"axles": [{"position": 0.0}, {"position": 2.5}]}}
NAN = float("nan")
# what the test sends on `commands`, one message per lock-step period, and what each period applies [N·m]
SENT = [[1000.0, 2000.0], [1500.0, 2500.0], [1.0, 2.0, 3.0], [NAN, 5.0], [3000.0, 4000.0]]
APPLIED = [(1000.0, 2000.0), (1500.0, 2500.0), (1500.0, 2500.0), (1500.0, 2500.0), (3000.0, 4000.0)]


# two axles with their own ramps, the drive's lag on: `railgrip run --arrays` without a controller
OPEN_LOOP = {"parameters": str(PARAMS), "duration": 0.25, "publish_rate": 1000.0, **VEHICLE,
             "drive": {"time_constant": 0.02},
             "torque_per_axle": [[[0.0, 2000.0], [0.25, 8000.0]], [[0.0, 4000.0], [0.25, 1000.0]]]}


def _bits(values) -> bytes:
    return struct.pack(f"<{len(values)}d", *values)


def _scenario(tmp_path, doc: dict):
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.fixture
def array_sim(ros_node, start_railgrip, tmp_path, request):
    ns = "a_" + "".join(c if c.isalnum() else "_" for c in request.node.name)[:40]
    path = tmp_path / "vehicle.yaml"
    path.write_text(yaml.safe_dump(VEHICLE))
    outputs = {t: m for t, m in vehicle_topics(N, with_commands=False, per_axle=True, arrays=True).items()}
    keys = {t: f"/{ns}/{t}" if not t.startswith("/") else t for t in outputs}
    subs = []
    for t, m in outputs.items():
        if t == "/clock":
            continue
        ros_node.clear(keys[t])
        subs.append(ros_node.collect(keys[t], m))
    ros_node.clear("/diagnostics")
    ros_node.collect("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
    from std_msgs.msg import Float64MultiArray

    from railgrip_ros.conversions import COMMAND_QOS
    commands = ros_node.publisher(Float64MultiArray, f"/{ns}/commands", COMMAND_QOS)
    bag = tmp_path / "arrays.mcap"
    proc = start_railgrip("sim", "--params", PARAMS, "--ros-args", "-r", f"__ns:=/{ns}", "-p", "command_timeout:=0.0",
                          "-p", "publish_rate:=100.0", "-p", f"vehicle_file:={path}", "-p", "lockstep:=true",
                          "-p", "real_time_factor:=0.0", "-p", "array_topics:=true", "-p", f"record_path:={bag}")
    wait_for(lambda: commands.get_subscription_count() > 0, "the sim's `commands` subscription", proc=proc)
    # every output matched before the first period runs (lock-step: none runs before the first command)
    wait_for(lambda: all(s.get_publisher_count() > 0 for s in subs), "the sim's publishers", proc=proc)
    return proc, keys, commands, bag


def test_lock_step_through_commands_alone_with_refusals_and_arrays_equal_to_the_per_axle_topics(ros_node, array_sim):
    from std_msgs.msg import Float64MultiArray
    proc, keys, commands, bag = array_sim
    applied = keys["axles/applied_torque"]
    for j, values in enumerate(SENT):  # one period per message, refused ones included
        commands.publish(Float64MultiArray(data=values))
        ros_node.wait_seen(applied, lambda v: True, f"period {j + 1} on axles/applied_torque", after=j, proc=proc)
    assert [tuple(m["data"]) for m in ros_node.values(applied)] == APPLIED
    # refused, counted, and the node runs on: the diagnostics say 2 of 5 rejected, the last period applied
    ros_node.wait_seen("/diagnostics", lambda m: any(kv["key"] == "commands_rejected" and kv["value"] == "2"
                                                     for kv in m["status"][0]["values"]),
                       "/diagnostics commands_rejected = 2", proc=proc)
    assert proc.poll() is None
    log = output(proc)
    assert "`data` holds 3 values [1.0, 2.0, 3.0]; the vehicle has 2 axles" in log, log
    # every array carries exactly its per-axle topics' values, period by period
    for name, (msgtype, _) in AXLE_TOPICS.items():
        arrays = [m["data"] for m in ros_node.values(keys[f"axles/{name}"])]
        assert len(arrays) == len(SENT)
        for k in range(1, N + 1):
            per_axle = ros_node.values(keys[f"axle_{k}/{name}"])
            column = [row[k - 1] for row in arrays]
            assert (per_axle == column) if msgtype.endswith("UInt8") else (_bits(per_axle) == _bits(column)), name
    wheels = [m["data"] for m in ros_node.values(keys["sensors/axles/wheel_speed"])]
    for k in range(1, N + 1):
        assert _bits(ros_node.values(keys[f"sensors/axle_{k}/wheel_speed"])) == _bits([row[k - 1] for row in wheels])
    proc.send_signal(signal.SIGINT)
    assert proc.wait(30) == 0, output(proc)
    run = load_run(bag)  # both layouts in one bag: read from the per-axle topics, the commands from the arrays
    assert len(run) == len(SENT)
    np.testing.assert_array_equal(run.axle(1).torque_cmd.values, [1000.0, 1500.0, NAN, NAN, 3000.0])
    np.testing.assert_array_equal(run.axle(2).torque_cmd.values, [2000.0, 2500.0, NAN, NAN, 4000.0])
    np.testing.assert_array_equal(run.axle(2).applied_torque, [a[1] for a in APPLIED])


def test_per_axle_topics_off_without_arrays_is_a_named_startup_error(railgrip, tmp_path):
    path = tmp_path / "vehicle.yaml"
    path.write_text(yaml.safe_dump(VEHICLE))
    r = railgrip("sim", "--params", PARAMS, "--ros-args", "-p", f"vehicle_file:={path}",
                 "-p", "per_axle_topics:=false", timeout=60)
    assert r.returncode == 2 and "`per_axle_topics` and `array_topics` are both false" in r.stderr, r.stderr
    r = railgrip("sim", "--params", PARAMS, "--ros-args", "-p", "array_topics:=true", timeout=60)
    assert r.returncode == 2 and "`vehicle_file`" in r.stderr, r.stderr


def test_run_arrays_open_loop_sends_one_array_per_period_and_resimulates_bit_for_bit(railgrip, tmp_path):
    path, bag = _scenario(tmp_path, OPEN_LOOP), tmp_path / "open_loop.mcap"
    r = railgrip("run", path, "--out", bag, "--fast", "--arrays", timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "railgrip drive: 251 commands sent" in r.stderr, r.stderr  # one array per period, not one per axle
    run = load_run(bag)
    assert run.n_axles == 2 and len(run) == 250
    assert not any(t.startswith("/axle_") and not t.endswith("torque_cmd") for t in run.topics), sorted(run.topics)
    assert len(run.topics["/commands"].t) == 251 and not len(run.topics["/axle_1/torque_cmd"].t)
    driver_tables = [table.period_means(1e-3, 251) for table in load_scenario(path).torque_per_axle]
    for k, table in enumerate(driver_tables, start=1):  # what the driver computed, carried bit for bit
        assert _bits(run.axle(k).torque_cmd.values) == _bits(table), f"axle {k}"
    assert assert_matches_resimulation(run, input="commands") == "commands"
    shown = railgrip("inspect", bag, timeout=120)
    assert shown.returncode == 0 and "axle 2" in shown.stdout, shown.stdout + shown.stderr


_HELD: list = []  # domain locks of the closed-loop run, released at the end of the module


@pytest.fixture(scope="module", autouse=True)
def _release_domains():
    yield
    for lock in _HELD:
        lock.close()


@pytest.mark.slow
def test_run_arrays_around_a_controller_equals_simulate_bit_for_bit(ros_env, railgrip, tmp_path):
    """The anti-slip node on the arrays (one wheel-speed array in, one `commands` array out per period): the
    live lock-step run equals the in-process closed loop of `railgrip simulate`, as on the per-axle topics
    (tests/test_closed_loop_live.py, the same scenario)."""
    from test_closed_loop_live import SCENARIO
    path, bag = _scenario(tmp_path, {**SCENARIO, "controller": {"type": "slip_speed", "rate": 100.0}}), tmp_path / "live.mcap"
    domain, lock = _lock_domain()  # a domain of its own: see test_closed_loop_live
    _HELD.append(lock)
    done = subprocess.run(railgrip_cmd("run", path, "--out", bag, "--fast", "--arrays"),
                          env={**ros_env, "ROS_DOMAIN_ID": str(domain)}, capture_output=True, text=True, timeout=180,
                          cwd=REPO)
    assert done.returncode == 0, done.stdout + done.stderr
    run = load_run(bag)
    assert run.n_axles == 2 and len(run) == load_scenario(path).n_samples()
    assert "/commands" in run.topics and "/axle_1/wheel_speed" not in run.topics
    assert assert_matches_resimulation(run) == "commands"
    simulated = railgrip("simulate", path, "--out", tmp_path / "batch.mcap")
    assert simulated.returncode == 0, simulated.stderr
    batch = load_run(tmp_path / "batch.mcap")
    assert len(batch) == len(run)
    for k in (1, 2):
        commands = run.axle(k).torque_cmd.values
        assert len(run) <= len(commands) <= len(run) + 1 and not math.isnan(float(np.sum(commands)))
    fields = ("applied_torque", "wheel_speed", "tangential_force", "slip_velocity", "measured_wheel_speed")
    differ = [f"axle {k} {f}" for k in (1, 2) for f in fields
              if _bits(getattr(run.axle(k), f)) != _bits(getattr(batch.axle(k), f))]
    assert not differ, f"live lock-step on the arrays != batch closed loop: {differ}"


def test_arrays_of_a_single_axle_scenario_are_refused_by_run_and_drive(railgrip):
    paper = REPO / "config" / "scenarios" / "paper_emu.yaml"
    r = railgrip("run", paper, "--out", "/nonexistent/never.mcap", "--arrays", timeout=60)
    assert r.returncode == 2 and "--arrays needs a vehicle scenario" in r.stderr, r.stderr
    r = railgrip("drive", paper, "--arrays", timeout=60)
    assert r.returncode == 2 and "--arrays" in r.stderr and "is not" in r.stderr, r.stderr
    wet = REPO / "config" / "scenarios" / "emu_full_wet_patch.yaml"
    r = railgrip("drive", wet, "--arrays", "--topic", "traction_demand", timeout=60)
    assert r.returncode == 2 and "takes no --topic" in r.stderr, r.stderr


def test_free_running_the_latest_command_of_an_axle_wins_whichever_topic_it_came_on(ros_node, start_railgrip,
                                                                                     tmp_path):
    from std_msgs.msg import Float64, Float64MultiArray

    from railgrip_ros.conversions import COMMAND_QOS
    path = _scenario(tmp_path, VEHICLE)
    ns = "a_free_running"
    for k in (1, 2):
        ros_node.clear(f"/{ns}/axle_{k}/applied_torque")
        ros_node.collect(f"/{ns}/axle_{k}/applied_torque", "std_msgs/msg/Float64")
    commands = ros_node.publisher(Float64MultiArray, f"/{ns}/commands", COMMAND_QOS)
    second = ros_node.publisher(Float64, f"/{ns}/axle_2/torque_cmd", COMMAND_QOS)
    proc = start_railgrip("sim", "--params", PARAMS, "--ros-args", "-r", f"__ns:=/{ns}", "-p", "command_timeout:=0.0",
                          "-p", "publish_rate:=100.0", "-p", f"vehicle_file:={path}")
    wait_for(lambda: commands.get_subscription_count() > 0 and second.get_subscription_count() > 0,
             "the sim's command subscriptions", proc=proc)
    commands.publish(Float64MultiArray(data=[1500.0, 4500.0]))
    one, two = f"/{ns}/axle_1/applied_torque", f"/{ns}/axle_2/applied_torque"
    ros_node.wait_seen(one, lambda v: v == 1500.0, "axle_1/applied_torque = 1500 from the array", proc=proc)
    at = ros_node.wait_seen(two, lambda v: v == 4500.0, "axle_2/applied_torque = 4500 from the array", proc=proc)
    second.publish(Float64(data=700.0))  # then axle 2's own topic: it wins on axle 2, axle 1 keeps the array's
    ros_node.wait_seen(two, lambda v: v == 700.0, "axle_2/applied_torque = 700 from torque_cmd", after=at, proc=proc)
    commands.publish(Float64MultiArray(data=[2000.0, float("inf")]))  # refused whole: both axles hold
    commands.publish(Float64MultiArray(data=[2500.0, 3500.0]))
    ros_node.wait_seen(one, lambda v: v == 2500.0, "axle_1/applied_torque = 2500 from the next array", proc=proc)
    ros_node.wait_seen(two, lambda v: v == 3500.0, "axle_2/applied_torque = 3500 from the next array", proc=proc)
    assert 2000.0 not in ros_node.values(one), "a refused array applies to no axle"
    assert "commands refused: `data[1]` = inf is not a finite number" in output(proc)
