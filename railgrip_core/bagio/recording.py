"""What a railgrip bag holds, written the same way by the live node and the batch command.

A bag holds one of two layouts, both written by one `PeriodLayout` (its rows name each topic's samples field):

* the single-axle layout (`single_axle_layout`, a `solver.Samples` block): per publish period, at its end time
  (log_time = sim time [ns]), the six state topics of `railgrip_core.bagio.topics.STATE_TOPICS` and `/clock`;
* the vehicle layout of N axles (`vehicle_layout`, a `railgrip_core.model.vehicle_samples.VehicleSamples` block):
  per period, all stamped with its end time, the rows of `railgrip_core.bagio.topics.vehicle_outputs` (per axle
  k = 1..N its `AXLE_TOPICS` under `axle_<k>/`, no prefix for N = 1; `vehicle_speed`, `vehicle_position`,
  `sensors/vehicle_speed`, per axle `sensors/axle_<k>/wheel_speed`), then `joint_states`, `/clock`.  With the
  all-axle arrays (`vehicle_layout(..., arrays=True)`, the sim's `array_topics`) the rows also hold `axles/...`
  and `sensors/axles/wheel_speed`; without the per-axle topics (`per_axle=False`) only those.

Topics go under their fully qualified names as rosbag2 stores them (`/wheel_speed`, or `/ws1/wheel_speed` for
a node in namespace `/ws1`).  Commands received go on `torque_cmd` at the sim time they arrived.  Provenance
(parameters, scenario, railgrip version) goes into an MCAP metadata record `railgrip`; a vehicle run's adds
`layout` = "vehicle" and the run's `vehicle`, `track`, `drive`, `sensors` as JSON.
"""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Mapping

import numpy as np

from .. import __version__
from . import cdr
from ..errors import BagError
from .mcap_writer import Ros2BagWriter
from ..model.params import ModelParams
from .topics import (ALL_AXLES, ALL_TOPICS, CLOCK_TOPIC, FLOAT64_ARRAY_TYPE, JOINT_STATES_TOPIC, STATE_TOPICS,
                     TRACTION_DEMAND_TOPIC, UINT8_ARRAY_TYPE, UINT8_TYPE, joint_names, vehicle_outputs, vehicle_topics)

PROVENANCE = "railgrip"  # name of the metadata record
# what a vehicle run's provenance may carry beside the single-axle record (each a JSON value)
VEHICLE_PROVENANCE_KEYS = ("n_axles", "vehicle", "track", "drive", "sensors", "torque_per_axle", "controller",
                           "contact")  # contact: the resolved constants of a law that carries them (Polach)


@lru_cache(maxsize=64)
def qualified(topic: str, namespace: str = "/") -> str:
    """The fully qualified name of a topic, as rosbag2 stores it: `wheel_speed` in `/ws1` is `/ws1/wheel_speed`;
    absolute names (`/clock`) stay as they are."""
    if topic.startswith("/"):
        return topic
    return namespace.rstrip("/") + "/" + topic


# how a row's value is encoded (`PeriodLayout.rows`): one Float64, one UInt8, or all axles' values in one array
FLOAT64, UINT8, FLOAT64_ARRAY, UINT8_ARRAY = 0, 1, 2, 3
_KIND_OF_TYPE = {UINT8_TYPE: UINT8, FLOAT64_ARRAY_TYPE: FLOAT64_ARRAY, UINT8_ARRAY_TYPE: UINT8_ARRAY}
_ENCODERS = {FLOAT64: lambda x: cdr.encode_float64(float(x)), UINT8: lambda x: cdr.encode_uint8(int(x)),
             FLOAT64_ARRAY: cdr.encode_float64_array, UINT8_ARRAY: cdr.encode_uint8_array}


