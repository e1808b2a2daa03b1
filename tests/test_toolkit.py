"""The user's test toolkit (railgrip_core.testing, the pytest plugin) on bags written by the batch path into
tmp_path: no ROS needed.  The reference bags themselves are tested in test_bags.py."""

from __future__ import annotations

import dataclasses
import re
import struct
from pathlib import Path

import numpy as np
import pytest

from railgrip_core.bagio import cdr
from railgrip_core import testing
from railgrip_core.runs.events import slip_onset, vibration_intervals
from railgrip_core.bagio.bag import BagRecoveryWarning, iter_messages
from railgrip_core.runs.batch import run_to_bag
from railgrip_core.errors import BagError
from railgrip_core.bagio.mcap_writer import Ros2BagWriter
from railgrip_core.bagio.recording import PROVENANCE, open_topics, provenance, write_samples
from railgrip_core.runs.scenario import load_scenario
from railgrip_core.model.solver import Simulator, steps_per_sample
from railgrip_core.testing import (assert_matches_resimulation, assert_no_slip, assert_vibration_onset,
                                   assert_vibrations_end, load_run, resimulate, resimulation_input)

pytest_plugins = ["pytester"]

SCENARIOS = Path(__file__).resolve().parent.parent / "config" / "scenarios"


@pytest.fixture(scope="session")
def made(tmp_path_factory):
    """Batch bags of the paper and the below-threshold scenarios, with their in-memory samples."""
    out = {}
    folder = tmp_path_factory.mktemp("toolkit_bags")
    for name in ("paper_emu", "below_threshold"):
        scenario = load_scenario(SCENARIOS / f"{name}.yaml")
        path = folder / f"{name}.mcap"
        samples, _ = run_to_bag(scenario, path)
        out[name] = (path, scenario, samples)
    return out


@pytest.fixture(scope="session")
def paper(made):
    return load_run(made["paper_emu"][0])


@pytest.fixture(scope="session")
def below(made):
    return load_run(made["below_threshold"][0])


def write_bag(path, scenario, samples, *, commands=(), params=None, extra=None, rename=None):
    """A bag as a recorder writes it: provenance first (so a cut file keeps it), then the samples and
    optional (arrival time [ns], torque) commands in time order.  `params` replaces the recorded parameters;
    `rename(topic)` moves topics (namespaces)."""
    rename = rename or (lambda topic: topic)
    staging = Path(str(path) + ".staging.mcap")
    with Ros2BagWriter(staging) as inner:
        open_topics(inner)
        write_samples(inner, samples)
        for t_ns, value in commands:
            inner.write("/torque_cmd", int(t_ns), cdr.encode_float64(float(value)))
    with Ros2BagWriter(path) as writer:
        writer.add_metadata(PROVENANCE, provenance(
            params or scenario.params, physics_rate=scenario.physics_rate, publish_rate=scenario.publish_rate,
            source="test", scenario=scenario.raw,
            extra={"initial_state": scenario.initial_state._asdict(), **(extra or {})}))
        declared = set()
        for msg in iter_messages(staging):
            topic = rename(msg.topic)
            if topic not in declared:
                writer.add_topic(topic, msg.msgtype)
                declared.add(topic)
            writer.write(topic, msg.log_time_ns, msg.data)
    staging.unlink()
    return path


# --- loading ---------------------------------------------------------------------------------------------

def test_load_run_gives_the_simulated_arrays_bit_for_bit_on_sim_time(made, paper):
    _, scenario, samples = made["paper_emu"]
    assert len(paper) == scenario.n_samples() == 13700
    np.testing.assert_array_equal(paper.time_ns, samples.time_ns)
    np.testing.assert_array_equal(paper.time_ns, np.arange(1, 13701) * 1_000_000)  # period ends [ns]
    np.testing.assert_allclose(paper.t, np.arange(1, 13701) * 1e-3, rtol=0, atol=1e-12)
    for field in ("wheel_speed", "vehicle_speed", "tangential_force", "slip_velocity", "applied_torque"):
        np.testing.assert_array_equal(getattr(paper, field), getattr(samples, field), err_msg=field)
    np.testing.assert_array_equal(paper.slip_state, samples.slipped)
    assert paper.slip_state.dtype == np.uint8
    np.testing.assert_allclose(paper.clock, paper.t, rtol=0, atol=1e-12)
    assert len(paper.torque_cmd) == 0 and not paper.recovered and paper.namespace == ""


