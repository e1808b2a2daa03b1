"""Write MCAP files the way rosbag2's MCAP storage plugin (Jazzy) does, without ROS.

Profile ``ros2``; one ``ros2msg`` schema per type holding `message_definition`; one ``cdr`` channel per
topic with metadata ``offered_qos_profiles`` (YAML) and ``topic_type_hash`` (RIHS01); zstd chunks; at
`finish` a Metadata record ``rosbag2`` whose ``serialized_metadata`` is the rosbag2_bagfile_information
YAML (metadata version 9) and whose ``ROS_DISTRO`` is ``jazzy``.

The records are this module's own (`_McapFile`, the MCAP format's record layer, with the summary, chunk and
message indexes, statistics and CRCs the `mcap` library writes), so that a period's messages become records in a
few calls: `write_period` packs every Message record of one log time with one cached `struct.Struct` per
layout of topics and payload sizes (`_Layout`), and the message indexes are built per chunk with numpy.

Durability: the file is written in place. A chunk is closed (and the OS file flushed) every
`chunk_size` bytes or `flush_interval_s` of wall time, so a killed process loses at most the open chunk;
`railgrip_core.bagio.bag` recovers every complete one.
"""

from __future__ import annotations

import numbers
import os
import struct
import time
import zlib
from collections.abc import Mapping, Sequence

import numpy as np
import yaml
import zstandard

from .. import __version__
from ..errors import RailgripError
from .msgdefs import full_type, message_definition, type_hash

ROS_DISTRO = "jazzy"
METADATA_VERSION = 9  # rosbag2_bagfile_information version written by Jazzy
LIBRARY = f"railgrip {__version__} (rosbag2_storage_mcap layout)"
# RMW_DURATION_INFINITE, as the offered QoS of a publisher with default deadline/lifespan reads back.
_INFINITE = {"sec": 9223372036, "nsec": 854775807}


# --- the MCAP record layer (https://mcap.dev/spec) ---------------------------------------------------------------

MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_MESSAGE_INDEX, _OP_CHUNK_INDEX = range(1, 9)
_OP_STATISTICS, _OP_METADATA, _OP_METADATA_INDEX, _OP_SUMMARY_OFFSET, _OP_DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F
_MESSAGE_HEAD = "BQHIQQ"  # a Message record before its data: opcode, length, channel id, sequence, log and publish time
_HEAD = struct.Struct("<" + _MESSAGE_HEAD)
_FEW = 4  # a write of up to this many messages puts its heads in one by one (numpy's fixed cost is higher)
_RECORD_HEAD = struct.Struct("<BQ")
_U32, _U64 = struct.Struct("<I"), struct.Struct("<Q")
# zstd level of the chunks: 1, zstd's fast end (rosbag2's `zstd_fast` preset asks the fastest level too); on a
# recorded 4-axle run it compresses 256 KiB chunks 17.2:1 against 17.4:1 at the default level 3, in 0.58 of the time
ZSTD_LEVEL = 1


def _text(value: str) -> bytes:
    data = value.encode("utf-8")
    return _U32.pack(len(data)) + data


def _string_map(values: Mapping[str, str]) -> bytes:
    body = b"".join(_text(k) + _text(v) for k, v in values.items())
    return _U32.pack(len(body)) + body