@dataclass(frozen=True)
class PeriodLayout:
    """What one publish period writes, in order: its Float64/UInt8 topics and all-axle arrays (`rows`),
    `joint_states` (the vehicle layout only), then `/clock`, all stamped with the period's end time [ns].

    One writer and one message builder serve both layouts: the single-axle layout (`single_axle_layout`, the six
    `STATE_TOPICS` of a `solver.Samples`, no prefix) and the vehicle layout of N axles (`vehicle_layout`, a
    `VehicleSamples`; for N = 1 the same unprefixed names plus the vehicle's own topics)."""

    rows: tuple[tuple[str, int, str, int], ...]  #: (qualified topic, kind FLOAT64..UINT8_ARRAY, samples field,
    #: axle column, -1 for a vehicle-level field or topics.ALL_AXLES for an array of every axle)
    joints: str | None  #: the qualified `joint_states` topic; None for the single-axle layout
    n_axles: int

    @property
    def topics(self) -> tuple[str, ...]:
        """Every topic of a period, fully qualified, in the order `payloads` gives their messages."""
        return tuple(row[0] for row in self.rows) + ((self.joints,) if self.joints else ()) + (CLOCK_TOPIC,)

    def _columns(self, samples) -> list:
        """Each row's values over the block: Python numbers (the encoders take floats and ints), or for an
        all-axle row the (n, N) array itself (a period's row of it is encoded at once)."""
        return [getattr(samples, field) if axle == ALL_AXLES else
                (getattr(samples, field) if axle < 0 else getattr(samples, field)[:, axle]).tolist()
                for _, _, field, axle in self.rows]

    def _encode(self, t_ns: int, values, samples=None, i: int = 0) -> list[bytes]:
        """The period's messages from one value per row (in row order); the joint state from `samples` row i."""
        out = [_ENCODERS[kind](x) for (_, kind, _, _), x in zip(self.rows, values)]
        if self.joints:
            out.append(cdr.encode_joint_state(t_ns, joint_names(self.n_axles), samples.wheel_angle[i].tolist(),
                                              samples.wheel_speed[i].tolist(), samples.applied_torque[i].tolist()))
        out.append(cdr.encode_clock(t_ns))
        return out

    def payloads(self, samples, i: int = 0) -> list[bytes]:
        """The serialized (CDR) messages of period `i` of a samples block, in the order of `topics`."""
        values = [getattr(samples, field)[i] if axle < 0 else getattr(samples, field)[i, axle]
                  for _, _, field, axle in self.rows]
        return self._encode(int(samples.time_ns[i]), values, samples, i)

    def write(self, writer: Ros2BagWriter, samples) -> None:
        """Every period of a samples block, in time order, each message stamped with its period's end [ns]."""
        columns = self._columns(samples)
        topics = self.topics
        for i, t_ns in enumerate(samples.time_ns.tolist()):
            for topic, data in zip(topics, self._encode(int(t_ns), [c[i] for c in columns], samples, i)):
                writer.write(topic, int(t_ns), data)


# where a row's values start in its message [B]: after the CDR header; an array's after its empty layout and count
# (and, for doubles, 4 bytes of padding: cdr._array_head)
_VALUE_AT = {FLOAT64: 4, UINT8: 4, FLOAT64_ARRAY: 20, UINT8_ARRAY: 16}
_VALUE_DTYPE = {FLOAT64: np.dtype("<f8"), UINT8: np.dtype(np.uint8), FLOAT64_ARRAY: np.dtype("<f8"),
                UINT8_ARRAY: np.dtype(np.uint8)}
_JOINT_FIELDS = ("wheel_angle", "wheel_speed", "applied_torque")  # position, velocity, effort of `joint_states`


