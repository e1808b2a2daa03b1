"""Benchmark of the node railgrip_sim at its default rates (10 kHz physics, 1 kHz publish) while it records.

Not a test: prints figures, side by side with a bare rclpy echo node measured in the same run.

    python bench/bench_node.py [--seconds 60] [--rt-priority 0]

Measured:
* achieved publish rate: /clock messages the sim recorded per second of wall time, and sim time - wall time
  at the end (drift; the schedule is absolute, so it should stay within one period);
* loop period p50/p99/max and overruns: the sim's own 1 Hz diagnostics (p50 the median of the windows' p50,
  p99 the worst window's p99, max the worst window's max), and the inter-arrival of /clock in this process;
* CPU % (of one core) of the sim process and of the echo process, from /proc;
* command-to-state latency: every 20 ms this process publishes a new torque_cmd (a value not seen before) and
  timestamps the arrival of the first applied_torque sample that carries it; the same value goes to two
  baselines: the echo node (`echo_in` -> `echo_out`, republished from its callback) and the sampled echo
  (`sampled_in` -> `sampled_out`: the latest value, republished by a loop thread on the sim's absolute 1 kHz
  schedule, same pacing, same priorities, same GIL switch interval; the floor of any 1 kHz sampled loop,
  measured).  Two clocks: at this probe's DDS reader (the rmw's reception timestamp minus the send time, both
  wall clock: what the nodes cost, without this process's executor) and in this probe's callback (what a Python
  subscriber sees; it also waits behind this probe's 3000 other callbacks/s).  The three are sent in a rotating
  order, each with its own send time.  p50/p99 of each, and the ratios.
* with --trace: the sim runs under bench/trace_sim.py, which notes when each command reached the sim's
  reader, was taken and held, and when the tick that applied it woke, stepped and published applied_torque;
  printed as the stages of the command-to-state time (p50, p99, and their mean over the slowest 5 % probes).

Runs in a ROS_DOMAIN_ID of its own (bench/domain.py) with discovery on the local host.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

ECHO = r"""
import rclpy, sys
from rclpy.node import Node
from std_msgs.msg import Float64
from rclpy.qos import QoSProfile, ReliabilityPolicy
rclpy.init()
n = Node('bench_echo')
q = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
pub = n.create_publisher(Float64, 'echo_out', q)
n.create_subscription(Float64, 'echo_in', lambda m: pub.publish(m), q)
try:
    rclpy.spin(n)
except BaseException:
    pass
"""


# The floor the machine sets: a bare Python thread on the sim's absolute 1 kHz schedule (Event.wait, like the
# sim's loop) that does no work, at the same scheduling; prints its late share (started > 1 period late).
PACER = r"""
import os, sys, threading, time
prio, seconds = int(sys.argv[1]), float(sys.argv[2])
if prio > 0:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
stop, period = threading.Event(), 1_000_000
t0 = time.monotonic_ns()
late = ticks = 0
while ticks < seconds * 1000:
    ticks += 1
    deadline = t0 + ticks * period
    delay = deadline - time.monotonic_ns()
    if delay > 0:
        stop.wait(delay * 1e-9)
    late += time.monotonic_ns() - deadline > period
print(late, ticks, flush=True)
"""


# The sampling floor, measured: the latest `sampled_in` republished on `sampled_out` by a loop thread paced like
# the sim's (SimNode._run: an absolute schedule, tick k due at start + k * period, Event.wait until then; at
# SCHED_FIFO N, the process's other threads at N-1 by railgrip_ros.realtime.raise_threads; the sim's GIL switch
# interval) that takes what DDS holds right before each publish, as the sim's loop does (SimNode.drain_commands:
# the same rcl take, no executor).  No physics, one publish per tick: what the sim costs beyond this is its own.
SAMPLED_ECHO = r"""
import sys, threading, time
import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64
from railgrip_core.bagio import cdr
from railgrip_ros.conversions import COMMAND_QOS, STATE_QOS
from railgrip_ros.realtime import raise_threads
prio = int(sys.argv[1])
sys.setswitchinterval(0.0005)
rclpy.init()
n = Node('bench_sampled_echo')
pub = n.create_publisher(Float64, 'sampled_out', STATE_QOS)
sub = n.create_subscription(Float64, 'sampled_in', lambda m: None, COMMAND_QOS, raw=True)  # never spun
stop = threading.Event()
if prio > 0:
    raise_threads(prio)
