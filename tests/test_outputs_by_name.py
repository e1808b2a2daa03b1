"""Outputs and sensor readings are listed once by name, and the samples, the bag writer and the reader follow.

A per-axle output is an `AXLE_TOPICS` entry, a sensor reading a `sensors.Readings` field with its
`SENSOR_TOPICS` row; `VehicleSamples`, `vehicle_outputs` and `run.axle(k)` take both by name.  Here one more
entry in each table (carrying values the samples already have, so nothing else needs to change) is written and
read back, and a bag without them still loads.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import REPO
from railgrip_core.bagio import recording, topics
from railgrip_core.bagio.mcap_writer import Ros2BagWriter
from railgrip_core.bagio.recording import open_vehicle_topics, write_vehicle_samples
from railgrip_core.control.single_axle import SingleAxlePlant
from railgrip_core.model import vehicle_samples
from railgrip_core.model.params import load_params_file
from railgrip_core.model.sensors import Readings
from railgrip_core.model.vehicle_samples import VehicleSamples, optional, reading_field
from railgrip_core.testing import load_run

N, AXLES = 40, 3


def samples() -> VehicleSamples:
    rng = np.random.default_rng(3)
    exact = {f: rng.normal(size=(N,) if f in vehicle_samples.VEHICLE_FIELDS else (N, AXLES))
             for f in VehicleSamples.__dataclass_fields__ if f not in _READINGS}
    exact["time_ns"] = np.arange(1, N + 1, dtype=np.int64) * 5_000_000
    exact["slipped"] = (rng.random((N, AXLES)) < 0.3).astype(np.uint8)
    measured = Readings(*(exact[name] + 0.25 for name in Readings._fields))
    return VehicleSamples.of(measured, tuple(exact[f] for f in vehicle_samples.EXACT_FIELDS))


_READINGS = {reading_field(name) for name in Readings._fields}


def write(path, s: VehicleSamples):
    with Ros2BagWriter(path) as writer:
        open_vehicle_topics(writer, s.n_axles)
        write_vehicle_samples(writer, s)
    return path


def test_every_reading_has_its_field_and_its_topic():
    assert tuple(topics.SENSOR_TOPICS) == ("vehicle_speed", "wheel_speed")
    assert set(topics.SENSOR_TOPICS) == set(Readings._fields)
    fields = list(VehicleSamples.__dataclass_fields__)
    assert fields[-len(Readings._fields):] == [reading_field(name) for name in Readings._fields]
    s = samples()
    assert s.measured._asdict().keys() == set(Readings._fields)
    for name, value in s.measured._asdict().items():
        assert value is getattr(s, reading_field(name))
        assert s.shape_of(reading_field(name)) == s.shape_of(name) == value.shape


def test_without_sensors_the_readings_are_the_exact_outputs():
    s = samples()
    assert list(vehicle_samples.EXACT_FIELDS) == [f for f in VehicleSamples.__dataclass_fields__ if f not in _READINGS]
    bare = VehicleSamples.of(None, tuple(getattr(s, f) for f in vehicle_samples.EXACT_FIELDS))
    assert bare.measured_wheel_speed is s.wheel_speed and bare.measured_vehicle_speed is s.vehicle_speed
    named = VehicleSamples.without_sensors(**{f: getattr(s, f) for f in vehicle_samples.EXACT_FIELDS})
    assert named.measured_wheel_speed is s.wheel_speed and named.demand is s.demand


def test_an_output_a_plant_leaves_out_reads_nan():
    @dataclasses.dataclass(frozen=True)
    class More(VehicleSamples):
        extra: np.ndarray = optional()

    more = More(**{f: getattr(samples(), f) for f in VehicleSamples.__dataclass_fields__})
    assert more.extra.shape == (N, AXLES) and np.isnan(more.extra).all()
    plant = SingleAxlePlant(load_params_file(REPO / "config" / "emu_bo2222bo.yaml"))
    one = plant.advance(np.zeros((20, 1)), 10)
    assert np.array_equal(one.measured_wheel_speed, one.wheel_speed)


def test_one_more_table_entry_is_written_and_read_back_by_name(tmp_path, monkeypatch):
    # one more output (the demand again, as `demand_again`) and one more per-axle reading (the tangential force)
    monkeypatch.setitem(topics.AXLE_TOPICS, "demand_again", (topics.FLOAT64_TYPE, "demand"))
    monkeypatch.setitem(topics.SENSOR_TOPICS, "tangential_force", (topics.FLOAT64_TYPE, True))
    recording.vehicle_layout.cache_clear()
    monkeypatch.setattr(VehicleSamples, "measured_tangential_force", property(lambda s: s.tangential_force + 1.0),
                        raising=False)
    try:
        s = samples()
        run = load_run(write(tmp_path / "more.mcap", s))
        assert "/axle_2/demand_again" in run.topics and "/sensors/axle_3/tangential_force" in run.topics
        for k in range(1, AXLES + 1):
            a = run.axle(k)
            assert a.demand_again.tolist() == s.demand[:, k - 1].tolist()
            assert a.measured_tangential_force.tolist() == (s.tangential_force[:, k - 1] + 1.0).tolist()
            assert a.measured_wheel_speed.tolist() == s.measured_wheel_speed[:, k - 1].tolist()
        assert run.measured_vehicle_speed.tolist() == s.measured_vehicle_speed.tolist()
        # a bag written before those entries existed still loads: the output is None, the reading the exact value
        old = load_run(REPO / "bags" / "paper_emu.mcap")
        assert old.axle(1).demand_again is None
        assert old.axle(1).measured_tangential_force is old.axle(1).tangential_force
    finally:
        recording.vehicle_layout.cache_clear()


def test_a_bag_without_sensor_topics_reads_the_exact_values(tmp_path):
    s = samples()
    monkey = pytest.MonkeyPatch()
    with monkey.context() as m:
        m.setattr(topics, "SENSOR_TOPICS", {})
        recording.vehicle_layout.cache_clear()
        path = write(tmp_path / "bare.mcap", s)
    recording.vehicle_layout.cache_clear()
    run = load_run(path)
    assert not any(t.startswith("/sensors/") for t in run.topics)
    assert run.measured_vehicle_speed is run.vehicle_speed
    for k in range(1, AXLES + 1):
        assert run.axle(k).measured_wheel_speed is run.axle(k).wheel_speed
