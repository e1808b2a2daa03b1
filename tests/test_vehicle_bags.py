"""The vehicle bag layout without the live node (issue 7).

`VehicleSamples` are built by hand with a known onset per axle, written with `write_vehicle_samples`, read back
by our reader, by `rosbags` and by `mcap_ros2`, judged by the toolkit's per-axle assertions (which must pass
where the construction says and fail, naming the axle, where it does not) and reported by `railgrip inspect`.
And the legacy layout is untouched: the same messages in the same order, the reference bags read as one axle.
"""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO
from railgrip_core.bagio import cdr
from railgrip_core import testing
from railgrip_core.runs.events import slip_onset, vibration_intervals
from railgrip_core.bagio.bag import JointStates, bag_topics, iter_messages, read_bag
from railgrip_core.runs.batch import run_to_bag
from railgrip_core.bagio.mcap_writer import Ros2BagWriter
from railgrip_core.model.params import load_params_file as load_params
from railgrip_core.bagio.recording import (PROVENANCE, open_topics, open_vehicle_topics, provenance, qualified,
                                     write_samples, write_vehicle_samples)
from railgrip_core.runs.scenario import load_scenario
from railgrip_core.model.solver import Samples
from railgrip_core.testing import (assert_no_slip, assert_slips_before, assert_vibration_onset,
                                   assert_vibrations_end, load_run)
from railgrip_core.bagio.topics import (ALL_TOPICS, STATE_TOPICS, axle_topic, find_vehicles, joint_names,
                                  measured_wheel_speed_topic, vehicle_topics)
from railgrip_core.model.vehicle_samples import VehicleSamples

PERIOD_NS = 1_000_000  # 1 kHz publish
N_PERIODS = 3000
# first slipping period (index) of each axle; None: it adheres throughout.  Axle 1 slips twice, far apart.
ONSETS = {1: 1500, 2: 1800, 3: 2400, 4: None}
BURST = 200  # periods of stick-slip from the onset, a slip every 4th period
SECOND_BURST = 2700  # axle 1 again, 0.8 s after its first interval ended: a second vibration interval
VEHICLE = {"vehicle": {"mass": 172000.0, "axles": [{"position": p} for p in (0.0, 2.5, 68.0, 70.5)]},
           "track": [{"from": 1.0, "to": 2.0, "preset": "wet"}], "drive": {"time_constant": 0.02},
           "sensors": {"pulses_per_rev": 100, "seed": 1}}


def synthetic(onsets=ONSETS, n: int = N_PERIODS) -> VehicleSamples:
    """Samples whose every value says which axle and which field it belongs to (a swap would show)."""
    n_axles = len(onsets)
    i = np.arange(n)[:, None]
    k = np.arange(1, n_axles + 1)[None, :]
    slipped = np.zeros((n, n_axles), dtype=np.uint8)
    for axle, start in onsets.items():
        if start is not None:
            slipped[start:start + BURST:4, axle - 1] = 1
    if onsets.get(1) is not None:
        slipped[SECOND_BURST:SECOND_BURST + 40:4, 0] = 1
    wheel_speed = 10.0 + k + 1e-3 * i
    force = 1e4 + 1e3 * k + 500.0 * np.sin(0.01 * i + k)
    adhesion = np.where((i > 1000 + 100 * k) & (i < 2600), 1.2e4, 2.16e4) + k  # a patch met axle by axle
    return VehicleSamples(
        time_ns=(np.arange(1, n + 1) * PERIOD_NS).astype(np.int64),
        vehicle_speed=1.0 + 1e-3 * np.arange(n), vehicle_position=1e-3 * np.arange(n) ** 1.01,
        wheel_speed=wheel_speed, wheel_angle=np.cumsum(wheel_speed, axis=0) * 1e-3, tangential_force=force,
        adhesion_force=adhesion, slip_velocity=slipped * 0.01 * k, slipped=slipped,
        applied_torque=0.84 * force + 0.5, demand=0.84 * force + 1.0 + k,
        measured_wheel_speed=np.round(wheel_speed * 16) / 16, measured_vehicle_speed=1.01 + 1e-3 * np.arange(n))


def onset_s(index: int) -> float:
    """The end of period `index` [s], as the bag stamps it."""
    return (index + 1) * PERIOD_NS * 1e-9


