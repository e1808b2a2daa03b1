"""`railgrip record`: record topics of the graph to an MCAP bag, through a bag writer process of its own.

`railgrip record --out BAG [TOPIC ...] [--use-sim-time]` records topics of the graph the way `ros2 bag record`
does: it finds them with get_topic_names_and_types (again every `--discover` seconds, so late publishers are
picked up), subscribes raw with a QoS that matches the publishers, and stores each message's bytes in their
exact CDR form (`railgrip_core.bagio.cdr.canonical`: rclpy pads small messages).  Without topics it records every
topic but /rosout and /parameter_events.

Log time is the receipt time: the wall clock (ns since the epoch) by default, the latest /clock with
`--use-sim-time` (then a message that arrives before any /clock is stamped 0).  Railgrip's own node stamps
with sim time; a bag of this command is comparable to it only with --use-sim-time.

Ctrl-C and SIGTERM finish the file; so does a killed recorder (the bag is written by a process of its own,
railgrip_core.bagio.bag_process, which finishes the file when its input ends).

Losses: messages are taken in bursts (`drain`: the same rcl take as the executor's, without its ~0.1-0.5 ms of
Python per callback; alone the executor took ~2000 messages/s on this machine, and the node publishes 7000/s),
so the reader histories do not overflow at the node's rates.  What is lost all the same is counted from gaps
in each publisher's sequence numbers (conversions.SequenceGaps; topics with one publisher) and said in the
summary and on exit: `lost N messages (gaps ...)`.
"""

from __future__ import annotations

import argparse
import struct
import sys
import time

from railgrip_core.bagio import cdr
from railgrip_core.bagio.bag_process import RemoteBagWriter
from railgrip_core.errors import OutputPathError, RailgripError
from railgrip_core.bagio.output_path import check_output_path

from . import split_ros_args

_FLOAT64 = "std_msgs/msg/Float64"
_UINT8 = "std_msgs/msg/UInt8"
EXCLUDED_BY_DEFAULT = ("/rosout", "/parameter_events")
_CLOCK = struct.Struct("<iI")  # rosgraph_msgs/Clock after the CDR header: sec, nanosec


def exact_bytes(msgtype: str, data: bytes) -> bytes:
    """The message's bytes without rclpy's end padding (fast paths for the 1 kHz types)."""
    if msgtype == _FLOAT64 and len(data) >= 12 and data[:2] == b"\x00\x01":
        return bytes(data[:12])
    if msgtype == _UINT8 and len(data) >= 5 and data[:2] == b"\x00\x01":
        return bytes(data[:5])
    return cdr.canonical(msgtype, bytes(data))


