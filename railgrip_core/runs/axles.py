"""A recorded run's state topics on one time base, and per axle: what `railgrip_core.runs.run.load_run` builds.

Every output of a publish period carries the period's end sim time (`railgrip_core.bagio.recording`), so the rows of
a run are the log times its state topics share.  `aligned_periods` finds them (and says what it dropped);
`run_columns` reads a run of either layout (the single-axle `STATE_TOPICS`, or the vehicle layout of
`railgrip_core.bagio.topics.vehicle_topics`) into one `Axle` per wheelset plus the vehicle-level arrays.  A vehicle
recorded without its per-axle topics (the sim's `per_axle_topics` false) is read from the columns of its all-axle
arrays (`axles/...`, `sensors/axles/wheel_speed`; `vehicles_of` finds its N from their length), and each axle's
`torque_cmd` merges its own commands with its item of the `commands` arrays.  No ROS needed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..bagio.bag import BagRun, JointStates, TopicSeries
from ..model.command_rule import array_refusal
from ..errors import BagError
from ..bagio.topics import (ARRAY_OF, AXLE_TOPICS, COMMAND_TYPE, COMMANDS_TOPIC, COMMANDS_TYPE, FLOAT64_TYPE,
                            JOINT_STATE_TYPE, JOINT_STATES_TOPIC, SENSOR_TOPICS, SENSORS_PREFIX, STATE_TOPICS,
                            UINT8_TYPE, array_topic, axle_topic, command_topic, find_vehicles, joint_names,
                            sensor_topic)
from ..model.vehicle_samples import reading_field


class RunWarning(UserWarning):
    """A bag was read, but not all of it lines up (a state topic lacks some periods)."""


@dataclass(frozen=True, eq=False)
class Series:
    """Messages of one topic at their own times (commands arrive when they arrive)."""

    log_time_ns: np.ndarray  #: [ns] int64
    t: np.ndarray  #: [s]
    values: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    @classmethod
    def empty(cls) -> "Series":
        return cls(np.empty(0, dtype=np.int64), np.empty(0), np.empty(0))

    @classmethod
    def of(cls, series: TopicSeries | None) -> "Series":
        """The Float64 messages of a topic (commands); empty if absent or of another type."""
        if series is None or series.msgtype != COMMAND_TYPE:
            return cls.empty()
        return cls(series.log_time_ns, series.t, np.asarray(series.values, dtype=float))

    @classmethod
    def of_axle(cls, per_axle: TopicSeries | None, commands: TopicSeries | None, axle: int, n_axles: int
                ) -> "Series":
        """Axle `axle`'s commands (0 = leading): its own Float64 topic's, and item `axle` of every all-axle
        `commands` array, merged in arrival order (an array and a Float64 of one sim time: the Float64 first).
        An array the sim refused (`command_rule.array_refusal`: not N finite values) is NaN on every axle here,
        as a refused Float64 is recorded."""
        own = cls.of(per_axle)
        if commands is None or commands.msgtype != COMMANDS_TYPE or not len(commands.log_time_ns):
            return own
        rows = commands.values
        if not (isinstance(rows, np.ndarray) and rows.ndim == 2):  # arrays of different lengths: decoded dicts
            rows = [m["data"] for m in rows]
        column = np.array([row[axle] if array_refusal(row, n_axles) is None else np.nan for row in rows], dtype=float)
        if not len(own):
            return cls(commands.log_time_ns, commands.t, np.asarray(column, dtype=float))
        log = np.concatenate([own.log_time_ns, commands.log_time_ns])
        order = np.argsort(log, kind="stable")
        return cls(log[order], np.concatenate([own.t, commands.t])[order],
                   np.concatenate([own.values, np.asarray(column, dtype=float)])[order])


@dataclass(frozen=True, eq=False)
class Axle:
    """One driven wheelset of a run, one value per publish period (taken at its end), like `Run`'s arrays.

    `k` is the axle number (1 = leading).  `slip_state` (alias `slipped`) is 1 where the contact slipped in
    the period.  `adhesion_force` T0 under the axle [N]: recorded by a vehicle run; for a single-axle run rebuilt
    from the recorded parameters and their changes; None where unknown.  `measured_wheel_speed` is the
    tooth-wheel reading [rad/s] (the exact ω where the run has no sensor topics).  `wheel_angle` [rad] comes
    from `joint_states` (None without it).  `torque_cmd` holds the commands at their arrival sim time.

    Every per-axle output of `topics.AXLE_TOPICS` is an attribute by its topic name, and every per-axle sensor
    reading of `topics.SENSOR_TOPICS` one named `measured_<name>`; those without a field below are in `more`
    (read as attributes too).  An output the single-axle layout lacks is optional (None where a bag lacks it);
    a reading a bag lacks is the exact output of its name.
    """

    k: int
    time_ns: np.ndarray  #: [ns]
    wheel_speed: np.ndarray  #: ω [rad/s]
    tangential_force: np.ndarray  #: T per wheel [N]
    slip_velocity: np.ndarray  #: slip distance / period [m/s]
    slip_state: np.ndarray  #: uint8
    applied_torque: np.ndarray  #: M after the drive's limits [N·m]
    adhesion_force: np.ndarray | None  #: T0 under the axle [N]
    measured_wheel_speed: np.ndarray  #: [rad/s]
    wheel_angle: np.ndarray | None  #: [rad]
    torque_cmd: Series
    more: Mapping[str, np.ndarray | None] = field(default_factory=dict, repr=False)  #: outputs without a field

    def __getattr__(self, name: str):
        more = self.__dict__.get("more", {})
        if name in more:
            return more[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @classmethod
    def of(cls, k: int, time_ns: np.ndarray, columns: Mapping[str, np.ndarray | None], wheel_angle, torque_cmd
           ) -> "Axle":
        """Axle k from its columns by attribute name (outputs by topic name, readings as `measured_<name>`)."""
        own = {name: value for name, value in columns.items() if name in _AXLE_FIELDS}
        return cls(k=k, time_ns=time_ns, wheel_angle=wheel_angle, torque_cmd=torque_cmd, **own,
                   more={name: value for name, value in columns.items() if name not in _AXLE_FIELDS})

    @property
    def t(self) -> np.ndarray:
        """Sample times [s]."""
        return self.time_ns * 1e-9

    @property
    def slipped(self) -> np.ndarray:
        """The same as `slip_state` (the name `VehicleSamples` uses)."""
        return self.slip_state

    def __len__(self) -> int:
        return len(self.time_ns)


_AXLE_FIELDS = frozenset(Axle.__dataclass_fields__) - {"k", "time_ns", "wheel_angle", "torque_cmd", "more"}


def aligned_periods(path: str, series: Mapping[str, TopicSeries], recovered: bool, what: str
                    ) -> tuple[np.ndarray, list[str]]:
    """(the log times [ns] every topic of `series` (full name -> series) holds, warnings on what was dropped).

    A topic that repeats a sim time is a BagError (two runs or a reset in one bag).  Periods missing from some
    topic are dropped, and a `RunWarning` text (starting with the path) says so, except for the tail of a cut
    file (one chunk ends mid-period); the caller issues it.  `what` names the topics in the error for an empty
    result ("all six state topics")."""
    notes: list[str] = []
    for name, s in series.items():
        if len(s.log_time_ns) > 1 and np.any(np.diff(s.log_time_ns) <= 0):
            k = int(np.flatnonzero(np.diff(s.log_time_ns) <= 0)[0])
            raise BagError(path, f"topic {name!r} repeats sim time {s.log_time_ns[k + 1] * 1e-9:.9f} s "
                                 f"(message {k + 1}): two runs or a reset in one bag")
    first = next(iter(series.values()))
    common = first.log_time_ns
    for s in series.values():
        common = np.intersect1d(common, s.log_time_ns, assume_unique=True)
    longest = max(len(s.log_time_ns) for s in series.values())
    if len(common) < longest:
        dropped = longest - len(common)
        last_common = common[-1] if len(common) else -1
        only_tail = all(np.all(s.log_time_ns[~np.isin(s.log_time_ns, common)] > last_common)
                        for s in series.values())
        if not (recovered and only_tail):
            short = sorted(name for name, s in series.items() if len(s.log_time_ns) < longest)
            notes.append(f"{path}: {dropped} publish periods lack some state topic ({', '.join(short)}) and "
                         f"were dropped; {len(common)} periods kept")
    if len(common) == 0:
        raise BagError(path, f"no publish period with {what}: the run is empty")
    return common.astype(np.int64), notes


def column(series: TopicSeries, common: np.ndarray) -> np.ndarray:
    """The values of `series` at the log times `common` (all of which it holds)."""
    keep = np.isin(series.log_time_ns, common, assume_unique=True)
    values = series.values
    if isinstance(values, JointStates):
        raise TypeError("column() takes a Float64/UInt8 series")
    return np.asarray(values)[keep]


@dataclass(frozen=True)
class VehicleColumns:
    """What `run_columns` reads: the shared periods, the vehicle-level arrays, the axles."""

    time_ns: np.ndarray
    vehicle_speed: np.ndarray  #: [m/s]
    vehicle_position: np.ndarray | None  #: [m]; None for the single-axle layout, which does not record it
    measured: Mapping[str, np.ndarray]  #: vehicle-level `SENSOR_TOPICS` reading -> values (the exact ones if absent)
    axles: tuple[Axle, ...]
    dropped: tuple[str, ...]  #: `RunWarning` texts from `aligned_periods`, for the caller to issue

    @property
    def measured_vehicle_speed(self) -> np.ndarray:
        """The speed reference's reading [m/s] (the exact v without a sensors topic)."""
        return self.measured["vehicle_speed"]


