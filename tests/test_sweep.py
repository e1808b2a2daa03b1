"""`railgrip sweep`: the varied names, the sweep file's checks, and sweeps on a 2-worker LocalCluster --
rows equal `railgrip simulate` bit for bit, a bad cell is a failed row, a SIGKILLed sweep keeps whole rows and
resumes, random draws come back from the seed, map and CSV are written, `inspect DIR` summarises."""

from __future__ import annotations

import io
import math
import os
import signal
import subprocess
import time

import numpy as np
import pytest
import yaml

from conftest import PARAMS, REPO, WAIT, needs_dask, railgrip_cmd
from railgrip_core.bagio.bag import read_bag
from railgrip_core.runs.scenario import load_scenario, simulate
from railgrip_core.sweep.metrics import METRICS, compute
from railgrip_core.sweep.results import read_rows
from railgrip_core.sweep.spec import SweepError, load_sweep
from railgrip_core.sweep.variation import scenario_for
from railgrip_core.testing import load_run

PAPER = REPO / "config" / "scenarios" / "paper_emu.yaml"
PAPER_TORQUE = [[0.0, 0.0], [4.5, 23000.0], [5.5, 13500.0], [13.7, 8000.0]]

# A short scenario for the tests that are about the machinery, not the physics: 1 s past the limit and back.
SHORT = {"parameters": str(PARAMS), "duration": 1.0, "physics_rate": 5000.0, "publish_rate": 500.0,
         "torque": [[0.0, 0.0], [0.5, 32000.0], [0.7, 0.0]]}


def write_yaml(path, doc) -> str:
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(path)


def sweep_file(tmp_path, name="sweep.yaml", scenario=None, **sections) -> str:
    base = scenario or write_yaml(tmp_path / "short.yaml", SHORT)
    return write_yaml(tmp_path / name, {"scenario": str(base), **sections})


def same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


# --- varied names: no cluster ------------------------------------------------------------------------------

def test_paths_and_torque_scale_give_the_scenario_of_the_hand_edited_file(tmp_path):
    doc = yaml.safe_load(PAPER.read_text())
    spec = load_sweep(sweep_file(tmp_path, scenario=PAPER, grid={
        "torque.1.1": [24000.0], "initial_state.vehicle_speed": [0.5], "physics_rate": [20000.0],
        "torque_scale": [1.1], "sliding_force": [17600.0]}))
    (plan,) = spec.runs()
    got = scenario_for(doc, PAPER.parent, str(PAPER), list(spec.knobs), plan.values)

    edited = dict(doc, physics_rate=20000.0, initial_state=dict(doc["initial_state"], vehicle_speed=0.5),
                  overrides={"sliding_force": 17600.0},
                  torque=[[t, m * 1.1] for t, m in [[0.0, 0.0], [4.5, 24000.0], [5.5, 13500.0], [13.7, 8000.0]]])
    expected = load_scenario(write_yaml(PAPER.parent / f".test_sweep_{os.getpid()}.yaml", edited))
    os.unlink(PAPER.parent / f".test_sweep_{os.getpid()}.yaml")
    assert got.params == expected.params and got.params.sliding_force == 17600.0
    assert got.initial_state == expected.initial_state and got.physics_rate == 20000.0
    np.testing.assert_array_equal(got.torque.step_means(1000, 1e-3), expected.torque.step_means(1000, 1e-3))
    assert doc == yaml.safe_load(PAPER.read_text()), "the base document must stay unchanged"


@pytest.mark.parametrize("grid, field, words", [
    ({"sliding_forc": [1.0]}, "grid.sliding_forc", "is not a model parameter"),
    ({"initial_state.vehicle_sped": [1.0]}, "grid.initial_state.vehicle_sped", "is not a model parameter"),
    ({"torque.9.1": [1.0]}, "grid.torque.9.1", "is not an index"),
    ({"torque.1": [1.0]}, "grid.torque.1", "names a list"),
    ({"duration.x": [1.0]}, "grid.duration.x", "is a value"),
    ({}, "grid", "non-empty mapping"),
    ({"sliding_force": []}, "grid.sliding_force", "non-empty list"),
    ({"sliding_force": [1.0, "wet"]}, "grid.sliding_force", "finite numbers"),
    ({"sliding_force": [True]}, "grid.sliding_force", "finite numbers"),
])
def test_bad_grids_are_named_errors(tmp_path, grid, field, words):
    with pytest.raises(SweepError) as err:
        load_sweep(sweep_file(tmp_path, grid=grid))
    assert err.value.field == field and words in err.value.reason, str(err.value)


