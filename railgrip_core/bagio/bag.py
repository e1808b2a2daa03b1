"""Read recorded railgrip runs (rosbag2 MCAP files) into arrays, without ROS.

The file is scanned record by record from the start rather than through its summary, so a finished
file and one cut short by a killed recorder are read the same way: an unfinished file yields every
message of its complete chunks, with a `BagRecoveryWarning`. Anything else that is wrong (empty, not
MCAP, bad CRC, garbage records, a message that does not decode) is a `BagError` naming the file.
"""

from __future__ import annotations

import os
import struct
import warnings
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from . import cdr
from ..errors import BagError, RailgripError
from .topics import ALL_TOPICS, vehicle_topics

MAGIC = b"\x89MCAP0\r\n"
_FOOTER_TAIL = 1 + 8 + 20 + len(MAGIC)  # footer record (opcode, length, 20-byte body) + closing magic
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK = struct.Struct("<QQQI")  # start time, end time, uncompressed size, uncompressed CRC
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_OP_METADATA = 0x0C
_KNOWN_OPS = set(range(0x01, 0x10))  # 0x80..0xFF are private and skipped; 0x00 and 0x10..0x7F are garbage


class BagRecoveryWarning(UserWarning):
    """A bag was cut (recorder killed, disk full): only the messages of its complete chunks were read."""


class RawMessage(NamedTuple):
    """One message as stored: CDR `data` unchanged, times in [ns]."""

    topic: str
    msgtype: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    qos_profiles: str


@dataclass(frozen=True, eq=False)
class TopicSeries:
    """All messages of one topic in log-time order.

    `log_time_ns` [ns] int64; `t` = log_time_ns · 1e-9 [s]; `values`: float64 for Float64, uint8 for UInt8,
    float64 clock time [s] for Clock, `JointStates` for JointState messages that all name the same joints,
    an (n, N) float64 / uint8 array of the `data` for Float64MultiArray / UInt8MultiArray messages that all
    hold N values, else a list of decoded message dicts.
    """

    topic: str
    msgtype: str
    log_time_ns: np.ndarray
    t: np.ndarray
    values: "np.ndarray | list | JointStates"


@dataclass(frozen=True, eq=False)
class JointStates:
    """sensor_msgs/msg/JointState messages of one topic, all with the same joints, as arrays (one row per
    message, one column per joint, in `name` order).  An array the messages leave empty has shape (n, 0)."""

    stamp_ns: np.ndarray  #: (n,) int64 header.stamp [ns]
    frame_id: str
    name: tuple[str, ...]
    position: np.ndarray  #: (n, J) [rad] (or [m] for a prismatic joint)
    velocity: np.ndarray  #: (n, J) [rad/s]
    effort: np.ndarray  #: (n, J) [N·m]

    def __len__(self) -> int:
        return len(self.stamp_ns)

    def joint(self, name: str) -> int:
        """The column of joint `name`."""
        try:
            return self.name.index(name)
        except ValueError:
            raise KeyError(f"no joint {name!r}; joints: {list(self.name)}") from None


@dataclass(frozen=True, eq=False)
class BagRun:
    """A read bag: series per topic, Metadata records by name, and whether it was recovered from a cut file."""

    path: str
    topics: dict[str, TopicSeries]
    metadata: dict[str, dict[str, str]]
    recovered: bool

    def __contains__(self, topic: str) -> bool:
        return self.find(topic) is not None

    def find(self, topic: str) -> TopicSeries | None:
        """Like `run[topic]`, but None where the topic is absent or ambiguous."""
        try:
            return self[topic]
        except KeyError:
            return None

    def first(self, topic: str) -> TopicSeries | None:
        """Like `find`, but where a relative name matches several wheelsets (`/ws1/wheel_speed`,
        `/ws2/wheel_speed`) the first by full name; None if absent."""
        found = self.find(topic)
        if found is None:
            matches = sorted(name for name in self.topics if name.rsplit("/", 1)[-1] == topic)
            found = self.topics[matches[0]] if matches else None
        return found

    def __getitem__(self, topic: str) -> TopicSeries:
        """The series of `topic`.  A relative name (`wheel_speed`) finds the one fully qualified topic it names
        (`/wheel_speed`, or `/ws1/wheel_speed` if that is the only wheelset), as a node in a namespace would."""
        if topic in self.topics:
            return self.topics[topic]
        if not topic.startswith("/"):
            matches = [name for name in self.topics if name.rsplit("/", 1)[-1] == topic]
            if len(matches) == 1:
                return self.topics[matches[0]]
            if matches:
                raise KeyError(f"{self.path}: topic {topic!r} is ambiguous: {sorted(matches)}; give the full name")
        raise KeyError(f"{self.path}: no topic {topic!r}; topics present: {sorted(self.topics)}")


