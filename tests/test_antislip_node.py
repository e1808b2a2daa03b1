"""`railgrip antislip` over DDS against a fake sim: this test process publishes /clock, `sensors/...` and
`traction_demand` from a batch closed-loop run and collects `torque_cmd`.  The fake sends one control period at
a time and waits until the command for it has been seen (a count, never a latest value), so no history can
overflow and no timing decides anything."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from conftest import PARAMS, needs_ros, output, wait_for
from railgrip_core.bagio import cdr
from railgrip_core.control import Controller, controller_from_mapping
from railgrip_core.control.loop import profile_demand, run_closed_loop
from railgrip_core.control.single_axle import SingleAxlePlant
from railgrip_core.model.params import load_params_file
from railgrip_core.model.profiles import TorqueProfile

pytestmark = [needs_ros, pytest.mark.ros]

P = load_params_file(PARAMS)
DEMAND = TorqueProfile.from_pairs([[0.0, 0.0], [5.0, 27000.0]])
PERIODS = 30  # control periods of 10 ms sent per test
DOC = {"type": "slip_speed"}


@pytest.fixture(scope="module")
def reference():
    return run_closed_loop(SingleAxlePlant(P), controller_from_mapping(DOC), profile_demand(DEMAND, 1e-3),
                           0.01 * (PERIODS + 1), 1000.0)


class FakeSim:
    """Publishers of what railgrip_sim and railgrip drive would send, in namespace `ns`, and a collector of the
    controller's torque_cmd."""

    def __init__(self, ros_node, ns: str):
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64

        from railgrip_ros.conversions import COMMAND_QOS, STATE_QOS

        self.ros, self.ns = ros_node, ns
        node = ros_node.node
        self.clock = node.create_publisher(Clock, "/clock", STATE_QOS)
        self.pubs = {t: node.create_publisher(Float64, f"/{ns}/{t}", STATE_QOS)
                     for t in ("sensors/wheel_speed", "sensors/vehicle_speed")}
        self.pubs["traction_demand"] = node.create_publisher(Float64, f"/{ns}/traction_demand", COMMAND_QOS)
        self.cmd_topic = f"/{ns}/torque_cmd"
        ros_node.clear(self.cmd_topic)
        self.sub = ros_node.collect(self.cmd_topic, "std_msgs/msg/Float64")

    def wait_connected(self):
        wait_for(lambda: all(p.get_subscription_count() > 0 for p in [self.clock, *self.pubs.values()])
                 and self.sub.get_publisher_count() > 0, "the controller node's subscriptions and publisher")

    def commands(self) -> list[float]:
        return self.ros.values(self.cmd_topic)

    def send(self, run, demand_fn, periods: int, after_each=None):
        s = run.samples
        self.pubs["traction_demand"].publish(cdr.encode_float64(demand_fn(0.0)))
        self.clock.publish(cdr.encode_clock(0))
        wait_for(lambda: len(self.commands()) >= 1, "the initial command at /clock 0")
        for j in range(1, periods + 1):
            for k in range(10 * (j - 1), 10 * j):
                t_ns = int(s.time_ns[k])
                self.pubs["traction_demand"].publish(cdr.encode_float64(demand_fn(t_ns * 1e-9)))
                self.pubs["sensors/wheel_speed"].publish(cdr.encode_float64(float(s.measured_wheel_speed[k, 0])))
                self.pubs["sensors/vehicle_speed"].publish(cdr.encode_float64(float(s.measured_vehicle_speed[k])))
                self.clock.publish(cdr.encode_clock(t_ns))
            if after_each is None:
                wait_for(lambda: len(self.commands()) >= j + 1, f"the command for control instant {j}")
            else:
                after_each(j)