latest, period, tick, anchor = cdr.encode_float64(0.0), 1_000_000, 0, time.monotonic_ns()
try:
    while rclpy.ok():
        deadline = anchor + (tick + 1) * period
        delay = deadline - time.monotonic_ns()
        if delay > 0 and stop.wait(delay * 1e-9):
            break
        tick += 1
        with sub.handle:
            while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                latest = taken[0]
        pub.publish(latest)
except BaseException:
    pass
"""

STAGES = (  # (label, from, to) over the trace's events per probe; see print_trace
    ("DDS: probe publish -> sim's reader", "sent", "dds"),
    ("reader -> taken (executor, or loop's tick)", "dds", "taken"),
    ("taken -> held (lock, bag queue)", "taken", "held"),
    ("held -> its tick wakes (sampling)", "held", "wake"),
    ("tick woke -> advance starts", "wake", "adv0"),
    ("  = reader -> advance starts, together", "dds", "adv0"),
    ("advance (10 physics steps)", "adv0", "adv1"),
    ("advance -> applied_torque published", "adv1", "pub"),
    ("DDS: applied_torque -> probe's reader", "pub", "rx"),
    ("total at the probe's reader", "sent", "rx"),
)


def print_trace(path: Path, sent: dict[float, int], received: dict[float, int]) -> None:
    """Where each probe's command-to-state time went (bench/trace_sim.py's events, wall clock [ns])."""
    z = np.load(path)
    cmd = {v: row for v, row in zip(z["cmd_value"], z["cmd_ns"])}
    tick_at: dict[float, np.ndarray] = {}
    for torque, row in zip(z["tick_torque"], z["tick_ns"]):
        tick_at.setdefault(float(torque), row)  # the first tick that applied this value
    rows = []
    for v, t_sent in sent.items():
        if v in cmd and v in tick_at and v in received:
            dds, taken, held = cmd[v]
            wake, adv0, adv1, pub, _ = tick_at[v]
            wake = max(wake, held)  # held after its tick woke (the loop took it, or waited for the lock): no wait
            rows.append(dict(sent=t_sent, dds=dds, taken=taken, held=held, wake=wake, adv0=adv0, adv1=adv1,
                             pub=pub, rx=received[v]))
    if not rows:
        print("  trace: no probe found in the trace")
        return
    total = np.array([r["rx"] - r["sent"] for r in rows])
    slow = total >= np.percentile(total, 95)
    bag = z["tick_ns"][:, 4] - z["tick_ns"][:, 3]
    print(f"  where the sim's command-to-state time goes ({len(rows)} probes traced; ms; wall clock)")
    print(f"    {'stage':40s} {'p50':>7s} {'p99':>7s} {'mean of slowest 5 %':>20s}")
    for label, a, b in STAGES:
        d = np.array([r[b] - r[a] for r in rows]) * 1e-6
        print(f"    {label:40s} {pct(d, 50):7.3f} {pct(d, 99):7.3f} {d[slow].mean():20.3f}")
    print(f"    (after the publishes, off the command's path: bag hand-over p50 {pct(bag, 50) * 1e-6:.3f} ms"
          f" p99 {pct(bag, 99) * 1e-6:.3f} ms)")


def cpu_seconds(pid: int) -> float:
    """User + system CPU [s] of a process and of its children that are still running (the bag writer)."""
    total = 0.0
    try:
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        kids = []
    for p in [pid, *map(int, kids)]:
        try:
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def pct(values, q) -> float:
    return float(np.percentile(values, q)) if len(values) else float("nan")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=60.0, help="wall time to measure [s] (default 60)")
    parser.add_argument("--rt-priority", type=int, default=0, help="the sim's realtime_priority (default 0)")
    parser.add_argument("--command-period", type=float, default=0.02, help="[s] between latency probes")
    parser.add_argument("--trace", action="store_true", help="run the sim under bench/trace_sim.py and print "
                        "where its command-to-state time goes")
    parser.add_argument("--tree", metavar="DIR", help="run the sim from another source tree (e.g. `git archive` of "
                        "an older commit), for an A/B against this one")
    args = parser.parse_args()

    from domain import ros_env  # bench/domain.py: a ROS_DOMAIN_ID no test run or benchmark holds

    env = ros_env()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from railgrip_core.bagio import cdr
    from railgrip_core.bagio.bag import read_bag

    tmp = tempfile.TemporaryDirectory(prefix="railgrip_bench_")
    bag = Path(tmp.name) / "bench.mcap"
    trace = Path(tmp.name) / "trace.npz"
    launcher = [str(REPO / "bench" / "trace_sim.py"), str(trace)] if args.trace else ["-m", "railgrip_ros.cli"]
    sim = subprocess.Popen([sys.executable, *launcher, "sim", "--params",
                            str(REPO / "config" / "emu_bo2222bo.yaml"), "--record", str(bag), "--ros-args",
                            "--log-level", "warn", "-p", "command_timeout:=0.0",
                            "-p", f"realtime_priority:={args.rt_priority}"],
                           env=dict(env, PYTHONPATH=args.tree or str(REPO)),
                           cwd=args.tree)  # `-m` puts the working directory first on sys.path
    # the echo gets the sim's scheduling: every thread at the sim's priority (chrt; threads inherit it)
    rt = ["chrt", "-f", str(args.rt_priority)] if args.rt_priority > 0 else []
    echo = subprocess.Popen([*rt, sys.executable, "-c", ECHO], env=env)
    sampled = subprocess.Popen([sys.executable, "-c", SAMPLED_ECHO, str(args.rt_priority)],
                               env=dict(env, PYTHONPATH=str(REPO)))

    rclpy.init()
    node = Node("bench_probe")
    q = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    cmd = node.create_publisher(Float64, "torque_cmd", q)
    targets = ("sim", "echo", "sampled")
    inputs = {"sim": cmd, "echo": node.create_publisher(Float64, "echo_in", q),
              "sampled": node.create_publisher(Float64, "sampled_in", q)}
    lock = threading.Lock()
    sent = {t: {} for t in targets}  # target -> probe value -> (wall ns, monotonic ns) at its publish
    at_reader = {t: {} for t in targets}  # target -> probe value -> the reception timestamp here (wall ns)
    at_callback = {t: {} for t in targets}  # target -> probe value -> monotonic ns in this probe's callback
    arrivals: list[int] = []
    diags: list[dict] = []

    def first_arrival(target: str):
        """A callback that keeps, per probe value, the first arrival's reception timestamp and callback time."""
        def on_message(data, info):
            now = time.monotonic_ns()
            value = cdr.decode_float64(data)
            with lock:
                if value in sent[target] and value not in at_callback[target]:
                    at_callback[target][value] = now
                    at_reader[target][value] = info["received_timestamp"]
        return on_message

    def on_clock(data):
        arrivals.append(time.monotonic_ns())

    def on_diag(data):
        msg = cdr.decode("diagnostic_msgs/msg/DiagnosticArray", bytes(data))
        diags.append({kv["key"]: kv["value"] for kv in msg["status"][0]["values"]})

    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    for target, topic in (("sim", "applied_torque"), ("echo", "echo_out"), ("sampled", "sampled_out")):
        node.create_subscription(Float64, topic, first_arrival(target), q, raw=True)
    node.create_subscription(Clock, "/clock", on_clock, q, raw=True)
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10, raw=True)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    if args.rt_priority > 0:  # this probe too, or it is what lags (it takes 2000 messages/s)
        from railgrip_ros.realtime import raise_threads
        raise_threads(args.rt_priority)

    deadline = time.monotonic() + 60
    while (any(p.get_subscription_count() == 0 for p in inputs.values()) or not arrivals) \
            and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # settle
    c_sim, c_echo, c_sampled = cpu_seconds(sim.pid), cpu_seconds(echo.pid), cpu_seconds(sampled.pid)
    pacer = subprocess.Popen([sys.executable, "-c", PACER, str(args.rt_priority), str(args.seconds)],
                             stdout=subprocess.PIPE, text=True)
    load0 = os.getloadavg()[0]
    n_arrivals0 = len(arrivals)
    diags.clear()
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < args.seconds:
        k += 1
        value = 1000.0 + k * 0.25  # never repeats; well below the adhesion limit for a 60 s run
        msg = Float64(data=value)
        for target in targets[k % 3:] + targets[:k % 3]:  # rotating: no baseline always published first
            with lock:
                sent[target][value] = (time.time_ns(), time.monotonic_ns())
            inputs[target].publish(msg)
        time.sleep(args.command_period)
    wall = time.monotonic() - t0
    load1 = os.getloadavg()[0]
    cpu_sim = (cpu_seconds(sim.pid) - c_sim) / wall * 100
    cpu_echo = (cpu_seconds(echo.pid) - c_echo) / wall * 100
    cpu_sampled = (cpu_seconds(sampled.pid) - c_sampled) / wall * 100
    inter = np.diff(np.asarray(arrivals[n_arrivals0:], dtype=np.int64)) * 1e-6
    for p in (sim, echo, sampled):
        p.send_signal(2)
    sim.wait(60)
    echo.wait(30)
    sampled.wait(30)
    pacer_late, pacer_ticks = map(int, pacer.communicate(timeout=60)[0].split())
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()

    run = read_bag(bag)
    clock = run["/clock"].log_time_ns
    d = [x for x in diags if x.get("phase") == "running"]
    p50 = np.median([float(x["loop_period_p50_ms"]) for x in d]) if d else float("nan")
    p99 = max((float(x["loop_period_p99_ms"]) for x in d), default=float("nan"))
    pmax = max((float(x["loop_period_max_ms"]) for x in d), default=float("nan"))
    overruns = int(diags[-1]["overruns"]) if diags else -1
    late0 = int(diags[0]["overruns"]) if diags else 0  # the late ticks of the measured window only
    ticks = len(inter) + 1  # /clock messages received in the window: the ticks it holds
    rtf = np.median([float(x["real_time_factor"]) for x in d]) if d else float("nan")
    def latencies(target: str, where: str) -> np.ndarray:
        """[ms] from each probe's send to its first arrival: at this probe's DDS reader or in its callback."""
        got, clock = (at_reader[target], 0) if where == "reader" else (at_callback[target], 1)
        return np.array([got[v] - sent[target][v][clock] for v in got]) * 1e-6
    sim_wall = run["/clock"].t[-1]

    print(f"railgrip_sim benchmark: {wall:.1f} s wall, default rates (10 kHz physics, 1 kHz publish), recording, "
          f"realtime_priority {args.rt_priority}, sim from {args.tree or 'this tree'}, {os.cpu_count()} cores, load average {load0:.1f} -> {load1:.1f}")
    print(f"  achieved publish rate      {(len(inter) + 1) / wall:9.1f} Hz received here; sim/wall per second "
          f"median {rtf:.4f}; {len(clock)} samples recorded over {sim_wall:.3f} s of sim time, none lost: "
          f"{bool(np.all(np.diff(clock) == 1_000_000))}")
    late = overruns - late0
    print(f"  loop period (sim's own)    p50 {p50:.3f} ms  p99 {p99:.3f} ms  max {pmax:.3f} ms")
    print(f"  late ticks (> 1 period)    sim {late} of {ticks} ({late / max(ticks, 1) * 100:.2f} %);  bare pacer "
          f"thread {pacer_late} of {pacer_ticks} ({pacer_late / max(pacer_ticks, 1) * 100:.2f} %), same scheduling")
    print(f"  /clock inter-arrival here  p50 {pct(inter, 50):.3f} ms  p99 {pct(inter, 99):.3f} ms  "
          f"max {inter.max() if len(inter) else float('nan'):.3f} ms")
    print(f"  CPU (% of one core)        sim + bag writer {cpu_sim:.1f} %   echo {cpu_echo:.1f} %   ratio {cpu_sim / cpu_echo:.1f}"
          f"   sampled echo {cpu_sampled:.1f} %")
    for where, what in (("reader", "at the probe's DDS reader"), ("callback", "in the probe's callback")):
        s, e, m = (latencies(t, where) for t in targets)
        print(f"  command -> state latency, {what}")
        for name, x in (("sim", s), ("echo", e), ("sampled echo", m)):
            print(f"    {name:13s} p50 {pct(x, 50):.3f} ms  p99 {pct(x, 99):.3f} ms  ({len(x)} probes)")
        print(f"    sim / echo          p50 {pct(s, 50) / pct(e, 50):.2f}  p99 {pct(s, 99) / pct(e, 99):.2f}")
        print(f"    sim / sampled echo  p50 {pct(s, 50) / pct(m, 50):.2f}  p99 {pct(s, 99) / pct(m, 99):.2f}"
              "  (the sampled echo: the same 1 kHz pacing, no work)")
    if args.trace:
        print_trace(trace, {v: t[0] for v, t in sent["sim"].items()}, at_reader["sim"])
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
