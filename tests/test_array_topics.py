"""The all-axle array topics without ROS: their names and rows, their exact CDR, a period's arrays against its
per-axle messages, and a bag written without the per-axle topics, loaded, inspected and re-simulated."""

from __future__ import annotations

import struct

import numpy as np
import pytest
import yaml

from conftest import REPO
from railgrip_core.bagio import cdr, msgdefs
from railgrip_core.runs.batch import vehicle_provenance
from railgrip_core.model.command_rule import array_refusal
from railgrip_core.bagio.mcap_writer import Ros2BagWriter
from railgrip_core.bagio.recording import (PROVENANCE, open_vehicle_topics, provenance, vehicle_sample_payloads,
                                    vehicle_sample_topics, write_vehicle_samples)
from railgrip_core.runs.run import load_run
from railgrip_core.runs.scenario import scenario_from_doc, simulate_vehicle
from railgrip_core.testing import assert_matches_resimulation
from railgrip_core.bagio.topics import (ALL_AXLES, AXLE_TOPICS, COMMANDS_TOPIC, FLOAT64_ARRAY_TYPE, UINT8_ARRAY_TYPE,
                                  find_vehicles, vehicle_outputs, vehicle_topics)
from railgrip_core.analysis.report import report

WET = REPO / "config" / "scenarios" / "emu_full_wet_patch.yaml"
ARRAY_TYPES = ["std_msgs/msg/Float64MultiArray", "std_msgs/msg/UInt8MultiArray", "std_msgs/msg/MultiArrayLayout",
               "std_msgs/msg/MultiArrayDimension"]
FIELDS = ("wheel_speed", "tangential_force", "slip_velocity", "slip_state", "applied_torque", "adhesion_force",
          "measured_wheel_speed", "wheel_angle")


@pytest.fixture(scope="module")
def samples():
    """The first 0.3 s of the four-axle EMU of emu_full_wet_patch.yaml, with noisy tooth-wheel sensors."""
    doc = yaml.safe_load(WET.read_text())
    doc["duration"] = 0.3
    doc["sensors"] = {"pulses_per_rev": 100, "speed_noise": 0.01, "seed": 3}
    scenario = scenario_from_doc(doc, WET.parent, str(WET))
    return scenario, simulate_vehicle(scenario)[0]


def _bag(path, scenario, samples, per_axle: bool, arrays: bool):
    with Ros2BagWriter(path) as writer:
        open_vehicle_topics(writer, samples.n_axles, per_axle=per_axle, arrays=arrays)
        writer.add_metadata(PROVENANCE, provenance(
            scenario.params, physics_rate=scenario.physics_rate, publish_rate=scenario.publish_rate,
            source="railgrip simulate", scenario=scenario.raw, vehicle=vehicle_provenance(scenario),
            extra={"initial_state": scenario.initial_state._asdict()}))
        write_vehicle_samples(writer, samples, per_axle=per_axle, arrays=arrays)
    return path


def test_the_array_rows_are_the_axle_topics_under_axles_and_the_tooth_wheels():
    rows = vehicle_outputs(4, per_axle=False, arrays=True)
    arrays = [(topic, msgtype, field) for topic, msgtype, field, axle in rows if axle == ALL_AXLES]
    assert arrays == [("axles/" + name, UINT8_ARRAY_TYPE if name == "slip_state" else FLOAT64_ARRAY_TYPE, field)
                      for name, (_, field) in AXLE_TOPICS.items()] + \
        [("sensors/axles/wheel_speed", FLOAT64_ARRAY_TYPE, "measured_wheel_speed")]
    assert not any(topic.startswith("axle_") or "/axle_" in topic for topic, *_ in rows)
    both = vehicle_outputs(4, per_axle=True, arrays=True)
    assert set(vehicle_outputs(4)) | set(rows) == set(both)  # the default rows, unchanged, plus the arrays
    assert vehicle_outputs(4) == vehicle_outputs(4, True, False)
    with pytest.raises(ValueError, match="per_axle.*arrays"):
        vehicle_outputs(2, per_axle=False, arrays=False)
    assert COMMANDS_TOPIC not in vehicle_topics(2) and vehicle_topics(2, with_array_commands=True)[COMMANDS_TOPIC] \
        == FLOAT64_ARRAY_TYPE
    assert find_vehicles({f"/{t}": ty for t, ty in vehicle_topics(3, per_axle=False, arrays=True).items()}) == {"": 0}


@pytest.mark.parametrize("values", [[], [1.5], [0.0, -0.0, 1e-310, -2.5e300], [np.nan, np.inf, -np.inf, 7.0]])
def test_float64_array_bytes_are_the_generic_encoders_and_decode_back_bit_for_bit(values):
    data = cdr.encode_float64_array(np.array(values, dtype=float))
    assert data == cdr.encode(cdr.FLOAT64_ARRAY, {"layout": {"dim": [], "data_offset": 0}, "data": values})
    back = cdr.decode_float64_array(data)
    assert struct.pack(f"<{len(values)}d", *back) == struct.pack(f"<{len(values)}d", *values)


def test_a_float64_array_with_a_layout_decodes_its_data():
    data = cdr.encode(cdr.FLOAT64_ARRAY, {"layout": {"dim": [{"label": "axles", "size": 2, "stride": 2}],
                                                     "data_offset": 0}, "data": [1.0, 2.0]})
    assert cdr.decode_float64_array(data) == [1.0, 2.0]


