"""A benchmark family: many vehicle scenarios generated from one spec file, the yardstick every anti-slip
controller is run on (config/benchmarks/, `railgrip bench-control`).

```yaml
parameters: ../emu_bo2222bo.yaml   # the axle parameters, relative to this file
duration: 16.0                     # [s] every case
physics_rate: 10000.0              # [Hz]
publish_rate: 200.0                # [Hz] (every controller rate of the family must divide it)
drive: {time_constant: 0.02, max_power: 500000.0}
seed: 1                            # the speed reference's noise seed of case k is seed + k
vehicles:                          # name -> body mass [kg], axle positions behind the leading one [m], and the
  emu4: {mass: 172000.0, axles: [0.0, 2.5, 68.0, 70.5], load_transfer: [-0.0659, 0.0541, -0.0541, 0.0659]}
starts:                            # name -> initial speed [m/s], where the patch begins on the track [m] (the
  rest: {speed: 0.0, patch_from: 0.0, ramp: 3.0}      # leading axle starts at 0: 0 = on it), demand ramp [s]
conditions:                        # name -> the patch's grip, a track row without from/to
  wet: {preset: wet}
demands: {just_above: 1.1}         # name -> the demand per axle over the patch's holding torque [-]
base: {vehicle: emu4, start: rest, condition: wet, patch: 200.0, demand: just_above, load_transfer: false,
       pulses_per_rev: 100, speed_noise: 0.01, controller_rate: 100.0}
groups:                            # each: the cartesian product of its axes, the other axes from `base`
  - {condition: [wet], start: [rest]}
```

A case's demand is `demands[name]` x `analysis.holding_torque` of the patch's T0 at the axle's static load and
rest: "just above" and "far above" the limit whatever the patch.  Cases are numbered in file order (group by
group, the first axis of a group varying slowest); a case that repeats an earlier one is dropped.  The case's
name lists the axes that differ from `base`.  Every error is a `FamilyError` naming the file and the field.
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from ..runs.events import holding_torque
from ..errors import RailgripError
from ..model.params import load_params_file
from ..runs.scenario import Scenario, scenario_from_doc
from .spec import SweepError, read_yaml

_KEYS = ("parameters", "duration", "physics_rate", "publish_rate", "drive", "contact", "seed", "vehicles",
         "starts", "conditions", "demands", "base", "groups")
AXES = ("vehicle", "start", "condition", "patch", "demand", "load_transfer", "pulses_per_rev", "speed_noise",
        "controller_rate")
_NAMED = {"vehicle": "vehicles", "start": "starts", "condition": "conditions", "demand": "demands"}


class FamilyError(SweepError):
    """A family spec is malformed: names the file, the field and what is wrong."""


@dataclass(frozen=True)
class BenchCase:
    """One case of a family: its number, name, axis values, and the scenario document without a controller."""

    index: int
    name: str
    axes: dict[str, Any]  #: axis -> value (vehicle, start, condition, patch [m], demand, ...)
    doc: dict  #: the scenario document (add `controller:` to close the loop)
    base_dir: str  #: the directory `doc`'s relative paths are relative to
    demand: float  #: the driver's demand per axle after the ramp [N·m]
    hold: float  #: the patch's holding torque per axle at rest and static load [N·m]

    def scenario(self, controller: Mapping[str, Any] | None = None) -> Scenario:
        """The case as a Scenario, with `controller` (a `controller:` mapping; its rate defaults to the case's
        controller_rate) or open loop."""
        doc = copy.deepcopy(self.doc)
        if controller is not None:
            doc["controller"] = {"rate": self.axes["controller_rate"], **dict(controller)}
        return scenario_from_doc(doc, self.base_dir, f"{self.name}")


@dataclass(frozen=True)
class Family:
    source: str
    cases: tuple[BenchCase, ...]


def load_family(path: str | Path, contact: Any = None) -> Family:
    """The family of a spec file; `contact` (a scenario's `contact:` block) runs every case under that contact
    law instead of the file's `contact` (none: the default law)."""
    path = Path(path)
    doc, _ = read_yaml(path, FamilyError)
    if contact is not None and isinstance(doc, Mapping):
        doc = {**doc, "contact": contact}
    return family_from_doc(doc, path.parent, str(path))


def family_from_doc(doc: Any, base_dir: str | Path, src: str = "<memory>") -> Family:
    if not isinstance(doc, Mapping):
        raise FamilyError(src, "<file>", f"must be a mapping, got {type(doc).__name__}")
    unknown = sorted(set(doc) - set(_KEYS))
    if unknown:
        raise FamilyError(src, unknown[0], f"is not a family key (known: {', '.join(_KEYS)})")
    for key in ("parameters", "duration", "vehicles", "starts", "conditions", "demands", "base", "groups"):
        if key not in doc:
            raise FamilyError(src, key, "is missing")
    for key in ("vehicles", "starts", "conditions", "demands"):
        if not isinstance(doc[key], Mapping) or not doc[key]:
            raise FamilyError(src, key, f"must be a non-empty mapping of name: value, got {doc[key]!r}")
    base = _axes(doc["base"], "base", src, doc)
    missing = [a for a in AXES if a not in base]
    if missing:
        raise FamilyError(src, f"base.{missing[0]}", f"is missing (the base gives every axis: {', '.join(AXES)})")
    groups = doc["groups"]
    if not isinstance(groups, list) or not groups:
        raise FamilyError(src, "groups", f"must be a non-empty list of {{axis: [values]}}, got {groups!r}")
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise FamilyError(src, "seed", f"must be a whole number >= 0, got {seed!r}")
    seen, cases = set(), []
    for g, group in enumerate(groups):
        where = f"groups[{g}]"
        if not isinstance(group, Mapping) or not group:
            raise FamilyError(src, where, f"must be a non-empty mapping of axis: [values], got {group!r}")
        for axis, values in group.items():
            if not isinstance(values, list) or not values:
                raise FamilyError(src, f"{where}.{axis}", f"must be a non-empty list of values, got {values!r}")
        for combo in itertools.product(*group.values()):
            axes = {**base, **_axes(dict(zip(group, combo)), where, src, doc)}
            key = tuple(axes[a] for a in AXES)
            if key in seen:
                continue
            seen.add(key)
            cases.append(_case(len(cases), axes, base, doc, Path(base_dir), src, seed))
    return Family(src, tuple(cases))


def _axes(raw: Any, where: str, src: str, doc: Mapping) -> dict[str, Any]:
    """Axis values checked: named ones exist in their section, numbers are numbers in range."""
    if not isinstance(raw, Mapping):
        raise FamilyError(src, where, f"must be a mapping of axis: value, got {raw!r}")
    out = {}
    for axis, value in raw.items():
        field = f"{where}.{axis}"
        if axis not in AXES:
            raise FamilyError(src, field, f"is not an axis (known: {', '.join(AXES)})")
        if axis in _NAMED:
            if value not in doc[_NAMED[axis]]:
                raise FamilyError(src, field, f"names no entry of `{_NAMED[axis]}` "
                                  f"(known: {', '.join(map(str, doc[_NAMED[axis]]))}), got {value!r}")
        elif axis == "load_transfer":
            if not isinstance(value, bool):
                raise FamilyError(src, field, f"must be true or false, got {value!r}")
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise FamilyError(src, field, f"must be a finite number, got {value!r}")
            low_ok = value >= 0 if axis == "speed_noise" else value > 0
            if not low_ok or (axis == "pulses_per_rev" and value != int(value)):
                raise FamilyError(src, field, f"must be {'>= 0' if axis == 'speed_noise' else '> 0'}"
                                  f"{' and whole' if axis == 'pulses_per_rev' else ''}, got {value!r}")
            value = int(value) if axis == "pulses_per_rev" else float(value)
        out[axis] = value
    return out


def _entry(doc: Mapping, section: str, name: str, keys: tuple[str, ...], src: str) -> Mapping:
    entry = doc[section][name]
    field = f"{section}.{name}"
    if not isinstance(entry, Mapping) or set(keys) - set(entry):
        raise FamilyError(src, field, f"must be a mapping with {', '.join(keys)}, got {entry!r}")
    return entry


def _case(index: int, axes: dict, base: dict, doc: Mapping, base_dir: Path, src: str, seed: int) -> BenchCase:
    vehicle = _entry(doc, "vehicles", axes["vehicle"], ("mass", "axles"), src)
    start = _entry(doc, "starts", axes["start"], ("speed", "patch_from", "ramp"), src)
    condition = doc["conditions"][axes["condition"]]
    if not isinstance(condition, Mapping) or {"from", "to"} & set(condition):
        raise FamilyError(src, f"conditions.{axes['condition']}", f"must be a track row without from/to, got {condition!r}")
    level = doc["demands"][axes["demand"]]
    if isinstance(level, bool) or not isinstance(level, (int, float)) or not level > 0:
        raise FamilyError(src, f"demands.{axes['demand']}", f"must be a positive ratio to the holding torque, got {level!r}")
    positions = vehicle["axles"]
    body = {"mass": vehicle["mass"], "axles": [{"position": float(p)} for p in positions]}
    if axes["load_transfer"]:
        if "load_transfer" not in vehicle:
            raise FamilyError(src, f"vehicles.{axes['vehicle']}.load_transfer", "is missing (a case asks for it)")
        body["load_transfer"] = list(vehicle["load_transfer"])
    patch_from = float(start["patch_from"])
    out = {
        "parameters": doc["parameters"], "duration": doc["duration"],
        "physics_rate": doc.get("physics_rate", 10000.0), "publish_rate": doc.get("publish_rate", 200.0),
        "vehicle": body, "track": [{"from": patch_from, "to": patch_from + axes["patch"], **dict(condition)}],
        "sensors": {"pulses_per_rev": axes["pulses_per_rev"], "speed_noise": axes["speed_noise"], "seed": seed + index},
        "torque": [[0.0, 0.0], [float(start["ramp"]), 0.0], [float(doc["duration"]), 0.0]],
    }
    if "drive" in doc:
        out["drive"] = dict(doc["drive"])
    if doc.get("contact") is not None:  # the contact law of every case (scenario key `contact`)
        out["contact"] = copy.deepcopy(doc["contact"])
    name = "-".join(f"{axes[a]}" if a in _NAMED else f"{a}={axes[a]}" for a in AXES if axes[a] != base[a]) or "base"
    where = f"{src} case {index} ({name})"
    try:
        p = load_params_file((base_dir / str(doc["parameters"])).resolve(), {})
        speed = float(start["speed"])
        # rolling: omega = v / r and no force, as the control scenarios start
        out["initial_state"] = {"vehicle_speed": speed, "wheel_speed": speed / p.wheel_radius, "tangential_force": 0.0}
        scenario = scenario_from_doc(out, base_dir, where)  # checks the whole case; gives the patch's grip
    except (RailgripError, TypeError, ValueError) as err:
        raise FamilyError(src, f"case {index} ({name})", str(err)) from None
    p = scenario.vehicle.axles[0].params
    t0 = scenario.track.grip(patch_from + 0.5 * axes["patch"], p)[0]
    hold = float(holding_torque(p, t0, 0.0))
    demand = float(level) * hold
    out["torque"] = [[0.0, 0.0], [float(start["ramp"]), demand], [float(doc["duration"]), demand]]
    return BenchCase(index, f"{index:02d}-{name}", dict(axes), out, str(base_dir), demand, hold)
