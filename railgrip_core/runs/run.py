"""A recorded run, loaded: a railgrip bag's state topics on one time base, per axle, with its provenance.

`load_run(path)` reads a bag (no ROS needed) into a `Run`.  The single axle is the vehicle with N = 1: a bag
of the single-axle layout (`railgrip_core.bagio.topics.STATE_TOPICS`, no `axle_<k>/` prefix, no vehicle position)
and one of the vehicle layout (`railgrip_core.bagio.topics.vehicle_topics`; its per-axle topics, or where the sim
recorded only its all-axle arrays, the columns of those) both give one `Axle` per wheelset (`run.axle(k)`,
k = 1 = leading), plus the vehicle-level arrays and the `railgrip` provenance.

Times are sim time [s]: a bag's log time is the sim time at the end of each publish period
(`railgrip_core.bagio.recording`).  The assertions on a run and its re-simulation are `railgrip_core.testing`.
"""

from __future__ import annotations

import dataclasses
import json
import os
import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .axles import Axle, RunWarning, Series, run_columns, vehicles_of
from ..bagio.bag import BagRecoveryWarning, TopicSeries, read_bag
from ..errors import BagError, ParameterError, RailgripError
from ..model.params import ModelParams
from ..bagio.recording import PROVENANCE, params_from_provenance, recorded_parameter_changes
from ..model.solver import Samples, State
from ..bagio.topics import CLOCK_TOPIC, STATE_TOPICS

__all__ = ["Run", "Axle", "Series", "RunWarning", "load_run", "where"]


@dataclass(frozen=True, eq=False)
class Run:
    """One recorded run: the state topics on one time base (one row per publish period) plus provenance.

    Array attributes, one value per publish period, taken at its end: `t` [s], `time_ns` [ns],
    `wheel_speed` ω [rad/s], `vehicle_speed` v [m/s], `tangential_force` T per wheel [N], `slip_velocity`
    [m/s], `slip_state` (uint8, 1 if the contact slipped in the period), `applied_torque` M after limits [N·m].
    `torque_cmd` is a `Series` of the commands at their arrival sim time; `clock` the /clock values [s].

    Per axle: `run.axle(k)` (k = 1..`n_axles`, 1 = leading) is an `Axle` with the same arrays for wheelset k,
    plus its `adhesion_force` T0 [N] and `measured_wheel_speed` [rad/s].  A single-axle bag is one
    axle: `run.axle(1)` holds the arrays above.  For a vehicle of N > 1 axles the per-axle attributes of the Run
    itself (`wheel_speed`, `tangential_force`, `slip_velocity`, `slip_state`, `applied_torque`) have shape
    (n, N), column k-1 = axle k, as in `VehicleSamples`, and `torque_cmd` is axle 1's.
    `vehicle_position` [m] (None for a single-axle bag, which does not record it) and `measured_vehicle_speed`
    [m/s] (the speed reference; the exact v where the run has no sensors) are vehicle-level.
    """

    path: str
    namespace: str  #: "" or e.g. "/ws1"
    time_ns: np.ndarray
    wheel_speed: np.ndarray
    vehicle_speed: np.ndarray
    tangential_force: np.ndarray
    slip_velocity: np.ndarray
    slip_state: np.ndarray
    applied_torque: np.ndarray
    torque_cmd: Series
    clock: np.ndarray
    provenance: dict[str, Any]  #: the `railgrip` metadata record, JSON values decoded; {} if absent
    recovered: bool  #: the file was cut; only its complete chunks were read
    topics: dict[str, TopicSeries] = field(repr=False)  #: every topic as read, names as in the bag
    metadata: dict[str, dict[str, str]] = field(repr=False)  #: every metadata record, raw strings
    notes: tuple[str, ...] = ()  #: what load_run had to drop or recover, for messages
    axles: tuple[Axle, ...] = field(default=(), repr=False)  #: one per wheelset, leading first
    vehicle_position: np.ndarray | None = None  #: [m]; None for a single-axle bag
    measured_vehicle_speed: np.ndarray | None = None  #: [m/s]
    layout: str = "legacy"  #: "legacy" (the single-axle layout, `topics.STATE_TOPICS`) or "vehicle"

    @property
    def n_axles(self) -> int:
        """Driven wheelsets in the run (1 for a single-axle bag)."""
        return max(len(self.axles), 1)

    def axle(self, k: int) -> Axle:
        """Wheelset k (1 = leading, ..., n_axles)."""
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= self.n_axles:
            raise ValueError(f"`axle` must be an axle number in 1..{self.n_axles} (1 = leading) for "
                             f"{where(self)}, got {k!r}")
        if not self.axles:  # a Run built by hand from its single-axle arrays alone
            return Axle(1, self.time_ns, self.wheel_speed, self.tangential_force, self.slip_velocity, self.slip_state,
                        self.applied_torque, None, self.wheel_speed, None, self.torque_cmd)
        return self.axles[int(k) - 1]

    @property
    def t(self) -> np.ndarray:
        """Sample times [s]."""
        return self.time_ns * 1e-9

    def __len__(self) -> int:
        return len(self.time_ns)

    # --- provenance ----------------------------------------------------------------------------------
    @property
    def params(self) -> ModelParams | None:
        """The model parameters the run was recorded with; None if the bag has no provenance."""
        record = self.metadata.get(PROVENANCE)
        if not record or "params" not in record:
            return None
        try:
            return params_from_provenance(record)
        except (ParameterError, TypeError, ValueError) as err:
            raise BagError(self.path, f"provenance `params` is unusable: {err}") from None

    @property
    def scenario(self) -> dict | None:
        """The scenario as read by the recorder (torque table, duration, rates), if recorded."""
        value = self.provenance.get("scenario")
        return value if isinstance(value, dict) else None

    @property
    def physics_rate(self) -> float | None:
        """[Hz]"""
        return _float_or_none(self.provenance.get("physics_rate"))

    @property
    def publish_rate(self) -> float | None:
        """[Hz]"""
        return _float_or_none(self.provenance.get("publish_rate"))

    @property
    def initial_state(self) -> State | None:
        """The state at sim time 0 (from the provenance, else from the scenario)."""
        init = self.provenance.get("initial_state")
        if not isinstance(init, Mapping) and self.scenario is not None:
            init = self.scenario.get("initial_state") or {}
        if not isinstance(init, Mapping):
            return None
        return State(*(float(init.get(k, 0.0)) for k in State._fields))

    @property
    def railgrip_version(self) -> str | None:
        value = self.provenance.get("railgrip_version")
        return None if value is None else str(value)

    @property
    def source(self) -> str | None:
        """Who recorded it: "railgrip simulate", "railgrip_sim node", ..."""
        value = self.provenance.get("source")
        return None if value is None else str(value)

    @property
    def duration(self) -> float:
        """Sim time of the last sample [s] (0.0 for an empty run)."""
        return float(self.time_ns[-1]) * 1e-9 if len(self) else 0.0

    def samples(self) -> Samples:
        """The run as a `Samples` block (the single-axle layout's block, as `scenario.simulate` returns it)."""
        if self.n_axles > 1:
            raise ValueError(f"{where(self)} is a vehicle of {self.n_axles} axles: Samples holds one axle; "
                             f"use run.axle(k)")
        return Samples(self.time_ns, self.wheel_speed, self.vehicle_speed, self.tangential_force,
                       self.applied_torque, self.slip_velocity, self.slip_state)


