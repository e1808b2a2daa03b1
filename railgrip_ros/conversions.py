"""Small glue between railgrip_core and rclpy: message classes by name, QoS profiles, signals, signals.

Nothing here steps the model; the nodes call it.
"""

from __future__ import annotations

import importlib
import math
import sys
import threading

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from railgrip_core.bagio.mcap_writer import qos_profile, qos_profiles_yaml

# Outputs at 1 kHz: reliable so a recorder on the graph loses nothing.  The writer's history is what a reader
# whose DDS thread stalls can still get back (KEEP_LAST overwrites what it has not acknowledged): 1 s of a
# 1 kHz topic.  With 100 (0.1 s) `railgrip record` lost messages in 1 of 2 runs at load ~11 (bench_record.py).
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
# Replay: a deep reliable history, so a recorder that falls behind for a moment (a Python callback per message,
# 8000 messages/s from a reference bag at 1x) catches up instead of losing what the history overwrote.
PLAYBACK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)


class StartupError(Exception):
    """A node cannot start (bad parameter, bad file): the message is the one line the user sees."""


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Type`` (or ``pkg/Type``); LookupError naming it if not installed."""
    parts = msgtype.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise LookupError(f"message type {msgtype!r} is not of the form pkg/msg/Type")
    try:
        module = importlib.import_module(f"{parts[0]}.{parts[1]}")
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise LookupError(f"message type {msgtype!r} is not installed (no Python module {parts[0]}.{parts[1]})") from None


def offered_qos_yaml(qos_list) -> str:
    """rclpy QoSProfiles (as returned in TopicEndpointInfo.qos_profile) as the bag's offered_qos_profiles."""
    profiles = []
    for q in qos_list:
        profiles.append(qos_profile(
            reliability="best_effort" if q.reliability == ReliabilityPolicy.BEST_EFFORT else "reliable",
            durability="transient_local" if q.durability == DurabilityPolicy.TRANSIENT_LOCAL else "volatile",
            depth=int(q.depth) if q.depth else 0,
            history="keep_all" if q.history == HistoryPolicy.KEEP_ALL else "keep_last"))
    return qos_profiles_yaml(profiles) if profiles else qos_profiles_yaml([qos_profile()])


def subscription_qos(qos_list, depth: int = 10000) -> QoSProfile:
    """A QoS that matches every given publisher: reliable only if all offer it, transient-local likewise.

    The history is deep (10 s of a 1 kHz topic) because a Python recorder takes ~8000 callbacks/s from a
    reference bag replayed at 1x and falls behind for a while on a loaded machine; a reader whose history
    overflows drops messages (measured: 62 of 6000 per topic with depth 1000 during a full test run)."""
    reliable = bool(qos_list) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in qos_list)
    latched = bool(qos_list) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in qos_list)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def install_stop_handlers() -> threading.Event:
    """SIGINT and SIGTERM set the returned event (rclpy is initialised without its own handlers), so a node
    stops its loop, finishes its bag and exits 0 on Ctrl-C and on `kill`.  The event is the process's one
    (railgrip_ros.stopping): a signal that came during start-up, before this call, is still set in it."""
    from .stopping import install

    return install()


def start_ros(prog: str, args: list[str]) -> threading.Event | None:
    """rclpy.init without rclpy's signal handlers, then ours (see install_stop_handlers).

    Returns the stop event, or None after printing one line `<prog>: cannot start ROS: ...` on stderr (rcl
    raises for a params file it cannot parse or bad --ros-args; the user sees the first line, no traceback).
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # RCLError
        print(f"{prog}: cannot start ROS: {str(err).strip().splitlines()[0]}", file=sys.stderr)
        return None
    return install_stop_handlers()


class SequenceGaps:
    """Messages a subscription never got, from gaps in the publisher's sequence numbers (the rmw's
    `publication_sequence_number` in the message info; Fast DDS numbers every message of a writer 1, 2, ...).

    Exact for a topic with one publisher.  The rmw does not say which publisher sent a message, so with several
    their interleaved numbers would look like gaps: count only where one publisher is known (the caller's
    choice).  The first message sets the start: what was sent before the subscription matched is not a loss."""

    __slots__ = ("lost", "_last")

    def __init__(self):
        self.lost = 0
        self._last: int | None = None

    def arrived(self, info) -> None:
        seq = info.get("publication_sequence_number") if isinstance(info, dict) else None
        if not isinstance(seq, int) or not 0 < seq < 2**63:  # the rmw does not number its messages
            return
        last = self._last
        if last is not None and seq > last + 1:
            self.lost += seq - last - 1
        self._last = seq


def finite_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)