# --- railgrip record ------------------------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="railgrip record", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("topics", nargs="*", help="topics to record (default: all but /rosout, /parameter_events)")
    parser.add_argument("--out", "-o", required=True, help="bag file to write (.mcap); an existing one is refused")
    parser.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    parser.add_argument("--use-sim-time", action="store_true", help="stamp messages with the latest /clock")
    parser.add_argument("--discover", type=float, default=0.5, metavar="S",
                        help="look for new topics every S seconds [s] (default 0.5)")
    parser.add_argument("--duration", type=float, default=0.0, metavar="S",
                        help="stop after S seconds of wall time (default: until Ctrl-C)")
    own, ros_args = split_ros_args(argv)
    args = parser.parse_args(own)
    try:  # before ROS starts: a run is not recorded over an earlier one, nor found unwritable at its end
        check_output_path(args.out, "--out", args.overwrite)
    except OutputPathError as err:
        print(f"railgrip record: {err}", file=sys.stderr)
        return 2

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from .conversions import start_ros
    from .stopping import no_bag_line

    stop = start_ros("railgrip record", ["railgrip_record", *ros_args])
    if stop is None:
        return 2
    if stop.is_set():  # a signal while rclpy loaded: nothing to finish
        print(no_bag_line("railgrip record"), file=sys.stderr)
        rclpy.try_shutdown()
        return 0
    try:
        writer = RemoteBagWriter(args.out)
    except (OSError, RailgripError) as err:
        print(f"railgrip record: cannot write {args.out}: {err}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    node = RecorderNode(writer, args.topics, args.use_sim_time, args.discover)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    start = time.monotonic()
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
            node.drain()
            if args.duration > 0 and time.monotonic() - start >= args.duration:
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        _drain_at_stop(executor, node)
        node.destroy_node()
        writer.finish()
        rclpy.try_shutdown()
    counts = writer.message_counts
    print(f"railgrip record: wrote {args.out}: {sum(counts.values())} messages on {len(counts)} topics; "
          f"{node.loss_summary()}")
    return 0


def _drain_at_stop(executor, node) -> None:
    """At a stop, take every message DDS has already delivered into the readers' histories (a recorder that
    lagged has a backlog), in bursts per topic, until a full round takes none.  Deterministic: a message a
    publisher saw acknowledged (`railgrip play` waits for that) is in a history and is recorded, however
    slowly this process runs (a drain until "quiet for 0.1 s" lost the tail under load)."""
    while True:
        try:
            executor.spin_once(timeout_sec=0.0)  # subscriptions to topics discovered last
            if not node.drain():
                return
        except Exception:  # shutting down: nothing more to take
            return


def RecorderNode(writer: RemoteBagWriter, topics: list[str], use_sim_time: bool, discover_period: float):
    """The recording node (built lazily so this module imports without rclpy)."""
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from .conversions import SequenceGaps, message_class, offered_qos_yaml, subscription_qos

    class _Track:
        """One recorded topic: its bag channel, type, subscription and loss count (None: several publishers)."""

        __slots__ = ("topic", "msgtype", "channel", "sub", "gaps", "warned")

        def __init__(self, topic: str, msgtype: str, channel: int, publishers: int):
            self.topic, self.msgtype, self.channel = topic, msgtype, channel
            self.sub = None
            self.gaps = SequenceGaps() if publishers == 1 else None
            self.warned = False

    class _Recorder(Node):
        def __init__(self):
            super().__init__("railgrip_record",
                             parameter_overrides=[Parameter("use_sim_time", value=bool(use_sim_time))])
            self._wanted = [t if t.startswith("/") else "/" + t for t in topics]
            self._tracks: dict[str, _Track] = {}
            self._skipped: set[str] = set()
            self._clock = self.get_clock()
            self._latest_clock_ns = 0  # newest /clock among the recorded messages [ns]
            self.received = 0  # messages taken from DDS (for draining at the stop)
            self._discover()
            # a steady clock: with use_sim_time the node's clock stands still until /clock flows
            self.create_timer(discover_period, self._discover, clock=Clock(clock_type=ClockType.STEADY_TIME))
            self.get_logger().info(f"recording to {writer.path}: "
                                   f"{', '.join(self._wanted) if self._wanted else 'all topics'}")

        def _discover(self) -> None:
            for topic, types in self.get_topic_names_and_types():
                if topic in self._tracks or topic in self._skipped:
                    continue
                if self._wanted and topic not in self._wanted:
                    continue
                if not self._wanted and topic in EXCLUDED_BY_DEFAULT:
                    continue
                if len(types) != 1:
                    self._skip(topic, f"has {len(types)} types {types}")
                    continue
                msgtype = types[0]
                infos = self.get_publishers_info_by_topic(topic)
                if not infos:  # only subscribers so far: wait for a publisher, whose QoS we must match
                    continue
                qos = [i.qos_profile for i in infos]
                try:
                    cls = message_class(msgtype)
                    writer.add_topic(topic, msgtype, offered_qos_yaml(qos))
                except (LookupError, RailgripError, OSError) as err:
                    self._skip(topic, str(err))
                    continue
                track = _Track(topic, msgtype, writer.channel(topic), len(infos))
                track.sub = self.create_subscription(cls, topic, lambda data, info, tr=track: self._take(tr, [(data, info)]),
                                                     subscription_qos(qos), raw=True)
                self._tracks[topic] = track
                self.get_logger().info(f"recording {topic} ({msgtype})")

        def _skip(self, topic: str, why: str) -> None:
            self._skipped.add(topic)
            self.get_logger().warning(f"not recording {topic}: {why}")

        def drain(self, limit: int = 10000) -> int:
            """Take what DDS holds for every topic (up to `limit` each) without the executor: one rcl take per
            message and one write to the bag's process per topic (see the module doc)."""
            total = 0
            for track in list(self._tracks.values()):
                sub, batch = track.sub, []
                with sub.handle:
                    while len(batch) < limit:
                        taken = sub.handle.take_message(sub.msg_type, True)
                        if taken is None:
                            break
                        batch.append(taken)
                if batch:
                    self._take(track, batch)
                    total += len(batch)
            return total

        def _take(self, track: _Track, batch) -> None:
            """Messages of one topic in the order received, (raw CDR, message info) each, stamped and written."""
            payloads = []
            for data, info in batch:
                if track.gaps is not None:
                    track.gaps.arrived(info)
                try:
                    payloads.append(exact_bytes(track.msgtype, data))
                except RailgripError as err:
                    payloads.append(bytes(data))  # stored as received rather than lost
                    if not track.warned:
                        track.warned = True
                        self.get_logger().warning(f"{track.topic}: stored unnormalised bytes ({err})")
            if use_sim_time:
                if track.topic == "/clock":  # the newest /clock taken: bursts are stamped by it too
                    sec, nanosec = _CLOCK.unpack_from(payloads[-1], 4)
                    self._latest_clock_ns = max(self._latest_clock_ns, sec * 1_000_000_000 + nanosec)
                stamp = max(self._clock.now().nanoseconds, self._latest_clock_ns)
            else:
                stamp = time.time_ns()
            writer.write_period(max(stamp, 0), [track.channel] * len(payloads), payloads)
            self.received += len(payloads)

        def loss_summary(self) -> str:
            """One line: messages lost (publisher sequence gaps), per topic where any, and what was not checked."""
            lost = {t.topic: t.gaps.lost for t in self._tracks.values() if t.gaps is not None and t.gaps.lost}
            unchecked = sorted(t.topic for t in self._tracks.values() if t.gaps is None)
            total = sum(lost.values())
            share = total / max(total + self.received, 1) * 100
            line = (f"lost {total} messages ({share:.3f} %; gaps in the publishers' sequence numbers)"
                    + (f": {', '.join(f'{k} {v}' for k, v in sorted(lost.items()))}" if lost else ""))
            if unchecked:
                line += f"; not checked (several publishers): {', '.join(unchecked)}"
            return line

    return _Recorder()
