"""What a railgrip bag holds, written the same way by the live node and the batch command.

Per publish period, at its end time (log_time = sim time [ns]): the six state topics of
`railgrip_core.topics.STATE_TOPICS` and `/clock`.  Commands received go on `torque_cmd` at the sim time they
arrived.  Provenance (parameters, scenario, railgrip version) goes into an MCAP metadata record `railgrip`.
"""

from __future__ import annotations

import json
import platform
from typing import Any, Mapping

from . import __version__, cdr
from .mcap_writer import Ros2BagWriter
from .params import ModelParams
from .topics import ALL_TOPICS, CLOCK_TOPIC, STATE_TOPICS

PROVENANCE = "railgrip"  # name of the metadata record


def open_topics(writer: Ros2BagWriter, with_diagnostics: bool = False) -> None:
    """Declare every railgrip topic on a writer (the command topic too, so replay finds it)."""
    for topic, msgtype in ALL_TOPICS.items():
        if with_diagnostics or topic != "/diagnostics":
            writer.add_topic(topic, msgtype)


def write_sample(writer: Ros2BagWriter, time_ns: int, wheel_speed: float, vehicle_speed: float,
                 tangential_force: float, slip_velocity: float, slipped: int, applied_torque: float) -> None:
    """One publish period's outputs, all stamped with the period's end time [ns]."""
    values = {"wheel_speed": wheel_speed, "vehicle_speed": vehicle_speed, "tangential_force": tangential_force,
              "slip_velocity": slip_velocity, "slipped": slipped, "applied_torque": applied_torque}
    for topic, (msgtype, field) in STATE_TOPICS.items():
        if msgtype == "std_msgs/msg/UInt8":
            data = cdr.encode_uint8(int(values[field]))
        else:
            data = cdr.encode_float64(float(values[field]))
        writer.write(topic, time_ns, data)
    writer.write(CLOCK_TOPIC, time_ns, cdr.encode_clock(time_ns))


def write_samples(writer: Ros2BagWriter, samples) -> None:
    """Every sample of a `Samples` block, in time order."""
    for k in range(len(samples)):
        write_sample(writer, int(samples.time_ns[k]), float(samples.wheel_speed[k]), float(samples.vehicle_speed[k]),
                     float(samples.tangential_force[k]), float(samples.slip_velocity[k]), int(samples.slipped[k]),
                     float(samples.applied_torque[k]))


def provenance(params: ModelParams, *, physics_rate: float, publish_rate: float, source: str,
               scenario: Mapping[str, Any] | None = None, extra: Mapping[str, Any] | None = None) -> dict[str, str]:
    """The metadata record that makes a bag re-simulable without guessing (all values are JSON strings)."""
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
    for key, value in (extra or {}).items():
        record[key] = value if isinstance(value, str) else json.dumps(value, sort_keys=True, default=str)
    return record


def params_from_provenance(record: Mapping[str, str]) -> ModelParams:
    """The ModelParams a bag was recorded with."""
    return ModelParams(**json.loads(record["params"]))
