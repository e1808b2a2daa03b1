"""The one composition point (railgrip_core.model.compose): a scenario and the provenance of its bag give the same
plant spec, and every builder of a plant goes through `build_plant`."""

from railgrip_core.model import compose
from railgrip_core.runs.scenario import load_scenario, load_vehicle_file, make_plant
from railgrip_core.testing import load_run


def assert_same_spec(a, b):
    assert (a.vehicle, a.drive, a.sensors, a.contact) == (b.vehicle, b.drive, b.sensors, b.contact)
    assert a.track.as_list() == b.track.as_list()  # Track has no __eq__: its segments as recorded


def test_scenario_and_its_bags_provenance_give_the_same_plant_spec():
    scenario = load_scenario("config/scenarios/emu_full_wet_patch.yaml")
    from_bag = compose.spec_from_provenance(load_run("bags/emu_full_wet_patch.mcap").provenance, "bag")
    assert scenario.plant_spec.drive is not None and scenario.plant_spec.track is not None
    assert_same_spec(from_bag, scenario.plant_spec)


def test_a_vehicle_file_is_the_scenario_plant():
    scenario = load_scenario("config/scenarios/emu_full_wet_patch.yaml")
    config = load_vehicle_file("config/scenarios/emu_full_wet_patch.yaml", scenario.params)
    assert_same_spec(config.spec, scenario.plant_spec)


def test_make_plant_builds_through_compose(monkeypatch):
    scenario = load_scenario("config/scenarios/emu_full_wet_patch.yaml")
    seen = []
    build = compose.build_plant
    monkeypatch.setattr("railgrip_core.runs.scenario.build_plant", lambda *a: seen.append(a) or build(*a))
    plant = make_plant(scenario)
    assert seen and seen[0][0].vehicle == scenario.vehicle and plant.vehicle == scenario.vehicle
