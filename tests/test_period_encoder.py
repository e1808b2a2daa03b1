"""The sim's in-place period encoder (`recording.PeriodEncoder`) against the message builder it replaces on the
live path (`PeriodLayout.payloads`): the same bytes for every period, layout and axle count, odd values
included, and the bag writer child's period frame built in place against `write_period`."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from conftest import REPO
from railgrip_core.bagio.bag import iter_messages
from railgrip_core.bagio.bag_process import RemoteBagWriter
from railgrip_core.bagio.recording import (PeriodEncoder, open_vehicle_topics, single_axle_layout, vehicle_layout,
                                           vehicle_sample_topics)
from railgrip_core.model.solver import Samples
from railgrip_core.model.vehicle_samples import VehicleSamples
from railgrip_core.runs.scenario import scenario_from_doc, simulate_vehicle

WET = REPO / "config" / "scenarios" / "emu_full_wet_patch.yaml"
MODES = [(True, False), (False, True), (True, True)]  # (per-axle topics, all-axle arrays)
ODD = [np.nan, -np.nan, np.inf, -np.inf, -0.0, 5e-324, -1.7976931348623157e308]


def _emu(n_axles: int, seconds: float = 0.05) -> VehicleSamples:
    """The EMU of emu_full_wet_patch.yaml with n_axles axles and noisy tooth wheels, `seconds` of it."""
    doc = yaml.safe_load(WET.read_text())
    doc["duration"] = seconds
    doc["vehicle"] = {**doc["vehicle"], "mass": 43000.0 * n_axles, "axles": [{"position": 2.5 * k}
                                                                             for k in range(n_axles)]}
    doc["sensors"] = {"pulses_per_rev": 100, "speed_noise": 0.01, "seed": 3}
    return simulate_vehicle(scenario_from_doc(doc, WET.parent, str(WET)))[0]


def _odd(samples: VehicleSamples) -> VehicleSamples:
    """The block with NaNs (both signs), infinities, a negative zero and a subnormal in every float field."""
    fields = {}
    for name in samples.__dataclass_fields__:
        value = np.array(getattr(samples, name))
        if value.dtype.kind == "f":
            flat = value.reshape(-1)
            flat[:len(ODD)] = ODD[:flat.size]
        fields[name] = value
    return VehicleSamples(**fields)


@pytest.mark.parametrize("n_axles", [1, 2, 4])
@pytest.mark.parametrize("per_axle, arrays", MODES)
def test_every_period_is_the_layouts_bytes(n_axles, per_axle, arrays):
    layout = vehicle_layout("/", n_axles, per_axle, arrays)
    for samples in (_emu(n_axles), _odd(_emu(n_axles))):
        encoder = PeriodEncoder(layout, samples)
        for i in range(len(samples)):
            assert encoder.encode(samples, i) == layout.payloads(samples, i), i


@pytest.mark.parametrize("per_axle, arrays", MODES)
def test_samples_kept_between_periods_give_each_periods_bytes(per_axle, arrays):
    """One samples object of one period whose arrays are overwritten between fills (as `Plant.advance_period`
    keeps them): `fill` then copies from views made once, and every message is the layout's bytes."""
    n_axles = 4
    layout = vehicle_layout("/", n_axles, per_axle, arrays)
    for block in (_emu(n_axles), _odd(_emu(n_axles))):
        kept = VehicleSamples(**{name: np.array(getattr(block, name)[:1]) for name in block.__dataclass_fields__})
        encoder = PeriodEncoder(layout, kept)
        for i in range(len(block)):
            for name in block.__dataclass_fields__:
                getattr(kept, name)[...] = getattr(block, name)[i:i + 1]
            encoder.fill(kept, 0)
            assert [encoder.message(j) for j in range(len(layout.rows) + 2)] == layout.payloads(block, i), i
        assert encoder._copies is not None  # the views were used


def test_the_single_axle_layout_too():
    rng = np.random.default_rng(7)
    n = 20
    samples = Samples(time_ns=np.arange(1, n + 1, dtype=np.int64) * 1_000_000 + 3_999_000_000,
                      wheel_speed=rng.normal(size=n), vehicle_speed=rng.normal(size=n),
                      tangential_force=rng.normal(size=n) * 1e4, applied_torque=rng.normal(size=n) * 1e4,
                      slip_velocity=np.where(rng.random(n) < 0.5, 0.0, rng.normal(size=n)),
                      slipped=rng.integers(0, 2, size=n).astype(np.uint8))
    samples.wheel_speed[3] = np.nan
    layout = single_axle_layout()
    encoder = PeriodEncoder(layout, samples)
    assert [encoder.encode(samples, i) for i in range(n)] == [layout.payloads(samples, i) for i in range(n)]


def test_offsets_must_give_every_message():
    samples = _emu(2)
    layout = vehicle_layout("/", 2)
    with pytest.raises(ValueError, match="`offsets` must give"):
        PeriodEncoder(layout, samples, bytearray(10_000), [0, 100])


@pytest.mark.parametrize("per_axle, arrays", MODES)
def test_a_frame_built_in_place_writes_the_bag_of_write_period(tmp_path, per_axle, arrays):
    """The frame of `RemoteBagWriter.period_frame`, filled by the encoder and handed over with `write_frame`,
    gives the bag that `write_period` of the layout's payloads gives: every message, log time and byte."""
    samples = _emu(3)
    layout = vehicle_layout("/", 3, per_axle, arrays)
    topics = vehicle_sample_topics(3, "/", per_axle, arrays)
    bags = []
    for way in ("write_period", "write_frame"):
        path = tmp_path / f"{way}.mcap"
        with RemoteBagWriter(path) as writer:
            open_vehicle_topics(writer, 3, per_axle=per_axle, arrays=arrays)
            channels = [writer.channel(topic) for topic in topics]
            frame, offsets = writer.period_frame(channels, [len(p) for p in layout.payloads(samples, 0)])
            encoder = PeriodEncoder(layout, samples, frame, offsets)
            for i, t_ns in enumerate(samples.time_ns.tolist()):
                if way == "write_period":
                    writer.write_period(t_ns, channels, layout.payloads(samples, i))
                else:
                    encoder.encode(samples, i)
                    writer.write_frame(encoder.frame, t_ns)
        bags.append([(m.topic, m.log_time_ns, bytes(m.data)) for m in iter_messages(path)])
    assert len(bags[0]) == len(samples) * len(topics)
    assert bags[1] == bags[0]
