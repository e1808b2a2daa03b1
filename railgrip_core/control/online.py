"""The controller's side of a live loop, fed message by message (no ROS here; railgrip_ros/antislip_node.py
wires it to topics).

A live controller receives the sim's published samples as separate unstamped Float64 topics (`sensors/...`)
and `/clock`.  DDS keeps each topic in order but not the order between topics, so the k-th value of each
sensor topic is paired with the k-th `/clock` time after 0 (reliable delivery loses none; the controller must
be listening before the sim's first tick, as under `wait_for_command` or lockstep).  A sample is complete when
every topic has delivered its value.  At each complete sample whose time is a control instant (a multiple of
the control period) the controller is asked, exactly as in the batch loop (railgrip_core.control.loop), with:

* the demand: the latest `traction_demand` received, or with `demand_per_period` the k-th one received for
  the period starting at k publish periods (what `railgrip drive --use-sim-time` sends); the control instant
  then waits until that one has arrived, so a live lock-step run asks the same questions as the batch run.
  Counting only works if the first demand is period 0's: a driver answers the /clock it hears first, and a
  driver that joins late starts at the present.  So with `demand_per_period` the initial commands at /clock 0
  wait for the first demand: a lock-step sim, which needs them to run its first period, stays at 0 (re-sending
  /clock 0) until the driver has answered it.  Without that wait the sim ran its first control period on the
  initial commands alone, a driver that matched after it started at period 5 or 10, and the controller took
  that demand for period 0's (seen in about 1 live run in 3 on a loaded machine: other commands from the ramp
  on).
* its own held commands and the wheel radius.

What to publish comes out of `pop_commands()`: the new commands at each control instant, and with
`every_sample` the held commands at every sample too (a sim in lockstep takes one command per publish period),
plus the initial commands at /clock 0.  With `ahead` a control instant gives one command per publish period of
the control period it starts at once (the same values `every_sample` sends sample by sample: the held command
does not change between instants), and /clock 0 the initial command for every period up to the first instant;
`stop_time` [s] > 0: no command for a period that starts at or after it.  A ControllerError stops the
controller: nothing is published after it.

`sample(t, wheel, vehicle)` feeds one complete sample whose values the caller has paired itself (the antislip
node in lock-step takes only the control instants' samples, checked by their sequence numbers); the samples in
between only ever re-send the held commands, which `ahead` has sent already.
"""

from __future__ import annotations

from collections import deque
from typing import Sequence

from ..errors import ControllerError
from ..model.timebase import rate_to_period_ns
from .base import Controller, Measurement
from .loop import checked_command, control_steps


