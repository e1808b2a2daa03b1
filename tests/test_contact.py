"""The contact-law seam (railgrip_core.model.contact): the registry by name, the declared grip constants, and a law
that gives only the contract's required parts driving the plant."""

import dataclasses

import numpy as np
import pytest

from railgrip_core.model.contact import ContactLaw, contact_law, known_laws, register
from railgrip_core.errors import ParameterError
from railgrip_core.model.lewandowski import Lewandowski, quasi_static_force
from railgrip_core.model.plant import Plant
from railgrip_core.runs.scenario import load_scenario, make_plant

WET = dataclasses.replace(load_scenario("config/scenarios/emu_full_wet_patch.yaml"), duration=7.0)


def test_the_default_law_is_the_papers():
    law = contact_law()
    assert isinstance(law, Lewandowski) and law.name == "lewandowski"
    assert contact_law("lewandowski") is law
    assert "lewandowski" in known_laws()
    assert make_plant(WET).contact is law


def test_an_unknown_law_is_a_named_error():
    with pytest.raises(ParameterError, match="contact.model.*not a contact law.*lewandowski"):
        contact_law("no_such_law")


class _OnlyTheReferenceStep(ContactLaw):
    """The paper's law through the contract's required parts only: no closed form, no compiled loop."""

    name = "reference_only_lewandowski"
    parameters = Lewandowski.parameters
    mutable = Lewandowski.mutable

    def __init__(self):
        self._law = Lewandowski()

    def grip(self, params):
        return self._law.grip(params)

    def vehicle_step(self, *args):
        self.steps += 1
        return self._law.vehicle_step(*args)

    def regrip(self, force, grip, beta):
        return self._law.regrip(force, grip, beta)

    steps = 0


def test_a_law_without_fast_paths_drives_the_plant_through_its_vehicle_step():
    """Every step goes through the law's `vehicle_step`, and with the same law that is the fast paths' result
    bit for bit: the plant asks the law and nothing else for the contact (track edges and regrips included)."""
    law = _OnlyTheReferenceStep()
    register(law.name, lambda: law)
    per = WET.steps_per_sample
    runs = []
    for contact in (None, law.name):
        plant = make_plant(WET)
        plant = Plant(plant.vehicle, WET.physics_rate, plant.state, drive=WET.drive, track=WET.track,
                      sensors=WET.sensors, contact=contact)
        runs.append(plant.advance(WET.demands(WET.n_samples() * per, plant.dt), per))
    n_steps = WET.n_samples() * per
    assert law.steps >= n_steps  # track edges split some steps into more calls
    fast, slow = runs
    assert fast.slipped.any()
    for field in fast.__dataclass_fields__:
        assert np.array_equal(getattr(fast, field), getattr(slow, field)), field


def test_a_law_checks_its_declared_constants():
    class NeedsMore(_OnlyTheReferenceStep):
        name = "needs_more"
        parameters = Lewandowski.parameters + ("contact_stiffness",)

    with pytest.raises(ParameterError, match="contact_stiffness.*needs_more"):
        Plant(make_plant(WET).vehicle, contact=NeedsMore())


def test_quasi_static_curve_through_the_law_is_the_module_function():
    p = make_plant(WET).vehicle.axles[0].params
    vs = np.linspace(-2.0, 2.0, 41)
    assert np.array_equal(contact_law().quasi_static_force(vs, 30.0, p), quasi_static_force(vs, 30.0, p))


@pytest.mark.parametrize("name", ["paper_emu", "braking", "below_threshold", "wet_rail"])
def test_single_axle_kernel_is_the_simulator_bit_for_bit_and_the_coupled_step_to_round_off(name):
    """The N = 1 specialisation (lewandowski.SingleAxleKernel) in the Plant gives solver.Simulator's bits on the
    shipped single-axle scenarios; the coupled step at N = 1 agrees with both to round-off."""
    from railgrip_core.model.lewandowski import SingleAxleKernel
    from railgrip_core.runs.scenario import simulate
    from railgrip_core.model.vehicle import Vehicle, VehicleState, Wheelset

    scenario = load_scenario(f"config/scenarios/{name}.yaml")
    single, _ = simulate(scenario)
    per = scenario.steps_per_sample
    v, w, T = scenario.initial_state
    demands = scenario.torque.step_means(len(single) * per, 1.0 / scenario.physics_rate)[:, None]
    vehicle = Vehicle(scenario.params.mass, (Wheelset(scenario.params),))
    runs = [Plant(vehicle, scenario.physics_rate, VehicleState(v, (w,), (T,)), contact=law).advance(demands, per)
            for law in (SingleAxleKernel(), None)]
    for field in ("vehicle_speed", "wheel_speed", "tangential_force", "applied_torque", "slip_velocity", "slipped"):
        ours = getattr(runs[0], field)
        assert np.array_equal(ours[:, 0] if ours.ndim == 2 else ours, getattr(single, field)), field
    coupled = runs[1]
    assert np.array_equal(coupled.slipped[:, 0], single.slipped)
    np.testing.assert_allclose(coupled.tangential_force[:, 0], single.tangential_force, rtol=0, atol=1e-3)
    np.testing.assert_allclose(coupled.wheel_speed[:, 0], single.wheel_speed, rtol=0, atol=1e-8)
    np.testing.assert_allclose(coupled.vehicle_speed, single.vehicle_speed, rtol=0, atol=1e-9)


def _wet_doc(**extra):
    import yaml
    doc = yaml.safe_load(open("config/scenarios/emu_full_wet_patch.yaml"))
    doc.update(extra, duration=2.0)
    return doc


def test_the_contact_key_names_the_law_and_changes_nothing_for_the_default():
    from railgrip_core.runs.scenario import scenario_from_doc, simulate_vehicle
    plain = scenario_from_doc(_wet_doc(), "config/scenarios")
    named = scenario_from_doc(_wet_doc(contact={"model": "lewandowski"}), "config/scenarios")
    short = scenario_from_doc(_wet_doc(contact="lewandowski"), "config/scenarios")
    assert plain.contact is None and named.contact is contact_law() and short.contact is contact_law()
    a, _ = simulate_vehicle(plain)
    b, plant = simulate_vehicle(named)
    assert plant.contact is contact_law()
    for field in a.__dataclass_fields__:
        assert np.array_equal(getattr(a, field), getattr(b, field)), field


@pytest.mark.parametrize("block, field", [({"model": "polach_typo"}, "contact.model"),
                                          ({"model": "lewandowski", "friction_coefficient": 0.3},
                                           "contact.friction_coefficient"),
                                          ({"friction_coefficient": 0.3}, "contact"),
                                          (3.0, "contact")])
def test_a_bad_contact_block_is_a_named_error(block, field):
    from railgrip_core.errors import ScenarioError
    from railgrip_core.runs.scenario import scenario_from_doc
    with pytest.raises(ScenarioError) as err:
        scenario_from_doc(_wet_doc(contact=block), "config/scenarios")
    assert err.value.field == field


def test_the_contact_law_goes_into_the_provenance_and_back():
    from railgrip_core.model.compose import spec_from_provenance
    from railgrip_core.runs.scenario import scenario_from_doc, vehicle_provenance_record
    doc = _wet_doc(contact={"model": "lewandowski"})
    scenario = scenario_from_doc(doc, "config/scenarios")
    record = vehicle_provenance_record(scenario.vehicle, doc)
    assert record["contact"] == {"model": "lewandowski"}
    assert spec_from_provenance(record, "bag").contact is contact_law()