def write_vehicle_bag(path, samples: VehicleSamples, namespace: str = "/", meta: bool = True):
    params = load_params(REPO / "config" / "emu_bo2222bo.yaml")
    with Ros2BagWriter(path) as writer:
        open_vehicle_topics(writer, samples.n_axles, namespace)
        if meta:
            writer.add_metadata(PROVENANCE, provenance(
                params, physics_rate=10000.0, publish_rate=1000.0, source="test",
                vehicle={"n_axles": samples.n_axles, **VEHICLE}))
        write_vehicle_samples(writer, samples, namespace)
    return path


@pytest.fixture(scope="module")
def samples() -> VehicleSamples:
    return synthetic()


@pytest.fixture(scope="module")
def bag_path(samples, tmp_path_factory) -> Path:
    return write_vehicle_bag(tmp_path_factory.mktemp("vehicle") / "vehicle.mcap", samples)


@pytest.fixture(scope="module")
def run(bag_path) -> testing.Run:
    return load_run(bag_path)


# --- topic names -----------------------------------------------------------------------------------

def test_axle_topics_follow_the_prefix_rule_and_one_axle_keeps_todays_names():
    assert axle_topic("wheel_speed", 3, 4) == "axle_3/wheel_speed"
    assert axle_topic("wheel_speed", 1, 1) == "wheel_speed"
    assert measured_wheel_speed_topic(2, 4) == "sensors/axle_2/wheel_speed"
    assert measured_wheel_speed_topic(1, 1) == "sensors/wheel_speed"
    assert joint_names(3) == ["axle_1", "axle_2", "axle_3"]
    one = vehicle_topics(1)
    for name, (msgtype, _) in STATE_TOPICS.items():  # today's six state topics, same names and types
        assert one[name] == msgtype
    assert one["torque_cmd"] == ALL_TOPICS["torque_cmd"] and one["/clock"] == ALL_TOPICS["/clock"]
    four = vehicle_topics(4)
    assert not set(STATE_TOPICS) - {"vehicle_speed"} & set(four)  # no unprefixed axle topic for N > 1
    assert four["axle_4/slip_state"] == "std_msgs/msg/UInt8" and four["joint_states"] == "sensor_msgs/msg/JointState"
    assert "traction_demand" not in four and vehicle_topics(2, with_traction_demand=True)["traction_demand"]
    assert not any(t.endswith("torque_cmd") for t in vehicle_topics(4, with_commands=False))
    for bad in ((0, 4), (5, 4), (1, 0), (1.0, 2)):
        with pytest.raises(ValueError, match="must be an int"):
            axle_topic("wheel_speed", *bad)


def test_find_vehicles_anchors_on_vehicle_position_and_counts_axles():
    assert find_vehicles(ALL_TOPICS) == {}  # the legacy layout has none
    assert find_vehicles({qualified(t): ty for t, ty in vehicle_topics(4).items()}) == {"": 4}
    assert find_vehicles(vehicle_topics(1)) == {"": 1}
    two = {qualified(t, ns): ty for ns in ("/a", "/b") for t, ty in vehicle_topics(3 if ns == "/a" else 2).items()}
    assert find_vehicles(two) == {"a": 3, "b": 2}


# --- writing and reading -------------------------------------------------------------------------------

def test_every_period_writes_the_layout_in_a_fixed_order_stamped_with_its_end(bag_path, samples):
    messages = list(iter_messages(bag_path))  # log-time order, file order among equal times
    per_period = len(vehicle_topics(4, with_commands=False))
    assert len(messages) == per_period * N_PERIODS
    order = [qualified(t) for t in vehicle_topics(4, with_commands=False)]
    for period in (0, 1234, N_PERIODS - 1):
        block = messages[period * per_period:(period + 1) * per_period]
        assert [m.topic for m in block] == order
        assert {m.log_time_ns for m in block} == {int(samples.time_ns[period])}
    counts = {t: n for t, (_, n) in bag_topics(bag_path).items()}
    assert counts["/axle_2/torque_cmd"] == 0 and counts["/axle_2/wheel_speed"] == N_PERIODS


