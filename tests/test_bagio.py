"""The ROS-free bag I/O layer: schemas, CDR bytes, the MCAP writer and the reader.

Third-party readers (rosbags, mcap_ros2) and rosidl's own files are the oracles; our reader is held
against them and against a second decoding path.
"""

from __future__ import annotations

import math
import shutil
import signal
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from conftest import needs_ros
from railgrip_core.bagio import bag, cdr, msgdefs
from railgrip_core.bagio.bag import BagRecoveryWarning, iter_messages, read_bag, recover_bag
from railgrip_core.errors import BagError, RailgripError
from railgrip_core.bagio.mcap_writer import BagWriteError, Ros2BagWriter
from railgrip_core.bagio.topics import ALL_TOPICS, CLOCK_TOPIC, DIAGNOSTICS_TOPIC, vehicle_topics

RAILGRIP_TYPES = sorted(set(ALL_TOPICS.values()) | set(vehicle_topics(2).values()) | {
    "std_msgs/msg/Header", "builtin_interfaces/msg/Time",
    "diagnostic_msgs/msg/DiagnosticStatus", "diagnostic_msgs/msg/KeyValue",
})
SHARE = Path(sys.prefix) / "share"
FLOAT_TOPICS = [t for t, ty in ALL_TOPICS.items() if ty == "std_msgs/msg/Float64"]


# --- helpers ------------------------------------------------------------------------------------------

def installed_msg(msgtype: str) -> str:
    pkg, _, name = msgtype.split("/")
    path = SHARE / pkg / "msg" / f"{name}.msg"
    if not path.is_file():
        pytest.skip(f"no installed definition of {msgtype} under {SHARE}")
    return path.read_bytes().decode("utf-8")


def typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def sample_values() -> dict[str, dict]:
    """One representative value (as dict) per railgrip type, with awkward strings and alignments."""
    kv = [{"key": "μ", "value": "0.30"}, {"key": "", "value": "x" * 5}]
    status = [
        {"level": 2, "name": "grip/ws1", "message": "slip ✓", "hardware_id": "", "values": kv},
        {"level": 0, "name": "a", "message": "", "hardware_id": "hw", "values": []},
    ]
    header = {"stamp": {"sec": 12, "nanosec": 999_999_999}, "frame_id": "base"}
    return {
        "std_msgs/msg/Float64": {"data": -1.25e-3},
        "std_msgs/msg/UInt8": {"data": 255},
        "std_msgs/msg/Header": header,
        "builtin_interfaces/msg/Time": {"sec": -2, "nanosec": 300_000_000},
        "rosgraph_msgs/msg/Clock": {"clock": {"sec": 3, "nanosec": 7}},
        "diagnostic_msgs/msg/KeyValue": kv[0],
        "diagnostic_msgs/msg/DiagnosticStatus": status[0],
        "diagnostic_msgs/msg/DiagnosticArray": {"header": header, "status": status},
        # odd name lengths move the float64 arrays off 8-byte alignment: padding is exercised
        "sensor_msgs/msg/JointState": {"header": header, "name": ["axle_1", "a", "wheelset_three"],
                                       "position": [0.5, -1e300, 5e-324], "velocity": [-0.0, 1.5, math.inf],
                                       "effort": [1.0, 2.0, 3.0]},
    }


def ts_dtype(primitive: str) -> str:
    return {"float64": "<f8", "float32": "<f4", "uint8": "u1", "byte": "u1", "char": "u1", "int8": "i1",
            "int16": "<i2", "uint16": "<u2", "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8",
            "bool": "?"}[primitive]


def to_rosbags(ts, msgtype: str, value):
    """Build the rosbags message object of a dict value, recursively from its parsed definition."""
    cls = ts.types[msgtype]
    kwargs = {}
    for f in msgdefs.parse_definition(msgtype):
        v = value[f.name]
        if f.is_primitive:
            numeric = f.array and f.type != "string"  # rosbags holds numeric sequences as numpy arrays
            kwargs[f.name] = np.array(v, dtype=np.dtype(ts_dtype(f.type))) if numeric else v
        elif f.array:
            kwargs[f.name] = [to_rosbags(ts, f.type, x) for x in v]
        else:
            kwargs[f.name] = to_rosbags(ts, f.type, v)
    return cls(**kwargs)


