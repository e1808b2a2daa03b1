"""The topic interface shared by the live node and the batch path, so both write the same bags.

Names are relative (a namespace runs several wheelsets side by side); `/clock` and `/diagnostics` are global,
as ROS tools expect them.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..model.vehicle_samples import reading_field

# output topic -> (message type, the OutputSample field it carries)
STATE_TOPICS: dict[str, tuple[str, str]] = {
    "wheel_speed": ("std_msgs/msg/Float64", "wheel_speed"),  # ω [rad/s]
    "vehicle_speed": ("std_msgs/msg/Float64", "vehicle_speed"),  # v [m/s]
    "tangential_force": ("std_msgs/msg/Float64", "tangential_force"),  # T per wheel [N]
    "slip_velocity": ("std_msgs/msg/Float64", "slip_velocity"),  # slip distance / period [m/s]
    "slip_state": ("std_msgs/msg/UInt8", "slipped"),  # 0 adhesion throughout, 1 slipped at some step
    "applied_torque": ("std_msgs/msg/Float64", "applied_torque"),  # M after limits [N·m]
}
COMMAND_TOPIC = "torque_cmd"
COMMAND_TYPE = "std_msgs/msg/Float64"
CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
DIAGNOSTICS_TOPIC = "/diagnostics"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"

# Every topic a railgrip bag may hold, with its type.
ALL_TOPICS: dict[str, str] = {
    **{name: msgtype for name, (msgtype, _) in STATE_TOPICS.items()},
    COMMAND_TOPIC: COMMAND_TYPE,
    CLOCK_TOPIC: CLOCK_TYPE,
    DIAGNOSTICS_TOPIC: DIAGNOSTICS_TYPE,
}

# --- the vehicle layout (several driven wheelsets on one body) ---------------------------------------------
# Used whenever a run has any of the vehicle keys (vehicle, drive, track, sensors, ...).  Per axle k = 1..N
# the topics live under `axle_<k>/`; for N = 1 that prefix is empty, so a one-axle vehicle has the single-axle names.
# The tables above are the single-axle layout (`Run.layout` "legacy").

FLOAT64_TYPE = "std_msgs/msg/Float64"
UINT8_TYPE = "std_msgs/msg/UInt8"
FLOAT64_ARRAY_TYPE = "std_msgs/msg/Float64MultiArray"
UINT8_ARRAY_TYPE = "std_msgs/msg/UInt8MultiArray"
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
# the per-axle message type -> the all-axle one that carries the same values, axle 1 first
ARRAY_OF = {FLOAT64_TYPE: FLOAT64_ARRAY_TYPE, UINT8_TYPE: UINT8_ARRAY_TYPE}

# per-axle output topic -> (message type, the VehicleSamples field it carries), in the order a period is written
AXLE_TOPICS: dict[str, tuple[str, str]] = {
    "wheel_speed": (FLOAT64_TYPE, "wheel_speed"),  # ω_i [rad/s], exact
    "tangential_force": (FLOAT64_TYPE, "tangential_force"),  # T_i per wheel [N]
    "slip_velocity": (FLOAT64_TYPE, "slip_velocity"),  # slip distance / period [m/s]
    "slip_state": (UINT8_TYPE, "slipped"),  # 0 adhesion throughout, 1 slipped at some step
    "applied_torque": (FLOAT64_TYPE, "applied_torque"),  # M_i the drive applied [N·m]
    "adhesion_force": (FLOAT64_TYPE, "adhesion_force"),  # T0_i under the axle [N], ground truth
}
# top-level outputs -> (message type, VehicleSamples field)
VEHICLE_STATE_TOPICS: dict[str, tuple[str, str]] = {
    "vehicle_speed": (FLOAT64_TYPE, "vehicle_speed"),  # v [m/s], exact
    "vehicle_position": (FLOAT64_TYPE, "vehicle_position"),  # x of the leading axle along the track [m]
}
JOINT_STATES_TOPIC = "joint_states"  # one joint `axle_<k>` per wheelset: angle [rad], ω [rad/s], torque [N·m]
TRACTION_DEMAND_TOPIC = "traction_demand"  # in: the driver's demand per axle [N·m]
SENSORS_PREFIX = "sensors/"
# sensor reading (`railgrip_core.model.sensors.Readings`, the VehicleSamples field `measured_<name>`) ->
# (message type, per axle), in the order a period writes them: a vehicle-level reading on `sensors/<name>`, a
# per-axle one on `sensors/axle_<k>/<name>` and `sensors/axles/<name>`.  A bag that lacks one reads as the exact value.
SENSOR_TOPICS: dict[str, tuple[str, bool]] = {
    "vehicle_speed": (FLOAT64_TYPE, False),  # speed reference reading [m/s]
    "wheel_speed": (FLOAT64_TYPE, True),  # tooth-wheel reading ω_i [rad/s]
}
MEASURED_VEHICLE_SPEED_TOPIC = SENSORS_PREFIX + "vehicle_speed"  # speed reference reading [m/s]


# --- the all-axle topics (one message per period for all N axles, axle 1 first) ---------------------------
# In: `commands` (Float64MultiArray, torque demand per axle [N·m]), the convention of ros2_control's forward
# command controllers.  Out, with the sim's `array_topics`: every `AXLE_TOPICS` entry under `axles/` and the
# tooth wheels under `sensors/axles/`, each a Float64MultiArray (UInt8MultiArray for slip_state) of N values.
# Their layout is empty (no dimensions, data_offset 0), as ros2_control writes it.
COMMANDS_TOPIC = "commands"
COMMANDS_TYPE = FLOAT64_ARRAY_TYPE
ARRAYS_PREFIX = "axles/"


def array_topic(name: str) -> str:
    """The all-axle topic of per-axle output `name`: `axles/wheel_speed`."""
    return ARRAYS_PREFIX + name


MEASURED_WHEEL_SPEEDS_TOPIC = SENSORS_PREFIX + array_topic("wheel_speed")  # every tooth wheel [rad/s]


def axle_prefix(k: int, n_axles: int) -> str:
    """`axle_<k>/` for axle k of N > 1 axles, "" for the single axle (the single-axle names)."""
    if not isinstance(n_axles, int) or n_axles < 1:
        raise ValueError(f"`n_axles` must be an int >= 1, got {n_axles!r}")
    if not isinstance(k, int) or not 1 <= k <= n_axles:
        raise ValueError(f"axle `k` must be an int in 1..{n_axles}, got {k!r}")
    return "" if n_axles == 1 else f"axle_{k}/"


def axle_topic(name: str, k: int, n_axles: int) -> str:
    """The topic of axle k (1 = leading) of N: `axle_2/wheel_speed`; `wheel_speed` when N = 1."""
    return axle_prefix(k, n_axles) + name


def command_topic(k: int, n_axles: int) -> str:
    """Axle k's torque command topic (in): `axle_<k>/torque_cmd`, `torque_cmd` when N = 1."""
    return axle_topic(COMMAND_TOPIC, k, n_axles)


