"""`railgrip inspect BAG [--json] [--plot PNG]`: what a bag holds and what happened in it.

Topics with types and counts, duration, the onset of frictional slip (time, applied torque, force), the
vibration intervals with their dominant frequency, the adhesion thresholds (the paper's M0 and the
quasi-static one, from the recorded parameters) and the `railgrip` provenance record.  A bag cut by a killed
recorder is read up to its last complete chunk and said so.  Needs no ROS: it works with the core install alone.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import warnings

from .analysis import (paper_threshold_axle, paper_threshold_motor, quasi_static_threshold, slip_onset,
                       vibration_intervals)
from .bag import BagRecoveryWarning, bag_topics, read_bag
from .errors import BagError, RailgripError
from .params import GRIP_FIELDS
from .recording import PROVENANCE, params_from_provenance, recorded_controller
from .vehicle_report import interval_record, vehicle_reports, vehicle_text
from .sweep.summary import inspect_sweep, is_sweep_dir


def report(path: str) -> dict:
    """Everything `inspect` prints, as plain data."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", BagRecoveryWarning)
        topics = bag_topics(path)
        run = read_bag(path, require_railgrip=False)
    notes = sorted({str(w.message) for w in caught})
    starts = [int(s.log_time_ns[0]) for s in run.topics.values() if len(s.log_time_ns)]
    ends = [int(s.log_time_ns[-1]) for s in run.topics.values() if len(s.log_time_ns)]
    out: dict = {
        "path": run.path, "recovered": run.recovered, "notes": notes,
        "topics": {t: {"type": ty, "count": n} for t, (ty, n) in sorted(topics.items())},
        "messages": sum(n for _, n in topics.values()),
        "start_s": min(starts) * 1e-9 if starts else None,
        "duration_s": (max(ends) - min(starts)) * 1e-9 if starts else 0.0,
    }
    record = run.metadata.get(PROVENANCE)
    params = None
    if record:
        prov = {}
        for key, value in record.items():
            try:
                prov[key] = json.loads(value)
            except ValueError:
                prov[key] = value
        out["provenance"] = prov
        try:
            params = params_from_provenance(record)
        except (RailgripError, ValueError, KeyError, TypeError):
            params = None
    changes = {k: v for k, v in run.metadata.items() if k.startswith(PROVENANCE + ".")}
    if changes:
        out["parameter_changes"] = changes
    if params is not None and None not in (getattr(params, k) for k in GRIP_FIELDS):  # the paper's law's thresholds
        out["thresholds"] = {"paper_M0_motor_Nm": paper_threshold_motor(params),
                             "paper_M0_axle_Nm": paper_threshold_axle(params),
                             "quasi_static_axle_Nm": quasi_static_threshold(params)}
    vehicles, dropped = vehicle_reports(run)  # a vehicle-layout bag is reported per axle instead
    if vehicles:
        out["vehicles"], out["notes"] = vehicles, notes + dropped
        # a live controlled run records no traction_demand; its scenario names the controller
        if (any(name.endswith("/traction_demand") for name in run.topics)
                or recorded_controller(out.get("provenance") or {}) is not None):
            out["closed_loop"] = closed_loop_report(path)
    needed = ("slip_state", "applied_torque", "tangential_force")
    series = [run.first(k) for k in needed]
    if not vehicles and all(x is not None for x in series) and len(series[0].t):
        slip, torque, force = series
        n = min(len(slip.t), len(torque.t), len(force.t))  # a cut bag may end mid-period
        t = slip.t[:n]
        onset = slip_onset(t, slip.values[:n], torque.values[:n], force.values[:n])
        out["onset"] = None if onset is None else {"time_s": onset.time, "torque_Nm": onset.torque,
                                                    "force_N": onset.force}
        out["vibration_intervals"] = [interval_record(iv)
                                      for iv in vibration_intervals(t, slip.values[:n], force.values[:n])]
    return out