class OnlineLoop:
    def __init__(self, controller: Controller, n_axles: int, wheel_radius: Sequence[float], publish_rate: float, *,
                 demand_per_period: bool = False, every_sample: bool = False, initial_command: float = 0.0,
                 ahead: bool = False, stop_time: float = 0.0):
        self.controller, self.n_axles = controller, int(n_axles)
        self.wheel_radius = tuple(float(r) for r in wheel_radius)
        self.pub_ns = rate_to_period_ns(publish_rate, "publish_rate")
        self.ctrl_ns = control_steps(controller.rate, publish_rate) * self.pub_ns
        self.demand_per_period, self.every_sample, self.ahead = demand_per_period, every_sample, ahead
        self.steps = self.ctrl_ns // self.pub_ns  #: publish periods per control period
        self.stop_ns = int(round(float(stop_time) * 1e9))
        self.name = controller.name or type(controller).__name__
        self.held = (float(initial_command),) * self.n_axles
        self.error: ControllerError | None = None
        self._clock: deque[int] = deque()
        self._wheel: list[deque[float]] = [deque() for _ in range(self.n_axles)]
        self._vehicle: deque[float] = deque()
        self._demands: list[float] = []
        self._demand_base = 0  #: period index of self._demands[0] (the ones before are used and dropped)
        self._last_clock = -1
        self._start_pending = False  #: /clock 0 came; its initial commands wait for the first demand
        self._pending: deque[tuple[int, tuple[float, ...], float]] = deque()
        self._out: list[tuple[int, tuple[float, ...]]] = []
        self.calls = 0  #: controller calls so far
        self.demands_received = 0

    # --- inputs -----------------------------------------------------------------------------------------------
    def clock(self, t_ns: int) -> None:
        if t_ns <= self._last_clock:  # the sim re-sends /clock while it waits: once is enough
            return
        self._last_clock = t_ns
        if t_ns == 0:
            self._start_pending = True
            self._drain()
        else:
            self._clock.append(t_ns)
            self._drain()

    def sample(self, t_ns: int, wheel: Sequence[float], vehicle: float) -> None:
        """One complete sample at sim time t_ns [ns] (> 0): each axle's wheel speed [rad/s], the vehicle speed
        reference [m/s]; a time not after the latest is ignored, as a repeated /clock is."""
        if t_ns <= self._last_clock:
            return
        self._last_clock = t_ns
        self._pending.append((t_ns, tuple(float(w) for w in wheel), float(vehicle)))
        self._drain()

    @property
    def next_instant_ns(self) -> int:
        """The next control instant after the latest sample or /clock [ns]."""
        return (max(self._last_clock, 0) // self.ctrl_ns + 1) * self.ctrl_ns

    def wheel_speed(self, axle: int, value: float) -> None:
        self._wheel[axle].append(float(value))
        self._drain()

    def vehicle_speed(self, value: float) -> None:
        self._vehicle.append(float(value))
        self._drain()

    def demand(self, value: float) -> None:
        self.demands_received += 1
        self._demands.append(float(value))
        if not self.demand_per_period:
            del self._demands[:-1]
        self._drain()

    @property
    def clock_ns(self) -> int:
        """The latest /clock taken [ns]; -1 before the first."""
        return self._last_clock

    @property
    def start_pending(self) -> bool:
        """/clock 0 came and its initial commands wait for the first demand (`demand_per_period`)."""
        return self._start_pending

    @property
    def waiting(self) -> int:
        """Complete samples not yet worked off (waiting for a demand, or left after an error)."""
        return len(self._pending)

    # --- outputs ----------------------------------------------------------------------------------------------
    def pop_commands(self) -> list[tuple[int, tuple[float, ...]]]:
        """(sim time [ns] of the instant, commands per axle [N·m]) to publish, in order."""
        out, self._out = self._out, []
        return out

    # --- the work ---------------------------------------------------------------------------------------------
    def _drain(self) -> None:
        if self._start_pending and (self.demands_received or not self.demand_per_period):
            self._start_pending = False
            self._emit(0)
        while self._clock and self._vehicle and all(self._wheel):
            self._pending.append((self._clock.popleft(), tuple(q.popleft() for q in self._wheel),
                                  self._vehicle.popleft()))
        while self._pending and self.error is None:
            t_ns, wheel, vehicle = self._pending[0]
            if t_ns % self.ctrl_ns == 0:
                demand = self._demand_for(t_ns)
                if demand is None:
                    return  # wait for the period's demand
                self._control(t_ns, wheel, vehicle, demand)
            self._pending.popleft()
            if (self.every_sample and not self.ahead) or t_ns % self.ctrl_ns == 0:
                self._emit(t_ns)

    def _demand_for(self, t_ns: int) -> float | None:
        if not self.demand_per_period:
            return self._demands[-1] if self._demands else 0.0
        k = t_ns // self.pub_ns - self._demand_base
        if k >= len(self._demands):
            return None
        del self._demands[:k]  # periods before this one are never asked for again
        self._demand_base += k
        return self._demands[0]

    def _control(self, t_ns: int, wheel, vehicle: float, demand: float) -> None:
        m = Measurement(t=t_ns * 1e-9, wheel_speed=wheel, vehicle_speed=vehicle, demand=(demand,) * self.n_axles,
                        last_command=self.held, wheel_radius=self.wheel_radius)
        self.calls += 1
        new, self.error = checked_command(self.controller, m, self.name)
        if self.error is None:
            self.held = new

    def _emit(self, t_ns: int) -> None:
        if self.error is not None:
            return
        if not self.ahead:
            self._out.append((t_ns, self.held))
            return
        for i in range(self.steps):  # every publish period up to the next control instant
            t = t_ns + i * self.pub_ns
            if self.stop_ns and t >= self.stop_ns:
                break
            self._out.append((t, self.held))
