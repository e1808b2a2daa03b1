"""`railgrip antislip --controller TYPE [--params FILE] [--vehicle FILE]`: an anti-slip controller as a node.

Subscribes to the measured signals `sensors/vehicle_speed` and `sensors/wheel_speed` (N = 1) or
`sensors/axle_<k>/wheel_speed` (k = 1..N), the driver's `traction_demand` (Float64, axle torque [N·m], the same
for every axle) and `/clock`; publishes `torque_cmd` (N = 1) or `axle_<k>/torque_cmd` at the controller's rate
on sim time.  The pairing of samples, the control instants and the demand are railgrip_core.control.online's:
the node only wires topics.  A controller that raises or returns a bad command is stopped with one error line;
the node then publishes nothing more, and the sim's command timeout ramps the torque to zero.
With `array_topics` (a vehicle sim with `array_topics`) it takes every axle's tooth wheel from one
`sensors/axles/wheel_speed` array (std_msgs/Float64MultiArray [rad/s], axle 1 first) and sends one `commands`
array per period instead of N `axle_<k>/torque_cmd`: 4 input topics and 1 output whatever N is.

--params FILE: YAML with the controller's parameters, at the top level or under `controller:` (a scenario file
works: then its vehicle's axle count, its parameter file's r and J and its duration as `stop_time` are used), and
optionally the node's settings (SETTINGS: `n_axles`, `wheel_radius` [m], `publish_rate` [Hz], ...).
--vehicle FILE: a railgrip parameter file (config/emu_bo2222bo.yaml) for the wheel radius and the observer's
inertia.  ROS parameters of the same names (`--ros-args -p n_axles:=4`) win.
`lockstep` (railgrip run) changes how the inputs are taken and when commands go out, not what they are
(`run_lockstep`).
"""

from __future__ import annotations

import argparse
import struct
import sys
import time
from typing import Any, Mapping

import yaml

from railgrip_core.bagio import cdr
from railgrip_core.control import controller_from_mapping
from railgrip_core.control.online import OnlineLoop
from railgrip_core.errors import ParameterError, RailgripError

from . import split_ros_args

NODE = "railgrip_antislip"
# node settings: name -> (default, unit, meaning); wheel_radius has no default (a physical constant)
SETTINGS: dict[str, tuple[Any, str, str]] = {
    "n_axles": (1, "-", "driven axles N: topics sensors/axle_<k>/wheel_speed and axle_<k>/torque_cmd for N > 1"),
    "wheel_radius": (None, "m", "wheel radius r (the same for every axle)"),
    "publish_rate": (1000.0, "Hz", "the sim's publish rate; the controller's rate must divide it"),
    "demand_per_period": (False, "-", "the k-th traction_demand is the demand for publish period k (railgrip "
                          "drive --use-sim-time); false: the latest one holds"),
    "publish_every_sample": (False, "-", "also re-send the held commands at every sample (a sim in lockstep "
                             "takes one command per publish period)"),
    "array_topics": (False, "-", "take the tooth wheels from sensors/axles/wheel_speed and send one `commands` "
                     "array per period (the sim's all-axle topics) instead of the per-axle topics"),
    "lockstep": (False, "-", "the sim runs in lock-step with this node (railgrip run): take the sensors only at "
                 "the control instants and send a control period's commands, one per publish period, at once"),
    "stop_time": (0.0, "s", "with lockstep: send no command for a period that starts at or after this sim time "
                  "(0 = none; a scenario file as --params gives its duration)"),
}
_CLOCK = struct.Struct("<iI")
_FLUSH_PERIOD = 0.02  # [s] wall: the pending commands' flush timer, and the longest wait for an input
_SERVICE_PERIOD = 0.1  # [s] wall between the executor's turns for the node's services (lock-step loop)
_LONGEST_SLEEP = 0.05  # [s] wall: the longest the lock-step loop sleeps before it looks at /clock


def wheel_topics(n_axles: int) -> list[str]:
    return ["sensors/wheel_speed"] if n_axles == 1 else [f"sensors/axle_{k}/wheel_speed" for k in range(1, n_axles + 1)]


def command_topics(n_axles: int) -> list[str]:
    return ["torque_cmd"] if n_axles == 1 else [f"axle_{k}/torque_cmd" for k in range(1, n_axles + 1)]


