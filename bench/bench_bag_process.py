"""Benchmark: CPU of the bag writer child (`python -m railgrip_core.bagio.bag_process`) per publish period, fed the
frames of a recorded 4-axle run through its pipe as the sim node hands them over (`RemoteBagWriter.write_period`
once per period with every message of one log time, in the bag's order).  With --tree OLD the child of another
source tree is fed the frames that tree's own `write_period` makes, in turn with this one (OLD, NEW, OLD, NEW).

    python bench/bench_bag_process.py [--bag bags/emu_full_wet_patch.mcap] [--tree OLD] [--rounds 3]

CPU: user + system time of the child from wait4(), marginal between a child fed the run once and one fed it
REPEAT times over (the times shifted by the run's length each time), so start-up (imports, opening the file)
and finishing (summary, metadata) drop out.  The pipe is written from this
process as fast as the child takes it, so the figure is the child's own cost, not a paced run's.  Also printed:
the sim's side, the CPU of `write_period` building a period's frames (in-process, min of 5 passes).  Each bag
written is checked: the same messages (topic, log time, payload bytes, order) as the input.

Not a test: it prints a table.  Figures are of whatever machine runs it; compare the trees of one run.
"""

from __future__ import annotations

import argparse
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
REPEAT = 4


def make_stream(bag: Path, out: Path) -> None:
    """Write to `out` (pickle): the topic frames, the message frames and the periods of `bag` as this tree's
    `RemoteBagWriter` hands them to its child, the messages, and write_period's µs per period."""
    from railgrip_core.bagio.bag import bag_topics, iter_messages
    from railgrip_core.bagio.bag_process import RemoteBagWriter
    topics = bag_topics(bag)
    sender = object.__new__(RemoteBagWriter)  # its framing only: no child, the bytes stay in the backlog
    sender.__dict__.update(_backlog=bytearray(), _heads={}, _lock=threading.Lock(), _finished=False,
                           _channels={}, path=str(bag))
    sender._send = lambda: None
    for topic, (msgtype, _count) in topics.items():
        sender._control({"op": "topic", "topic": topic, "msgtype": msgtype, "qos": None})
        sender._channels[topic] = len(sender._channels)
    head = bytes(sender._backlog)
    messages = list(iter_messages(bag))
    # as the sim hands them over: a period's state messages in one write, each axle's commands in one of their own
    periods: list[tuple[int, list, list]] = []
    group = None
    for m in messages:
        kind = m.topic if m.topic.endswith("torque_cmd") else "state"
        if group != (m.log_time_ns, kind):
            group = (m.log_time_ns, kind)
            periods.append((m.log_time_ns, [], []))
        periods[-1][1].append(sender._channels[m.topic])
        periods[-1][2].append(m.data)
    n_periods = len({m.log_time_ns for m in messages})
    best = float("inf")
    span = messages[-1].log_time_ns
    for _ in range(3):
        sender._backlog = bytearray()
        start = time.thread_time()
        for r in range(REPEAT):
            if r == 1:
                once = len(sender._backlog)
            for t, channels, payloads in periods:
                sender.write_period(t + r * span, channels, payloads)
        best = min(best, (time.thread_time() - start) / REPEAT)
    body = bytes(sender._backlog)
    plain = [(m.topic, m.log_time_ns + r * span, m.data) for r in range(REPEAT) for m in messages]
    out.write_bytes(pickle.dumps((head, body, once, n_periods, plain, best / n_periods * 1e6)))


def streams(tree: Path, bag: Path, tmp: str):
    out = Path(tmp) / f"stream-{abs(hash(str(tree)))}.pickle"
    env = {**os.environ, "PYTHONPATH": str(tree)}
    subprocess.run([sys.executable, __file__, "--make-stream", str(out), "--bag", str(bag)], cwd=tree, env=env,
                   check=True, capture_output=True)
    return pickle.loads(out.read_bytes())


def child_cpu(tree: Path, data: bytes, out: Path) -> float:
    """User + system CPU [s] of one bag writer child of `tree` fed `data`."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.Popen([sys.executable, "-m", "railgrip_core.bagio.bag_process", str(out), str(256 * 1024), "0.5"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, cwd=tree, env=env)
    proc.stdout.readline()  # the file is open
    proc.stdin.write(data)
    proc.stdin.close()
    proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"the child of {tree} exited with {proc.returncode}")
    return usage.ru_utime + usage.ru_stime


def same_messages(path: Path, messages: list) -> bool:
    sys.path.insert(0, str(REPO))
    from railgrip_core.bagio.bag import iter_messages
    return [(m.topic, m.log_time_ns, m.data) for m in iter_messages(path)] == messages


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bag", type=Path, default=REPO / "bags" / "emu_full_wet_patch.mcap")
    parser.add_argument("--tree", type=Path, help="another source tree, measured in turn as the baseline")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--make-stream", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.make_stream:
        make_stream(args.bag.resolve(), args.make_stream)
        return
    trees = [("old", args.tree.resolve()), ("new", REPO)] if args.tree else [("new", REPO)]
    per_period: dict[str, list[float]] = {label: [] for label, _ in trees}
    with tempfile.TemporaryDirectory() as tmp:
        fed = {label: streams(tree, args.bag.resolve(), tmp) for label, tree in trees}
        for _ in range(args.rounds):
            for label, tree in trees:
                head, body, once, periods, messages, _ = fed[label]
                out = Path(tmp) / f"{label}.mcap"
                first = child_cpu(tree, head + body[:once], Path(tmp) / "once.mcap")
                full = child_cpu(tree, head + body, out)
                per_period[label].append((full - first) / ((REPEAT - 1) * periods) * 1e3)
                if not same_messages(out, messages):
                    raise SystemExit(f"the bag of {label} does not hold the input's messages")
    _, _, _, periods, messages, _ = fed[trees[-1][0]]
    print(f"{args.bag.name} x {REPEAT}: {periods} periods, {len(messages) / periods / REPEAT:.1f} messages per period; "
          f"load average {os.getloadavg()[0]:.1f}")
    for label, values in per_period.items():
        print(f"{label}: bag writer child {min(values):.4f} ms per period (min; median {statistics.median(values):.4f});"
              f" the sim's write_period {fed[label][-1]:.1f} µs per period")
    if args.tree:
        print(f"new/old: child {min(per_period['new']) / min(per_period['old']):.3f}, "
              f"write_period {fed['new'][-1] / fed['old'][-1]:.3f}")


if __name__ == "__main__":
    main()
