"""The whole-vehicle table of docs/control.md, measured from the controlled bags (bags/control/, recorded live from
config/scenarios/control/ by `railgrip run`, bit for bit what `railgrip simulate` gives):

    python -m railgrip_core.studies.bag_study [BAG ...]        # default: bags/control/*.mcap
    python -m railgrip_core.studies.bag_study --plot OUT.png OPEN_LOOP_BAG CONTROLLED_BAG

One row per bag and axle: the axle's over-limit interval (the demand above what the patch holds: the axle on
the patch), its adhesion utilisation, slip events, longest stick-slip, re-adhesion time, peak and RMS slip speed
(railgrip_core.analysis.closed_loop_metrics, ground truth from the bag), and the vehicle's speed at the end.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..analysis.closed_loop_metrics import run_closed_loop_metrics

HEADER = ("| bag | axle | interval [s] | utilisation | slip events | longest stick-slip [s] | re-adhesion [s] | "
          "peak r·ω−v [m/s] | rms r·ω−v [m/s] | v at end [m/s] |")


def controller_name(run) -> str:
    from ..bagio.recording import run_controller
    ctrl = run_controller(run)
    return "open loop" if ctrl is None else str(ctrl.get("type"))


def table_rows(paths) -> list[str]:
    from ..runs.run import load_run

    rows = [HEADER, "|" + "---|" * (HEADER.count("|") - 1)]
    for path in paths:
        run = load_run(path)
        for k, intervals in enumerate(run_closed_loop_metrics(run), start=1):
            for m in intervals:
                rows.append(f"| {Path(path).stem} | {k} | {m.start:.2f}–{m.end:.2f} | {100 * m.utilisation:.2f} % | "
                            f"{m.slip_events} | {m.longest_vibration:.2f} | {m.readhesion_time:.3f} | "
                            f"{m.peak_slip_speed:.3f} | {m.rms_slip_speed:.3f} | {run.vehicle_speed[-1]:.2f} |")
    return rows


def plot_comparison(png: str, paths) -> None:
    """Torque (demand and applied), slip speed r*omega - v and T against T0 per axle, one column per bag
    (needs the `plot` extra: matplotlib)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..runs.run import load_run

    runs = [load_run(p) for p in paths]
    fig, axes = plt.subplots(3, len(runs), figsize=(6.5 * len(runs), 8.5), sharex=True, sharey="row", squeeze=False)
    for col, run in enumerate(runs):
        r = run_axle_params_radius(run)
        for k in range(1, run.n_axles + 1):
            a = run.axle(k)
            axes[0, col].plot(run.t, np.asarray(a.applied_torque) * 1e-3, lw=0.7, label=f"axle {k}")
            axes[1, col].plot(run.t, r * np.asarray(a.wheel_speed) - run.vehicle_speed, lw=0.7, label=f"axle {k}")
            line, = axes[2, col].plot(run.t, np.asarray(a.tangential_force) * 1e-3, lw=0.5, label=f"T axle {k}")
            axes[2, col].plot(run.t, np.asarray(a.adhesion_force) * 1e-3, lw=1.0, ls="--", color=line.get_color())
        axes[0, col].set_title(f"{Path(run.path).stem} ({controller_name(run)})")
        axes[1, col].set_ylim(-0.2, 3.0)
    axes[0, 0].set_ylabel("applied torque M [kN·m]")
    axes[1, 0].set_ylabel("slip speed r·ω − v [m/s]\n(clipped at 3)")
    axes[2, 0].set_ylabel("T (solid), T0 (dashed) [kN]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(png, dpi=110)


def run_axle_params_radius(run) -> float:
    from ..analysis.closed_loop_metrics import run_axle_params
    return run_axle_params(run)[0].wheel_radius


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--plot"]:
        plot_comparison(argv[1], argv[2:])
        print(f"wrote {argv[1]}")
        return 0
    paths = argv or sorted(str(p) for p in Path("bags/control").glob("*.mcap"))
    print("\n".join(table_rows(paths)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
