"""A loaded run is bag reading, not a test helper: `railgrip_core.runs.run` reads a bag, and the tools that read
bags (`inspect`, the controller study, the pytest plugin's fixture) do so without importing the pytest helper
module `railgrip_core.testing`, which re-exports the run for users' tests."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from conftest import REPO

from railgrip_core.runs import run as runs
from railgrip_core import testing

# inspect of a controlled vehicle bag loads the run (its closed-loop metrics); the study tables load runs too
READERS = textwrap.dedent("""\
    import contextlib, io, sys
    from railgrip_core.analysis import inspect_cmd
    from railgrip_core.studies import bag_study

    with contextlib.redirect_stdout(io.StringIO()):
        assert inspect_cmd.main([sys.argv[1]]) == 0
    rows = bag_study.table_rows([sys.argv[1]])
    assert len(rows) > 2, rows
    print("testing imported:", "railgrip_core.testing" in sys.modules)
""")


def test_bag_readers_do_not_import_the_test_helpers():
    bag = REPO / "bags" / "control" / "emu_wet_reduce_on_slip.mcap"
    r = subprocess.run([sys.executable, "-c", READERS, str(bag)], cwd=REPO, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert "testing imported: False" in r.stdout, r.stdout + r.stderr


def test_testing_re_exports_the_run():
    """User code written against `railgrip_core.testing` keeps working: the same objects, not copies."""
    assert testing.load_run is runs.load_run
    assert testing.Run is runs.Run
    assert testing.Axle is runs.Axle and testing.Series is runs.Series and testing.RunWarning is runs.RunWarning
    run = testing.load_run(REPO / "bags" / "paper_emu.mcap")
    assert isinstance(run, runs.Run) and run.n_axles == 1


# --- one re-simulation: the same rule for a recorded parameter change on either layout --------------------

def _with_change(src, dst, at_ns: int, values: dict[str, str]):
    """A copy of bag `src` with a parameter change recorded at sim time `at_ns` [ns], as the node records one."""
    from railgrip_core.bagio.bag import iter_messages
    from railgrip_core.bagio.mcap_writer import Ros2BagWriter
    from railgrip_core.bagio.recording import PROVENANCE

    original = runs.load_run(src)
    with Ros2BagWriter(dst) as w:
        for topic, msgtype in {m.topic: m.msgtype for m in iter_messages(src)}.items():
            w.add_topic(topic, msgtype)
        w.add_metadata(PROVENANCE, original.metadata[PROVENANCE])
        w.add_metadata(f"{PROVENANCE}.set_parameters@{at_ns}", values)
        for m in iter_messages(src):
            w.write(m.topic, m.log_time_ns, m.data)
    return runs.load_run(dst)


@pytest.mark.parametrize("bag", ["paper_emu.mcap", "control/emu_wet_open_loop.mcap"])
def test_a_recorded_change_off_a_period_boundary_or_out_of_range_is_refused_on_either_layout(bag, tmp_path):
    from railgrip_core.errors import BagError
    from railgrip_core.model.solver import rate_to_period_ns, steps_per_sample

    src = REPO / "bags" / bag
    run = runs.load_run(src)
    period_ns = rate_to_period_ns(run.publish_rate, "publish_rate")
    step_ns = period_ns // steps_per_sample(run.physics_rate, run.publish_rate)  # one physics step
    off = _with_change(src, tmp_path / "off.mcap", 100 * period_ns + step_ns, {"adhesion_force": "15000.0"})
    with pytest.raises(BagError, match=rf"off\.mcap: parameter change at {100 * period_ns + step_ns} ns is not at "
                                       r"a publish-period boundary"):
        testing.resimulate(off, "commands")
    bad = _with_change(src, tmp_path / "bad.mcap", 100 * period_ns, {"adhesion_force": "-1.0"})
    with pytest.raises(BagError, match=r"bad\.mcap: recorded parameter change at .* s is invalid: .*adhesion_force"):
        testing.resimulate(bad, "commands")


# --- inspect: the recorded vehicle as a table -------------------------------------------------------------

def test_inspect_shows_the_recorded_vehicle_as_a_short_table():
    from railgrip_core.analysis.inspect_cmd import report, text

    lines = text(report(str(REPO / "bags" / "emu_full_wet_patch.mcap")))
    at = lines.index("  vehicle: body 172000 kg, 4 axles (parameters as `params` below but where an axle "
                     "overrides them)")
    assert lines[at + 1].split() == ["axle", "position", "[m]", "load", "transfer", "overrides"]
    rows = [line.split() for line in lines[at + 2:at + 6]]
    assert rows == [["1", "0.00", "0", "-"], ["2", "2.50", "0", "-"], ["3", "68.00", "0", "-"],
                    ["4", "70.50", "0", "-"]]
    assert max(len(line) for line in lines if not line.startswith("  params:")) < 200  # no JSON line of the axles


def test_the_vehicle_table_lists_what_each_axle_overrides():
    from railgrip_core.analysis.report import vehicle_table

    params = {"adhesion_force": 22000.0, "wheel_radius": 0.42}
    record = {"mass": 86000.0, "axles": [
        {"params": dict(params), "position": 0.0, "load_transfer": -0.05},
        {"params": {**params, "adhesion_force": 15000.0, "wheel_radius": 0.4}, "position": 2.5, "load_transfer": 0.05}]}
    lines = vehicle_table(record, params)
    assert lines[0].startswith("vehicle: body 86000 kg, 2 axles")
    assert lines[2].split() == ["1", "0.00", "-0.05", "-"]
    assert lines[3].split() == ["2", "2.50", "0.05", "adhesion_force=15000,", "wheel_radius=0.4"]
    assert vehicle_table({"axles": "?"}, params) == ['vehicle: {"axles": "?"}']  # unreadable: shown as it is
