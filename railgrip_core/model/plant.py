"""The stepper of the whole vehicle: it runs the parts together in every physics step, axles on a body
(`vehicle`), the traction drive (`drive`), adhesion along the track (`track`), axle load transfer, the contact
law (`contact`) and the sensors (`sensors`).  A plant is built from its parts in one place, `compose.build_plant`.

Signal flow of one physics step, top to bottom (each part knows nothing of the others):

    demand M_dem,i --drive--> applied M_i --+
    position x, x - position_i --track--> base grip (T0, T01) under axle i
    load transfer: T0_i, T01_i scaled by Q_i / Q, Q_i = Q + c_i sum_j 2 T_j  (solved in the step)
                                            +--> vehicle_step --> v, omega_i, T_i, slip
    x += dt (v + v')/2, angle_i += dt (omega_i + omega_i')/2
    per publish period: exact state --sensors--> measured wheel speeds, speed reference

A change of grip under an axle (it crosses a track segment edge, or its load changes) while the axle adheres
with |T_i| above the new T0_i is an onset at that instant: the spring releases to the new T01_i while the
contact slips beta (|T_i| - T01_i), the exact impulse of the single-axle method.  Edge crossings are located
inside the step (the step is split where the axle reaches the edge), so the onset time does not depend on dt
to first order.  Load transfer is solved in the step (`vehicle.vehicle_step` tests each axle's force against
the limit that the same forces give it), so its onsets keep the method's second order (tests/test_vehicle.py).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .contact import contact_law
from .vehicle import (MIN_LOAD_SHARE, SIMULTANEOUS, Vehicle, VehicleState, VehicleStepResult, load_shares,
                      rest_state)
from .vehicle_samples import EXACT_FIELDS, VehicleSamples
from .timebase import rate_to_period_ns
from . import stick_loop  # the layout of the compiled loop's packed arguments (numba itself loads on first use)



def _shared_with_the_loop(name: str, doc: str) -> property:
    """A Plant attribute whose newest value may be in the compiled loop's work vector (`Plant._pull`): reading
    it copies the vector out first; assigning it marks the vector behind (`Plant._loop_dirty`).  The plant's
    own Python steps change the lists in place and mark the vector behind themselves."""
    private = "_" + name

    def get(self):
        if self._stale:
            self._pull()
        return self.__dict__[private]

    def put(self, value):
        if self._stale:
            self._pull()
        self.__dict__[private] = value
        self._loop_dirty = True

    return property(get, put, doc=doc)


def _exact(times, out_vx, out, slipped) -> tuple[np.ndarray, ...]:
    """The exact outputs in the order of `EXACT_FIELDS` from `advance`'s arrays: times (n,), out_vx (2, n) v and
    x, out (7, n, N) (stick_loop.run_packed's rows), slipped (n, N)."""
    return (times, out_vx[0], out_vx[1], out[0], out[1], out[2], out[3], out[4], slipped, out[5], out[6])


class Plant:
    """The stepper of a vehicle of N >= 1 axles with its parts; `advance` is the loop the batch path, the closed
    loop, the sweep, re-simulation and the node use.  Build one with `compose.build_plant`.

    The contract (what every caller may rely on, and what a change must keep):

    1. **Time.** Sim time is an integer count of physics steps of dt_ns [ns] (`time_ns = step_count * dt_ns`,
       `timebase.rate_to_period_ns`); dt = dt_ns * 1e-9 s.  Nothing else advances it.
    2. **Input.** `advance(demands, steps_per_sample)` takes one row per physics step and one column per axle
       [N·m]: the torque demand held over that step (its mean, for a ramp).  The number of rows must be a
       multiple of `steps_per_sample`; a demand column count other than N is a ValueError.
    3. **Order inside a step**, each part knowing nothing of the others: the drive turns the demand into the
       applied torque (with omega at the start of the step); the track and load transfer give the grip under
       each axle; the contact law (`contact`, `contact.ContactLaw`) takes the step; the kinematics integrate
       x and the wheel angles by the trapezoidal rule.  A step in which an axle reaches a track edge is split
       there and the grip changes at that instant (`contact.regrip`).
    4. **Output.** One `VehicleSamples` row per publish period, taken at the period's end: the exact state, the
       applied torque of the period's last step, the demand, the adhesion force T0_i at that instant, the
       period's mean slip velocity and its slip flag, and the sensors' measurements of the same instant.
    5. **Counters** (`onsets`, `onset_times`, `slip_distance`, `drive_impulse`, `wheel_impulse`,
       `vehicle_impulse`) are totals since the last `reset`; the impulses close the momentum balance to
       round-off.
    6. **Same bits on every path.** The closed form (`contact.stick_step`), the compiled loop
       (`contact.compiled`) and the reference step (`contact.vehicle_step`, forced by `reference_only`) give the
       same bits; `advance` over one block or over many blocks gives the same bits; a run is a pure function
       of (spec, physics rate, initial state, demands, `set_axle_params` calls and their step numbers).
    7. **Changes while running.** `set_axle_params` changes model parameters from the next step on; an axle
       whose |T_i| is above its new limit is set to it.  `reset` returns to the initial state and zeroes the
       counters.
    8. **Cost per call.** `advance` may be called one publish period at a time (the live loop): with the
       compiled loop its arrays are built once per set of constants and kept, and the state is copied between
       them and the attributes only when the other side changed it, so a one-period call costs a few tens of
       µs whatever N is (bench/bench_advance.py).  The attributes (`state`, `position`, `angles`, the counters)
       always read as the newest values; assign them, do not change their lists in place.  Each call returns
       fresh arrays (the samples of one call are views into one block of it).  `advance_period` is
       `advance` of one period, the same bits, with arrays the plant keeps: its samples are overwritten by
       its next call (what the live loop wants: ~9 µs a call instead of ~18, bench/RESULTS.md).
    9. **N = 1** is the same Plant.  The single-axle layout (a scenario, bag or node without a vehicle) is the
       Plant of `compose.single_axle_spec`, with `contact=lewandowski.SingleAxleKernel()` (its compiled loop
       `single_axle_loop`): the arithmetic of `solver.py`, bit for bit the tests' reference `solver.Simulator`;
       the default kernel (the coupled step) agrees with it to round-off (docs/model.md, "The whole vehicle").
    """

    #: run the all-adhering steps through the compiled loop (`stick_loop`) when numba is installed; the same
    #: bits either way (tested), so this only exists for that test and for benchmarks
    use_compiled = True
    #: take every step through the contact law's reference `vehicle_step` (no closed form, no compiled loop):
    #: the tests hold the fast paths against it
    reference_only = False

    state = _shared_with_the_loop("state", "the vehicle's state (VehicleState)")
    position = _shared_with_the_loop("position", "x, track position of the leading axle [m]")
    angles = _shared_with_the_loop("angles", "wheel angles [rad]")
    wheel_impulse = _shared_with_the_loop("wheel_impulse", "impulse on each wheelset from resistance [N·m·s]")
    vehicle_impulse = _shared_with_the_loop("vehicle_impulse", "impulse on the body from resistance [N·s]")
    slip_distance = _shared_with_the_loop("slip_distance", "slip distance per axle since `reset` [m]")
    onsets = _shared_with_the_loop("onsets", "slip onsets per axle since `reset`")
    drive_impulse = _shared_with_the_loop("drive_impulse", "integral of the applied torque, brakes as 0 [N·m·s]")

    def __init__(self, vehicle: Vehicle, physics_rate: float = 10000.0, state: VehicleState | None = None, *,
                 drive=None, track=None, sensors=None, position: float = 0.0, contact=None):
        self._stale = False  # the compiled loop's work vector holds a newer state than the attributes (`_pull`)
        self._work = None
        self.contact = contact_law(contact)  #: the contact law (contact.ContactLaw) of every axle
        vehicle = self.contact.prepare(vehicle)  # a law with its own constants fills the fields it derives
        for axle in vehicle.axles:
            self.contact.check_constants(axle.params.as_dict())
        self.vehicle = vehicle
        self.n_axles = vehicle.n_axles
        self.dt_ns = rate_to_period_ns(physics_rate, "physics_rate")
        self.dt = self.dt_ns * 1e-9
        self.drive_spec = drive
        self.track = track if track is not None and not track.empty else None
        self.sensor_spec = sensors
        self._initial = state or rest_state(self.n_axles)
        self._initial_position = float(position)
        # c_i / Q per axle [1/N], None without load transfer
        self._load_transfer = (tuple(a.load_transfer / a.params.wheel_load for a in vehicle.axles)
                               if any(a.load_transfer != 0.0 for a in vehicle.axles) else None)
        self._set_axle_constants()
        self.reset()

    def _set_axle_constants(self) -> None:
        self._stick_consts = self.contact.stick_constants(self.vehicle, self.dt)
        if self._stale:
            self._pull()  # the state in the old work vector first
        self._work = None  # the compiled loop's arrays, built from them (`_loop_work`)
        self._loop_dirty = True

    def set_axle_params(self, changes: dict[str, float]) -> None:
        """A run-time change of model parameters (a grip change: adhesion_force, sliding_force, ...) on every
        axle's own values, from the next step on; the track's segments scale or replace them as before.  An
        axle whose |T_i| is above its new T0_i is set to the limit, as `solver.Simulator.set_params` does for
        the single axle.  The values are checked by ModelParams (ParameterError naming the field).  `mass` is
        an axle's own, but that of a plant whose one axle carries the whole body (the single-axle layout) is the
        body's too."""
        from dataclasses import replace
        axles = tuple(replace(a, params=a.params.replace(**changes)) for a in self.vehicle.axles)
        body = self.vehicle.body_mass
        if "mass" in changes and self.n_axles == 1 and self.vehicle.axles[0].params.mass == body:
            # one axle carrying the whole body (the single-axle layout, compose.single_axle_spec): its `mass` is
            # the vehicle's, so a change of it moves the body, as solver.Simulator.set_params does
            body = axles[0].params.mass
        self.vehicle = Vehicle(body, axles)
        self._set_axle_constants()
        if self.track is not None:
            for i in range(self.n_axles):
                self._enter(i)
            self._min_edge = min(self._edges)
        self._grips = self._base_grips()
        forces = [math.copysign(min(abs(T), grip[0]), T)
                  for T, grip in zip(self.state.tangential_force, self.current_grips())]
        self.state = VehicleState(self.state.vehicle_speed, self.state.wheel_speed, tuple(forces))

    # --- state ------------------------------------------------------------------------------------------------
    def reset(self, state: VehicleState | None = None) -> None:
        self.state = state or self._initial
        self.position = self._initial_position
        self.angles = [0.0] * self.n_axles
        self.step_count = 0
        self.onsets = [0] * self.n_axles
        self.onset_times: list[list[float]] = [[] for _ in range(self.n_axles)]
        self.slip_distance = [0.0] * self.n_axles
        self.drive_impulse = [0.0] * self.n_axles
        self.wheel_impulse = [0.0] * self.n_axles
        self.vehicle_impulse = 0.0
        self._drive = None
        if self.drive_spec is not None and not self.drive_spec.ideal:
            from .drive import Drive
            self._drive = Drive(self.drive_spec, self.n_axles)
        self._base_grip = [None] * self.n_axles
        self._edges = [math.inf] * self.n_axles
        self._edge_at = [math.inf] * self.n_axles
        if self.track is not None:
            for i in range(self.n_axles):
                self._enter(i)
        self._grips = self._base_grips()  # static load; an axle that starts on a segment has the segment's grip
        self._min_edge = min(self._edges)
        self._flags = [0] * self.n_axles
        self._slip_kernel = None  # the compiled vehicle_step of stick_loop while `advance` uses the compiled loop
        self._kernel_key = self._kernel_pair = None  # `_kernels`
        self._loop_dirty = True  # the compiled loop's work vector is behind the Python state
        self._slip_buffers = None
        self._sensors = None
        if self.sensor_spec is not None and not self.sensor_spec.off:
            from .sensors import Sensors
            self._sensors = Sensors(self.sensor_spec, self.n_axles)

    def __getstate__(self) -> dict:
        # a copy (SimNode._warm_up) or a pickle carries the Python state; the compiled loop's arrays and kernels
        # are rebuilt from it where it runs
        if self._stale:
            self._pull()
        state = dict(self.__dict__)
        state.update(_work=None, _loop_dirty=True, _kernel_key=None, _kernel_pair=None, _slip_kernel=None)
        return state

    @property
    def time_ns(self) -> int:
        return self.step_count * self.dt_ns

    def axle_positions(self) -> list[float]:
        """Track position of every axle [m]."""
        return [self.position - a.position for a in self.vehicle.axles]

    # --- grip under each axle -----------------------------------------------------------------------------
    def _enter(self, i: int, crossed: bool = False) -> None:
        """Look up the track segment under axle i and the next edge ahead of it; `crossed`: x has reached
        axle i's edge, so the axle is at least on it."""
        x_i = self.position - self.vehicle.axles[i].position
        if crossed:
            # x - a_i can round below the edge e that x = e + a_i was computed from (68.1 - 68.0 < 0.1): the
            # axle would stay in the old segment with the same edge ahead, and the step split forever
            x_i = max(x_i, self._edge_at[i])
        t0, t01, _ = self.track.grip(x_i, self.vehicle.axles[i].params)
        self._base_grip[i] = (t0, t01)
        self._edge_at[i] = self.track.next_boundary(x_i)  # as a track position [m]
        self._edges[i] = self._edge_at[i] + self.vehicle.axles[i].position  # as a value of x

    def _base_grips(self) -> list[tuple[float, float]]:
        """(T0_i, T01_i) of the track segment under every axle, at its static load [N]."""
        return [b if b is not None else self.contact.grip(a.params) for b, a in zip(self._base_grip, self.vehicle.axles)]

    def current_grips(self) -> list[tuple[float, float]]:
        """(T0_i, T01_i) under every axle now: track segment and load transfer [N]."""
        shares = load_shares(self._load_transfer, self.state.tangential_force)
        return [tuple(g * q for g in grip) for grip, q in zip(self._grips, shares)]  # every force of the law's grip

    def _regrip(self, slip: list[float], events: list[int], frac: float) -> None:
        """New grip under the axles (an axle entered a segment): an adhering axle above its new T0 slips to
        the new T01 at once."""
        self._grips = self._base_grips()
        forces = list(self.state.tangential_force)
        grips = self.current_grips()
        changed = False
        for i, grip in enumerate(grips):
            force, jump, onset = self.contact.regrip(forces[i], grip, self.vehicle.axles[i].params.creep_beta)
            if onset:
                slip[i] += jump
                forces[i] = force
                events[i] += 1
                self._flags[i] = 1
                self.onset_times[i].append((self.step_count + frac) * self.dt)
                changed = True
        if changed:
            self.state = VehicleState(self.state.vehicle_speed, self.state.wheel_speed, tuple(forces))

    # --- one physics step ---------------------------------------------------------------------------------
    def _fast_stick(self, torques) -> bool:
        """The whole step in closed form when every axle adheres and every wheel and the body keep moving
        forward; False (nothing changed) otherwise (`stick_step`: the same bits as `vehicle_step`, tested)."""
        v = self.state.vehicle_speed
        done = self.contact.stick_step(self._stick_consts, self.state, torques, self._grips, self._load_transfer)
        if done is None:
            return False
        v_end, speeds, forces, impulses, body_impulse = done
        ws = self.state.wheel_speed
        half_dt = 0.5 * self.dt
        self.state = VehicleState(v_end, speeds, forces)
        for i in range(self.n_axles):
            self.wheel_impulse[i] += impulses[i]
            self.angles[i] += half_dt * (ws[i] + speeds[i])
        self.vehicle_impulse += body_impulse
        self.position += half_dt * (v + v_end)
        return True

    def _substep(self, torques, dt: float, slip: list[float], events: list[int], frac0: float) -> None:
        """Advance by dt under the given torques: vehicle step, kinematics, counters."""
        if dt == self.dt and not self.reference_only and self._fast_stick(torques):
            return
        self._general(torques, dt, slip, events, frac0)

    def _general(self, torques, dt: float, slip: list[float], events: list[int], frac0: float) -> None:
        """The reference step (`vehicle.vehicle_step`) with the kinematics and counters."""
        old = self.state
        done = self._compiled_slip(old, torques, dt) if self._slip_kernel is not None else None
        new, res = done or self.contact.vehicle_step(self.vehicle, old, torques, self._grips, dt, self._load_transfer)
        self.state = new
        for i in range(self.n_axles):
            if res.slipping is not None:  # a law with its own slip flag (polach): slip_distance is its w dt
                slip[i] += res.slip_distance[i]
                self._flags[i] |= res.slipping[i]
            elif res.slip_distance[i] != 0.0:
                slip[i] += res.slip_distance[i]
                self._flags[i] = 1
            if res.events[i]:
                events[i] += res.events[i]
                self.onset_times[i].append((self.step_count + frac0 + res.first_event_fraction[i] * dt / self.dt)
                                           * self.dt)
            self.wheel_impulse[i] += res.wheel_impulse[i]
            self.angles[i] += 0.5 * dt * (old.wheel_speed[i] + new.wheel_speed[i])
        self.vehicle_impulse += res.vehicle_impulse
        self.position += 0.5 * dt * (old.vehicle_speed + new.vehicle_speed)

    def _compiled_slip(self, state: VehicleState, torques, dt: float):
        """`vehicle_step` through the compiled `stick_loop.slip_step` (same bits), or None when the step leaves
        its case (a wheel or the body stopping, a Coulomb slide) and `vehicle_step` must take it."""
        b = self._slip_buffers
        if b is None:
            n = self.n_axles
            axc = np.array(self.vehicle.axle_constants, dtype=float).T.copy()  # (N, 5): beta, r, J, alpha, M_opr
            a, bb, c = self.vehicle.resistance_coefficients
            b = self._slip_buffers = {
                "axc": axc, "body": np.array([self.vehicle.body_mass, a, bb, c]), "grips": None,
                "c_q": np.array(self._load_transfer if self._load_transfer is not None else [0.0] * n),
                "out": [np.empty(n) for _ in range(6)], "scalars": np.empty(2)}
        if b["grips"] is not self._grips:
            b["grips"] = self._grips
            b["t0s"] = np.array([g[0] for g in self._grips])
            b["t01s"] = np.array([g[1] for g in self._grips])
        ws, Ts, slip, wimp, events, first = b["out"]
        out = b["scalars"]
        if not self._slip_kernel(b["axc"], b["body"], state.vehicle_speed, np.array(state.wheel_speed),
                                 np.array(state.tangential_force), np.array(torques, dtype=float), b["t0s"],
                                 b["t01s"], b["c_q"], self._load_transfer is not None, MIN_LOAD_SHARE,
                                 SIMULTANEOUS, dt, ws, Ts, slip, wimp, events, first, out):
            return None
        v_end, body_impulse = out.tolist()
        return (VehicleState(v_end, tuple(ws.tolist()), tuple(Ts.tolist())),
                VehicleStepResult(tuple(slip.tolist()), tuple(wimp.tolist()), body_impulse,
                                  tuple(int(e) for e in events.tolist()), tuple(first.tolist())))

    def _track_step(self, torques: Sequence[float], slip: list[float], events: list[int]) -> None:
        """A step in which an axle may reach a track segment edge: split where the first one does."""
        dt = self.dt
        done = 0.0  # fraction of the step taken
        while True:
            saved = (self.state, self.position, list(self.angles), list(self.wheel_impulse), self.vehicle_impulse,
                     list(slip), list(events), [list(x) for x in self.onset_times], list(self._flags))
            rest = (1.0 - done) * dt
            x0 = self.position
            self._substep(torques, rest, slip, events, done)
            crossing = [i for i in range(self.n_axles) if self.position >= self._edges[i]]
            if not crossing:
                return
            # Split the step where the first axle reaches its edge: secant on x(tau), from the start again.
            edge = min(self._edges[i] for i in crossing)
            frac = 1.0
            x_end = self.position
            for _ in range(3):
                frac = frac * (edge - x0) / (x_end - x0) if x_end > x0 else 0.0
                self._restore(saved, slip, events)
                self._substep(torques, frac * rest, slip, events, done)
                x_end = self.position
            # Round-off can leave x a hair short of the edge: the axle is on the edge, so in the new segment.
            self.position = max(self.position, edge)
            done += frac * (1.0 - done)
            for i in range(self.n_axles):
                if self._edges[i] <= self.position:
                    self._enter(i, crossed=True)
            self._min_edge = min(self._edges)
            self._regrip(slip, events, done)
            if done >= 1.0 - 1e-12:
                return

    def _restore(self, saved, slip, events) -> None:
        (self.state, self.position, angles, wheel_imp, self.vehicle_impulse, slip0, events0, onsets, flags) = saved
        self.angles, self.wheel_impulse, self._flags = list(angles), list(wheel_imp), list(flags)
        slip[:] = slip0
        events[:] = events0
        self.onset_times = [list(x) for x in onsets]

    # --- the loop -------------------------------------------------------------------------------------------
    def _compiled_loop(self):
        """The contact law's compiled (loop, slipping step) (`stick_loop.run_sticking`, `slip_step`), or None:
        numba missing or switched off, `use_compiled` off, or `reference_only`."""
        if self.reference_only or not self.use_compiled:
            return None
        return self.contact.compiled()

    def _kernels(self):
        """`_compiled_loop()`, asked once per setting of `use_compiled` and `reference_only` (the law's answer
        does not change within a process; asking costs a few µs per call)."""
        key = (self.use_compiled, self.reference_only)
        if self._kernel_key != key:
            self._kernel_key, self._kernel_pair = key, self._compiled_loop()
        return self._kernel_pair

    def _loop_work(self, kernels):
        """The compiled loop's persistent arrays (see stick_loop: the state vector and `work_layout`), built
        once per set of constants and kept between calls: a live loop advances one period per call, and what
        a call builds costs more than its ten steps.  Between compiled runs the state lives in the work vector
        `f`; `_run_loop` copies it in only when Python changed it (`_loop_dirty`, set by the attributes'
        setters and the Python steps), and the attributes copy it out when they are read (`_pull`)."""
        w = self._work
        if w is not None and w["kernels"] is kernels:
            if w["drive_obj"] is not self._drive:  # reset made a new Drive
                w["drive"][:] = self._drive.step_constants(self.dt) if self._drive is not None else 0.0
                w["drive_obj"] = self._drive
            return w
        if self._stale:
            self._pull()
        n = self.n_axles
        axles, body = self._stick_consts
        layout = stick_loop.work_layout(n)
        f = np.zeros(layout["size"][1])
        views = {name: f[a:a + length] for name, (a, length) in layout.items() if name != "size"}
        drive = self._drive
        w = self._work = {
            "kernels": kernels, "packed": stick_loop.packed(kernels[0]), "layout": layout, "f": f, "views": views,
            "acc": views["acc"].reshape((3, n)), "totals": views["totals"].reshape((2, n)),
            "ints": np.zeros(stick_loop.I_SIZE, dtype=np.int64), "scal": np.zeros(stick_loop.S_SIZE),
            "axc": np.array(self.vehicle.axle_constants, dtype=float).T.copy(), "axles": np.array(axles, dtype=float),
            "body": np.array(body, dtype=float),
            "transfer": np.array(self._load_transfer if self._load_transfer is not None else [0.0] * n),
            "drive": np.array(drive.step_constants(self.dt) if drive is not None else np.zeros(6)),
            "drive_obj": drive, "no_angles": np.empty((1, n)), "onset_buf": np.empty((64 * n, 2)),
            "grips": None}
        return w

    def _push(self, w) -> None:
        """Copy the plant's Python state into the work vector (the attributes are current: not `_stale`)."""
        d = self.__dict__
        v, ws, Ts = d["_state"]
        drive = self._drive
        grips = w["grips"] = self._grips
        w["f"][:] = [v, d["_position"], d["_vehicle_impulse"], *ws, *Ts, *d["_angles"], *d["_wheel_impulse"],
                     *(drive.torque if drive is not None else [0.0] * self.n_axles), *([0.0] * 3 * self.n_axles),
                     *d["_slip_distance"], *d["_onsets"], *(g[0] for g in grips), *(g[1] for g in grips),
                     *d["_drive_impulse"]]
        self._loop_dirty = False

    def _pull(self) -> None:
        """Copy the work vector into the plant's Python state (after compiled runs; see `_shared_with_the_loop`)."""
        self._stale = False
        n = self.n_axles
        vals = self._work["f"].tolist()
        d = self.__dict__
        d["_state"] = VehicleState(vals[0], tuple(vals[3:3 + n]), tuple(vals[3 + n:3 + 2 * n]))
        d["_position"], d["_vehicle_impulse"] = vals[1], vals[2]
        d["_angles"] = vals[3 + 2 * n:3 + 3 * n]
        d["_wheel_impulse"] = vals[3 + 3 * n:3 + 4 * n]
        o = 3 + 4 * n
        if self._drive is not None:
            self._drive.torque = vals[o:o + n]
        d["_slip_distance"][:] = vals[o + 4 * n:o + 5 * n]  # in place, as the Python path keeps them
        d["_onsets"][:] = [int(e) for e in vals[o + 5 * n:o + 6 * n]]
        d["_drive_impulse"] = vals[o + 8 * n:o + 9 * n]

    def _period_so_far(self, w) -> tuple[list[float], list[int], list[int]]:
        """The period's (slip distance, onsets, flags) so far, from the work vector."""
        acc = w["acc"].tolist()
        return acc[0], [int(e) for e in acc[1]], [int(e) for e in acc[2]]

    def _run_loop(self, w, call, k0: int, k1: int, sample: bool, countdown: int, k_out: int, slip: list[float],
                  events: list[int]) -> tuple[int, int, int, bool]:
        """Steps k0.. < k1 through the compiled loop, the plant's state, the period's slip and events so far
        (`slip`, `events`, flags) and the run's counters synchronised around it; returns (the first step not
        taken (its drive already stepped, its torque in call["applied"]), countdown, k_out, whether the loop
        added the call's drive impulse).  `call`: this `advance`'s arrays (`advance`)."""
        fresh = call["fresh"]
        if self._loop_dirty or w["grips"] is not self._grips:
            self._push(w)  # Python changed the state (or the grips) since the last copy out
        if not fresh:  # the period so far was (partly) stepped in Python
            w["acc"][0], w["acc"][1], w["acc"][2] = slip, events, self._flags
        ints, scal = w["ints"], w["scal"]
        # the slots stick_loop.I_* and S_*, in their order
        ints[:] = (call["transfer"], call["record"], sample, call["per"], countdown, k_out, k0, k1,
                   self.step_count - k0, fresh, call["first"], self.dt_ns)
        scal[:] = (MIN_LOAD_SHARE, self._min_edge, SIMULTANEOUS, call["period"], self.dt)
        applied, out, out_vx, flags = call["applied"], call["out"], call["out_vx"], call["flags"]
        packed = w["packed"]
        if packed is not None:
            k, countdown, k_out, n_onsets, impulse = packed(
                w["axles"], w["body"], w["axc"], w["drive"], w["transfer"], w["f"], ints, scal, call["demands"],
                applied, call["step_angle"], out, out_vx, flags, w["onset_buf"], call["times"])
        else:  # another law's loop, with run_sticking's arguments
            views = w["views"]
            if fresh:
                w["acc"][:] = 0.0
            k, countdown, k_out, n_onsets = w["kernels"][0](
                w["axles"], w["body"], views["sv"], call["demands"], applied, w["drive"], views["drive_torque"],
                views["t0s"], w["transfer"], call["transfer"], MIN_LOAD_SHARE, self._min_edge, call["step_angle"],
                call["record"], out[0], out[2], out[1], out[5], out[3], out[4], out_vx[0], out_vx[1], sample,
                call["per"], countdown, k_out, k0, k1, True, w["axc"], views["t01s"], SIMULTANEOUS, call["period"],
                self.step_count - k0, w["acc"], w["totals"], flags, w["onset_buf"], 0)
            impulse = False
        call["fresh"] = False
        self._stale = True
        if k < len(call["demands"]) or not sample:  # Python goes on in this period
            slip[:], events[:], self._flags = self._period_so_far(w)
        for axle, t in w["onset_buf"][:n_onsets].tolist():
            self.onset_times[int(axle)].append(t)
        return k, countdown, k_out, impulse

    def advance_period(self, demands) -> VehicleSamples:
        """`advance(demands, len(demands))`, the same bits: one publish period of len(demands) physics steps
        (demands: (n_steps, N) [N·m]), for a loop that calls once per period (the live node).  A period the
        compiled loop takes whole runs through it with arrays the plant keeps between calls (the samples, the
        applied torques, the loop's slots), so a call is little more than the compiled loop's own; a period in
        which Python must take a step (a stop, a Coulomb slide, a track edge), or a plant without the compiled
        loop, goes through `advance`: the compiled run is undone first (its work vector restored) and the
        period taken again from the same state.  The samples returned are overwritten by the next call."""
        demands = np.asarray(demands, dtype=float)
        if demands.ndim == 1:
            demands = demands[:, None]
        kernels = self._kernels()
        if kernels is None or self._loop_dirty:  # no compiled loop, or Python changed the state since
            return self.advance(demands, len(demands))
        w = self._loop_work(kernels)
        packed = w["packed"]
        if packed is None or w["grips"] is not self._grips:
            return self.advance(demands, len(demands))
        p = self._period_work(w, demands.shape)
        f, saved, ints, scal = w["f"], p["saved"], p["ints"], p["scal"]
        first = self.step_count
        ints[stick_loop.I_STEP_BASE] = ints[stick_loop.I_FIRST_STEP] = first
        scal[stick_loop.S_MIN_EDGE] = self._min_edge
        np.copyto(p["applied"], demands)  # the compiled loop writes the drive's output over it
        np.copyto(saved, f)
        p["flags"].fill(0)  # the loop only sets an axle's flag (`advance`'s are zeros)
        out, out_vx, times = p["out"], p["out_vx"], p["times"]
        k, _, _, n_onsets, _ = packed(w["axles"], w["body"], w["axc"], w["drive"], w["transfer"], f, ints, scal,
                                      demands, p["applied"], p["step_angle"], out, out_vx, p["flags"],
                                      w["onset_buf"], times)
        if k < len(demands):  # Python takes a step of this period: the whole period through `advance`
            np.copyto(f, saved)
            return self.advance(demands, len(demands))
        self.step_count = first + len(demands)
        self._stale = True
        if n_onsets:
            for axle, t in w["onset_buf"][:n_onsets].tolist():
                self.onset_times[int(axle)].append(t)
        sensors = self._sensors
        if sensors is None:
            return p["samples"]
        tooth = p["tooth"]
        readings = sensors.measure_block(((first + p["steps"]) * self.dt_ns) * 1e-9 if tooth else None,
                                         p["step_angle"] if tooth else None, times * 1e-9, out[0], out_vx[0],
                                         p["by_name"])
        if p["readings"] is None:  # the first call: arrays of their own for the readings, kept
            p["readings"] = tuple(np.array(reading) for reading in readings)
            p["samples"] = VehicleSamples.of(type(readings)(*p["readings"]), p["exact"])
        else:
            for kept, reading in zip(p["readings"], readings):
                kept[...] = reading
        return p["samples"]

    def _period_work(self, w, shape: tuple[int, int]) -> dict:
        """`advance_period`'s arrays for demands of `shape` (n_steps, N), kept with the compiled loop's (`w`)."""
        p = w.get("period")
        if p is not None and p["shape"] == shape:
            return p
        n, N = shape
        if N != self.n_axles:
            raise ValueError(f"demands have {N} columns; the vehicle has {self.n_axles} axles")
        if n <= 0:
            raise ValueError(f"a period must have at least one step, got {n}")
        tooth = self._sensors is not None and bool(self._sensors.wheels)
        out = np.empty((7, 1, N))  # as `advance` lays them out (stick_loop.run_packed)
        out_vx = np.empty((2, 1))
        flags = np.zeros((1, N), dtype=np.uint8)
        times = np.empty(1, dtype=np.int64)
        exact = _exact(times, out_vx, out, flags)
        # the slots stick_loop.I_* and S_*, in their order, as `_run_loop` fills them for a fresh call of one
        # period; `advance_period` sets the step (I_STEP_BASE, I_FIRST_STEP) and the next edge (S_MIN_EDGE)
        ints = np.array((self._load_transfer is not None, tooth, True, n, n, 0, 0, n, 0, True, 0, self.dt_ns),
                        dtype=np.int64)
        scal = np.array((MIN_LOAD_SHARE, self._min_edge, SIMULTANEOUS, n * self.dt, self.dt))
        p = w["period"] = {
            "shape": shape, "tooth": tooth, "out": out, "out_vx": out_vx, "flags": flags, "times": times,
            "exact": exact, "ints": ints, "scal": scal, "applied": np.empty((n, N)), "saved": np.empty_like(w["f"]),
            "step_angle": np.empty((n, N)) if tooth else w["no_angles"], "steps": np.arange(1, n + 1),
            "by_name": dict(zip(EXACT_FIELDS, exact))}
        # the samples, returned by every call: without sensors the readings are the exact arrays themselves
        # (`VehicleSamples.of`), with them arrays of their own that each call fills (made by the first)
        p["readings"] = None
        p["samples"] = VehicleSamples.of(None, exact) if self._sensors is None else None
        return p

    def advance(self, demands, steps_per_sample: int) -> VehicleSamples:
        """Run len(demands) physics steps (demands: (n_steps, N) axle torque demand per step [N·m]), sampling
        every `steps_per_sample` steps; the number of steps must be a multiple of it."""
        demands = np.asarray(demands, dtype=float)
        if demands.ndim == 1:
            demands = demands[:, None]
        n, N = demands.shape
        if N != self.n_axles:
            raise ValueError(f"demands have {N} columns; the vehicle has {self.n_axles} axles")
        if steps_per_sample <= 0 or n % steps_per_sample:
            raise ValueError(f"`steps_per_sample` must divide the number of steps ({n}), got {steps_per_sample}")
        ns = n // steps_per_sample
        # the per-axle outputs in one block, each a C-contiguous (ns, N) view: wheel speed, wheel angle,
        # tangential force, adhesion force, slip velocity, applied torque, demand (stick_loop.run_packed)
        out = np.empty((7, ns, N))
        out_vx = np.empty((2, ns))  # v, x
        out_v, out_x = out_vx[0], out_vx[1]
        slipped = np.zeros((ns, N), dtype=np.uint8)
        times = np.empty(ns, dtype=np.int64)
        sensors = self._sensors
        tooth = sensors is not None and bool(sensors.wheels)
        if tooth:
            step_t = ((self.step_count + np.arange(1, n + 1)) * self.dt_ns) * 1e-9  # as the sample times
            step_angle = np.empty((n, N))
        period = steps_per_sample * self.dt
        slip = [0.0] * N
        events = [0] * N
        drive, track = self._drive, self.track is not None
        dt = self.dt
        first = self.step_count
        k_out = 0
        countdown = steps_per_sample
        kernels = self._kernels()
        loop = None
        impulse_done = filled = False
        if kernels is not None:
            loop, self._slip_kernel = kernels
            w = self._loop_work(kernels)
            applied = demands.copy()  # the compiled loop writes the drive's output over it
            call = {"demands": demands, "applied": applied, "out": out, "out_vx": out_vx, "flags": slipped,
                    "times": times, "step_angle": step_angle if tooth else w["no_angles"], "fresh": True,
                    "transfer": self._load_transfer is not None, "record": tooth, "per": steps_per_sample,
                    "first": first, "period": period}
            filled = w["packed"] is not None  # it writes the sample times and demand rows
        else:
            if self._stale:
                self._pull()  # the drive's torque too
            self._loop_dirty = True  # Python steps the lists in place: copy them in before a compiled run
            demand_rows = demands.tolist()  # the pure-Python path steps row by row
            applied_rows = demand_rows if drive is None else []
        k = 0
        while k < n:
            in_python = True
            if loop is not None:
                # From the start of a period the compiled loop runs on and samples every period it completes;
                # in a period in which Python took a step it stops at the period's end and Python samples.
                clean = countdown == steps_per_sample
                j, countdown, k_out, impulse_done = self._run_loop(w, call, k, n if clean else k + countdown, clean,
                                                                   countdown, k_out, slip, events)
                self.step_count += j - k
                k = j
                in_python = k < n and countdown > 0
            if in_python:  # step k in Python: a stop, a Coulomb slide, a track edge (or no compiled loop)
                if loop is not None:
                    row = applied[k].tolist()  # the compiled loop stepped the drive already
                else:
                    row = demand_rows[k]
                    if drive is not None:
                        row = drive.step(row, self.state.wheel_speed, dt)
                        applied_rows.append(row)
                # An axle can reach a segment edge in this step only if x + dt * (2 v + 1 m/s) passes it.
                if track and self.position + dt * (2.0 * abs(self.state.vehicle_speed) + 1.0) >= self._min_edge:
                    self._track_step(row, slip, events)
                elif loop is not None or self.reference_only or not self._fast_stick(row):  # the compiled loop found it is no stick step
                    self._general(row, dt, slip, events, 0.0)
                if tooth:
                    step_angle[k] = self.angles
                if loop is not None:
                    self._loop_dirty = True
                self.step_count += 1
                countdown -= 1
                k += 1
            if countdown == 0:
                row = applied[k - 1] if loop is not None else applied_rows[k - 1]
                st = self.state
                out[0, k_out] = st.wheel_speed
                out[2, k_out] = st.tangential_force
                out[1, k_out] = self.angles
                out[5, k_out] = row
                out[3, k_out] = [g[0] for g in self.current_grips()]
                out[4, k_out] = [x / period for x in slip]
                slipped[k_out] = self._flags
                out_v[k_out] = st.vehicle_speed
                out_x[k_out] = self.position
                for i in range(N):
                    self.slip_distance[i] += slip[i]
                    self.onsets[i] += events[i]
                self._loop_dirty = True  # the totals changed in place
                slip = [0.0] * N
                events = [0] * N
                self._flags = [0] * N
                countdown = steps_per_sample
                k_out += 1
        if loop is None:
            applied = np.asarray(applied_rows, dtype=float).reshape(n, N)
        if not impulse_done:  # (the compiled loop adds it when it takes the call's last step)
            # one reduction for all axles: each row of the transposed copy is summed as the column alone would be
            # (numpy's pairwise sum over a contiguous row), so the same bits as a sum per axle
            positive = np.ascontiguousarray(np.maximum(applied, 0.0).T).sum(axis=1).tolist()
            for i in range(N):
                self.drive_impulse[i] += dt * positive[i]
            self._loop_dirty = True  # changed in place: the work vector of a loop that does not add it is behind
        if not filled:
            out[6] = demands[steps_per_sample - 1::steps_per_sample]
            times[:] = (first + steps_per_sample * np.arange(1, ns + 1, dtype=np.int64)) * self.dt_ns
        exact = _exact(times, out_vx, out, slipped)
        readings = None  # no sensor model: the exact values
        if sensors is not None:
            readings = sensors.measure_block(step_t if tooth else None, step_angle if tooth else None, times * 1e-9,
                                             out[0], out_v, dict(zip(EXACT_FIELDS, exact)))
        return VehicleSamples.of(readings, exact)
