"""The core side of the vehicle node: its `vehicle_file` parser and the per-period payloads it publishes and
records (no ROS here)."""

from __future__ import annotations

import pytest
import yaml

from conftest import PARAMS, REPO
from railgrip_core.errors import ScenarioError
from railgrip_core.model.params import load_params_file
from railgrip_core.bagio.recording import vehicle_sample_payloads, vehicle_sample_topics, write_vehicle_samples
from railgrip_core.runs.scenario import load_scenario, load_vehicle_file, scenario_from_doc, simulate_vehicle
from railgrip_core.model.vehicle import vehicle_as_dict

P = load_params_file(PARAMS)
WET = REPO / "config" / "scenarios" / "emu_full_wet_patch.yaml"


class _Collect:
    def __init__(self):
        self.rows = []

    def write(self, topic, t_ns, data):
        self.rows.append((topic, t_ns, bytes(data)))


def _short_vehicle_run(tmp_path, sensors=True):
    doc = yaml.safe_load(WET.read_text())
    doc["duration"] = 0.02
    if sensors:
        doc["sensors"] = {"pulses_per_rev": 100, "speed_noise": 0.01, "seed": 3}
    return simulate_vehicle(scenario_from_doc(doc, WET.parent, str(WET)))[0]


def test_payloads_are_the_bytes_the_batch_writer_writes(tmp_path):
    samples = _short_vehicle_run(tmp_path)
    batch = _Collect()
    write_vehicle_samples(batch, samples)
    live = []
    topics = vehicle_sample_topics(samples.n_axles)
    for i in range(len(samples)):
        t_ns = int(samples.time_ns[i])
        live += [(topic, t_ns, data) for topic, data in zip(topics, vehicle_sample_payloads(samples, i))]
    assert len(live) == len(samples) * (4 * 6 + 2 + 1 + 4 + 2)
    assert live == batch.rows


def test_vehicle_file_parses_as_the_scenario_does():
    scenario = load_scenario(WET)
    config = load_vehicle_file(WET, scenario.params)
    assert vehicle_as_dict(config.vehicle) == vehicle_as_dict(scenario.vehicle)
    assert config.drive == scenario.drive and config.sensors == scenario.sensors
    assert config.track.segments == scenario.track.segments
    assert set(config.raw) == {"vehicle", "drive", "track"}  # the scenario's other keys are ignored


@pytest.mark.parametrize("text, field", [
    ("parameters: x.yaml\nduration: 1.0\n", "<file>"),  # a legacy scenario: no vehicle keys
    ("vehicle: {axles: [{position: -1.0}]}\n", "vehicle.axles[0].position"),
    ("track: [{from: 5.0, to: 1.0, preset: wet}]\n", "track"),
    ("- 1\n- 2\n", "<file>"),
])
def test_bad_vehicle_file_names_the_field(tmp_path, text, field):
    path = tmp_path / "v.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load_vehicle_file(path, P)
    assert err.value.field.startswith(field) and err.value.source == str(path)


def test_missing_vehicle_file_is_named(tmp_path):
    with pytest.raises(ScenarioError, match="cannot be read"):
        load_vehicle_file(tmp_path / "nope.yaml", P)


def _patch_plant():
    from railgrip_core.runs.scenario import make_plant
    return make_plant(load_scenario(WET))


def test_unchanged_axle_params_change_nothing_bit_for_bit():
    import numpy as np
    a, b = _patch_plant(), _patch_plant()
    demands = np.full((2000, 4), 16000.0)
    first = a.advance(demands, 10)
    b.advance(demands[:1000], 10)
    b.set_axle_params({"adhesion_force": P.adhesion_force, "sliding_force": P.sliding_force})
    second = b.advance(demands[1000:], 10)
    np.testing.assert_array_equal(first.tangential_force[100:], second.tangential_force)
    np.testing.assert_array_equal(first.vehicle_speed[100:], second.vehicle_speed)


def test_a_grip_change_applies_to_every_axle_and_the_track_scales_it():
    import numpy as np
    plant = _patch_plant()
    plant.position = 30.0  # leading axle on the wet patch (20-200 m, factor 0.6), the others behind it
    plant.set_axle_params({"adhesion_force": 18000.0, "sliding_force": 9000.0})  # re-looks up the segments
    out = plant.advance(np.zeros((10, 4)), 10)
    assert out.adhesion_force[0].tolist() == [0.6 * 18000.0, 0.6 * 18000.0, 18000.0, 18000.0]


def test_a_grip_below_an_axles_force_sets_it_to_the_new_limit():
    import numpy as np
    plant = _patch_plant()
    plant.advance(np.full((20000, 4), 16000.0), 10)  # 2 s on the dry rail: T ~ 18.5 kN per wheel
    assert min(plant.state.tangential_force) > 12000.0
    plant.set_axle_params({"adhesion_force": 12000.0, "sliding_force": 7000.0})
    assert plant.state.tangential_force == (12000.0,) * 4
