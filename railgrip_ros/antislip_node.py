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
works: then its vehicle's axle count and its parameter file's r and J are used), and optionally the node's `n_axles`, `wheel_radius` [m], `publish_rate` [Hz], `demand_per_period`,
`publish_every_sample`.  --vehicle FILE: a railgrip parameter file (config/emu_bo2222bo.yaml) for the wheel
radius and the observer's inertia.  ROS parameters of the same names (`--ros-args -p n_axles:=4`) win.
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
}
_CLOCK = struct.Struct("<iI")
_FLUSH_PERIOD = 0.02  # [s] wall: the pending commands' flush timer, and the longest wait for an input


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
        waiter = TakeWaiter(node.input_subs, node.context)
        next_spin = 0.0
        try:
            while not stop.is_set() and rclpy.ok():
                waiter.wait(_FLUSH_PERIOD)
                node.take_inputs()
                if time.monotonic() >= next_spin:  # the flush timer and the node's services
                    executor.spin_once(timeout_sec=0.0)
                    next_spin = time.monotonic() + _FLUSH_PERIOD
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            waiter.destroy()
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

    from .command_intake import take_all, taken_by_caller
    from .conversions import COMMAND_QOS, STATE_QOS, StartupError

    class _Antislip(Node):
        def __init__(self):
            super().__init__(NODE, **node_kwargs)
            s = self._declare(dict(settings or {}))
            try:
                self.loop = OnlineLoop(controller, s["n_axles"], (s["wheel_radius"],) * s["n_axles"],
                                       s["publish_rate"], demand_per_period=s["demand_per_period"],
                                       every_sample=s["publish_every_sample"])
            except (RailgripError, ValueError) as err:
                raise StartupError(str(err)) from None
            n = s["n_axles"]
            self._arrays = bool(s["array_topics"])
            self._pubs = ([self.create_publisher(Float64MultiArray, COMMANDS_TOPIC, COMMAND_QOS)] if self._arrays
                          else [self.create_publisher(Float64, t, COMMAND_QOS) for t in command_topics(n)])
            group = taken_by_caller() if loop_takes_inputs else None
            clock = self.create_subscription(Clock, "/clock", self._on_clock, STATE_QOS, raw=True,
                                             callback_group=group)
            self._inputs = [self.create_subscription(
                Float64, "sensors/vehicle_speed", lambda d: self._fed(self.loop.vehicle_speed, cdr.decode_float64(d)),
                STATE_QOS, raw=True, callback_group=group)]
            if self._arrays:
                self._inputs.append(self.create_subscription(Float64MultiArray, MEASURED_WHEEL_SPEEDS_TOPIC,
                                                             self._on_wheel_speeds, STATE_QOS, raw=True,
                                                             callback_group=group))
            else:
                self._inputs += [self.create_subscription(Float64, topic, self._wheel_callback(k), STATE_QOS,
                                                          raw=True, callback_group=group)
                                 for k, topic in enumerate(wheel_topics(n))]
            self._inputs_matched = False
            demand = self.create_subscription(Float64, "traction_demand",
                                              lambda d: self._fed(self.loop.demand, cdr.decode_float64(d)),
                                              COMMAND_QOS, raw=True, callback_group=group)
            # the order of `take_inputs`: the samples and the demand before the /clock that completes them
            self.input_subs = [*self._inputs, demand, clock]
            self.published = 0
            # Commands wait here until every command topic has a subscriber: in lock-step the sim takes the
            # k-th command for period k, so one published before the sim's subscription matched would be lost
            # and the sim would wait for it forever.
            self._pending: list[tuple[float, ...]] = []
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
            self._fed(self.loop.clock, sec * 1_000_000_000 + nanosec)

        def _flush(self) -> None:
            if not self._pending or not all(pub.get_subscription_count() for pub in self._pubs):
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
