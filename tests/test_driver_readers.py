"""`railgrip drive --use-sim-time` answers /clock only while each of its publishers has a reader: a command sent
before the sim's reader matched is lost, and a sim in lock-step would wait for it forever.  The driver learns
of its readers once and asks again only after `recheck_readers` (its loop calls it after a wait that saw no
/clock), so a sim that went and comes back is waited for again."""

from __future__ import annotations

import pytest

from conftest import REPO, needs_ros, wait_for
from railgrip_core.bagio import cdr
from railgrip_core.runs.scenario import load_scenario

pytestmark = [needs_ros, pytest.mark.ros]


def test_a_driver_waits_again_for_a_reader_that_went_and_came_back(ros_node, ros_env):
    import rclpy

    from railgrip_ros.driver_node import DriverNode

    context = rclpy.Context()
    rclpy.init(context=context, args=["node", "--ros-args", "-r", "__ns:=/dr1"])
    scenario = load_scenario(str(REPO / "config" / "scenarios" / "paper_emu.yaml"))
    node = DriverNode(scenario, 1000.0, True, 0, ["torque_cmd"], context=context)
    topic = "/dr1/torque_cmd"
    try:
        assert not node.on_clock(cdr.encode_clock(0)) and node.sent == 0  # no reader yet: not answered
        sub = ros_node.collect(topic, "std_msgs/msg/Float64")
        wait_for(lambda: node.pubs[0].get_subscription_count() == 1, "the reader to match")
        assert node.on_clock(cdr.encode_clock(0)) and node.sent == 1  # period 0's command
        wait_for(lambda: len(ros_node.values(topic)) == 1, "period 0's command")
        ros_node.destroy(sub)
        wait_for(lambda: node.pubs[0].get_subscription_count() == 0, "the reader to go")
        node.recheck_readers()
        assert not node.on_clock(cdr.encode_clock(1_000_000)) and node.sent == 1  # waits for a reader again
        ros_node.clear(topic)
        ros_node.collect(topic, "std_msgs/msg/Float64")
        wait_for(lambda: node.pubs[0].get_subscription_count() == 1, "the new reader to match")
        assert node.on_clock(cdr.encode_clock(1_000_000)) and node.sent == 2  # period 1's command, to it
        wait_for(lambda: len(ros_node.values(topic)) == 1, "period 1's command at the new reader")
        assert ros_node.values(topic) == [node.tables[0][1]]
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