# --- scanning ---------------------------------------------------------------------------------------

@dataclass
class _Channel:
    topic: str
    msgtype: str
    qos_profiles: str


@dataclass
class _Scan:
    path: str
    schemas: dict[int, str] = field(default_factory=dict)  # schema id -> type name
    channels: dict[int, _Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    pool: bytearray = field(default_factory=bytearray)  # every message payload, back to back
    rows: list[tuple[int, int, int, int, int]] = field(default_factory=list)  # chan, log, pub, start, end
    chunks: int = 0
    cut: str = ""  # why the file is unfinished; "" for a finished file

    def fail(self, reason: str) -> BagError:
        return BagError(self.path, reason)


class _Corrupt(Exception):
    """Internal: a malformed record; becomes a BagError with the offset."""


def _string(buf, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise _Corrupt("string runs past its record")
    return bytes(buf[pos + 4:end]).decode("utf-8"), end


def _string_map(buf, pos: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    end = pos + n
    out = {}
    while pos < end:
        key, pos = _string(buf, pos)
        out[key], pos = _string(buf, pos)
    if pos != end:
        raise _Corrupt("map runs past its length")
    return out, end


def _records(scan: _Scan, buf, pos: int, end: int, base: int) -> None:
    """Schemas, channels, messages and metadata of the records in buf[pos:end] (a chunk's content)."""
    rows, pool = scan.rows, scan.pool
    while pos < end:
        if end - pos < 9:
            raise _Corrupt(f"{end - pos} stray bytes at offset {base + pos}")
        op, length = _RECORD.unpack_from(buf, pos)
        body, nxt = pos + 9, pos + 9 + length
        if nxt > end:
            raise _Corrupt(f"record 0x{op:02x} at offset {base + pos} runs past its chunk")
        if op == _OP_MESSAGE:
            chan, _seq, log, pub = _MESSAGE.unpack_from(buf, body)
            start = len(pool)
            pool += buf[body + 22:nxt]
            rows.append((chan, log, pub, start, len(pool)))
        else:
            _other_record(scan, op, buf, body, nxt, base + pos)
        pos = nxt


def _other_record(scan: _Scan, op: int, buf, body: int, nxt: int, offset: int) -> None:
    if op == _OP_SCHEMA:
        (sid,) = _U16.unpack_from(buf, body)
        name, p = _string(buf, body + 2)
        scan.schemas[sid] = name
    elif op == _OP_CHANNEL:
        cid, sid = struct.unpack_from("<HH", buf, body)
        topic, p = _string(buf, body + 4)
        _encoding, p = _string(buf, p)
        meta, p = _string_map(buf, p)
        if sid not in scan.schemas:
            raise _Corrupt(f"channel {topic!r} at offset {offset} refers to unknown schema {sid}")
        scan.channels[cid] = _Channel(topic, scan.schemas[sid], meta.get("offered_qos_profiles", ""))
    elif op == _OP_METADATA:
        name, p = _string(buf, body)
        scan.metadata[name], p = _string_map(buf, p)
    elif op not in _KNOWN_OPS and op < 0x80:
        raise _Corrupt(f"garbage record opcode 0x{op:02x} at offset {offset}")


def _decompress(scan: _Scan, compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        try:
            import lz4.frame  # type: ignore[import-not-found]
        except ImportError:
            raise scan.fail("lz4-compressed chunks need the `lz4` package") from None
        return lz4.frame.decompress(data)
    raise _Corrupt(f"unknown chunk compression {compression!r}")


def _chunk(scan: _Scan, buf, body: int, nxt: int, offset: int) -> None:
    _start, _end, size, crc = _CHUNK.unpack_from(buf, body)
    compression, p = _string(buf, body + _CHUNK.size)
    (n,) = _U64.unpack_from(buf, p)
    if p + 8 + n != nxt:
        raise _Corrupt(f"chunk at offset {offset} has inconsistent lengths")
    try:
        data = _decompress(scan, compression, bytes(buf[p + 8:nxt]), size)
    except BagError:
        raise
    except Exception as exc:  # zstd/lz4 raise their own types on garbage
        raise _Corrupt(f"chunk at offset {offset} does not decompress ({exc})") from None
    if len(data) != size:
        raise _Corrupt(f"chunk at offset {offset} holds {len(data)} bytes, header says {size}")
    if crc and zlib.crc32(data) != crc:
        raise _Corrupt(f"chunk at offset {offset} fails its CRC check")
    _records(scan, data, 0, len(data), offset)
    scan.chunks += 1


def _scan(path) -> _Scan:
    """Read every record of the file at `path` (a .mcap file, or a rosbag2 directory holding one)."""
    path = _resolve(path)
    scan = _Scan(path)
    try:
        with open(path, "rb") as f:
            buf = f.read()
    except OSError as exc:
        raise scan.fail(f"cannot read: {exc.strerror or exc}") from None
    n = len(buf)
    if n == 0:
        raise scan.fail("empty file (0 bytes), not a bag")
    if not buf.startswith(MAGIC):
        if MAGIC.startswith(buf):
            raise scan.fail(f"cut after {n} bytes, before any record")
        raise scan.fail(f"not an MCAP file (magic {buf[:8]!r}, want {MAGIC!r})")
    # A file that ends in footer + magic was finished: anything odd inside it is damage, not a cut.
    finished = n >= len(MAGIC) + _FOOTER_TAIL and buf.endswith(MAGIC) and buf[n - _FOOTER_TAIL] == _OP_FOOTER
    pos = len(MAGIC)
    try:
        while True:
            if pos == n:
                scan.cut = "it ends without a footer"
                break
            if n - pos < 9:
                if not finished:
                    scan.cut = f"a record header at offset {pos} is cut"
                    break
                raise _Corrupt(f"stray bytes at offset {pos}")
            op, length = _RECORD.unpack_from(buf, pos)
            body, nxt = pos + 9, pos + 9 + length
            if pos == len(MAGIC) and op != _OP_HEADER:
                raise _Corrupt(f"first record is 0x{op:02x}, not a header")
            if op == 0 and not finished and not any(buf[pos:]):
                scan.cut = f"it ends in {n - pos} zero bytes"  # a tail the OS reserved but never wrote
                break
            if op not in _KNOWN_OPS and op < 0x80:
                raise _Corrupt(f"garbage record opcode 0x{op:02x} at offset {pos}")
            if nxt > n:
                if finished:
                    raise _Corrupt(f"record 0x{op:02x} at offset {pos} claims {length} bytes, past the end")
                scan.cut = f"the record at offset {pos} is cut ({n - body} of {length} bytes)"
                break
            if op == _OP_CHUNK:
                _chunk(scan, buf, body, nxt, pos)
            elif op == _OP_MESSAGE:
                _records(scan, buf, pos, nxt, 0)
            elif op == _OP_FOOTER:
                if buf[nxt:] != MAGIC:
                    scan.cut = "its closing magic is missing"
                break
            elif op != _OP_HEADER:
                _other_record(scan, op, buf, body, nxt, pos)
            pos = nxt
    except _Corrupt as exc:
        raise scan.fail(f"corrupt MCAP: {exc}") from None
    except (struct.error, UnicodeDecodeError) as exc:
        raise scan.fail(f"corrupt MCAP: malformed record near offset {pos} ({exc})") from None
    for chan, *_ in scan.rows:
        if chan not in scan.channels:
            raise scan.fail(f"corrupt MCAP: message on undeclared channel {chan}")
    return scan


def _resolve(path) -> str:
    path = os.fspath(path)
    if os.path.isdir(path):
        files = sorted(f for f in os.listdir(path) if f.endswith(".mcap"))
        if len(files) != 1:
            raise BagError(path, f"a bag directory must hold exactly one .mcap file, found {files}")
        return os.path.join(path, files[0])
    if not os.path.exists(path):
        raise BagError(path, "no such file")
    return path


def _open(path, *, warn: bool = True) -> _Scan:
    scan = _scan(path)
    if scan.cut and warn:
        warnings.warn(
            BagRecoveryWarning(
                f"{scan.path}: file was cut ({scan.cut}); recovered {len(scan.rows)} messages "
                f"from {scan.chunks} complete chunks"
            ),
            stacklevel=3,
        )
    return scan


def _order(scan: _Scan) -> np.ndarray:
    times = np.fromiter((r[1] for r in scan.rows), dtype=np.uint64, count=len(scan.rows))
    return np.argsort(times, kind="stable")  # log-time order, file order among equal times


# --- public API -------------------------------------------------------------------------------------

def iter_messages(path) -> Iterator[RawMessage]:
    """Every message of the bag in log-time order, bytes unchanged (for republishing)."""
    scan = _open(path)
    pool = bytes(scan.pool)
    for i in _order(scan):
        chan, log, pub, start, end = scan.rows[i]
        ch = scan.channels[chan]
        yield RawMessage(ch.topic, ch.msgtype, log, pub, pool[start:end], ch.qos_profiles)


def bag_topics(path) -> dict[str, tuple[str, int]]:
    """topic -> (message type, message count)."""
    scan = _open(path)
    counts: dict[int, int] = {}
    for chan, *_ in scan.rows:
        counts[chan] = counts.get(chan, 0) + 1
    out: dict[str, tuple[str, int]] = {}
    for cid, ch in scan.channels.items():
        prev = out.get(ch.topic, (ch.msgtype, 0))[1]
        out[ch.topic] = (ch.msgtype, prev + counts.get(cid, 0))
    return out


# the last name component of every vehicle-layout topic -> its type (`axle_2/adhesion_force` -> adhesion_force)
_VEHICLE_BASES = {name.rsplit("/", 1)[-1]: msgtype
                  for name, msgtype in vehicle_topics(1, with_traction_demand=True).items()}


def is_railgrip_topic(topic: str, msgtype: str) -> bool:
    """Whether `topic` (possibly namespaced, e.g. ``/ws1/wheel_speed``) is one railgrip writes (either layout)."""
    base = topic if topic in ALL_TOPICS else topic.rsplit("/", 1)[-1]
    return ALL_TOPICS.get(base) == msgtype or _VEHICLE_BASES.get(base) == msgtype


def read_bag(path, *, topics: list[str] | None = None, require_railgrip: bool = True) -> BagRun:
    """Read a bag into one `TopicSeries` per topic (all topics, or those in `topics`)."""
    scan = _open(path)
    by_topic: dict[str, list[int]] = {}
    types: dict[str, str] = {}
    for ch in scan.channels.values():
        by_topic.setdefault(ch.topic, [])
        types[ch.topic] = ch.msgtype
    if require_railgrip and not types and scan.cut:
        raise scan.fail(f"file was cut ({scan.cut}) before its first complete chunk: nothing to recover")
    if require_railgrip and not any(is_railgrip_topic(t, ty) for t, ty in types.items()):
        raise scan.fail(f"not a railgrip bag: no railgrip topic among {sorted(types) or 'no topics'}")
    if topics is not None:
        missing = sorted(set(topics) - set(types))
        if missing:
            raise scan.fail(f"topics {missing} not in the bag; topics present: {sorted(types)}")
    wanted = set(types if topics is None else topics)
    chan_topic = {cid: ch.topic for cid, ch in scan.channels.items()}
    for i in _order(scan):
        topic = chan_topic[scan.rows[i][0]]
        if topic in wanted:
            by_topic[topic].append(int(i))
    pool = np.frombuffer(bytes(scan.pool), dtype=np.uint8)
    series = {}
    for topic in sorted(wanted):
        rows = [scan.rows[i] for i in by_topic[topic]]
        log = np.array([r[1] for r in rows], dtype=np.int64)
        starts = np.array([r[3] for r in rows], dtype=np.int64)
        sizes = np.array([r[4] - r[3] for r in rows], dtype=np.int64)
        try:
            values = _values(types[topic], pool, starts, sizes)
        except RailgripError as exc:
            raise scan.fail(f"topic {topic!r}: a message does not decode as {types[topic]}: {exc}") from None
        series[topic] = TopicSeries(topic, types[topic], log, log * 1e-9, values)
    return BagRun(scan.path, series, scan.metadata, bool(scan.cut))


def _values(msgtype: str, pool: np.ndarray, starts: np.ndarray, sizes: np.ndarray) -> np.ndarray | list:
    # Fast paths gather the payload bytes of all messages at once; they need little-endian headers and
    # payloads at least as long as the type (rclpy's end padding is fine), else the generic decoder runs.
    little = bool(np.all((pool[starts] == 0) & (pool[starts + 1] == 1))) if len(starts) else True
    if msgtype == "std_msgs/msg/Float64" and little and np.all(sizes >= 12):
        return _gather(pool, starts + 4, 8).view("<f8").ravel()
    if msgtype == "std_msgs/msg/UInt8" and little and np.all(sizes >= 5):
        return pool[starts + 4].copy()
    if msgtype == "rosgraph_msgs/msg/Clock" and little and np.all(sizes >= 12):
        sec = _gather(pool, starts + 4, 4).view("<i4").ravel()
        nanosec = _gather(pool, starts + 8, 4).view("<u4").ravel()
        return sec + nanosec * 1e-9
    if msgtype == cdr.JOINT_STATE and little and len(starts):
        arrays = _joint_states(pool, starts, sizes)
        if arrays is not None:
            return arrays
    if msgtype in _ARRAY_ITEM and little and len(starts):
        rows = _multiarrays(msgtype, pool, starts, sizes)
        if rows is not None:
            return rows
    messages = [cdr.decode(msgtype, pool[s:s + n].tobytes()) for s, n in zip(starts, sizes)]
    if msgtype in _ARRAY_ITEM and messages and len({len(m["data"]) for m in messages}) == 1:
        return np.array([m["data"] for m in messages], dtype=_ARRAY_ITEM[msgtype][0]).reshape(len(messages), -1)
    if msgtype == cdr.JOINT_STATE and messages and _same_joints(messages):
        return _joint_states_of(messages)
    if msgtype == "std_msgs/msg/Float64":
        return np.array([m["data"] for m in messages], dtype=np.float64)
    if msgtype == "std_msgs/msg/UInt8":
        return np.array([m["data"] for m in messages], dtype=np.uint8)
    if msgtype == "rosgraph_msgs/msg/Clock":
        return np.array([m["clock"]["sec"] + m["clock"]["nanosec"] * 1e-9 for m in messages], dtype=np.float64)
    return messages


# the all-axle array types -> (numpy dtype of an item, byte offset of the data after the header when the layout
# is empty: dim count, data_offset, data count, and for float64 4 bytes of padding)
_ARRAY_ITEM = {cdr.FLOAT64_ARRAY: ("<f8", 20), cdr.UINT8_ARRAY: ("u1", 16)}


def _multiarrays(msgtype: str, pool: np.ndarray, starts: np.ndarray, sizes: np.ndarray) -> np.ndarray | None:
    """The fast path: messages of one size, empty layout, N items each -> (n, N).  None where that does not
    hold (the generic decoder then judges)."""
    dtype, offset = _ARRAY_ITEM[msgtype]
    head = _gather(pool, starts + 4, 12).view("<u4")  # dim count, data_offset, data count
    n = int(head[0, 2])
    item = np.dtype(dtype).itemsize
    if np.any(head[:, :2] != 0) or np.any(head[:, 2] != n) or np.any(sizes != (offset + item * n if n else 16)):
        return None
    if n == 0:
        return np.empty((len(starts), 0), dtype=dtype)
    return _gather(pool, starts + offset, item * n).view(dtype).reshape(len(starts), n).astype(dtype[-2:])


def _gather(pool: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    return pool[starts[:, None] + np.arange(width)].copy()


def _joint_states(pool: np.ndarray, starts: np.ndarray, sizes: np.ndarray) -> JointStates | None:
    """The fast path: messages of one size whose bytes, but for the stamp and the doubles, equal the exact
    encoding of the first one's joints (so: same joints, zero padding).  None where that does not hold."""
    size = int(sizes[0])
    if np.any(sizes != size):
        return None
    first = cdr.decode(cdr.JOINT_STATE, pool[starts[0]:starts[0] + size].tobytes())
    names = tuple(first["name"])  # type: ignore[arg-type]
    lengths = tuple(len(first[f]) for f in ("position", "velocity", "effort"))  # type: ignore[arg-type]
    template, offsets = cdr.joint_state_layout(names, lengths, first["header"]["frame_id"])  # type: ignore[index]
    if len(template) != size:
        return None  # end padding (rclpy): let the generic decoder judge
    rows = _gather(pool, starts, size)
    fixed = np.ones(size, dtype=bool)
    fixed[4:12] = False
    for offset, n in zip(offsets, lengths):
        fixed[offset:offset + 8 * n] = False
    if not np.array_equal(rows[:, fixed], np.broadcast_to(np.frombuffer(template, np.uint8)[fixed],
                                                          (len(rows), int(fixed.sum())))):
        return None
    stamp = (rows[:, 4:8].copy().view("<i4").ravel().astype(np.int64) * 1_000_000_000
             + rows[:, 8:12].copy().view("<u4").ravel())
    values = [rows[:, o:o + 8 * n].copy().view("<f8").reshape(len(rows), n) for o, n in zip(offsets, lengths)]
    return JointStates(stamp, str(first["header"]["frame_id"]), names, *values)  # type: ignore[index]


def _same_joints(messages: list[dict]) -> bool:
    first = messages[0]
    shape = [first["name"]] + [len(first[f]) for f in ("position", "velocity", "effort")]
    return all([m["name"]] + [len(m[f]) for f in ("position", "velocity", "effort")] == shape
               and m["header"]["frame_id"] == first["header"]["frame_id"] for m in messages)


def _joint_states_of(messages: list[dict]) -> JointStates:
    stamp = np.array([m["header"]["stamp"]["sec"] * 1_000_000_000 + m["header"]["stamp"]["nanosec"]
                      for m in messages], dtype=np.int64)
    columns = {f: np.array([m[f] for m in messages], dtype=np.float64).reshape(len(messages), -1)
               for f in ("position", "velocity", "effort")}
    return JointStates(stamp, str(messages[0]["header"]["frame_id"]), tuple(messages[0]["name"]), **columns)


def recover_bag(src, dst) -> int:
    """Rewrite the (possibly cut) bag `src` as a finished bag at `dst`; returns the message count."""
    from .mcap_writer import Ros2BagWriter

    scan = _open(src, warn=False)
    if os.path.exists(dst) and os.path.samefile(scan.path, dst):
        raise BagError(scan.path, "recover_bag needs a destination other than the source")
    pool = bytes(scan.pool)
    with Ros2BagWriter(dst) as writer:
        for ch in scan.channels.values():
            writer.add_topic(ch.topic, ch.msgtype, ch.qos_profiles)
        for name, data in scan.metadata.items():
            if name != "rosbag2":  # regenerated, with the counts of what was recovered
                writer.add_metadata(name, data)
        for i in _order(scan):
            chan, log, pub, start, end = scan.rows[i]
            writer.write(scan.channels[chan].topic, log, pool[start:end], pub)
    return len(scan.rows)
