"""The node railgrip_sim in its own process, driven over DDS by this test process (isolated ROS_DOMAIN_ID).

Runs use real_time_factor 1 and a second or two of sim time each; every wait has a generous wall-time limit
that only turns a hang into a failure, never a timing into a verdict.  This process takes ~7000 callbacks/s
from a sim and falls behind it under load, in bursts, so no wait looks at the *latest* value received (a
value that held for a moment can be skipped over): `Graph.seen` waits until a value was ever received, and
what the sim did is judged by the values it reports (its sim times, its service answers), never by when they
arrived.
"""

from __future__ import annotations

import math
import os
import re
import signal
import time
import warnings

import numpy as np
import pytest

from conftest import PARAMS, needs_ros, output, wait_for
from railgrip_core.runs.events import quasi_static_threshold
from railgrip_core.bagio.bag import BagRecoveryWarning, read_bag
from railgrip_core.errors import BagError
from railgrip_core.model.params import load_params_file

pytestmark = [needs_ros, pytest.mark.ros]

P = load_params_file(PARAMS)
THRESHOLD = quasi_static_threshold(P)  # 21.6 kN·m at the axle
FLOATS = ("wheel_speed", "vehicle_speed", "tangential_force", "slip_velocity", "applied_torque")


def base_name(topic: str) -> str:
    """`/ns/wheel_speed` -> `wheel_speed`; the global `/clock` and `/diagnostics` stay as they are."""
    return topic if topic in ("/clock", "/diagnostics") else topic.rsplit("/", 1)[-1]


class Graph:
    """This test's view of one sim: subscriptions and a torque_cmd publisher in the sim's own namespace, made
    fresh for the test (so nothing queued from an earlier sim can reach it) and destroyed after it."""

    def __init__(self, ros_node, ns: str):
        from std_msgs.msg import Float64

        from railgrip_ros.conversions import COMMAND_QOS

        self.ros, self.ns = ros_node, ns
        self.proc = None  # the sim, once started: a wait fails at once if it exits
        self.topics = [f"/{ns}/{t}" for t in FLOATS + ("slip_state",)] + ["/clock"]
        for key in self.topics:
            ros_node.clear(key)
        self.subs = [ros_node.collect(f"/{ns}/{t}", "std_msgs/msg/Float64") for t in FLOATS]
        self.subs.append(ros_node.collect(f"/{ns}/slip_state", "std_msgs/msg/UInt8"))
        self.subs.append(ros_node.collect("/clock", "rosgraph_msgs/msg/Clock"))
        self.cmd = ros_node.publisher(Float64, f"/{ns}/torque_cmd", COMMAND_QOS)

    def key(self, topic: str) -> str:
        return topic if topic.startswith("/") else f"/{self.ns}/{topic}"

    def values(self, topic: str) -> list:
        return self.ros.values(self.key(topic))

    def count(self, topic: str) -> int:
        return self.ros.count(self.key(topic))

    def seen(self, topic: str, predicate, what: str, after: int = 0) -> int:
        """Wait until a value of `topic` satisfying `predicate` was received (index >= after); its index."""
        return self.ros.wait_seen(self.key(topic), predicate, what, after=after, proc=self.proc)

    def seen_value(self, topic: str, value, after: int = 0) -> int:
        return self.seen(topic, lambda v: v == value, f"{topic} = {value!r}", after)

    def seen_run(self, topic: str, value, length: int, after: int = 0) -> int:
        """Wait until `length` consecutive messages equal to `value` were received (from index `after`);
        the index of the last of them.  (wait_seen scans each message once, in order.)"""
        run = [0]

        def counts(v) -> bool:
            run[0] = run[0] + 1 if v == value else 0
            return run[0] >= length
        return self.seen(topic, counts, f"{length} messages {topic} = {value!r} in a row", after)

    def seen_count(self, topic: str, n: int) -> int:
        """Wait until n messages of `topic` were received."""
        return self.seen(topic, lambda _: True, f"{n} messages of {topic}", after=n - 1)

    def clear(self) -> None:
        for key in self.topics:
            self.ros.clear(key)

    def call(self, srv_cls, name: str, request):
        return self.ros.call(srv_cls, f"/{self.ns}/railgrip_sim/{name}", request)

    def close(self) -> None:
        self.ros.destroy(*self.subs, self.cmd)  # between two turns of the executor (conftest.RosTestNode)