def test_load_run_gives_each_axle_its_own_columns_bit_for_bit(run, samples):
    assert run.layout == "vehicle" and run.n_axles == 4 and len(run) == N_PERIODS
    np.testing.assert_array_equal(run.time_ns, samples.time_ns)
    for k in range(1, 5):
        a = run.axle(k)
        col = k - 1
        assert a.k == k
        for field in ("wheel_speed", "tangential_force", "slip_velocity", "applied_torque", "adhesion_force",
                      "measured_wheel_speed", "wheel_angle"):
            np.testing.assert_array_equal(getattr(a, field), getattr(samples, field)[:, col], err_msg=field)
        np.testing.assert_array_equal(a.slipped, samples.slipped[:, col])
        assert a.slip_state.dtype == np.uint8 and a.slipped is a.slip_state
    for field in ("vehicle_speed", "vehicle_position", "measured_vehicle_speed"):
        np.testing.assert_array_equal(getattr(run, field), getattr(samples, field), err_msg=field)
    np.testing.assert_array_equal(run.tangential_force, samples.tangential_force)  # (n, N) like VehicleSamples
    assert run.provenance["layout"] == "vehicle" and run.provenance["track"] == VEHICLE["track"]
    assert run.provenance["n_axles"] == 4 and run.provenance["sensors"] == VEHICLE["sensors"]
    with pytest.raises(ValueError, match=r"must be an axle number in 1\.\.4"):
        run.axle(5)
    with pytest.raises(ValueError, match="Samples holds one axle"):
        run.samples()


def test_joint_states_decode_to_arrays_equal_to_the_generic_decoder(bag_path, samples):
    js = read_bag(bag_path)["joint_states"].values
    assert isinstance(js, JointStates) and js.name == ("axle_1", "axle_2", "axle_3", "axle_4")
    np.testing.assert_array_equal(js.stamp_ns, samples.time_ns)  # header.stamp = sim time of the period end
    np.testing.assert_array_equal(js.position, samples.wheel_angle)
    np.testing.assert_array_equal(js.velocity, samples.wheel_speed)
    np.testing.assert_array_equal(js.effort, samples.applied_torque)
    generic = [cdr.decode_joint_state(m.data) for m in iter_messages(bag_path) if m.topic == "/joint_states"]
    assert [g[0] for g in generic] == js.stamp_ns.tolist()
    np.testing.assert_array_equal([g[2] for g in generic], js.position)
    np.testing.assert_array_equal([g[4] for g in generic], js.effort)
    assert js.joint("axle_3") == 2


def test_joint_states_of_changing_joints_fall_back_to_message_dicts(tmp_path):
    path = tmp_path / "mixed.mcap"
    with Ros2BagWriter(path) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        w.write("/joint_states", 1, cdr.encode_joint_state(1, ["a"], [1.0], [2.0], [3.0]))
        w.write("/joint_states", 2, cdr.encode_joint_state(2, ["a", "b"], [1.0, 4.0], [], []))
    values = read_bag(path, require_railgrip=False)["joint_states"].values
    assert isinstance(values, list) and values[1]["name"] == ["a", "b"] and values[1]["velocity"] == []


def test_rosbags_reads_the_vehicle_bag_strictly(bag_path, samples):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    got: dict[str, list] = {}
    with Reader(bag_path) as reader:
        for conn, t_ns, data in reader.messages():
            got.setdefault(conn.topic, []).append((t_ns, ts.deserialize_cdr(data, conn.msgtype)))
    assert [m.data for _, m in got["/axle_3/tangential_force"]] == samples.tangential_force[:, 2].tolist()
    assert [m.data for _, m in got["/axle_2/slip_state"]] == samples.slipped[:, 1].tolist()
    assert [m.data for _, m in got["/sensors/axle_4/wheel_speed"]] == samples.measured_wheel_speed[:, 3].tolist()
    joints = got["/joint_states"]
    assert all(list(m.name) == joint_names(4) for _, m in joints)
    assert [t for t, _ in joints] == [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in joints]
    np.testing.assert_array_equal(np.array([m.position for _, m in joints]), samples.wheel_angle)
    np.testing.assert_array_equal(np.array([m.velocity for _, m in joints]), samples.wheel_speed)


