"""How a varied name changes a scenario: the one place that turns a run's values into a `Scenario`.

A name is one of
* a model parameter (`railgrip_core.model.params.FIELD_NAMES`, e.g. `sliding_force`): applied as a parameter
  override, exactly like `railgrip simulate --set NAME=VALUE`;
* `torque_scale`: multiplies every torque value of the scenario's `torque` table [-];
* a dotted path into the scenario document (`initial_state.vehicle_speed`, `torque.1.1`, `controller.kp`,
  `track.0.to`): the value at that path is replaced.  Mapping keys by name, list items by index from 0.
  The path must exist in the base scenario file, so that a typo is an error and not a silently ignored key;
  the optional settings with a default (`physics_rate`, `publish_rate`, `initial_state.*`) may be absent.

The document is changed first (paths, then `torque_scale` on the resulting table), then it goes through
`scenario_from_doc` with the parameter overrides: the same function `railgrip simulate` reads a file with.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from ..model.params import FIELD_NAMES
from ..runs.scenario import Scenario, scenario_from_doc
from ..model.solver import State

TORQUE_SCALE = "torque_scale"

# Scenario settings that have a default, so a sweep may set them although the base file leaves them out.
OPTIONAL_PATHS: frozenset[str] = frozenset(
    {"physics_rate", "publish_rate", *(f"initial_state.{k}" for k in State._fields)})


class VariationError(ValueError):
    """A name that is neither a parameter, `torque_scale`, nor a path into the base scenario."""


@dataclass(frozen=True)
class Knob:
    """One varied name and how it is applied."""

    name: str
    kind: str  #: "parameter", "torque_scale" or "path"
    path: tuple[str | int, ...] = ()


def resolve(name: str, doc: Mapping[str, Any]) -> Knob:
    """The knob a name stands for in the base scenario document `doc`; VariationError says why not."""
    if name in FIELD_NAMES:
        return Knob(name, "parameter")
    if name == TORQUE_SCALE:
        if not isinstance(doc.get("torque"), list):
            raise VariationError("needs a `torque` table in the base scenario")
        return Knob(name, "torque_scale")
    path = _walk(name, doc)
    return Knob(name, "path", path)


def _walk(name: str, doc: Any) -> tuple[str | int, ...]:
    parts = name.split(".")
    if name in OPTIONAL_PATHS:  # a default setting: its section may be absent too (`_set` creates it)
        return tuple(parts)
    node = doc
    path: list[str | int] = []
    for depth, part in enumerate(parts):
        where = ".".join(parts[:depth]) or "the scenario"
        if isinstance(node, Mapping):
            if part not in node:
                known = ", ".join(sorted(map(str, node)))
                hint = (f"; known model parameters: {', '.join(FIELD_NAMES)}; or `{TORQUE_SCALE}`"
                        if depth == 0 else "")
                raise VariationError(f"is not a model parameter, `{TORQUE_SCALE}` or a key of {where} "
                                     f"(keys there: {known}){hint}")
            path.append(part)
            node = node[part]
        elif isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise VariationError(f"`{part}` is not an index of {where} (a list of {len(node)} items)")
            path.append(int(part))
            node = node[int(part)]
        else:
            raise VariationError(f"`{where}` is a value ({node!r}), it has no `{part}`")
    if isinstance(node, (Mapping, list)):
        raise VariationError(f"names a {'mapping' if isinstance(node, Mapping) else 'list'}, not a value")
    return tuple(path)


def apply(doc: Mapping[str, Any], knobs: list[Knob], values: Mapping[str, Any]) -> tuple[dict, dict[str, Any]]:
    """The scenario document with the run's values applied, and the parameter overrides (`--set`)."""
    out = copy.deepcopy(dict(doc))
    overrides: dict[str, Any] = {}
    scale = None
    for knob in knobs:
        value = values[knob.name]
        if knob.kind == "parameter":
            overrides[knob.name] = value
        elif knob.kind == "torque_scale":
            scale = value
        else:
            _set(out, knob.path, value)
    if scale is not None:
        out["torque"] = [[row[0], row[1] * scale] if isinstance(row, list) and len(row) == 2 else row
                         for row in out["torque"]]
    return out, overrides


def _set(doc: Any, path: tuple[str | int, ...], value: Any) -> None:
    node = doc
    for i, part in enumerate(path[:-1]):
        if isinstance(node, Mapping) and part not in node:  # an optional section absent from the base file
            node[part] = {}
        node = node[part]
    node[path[-1]] = value


def scenario_for(doc: Mapping[str, Any], base_dir: str | Path, source: str, knobs: list[Knob],
                 values: Mapping[str, Any]) -> Scenario:
    """The scenario of one run: `doc` (the parsed base scenario) with `values` applied."""
    changed, overrides = apply(doc, knobs, values)
    return scenario_from_doc(changed, base_dir, source, overrides)
