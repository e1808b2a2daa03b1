"""The node `railgrip_sim`: steps the core at a fixed physics rate, publishes at a fixed rate, paced by the wall clock.

Interface (names relative, see railgrip_core.bagio.topics): in `torque_cmd` (std_msgs/Float64, axle torque [N·m]);
out `wheel_speed`, `vehicle_speed`, `tangential_force`, `slip_velocity`, `applied_torque` (Float64),
`slip_state` (UInt8), `/clock`, `/diagnostics` (1 Hz wall).  Services `~/reset` (Trigger), `~/pause` (SetBool).
With `vehicle_file` (the whole vehicle, railgrip_core.model.plant.Plant): in `axle_<k>/torque_cmd` per axle (each
with its own clamp, refusal, timeout ramp and lock-step queue; a lock-step period runs when every axle has its
command); out the vehicle layout of railgrip_core.bagio.topics.vehicle_topics, `joint_states` included.  A vehicle also
takes `commands` (std_msgs/Float64MultiArray, one torque [N·m] per axle, axle 1 first: ros2_control's forward
command convention): a valid array is N commands at once, one per axle, each handled as if it had come on that
axle's `torque_cmd` (latest wins; in lock-step it queues one command on every axle); a wrong length or a value
that is not finite refuses the whole array (one log line naming the field and the value, counted in
`commands_rejected`; in lock-step the period it stood for holds every axle's command).  `array_topics` adds the
all-axle output arrays (`axles/...`, `sensors/axles/wheel_speed`), `per_axle_topics` false drops the per-axle ones.

Design
* One loop thread does the work of a tick: advance the core by one publish period (physics_rate/publish_rate
  steps of exactly dt each), publish the period's outputs, all stamped with the end of the period, and hand them
  to the bag writer's process (applied_torque published first, /clock last).  The period's messages are built
  in place in the bag's period frame (recording.PeriodEncoder), published raw on the topics that have a
  subscriber and handed to the bag in one pipe write with the commands the tick took; the loop holds every
  rclpy handle it uses for the run.  Free-running, the loop takes the
  torque commands itself right before each step (command_intake.py: the executor's dispatch was the largest
  part of the command-to-state time); in lock-step it takes them always, and waits for one on a wait set of
  its own.  The executor thread takes services, parameter changes, and free-running the commands while the
  loop waits for one (at the start, paused).  All of them touch the simulator under a lock the loop holds
  across a tick: every change lands on a step boundary.
* Pacing by an absolute schedule: tick j after the anchor (start, resume, or a change of real_time_factor) is
  due at anchor_wall + j * period / real_time_factor, so lateness never accumulates; a late tick runs at once
  (ticks are never skipped, sim time stays an exact count of dt), and one that starts more than one period
  after its deadline counts as an overrun.  real_time_factor 0 runs as fast as possible.
* `lockstep` (with real_time_factor 0, what `railgrip run --fast` uses): commands are a queue, the k-th one
  received is held over the k-th publish period, and the loop waits while the queue is empty.  A driver that
  answers each /clock t with the command for the period starting at t (pure lock-step, one DDS round trip per
  period) or keeps N periods ahead (`railgrip drive --lookahead N`, fewer round trips) can never be overtaken.  `wait_for_command` holds only the start
  (sim time 0) until the first command; while waiting, /clock is re-sent every 0.1 s for late joiners.
* Command timeout runs on sim time (wall time and sim time agree at real_time_factor 1; at 0 or in lockstep
  only sim time is meaningful, and a paused sim must not time out): after `command_timeout` of sim time with
  no valid command the applied torque ramps to zero at `timeout_ramp_rate`; one warning per episode.
"""

from __future__ import annotations

import copy
import json
import math
import os
import sys
import threading
import time
from collections import deque
from contextlib import ExitStack, nullcontext

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, UInt8, UInt8MultiArray
from std_srvs.srv import SetBool, Trigger

from railgrip_core import __version__
from railgrip_core.bagio import cdr
from railgrip_core.model.command_rule import accepted, array_refusal, clamp, clamp_all
from railgrip_core.errors import OutputPathError, ParameterError, RailgripError
from railgrip_core.bagio.bag_process import RemoteBagWriter
from railgrip_core.bagio.output_path import check_output_path, relative_to_bag
from railgrip_core.model.params import (FIELD_NAMES, MUTABLE_FIELDS, NODE_NAME, NODE_SETTING_TABLE, REQUIRED_FIELDS,
                                 SETTING_LIMIT, UNITS, params_from_mapping)
from railgrip_core.bagio.recording import (PROVENANCE, PeriodEncoder, open_topics, open_vehicle_topics, provenance,
                                           qualified, sample_topics, single_axle_layout, vehicle_layout,
                                           vehicle_sample_topics)
from railgrip_core.control import to_record
from railgrip_core.runs.scenario import (load_vehicle_file, node_contact_model, same_state_on_every_axle,
                                   single_axle_config, vehicle_provenance_record)
from railgrip_core.model.compose import build_single_axle
from railgrip_core.model.solver import Samples, State, check_state, steps_per_sample
from railgrip_core.bagio.topics import (CLOCK_TOPIC, COMMAND_TOPIC, COMMANDS_TOPIC, COMMANDS_TYPE, DIAGNOSTICS_TOPIC,
                                  DIAGNOSTICS_TYPE, FLOAT64_ARRAY_TYPE, FLOAT64_TYPE, JOINT_STATE_TYPE, STATE_TOPICS,
                                  SENSORS_PREFIX, UINT8_ARRAY_TYPE, command_topic, vehicle_topics)

from .axle_command import AxleCommand, CommandCounts, report_counts  # noqa: F401  (CommandCounts: public here)
from .command_intake import CommandIntake, TakeWaiter
from .conversions import COMMAND_QOS, STATE_QOS, StartupError
from .realtime import raise_threads
from .stopping import no_bag_line

_BIG = SETTING_LIMIT
_MESSAGE_CLASSES = {FLOAT64_TYPE: Float64, "std_msgs/msg/UInt8": UInt8, JOINT_STATE_TYPE: JointState,
                    FLOAT64_ARRAY_TYPE: Float64MultiArray, UINT8_ARRAY_TYPE: UInt8MultiArray}