@pytest.fixture
def graph(ros_node, request):
    g = Graph(ros_node, "t_" + "".join(c if c.isalnum() else "_" for c in request.node.name)[:40])
    yield g
    g.close()


def send(graph, value: float) -> None:
    from std_msgs.msg import Float64

    graph.cmd.publish(Float64(data=float(value)))


def clock_ns(graph) -> list[int]:
    return graph.values("/clock")


@pytest.fixture
def sim(graph, start_railgrip, tmp_path):
    """Start a sim in the test's namespace (extra `-p` settings as arguments), wait for its outputs."""
    def start(*settings: str, record: bool = True):
        args = ["sim", "--params", PARAMS]
        bag = tmp_path / "live.mcap"
        if record:
            args += ["--record", bag]
        args += ["--ros-args", "-r", f"__ns:=/{graph.ns}", "-p", "command_timeout:=0.0"]  # commands held
        for s in settings:
            args += ["-p", s]
        proc = start_railgrip(*args)
        graph.proc = proc
        wait_for(lambda: "real_time_factor" in output(proc), "the sim to start", proc=proc)
        graph.clear()
        # Every collected topic, not one: DDS matches each reader on its own, and a reader matched later than a
        # short-lived value (the 0.2 s plateau before a timeout ramp) never receives it (the sim's outputs are
        # volatile; it also publishes a topic only from its next look for readers on, _POLL_REFRESH).
        wait_for(lambda: all(graph.count(t) > 5 for t in graph.topics) and graph.cmd.get_subscription_count() > 0,
                 "the sim's outputs on every collected topic and its torque_cmd subscription", proc=proc,
                 state=lambda: ", ".join(f"{graph.count(t)} {t}" for t in graph.topics)
                               + f" received, {graph.cmd.get_subscription_count()} torque_cmd subscribers")
        proc.bag = bag
        return proc
    return start


def test_outputs_respond_with_signs_and_units(graph, sim):
    proc = sim()
    send(graph, 10000.0)  # traction well below the adhesion limit
    graph.seen_value("applied_torque", 10000.0)
    k = graph.seen("vehicle_speed", lambda v: v > 0.5, "the vehicle to reach 0.5 m/s")
    graph.seen("wheel_speed", lambda w: w > 0.0, "a forward wheel speed")
    graph.seen("tangential_force", lambda f: f > 0.0, "a force driving the vehicle")
    assert all(v >= 0.0 for v in graph.values("vehicle_speed")[:k + 1])  # forward all along
    assert set(graph.values("slip_state")) == {0}
    assert all(x == 0.0 for x in graph.values("slip_velocity"))  # exactly 0.0 in adhesion
    n = graph.count("applied_torque")
    send(graph, -15000.0)  # braking
    graph.seen_value("applied_torque", -15000.0, after=n)
    graph.seen("tangential_force", lambda f: f < 0.0, "a braking (negative) tangential force")
    assert graph.values("wheel_speed")[-1] >= 0.0  # a brake never reverses the wheel
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    assert proc.wait(30) == 0, output(proc)
    # units, from the recorded samples of the traction phase: m dv/dt = 2T and J domega/dt = M - 2rT
    # (eqs. 7a, 7b) hold only if v is in m/s, omega in rad/s, T in N per wheel and M in N·m
    run = read_bag(proc.bag)
    m = run["applied_torque"].values
    sel = np.flatnonzero(m == 10000.0)
    sel = sel[sel <= sel[0] + np.argmax(m[sel[0]:] != 10000.0) - 1] if np.any(m[sel[0]:] != 10000.0) else sel
    t, T = run["tangential_force"].t[sel], run["tangential_force"].values[sel]
    v, w = run["vehicle_speed"].values[sel], run["wheel_speed"].values[sel]
    impulse = np.trapezoid(T, t)
    assert v[-1] - v[0] == pytest.approx(2 * impulse / P.mass, rel=0.01)
    assert w[-1] - w[0] == pytest.approx((10000.0 * (t[-1] - t[0]) - 2 * P.wheel_radius * impulse) / P.inertia,
                                         rel=0.01)