def test_provenance_is_exposed(made, paper):
    _, scenario, _ = made["paper_emu"]
    assert paper.params == scenario.params
    assert (paper.physics_rate, paper.publish_rate) == (10000.0, 1000.0)
    assert paper.initial_state == scenario.initial_state
    assert paper.scenario["torque"] == scenario.raw["torque"]
    assert paper.railgrip_version == "0.1.0" and paper.source == "railgrip simulate"
    assert paper.provenance["scenario_file"].endswith("paper_emu.yaml")


def test_namespaced_bag_is_read_and_the_namespace_can_be_chosen(made, tmp_path):
    path, scenario, samples = made["below_threshold"]
    two = write_bag(tmp_path / "two.mcap", scenario, samples,
                    rename=lambda t: t if t in ("/clock", "/diagnostics") else f"/ws1{t}")
    run = load_run(two)
    assert run.namespace == "/ws1" and len(run) == len(samples)
    np.testing.assert_array_equal(run.tangential_force, samples.tangential_force)
    assert load_run(two, namespace="ws1").namespace == "/ws1"
    with pytest.raises(BagError, match=r"two\.mcap: no state topics under namespace '/ws2'.*'/ws1'"):
        load_run(two, namespace="/ws2")


# --- helpers and assertions ------------------------------------------------------------------------------

def test_helpers_agree_with_the_analysis_on_the_in_memory_samples(made, paper):
    _, _, s = made["paper_emu"]
    expected = slip_onset(s.t, s.slipped, s.applied_torque, s.tangential_force)
    assert testing.onset(paper) == expected
    assert testing.onset_time(paper) == expected.time and testing.onset_torque(paper) == expected.torque
    intervals = vibration_intervals(s.t, s.slipped, s.tangential_force)
    assert testing.vibration_intervals(paper) == intervals
    assert testing.vibrations_end(paper) == intervals[-1].end
    assert testing.dominant_frequency(paper) == intervals[0].dominant_frequency
    assert 50.0 < testing.dominant_frequency(paper) < 500.0  # stick-slip, not the 1 kHz sampling or drift


def test_helpers_on_a_run_without_slip(below):
    assert testing.onset(below) is None and testing.onset_time(below) is None
    assert testing.vibration_intervals(below) == [] and testing.vibrations_end(below) is None
    assert np.isnan(testing.dominant_frequency(below))


def test_assertions_pass_where_the_paper_run_puts_its_events(paper):
    found = assert_vibration_onset(paper, between=(4.0, 4.5))
    assert found == testing.onset(paper)
    assert assert_vibrations_end(paper, between=(5.7, 6.3)) == testing.vibrations_end(paper)


def test_onset_failure_says_when_and_at_what_torque_it_was_found(paper):
    o = testing.onset(paper)
    with pytest.raises(AssertionError) as err:
        assert_vibration_onset(paper, between=(4.5, 5.0))
    assert str(err.value) == (f"paper_emu.mcap: expected vibration onset in [4.5, 5] s, found onset at "
                              f"{o.time:.3f} s at M = {o.torque:.0f} N·m (T = {o.force:.0f} N)")


def test_onset_failure_on_a_run_without_slip_gives_the_peak_force_against_t0(below):
    peak = np.max(np.abs(below.tangential_force))
    ratio = peak / below.params.adhesion_force
    assert 0.8 < ratio < 0.95  # the scenario's own promise: near, but below, the limit
    with pytest.raises(AssertionError, match=re.escape(
            f"expected vibration onset in [4, 4.5] s, found no slip at all; peak |T| was {peak:.0f} N = "
            f"{ratio:.2f} T0")):
        assert_vibration_onset(below, between=(4.0, 4.5))


def test_no_slip_passes_below_the_limit_and_fails_with_the_onset_above_it(below, paper):
    assert_no_slip(below)
    o = testing.onset(paper)
    with pytest.raises(AssertionError, match=re.escape(
            f"expected no slip, found onset at {o.time:.3f} s at M = {o.torque:.0f} N·m;")) as err:
        assert_no_slip(paper)
    assert "1 vibration interval" in str(err.value)


