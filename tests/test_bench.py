"""The anti-slip bench: the benchmark family generator (railgrip_core.sweep.family), the figures of a run and their
spread (railgrip_core.studies.bench), and `railgrip bench-control` on a small family in-process."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from railgrip_core.studies.bench import (IDEAL, OPEN_LOOP, BenchRow, run_bench_task, spread, tasks_for,
                                         with_distance_lost)
from railgrip_core.studies.bench_cli import main as bench_main
from railgrip_core.sweep.family import FamilyError, family_from_doc, load_family

REPO = Path(__file__).resolve().parent.parent
FAMILY = REPO / "config" / "benchmarks" / "antislip_family.yaml"
HELD_OUT = REPO / "config" / "benchmarks" / "antislip_held_out.yaml"


def test_the_family_covers_every_axis_the_issue_asks_for():
    cases = load_family(FAMILY).cases
    assert len(cases) >= 24
    seen = {axis: {c.axes[axis] for c in cases} for axis in cases[0].axes}
    assert {"rest", "rolling"} <= seen["start"] and {"wet", "leaves", "oil"} <= seen["condition"]
    assert len([c for c in seen["condition"] if c.startswith("factor_")]) >= 3
    assert {5.0, 500.0} <= seen["patch"] and {"just_above", "far_above"} <= seen["demand"]
    assert seen["load_transfer"] == {True, False} and {"emu1", "emu4"} <= seen["vehicle"]
    assert min(seen["pulses_per_rev"]) == 60 and max(seen["pulses_per_rev"]) == 300
    assert min(seen["speed_noise"]) == 0.0 and max(seen["speed_noise"]) == 0.02
    assert min(seen["controller_rate"]) == 50.0 and max(seen["controller_rate"]) == 200.0
    for c in cases:  # the demand is the named ratio to the patch's holding torque
        level = {"just_above": 1.1, "far_above": 1.8}[c.axes["demand"]]
        assert c.demand == pytest.approx(level * c.hold) and c.doc["torque"][-1][1] == c.demand
        assert len(c.doc["vehicle"]["axles"]) == (1 if c.axes["vehicle"] == "emu1" else 4)
        assert ("load_transfer" in c.doc["vehicle"]) == c.axes["load_transfer"]
    assert len({c.name for c in cases}) == len(cases) and len({c.doc["sensors"]["seed"] for c in cases}) == len(cases)


def test_the_held_out_family_shares_no_case_with_the_family():
    def key(c):
        return yaml.safe_dump({k: v for k, v in c.doc.items()}, sort_keys=True)
    family, held = load_family(FAMILY).cases, load_family(HELD_OUT).cases
    assert len(held) >= 24 and not {key(c) for c in family} & {key(c) for c in held}
    assert not {c.doc["sensors"]["seed"] for c in family} & {c.doc["sensors"]["seed"] for c in held}


def _small_doc():
    doc = yaml.safe_load(FAMILY.read_text())
    doc["duration"] = 5.0
    doc["starts"]["rolling"] = {"speed": 4.0, "patch_from": 6.0, "ramp": 0.5}
    doc["base"] = {**doc["base"], "vehicle": "emu1"}
    doc["groups"] = [{"condition": ["wet"]}]
    return doc


@pytest.mark.parametrize("change,field", [
    (lambda d: d.update(colour=1), "colour"),
    (lambda d: d["groups"].append({"speed": [1.0]}), "groups[1].speed"),
    (lambda d: d["groups"].append({"condition": ["ice"]}), "groups[1].condition"),
    (lambda d: d["groups"].append({"pulses_per_rev": [99.5]}), "groups[1].pulses_per_rev"),
    (lambda d: d["groups"].append({"patch": []}), "groups[1].patch"),
    (lambda d: d["base"].pop("patch"), "base.patch"),
    (lambda d: d["demands"].update(just_above=-1.0), "demands.just_above"),
    (lambda d: d.pop("vehicles"), "vehicles"),
])
def test_a_bad_family_is_an_error_naming_the_field(change, field):
    doc = _small_doc()
    change(doc)
    with pytest.raises(FamilyError) as err:
        family_from_doc(doc, FAMILY.parent, "f.yaml")
    assert err.value.field == field and "f.yaml" in str(err.value)


def test_a_repeated_case_is_dropped():
    doc = _small_doc()
    doc["groups"] = [{"condition": ["wet", "leaves"]}, {"condition": ["leaves"]}]
    assert [c.name for c in family_from_doc(doc, FAMILY.parent).cases] == ["00-base", "01-leaves"]


@pytest.fixture(scope="module")
def small_rows():
    """One axle rolling onto a 200 m wet patch (0.6 of the paper's adhesion), 1.1 x its limit, 5 s."""
    case = family_from_doc(_small_doc(), FAMILY.parent).cases[0]
    return case, with_distance_lost([run_bench_task(t) for t in tasks_for([case], {"slip_speed": {"type": "slip_speed"}})])


def test_the_ideal_holds_the_patch_and_open_loop_stick_slips_on_it(small_rows):
    _, rows = small_rows
    by = {r.controller: r for r in rows}
    ideal, ol = by[IDEAL], by[OPEN_LOOP]
    assert ideal.slip_events == 0 and ideal.longest_stick_slip == 0.0 and 0.96 < ideal.utilisation < 0.99
    assert ideal.distance_lost == 0.0 and ideal.utilisation == ideal.mean_utilisation  # one axle
    assert ol.slip_events > 10 and ol.longest_stick_slip > 1.0 and ol.utilisation < 0.82  # (T0 + T01) / 2 T0 = 0.8
    assert math.isinf(ol.readhesion_time) and ol.peak_slip_speed > 1.0
    assert ol.distance_lost > 0.0 and ol.contact_energy > 10 * ideal.contact_energy > 0.0


def test_a_controller_row_is_between_the_yardsticks(small_rows):
    _, rows = small_rows
    by = {r.controller: r for r in rows}
    sc, ol, ideal = by["slip_speed"], by[OPEN_LOOP], by[IDEAL]
    assert sc.error == "" and ol.utilisation < sc.utilisation < ideal.utilisation
    assert sc.distance_lost > 0.0 and sc.peak_slip_speed < ol.peak_slip_speed and sc.contact_energy < ol.contact_energy


def _row(case, utilisation, peak):
    return BenchRow(case, "x", utilisation, utilisation, peak, peak, 0.0, 0.0, 1.0, 1.0, 0)


def test_the_spread_takes_the_bad_side_of_each_figure():
    rows = [_row(f"c{k}", u, p) for k, (u, p) in enumerate(zip(range(1, 11), range(10, 0, -1)))]
    rows.append(_row("nan", math.nan, math.nan))
    assert spread(rows, "utilisation") == {"median": 5.5, "worst": 1.0, "tail10": pytest.approx(1.9)}
    assert spread(rows, "peak_slip_speed") == {"median": 5.5, "worst": 10.0, "tail10": pytest.approx(9.1)}
    with pytest.raises(ValueError, match="figure"):
        spread(rows, "speed")


def test_bench_control_prints_a_table_per_controller_and_writes_the_rows(tmp_path, capsys):
    family = tmp_path / "family.yaml"
    doc = _small_doc()
    doc["parameters"] = str(FAMILY.parent / doc["parameters"])
    doc["duration"] = 2.0
    family.write_text(yaml.safe_dump(doc))
    assert bench_main(["reduce_on_slip", "--family", str(family), "--in-process", "--out", str(tmp_path / "o"),
                       "--param", "slip_ratio_threshold=0.05"]) == 0
    text = capsys.readouterr().out
    assert "### reduce_on_slip" in text and "### ideal" in text and "| 00-base |" in text and "Spread over 1" in text
    rows = (tmp_path / "o" / "rows.csv").read_text().splitlines()
    assert len(rows) == 4 and rows[0].startswith("case,controller,utilisation")


def test_bench_control_refuses_an_unknown_parameter_before_running(tmp_path, capsys):
    assert bench_main(["observer", "--param", "gain=2", "--in-process", "--cases", "nothing"]) == 2
    assert "gain" in capsys.readouterr().err


def test_the_bench_runs_a_controller_as_simulate_does_bit_for_bit(small_rows):
    """The bench closes the loop itself (to check its budget between periods): the same run as
    `simulate_vehicle` of the case's scenario, so the same figures exactly."""
    from railgrip_core.studies.bench import measure
    from railgrip_core.runs.scenario import simulate_vehicle

    case, rows = small_rows
    scenario = case.scenario({"type": "slip_speed"})
    samples, plant = simulate_vehicle(scenario)
    expected = measure(case.name, "slip_speed", [a.params for a in scenario.vehicle.axles], samples,
                       plant.closed_loop.driver_demand)
    got = {r.controller: r for r in rows}["slip_speed"]
    assert math.isfinite(got.utilisation)
    assert got.as_dict() == {**expected.as_dict(), "distance_lost": got.distance_lost}


@pytest.mark.parametrize("label,controller", [(OPEN_LOOP, OPEN_LOOP), (IDEAL, IDEAL), ("slip_speed", {"type": "slip_speed"})])
def test_a_run_over_its_budget_is_a_timed_out_row_not_a_hang(label, controller):
    """A budget of 1 microsecond of CPU is spent by the first control period (or the first second, open loop):
    the run stops there with a row saying so, every figure empty."""
    from railgrip_core.studies.bench import BenchTask, timed_out

    case = family_from_doc(_small_doc(), FAMILY.parent).cases[0]
    row = run_bench_task(BenchTask(case, label, controller, cpu_budget=1e-6))
    assert timed_out(row) and "budget 1e-06 s CPU" in row.error, row
    assert ("t = 1.00 s" if label == OPEN_LOOP else "t = 0.01 s") in row.error, row.error
    assert math.isnan(row.utilisation) and math.isnan(row.distance)


def test_the_table_shows_a_timed_out_run_and_leaves_it_out_of_the_spread():
    from railgrip_core.studies.bench import failed_row
    from railgrip_core.studies.bench_cli import table

    rows = [_row("c0", 0.9, 0.3), failed_row("c1", "x", "timed out at t = 2.00 s of the run after ...")]
    text = "\n".join(table(rows, "x"))
    assert "| c1 | timed out |" in text and "Timed out (left out of the spread): 1 of 2 cases (c1)" in text
    assert spread(rows, "utilisation")["median"] == 0.9


@pytest.mark.parametrize("flag", ["--cpu-budget", "--wall-budget"])
def test_bench_control_refuses_a_budget_that_is_not_positive(flag, capsys):
    with pytest.raises(SystemExit) as err:
        bench_main(["observer", flag, "0", "--in-process"])
    assert err.value.code == 2 and flag in capsys.readouterr().err


def test_bench_control_draws_one_cases_traces_and_refuses_a_case_it_does_not_have(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    family = tmp_path / "family.yaml"
    doc = _small_doc()
    doc["parameters"] = str(FAMILY.parent / doc["parameters"])
    doc["duration"] = 1.0
    family.write_text(yaml.safe_dump(doc))
    out = tmp_path / "o"
    assert bench_main(["slip_speed", "--family", str(family), "--in-process", "--out", str(out),
                       "--traces", "base"]) == 0
    assert (out / "traces.png").stat().st_size > 10_000 and (out / "utilisation.png").exists()
    assert bench_main(["slip_speed", "--family", str(family), "--in-process", "--traces", "nothing"]) == 2
    assert "--traces 'nothing'" in capsys.readouterr().err