def write_run(path, n: int = 200, *, chunk_size: int = 256 * 1024, finish: bool = True, start_ns: int = 5_000):
    """A small railgrip-like run at 1 kHz: every state topic, the command, /clock and 1 Hz diagnostics."""
    w = Ros2BagWriter(path, chunk_size=chunk_size)
    w.add_metadata("railgrip", {"version": "test", "scenario": "unit"})
    for topic, msgtype in ALL_TOPICS.items():
        w.add_topic(topic, msgtype)
    expected: dict[str, list] = {t: [] for t in ALL_TOPICS}
    for k in range(n):
        t_ns = start_ns + k * 1_000_000
        w.write(CLOCK_TOPIC, t_ns, cdr.encode_clock(t_ns))
        expected[CLOCK_TOPIC].append((t_ns, t_ns * 1e-9))
        for i, topic in enumerate(FLOAT_TOPICS):
            x = math.sin(0.01 * k + i) * 10.0 ** i
            w.write(topic, t_ns, cdr.encode_float64(x))
            expected[topic].append((t_ns, x))
        w.write("slip_state", t_ns, cdr.encode_uint8(k % 3 == 0))
        expected["slip_state"].append((t_ns, int(k % 3 == 0)))
        if k % 100 == 0:
            w.write(DIAGNOSTICS_TOPIC, t_ns, cdr.encode_diagnostics(t_ns, "grip", 1, f"k={k}", "ws", {"k": str(k)}))
            expected[DIAGNOSTICS_TOPIC].append((t_ns, k))
    if finish:
        w.finish()
    return w, expected


