"""`railgrip run SCENARIO --out BAG [--fast] [--plot PNG]`: a scenario through DDS, recorded, summarised.

Starts the sim node and the driver as two processes that talk only over DDS (the environment's
ROS_DOMAIN_ID).  The scenario's rates, parameters (with its overrides and --set) and initial state reach the
sim through a temporary params file; the sim records itself to BAG (lossless), holds sim time 0 until the
driver's first command, stops at the scenario's duration and finishes the bag.  Then the onset summary is
printed (onset time and torque, vibration intervals, the paper's M0 and the quasi-static threshold).

Both modes run the sim in lock-step: it queues the driver's commands and holds the k-th over the k-th publish
period, and the driver keeps `--lookahead` periods of the profile ahead of /clock.  So the recorded
applied_torque equals the driver's period mean, i.e. the profile P/2 = half a publish period earlier (checked
and printed as "command lag"), whatever the load of the machine.  Real time (default): the sim is paced at
real_time_factor 1; should the driver ever fall behind, the sim waits for it rather than run on with a stale
torque: the ticks that waited count as late, and the ones after catch up with the schedule.  `--fast`: real_time_factor 0, as fast as the two processes go.
The summary ends with the real-time factor the run kept (sim time / wall time from the first to the last
period, the sim's `/diagnostics` value `run_real_time_factor`, also in the bag), a line of its own when a
real-time run fell below 0.98, and exit status 1 when the sim stopped before the scenario's duration.
A vehicle scenario (any of railgrip_core.runs.scenario.VEHICLE_KEYS): the sim gets `vehicle_file` = the scenario and
simulates the whole vehicle; the driver sends each axle's demand on `axle_<k>/torque_cmd`, in lock-step (a period
runs when every axle has its command), and the summary is per axle.

`--arrays` (a vehicle scenario) runs the whole stack on the all-axle topics: the sim publishes and records only its
arrays (`per_axle_topics` false, `array_topics` true), the driver sends one `commands` array per period, and
an anti-slip node takes `sensors/axles/wheel_speed` and sends `commands`.  The bag loads, inspects and
re-simulates like any other.

A scenario with a `controller:` adds the anti-slip node (`railgrip antislip`) between them, in lock-step too:
the driver publishes `traction_demand`, the controller each axle's `torque_cmd`.  A controller of your own
node is not in lock-step: run `railgrip sim` and publish `torque_cmd` (README).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import yaml

from railgrip_core.errors import RailgripError
from railgrip_core.bagio.output_path import check_output_path
from railgrip_core.model.params import NODE_NAME
from railgrip_core.runs.scenario import Scenario, load_scenario
from railgrip_core.bagio.topics import TRACTION_DEMAND_TOPIC

from .stopping import install, no_bag_line


def params_document(scenario: Scenario, bag: str, *, fast: bool, scenario_file: str,
                    realtime_priority: int = 0, overwrite: bool = False, arrays: bool = False) -> dict:
    """The sim's params file for a scenario run; `arrays`: the all-axle topics instead of the per-axle ones."""
    values: dict[str, object] = {k: float(v) for k, v in scenario.params.as_dict().items() if v is not None}
    init = scenario.initial_state
    values.update({
        "physics_rate": float(scenario.physics_rate), "publish_rate": float(scenario.publish_rate),
        "initial_vehicle_speed": float(init.vehicle_speed), "initial_wheel_speed": float(init.wheel_speed),
        "initial_tangential_force": float(init.tangential_force),
        "record_path": bag, "record_overwrite": bool(overwrite), "stop_time": float(scenario.duration),
        "real_time_factor": 0.0 if fast else 1.0, "lockstep": True, "wait_for_command": True,
        "scenario_file": scenario_file, "realtime_priority": int(realtime_priority),
        "vehicle_file": scenario_file if scenario.is_vehicle else "",
    })
    if arrays:
        values.update({"per_axle_topics": False, "array_topics": True})
    return {NODE_NAME: {"ros__parameters": values}}


