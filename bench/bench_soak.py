"""Soak: the node in real time for a long run with a varying command, recording itself.

Not a test: prints figures (and one line a minute while it runs).

    python bench/bench_soak.py [--minutes 30] [--rt-priority 0] [--command-rate 200]

A commander process publishes torque_cmd = 7000 + 5000 sin(2 pi t / 20 s) N·m at --command-rate Hz (below the
adhesion limit, so the wheelset keeps accelerating slowly) for the whole run; this process samples, every 10 s:
* RSS [MB] of the sim and of its bag writer process (/proc/<pid>/status VmRSS);
* the sim's /diagnostics (1 Hz): sim_time_s against this process's wall clock at receipt.  The lag
  wall - sim has the DDS delivery in it; its minimum over each minute removes that, and the drift is how that
  minimum moved from the first minute to the last [in periods], and the trend of the minute minima from
  minute 1 on (least squares): a slow or fast clock shows as a trend, DDS delivery as scatter.
At the end the sim is stopped with SIGINT and the bag read: every period present (1 ms steps from the first
/clock to the last, samples lost = the missing ones), every command sent recorded (or counted by the sim as
lost in DDS), the bag finished.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

COMMANDER = r"""
import math, signal, sys, time
import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64
from railgrip_core.bagio import cdr
from railgrip_ros.conversions import COMMAND_QOS
rate = float(sys.argv[1])
stop = []
signal.signal(signal.SIGINT, lambda *a: stop.append(1))
rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
node = Node("bench_soak_commander")
pub = node.create_publisher(Float64, "torque_cmd", COMMAND_QOS)
while pub.get_subscription_count() == 0 and not stop:
    time.sleep(0.05)
period = int(1e9 / rate)
t0 = time.monotonic_ns()
k = 0
while not stop:
    t = k * period * 1e-9
    pub.publish(cdr.encode_float64(7000.0 + 5000.0 * math.sin(2 * math.pi * t / 20.0)))
    k += 1
    delay = t0 + k * period - time.monotonic_ns()
    if delay > 0:
        time.sleep(delay * 1e-9)
