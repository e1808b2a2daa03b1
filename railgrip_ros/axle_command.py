"""One axle's torque command inside `railgrip_sim`: the held value, the sim time it came, the timeout ramp, the
lock-step queue and what became of every command.  The single-axle node has one; the vehicle node one per axle
(each on its own `torque_cmd` topic), so every axle is clamped, refused, timed out and queued on its own.  The
vehicle's all-axle `commands` array is checked whole (`command_rule.array_refusal`), then each of its values
goes to its axle as if it had come on that axle's own topic."""

from __future__ import annotations

from collections import deque

from railgrip_core.model.command_rule import clamp, hold_then_ramp, holds, ramp_drop

from .conversions import SequenceGaps


class CommandCounts:
    """What became of every torque_cmd: each one is applied (held over at least one physics step), or counted
    here.  `superseded`: a newer command came before the next tick (latest wins, outside lock-step);
    `rejected`: not finite or undecodable; `lost_in_dds`: never delivered to the node, from gaps in the
    publisher's sequence numbers (the reader's KEEP_LAST history of COMMAND_QOS.depth overflowed: older
    commands, which a newer one superseded anyway; not seen: an overflow before the first command the node
    takes, which has no earlier number to show a gap).  The gap count is exact for one publisher on torque_cmd
    (a controller, `railgrip drive`); the rmw does not say which publisher sent what, so with several at once
    their interleaved numbers show as gaps."""

    def __init__(self):
        self.superseded = 0
        self.rejected = 0
        self.undecodable = 0
        self._gaps = SequenceGaps()
        self.arrived = self._gaps.arrived

    @property
    def lost_in_dds(self) -> int:
        return self._gaps.lost

    def report(self, decoded: int) -> dict[str, str]:
        """Diagnostics values; `decoded`: the commands the node took (valid or not)."""
        return report_counts([self], decoded)


def report_counts(counts: list[CommandCounts], decoded: int) -> dict[str, str]:
    """Diagnostics values of every axle's counts together; `decoded`: the commands the node took."""
    return {"commands_received": str(decoded + sum(c.undecodable for c in counts)),
            "commands_superseded": str(sum(c.superseded for c in counts)),
            "commands_rejected": str(sum(c.rejected + c.undecodable for c in counts)),
            "commands_lost_in_dds": str(sum(c.lost_in_dds for c in counts))}


class AxleCommand:
    """The command state of one axle (all under the node's lock)."""

    def __init__(self, topic: str):
        self.topic = topic  #: the command topic, for log lines
        self.counts = CommandCounts()
        self.queue: deque = deque()  # lockstep: commands not yet applied, one per period (None = rejected)
        self.reset()

    def reset(self) -> None:
        self.cmd = 0.0  # held command [N·m], already clamped
        self.applied = 0.0  # torque of the last physics step [N·m]
        self.time_ns: int | None = None  # sim time of the last valid command
        self.timed_out = False
        self.unused = False  # the held command came after the last tick (a newer one supersedes it)

    def hold(self, value: float, t_ns: int) -> None:
        self.cmd = value
        self.time_ns = t_ns
        self.timed_out = False

    def held(self, n: int, first_ns: int, dt_ns: int, limit: float, timeout_ns: int) -> float | None:
        """The torque of every one of the next n physics steps from sim time `first_ns` when the held command
        holds over all of them (`command_rule.holds`: no timeout among them): the command clamped to `limit`,
        what `torques` gives each step then; None otherwise (`torques` gives the ramp)."""
        if not holds(self.time_ns, first_ns, n, dt_ns, timeout_ns):
            return None
        self.applied = torque = clamp(self.cmd, limit)
        return torque

    def torques(self, n: int, first_ns: int, dt_ns: int, dt: float, limit: float, timeout_ns: int,
                ramp_rate: float, warn) -> list[float]:
        """Torque of each of the next n physics steps from sim time `first_ns`: the held command (clamped to
        `limit`, which may have been lowered since it came), or its ramp to zero at `ramp_rate` [N·m/s] once
        `timeout_ns` of sim time passed without a valid command (0 = never); `warn(text)` once per episode.
        The rule is railgrip_core.model.command_rule's, shared with the closed loop and re-simulation."""
        def timed_out(i: int, m: float) -> None:
            if not self.timed_out:
                self.timed_out = True
                warn(f"no {self.topic} for {timeout_ns * 1e-9:g} s of sim time (t = {(first_ns + i * dt_ns) * 1e-9:.4f} s):"
                     f" ramping the applied torque from {m:.1f} N·m to zero")

        out = hold_then_ramp(clamp(self.cmd, limit), self.time_ns, self.applied, first_ns, n, dt_ns, timeout_ns,
                             ramp_drop(ramp_rate, dt), timed_out)
        if out:
            self.applied = out[-1]
        return out