class PeriodEncoder:
    """A layout's messages of one period built in place: `encode(samples, i)` gives the bytes of
    `PeriodLayout.payloads(samples, i)`, the same bits, from one buffer (`frame`) in which only the values and
    the stamps are written per period, one numpy assignment per samples field (the axles of a field at once).

    `frame`, `offsets`: a buffer with room for every message and where each one starts (the bag writer's period
    frame, `bag_process.RemoteBagWriter.period_frame`, so the frame goes to the bag as it is); None: the
    messages back to back.  Built from a first block (`samples`, period 0) for its sizes and constant bytes
    (headers, joint names, array lengths), so a block of another axle count needs its own encoder.  The values
    are copied as they are (a `slipped` is 0 or 1 by construction: no range check)."""

    def __init__(self, layout: PeriodLayout, samples, frame: bytearray | None = None, offsets=None):
        template = layout.payloads(samples, 0)  # the constant bytes, and each message's size
        if frame is None:
            frame = bytearray(b"".join(template))
            offsets = np.cumsum([0] + [len(p) for p in template[:-1]]).tolist()
        if len(offsets) != len(template):
            raise ValueError(f"`offsets` must give {len(template)} messages, got {len(offsets)}")
        for data, at in zip(template, offsets):
            frame[at:at + len(data)] = data
        self.frame = frame
        self._spans = [(at, at + len(data)) for data, at in zip(template, offsets)]
        view = memoryview(frame)
        self._slices = [view[a:b] for a, b in self._spans]
        self._plan = self._assignments(layout, samples, offsets)
        self._stamps = [offsets[-1] + 4] + ([offsets[-2] + 4] if layout.joints else [])  # /clock, joint_states

    def _assignments(self, layout: PeriodLayout, samples, offsets) -> list[tuple[np.ndarray, str, int | None]]:
        """(view into the frame, samples field, axle or None): `view[...] = field[i]` (or `field[i, axle]`) per
        period.  The rows of one field on every axle (the per-axle topics) are one strided view when their
        messages lie evenly apart, as `topics.vehicle_outputs` lays them out."""
        n_axles = layout.n_axles
        plan, per_axle = [], {}
        for (_, kind, field, axle), at in zip(layout.rows, offsets):
            at += _VALUE_AT[kind]
            dtype = _VALUE_DTYPE[kind]
            if axle == ALL_AXLES:
                plan.append((np.ndarray((n_axles,), dtype, self.frame, at), field, None))
            elif axle < 0:
                plan.append((np.ndarray((), dtype, self.frame, at), field, None))
            else:
                per_axle.setdefault((field, kind), []).append((axle, at))
        for (field, kind), where in per_axle.items():
            dtype = _VALUE_DTYPE[kind]
            axles, ats = zip(*sorted(where))
            steps = set(np.diff(ats).tolist())
            if axles == tuple(range(n_axles)) and len(steps) <= 1:
                stride = steps.pop() if steps else dtype.itemsize
                plan.append((np.ndarray((n_axles,), dtype, self.frame, ats[0], (stride,)), field, None))
            else:
                plan += [(np.ndarray((), dtype, self.frame, at), field, axle) for axle, at in where]
        if layout.joints:
            _, value_offsets = cdr.joint_state_layout(tuple(joint_names(n_axles)), (n_axles,) * 3)
            for field, at in zip(_JOINT_FIELDS, value_offsets):
                plan.append((np.ndarray((n_axles,), np.dtype("<f8"), self.frame, offsets[-2] + at), field, None))
        return plan

    def encode(self, samples, i: int = 0) -> list[bytes]:
        """The serialized (CDR) messages of period `i`, in the order of the layout's `topics` (and `frame`
        holds them)."""
        self.fill(samples, i)
        return [bytes(m) for m in self._slices]

    def fill(self, samples, i: int = 0) -> None:
        """`frame` holds the messages of period `i` (`message(j)` gives the bytes of one).  Samples whose arrays
        are those of the last call (`Plant.advance_period` keeps them) are copied from views made once."""
        if samples is self._last and i == self._last_i:
            if self._copies is None:  # (frame view, the period's value as a view into its field: a row or one value)
                self._copies = [(view, getattr(samples, field)[i] if axle is None and view.ndim
                                 else _one(getattr(samples, field), i, axle)) for view, field, axle in self._plan]
            for view, value in self._copies:
                view[...] = value
        else:
            for view, field, axle in self._plan:
                view[...] = getattr(samples, field)[i] if axle is None else getattr(samples, field)[i, axle]
            self._last, self._last_i, self._copies = samples, i, None
        stamp = cdr.time_fields(int(samples.time_ns[i]))
        for at in self._stamps:
            cdr.TIME_LE.pack_into(self.frame, at, *stamp)

    def message(self, j: int) -> bytes:
        """The bytes of message j (the layout's order) as `fill` left them."""
        return bytes(self._slices[j])

    _last = None  # the samples of the last `fill`, period `_last_i`, and their views (`_copies`)
    _last_i = 0
    _copies = None


def _one(values: np.ndarray, i: int, axle: int | None) -> np.ndarray:
    """values[i] (or values[i, axle]) as a 0-d view into `values`, not a copy."""
    return (values[i:i + 1] if axle is None else values[i, axle:axle + 1]).reshape(())


@lru_cache(maxsize=64)
def single_axle_layout(namespace: str = "/") -> PeriodLayout:
    """The single-axle layout: the state topics of STATE_TOPICS (fields of `solver.Samples`), then /clock."""
    rows = tuple((qualified(topic, namespace), _KIND_OF_TYPE.get(msgtype, FLOAT64), field, -1)
                 for topic, (msgtype, field) in STATE_TOPICS.items())
    return PeriodLayout(rows, None, 1)


@lru_cache(maxsize=16)
def vehicle_layout(namespace: str, n_axles: int, per_axle: bool = True, arrays: bool = False) -> PeriodLayout:
    """The vehicle layout of N axles: `topics.vehicle_outputs` (fields of `VehicleSamples`; the per-axle
    topics and/or the all-axle arrays), then `joint_states` and /clock."""
    rows = tuple((qualified(topic, namespace), _KIND_OF_TYPE.get(msgtype, FLOAT64), field, axle)
                 for topic, msgtype, field, axle in vehicle_outputs(n_axles, per_axle, arrays))
    return PeriodLayout(rows, qualified(JOINT_STATES_TOPIC, namespace), n_axles)