def read_params_file(path: str) -> tuple[dict, dict]:
    """(controller mapping, node settings) of a --params file; RailgripError naming the file if unreadable."""
    try:
        with open(path) as f:
            doc = yaml.safe_load(f) or {}
    except OSError as err:
        raise RailgripError(f"params file {path}: cannot be read ({err.strerror})") from None
    except yaml.YAMLError as err:
        raise RailgripError(f"params file {path}: is not valid YAML ({' '.join(str(err).split())})") from None
    if not isinstance(doc, Mapping):
        raise RailgripError(f"params file {path}: must be a mapping, got {type(doc).__name__}")
    node = {k: doc[k] for k in SETTINGS if k in doc}
    axles = doc.get("vehicle", {}).get("axles") if isinstance(doc.get("vehicle"), Mapping) else None
    if isinstance(axles, list) and "n_axles" not in node:
        node["n_axles"] = len(axles)  # a scenario file: its vehicle's driven axles
    if "controller" in doc and isinstance(doc.get("duration"), (int, float)) and "stop_time" not in node:
        node["stop_time"] = float(doc["duration"])  # a scenario file: no command beyond its last period
    if "controller" in doc and isinstance(doc.get("parameters"), str):
        # a scenario file: its parameter file gives r and the controller's physical constants (as in batch)
        from pathlib import Path
        node["_parameters"] = str(Path(path).parent / doc["parameters"])
    ctrl = doc.get("controller", {k: v for k, v in doc.items() if k not in SETTINGS})
    if not isinstance(ctrl, Mapping):
        raise ParameterError("controller", ctrl, "must be a mapping", path)
    return dict(ctrl), node


def build(args) -> tuple[Any, dict]:
    """The controller and the node settings from the command line (ParameterError/RailgripError if bad)."""
    ctrl, node = read_params_file(args.params) if args.params else ({}, {})
    if args.controller:
        ctrl["type"] = args.controller
    parameters = args.vehicle or node.pop("_parameters", None)
    node.pop("_parameters", None)
    if parameters:
        from railgrip_core.control import with_physical_constants
        from railgrip_core.model.params import load_params_file

        vehicle = load_params_file(parameters)
        node.setdefault("wheel_radius", vehicle.wheel_radius)
        ctrl = with_physical_constants(ctrl, [vehicle], args.params)
    return controller_from_mapping(ctrl, args.params), node