print(k, flush=True)
time.sleep(1.0)  # reliable delivery of the last ones
node.destroy_node()
rclpy.try_shutdown()
"""


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=30.0, help="wall time to run [min] (default 30)")
    parser.add_argument("--rt-priority", type=int, default=0, help="the sim's realtime_priority (default 0)")
    parser.add_argument("--command-rate", type=float, default=200.0, help="commands per second [Hz] (default 200)")
    parser.add_argument("--keep", metavar="BAG", help="keep the bag at this path (default: a temporary file)")
    args = parser.parse_args()

    from domain import ros_env  # bench/domain.py: a ROS_DOMAIN_ID no test run or benchmark holds

    env = ros_env()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from railgrip_core.bagio import cdr
    from railgrip_core.bagio.bag import read_bag

    tmp = tempfile.TemporaryDirectory(prefix="railgrip_soak_")
    bag = Path(args.keep) if args.keep else Path(tmp.name) / "soak.mcap"
    sim = subprocess.Popen([sys.executable, "-m", "railgrip_ros.cli", "sim", "--params",
                            str(REPO / "config" / "emu_bo2222bo.yaml"), "--record", str(bag), "--ros-args",
                            "--log-level", "error", "-p", f"realtime_priority:={args.rt_priority}"], env=env)
    # with --rt-priority the commander (the controller of a HIL rig) runs at FIFO too, one below the sim
    rt = ["chrt", "-f", str(max(1, args.rt_priority - 1))] if args.rt_priority > 0 else []
    commander = subprocess.Popen([*rt, sys.executable, "-c", COMMANDER, str(args.command_rate)], env=env,
                                 stdout=subprocess.PIPE, text=True)

    rclpy.init()
    node = Node("bench_soak_probe")
    lags: list[tuple[float, float]] = []  # (wall since start [s], wall - sim [s]) per diagnostics message
    lock = threading.Lock()
    t_start = [None]

    def on_diag(data):
        now = time.monotonic()
        try:  # only our sim's loop status (an exception here would end the spinning thread)
            msg = cdr.decode("diagnostic_msgs/msg/DiagnosticArray", bytes(data))
            values = {kv["key"]: kv["value"] for kv in msg["status"][0]["values"]}
            if values.get("phase") != "running":
                return
            sim_s = float(values["sim_time_s"])
        except Exception:
            return
        with lock:
            if t_start[0] is None:
                t_start[0] = now - sim_s  # the wall time at sim time 0, to within the first message's delay
            lags.append((now - t_start[0], now - t_start[0] - sim_s))

    from diagnostic_msgs.msg import DiagnosticArray
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10, raw=True)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    threading.Thread(target=ex.spin, daemon=True).start()

    load = [os.getloadavg()[0]]
    rss: list[tuple[float, float, float]] = []  # (wall [s], sim MB, writer MB)
    t0 = time.monotonic()
    end = t0 + args.minutes * 60.0
    next_line = t0 + 60.0
    while time.monotonic() < end and sim.poll() is None:
        time.sleep(10.0)
        kids = children(sim.pid)
        rss.append((time.monotonic() - t0, rss_mb(sim.pid), rss_mb(kids[0]) if kids else float("nan")))
        load.append(os.getloadavg()[0])
        if time.monotonic() >= next_line:
            next_line += 60.0
            with lock:
                lag = lags[-1][1] * 1e3 if lags else float("nan")
            print(f"  {rss[-1][0] / 60:5.1f} min: RSS sim {rss[-1][1]:.1f} MB, writer {rss[-1][2]:.1f} MB; "
                  f"wall - sim {lag:.2f} ms; load {load[-1]:.1f}", flush=True)
    commander.send_signal(signal.SIGINT)
    sent = int(commander.communicate(timeout=60)[0].split()[0])
    sim.send_signal(signal.SIGINT)
    rc = sim.wait(300)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()

    run = read_bag(bag)
    clock = run["/clock"].log_time_ns
    steps = np.diff(clock)
    missing = int(np.sum(steps // 1_000_000 - 1))
    recorded = len(run["torque_cmd"].values) if "torque_cmd" in run else 0
    diag = {kv["key"]: kv["value"] for kv in run["/diagnostics"].values[-1]["status"][0]["values"]}
    lost_dds = int(diag.get("commands_lost_in_dds", 0))
    received = int(diag.get("commands_received", -1))
    cmd_t = run["torque_cmd"].log_time_ns if "torque_cmd" in run else np.zeros(0, np.int64)
    late = int(diag["overruns"])

    lag = np.array(lags)
    minute = (lag[:, 0] // 60).astype(int)
    # whole minutes only: the last one is cut by the stop and holds the few messages sent while it shuts down
    # (seen: one such bucket at +49 ms after 29 minutes of 0.1-0.7 ms minima)
    full = [m for m in np.unique(minute) if np.count_nonzero(minute == m) >= 30]
    mins = np.array([lag[minute == m, 1].min() for m in full])
    drift_ms = (mins[-1] - mins[0]) * 1e3
    # The first minute is referenced to the first message (lag 0 by definition), and the delivery floor rises
    # with the load: the trend of the minute minima (least squares over minutes 1..end) is the drift that a
    # clock running slow or fast would show, the minute-to-minute scatter is delivery.
    later = np.arange(len(mins)) >= 1
    slope_ms = float(np.polyfit(np.arange(len(mins))[later], mins[later] * 1e3, 1)[0]) if later.sum() > 2 else float("nan")
    trend_ms = slope_ms * (len(mins) - 1)
    r = np.array(rss)
    after = r[r[:, 0] >= 60.0] if np.any(r[:, 0] >= 60.0) else r  # from 1 min on: start-up allocations done
    after5 = r[r[:, 0] >= 300.0]
    wall = time.monotonic() - t0
    print(f"soak: {wall / 60:.1f} min wall, default rates, recording, realtime_priority {args.rt_priority}, "
          f"commands {args.command_rate:g} Hz (sine 2000..12000 N·m, 20 s); load average {min(load):.1f}..{max(load):.1f} "
          f"(mean {np.mean(load):.1f}), {os.cpu_count()} cores")
    print(f"  RSS sim      {after[0, 1]:.1f} MB at 1 min -> {r[-1, 1]:.1f} MB at the end (growth {r[-1, 1] - after[0, 1]:+.1f} MB;"
          f" from 5 min: {r[-1, 1] - after5[0, 1] if len(after5) else float('nan'):+.1f} MB; max {r[:, 1].max():.1f} MB)")
    print(f"  RSS writer   {after[0, 2]:.1f} MB at 1 min -> {r[-1, 2]:.1f} MB at the end (growth {r[-1, 2] - after[0, 2]:+.1f} MB)")
    print(f"  drift        min(wall - sim) per minute: first {mins[0] * 1e3:.3f} ms, last {mins[-1] * 1e3:.3f} ms, "
          f"drift {drift_ms:+.3f} ms = {drift_ms:+.2f} periods; spread over the minutes {np.ptp(mins) * 1e3:.3f} ms")
    print(f"  trend        least-squares slope of the minute minima from minute 1: {slope_ms * 1e3:+.1f} us/min, "
          f"{trend_ms:+.3f} ms = {trend_ms:+.2f} periods over the run; minute minima [ms]: "
          + " ".join(f"{m * 1e3:.2f}" for m in mins))
    print(f"  samples      {len(clock)} periods over {(clock[-1] - clock[0]) * 1e-9:.3f} s of sim time, "
          f"lost {missing}; late ticks {late} ({late / len(clock) * 100:.2f} %)")
    print(f"  commands     sent {sent}, recorded {recorded}, lost in DDS (counted by the sim) {lost_dds}: "
          f"{'all accounted' if sent == recorded + lost_dds else f'{sent - recorded - lost_dds} unaccounted'}; "
          f"received by the sim {received}; first recorded at sim {cmd_t[0] * 1e-9 if len(cmd_t) else 0:.3f} s, "
          f"last {cmd_t[-1] * 1e-9 if len(cmd_t) else 0:.3f} s, longest pause {np.diff(cmd_t).max() * 1e-9 if len(cmd_t) > 1 else 0:.3f} s")
    print(f"  bag          finished {not run.recovered}, sim exit {rc}, {bag.stat().st_size / 1e6:.1f} MB")
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