SETTINGS = NODE_SETTING_TABLE  # railgrip_core.model.params: the one table of the node's settings
RUNTIME_SETTINGS = frozenset(name for name, spec in SETTINGS.items() if not spec[3])
# Fraction of a model value a FloatingPointRange allows: wide bounds that only catch nonsense (the core checks
# the physics, e.g. sliding_force <= adhesion_force).
_MODEL_RANGE = {"wheel_radius": (0.0, 10.0), "gear_ratio": (0.0, 1000.0), "friction_decay_velocity": (0.0, 1.0e4),
                "creep_alpha": (0.0, 1.0), "creep_beta": (0.0, 1.0)}
DIAGNOSTICS_PERIOD = 1.0  # [s] of wall time
_RESEND_CLOCK = 0.1  # [s] wall, while waiting for a command
# [s] wall the executor thread rests after taking a burst of commands: a controller faster than the loop
# (bench/bench_flood.py, 20 kHz) would otherwise keep the GIL busy and make every GIL hand-off of the loop thread
# wait a switch interval.  COMMAND_QOS.depth (100) holds 5 ms of a 20 kHz stream, ten times this pause.
_BURST_PAUSE = 0.0005
# [s] wall the executor waits at most per turn when nothing comes (a service request, a parameter change, a
# command while the loop waits for one end it at once; the loop's end wakes it): a turn costs ~0.5 ms of CPU on
# this machine (rclpy rebuilds its wait set), ~10 us per 1 ms tick at 0.05 s (bench/RESULTS.md).  A signal is
# seen within one turn.
_EXECUTOR_TURN = 0.25
# [s] longest pacing wait the loop sleeps through (time.sleep, cheaper than an Event's wait); a longer one (a
# real_time_factor far below 1) waits on the stop event
_SHORT_WAIT = 0.05
# [s] wall between two looks at which command subscriptions have a publisher (and which outputs a subscriber):
# between looks only those are
# polled each tick, at a look every one (a publisher that matched and left in between may have sent).  An empty
# rcl take costs ~2.3 us, so a vehicle driven through `commands` alone spent ~40-120 us per tick on its 16 silent
# axle_<k>/torque_cmd (bench/RESULTS.md).  A message from a publisher not yet seen waits at most this long (in
# lock-step not at all: the wait set wakes the loop, which then looks at once).
_POLL_REFRESH = 0.05
# The stages of a tick timed in /diagnostics (stage_<name>_us): taking the commands (rcl take, decode, queue),
# stepping the simulator (command rule and advance), encoding the period's messages, publishing them, handing
# them to the bag writer's process.  The rest of the process's CPU (cpu_per_tick_ms) is the executor, DDS's
# threads and the waits' wake-ups.  A thread's CPU clock is a system call here (~3.6 us; the wall clocks are not),
# so the stages are timed on every _TIMED_EVERY-th tick only: nine readings a tick were ~30 us of it.
STAGES = ("take", "step", "encode", "publish", "bag")
_TAKE = 0
_TIMED_EVERY = 16  # a power of two


def _clock_reading() -> int:
    """What one reading of the thread's CPU clock costs [ns] (the least of 21 back-to-back pairs): each timed
    stage spans one reading's worth of it, which is taken off."""
    best = None
    for _ in range(21):
        a = time.thread_time_ns()
        d = time.thread_time_ns() - a
        best = d if best is None else min(best, d)
    return best


def _no_clock() -> int:
    """The CPU clock of a tick that is not timed."""
    return 0
_ALREADY_HELD = nullcontext()


def _descriptor(name: str, unit: str, meaning: str, read_only: bool, bounds, *, dynamic: bool = False,
                constraints: str = "") -> ParameterDescriptor:
    d = ParameterDescriptor(name=name, description=f"{meaning} [{unit}]", read_only=read_only,
                            dynamic_typing=dynamic, additional_constraints=constraints)
    if bounds is not None and isinstance(bounds[0], int):
        d.integer_range = [IntegerRange(from_value=bounds[0], to_value=bounds[1], step=1)]
    elif bounds is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(bounds[0]), to_value=float(bounds[1]), step=0.0)]
    return d