def main(argv: list[str] | None = None) -> int:
    argv, ros_args = split_ros_args(argv)
    parser = argparse.ArgumentParser(prog="railgrip antislip", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--controller", metavar="TYPE", help="reduce_on_slip, slip_speed, observer (or the "
                        "params file's `type`)")
    parser.add_argument("--params", metavar="FILE", help="YAML with the controller's parameters")
    parser.add_argument("--vehicle", metavar="FILE", help="railgrip parameter file for r (and J for observer)")
    args = parser.parse_args(argv)
    try:
        controller, node_settings = build(args)
    except (RailgripError, ValueError) as err:
        print(f"railgrip antislip: {err}", file=sys.stderr)
        return 2

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from .command_intake import TakeWaiter
    from .conversions import StartupError, start_ros

    stop = start_ros("railgrip antislip", [NODE, *ros_args])
    if stop is None:
        return 2
    node = None
    try:
        try:
            node = AntislipNode(controller, node_settings, loop_takes_inputs=True)
        except StartupError as err:
            print(f"railgrip antislip: {err}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            if node.lockstep:
                node.run_lockstep(executor, stop)
                return 0
            waiter = TakeWaiter(node.input_subs, node.context)
            next_spin = 0.0
            try:
                while not stop.is_set() and rclpy.ok():
                    waiter.wait(_FLUSH_PERIOD)
                    node.take_inputs()
                    if time.monotonic() >= next_spin:  # the flush timer and the node's services
                        executor.spin_once(timeout_sec=0.0)
                        next_spin = time.monotonic() + _FLUSH_PERIOD
            finally:
                waiter.destroy()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def AntislipNode(controller, settings: Mapping[str, Any] | None = None, *, loop_takes_inputs: bool = False,
                 **node_kwargs):
    """The node (built lazily so this module imports without rclpy).  `settings` are defaults for the ROS
    parameters of SETTINGS; node_kwargs go to rclpy's Node (e.g. context=).  `loop_takes_inputs`: the executor
    leaves the input topics to the caller, who waits on `input_subs` and calls `take_inputs` (what `main`
    does: an executor callback per message cost ~0.2 ms of CPU, 7 topics at 1 kHz for 4 axles); else the
    executor calls the same callbacks."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64, Float64MultiArray

    from railgrip_core.bagio.topics import COMMANDS_TOPIC, MEASURED_WHEEL_SPEEDS_TOPIC

    from .command_intake import TakeWaiter, latest_qos, take_all, take_latest, taken_by_caller
    from .conversions import COMMAND_QOS, STATE_QOS, StartupError

    class _Antislip(Node):
        def __init__(self):
            super().__init__(NODE, **node_kwargs)
            s = self._declare(dict(settings or {}))
            self.lockstep = bool(s["lockstep"]) and loop_takes_inputs
            try:
                self.loop = OnlineLoop(controller, s["n_axles"], (s["wheel_radius"],) * s["n_axles"],
                                       s["publish_rate"], demand_per_period=s["demand_per_period"],
                                       every_sample=s["publish_every_sample"], ahead=self.lockstep,
                                       stop_time=s["stop_time"])
            except (RailgripError, ValueError) as err:
                raise StartupError(str(err)) from None
            n = s["n_axles"]
            self._arrays = bool(s["array_topics"])
            self._pubs = ([self.create_publisher(Float64MultiArray, COMMANDS_TOPIC, COMMAND_QOS)] if self._arrays
                          else [self.create_publisher(Float64, t, COMMAND_QOS) for t in command_topics(n)])
            group = taken_by_caller() if loop_takes_inputs else None
            # lock-step: only the newest /clock and the newest sample of each sensor topic count (run_lockstep)
            sensor_qos = latest_qos() if self.lockstep else STATE_QOS
            clock = self.create_subscription(Clock, "/clock", self._on_clock, sensor_qos, raw=True,
                                             callback_group=group)
            self._inputs = [self.create_subscription(
                Float64, "sensors/vehicle_speed", lambda d: self._fed(self.loop.vehicle_speed, cdr.decode_float64(d)),
                sensor_qos, raw=True, callback_group=group)]
            if self._arrays:
                self._inputs.append(self.create_subscription(Float64MultiArray, MEASURED_WHEEL_SPEEDS_TOPIC,
                                                             self._on_wheel_speeds, sensor_qos, raw=True,
                                                             callback_group=group))
            else:
                self._inputs += [self.create_subscription(Float64, topic, self._wheel_callback(k), sensor_qos,
                                                          raw=True, callback_group=group)
                                 for k, topic in enumerate(wheel_topics(n))]
            self._inputs_matched = False
            demand = self.create_subscription(Float64, "traction_demand",
                                              lambda d: self._fed(self.loop.demand, cdr.decode_float64(d)),
                                              COMMAND_QOS, raw=True, callback_group=group)
            # the order of `take_inputs`: the samples and the demand before the /clock that completes them
            self.input_subs = [*self._inputs, demand, clock]
            self._clock_sub, self._demand_sub = clock, demand
            self.published = 0
            # Commands wait here until every command topic has a subscriber: in lock-step the sim takes the
            # k-th command for period k, so one published before the sim's subscription matched would be lost
            # and the sim would wait for it forever.
            self._pending: list[tuple[float, ...]] = []
            self._instant: int | None = None  # lock-step: the control instant [ns] whose sample is awaited
            self._instant_done = 0  # lock-step: the latest instant fed [ns]
            self._held_samples: list = [None] * len(self._inputs)  # lock-step: newest (raw, info) per sensor
            self._stopped = False
            if not self.lockstep:  # (run_lockstep flushes in its own loop)
                self.create_timer(_FLUSH_PERIOD, self._flush)
            self.get_logger().info(f"{controller!r} on {n} axle(s) at {controller.rate:g} Hz of sim time")

        def _declare(self, given: dict) -> dict:
            unknown = sorted(set(given) - set(SETTINGS))
            if unknown:
                raise StartupError(f"`{unknown[0]}` is not a {NODE} setting (known: {', '.join(SETTINGS)})")
            out = {}
            for name, (default, unit, meaning) in SETTINGS.items():
                value = given.get(name, default)
                d = ParameterDescriptor(name=name, description=f"{meaning} [{unit}]", read_only=True,
                                        dynamic_typing=value is None)
                try:
                    value = self.declare_parameter(name, value, d).value
                except Exception as err:  # wrong type in --ros-args
                    raise StartupError(f"parameter `{name}` [{unit}]: {err}") from None
                out[name] = value
            if out["wheel_radius"] is None:
                raise StartupError("parameter `wheel_radius` [m] is not set: give --vehicle FILE, the params "
                                   "file's wheel_radius or -p wheel_radius:=...")
            if isinstance(out["wheel_radius"], bool) or not isinstance(out["wheel_radius"], (int, float)) \
                    or not out["wheel_radius"] > 0:
                raise StartupError(f"parameter `wheel_radius` [m] must be a positive number, got {out['wheel_radius']!r}")
            if isinstance(out["n_axles"], bool) or not isinstance(out["n_axles"], int) or out["n_axles"] < 1:
                raise StartupError(f"parameter `n_axles` must be an integer >= 1, got {out['n_axles']!r}")
            out["wheel_radius"] = float(out["wheel_radius"])
            out["publish_rate"] = float(out["publish_rate"])
            return out

        def take_inputs(self) -> int:
            """Take what DDS holds on every input topic (the loop pairs them by count, so the order between
            topics does not change what it computes); how many messages."""
            return sum(take_all(sub, sub.callback) for sub in self.input_subs)

        def run_lockstep(self, executor, stop) -> None:
            """The node's loop beside a sim in lock-step, until `stop` is set.

            Such a sim cannot publish the sample after a control instant before it has this node's command for
            the period that starts there, and the commands of a control period are sent at once (OnlineLoop
            `ahead`).  So the newest message of each sensor topic, once /clock has reached the next instant, is
            that instant's sample: it is taken then (keep-last-1 readers), 1 message in `steps` per topic, and
            its sequence number must be the sample's index (the sim's k-th message on a topic is the sample at
            k publish periods, the count the per-message pairing of OnlineLoop uses).  An older number means
            the sample is still on its way: it is waited for (reliable delivery), never taken for the instant's
            (a lost or late sample cannot pass for the held one).  A newer one means the sim did not wait for
            this node: an error, publishing stops.  The samples in between are never taken: the commands they
            would have re-sent are sent already.

            Between two instants the loop sleeps until about two periods before the next one is due, at the
            pace the sim kept over the last control period, then waits on /clock: a few wakes per control
            period instead of one per message (a wake cost ~50-100 µs of CPU on a loaded machine,
            bench/RESULTS.md).  The executor turns every 0.1 s for the node's services."""
            loop = self.loop
            clock_waiter = TakeWaiter([self._clock_sub], self.context, wakeable=False)
            sensor_waiter = TakeWaiter(self._inputs, self.context, wakeable=False)
            demand_waiter = TakeWaiter([self._demand_sub], self.context, wakeable=False)
            next_spin, slept_for, paces, last = 0.0, -1, [], None  # last: (wall [s], t [ns]) of an instant
            try:
                with clock_waiter.holding(), sensor_waiter.holding(), demand_waiter.holding():
                    while not stop.is_set() and self.context.ok():
                        if self._stopped:  # after an error: only the services
                            executor.spin_once(timeout_sec=0.0)
                            stop.wait(_SERVICE_PERIOD)
                            continue
                        take_all(self._demand_sub, self._demand_sub.callback)
                        taken = take_latest(self._clock_sub)
                        if taken is not None:
                            self._on_clock(taken[0])
                        self._flush()
                        now = time.monotonic()
                        if now >= next_spin:
                            executor.spin_once(timeout_sec=0.0)
                            next_spin = time.monotonic() + _SERVICE_PERIOD
                        if self._instant is not None:  # /clock is there, the sample is not complete yet
                            if not self._take_instant():
                                sensor_waiter.wait(_FLUSH_PERIOD)
                                continue
                            if last is not None and self._instant_done > last[1]:
                                paces = [*paces[-1:], (now - last[0]) / ((self._instant_done - last[1]) / loop.pub_ns)]
                            last = (now, self._instant_done)
                        if loop.waiting or loop.start_pending:  # an instant, or the start, waits for its demand
                            demand_waiter.wait(_FLUSH_PERIOD)
                            continue
                        upcoming = loop.next_instant_ns
                        if paces and slept_for != upcoming and last is not None:
                            slept_for = upcoming
                            ahead = (upcoming - last[1]) // loop.pub_ns - 2  # periods to sleep through
                            nap = min(_LONGEST_SLEEP, min(paces) * ahead - (now - last[0]))
                            if ahead > 0 and nap > 0.0 and stop.wait(nap):
                                break
                            continue
                        clock_waiter.wait(_FLUSH_PERIOD)
            finally:
                for waiter in (clock_waiter, sensor_waiter, demand_waiter):
                    waiter.destroy()

        def _take_instant(self) -> bool:
            """Take the control instant's sample (self._instant [ns]) and feed it; False if a sensor topic has
            not delivered it yet."""
            t_ns = self._instant
            index = t_ns // self.loop.pub_ns  # the sample's sequence number on every sensor topic
            for i, sub in enumerate(self._inputs):
                taken = take_latest(sub)
                if taken is not None:
                    self._held_samples[i] = taken
                data, info = self._held_samples[i] or (None, {})
                seq = info.get("publication_sequence_number") if isinstance(info, dict) else None
                if data is None or (isinstance(seq, int) and seq < index):
                    return False
                if not isinstance(seq, int) or seq != index:
                    self._stop_with(f"{sub.topic_name}: message {seq!r} at the control instant t = {t_ns * 1e-9:.4f}"
                                    f" s, sample {index} expected (a sim in lock-step, one publisher, numbered "
                                    "messages)")
                    return True
            vehicle = cdr.decode_float64(self._held_samples[0][0])
            if self._arrays:
                wheel = cdr.decode_float64_array(self._held_samples[1][0])
                if len(wheel) != self.loop.n_axles:
                    self._stop_with(f"{MEASURED_WHEEL_SPEEDS_TOPIC} holds {len(wheel)} values, n_axles is "
                                    f"{self.loop.n_axles}")
                    return True
            else:
                wheel = [cdr.decode_float64(d) for d, _ in self._held_samples[1:]]
            self._instant, self._instant_done = None, t_ns
            self._fed(lambda _: self.loop.sample(t_ns, wheel, vehicle), None)
            return True

        def _stop_with(self, why: str) -> None:
            self.get_logger().error(f"{why}; publishing stops, the sim's command timeout ramps the torque to zero")
            self._instant, self._stopped = None, True
            self._pending.clear()

        def _wheel_callback(self, k: int):
            return lambda d: self._fed(lambda v: self.loop.wheel_speed(k, v), cdr.decode_float64(d))

        def _on_wheel_speeds(self, data: bytes) -> None:
            """One `sensors/axles/wheel_speed` array: axle k's reading is its k-th value (the loop pairs each
            axle's k-th reading with the k-th /clock, as from the per-axle topics)."""
            values = cdr.decode_float64_array(data)
            if len(values) != self.loop.n_axles:
                self.get_logger().error(f"{MEASURED_WHEEL_SPEEDS_TOPIC} holds {len(values)} values, n_axles is "
                                        f"{self.loop.n_axles}: ignored", throttle_duration_sec=1.0)
                return
            self._fed(self._feed_wheels, values)

        def _feed_wheels(self, values) -> None:
            for k, value in enumerate(values):
                self.loop.wheel_speed(k, value)

        def _on_clock(self, data: bytes) -> None:
            # The loop pairs the k-th message of every input topic with the k-th /clock (Float64 has no stamp), so
            # no sample may be missed: a /clock is answered only once every input has its publisher (a sim in
            # lock-step waits at t = 0, re-sending /clock, until this node's first commands arrive).
            if not self._inputs_matched:
                if not all(sub.get_publisher_count() for sub in self._inputs):
                    return
                self._inputs_matched = True
            sec, nanosec = _CLOCK.unpack_from(data, 4)
            t_ns = sec * 1_000_000_000 + nanosec
            if not self.lockstep or t_ns == 0:
                self._fed(self.loop.clock, t_ns)
            elif t_ns > self.loop.next_instant_ns and self.loop.clock_ns >= 0:
                self._stop_with(f"/clock t = {t_ns * 1e-9:.4f} s is past the control instant "
                                f"{self.loop.next_instant_ns * 1e-9:.4f} s: the sim did not wait for this node's "
                                "commands (lockstep needs a sim in lock-step)")
            elif t_ns % self.loop.ctrl_ns == 0 and t_ns > self.loop.clock_ns >= 0:  # (a sim starts at /clock 0)
                self._instant = t_ns  # a control instant: its sample is taken by _take_instant

        def _flush(self) -> None:
            if self._stopped or not self._pending or not all(pub.get_subscription_count() for pub in self._pubs):
                return
            for commands in self._pending:
                if self._arrays:
                    self._pubs[0].publish(cdr.encode_float64_array(commands))
                else:
                    for pub, value in zip(self._pubs, commands):
                        pub.publish(cdr.encode_float64(value))
                self.published += 1
            self._pending.clear()

        def _fed(self, feed, value) -> None:
            had_error = self.loop.error is not None
            feed(value)
            self._pending.extend(commands for _, commands in self.loop.pop_commands())
            self._flush()
            if self.loop.error is not None and not had_error:
                self.get_logger().error(f"{self.loop.error}; publishing stops, the sim's command timeout ramps "
                                        f"the torque to zero")

    return _Antislip()


if __name__ == "__main__":
    sys.exit(main())