def test_slip_state_above_the_limit_and_back(graph, sim):
    sim()
    send(graph, 1.5 * THRESHOLD)
    graph.seen_value("slip_state", 1)
    graph.seen("slip_velocity", lambda v: v > 0.0, "a frictional slip velocity")
    assert max(graph.values("tangential_force")) <= P.adhesion_force
    n = graph.count("applied_torque")
    send(graph, 0.0)
    graph.seen_value("applied_torque", 0.0, after=n)
    # with no torque the spinning wheel is braked by the grip until it re-adheres, and then it stays adhered
    # (a stick phase of the vibrations lasts < 60 ms); each topic arrives on its own
    graph.seen_run("slip_state", 0, 200, after=n)
    graph.seen_run("slip_velocity", 0.0, 200, after=n)


def test_clock_is_monotonic_and_matches_the_samples(graph, sim):
    proc = sim()
    send(graph, 5000.0)
    graph.seen_count("/clock", 501)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(30) == 0, output(proc)
    ticks = np.array(clock_ns(graph), dtype=np.int64)
    assert np.all(np.diff(ticks) > 0)
    assert np.all(np.diff(ticks) % 1_000_000 == 0)  # whole publish periods (a slow subscriber may miss some)
    run = read_bag(proc.bag)
    clock = run["/clock"]
    assert set(np.diff(clock.log_time_ns).tolist()) == {1_000_000}  # the lossless record: every period
    np.testing.assert_array_equal(np.round(clock.values * 1e9).astype(np.int64), clock.log_time_ns)
    for topic in FLOATS + ("slip_state",):  # every output of a tick carries the tick's sim time
        np.testing.assert_array_equal(run[topic].log_time_ns, clock.log_time_ns)
    # what this process received was published by the sim, which publishes /clock at t = 0 once before its
    # first tick (not a sample, so not in the bag; it may reach this process after the sim's log line)
    assert set(ticks.tolist()) - {0} <= set(clock.log_time_ns.tolist())


def test_bad_commands_are_rejected_or_clamped(graph, sim):
    proc = sim("max_torque:=30000.0")
    send(graph, 12000.0)
    first = graph.seen_value("applied_torque", 12000.0)
    for bad in (math.nan, math.inf, -math.inf):
        send(graph, bad)
    send(graph, 1e12)
    graph.seen_value("applied_torque", 30000.0, after=first)  # a huge command clamped to max_torque
    applied = graph.values("applied_torque")
    assert all(math.isfinite(x) for x in applied)  # NaN and inf were never applied
    assert set(applied[first:]) <= {12000.0, 30000.0}
    send(graph, -1e12)
    graph.seen_value("applied_torque", -30000.0, after=first)  # clamped to -max_torque
    graph.seen_count("wheel_speed", graph.count("wheel_speed") + 100)  # the node keeps publishing
    assert "rejected (not finite)" in output(proc) or proc.poll() is None


def _set(graph, atomically: bool = False, **values):
    from rcl_interfaces.msg import Parameter as ParamMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters, SetParametersAtomically

    srv = SetParametersAtomically if atomically else SetParameters
    request = srv.Request()
    for name, value in values.items():
        if isinstance(value, str):
            pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        else:
            pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
        request.parameters.append(ParamMsg(name=name, value=pv))
    response = graph.call(srv, "set_parameters_atomically" if atomically else "set_parameters", request)
    return [response.result] if atomically else response.results


