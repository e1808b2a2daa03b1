"""The sweep file: read, checked once (every error names the field), and expanded into its list of runs.

```yaml
scenario: ../scenarios/paper_emu.yaml      # the base scenario, relative to this file
grid:                                      # cartesian product of the values (first name varies slowest)
  sliding_force: [11000.0, 13200.0, 17600.0]
  torque_scale: [0.9, 1.0, 1.1]
random:                                    # optional: seeded Monte Carlo draws
  samples: 200
  seed: 1
  creep_beta: {uniform: [5.0e-7, 9.0e-7]}  # also normal: [mean, sd], loguniform: [low, high]
metrics: [onset_time, onset_torque, vibration_end]   # optional; default: every metric
map: {metric: onset_torque, x: sliding_force, y: torque_scale}   # optional; defaults: first metric, first two axes
                                           # (metric may be a list: one panel each)
```

With both `grid` and `random`, every grid cell runs every draw (the same draws in each cell, so cells differ only
by the grid values).  A run's values are numbers (YAML ints or floats).  Model-level validity (a negative
mass, T01 > T0) is not checked here: such a run becomes a failed row with its error, the others go on.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from ..errors import RailgripError
from ..runs.scenario import load_scenario
from .metrics import METRICS
from .variation import Knob, VariationError, resolve

_KEYS = ("scenario", "grid", "random", "metrics", "map")
DISTRIBUTIONS = ("uniform", "normal", "loguniform")


class SweepError(RailgripError, ValueError):
    """A sweep file is malformed: names the file, the field and what is wrong."""

    def __init__(self, source: str, field: str, reason: str):
        self.source, self.field, self.reason = source, field, reason
        super().__init__(f"{source}: `{field}` {reason}")


@dataclass(frozen=True)
class Draw:
    """A randomly drawn value: `distribution` with its two arguments."""

    name: str
    distribution: str  #: uniform [low, high], normal [mean, sd], loguniform [low, high]
    args: tuple[float, float]


@dataclass(frozen=True)
class RunPlan:
    """One run of the sweep: its id (0, 1, ... in file order) and the values it applies."""

    run_id: int
    values: dict[str, float]


@dataclass(frozen=True)
class SweepSpec:
    source: str  #: the sweep file
    text: str  #: its text, kept as provenance
    scenario_path: Path  #: the base scenario
    scenario_doc: dict  #: the base scenario as parsed
    grid: dict[str, list[float]]  #: name -> values, in file order
    draws: tuple[Draw, ...]
    samples: int  #: random draws per grid cell (0: no random part)
    seed: int | None
    metrics: tuple[str, ...]
    knobs: tuple[Knob, ...]  #: every varied name, grid first, then draws
    map_metrics: tuple[str, ...]  #: one panel each
    map_axes: tuple[str, ...]  #: (x, y) grid axes of the map; fewer if the grid has fewer

    @property
    def names(self) -> list[str]:
        """The varied names, in column order."""
        return [k.name for k in self.knobs]

    @property
    def n_runs(self) -> int:
        cells = math.prod(len(v) for v in self.grid.values()) if self.grid else 1
        return cells * (self.samples or 1)

    def runs(self) -> list[RunPlan]:
        """Every run, in id order: grid cells (first axis slowest), each with every random draw."""
        drawn = self.drawn_values()
        cells = list(itertools.product(*self.grid.values())) if self.grid else [()]
        out = []
        for cell in cells:
            base = dict(zip(self.grid, cell))
            for k in range(self.samples or 1):
                values = dict(base)
                for name, column in drawn.items():
                    values[name] = column[k]
                out.append(RunPlan(len(out), values))
        return out

    def drawn_values(self) -> dict[str, list[float]]:
        """The random draws, one column per name: a numpy Generator seeded with `seed`, drawn name by name in
        file order (so the same file and seed give the same values on any machine with the same numpy)."""
        rng = np.random.default_rng(self.seed)
        out = {}
        for d in self.draws:
            a, b = d.args
            if d.distribution == "uniform":
                column = rng.uniform(a, b, self.samples)
            elif d.distribution == "normal":
                column = rng.normal(a, b, self.samples)
            else:
                column = np.exp(rng.uniform(math.log(a), math.log(b), self.samples))
            out[d.name] = [float(x) for x in column]
        return out

    def digest(self) -> str:
        """sha256 of the sweep file's text: --resume refuses a directory made by another sweep file."""
        return hashlib.sha256(self.text.encode()).hexdigest()


def read_yaml(path: str | Path, error: type[SweepError] = SweepError) -> tuple[Any, str]:
    """(document, text) of a YAML file; `error(file, "<file>", why)` if it cannot be read or parsed."""
    src = str(path)
    try:
        text = Path(path).read_text()
        return yaml.safe_load(text), text
    except OSError as err:
        raise error(src, "<file>", f"cannot be read ({err.strerror})") from None
    except yaml.YAMLError as err:
        raise error(src, "<file>", f"is not valid YAML ({' '.join(str(err).split())})") from None


def load_sweep(path: str | Path) -> SweepSpec:
    path = Path(path)
    doc, text = read_yaml(path)
    return sweep_from_doc(doc, text, path.parent, str(path))