def test_mcap_ros2_decodes_the_vehicle_bag(bag_path, samples):
    from mcap_ros2.reader import read_ros2_messages

    got: dict[str, list] = {}
    for m in read_ros2_messages(str(bag_path), topics=["/joint_states", "/axle_1/adhesion_force",
                                                       "/vehicle_position"]):
        got.setdefault(m.channel.topic, []).append(m.ros_msg)
    assert [m.data for m in got["/axle_1/adhesion_force"]] == samples.adhesion_force[:, 0].tolist()
    assert [m.data for m in got["/vehicle_position"]] == samples.vehicle_position.tolist()
    np.testing.assert_array_equal(np.array([m.effort for m in got["/joint_states"]]), samples.applied_torque)
    assert list(got["/joint_states"][0].name) == joint_names(4)


def test_bad_vehicle_samples_are_named(tmp_path, samples):
    bad = VehicleSamples(**{**{f: getattr(samples, f) for f in VehicleSamples.__dataclass_fields__},
                            "adhesion_force": samples.adhesion_force[:, :3]})
    with Ros2BagWriter(tmp_path / "bad.mcap") as w:
        open_vehicle_topics(w, 4)
        with pytest.raises(ValueError, match=r"`adhesion_force` must have shape \(3000, 4\), got \(3000, 3\)"):
            write_vehicle_samples(w, bad)
    params = load_params(REPO / "config" / "emu_bo2222bo.yaml")
    with pytest.raises(ValueError, match="unknown key 'vehicles'"):
        provenance(params, physics_rate=1e4, publish_rate=1e3, source="t", vehicle={"vehicles": []})


def test_several_vehicles_in_one_bag_are_chosen_by_namespace(tmp_path):
    path = tmp_path / "two.mcap"
    a, b = synthetic(), synthetic({1: None, 2: 100})
    with Ros2BagWriter(path) as writer:
        open_vehicle_topics(writer, 4, "/a")
        open_vehicle_topics(writer, 2, "/b")
        write_vehicle_samples(writer, a, "/a")
        write_vehicle_samples(writer, b, "/b")
    with pytest.raises(testing.BagError, match=r"holds several vehicles \['/a', '/b'\]"):
        load_run(path)
    run_b = load_run(path, namespace="/b")
    assert run_b.n_axles == 2 and run_b.namespace == "/b" and testing.onset_time(run_b) == onset_s(100)
    assert load_run(path, namespace="a").n_axles == 4


def test_a_cut_vehicle_bag_is_read_up_to_its_last_complete_chunk(tmp_path, samples):
    path = tmp_path / "full.mcap"
    with Ros2BagWriter(path, chunk_size=64 * 1024) as writer:  # many chunks: a cut keeps most of them
        open_vehicle_topics(writer, 4)
        write_vehicle_samples(writer, samples)
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.warns(testing.BagRecoveryWarning, match=r"cut\.mcap: file was cut"):
        run = load_run(cut)
    n = len(run)
    assert run.recovered and 0 < n < N_PERIODS
    np.testing.assert_array_equal(run.time_ns, samples.time_ns[:n])  # a prefix, every axle on the same periods
    np.testing.assert_array_equal(run.axle(4).tangential_force, samples.tangential_force[:n, 3])
    np.testing.assert_array_equal(run.axle(2).wheel_angle, samples.wheel_angle[:n, 1])


def test_a_vehicle_bag_lacking_an_axle_topic_is_named(tmp_path, samples):
    path = write_vehicle_bag(tmp_path / "full.mcap", samples, meta=False)
    partial = tmp_path / "partial.mcap"
    with Ros2BagWriter(partial) as w:
        for m in iter_messages(path):
            if m.topic != "/axle_3/tangential_force":
                w.add_topic(m.topic, m.msgtype)
                w.write(m.topic, m.log_time_ns, m.data)
    with pytest.raises(testing.BagError, match=r"partial\.mcap: vehicle run \(4 axles\) lacks state topics "
                                               r"\['axle_3/tangential_force'\]"):
        load_run(partial)
    only = tmp_path / "only.mcap"  # the vehicle-level topics alone are still a railgrip bag to the reader
    with Ros2BagWriter(only) as w:
        for m in iter_messages(path):
            if m.topic in ("/vehicle_position", "/joint_states"):
                w.add_topic(m.topic, m.msgtype)
                w.write(m.topic, m.log_time_ns, m.data)
    assert set(read_bag(only).topics) == {"/vehicle_position", "/joint_states"}


# --- the toolkit per axle ------------------------------------------------------------------------------

