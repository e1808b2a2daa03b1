"""The bag writer in its own process (railgrip_core.bagio.bag_process) writes what the in-process writer writes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from railgrip_core.bagio import cdr
from railgrip_core.bagio.bag import iter_messages, read_bag
from railgrip_core.bagio.bag_process import RemoteBagWriter
from railgrip_core.bagio.mcap_writer import BagWriteError, Ros2BagWriter
from railgrip_core.bagio.recording import open_topics, sample_payloads, sample_topics, write_sample
from railgrip_core.bagio.topics import DIAGNOSTICS_TOPIC

WAIT = 60.0  # [s] wall: how long a test waits for a process before it fails (never a pass/fail timing)


def _record(writer, n: int) -> None:
    """A run's worth of traffic: periods through write_sample (in process) or write_period, commands between."""
    open_topics(writer, with_diagnostics=True)
    writer.add_metadata("railgrip", {"source": "test", "params": "{}"})
    period = 1_000_000
    for k in range(1, n + 1):
        t = k * period
        values = (0.1 * k, 0.05 * k, 1000.0 + k, 0.0 if k % 7 else 0.25, int(k % 7 == 0), 3000.0 + k % 5)
        if isinstance(writer, RemoteBagWriter) and k % 2:
            channels = [writer.channel(topic) for topic in sample_topics()]
            writer.write_period(t, channels, sample_payloads(t, *values))
        else:
            write_sample(writer, t, *values)
        if k % 10 == 3:
            writer.write("/torque_cmd", t - 500, cdr.encode_float64(float(k)))
        if k % 250 == 0:
            writer.write(DIAGNOSTICS_TOPIC, t, cdr.encode_diagnostics(t, "loop", 0, "ok", "railgrip", {"k": str(k)}))
    writer.add_metadata("railgrip.set_parameters@5", {"adhesion_force": "9000.0"})
    writer.finish()


def _content(path):
    run = read_bag(path, require_railgrip=False)
    return [(m.topic, m.msgtype, m.log_time_ns, m.publish_time_ns, m.data, m.qos_profiles)
            for m in iter_messages(path)], run.metadata


def test_remote_writer_writes_the_same_messages_and_metadata(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    local, remote = tmp_path / "a" / "run.mcap", tmp_path / "b" / "run.mcap"  # the name is in the metadata
    _record(Ros2BagWriter(local), 3000)
    writer = RemoteBagWriter(remote)
    _record(writer, 3000)
    messages, metadata = _content(remote)
    assert (messages, metadata) == _content(local)
    assert len(messages) == 3000 * 7 + 300 + 12
    assert writer.message_counts["/clock"] == 3000 and writer.message_counts["/torque_cmd"] == 300
    assert writer.errors == 0


def test_errors_are_named_at_the_call(tmp_path):
    with pytest.raises(OSError):
        RemoteBagWriter(tmp_path / "no_such_folder" / "x.mcap")
    writer = RemoteBagWriter(tmp_path / "x.mcap")
    with pytest.raises(BagWriteError, match="not_a/Type|not_a"):
        writer.add_topic("/a", "not_a/msg/Type")
    writer.add_topic("/a", "std_msgs/msg/Float64")
    with pytest.raises(BagWriteError, match="already added"):
        writer.add_topic("/a", "std_msgs/msg/UInt8")
    with pytest.raises(BagWriteError, match="unknown topic"):
        writer.write("/b", 1, cdr.encode_float64(1.0))
    writer.write("/a", 1, cdr.encode_float64(1.0))
    writer.finish()
    with pytest.raises(BagWriteError, match="finished"):
        writer.write("/a", 2, cdr.encode_float64(1.0))
    assert writer.message_counts == {"/a": 1}


def test_a_backlog_larger_than_the_pipe_is_written_whole(tmp_path):
    """The child is stopped (SIGSTOP) while 4 MB go in: the writes return at once, nothing is lost."""
    writer = RemoteBagWriter(tmp_path / "big.mcap")
    writer.add_topic("/a", "std_msgs/msg/Float64")
    os.kill(writer._proc.pid, signal.SIGSTOP)
    try:
        for k in range(200_000):
            writer.write("/a", k, cdr.encode_float64(float(k)))
        assert writer.pending() > 0  # the pipe (at most 1 MB) is full: the rest waits here
    finally:
        os.kill(writer._proc.pid, signal.SIGCONT)
    writer.finish()
    run = read_bag(tmp_path / "big.mcap", require_railgrip=False)
    assert run["/a"].values.tolist() == [float(k) for k in range(200_000)]


PARENT = r"""
import os, sys
from railgrip_core.bagio import cdr
from railgrip_core.bagio.bag_process import RemoteBagWriter
w = RemoteBagWriter(sys.argv[1])
w.add_topic("/a", "std_msgs/msg/Float64")
for k in range(1000):
    w.write("/a", k, cdr.encode_float64(float(k)))
print(w._proc.pid, flush=True)
os.kill(os.getpid(), 9)
"""


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has finished
    except OSError:
        return False


def test_a_killed_parent_leaves_a_finished_bag(tmp_path):
    """SIGKILL of the process that records (the node) ends the child's input: the child finishes the file."""
    bag = tmp_path / "killed.mcap"
    parent = subprocess.run([sys.executable, "-c", PARENT, str(bag)], capture_output=True, text=True, timeout=WAIT)
    assert parent.returncode == -signal.SIGKILL, parent.stderr
    child = int(parent.stdout.split()[0])
    end = time.monotonic() + WAIT
    while _running(child) and time.monotonic() < end:
        time.sleep(0.05)
    run = read_bag(bag, require_railgrip=False)
    assert not run.recovered
    assert run["/a"].values.tolist() == [float(k) for k in range(1000)]