def test_the_node_gives_the_batch_loops_commands(ros_node, start_railgrip, reference):
    proc = start_railgrip("antislip", "--controller", "slip_speed", "--vehicle", PARAMS, "--ros-args",
                          "-r", "__ns:=/as1", "-p", "demand_per_period:=true")
    fake = FakeSim(ros_node, "as1")
    fake.wait_connected()
    fake.send(reference, profile_demand(DEMAND, 1e-3), PERIODS)
    got = fake.commands()
    # the batch loop's command held over control period j is the one the node sent at its start
    expected = reference.samples.demand[::10, 0][:PERIODS + 1]
    np.testing.assert_array_equal(got, expected)
    assert expected[-1] > 0.0 and proc.poll() is None, output(proc)


class Raising(Controller):
    name = "raising"

    def command(self, m):
        if m.t > 0.105:
            raise RuntimeError("sensor table exhausted")
        return m.demand


def test_a_failing_controller_is_logged_and_publishes_no_more(ros_node, ros_env, reference):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from railgrip_ros.antislip_node import AntislipNode

    context = rclpy.Context()
    rclpy.init(context=context, args=["node", "--ros-args", "-r", "__ns:=/as2"])
    node = AntislipNode(Raising(), {"wheel_radius": P.wheel_radius, "demand_per_period": True}, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spin = threading.Thread(target=executor.spin, daemon=True)
    spin.start()
    try:
        fake = FakeSim(ros_node, "as2")
        fake.wait_connected()

        def until_consumed(j):  # after the error there is no command to wait for: wait until the node has read it
            loop = node.loop
            wait_for(lambda: loop.clock_ns == 10_000_000 * j and (loop.waiting == 0 or loop.error is not None),
                     f"the node to take control period {j}")

        fake.send(reference, profile_demand(DEMAND, 1e-3), 15, after_each=until_consumed)
        err = node.loop.error
        assert err is not None and "controller `raising` stopped at t = 0.1100 s" in str(err)
        assert "RuntimeError: sensor table exhausted" in str(err)
        assert node.published == 11  # /clock 0 and the instants 10 ms ... 100 ms; none from 110 ms on
        wait_for(lambda: len(fake.commands()) >= 11, "the 11 commands sent")
        assert len(fake.commands()) == 11
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_bad_controller_settings_exit_2_with_one_line(railgrip, tmp_path):
    bad = tmp_path / "ctrl.yaml"
    bad.write_text("controller: {type: slip_speed, kp: -1.0}\n")
    cases = [(["--controller", "pid"], "`controller.type`"),
             (["--params", bad], "`controller.kp`"),
             (["--controller", "observer"], "`controller.inertia`"),
             (["--controller", "slip_speed", "--params", tmp_path / "missing.yaml"], "cannot be read"),
             (["--controller", "slip_speed", "--vehicle", PARAMS, "--ros-args", "-p", "publish_rate:=250.0"],
              "must divide the publish rate"),
             (["--controller", "slip_speed"], "`wheel_radius` [m] is not set")]
    for args, words in cases:
        res = railgrip("antislip", *args)
        assert res.returncode == 2 and words in res.stderr, (args, res.stderr)
        assert len(res.stderr.strip().splitlines()) == 1, res.stderr


class Halving(Controller):
    """Axle k gets demand / (k + 1) plus its measured wheel speed: every topic's value reaches its own axle."""

    name = "halving"

    def command(self, m):
        return tuple(d / (k + 1) + w for k, (d, w) in enumerate(zip(m.demand, m.wheel_speed)))


def test_several_axles_use_the_axle_topics(ros_node, ros_env):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    from railgrip_ros.antislip_node import AntislipNode, command_topics, wheel_topics
    from railgrip_ros.conversions import COMMAND_QOS, STATE_QOS

    assert wheel_topics(2) == ["sensors/axle_1/wheel_speed", "sensors/axle_2/wheel_speed"]
    assert command_topics(1) == ["torque_cmd"] and command_topics(2) == ["axle_1/torque_cmd", "axle_2/torque_cmd"]
    context = rclpy.Context()
    rclpy.init(context=context, args=["node", "--ros-args", "-r", "__ns:=/as3", "-p", "n_axles:=2"])
    ctrl = Halving(1000.0)
    node = AntislipNode(ctrl, {"wheel_radius": 0.5}, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    try:
        n = ros_node.node
        clock = n.create_publisher(Clock, "/clock", STATE_QOS)
        pubs = [n.create_publisher(Float64, f"/as3/{t}", STATE_QOS) for t in
                ["sensors/vehicle_speed", *wheel_topics(2)]]
        demand = n.create_publisher(Float64, "/as3/traction_demand", COMMAND_QOS)
        subs = [ros_node.collect(f"/as3/{t}", "std_msgs/msg/Float64") for t in command_topics(2)]
        wait_for(lambda: all(p.get_subscription_count() > 0 for p in [clock, demand, *pubs])
                 and all(s.get_publisher_count() > 0 for s in subs), "the two-axle node's topics")
        demand.publish(cdr.encode_float64(8000.0))
        wait_for(lambda: node.loop.demands_received == 1, "the demand to arrive")  # 'latest' mode: it must be in first
        for value, pub in zip((10.0, 20.0, 30.0), pubs):
            pub.publish(cdr.encode_float64(value))
        clock.publish(cdr.encode_clock(1_000_000))
        wait_for(lambda: all(ros_node.values(f"/as3/{t}") for t in command_topics(2)), "both axles' commands")
        assert [ros_node.values(f"/as3/{t}") for t in command_topics(2)] == [[8000.0 + 20.0], [4000.0 + 30.0]]
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_lockstep_stops_when_the_sim_does_not_wait(ros_node, ros_env, reference):
    """`lockstep` takes a control instant's sample as the newest message of each sensor topic, which only a sim
    in lock-step guarantees.  A fake sim that has run 25 periods on, without waiting for the commands of the
    second control period, when its /clock reaches the instant at 10 ms must stop the node (one error line, no
    command after it): the sensors' sequence numbers (25, not 10) say that the newest sample is not the
    instant's, so it is never read as if the sim had waited."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor

    from railgrip_ros.antislip_node import AntislipNode

    context = rclpy.Context()
    rclpy.init(context=context, args=["node", "--ros-args", "-r", "__ns:=/as4"])
    node = AntislipNode(controller_from_mapping(DOC), {"wheel_radius": P.wheel_radius, "demand_per_period": True,
                                                       "lockstep": True}, loop_takes_inputs=True, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    stop = threading.Event()
    loop_thread = threading.Thread(target=node.run_lockstep, args=(executor, stop), daemon=True)
    loop_thread.start()
    try:
        fake = FakeSim(ros_node, "as4")
        fake.wait_connected()
        demand = profile_demand(DEMAND, 1e-3)
        fake.pubs["traction_demand"].publish(cdr.encode_float64(demand(0.0)))
        fake.clock.publish(cdr.encode_clock(0))
        wait_for(lambda: len(fake.commands()) >= 10, "the initial commands of periods 0 ... 9")
        assert node.published == 10  # one per period of the first control period, at once
        s = reference.samples
        for k in range(25):  # the samples at 1 ... 25 ms, without waiting for the commands of periods 10 ... 19
            t_ns = int(s.time_ns[k])
            fake.pubs["traction_demand"].publish(cdr.encode_float64(demand(t_ns * 1e-9)))
            fake.pubs["sensors/wheel_speed"].publish(cdr.encode_float64(float(s.measured_wheel_speed[k, 0])))
            fake.pubs["sensors/vehicle_speed"].publish(cdr.encode_float64(float(s.measured_vehicle_speed[k])))
        for pub in fake.pubs.values():  # all in the node's readers (reliable: acknowledged on arrival)
            assert pub.wait_for_all_acked(Duration(seconds=30.0))
        fake.clock.publish(cdr.encode_clock(10_000_000))
        wait_for(lambda: node._stopped, "the node to stop on a sim that did not wait")
        assert node.published == 10 and node.loop.calls == 0
    finally:
        stop.set()
        loop_thread.join(5.0)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
