"""The two contact laws side by side (docs/contact_models.md): their creep-force curves on one axis, and one
scenario run under each with the figures the page tabulates (tests/test_contact_compare.py repeats them).

A scenario runs under Polach's law by adding the `contact` key to it (`under`); everything else (vehicle, track,
drive, demand) stays the scenario's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..runs.scenario import Scenario, scenario_from_doc, simulate_vehicle


@dataclass(frozen=True)
class AxleFigures:
    """What one axle did in a run."""

    loss_time: float  #: first loss of adhesion [s] (the paper's: an onset T0 -> T01; Polach's: past the peak); nan: none
    loss_position: float  #: the axle's track position then [m]; nan: none
    onsets: int  #: losses of adhesion in the run (the paper's: stick-slip cycles; Polach's: branch crossings)
    onset_rate: float  #: onsets per second between the first and the last [Hz]; nan with fewer than two
    max_slip_velocity: float  #: greatest sampled w (Polach) or v_ss (paper) [m/s]
    end_slip_velocity: float  #: at the end of the run [m/s]
    peak_force: float  #: greatest sampled T [N]
    mean_force: float  #: mean sampled T over the run [N]


def under(scenario: Scenario, contact: "Mapping[str, Any] | None") -> Scenario:
    """The same scenario as a vehicle run (a single-axle scenario becomes the vehicle with N = 1) with `contact`
    (e.g. {model: polach, preset: wet, ...}; None: the paper's law) for the vehicle."""
    from pathlib import Path
    doc = dict(scenario.raw)
    doc.pop("contact", None)
    if contact is not None:
        doc["contact"] = dict(contact)
    doc.setdefault("vehicle", {})
    name = "lewandowski" if contact is None else contact.get("model", "lewandowski")
    return scenario_from_doc(doc, str(Path(scenario.source).parent), f"{scenario.source} under {name}")


def figures(scenario: Scenario) -> list[AxleFigures]:
    """Run the (vehicle) scenario and give each axle's figures."""
    samples, plant = simulate_vehicle(scenario)
    t = samples.time_ns * 1e-9
    out = []
    for i in range(samples.wheel_speed.shape[1]):
        times = plant.onset_times[i]
        first = times[0] if times else float("nan")
        if times:
            k = int(np.searchsorted(t, first))
            k = min(k, len(t) - 1)
            position = float(samples.vehicle_position[k]) - plant.vehicle.axles[i].position
        else:
            position = float("nan")
        rate = (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 and times[-1] > times[0] else float("nan")
        slip = samples.slip_velocity[:, i]
        force = samples.tangential_force[:, i]
        out.append(AxleFigures(first, position, len(times), rate, float(slip.max()), float(slip[-1]),
                               float(force.max()), float(force.mean())))
    return out


def creep_curves(params, polach_law, rolling_speed: float, slip_velocity):
    """(the paper's quasi-static T(w), Polach's F(w)) [N] at the rolling speed V = r omega + v [m/s] for the slip
    velocities w = r omega - v [m/s]: the paper's from its equations (`lewandowski.quasi_static_force`, the
    steady state of (7c)), Polach's from his law at the wheel load of `params`."""
    from ..model.lewandowski import quasi_static_force
    return (quasi_static_force(slip_velocity, rolling_speed, params),
            polach_law.quasi_static_force(slip_velocity, rolling_speed, params))


def plot_curves(params, polach_law, png: str, speeds=(5.0, 20.0, 50.0), w_max: float = 3.0) -> None:
    """The creep-force curves of both laws on one plot (docs/contact_models_curves.png)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = np.linspace(0.0, w_max, 2001)
    fig, ax = plt.subplots(figsize=(8, 4.8))
    for v, color in zip(speeds, ("C0", "C1", "C2")):
        V = 2.0 * v  # rolling speed r omega + v at small creep
        paper, polach = creep_curves(params, polach_law, V, w)
        ax.plot(w, paper / 1e3, color=color, ls="--", label=f"paper, quasi-static, v = {v:g} m/s")
        ax.plot(w, polach / 1e3, color=color, label=f"Polach, v = {v:g} m/s")
    ax.axhline(params.adhesion_force / 1e3, color="k", lw=0.6, ls=":")
    ax.axhline(params.sliding_force / 1e3, color="k", lw=0.6, ls=":")
    ax.set_xlabel("creep velocity w = r ω − v [m/s]")
    ax.set_ylabel("tangential force per wheel [kN]")
    ax.set_title("Creep-force curves: the paper's law (T0, T01 dotted) and Polach's, same μ0, A, B")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def _num(x: float, digits: int) -> str:
    return "–" if x != x else f"{x:.{digits}f}"


def table_rows(scenario_name: str, law_name: str, axles: list[AxleFigures]) -> list[str]:
    """The rows of docs/contact_models.md's comparison table for one run (the test holds the page to them)."""
    rows = []
    for i, a in enumerate(axles):
        rows.append(f"| {scenario_name} | {law_name} | {i + 1} | {_num(a.loss_time, 2)} | {_num(a.loss_position, 1)} | "
                    f"{a.onsets} | {_num(a.onset_rate, 0)} | {_num(a.max_slip_velocity, 2)} | "
                    f"{_num(a.end_slip_velocity, 2)} | {_num(a.peak_force / 1e3, 2)} | {_num(a.mean_force / 1e3, 2)} |")
    return rows
