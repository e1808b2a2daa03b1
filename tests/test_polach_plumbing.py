"""Polach's law through the scenario key `contact` (compose.spec_from_mapping, contact.contact_for_vehicle), the plant, a bag and its provenance."""

import dataclasses

import numpy as np
import pytest

from railgrip_core.model.contact import contact_law
from railgrip_core.errors import ScenarioError
from railgrip_core.model.polach import Polach
from railgrip_core.runs.scenario import load_scenario, make_plant, scenario_from_doc, simulate_vehicle

PATCH = "config/scenarios/polach_emu_wet_patch.yaml"
CONTACT = {"model": "polach", "preset": "wet", "contact_stiffness": 2.08575e13, "semi_axes": [0.006, 0.006]}


def doc(**changes):
    base = {"parameters": "emu_bo2222bo.yaml", "duration": 0.2, "physics_rate": 10000.0, "publish_rate": 500.0,
            "initial_state": {"vehicle_speed": 5.0, "wheel_speed": 5.0 / 0.42, "tangential_force": 0.0},
            "vehicle": {"axles": [{"position": 0.0}, {"position": 2.5}]}, "contact": CONTACT,
            "torque": [[0.0, 20000.0], [1.0, 20000.0]]}
    base.update(changes)
    return base


def test_the_scenario_key_makes_a_polach_plant():
    sc = scenario_from_doc(doc(), "config", "<polach>")
    plant = make_plant(sc)
    assert isinstance(plant.contact, Polach) and plant.contact is sc.contact
    q = sc.params.wheel_load
    assert [a.params.adhesion_force for a in plant.vehicle.axles] == [0.30 * q] * 2  # mu0 Q, the wet set
    assert [a.params.sliding_force for a in plant.vehicle.axles] == [0.4 * (0.30 * q)] * 2
    samples, _ = simulate_vehicle(sc)
    assert samples.tangential_force.shape == (100, 2) and np.all(samples.tangential_force > 0.0)
    # slip_velocity is w = r omega - v (its mean over each period): here the wheels spin up (20 kN·m is above
    # the wet peak), so each period's mean lies between the creep velocities at its two ends
    w = 0.42 * samples.wheel_speed - samples.vehicle_speed[:, None]
    assert np.all(w[:-1] < samples.slip_velocity[1:]) and np.all(samples.slip_velocity[1:] < w[1:])


def test_per_axle_contact_overrides_the_vehicles():
    d = doc(vehicle={"axles": [{"position": 0.0}, {"position": 2.5, "contact": {"preset": "dry"}}]})
    sc = scenario_from_doc(d, "config", "<polach>")
    law = sc.contact
    assert [c.friction_coefficient for c in law.axles] == [0.30, 0.55]
    assert [c.contact_stiffness for c in law.axles] == [2.08575e13] * 2  # inherited from the vehicle's key
    q = sc.params.wheel_load
    assert [a.params.adhesion_force for a in sc.vehicle.axles] == [0.30 * q, 0.55 * q]


@pytest.mark.parametrize("d, field", [
    (doc(contact={**CONTACT, "friction_ratio": 2.0}), "contact.friction_ratio"),
    (doc(contact={"model": "polach", "preset": "wet"}), "contact.contact_stiffness"),
    (doc(contact={"model": "lewandowski", "slip_reduction": 0.1}), "contact.slip_reduction"),
    (doc(contact={"model": "kalker"}), "contact.model"),
    (doc(vehicle={"axles": [{"position": 0.0}, {"position": 2.5, "contact": {"model": "lewandowski"}}]}),
     "vehicle.axles[1].contact.model"),
    (doc(vehicle={"axles": [{"position": 0.0}, {"position": 2.5, "contact": {"semi_axes": [0.006, -1.0]}}]}),
     "vehicle.axles[1].contact.semi_axes"),
    (doc(contact=3.0), "contact"),
])
def test_bad_contact_keys_are_named_scenario_errors(d, field):
    with pytest.raises(ScenarioError) as err:
        scenario_from_doc(d, "config", "<polach>")
    assert err.value.field == field


def test_lewandowski_by_name_is_the_default_bit_for_bit():
    base = doc(contact=None, duration=0.5, torque=[[0.0, 0.0], [0.5, 23000.0]])
    base.pop("contact")
    a, _ = simulate_vehicle(scenario_from_doc(base, "config", "<a>"))
    named = scenario_from_doc({**base, "contact": {"model": "lewandowski"}}, "config", "<b>")
    assert named.contact is contact_law()
    b, _ = simulate_vehicle(named)
    for name in ("wheel_speed", "tangential_force", "slip_velocity", "slipped", "vehicle_speed"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_a_polach_bag_resimulates_bit_for_bit_from_the_bag_alone(tmp_path):
    from railgrip_core.runs.batch import run_to_bag
    from railgrip_core.testing import assert_matches_resimulation, load_run

    sc = dataclasses.replace(load_scenario(PATCH), duration=0.5)
    sc = scenario_from_doc({**dict(sc.raw), "duration": 0.5,
                            "vehicle": {"mass": 172000.0, "axles": [{"position": 0.0}, {"position": 2.5,
                                                                    "contact": {"preset": "dry"}}]}},
                           "config/scenarios", "<patch>")
    samples, plant = run_to_bag(sc, tmp_path / "polach.mcap")
    run = load_run(tmp_path / "polach.mcap")
    record = run.provenance["contact"]
    assert record["model"] == "polach" and [a["friction_coefficient"] for a in record["axles"]] == [0.2608, 0.55]
    assert assert_matches_resimulation(run) == "scenario"
    np.testing.assert_array_equal(run.axle(2).tangential_force, samples.tangential_force[:, 1])