@pytest.mark.parametrize("sections, field", [
    ({"random": {"samples": 3, "seed": 1, "creep_beta": {"uniform": [2.0, 1.0]}}}, "random.creep_beta"),
    ({"random": {"samples": 3, "seed": 1, "creep_beta": {"gauss": [2.0, 1.0]}}}, "random.creep_beta"),
    ({"random": {"samples": 0, "seed": 1, "creep_beta": {"uniform": [1.0, 2.0]}}}, "random.samples"),
    ({"random": {"samples": 3, "creep_beta": {"uniform": [1.0, 2.0]}}}, "random.seed"),
    ({"grid": {"mass": [1.0]}, "metrics": ["onset", "slip_events"]}, "metrics"),
    ({"grid": {"mass": [1.0]}, "map": {"x": "torque_scale"}}, "map.x"),
    ({"grid": {"mass": [1.0]}, "gird": {}}, "gird"),
])
def test_bad_sections_are_named_errors(tmp_path, sections, field):
    with pytest.raises(SweepError) as err:
        load_sweep(sweep_file(tmp_path, **sections))
    assert err.value.field == field, str(err.value)


def test_grid_and_draws_expand_in_order_and_draws_come_from_the_seed(tmp_path):
    draws = {"samples": 4, "seed": 7, "creep_beta": {"uniform": [5e-7, 9e-7]}, "adhesion_force": {"normal": [22000.0, 500.0]}}
    spec = load_sweep(sweep_file(tmp_path, grid={"torque_scale": [1.0, 1.1], "mass": [40000.0, 43000.0, 46000.0]},
                                 random=draws))
    runs = spec.runs()
    assert len(runs) == spec.n_runs == 2 * 3 * 4 and [r.run_id for r in runs] == list(range(24))
    assert [(r.values["torque_scale"], r.values["mass"]) for r in runs[::4]] == \
        [(1.0, 40000.0), (1.0, 43000.0), (1.0, 46000.0), (1.1, 40000.0), (1.1, 43000.0), (1.1, 46000.0)]
    rng = np.random.default_rng(7)  # the documented order: name by name, in file order
    beta, t0 = rng.uniform(5e-7, 9e-7, 4), rng.normal(22000.0, 500.0, 4)
    for cell in range(6):  # every cell runs the same draws
        block = runs[4 * cell:4 * cell + 4]
        assert [r.values["creep_beta"] for r in block] == list(beta)
        assert [r.values["adhesion_force"] for r in block] == list(t0)
    other = load_sweep(sweep_file(tmp_path, "other.yaml", grid={"mass": [40000.0]}, random=dict(draws, seed=8)))
    assert [r.values["creep_beta"] for r in other.runs()] != list(beta)


def test_metrics_of_the_paper_run_match_the_documented_figures():
    scenario = load_scenario(PAPER)
    samples, _ = simulate(scenario)
    m = compute(samples, scenario.params)
    assert list(m) == list(METRICS)
    # docs/model.md: onset 4.231 s at 21 630 N·m (the period ending 4.232 s), end 6.004 s, 206 events,
    # peak wheel spin 1.216 m/s
    assert m["onset_time"] == pytest.approx(4.232, abs=5e-4) and m["onset_torque"] == pytest.approx(21630, abs=5)
    assert m["vibration_end"] == pytest.approx(6.004, abs=5e-4) and m["slip_events"] == 206
    assert m["vibration_duration"] == m["vibration_end"] - m["onset_time"]
    assert m["peak_spin"] == pytest.approx(1.216, abs=1e-3)
    p = scenario.params
    assert m["adhesion_utilisation"] == np.mean(np.abs(samples.tangential_force)) / p.adhesion_force


def test_a_vehicle_run_is_measured_per_axle_and_summed_up_as_the_vehicle(tmp_path):
    """The load-transfer EMU: the vehicle's onset is its first axle's, its events all axles' together; a dotted
    path varies a vehicle key."""
    from railgrip_core.runs.scenario import simulate_vehicle
    from railgrip_core.model.solver import Samples
    from railgrip_core.sweep.task import RunTask, run_task
    doc = yaml.safe_load((REPO / "config" / "scenarios" / "emu_full_load_transfer.yaml").read_text())
    doc.update(parameters=str(PARAMS), duration=4.0, physics_rate=5000.0)
    base = write_yaml(tmp_path / "lt.yaml", doc)
    spec = load_sweep(sweep_file(tmp_path, scenario=base, grid={"vehicle.mass": [172000.0, 150000.0]}))
    scenario = scenario_for(doc, tmp_path, base, list(spec.knobs), spec.runs()[1].values)
    assert scenario.vehicle.body_mass == 150000.0
    samples, plant = simulate_vehicle(scenario)
    per_axle = [compute(Samples.of_axle(samples, i), a.params) for i, a in enumerate(scenario.vehicle.axles)]
    result = run_task(RunTask(1, scenario, tuple(METRICS), None))
    assert result.status == "ok", result.error
    row = result.metrics
    onsets = [m["onset_time"] for m in per_axle if not math.isnan(m["onset_time"])]
    assert row["onset_time"] == min(onsets) == per_axle[0]["onset_time"]  # the unloaded leading axle first
    assert row["onset_torque"] == per_axle[0]["onset_torque"]
    assert row["slip_events"] == sum(m["slip_events"] for m in per_axle) > 0
    assert row["peak_spin"] == max(m["peak_spin"] for m in per_axle)


