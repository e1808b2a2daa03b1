"""Which constants a parameter file must give under each contact law (params.GRIP_FIELDS, ContactLaw.parameters).

Under `polach` the paper's grip constants (T0, T01, v0s, alpha, beta) are not required: Polach's law reads none
of them from the file (T0 = mu0 Q and T01 = A T0 come from its `contact` block).  Given, they are ignored, and
the scenario's notes say so.  Under `lewandowski` they are required, each missing one named.  A missing Polach
constant is an error naming `contact.<key>` (tests/test_polach_plumbing.py).
"""

import numpy as np
import pytest
import yaml

from railgrip_core.errors import ParameterError, ScenarioError
from railgrip_core.model.params import GRIP_FIELDS, params_from_mapping
from railgrip_core.runs.scenario import scenario_from_doc, simulate_vehicle

CONTACT = {"model": "polach", "preset": "wet", "contact_stiffness": 2.08575e13, "semi_axes": [0.006, 0.006]}


def vehicle_file(tmp_path, drop=()):
    doc = yaml.safe_load(open("config/emu_bo2222bo.yaml"))
    values = doc["railgrip_sim"]["ros__parameters"]
    for key in drop:
        values.pop(key)
    path = tmp_path / "vehicle.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def doc(params, contact=CONTACT):
    d = {"parameters": str(params), "duration": 0.2, "physics_rate": 10000.0, "publish_rate": 500.0,
         "initial_state": {"vehicle_speed": 5.0, "wheel_speed": 5.0 / 0.42, "tangential_force": 0.0},
         "vehicle": {"axles": [{"position": 0.0}, {"position": 2.5}]},
         "torque": [[0.0, 20000.0], [1.0, 20000.0]]}
    if contact is not None:
        d["contact"] = contact
    return d


def test_under_polach_the_papers_grip_constants_are_not_required_and_ignored_when_given(tmp_path):
    bare = scenario_from_doc(doc(vehicle_file(tmp_path, GRIP_FIELDS)), tmp_path, "<bare>")
    assert all(getattr(bare.params, k) is None for k in GRIP_FIELDS)
    assert not any("not used by" in n for n in bare.notes)
    full = scenario_from_doc(doc("config/emu_bo2222bo.yaml"), ".", "<full>")
    said = [n for n in full.notes if "not used by the `polach` contact law" in n]
    assert len(said) == 1 and all(k in said[0] for k in GRIP_FIELDS)
    a, _ = simulate_vehicle(bare)
    b, _ = simulate_vehicle(full)
    for name in ("wheel_speed", "tangential_force", "adhesion_force", "slip_velocity", "slipped", "vehicle_speed"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    q = bare.params.wheel_load
    np.testing.assert_array_equal(a.adhesion_force[0], [0.30 * q] * 2)  # T0 = mu0 Q of the wet set


@pytest.mark.parametrize("missing", GRIP_FIELDS)
def test_under_the_papers_law_each_grip_constant_is_required_by_name(tmp_path, missing):
    for contact in (None, {"model": "lewandowski"}):
        with pytest.raises(ScenarioError) as err:
            scenario_from_doc(doc(vehicle_file(tmp_path, (missing,)), contact), tmp_path, "<paper>")
        assert missing in str(err.value)


def test_params_from_mapping_names_the_law_that_needs_the_constant():
    values = yaml.safe_load(open("config/emu_bo2222bo.yaml"))["railgrip_sim"]["ros__parameters"]
    values.pop("creep_beta")
    with pytest.raises(ParameterError) as err:
        params_from_mapping(values, law="lewandowski")
    assert err.value.field == "creep_beta" and "`lewandowski` contact law needs it" in err.value.reason
    with pytest.raises(ParameterError) as err:
        params_from_mapping(values)  # the default law, the message as it always was
    assert err.value.field == "creep_beta" and err.value.reason == "is missing"
    assert params_from_mapping(values, law="polach").creep_beta is None


def test_a_polach_bag_without_the_papers_constants_inspects_and_resimulates(tmp_path, capsys):
    """The bag of such a run records them as absent; `railgrip inspect` leaves out what needs them (the paper's
    thresholds) and the bag re-simulates bit for bit from the bag alone."""
    from railgrip_core.runs.batch import run_to_bag
    from railgrip_core.analysis.inspect_cmd import main as inspect_main
    from railgrip_core.testing import assert_matches_resimulation, load_run

    bag = tmp_path / "bare.mcap"
    run_to_bag(scenario_from_doc(doc(vehicle_file(tmp_path, GRIP_FIELDS)), tmp_path, "<bare>"), bag)
    assert inspect_main([str(bag)]) == 0
    text = capsys.readouterr().out
    assert "params: " in text and "creep_alpha" not in text and "threshold" not in text
    assert assert_matches_resimulation(load_run(bag)) == "scenario"
