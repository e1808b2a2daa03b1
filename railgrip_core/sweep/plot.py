"""map.png of a sweep: per chosen metric, a 2-D map over two grid axes (a line over one; histograms when the
sweep has random draws only).  Cells where the contact never slipped (the metric is nan) are hatched grey
and say "no onset"; cells still vibrating at the end of the run (inf) are hatched and say so; cells whose
runs all failed are marked "failed".  With random draws or more than two grid axes a cell shows the mean
over its runs.  Needs matplotlib (`railgrip[plot]`), imported here only.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..model.params import UNITS
from .metrics import METRICS
from .results import RESULTS, read_rows
from .spec import SweepSpec
from .task import OK
from .variation import TORQUE_SCALE

NO_ONSET, STILL, FAILED = "no onset", "still vibrating\nat the end", "failed"


# Units of the scenario settings a sweep can vary by path (model parameters have theirs in params.UNITS).
SETTING_UNITS = {"duration": "s", "physics_rate": "Hz", "publish_rate": "Hz", "initial_state.vehicle_speed": "m/s",
                 "initial_state.wheel_speed": "rad/s", "initial_state.tangential_force": "N", TORQUE_SCALE: "-"}


def axis_label(name: str) -> str:
    unit = UNITS[name][0] if name in UNITS else SETTING_UNITS.get(name, "")
    return f"{name} [{unit}]" if unit else name


def metric_label(name: str) -> str:
    return f"{name} [{METRICS[name].unit}]"


def cell_value(values: list[float]) -> tuple[float, str | None]:
    """(mean of the finite values, or nan) and the marking of a cell without any: no onset / still / failed."""
    finite = [v for v in values if math.isfinite(v)]
    if finite:
        return float(np.mean(finite)), None
    if not values:
        return math.nan, FAILED
    return math.nan, STILL if any(math.isinf(v) for v in values) else NO_ONSET


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def write_map(spec: SweepSpec, out: str | Path, png: str | Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_rows(Path(out) / RESULTS)
    panels = list(spec.map_metrics)
    fig, axes = plt.subplots(1, len(panels), figsize=(6.4 * len(panels), 5.2), squeeze=False)
    for ax, name in zip(axes[0], panels):
        if len(spec.map_axes) == 2:
            _map2d(ax, spec, rows, name)
        elif len(spec.map_axes) == 1:
            _line(ax, spec, rows, name)
        else:
            _histogram(ax, rows, name)
    fig.suptitle(f"{Path(spec.source).name}: {len(rows)} runs, {sum(r['status'] != OK for r in rows)} failed "
                 f"(base {spec.scenario_path.name})", fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def _by_cell(spec: SweepSpec, rows, metric: str, axes: tuple[str, ...]) -> dict[tuple, list[float]]:
    """Values of `metric` of the ok runs per cell of the `axes`; failed runs give a cell with no values."""
    cells: dict[tuple, list[float]] = {}
    index = {name: {repr(float(v)): i for i, v in enumerate(spec.grid[name])} for name in axes}
    for r in rows:
        key = tuple(index[a].get(repr(_number(r[a]))) for a in axes)
        cells.setdefault(key, [])
        if r["status"] == OK:
            cells[key].append(_number(r[metric]))
    return cells


def _map2d(ax, spec: SweepSpec, rows, metric: str) -> None:
    from matplotlib.patches import Patch, Rectangle

    xname, yname = spec.map_axes
    xs, ys = spec.grid[xname], spec.grid[yname]
    grid = np.full((len(ys), len(xs)), np.nan)
    marks: dict[tuple[int, int], str] = {}
    per_cell = 1
    for (i, j), values in _by_cell(spec, rows, metric, (xname, yname)).items():
        if i is None or j is None:
            continue
        per_cell = max(per_cell, len(values))
        grid[j, i], mark = cell_value(values)
        if mark:
            marks[(i, j)] = mark
    mesh = ax.pcolormesh(np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5,
                         np.ma.masked_invalid(grid), cmap="viridis", shading="flat")
    ax.figure.colorbar(mesh, ax=ax, label=metric_label(metric))
    style = {NO_ONSET: ("0.85", "//"), STILL: ("#f4c7a1", "xx"), FAILED: ("#f29b9b", "")}
    for (i, j), mark in marks.items():
        face, hatch = style[mark]
        ax.add_patch(Rectangle((i - 0.5, j - 0.5), 1, 1, facecolor=face, hatch=hatch, edgecolor="0.5", lw=0.0))
    if len(xs) * len(ys) <= 225:  # values written in the cells; a marking's words only where they fit
        for j in range(len(ys)):
            for i in range(len(xs)):
                if (i, j) not in marks:
                    ax.text(i, j, _fmt(grid[j, i]), ha="center", va="center", fontsize=7, color="white")
                elif len(xs) <= 6:
                    ax.text(i, j, marks[(i, j)], ha="center", va="center", fontsize=6)
    ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs], rotation=45, fontsize=7)
    ax.set_yticks(range(len(ys)), [_fmt(v) for v in ys], fontsize=7)
    ax.set_xlabel(axis_label(xname))
    ax.set_ylabel(axis_label(yname))
    used = sorted(set(marks.values()), key=list(style).index)
    if used:
        ax.legend(handles=[Patch(facecolor=style[m][0], hatch=style[m][1], edgecolor="0.5", label=m.replace("\n", " "))
                           for m in used], loc="upper left", bbox_to_anchor=(0.0, -0.18), ncol=3, fontsize=7,
                  frameon=False)
    title = metric if per_cell == 1 else f"{metric} (mean of {per_cell} runs per cell)"
    ax.set_title(title, fontsize=10)


def _line(ax, spec: SweepSpec, rows, metric: str) -> None:
    (xname,) = spec.map_axes
    xs = spec.grid[xname]
    cells = _by_cell(spec, rows, metric, (xname,))
    ys, marks = [], []
    for i in range(len(xs)):
        value, mark = cell_value(cells.get((i,), []))
        ys.append(value)
        marks.append(mark)
    ax.plot(xs, ys, "o-")
    low = np.nanmin(ys) if np.isfinite(ys).any() else 0.0
    for x, mark in zip(xs, marks):
        if mark:
            ax.plot([x], [low], "x", color="tab:red")
            ax.annotate(mark.replace("\n", " "), (x, low), fontsize=7, rotation=90, va="bottom")
    ax.set_xlabel(axis_label(xname))
    ax.set_ylabel(metric_label(metric))
    ax.grid(alpha=0.3)


def _histogram(ax, rows, metric: str) -> None:
    values = [_number(r[metric]) for r in rows if r["status"] == OK]
    finite = [v for v in values if math.isfinite(v)]
    n_nan = sum(math.isnan(v) for v in values)
    n_inf = sum(math.isinf(v) for v in values)
    if finite:
        ax.hist(finite, bins=min(40, max(5, int(math.sqrt(len(finite))))), color="tab:blue", alpha=0.8)
    ax.set_xlabel(metric_label(metric))
    ax.set_ylabel("runs")
    ax.set_title(f"{metric}: {len(finite)} runs; {NO_ONSET}: {n_nan}; still vibrating at the end: {n_inf}",
                 fontsize=9)


def _fmt(value: float) -> str:
    if not math.isfinite(value):
        return ""
    if 1e3 <= abs(value) < 1e7:
        return f"{value:.0f}"
    return f"{value:.4g}"
