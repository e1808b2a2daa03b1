"""`railgrip inspect` and its plot read a single-axle bag as the vehicle with N = 1: one report path
(`railgrip_core.analysis.report`) and one figure (`railgrip_core.analysis.plot`) for both layouts.  Each test holds what the
report says or the figure draws against the bag's raw topics (`bag.read_bag`), a second way of reading the same
thing; the figures are checked by their data, not their pixels."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import REPO

from railgrip_core.runs.events import paper_threshold_axle, quasi_static_threshold, slip_onset, vibration_intervals
from railgrip_core.bagio.bag import read_bag
from railgrip_core.analysis.report import report, run_text, text
from railgrip_core.runs.run import load_run

SINGLE = str(REPO / "bags" / "paper_emu.mcap")  # the single-axle layout: no axle_<k>/ prefix
VEHICLE = str(REPO / "bags" / "emu_full_wet_patch.mcap")  # 4 axles, a wet patch under them

matplotlib = pytest.importorskip("matplotlib")


def raw(bag, name: str) -> np.ndarray:
    return np.asarray(bag[name].values)


def raw_onset(bag, prefix: str):
    """The onset from the bag's own topics of one axle (`prefix` "" or "axle_2/")."""
    return slip_onset(bag[f"/{prefix}slip_state"].t, raw(bag, f"/{prefix}slip_state"),
                      raw(bag, f"/{prefix}applied_torque"), raw(bag, f"/{prefix}tangential_force"))


@pytest.fixture(scope="module")
def single():
    return read_bag(SINGLE), report(SINGLE), load_run(SINGLE)


@pytest.fixture(scope="module")
def vehicle():
    return read_bag(VEHICLE), report(VEHICLE), load_run(VEHICLE)


def lines_of(ax) -> dict:
    """{label: (x, y)} of an axes' lines."""
    return {line.get_label(): (np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float))
            for line in ax.get_lines()}


# --- the report -------------------------------------------------------------------------------------------

def test_a_single_axle_bag_is_reported_as_one_axle_with_its_own_naming(single):
    bag, rep, _ = single
    (record,) = rep["vehicles"]
    assert record["layout"] == "single-axle" and record["n_axles"] == 1 and record["namespace"] == "/"
    (axle,) = record["axles"]
    expected = raw_onset(bag, "")
    assert axle["onset"] == {"time_s": expected.time, "torque_Nm": expected.torque, "force_N": expected.force}
    assert record["onset"] == {"axle": 1, **axle["onset"]}
    assert rep["onset"] == axle["onset"] and rep["vibration_intervals"] == axle["vibration_intervals"]
    slipped = raw(bag, "/slip_state")
    assert axle["slipping_periods"] == int(np.count_nonzero(slipped)) > 0
    (iv,) = vibration_intervals(bag["/slip_state"].t, slipped, raw(bag, "/tangential_force"))
    assert axle["vibration_intervals"][0]["summary"] == iv.describe()
    # N = 1 naming in the text: the onset and the interval without a heading or an axle prefix
    lines = text(rep)
    assert run_text(record) == [f"onset of friction slip: t = {expected.time:.3f} s at M = {expected.torque:.0f} N·m "
                                f"(T = {expected.force:.0f} N)", iv.describe()]
    assert run_text(record)[0] in lines and not any(line.startswith(("vehicle", "  axle 1")) for line in lines)


def test_a_vehicle_bag_is_reported_per_axle_through_the_same_records(vehicle):
    bag, rep, _ = vehicle
    (record,) = rep["vehicles"]
    assert record["layout"] == "vehicle" and record["n_axles"] == 4
    assert "onset" not in rep and "vibration_intervals" not in rep
    onsets = {}
    for k, axle in enumerate(record["axles"], start=1):
        expected = raw_onset(bag, f"axle_{k}/")
        assert axle["axle"] == k
        assert axle["onset"] == {"time_s": expected.time, "torque_Nm": expected.torque, "force_N": expected.force}
        assert axle["slipping_periods"] == int(np.count_nonzero(raw(bag, f"/axle_{k}/slip_state")))
        onsets[k] = expected.time
    first = min(onsets, key=onsets.get)
    assert record["onset"]["axle"] == first and record["onset"]["time_s"] == onsets[first]
    lines = run_text(record)
    assert lines[:2] == ["vehicle: 4 axles", f"  first slip: axle {first} at t = {onsets[first]:.3f} s"]
    assert sum(line.startswith("  axle ") for line in lines) == 4


# --- the figure -------------------------------------------------------------------------------------------

