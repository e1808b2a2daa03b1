"""Bad input that is refused or mended at the start of a run, and summaries that say what happened: a bag path
that exists or cannot be written, a duration that is not a whole number of publish periods, an interval with a
single slip event, and provenance that names the scenario as seen from the bag.  No ROS needed."""

from __future__ import annotations

import json
import math
import os
import re

import numpy as np
import pytest

from conftest import REPO, needs_ros
from railgrip_core.runs.events import vibration_intervals
from railgrip_core.runs.batch import run_to_bag
from railgrip_core.bagio.bag import read_bag
from railgrip_core.errors import OutputPathError, ScenarioError
from railgrip_core.bagio.output_path import check_output_path, relative_to_bag
from railgrip_core.runs.scenario import load_scenario
from railgrip_core.testing import dominant_frequency, load_run

PARAMS = REPO / "config" / "emu_bo2222bo.yaml"
SCENARIO = """\
parameters: {params}
duration: {duration}
publish_rate: {publish_rate}
torque: [[0.0, 0.0], [0.5, 32000.0], [0.7, 0.0]]
"""


def write_scenario(folder, duration, publish_rate=1000.0, name="short.yaml"):
    path = folder / name
    path.write_text(SCENARIO.format(params=PARAMS, duration=duration, publish_rate=publish_rate))
    return path


# --- bag paths -----------------------------------------------------------------------------------------

def test_an_existing_bag_is_refused_unless_overwrite(tmp_path):
    bag = tmp_path / "old.mcap"
    bag.write_bytes(b"an earlier run")
    with pytest.raises(OutputPathError, match=r"--out .*old\.mcap.*already exists.*--overwrite"):
        check_output_path(bag, "--out")
    assert check_output_path(bag, "--out", overwrite=True) == str(bag)
    with pytest.raises(OutputPathError, match="is a directory"):
        check_output_path(tmp_path, "record_path", overwrite=True)
    with pytest.raises(OutputPathError, match="is empty"):
        check_output_path("", "--record")


def test_a_bag_that_cannot_be_created_is_refused(tmp_path):
    a_file = tmp_path / "notes.txt"
    a_file.write_text("not a folder")
    with pytest.raises(OutputPathError, match=r"record_path .*: cannot be created: .*notes\.txt is not a directory"):
        check_output_path(a_file / "sub" / "run.mcap", "record_path")
    # missing folders in between are fine: they are created when the bag is opened
    assert check_output_path(tmp_path / "new" / "deeper" / "run.mcap", "--out").endswith("run.mcap")
    assert not (tmp_path / "new").exists()  # the check creates nothing


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only directory")
def test_a_read_only_directory_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(OutputPathError, match="is not writable"):
            check_output_path(ro / "run.mcap", "--out")
    finally:
        ro.chmod(0o700)


def test_simulate_refuses_an_existing_bag_before_simulating(railgrip, tmp_path):
    sc = write_scenario(tmp_path, 0.2)
    bag = tmp_path / "run.mcap"
    bag.write_bytes(b"an earlier run")
    r = railgrip("simulate", sc, "--out", bag)
    assert r.returncode == 2 and r.stdout == ""  # nothing simulated, nothing printed but the error
    assert r.stderr.strip() == f"railgrip simulate: --out {str(bag)!r}: already exists (pass --overwrite to replace it)"
    assert bag.read_bytes() == b"an earlier run"
    r = railgrip("simulate", sc, "--out", bag, "--overwrite")
    assert r.returncode == 0, r.stderr
    assert len(read_bag(bag)["wheel_speed"].t) == 200
    r = railgrip("simulate", sc, "--out", tmp_path / "run.mcap" / "x.mcap")  # under a file
    assert r.returncode == 2 and "cannot be created" in r.stderr and r.stderr.count("\n") == 1


ROS = (needs_ros, pytest.mark.ros)