def _get(graph, name: str):
    from rcl_interfaces.srv import GetParameters

    request = GetParameters.Request(names=[name])
    return graph.call(GetParameters, "get_parameters", request).values[0]


def test_parameters_invalid_values_rejected_valid_ones_applied(graph, sim):
    proc = sim()
    (r,) = _set(graph, adhesion_force="wet")
    assert not r.successful and "adhesion_force" in r.reason and "'wet'" in r.reason
    (r,) = _set(graph, sliding_force=30000.0)  # above adhesion_force = 22000
    assert not r.successful and "sliding_force" in r.reason and "30000" in r.reason
    (r,) = _set(graph, friction_decay_velocity=-1.0)
    assert not r.successful and "friction_decay_velocity" in r.reason and "-1.0" in r.reason
    (r,) = _set(graph, adhesion_force=math.nan)
    assert not r.successful and "adhesion_force" in r.reason and "nan" in r.reason
    (r,) = _set(graph, mass=50000.0)
    assert not r.successful and "read-only" in r.reason
    assert _get(graph, "adhesion_force").double_value == P.adhesion_force  # nothing changed
    assert _get(graph, "mass").double_value == P.mass
    # a wet patch: less grip (both forces at once: one at a time, the first would break T01 <= T0)
    (r,) = _set(graph, adhesion_force=8000.0)
    assert not r.successful and "sliding_force" in r.reason
    (r,) = _set(graph, atomically=True, adhesion_force=8000.0, sliding_force=5000.0)
    assert r.successful, r.reason
    assert _get(graph, "adhesion_force").double_value == 8000.0
    send(graph, 12000.0)  # ~0.55 of the dry limit, > 2 r T0 = 6.7 kN·m on the wet patch
    graph.seen_value("slip_state", 1)  # slip on the wet patch
    assert max(graph.values("tangential_force")) <= 8000.0
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    assert proc.wait(30) == 0, output(proc)
    changes = [k for k in read_bag(proc.bag).metadata if k.startswith("railgrip.set_parameters")]
    assert len(changes) == 1  # the accepted change is in the bag, the rejected ones are not


def test_a_burst_of_commands_keeps_its_order(graph, sim):
    """Free-running, the loop takes the commands itself right before each step, and the executor may hold a
    take of its own in flight (railgrip_ros/command_intake.py): a burst sent back to back is recorded in the
    order sent, and the applied torque moves only forward through it (latest wins, never an older one after a
    newer one) to its last value."""
    proc = sim()
    values = [1000.0 + 10.0 * k for k in range(60)]  # fewer than COMMAND_QOS.depth: none may be dropped
    for value in values:
        send(graph, value)
    graph.seen_value("applied_torque", values[-1])
    proc.send_signal(signal.SIGINT)
    assert proc.wait(30) == 0, output(proc)
    run = read_bag(proc.bag)
    assert run["torque_cmd"].values.tolist() == values
    applied = [v for v in run["applied_torque"].values.tolist() if v != 0.0]  # 0.0: held before the burst
    order = [values.index(v) for v in applied]
    assert order == sorted(order) and order[-1] == len(values) - 1


def test_timeout_ramps_the_torque_to_zero(graph, sim):
    proc = sim("command_timeout:=0.2", "timeout_ramp_rate:=40000.0")
    send(graph, 20000.0)
    held = graph.seen_value("applied_torque", 20000.0)  # held for only 0.2 s of sim time
    graph.seen_value("applied_torque", 0.0, after=held)  # the timeout ramp reached zero
    proc.send_signal(signal.SIGINT)
    assert proc.wait(30) == 0
    assert output(proc).count("no torque_cmd for 0.2 s") == 1  # warned once
    run = read_bag(proc.bag)
    m = run["applied_torque"].values
    cmd_t = run["torque_cmd"].log_time_ns[0]
    t = run["applied_torque"].log_time_ns
    ramp = (t > cmd_t + 200_000_000) & (m > 0) & (m < 20000.0)
    steps = -np.diff(m)[ramp[1:] & ramp[:-1]]
    np.testing.assert_allclose(steps, 40000.0 * 1e-3, rtol=1e-9)  # ramp rate x publish period
    # the ramp starts command_timeout of sim time after the command (within one publish period)
    first = t[np.argmax(ramp)]
    assert 0.2e9 <= first - cmd_t <= 0.2e9 + 2e6