def mcap_summary(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        return reader.get_header(), reader.get_summary(), list(reader.iter_metadata())


def count_of(expected) -> int:
    return sum(len(v) for v in expected.values())


# --- message definitions ------------------------------------------------------------------------------

def test_schema_of_a_type_without_dependencies_is_its_msg_file_verbatim():
    assert msgdefs.message_definition("std_msgs/msg/Float64") == installed_msg("std_msgs/msg/Float64")


def test_schema_layout_matches_rosbag2_depth_first_sorted_dependencies():
    sep = "\n" + "=" * 80 + "\n"
    expected = (
        installed_msg("diagnostic_msgs/msg/DiagnosticArray")
        + sep + "MSG: diagnostic_msgs/DiagnosticStatus\n" + installed_msg("diagnostic_msgs/msg/DiagnosticStatus")
        + sep + "MSG: diagnostic_msgs/KeyValue\n" + installed_msg("diagnostic_msgs/msg/KeyValue")
        + sep + "MSG: std_msgs/Header\n" + installed_msg("std_msgs/msg/Header")
        + sep + "MSG: builtin_interfaces/Time\n" + installed_msg("builtin_interfaces/msg/Time")
    )
    assert msgdefs.message_definition("diagnostic_msgs/msg/DiagnosticArray") == expected
    clock = installed_msg("rosgraph_msgs/msg/Clock") + sep + "MSG: builtin_interfaces/Time\n"
    assert msgdefs.message_definition("rosgraph_msgs/Clock") == clock + installed_msg("builtin_interfaces/msg/Time")


@pytest.mark.parametrize("msgtype", RAILGRIP_TYPES)
def test_bundled_copies_equal_the_installed_definitions(msgtype):
    pkg, _, name = msgtype.split("/")
    bundled = (msgdefs.BUNDLED_DIR / f"{pkg}__{name}.msg").read_bytes().decode("utf-8")
    assert bundled == installed_msg(msgtype)


def test_bundled_fallback_gives_the_same_schemas_without_ros(monkeypatch, tmp_path):
    with_ros = {t: msgdefs.message_definition(t) for t in RAILGRIP_TYPES}
    hashes = {t: msgdefs.type_hash(t) for t in RAILGRIP_TYPES}
    caches = [msgdefs.msg_text, msgdefs.message_definition, msgdefs.type_hash, msgdefs.parse_definition]
    for c in caches:
        c.cache_clear()
    monkeypatch.setattr(sys, "prefix", str(tmp_path))
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    try:
        assert {t: msgdefs.message_definition(t) for t in RAILGRIP_TYPES} == with_ros
        assert {t: msgdefs.type_hash(t) for t in RAILGRIP_TYPES} == hashes
        with pytest.raises(msgdefs.MessageTypeError, match="geometry_msgs/msg/Twist"):
            msgdefs.message_definition("geometry_msgs/msg/Twist")
    finally:
        for c in caches:
            c.cache_clear()


@pytest.mark.parametrize("msgtype", RAILGRIP_TYPES)
def test_type_hashes_match_rosidl_json_and_rosbags(msgtype):
    assert msgdefs.type_hash(msgtype) == typestore().hash_rihs01(msgtype)
    assert msgdefs.BUNDLED_TYPE_HASHES[msgtype] == typestore().hash_rihs01(msgtype)


@pytest.mark.parametrize("bad", ["no_such_pkg/msg/Nope", "std_msgs/msg/NoSuchType", "notatype", "a/b/c/d"])
def test_unknown_or_malformed_type_is_a_railgrip_error_naming_it(bad):
    with pytest.raises(RailgripError, match=bad):
        msgdefs.message_definition(bad)


def test_parse_definition_drops_constants_and_resolves_package_relative_types():
    fields = msgdefs.parse_definition("diagnostic_msgs/msg/DiagnosticStatus")
    assert [f.name for f in fields] == ["level", "name", "message", "hardware_id", "values"]
    assert fields[-1] == msgdefs.Field("values", "diagnostic_msgs/msg/KeyValue", "sequence", 0, 0)


# --- CDR ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("msgtype", RAILGRIP_TYPES)
def test_cdr_bytes_equal_rosbags_serialize_cdr(msgtype):
    ts = typestore()
    value = sample_values()[msgtype]
    ours = cdr.encode(msgtype, value)
    assert ours == bytes(ts.serialize_cdr(to_rosbags(ts, msgtype, value), msgtype))
    assert cdr.decode(msgtype, ours) == value


@pytest.mark.parametrize("x", [0.0, -0.0, 1.5, -1e300, 5e-324, math.inf, -math.inf])
def test_float64_fast_path_agrees_with_generic_codec_and_rosbags(x):
    ts = typestore()
    data = cdr.encode_float64(x)
    assert data == cdr.encode("std_msgs/msg/Float64", {"data": x})
    assert data == bytes(ts.serialize_cdr(ts.types["std_msgs/msg/Float64"](data=x), "std_msgs/msg/Float64"))
    assert math.copysign(1, cdr.decode_float64(data)) == math.copysign(1, x) and cdr.decode_float64(data) == x
    assert math.isnan(cdr.decode_float64(cdr.encode_float64(math.nan)))


@pytest.mark.parametrize("x", [0, 1, 254, 255])
def test_uint8_fast_path_is_five_bytes_and_agrees(x):
    data = cdr.encode_uint8(x)
    assert data == cdr.encode("std_msgs/msg/UInt8", {"data": x}) and len(data) == 5
    assert cdr.decode_uint8(data) == x


@pytest.mark.parametrize("t_ns", [0, 1, 999_999_999, 1_000_000_000, 14_000_000_001, -1_700_000_000])
def test_clock_fast_path_agrees_with_generic_codec(t_ns):
    sec, nanosec = divmod(t_ns, 10**9)
    assert cdr.encode_clock(t_ns) == cdr.encode("rosgraph_msgs/msg/Clock", {"clock": {"sec": sec, "nanosec": nanosec}})


def test_diagnostics_helper_equals_rosbags_bytes():
    ts = typestore()
    data = cdr.encode_diagnostics(2_000_000_003, "grip", 1, "slipping", "ws0", {"mu": "0.3", "dt": "1e-4"})
    value = {
        "header": {"stamp": {"sec": 2, "nanosec": 3}, "frame_id": ""},
        "status": [{"level": 1, "name": "grip", "message": "slipping", "hardware_id": "ws0",
                    "values": [{"key": "mu", "value": "0.3"}, {"key": "dt", "value": "1e-4"}]}],
    }
    t = "diagnostic_msgs/msg/DiagnosticArray"
    assert data == bytes(ts.serialize_cdr(to_rosbags(ts, t, value), t))


def test_canonical_trims_end_padding_and_reencodes_big_endian():
    exact = cdr.encode_uint8(7)
    assert cdr.canonical("std_msgs/msg/UInt8", exact + b"\x55\x00\x00") == exact
    big_endian = b"\x00\x00\x00\x00" + (3).to_bytes(4, "big") + (7).to_bytes(4, "big")
    assert cdr.canonical("rosgraph_msgs/msg/Clock", big_endian) == cdr.encode_clock(3_000_000_007)


@pytest.mark.parametrize("msgtype,data,match", [
    ("std_msgs/msg/Float64", b"\x00\x01\x00\x00\x00", "needed 12"),
    ("std_msgs/msg/Float64", b"\x07\x07\x00\x00" + bytes(8), "encapsulation"),
    ("std_msgs/msg/UInt8", b"\x00\x01", "shorter"),
    ("std_msgs/msg/UInt8", cdr.encode_float64(1.0) + bytes(8), "left over"),
    ("diagnostic_msgs/msg/KeyValue", b"\x00\x01\x00\x00" + (9).to_bytes(4, "little") + b"abc", "ends"),
])
def test_bad_cdr_bytes_raise_cdr_error(msgtype, data, match):
    with pytest.raises(cdr.CdrError, match=match):
        cdr.decode(msgtype, data)


@pytest.mark.parametrize("value,match", [
    ({}, "`data` is missing"), ({"data": 256}, "data"), ({"data": 1, "extra": 2}, "extra"), ({"data": "x"}, "data"),
])
def test_bad_values_raise_cdr_error_naming_the_field(value, match):
    with pytest.raises(cdr.CdrError, match=match):
        cdr.encode("std_msgs/msg/UInt8", value)


def test_rclpy_deserializes_our_bytes():
    pytest.importorskip("rclpy")
    import importlib

    from rclpy.serialization import deserialize_message, serialize_message

    def get_message(msgtype):
        pkg, _, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{pkg}.msg"), name)

    for msgtype, value in sample_values().items():
        cls = get_message(msgtype)
        msg = deserialize_message(cdr.encode(msgtype, value), cls)
        # round trip through rclpy's own serializer and our canonical form: same exact bytes back
        assert cdr.canonical(msgtype, serialize_message(msg)) == cdr.encode(msgtype, value), msgtype
    assert deserialize_message(cdr.encode_uint8(200), get_message("std_msgs/msg/UInt8")).data == 200


JOINT_LAYOUTS = [  # (names, position/velocity/effort lengths): railgrip's (N of each) and the awkward ones
    (["axle_1"], (1, 1, 1)), (["axle_1", "axle_2", "axle_3", "axle_4"], (4, 4, 4)),
    (["a", "bb", "ccc"], (3, 0, 3)), (["axle_1", "x"], (2, 2, 0)), ([], (0, 0, 0)), (["μ-joint"], (1, 0, 0)),
]


def joint_state_value(names, lengths, t_ns=1_234_567_891):
    rng = np.random.default_rng(len(names) + sum(lengths))
    arrays = [rng.normal(size=n).tolist() for n in lengths]
    sec, nanosec = divmod(t_ns, 10**9)
    return arrays, {"header": {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": ""}, "name": list(names),
                    "position": arrays[0], "velocity": arrays[1], "effort": arrays[2]}


@pytest.mark.parametrize("names,lengths", JOINT_LAYOUTS)
def test_joint_state_fast_encoder_equals_the_generic_encoder_and_rosbags(names, lengths):
    ts = typestore()
    arrays, value = joint_state_value(names, lengths)
    fast = cdr.encode_joint_state(1_234_567_891, names, *arrays)
    assert fast == cdr.encode("sensor_msgs/msg/JointState", value)
    assert fast == bytes(ts.serialize_cdr(to_rosbags(ts, "sensor_msgs/msg/JointState", value),
                                          "sensor_msgs/msg/JointState"))
    msg = ts.deserialize_cdr(fast, "sensor_msgs/msg/JointState")
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, list(msg.name)) == (1, 234_567_891, list(names))
    assert [msg.position.tolist(), msg.velocity.tolist(), msg.effort.tolist()] == arrays
    assert cdr.decode_joint_state(fast) == (1_234_567_891, list(names), *arrays)


@needs_ros
@pytest.mark.parametrize("names,lengths", JOINT_LAYOUTS)
def test_joint_state_bytes_agree_with_rclpy_serialization(names, lengths):
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    arrays, _ = joint_state_value(names, lengths)
    msg = JointState(name=list(names), position=arrays[0], velocity=arrays[1], effort=arrays[2])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1, 234_567_891
    theirs = serialize_message(msg)
    ours = cdr.encode_joint_state(1_234_567_891, names, *arrays)
    back = deserialize_message(ours, JointState)
    assert (list(back.name), list(back.position), list(back.velocity), list(back.effort)) == (list(names), *arrays)
    if all(lengths):
        # the layout railgrip writes: rclpy's bytes are ours but for the (uninitialised) alignment padding
        assert len(theirs) == len(ours) and cdr.canonical("sensor_msgs/msg/JointState", theirs) == ours
    else:
        # rclpy sizes its buffer for alignment an empty float64[] never gets: the same message, then spare bytes
        assert len(theirs) >= len(ours)
        assert cdr.canonical("sensor_msgs/msg/JointState", theirs[:len(ours)]) == ours


# --- writer + readers ----------------------------------------------------------------------------------

def test_round_trip_values_counts_and_times(tmp_path):
    path = tmp_path / "run.mcap"
    writer, expected = write_run(path)
    run = read_bag(path)
    assert not run.recovered and run.path == str(path)
    assert writer.message_counts == {t: len(v) for t, v in expected.items()}
    for topic in FLOAT_TOPICS + ["slip_state", CLOCK_TOPIC]:
        series = run[topic]
        assert series.log_time_ns.dtype == np.int64
        np.testing.assert_array_equal(series.log_time_ns, [t for t, _ in expected[topic]])
        np.testing.assert_array_equal(series.t, series.log_time_ns * 1e-9)
        np.testing.assert_array_equal(series.values, [v for _, v in expected[topic]])
    assert run["slip_state"].values.dtype == np.uint8 and run["wheel_speed"].values.dtype == np.float64
    diags = run[DIAGNOSTICS_TOPIC].values
    assert [d["status"][0]["values"][0]["value"] for d in diags] == [str(k) for _, k in expected[DIAGNOSTICS_TOPIC]]
    assert run.metadata["railgrip"] == {"version": "test", "scenario": "unit"}
    assert bag.bag_topics(path) == {t: (ty, len(expected[t])) for t, ty in ALL_TOPICS.items()}


def test_fast_decoding_agrees_with_generic_decoding(tmp_path):
    path = tmp_path / "run.mcap"
    write_run(path, n=50)
    run = read_bag(path)
    generic: dict[str, list] = {}
    for m in iter_messages(path):
        generic.setdefault(m.topic, []).append(cdr.decode(m.msgtype, m.data))
    np.testing.assert_array_equal(run["tangential_force"].values, [d["data"] for d in generic["tangential_force"]])
    np.testing.assert_array_equal(run["slip_state"].values, [d["data"] for d in generic["slip_state"]])
    clock = [d["clock"]["sec"] + d["clock"]["nanosec"] * 1e-9 for d in generic[CLOCK_TOPIC]]
    np.testing.assert_array_equal(run[CLOCK_TOPIC].values, clock)


def test_iter_messages_is_in_log_time_order_with_bytes_unchanged(tmp_path):
    path = tmp_path / "order.mcap"
    payloads = {30: cdr.encode_float64(3.0), 10: cdr.encode_float64(1.0) + b"\x00pad", 20: cdr.encode_float64(2.0)}
    with Ros2BagWriter(path) as w:
        w.add_topic("wheel_speed", "std_msgs/msg/Float64")
        for t, data in payloads.items():
            w.write("wheel_speed", t, data, publish_time_ns=t + 1)
    got = list(iter_messages(path))
    want = [(t, t + 1, payloads[t]) for t in sorted(payloads)]
    assert [(m.log_time_ns, m.publish_time_ns, m.data) for m in got] == want
    assert got[0].msgtype == "std_msgs/msg/Float64" and "reliable" in got[0].qos_profiles


def test_rosbags_reads_the_file_strictly_with_exact_values(tmp_path):
    from rosbags.rosbag2 import Reader

    path = tmp_path / "run.mcap"
    _, expected = write_run(path)
    ts = typestore()
    with Reader(path) as reader:
        assert reader.message_count == count_of(expected)
        assert {c.topic: c.msgcount for c in reader.connections} == {t: len(v) for t, v in expected.items()}
        got: dict[str, list] = {}
        for conn, t_ns, data in reader.messages():
            got.setdefault(conn.topic, []).append((t_ns, ts.deserialize_cdr(data, conn.msgtype)))
    assert [(t, m.data) for t, m in got["wheel_speed"]] == expected["wheel_speed"]
    assert [(t, m.data) for t, m in got["slip_state"]] == expected["slip_state"]
    assert [t for t, m in got[CLOCK_TOPIC]] == [m.clock.sec * 10**9 + m.clock.nanosec for _, m in got[CLOCK_TOPIC]]


def test_rosbags_reads_a_bag_directory_built_from_our_serialized_metadata(tmp_path):
    from rosbags.rosbag2 import Reader

    bagdir = tmp_path / "run"
    bagdir.mkdir()
    _, expected = write_run(bagdir / "run.mcap")
    (_, _, metas) = mcap_summary(bagdir / "run.mcap")
    info = yaml.safe_load(next(m for m in metas if m.name == "rosbag2").metadata["serialized_metadata"])
    (bagdir / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}))
    with Reader(bagdir) as reader:
        assert reader.message_count == count_of(expected)
        assert reader.duration == expected[CLOCK_TOPIC][-1][0] - expected[CLOCK_TOPIC][0][0] + 1
        topics = reader.topics
        assert {t: (i.msgtype, i.msgcount) for t, i in topics.items()} == {
            t: (ALL_TOPICS[t], len(v)) for t, v in expected.items()}
        assert sum(1 for _ in reader.messages()) == count_of(expected)
    assert read_bag(bagdir)["vehicle_speed"].values.size == len(expected["vehicle_speed"])