def driver_topics(scenario: Scenario) -> list[str]:
    """Where the driver publishes its demand: [] = the sim's own command topics; with a controller in the
    scenario, `traction_demand`, which the anti-slip node turns into each axle's `torque_cmd`."""
    return [TRACTION_DEMAND_TOPIC] if scenario.controller is not None else []


def antislip_command(scenario: Scenario, scenario_file: str, log: list[str], arrays: bool = False) -> list[str]:
    """The anti-slip node between driver and sim, in lock-step with them: it takes the k-th demand for period k
    and sends every axle a command for every period (the controller decides at its own rate); `arrays`: on the
    all-axle topics."""
    n_axles = scenario.vehicle.n_axles
    radius = scenario.vehicle.axles[0].params.wheel_radius
    return _railgrip("antislip", "--params", scenario_file, "--vehicle", scenario.parameters_file,
                     "--ros-args", "-p", f"n_axles:={n_axles}", "-p", f"wheel_radius:={radius!r}",
                     "-p", f"publish_rate:={float(scenario.publish_rate)!r}", "-p", "demand_per_period:=true",
                     "-p", "publish_every_sample:=true", "-p", "lockstep:=true",
                     "-p", f"array_topics:={str(arrays).lower()}", *log[1:])


def _railgrip(*args: str) -> list[str]:
    return [sys.executable, "-m", "railgrip_ros.cli", *args]


def _stop(proc: subprocess.Popen, grace: float = 10.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="railgrip run", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenario", help="scenario YAML file")
    parser.add_argument("--out", required=True, help="bag the sim records to (.mcap); an existing one is refused")
    parser.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    parser.add_argument("--fast", action="store_true", help="lock-step, as fast as possible")
    parser.add_argument("--plot", metavar="PNG", help="also write the Figs. 6-8 style plot")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="override a model parameter")
    parser.add_argument("--rt-priority", type=int, default=0, metavar="N",
                        help="SCHED_FIFO priority for the sim's loop thread in real time, its other threads and the "
                             "driver's one below (0 = off)")
    parser.add_argument("--lookahead", type=int, default=20, metavar="N",
                        help="periods of commands the driver keeps ahead of /clock (default 20; 0 = one DDS round "
                             "trip per period)")
    parser.add_argument("--arrays", action="store_true",
                        help="a vehicle scenario on the all-axle topics: the sim publishes and records its arrays "
                             "only, the driver (or the anti-slip node) sends one `commands` array per period")
    parser.add_argument("--log-level", default="warn", help="ROS log level of the two nodes (default warn)")
    args = parser.parse_args(argv)
    from railgrip_core.runs.batch import parse_set  # the same NAME=VALUE rules as `railgrip simulate`

    try:
        out = check_output_path(args.out, "--out", args.overwrite)
        scenario = load_scenario(args.scenario, parse_set(args.set))
    except (RailgripError, ValueError) as err:
        print(f"railgrip run: {err}", file=sys.stderr)
        return 2
    if args.arrays and not scenario.is_vehicle:
        print(f"railgrip run: --arrays needs a vehicle scenario (the all-axle topics are the vehicle layout's); "
              f"{args.scenario} has none of the vehicle keys", file=sys.stderr)
        return 2
    for note in scenario.notes:
        print(f"note: {note}")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    if os.path.exists(out):  # --overwrite: gone now, so a run stopped before the sim opened its bag leaves none
        os.remove(out)
    stop = install()  # the process's stop event (cli installed it first): SIGINT and SIGTERM end the run cleanly
    log = ["--ros-args", "--log-level", args.log_level]
    with tempfile.TemporaryDirectory(prefix="railgrip_run_") as tmp:
        params_file = Path(tmp) / "railgrip_sim.yaml"
        params_file.write_text(yaml.safe_dump(params_document(
            scenario, out, fast=args.fast, scenario_file=os.path.abspath(args.scenario),
            realtime_priority=args.rt_priority, overwrite=args.overwrite, arrays=args.arrays), sort_keys=False))
        mode = ("lock-step, as fast as possible" if args.fast else "real time") + \
            (", all-axle arrays" if args.arrays else "")
        print(f"railgrip run: {scenario.duration:g} s of {args.scenario} ({mode}) -> {out}", flush=True)
        start = time.monotonic()
        sim = subprocess.Popen(_railgrip("sim", "--ros-args", "--params-file", str(params_file), *log[1:]))
        ahead = ["--lookahead", str(args.lookahead), "--rt-priority", str(max(args.rt_priority - 1, 0) if not args.fast else 0)]
        topics = [arg for topic in driver_topics(scenario) for arg in ("--topic", topic)]
        if args.arrays and scenario.controller is None:
            topics = ["--arrays"]
        controller = None
        if scenario.controller is not None:  # up before the driver's first demand
            controller = subprocess.Popen(antislip_command(scenario, os.path.abspath(args.scenario), log,
                                                           arrays=args.arrays))
        driver = subprocess.Popen(_railgrip("drive", args.scenario, "--use-sim-time", *ahead, *topics, *log))
        while sim.poll() is None and not stop.is_set():
            if driver.poll() not in (None, 0):
                print(f"railgrip run: the driver failed (exit {driver.returncode}); stopping the sim",
                      file=sys.stderr)
                break
            stop.wait(0.1)
        interrupted = stop.is_set()
        _stop(sim)
        _stop(driver)
        if controller is not None:
            _stop(controller)
        wall = time.monotonic() - start
    if sim.returncode not in (0, None):
        print(f"railgrip run: the sim exited with status {sim.returncode}", file=sys.stderr)
        return 2
    if interrupted and not os.path.exists(out):  # stopped before the sim had opened its bag
        print(no_bag_line("railgrip run"), file=sys.stderr)
        return 130
    try:
        result = report(scenario, out, real_time=not args.fast)
    except RailgripError as err:
        print(f"railgrip run: {err}", file=sys.stderr)
        return 2
    print(f"{'interrupted: ' if interrupted else ''}{wall:.1f} s wall")
    for line in result.lines:
        print(line)
    if args.plot:
        from railgrip_core.analysis.plot import plot_bag
        try:
            plot_bag(out, args.plot)
        except (RailgripError, ImportError) as err:
            print(f"railgrip run: no plot: {err}", file=sys.stderr)
            return 2
        print(f"plot: {args.plot}")
    if interrupted:
        return 130
    if not result.complete:
        return 1
    return 0