@pytest.mark.parametrize("values", [[], [1], [0, 1, 1, 0, 255]])
def test_uint8_array_bytes_are_the_generic_encoders(values):
    assert cdr.encode_uint8_array(np.array(values)) == \
        cdr.encode(cdr.UINT8_ARRAY, {"layout": {"dim": [], "data_offset": 0}, "data": values})
    with pytest.raises(cdr.CdrError, match="0..255"):
        cdr.encode_uint8_array(np.array([1, 256]))


@pytest.mark.parametrize("msgtype", ARRAY_TYPES)
def test_bundled_array_definitions_equal_the_installed_ones(msgtype):
    from pathlib import Path
    import sys
    pkg, _, name = msgtype.split("/")
    installed = Path(sys.prefix) / "share" / pkg / "msg"
    if not (installed / f"{name}.msg").is_file():
        pytest.skip("no installed std_msgs definitions")
    assert (msgdefs.BUNDLED_DIR / f"{pkg}__{name}.msg").read_bytes() == (installed / f"{name}.msg").read_bytes()
    assert msgdefs.BUNDLED_TYPE_HASHES[msgtype] == msgdefs.type_hash(msgtype)


@pytest.mark.parametrize("values, n, named", [
    ([1.0, 2.0, 3.0], 2, "`data` holds 3 values [1.0, 2.0, 3.0]; the vehicle has 2 axles"),
    ([], 1, "`data` holds 0 values []; the vehicle has 1 axle "),
    ([1.0, float("nan")], 2, "`data[1]` = nan is not a finite number"),
    ([float("-inf"), 1.0], 2, "`data[0]` = -inf"),
])
def test_an_array_is_refused_whole_naming_the_field_and_the_value(values, n, named):
    assert named in array_refusal(values, n)


def test_a_finite_array_of_one_value_per_axle_is_accepted():
    assert array_refusal([1.0, -60000.0, 0.0], 3) is None


def test_a_periods_arrays_carry_exactly_its_per_axle_values(samples):
    _, s = samples
    n = s.n_axles
    both = vehicle_sample_topics(n, per_axle=True, arrays=True)
    for i in (0, len(s) // 2, len(s) - 1):
        msgs = dict(zip(both, vehicle_sample_payloads(s, i, per_axle=True, arrays=True)))
        assert [m for t, m in msgs.items() if not t.startswith(("/axles/", "/sensors/axles/"))] == \
            vehicle_sample_payloads(s, i)  # the per-axle messages are the default layout's, byte for byte
        for name, (msgtype, _) in AXLE_TOPICS.items():
            array = msgs[f"/axles/{name}"]
            if msgtype.endswith("UInt8"):
                per_axle = [cdr.decode_uint8(msgs[f"/axle_{k}/{name}"]) for k in range(1, n + 1)]
                assert list(array[16:]) == per_axle
            else:
                per_axle = b"".join(msgs[f"/axle_{k}/{name}"][4:] for k in range(1, n + 1))
                assert array[20:] == per_axle, name  # the same doubles, bit for bit
        assert msgs["/sensors/axles/wheel_speed"][20:] == \
            b"".join(msgs[f"/sensors/axle_{k}/wheel_speed"][4:] for k in range(1, n + 1))


@pytest.mark.parametrize("per_axle, arrays", [(False, True), (True, True)])
def test_a_bag_of_arrays_loads_inspects_and_resimulates_like_the_per_axle_bag(samples, tmp_path, per_axle, arrays):
    scenario, s = samples
    reference = load_run(_bag(tmp_path / "per_axle.mcap", scenario, s, True, False))
    path = _bag(tmp_path / "arrays.mcap", scenario, s, per_axle, arrays)
    run = load_run(path)
    assert run.layout == "vehicle" and run.n_axles == 4 and len(run) == len(reference) == len(s) > 100
    if not per_axle:
        assert not any("axle_" in topic and not topic.endswith("torque_cmd") for topic in run.topics)
    for k in range(1, 5):
        for field in FIELDS:
            np.testing.assert_array_equal(getattr(run.axle(k), field), getattr(reference.axle(k), field),
                                          err_msg=f"axle {k} {field}")
    np.testing.assert_array_equal(run.measured_vehicle_speed, reference.measured_vehicle_speed)
    assert report(str(path))["vehicles"] == report(str(tmp_path / "per_axle.mcap"))["vehicles"]
    assert assert_matches_resimulation(run) == "scenario"


def test_recorded_commands_arrays_become_each_axles_torque_cmd(samples, tmp_path):
    """The sim records every `commands` array it took; a refused one (wrong length, not finite) is NaN on every
    axle, as a refused Float64 is; per-axle commands of the same run merge in by arrival time."""
    scenario, s = samples
    path = tmp_path / "commands.mcap"
    with Ros2BagWriter(path) as writer:
        open_vehicle_topics(writer, 4, per_axle=False, arrays=True, with_array_commands=True)
        write_vehicle_samples(writer, s, per_axle=False, arrays=True)
        arrays = [[1.0, 2.0, 3.0, 4.0], [5.0, 6.0], [np.nan, 7.0, 8.0, 9.0], [10.0, 11.0, 12.0, 13.0]]
        for j, values in enumerate(arrays):
            writer.write("/commands", j * 1_000_000, cdr.encode_float64_array(values))
        writer.write("/axle_2/torque_cmd", 2_500_000, cdr.encode_float64(99.0))
    run = load_run(path)
    np.testing.assert_array_equal(run.axle(1).torque_cmd.values, [1.0, np.nan, np.nan, 10.0])
    np.testing.assert_array_equal(run.axle(2).torque_cmd.values, [2.0, np.nan, np.nan, 99.0, 11.0])
    np.testing.assert_array_equal(run.axle(2).torque_cmd.log_time_ns, [0, 1_000_000, 2_000_000, 2_500_000, 3_000_000])
