"""Replay round trip over DDS: `railgrip play` of a reference bag into `railgrip record` (two processes, an
isolated ROS_DOMAIN_ID, discovery on localhost) gives back the same messages: the same count per topic, the
same bytes, in the same order per topic.  Skipped without rclpy."""

from __future__ import annotations

import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import needs_ros, output, railgrip_cmd, wait_for
from railgrip_core.bagio import cdr
from railgrip_core.bagio.bag import bag_topics, iter_messages
from railgrip_core.testing import load_run

pytestmark = [needs_ros, pytest.mark.ros, pytest.mark.slow]

BAG = Path(__file__).resolve().parent.parent / "bags" / "braking.mcap"  # the shortest reference run (6 s)
WAIT = 60.0  # [s] wall: how long to wait for a process before the test fails (never a pass/fail timing)
# Replay speed.  At 1x (8000 messages/s) the round trip is exact on a quiet machine (5 of 5 runs), but a
# Python recorder takes one executor callback per message and is near its limit there; with other load on the
# 2 cores it fell behind far enough to lose messages once in six runs even with deep histories on both sides
# (conversions.PLAYBACK_QOS, subscription_qos).  This test is about bytes, counts and order, so it plays at
# half speed.
RATE = 0.5


def by_topic(path) -> dict[str, list[bytes]]:
    """topic (without its leading slash) -> payloads in log-time order (file order among equal times)."""
    out: dict[str, list[bytes]] = {}
    for msg in iter_messages(path):
        out.setdefault(msg.topic.lstrip("/"), []).append(msg.data)
    return out


@pytest.fixture(scope="module")
def replayed(tmp_path_factory, ros_env, ros_node):
    """Record while the reference bag is played; returns the new bag's path and the two processes' logs."""
    from railgrip_ros.conversions import STATE_QOS, message_class

    if not BAG.exists():
        pytest.skip(f"{BAG} is not there")
    folder = tmp_path_factory.mktemp("replay")
    out = folder / "replayed.mcap"
    topics = {"/" + t.lstrip("/"): msgtype for t, (msgtype, _) in bag_topics(BAG).items()}
    logs = {name: open(folder / f"{name}.log", "w+") for name in ("record", "play")}
    procs = []

    def start(name, *args):
        proc = subprocess.Popen(railgrip_cmd(*args), env=ros_env, stdout=logs[name], stderr=subprocess.STDOUT,
                                text=True)
        proc.log = logs[name]
        procs.append(proc)
        return proc

    # The recorder subscribes to a topic once it sees a publisher of it.  Publishers of the test process
    # (which never publish) make it subscribe to every topic before the player exists, so the player's
    # publishers only have to be matched, within its --delay.
    silent = [ros_node.publisher(message_class(msgtype), topic, STATE_QOS) for topic, msgtype in topics.items()]
    try:
        # Wall-clock log times (no --use-sim-time): the test compares what was received, and with
        # --use-sim-time the recorder's discovery timer runs on sim time, which stands still until the
        # player's first /clock, so it would subscribe only after the replay has begun.
        record = start("record", "record", "--out", out, "--discover", "0.2", *topics)
        wait_for(lambda: all(f"recording {t} " in output(record) for t in topics),
                 "the recorder to subscribe to every topic of the bag", timeout=WAIT)
        play = start("play", "play", BAG, "--delay", "3", "--wait-for-subscribers", "30", "--rate", str(RATE))
        try:
            play.wait(WAIT)
        except subprocess.TimeoutExpired:
            pytest.fail(f"railgrip play did not finish:\n{output(play)}")
        assert play.returncode == 0, output(play)
        # Every message is published and acknowledged by the recorder's readers (play waits for that), so it
        # sits in their histories; at SIGINT the recorder takes all of it before it closes the file, however
        # far behind it is.  No waiting for it to catch up: one lost message fails the count test.
        assert "not every subscriber acknowledged" not in output(play), output(play)
        record.send_signal(signal.SIGINT)
        try:
            record.wait(WAIT)
        except subprocess.TimeoutExpired:
            pytest.fail(f"railgrip record did not finish:\n{output(record)}")
        assert record.returncode == 0, output(record)
        yield out, output(record), output(play)
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for log in logs.values():
            log.close()
        ros_node.destroy(*silent)


def test_counts_per_topic_are_the_same(replayed):
    out, record_log, _ = replayed
    original = {t.lstrip("/"): n for t, (_, n) in bag_topics(BAG).items()}
    got = {t.lstrip("/"): n for t, (_, n) in bag_topics(out).items()}
    assert got == original, f"recorder log:\n{record_log}"


def test_every_message_comes_back_bit_identical_in_order(replayed):
    out, _, _ = replayed
    original, got = by_topic(BAG), by_topic(out)
    assert sorted(got) == sorted(original)
    for topic, payloads in original.items():
        back = got[topic]
        assert len(back) == len(payloads), topic
        first = next((k for k, (a, b) in enumerate(zip(payloads, back)) if a != b), None)
        assert first is None, f"{topic}: message {first} differs: {payloads[first]!r} vs {back[first]!r}"


def test_the_replayed_messages_decode_to_the_recorded_run(replayed):
    out, _, _ = replayed
    original, got = load_run(BAG), by_topic(out)
    for topic in ("wheel_speed", "vehicle_speed", "tangential_force", "slip_velocity", "applied_torque"):
        values = np.array([cdr.decode_float64(data) for data in got[topic]])
        np.testing.assert_array_equal(values, getattr(original, topic), err_msg=topic)
    np.testing.assert_array_equal(np.array([cdr.decode("std_msgs/msg/UInt8", d)["data"] for d in got["slip_state"]]),
                                  original.slip_state)
    commands = np.array([cdr.decode_float64(data) for data in got["torque_cmd"]])
    np.testing.assert_array_equal(commands, original.torque_cmd.values)