def test_vibrations_end_failures_say_what_was_found(paper, below, made, tmp_path):
    end = testing.vibrations_end(paper)
    with pytest.raises(AssertionError, match=re.escape(f"found them ending at {end:.3f} s at M = ")):
        assert_vibrations_end(paper, between=(4.0, 5.0))
    with pytest.raises(AssertionError, match="found no slip at all; peak"):
        assert_vibrations_end(below, between=(5.7, 6.3))
    # a recording that stops while the contact still vibrates has no end to find
    _, scenario, _ = made["paper_emu"]
    short = dataclasses.replace(scenario, duration=5.0)
    run_to_bag(short, tmp_path / "short.mcap")
    run = load_run(tmp_path / "short.mcap")
    assert testing.vibrations_end(run) is None
    with pytest.raises(AssertionError, match=r"found vibrations still going at the end of the run \(last slip "
                                             r"at 5\.000 s, run ends at 5\.000 s\)"):
        assert_vibrations_end(run, between=(4.5, 5.0))


@pytest.mark.parametrize("between", [(4.5, 4.0), (float("nan"), 1.0), "4.0", (1.0,)])
def test_bad_windows_are_named(paper, between):
    with pytest.raises(ValueError, match="`between` must be"):
        assert_vibration_onset(paper, between=between)


# --- re-simulation --------------------------------------------------------------------------------------

def test_scenario_input_reproduces_a_batch_bag_bit_for_bit(paper):
    sim = resimulate(paper, input="scenario")
    for field in ("wheel_speed", "vehicle_speed", "tangential_force", "slip_velocity", "applied_torque"):
        np.testing.assert_array_equal(getattr(sim, field), getattr(paper, field), err_msg=field)
    np.testing.assert_array_equal(sim.slipped, paper.slip_state)
    assert assert_matches_resimulation(paper, input="scenario") == "scenario"


@pytest.mark.parametrize("name", ["paper_emu", "below_threshold"])
def test_zero_order_hold_of_applied_torque_matches_within_the_stated_tolerances(made, name):
    run = load_run(made[name][0])
    torques, used = resimulation_input(run)
    assert used == "applied_torque"  # a batch bag has no commands
    per = steps_per_sample(run.physics_rate, run.publish_rate)
    np.testing.assert_array_equal(torques[per - 1::per], run.applied_torque)  # the hold's defining property
    assert assert_matches_resimulation(run) == "applied_torque"


def test_resimulation_with_other_parameters_fails_and_names_what_differs(made, tmp_path):
    path, scenario, samples = made["paper_emu"]
    wrong = scenario.params.replace(adhesion_force=scenario.params.adhesion_force * 1.02)
    run = load_run(write_bag(tmp_path / "wrong.mcap", scenario, samples, params=wrong))
    with pytest.raises(AssertionError, match=r"(?s)wrong\.mcap: re-simulation \(input 'applied_torque'\) does not "
                                             r"reproduce the recording:\n  .*onset at") as err:
        assert_matches_resimulation(run)
    with pytest.raises(AssertionError, match="bit-identical expected"):
        assert_matches_resimulation(run, input="scenario")
    assert "wheel_speed" in str(err.value) or "tangential_force" in str(err.value)


def node_like_run(scenario, rng, n_commands=400):
    """Simulate what the node does: commands arrive at random physics-step boundaries (any step of a period)
    and apply from that step on; applied_torque is sampled at period ends.  Returns (samples, commands)."""
    per = scenario.steps_per_sample
    n_steps = scenario.n_samples() * per
    sim = Simulator(scenario.params, scenario.physics_rate, scenario.initial_state)
    steps = np.sort(rng.choice(np.arange(1, n_steps), size=n_commands, replace=False))
    values = scenario.torque(steps * sim.dt) + rng.normal(0.0, 50.0, n_commands)
    index = np.searchsorted(steps, np.arange(n_steps), side="right") - 1
    torques = np.where(index >= 0, values[np.maximum(index, 0)], 0.0)
    return sim.advance(torques, per), [(int(k) * sim.dt_ns, float(v)) for k, v in zip(steps, values)]


def test_commands_rebuild_the_exact_per_step_input_and_reproduce_bit_for_bit(made, tmp_path):
    _, scenario, _ = made["paper_emu"]
    scenario = dataclasses.replace(scenario, duration=6.5)
    samples, commands = node_like_run(scenario, np.random.default_rng(7))
    run = load_run(write_bag(tmp_path / "node.mcap", scenario, samples, commands=commands))
    assert testing.onset(run) is not None  # the test covers stick-slip, not only adhesion
    assert len(run.torque_cmd) == len(commands)
    torques, used = resimulation_input(run)
    assert used == "commands"
    sim = resimulate(run)
    np.testing.assert_array_equal(sim.tangential_force, run.tangential_force)
    np.testing.assert_array_equal(sim.slipped, run.slip_state)
    assert assert_matches_resimulation(run) == "commands"
    # the zero-order hold misses the commands' mid-period changes but stays within its tolerances
    assert assert_matches_resimulation(run, input="applied_torque") == "applied_torque"


