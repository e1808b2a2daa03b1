"""What `railgrip run` says after a run (railgrip_ros.run.report): the real-time factor the sim reported, a line
of its own below 0.98 in real time, and a sim that stopped before the scenario's duration (exit status 1).

The bags here are batch runs with one /diagnostics message written as the sim writes its last one, so the
figures are known in advance (no timing involved)."""

from __future__ import annotations

import pytest

from conftest import PARAMS
from railgrip_core.bagio import cdr
from railgrip_core.bagio.mcap_writer import Ros2BagWriter
from railgrip_core.bagio.recording import PROVENANCE, open_topics, provenance, write_samples
from railgrip_core.runs.scenario import load_scenario, simulate
from railgrip_core.bagio.topics import DIAGNOSTICS_TOPIC
from railgrip_ros.run import REAL_TIME_FLOOR, report

SCENARIO = """\
parameters: {params}
duration: {duration}
torque: [[0.0, 0.0], [0.2, 32000.0]]
"""


def _scenario(tmp_path, duration: float):
    path = tmp_path / f"s_{duration:g}.yaml"
    path.write_text(SCENARIO.format(params=PARAMS, duration=duration))
    return load_scenario(path)


def _bag(tmp_path, duration: float, diagnostics: dict[str, str] | None):
    """A batch run of `duration` s, with the sim's last /diagnostics values if given."""
    scenario = _scenario(tmp_path, duration)
    samples, _ = simulate(scenario)
    path = tmp_path / f"run_{duration:g}.mcap"
    with Ros2BagWriter(path) as writer:
        open_topics(writer, with_diagnostics=True)
        writer.add_metadata(PROVENANCE, provenance(scenario.params, physics_rate=scenario.physics_rate,
                                                   publish_rate=scenario.publish_rate, source="test"))
        write_samples(writer, samples)
        if diagnostics is not None:
            t_ns = int(samples.time_ns[-1])
            writer.write(DIAGNOSTICS_TOPIC, t_ns,
                         cdr.encode_diagnostics(t_ns, "railgrip_sim: loop", 0, "stopped", "railgrip", diagnostics))
    return path


def test_a_complete_run_prints_the_factor_the_sim_reported(tmp_path):
    bag = _bag(tmp_path, 0.3, {"overruns": "0", "run_real_time_factor": "0.9931", "ticks": "300"})
    result = report(_scenario(tmp_path, 0.3), bag, real_time=True)
    assert result.complete
    assert "real-time factor over the run: 0.9931 (sim time / wall time from the first to the last period, " \
           "300 periods)" in result.lines
    assert not any(line.startswith(("BELOW REAL TIME", "INCOMPLETE")) for line in result.lines), result.lines


def test_a_slow_real_time_run_says_so_in_a_line_of_its_own(tmp_path):
    bag = _bag(tmp_path, 0.3, {"overruns": "151", "run_real_time_factor": "0.5012", "ticks": "300"})
    lines = report(_scenario(tmp_path, 0.3), bag, real_time=True).lines
    below = [line for line in lines if line.startswith("BELOW REAL TIME")]
    assert below == [f"BELOW REAL TIME: the run kept 0.5012x real time (< {REAL_TIME_FLOOR:g}); its wall-clock "
                     "pacing is not what a real-time rig would see"]
    # --fast asks for no real time: the same figure is printed, without the warning
    fast = report(_scenario(tmp_path, 0.3), bag, real_time=False).lines
    assert "BELOW REAL TIME" not in "\n".join(fast) and any("0.5012" in line for line in fast)


def test_a_sim_that_stopped_early_is_incomplete(tmp_path):
    bag = _bag(tmp_path, 0.3, {"overruns": "0", "run_real_time_factor": "1.0001", "ticks": "300"})
    result = report(_scenario(tmp_path, 1.0), bag, real_time=True)  # the scenario asked for 1 s
    assert not result.complete
    assert result.lines[-1] == "INCOMPLETE: the sim stopped at t = 0.3000 s of the scenario's 1 s"


def test_a_bag_without_the_figure_says_it_is_not_reported(tmp_path):
    result = report(_scenario(tmp_path, 0.3), _bag(tmp_path, 0.3, None), real_time=True)
    assert "real-time factor: not reported by the sim" in result.lines and result.complete


@pytest.mark.parametrize("missing_periods", [1, 2])
def test_one_missing_period_is_already_incomplete(tmp_path, missing_periods):
    duration = 0.3 - missing_periods * 1e-3
    bag = _bag(tmp_path, duration, {"run_real_time_factor": "1.0000", "ticks": "1"})
    assert not report(_scenario(tmp_path, 0.3), bag, real_time=False).complete