class SimNode(Node):
    """Declares parameters, wires topics and services, and owns the loop thread (started by `start`)."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._declare_settings()
        params = self._declare_model()
        s = self.settings
        try:
            self._per = steps_per_sample(s["physics_rate"], s["publish_rate"])
            state = check_state(State(s["initial_vehicle_speed"], s["initial_wheel_speed"],
                                      s["initial_tangential_force"]), params)
        except ValueError as err:
            raise StartupError(str(err)) from None
        self._initial = self._initial_axle_state = state  # the State of every axle at sim time 0
        self._vehicle = None  # the vehicle file's parts (railgrip_core.runs.scenario.VehicleConfig), None: one axle
        if s["vehicle_file"] or s["contact"]:  # a vehicle, or one axle under the `contact` setting's law
            self._vehicle, self._initial, self.sim = self._make_plant(str(s["vehicle_file"]), params, state)
        else:  # the single axle: the vehicle with N = 1 of compose.build_single_axle
            self.sim = build_single_axle(params, s["physics_rate"], state)
            self._initial = self.sim.state
        self._period_ns = self._per * self.sim.dt_ns
        self._accepted = params  # newest accepted model parameters (what a further change builds on)
        n_axles = self._vehicle.vehicle.n_axles if self._vehicle is not None else 1
        self._command_topics = ([command_topic(k, n_axles) for k in range(1, n_axles + 1)] if self._vehicle
                                else [COMMAND_TOPIC])
        self._axles = [AxleCommand(topic) for topic in self._command_topics]
        self._per_axle, self._arrays = self._output_choice()
        self._array_counts = CommandCounts()  # what became of the `commands` arrays (a vehicle's)

        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._stop = threading.Event()
        self.finished = threading.Event()
        self._cmd_seq = 0  # commands received on every axle (valid or not)
        self._lockstep = bool(self.settings["lockstep"])
        self._paused = False
        self._rebase = True
        self._stats = _LoopStats()

        if self._vehicle is None:
            outputs = {topic: msgtype for topic, (msgtype, _) in STATE_TOPICS.items()}
        else:  # in the order of recording.vehicle_sample_topics
            outputs = {t: m for t, m in vehicle_topics(n_axles, with_commands=False, per_axle=self._per_axle,
                                                       arrays=self._arrays).items() if t != CLOCK_TOPIC}
        self._pubs = {topic: self.create_publisher(_MESSAGE_CLASSES[msgtype], topic, STATE_QOS)
                      for topic, msgtype in outputs.items()}
        self._clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, STATE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.sink: RemoteBagWriter | None = None  # the bag, written by a process of its own
        if s["record_path"]:
            self.sink = self._open_bag(s["record_path"], params)
            self._command_channels = [self.sink.channel(qualified(topic, self.get_namespace()))  # as the bag stores it
                                      for topic in self._command_topics]
            if self._vehicle is not None:
                self._array_channel = self.sink.channel(qualified(COMMANDS_TOPIC, self.get_namespace()))
        # Last: commands that arrive before the executor spins wait in the reader's history, and opening the bag
        # (its writer process) takes ~0.5 s; what overflowed then has no earlier number to show a gap against
        # (CommandCounts), so that wait is kept out of the command path.
        # Free-running, the loop takes them itself right before each step (command_intake.py: off the executor).
        # In lock-step it takes them always, waiting in a wait set of its own for them (TakeWaiter): set before
        # the executor first spins, so the executor never has them in its wait set.
        self._intake = CommandIntake()
        self._intake.loop_takes = self._lockstep
        self._command_subs = [self.create_subscription(Float64, topic, self._on_command_of(i), COMMAND_QOS, raw=True,
                                                       callback_group=self._intake)
                              for i, topic in enumerate(self._command_topics)]
        if self._vehicle is not None:  # the all-axle array: taken like the others, after them (drain_commands)
            self._command_subs.append(self.create_subscription(
                Float64MultiArray, COMMANDS_TOPIC, self._on_command_of(len(self._axles)), COMMAND_QOS, raw=True,
                callback_group=self._intake))
        self._waiter = TakeWaiter(self._command_subs, self.context) if self._lockstep else None
        self._handles_held = False  # the loop holds every handle it uses (`_run`)
        self.on_finished = None  # called by the loop thread when it ends (main: wakes the executor)
        self._polled: list[int] = []  # the command subscriptions drain_commands takes from (those with a publisher)
        self._poll_refresh = 0.0  # [s] monotonic: when to look again
        self._thread = threading.Thread(target=self._loop, name="railgrip-loop", daemon=True)

    def _output_choice(self) -> tuple[bool, bool]:
        """(per-axle topics, all-axle arrays) from `per_axle_topics` and `array_topics`; a StartupError naming
        them where they make no sense (no output at all; arrays of the single-axle layout, which has none)."""
        per_axle, arrays = bool(self.settings["per_axle_topics"]), bool(self.settings["array_topics"])
        if not (per_axle or arrays):
            raise StartupError("parameters `per_axle_topics` and `array_topics` are both false: the sim would "
                               "publish no state; set one of them true")
        if self._vehicle is None and (arrays or not per_axle):
            raise StartupError(f"parameters `per_axle_topics` = {str(per_axle).lower()}, `array_topics` = "
                               f"{str(arrays).lower()}: the all-axle arrays are the vehicle layout's; set "
                               f"`vehicle_file` (a one-axle vehicle has them too)")
        return per_axle, arrays

    def _make_plant(self, path: str, params, state: State):
        """The vehicle of `vehicle_file` on the node's model parameters, at the initial state on every axle:
        (its parts, the initial VehicleState, the Plant); a bad file is a StartupError naming the field."""
        from railgrip_core.errors import ScenarioError
        from railgrip_core.model.compose import build_plant
        if path and self.settings["contact"]:
            raise StartupError("contact: is the single axle's contact law; with vehicle_file set, give it as the "
                               f"file's `contact` key, got {self.settings['contact']!r}")
        try:
            config = load_vehicle_file(path, params) if path else single_axle_config(params, self.settings["contact"])
            initial = same_state_on_every_axle(config.vehicle, state, f"vehicle_file {path}",
                                               "initial_tangential_force")
            plant = build_plant(config.spec, self.settings["physics_rate"], initial)
        except (ScenarioError, ValueError) as err:
            raise StartupError(f"vehicle_file: {err}") from None
        return config, initial, plant

    # --- parameters ---------------------------------------------------------------------------------------

    def _declare_settings(self) -> None:
        self.settings: dict[str, object] = {}
        for name, (default, unit, meaning, read_only, bounds) in SETTINGS.items():
            try:
                value = self.declare_parameter(name, default, _descriptor(name, unit, meaning, read_only, bounds)).value
            except Exception as err:  # wrong type or out of range in the params file
                raise StartupError(f"parameter `{name}` [{unit}]: {_why(err, default)}") from None
            self.settings[name] = value

    def _declare_model(self):
        values: dict[str, object] = {}
        for name in FIELD_NAMES:
            unit, meaning = UNITS[name]
            d = _descriptor(name, unit, meaning, name not in MUTABLE_FIELDS, _MODEL_RANGE.get(name, (0.0, _BIG)),
                            dynamic=True, constraints="a number; validated by railgrip_core.model.params")
            try:
                p = self.declare_parameter(name, None, d)
            except Exception as err:
                raise StartupError(f"parameter `{name}` [{unit}]: {_why(err, 0.0)}") from None
            if p.type_ == Parameter.Type.NOT_SET:
                continue
            if p.type_ not in (Parameter.Type.DOUBLE, Parameter.Type.INTEGER):
                raise StartupError(f"parameter `{name}` [{unit}] must be a number, got {p.type_.name.lower()} {p.value!r}")
            values[name] = float(p.value)
        unknown = sorted(set(getattr(self, "_parameter_overrides", {})) - set(FIELD_NAMES) - set(SETTINGS)
                         - {"use_sim_time"})
        unknown = [u for u in unknown if not u.startswith("qos_overrides.")]
        if unknown:
            raise StartupError(f"parameter `{unknown[0]}` is not a {NODE_NAME} parameter (a typo?); known: "
                               f"{', '.join(FIELD_NAMES + tuple(SETTINGS))}")
        if self.settings["adhesion_preset"]:
            values["adhesion_preset"] = self.settings["adhesion_preset"]
        try:
            return params_from_mapping(values, None, node_contact_model(self.settings["vehicle_file"],
                                                                        self.settings["contact"]))
        except ParameterError as err:
            if err.reason == "is missing":
                unit, meaning = UNITS.get(err.field, ("?", err.field))
                raise StartupError(
                    f"parameter `{err.field}` ({meaning} [{unit}]) is not set: physical constants have no "
                    f"defaults; give a params file (--params-file config/emu_bo2222bo.yaml) or -p {err.field}:=...") from None
            raise StartupError(str(err)) from None

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        model: dict[str, float] = {}
        settings: dict[str, float] = {}
        for p in parameters:
            if p.name in FIELD_NAMES:
                if p.type_ not in (Parameter.Type.DOUBLE, Parameter.Type.INTEGER):
                    self.describe_parameter(p.name).type = ParameterType.PARAMETER_DOUBLE  # undo rclpy's retyping
                    unit = UNITS[p.name][0]
                    return _reject(f"parameter `{p.name}` must be a number [{unit}], got "
                                   f"{p.type_.name.lower()} {p.value!r}")
                model[p.name] = float(p.value)
            elif p.name in RUNTIME_SETTINGS:
                if not (isinstance(p.value, float) and math.isfinite(p.value)):
                    return _reject(f"parameter `{p.name}` must be a finite number, got {p.value!r}")
                settings[p.name] = p.value
        new = self._accepted
        if model:
            try:
                new = self._accepted.replace(**model)
            except ParameterError as err:
                return _reject(str(err))
        with self._lock:  # between two ticks: a step boundary
            if model:
                self._accepted = new
                self.sim.set_axle_params(model)  # on every axle's own values
                if self.sink is not None:
                    self.sink.add_metadata(f"{PROVENANCE}.set_parameters@{self.sim.time_ns}",
                                       {k: repr(v) for k, v in model.items()})
            if "real_time_factor" in settings:
                self._rebase = True
            self.settings.update(settings)
        if model:
            self.get_logger().info(f"model parameters changed at t = {self.sim.time_ns * 1e-9:.4f} s: {model}")
        return SetParametersResult(successful=True)

    # --- inputs -------------------------------------------------------------------------------------------

    def _on_command_of(self, axle: int):
        def on_command(data: bytes, info) -> None:
            """The executor's callback: one torque_cmd (the rest of a burst comes through `drain_commands`)."""
            self._take_commands([(data, info)], axle)
        return on_command

    @property
    def loop_takes_commands(self) -> bool:
        """Whether the loop thread takes the commands now (free-running), not the executor (command_intake.py)."""
        return self._intake.loop_takes

    def drain_commands(self, limit: int = 10000) -> int:
        """Take the commands DDS already holds, up to `limit` per axle, without the executor: the loop before each
        free-running step, the executor's thread after spin_once otherwise.  The executor spends ~0.1-0.5 ms per
        callback on this machine, so alone it takes only ~2000 commands/s and a faster controller overflows the
        reader's history (bench/bench_flood.py); a direct take is the same rcl call without the task machinery,
        and the burst is handled under one lock (and under the intake's lock: in order, whoever takes)."""
        total = 0
        now = time.monotonic()
        polled = self._polled
        if now >= self._poll_refresh:  # every subscription this time: one whose publisher left may hold messages
            self._polled = [i for i, sub in enumerate(self._command_subs) if sub.get_publisher_count()]
            self._poll_refresh = now + _POLL_REFRESH
            polled = range(len(self._command_subs))
        batches = []
        with self._intake.lock:
            for axle in polled:  # axle len(self._axles): the all-axle `commands`
                sub = self._command_subs[axle]
                batch = []
                with _ALREADY_HELD if self._handles_held else sub.handle:  # `_run` holds it for the run
                    take, msg_type, raw = sub.handle.take_message, sub.msg_type, sub.raw
                    while len(batch) < limit:
                        taken = take(msg_type, raw)
                        if taken is None:
                            break
                        batch.append(taken)
                if batch:
                    batches.append((axle, batch))
                    total += len(batch)
            if batches:
                self._take_batches(batches)
        return total

    def _take_commands(self, batch, axle: int = 0) -> None:
        """Commands of one axle in the order received, (raw CDR, message info) each (`_take_batches`)."""
        self._take_batches([(axle, batch)])

    def _take_batches(self, batches) -> None:
        """Commands taken at one sim time, per axle (axle, batch) in the order taken, a batch's (raw CDR, message
        info) in the order received: recorded in one write, then per axle queued (lock-step) or held (latest
        wins; the ones a newer command replaced before any tick are counted as superseded).  Axle = the number
        of axles: the all-axle `commands` arrays (`_arrays_taken`)."""
        n_axles = len(self._axles)
        decoded = []
        for axle, batch in batches:
            if axle == n_axles:
                values = self._decoded(batch, self._array_counts, cdr.decode_float64_array, COMMANDS_TOPIC)
            else:
                target = self._axles[axle]
                values = self._decoded(batch, target.counts, cdr.decode_float64, target.topic)
            if values:
                decoded.append((axle, values))
        if not decoded:
            return
        with self._cond:
            t_ns = self.sim.time_ns  # a burst arrives at one sim time: the loop holds this lock across a tick
            if self.sink is not None:
                channels, payloads = [], []
                for axle, values in decoded:
                    if axle == n_axles:
                        channels += [self._array_channel] * len(values)
                        payloads += [cdr.encode_float64_array(v) for v in values]
                    else:
                        channels += [self._command_channels[axle]] * len(values)
                        payloads += [cdr.encode_float64(v) for v in values]
                self.sink.write_period(t_ns, channels, payloads, send=not self._in_loop())
            notes = [self._arrays_taken(values, t_ns) if axle == n_axles else self._commands_taken(axle, values, t_ns)
                     for axle, values in decoded]
            self._cond.notify_all()
        for (axle, _), note in zip(decoded, notes):
            if note is not None:
                (self._warn_arrays if axle == n_axles else self._warn_commands)(axle, *note)

    def _commands_taken(self, axle: int, values: list[float], t_ns: int):
        """One axle's commands (under the lock); what to warn of: (the last refused, the last clamped (value,
        clamped)) or None."""
        target = self._axles[axle]
        counts = target.counts
        limit = self.settings["max_torque"]
        rejected = clamped_one = None
        for value in values:
            self._cmd_seq += 1
            valid = accepted(value)  # the command rule: railgrip_core.model.command_rule
            clamped = clamp(value, limit) if valid else value
            if self._lockstep and not valid:
                target.queue.append(None)  # one command per period, in order: this period holds
            elif valid:
                self._hold_or_queue(target, clamped, t_ns)
            if not valid:
                counts.rejected += 1
                rejected = value
            elif clamped != value:
                clamped_one = (value, clamped)
        return None if rejected is None and clamped_one is None else (rejected, clamped_one)

    def _warn_commands(self, axle: int, rejected, clamped_one) -> None:
        target = self._axles[axle]
        if rejected is not None:
            self.get_logger().warning(f"{target.topic} {rejected!r} rejected (not finite); holding {target.cmd!r} N·m",
                                      throttle_duration_sec=1.0)
        if clamped_one is not None:
            self.get_logger().warning(f"{target.topic} {clamped_one[0]!r} N·m clamped to {clamped_one[1]!r} "
                                      "(max_torque)", throttle_duration_sec=1.0)

    def _in_loop(self) -> bool:
        """Whether the loop thread calls: its commands go to the bag with the period's frame, in the same pipe
        write (the loop flushes the backlog before it waits)."""
        return threading.get_ident() == self._thread.ident

    def _decoded(self, batch, counts: CommandCounts, decode, topic: str) -> list:
        """The values of a batch of (raw CDR, message info), each counted as arrived (its sequence number); one
        that does not decode is counted and logged (throttled) instead."""
        values = []
        for data, info in batch:
            counts.arrived(info)
            try:
                values.append(decode(data))
            except RailgripError as err:
                counts.undecodable += 1
                self.get_logger().warning(f"{topic}: undecodable message ignored ({err})", throttle_duration_sec=1.0)
        return values

    def _hold_or_queue(self, target: AxleCommand, clamped: float, t_ns: int) -> None:
        """A valid command of one axle (clamped already), under the lock: queued (lock-step, one per period) or
        held from the next physics step (the held one, if no tick used it yet, counted as superseded)."""
        if self._lockstep:
            target.queue.append(clamped)
            return
        if target.unused:  # the held command never reached a physics step: the newer one wins
            target.counts.superseded += 1
        target.unused = True
        target.hold(clamped, t_ns)

    def _arrays_taken(self, arrays: list[list[float]], t_ns: int):
        """All-axle `commands` arrays in the order received (under the lock): each refused whole
        (`array_refusal`: counted, in lock-step a None on every axle's queue) or its values handled as one
        command per axle (`_hold_or_queue`).  The arrays' own sequence numbers give their DDS losses.  What to
        warn of: (the last refusal, the last clamped (topic, value, clamped)) or None."""
        counts = self._array_counts
        limit = self.settings["max_torque"]
        refused = clamped_one = None
        for values in arrays:
            self._cmd_seq += 1
            why = array_refusal(values, len(self._axles))
            if why is not None:
                counts.rejected += 1
                refused = why
                if self._lockstep:
                    for target in self._axles:
                        target.queue.append(None)
                continue
            clamped = clamp_all(values, limit)
            if clamped != values:
                clamped_one = [(target.topic, value, c) for target, value, c in zip(self._axles, values, clamped)
                               if c != value][-1]  # the last axle clamped, as one by one
            if self._lockstep:  # one command per period on every axle's queue (`_hold_or_queue`)
                for target, value in zip(self._axles, clamped):
                    target.queue.append(value)
            else:
                for target, value in zip(self._axles, clamped):
                    self._hold_or_queue(target, value, t_ns)
        return None if refused is None and clamped_one is None else (refused, clamped_one)

    def _warn_arrays(self, _axle: int, refused, clamped_one) -> None:
        if refused is not None:
            self.get_logger().warning(f"{COMMANDS_TOPIC} refused: {refused}; every axle holds its command",
                                      throttle_duration_sec=1.0)
        if clamped_one is not None:
            self.get_logger().warning(f"{COMMANDS_TOPIC} value for {clamped_one[0]} {clamped_one[1]!r} N·m clamped "
                                      f"to {clamped_one[2]!r} (max_torque)", throttle_duration_sec=1.0)

    def _on_reset(self, request, response):
        with self._lock:
            keep = self.sim.step_count  # sim time never runs backwards: /clock users and the bag stay ordered
            self.sim.reset(self._initial)
            self.sim.step_count = keep
            for axle in self._axles:
                axle.reset()
        response.success = True
        response.message = f"state reset to the initial state at t = {keep * self.sim.dt:.4f} s; torque held 0"
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request, response):
        with self._cond:
            self._paused = bool(request.data)
            self._rebase = True
            self._cond.notify_all()
        if self._waiter is not None:
            self._waiter.wake()
        response.success = True
        response.message = f"{'paused' if request.data else 'running'} at t = {self.sim.time_ns * 1e-9:.4f} s"
        return response

    # --- the loop -----------------------------------------------------------------------------------------

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        """Stop the loop at the next tick boundary, then finish the bag (idempotent)."""
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._waiter is not None:
            self._waiter.wake()
        if self._thread.is_alive():
            self._thread.join()
        if self.sink is not None:
            self.sink.finish()

    def destroy_node(self) -> None:
        self.stop()
        if self._waiter is not None:
            self._waiter.destroy()
            self._waiter = None
        super().destroy_node()

    def _loop(self) -> None:
        prio = int(self.settings["realtime_priority"])
        if prio > 0 and float(self.settings["real_time_factor"]) > 0.0:  # never for a flat-out loop
            why = raise_threads(prio)  # this thread; the executor and DDS threads one below (realtime.py)
            if why:
                self.get_logger().warning(f"realtime_priority {prio}: not permitted ({why}); normal scheduling")
        try:
            self._run()
        except Exception as err:  # report, finish what was recorded, let main exit non-zero
            self.get_logger().error(f"loop stopped: {type(err).__name__}: {err}")
            self.loop_error = err
        finally:
            self.finished.set()
            if self.on_finished is not None:
                self.on_finished()

    def _run(self) -> None:
        """The loop, holding every handle it uses for the run (rclpy's `with handle` per call cost ~2.5 us per
        publish); `stop` joins it before the node's entities are destroyed."""
        with ExitStack() as held:
            for pub in self._pubs.values():
                held.enter_context(pub.handle)
            held.enter_context(self._clock_pub.handle)
            for sub in self._command_subs:
                held.enter_context(sub.handle)
            if self._waiter is not None:
                held.enter_context(self._waiter.holding())
            self._handles_held = True
            try:
                self._ticks()
            finally:
                self._handles_held = False

    def _ticks(self) -> None:
        s = self.settings
        stop_ns = int(round(float(s["stop_time"]) * 1e9))
        lockstep = bool(s["lockstep"])
        waiting_start = bool(s["wait_for_command"])
        period = self._period_ns
        # One period's messages are built once, in place (recording.PeriodEncoder: in the bag writer's period
        # frame when recording), published raw and recorded as the same bytes: publishers and bag channels in
        # the order of sample_topics / vehicle_sample_topics.
        vehicle = self._vehicle is not None
        pubs = [pub.handle for pub in self._pubs.values()] + [self._clock_pub.handle]  # held by `_run`
        per_axle, arrays = self._per_axle, self._arrays
        layout = (vehicle_layout("/", len(self._axles), per_axle, arrays) if vehicle else single_axle_layout())
        topics = (vehicle_sample_topics(len(self._axles), self.get_namespace(), per_axle, arrays) if vehicle
                  else sample_topics(self.get_namespace()))
        assert len(topics) == len(pubs)
        # The applied torque first (a command's first visible effect, what a controller waits for), /clock still
        # last; the bag keeps the order of `topics`.
        publish_order = sorted(range(len(pubs)), key=lambda i: not topics[i].endswith("applied_torque"))
        bag = self.sink
        channels = [bag.channel(topic) for topic in topics] if bag else []
        encoder = None  # built from the first period's samples (their sizes)
        kept = single = None  # the single axle's last plant samples and their `Samples` columns
        block = np.empty((self._per, len(self._axles)))  # the demands of a period (`_demand_block`)
        # Only the topics that have a subscriber are published, looked up every _POLL_REFRESH: a message of a
        # volatile topic no reader has matched yet reaches no one (DDS keeps it in the writer's history only),
        # and each publish cost ~7 us of the tick, most of them on topics nobody reads (bench/RESULTS.md).  A
        # subscriber that matches gets the messages from the next look on (at most _POLL_REFRESH later than
        # DDS's matching); the sequence numbers it sees have no gap (DDS numbers only what is written).
        # /clock is always published: a lock-step driver answers it, and it must never wait for a look.  So are
        # the sensor topics: an anti-slip node in lock-step takes the k-th message of each as the sample at k
        # periods (its publication sequence number, antislip_node.run_lockstep), which a message skipped before
        # its reader was looked up would shift.  The first tick after a wait looks again (a reader may have come
        # while the loop waited).
        matched, look_again = [(pubs[i], i) for i in publish_order], 0.0
        always = {len(pubs) - 1} | {i for i, topic in enumerate(topics) if f"/{SENSORS_PREFIX}" in topic}
        next_diag = time.monotonic()
        anchor_wall = anchor_tick = tick = 0
        stages = self._stats.stages
        reading = _clock_reading()
        rtf = 0.0
        self._warm_up()
        self._publish_clock(self.sim.time_ns)
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_diag:
                self._publish_diagnostics(self._phase(waiting_start))
                next_diag = now + DIAGNOSTICS_PERIOD
            timed = not tick & (_TIMED_EVERY - 1)
            cpu = time.thread_time_ns if timed else _no_clock
            if lockstep:  # the loop takes every command itself (command_intake.py)
                c0 = cpu()
                self.drain_commands()
                if timed:
                    stages[_TAKE] += cpu() - c0 - reading
            with self._cond:
                blocked = not self._ready(waiting_start)
                if blocked and not lockstep:  # wait for a command (the executor takes it), a resume or a stop
                    self._cond.wait(_RESEND_CLOCK)
                    resend = not self._paused and not self._ready(waiting_start)
            if blocked and bag is not None:
                bag.flush()  # the commands taken before this wait
            if blocked and lockstep:  # wait for a command in DDS, a pause, a resume or a stop
                ready = self._waiter.wait(_RESEND_CLOCK)
                if ready:  # perhaps from a publisher drain_commands has not seen yet
                    self._poll_refresh = 0.0
                resend = not ready and not self._paused
            if blocked:
                # The schedule starts at the first tick; a pause or a new real_time_factor re-anchors it
                # (_on_pause, _on_set_parameters).  A lock-step tick that waited for its command keeps its
                # deadline: it counts as late like any free-running tick, and the ticks after it catch up.
                with self._lock:
                    self._rebase = self._rebase or waiting_start
            # free-running, the loop takes the commands itself right before each step; while it waits for one the
            # executor does, and wakes it; in lock-step the loop takes them always (command_intake.py)
            self._intake.loop_takes = lockstep or not blocked
            if blocked:
                look_again = 0.0
                if resend and not self._stop.is_set():
                    self._publish_clock(self.sim.time_ns)  # for a driver that joined late
                continue
            if self._rebase:
                self._rebase = False
                rtf = float(s["real_time_factor"])
                anchor_wall, anchor_tick = time.monotonic_ns(), tick
                self._stats.rebase()
            if rtf > 0.0:
                deadline = anchor_wall + (tick + 1 - anchor_tick) * period / rtf
                delay = deadline - time.monotonic_ns()
                if 0 < delay < _SHORT_WAIT * 1e9:
                    time.sleep(delay * 1e-9)
                elif delay > 0 and self._stop.wait(delay * 1e-9):
                    break
                late = time.monotonic_ns() - deadline
                self._stats.lateness(late, late > period / rtf)
            c0 = cpu()
            if not lockstep:
                self.drain_commands()
            c1 = cpu()
            with self._lock:
                if lockstep:
                    t_ns = self.sim.time_ns
                    for axle in self._axles:
                        value = axle.queue.popleft()
                        if value is not None:
                            axle.hold(value, t_ns)
                # the period's (steps, axles) demands in one kept array, stepped with kept arrays
                out = self.sim.advance_period(self._demand_block(block))
                if not vehicle:  # the single-axle layout's columns: views into the kept samples, made once
                    if out is not kept:
                        kept, single = out, Samples.of_axle(out)
                    out = single
            c2 = cpu()
            waiting_start = False
            tick += 1
            t_ns = int(out.time_ns[0])
            if encoder is None:
                frame, offsets = (bag.period_frame(channels, [len(p) for p in layout.payloads(out, 0)]) if bag
                                  else (None, None))
                encoder = PeriodEncoder(layout, out, frame, offsets)
            slipped = int(np.count_nonzero(out.slipped[0]) > 0) if vehicle else int(out.slipped[0])
            encoder.fill(out, 0)  # the bag's frame holds every message; bytes only of those published
            c3 = cpu()
            if time.monotonic() >= look_again:  # which topics have a subscriber (_POLL_REFRESH)
                matched = [(pubs[i], i) for i in publish_order if i in always or pubs[i].get_subscription_count()]
                look_again = time.monotonic() + _POLL_REFRESH
            for pub, i in matched:
                pub.publish_raw(encoder.message(i))
            c4 = cpu()
            self._stats.tick(time.monotonic_ns(), slipped)
            if bag is not None:
                bag.write_frame(encoder.frame, t_ns)  # one non-blocking write to the bag's process
            if timed:
                stages += (c1 - c0 - reading, c2 - c1 - reading, c3 - c2 - reading, c4 - c3 - reading,
                           cpu() - c4 - reading)
                self._stats.timed += 1
            if stop_ns and t_ns >= stop_ns:
                self.get_logger().info(f"stop_time {stop_ns * 1e-9:g} s reached")
                break
        self._publish_diagnostics("stopped")

    def _warm_up(self) -> None:
        """One period on a copy of the simulator, before the schedule starts: the first `advance` loads numba's
        compiled loop (~1.2 s, railgrip_core.model.stick_loop), which inside the first tick made the run start 1.2 s
        behind its schedule (every tick late until it caught up)."""
        with self._lock:
            shadow = copy.deepcopy(self.sim)
        n = len(self._axles)
        shadow.advance(np.zeros((self._per, n)) if self._vehicle is not None else [0.0] * self._per, self._per)

    def _ready(self, waiting_start: bool) -> bool:
        """Whether the next tick may run (called under the lock)."""
        if self._paused:
            return False
        if self._lockstep:  # a period runs when every axle has its command for it
            return all(axle.queue for axle in self._axles)
        return not waiting_start or self._cmd_seq > 0

    def _demand_block(self, block: np.ndarray) -> np.ndarray:
        """`block` (steps, axles) filled with each axle's torque of each of the period's physics steps: its held
        command, or its ramp to zero after a timeout (AxleCommand.torques); the held commands are used from here
        on.  An axle whose held command holds over the whole period (no timeout ramp in it, AxleCommand.held)
        fills its column with one value, all such axles in one assignment."""
        s = self.settings
        n = len(block)
        timeout_ns = int(round(float(s["command_timeout"]) * 1e9))
        limit = float(s["max_torque"])
        first, dt_ns = self.sim.time_ns, self.sim.dt_ns
        row = [axle.held(n, first, dt_ns, limit, timeout_ns) for axle in self._axles]
        ramps = [i for i, torque in enumerate(row) if torque is None]
        if ramps:
            ramp, dt, warn = float(s["timeout_ramp_rate"]), self.sim.dt, self.get_logger().warning
            for i in ramps:
                row[i] = 0.0
            block[:] = row
            for i in ramps:
                block[:, i] = self._axles[i].torques(n, first, dt_ns, dt, limit, timeout_ns, ramp, warn)
        else:
            block[:] = row
        for axle in self._axles:
            axle.unused = False
        return block

    def _publish_clock(self, t_ns: int) -> None:
        self._clock_pub.publish(cdr.encode_clock(t_ns))  # recorded with the sample (recording.write_sample)

    def _phase(self, waiting: bool) -> str:
        if self._paused:
            return "paused"
        if waiting and self._cmd_seq == 0:
            return "waiting_for_command"
        return "lockstep" if self.settings["lockstep"] else "running"

    def _publish_diagnostics(self, phase: str) -> None:
        st = self._stats.report(self._period_ns)
        t_ns = self.sim.time_ns
        warn = st["overruns_window"] > 0
        values = {
            "phase": phase,
            "real_time_factor_target": f"{float(self.settings['real_time_factor']):g}",
            "real_time_factor": f"{st['rtf']:.4f}",
            "overruns": str(st["overruns"]),
            # over the run: sim time / wall time from the first to the latest period (railgrip run prints it)
            "run_real_time_factor": f"{st['run_rtf']:.4f}",
            "ticks": str(st["ticks_total"]),
            # over the run: this process's CPU per tick (all its threads; the bag writer is a process of its own)
            # and the loop thread's CPU time per tick in each stage of a tick
            "cpu_per_tick_ms": f"{st['cpu_per_tick'] * 1e-6:.4f}",
            **{f"stage_{name}_us": f"{st['stages'][k] * 1e-3:.1f}" for k, name in enumerate(STAGES)},
            "loop_period_p50_ms": f"{st['p50'] * 1e-6:.4f}",
            "loop_period_p99_ms": f"{st['p99'] * 1e-6:.4f}",
            "loop_period_max_ms": f"{st['max'] * 1e-6:.4f}",
            "sim_time_s": f"{t_ns * 1e-9:.6f}",
            "contact": "slip" if st["slip_ticks"] else "adhesion",
            "applied_torque_Nm": ",".join(f"{axle.applied:.3f}" for axle in self._axles),  # per axle
            "command_timed_out": str(any(axle.timed_out for axle in self._axles)).lower(),
            **report_counts([axle.counts for axle in self._axles] + [self._array_counts], self._cmd_seq),
        }
        message = (f"{st['overruns_window']} overruns in the last second" if warn else phase)
        data = cdr.encode_diagnostics(t_ns, f"{NODE_NAME}: loop", 1 if warn else 0, message, "railgrip", values)
        self._diag_pub.publish(data)
        if self.sink is not None:
            self.sink.write(DIAGNOSTICS_TOPIC, t_ns, data)

    # --- recording ------------------------------------------------------------------------------------------

    def _open_bag(self, path: str, params) -> RemoteBagWriter:
        s = self.settings
        try:  # before the first tick: an existing or unwritable bag is refused, not found out at the end
            check_output_path(path, "record_path", bool(s["record_overwrite"]))
            parent = os.path.dirname(os.path.abspath(path))
            os.makedirs(parent, exist_ok=True)
            writer = RemoteBagWriter(path)
            if self._vehicle is None:
                open_topics(writer, with_diagnostics=True, namespace=self.get_namespace())
            else:
                open_vehicle_topics(writer, len(self._axles), namespace=self.get_namespace(), per_axle=self._per_axle,
                                    arrays=self._arrays, with_array_commands=True)
                writer.add_topic(DIAGNOSTICS_TOPIC, DIAGNOSTICS_TYPE)
        except OutputPathError as err:
            raise StartupError(str(err)) from None
        except (OSError, RailgripError) as err:
            raise StartupError(f"record_path {path!r}: cannot write ({err})") from None
        scenario = None
        if s["scenario_file"]:
            try:
                import yaml
                with open(s["scenario_file"]) as f:
                    scenario = yaml.safe_load(f)
            except (OSError, ValueError) as err:
                scenario = {"unreadable": str(err)}
            if isinstance(scenario, dict) and isinstance(scenario.get("controller"), dict):
                # the anti-slip node runs an unnamed set of defaults as the registered ones: record that name,
                # so re-simulation by the controller follows them, not the legacy set of unnamed recordings
                scenario["controller"] = to_record(scenario["controller"])
        # paths as seen from the bag's directory, never absolute ones of this machine (the contents are stored)
        settings = {k: v for k, v in s.items() if k not in ("scenario_file", "vehicle_file")}
        settings["record_path"] = os.path.basename(path)
        extra = {"scenario_file": relative_to_bag(s["scenario_file"], path) if s["scenario_file"] else "",
                 "initial_state": self._initial_axle_state._asdict(), "settings": settings,
                 "node": self.get_fully_qualified_name()}
        vehicle = None
        if self._vehicle is not None:
            extra["vehicle_file"] = relative_to_bag(s["vehicle_file"], path) if s["vehicle_file"] else ""
            vehicle = vehicle_provenance_record(self._vehicle.vehicle, self._vehicle.raw)
        writer.add_metadata(PROVENANCE, provenance(params, physics_rate=s["physics_rate"],
                                                   publish_rate=s["publish_rate"], source=f"{NODE_NAME} node",
                                                   scenario=scenario, extra=extra, vehicle=vehicle))
        self.get_logger().info(f"recording to {path}")
        return writer