def test_per_axle_helpers_find_the_constructed_onsets_and_intervals(run, samples):
    for k, start in ONSETS.items():
        expected = None if start is None else onset_s(start)
        assert testing.onset_time(run, axle=k) == expected
        col = k - 1
        mine = vibration_intervals(samples.t, samples.slipped[:, col], samples.tangential_force[:, col])
        assert testing.vibration_intervals(run, axle=k) == mine
    assert len(testing.vibration_intervals(run, axle=1)) == 2 and testing.vibration_intervals(run, axle=4) == []
    assert testing.vibrations_end(run, axle=2) == onset_s(ONSETS[2] + BURST - 4)
    assert testing.onset_time(run) == onset_s(ONSETS[1]) and testing.first_slipping_axle(run) == 1
    found = testing.onset(run, axle=3)
    ref = slip_onset(samples.t, samples.slipped[:, 2], samples.applied_torque[:, 2], samples.tangential_force[:, 2])
    assert (found.time, found.torque, found.force) == (ref.time, ref.torque, ref.force)
    with pytest.raises(ValueError, match=r"vehicle\.mcap is a vehicle of 4 axles: vibration_intervals needs axle=k"):
        testing.vibration_intervals(run)


def test_per_axle_assertions_pass_where_the_construction_puts_the_events(run):
    for k in (1, 2, 3):
        t = onset_s(ONSETS[k])
        assert assert_vibration_onset(run, between=(t - 1e-3, t), axle=k).time == t
    assert assert_vibration_onset(run, between=(1.5, 1.502)).time == onset_s(ONSETS[1])  # any axle: the first
    assert_no_slip(run, axle=4)
    assert assert_slips_before(run, first=1, then=2) == (onset_s(ONSETS[1]), onset_s(ONSETS[2]))
    assert_slips_before(run, first=2, then=3)
    assert assert_slips_before(run, first=3, then=4) == (onset_s(ONSETS[3]), None)  # axle 4 never slips
    end = onset_s(ONSETS[3] + BURST - 4)
    assert assert_vibrations_end(run, between=(end, end), axle=3) == end


def test_a_wrong_onset_fails_naming_the_axle_and_what_every_axle_did(run):
    with pytest.raises(AssertionError, match=re.escape(
            "vehicle.mcap: expected vibration onset on axle 2 in [2, 2.1] s, found axle 2's onset at 1.801 s")) as e:
        assert_vibration_onset(run, between=(2.0, 2.1), axle=2)
    assert "per axle: axle 1: onset at 1.501 s" in str(e.value) and "axle 4: no slip" in str(e.value)
    with pytest.raises(AssertionError, match=re.escape(
            "expected vibration onset on any of 4 axles (the first slip) in [1.8, 1.9] s, found axle 1's onset "
            "at 1.501 s")):
        assert_vibration_onset(run, between=(1.8, 1.9))
    # the peak force against the T0 *under axle 4 then* (a vehicle records it per axle)
    a4 = run.axle(4)
    k = int(np.argmax(np.abs(a4.tangential_force)))
    ratio = abs(a4.tangential_force[k]) / a4.adhesion_force[k]
    with pytest.raises(AssertionError, match=re.escape(
            f"expected vibration onset on axle 4 in [1, 3] s, found no slip at all on axle 4; peak |T| was "
            f"{abs(a4.tangential_force[k]):.0f} N = {ratio:.2f} T0 at {a4.t[k]:.3f} s")):
        assert_vibration_onset(run, between=(1.0, 3.0), axle=4)


def test_no_slip_fails_listing_every_axle(run):
    with pytest.raises(AssertionError) as e:
        assert_no_slip(run)
    text = str(e.value)
    assert text.startswith("vehicle.mcap: expected no slip on any of 4 axles, found axle 1: onset at 1.501 s")
    assert "axle 1: onset at 1.501 s" in text and "in 2 vibration intervals" in text
    assert "axle 3: onset at 2.401 s" in text and text.endswith("axle 4: no slip")
    with pytest.raises(AssertionError, match=r"expected no slip on axle 3, found onset at 2\.401 s .* 50 slipping "
                                             r"periods in 1 vibration interval"):
        assert_no_slip(run, axle=3)