def test_the_single_axle_figure_draws_the_bag(single):
    from railgrip_core.analysis.plot import figure

    bag, _, run = single
    fig = figure(run)
    try:
        ax = fig.axes
        p = run.params
        force = lines_of(ax[0])
        np.testing.assert_array_equal(force["T"][0], bag["/tangential_force"].t)
        np.testing.assert_array_equal(force["T"][1], raw(bag, "/tangential_force") * 1e-3)
        np.testing.assert_array_equal(force["T0"][1], np.full(len(run), p.adhesion_force * 1e-3))
        assert force["T01"][1][0] == p.sliding_force * 1e-3
        np.testing.assert_array_equal(lines_of(ax[1])["v_ss"][1], raw(bag, "/slip_velocity"))
        speeds = lines_of(ax[2])
        np.testing.assert_array_equal(speeds["r·ω"][1], raw(bag, "/wheel_speed") * p.wheel_radius)
        np.testing.assert_array_equal(speeds["v"][1], raw(bag, "/vehicle_speed"))
        assert "v measured" not in speeds  # a run without sensors: the measured v is the exact one
        torque = lines_of(ax[3])
        np.testing.assert_array_equal(torque["applied M"][1], raw(bag, "/applied_torque") * 1e-3)
        assert torque["paper M0 (axle)"][1][0] == paper_threshold_axle(p) * 1e-3
        assert torque["quasi-static"][1][0] == quasi_static_threshold(p) * 1e-3
        (ticks,) = ax[4].get_lines()
        slipped = raw(bag, "/slip_state").astype(bool)
        np.testing.assert_array_equal(ticks.get_xdata(), bag["/slip_state"].t[slipped])
        assert len(fig.axes) == 7  # six panels and the zoom's v_ss axis; no position axis without a position
        onset = raw_onset(bag, "")
        assert f"from its start at {onset.time:.3f} s" in ax[5].get_title() and "axle" not in ax[5].get_title()
    finally:
        matplotlib.pyplot.close(fig)


def test_the_vehicle_figure_draws_every_axle_of_the_bag(vehicle):
    from railgrip_core.analysis.plot import axle_params, figure

    bag, rep, run = vehicle
    fig = figure(run)
    try:
        ax = fig.axes
        force, slip, speeds = lines_of(ax[0]), lines_of(ax[1]), lines_of(ax[2])
        params = axle_params(run)
        for k in range(1, 5):
            np.testing.assert_array_equal(force[f"T axle {k}"][1], raw(bag, f"/axle_{k}/tangential_force") * 1e-3)
            np.testing.assert_array_equal(force[f"T0 axle {k}"][1], raw(bag, f"/axle_{k}/adhesion_force") * 1e-3)
            np.testing.assert_array_equal(slip[f"v_ss axle {k}"][1], raw(bag, f"/axle_{k}/slip_velocity"))
            np.testing.assert_array_equal(speeds[f"r·ω axle {k}"][1],
                                          raw(bag, f"/axle_{k}/wheel_speed") * params[k - 1].wheel_radius)
        assert min(raw(bag, "/axle_1/adhesion_force")) < max(raw(bag, "/axle_1/adhesion_force"))  # the wet patch
        rows = {int(line.get_ydata()[0]): line.get_xdata() for line in ax[4].get_lines() if len(line.get_ydata())}
        for k, x in rows.items():
            np.testing.assert_array_equal(x, bag[f"/axle_{k}/slip_state"].t[raw(bag, f"/axle_{k}/slip_state") > 0])
        position = [a for a in fig.axes if a.get_ylabel() == "vehicle position x [m]"]
        (x,) = [line.get_ydata() for line in position[0].get_lines()]
        np.testing.assert_array_equal(x, raw(bag, "/vehicle_position"))
        first = rep["vehicles"][0]["onset"]
        assert f"axle {first['axle']}, " in ax[5].get_title()
        assert f"from its start at {first['time_s']:.3f} s" in ax[5].get_title()
    finally:
        matplotlib.pyplot.close(fig)


def test_plot_bag_writes_the_figure_of_either_layout(tmp_path):
    from railgrip_core.analysis.plot import plot_bag

    for bag in (SINGLE, VEHICLE):
        png = tmp_path / "out.png"
        plot_bag(bag, str(png))
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
        png.unlink()


def test_a_polach_bag_gets_no_paper_thresholds_in_its_report_or_figure(tmp_path):
    """Under Polach's law the paper's M0, quasi-static threshold and T01 say nothing about the run, even when
    its parameter file carries the paper's grip constants (ignored by that law): neither path shows them."""
    from railgrip_core.runs.batch import run_to_bag
    from railgrip_core.analysis.plot import figure
    from railgrip_core.runs.scenario import scenario_from_doc

    doc = {"parameters": str(REPO / "config" / "emu_bo2222bo.yaml"), "duration": 0.5,
           "torque": [[0.0, 0.0], [0.5, 20000.0]],
           "contact": {"model": "polach", "preset": "wet", "contact_stiffness": 2.08575e13,
                       "semi_axes": [0.006, 0.006]}}
    scenario = scenario_from_doc(doc, REPO / "config")
    path = str(tmp_path / "polach.mcap")
    run_to_bag(scenario, path)
    rep = report(path)
    assert rep["provenance"]["params"]["sliding_force"] is not None  # the constants are there, and ignored
    assert "thresholds" not in rep and not any(line.startswith("thresholds:") for line in text(rep))
    fig = figure(load_run(path))
    try:
        labels = {label for ax in fig.axes for label in lines_of(ax)}
        assert {"T", "applied M"} <= labels and not labels & {"T01", "paper M0 (axle)", "quasi-static"}
    finally:
        matplotlib.pyplot.close(fig)