def _id_map(values: Mapping[int, int]) -> bytes:
    """A map<uint16, uint64> (channel id to message count or offset)."""
    body = b"".join(struct.pack("<HQ", k, v) for k, v in values.items())
    return _U32.pack(len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return _RECORD_HEAD.pack(opcode, len(body)) + body


GAP = bytes(31)  # the room a Message record's head takes before its data [B] (`_McapFile.add`)


# a Message record's head as numpy sees it (packed: 31 bytes)
_HEAD_DTYPE = np.dtype([("op", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4"),
                        ("log_time", "<u8"), ("publish_time", "<u8")])


class _Layout:
    """The Message records of one write (one message, or every message of a publish period): their channels and
    payload sizes in order.  A write hands over its payloads back to back with the room of each record's head
    before each (`GAP`); `_McapFile.add` fills a template of the heads (numpy, `_HEAD_DTYPE`) with the
    sequences and times and puts them in place with one assignment."""

    def __init__(self, channel_ids: Sequence[int], sizes: Sequence[int]):
        self.n = len(channel_ids)
        self.channel_ids = list(channel_ids)
        self.ids = np.array(channel_ids, dtype=np.intp)
        # a channel can come more than once in a write (a burst of commands): the k-th of them takes the
        # channel's next sequence + k
        seen: dict[int, int] = {}
        occurrence = []
        for cid in channel_ids:
            occurrence.append(seen.get(cid, 0))
            seen[cid] = occurrence[-1] + 1
        self.occurrence = np.array(occurrence, dtype=np.uint32)
        self.channels = np.array(list(seen), dtype=np.intp)  # each channel once, with its count
        self.counts = np.array(list(seen.values()), dtype=np.uint32)
        self.heads = np.zeros(self.n, dtype=_HEAD_DTYPE)
        self.heads["op"] = _OP_MESSAGE
        self.heads["length"] = [22 + size for size in sizes]
        self.heads["channel"] = channel_ids
        starts = np.cumsum([0] + [31 + size for size in sizes[:-1]]).astype(np.intp)
        self.offsets = starts.astype(np.uint64)  # of each record in the write [B]
        self.head_bytes = (starts[:, None] + np.arange(31)).ravel()  # where the heads go
        self.starts = starts.tolist()
        self.lengths = [22 + size for size in sizes]
        self.size = sum(31 + size for size in sizes)  # of the write's records [B]
        self.writes = 0  # how often it was written (the statistics' message counts)


class _McapFile:
    """An MCAP file of the ros2 profile written in place: header and metadata in the data section as they come,
    schemas, channels and messages in zstd chunks closed by the caller (`close_chunk`; a chunk without a message
    waits for one), each followed by its message indexes; at `finish` the data end, the summary (schemas, channels, statistics, chunk indexes,
    metadata indexes, summary offsets) and the footer with the summary's CRC.  The chunk CRCs are written, the
    data section's is not (0, as the `mcap` library leaves it by default)."""

    def __init__(self, stream, *, profile: str, library: str):
        self._stream = stream
        self._schemas: list[bytes] = []  # record bodies, for the summary
        self._channels: list[bytes] = []
        self._metadata_index: list[bytes] = []
        self._chunk_index: list[bytes] = []
        self._seq = np.zeros(1, dtype=np.uint32)  # next sequence number per channel id (wraps at 2**32)
        self._layouts: list[_Layout] = []
        self._zstd = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
        self._chunk = bytearray()
        self._writes: list[tuple[_Layout, int, int]] = []  # (layout, offset in the chunk, log time) per write
        self.message_bytes = 0  # of the Message records in the open chunk [B]
        self._chunk_start = self._chunk_end = None  # the open chunk's log times [ns], known when it closes
        self._start = self._end = None  # the messages' log times [ns] in the closed chunks
        self.chunk_count = 0
        self._pos = 0
        self._write(MAGIC + _record(_OP_HEADER, _text(profile) + _text(library)))

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._pos += len(data)

    def schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        body = struct.pack("<H", sid) + _text(name) + _text(encoding) + _U32.pack(len(data)) + data
        self._schemas.append(body)
        self._chunk += _record(_OP_SCHEMA, body)  # in the open chunk, as the `mcap` library and rosbag2 do
        return sid

    def channel(self, topic: str, encoding: str, schema_id: int, metadata: Mapping[str, str]) -> int:
        cid = len(self._channels) + 1
        body = struct.pack("<HH", cid, schema_id) + _text(topic) + _text(encoding) + _string_map(metadata)
        self._channels.append(body)
        self._chunk += _record(_OP_CHANNEL, body)
        self._seq = np.concatenate((self._seq, np.zeros(cid + 1 - len(self._seq), dtype=np.uint32)))
        return cid

    def metadata(self, name: str, values: Mapping[str, str]) -> None:
        record = _record(_OP_METADATA, _text(name) + _string_map(values))
        self._metadata_index.append(struct.pack("<QQ", self._pos, len(record)) + _text(name))
        self._write(record)

    def layout(self, channel_ids: Sequence[int], sizes: Sequence[int]) -> _Layout:
        layout = _Layout(channel_ids, sizes)
        self._layouts.append(layout)
        return layout

    def add(self, layout: _Layout, log_time: int, publish_time: int, records: bytearray) -> None:
        """Append the layout's Message records to the open chunk, all at these times [ns], with each channel's
        next sequence numbers.  `records`: the payloads back to back, `GAP` before each (layout.size bytes);
        the heads are written into it."""
        if layout.n <= _FEW:
            seqs = self._seq
            for cid, start, length in zip(layout.channel_ids, layout.starts, layout.lengths):
                seq = int(seqs[cid])
                seqs[cid] = (seq + 1) % 2**32
                records[start:start + 31] = _HEAD.pack(_OP_MESSAGE, length, cid, seq, log_time, publish_time)
            self._append(layout, log_time, records)
            return
        heads = layout.heads
        heads["sequence"] = self._seq[layout.ids] + layout.occurrence  # uint32: wraps at 2**32
        self._seq[layout.channels] += layout.counts
        heads["log_time"] = log_time
        heads["publish_time"] = publish_time
        np.frombuffer(records, dtype=np.uint8)[layout.head_bytes] = heads.view(np.uint8)
        self._append(layout, log_time, records)

    def _append(self, layout: _Layout, log_time: int, records: bytearray) -> None:
        self._writes.append((layout, len(self._chunk), log_time))
        self._chunk += records
        self.message_bytes += layout.size
        layout.writes += 1

    def close_chunk(self) -> None:
        """Write the open chunk (if it holds a message) and its message indexes."""
        if not self._writes:
            return
        times = [w[2] for w in self._writes]
        self._chunk_start, self._chunk_end = min(times), max(times)
        self._start = self._chunk_start if self._start is None else min(self._start, self._chunk_start)
        self._end = self._chunk_end if self._end is None else max(self._end, self._chunk_end)
        data = bytes(self._chunk)
        compressed = self._zstd.compress(data)
        chunk_offset = self._pos
        body = (struct.pack("<QQQI", self._chunk_start, self._chunk_end, len(data), zlib.crc32(data))
                + _text("zstd") + _U64.pack(len(compressed)) + compressed)
        self._write(_record(_OP_CHUNK, body))
        chunk_length = self._pos - chunk_offset
        index_start = self._pos
        offsets = {}
        for cid, pairs in self._message_indexes():
            offsets[cid] = self._pos
            self._write(_record(_OP_MESSAGE_INDEX, struct.pack("<HI", cid, pairs.nbytes) + pairs.tobytes()))
        self._chunk_index.append(
            struct.pack("<QQQQ", self._chunk_start, self._chunk_end, chunk_offset, chunk_length) + _id_map(offsets)
            + _U64.pack(self._pos - index_start) + _text("zstd") + struct.pack("<QQ", len(compressed), len(data)))
        self.chunk_count += 1
        self._chunk = bytearray()
        self._writes = []
        self.message_bytes = 0

    def _message_indexes(self):
        """(channel id, (m, 2) uint64 array of (log time, offset in the chunk)) per channel of the open chunk, in
        write order, channels by id."""
        writes = self._writes
        counts = np.array([w[0].n for w in writes], dtype=np.intp)
        starts = (np.repeat(np.array([w[1] for w in writes], dtype=np.uint64), counts)
                  + np.concatenate([w[0].offsets for w in writes]))
        times = np.repeat(np.array([w[2] for w in writes], dtype=np.uint64), counts)
        ids = np.concatenate([w[0].ids for w in writes])
        order = np.argsort(ids, kind="stable")  # by channel, each in write order
        pairs = np.empty((len(order), 2), dtype="<u8")
        pairs[:, 0], pairs[:, 1] = times[order], starts[order]
        channels, first = np.unique(ids[order], return_index=True)
        bounds = [*first.tolist(), len(order)]
        for k, cid in enumerate(channels.tolist()):
            yield cid, pairs[bounds[k]:bounds[k + 1]]

    def message_counts(self) -> dict[int, int]:
        counts = {cid: 0 for cid in range(1, len(self._channels) + 1)}
        for layout in self._layouts:
            for cid in layout.channel_ids:
                counts[cid] += layout.writes
        return counts

    def finish(self) -> None:
        """Close the open chunk, write the data end, the summary and the footer."""
        self.close_chunk()
        self._write(_record(_OP_DATA_END, _U32.pack(0)))
        summary_start = self._pos
        counts = self.message_counts()
        summary = bytearray()
        groups = []

        def group(opcode: int, bodies) -> None:
            start = len(summary)
            for body in bodies:
                summary.extend(_record(opcode, body))
            if len(summary) > start:
                groups.append((opcode, summary_start + start, len(summary) - start))

        group(_OP_SCHEMA, self._schemas)
        group(_OP_CHANNEL, self._channels)
        group(_OP_STATISTICS, [struct.pack("<QHIIIIQQ", sum(counts.values()), len(self._schemas), len(self._channels),
                                           0, len(self._metadata_index), self.chunk_count, self._start or 0,
                                           self._end or 0) + _id_map({k: v for k, v in counts.items() if v})])
        group(_OP_CHUNK_INDEX, self._chunk_index)
        group(_OP_METADATA_INDEX, self._metadata_index)
        offsets_start = summary_start + len(summary)
        for opcode, start, length in groups:
            summary.extend(_record(_OP_SUMMARY_OFFSET, struct.pack("<BQQ", opcode, start, length)))
        footer_head = _RECORD_HEAD.pack(_OP_FOOTER, 20) + struct.pack("<QQ", summary_start, offsets_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._write(bytes(summary) + footer_head + _U32.pack(crc) + MAGIC)


class BagWriteError(RailgripError, ValueError):
    """A message or topic cannot be written: names the topic and the offending value."""

    def __init__(self, topic: str, reason: str):
        self.topic, self.reason = topic, reason
        super().__init__(f"topic `{topic}`: {reason}")


def qos_profile(
    *, reliability: str = "reliable", durability: str = "volatile", depth: int = 10, history: str = "keep_last"
) -> dict[str, object]:
    """One offered QoS profile as rosbag2 (metadata version 9) records it: policies as lower-case names."""
    return {
        "history": history, "depth": depth, "reliability": reliability, "durability": durability,
        "deadline": dict(_INFINITE), "lifespan": dict(_INFINITE), "liveliness": "automatic",
        "liveliness_lease_duration": dict(_INFINITE), "avoid_ros_namespace_conventions": False,
    }


def qos_profiles_yaml(profiles: list[dict[str, object]]) -> str:
    """The ``offered_qos_profiles`` string of a channel: a YAML list of profiles, block style."""
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False).rstrip("\n")


DEFAULT_QOS_PROFILES = qos_profiles_yaml([qos_profile()])


class Ros2BagWriter:
    """Writes one rosbag2-compatible ``.mcap`` file at `path` (overwritten if it exists).

    `chunk_size` uncompressed bytes per chunk [B]; `flush_interval_s` longest wall time a message waits
    in an open chunk [s]. `message_counts` maps topic -> messages written.  `write` appends one message,
    `write_period` all messages of one log time at once (the same records as one `write` each, in order).
    """

    def __init__(self, path, *, chunk_size: int = 256 * 1024, flush_interval_s: float = 0.5):
        if not isinstance(chunk_size, int) or chunk_size <= 0:
            raise ValueError(f"`chunk_size` must be a positive int [B], got {chunk_size!r}")
        if not flush_interval_s > 0:
            raise ValueError(f"`flush_interval_s` must be positive [s], got {flush_interval_s!r}")
        self.path = os.fspath(path)
        self.chunk_size = chunk_size
        self.flush_interval_s = float(flush_interval_s)
        self._topics: dict[str, tuple[int, str, str]] = {}  # topic -> (channel id, type, qos yaml)
        self._schemas: dict[str, int] = {}
        self._layouts: dict[tuple, _Layout] = {}  # (topics, sizes) of a write -> its records' layout
        self._open_since = time.monotonic()
        self._finished = False
        self._busy = False  # inside write(): a finish() from a signal handler waits for it
        self._finish_pending = False
        self._stream = open(self.path, "wb")
        self._file = _McapFile(self._stream, profile="ros2", library=LIBRARY)
        self._stream.flush()

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written per topic."""
        counts = self._file.message_counts()
        return {topic: counts[entry[0]] for topic, entry in self._topics.items()}

    # --- topics and messages ------------------------------------------------------------------

    def add_topic(self, topic: str, msgtype: str, qos_profiles: str | None = None) -> None:
        """Declare `topic` of `msgtype` (``pkg/msg/Type``); a repeat with the same type is a no-op."""
        self._check_open(topic)
        if not isinstance(topic, str) or not topic:
            raise BagWriteError(str(topic), f"topic name must be a non-empty str, got {topic!r}")
        msgtype = full_type(msgtype)
        if topic in self._topics:
            if self._topics[topic][1] != msgtype:
                raise BagWriteError(topic, f"already added as {self._topics[topic][1]}, got {msgtype}")
            return
        qos = DEFAULT_QOS_PROFILES if qos_profiles is None else qos_profiles
        if not isinstance(qos, str):
            raise BagWriteError(topic, f"`qos_profiles` must be a YAML str, got {qos!r}")
        if msgtype not in self._schemas:
            text = message_definition(msgtype)
            self._schemas[msgtype] = self._file.schema(msgtype, "ros2msg", text.encode("utf-8"))
        channel = self._file.channel(
            topic, "cdr", self._schemas[msgtype],
            {"offered_qos_profiles": qos, "topic_type_hash": type_hash(msgtype)},
        )
        self._topics[topic] = (channel, msgtype, qos)

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message; `log_time_ns` [ns] is the record time (sim time)."""
        self._check_open(topic)
        entry = self._topics.get(topic)
        if entry is None:
            raise BagWriteError(str(topic), f"unknown topic; add_topic() first (known: {sorted(self._topics)})")
        _check_time(topic, "log_time_ns", log_time_ns)
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        else:
            _check_time(topic, "publish_time_ns", publish_time_ns)
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise BagWriteError(topic, f"data must be bytes (serialized CDR), got {type(data).__name__}")
        data = bytes(data)
        key = (topic, len(data))
        layout = self._layouts.get(key)
        if layout is None:
            layout = self._layouts[key] = self._file.layout([entry[0]], [len(data)])
        self._add(layout, int(log_time_ns), int(publish_time_ns), bytearray(GAP + data))

    def write_period(self, log_time_ns: int, topics: Sequence[str], payloads: Sequence[bytes]) -> None:
        """Append one serialized message per topic, payloads[i] on topics[i], in that order, all at one log
        time [ns] (publish time = log time): the records of a `write` each, packed at once."""
        self._check_open("period")
        _check_time("period", "log_time_ns", log_time_ns)
        if len(topics) != len(payloads):
            raise BagWriteError("period", f"{len(topics)} topics for {len(payloads)} payloads")
        for data in payloads:
            if not isinstance(data, (bytes, bytearray)):
                raise BagWriteError("period", f"data must be bytes (serialized CDR), got {type(data).__name__}")
        key = (tuple(topics), tuple(len(d) for d in payloads))
        layout = self._layouts.get(key)
        if layout is None:
            layout = self._layouts[key] = self.period_layout(topics, key[1])
        self._add(layout, int(log_time_ns), int(log_time_ns), bytearray(GAP.join([b"", *payloads])))

    def period_layout(self, topics: Sequence[str], sizes: Sequence[int]) -> _Layout:
        """The records' layout of a write of one message per topic, of these payload sizes [B], for
        `write_layout` (a caller that writes the same layout often keeps it)."""
        ids = []
        for topic in topics:
            entry = self._topics.get(topic)
            if entry is None:
                raise BagWriteError(str(topic), f"unknown topic; add_topic() first (known: {sorted(self._topics)})")
            ids.append(entry[0])
        return self._file.layout(ids, [int(size) for size in sizes])

    def write_layout(self, layout: _Layout, log_time_ns: int, records: bytearray) -> None:
        """`write_period` with its layout given and the payloads as `layout` takes them: back to back, `GAP`
        before each (`records` is written into)."""
        if self._finished:
            self._check_open("period")
        if type(log_time_ns) is not int or not 0 <= log_time_ns < 2**64:
            _check_time("period", "log_time_ns", log_time_ns)
        if len(records) != layout.size:
            raise BagWriteError("period", f"{len(records)} bytes of records for a layout of {layout.size}")
        self._add(layout, log_time_ns, log_time_ns, records)

    def _add(self, layout: _Layout, log_time_ns: int, publish_time_ns: int, records: bytearray) -> None:
        self._busy = True
        try:
            self._file.add(layout, log_time_ns, publish_time_ns, records)
            if (self._file.message_bytes >= self.chunk_size
                    or time.monotonic() - self._open_since >= self.flush_interval_s):
                self._close_chunk()
        finally:
            self._busy = False
        if self._finish_pending:
            self.finish()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a Metadata record now (so a cut file keeps it), e.g. ``"railgrip"`` provenance."""
        self._check_open(name)
        if not isinstance(name, str) or not name or name == "rosbag2":
            raise BagWriteError(str(name), "metadata name must be a non-empty str other than `rosbag2`")
        bad = {k: v for k, v in dict(data).items() if not isinstance(k, str) or not isinstance(v, str)}
        if bad:
            raise BagWriteError(name, f"metadata keys and values must be str, got {bad!r}")
        self._file.metadata(name, dict(data))
        self._stream.flush()

    def flush(self) -> None:
        """Close the open chunk now and flush it to the OS."""
        if not self._finished and not self._busy:
            self._close_chunk()

    # --- finishing ----------------------------------------------------------------------------

    def finish(self) -> None:
        """Close the last chunk, write the ``rosbag2`` metadata record, summary and footer. Idempotent.

        Called from a signal handler while a `write` is under way, it finishes right after that write.
        """
        if self._finished:
            return
        if self._busy:
            self._finish_pending = True
            return
        self._finished = True
        try:
            self._close_chunk()
            # One record, written in one piece: either the whole rosbag2 metadata is there or none.
            self._file.metadata("rosbag2", {
                "ROS_DISTRO": ROS_DISTRO, "serialized_metadata": self._serialized_metadata(),
            })
            self._file.finish()
            self._stream.flush()
            os.fsync(self._stream.fileno())
        finally:
            self._stream.close()

    def _serialized_metadata(self) -> str:
        counts = self.message_counts
        start = self._file._start or 0
        count = sum(counts.values())
        duration = self._file._end - start if count else 0
        name = os.path.basename(self.path)
        topics = [
            {
                "topic_metadata": {
                    "name": topic, "type": msgtype, "serialization_format": "cdr",
                    "offered_qos_profiles": _qos_list(qos), "type_description_hash": type_hash(msgtype),
                },
                "message_count": counts[topic],
            }
            for topic, (_, msgtype, qos) in self._topics.items()
        ]
        info = {
            "version": METADATA_VERSION, "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration}, "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count, "topics_with_message_count": topics,
            # chunk compression is a storage option: rosbag2 leaves these empty for it
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [name],
            "files": [{
                "path": name, "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration}, "message_count": count,
            }],
            "custom_data": None, "ros_distro": ROS_DISTRO,
        }
        return yaml.safe_dump(info, sort_keys=False, default_flow_style=False)

    def _close_chunk(self) -> None:
        self._file.close_chunk()  # (if it holds a message)
        self._stream.flush()
        self._open_since = time.monotonic()

    def _check_open(self, what: object) -> None:
        if self._finished:
            raise BagWriteError(str(what), f"writer for {self.path} is already finished")

    def __enter__(self) -> Ros2BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.finish()


def _check_time(topic: str, name: str, value: object) -> None:
    # bool is an int subclass, and a float would silently lose nanoseconds: both are refused.
    if type(value) is int and 0 <= value < 2**64:  # the common case, before the slower checks
        return
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not 0 <= value < 2**64:
        raise BagWriteError(topic, f"`{name}` must be an int number of nanoseconds >= 0, got {value!r}")


def _qos_list(qos: str) -> list | str:
    # metadata v9 stores the profiles as YAML data; a string that is not a YAML list is kept as is
    try:
        loaded = yaml.safe_load(qos) if qos else []
    except yaml.YAMLError:
        return qos
    return loaded if isinstance(loaded, list) else qos