def test_mcap_ros2_decoders_read_exact_values(tmp_path):
    from mcap_ros2.decoder import DecoderFactory
    from mcap_ros2.reader import read_ros2_messages

    path = tmp_path / "run.mcap"
    _, expected = write_run(path)
    got: dict[str, list] = {}
    for m in read_ros2_messages(str(path)):
        got.setdefault(m.channel.topic, []).append((m.log_time_ns, m.ros_msg))
    assert {t: len(v) for t, v in got.items()} == {t: len(v) for t, v in expected.items() if v}
    assert [(t, m.data) for t, m in got["applied_torque"]] == expected["applied_torque"]
    diag = got[DIAGNOSTICS_TOPIC][0][1]
    assert diag.status[0].name == "grip" and diag.status[0].values[0].key == "k"
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        decoded = reader.iter_decoded_messages(topics=["slip_state"])
        values = [(msg.log_time, ros_msg.data) for _, _, msg, ros_msg in decoded]
    assert values == expected["slip_state"]


def test_file_layout_is_what_rosbag2_mcap_storage_writes(tmp_path):
    path = tmp_path / "run.mcap"
    write_run(path, n=120)
    header, summary, metas = mcap_summary(path)
    assert header.profile == "ros2" and "railgrip" in header.library
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    for schema in summary.schemas.values():
        assert schema.data.decode() == msgdefs.message_definition(schema.name)
    for channel in summary.channels.values():
        msgtype = summary.schemas[channel.schema_id].name
        assert channel.message_encoding == "cdr" and ALL_TOPICS[channel.topic] == msgtype
        assert channel.metadata["topic_type_hash"] == msgdefs.type_hash(msgtype)
        qos = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert qos[0]["reliability"] == "reliable" and qos[0]["durability"] == "volatile"
        assert qos[0]["history"] == "keep_last" and qos[0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    # per-channel sequence numbers and publish_time = log_time
    with open(path, "rb") as f:
        seqs: dict[int, list] = {}
        for _, channel, msg in make_reader(f).iter_messages(log_time_order=False):
            seqs.setdefault(channel.id, []).append(msg.sequence)
            assert msg.publish_time == msg.log_time
    assert all(s == list(range(len(s))) for s in seqs.values())
    rosbag2 = [m for m in metas if m.name == "rosbag2"]
    assert len(rosbag2) == 1 and rosbag2[0].metadata["ROS_DISTRO"] == "jazzy"


def test_rosbag2_metadata_record_is_complete_and_consistent(tmp_path):
    path = tmp_path / "run.mcap"
    _, expected = write_run(path, n=150, start_ns=2_000)
    (_, summary, metas) = mcap_summary(path)
    info = yaml.safe_load(next(m for m in metas if m.name == "rosbag2").metadata["serialized_metadata"])
    assert set(info) == {"version", "storage_identifier", "duration", "starting_time", "message_count",
                         "topics_with_message_count", "compression_format", "compression_mode",
                         "relative_file_paths", "files", "custom_data", "ros_distro"}
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "jazzy"
    assert info["message_count"] == count_of(expected) == summary.statistics.message_count
    assert info["starting_time"] == {"nanoseconds_since_epoch": 2_000}
    assert info["duration"] == {"nanoseconds": 149 * 1_000_000}
    assert info["files"] == [{"path": "run.mcap", "starting_time": {"nanoseconds_since_epoch": 2_000},
                              "duration": {"nanoseconds": 149 * 1_000_000}, "message_count": count_of(expected)}]
    topics = {x["topic_metadata"]["name"]: x for x in info["topics_with_message_count"]}
    assert {t: x["message_count"] for t, x in topics.items()} == {t: len(v) for t, v in expected.items()}
    for t, x in topics.items():
        meta = x["topic_metadata"]
        assert meta["type"] == ALL_TOPICS[t] and meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"] == msgdefs.type_hash(ALL_TOPICS[t])
        assert meta["offered_qos_profiles"][0]["reliability"] == "reliable"


def test_chunks_close_by_size_and_by_wall_time(tmp_path, monkeypatch):
    import railgrip_core.bagio.mcap_writer as mw

    path = tmp_path / "size.mcap"
    write_run(path, n=300, chunk_size=4096)
    assert mcap_summary(path)[1].statistics.chunk_count > 5
    # wall time: a fake monotonic clock, so no sleeping
    now = [1000.0]
    monkeypatch.setattr(mw.time, "monotonic", lambda: now[0])
    w = Ros2BagWriter(tmp_path / "time.mcap", flush_interval_s=0.5)
    w.add_topic("wheel_speed", "std_msgs/msg/Float64")
    w.write("wheel_speed", 1, cdr.encode_float64(1.0))
    snapshot = tmp_path / "snap.mcap"
    shutil.copy(tmp_path / "time.mcap", snapshot)
    with pytest.warns(BagRecoveryWarning):
        assert read_bag(snapshot, require_railgrip=False).topics == {}  # nothing on disk yet
    with pytest.warns(BagRecoveryWarning), pytest.raises(BagError, match="before its first complete chunk"):
        read_bag(snapshot)
    now[0] += 0.6
    w.write("wheel_speed", 2, cdr.encode_float64(2.0))  # past the interval: the chunk closes, on disk
    shutil.copy(tmp_path / "time.mcap", snapshot)
    with pytest.warns(BagRecoveryWarning, match="recovered 2 messages"):
        assert list(read_bag(snapshot)["wheel_speed"].values) == [1.0, 2.0]
    w.finish()


# --- cut files and recovery ----------------------------------------------------------------------------

def test_sigkilled_writer_leaves_every_flushed_message_recoverable(tmp_path):
    path = tmp_path / "killed.mcap"
    script = textwrap.dedent(f"""
        import os, signal
        from railgrip_core.bagio import cdr
        from railgrip_core.bagio.mcap_writer import Ros2BagWriter
        w = Ros2BagWriter({str(path)!r}, chunk_size=2048)
        w.add_topic("wheel_speed", "std_msgs/msg/Float64")
        for k in range(1000):
            w.write("wheel_speed", k * 1000, cdr.encode_float64(k * 0.5))
        w.flush()
        for k in range(1000, 1010):  # in the open chunk when the kill lands: lost
            w.write("wheel_speed", k * 1000, cdr.encode_float64(k * 0.5))
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    repo = str(Path(__file__).resolve().parents[1])  # the child imports this checkout, installed or not
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, cwd=repo)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    with pytest.warns(BagRecoveryWarning, match="recovered 1000 messages"):
        run = read_bag(path)
    assert run.recovered
    np.testing.assert_array_equal(run["wheel_speed"].values, np.arange(1000) * 0.5)


def test_cut_file_at_any_point_recovers_a_prefix_of_complete_chunks(tmp_path):
    path = tmp_path / "full.mcap"
    write_run(path, n=400, chunk_size=8192)
    full = read_bag(path)["wheel_speed"].values
    data = path.read_bytes()
    seen = set()
    for cut in range(200, len(data), max(1, len(data) // 23)):
        cut_path = tmp_path / f"cut{cut}.mcap"
        cut_path.write_bytes(data[:cut])
        with pytest.warns(BagRecoveryWarning, match="was cut"):
            run = read_bag(cut_path, require_railgrip=False)
        assert run.recovered
        values = run.topics["wheel_speed"].values if "wheel_speed" in run.topics else np.array([])
        np.testing.assert_array_equal(values, full[:values.size])
        seen.add(values.size)
    assert len(seen) > 5  # the cuts did land in different chunks


def test_file_cut_in_its_footer_recovers_everything(tmp_path):
    path = tmp_path / "full.mcap"
    _, expected = write_run(path, n=50)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:-3])
    with pytest.warns(BagRecoveryWarning, match=f"recovered {count_of(expected)} messages"):
        assert read_bag(cut).recovered


def test_recover_bag_writes_a_finished_bag_third_party_readers_accept(tmp_path):
    from rosbags.rosbag2 import Reader

    src = tmp_path / "unfinished.mcap"
    w, _ = write_run(src, n=300, chunk_size=4096, finish=False)
    w.flush()
    written = sum(w.message_counts.values())
    cut = tmp_path / "cut.mcap"
    shutil.copy(src, cut)  # the file as a killed process leaves it
    w.finish()
    dst = tmp_path / "recovered.mcap"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # recover_bag itself does not warn; the fixed file does not either
        assert recover_bag(cut, dst) == written
        run = read_bag(dst)
    assert not run.recovered and run.metadata["railgrip"]["scenario"] == "unit"
    np.testing.assert_array_equal(run["wheel_speed"].values, read_bag(src)["wheel_speed"].values)
    with Reader(dst) as reader:
        assert reader.message_count == written
    with pytest.raises(BagError, match="destination"):
        recover_bag(dst, dst)


# --- bad files ----------------------------------------------------------------------------------------

def _first_chunk(data: bytes) -> int:
    """Offset of the body of the first Chunk record (walking the records from the magic)."""
    pos = 8
    while data[pos] != 0x06:
        pos += 9 + int.from_bytes(data[pos + 1:pos + 9], "little")
    return pos + 9


def _flip(data: bytes, pos: int) -> bytes:
    return data[:pos] + bytes([data[pos] ^ 0xFF]) + data[pos + 1:]


@pytest.mark.parametrize("kind,match", [
    ("empty", "empty"), ("text", "not an MCAP"), ("magic_only_cut", "cut"), ("crc", "CRC"),
    ("compressed", "does not decompress"),
    ("garbage", "garbage"), ("huge_length", "corrupt"), ("foreign", "not a railgrip bag"), ("missing", "no such file"),
])
def test_bad_files_raise_bag_error_naming_the_file(tmp_path, kind, match):
    good = tmp_path / "good.mcap"
    write_run(good, n=30)
    data = good.read_bytes()
    path = tmp_path / f"{kind}.mcap"
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "text":
        path.write_text("rosbag2_bagfile_information:\n  version: 9\n")
    elif kind == "magic_only_cut":
        path.write_bytes(data[:5])
    elif kind == "crc":  # the chunk's uncompressed CRC field (after start, end, size)
        path.write_bytes(_flip(data, _first_chunk(data) + 24))
    elif kind == "compressed":  # a byte of the zstd frame (after CRC, "zstd" and the records length)
        path.write_bytes(_flip(data, _first_chunk(data) + 28 + 8 + 8 + 2))
    elif kind == "garbage":
        path.write_bytes(data[:8 + 9 + int.from_bytes(data[9:17], "little")] + b"\x42" * 64 + data[8:])
    elif kind == "huge_length":  # a finished file whose first record claims far too many bytes
        path.write_bytes(data[:9] + (2**40).to_bytes(8, "little") + data[17:])
    elif kind == "foreign":
        with Ros2BagWriter(path) as w:
            w.add_topic("/chatter", "std_msgs/msg/UInt8")
            w.write("/chatter", 1, cdr.encode_uint8(1))
    with pytest.raises(BagError, match=match) as info:
        read_bag(path)
    assert str(path) in str(info.value)
    if kind == "foreign":
        assert read_bag(path, require_railgrip=False)["/chatter"].values.tolist() == [1]


def test_missing_topic_errors_list_the_topics_present(tmp_path):
    path = tmp_path / "run.mcap"
    write_run(path, n=5)
    run = read_bag(path, topics=["wheel_speed", CLOCK_TOPIC])
    assert set(run.topics) == {"wheel_speed", CLOCK_TOPIC}
    with pytest.raises(KeyError, match="wheel_speed"):
        run["no_such_topic"]
    with pytest.raises(BagError, match="no_such_topic"):
        read_bag(path, topics=["no_such_topic"])


# --- writer input checks --------------------------------------------------------------------------------

@pytest.mark.parametrize("call,match", [
    (lambda w: w.write("nope", 1, cdr.encode_float64(1.0)), "nope"),
    (lambda w: w.write("wheel_speed", 1, [1, 2]), "bytes"),
    (lambda w: w.write("wheel_speed", -5, cdr.encode_float64(1.0)), "-5"),
    (lambda w: w.write("wheel_speed", 1.5, cdr.encode_float64(1.0)), "1.5"),
    (lambda w: w.write("wheel_speed", True, cdr.encode_float64(1.0)), "True"),
    (lambda w: w.write("wheel_speed", 1, cdr.encode_float64(1.0), publish_time_ns=-1), "publish_time_ns"),
    (lambda w: w.add_topic("wheel_speed", "std_msgs/msg/UInt8"), "already added"),
    (lambda w: w.add_topic("x", "nope_msgs/msg/Nope"), "nope_msgs"),
    (lambda w: w.add_metadata("rosbag2", {}), "rosbag2"),
    (lambda w: w.add_metadata("railgrip", {"k": 1}), "str"),
])
def test_writer_rejects_bad_input_and_stays_usable(tmp_path, call, match):
    path = tmp_path / "w.mcap"
    w = Ros2BagWriter(path)
    w.add_topic("wheel_speed", "std_msgs/msg/Float64")
    w.add_topic("wheel_speed", "std_msgs/msg/Float64")  # idempotent
    with pytest.raises(RailgripError, match=match):
        call(w)
    w.write("wheel_speed", np.int64(7), cdr.encode_float64(7.0))
    w.finish()
    w.finish()  # idempotent
    with pytest.raises(BagWriteError, match="finished"):
        w.write("wheel_speed", 8, cdr.encode_float64(8.0))
    assert read_bag(path)["wheel_speed"].values.tolist() == [7.0]
    assert w.message_counts == {"wheel_speed": 1}


def test_finish_requested_during_a_write_happens_right_after_it(tmp_path):
    # what a signal handler calling finish() in the middle of write() sees
    path = tmp_path / "sig.mcap"
    w = Ros2BagWriter(path)
    w.add_topic("wheel_speed", "std_msgs/msg/Float64")
    original = w._file.add

    def add_message_then_signal(*args, **kwargs):
        original(*args, **kwargs)
        w.finish()  # re-entrant call, as from a handler

    w._file.add = add_message_then_signal
    w.write("wheel_speed", 1, cdr.encode_float64(1.0))
    assert w._finished
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_bag(path)["wheel_speed"].values.tolist() == [1.0]