def test_slips_before_fails_when_the_order_is_wrong_or_the_first_never_slips(run, tmp_path):
    with pytest.raises(AssertionError, match=re.escape(
            "expected axle 3 to slip before axle 1, found axle 1 slipped first: axle 1 at 1.501 s, "
            "axle 3 at 2.401 s")):
        assert_slips_before(run, first=3, then=1)
    with pytest.raises(AssertionError, match=r"expected axle 4 to slip before axle 2, found axle 4 never slipped "
                                             r"\(peak \|T\|"):
        assert_slips_before(run, first=4, then=2)
    with pytest.raises(ValueError, match="different axles"):
        assert_slips_before(run, first=2, then=2)
    same = load_run(write_vehicle_bag(tmp_path / "same.mcap", synthetic({1: 700, 2: 700}, n=1000)))
    with pytest.raises(AssertionError, match="found axle 2 slipped in the same period: axle 2 at 0.701 s"):
        assert_slips_before(same, first=1, then=2)


def test_a_one_axle_vehicle_keeps_todays_names_and_reads_like_a_legacy_run(tmp_path):
    samples = synthetic({1: 400}, n=1000)
    path = write_vehicle_bag(tmp_path / "one.mcap", samples)
    topics = set(read_bag(path).topics)
    assert {f"/{t}" for t in STATE_TOPICS} <= topics and not any("axle_" in t for t in topics)
    run = load_run(path)
    assert run.layout == "vehicle" and run.n_axles == 1 and run.wheel_speed.shape == (1000,)
    np.testing.assert_array_equal(run.axle(1).adhesion_force, samples.adhesion_force[:, 0])
    assert assert_vibration_onset(run, between=(0.4, 0.402)).time == onset_s(400)
    with pytest.raises(AssertionError, match=re.escape("one.mcap: expected no slip, found onset at 0.401 s")):
        assert_no_slip(run)
    # a hand-built bag carries no vehicle provenance: re-simulation says what it lacks instead of guessing
    with pytest.raises(testing.BagError, match="vehicle provenance"):
        testing.resimulate(run)


# --- legacy bags: untouched -----------------------------------------------------------------------------

class CapturingWriter:
    """Stands in for Ros2BagWriter: what is declared and written, in order."""

    def __init__(self):
        self.topics, self.messages = [], []

    def add_topic(self, topic, msgtype):
        self.topics.append((topic, msgtype))

    def write(self, topic, t_ns, data):
        self.messages.append((topic, t_ns, bytes(data)))


def test_legacy_layout_writes_exactly_the_messages_it_always_wrote():
    n = 50
    rng = np.random.default_rng(7)
    s = Samples(np.arange(1, n + 1, dtype=np.int64) * PERIOD_NS, *rng.normal(size=(5, n)),
                (rng.random(n) < 0.3).astype(np.uint8))
    w = CapturingWriter()
    open_topics(w)
    write_samples(w, s)
    assert w.topics == [(qualified(t), ty) for t, ty in ALL_TOPICS.items() if t != "/diagnostics"]
    f64 = struct.Struct("<d").pack
    expected = []  # the legacy layout, spelt out independently: six state topics then /clock, per period
    for k in range(n):
        t = int(s.time_ns[k])
        expected += [("/wheel_speed", t, b"\0\1\0\0" + f64(s.wheel_speed[k])),
                     ("/vehicle_speed", t, b"\0\1\0\0" + f64(s.vehicle_speed[k])),
                     ("/tangential_force", t, b"\0\1\0\0" + f64(s.tangential_force[k])),
                     ("/slip_velocity", t, b"\0\1\0\0" + f64(s.slip_velocity[k])),
                     ("/slip_state", t, b"\0\1\0\0" + bytes([int(s.slipped[k])])),
                     ("/applied_torque", t, b"\0\1\0\0" + f64(s.applied_torque[k])),
                     ("/clock", t, b"\0\1\0\0" + struct.pack("<iI", *divmod(t, 10**9)))]
    assert w.messages == expected
    params = load_params(REPO / "config" / "emu_bo2222bo.yaml")
    record = provenance(params, physics_rate=1e4, publish_rate=1e3, source="t")
    assert set(record) == {"railgrip_version", "source", "params", "physics_rate", "publish_rate", "python"}