def test_commands_that_do_not_explain_applied_torque_are_not_used_as_exact(made, tmp_path):
    _, scenario, _ = made["paper_emu"]
    scenario = dataclasses.replace(scenario, duration=3.0)
    samples, commands = node_like_run(scenario, np.random.default_rng(3), n_commands=100)
    lost = commands[:40] + commands[41:]  # one command the recorder never saw
    run = load_run(write_bag(tmp_path / "lost.mcap", scenario, samples, commands=lost))
    assert resimulation_input(run)[1] == "applied_torque"
    with pytest.raises(BagError, match=r"lost\.mcap: has torque_cmd messages that do not reproduce the "
                                       r"recorded applied_torque"):
        resimulate(run, input="commands")


def test_bag_without_provenance_cannot_be_resimulated_and_says_why(made, tmp_path):
    _, _, samples = made["below_threshold"]
    with Ros2BagWriter(tmp_path / "bare.mcap") as writer:
        open_topics(writer)
        write_samples(writer, samples)
    run = load_run(tmp_path / "bare.mcap")
    assert run.params is None and run.provenance == {}
    assert_no_slip(run)  # the assertions need no provenance...
    with pytest.raises(BagError, match=r"bare\.mcap: has no `railgrip` provenance record"):
        resimulate(run)  # ...re-simulation does


# --- bad bags through the toolkit -----------------------------------------------------------------------

def chunk_offsets(data: bytes) -> list[int]:
    """Offsets of the Chunk records (opcode 0x06) of an MCAP file."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, length = struct.unpack_from("<BQ", data, pos)
        if op == 0x06:
            out.append(pos)
        if op == 0x02:
            break
        pos += 9 + length
    return out


@pytest.fixture(scope="session")
def bad_bags(made, tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("bad_bags")
    path, scenario, samples = made["below_threshold"]
    good = Path(path).read_bytes()
    bags = {}
    bags["empty"] = tmp_path / "empty.mcap"
    bags["empty"].write_bytes(b"")
    bags["corrupt"] = tmp_path / "corrupt.mcap"
    damaged = bytearray(good)
    inside = chunk_offsets(good)[1] + 200  # in the compressed data of the second chunk
    for k in range(inside, inside + 64):
        damaged[k] ^= 0x5A
    bags["corrupt"].write_bytes(bytes(damaged))
    bags["not_mcap"] = tmp_path / "notes.mcap"
    bags["not_mcap"].write_text("these are my notes, not a bag\n")
    bags["foreign"] = tmp_path / "foreign.mcap"
    with Ros2BagWriter(bags["foreign"]) as writer:
        writer.add_topic("/chatter", "std_msgs/msg/Float64")
        writer.write("/chatter", 1000, cdr.encode_float64(1.0))
    bags["only_commands"] = tmp_path / "only_commands.mcap"
    with Ros2BagWriter(bags["only_commands"]) as writer:
        writer.add_topic("torque_cmd", "std_msgs/msg/Float64")
        writer.write("torque_cmd", 1000, cdr.encode_float64(1.0))
    bags["missing"] = tmp_path / "missing.mcap"
    # cut as a killed recorder leaves it: provenance first (as a recorder writes it), then 2/3 of the file
    whole = write_bag(tmp_path / "whole.mcap", scenario, samples)
    data = whole.read_bytes()
    bags["truncated"] = tmp_path / "truncated.mcap"
    bags["truncated"].write_bytes(data[: len(data) * 2 // 3])
    return bags


@pytest.mark.parametrize("kind, match", [
    ("empty", "empty file"), ("corrupt", "corrupt MCAP"), ("not_mcap", "not an MCAP file"),
    ("foreign", r"not a railgrip bag: no railgrip topic among \['/chatter'\]"),
    ("only_commands", r"no railgrip state topics"), ("missing", "no such file")])
def test_bad_bags_give_a_bag_error_naming_the_file_and_the_problem(bad_bags, kind, match):
    path = bad_bags[kind]
    with pytest.raises(BagError, match=match) as err:
        load_run(path)
    assert str(err.value).startswith(str(path) + ": ")


def test_truncated_bag_is_recovered_up_to_its_last_complete_chunk_with_a_warning(bad_bags, below):
    with pytest.warns(BagRecoveryWarning, match=r"truncated\.mcap: file was cut"):
        run = load_run(bad_bags["truncated"])
    assert run.recovered and run.notes
    assert 0 < len(run) < len(below)
    # a prefix of the run, every state topic on the same periods (a chunk can end mid-period)
    np.testing.assert_array_equal(run.time_ns, below.time_ns[: len(run)])
    np.testing.assert_array_equal(run.tangential_force, below.tangential_force[: len(run)])
    np.testing.assert_array_equal(run.applied_torque, below.applied_torque[: len(run)])
    assert_matches_resimulation(run)  # the recovered prefix is still a valid, re-simulable run


def test_a_state_topic_missing_periods_mid_run_is_dropped_with_a_warning(made, tmp_path):
    path, scenario, samples = made["below_threshold"]
    gappy = tmp_path / "gappy.mcap"
    with Ros2BagWriter(gappy) as writer:
        open_topics(writer)
        for msg in iter_messages(path):
            if not (msg.topic == "/tangential_force" and 2_000_000_000 < msg.log_time_ns <= 2_003_000_000):
                writer.write(msg.topic, msg.log_time_ns, msg.data)
        writer.add_metadata(PROVENANCE, load_run(path).metadata[PROVENANCE])
    with pytest.warns(testing.RunWarning, match=r"3 publish periods lack some state topic \(/tangential_force\)"):
        run = load_run(gappy)
    assert len(run) == len(samples) - 3
    assert 2.001 not in np.round(run.t, 6)
    assert assert_matches_resimulation(run) == "applied_torque"  # gaps in the record do not break it


# --- the pytest plugin ----------------------------------------------------------------------------------

USER_TEST = """
import pytest
from railgrip_core.testing import assert_no_slip

