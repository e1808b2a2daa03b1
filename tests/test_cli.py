"""The `railgrip` command end to end: run (both modes), inspect, play, record, simulate, error exits."""

from __future__ import annotations

import json
import signal

import numpy as np
import pytest

from conftest import REPO, needs_ros, output, wait_for
from railgrip_core.bagio.bag import read_bag
from railgrip_core.runs.scenario import load_scenario

SCENARIO = """\
parameters: {params}
duration: {duration}
torque: [[0.0, 0.0], [0.5, 32000.0], [0.7, 0.0]]
"""


@pytest.fixture
def scenario(tmp_path):
    """A short run past the adhesion limit and back: slip, vibrations, re-adhesion."""
    def make(duration: float = 1.0):
        path = tmp_path / f"short_{duration:g}.yaml"
        path.write_text(SCENARIO.format(params=REPO / "config" / "emu_bo2222bo.yaml", duration=duration))
        return path
    return make


def test_help_and_unknown_command(railgrip):
    r = railgrip("--help")
    assert r.returncode == 0 and "inspect" in r.stdout and "simulate" in r.stdout
    r = railgrip("frobnicate")
    assert r.returncode == 2 and "unknown command" in r.stderr


@needs_ros
@pytest.mark.ros
def test_run_fast_matches_the_profile_and_prints_the_onset(railgrip, scenario, tmp_path):
    sc = scenario(1.0)
    bag, png = tmp_path / "run.mcap", tmp_path / "run.png"
    r = railgrip("run", sc, "--out", bag, "--fast", "--plot", png, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "onset of friction slip: t = " in r.stdout and "quasi-static threshold" in r.stdout
    assert "vibrations" in r.stdout and png.stat().st_size > 10_000
    run = read_bag(bag)
    t, m = run["applied_torque"].t, run["applied_torque"].values
    assert len(t) == 1000 and np.all(np.diff(run["applied_torque"].log_time_ns) == 1_000_000)
    # lock-step: each period holds the profile's mean over it, so the recorded torque is the profile lagged by
    # half a period on the linear pieces, exactly
    profile = load_scenario(sc).torque
    expected = (profile.integral(t) - profile.integral(t - 1e-3)) / 1e-3
    np.testing.assert_allclose(m, expected, rtol=0, atol=1e-6)
    # the same physics as the headless batch path (same command impulses period by period: close, not equal,
    # since the batch applies the per-step means)
    assert "onset of friction slip: t = 0.3" in r.stdout
    prov = json.loads(run.metadata["railgrip"]["settings"])
    assert prov["lockstep"] is True and prov["stop_time"] == 1.0
    # paths as seen from the bag's directory, none of this machine's absolute ones
    assert prov["record_path"] == "run.mcap"
    scenario_file = run.metadata["railgrip"]["scenario_file"]
    assert not scenario_file.startswith("/") and (bag.parent / scenario_file).resolve() == sc.resolve()
    # the real-time factor printed is the sim's own, from the last /diagnostics in the bag, over all 1000 periods
    last = {kv["key"]: kv["value"] for kv in run["/diagnostics"].values[-1]["status"][0]["values"]}
    assert last["ticks"] == "1000" and float(last["run_real_time_factor"]) > 0.0
    assert (f"real-time factor over the run: {last['run_real_time_factor']} (sim time / wall time from the first "
            f"to the last period, 1000 periods)") in r.stdout.splitlines()
    assert "BELOW REAL TIME" not in r.stdout and "INCOMPLETE" not in r.stdout  # --fast asks for no real time
    # the sim's own split of a tick's CPU (figures, not verdicts: only that they are there and measured)
    assert float(last["cpu_per_tick_ms"]) > 0.0 and float(last["stage_step_us"]) > 0.0
    assert all(f"stage_{name}_us" in last for name in ("take", "step", "encode", "publish", "bag"))


@needs_ros
@pytest.mark.ros
def test_run_real_time_records_the_whole_scenario(railgrip, scenario, tmp_path):
    sc = scenario(1.0)
    bag = tmp_path / "rt.mcap"
    r = railgrip("run", sc, "--out", bag, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    run = read_bag(bag)
    assert len(run["/clock"].t) == 1000 and run["/clock"].t[-1] == pytest.approx(1.0)
    assert run["torque_cmd"].values.max() > 30000.0  # the driver's profile reached the sim
    assert "onset of friction slip" in r.stdout
    # lock-step in real time too: every period got its own command, however loaded the machine
    assert "0 of 1000 samples off by more than 1 N·m" in r.stdout, r.stdout
    settings = json.loads(run.metadata["railgrip"]["settings"])
    assert settings["real_time_factor"] == 1.0 and settings["lockstep"] is True


def test_inspect_reports_and_json(railgrip, scenario, tmp_path):
    bag = tmp_path / "batch.mcap"
    r = railgrip("simulate", scenario(1.0), "--out", bag)  # the batch path, through the same command
    assert r.returncode == 0, r.stderr
    r = railgrip("inspect", bag, "--json")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["topics"]["/wheel_speed"]["count"] == 1000 and rep["duration_s"] == pytest.approx(0.999)
    assert 0.3 < rep["onset"]["time_s"] < 0.5 and rep["vibration_intervals"]
    assert rep["thresholds"]["quasi_static_axle_Nm"] > rep["thresholds"]["paper_M0_axle_Nm"]
    assert rep["provenance"]["source"] == "railgrip simulate"
    png = tmp_path / "i.png"
    r = railgrip("inspect", bag, "--plot", png)
    assert r.returncode == 0 and "onset of friction slip" in r.stdout and png.stat().st_size > 10_000


@pytest.mark.parametrize("content", [b"", b"not a bag at all", b"\x89MCAP0\r\n" + b"\x00" * 40])
def test_inspect_bad_bag_is_one_line_and_exit_2(railgrip, tmp_path, content):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    r = railgrip("inspect", bad)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().count("\n") == 0 and str(bad) in r.stderr


def test_bad_scenario_and_missing_files_exit_2(railgrip, tmp_path):
    for args in (("run", tmp_path / "none.yaml", "--out", tmp_path / "x.mcap"),
                 ("drive", tmp_path / "none.yaml"), ("play", tmp_path / "none.mcap"),
                 ("simulate", tmp_path / "none.yaml", "--out", tmp_path / "x.mcap")):
        r = railgrip(*args)
        assert r.returncode == 2, args
        assert "Traceback" not in r.stderr and r.stderr.strip().count("\n") == 0, r.stderr


@needs_ros
@pytest.mark.ros
def test_play_republishes_and_record_captures_it(railgrip, start_railgrip, scenario, tmp_path):
    src = tmp_path / "src.mcap"
    assert railgrip("simulate", scenario(1.0), "--out", src).returncode == 0
    out = tmp_path / "rec.mcap"
    rec = start_railgrip("record", "--out", out, "wheel_speed", "slip_state", "/clock", "--use-sim-time")
    wait_for(lambda: "recording to" in output(rec) or rec.poll() is not None, "the recorder to start")
    play = start_railgrip("play", src, "--rate", "2.0", "--topics", "wheel_speed", "slip_state", "--clock",
                          "--wait-for-subscribers", "30", "--delay", "0.5")
    assert play.wait(120) == 0, output(play)
    wait_for(lambda: out.exists(), "the recording")
    rec.send_signal(signal.SIGINT)
    assert rec.wait(30) == 0, output(rec)
    original, copy = read_bag(src), read_bag(out)
    got = copy["/wheel_speed"].values
    # the replayed bytes are the stored ones, every message, in order (play waited for the recorder to match;
    # `record` found the topics by discovery and stored them under their absolute names)
    np.testing.assert_array_equal(got, original["wheel_speed"].values)
    np.testing.assert_array_equal(copy["/slip_state"].values, original["slip_state"].values)
    # --use-sim-time: the recorder stamps with the latest /clock it has taken, which play published from the
    # bag's log times: sim time (within the bag's 1 s, not ~1.8e18 ns of wall time), in receipt order.  How far a
    # stamp trails the original is the recorder's backlog: play keeps a deep reliable history so a recorder
    # that falls behind loses nothing (test_replay.py), and catches up later, so no closeness is asserted.
    lt = copy["/wheel_speed"].log_time_ns
    assert 0 <= lt.min() and lt.max() <= original["wheel_speed"].log_time_ns[-1]
    assert np.all(np.diff(lt) >= 0)

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([out], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == "/wheel_speed"]
        values = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages(connections=conns)]
    np.testing.assert_array_equal(values, got)


@needs_ros
@pytest.mark.ros
def test_record_sigterm_finishes_the_file(start_railgrip, tmp_path):
    out = tmp_path / "empty.mcap"
    rec = start_railgrip("record", "--out", out)
    wait_for(lambda: out.exists() and out.stat().st_size > 0, "the recorder's file")
    rec.send_signal(signal.SIGTERM)
    assert rec.wait(30) == 0, output(rec)
    from railgrip_core.bagio.bag import bag_topics

    bag_topics(out)  # a finished file (no recovery warning turned into an error below)
    assert out.read_bytes().endswith(b"\x89MCAP0\r\n")
