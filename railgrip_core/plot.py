"""The plot of a recorded run, laid out like Lewandowski et al. 2022, Figs. 6-8 (matplotlib, Agg backend).

Panels, over sim time: the tangential force T [kN] with T0 and T01; the slip velocity v_ss [m/s]; the
circumferential wheel speed r·omega and the vehicle speed v [m/s]; the applied axle torque M [kN·m] with the
paper's M0 (at the axle) and the quasi-static threshold; and a zoom on the first 0.1 s of the first vibration
interval (T and v_ss), where the stick-slip cycles can be seen one by one.
"""

from __future__ import annotations

import warnings

import numpy as np

from .analysis import paper_threshold_axle, quasi_static_threshold, vibration_intervals
from .bag import BagRecoveryWarning, read_bag
from .errors import BagError
from .recording import PROVENANCE, params_from_provenance

ZOOM = 0.1  # [s] shown of the first vibration interval


def plot_bag(bag: str, png: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagRecoveryWarning)
        run = read_bag(bag)
    if _plot_vehicles(run, png):
        return
    needed = ("tangential_force", "slip_velocity", "wheel_speed", "vehicle_speed", "applied_torque", "slip_state")
    series = {k: run.first(k) for k in needed}
    missing = [k for k, s in series.items() if s is None]
    if missing:
        raise BagError(bag, f"cannot plot: topics {missing} missing")
    n = min(len(s.t) for s in series.values())
    if n == 0:
        raise BagError(bag, "cannot plot: no samples")
    t = series["tangential_force"].t[:n]
    T, vss, w, v, M, slip = (np.asarray(series[k].values[:n], dtype=float) for k in needed)
    params = None
    if PROVENANCE in run.metadata:
        try:
            params = params_from_provenance(run.metadata[PROVENANCE])
        except Exception:  # plot what we can without the thresholds
            params = None
    r = params.wheel_radius if params is not None else None

    fig, ax = plt.subplots(5, 1, figsize=(10, 13), constrained_layout=True)
    ax[0].plot(t, T * 1e-3, lw=0.6, label="T")
    if params is not None:
        ax[0].axhline(params.adhesion_force * 1e-3, color="k", ls="--", lw=0.7, label="T0")
        ax[0].axhline(params.sliding_force * 1e-3, color="grey", ls=":", lw=0.7, label="T01")
    ax[0].set_ylabel("tangential force T [kN]")
    ax[1].plot(t, vss, lw=0.6, color="C3")
    ax[1].set_ylabel("slip velocity v_ss [m/s]")
    if r is not None:
        ax[2].plot(t, r * w, lw=0.8, label="r·ω")
    else:
        ax[2].plot(t, w, lw=0.8, label="ω [rad/s]")
    ax[2].plot(t, v, lw=0.8, label="v")
    ax[2].set_ylabel("speed [m/s]")
    ax[3].plot(t, M * 1e-3, lw=0.8, label="applied M")
    if params is not None:
        ax[3].axhline(paper_threshold_axle(params) * 1e-3, color="k", ls="--", lw=0.7, label="paper M0 (axle)")
        ax[3].axhline(quasi_static_threshold(params) * 1e-3, color="C2", ls=":", lw=0.9, label="quasi-static")
    ax[3].set_ylabel("axle torque M [kN·m]")
    intervals = vibration_intervals(t, slip, T)
    for a in ax[:4]:
        for iv in intervals:
            a.axvspan(iv.start, iv.end, color="orange", alpha=0.12)
        a.grid(alpha=0.3)
        a.set_xlim(t[0], t[-1])
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="upper right", fontsize=8)
    ax[3].set_xlabel("t [s]")
    z = ax[4]
    if intervals:
        a0 = intervals[0].start
        sel = (t >= a0 - 0.01) & (t <= a0 + ZOOM)
        z.plot(t[sel], T[sel] * 1e-3, lw=0.9, label="T [kN]")
        z.set_ylabel("T [kN]")
        z2 = z.twinx()
        z2.plot(t[sel], vss[sel], lw=0.9, color="C3", label="v_ss [m/s]")
        z2.set_ylabel("v_ss [m/s]")
        z.set_title(f"first vibration interval, {ZOOM * 1e3:.0f} ms from its start ({intervals[0].start:.3f} s; "
                    + ("one slip event, no vibration)" if intervals[0].single_slip else
                       f"dominant frequency {intervals[0].dominant_frequency:.0f} Hz)"), fontsize=9)
    else:
        z.text(0.5, 0.5, "no vibrations: the contact adhered throughout", ha="center", va="center",
               transform=z.transAxes)
    z.set_xlabel("t [s]")
    z.grid(alpha=0.3)
    fig.suptitle(f"railgrip run {run.path.rsplit('/', 1)[-1]}", fontsize=10)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def _plot_vehicles(run, png: str) -> bool:
    """A vehicle-layout bag gets the per-axle plot (railgrip_core.vehicle_plot); False for a single-axle bag."""
    from railgrip_core.axles import vehicle_columns, vehicles_of
    from railgrip_core.vehicle_plot import plot_vehicle

    vehicles = vehicles_of(run)
    if not vehicles:
        return False
    ns, n_axles = sorted(vehicles.items())[0]  # of several vehicles, the first by namespace
    params = None
    if PROVENANCE in run.metadata:
        try:
            params = params_from_provenance(run.metadata[PROVENANCE])
        except Exception:  # plot what we can without r
            params = None
    plot_vehicle(vehicle_columns(run, run.path, ns, n_axles), png, params,
                 f"railgrip run {run.path.rsplit('/', 1)[-1]}, {n_axles} axles")
    return True