def _sim_time_ns(message: str) -> int:
    """The sim time in a ~/pause answer ("paused at t = 1.2340 s") [ns]."""
    return round(float(re.search(r"t = ([0-9.]+) s", message).group(1)) * 1e9)


def test_pause_and_reset(graph, sim):
    from std_srvs.srv import SetBool, Trigger

    period, rounding = 1_000_000, 100_000  # [ns]: a publish period; the answers print t to 0.1 ms
    proc = sim()
    send(graph, 15000.0)
    held = graph.seen_value("applied_torque", 15000.0)
    moving = graph.seen("vehicle_speed", lambda v: v > 0.1, "the vehicle to move")
    r = graph.call(SetBool, "pause", SetBool.Request(data=True))
    assert r.success
    paused_ns = _sim_time_ns(r.message)
    # the sim publishes the /clock of the tick the pause found (it may reach this process much later)
    graph.seen("/clock", lambda t: t >= paused_ns, f"the /clock of the pause, {paused_ns} ns")
    time.sleep(0.3)  # wall time passes while paused: what the sim must not count (not a verdict on timing)
    n = graph.count("/clock")
    r = graph.call(SetBool, "pause", SetBool.Request(data=False))
    assert r.success
    resumed_ns = _sim_time_ns(r.message)
    # judged by the sim's own sim times, not by arrival: it stood still over the pause (> 0.3 s of wall time,
    # 300 periods) but for a tick in flight when the pause came and one begun when the resume came
    assert paused_ns <= resumed_ns <= paused_ns + 2 * period + rounding
    # every /clock this process had received before it asked to resume was sent before it, so before that
    assert max(graph.values("/clock")[:n]) <= paused_ns + period + rounding
    graph.seen("/clock", lambda t: t > resumed_ns + 50 * period, "the clock to run again", after=n)
    ticks = np.array(clock_ns(graph))
    assert np.all(np.diff(ticks) > 0)
    r = graph.call(Trigger, "reset", Trigger.Request())
    assert r.success
    # back at rest with the torque held 0: values that came only after the reset (the vehicle was moving
    # and the torque 15000 since the indices `moving`, `held`)
    graph.seen_value("vehicle_speed", 0.0, after=moving)
    graph.seen_value("applied_torque", 0.0, after=held)
    assert np.all(np.diff(clock_ns(graph)) > 0)  # sim time keeps running forward through a reset
    assert proc.poll() is None