# --- on a cluster ------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def client():
    if not __import__("conftest").HAVE_DASK:
        pytest.skip("Dask is not installed")
    from railgrip_core.sweep.cluster import dask_client
    with dask_client(workers=2) as c:
        yield c


def run_in_process(spec_path, out, client, **kw):
    from railgrip_core.sweep.runner import run_sweep
    return run_sweep(load_sweep(spec_path), out, client, progress_stream=io.StringIO(), **kw)


@needs_dask
def test_workers_are_processes_without_rclpy(client):
    info = client.run(eval, "(__import__('os').getpid(), 'rclpy' in __import__('sys').modules)")
    assert len(info) == 2 and os.getpid() not in {pid for pid, _ in info.values()}
    assert not any(loaded for _, loaded in info.values())


@needs_dask
def test_a_bad_value_is_a_failed_row_and_the_others_go_on(client, tmp_path):
    spec = sweep_file(tmp_path, grid={"sliding_force": [13200.0, 30000.0, 17600.0], "publish_rate": [500.0, 300.0]})
    out = tmp_path / "out"
    outcome = run_in_process(spec, out, client)
    rows = {int(r["run"]): r for r in read_rows(out / "results.csv")}
    assert sorted(rows) == list(range(6)) and outcome.failed == 4
    for r in rows.values():
        bad = float(r["sliding_force"]) == 30000.0 or float(r["publish_rate"]) == 300.0
        assert (r["status"] == "failed") == bad, r
        if not bad:
            assert r["error"] == "" and math.isfinite(float(r["onset_time"]))
        elif float(r["sliding_force"]) == 30000.0:
            assert "sliding_force" in r["error"] and "30000.0" in r["error"] and r["onset_time"] == ""
        else:
            assert "publish_rate" in r["error"]
    png = out / "map.png"  # the command's last step; called here as the command calls it
    from railgrip_core.sweep.plot import write_map
    write_map(load_sweep(spec), out, png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


@needs_dask
def test_random_draws_are_reproducible_from_the_seed(client, tmp_path):
    draws = {"samples": 6, "seed": 3, "creep_beta": {"uniform": [5e-7, 9e-7]},
             "sliding_force": {"uniform": [11000.0, 20000.0]}}
    spec = sweep_file(tmp_path, random=draws, metrics=["onset_time", "slip_events", "peak_spin"])
    tables = []
    for name in ("a", "b"):
        run_in_process(spec, tmp_path / name, client)
        rows = sorted(read_rows(tmp_path / name / "results.csv"), key=lambda r: int(r["run"]))
        tables.append([{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows])
    assert tables[0] == tables[1] and len(tables[0]) == 6
    assert all(r["status"] == "ok" for r in tables[0])
    beta = [float(r["creep_beta"]) for r in tables[0]]
    assert beta == list(np.random.default_rng(3).uniform(5e-7, 9e-7, 6))
    # the draws matter: different T01 give different slip counts
    assert len({r["slip_events"] for r in tables[0]}) > 1
    from railgrip_core.sweep.plot import write_map
    write_map(load_sweep(spec), tmp_path / "a", tmp_path / "a" / "map.png")  # histograms for random draws
    assert (tmp_path / "a" / "map.png").stat().st_size > 10_000


@needs_dask
@pytest.mark.slow
def test_a_row_equals_railgrip_simulate_bit_for_bit(railgrip, tmp_path):
    """The paper scenario, varied by a model parameter, a dotted path and torque_scale; the row against the
    `railgrip simulate` bag of the hand-edited scenario (metrics recomputed from the bag), and the sweep's own
    bag (--bags) against simulate's, sample for sample."""
    spec = sweep_file(tmp_path, scenario=PAPER, grid={
        "sliding_force": [17600.0], "torque.2.1": [13500.0, 15000.0], "torque_scale": [1.05]})
    out = tmp_path / "out"
    r = railgrip("sweep", spec, "--out", out, "--workers", "2", "--bags", timeout=300)
    assert r.returncode == 0, r.stderr
    assert "2 runs (2 now, 0 done before), 0 failed" in r.stdout
    rows = {int(row["run"]): row for row in read_rows(out / "results.csv")}
    doc = yaml.safe_load(PAPER.read_text())
    doc["parameters"] = str(PARAMS)
    for run_id, fall_to in ((1, 15000.0),):  # run 0 (the table as it is) only shows that the path matters
        torque = [list(row) for row in PAPER_TORQUE]
        torque[2][1] = fall_to
        edited = dict(doc, torque=[[t, m * 1.05] for t, m in torque])
        bag = tmp_path / f"simulate_{run_id}.mcap"
        done = railgrip("simulate", write_yaml(tmp_path / f"edited_{run_id}.yaml", edited), "--out", bag,
                        "--set", "sliding_force=17600.0")
        assert done.returncode == 0, done.stderr
        run = load_run(bag)
        expected = compute(run.samples(), run.params)
        row = rows[run_id]
        assert row["status"] == "ok"
        for name, value in expected.items():
            assert same(float(row[name]), value), (run_id, name, row[name], value)
        ours, theirs = read_bag(out / "bags" / f"run_{run_id:06d}.mcap"), read_bag(bag)
        assert sorted(ours.topics) == sorted(theirs.topics)
        for topic in theirs.topics:
            np.testing.assert_array_equal(ours[topic].log_time_ns, theirs[topic].log_time_ns)
            np.testing.assert_array_equal(ours[topic].values, theirs[topic].values)
    assert rows[0]["vibration_end"] != rows[1]["vibration_end"]  # the path changed the run
    assert (out / "map.png").stat().st_size > 10_000 and (out / "sweep.yaml").read_text() == open(spec).read()
    inspect = railgrip("inspect", out)
    assert inspect.returncode == 0, inspect.stderr
    assert "runs: 2 of 2 done, 2 ok, 0 failed" in inspect.stdout and "onset_torque: min" in inspect.stdout


@needs_dask
@pytest.mark.slow
def test_a_sigkilled_sweep_keeps_whole_rows_and_resume_runs_the_rest(railgrip, ros_env, tmp_path):
    # four quick runs, then four long ones (200 s of sim time each, 1 M steps): the kill lands while they run
    spec = sweep_file(tmp_path, grid={"duration": [0.2, 200.0], "initial_state.tangential_force": [0.0, 1.0, 2.0, 3.0]},
                      metrics=["onset_time", "slip_events"])
    out = tmp_path / "out"
    proc = subprocess.Popen(railgrip_cmd("sweep", spec, "--out", out, "--workers", "2"), env=ros_env, cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        end = time.monotonic() + WAIT
        while time.monotonic() < end and proc.poll() is None:
            if (out / "results.csv").exists() and (out / "results.csv").read_bytes().count(b"\n") >= 1 + 4:
                break
            time.sleep(0.01)
        assert proc.poll() is None, "the sweep ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    before = (out / "results.csv").read_bytes()
    assert before.endswith(b"\n")
    lines = before.decode().splitlines()
    header = lines[0].split(",")
    assert all(len(line.split(",")) == len(header) for line in lines)  # no torn line
    done = [int(line.split(",")[0]) for line in lines[1:]]
    assert 4 <= len(done) < 8 and len(set(done)) == len(done)

    r = railgrip("sweep", spec, "--out", out, "--workers", "2", "--resume", timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"8 runs ({8 - len(done)} now, {len(done)} done before), 0 failed" in r.stdout
    after = (out / "results.csv").read_bytes()
    assert after.startswith(before)  # the rows done are kept as they were, not run again
    assert sorted(int(r["run"]) for r in read_rows(out / "results.csv")) == list(range(8))
    again = railgrip("sweep", spec, "--out", out, "--workers", "2")
    assert again.returncode == 2 and "--resume" in again.stderr
    other = railgrip("sweep", sweep_file(tmp_path, "other.yaml", grid={"duration": [0.2]}), "--out", out, "--resume")
    assert other.returncode == 2 and "another sweep file" in other.stderr


@pytest.mark.parametrize("sections, words", [
    ({"grid": {"sliding_forc": [1.0]}}, "`grid.sliding_forc` is not a model parameter"),
    ({"grid": {}}, "`grid` must be a non-empty mapping"),
    ({"grid": {"sliding_force": ["wet"]}}, "`grid.sliding_force` must hold finite numbers only"),
])
def test_bad_sweep_files_exit_2_before_any_run(railgrip, tmp_path, sections, words):
    out = tmp_path / "out"
    r = railgrip("sweep", sweep_file(tmp_path, **sections), "--out", out)
    assert r.returncode == 2 and words in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()


@needs_dask
def test_an_unreachable_scheduler_exits_2_before_any_run(railgrip, tmp_path):
    out = tmp_path / "out"
    r = railgrip("sweep", sweep_file(tmp_path, grid={"mass": [43000.0]}), "--out", out,
                 "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "1")
    assert r.returncode == 2 and "cannot reach the Dask scheduler tcp://127.0.0.1:1" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()