@dataclass(frozen=True)
class RunReport:
    """What `railgrip run` prints after a run, and whether the sim reached the scenario's duration."""

    lines: list[str]
    complete: bool


REAL_TIME_FLOOR = 0.98  # a real-time run that kept less than this factor says so in a line of its own


def report(scenario: Scenario, bag: str, *, real_time: bool) -> RunReport:
    """The summary of a recorded run, then its real-time factor and whether it is complete (one line each
    when it fell short: below REAL_TIME_FLOOR in a real-time run; stopped before the scenario's duration)."""
    lines, t_last, diag = vehicle_summary(scenario, bag) if scenario.is_vehicle else summary(scenario, bag)
    rtf = diag.get("run_real_time_factor")
    if rtf is None:
        lines.append("real-time factor: not reported by the sim")
    else:
        lines.append(f"real-time factor over the run: {float(rtf):.4f} (sim time / wall time from the first to "
                     f"the last period, {diag.get('ticks', '?')} periods)")
        if real_time and float(rtf) < REAL_TIME_FLOOR:
            lines.append(f"BELOW REAL TIME: the run kept {float(rtf):.4f}x real time (< {REAL_TIME_FLOOR:g}); "
                         f"its wall-clock pacing is not what a real-time rig would see")
    period = 1.0 / scenario.publish_rate
    complete = t_last >= scenario.duration - 0.5 * period
    if not complete:
        lines.append(f"INCOMPLETE: the sim stopped at t = {t_last:.4f} s of the scenario's {scenario.duration:g} s")
    return RunReport(lines, complete)


def _last_diagnostics(run) -> dict[str, str]:
    """The values of the last /diagnostics message in the bag (the sim's final one), {} if there is none."""
    diag = run.topics.get("/diagnostics")
    if diag is None or not len(diag.values):
        return {}
    return {kv["key"]: kv["value"] for kv in diag.values[-1]["status"][0]["values"]}


