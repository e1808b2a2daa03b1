"""Exact little-endian CDR (XCDR1, as ROS 2 rmw layers write it) driven by parsed `.msg` definitions.

Layout rules (OMG CDR, ROS 2 `cdr` serialization format):
- a 4-byte encapsulation header ``00 01 00 00`` (CDR_LE); ``00 00 00 00`` (CDR_BE) is also decoded;
- every primitive is aligned to its own size (1, 2, 4 or 8 bytes) relative to the payload start, i.e.
  the byte after the header; strings are a uint32 length (incl. the NUL) + UTF-8 bytes + NUL;
  sequences are a uint32 count + elements; fixed arrays are the elements only;
- alignment padding is written only *before* a value, never after the last one: no trailing padding.
  (rclpy's serialize_message pads e.g. UInt8 to 8 bytes with arbitrary bytes; strict readers may reject
  that, so `canonical` turns such bytes into the exact form.)

Values are plain dicts (nested dicts for nested messages, lists for arrays).
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Mapping

import numpy as np

from ..errors import RailgripError
from .msgdefs import Field, full_type, parse_definition

HEADER_LE = b"\x00\x01\x00\x00"
HEADER_BE = b"\x00\x00\x00\x00"

# primitive -> (struct code, size = alignment [bytes])
_PRIMITIVES: dict[str, tuple[str, int]] = {
    "bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1), "int8": ("b", 1), "uint8": ("B", 1),
    "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4), "uint32": ("I", 4),
    "int64": ("q", 8), "uint64": ("Q", 8), "float32": ("f", 4), "float64": ("d", 8),
}
_FLOAT64_LE = struct.Struct("<d")
_TIME_LE = TIME_LE = struct.Struct("<iI")  # builtin_interfaces/Time (sec, nanosec)
# rclpy pads the end of a message up to 8 bytes; more slack than that is not padding but a wrong type.
_MAX_TRAILING = 7


class CdrError(RailgripError, ValueError):
    """A value cannot be encoded, or bytes cannot be decoded, as the given message type."""

    def __init__(self, msgtype: str, reason: str):
        self.msgtype, self.reason = msgtype, reason
        super().__init__(f"CDR {msgtype}: {reason}")


# --- encoding -------------------------------------------------------------------------------------

class _Encoder:
    __slots__ = ("buf", "msgtype")

    def __init__(self, msgtype: str):
        self.buf = bytearray(HEADER_LE)
        self.msgtype = msgtype

    def align(self, size: int) -> None:
        pad = -(len(self.buf) - 4) % size
        if pad:
            self.buf += bytes(pad)

    def primitive(self, type_: str, value: object, where: str) -> None:
        if type_ == "string":
            self.string(value, where, 0)
            return
        code, size = _PRIMITIVES[type_]
        self.align(size)
        try:
            if type_ == "bool" and not isinstance(value, bool) and value not in (0, 1):
                raise struct.error("bool must be True/False")
            self.buf += struct.pack("<" + code, value)
        except (struct.error, TypeError) as exc:
            raise CdrError(self.msgtype, f"field `{where}` ({type_}): {exc}, got {value!r}") from None

    def string(self, value: object, where: str, bound: int) -> None:
        if not isinstance(value, str):
            raise CdrError(self.msgtype, f"field `{where}` (string) must be str, got {value!r}")
        raw = value.encode("utf-8")
        if b"\x00" in raw:
            raise CdrError(self.msgtype, f"field `{where}` (string) must not contain NUL, got {value!r}")
        if bound and len(value) > bound:
            raise CdrError(self.msgtype, f"field `{where}` longer than its bound {bound}, got {value!r}")
        self.align(4)
        self.buf += struct.pack("<I", len(raw) + 1) + raw + b"\x00"

    def element(self, field: Field, value: object, where: str) -> None:
        if field.type == "string":
            self.string(value, where, field.string_bound)
        elif field.is_primitive:
            self.primitive(field.type, value, where)
        else:
            self.message(field.type, value, where)

    def message(self, msgtype: str, value: object, where: str) -> None:
        if not isinstance(value, Mapping):
            raise CdrError(self.msgtype, f"`{where or msgtype}` must be a dict of fields, got {value!r}")
        fields = parse_definition(msgtype)
        unknown = set(value) - {f.name for f in fields}
        if unknown:
            raise CdrError(self.msgtype, f"`{where or msgtype}` has unknown fields {sorted(unknown)}")
        for field in fields:
            name = f"{where}.{field.name}" if where else field.name
            if field.name not in value:
                raise CdrError(self.msgtype, f"field `{name}` is missing")
            self.field(field, value[field.name], name)

    def field(self, field: Field, value: object, where: str) -> None:
        if not field.array:
            self.element(field, value, where)
            return
        if isinstance(value, (str, Mapping)) or not hasattr(value, "__len__"):
            raise CdrError(self.msgtype, f"field `{where}` must be a sequence, got {value!r}")
        items = list(value)
        if field.array == "fixed" and len(items) != field.size:
            raise CdrError(self.msgtype, f"field `{where}` needs exactly {field.size} items, got {len(items)}")
        if field.array == "sequence":
            if field.size and len(items) > field.size:
                raise CdrError(self.msgtype, f"field `{where}` allows at most {field.size} items, got {len(items)}")
            self.align(4)
            self.buf += struct.pack("<I", len(items))
        for i, item in enumerate(items):
            self.element(field, item, f"{where}[{i}]")


def encode(msgtype: str, value: Mapping[str, object]) -> bytes:
    """Serialize `value` (a dict of fields) as `msgtype` into exact CDR_LE bytes."""
    encoder = _Encoder(full_type(msgtype))
    encoder.message(encoder.msgtype, value, "")
    return bytes(encoder.buf)


# --- decoding -------------------------------------------------------------------------------------

class _Decoder:
    __slots__ = ("data", "pos", "end", "msgtype")

    def __init__(self, msgtype: str, data: bytes):
        self.msgtype = msgtype
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise CdrError(msgtype, f"data must be bytes, got {type(data).__name__}")
        self.data = bytes(data)
        if len(self.data) < 4:
            raise CdrError(msgtype, f"{len(self.data)} bytes is shorter than the 4-byte encapsulation header")
        header = self.data[:4]
        if header[:2] == HEADER_LE[:2]:
            self.end = "<"
        elif header[:2] == HEADER_BE[:2]:
            self.end = ">"
        else:
            raise CdrError(msgtype, f"unsupported encapsulation header {header.hex(' ')} (want 00 01 00 00)")
        self.pos = 4

    def take(self, size: int, align: int) -> int:
        self.pos += -(self.pos - 4) % align
        start = self.pos
        if start + size > len(self.data):
            raise CdrError(self.msgtype, f"data ends at byte {len(self.data)}, needed {start + size}")
        self.pos = start + size
        return start

    def primitive(self, type_: str) -> object:
        if type_ == "string":
            return self.string()
        code, size = _PRIMITIVES[type_]
        return struct.unpack_from(self.end + code, self.data, self.take(size, size))[0]

    def string(self) -> str:
        (length,) = struct.unpack_from(self.end + "I", self.data, self.take(4, 4))
        start = self.take(length, 1)
        raw = self.data[start:start + length]
        if length == 0 or raw[-1] != 0:
            raise CdrError(self.msgtype, f"string at byte {start} is not NUL-terminated")
        try:
            return raw[:-1].decode("utf-8")
        except UnicodeDecodeError as exc:
            raise CdrError(self.msgtype, f"string at byte {start} is not UTF-8: {exc}") from None

    def element(self, field: Field) -> object:
        if field.is_primitive:
            return self.primitive(field.type)
        return self.message(field.type)

    def message(self, msgtype: str) -> dict[str, object]:
        out: dict[str, object] = {}
        for field in parse_definition(msgtype):
            if not field.array:
                out[field.name] = self.element(field)
                continue
            if field.array == "fixed":
                count = field.size
            else:
                (count,) = struct.unpack_from(self.end + "I", self.data, self.take(4, 4))
                if field.size and count > field.size:
                    raise CdrError(self.msgtype, f"field `{field.name}` has {count} items, bound {field.size}")
            if field.is_primitive and field.type != "string" and count:
                code, size = _PRIMITIVES[field.type]
                start = self.take(size * count, size)
                out[field.name] = list(struct.unpack_from(f"{self.end}{count}{code}", self.data, start))
            else:
                out[field.name] = [self.element(field) for _ in range(count)]
        return out


def decode(msgtype: str, data: bytes) -> dict[str, object]:
    """Deserialize CDR bytes (LE or BE) of `msgtype` into a dict; up to 7 bytes of end padding are allowed."""
    decoder = _Decoder(full_type(msgtype), data)
    value = decoder.message(decoder.msgtype)
    trailing = len(decoder.data) - decoder.pos
    if trailing > _MAX_TRAILING:
        raise CdrError(decoder.msgtype, f"{trailing} bytes left over after the message (wrong type?)")
    return value


def canonical(msgtype: str, data: bytes) -> bytes:
    """The exact CDR_LE bytes of the message in `data`: padding trimmed, big-endian re-encoded."""
    # Re-encode rather than trim: padding *inside* the message may hold arbitrary bytes too.
    return encode(msgtype, decode(msgtype, data))


# --- fast paths for the hot loops (one message per simulation step) ---------------------------------

def encode_float64(x: float) -> bytes:
    """std_msgs/msg/Float64 of `x` (12 bytes)."""
    return HEADER_LE + _FLOAT64_LE.pack(x)


def decode_float64(data: bytes) -> float:
    """The value of a std_msgs/msg/Float64 message."""
    if len(data) >= 12 and data[:2] == HEADER_LE[:2]:
        return _FLOAT64_LE.unpack_from(data, 4)[0]
    return float(decode("std_msgs/msg/Float64", data)["data"])  # type: ignore[arg-type]


def encode_uint8(x: int) -> bytes:
    """std_msgs/msg/UInt8 of `x` in 0..255 (5 bytes, no padding)."""
    if not 0 <= x <= 255:
        raise CdrError("std_msgs/msg/UInt8", f"field `data` must be in 0..255, got {x!r}")
    return HEADER_LE + bytes((x,))


def decode_uint8(data: bytes) -> int:
    """The value of a std_msgs/msg/UInt8 message."""
    if len(data) >= 5 and data[:2] in (HEADER_LE[:2], HEADER_BE[:2]):
        return data[4]
    return int(decode("std_msgs/msg/UInt8", data)["data"])  # type: ignore[call-overload]


# --- std_msgs Float64MultiArray / UInt8MultiArray with an empty layout (the all-axle topics) ----------------
# The layout first: its `dim` sequence (count 0) and `data_offset` (0), then the `data` sequence: a uint32 count
# and the values, float64 ones 8-aligned (4 bytes of padding before them, none when there are none).
FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
UINT8_ARRAY = "std_msgs/msg/UInt8MultiArray"
_EMPTY_LAYOUT = bytes(8)
_COUNT = struct.Struct("<I")
_F8 = np.dtype("<f8")
_BYTE_TYPES = (np.dtype(np.uint8), np.dtype(np.bool_))  # every value fits a byte as it is


@functools.lru_cache(maxsize=256)
def _array_head(n: int, item_size: int) -> bytes:
    """Everything before the values of an N-value array with an empty layout (the alignment padding of
    8-byte items included, none before an empty data)."""
    pad = bytes(4) if item_size == 8 and n else b""
    return HEADER_LE + _EMPTY_LAYOUT + _COUNT.pack(n) + pad


def encode_float64_array(values) -> bytes:
    """std_msgs/msg/Float64MultiArray of `values` (a 1-D float array or sequence), layout empty: exactly the bytes
    of `encode(FLOAT64_ARRAY, ...)`, the doubles copied as they are."""
    if type(values) is not np.ndarray or values.dtype != _F8 or not values.flags.c_contiguous:
        values = np.ascontiguousarray(values, dtype=_F8)
    return _array_head(len(values), 8) + values.tobytes()


def encode_uint8_array(values) -> bytes:
    """std_msgs/msg/UInt8MultiArray of `values` (each 0..255), layout empty."""
    if type(values) is not np.ndarray or values.dtype not in _BYTE_TYPES:
        values = np.asarray(values)
        if values.size and (values.min() < 0 or values.max() > 255):
            raise CdrError(UINT8_ARRAY, f"field `data` must hold values in 0..255, got {values.tolist()!r}")
        values = values.astype(np.uint8)
    return _array_head(len(values), 1) + values.tobytes()


def decode_float64_array(data: bytes) -> list[float]:
    """The `data` of a std_msgs/msg/Float64MultiArray message, as floats (its layout is not used: ros2_control's
    forward command controllers read `data` alone, in order)."""
    if len(data) >= 16 and data[:2] == HEADER_LE[:2] and data[4:8] == b"\0\0\0\0":  # no dimensions
        (n,) = _COUNT.unpack_from(data, 12)
        if n == 0:
            return []
        if len(data) >= 20 + 8 * n:
            return list(struct.unpack_from(f"<{n}d", data, 20))
    return [float(x) for x in decode(FLOAT64_ARRAY, data)["data"]]  # type: ignore[union-attr]


def time_fields(t_ns: int) -> tuple[int, int]:
    """builtin_interfaces/Time (sec, nanosec) of `t_ns` [ns]; nanosec is always in [0, 1e9)."""
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    if not -(2**31) <= sec < 2**31:
        raise CdrError("builtin_interfaces/msg/Time", f"{t_ns} ns does not fit int32 seconds")
    return sec, nanosec


def encode_clock(t_ns: int) -> bytes:
    """rosgraph_msgs/msg/Clock at `t_ns` [ns] (12 bytes)."""
    return HEADER_LE + _TIME_LE.pack(*time_fields(t_ns))


def encode_diagnostics(
    stamp_ns: int, name: str, level: int, message: str, hardware_id: str, values: Mapping[str, str]
) -> bytes:
    """diagnostic_msgs/msg/DiagnosticArray holding one DiagnosticStatus.

    `stamp_ns` header stamp [ns]; `level` 0 OK, 1 WARN, 2 ERROR, 3 STALE; `values` key -> value strings.
    """
    sec, nanosec = time_fields(stamp_ns)
    status = {
        "level": level, "name": name, "message": message, "hardware_id": hardware_id,
        "values": [{"key": k, "value": v} for k, v in values.items()],
    }
    header = {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": ""}
    return encode("diagnostic_msgs/msg/DiagnosticArray", {"header": header, "status": [status]})


# --- sensor_msgs/msg/JointState (one message per publish period of a vehicle run) --------------------

JOINT_STATE = "sensor_msgs/msg/JointState"


def _aligned(pos: int, size: int) -> int:
    """`pos` (an offset in the buffer, header included) moved up to the next multiple of `size` of the payload."""
    return pos + (-(pos - 4) % size)


@functools.lru_cache(maxsize=64)
def joint_state_layout(names: tuple[str, ...], lengths: tuple[int, int, int], frame_id: str = ""
                       ) -> tuple[bytes, tuple[int, int, int]]:
    """(the exact CDR bytes of a JointState with these joint `names`, `frame_id`, stamp 0 and all values 0.0,
    the byte offsets of its position, velocity and effort data).  `lengths` = the three array lengths.

    The layout: stamp (int32 sec, uint32 nanosec) at 4; frame_id and every name a uint32 length + bytes + NUL,
    4-aligned; each float64[] a 4-aligned uint32 count, then its doubles 8-aligned (no padding when empty)."""
    value = {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": frame_id}, "name": list(names),
             **{f: [0.0] * n for f, n in zip(("position", "velocity", "effort"), lengths)}}
    template = encode(JOINT_STATE, value)  # validates the names (str, no NUL) with field-naming errors
    pos = 4 + 8  # after the stamp
    pos = _aligned(pos, 4) + 4 + len(frame_id.encode("utf-8")) + 1
    pos = _aligned(pos, 4) + 4  # the name count
    for name in names:
        pos = _aligned(pos, 4) + 4 + len(name.encode("utf-8")) + 1
    offsets = []
    for n in lengths:
        pos = _aligned(pos, 4) + 4
        if n:
            pos = _aligned(pos, 8)
        offsets.append(pos)
        pos += 8 * n
    if pos != len(template):  # the walk above and the generic encoder must agree
        raise CdrError(JOINT_STATE, f"layout walk ends at {pos}, the encoder at {len(template)}")
    return template, (offsets[0], offsets[1], offsets[2])


def encode_joint_state(t_ns: int, names, position, velocity, effort, frame_id: str = "") -> bytes:
    """sensor_msgs/msg/JointState stamped `t_ns` [ns]: joint `names`, position [rad], velocity [rad/s],
    effort [N·m] (sequences of floats; ROS wants them as long as `names` or empty).  Exactly the bytes of
    `encode(JOINT_STATE, ...)`, from a cached template: only the stamp and the doubles are packed per call."""
    arrays = (position, velocity, effort)
    template, offsets = joint_state_layout(tuple(names), tuple(len(a) for a in arrays), frame_id)
    buf = bytearray(template)
    _TIME_LE.pack_into(buf, 4, *time_fields(t_ns))
    for values, offset in zip(arrays, offsets):
        if len(values):
            try:
                struct.pack_into(f"<{len(values)}d", buf, offset, *values)
            except struct.error as exc:
                raise CdrError(JOINT_STATE, f"position/velocity/effort must be floats: {exc}") from None
    return bytes(buf)


def decode_joint_state(data: bytes) -> tuple[int, list[str], list[float], list[float], list[float]]:
    """(header stamp [ns], names, position, velocity, effort) of a sensor_msgs/msg/JointState message."""
    msg = decode(JOINT_STATE, data)
    stamp = msg["header"]["stamp"]  # type: ignore[index]
    return (int(stamp["sec"]) * 1_000_000_000 + int(stamp["nanosec"]), list(msg["name"]),  # type: ignore[arg-type]
            list(msg["position"]), list(msg["velocity"]), list(msg["effort"]))  # type: ignore[arg-type]
