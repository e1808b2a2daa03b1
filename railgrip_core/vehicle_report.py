"""What `railgrip inspect` says about a vehicle-layout bag, per axle: onset, vibration intervals, slip events.

Plain data first (`vehicle_reports`, JSON-ready), then its text (`vehicle_text`; the recorded vehicle as a
table, `vehicle_table`).  A single-axle bag has no vehicle and gives an empty list.  No ROS needed.
"""

from __future__ import annotations

import json

from .analysis import VibrationInterval, slip_events, slip_onset, vibration_intervals
from .axles import Axle, vehicle_columns, vehicles_of
from .bag import BagRun
from .errors import BagError
from .recording import VEHICLE_PROVENANCE_KEYS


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


def vehicle_reports(bag: BagRun) -> tuple[list[dict], list[str]]:
    """(one record per vehicle in the bag: namespace, n_axles, the first slip over all axles, per-axle records;
    notes on periods dropped).  A vehicle whose topics cannot be lined up gets an `error` instead."""
    out, notes = [], []
    for ns, n_axles in sorted(vehicles_of(bag).items()):
        record: dict = {"namespace": "/" + ns, "n_axles": n_axles}
        try:
            cols = vehicle_columns(bag, bag.path, ns, n_axles)
        except BagError as err:
            record["error"] = str(err)
            out.append(record)
            continue
        notes += [message.removeprefix(f"{bag.path}: ") for message in cols.dropped]
        axles = [axle_record(a) for a in cols.axles]
        onsets = [(a["onset"]["time_s"], a["axle"]) for a in axles if a["onset"] is not None]
        first = min(onsets) if onsets else None
        record["onset"] = None if first is None else {"axle": first[1], **axles[first[1] - 1]["onset"]}
        record["axles"] = axles
        out.append(record)
    return out, notes


def _onset_line(onset: dict | None) -> str:
    if onset is None:
        return "onset: none, the contact adhered throughout"
    return (f"onset of friction slip: t = {onset['time_s']:.3f} s at M = {onset['torque_Nm']:.0f} N·m "
            f"(T = {onset['force_N']:.0f} N)")


def vehicle_text(vehicles: list[dict], provenance: dict | None = None) -> list[str]:
    """The lines `railgrip inspect` prints for the vehicles of a bag (none for a single-axle bag)."""
    lines = []
    for v in vehicles:
        where = "" if v["namespace"] == "/" else f" in {v['namespace']}"
        lines.append(f"vehicle{where}: {v['n_axles']} axle{'s' if v['n_axles'] != 1 else ''}")
        if "error" in v:
            lines.append(f"  cannot read its axles: {v['error']}")
            continue
        first = v["onset"]
        lines.append("  first slip: none, every axle adhered throughout" if first is None else
                     f"  first slip: axle {first['axle']} at t = {first['time_s']:.3f} s")
        for a in v["axles"]:
            lines.append(f"  axle {a['axle']}: {_onset_line(a['onset'])}; {a['slip_events']} slip events")
            for iv in a["vibration_intervals"]:
                lines.append(f"    {iv['summary']}")  # VibrationInterval.describe()
    if vehicles and provenance:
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
