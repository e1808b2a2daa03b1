"""A period's messages written at once (`Ros2BagWriter.write_period`, the bag writer child's period frames,
coalesced when several of one log time follow each other) are the records one `write` each would make: the same
messages, sequence numbers, publish times and order, with chunk message indexes, chunk indexes and statistics
that the `mcap` library's readers accept and that point at those records."""

from __future__ import annotations

import struct

import numpy as np
import zstandard
from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader

from railgrip_core.bagio import cdr
from railgrip_core.bagio.bag_process import RemoteBagWriter
from railgrip_core.bagio.mcap_writer import Ros2BagWriter

TOPICS = [("/a", "std_msgs/msg/Float64"), ("/b", "std_msgs/msg/UInt8"), ("/c", "std_msgs/msg/Float64"),
          ("/cmd", "std_msgs/msg/Float64")]


def _traffic(n_periods: int):
    """Per period: (log time [ns], [(topic, payload), ...] as written at once) -- state messages, then bursts of
    0-3 commands on one topic (a channel more than once in a write), sizes varying with the topic."""
    rng = np.random.default_rng(7)
    writes = []
    for k in range(1, n_periods + 1):
        t = k * 1_000_000
        writes.append((t, [("/a", cdr.encode_float64(0.1 * k)), ("/b", cdr.encode_uint8(k % 2)),
                           ("/c", cdr.encode_float64(-1.0 * k))]))
        for _ in range(int(rng.integers(0, 3))):  # command bursts of the same sim time
            writes.append((t, [("/cmd", cdr.encode_float64(float(x))) for x in range(int(rng.integers(1, 4)))]))
    return writes


def _messages(path):
    with open(path, "rb") as f:
        return [(channel.topic, msg.sequence, msg.log_time, msg.publish_time, msg.data)
                for _, channel, msg in make_reader(f).iter_messages(log_time_order=False)]


def _check_indexes(path) -> int:
    """Every message index entry points at a Message record of its channel and log time; returns the count."""
    entries = 0
    chunk = None
    with open(path, "rb") as f:
        for record in StreamReader(f, skip_magic=False, emit_chunks=True).records:
            if isinstance(record, Chunk):
                assert record.compression == "zstd"
                chunk = zstandard.ZstdDecompressor().decompress(record.data, max_output_size=record.uncompressed_size)
            elif isinstance(record, MessageIndex):
                for log_time, offset in record.records:
                    opcode, _length, channel, _seq, t = struct.unpack_from("<BQHIQ", chunk, offset)
                    assert (opcode, channel, t) == (0x05, record.channel_id, log_time)
                    entries += 1
    return entries


def test_write_period_makes_the_records_of_one_write_each(tmp_path):
    writes = _traffic(2000)
    one, many = tmp_path / "one.mcap", tmp_path / "many.mcap"
    for path, at_once in ((one, False), (many, True)):
        with Ros2BagWriter(path, chunk_size=8192) as w:
            for topic, msgtype in TOPICS:
                w.add_topic(topic, msgtype)
            for t, messages in writes:
                if at_once:
                    w.write_period(t, [m[0] for m in messages], [m[1] for m in messages])
                else:
                    for topic, data in messages:
                        w.write(topic, t, data)
    expected = _messages(one)
    assert _messages(many) == expected and len(expected) == sum(len(m) for _, m in writes)
    seqs: dict[str, list[int]] = {}
    for topic, seq, *_ in expected:
        seqs.setdefault(topic, []).append(seq)
    assert all(s == list(range(len(s))) for s in seqs.values())
    assert _check_indexes(many) == len(expected)
    with open(many, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == len(expected) and summary.statistics.chunk_count > 5
    assert summary.statistics.channel_message_counts == {
        cid: len(seqs[summary.channels[cid].topic]) for cid in summary.channels}


def test_the_child_coalesces_period_frames_into_the_same_records(tmp_path):
    writes = _traffic(3000)
    local, remote = tmp_path / "local.mcap", tmp_path / "remote.mcap"
    with Ros2BagWriter(local) as w:
        for topic, msgtype in TOPICS:
            w.add_topic(topic, msgtype)
        for t, messages in writes:
            for topic, data in messages:
                w.write(topic, t, data)
    writer = RemoteBagWriter(remote)
    for topic, msgtype in TOPICS:
        writer.add_topic(topic, msgtype)
    for t, messages in writes:  # frames of one sim time back to back: the child takes them as one write
        writer.write_period(t, [writer.channel(m[0]) for m in messages], [m[1] for m in messages])
    writer.finish()
    assert writer.errors == 0
    assert _messages(remote) == _messages(local)
    assert _check_indexes(remote) == len(_messages(local))