def sweep_from_doc(doc: Any, text: str, base_dir: str | Path, src: str) -> SweepSpec:
    if not isinstance(doc, Mapping):
        raise SweepError(src, "<file>", f"must be a mapping, got {type(doc).__name__}")
    unknown = sorted(set(doc) - set(_KEYS))
    if unknown:
        raise SweepError(src, unknown[0], f"is not a sweep key (known: {', '.join(_KEYS)})")
    if "scenario" not in doc:
        raise SweepError(src, "scenario", "is missing")
    scenario_path = (Path(base_dir) / str(doc["scenario"])).resolve()
    try:
        load_scenario(scenario_path)  # the base scenario must stand on its own
        scenario_doc = yaml.safe_load(scenario_path.read_text())
    except RailgripError as err:
        raise SweepError(src, "scenario", f"is not a usable scenario: {err}") from None

    grid = _grid(doc, src)
    draws, samples, seed = _random(doc, src)
    if not grid and not samples:
        raise SweepError(src, "grid", "is missing: a sweep needs a `grid` or a `random` section")
    twice = sorted(set(grid) & {d.name for d in draws})
    if twice:
        raise SweepError(src, f"random.{twice[0]}", "is also a grid axis")
    knobs = []
    for name in [*grid, *(d.name for d in draws)]:
        section = "grid" if name in grid else "random"
        try:
            knobs.append(resolve(name, scenario_doc))
        except VariationError as err:
            raise SweepError(src, f"{section}.{name}", str(err)) from None
    metrics = _metrics(doc, src)
    map_metrics, map_axes = _map(doc, src, metrics, list(grid))
    return SweepSpec(src, text, scenario_path, scenario_doc, grid, tuple(draws), samples, seed, metrics,
                     tuple(knobs), map_metrics, map_axes)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _grid(doc: Mapping, src: str) -> dict[str, list[float]]:
    raw = doc.get("grid")
    if raw is None:
        return {}
    if not isinstance(raw, Mapping) or not raw:
        raise SweepError(src, "grid", f"must be a non-empty mapping of name: [values], got {raw!r}")
    out = {}
    for name, values in raw.items():
        if not isinstance(values, list) or not values:
            raise SweepError(src, f"grid.{name}", f"must be a non-empty list of numbers, got {values!r}")
        bad = [v for v in values if not _number(v)]
        if bad:
            raise SweepError(src, f"grid.{name}", f"must hold finite numbers only, got {bad[0]!r}")
        out[str(name)] = list(values)
    return out


def _random(doc: Mapping, src: str) -> tuple[list[Draw], int, int | None]:
    raw = doc.get("random")
    if raw is None:
        return [], 0, None
    if not isinstance(raw, Mapping):
        raise SweepError(src, "random", f"must be a mapping, got {raw!r}")
    samples, seed = raw.get("samples"), raw.get("seed")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise SweepError(src, "random.samples", f"must be a whole number >= 1, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(src, "random.seed", f"must be a whole number >= 0 (the draws are reproducible from it), got {seed!r}")
    draws = []
    for name, dist in raw.items():
        if name in ("samples", "seed"):
            continue
        field = f"random.{name}"
        if not isinstance(dist, Mapping) or len(dist) != 1 or next(iter(dist)) not in DISTRIBUTIONS:
            raise SweepError(src, field, f"must be one of {{{': [a, b]}, {'.join(DISTRIBUTIONS)}: [a, b]}}, got {dist!r}")
        kind, args = next(iter(dist.items()))
        if not isinstance(args, list) or len(args) != 2 or not all(_number(a) for a in args):
            raise SweepError(src, field, f"{kind} takes two finite numbers, got {args!r}")
        a, b = float(args[0]), float(args[1])
        if kind == "normal" and b <= 0.0:
            raise SweepError(src, field, f"normal takes [mean, sd] with sd > 0, got {args!r}")
        if kind != "normal" and not a < b:
            raise SweepError(src, field, f"{kind} takes [low, high] with low < high, got {args!r}")
        if kind == "loguniform" and a <= 0.0:
            raise SweepError(src, field, f"loguniform takes 0 < low < high, got {args!r}")
        draws.append(Draw(str(name), kind, (a, b)))
    if not draws:
        raise SweepError(src, "random", "draws nothing: name at least one value with its distribution")
    return draws, samples, seed


def _metrics(doc: Mapping, src: str) -> tuple[str, ...]:
    raw = doc.get("metrics")
    if raw is None:
        return tuple(METRICS)
    if not isinstance(raw, list) or not raw:
        raise SweepError(src, "metrics", f"must be a non-empty list of metric names, got {raw!r}")
    for name in raw:
        if name not in METRICS:
            raise SweepError(src, "metrics", f"{name!r} is not a metric (known: {', '.join(METRICS)})")
    return tuple(dict.fromkeys(raw))


def _map(doc: Mapping, src: str, metrics: tuple[str, ...], axes: list[str]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    raw = doc.get("map") or {}
    if not isinstance(raw, Mapping) or set(raw) - {"metric", "x", "y"}:
        raise SweepError(src, "map", f"must be a mapping of metric, x, y, got {raw!r}")
    chosen = raw.get("metric", metrics[0])
    chosen = tuple(chosen) if isinstance(chosen, list) and chosen else (chosen,)
    for name in chosen:
        if name not in metrics:
            raise SweepError(src, "map.metric", f"must name the sweep's metrics ({', '.join(metrics)}), got {name!r}")
    picked = [raw[k] for k in ("x", "y") if k in raw]
    for key, name in zip(("x", "y"), picked):
        if name not in axes:
            raise SweepError(src, f"map.{key}", f"must be a grid axis ({', '.join(axes) or 'none'}), got {name!r}")
    if len(picked) == 2 and picked[0] == picked[1]:
        raise SweepError(src, "map.y", f"must differ from map.x, got {picked[1]!r}")
    rest = [a for a in axes if a not in picked]
    return chosen, tuple((picked + rest)[:2])