# the argument order of `sample_payloads`, as fields of the single-axle layout's rows
_SAMPLE_ARGS = ("wheel_speed", "vehicle_speed", "tangential_force", "slip_velocity", "slipped", "applied_torque")
_SAMPLE_ARG_AT = tuple(_SAMPLE_ARGS.index(field) for _, _, field, _ in single_axle_layout().rows)


def sample_topics(namespace: str = "/") -> tuple[str, ...]:
    """The topics of one single-axle publish period, fully qualified, in the order `sample_payloads` gives
    their messages: the state topics of STATE_TOPICS, then /clock."""
    return single_axle_layout(namespace).topics


def sample_payloads(time_ns: int, wheel_speed: float, vehicle_speed: float, tangential_force: float,
                    slip_velocity: float, slipped: int, applied_torque: float) -> list[bytes]:
    """The serialized (CDR) messages of one single-axle publish period, in the order of `sample_topics`: built
    once, the node publishes them and records the same bytes."""
    args = (wheel_speed, vehicle_speed, tangential_force, slip_velocity, slipped, applied_torque)
    return single_axle_layout()._encode(time_ns, [args[j] for j in _SAMPLE_ARG_AT])


def open_topics(writer: Ros2BagWriter, with_diagnostics: bool = False, namespace: str = "/") -> None:
    """Declare every railgrip topic on a writer (the command topic too, so replay finds it)."""
    for topic, msgtype in ALL_TOPICS.items():
        if with_diagnostics or topic != "/diagnostics":
            writer.add_topic(qualified(topic, namespace), msgtype)


def write_sample(writer: Ros2BagWriter, time_ns: int, wheel_speed: float, vehicle_speed: float,
                 tangential_force: float, slip_velocity: float, slipped: int, applied_torque: float,
                 namespace: str = "/") -> None:
    """One single-axle publish period's outputs, all stamped with the period's end time [ns]."""
    payloads = sample_payloads(time_ns, wheel_speed, vehicle_speed, tangential_force, slip_velocity, slipped,
                               applied_torque)
    for topic, data in zip(sample_topics(namespace), payloads):
        writer.write(topic, time_ns, data)


def write_samples(writer: Ros2BagWriter, samples, namespace: str = "/") -> None:
    """Every sample of a `Samples` block, in time order (the single-axle layout)."""
    single_axle_layout(namespace).write(writer, samples)


def provenance(params: ModelParams, *, physics_rate: float, publish_rate: float, source: str,
               scenario: Mapping[str, Any] | None = None, extra: Mapping[str, Any] | None = None,
               vehicle: Mapping[str, Any] | None = None) -> dict[str, str]:
    """The metadata record that makes a bag re-simulable without guessing (all values are JSON strings).

    `vehicle`: for a vehicle-layout run, its configuration by `VEHICLE_PROVENANCE_KEYS` (`n_axles`, and the
    scenario's `vehicle`, `track`, `drive`, `sensors`, ... as given); each key becomes its own entry, and
    `layout` = "vehicle" marks the record.  None (a single-axle run) writes no vehicle keys."""
    record = {
        "railgrip_version": __version__,
        "source": source,  # "railgrip simulate", "railgrip_sim node", ...
        "params": json.dumps(params.as_dict(), sort_keys=True),
        "physics_rate": repr(float(physics_rate)),
        "publish_rate": repr(float(publish_rate)),
        "python": platform.python_version(),
    }
    if scenario is not None:
        record["scenario"] = json.dumps(scenario, sort_keys=True, default=str)
    if vehicle is not None:
        unknown = sorted(set(vehicle) - set(VEHICLE_PROVENANCE_KEYS))
        if unknown:
            raise ValueError(f"`vehicle` provenance has unknown key {unknown[0]!r} "
                             f"(known: {', '.join(VEHICLE_PROVENANCE_KEYS)})")
        record["layout"] = "vehicle"
        for key, value in vehicle.items():
            record[key] = json.dumps(value, sort_keys=True, default=str)
    for key, value in (extra or {}).items():
        record[key] = value if isinstance(value, str) else json.dumps(value, sort_keys=True, default=str)
    return record


def params_from_provenance(record: Mapping[str, str]) -> ModelParams:
    """The ModelParams a bag was recorded with."""
    return ModelParams(**json.loads(record["params"]))


# --- the vehicle layout -------------------------------------------------------------------------------

