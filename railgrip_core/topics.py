"""The topic interface shared by the live node and the batch path, so both write the same bags.

Names are relative (a namespace runs several wheelsets side by side); `/clock` and `/diagnostics` are global,
as ROS tools expect them.
"""

from __future__ import annotations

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