def sensor_topic(name: str, k: int | None, n_axles: int) -> str:
    """The topic of sensor reading `name` (`SENSOR_TOPICS`) of axle k (None: a vehicle-level reading):
    `sensors/axle_2/wheel_speed`, `sensors/wheel_speed` when N = 1, `sensors/vehicle_speed`."""
    return SENSORS_PREFIX + (name if k is None else axle_topic(name, k, n_axles))


def measured_wheel_speed_topic(k: int, n_axles: int) -> str:
    """Axle k's tooth-wheel reading [rad/s]: `sensors/axle_<k>/wheel_speed`, `sensors/wheel_speed` when N = 1."""
    return sensor_topic("wheel_speed", k, n_axles)


def joint_names(n_axles: int) -> list[str]:
    """The JointState joint names, one per wheelset: `axle_1` ... `axle_N` (for N = 1 too)."""
    axle_prefix(1, n_axles)  # validates n_axles
    return [f"axle_{k}" for k in range(1, n_axles + 1)]


def vehicle_outputs(n_axles: int, per_axle: bool = True, arrays: bool = False
                    ) -> tuple[tuple[str, str, str, int], ...]:
    """The Float64/UInt8 (and all-axle array) outputs of one vehicle publish period, in the order they are
    written and published: (topic, message type, the `VehicleSamples` field it carries, axle column k-1, -1 for
    a vehicle-level field, or `ALL_AXLES` for an array of every axle's column).  With `per_axle`, per axle the
    `AXLE_TOPICS`; with `arrays`, then the `AXLE_TOPICS` under `axles/`; then `VEHICLE_STATE_TOPICS` and the
    vehicle-level `SENSOR_TOPICS` (the speed reference); then per axle the per-axle `SENSOR_TOPICS` (the tooth
    wheel, `per_axle`) and those under `sensors/axles/` (`arrays`).  The one list the bag writer, the node's publishers, `vehicle_topics` and the
    reader follow."""
    if not (per_axle or arrays):
        raise ValueError("a vehicle period needs `per_axle` or `arrays` outputs (or both), got neither")
    rows = []
    if per_axle:
        for k in range(1, n_axles + 1):
            for name, (msgtype, field) in AXLE_TOPICS.items():
                rows.append((axle_topic(name, k, n_axles), msgtype, field, k - 1))
    if arrays:
        for name, (msgtype, field) in AXLE_TOPICS.items():
            rows.append((array_topic(name), ARRAY_OF[msgtype], field, ALL_AXLES))
    for name, (msgtype, field) in VEHICLE_STATE_TOPICS.items():
        rows.append((name, msgtype, field, -1))
    axle_sensors = [(name, msgtype) for name, (msgtype, axle) in SENSOR_TOPICS.items() if axle]
    for name, (msgtype, axle) in SENSOR_TOPICS.items():
        if not axle:
            rows.append((sensor_topic(name, None, n_axles), msgtype, reading_field(name), -1))
    if per_axle:
        for k in range(1, n_axles + 1):
            for name, msgtype in axle_sensors:
                rows.append((sensor_topic(name, k, n_axles), msgtype, reading_field(name), k - 1))
    if arrays:
        for name, msgtype in axle_sensors:
            rows.append((SENSORS_PREFIX + array_topic(name), ARRAY_OF[msgtype], reading_field(name), ALL_AXLES))
    return tuple(rows)