def open_vehicle_topics(writer: Ros2BagWriter, n_axles: int, namespace: str = "/", with_commands: bool = True,
                        with_traction_demand: bool = False, *, per_axle: bool = True, arrays: bool = False,
                        with_array_commands: bool = False) -> None:
    """Declare every topic of the vehicle layout for `n_axles` axles (and the inputs, so replay finds them);
    `per_axle`, `arrays`: which outputs (`topics.vehicle_outputs`), `with_array_commands`: the `commands` input."""
    for topic, msgtype in vehicle_topics(n_axles, with_commands, with_traction_demand, per_axle=per_axle,
                                         arrays=arrays, with_array_commands=with_array_commands).items():
        writer.add_topic(qualified(topic, namespace), msgtype)


def _check_vehicle_samples(samples) -> tuple[int, int]:
    """(n periods, N axles), or a ValueError naming the field whose shape does not fit."""
    n, n_axles = len(samples.time_ns), samples.n_axles
    for name in samples.__dataclass_fields__:
        shape = np.shape(getattr(samples, name))
        want = samples.shape_of(name)
        if shape != want:
            raise ValueError(f"VehicleSamples `{name}` must have shape {want}, got {shape}")
    return n, n_axles


def write_vehicle_samples(writer: Ros2BagWriter, samples, namespace: str = "/", *, per_axle: bool = True,
                          arrays: bool = False) -> None:
    """Every period of a `VehicleSamples` block, in time order: all outputs of the vehicle layout stamped with
    the period's end [ns], then `/clock` (the order is in the module docstring).  `joint_states` carries one
    joint `axle_<k>` per wheelset: position = wheel angle [rad], velocity = ω [rad/s], effort = applied torque
    [N·m], header.stamp = the period's end.  `per_axle`, `arrays`: which outputs (`topics.vehicle_outputs`)."""
    _, n_axles = _check_vehicle_samples(samples)
    vehicle_layout(namespace, n_axles, per_axle, arrays).write(writer, samples)


def write_traction_demand(writer: Ros2BagWriter, time_ns, values, namespace: str = "/") -> None:
    """The driver's demand [N·m] on `traction_demand`, one message per period at the given sim times [ns]."""
    topic = qualified(TRACTION_DEMAND_TOPIC, namespace)
    for t_ns, value in zip(np.asarray(time_ns).tolist(), np.asarray(values, dtype=float).tolist()):
        writer.write(topic, int(t_ns), cdr.encode_float64(value))


def vehicle_sample_topics(n_axles: int, namespace: str = "/", per_axle: bool = True, arrays: bool = False
                          ) -> tuple[str, ...]:
    """The topics of one vehicle publish period, fully qualified, in the order `vehicle_sample_payloads` gives
    their messages (the order `write_vehicle_samples` writes): the layout's Float64/UInt8 topics and arrays,
    `joint_states`, `/clock`."""
    return vehicle_layout(namespace, n_axles, per_axle, arrays).topics


def vehicle_sample_payloads(samples, i: int = 0, per_axle: bool = True, arrays: bool = False) -> list[bytes]:
    """The serialized (CDR) messages of period `i` of a `VehicleSamples` block, in the order of
    `vehicle_sample_topics`: built once, the node publishes them and records the same bytes."""
    return vehicle_layout("/", samples.n_axles, per_axle, arrays).payloads(samples, i)


def recorded_parameter_changes(path: str, metadata: Mapping[str, Mapping[str, str]]) -> list[tuple[int, dict[str, float]]]:
    """The run-time parameter changes a node recorded (metadata `railgrip.set_parameters@<sim time ns>`):
    [(time [ns], {name: value})] in time order; BagError naming a malformed record."""
    out = []
    prefix = f"{PROVENANCE}.set_parameters@"
    for name, record in metadata.items():
        if name.startswith(prefix):
            try:
                t_ns = int(name[len(prefix):])
                values = {k: float(v) for k, v in record.items()}
            except ValueError:
                raise BagError(path, f"metadata record {name!r} is not a parameter change") from None
            out.append((t_ns, values))
    return sorted(out, key=lambda item: item[0])


def recorded_controller(provenance: Mapping[str, Any]) -> dict | None:
    """The `controller:` mapping a vehicle run was made with, from its provenance, or None (open loop): the
    batch path records it at the top, the live sim (`railgrip run`) in the scenario it records."""
    found = provenance.get("controller")
    if found is None:
        scenario = provenance.get("scenario")
        found = scenario.get("controller") if isinstance(scenario, dict) else None
    return found


def run_controller(run) -> dict | None:
    """`recorded_controller` of a loaded run (railgrip_core.runs.run.load_run)."""
    return recorded_controller(run.provenance)
