"""`railgrip play BAG [--rate R] [--clock] [--topics ...] [--loop]`: replay a bag onto the graph.

The stored CDR bytes are published unchanged (rclpy publishes bytes as they are), in log-time order, paced by
log time / rate against the wall clock on an absolute schedule (a late message is sent at once; nothing is
skipped).  `--wait-for-subscribers S` holds the start until every topic has a subscriber.  `--clock` publishes /clock stamped with each message's log time just before it (the bag's own
/clock topic, if any, is then not replayed), so nodes with use_sim_time follow the bag.  Publishers are
reliable with a deep queue; `--delay` waits for discovery before the first message.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings

from railgrip_core.bagio import cdr
from railgrip_core.bagio.bag import BagRecoveryWarning, iter_messages
from railgrip_core.errors import BagError
from railgrip_core.bagio.topics import CLOCK_TOPIC, CLOCK_TYPE

from . import split_ros_args


def main(argv: list[str] | None = None) -> int:
    argv, ros_args = split_ros_args(argv)
    parser = argparse.ArgumentParser(prog="railgrip play", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bag", help="bag file (.mcap) or a rosbag2 directory holding one")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1.0)")
    parser.add_argument("--clock", action="store_true", help="publish /clock from the bag's log times")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics")
    parser.add_argument("--loop", action="store_true", help="start again at the end (until Ctrl-C)")
    parser.add_argument("--delay", type=float, default=0.5, metavar="S",
                        help="wait S seconds after creating the publishers, for discovery (default 0.5)")
    parser.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                        help="before playing, wait up to S seconds until every topic has a matched subscriber "
                             "(so a recorder gets the first message too)")
    args = parser.parse_args(argv)
    if not args.rate > 0:
        print(f"railgrip play: --rate must be > 0, got {args.rate!r}", file=sys.stderr)
        return 2
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", BagRecoveryWarning)
            messages = list(iter_messages(args.bag))
        for w in caught:
            print(f"railgrip play: {w.message}", file=sys.stderr)
    except BagError as err:
        print(f"railgrip play: {err}", file=sys.stderr)
        return 2
    if args.topics:  # `wheel_speed` and `/wheel_speed` name the same topic
        wanted = {t.lstrip("/") for t in args.topics}
        present = {m.topic.lstrip("/") for m in messages}
        if wanted - present:
            print(f"railgrip play: {args.bag}: topics {sorted(wanted - present)} not in the bag; present: "
                  f"{sorted(present)}", file=sys.stderr)
            return 2
        messages = [m for m in messages if m.topic.lstrip("/") in wanted]
    if args.clock:
        messages = [m for m in messages if m.topic != CLOCK_TOPIC]
    if not messages:
        print(f"railgrip play: {args.bag}: no messages to play", file=sys.stderr)
        return 2

    import rclpy
    from rclpy.node import Node

    from .conversions import PLAYBACK_QOS, message_class, start_ros

    stop = start_ros("railgrip play", ["railgrip_play", *ros_args])
    if stop is None:
        return 2
    node = Node("railgrip_play")
    pubs = {}
    try:
        for topic, msgtype in sorted({(m.topic, m.msgtype) for m in messages} |
                                     ({(CLOCK_TOPIC, CLOCK_TYPE)} if args.clock else set())):
            try:
                pubs[topic] = node.create_publisher(message_class(msgtype), topic, PLAYBACK_QOS)
            except LookupError as err:
                print(f"railgrip play: not replaying {topic}: {err}", file=sys.stderr)
        sent = 0
        if stop.wait(max(args.delay, 0.0)):
            return 0
        end = time.monotonic() + args.wait_for_subscribers
        while args.wait_for_subscribers > 0 and not stop.is_set():
            lonely = sorted(t for t, p in pubs.items() if p.get_subscription_count() == 0)
            if not lonely:
                break
            if time.monotonic() > end:
                print(f"railgrip play: no subscriber for {lonely} after {args.wait_for_subscribers:g} s; playing",
                      file=sys.stderr)
                break
            stop.wait(0.05)
        while True:
            sent += _play_once(messages, pubs, args.rate, args.clock, stop)
            if not args.loop or stop.is_set():
                break
        # Reliable delivery finishes after the last publish: let every subscriber acknowledge before the
        # publishers go (a recorder that lags would otherwise lose the tail of the bag).
        from rclpy.duration import Duration
        unacked = [topic for topic, pub in pubs.items() if not pub.wait_for_all_acked(Duration(seconds=30.0))]
        if unacked:
            print(f"railgrip play: not every subscriber acknowledged {', '.join(unacked)} within 30 s",
                  file=sys.stderr)
        print(f"railgrip play: {sent} messages published", file=sys.stderr)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _play_once(messages, pubs, rate: float, clock: bool, stop) -> int:
    first = messages[0].log_time_ns
    start = time.monotonic_ns()
    clock_pub = pubs.get(CLOCK_TOPIC) if clock else None
    last_clock = -1
    sent = 0
    for m in messages:
        due = start + (m.log_time_ns - first) / rate
        delay = due - time.monotonic_ns()
        if delay > 0 and stop.wait(delay * 1e-9):
            break
        if stop.is_set():
            break
        if clock_pub is not None and m.log_time_ns != last_clock:
            clock_pub.publish(cdr.encode_clock(m.log_time_ns))
            last_clock = m.log_time_ns
        pub = pubs.get(m.topic)
        if pub is not None:
            pub.publish(m.data)  # the stored bytes, unchanged
            sent += 1
    return sent


if __name__ == "__main__":
    sys.exit(main())
