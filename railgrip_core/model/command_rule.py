"""The command rule: which torque an axle gets over each physics step from the commands sent to it.

One home for the node (`railgrip_ros/axle_command.py`), the in-process closed loop (`control/loop.py`) and the
re-simulation of a node's bag (`testing.py`), so the three cannot drift apart:

1. **Refusal.** A command that is not a finite number is refused; the held command stays (`accepted`).  An
   all-axle command (one value per axle) is refused whole unless it holds one finite value per axle
   (`array_refusal`).
2. **Clamp.** A command is applied clamped to [-max_torque, max_torque] [N·m] (`clamp`).
3. **Hold.** The last valid command holds over every physics step that starts at or after its arrival.
4. **Timeout ramp.** Once `command_timeout` [ns of sim time] has passed since the last valid command (0 = never),
   each physics step lowers |M| by drop = timeout_ramp_rate [N·m/s] x dt [s] toward zero, starting from the
   torque of the step before (`ramp_drop`, `ramp_down`, `hold_then_ramp`).
"""

from __future__ import annotations

import math
from typing import Callable


def accepted(value: float) -> bool:
    """Rule 1: only a finite command is taken."""
    return math.isfinite(value)


def array_refusal(values, n_axles: int) -> str | None:
    """Rule 1 for an all-axle command: why it is refused as a whole, or None.  It must hold one value per axle
    (axle 1 first), each a finite number."""
    if len(values) != n_axles:
        return (f"`data` holds {len(values)} values {list(values)!r}; the vehicle has {n_axles} "
                f"axle{'s' if n_axles != 1 else ''} (one value per axle, axle 1 first)")
    if all(map(math.isfinite, values)):  # `accepted` of every value at once
        return None
    for i, value in enumerate(values):
        if not accepted(value):
            return f"`data[{i}]` = {value!r} is not a finite number"
    return None


def clamp(value: float, limit: float) -> float:
    """Rule 2: the command within +-limit [N·m]."""
    return min(max(value, -limit), limit)


def clamp_all(values, limit: float) -> list[float]:
    """Rule 2 of every value of an all-axle command: `clamp` of each."""
    low = -limit
    return [min(max(value, low), limit) for value in values]


def ramp_drop(ramp_rate: float, dt: float) -> float:
    """Rule 4: how much |M| falls in one physics step of dt [s] after a timeout [N·m]."""
    return ramp_rate * dt


def ramp_down(torque: float, drop: float) -> float:
    """Rule 4: the torque of the step after `torque` once timed out: |M| lowered by `drop`, never past zero."""
    return math.copysign(max(abs(torque) - drop, 0.0), torque)


def is_late(t_ns: int, since_ns: int, timeout_ns: int) -> bool:
    """Rule 4: a step starting at t_ns comes `timeout_ns` or more after the last valid command (0 = never)."""
    return timeout_ns > 0 and t_ns - since_ns >= timeout_ns


def holds(since_ns: int | None, first_ns: int, n: int, dt_ns: int, timeout_ns: int) -> bool:
    """Rules 3 and 4: the held command given at `since_ns` (None: no command yet) holds over all n physics steps
    from sim time `first_ns` [ns] (steps of dt_ns): the last of them starts before the timeout (0 = never)."""
    return since_ns is None or timeout_ns <= 0 or first_ns + n * dt_ns - since_ns < timeout_ns


def hold_then_ramp(cmd: float, since_ns: int | None, previous: float, first_ns: int, n: int, dt_ns: int,
                   timeout_ns: int, drop: float, on_timeout: Callable[[int, float], None] | None = None
                   ) -> list[float]:
    """Rules 3 and 4: the torque of each of the n physics steps from sim time `first_ns` [ns] (steps of dt_ns),
    for the held command `cmd` [N·m] (clamped already) given at `since_ns` (None: no command yet, cmd holds),
    `previous` the torque of the step before [N·m].  `on_timeout(i, torque)` is called at the first late step i
    with the torque it ramps from."""
    if holds(since_ns, first_ns, n, dt_ns, timeout_ns):
        return [cmd] * n
    out = []
    m = previous
    for i in range(n):
        if is_late(first_ns + i * dt_ns, since_ns, timeout_ns):
            if on_timeout is not None:
                on_timeout(i, m)
                on_timeout = None
            m = ramp_down(m, drop)
        else:
            m = cmd
        out.append(m)
    return out
