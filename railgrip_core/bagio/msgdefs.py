"""ROS 2 message definitions without ROS: the `.msg` text, the full schema rosbag2 stores, parsed fields.

Definitions are looked up in the installed ROS share directories (``$AMENT_PREFIX_PATH`` entries, then
``sys.prefix/share`` for the PyPI wheels) and, failing that, in the copies bundled under
``railgrip_core/bagio/msg/<pkg>__<Type>.msg`` so the core runs on a machine without ROS.

References: rosbag2_cpp ``LocalMessageDefinitionSource`` (the ``ros2msg`` schema layout);
REP 2011 / rosidl type hashes (``RIHS01_…``).
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from ..errors import RailgripError

BUNDLED_DIR = Path(__file__).with_name("msg")

PRIMITIVE_TYPES = frozenset(
    {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
     "int32", "uint32", "int64", "uint64", "string"}
)

# RIHS01 type hashes of the bundled types, as rosidl generates them into <pkg>/msg/<Type>.json;
# used only when no installed .json is found (the tests hold them against the installed files).
BUNDLED_TYPE_HASHES: dict[str, str] = {
    "std_msgs/msg/Float64": "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
    "std_msgs/msg/UInt8": "RIHS01_6138bd83d8c3569cb80a667db03cfc1629f529fee79d944c39c34e352e72f010",
    "std_msgs/msg/Float64MultiArray": "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
    "std_msgs/msg/UInt8MultiArray": "RIHS01_5687e861b8d307a5e48b7515467ae7a5fc2daf805bd0ce6d8e9e604bade9f385",
    "std_msgs/msg/MultiArrayLayout": "RIHS01_4c66e6f78e740ac103a94cf63259f968e48c617e7699e829b63c21a5cb50dac6",
    "std_msgs/msg/MultiArrayDimension":
        "RIHS01_5e773a60a4c7fc8a54985f307c7837aa2994252a126c301957a24e31282c9cbe",
    "std_msgs/msg/Header": "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
    "builtin_interfaces/msg/Time": "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
    "rosgraph_msgs/msg/Clock": "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
    "diagnostic_msgs/msg/DiagnosticArray":
        "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
    "diagnostic_msgs/msg/DiagnosticStatus":
        "RIHS01_b0e3e692ea2d54a8af2f4ef1930e81556a2db55216b771f8a7d2724ed47bf0e4",
    "diagnostic_msgs/msg/KeyValue": "RIHS01_d68081eaa540288c5440753baecef0c4e16e81a5f78ad68902ded5100413bb42",
    "sensor_msgs/msg/JointState": "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
}

SEPARATOR = "=" * 80


class MessageTypeError(RailgripError, LookupError):
    """A message type is malformed or its definition cannot be found: names the type and what is wrong."""

    def __init__(self, msgtype: str, reason: str):
        self.msgtype, self.reason = msgtype, reason
        super().__init__(f"message type `{msgtype}`: {reason}")


@dataclass(frozen=True)
class Field:
    """One field of a message definition.

    `type` is a primitive name (``float64``, ``string``, ...) or a full message type (``pkg/msg/Type``).
    `array` is ``""`` (scalar), ``"fixed"`` (``T[N]``, `size` = N) or ``"sequence"`` (``T[]``, or ``T[<=N]``
    with `size` = N as upper bound, 0 = unbounded). `string_bound` is N of ``string<=N`` (0 = unbounded).
    """

    name: str
    type: str
    array: str = ""
    size: int = 0
    string_bound: int = 0

    @property
    def is_primitive(self) -> bool:
        return self.type in PRIMITIVE_TYPES


def split_type(msgtype: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (``pkg``, ``Type``)."""
    parts = msgtype.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        parts = [parts[0], parts[2]]
    name_ok = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
    if len(parts) != 2 or not all(name_ok.match(p) for p in parts):
        raise MessageTypeError(msgtype, "expected `pkg/msg/Type` or `pkg/Type`")
    return parts[0], parts[1]


def full_type(msgtype: str) -> str:
    """Canonical ``pkg/msg/Type`` spelling."""
    pkg, name = split_type(msgtype)
    return f"{pkg}/msg/{name}"


def _share_dirs() -> list[Path]:
    # Installed definitions win over the bundled ones, in the order ament would search them.
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [Path(p) / "share" for p in prefixes]


def _find(msgtype: str, suffix: str) -> Path | None:
    pkg, name = split_type(msgtype)
    for share in _share_dirs():
        candidate = share / pkg / "msg" / f"{name}{suffix}"
        if candidate.is_file():
            return candidate
    return None


