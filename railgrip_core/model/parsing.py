"""Reading numbers and blocks out of YAML documents (parameter files, scenarios, vehicle files), with errors that
name the field.

PyYAML reads `1e-6` (no decimal point) as a string and `1` as an int; a parameter is a float either way.
"""

from __future__ import annotations

import re
from typing import Any, Mapping

from ..errors import ParameterError, ScenarioError


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def as_float(name: str, value: Any, source: str | None = None) -> float:
    """A YAML value as a float.  PyYAML reads `1e-6` (no decimal point) as a string: accept numeric strings."""
    if isinstance(value, bool):
        raise ParameterError(name, value, "must be a number, not a boolean", source)
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str) and _NUMBER.match(value.strip()):
        return float(value)
    raise ParameterError(name, value, "must be a number", source)


def checked_mapping(doc: Any, field: str, known: tuple[str, ...], source: str) -> Mapping[str, Any]:
    """A scenario block that must be a mapping with keys from `known`; else a ScenarioError naming `field`."""
    if not isinstance(doc, Mapping):
        raise ScenarioError(source, field, f"must be a mapping of {', '.join(known)}, got {doc!r}")
    unknown = sorted(set(map(str, doc)) - set(known))
    if unknown:
        raise ScenarioError(source, field, f"has unknown key(s) {', '.join(unknown)} (known: {', '.join(known)})")
    return doc
