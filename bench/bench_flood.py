"""Command flood: another process publishes torque_cmd at 20 kHz while the node runs at 1 kHz and records.

Not a test: prints figures.

    python bench/bench_flood.py [--seconds 60] [--rate 20000] [--rt-priority 0]

The flooder sends value_k = 5000 + k/512 N·m (k = 0, 1, ...: distinct, exact in binary, below the adhesion
limit), in bursts of rate/1000 per millisecond on an absolute schedule, reliable, depth 100 (COMMAND_QOS).
Then the sim is stopped with SIGINT and its bag read.  Accounting, from the flooder's count, the bag and the
sim's last /diagnostics (recorded in the bag at the stop):
* sent = received + lost_in_dds (commands_lost_in_dds: gaps in the publisher's sequence numbers);
* received = what the bag's torque_cmd holds = applied + superseded + rejected (+ the last one, if no tick
  used it), where applied = distinct command values that reached a period's last physics step
  (applied_torque), a lower bound of the commands held over any step;
* the node's rate: /clock samples per wall second, late ticks (started > 1 period late), every period in the
  bag (1 ms steps), the bag finished (not recovered).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

FLOODER = r"""
import sys, time
import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64
from railgrip_core.bagio import cdr
from railgrip_ros.conversions import COMMAND_QOS
rate, seconds = float(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = Node("bench_flooder")
pub = node.create_publisher(Float64, "torque_cmd", COMMAND_QOS)
end = time.monotonic() + 60
while pub.get_subscription_count() == 0 and time.monotonic() < end:
    time.sleep(0.05)
time.sleep(3.0)  # for the sim to be spinning: an overflow before its first take has no gap to show it
burst = max(1, int(round(rate / 1000.0)))
k = 0
t0 = time.monotonic_ns()
ms = 0
while ms < seconds * 1000:
    ms += 1
    for _ in range(burst):
        pub.publish(cdr.encode_float64(5000.0 + k / 512.0))
        k += 1
    delay = t0 + ms * 1_000_000 - time.monotonic_ns()
    if delay > 0:
        time.sleep(delay * 1e-9)
wall = (time.monotonic_ns() - t0) * 1e-9
print(k, wall, flush=True)
time.sleep(1.0)  # let reliable delivery finish before the publisher goes
node.destroy_node()
rclpy.try_shutdown()
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=60.0, help="flood duration [s wall] (default 60)")
    parser.add_argument("--rate", type=float, default=20000.0, help="commands per second [Hz] (default 20000)")
    parser.add_argument("--rt-priority", type=int, default=0, help="the sim's realtime_priority (default 0)")
    args = parser.parse_args()

    from domain import ros_env  # bench/domain.py: a ROS_DOMAIN_ID no test run or benchmark holds

    env = ros_env()
    from railgrip_core.bagio.bag import read_bag

    tmp = tempfile.TemporaryDirectory(prefix="railgrip_flood_")
    bag = Path(tmp.name) / "flood.mcap"
    load0 = os.getloadavg()[0]
    sim = subprocess.Popen([sys.executable, "-m", "railgrip_ros.cli", "sim", "--params",
                            str(REPO / "config" / "emu_bo2222bo.yaml"), "--record", str(bag), "--ros-args",
                            "--log-level", "error", "-p", f"realtime_priority:={args.rt_priority}",
                            "-p", "command_timeout:=0.0"], env=env)  # no timeout ramp: its values would mix in
    # with --rt-priority the flooder runs at FIFO too (below the sim), or the load starves it below 20 kHz
    rt = ["chrt", "-f", str(max(1, args.rt_priority - 2))] if args.rt_priority > 0 else []
    flood = subprocess.run([*rt, sys.executable, "-c", FLOODER, str(args.rate), str(args.seconds)], env=env,
                           capture_output=True, text=True, timeout=args.seconds + 180)
    load1 = os.getloadavg()[0]
    if flood.returncode != 0:
        print(flood.stderr, file=sys.stderr)
        sim.kill()
        return 1
    sent, flood_wall = flood.stdout.split()
    sent, flood_wall = int(sent), float(flood_wall)
    sim.send_signal(signal.SIGINT)
    rc = sim.wait(120)

    run = read_bag(bag)
    clock = run["/clock"].log_time_ns
    cmd_values = run["torque_cmd"].values
    applied = set(run["applied_torque"].values.tolist())
    applied_cmds = sum(1 for v in set(cmd_values.tolist()) if v in applied)
    diag = {kv["key"]: kv["value"] for kv in run["/diagnostics"].values[-1]["status"][0]["values"]}
    received = int(diag["commands_received"])
    lost = int(diag["commands_lost_in_dds"])
    superseded = int(diag["commands_superseded"])
    rejected = int(diag["commands_rejected"])
    late = int(diag["overruns"])
    sim_s = (clock[-1] - clock[0]) * 1e-9
    print(f"command flood: {sent} torque_cmd in {flood_wall:.1f} s ({sent / flood_wall:.0f} Hz) from another "
          f"process; sim realtime_priority {args.rt_priority}; load average {load0:.1f} -> {load1:.1f}, "
          f"{os.cpu_count()} cores")
    print(f"  the node      {len(clock)} periods over {sim_s:.3f} s of sim time, every one in the bag: "
          f"{bool(np.all(np.diff(clock) == 1_000_000))}; late ticks {late} ({late / len(clock) * 100:.2f} %); "
          f"sim exit {rc}, bag finished: {not run.recovered}")
    print(f"  commands      sent {sent} = received {received} + lost in DDS {lost}: "
          f"{'yes' if sent == received + lost else 'NO, ' + str(sent - received - lost) + ' unaccounted'}")
    print(f"                in the bag {len(cmd_values)} (= received: {len(cmd_values) == received}), in order: "
          f"{bool(np.all(np.diff(cmd_values) > 0))}")
    ks = np.round((cmd_values - 5000.0) * 512.0).astype(np.int64)  # which of the sent commands the bag holds
    print(f"                the bag holds k = {ks[0]}..{ks[-1]} of 0..{sent - 1}: "
          f"{ks[0]} missing before the first, {sent - 1 - ks[-1]} after the last, "
          f"{int(np.sum(np.diff(ks) - 1))} in gaps between")
    print(f"                received = applied {received - superseded - rejected} + superseded {superseded} + "
          f"rejected {rejected}; distinct command values seen on applied_torque {applied_cmds}")
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