def test_lockstep_runs_one_period_per_command_and_queues_them_while_paused(graph, start_railgrip, ros_node, tmp_path):
    """In lock-step the loop takes every command itself (command_intake.TakeWaiter, no executor callback): k
    commands run exactly k periods, each holding its own command; commands sent while paused wait in the queue
    and run after the resume; a sim waiting for commands stops on SIGINT with a finished bag."""
    from std_srvs.srv import SetBool

    period = 1_000_000  # [ns]
    bag = tmp_path / "lockstep.mcap"
    proc = start_railgrip("sim", "--params", PARAMS, "--record", bag, "--ros-args", "-r", f"__ns:=/{graph.ns}",
                          "-p", "command_timeout:=0.0", "-p", "lockstep:=true", "-p", "real_time_factor:=0.0")
    graph.proc = proc
    diag = ros_node.collect("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
    try:
        # waiting at t = 0, it re-sends /clock for late joiners
        wait_for(lambda: graph.cmd.get_subscription_count() > 0 and graph.count("/clock") > 0,
                 "the sim's torque_cmd subscription and its /clock at t = 0", proc=proc)
        for k in range(1, 51):
            send(graph, 100.0 * k)
        graph.seen("/clock", lambda t: t == 50 * period, "the /clock of period 50")
        assert graph.call(SetBool, "pause", SetBool.Request(data=True)).success
        for k in range(51, 81):
            send(graph, 100.0 * k)

        def received() -> str | None:
            values = [{kv["key"]: kv["value"] for kv in d["status"][0]["values"]} for d in ros_node.values("/diagnostics")]
            return next((v for v in reversed(values) if v.get("phase") == "paused"), {}).get("commands_received")
        wait_for(lambda: received() == "80", "the paused sim to report 80 commands received", proc=proc,
                 state=lambda: f"commands_received {received()!r}")
        # all 80 are in, the sim is paused: it ran the first 50 periods only (nothing is in flight)
        assert max(graph.values("/clock")) == 50 * period
        assert graph.call(SetBool, "pause", SetBool.Request(data=False)).success
        graph.seen("/clock", lambda t: t == 80 * period, "the /clock of period 80")
        proc.send_signal(signal.SIGINT)  # waiting for the 81st command
        assert proc.wait(30) == 0, output(proc)
    finally:
        ros_node.destroy(diag)
        ros_node.clear("/diagnostics")
    run = read_bag(bag)
    assert run["applied_torque"].values.tolist() == [100.0 * k for k in range(1, 81)]
    assert run["/clock"].log_time_ns.tolist() == [k * period for k in range(1, 81)]
    assert run["torque_cmd"].values.tolist() == [100.0 * k for k in range(1, 81)]


def test_recorded_bag_reads_with_rosbags_and_mcap_ros2(graph, sim):
    proc = sim()
    sent = [3000.0, 6000.0, 9000.0, -2000.0]
    k = 0
    for value in sent:
        send(graph, value)
        k = graph.seen_value("applied_torque", value, after=k)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(30) == 0, output(proc)
    received = graph.values("wheel_speed")

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts: dict[str, int] = {}
    mcap_wheel, mcap_cmd = [], []
    with open(proc.bag, "rb") as f:
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            topic = base_name(channel.topic)  # the bag holds fully qualified names, /<ns>/wheel_speed
            counts[topic] = counts.get(topic, 0) + 1
            if topic == "wheel_speed":
                mcap_wheel.append(msg.data)
            elif topic == "torque_cmd":
                mcap_cmd.append(msg.data)
    assert mcap_cmd == sent  # every command received, in order
    n = counts["/clock"]
    assert all(counts[t] == n for t in FLOATS + ("slip_state",))
    # everything this process received was recorded, in the same order (the bag holds every period)
    it = iter(mcap_wheel)
    assert all(any(x == y for y in it) for x in received)
    assert len(mcap_wheel) >= len(received) > 100

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    rcounts: dict[str, int] = {}
    with AnyReader([proc.bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, raw in reader.messages():
            rcounts[base_name(conn.topic)] = rcounts.get(base_name(conn.topic), 0) + 1
            if base_name(conn.topic) == "torque_cmd":
                reader.deserialize(raw, conn.msgtype)
    assert rcounts == counts


def test_an_output_nobody_reads_is_still_recorded_and_reaches_a_later_subscriber(graph, sim):
    """The sim publishes an output only while it has a subscriber (looked up every 50 ms): with its only reader
    gone for 0.5 s the bag still holds it every period, and a reader that comes back receives it again."""
    proc = sim()
    send(graph, 7000.0)
    graph.seen_value("applied_torque", 7000.0)
    k = FLOATS.index("applied_torque")
    graph.ros.destroy(graph.subs[k])
    gone = graph.count("/clock")
    graph.seen_count("/clock", gone + 500)
    graph.ros.clear(graph.key("applied_torque"))
    graph.subs[k] = graph.ros.collect(graph.key("applied_torque"), "std_msgs/msg/Float64")
    send(graph, -3000.0)
    graph.seen_value("applied_torque", -3000.0)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(30) == 0, output(proc)
    run = read_bag(proc.bag)
    t = run["applied_torque"].log_time_ns
    assert t.tolist() == run["wheel_speed"].log_time_ns.tolist()  # every period, as the read output
    assert t[0] == 1_000_000 and set(np.diff(t).tolist()) == {1_000_000}
    assert {7000.0, -3000.0} <= set(run["applied_torque"].values.tolist())


def _children(pid: int) -> list[int]:
    with open(f"/proc/{pid}/task/{pid}/children") as f:
        return [int(c) for c in f.read().split()]


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_sigkill_of_the_node_leaves_a_finished_bag(graph, sim):
    """The bag is written by a process of the node's own (railgrip_core.bagio.bag_process): killing the node ends
    that process's input and it finishes the file with every period the node handed over."""
    proc = sim()
    send(graph, 8000.0)
    graph.seen_count("/clock", 1501)  # 1.5 s of samples (several closed chunks)
    writers = _children(proc.pid)
    assert len(writers) == 1
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    wait_for(lambda: not _running(writers[0]), "the bag writer process to finish the file")
    run = read_bag(proc.bag)
    assert not run.recovered
    t = run["/clock"].log_time_ns
    assert len(t) >= 1500 and set(np.diff(t).tolist()) == {1_000_000}
    assert run["torque_cmd"].values.tolist() == [8000.0]


def _recovered_commands(path) -> list[float]:
    """The torque_cmd values in the complete chunks of a bag still being written ([] before there are any)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagRecoveryWarning)
        try:
            return read_bag(path)["torque_cmd"].values.tolist()
        except (BagError, KeyError):
            return []


def test_sigkill_of_the_bag_writer_leaves_a_recoverable_bag(graph, sim):
    proc = sim()
    n = graph.count("/clock")  # counted from the send: the fixture's wait may already have seen 1.5 s of them
    send(graph, 8000.0)
    wait_for(lambda: len(graph.values("/clock")) > n + 1500, "1.5 s of samples after the command (closed chunks)")
    # the kill must find the command in a closed chunk (the writer process may lag the sim under load): one
    # flake in 6 runs on main killed it before the command's chunk was on disk
    wait_for(lambda: _recovered_commands(proc.bag) == [8000.0], "the command in a complete chunk of the bag",
             period=0.2, proc=proc)
    for pid in _children(proc.pid) + [proc.pid]:
        os.kill(pid, signal.SIGKILL)
    proc.wait(30)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", BagRecoveryWarning)
        run = read_bag(proc.bag)
    assert run.recovered and any(issubclass(w.category, BagRecoveryWarning) for w in caught)
    t = run["/clock"].log_time_ns
    assert len(t) >= 500 and set(np.diff(t).tolist()) == {1_000_000}
    assert run["torque_cmd"].values.tolist() == [8000.0]


@pytest.mark.parametrize("content, expected", [
    ("railgrip_sim:\n  ros__parameters:\n    wheel_radius: 0.42\n", "`mass`"),
    ("railgrip_sim:\n  ros__parameters: [1, 2\n", "not valid YAML"),
    ("some_other_node:\n  ros__parameters:\n    mass: 1.0\n", "railgrip_sim:"),
    (PARAMS.read_text().replace("mass: 43000.0", "mass: heavy"), "`mass`"),
    (PARAMS.read_text().replace("sliding_force: 13200.0", "sliding_force: 30000.0"), "sliding_force"),
    (PARAMS.read_text().replace("mass: 43000.0", "mass: 43000.0\n    adhesion_forse: 1.0"), "adhesion_forse"),
])
def test_broken_params_file_exits_cleanly(railgrip, tmp_path, content, expected):
    bad = tmp_path / "broken.yaml"
    bad.write_text(content)
    r = railgrip("sim", "--params", bad, "--ros-args", "-p", "stop_time:=0.01")
    assert r.returncode == 2, r.stderr
    assert expected in r.stderr
    assert "Traceback" not in r.stderr
    assert len([line for line in r.stderr.splitlines() if line.startswith("railgrip sim:")]) == 1