@pytest.mark.parametrize("command", [
    ("run", "{sc}", "--out", "{bag}", "--fast"),
    pytest.param(("sim", "--params", str(PARAMS), "--record", "{bag}"), marks=ROS),
    pytest.param(("sim", "--params", str(PARAMS), "--ros-args", "-p", "record_path:={bag}"), marks=ROS),  # node's check
    pytest.param(("record", "--out", "{bag}"), marks=ROS),
])
def test_every_recording_command_refuses_an_existing_bag(railgrip, tmp_path, command):
    sc = write_scenario(tmp_path, 0.2)
    bag = tmp_path / "taken.mcap"
    bag.write_bytes(b"an earlier run")
    r = railgrip(*(a.format(sc=sc, bag=bag) for a in command), timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    option = "record_path" if "record_path" in " ".join(command) else ("--record" if "--record" in command
                                                                        else "--out")
    assert f"{option} {str(bag)!r}: already exists" in r.stderr
    assert "Traceback" not in r.stderr
    assert bag.read_bytes() == b"an earlier run"


# --- durations -------------------------------------------------------------------------------------------

def test_a_duration_between_periods_runs_to_the_last_whole_period(tmp_path):
    sc = load_scenario(write_scenario(tmp_path, 0.2505))
    assert sc.duration == 0.25 and sc.n_samples() == 250
    assert len(sc.notes) == 1 and "0.2505 s is not a whole number of publish periods" in sc.notes[0]
    assert "0.25 s (250 samples)" in sc.notes[0]
    # at 400 Hz a period is 2.5 ms: 0.1 s is 40 whole periods, 0.1013 s is 40.52 -> 40
    assert load_scenario(write_scenario(tmp_path, 0.1, 400.0, "a.yaml")).notes == ()
    cut = load_scenario(write_scenario(tmp_path, 0.1013, 400.0, "b.yaml"))
    assert cut.n_samples() == 40 and cut.duration == 0.1
    # a whole number of periods is kept exactly as written (13.7 s * 1000 Hz is 13699.999999999998 in floats)
    exact = load_scenario(REPO / "config" / "scenarios" / "paper_emu.yaml")
    assert exact.duration == 13.7 and exact.notes == () and exact.n_samples() == 13700
    with pytest.raises(ScenarioError, match="at least one publish period"):
        load_scenario(write_scenario(tmp_path, 0.0004, name="c.yaml"))


def test_simulate_prints_the_note_and_records_the_whole_periods(railgrip, tmp_path):
    bag = tmp_path / "cut.mcap"
    r = railgrip("simulate", write_scenario(tmp_path, 0.2505), "--out", bag)
    assert r.returncode == 0, r.stderr
    notes = [line for line in r.stdout.splitlines() if line.startswith("note: ")]
    assert len(notes) == 1 and "running to the last whole period, 0.25 s" in notes[0]
    t = read_bag(bag)["/clock"].log_time_ns
    assert len(t) == 250 and t[-1] == 250_000_000 and set(np.diff(t).tolist()) == {1_000_000}


# --- one slip event ---------------------------------------------------------------------------------------

def test_a_single_slip_event_is_described_as_sliding_not_as_a_vibration():
    t = np.arange(1, 2001) * 1e-3
    slipped = np.zeros(2000, dtype=np.uint8)
    slipped[500:1300] = 1  # one slide of 0.8 s
    force = np.where(slipped > 0, 22000.0, np.linspace(0.0, 22000.0, 2000))
    (iv,) = vibration_intervals(t, slipped, force)
    assert iv.events == 1 and iv.single_slip
    assert math.isnan(iv.events_per_second) and math.isnan(iv.dominant_frequency)
    line = iv.describe()
    assert line.startswith("slip 0.501 s - 1.300 s: one slip event, 0.799 s of continuous sliding")
    assert "no stick-slip vibration" in line and "nan" not in line and "Hz" not in line
    # two events are a vibration, with a rate and a frequency
    slipped[800:900] = 0
    (iv2,) = vibration_intervals(t, slipped, force)
    assert iv2.events == 2 and not iv2.single_slip and "2 slip events" in iv2.describe()


def test_coulomb_sliding_prints_one_slip_everywhere(railgrip, tmp_path):
    """T01 = T0 (no falling friction characteristic): the wheel slides once, for as long as the torque is
    above the limit.  simulate, inspect and the toolkit say so, without nan/s or a 1 Hz 'frequency'."""
    sc = write_scenario(tmp_path, 1.0)
    bag = tmp_path / "coulomb.mcap"
    r = railgrip("simulate", sc, "--out", bag, "--set", "sliding_force=22000")
    assert r.returncode == 0, r.stderr
    i = railgrip("inspect", bag)
    assert i.returncode == 0, i.stderr
    for out in (r.stdout, i.stdout):
        slips = [line for line in out.splitlines() if line.startswith(("slip ", "vibrations "))]
        assert len(slips) == 1 and slips[0].startswith("slip ") and "one slip event" in slips[0], out
        assert not re.search(r"\bnan\b", out) and "dominant frequency" not in out
    rep = json.loads(railgrip("inspect", bag, "--json").stdout)
    (iv,) = rep["vibration_intervals"]
    assert iv["events"] == 1 and iv["summary"].startswith("slip ")
    assert math.isnan(dominant_frequency(load_run(bag)))


# --- provenance ---------------------------------------------------------------------------------------------

def test_provenance_names_the_scenario_relative_to_the_bag(tmp_path):
    folder = tmp_path / "scenarios"
    folder.mkdir()
    sc_path = write_scenario(folder, 0.05)
    bag = tmp_path / "bags" / "run.mcap"
    bag.parent.mkdir()
    run_to_bag(load_scenario(sc_path), bag)
    record = load_run(bag).provenance
    assert record["scenario_file"] == os.path.join("..", "scenarios", "short.yaml")
    assert (bag.parent / record["scenario_file"]).resolve() == sc_path.resolve()
    assert record["scenario"]["duration"] == 0.05  # and the contents themselves
    # a relative path on the command line gives the same record
    cwd = os.getcwd()
    try:
        os.chdir(tmp_path)
        run_to_bag(load_scenario("scenarios/short.yaml"), "bags/again.mcap")
    finally:
        os.chdir(cwd)
    assert load_run(tmp_path / "bags" / "again.mcap").provenance["scenario_file"] == record["scenario_file"]
    assert relative_to_bag(sc_path, sc_path.parent / "x.mcap") == "short.yaml"