def summary(scenario: Scenario, bag: str) -> tuple[list[str], float, dict[str, str]]:
    """The onset summary of a recorded single-axle run and how closely the recorded torque followed the
    profile; the last sample's sim time [s]; the sim's last /diagnostics values."""
    from railgrip_core.bagio.bag import read_bag
    from railgrip_core.runs.batch import summary_lines

    run = read_bag(bag)
    t = run["slip_state"].t
    samples = SimpleNamespace(t=t, slipped=run["slip_state"].values, applied_torque=run["applied_torque"].values,
                              tangential_force=run["tangential_force"].values)
    lines = [f"{len(t)} samples recorded, sim time {t[-1] if len(t) else 0.0:.3f} s; "
             f"{len(run['torque_cmd'].t) if 'torque_cmd' in run else 0} commands"]
    lines += summary_lines(scenario, samples)
    if len(t):
        period = 1.0 / scenario.publish_rate
        edges = t - period
        expected = (scenario.torque.integral(t) - scenario.torque.integral(np.maximum(edges, 0.0))) / period
        err = np.abs(samples.applied_torque - expected)
        worst = int(np.argmax(err))
        lines.append(f"command lag: applied torque = the profile's mean over the period before each sample "
                     f"(lag {period * 500:.2f} ms); worst deviation {err[worst]:.1f} N·m at t = {t[worst]:.3f} s, "
                     f"{int(np.count_nonzero(err > 1.0))} of {len(t)} samples off by more than 1 N·m "
                     f"(commands later than their period)")
    values = _last_diagnostics(run)
    if values:
        lines.append(late_ticks_line(values.get("overruns"), len(t), values.get("loop_period_p99_ms", "?")))
    return lines, float(t[-1]) if len(t) else 0.0, values


class _Columns(SimpleNamespace):
    def __len__(self) -> int:
        return len(self.t)


def vehicle_summary(scenario: Scenario, bag: str) -> tuple[list[str], float, dict[str, str]]:
    """Per axle: first slip, where, and the vibration intervals (batch.vehicle_summary_lines on the bag); the
    last sample's sim time [s]; the sim's last /diagnostics values."""
    from railgrip_core.runs.batch import vehicle_summary_lines
    from railgrip_core.runs.run import load_run

    run = load_run(bag)
    axles = [run.axle(k) for k in range(1, run.n_axles + 1)]
    columns = _Columns(t=run.t, n_axles=run.n_axles, vehicle_speed=run.vehicle_speed,
                       vehicle_position=run.vehicle_position,
                       **{name: np.column_stack([getattr(a, field) for a in axles]) for name, field in
                          (("slipped", "slip_state"), ("applied_torque", "applied_torque"),
                           ("tangential_force", "tangential_force"))})
    commands = sum(len(a.torque_cmd.values) for a in axles)
    lines = [f"{len(run.t)} samples recorded, sim time {run.t[-1] if len(run.t) else 0.0:.3f} s; "
             f"{commands} commands on {run.n_axles} axles"]
    lines += vehicle_summary_lines(scenario, columns) if len(run.t) else []
    values = _last_diagnostics(run)
    if values:
        lines.append(late_ticks_line(values.get("overruns"), len(run.t), values.get("loop_period_p99_ms", "?")))
    return lines, float(run.t[-1]) if len(run.t) else 0.0, values


def late_ticks_line(overruns: str | None, ticks: int, p99_ms: str) -> str:
    """The demo's real-time figure: ticks that started more than one period late, as a share of the run."""
    if overruns is None or not ticks:
        return "late ticks: not reported by the sim"
    late = int(overruns)
    return (f"late ticks: {late} of {ticks} ({late / ticks * 100:.2f} %) started more than one period late "
            f"(period p99 {p99_ms} ms in the last second; a lock-step tick that waited for its command counts too); "
            f"in lock-step every period still gets its own command, so the recorded physics do not depend on "
            f"lateness, only the wall-clock pacing does")


if __name__ == "__main__":
    sys.exit(main())
