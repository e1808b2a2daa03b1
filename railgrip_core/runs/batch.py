"""`railgrip simulate SCENARIO --out FILE.mcap [--set NAME=VALUE ...]`: a scenario headless, as fast as the
machine allows, written as the same bag the live node records (same topics, types, layout)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from .events import paper_threshold_axle, paper_threshold_motor, quasi_static_threshold, slip_onset, vibration_intervals
from ..errors import RailgripError
from ..bagio.mcap_writer import Ros2BagWriter
from ..bagio.recording import (PROVENANCE, open_topics, open_vehicle_topics, provenance, write_samples,
                               write_traction_demand, write_vehicle_samples)
from .scenario import Scenario, load_scenario, simulate, simulate_vehicle, vehicle_provenance_record
from ..bagio.output_path import check_output_path, relative_to_bag


def parse_set(items: list[str]) -> dict[str, str]:
    """NAME=VALUE pairs; values stay strings here and are checked (and named) by the parameter loader."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise RailgripError(f"--set takes NAME=VALUE, got {item!r}")
        out[name.strip()] = value.strip()
    return out


def run_to_bag(scenario: Scenario, out: str | Path, progress=None):
    """Simulate and write the bag; returns the samples and the simulator (a Plant for a vehicle scenario)."""
    if scenario.is_vehicle:
        return _vehicle_to_bag(scenario, out, progress)
    samples, sim = simulate(scenario, progress)
    with Ros2BagWriter(out) as writer:
        open_topics(writer)
        # provenance first: a bag cut short still says how it was made
        writer.add_metadata(PROVENANCE, provenance(
            scenario.params, physics_rate=scenario.physics_rate, publish_rate=scenario.publish_rate,
            source="railgrip simulate", scenario=scenario.raw,
            extra={"scenario_file": scenario_reference(scenario.source, out),
                   "initial_state": scenario.initial_state._asdict()}))
        write_samples(writer, samples)
    return samples, sim


def vehicle_provenance(scenario: Scenario) -> dict:
    """The vehicle-layout provenance entries of a vehicle scenario (railgrip_core.bagio.recording.provenance)."""
    return vehicle_provenance_record(scenario.vehicle, scenario.raw)


def _vehicle_to_bag(scenario: Scenario, out, progress):
    samples, plant = simulate_vehicle(scenario, progress)
    loop = getattr(plant, "closed_loop", None)
    with Ros2BagWriter(out) as writer:
        open_vehicle_topics(writer, scenario.vehicle.n_axles, with_traction_demand=loop is not None)
        writer.add_metadata(PROVENANCE, provenance(
            scenario.params, physics_rate=scenario.physics_rate, publish_rate=scenario.publish_rate,
            source="railgrip simulate", scenario=scenario.raw, vehicle=vehicle_provenance(scenario),
            extra={"scenario_file": scenario_reference(scenario.source, out),
                   "initial_state": scenario.initial_state._asdict()}))
        write_vehicle_samples(writer, samples)
        if loop is not None:  # the driver's demand for each period, sent at its start as `railgrip drive` does
            write_traction_demand(writer, samples.time_ns - int(round(1e9 / scenario.publish_rate)),
                                  loop.driver_demand[:, 0])
    return samples, plant


def vehicle_summary_lines(scenario: Scenario, samples) -> list[str]:
    """Per axle: the first slip and the vibration intervals (the vehicle run's summary).  Slip events are read
    from the per-period slip flag, so two slips within one publish period count once: the line names the rate."""
    lines = []
    firsts = []
    for i in range(samples.n_axles):
        onset = slip_onset(samples.t, samples.slipped[:, i], samples.applied_torque[:, i],
                           samples.tangential_force[:, i])
        if onset is None:
            lines.append(f"axle {i + 1}: no frictional slip, the contact adhered throughout")
            continue
        firsts.append((onset.time, i + 1))
        intervals = vibration_intervals(samples.t, samples.slipped[:, i], samples.tangential_force[:, i])
        lines.append(f"axle {i + 1}: first slip at t = {onset.time:.3f} s, x = "
                     f"{float(samples.vehicle_position[int(round(onset.time * scenario.publish_rate)) - 1]):.2f} m, "
                     f"M = {onset.torque:.0f} N·m; {sum(iv.events for iv in intervals)} slip events in "
                     f"{len(intervals)} interval{'s' if len(intervals) != 1 else ''} (counted in "
                     f"{1e3 / scenario.publish_rate:g} ms publish periods)")
    order = " -> ".join(f"axle {k}" for _, k in sorted(firsts))
    if scenario.controller is not None:
        lines.insert(0, f"controller: {scenario.controller.name or type(scenario.controller).__name__} at "
                        f"{scenario.controller.rate:g} Hz")
    head = [f"vehicle: {samples.n_axles} axles on {scenario.vehicle.body_mass:.0f} kg; final v = "
            f"{samples.vehicle_speed[-1]:.3f} m/s at x = {samples.vehicle_position[-1]:.1f} m"]
    if order:
        head.append(f"slip order: {order}")
    return head + lines
def scenario_reference(source: str, bag: str | Path) -> str:
    """How provenance names the scenario file: relative to the bag's directory (the contents are stored
    beside it); a scenario not read from a file keeps its label ("<memory>")."""
    return relative_to_bag(source, bag) if os.path.isfile(source) else source


def summary_lines(scenario: Scenario, samples) -> list[str]:
    if scenario.is_vehicle:
        return vehicle_summary_lines(scenario, samples)
    p = scenario.params
    lines = [f"adhesion limit: paper M0 = {paper_threshold_motor(p):.0f} N·m at the motor "
             f"({paper_threshold_axle(p):.0f} N·m at the axle); quasi-static threshold from (7a)-(7c) = "
             f"{quasi_static_threshold(p):.0f} N·m at the axle"]
    onset = slip_onset(samples.t, samples.slipped, samples.applied_torque, samples.tangential_force)
    if onset is None:
        lines.append("no frictional slip: the contact adhered throughout")
        return lines
    lines.append(f"onset of friction slip: t = {onset.time:.3f} s at M = {onset.torque:.0f} N·m")
    lines += [iv.describe() for iv in vibration_intervals(samples.t, samples.slipped, samples.tangential_force)]
    return lines


def _progress_bar():
    if not sys.stderr.isatty():
        return None

    def show(fraction: float) -> None:
        filled = int(40 * fraction)
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (40 - filled)}] {100 * fraction:5.1f} %")
        if fraction >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="railgrip simulate", description=__doc__)
    parser.add_argument("scenario", help="scenario YAML file")
    parser.add_argument("--out", required=True, help="bag to write (.mcap)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override a model parameter (repeatable), e.g. --set friction_decay_velocity=1.0")
    parser.add_argument("--overwrite", action="store_true", help="replace BAG if it exists (default: refuse)")
    args = parser.parse_args(argv)
    try:
        check_output_path(args.out, "--out", args.overwrite)
        scenario = load_scenario(args.scenario, parse_set(args.set))
        for note in scenario.notes:
            print(f"note: {note}")
        start = time.perf_counter()
        samples, _ = run_to_bag(scenario, args.out, _progress_bar())
        wall = time.perf_counter() - start
    except (RailgripError, ValueError, OSError) as err:
        print(f"railgrip simulate: {err}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}: {len(samples)} samples, {scenario.duration:g} s simulated in {wall:.2f} s "
          f"({scenario.duration / wall:.1f}x real time)")
    for line in summary_lines(scenario, samples):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