@pytest.mark.railgrip_bags({globs})
def test_grip(railgrip_bag, railgrip_bag_path):
    assert railgrip_bag.path == str(railgrip_bag_path)
    assert_no_slip(railgrip_bag)
"""


def copy_bags(pytester, made, names):
    folder = pytester.path / "bags"
    folder.mkdir(exist_ok=True)
    for name in names:
        (folder / f"{name}.mcap").write_bytes(Path(made[name][0]).read_bytes())
    return folder


def test_marker_parametrizes_over_a_folder_and_failures_read_as_the_toolkit_words_them(pytester, made):
    copy_bags(pytester, made, ["paper_emu", "below_threshold"])
    pytester.makepyfile(test_user=USER_TEST.format(globs='"bags/*.mcap"'))
    result = pytester.runpytest_subprocess("-v")  # the plugin comes in by its pytest11 entry point
    result.assert_outcomes(passed=1, failed=1)
    result.stdout.fnmatch_lines(["*test_grip?below_threshold.mcap? PASSED*", "*test_grip?paper_emu.mcap? FAILED*",
                                 "*AssertionError: paper_emu.mcap: expected no slip, found onset at *"])


def test_option_replaces_the_marker_and_unmatched_globs_skip_with_a_reason(pytester, made):
    copy_bags(pytester, made, ["below_threshold"])
    pytester.makepyfile(test_user=USER_TEST.format(globs='"nowhere/*.mcap"'))
    result = pytester.runpytest_inprocess("-rs")
    result.assert_outcomes(skipped=1)
    result.stdout.fnmatch_lines(["*no bags match 'nowhere/*.mcap'*"])
    result = pytester.runpytest_inprocess("--railgrip-bags", "bags/below*.mcap")
    result.assert_outcomes(passed=1)


def test_fixture_without_a_choice_of_bags_is_a_usage_error(pytester):
    pytester.makepyfile(test_user="def test_x(railgrip_bag):\n    pass\n")
    result = pytester.runpytest_inprocess()
    assert result.ret != 0
    result.stdout.fnmatch_lines(["*uses `railgrip_bag` but no bags were chosen: add @pytest.mark.railgrip_bags*"])


def test_bad_bags_fail_their_test_cleanly_and_a_cut_one_runs_with_a_warning(pytester, made, bad_bags):
    folder = copy_bags(pytester, made, [])
    for kind in ("empty", "foreign", "corrupt", "truncated"):
        (folder / bad_bags[kind].name).write_bytes(bad_bags[kind].read_bytes())
    pytester.makepyfile(test_user=USER_TEST.format(globs='"bags/*.mcap"'))
    result = pytester.runpytest_inprocess("-W", "default")
    result.assert_outcomes(passed=1, errors=3)  # a bag that cannot be read fails the test's setup
    text = result.stdout.str()
    for kind, why in (("empty", "empty file"), ("foreign", "not a railgrip bag"), ("corrupt", "corrupt MCAP")):
        assert re.search(rf"railgrip bag unusable: \S*{kind}\.mcap: {why}", text), (kind, text)
    assert "Traceback" not in text and "bag.py" not in text  # no frames from inside the reader
    assert "BagRecoveryWarning" in text and "truncated.mcap: file was cut" in text


def node_ticks(scenario, commands, *, timeout_s, ramp_rate, max_torque, changes=()):
    """An independent, tick-by-tick imitation of railgrip_ros.sim_node (its `_torques` and the parameter
    callback): commands (arrival period, value) are taken between ticks; after `timeout_s` of sim time without
    one the torque ramps to zero; `changes` (period, {name: value}) land between ticks too."""
    per = scenario.steps_per_sample
    sim = Simulator(scenario.params, scenario.physics_rate, scenario.initial_state)
    pending, changes = dict(commands), dict(changes)
    cmd, cmd_time, applied, parts = 0.0, None, 0.0, []
    timeout_ns, drop = int(round(timeout_s * 1e9)), ramp_rate * sim.dt
    for tick in range(scenario.n_samples()):
        if tick in changes:
            sim.set_params(sim.params.replace(**changes[tick]))
        if tick in pending and np.isfinite(pending[tick]):
            cmd, cmd_time = min(max(pending[tick], -max_torque), max_torque), sim.time_ns
        torques, m = [], applied
        for i in range(per):
            if cmd_time is not None and sim.time_ns + i * sim.dt_ns - cmd_time >= timeout_ns:
                m = float(np.copysign(max(abs(m) - drop, 0.0), m))
            else:
                m = cmd
            torques.append(m)
        applied = m
        parts.append(sim.advance(torques, per))
    from railgrip_core.runs.scenario import concat_samples
    return concat_samples(parts)


def test_commands_with_a_timeout_a_clamp_a_bad_value_and_a_wet_patch_reproduce_bit_for_bit(made, tmp_path):
    _, scenario, _ = made["paper_emu"]
    scenario = dataclasses.replace(scenario, duration=6.3)
    period_ns = int(1e9 / scenario.publish_rate)
    commands = {k: float(scenario.torque(k * 1e-3)) for k in range(0, 5200, 10)}  # a 100 Hz driver ...
    commands[3000] = 99_000.0  # ... one command beyond max_torque
    commands[3010] = float("nan")  # ... one the node ignores
    # ... then silent from 5.19 s: timeout after 0.5 s, ramp to zero
    wet = {"adhesion_force": 25309.8, "sliding_force": 10123.92}
    samples = node_ticks(scenario, commands, timeout_s=0.5, ramp_rate=50000.0, max_torque=60000.0,
                         changes=[(4500, wet)])
    assert samples.applied_torque[-1] == 0.0 and 0.0 < samples.applied_torque[5750] < samples.applied_torque[5600]
    path = write_bag(tmp_path / "node_ticks.mcap", scenario, samples,
                     commands=[(k * period_ns, v) for k, v in commands.items()],
                     extra={"settings": {"max_torque": 60000.0, "command_timeout": 0.5,
                                         "timeout_ramp_rate": 50000.0}})
    with Ros2BagWriter(tmp_path / "with_change.mcap") as writer:  # the node's record of the change
        writer.add_metadata(f"{PROVENANCE}.set_parameters@{4500 * period_ns}", {k: repr(v) for k, v in wet.items()})
        for name, record in load_run(path).metadata.items():
            if name != "rosbag2":
                writer.add_metadata(name, record)
        open_topics(writer)
        for msg in iter_messages(path):
            writer.write(msg.topic, msg.log_time_ns, msg.data)
    run = load_run(tmp_path / "with_change.mcap")
    assert testing.parameter_changes(run) == [(4500 * period_ns, wet)]
    assert assert_matches_resimulation(run) == "commands"
    # without the recorded change the same bag does not re-simulate: the wet patch matters
    run_without = load_run(path)
    with pytest.raises(AssertionError, match="bit-identical expected"):
        assert_matches_resimulation(run_without)