def vehicle_columns(bag: BagRun, path: str, namespace: str, n_axles: int) -> VehicleColumns:
    """`run_columns` of the vehicle layout."""
    return run_columns(bag, path, namespace, n_axles, "vehicle")


def run_columns(bag: BagRun, path: str, namespace: str, n_axles: int, layout: str) -> VehicleColumns:
    """Read the run under `namespace` ("" or e.g. "train1") with `n_axles` axles out of a bag, one reader for
    both layouts (`railgrip_core.bagio.recording`).

    `layout` "vehicle": required per axle the `AXLE_TOPICS` the single-axle layout has too (wheel_speed,
    tangential_force, slip_velocity, slip_state, applied_torque; each from its own topic, else from its column
    of the all-axle array `axles/<name>`); at the top vehicle_speed, vehicle_position.  The other `AXLE_TOPICS`
    (adhesion_force), the `SENSOR_TOPICS` and joint_states are used when present (and then must hold the same
    periods).  `layout` "legacy" (the single-axle layout, N = 1): the six `STATE_TOPICS` alone;
    `vehicle_position` is then None.  Errors name the file and the missing topics."""
    if layout not in ("vehicle", "legacy"):
        raise ValueError(f"`layout` must be 'vehicle' or 'legacy', got {layout!r}")
    single = layout == "legacy"
    if single and n_axles != 1:
        raise ValueError(f"the single-axle layout has one axle, got `n_axles` = {n_axles!r}")

    def full(rel: str, msgtype: str = FLOAT64_TYPE) -> str | None:
        """The bag's name of topic `rel` of this vehicle (absolute, or relative in older bags) of `msgtype`."""
        for name in (f"/{namespace}/{rel}" if namespace else f"/{rel}", f"{namespace}/{rel}" if namespace else rel):
            if name in bag.topics and bag.topics[name].msgtype == msgtype:
                return name
        return None

    def source(rel: str, msgtype: str, k: int | None, array: str) -> tuple[str, int | None] | None:
        """Where the values of `rel` (of axle k, None: vehicle-level) are: (bag topic, None) for its own topic,
        (bag topic, k-1) for column k-1 of the all-axle array `array` that carries it (a bag recorded without
        the per-axle topics); None: absent."""
        own = full(rel, msgtype)
        if own is not None or single or k is None:
            return None if own is None else (own, None)
        name = full(array, ARRAY_OF[msgtype])
        if name is None:
            return None
        width = _width(bag.topics[name])
        if width != n_axles:
            raise BagError(path, f"topic {name!r} holds {width} values per message, the vehicle has {n_axles} axles")
        return name, k - 1

    axle_range = range(1, n_axles + 1)
    # topic -> (message type, axle k or None, the all-axle array that also carries it)
    wanted = {axle_topic(name, k, n_axles): (msgtype, k, array_topic(name))
              for k in axle_range for name, (msgtype, _) in AXLE_TOPICS.items()}
    wanted.update({"vehicle_speed": (FLOAT64_TYPE, None, ""), "vehicle_position": (FLOAT64_TYPE, None, "")})
    for name, (msgtype, per_axle) in SENSOR_TOPICS.items():
        for k in axle_range if per_axle else (None,):
            wanted[sensor_topic(name, k, n_axles)] = (msgtype, k, SENSORS_PREFIX + array_topic(name))
    required = [axle_topic(name, k, n_axles) for k in axle_range for name in AXLE_TOPICS if name in STATE_TOPICS] \
        + ["vehicle_speed"] + ([] if single else ["vehicle_position"])
    optional = [] if single else [rel for rel in wanted if rel not in required]
    sources = {rel: source(rel, *wanted[rel]) for rel in required + optional}
    missing = [rel for rel in required if sources[rel] is None]
    if missing and single:
        raise BagError(path, f"state topics {sorted(missing)} are missing (namespace {'/' + namespace!r}); "
                             f"topics present: {sorted(bag.topics)}")
    if missing:
        raise BagError(path, f"vehicle run{' in /' + namespace if namespace else ''} ({n_axles} axles) lacks "
                             f"state topics {missing} (with their types, or their all-axle arrays); topics present: "
                             f"{sorted(bag.topics)}")
    names = {rel: found for rel, found in sources.items() if found is not None}
    joints_name = None if single else full(JOINT_STATES_TOPIC, JOINT_STATE_TYPE)
    joints = bag.topics[joints_name] if joints_name is not None else None
    aligned = {name: bag.topics[name] for name, _ in names.values()}
    if joints is not None:
        aligned[joints_name] = joints
    common, dropped = aligned_periods(path, aligned, bag.recovered,
                                      "all six state topics" if single else "all state topics")

    def get(rel: str) -> np.ndarray | None:
        found = names.get(rel)
        if found is None:
            return None
        values = column(bag.topics[found[0]], common)
        return values if found[1] is None else values[:, found[1]]

    angles = _wheel_angles(joints, common, n_axles) if joints is not None else None
    commands = None if single else bag.topics.get(full(COMMANDS_TOPIC, COMMANDS_TYPE) or "")

    def reading(name: str, k: int | None, exact: Mapping[str, np.ndarray | None]) -> np.ndarray | None:
        """Sensor reading `name` of axle k (None: vehicle-level); the exact output of its name if absent."""
        values = get(sensor_topic(name, k, n_axles))
        return exact[name] if values is None else values

    axles = []
    for k in axle_range:
        columns = {}
        for name, (msgtype, _) in AXLE_TOPICS.items():
            values = get(axle_topic(name, k, n_axles))
            columns[name] = values.astype(np.uint8) if values is not None and msgtype == UINT8_TYPE else values
        for name, (_, per_axle) in SENSOR_TOPICS.items():
            if per_axle:
                columns[reading_field(name)] = reading(name, k, columns)
        axles.append(Axle.of(k, common, columns, None if angles is None else angles[:, k - 1],
                             Series.of_axle(bag.topics.get(full(command_topic(k, n_axles), COMMAND_TYPE) or ""),
                                            commands, k - 1, n_axles)))
    vehicle = {"vehicle_speed": get("vehicle_speed"), "vehicle_position": None if single else get("vehicle_position")}
    measured = {name: reading(name, None, vehicle) for name, (_, per_axle) in SENSOR_TOPICS.items() if not per_axle}
    return VehicleColumns(common, vehicle["vehicle_speed"], vehicle["vehicle_position"], measured, tuple(axles),
                          tuple(dropped))