def _float_or_none(value) -> float | None:
    try:
        return None if value is None else float(value)
    except (TypeError, ValueError):
        return None


def _decode_provenance(record: Mapping[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, text in record.items():
        try:
            out[key] = json.loads(text)
        except (TypeError, ValueError):
            out[key] = text  # plain strings such as the version
    return out


def where(run: Run) -> str:
    """The run's file name, as messages name it."""
    return os.path.basename(run.path)



# --- loading -----------------------------------------------------------------------------------------

def _namespaces(run_topics: Mapping[str, TopicSeries]) -> dict[str, dict[str, str]]:
    """namespace -> {single-axle state topic: its name in the bag}.  The batch path writes relative names
    ("wheel_speed"), a recorder absolute ones ("/wheel_speed", "/ws1/wheel_speed"); "" and "/" both mean no namespace."""
    found: dict[str, dict[str, str]] = {}
    for name, series in run_topics.items():
        head, _, base = name.rpartition("/")
        if base in STATE_TOPICS and STATE_TOPICS[base][0] == series.msgtype:
            found.setdefault(head.strip("/"), {})[base] = name
    return found


def load_run(path, *, namespace: str | None = None) -> Run:
    """Read a railgrip bag into a `Run` (no ROS needed): the single-axle layout or the vehicle layout, one
    reader for both (`axles.run_columns`).

    `namespace`: which wheelset (or vehicle) to take when a bag holds several (e.g. "/ws1"); by default the
    only one.  Raises `BagError` naming the file and what is wrong (missing, empty, not MCAP, corrupt, not a
    railgrip bag, no state topics); a cut file is read up to its last complete chunk with a `BagRecoveryWarning`.
    """
    path = os.fspath(path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            bag = read_bag(path)
        except BagError:
            raise
        except RailgripError as err:  # the reader's own errors always name the file; keep that promise here
            raise BagError(path, str(err)) from None
    notes = []
    for w in caught:  # re-issue from here, so the warning points at the caller's line
        if issubclass(w.category, BagRecoveryWarning):
            notes.append(str(w.message).removeprefix(f"{bag.path}: "))
        warnings.warn(w.message, w.category, stacklevel=2)
    ns, n_axles, layout = _choose_run(path, bag, namespace)
    cols = run_columns(bag, path, ns, n_axles, layout)
    for message in cols.dropped:
        warnings.warn(RunWarning(message), stacklevel=2)
        notes.append(message.removeprefix(f"{path}: "))
    axles = cols.axles
    if layout == "legacy" and axles[0].adhesion_force is None:  # the single-axle layout does not record T0
        axles = (dataclasses.replace(axles[0], adhesion_force=_legacy_adhesion_force(path, bag.metadata,
                                                                                      cols.time_ns)),)

    def per_axle(name: str) -> np.ndarray:
        """One axle's array for N = 1; (n, N) for a vehicle, column k-1 = axle k."""
        if len(axles) == 1:
            return getattr(axles[0], name)
        return np.column_stack([getattr(axle, name) for axle in axles])

    clock = bag.topics.get(CLOCK_TOPIC)
    return Run(
        path=path, namespace="/" + ns if ns else "", time_ns=cols.time_ns, wheel_speed=per_axle("wheel_speed"),
        vehicle_speed=cols.vehicle_speed, tangential_force=per_axle("tangential_force"),
        slip_velocity=per_axle("slip_velocity"), slip_state=per_axle("slip_state"),
        applied_torque=per_axle("applied_torque"), torque_cmd=axles[0].torque_cmd,
        clock=np.asarray(clock.values, dtype=float) if clock is not None else np.empty(0),
        provenance=_decode_provenance(bag.metadata.get(PROVENANCE, {})), recovered=bag.recovered,
        topics=dict(bag.topics), metadata={k: dict(v) for k, v in bag.metadata.items()}, notes=tuple(notes),
        axles=axles, vehicle_position=cols.vehicle_position, measured_vehicle_speed=cols.measured_vehicle_speed,
        layout=layout)


def _choose_run(path: str, bag, namespace: str | None) -> tuple[str, int, str]:
    """(namespace, N axles, layout) of the run to load.  A vehicle (anchored at its `vehicle_position`) is
    preferred; else the single-axle layout's state topics, under the given namespace or the only one."""
    vehicles = vehicles_of(bag)
    ns = None if namespace is None else namespace.strip("/")
    if (ns is None and vehicles) or ns in vehicles:
        if ns is None and len(vehicles) > 1:
            raise BagError(path, f"holds several vehicles {sorted('/' + v for v in vehicles)}; "
                                 f"pass namespace= to choose one")
        ns = next(iter(vehicles)) if ns is None else ns
        return ns, vehicles[ns], "vehicle"
    spaces = _namespaces(bag.topics)
    if ns is not None:
        if ns not in spaces:
            raise BagError(path, f"no state topics under namespace {namespace!r}; namespaces present: "
                                 f"{sorted('/' + s for s in spaces) or 'none'}")
    elif len(spaces) == 1:
        ns = next(iter(spaces))
    elif not spaces:
        raise BagError(path, f"no railgrip state topics ({', '.join(STATE_TOPICS)}) with their types; "
                             f"topics present: {sorted(bag.topics)}")
    else:
        raise BagError(path, f"holds several wheelsets {sorted('/' + s for s in spaces)}; "
                             f"pass namespace= to choose one")
    return ns, 1, "legacy"


def _legacy_adhesion_force(path: str, metadata, time_ns: np.ndarray) -> np.ndarray | None:
    """T0 [N] at each period end of a single-axle run: the recorded parameter, then each recorded change from the
    first period that ends after it; None without a usable provenance."""
    record = metadata.get(PROVENANCE)
    if not record or "params" not in record:
        return None
    try:
        t0 = np.full(len(time_ns), params_from_provenance(record).adhesion_force)
    except (ParameterError, TypeError, ValueError):
        return None
    try:
        changes = recorded_parameter_changes(path, metadata)
    except BagError:
        return None  # re-simulation names the bad record; reading the run need not fail over it
    for t_ns, values in changes:
        if "adhesion_force" in values:
            t0[time_ns > t_ns] = values["adhesion_force"]
    return t0

