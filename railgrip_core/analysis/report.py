"""What `railgrip inspect` says about a bag, as plain data (`report`) and as text (`text`).

Topics with types and counts, duration, the adhesion thresholds (the paper's M0 and the quasi-static one, from
the recorded parameters), then per run in the bag, one code path for every N (`railgrip_core.runs.run.load_run`):
per axle the onset of frictional slip (time, applied torque, force), the vibration intervals with their dominant
frequency and the slip events; the recorded vehicle as a table; the closed-loop metrics of a controlled run;
and the `railgrip` provenance record.  A single-axle bag is the vehicle with N = 1 and keeps that layout's
naming: its axle's onset and intervals are also the report's top-level `onset` / `vibration_intervals`, printed
without a vehicle heading or an axle prefix.  A bag cut by a killed recorder is read up to its last complete
chunk and said so.  No ROS needed.
"""

from __future__ import annotations

import dataclasses
import json
import warnings

from ..runs.events import (VibrationInterval, paper_threshold_axle, paper_threshold_motor, quasi_static_threshold,
                           slip_events, slip_onset, vibration_intervals)
from ..runs.axles import Axle, RunWarning, vehicles_of
from ..bagio.bag import BagRecoveryWarning, BagRun, bag_topics, read_bag
from ..errors import BagError, RailgripError
from ..model.params import GRIP_FIELDS
from ..bagio.recording import PROVENANCE, VEHICLE_PROVENANCE_KEYS, params_from_provenance, recorded_controller
from ..runs.run import Run, load_run
from ..bagio.topics import STATE_TOPICS


@dataclasses.dataclass(frozen=True)
class BagRunEntry:
    """One run `inspect` found in a bag: where it is, how many axles, and the run loaded (or why not)."""

    namespace: str  #: "" or e.g. "train1"
    n_axles: int
    layout: str  #: "single-axle" (`topics.STATE_TOPICS`) or "vehicle" (`topics.vehicle_topics`)
    run: Run | None
    error: str | None = None


def run_places(bag: BagRun) -> list[tuple[str, int, str]]:
    """[(namespace, N, layout)] of the runs `inspect` reports and `plot` draws (the first): every vehicle-layout
    run by namespace; else the single-axle run whose state topics come first by full name (a bag of several
    wheelsets shows the first)."""
    vehicles = vehicles_of(bag)  # by topic names, or by the length of the all-axle arrays
    if vehicles:
        return [(ns, n, "vehicle") for ns, n in sorted(vehicles.items())]
    slip_type = STATE_TOPICS["slip_state"][0]
    names = sorted(name for name, s in bag.topics.items()
                   if name.rsplit("/", 1)[-1] == "slip_state" and s.msgtype == slip_type)
    return [(names[0].rpartition("/")[0].strip("/"), 1, "single-axle")] if names else []


def runs_of_bag(path: str, bag: BagRun) -> tuple[list[BagRunEntry], list[str]]:
    """(the runs of `run_places`, each loaded by `load_run`; notes on periods dropped)."""
    entries, notes = [], []
    for ns, n_axles, layout in run_places(bag):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                entries.append(BagRunEntry(ns, n_axles, layout, load_run(path, namespace="/" + ns)))
            except BagError as err:
                entries.append(BagRunEntry(ns, n_axles, layout, None, str(err)))
        notes += [str(w.message).removeprefix(f"{path}: ") for w in caught if issubclass(w.category, RunWarning)]
    return entries, notes


def paper_law_run(provenance) -> bool:
    """Whether a run's contact is the paper's law on every axle (its recorded `contact` names no other model):
    only then are the paper's M0, the quasi-static threshold and T01 levels of that run."""
    contact = provenance.get("contact") if isinstance(provenance, dict) else None
    if isinstance(contact, str):
        try:
            contact = json.loads(contact)
        except ValueError:
            return True
    if not isinstance(contact, dict):
        return True
    blocks = contact.get("axles") if isinstance(contact.get("axles"), list) else [contact]
    return all(not isinstance(b, dict) or b.get("model", "lewandowski") == "lewandowski" for b in blocks)