class _LoopStats:
    """Tick intervals, lateness and overruns: totals, and a window for the 1 Hz diagnostics."""

    def __init__(self):
        self.overruns = 0
        self.intervals: deque[int] = deque(maxlen=200_000)  # whole-run record for the benchmark [ns]
        self._window: list[int] = []
        self._window_overruns = 0
        self._window_slips = 0
        self._last = 0
        self._win_start_wall = time.monotonic_ns()
        self._win_ticks = 0
        self.max_late = 0
        self.ticks = 0  # over the run
        self._first = self._latest = 0  # wall times of the first and the latest tick [ns]
        self._cpu_first = 0  # the process's CPU time at the first tick [ns]
        self.stages = np.zeros(len(STAGES), dtype=np.int64)  # loop-thread CPU time per stage, summed [ns]
        self.timed = 0  # the ticks `stages` sums (every _TIMED_EVERY-th)

    def rebase(self) -> None:
        self._last = 0

    def lateness(self, late_ns: float, overrun: bool) -> None:
        self.max_late = max(self.max_late, int(late_ns))
        if overrun:
            self.overruns += 1
            self._window_overruns += 1

    def tick(self, now_ns: int, slipped: int) -> None:
        if self._last:
            d = now_ns - self._last
            self.intervals.append(d)
            self._window.append(d)
        self._last = self._latest = now_ns
        if not self.ticks:
            self._first, self._cpu_first = now_ns, time.process_time_ns()
        self.ticks += 1
        self._win_ticks += 1
        self._window_slips += slipped

    def run_rtf(self, period_ns: int) -> float:
        """Sim time over wall time from the first to the latest tick (0 before the second): what the run kept,
        pauses and waits for commands included."""
        wall = self._latest - self._first
        return (self.ticks - 1) * period_ns / wall if self.ticks > 1 and wall > 0 else 0.0

    def report(self, period_ns: int) -> dict:
        now = time.monotonic_ns()
        w = np.asarray(self._window, dtype=np.int64)
        out = {
            "overruns": self.overruns, "overruns_window": self._window_overruns, "slip_ticks": self._window_slips,
            "p50": float(np.percentile(w, 50)) if w.size else 0.0,
            "p99": float(np.percentile(w, 99)) if w.size else 0.0,
            "max": float(w.max()) if w.size else 0.0,
            "ticks": self._win_ticks, "wall_ns": now - self._win_start_wall,
        }
        out["rtf"] = self._win_ticks * period_ns / out["wall_ns"] if out["wall_ns"] > 0 else 0.0
        out["run_rtf"] = self.run_rtf(period_ns)
        out["ticks_total"] = self.ticks
        # the process's CPU from its first tick to this report (the loop's: right after a tick) per tick since
        out["cpu_per_tick"] = ((time.process_time_ns() - self._cpu_first) / (self.ticks - 1) if self.ticks > 1
                               else 0.0)
        out["stages"] = self.stages / self.timed if self.timed else np.zeros(len(STAGES))
        self._window, self._window_overruns, self._window_slips = [], 0, 0
        self._win_start_wall, self._win_ticks = now, 0
        return out


