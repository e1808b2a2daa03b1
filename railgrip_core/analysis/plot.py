"""The plot of a recorded run, laid out like Lewandowski et al. 2022, Figs. 6-8 (matplotlib, Agg backend; the
`plot` extra).  One figure for every N: a single-axle bag is the vehicle with N = 1.

Panels, over sim time, each axle in its own colour:
1. the tangential force T_i [kN] (solid) against the adhesion force T0_i under it (dashed: where a wet patch,
   a parameter change or load transfer lowers the limit, the axle's T meets it) and the sliding force T01;
2. the slip velocity v_ss [m/s];
3. the circumferential wheel speed r·omega_i and the vehicle speed v [m/s] (and the measured v where it
   differs);
4. the applied axle torque M_i [kN·m] with the paper's M0 (at the axle) and the quasi-static threshold;
5. which axle slipped when (a row per axle, a tick per slipping publish period), with the vehicle position [m]
   on the right-hand axis where the bag records it;
6. a zoom on the first 0.1 s of the first vibration interval of the first axle to slip (T and v_ss), where
   the stick-slip cycles can be seen one by one.
Vibration intervals are shaded in their axle's colour on panels 1-4.  Thresholds that several axles share are
drawn once.  Without usable parameters in the provenance, the speeds are omega [rad/s] and no threshold is drawn.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..runs.events import paper_threshold_axle, quasi_static_threshold, vibration_intervals
from ..bagio.bag import BagRecoveryWarning, read_bag
from ..errors import BagError, RailgripError
from ..model.params import GRIP_FIELDS, ModelParams
from .report import paper_law_run, run_places
from ..runs.run import Run, RunWarning, load_run

ZOOM = 0.1  # [s] shown of the first vibration interval


def plot_bag(bag: str, png: str) -> None:
    """Write the plot of the run in `bag` to `png`: the first run `inspect` reports (`report.run_places`: of
    several vehicles or wheelsets, the first by namespace)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagRecoveryWarning)
        warnings.simplefilter("ignore", RunWarning)  # `inspect` says what was dropped; the plot shows what is left
        places = run_places(read_bag(bag))
        if not places:
            raise BagError(bag, "cannot plot: no railgrip state topics")
        run = load_run(bag, namespace="/" + places[0][0])
    fig = figure(run)
    fig.savefig(png, dpi=110)
    import matplotlib.pyplot as plt
    plt.close(fig)


def axle_params(run: Run) -> list[ModelParams] | None:
    """Each axle's parameters: a vehicle's from its recorded `vehicle`, a single axle's the run's `params`;
    None where the provenance has no usable parameters (the plot then shows what it can without them)."""
    try:
        if "vehicle" in run.provenance:
            from ..runs.vehicle_resim import vehicle_from_record
            return [a.params for a in vehicle_from_record(run.provenance["vehicle"]).axles]
        return None if run.params is None else [run.params] * run.n_axles
    except (RailgripError, ValueError, KeyError, TypeError):
        return None


