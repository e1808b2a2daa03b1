"""`railgrip drive SCENARIO`: a separate node that publishes the scenario's torque profile on `torque_cmd`.

A vehicle scenario (railgrip_core.runs.scenario.VEHICLE_KEYS) has one demand per axle: axle k's (`torque`, the same
for all, or its `torque_per_axle` table) goes on `axle_<k>/torque_cmd` (`torque_cmd` for N = 1), or on the k-th
`--topic` given (the hook for a node between driver and sim, e.g. an anti-slip controller).  `--arrays`: every
axle's demand in one std_msgs/Float64MultiArray per period on `commands` (axle 1 first; the sim's all-axle
command topic), one message per period instead of N.

Two clocks:
* wall (default): a timer at the publish rate; t = 0 at the first command.
* sim (`--use-sim-time`, or `--ros-args -p use_sim_time:=true`): every new /clock time t is answered with one
  command, so the driver is timed by the simulator and a lock-stepped sim (`railgrip run --fast`) never runs
  ahead of it.  /clock times already answered (a sim re-sends /clock while it waits) are not answered twice.
  `--lookahead N` keeps N periods of commands ahead of /clock, for a sim in lockstep (which queues commands,
  one per period): N + 1 periods per DDS round trip instead of one.  With N >= 2 the driver takes only the
  newest /clock, about every N/2 periods at the sim's pace (`drive_on_clock`), and tops the commands up to N
  ahead: it wakes ~2/N times per period instead of once.

The command sent at t is the profile's mean over the coming publish period [t, t + P] [N·m]: the sim holds it
over exactly that period, so each period gets the scenario's impulse and the recorded `applied_torque` (stamped
at the end of the period) equals the profile half a period earlier on its linear pieces (lag P/2).
The driver exits once t reaches the scenario's duration.
"""

from __future__ import annotations

import argparse
import math
import struct
import sys
import time

from railgrip_core.bagio import cdr
from railgrip_core.errors import RailgripError
from railgrip_core.runs.scenario import load_scenario
from railgrip_core.bagio.topics import CLOCK_TOPIC, COMMAND_TOPIC, COMMANDS_TOPIC, command_topic

from . import split_ros_args

_CLOCK = struct.Struct("<iI")
_SERVICE_PERIOD = 0.1  # [s] wall between the executor's turns for the node's services (sim-time mode)
_LONGEST_SLEEP = 0.05  # [s] wall: the longest a sim-time driver sleeps between two looks at /clock


def main(argv: list[str] | None = None) -> int:
    argv, ros_args = split_ros_args(argv)
    parser = argparse.ArgumentParser(prog="railgrip drive", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenario", help="scenario YAML file (its torque table and duration are used)")
    parser.add_argument("--use-sim-time", action="store_true", help="answer /clock instead of a wall timer")
    parser.add_argument("--lookahead", type=int, default=0, metavar="N",
                        help="with --use-sim-time: keep N periods of commands ahead of /clock (only for a sim in "
                             "lockstep, which queues them; default 0 = answer each /clock)")
    parser.add_argument("--rt-priority", type=int, default=0, metavar="N",
                        help="SCHED_FIFO priority of the driver's threads (0 = normal scheduling; railgrip run "
                             "passes its own, so a lock-stepped sim never waits for a driver the load held up)")
    parser.add_argument("--rate", type=float, default=None, metavar="HZ",
                        help="command rate [Hz] (default: the scenario's publish_rate)")
    parser.add_argument("--topic", action="append", default=[], metavar="NAME",
                        help="publish axle k's demand on the k-th NAME (repeat once per axle; once: the one "
                             "demand for all axles, e.g. traction_demand; default torque_cmd, or "
                             "axle_<k>/torque_cmd for a vehicle)")
    parser.add_argument("--arrays", action="store_true",
                        help=f"send every axle's demand in one Float64MultiArray per period on `{COMMANDS_TOPIC}` "
                             "(a vehicle scenario; the sim's all-axle command topic)")
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
        if args.arrays and (args.topic or not scenario.is_vehicle):
            raise ValueError("--arrays sends a vehicle scenario's demands on `commands`: it takes no --topic and "
                             f"needs a vehicle scenario ({args.scenario} is {'one' if scenario.is_vehicle else 'not'})")
        topics = demand_topics(scenario, args.topic)
    except (RailgripError, ValueError) as err:
        print(f"railgrip drive: {err}", file=sys.stderr)
        return 2
    rate = args.rate or scenario.publish_rate
    if not rate > 0:
        print(f"railgrip drive: --rate must be > 0 Hz, got {rate!r}", file=sys.stderr)
        return 2

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from .conversions import start_ros

    stop = start_ros("railgrip drive", ["railgrip_drive", *ros_args])
    if stop is None:
        return 2
    node = DriverNode(scenario, rate, args.use_sim_time, max(0, args.lookahead), topics, arrays=args.arrays)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    if args.rt_priority > 0:
        from .realtime import raise_threads
        why = raise_threads(args.rt_priority)
        if why:
            node.get_logger().warning(f"--rt-priority {args.rt_priority}: not permitted ({why}); normal scheduling")
    try:
        if node.sim_time:  # /clock off the executor (command_intake.py); the executor only for services
            drive_on_clock(node, executor, stop, max(0, args.lookahead))
        while not stop.is_set() and not node.done and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        sent = node.sent
        # The last commands may still be on their way: a writer destroyed before its reader acknowledged them
        # drops them, and a sim in lock-step would then wait for them forever.
        node.wait_for_acknowledgements(5.0)
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"railgrip drive: {sent} commands sent", file=sys.stderr)
    return 0