def _why(err: Exception, default) -> str:
    text = str(err)
    if "type" in type(err).__name__.lower() or "Wrong parameter type" in text:
        kind = type(default).__name__.replace("float", "double").replace("str", "string")
        hint = " (write floats with a decimal point, e.g. 1000.0)" if isinstance(default, float) else ""
        return f"must be a {kind}{hint}: {text}"
    return text


def _reject(reason: str) -> SetParametersResult:
    return SetParametersResult(successful=False, reason=reason)


def main(args: list[str] | None = None) -> int:
    """Run the node until Ctrl-C, SIGTERM or stop_time; 2 on a start-up error (one line on stderr)."""
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from .conversions import start_ros

    # A waking loop thread waits for the GIL at most this long while another thread runs Python (default 5 ms).
    sys.setswitchinterval(0.0005)
    stop = start_ros("railgrip sim", args if args is not None else sys.argv)
    if stop is None:
        return 2
    node = None
    try:
        if stop.is_set():  # a signal while rclpy loaded: nothing to finish
            print(no_bag_line("railgrip sim"), file=sys.stderr)
            return 0
        try:
            node = SimNode()  # opens the bag: a signal from here on gets a finished one
        except StartupError as err:
            print(f"railgrip sim: {err}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        node.on_finished = executor.wake
        node.start()
        node.get_logger().info(
            f"railgrip {__version__}: physics {node.settings['physics_rate']:g} Hz, publish "
            f"{node.settings['publish_rate']:g} Hz, real_time_factor {node.settings['real_time_factor']:g}"
            f"{', lockstep' if node.settings['lockstep'] else ''}")
        try:
            while not stop.is_set() and not node.finished.is_set() and rclpy.ok():
                executor.spin_once(timeout_sec=_EXECUTOR_TURN)
                # a burst: let the next one gather instead of taking the GIL per command (free-running, the loop
                # takes them)
                if not node.loop_takes_commands and node.drain_commands():
                    time.sleep(_BURST_PAUSE)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        node.stop()
        if node.sink is not None:
            counts = node.sink.message_counts
            node.get_logger().info(f"bag {node.sink.path} finished: {sum(counts.values())} messages")
        return 1 if getattr(node, "loop_error", None) else 0
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
