"""Write MCAP files the way rosbag2's MCAP storage plugin (Jazzy) does, without ROS.

Profile ``ros2``; one ``ros2msg`` schema per type holding `message_definition`; one ``cdr`` channel per
topic with metadata ``offered_qos_profiles`` (YAML) and ``topic_type_hash`` (RIHS01); zstd chunks; at
`finish` a Metadata record ``rosbag2`` whose ``serialized_metadata`` is the rosbag2_bagfile_information
YAML (metadata version 9) and whose ``ROS_DISTRO`` is ``jazzy``.

Durability: the file is written in place. A chunk is closed (and the OS file flushed) every
`chunk_size` bytes or `flush_interval_s` of wall time, so a killed process loses at most the open chunk;
`railgrip_core.bag` recovers every complete one.
"""

from __future__ import annotations

import numbers
import os
import time
from collections.abc import Mapping

import yaml
from mcap.writer import CompressionType, Writer

from . import __version__
from .errors import RailgripError
from .msgdefs import full_type, message_definition, type_hash

ROS_DISTRO = "jazzy"
METADATA_VERSION = 9  # rosbag2_bagfile_information version written by Jazzy
LIBRARY = f"railgrip {__version__} (rosbag2_storage_mcap layout)"
# RMW_DURATION_INFINITE, as the offered QoS of a publisher with default deadline/lifespan reads back.
_INFINITE = {"sec": 9223372036, "nsec": 854775807}
# Bytes a Message record adds around its payload: opcode, length, channel, sequence, two times.
_MESSAGE_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8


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
    in an open chunk [s]. `message_counts` maps topic -> messages written.
    """

    def __init__(self, path, *, chunk_size: int = 256 * 1024, flush_interval_s: float = 0.5):
        if not isinstance(chunk_size, int) or chunk_size <= 0:
            raise ValueError(f"`chunk_size` must be a positive int [B], got {chunk_size!r}")
        if not flush_interval_s > 0:
            raise ValueError(f"`flush_interval_s` must be positive [s], got {flush_interval_s!r}")
        self.path = os.fspath(path)
        self.chunk_size = chunk_size
        self.flush_interval_s = float(flush_interval_s)
        self.message_counts: dict[str, int] = {}
        self._topics: dict[str, tuple[int, str, str]] = {}  # topic -> (channel id, type, qos yaml)
        self._schemas: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._open_bytes = 0
        self._open_since = time.monotonic()
        self._finished = False
        self._busy = False  # inside write(): a finish() from a signal handler waits for it
        self._finish_pending = False
        self._stream = open(self.path, "wb")
        # Chunk closing is ours (see _close_chunk), so the library's own size trigger is set out of reach.
        self._mcap = Writer(self._stream, chunk_size=2**62, compression=CompressionType.ZSTD)
        self._mcap.start(profile="ros2", library=LIBRARY)
        self._stream.flush()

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
            self._schemas[msgtype] = self._mcap.register_schema(msgtype, "ros2msg", text.encode("utf-8"))
        channel = self._mcap.register_channel(
            topic, "cdr", self._schemas[msgtype],
            {"offered_qos_profiles": qos, "topic_type_hash": type_hash(msgtype)},
        )
        self._topics[topic] = (channel, msgtype, qos)
        self.message_counts[topic] = 0
        self._sequence[topic] = 0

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
        self._busy = True
        try:
            self._mcap.add_message(
                entry[0], log_time=int(log_time_ns), data=data,
                publish_time=int(publish_time_ns), sequence=self._sequence[topic],
            )
            self._sequence[topic] = (self._sequence[topic] + 1) % 2**32
            self.message_counts[topic] += 1
            log = int(log_time_ns)
            self._start_ns = log if self._start_ns is None else min(self._start_ns, log)
            self._end_ns = max(self._end_ns, log)
            self._open_bytes += len(data) + _MESSAGE_OVERHEAD
            if self._open_bytes >= self.chunk_size or time.monotonic() - self._open_since >= self.flush_interval_s:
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
        self._mcap.add_metadata(name, dict(data))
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
            self._mcap.add_metadata("rosbag2", {
                "ROS_DISTRO": ROS_DISTRO, "serialized_metadata": self._serialized_metadata(),
            })
            self._mcap.finish()
            self._stream.flush()
            os.fsync(self._stream.fileno())
        finally:
            self._stream.close()

    def _serialized_metadata(self) -> str:
        start = self._start_ns or 0
        count = sum(self.message_counts.values())
        duration = self._end_ns - start if count else 0
        name = os.path.basename(self.path)
        topics = [
            {
                "topic_metadata": {
                    "name": topic, "type": msgtype, "serialization_format": "cdr",
                    "offered_qos_profiles": _qos_list(qos), "type_description_hash": type_hash(msgtype),
                },
                "message_count": self.message_counts[topic],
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
        self._mcap.flush()  # finishes the chunk (if it holds a message) and flushes the stream
        self._open_bytes = 0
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
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not 0 <= value < 2**64:
        raise BagWriteError(topic, f"`{name}` must be an int number of nanoseconds >= 0, got {value!r}")


def _qos_list(qos: str) -> list | str:
    # metadata v9 stores the profiles as YAML data; a string that is not a YAML list is kept as is
    try:
        loaded = yaml.safe_load(qos) if qos else []
    except yaml.YAMLError:
        return qos
    return loaded if isinstance(loaded, list) else qos
