"""Anti-slip controllers around the vehicle: the interface (`base`), reference controllers registered by name,
and the in-process closed loop (`loop`).  Pure Python: no ROS.

    controller: {type: slip_speed, rate: 100.0, kp: 2.0e5}     # a scenario's `controller:` mapping
    ctrl = controller_from_mapping(doc["controller"])

docs/control.md has every controller's law and parameters; the README's "Write your own controller" shows a new one.
"""

from __future__ import annotations

import importlib
from typing import Any, Mapping, Sequence

from ..errors import ParameterError, ScenarioError
from .base import (CURRENT_DEFAULTS, FAMILY_2026_12_25, FIRST_FAMILY, LEGACY_DEFAULTS, Controller, Measurement,
                   Param, PerAxleController, check_defaults)
from .observer import ObserverPeakSeeking
from .reduce_on_slip import ReduceOnSlip
from .slip_speed import SlipSpeed

CONTROLLERS: dict[str, type[Controller]] = {}


def register(cls: type[Controller]) -> type[Controller]:
    """Make a Controller subclass available by its `name` (usable as a class decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Controller)) or not cls.name:
        raise TypeError(f"register() takes a Controller subclass with a `name`, got {cls!r}")
    CONTROLLERS[cls.name] = cls
    return cls


for _cls in (ReduceOnSlip, SlipSpeed, ObserverPeakSeeking):
    register(_cls)


def controller_class(kind: Any, source: str | None = None) -> type[Controller]:
    """A registered controller by name, or your own by import path `module:Class` (the module importable,
    e.g. on PYTHONPATH); ParameterError naming `controller.type` otherwise."""
    if isinstance(kind, str) and ":" in kind:
        module_name, _, class_name = kind.partition(":")
        try:
            cls = getattr(importlib.import_module(module_name), class_name)
        except (ImportError, AttributeError) as err:
            raise ParameterError("controller.type", kind, f"cannot be imported ({err})", source) from None
        if not (isinstance(cls, type) and issubclass(cls, Controller)):
            raise ParameterError("controller.type", kind, "is not a railgrip_core.control.Controller subclass", source)
        return cls
    if kind not in CONTROLLERS:
        raise ParameterError("controller.type", kind, f"is not a controller (known: {', '.join(sorted(CONTROLLERS))}, "
                             f"or module:Class)", source)
    return CONTROLLERS[kind]


def controller_from_mapping(doc: Any, source: str | None = None) -> Controller:
    """A controller from its mapping `{type: NAME, rate: HZ, ...parameters}`; ParameterError naming the field
    (`controller.type`, `controller.kp`, ...) for anything wrong."""
    if not isinstance(doc, Mapping):
        raise ParameterError("controller", doc, "must be a mapping with a `type`", source)
    cls = controller_class(doc.get("type"), source)
    params = {k: v for k, v in doc.items() if k not in ("type", "rate")}  # `defaults` goes with them
    try:
        return cls(doc.get("rate"), **params)
    except ParameterError as err:
        if source is None:
            raise
        raise ParameterError(err.field, err.value, err.reason, source) from None


def as_recorded(doc: Any) -> Any:
    """A `controller:` mapping from a recording (a bag's provenance), resolved as it was recorded: without
    `defaults` it was recorded before sets of defaults were named, so its unset parameters follow
    LEGACY_DEFAULTS (the defaults of every bag in bags/control/); naming CURRENT_DEFAULTS without listing every
    parameter it resolved to, it was recorded before `to_record` listed them, so they follow the snapshot
    FIRST_FAMILY where its class keeps one; otherwise the set it names."""
    if not isinstance(doc, Mapping):
        return doc
    if "defaults" not in doc:
        return {**doc, "defaults": LEGACY_DEFAULTS}
    if doc["defaults"] == CURRENT_DEFAULTS:
        cls = controller_class(doc.get("type"))
        listed = all(key in doc for key, p in cls.PARAMETERS.items() if p.default is not None)
        if not listed and FIRST_FAMILY in cls.DEFAULT_SETS:
            return {**doc, "defaults": FIRST_FAMILY}
    return doc


def to_record(doc: Any) -> Any:
    """A `controller:` mapping as a recording keeps it: the set of defaults it runs with named (CURRENT_DEFAULTS
    unless it names one) and every parameter that set gives listed with its value, so `as_recorded` gives it the
    same parameters whatever the registered defaults become.  Parameters without a default (the physical
    constants the scenario fills in) stay as given.  A mapping whose type or set is unknown is kept as given, with
    the set named: recording it is no place to refuse it (the controller's own start does, naming the field)."""
    if not isinstance(doc, Mapping):
        return doc
    try:
        cls = controller_class(doc.get("type"))
        name = check_defaults(cls, doc.get("defaults", CURRENT_DEFAULTS))
    except (ParameterError, ScenarioError):
        return {"defaults": CURRENT_DEFAULTS, **doc}
    preset = cls.DEFAULT_SETS.get(name, {}) if name != CURRENT_DEFAULTS else {}
    resolved = {key: preset.get(key, p.default) for key, p in cls.PARAMETERS.items() if key not in doc}
    return {**doc, "defaults": name, **{key: value for key, value in resolved.items() if value is not None}}


# Controller parameters that are physical constants of the axle: the name a controller declares in PARAMETERS
# -> the ModelParams field it comes from.  A scenario knows them, so it fills them in when not given.
PHYSICAL_CONSTANTS = {"inertia": "inertia", "wheel_radius": "wheel_radius"}


def with_physical_constants(doc: Any, axle_params: Sequence[Any], source: str | None = None) -> Any:
    """`doc` (a `controller:` mapping) with every physical constant its controller class declares
    (`PHYSICAL_CONSTANTS`: inertia J [kg·m²], wheel_radius r [m]) filled in from the axles' parameters
    (ModelParams, one per axle) when not given.  The one place a scenario's, a bag's provenance's and the node's
    controllers get them.  The controllers are per-axle laws with one value: axles that differ in it need it
    given explicitly (ParameterError naming `controller.<name>`)."""
    if not isinstance(doc, Mapping) or not axle_params:
        return doc
    cls = controller_class(doc.get("type"), source)
    out = dict(doc)
    for key, field in PHYSICAL_CONSTANTS.items():
        if key in cls.PARAMETERS and out.get(key) is None:
            values = sorted({float(getattr(p, field)) for p in axle_params})
            if len(values) > 1:
                raise ParameterError(f"controller.{key}", None, f"must be given: the axles' {field} differ "
                                     f"({', '.join(f'{v:g}' for v in values)})", source)
            out[key] = values[0]
    return out


def controller_from_scenario(doc: Any, source: str, publish_rate: float,
                             axle_params: Sequence[Any] = ()) -> Controller:
    """A scenario's `controller:` mapping, checked against the scenario's publish rate [Hz] (the control rate
    must divide it), its physical constants filled from `axle_params` (`with_physical_constants`);
    ScenarioError(source, `controller.<field>`, ...) for anything wrong."""
    from .loop import control_steps

    try:
        controller = controller_from_mapping(with_physical_constants(doc, axle_params))
        control_steps(controller.rate, publish_rate)
    except ParameterError as err:
        raise ScenarioError(source, err.field, f"{err.reason}, got {err.value!r}") from None
    return controller


__all__ = ["CONTROLLERS", "CURRENT_DEFAULTS", "FAMILY_2026_12_25", "FIRST_FAMILY", "LEGACY_DEFAULTS", "as_recorded",
           "to_record", "Controller",
           "Measurement", "Param", "PerAxleController", "controller_class",
           "controller_from_mapping", "controller_from_scenario", "register", "PHYSICAL_CONSTANTS",
           "with_physical_constants"]