def _width(series: TopicSeries) -> int | None:
    """The values per message of an all-axle array topic (None if its messages differ in length)."""
    values = series.values
    if isinstance(values, np.ndarray) and values.ndim == 2:
        return values.shape[1]
    return None


def vehicles_of(bag: BagRun) -> dict[str, int]:
    """Every vehicle-layout run in a bag: namespace -> N (`topics.find_vehicles`, with N of a vehicle recorded
    without its per-axle topics read from its arrays; such a vehicle whose arrays differ in length is left out)."""
    found = find_vehicles({name: s.msgtype for name, s in bag.topics.items()})
    out = {}
    for ns, n in found.items():
        n = n or array_width(bag, ns) or 0
        if n:
            out[ns] = n
    return out


def array_width(bag: BagRun, namespace: str) -> int | None:
    """N of a vehicle recorded without its per-axle topics: the values per `axles/wheel_speed` message under
    `namespace` ("" or e.g. "train1"); None if there is no such topic of one width."""
    for name in (f"/{namespace}/" if namespace else "/", f"{namespace}/" if namespace else ""):
        series = bag.topics.get(name + array_topic("wheel_speed"))
        if series is not None and series.msgtype == ARRAY_OF[FLOAT64_TYPE]:
            return _width(series)
    return None


def _wheel_angles(joints: TopicSeries, common: np.ndarray, n_axles: int) -> np.ndarray | None:
    """(n, N) wheel angles [rad] from joint_states (`axle_<k>` joints' positions); None if it does not have them."""
    values = joints.values
    if not isinstance(values, JointStates) or values.position.shape[1] != len(values.name):
        return None
    try:
        cols = [values.joint(name) for name in joint_names(n_axles)]
    except KeyError:
        return None
    keep = np.isin(joints.log_time_ns, common, assume_unique=True)
    return values.position[keep][:, cols]