@functools.lru_cache(maxsize=None)
def msg_text(msgtype: str) -> str:
    """The raw ``.msg`` file text of `msgtype`, exactly as on disk (comments included)."""
    path = _find(msgtype, ".msg")
    if path is None:
        pkg, name = split_type(msgtype)
        path = BUNDLED_DIR / f"{pkg}__{name}.msg"
        if not path.is_file():
            raise MessageTypeError(
                msgtype,
                f"no .msg definition in {[str(d) for d in _share_dirs()]} nor bundled in {BUNDLED_DIR}",
            )
    # newline="" keeps the bytes as they are: the schema must equal what rosbag2 reads from the file.
    with open(path, encoding="utf-8", newline="") as f:
        return f.read()


# A field type at the start of a line ("pkg/Type" in "pkg/Type[] name"); the same scan rosbag2 uses to
# find dependencies, so the dependency set (and hence the schema text) matches what it writes.
_DEP_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")


def _text_dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for match in _DEP_TYPE.finditer(text):
        name = match.group(1)
        if name in PRIMITIVE_TYPES:
            continue
        deps.add(name if "/" in name else f"{package}/{name}")
    return sorted(deps)  # rosbag2 keeps them in a std::set: lexicographic order


@functools.lru_cache(maxsize=None)
def message_definition(msgtype: str) -> str:
    """The full ``ros2msg`` schema text rosbag2 stores for `msgtype`.

    The type's own ``.msg`` text, then each dependency not yet written, depth first, in sorted order,
    each preceded by ``"\\n" + "=" * 80 + "\\n" + "MSG: pkg/Type\\n"``.
    """
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise MessageTypeError(msgtype, "dependency recursion too deep (cyclic definition?)")
        pkg, _ = split_type(name)
        text = msg_text(name)
        out = [text]
        for dep in _text_dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                out.append(f"\n{SEPARATOR}\nMSG: {dep}\n")
                out.append(append(dep, depth - 1))
        return "".join(out)

    return append(msgtype, 50)


@functools.lru_cache(maxsize=None)
def type_hash(msgtype: str) -> str:
    """The ``RIHS01_…`` type description hash rosbag2 records as ``type_description_hash``."""
    name = full_type(msgtype)
    path = _find(msgtype, ".json")
    if path is not None:
        try:
            with open(path, encoding="utf-8") as f:
                for entry in json.load(f).get("type_hashes", []):
                    if entry.get("type_name") == name:
                        return str(entry["hash_string"])
        except (OSError, ValueError, KeyError, AttributeError):
            pass  # a broken .json: fall back to the bundled table
    if name in BUNDLED_TYPE_HASHES:
        return BUNDLED_TYPE_HASHES[name]
    raise MessageTypeError(msgtype, "no type hash: neither an installed .json nor a bundled hash")


_FIELD_TYPE = re.compile(r"([A-Za-z][A-Za-z0-9_/]*)(?:<=(\d+))?(?:\[(<=)?(\d*)\])?\Z")


def _parse_line(line: str, package: str, msgtype: str) -> Field | None:
    line = line.split("#", 1)[0].strip()
    if not line:
        return None
    parts = line.split(None, 1)
    if len(parts) != 2:
        raise MessageTypeError(msgtype, f"cannot parse definition line {line!r}")
    type_spec, rest = parts
    if re.match(r"[A-Za-z0-9_]+\s*=", rest):
        return None  # a constant (`byte OK=0`) is not a field
    name = rest.split(None, 1)[0]
    m = _FIELD_TYPE.match(type_spec)
    if not m:
        raise MessageTypeError(msgtype, f"cannot parse field type {type_spec!r}")
    base, string_bound, bounded, size = m.group(1), m.group(2), m.group(3), m.group(4)
    if base == "wstring":
        raise MessageTypeError(msgtype, "wstring fields are not supported")
    if base not in PRIMITIVE_TYPES:
        if base == "Header":  # ROS 1 habit still accepted by rosidl
            base = "std_msgs/Header"
        base = full_type(base if "/" in base else f"{package}/{base}")
    array, count = "", 0
    if m.group(0).endswith("]"):
        if bounded or not size:
            array, count = "sequence", int(size or 0)
        else:
            array, count = "fixed", int(size)
    return Field(name, base, array, count, int(string_bound or 0))


@functools.lru_cache(maxsize=None)
def parse_definition(msgtype: str) -> tuple[Field, ...]:
    """The fields of `msgtype` in declaration order (constants dropped), nested types as ``pkg/msg/Type``."""
    pkg, _ = split_type(msgtype)
    fields = []
    for line in msg_text(msgtype).splitlines():
        field = _parse_line(line, pkg, msgtype)
        if field is not None:
            fields.append(field)
    return tuple(fields)