def report(path: str) -> dict:
    """Everything `inspect` prints, as plain data."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", BagRecoveryWarning)
        topics = bag_topics(path)
        bag = read_bag(path, require_railgrip=False)
    notes = sorted({str(w.message) for w in caught})
    starts = [int(s.log_time_ns[0]) for s in bag.topics.values() if len(s.log_time_ns)]
    ends = [int(s.log_time_ns[-1]) for s in bag.topics.values() if len(s.log_time_ns)]
    out: dict = {
        "path": bag.path, "recovered": bag.recovered, "notes": notes,
        "topics": {t: {"type": ty, "count": n} for t, (ty, n) in sorted(topics.items())},
        "messages": sum(n for _, n in topics.values()),
        "start_s": min(starts) * 1e-9 if starts else None,
        "duration_s": (max(ends) - min(starts)) * 1e-9 if starts else 0.0,
    }
    record = bag.metadata.get(PROVENANCE)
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
    changes = {k: v for k, v in bag.metadata.items() if k.startswith(PROVENANCE + ".")}
    if changes:
        out["parameter_changes"] = changes
    if (params is not None and None not in (getattr(params, k) for k in GRIP_FIELDS)
            and paper_law_run(out.get("provenance"))):  # the paper's law's thresholds
        out["thresholds"] = {"paper_M0_motor_Nm": paper_threshold_motor(params),
                             "paper_M0_axle_Nm": paper_threshold_axle(params),
                             "quasi_static_axle_Nm": quasi_static_threshold(params)}
    entries, dropped = runs_of_bag(path, bag)
    out["notes"] = notes + dropped
    if entries:
        out["vehicles"] = [run_record(entry) for entry in entries]
    first = entries[0] if entries else None
    if first is not None and first.layout == "single-axle" and first.run is not None:
        # the N = 1 naming: the single axle's onset and intervals are the report's own (`railgrip run` prints them so)
        out["onset"] = out["vehicles"][0]["axles"][0]["onset"]
        out["vibration_intervals"] = out["vehicles"][0]["axles"][0]["vibration_intervals"]
    # a live controlled run records no traction_demand; its scenario names the controller
    if first is not None and first.run is not None and (
            any(name.endswith("/traction_demand") for name in bag.topics)
            or recorded_controller(out.get("provenance") or {}) is not None):
        out["closed_loop"] = closed_loop_report(first.run)
    return out


def interval_record(iv: VibrationInterval) -> dict:
    """One vibration interval as `inspect --json` prints it (times [s], forces [N], frequency [Hz])."""
    return {"start_s": iv.start, "end_s": iv.end, "events": iv.events, "events_per_second": iv.events_per_second,
            "force_min_N": iv.force_min, "force_max_N": iv.force_max, "dominant_frequency_Hz": iv.dominant_frequency,
            "summary": iv.describe()}


def axle_record(axle: Axle) -> dict:
    """Axle k's onset (time [s], torque [N·m], force [N]; None if it adhered throughout), its vibration
    intervals, its slip events and slipping periods (counts)."""
    found = slip_onset(axle.t, axle.slip_state, axle.applied_torque, axle.tangential_force)
    return {
        "axle": axle.k,
        "onset": None if found is None else {"time_s": found.time, "torque_Nm": found.torque, "force_N": found.force},
        "vibration_intervals": [interval_record(iv) for iv in
                                vibration_intervals(axle.t, axle.slip_state, axle.tangential_force)],
        "slip_events": int(len(slip_events(axle.slip_state))),
        "slipping_periods": int(axle.slip_state.astype(bool).sum()),
    }


def run_record(entry: BagRunEntry) -> dict:
    """One run of the bag: namespace, layout, N, the first slip over all axles and one `axle_record` per axle;
    an `error` instead where its topics cannot be lined up."""
    record: dict = {"namespace": "/" + entry.namespace, "layout": entry.layout, "n_axles": entry.n_axles}
    if entry.run is None:
        record["error"] = entry.error
        return record
    axles = [axle_record(entry.run.axle(k)) for k in range(1, entry.run.n_axles + 1)]
    onsets = [(a["onset"]["time_s"], a["axle"]) for a in axles if a["onset"] is not None]
    first = min(onsets) if onsets else None
    record["onset"] = None if first is None else {"axle": first[1], **axles[first[1] - 1]["onset"]}
    record["axles"] = axles
    return record


def closed_loop_report(run: Run) -> dict:
    """The closed-loop metrics of a controlled run (railgrip_core.analysis.closed_loop_metrics), per axle and
    over-limit interval: records and the lines `inspect` prints; an `error` if they cannot be computed."""
    from .closed_loop_metrics import describe_closed_loop, run_closed_loop_metrics
    try:
        metrics = run_closed_loop_metrics(run)
    except (RailgripError, ValueError, KeyError) as err:
        return {"error": str(err), "lines": [f"closed-loop metrics unavailable: {err}"]}
    return {"axles": [[dataclasses.asdict(m) for m in intervals] for intervals in metrics],
            "lines": describe_closed_loop(metrics)}


def text(rep: dict) -> list[str]:
    """The lines `railgrip inspect` prints for `report(path)`."""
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
    for record in rep.get("vehicles", []):
        lines += run_text(record)
    if any(r["layout"] == "vehicle" for r in rep.get("vehicles", [])) and rep.get("provenance"):
        lines += recorded_vehicle_text(rep["provenance"])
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


def _onset_line(onset: dict | None) -> str:
    if onset is None:
        return "onset: none, the contact adhered throughout"
    return (f"onset of friction slip: t = {onset['time_s']:.3f} s at M = {onset['torque_Nm']:.0f} N·m "
            f"(T = {onset['force_N']:.0f} N)")


def run_text(record: dict) -> list[str]:
    """The lines of one `run_record`.  The single-axle layout keeps its N = 1 naming: the onset and the
    intervals without a vehicle heading or an axle prefix; a vehicle gets a heading, its first slip and a
    block per axle."""
    if record["layout"] == "single-axle":
        if "error" in record:
            return [f"cannot read the run: {record['error']}"]
        (axle,) = record["axles"]
        return [_onset_line(axle["onset"])] + [iv["summary"] for iv in axle["vibration_intervals"]]
    n = record["n_axles"]
    where = "" if record["namespace"] == "/" else f" in {record['namespace']}"
    lines = [f"vehicle{where}: {n} axle{'s' if n != 1 else ''}"]
    if "error" in record:
        return lines + [f"  cannot read its axles: {record['error']}"]
    first = record["onset"]
    lines.append("  first slip: none, every axle adhered throughout" if first is None else
                 f"  first slip: axle {first['axle']} at t = {first['time_s']:.3f} s")
    for a in record["axles"]:
        lines.append(f"  axle {a['axle']}: {_onset_line(a['onset'])}; {a['slip_events']} slip events")
        lines += [f"    {iv['summary']}" for iv in a["vibration_intervals"]]  # VibrationInterval.describe()
    return lines


def recorded_vehicle_text(provenance: dict) -> list[str]:
    """The vehicle-level provenance entries (`recording.VEHICLE_PROVENANCE_KEYS`), the vehicle as a table."""
    lines = []
    for key in VEHICLE_PROVENANCE_KEYS:
        if key == "vehicle" and key in provenance:
            lines += ["  " + line for line in vehicle_table(provenance[key], provenance.get("params"))]
        elif key in provenance and key != "n_axles":
            lines.append(f"  {key}: {_short_json(provenance[key])}")
    return lines


_LONGEST_JSON = 160  # [characters] of a provenance entry printed whole; --json has every entry whole


def _short_json(value) -> str:
    text = json.dumps(value, sort_keys=True, default=str)
    if len(text) <= _LONGEST_JSON:
        return text
    return f"{text[:_LONGEST_JSON - 40]}... ({len(text)} characters; `railgrip inspect --json` has it whole)"


def vehicle_table(record, params=None) -> list[str]:
    """The recorded vehicle (`vehicle.vehicle_as_dict`: body mass, per axle its parameters, position and
    load transfer) as a short table: one row per axle with its position [m], load-transfer coefficient and
    the parameters in which it differs from the run's `params` (the scenario's defaults)."""
    try:
        mass = float(record["mass"])
        axles = [(float(a["position"]), float(a.get("load_transfer", 0.0)), dict(a["params"]))
                 for a in record["axles"]]
    except (KeyError, TypeError, ValueError, AttributeError):  # an unreadable record is shown, not hidden
        return [f"vehicle: {_short_json(record)}"]
    base = params if isinstance(params, dict) else {}
    lines = [f"vehicle: body {mass:.0f} kg, {len(axles)} axle{'s' if len(axles) != 1 else ''} "
             f"(parameters as `params` below but where an axle overrides them)",
             "  axle  position [m]  load transfer  overrides"]
    for k, (position, transfer, axle_params) in enumerate(axles, start=1):
        overrides = ", ".join(f"{name}={value:g}" if isinstance(value, (int, float)) else f"{name}={value}"
                              for name, value in sorted(axle_params.items()) if base.get(name) != value)
        lines.append(f"  {k:>4}  {position:>12.2f}  {transfer:>13.4g}  {overrides or '-'}")
    return lines