def drive_on_clock(node, executor, stop, lookahead: int) -> None:
    """The sim-time loop: take the newest /clock, answer it (`node.on_clock`), and wait for the next.

    With a lookahead of 2 or more periods the loop does not wake for every /clock (one wake of a Python
    thread cost ~50-100 µs of CPU on a loaded machine, bench/RESULTS.md): after answering it sleeps until the
    sim has used about half of the periods sent ahead, at the pace it kept since the last answer, then takes
    only the newest /clock (a keep-last-1 reader).  A sim that waited for this driver makes the pace look
    slower, so the next sleep is shorter; a sim that did not move (at its start, paused, waiting for another
    node) is waited for on /clock.  The commands are those of the periods, whatever the timing."""
    import rclpy

    from .command_intake import TakeWaiter, take_latest

    waiter = TakeWaiter([node.clock_sub], node.context, wakeable=False)
    next_spin = 0.0
    seen = None  # (wall [s], period) of the last /clock that moved
    try:
        with waiter.holding():
            while not stop.is_set() and not node.done and rclpy.ok():
                taken = take_latest(node.clock_sub)
                moved = taken is not None and node.on_clock(taken[0])
                now = time.monotonic()
                if now >= next_spin:
                    executor.spin_once(timeout_sec=0.0)
                    next_spin = time.monotonic() + _SERVICE_PERIOD
                if moved and (seen is None or node.at > seen[1]):
                    pace = (now - seen[0]) / (node.at - seen[1]) if seen is not None else 0.0  # [s] wall per period
                    seen = (now, node.at)
                    if lookahead >= 2 and pace > 0.0:
                        if not stop.wait(min(_LONGEST_SLEEP, pace * lookahead / 2)):
                            continue
                if not waiter.wait(_LONGEST_SLEEP):
                    node.recheck_readers()  # no /clock for a while: perhaps a sim that went and comes back
    finally:
        waiter.destroy()


def demand_topics(scenario, given: list[str]) -> list[str]:
    """The topic of each axle's demand: `given` (one per axle), else the sim's command topics."""
    n_axles = scenario.vehicle.n_axles if scenario.is_vehicle else 1
    if len(given) == 1 and getattr(scenario, "torque_per_axle", None) is None:
        return list(given)  # one demand for all axles (`traction_demand` for an anti-slip controller)
    if given:
        if len(given) != n_axles:
            raise ValueError(f"--topic given {len(given)} times; the scenario has {n_axles} axle(s): one per axle")
        return list(given)
    if not scenario.is_vehicle:
        return [COMMAND_TOPIC]
    return [command_topic(k, n_axles) for k in range(1, n_axles + 1)]


def axle_profiles(scenario) -> list:
    """The demand table of each axle [s, N·m]."""
    if scenario.is_vehicle and scenario.torque_per_axle is not None:
        return list(scenario.torque_per_axle)
    return [scenario.torque] * (scenario.vehicle.n_axles if scenario.is_vehicle else 1)


def period_mean(profile, t_ns: int, period: float) -> float:
    """The profile's mean over [t, t + period] from t = t_ns [ns], `period` [s]: the command for that period
    [N·m] (TorqueProfile.period_means gives the same floats for a run's periods at once)."""
    t = t_ns * 1e-9
    return float(profile.integral(t + period) - profile.integral(t)) / period


