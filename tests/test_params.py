"""Parameter and scenario files: the named errors the issue asks for."""

import textwrap

import pytest

from railgrip_core.errors import ParameterError, ScenarioError
from railgrip_core.model.params import ModelParams, adhesion_preset, load_params_file
from railgrip_core.runs.scenario import load_scenario

PAPER = "config/emu_bo2222bo.yaml"


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def base_lines(**changes):
    values = dict(mass="43000.0", inertia="1210.0", wheel_radius="0.42", gear_ratio="5.8", wheel_load="84366.0",
                  adhesion_force="22000.0", sliding_force="13200.0", friction_decay_velocity="5.0",
                  creep_alpha="1e-6", creep_beta="7e-7", resistance_force="0.0", resistance_torque="0.0")
    values.update(changes)
    return "railgrip_sim:\n  ros__parameters:\n" + "".join(
        f"    {k}: {v}\n" for k, v in values.items() if v is not None)


def test_paper_file_loads_with_paper_values():
    p = load_params_file(PAPER)
    assert (p.mass, p.inertia, p.wheel_radius, p.adhesion_force, p.sliding_force) == (43000, 1210, 0.42, 22000, 13200)
    assert p.creep_alpha == 1e-6 and p.creep_beta == 7e-7


def test_exponent_without_decimal_point_is_a_number(tmp_path):
    # PyYAML reads 1e-6 as the string "1e-6"
    p = load_params_file(write(tmp_path, "p.yaml", base_lines()))
    assert p.creep_alpha == 1e-6


def test_wildcard_section_works(tmp_path):
    text = base_lines().replace("railgrip_sim:", "/**:")
    assert load_params_file(write(tmp_path, "p.yaml", text)).mass == 43000.0


@pytest.mark.parametrize("field,value,words", [
    ("mass", "-1.0", "`mass` must be > 0, got -1.0"),
    ("mass", "0.0", "`mass` must be > 0"),
    ("sliding_force", "23000.0", "`sliding_force` must not exceed adhesion_force"),
    ("creep_beta", ".nan", "`creep_beta` must be finite"),
    ("inertia", ".inf", "`inertia` must be finite"),
    ("wheel_radius", "big", "`wheel_radius` must be a number, got 'big'"),
    ("gear_ratio", "true", "`gear_ratio` must be a number, not a boolean"),
])
def test_bad_values_name_field_and_value(tmp_path, field, value, words):
    path = write(tmp_path, "p.yaml", base_lines(**{field: value}))
    with pytest.raises(ParameterError) as err:
        load_params_file(path)
    assert words in str(err.value)
    assert str(path) in str(err.value)


def test_missing_and_unknown_keys(tmp_path):
    with pytest.raises(ParameterError, match="`mass` is missing"):
        load_params_file(write(tmp_path, "a.yaml", base_lines(mass=None)))
    with pytest.raises(ParameterError, match="`masss` is not a railgrip parameter"):
        load_params_file(write(tmp_path, "b.yaml", base_lines() + "    masss: 1.0\n"))
    with pytest.raises(ParameterError, match="no `railgrip_sim:` or `/\\*\\*:` section"):
        load_params_file(write(tmp_path, "c.yaml", "other_node:\n  ros__parameters: {mass: 1.0}\n"))
    with pytest.raises(ParameterError, match="not valid YAML"):
        load_params_file(write(tmp_path, "d.yaml", "railgrip_sim: [unclosed\n"))


def test_equal_forces_are_coulomb_friction_and_allowed():
    p = load_params_file(PAPER).replace(sliding_force=22000.0)
    assert p.sliding_force == p.adhesion_force


def test_replace_rejects_unknown_field():
    with pytest.raises(ParameterError, match="`adhesion` is not a model parameter"):
        load_params_file(PAPER).replace(adhesion=1.0)


def test_presets_follow_polach():
    dry = adhesion_preset("dry", 84366.0)
    assert dry["adhesion_force"] == pytest.approx(0.55 * 84366.0)
    assert dry["sliding_force"] == pytest.approx(0.4 * dry["adhesion_force"])
    assert dry["friction_decay_velocity"] == pytest.approx(1 / 0.6)
    with pytest.raises(ParameterError, match="`adhesion_preset` is not a preset"):
        adhesion_preset("icy", 1.0)


def scenario_text(**changes):
    values = {"parameters": "../emu_bo2222bo.yaml", "duration": "1.0", "torque": "[[0.0, 0.0], [1.0, 1000.0]]"}
    values.update(changes)
    return "".join(f"{k}: {v}\n" for k, v in values.items() if v is not None)


@pytest.mark.parametrize("changes,words", [
    ({"duration": None}, "`duration` is missing"),
    ({"duration": "-1.0"}, "`duration` must be a positive finite number"),
    ({"torque": "[[0.0, 1.0], [-1.0, 2.0]]"}, "`torque`"),
    ({"torque": "[[0.0, 1.0, 3.0]]"}, "row 0 must be a [time, torque] pair"),
    ({"torque": "[[0.0, .nan]]"}, "must be finite"),
    ({"publish_rate": "3000.0"}, "must divide"),
    ({"overrides": "{mass: -5.0}"}, "`mass` must be > 0"),
    ({"overrides": "{mas: 5.0}"}, "`mas` is not a railgrip parameter"),
    ({"durations": "1.0"}, "`durations` is not a scenario key"),
    ({"initial_state": "{vehicle_speed: -1.0}"}, "forward running"),
    ({"initial_state": "{tangential_force: 30000.0}"}, "|T| <= adhesion_force"),
])
def test_bad_scenarios_give_named_errors(tmp_path, changes, words):
    (tmp_path / "emu_bo2222bo.yaml").write_text(open(PAPER).read())
    sub = tmp_path / "scen"
    sub.mkdir()
    path = write(sub, "s.yaml", scenario_text(**changes))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert words in str(err.value)
    assert str(path) in str(err.value)


def test_model_params_direct_construction_validates():
    with pytest.raises(ParameterError, match="`creep_alpha` must be >= 0"):
        ModelParams(mass=1.0, inertia=1.0, wheel_radius=1.0, gear_ratio=1.0, wheel_load=1.0, adhesion_force=1.0,
                    sliding_force=0.5, friction_decay_velocity=1.0, creep_alpha=-1.0, creep_beta=1.0,
                    resistance_force=0.0, resistance_torque=0.0)


def test_one_file_may_hold_model_parameters_and_every_node_setting():
    import yaml

    from railgrip_core.model.params import params_from_mapping, ros_parameters

    model = ros_parameters(yaml.safe_load(open(PAPER)), PAPER)
    settings = ros_parameters(yaml.safe_load(open("config/railgrip_sim.yaml")), "config/railgrip_sim.yaml")
    assert params_from_mapping({**model, **settings}).mass == 43000.0