ALL_AXLES = -2  #: `vehicle_outputs`' axle column of an all-axle array row


def vehicle_topics(n_axles: int, with_commands: bool = True, with_traction_demand: bool = False, *,
                   per_axle: bool = True, arrays: bool = False, with_array_commands: bool = False
                   ) -> dict[str, str]:
    """Every topic of the vehicle layout for N axles -> its type, in the order a period writes them:
    the `vehicle_outputs` (per-axle and/or all-axle, as `vehicle_outputs`), `joint_states`, `/clock`; then the
    inputs (per-axle `torque_cmd`; the all-axle `commands` if asked for; `traction_demand` if asked for)."""
    out = {topic: msgtype for topic, msgtype, _, _ in vehicle_outputs(n_axles, per_axle, arrays)}
    out[JOINT_STATES_TOPIC] = JOINT_STATE_TYPE
    out[CLOCK_TOPIC] = CLOCK_TYPE
    if with_commands:
        for k in range(1, n_axles + 1):
            out[command_topic(k, n_axles)] = COMMAND_TYPE
    if with_array_commands:
        out[COMMANDS_TOPIC] = COMMANDS_TYPE
    if with_traction_demand:
        out[TRACTION_DEMAND_TOPIC] = FLOAT64_TYPE
    return out


def find_vehicles(topics: Mapping[str, str]) -> dict[str, int]:
    """Every vehicle-layout run among a bag's topics (name -> type): namespace ("" or e.g. "train1") -> N.

    A vehicle is anchored at its `vehicle_position` (Float64; the single-axle layout has none).  Its axles are
    `axle_1/`, `axle_2/`, ... up to the first k without `axle_<k>/wheel_speed`; none at all means N = 1 (the single-axle
    names), or 0 when the vehicle has only its all-axle arrays (`axles/wheel_speed`): then N is the arrays' length,
    which the names do not tell (`railgrip_core.runs.axles.vehicles_of` reads it).  Names may be absolute (`/vehicle_position`, as rosbag2 stores them) or relative."""
    names = {name.strip("/"): msgtype for name, msgtype in topics.items()}
    found: dict[str, int] = {}
    for name, msgtype in names.items():
        head, _, base = name.rpartition("/")
        if base != "vehicle_position" or msgtype != FLOAT64_TYPE or head.endswith("sensors"):
            continue
        prefix = head + "/" if head else ""
        n = 0
        while names.get(f"{prefix}axle_{n + 1}/wheel_speed") == FLOAT64_TYPE:
            n += 1
        arrays_only = (n == 0 and names.get(prefix + "wheel_speed") != FLOAT64_TYPE
                       and names.get(prefix + array_topic("wheel_speed")) == FLOAT64_ARRAY_TYPE)
        found[head] = 0 if arrays_only else max(n, 1)
    return found
