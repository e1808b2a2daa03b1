"""The bench's figures: the distribution of the worst axle's utilisation over the family, one column per
controller (each case a dot, its median a bar), open loop and the ideal controller beside them; and one case's
traces per controller.  matplotlib is the optional `plot` extra."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from .bench import IDEAL, OPEN_LOOP, BenchRow, BenchTask, run_task


def write_utilisation_plot(rows: Sequence[BenchRow], path: str | Path, title: str = "") -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(dict.fromkeys(r.controller for r in rows if r.controller not in (OPEN_LOOP, IDEAL)))
    labels += [OPEN_LOOP, IDEAL]
    fig, ax = plt.subplots(figsize=(1.6 * len(labels) + 2.0, 4.0))
    rng = np.random.default_rng(0)  # the dots' horizontal jitter only
    for i, label in enumerate(labels):
        values = np.array([r.utilisation for r in rows if r.controller == label], dtype=float)
        values = 100.0 * values[~np.isnan(values)]
        if not values.size:
            continue
        ax.scatter(i + rng.uniform(-0.15, 0.15, values.size), values, s=14, alpha=0.7)
        ax.plot([i - 0.25, i + 0.25], [np.median(values)] * 2, color="black", lw=2)
    ax.set_xticks(range(len(labels)), labels)
    ax.axhline(90.0, color="grey", lw=0.8, ls="--")
    ax.axhline(80.0, color="grey", lw=0.8, ls=":")
    ax.set_ylabel("utilisation of the worst axle [%]")
    ax.set_title(title or "utilisation over the benchmark family (each dot a case, bar = median)")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_case_traces(case, controllers, path: str | Path, axle: int = 0) -> None:
    """One case's traces per controller (label -> `controller:` mapping), open loop and the ideal beside them:
    a column each; rows: axle `axle`'s applied torque and the driver's demand [kN·m], its slip speed r*omega - v
    [m/s], T (solid) against T0 (dashed) [kN].  Each run within its default budget."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {OPEN_LOOP: OPEN_LOOP, **controllers, IDEAL: IDEAL}
    fig, axes = plt.subplots(3, len(runs), figsize=(3.2 * len(runs), 7.0), sharex=True, sharey="row")
    for j, (label, doc) in enumerate(runs.items()):
        scenario, s, driver, _ = run_task(BenchTask(case, label, doc))
        r = scenario.vehicle.axles[axle].params.wheel_radius
        axes[0, j].plot(s.t, driver[:, axle] / 1e3, color="grey", lw=0.8, label="demand")
        axes[0, j].plot(s.t, s.applied_torque[:, axle] / 1e3, lw=0.8, label="applied")
        axes[1, j].plot(s.t, r * s.wheel_speed[:, axle] - s.vehicle_speed, lw=0.8)
        axes[2, j].plot(s.t, s.tangential_force[:, axle] / 1e3, lw=0.8)
        axes[2, j].plot(s.t, s.adhesion_force[:, axle] / 1e3, "--", lw=0.8)
        axes[0, j].set_title(label)
        axes[2, j].set_xlabel("t [s]")
    axes[0, 0].set_ylabel("torque [kN·m]")
    axes[1, 0].set_ylabel("r·ω − v [m/s]")
    axes[2, 0].set_ylabel("T, T0 [kN]")
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].set_yscale("symlog", linthresh=0.5)
    fig.suptitle(f"{case.name}: axle {axle + 1}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