def closed_loop_report(path: str) -> dict:
    """The closed-loop metrics of a controlled vehicle bag (railgrip_core.closed_loop_metrics), per axle and
    over-limit interval: records and the lines `inspect` prints; an `error` if they cannot be computed."""
    from .closed_loop_metrics import describe_closed_loop, run_closed_loop_metrics
    from .runs import load_run
    try:
        metrics = run_closed_loop_metrics(load_run(path))
    except (RailgripError, ValueError, KeyError) as err:
        return {"error": str(err), "lines": [f"closed-loop metrics unavailable: {err}"]}
    return {"axles": [[dataclasses.asdict(m) for m in intervals] for intervals in metrics],
            "lines": describe_closed_loop(metrics)}


def text(rep: dict) -> list[str]:
    lines = [f"bag: {rep['path']}" + ("  (recovered from a cut file)" if rep["recovered"] else "")]
    lines += [f"note: {n}" for n in rep["notes"]]
    lines.append(f"duration: {rep['duration_s']:.3f} s from {rep['start_s'] or 0.0:.3f} s, {rep['messages']} messages")
    width = max((len(t) for t in rep["topics"]), default=5)
    for topic, info in rep["topics"].items():
        lines.append(f"  {topic:<{width}}  {info['count']:>8}  {info['type']}")
    if "thresholds" in rep:
        th = rep["thresholds"]
        lines.append(f"thresholds: paper M0 = {th['paper_M0_motor_Nm']:.0f} N·m at the motor "
                     f"({th['paper_M0_axle_Nm']:.0f} N·m at the axle); quasi-static = {th['quasi_static_axle_Nm']:.0f}"
                     " N·m at the axle")
    if "onset" in rep:
        o = rep["onset"]
        lines.append("onset: none, the contact adhered throughout" if o is None else
                     f"onset of friction slip: t = {o['time_s']:.3f} s at M = {o['torque_Nm']:.0f} N·m "
                     f"(T = {o['force_N']:.0f} N)")
        lines += [iv["summary"] for iv in rep["vibration_intervals"]]  # VibrationInterval.describe()
    lines += vehicle_text(rep.get("vehicles", []), rep.get("provenance"))
    if "closed_loop" in rep:
        lines.append("closed loop, per axle and interval of the demand above what the contact holds:")
        lines += ["  " + line for line in rep["closed_loop"]["lines"]]
    prov = rep.get("provenance")
    if prov:
        lines.append(f"provenance: {prov.get('source', '?')}, railgrip {prov.get('railgrip_version', '?')}, "
                     f"physics {prov.get('physics_rate', '?')} Hz, publish {prov.get('publish_rate', '?')} Hz")
        if prov.get("scenario_file"):
            lines.append(f"  scenario: {prov['scenario_file']}")
        if isinstance(prov.get("params"), dict):
            lines.append("  params: " + ", ".join(f"{k}={v:g}" for k, v in prov["params"].items() if v is not None))
    for name, change in rep.get("parameter_changes", {}).items():
        lines.append(f"parameter change {name.split('@')[-1]} ns: {change}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="railgrip inspect", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bag", help="bag file (.mcap), a rosbag2 directory holding one, or a sweep directory")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="PNG", help="write the Figs. 6-8 style plot")
    args = parser.parse_args(argv)
    if is_sweep_dir(args.bag):  # the output directory of `railgrip sweep`
        return inspect_sweep(args.bag, args.json)
    try:
        rep = report(args.bag)
        if args.plot:
            from .plot import plot_bag
            plot_bag(args.bag, args.plot)
    except (BagError, RailgripError) as err:
        print(f"railgrip inspect: {err}", file=sys.stderr)
        return 2
    except ImportError as err:
        print(f"railgrip inspect: --plot needs matplotlib ({err})", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rep, indent=2, default=str, allow_nan=True))
    else:
        print("\n".join(text(rep)))
        if args.plot:
            print(f"plot: {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