def figure(run: Run):
    """The figure of `run` (matplotlib `Figure`, six panels as the module says); `plot_bag` saves it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if len(run) == 0:
        raise BagError(run.path, "cannot plot: no samples")
    t = run.t
    params = axle_params(run)
    axles = [run.axle(k) for k in range(1, run.n_axles + 1)]
    n = len(axles)
    fig, ax = plt.subplots(6, 1, figsize=(10, 16), constrained_layout=True)
    for a in axles:
        colour = _colour(a.k)
        name = "" if n == 1 else f" axle {a.k}"
        ax[0].plot(t, a.tangential_force * 1e-3, lw=0.6, color=colour, label=f"T{name}")
        if a.adhesion_force is not None:
            ax[0].plot(t, a.adhesion_force * 1e-3, lw=0.9, ls="--", color=colour, label=f"T0{name}")
        ax[1].plot(t, a.slip_velocity, lw=0.6, color=colour, label=f"v_ss{name}")
        r = params[a.k - 1].wheel_radius if params is not None else None
        ax[2].plot(t, a.wheel_speed * (r if r is not None else 1.0), lw=0.8, color=colour,
                   label=f"r·ω{name}" if r is not None else f"ω{name} [rad/s]")
        ax[3].plot(t, a.applied_torque * 1e-3, lw=0.8, color=colour, label=f"applied M{name}")
        slipping = a.slip_state.astype(bool)
        ax[4].plot(t[slipping], np.full(int(slipping.sum()), a.k), "|", color=colour, ms=8)
    if (params is not None and paper_law_run(run.provenance)
            and all(None not in (getattr(p, k) for k in GRIP_FIELDS) for p in params)):
        # the paper's law's levels (under Polach's law the grip constants are not parameters)
        _levels(ax[0], [p.sliding_force * 1e-3 for p in params], "T01", "grey", ":")
        _levels(ax[3], [paper_threshold_axle(p) * 1e-3 for p in params], "paper M0 (axle)", "k", "--")
        _levels(ax[3], [quasi_static_threshold(p) * 1e-3 for p in params], "quasi-static", "C2", ":")
    ax[2].plot(t, run.vehicle_speed, lw=1.0, color="k", label="v")
    measured = run.measured_vehicle_speed
    if measured is not None and not np.array_equal(measured, run.vehicle_speed):
        ax[2].plot(t, measured, lw=0.6, color="grey", ls=":", label="v measured")
    ax[0].set_ylabel("tangential force T, adhesion T0 [kN]")
    ax[1].set_ylabel("slip velocity v_ss [m/s]")
    ax[2].set_ylabel("speed [m/s]")
    ax[3].set_ylabel("axle torque M [kN·m]")
    ax[4].set_ylim(n + 0.5, 0.5)  # axle 1 (leading) on top
    ax[4].set_yticks(range(1, n + 1))
    ax[4].set_ylabel("slipping axle")
    if run.vehicle_position is not None:
        pos = ax[4].twinx()
        pos.plot(t, run.vehicle_position, lw=0.8, color="k", alpha=0.5, label="x")
        pos.set_ylabel("vehicle position x [m]")
    intervals = {a.k: vibration_intervals(t, a.slip_state, a.tangential_force) for a in axles}
    for a_ in ax[:5]:
        for k, found in intervals.items():
            if a_ is not ax[4]:
                for iv in found:
                    a_.axvspan(iv.start, iv.end, color=_colour(k), alpha=0.12)
        a_.grid(alpha=0.3)
        a_.set_xlim(t[0], t[-1])
        if a_.get_legend_handles_labels()[0]:
            a_.legend(loc="upper right", fontsize=7, ncol=min(4, 2 * n))
    ax[4].set_xlabel("t [s]")
    _zoom(ax[5], t, axles, intervals)
    fig.suptitle(f"railgrip run {run.path.rsplit('/', 1)[-1]}" + ("" if n == 1 else f", {n} axles"), fontsize=10)
    return fig


def _colour(k: int) -> str:
    return f"C{(k - 1) % 10}"


def _levels(a, values: list[float], label: str, colour: str, style: str) -> None:
    """One horizontal line per distinct value of the axles' `values`, labelled with the axles it holds for."""
    n = len(values)
    for value in sorted(set(values)):
        which = [k for k, v in enumerate(values, start=1) if v == value]
        name = "" if len(which) == n else f" axle{'s' if len(which) > 1 else ''} {', '.join(map(str, which))}"
        a.axhline(value, color=colour, ls=style, lw=0.8, label=label + name)


def _zoom(z, t: np.ndarray, axles: list, intervals: dict) -> None:
    """The first ZOOM seconds of the earliest vibration interval over all axles: that axle's T and v_ss."""
    starts = [(found[0].start, k) for k, found in intervals.items() if found]
    if not starts:
        z.text(0.5, 0.5, "no vibrations: the contact adhered throughout", ha="center", va="center",
               transform=z.transAxes)
    else:
        _, k = min(starts)
        a, first = axles[k - 1], intervals[k][0]
        sel = (t >= first.start - 0.01) & (t <= first.start + ZOOM)
        z.plot(t[sel], a.tangential_force[sel] * 1e-3, lw=0.9, label="T [kN]")
        z.set_ylabel("T [kN]")
        z2 = z.twinx()
        z2.plot(t[sel], a.slip_velocity[sel], lw=0.9, color="C3", label="v_ss [m/s]")
        z2.set_ylabel("v_ss [m/s]")
        which = "" if len(axles) == 1 else f"axle {k}, "
        z.set_title(f"first vibration interval ({which}{ZOOM * 1e3:.0f} ms from its start at {first.start:.3f} s; "
                    + ("one slip event, no vibration)" if first.single_slip else
                       f"dominant frequency {first.dominant_frequency:.0f} Hz)"), fontsize=9)
    z.set_xlabel("t [s]")
    z.grid(alpha=0.3)