@pytest.mark.parametrize("name", ["paper_emu", "below_threshold", "braking", "wet_rail"])
def test_reference_bags_are_one_axle_legacy_runs(name):
    path = REPO / "bags" / f"{name}.mcap"
    if not path.exists():
        pytest.skip(f"bags/{name}.mcap is not there")
    run = load_run(path)
    assert run.layout == "legacy" and run.n_axles == 1 and run.vehicle_position is None
    a = run.axle(1)
    for field in ("wheel_speed", "tangential_force", "slip_velocity", "slip_state", "applied_torque"):
        assert getattr(a, field) is getattr(run, field)
    assert a.measured_wheel_speed is run.wheel_speed and run.measured_vehicle_speed is run.vehicle_speed
    assert testing.onset_time(run, axle=1) == testing.onset_time(run)
    assert testing.vibration_intervals(run, axle=1) == testing.vibration_intervals(run)
    # T0 from the recorded parameters, changed where the node recorded a change (the wet patch)
    t0 = np.full(len(run), run.params.adhesion_force)
    for t_ns, values in testing.parameter_changes(run):
        t0[run.time_ns > t_ns] = values.get("adhesion_force", np.nan)
    np.testing.assert_array_equal(a.adhesion_force, t0)


def test_a_legacy_wet_patch_run_gives_t0_per_period(tmp_path):
    scenario_file = tmp_path / "short.yaml"
    scenario_file.write_text(f"parameters: {REPO / 'config' / 'emu_bo2222bo.yaml'}\nduration: 0.2\n"
                             "torque: [[0.0, 0.0], [0.2, 5000.0]]\n")
    path = tmp_path / "legacy.mcap"
    run_to_bag(load_scenario(scenario_file), path)
    base = load_run(path)
    assert base.axle(1).adhesion_force.tolist() == [base.params.adhesion_force] * len(base)
    with Ros2BagWriter(tmp_path / "wet.mcap") as w:  # the same run, with a change recorded at 0.1 s
        for topic, msgtype in {m.topic: m.msgtype for m in iter_messages(path)}.items():
            w.add_topic(topic, msgtype)
        w.add_metadata(PROVENANCE, base.metadata[PROVENANCE])
        w.add_metadata(f"{PROVENANCE}.set_parameters@100000000", {"adhesion_force": "12000.0"})
        for m in iter_messages(path):
            w.write(m.topic, m.log_time_ns, m.data)
    t0 = load_run(tmp_path / "wet.mcap").axle(1).adhesion_force
    assert np.all(t0[base.time_ns <= 100_000_000] == base.params.adhesion_force)
    assert np.all(t0[base.time_ns > 100_000_000] == 12000.0)


# --- inspect ---------------------------------------------------------------------------------------------

def test_inspect_reports_every_axle_as_text_and_json(railgrip, bag_path, tmp_path):
    r = railgrip("inspect", bag_path, "--json")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert "onset" not in rep and "vibration_intervals" not in rep  # the legacy block is per axle now
    (vehicle,) = rep["vehicles"]
    assert vehicle["n_axles"] == 4 and vehicle["namespace"] == "/"
    assert vehicle["onset"]["axle"] == 1 and vehicle["onset"]["time_s"] == onset_s(ONSETS[1])
    for k, start in ONSETS.items():
        axle = vehicle["axles"][k - 1]
        assert axle["axle"] == k
        if start is None:
            assert axle["onset"] is None and axle["vibration_intervals"] == [] and axle["slip_events"] == 0
        else:
            assert axle["onset"]["time_s"] == onset_s(start)
            assert axle["vibration_intervals"][0]["start_s"] == onset_s(start)
    assert len(vehicle["axles"][0]["vibration_intervals"]) == 2 and vehicle["axles"][0]["slip_events"] == 60
    assert rep["provenance"]["track"] == VEHICLE["track"]
    png = tmp_path / "vehicle.png"
    r = railgrip("inspect", bag_path, "--plot", png)
    assert r.returncode == 0, r.stderr
    assert "vehicle: 4 axles" in r.stdout and "first slip: axle 1 at t = 1.501 s" in r.stdout
    assert "axle 2: onset of friction slip: t = 1.801 s" in r.stdout
    assert "axle 4: onset: none, the contact adhered throughout; 0 slip events" in r.stdout
    assert '  track: [{"from": 1.0, "preset": "wet", "to": 2.0}]' in r.stdout
    assert png.stat().st_size > 10_000
