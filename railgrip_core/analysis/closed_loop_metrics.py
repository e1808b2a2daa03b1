"""The closed-loop metrics of docs/control.md for every axle of a whole-vehicle run (a bag or samples in memory):
per axle, one `analysis.AxleMetrics` per interval in which the driver's demand exceeds what the contact under
that axle holds (`analysis.holding_torque` with the T0 under it).

Ground truth (T, T0, true v) is used here, to judge a controller; the controller itself never sees it.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..runs.events import AxleMetrics, axle_metrics, holding_torque
from ..errors import BagError
from ..model.params import ModelParams
from ..bagio.recording import run_controller


def vehicle_axle_metrics(axle_params: Sequence[ModelParams], t, vehicle_speed, demand, wheel_speed, force,
                         available, slipped, slip_velocity) -> list[list[AxleMetrics]]:
    """Per axle (leading first) the metrics of each over-limit interval.  Arrays (n,) for t [s] and the vehicle
    speed v [m/s]; (n, N) for the driver's demand [N·m], ω [rad/s], T [N], T0 [N], the slip flag and the
    frictional slip velocity [m/s].  `axle_params[k].mass` is the mass the axle carries (the holding torque's
    inertia term)."""
    t, v = np.asarray(t, dtype=float), np.asarray(vehicle_speed, dtype=float)
    cols = [np.asarray(x).reshape(len(t), -1) for x in (demand, wheel_speed, force, available, slipped, slip_velocity)]
    out = []
    for k, p in enumerate(axle_params):
        d, w, f, t0, s, sv = (c[:, k] for c in cols)
        out.append(axle_metrics(t, d, holding_torque(p, t0, v), f, t0, s, p.wheel_radius * w - v, sv))
    return out


def demand_series(topics_of, namespace: str = ""):
    """The `traction_demand` topic of a run (or a BagRun's topics) under its namespace, or None."""
    topics = getattr(topics_of, "topics", topics_of)
    ns = getattr(topics_of, "namespace", namespace).strip("/")
    return topics.get(f"/{ns}/traction_demand" if ns else "/traction_demand")


def run_driver_demand(run) -> np.ndarray:
    """The driver's demand [N·m] in force over each publish period of a controlled vehicle run, from its
    `traction_demand` topic (the latest message sent at or before the period's start); BagError if absent."""
    series = demand_series(run)
    if series is None or len(series.values) == 0:
        raise BagError(run.path, "has no `traction_demand`: not a controlled vehicle run")
    return _held(run, series)


def run_axle_params(run) -> list[ModelParams]:
    """Each axle's parameters from a vehicle run's provenance."""
    from ..runs.vehicle_resim import vehicle_from_record
    if "vehicle" not in run.provenance:
        raise BagError(run.path, "has no `vehicle` provenance: not a vehicle run")
    return [a.params for a in vehicle_from_record(run.provenance["vehicle"]).axles]


def run_closed_loop_metrics(run) -> list[list[AxleMetrics]]:
    """`vehicle_axle_metrics` of a loaded vehicle bag (railgrip_core.runs.run.load_run).  The demand is the
    recorded `traction_demand`, or, in a controlled run recorded live without it, the scenario's `torque` table
    (its mean over each period, as `railgrip drive` sends it), or, in an open-loop run, the applied commands'
    source: the scenario's `torque`
    table, as recorded on `torque_cmd` (a node's run) or from the provenance (a batch run: its mean over each
    period, as `railgrip drive` sends it)."""
    axles = [run.axle(k) for k in range(1, run.n_axles + 1)]
    if demand_series(run) is not None:
        demand = np.column_stack([run_driver_demand(run)] * run.n_axles)
    elif run_controller(run) is not None:
        # a live run (`railgrip run`): the sim records the controller's commands, not the driver's demand, and
        # the driver sent the scenario's `torque` table as the mean over each period (bit for bit the batch
        # run's recorded `traction_demand`, bags/README.md)
        demand = np.column_stack([_scenario_demand(run)] * run.n_axles)
    elif all(len(a.torque_cmd) for a in axles):
        demand = np.column_stack([_held(run, a.torque_cmd) for a in axles])
    else:
        demand = np.column_stack([_scenario_demand(run)] * run.n_axles)
    stack = lambda name: np.column_stack([np.asarray(getattr(a, name), dtype=float) for a in axles])  # noqa: E731
    return vehicle_axle_metrics(run_axle_params(run), run.t, run.vehicle_speed, demand, stack("wheel_speed"),
                                stack("tangential_force"), stack("adhesion_force"), stack("slip_state"),
                                stack("slip_velocity"))


def _scenario_demand(run) -> np.ndarray:
    from ..control.loop import profile_demand
    from ..model.profiles import TorqueProfile
    table = (run.scenario or {}).get("torque")
    if table is None:
        raise BagError(run.path, "has neither `traction_demand`, nor commands, nor a scenario `torque` table")
    period = 1.0 / run.publish_rate
    demand = profile_demand(TorqueProfile.from_pairs(table), period)
    return np.array([demand(t - period) for t in run.t])


def _held(run, series) -> np.ndarray:
    """A command series held over the periods: the latest one sent at or before each period's start."""
    stamps = np.asarray(series.log_time_ns, dtype=np.int64)
    values = np.asarray(series.values, dtype=float)
    period_ns = int(round(1e9 / run.publish_rate))
    idx = np.searchsorted(stamps, run.time_ns - period_ns, side="right") - 1
    return np.where(idx >= 0, values[np.clip(idx, 0, None)], 0.0)


def describe_closed_loop(metrics: list[list[AxleMetrics]]) -> list[str]:
    """One line per axle and over-limit interval, as `inspect` prints them."""
    lines = []
    for k, intervals in enumerate(metrics, start=1):
        if not intervals:
            lines.append(f"axle {k}: the demand never exceeds what the contact holds")
        for m in intervals:
            lines.append(f"axle {k} {m.start:.3f}-{m.end:.3f} s: utilisation {100 * m.utilisation:.2f} % "
                         f"(mean T {m.mean_force:.0f} of T0 {m.mean_available:.0f} N), {m.slip_events} slip events, "
                         f"longest stick-slip {m.longest_vibration:.2f} s, re-adhesion {m.readhesion_time:.3f} s, "
                         f"slip speed peak {m.peak_slip_speed:.3f} rms {m.rms_slip_speed:.3f} m/s")
    return lines