def DriverNode(scenario, rate: float, use_sim_time: bool, lookahead: int = 0, topics: list[str] | None = None, *,
               arrays: bool = False, **node_kwargs):
    """The driver node (built lazily so this module imports without rclpy).  `arrays`: one Float64MultiArray of
    every axle's demand per period on `commands` instead of one Float64 per axle; node_kwargs go to rclpy's Node
    (e.g. context=)."""
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64, Float64MultiArray

    from .command_intake import latest_qos, taken_by_caller
    from .conversions import COMMAND_QOS

    class _Driver(Node):
        def __init__(self):
            super().__init__("railgrip_drive", **node_kwargs)
            # The flag does not turn on rclpy's own /clock subscription: the raw one below is all that is needed.
            self.sim_time = use_sim_time or bool(self.get_parameter("use_sim_time").value)
            self.profiles = axle_profiles(scenario)[:len(topics or demand_topics(scenario, []))]
            self.period = 1.0 / rate
            self.end_ns = int(round(scenario.duration * 1e9))
            # sim-time mode: period k's command, computed once per run (the same floats as period_mean)
            n = int(math.ceil(scenario.duration * rate)) + 1 if self.sim_time else 0
            self.tables = [profile.period_means(self.period, n) for profile in self.profiles]
            self.arrays = arrays
            self.pubs = ([self.create_publisher(Float64MultiArray, COMMANDS_TOPIC, COMMAND_QOS)] if arrays else
                         [self.create_publisher(Float64, topic, COMMAND_QOS)
                          for topic in (topics or demand_topics(scenario, []))])
            self.sent = 0
            self.done = False
            self._next = 0  # index of the next period to send a command for (sim-time mode)
            self.at = -1  # the period that starts at the newest /clock answered (sim-time mode)
            self._matched = False  # every publisher has had its reader (asked again after `recheck_readers`)
            if self.sim_time:  # taken by main's own loop, only the newest /clock (command_intake.py)
                self.clock_sub = self.create_subscription(Clock, CLOCK_TOPIC, self.on_clock, latest_qos(),
                                                          raw=True, callback_group=taken_by_caller())
            else:
                self._start = None
                self.create_timer(self.period, self._on_timer)
            self.get_logger().info(f"driving {scenario.source} on {'/clock' if self.sim_time else 'the wall clock'}"
                                   f" at {rate:g} Hz for {scenario.duration:g} s")

        def wait_for_acknowledgements(self, timeout_s: float) -> bool:
            """True once every reader acknowledged every command sent (reliable QoS), within `timeout_s` [s]."""
            from rclpy.duration import Duration
            return all(pub.wait_for_all_acked(Duration(seconds=timeout_s)) for pub in self.pubs)

        def recheck_readers(self) -> None:
            """Ask the publishers for their readers again before the next answer (a sim that restarted under
            this driver has new readers, which a command sent before they matched would miss)."""
            self._matched = False

        def command(self, t_ns: int, k: int | None = None) -> None:
            """Each axle's mean demand over [t, t + P] (period k of the run's table if given and in it)."""
            means = [float(table[k]) if k is not None and k < len(table) else period_mean(profile, t_ns, self.period)
                     for profile, table in zip(self.profiles, self.tables)]
            if self.arrays:
                self.pubs[0].publish(cdr.encode_float64_array(means))
            else:
                for pub, m in zip(self.pubs, means):
                    pub.publish(cdr.encode_float64(m))
            self.sent += len(self.pubs)
            if t_ns >= self.end_ns:
                self.done = True

        def on_clock(self, data: bytes) -> bool:
            """Answer one /clock (raw CDR): the commands of the periods up to `lookahead` after it not sent yet;
            True if it was answered (all publishers matched)."""
            # A demand sent before its reader (the sim, or an anti-slip node between) matched would be lost, and a
            # sim in lock-step would wait for it forever; a waiting sim re-sends /clock, so answer it then.
            if not self._matched:
                if not all(pub.get_subscription_count() for pub in self.pubs):
                    return False
                self._matched = True
            sec, nanosec = _CLOCK.unpack_from(data, 4)
            k = round((sec + nanosec * 1e-9) / self.period)  # the period that starts at this /clock
            if self.at < 0:  # a late joiner starts at the present; after that no period is left out, also
                self._next = max(self._next, k)  # when the sim got past this driver (a node between them)
            self.at = max(self.at, k)
            while self._next <= k + lookahead and not self.done:  # periods already answered are not resent
                self.command(int(round(self._next * self.period * 1e9)), self._next)
                self._next += 1
            return True

        def _on_timer(self) -> None:
            now = time.monotonic_ns()
            if self._start is None:
                self._start = now
            self.command(now - self._start)

    return _Driver()


if __name__ == "__main__":
    sys.exit(main())
