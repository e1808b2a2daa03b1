"""Measured signals: what a controller on a real vehicle sees instead of the exact state.

Two sensors, both optional (scenario key `sensors: {pulses_per_rev: 100, speed_noise: 0.01, bias: 0.0,
seed: 1}`); with none of them (`SensorSpec.off`) the measured signals are the exact values, bit for bit.

**Wheel speed: a tooth wheel read by edge timing.**  A Hall sensor on a tooth wheel gives 60-300 pulses per
revolution (anchors: railway practice).  There are two ways to turn pulses into a speed:

* *pulse counting* over each sample: omega = (pulses in the window) * pitch / T.  Its resolution is one pulse
  per window.  With a 1.25 m wheel and 100 pulses one pulse is 39 mm of rolling; at 10 km/h that is 71 pulses
  per second, so a 10 ms window holds 0 or 1 pulse and the reading jumps between 0 and 3.9 m/s (14 km/h).
  Useless for slip control at low speed, where it matters most.
* *edge timing*: the time between the last two edges, omega = pitch / (t_k - t_{k-1}).  This is the exact mean
  speed over the last pulse interval (14 ms at 10 km/h in the example): no amplitude quantisation, only a
  delay of about half a pulse interval plus the time since the last edge.

railgrip uses edge timing, as traction control units do.  Edges sit at the wheel angles k * 2*pi/ppr
(k integer); the first edge seen is the first one the wheel reaches after the start, so the first reading
comes at the second edge.  Between the ends of a physics step the wheel angle
is interpolated linearly (the solver gives the angle at step ends; the edge time error is at most
|omega'| dt^2 / (8 omega), second order in dt).  Edge times are not rounded to a timer tick: a 1 MHz timer
would add about 1e-6 s / 14 ms = 7e-5 relative at 10 km/h, far below the other effects.

*Standstill.*  When no new edge comes, the last interval would hold its reading forever.  A real unit knows
better: if the next edge is overdue, the wheel turns slower than one pitch per elapsed time.  So the reading is
min(pitch / (t_k - t_{k-1}), pitch / (t_sample - t_k)), which decays like 1/t to 0 when the wheel stops, and
exactly 0 once no edge came for `timeout` seconds (the unit's standstill detection) and before two edges
have passed.  The wheel angle must not decrease (omega >= 0); if it does, a single-channel sensor cannot tell
the direction: railgrip gives no edges until the wheel is past its greatest angle so far (documented, not
measured behaviour of a particular sensor).

**Vehicle speed reference: radar or a non-driven axle.**  v_meas = v * (1 + bias + speed_noise * xi), xi a
standard normal draw per sample from numpy's PCG64 generator seeded with `seed`: identical seeds give identical
readings, whatever the block sizes (one draw per sample, in order).  A 24 GHz Doppler radar is accurate to
about 1 % of the speed (anchors), hence `speed_noise: 0.01` as the example.

References: anchors.md, "Sensors" (60-300 pulses per revolution, 39 mm / 71 Hz, radar ~1 %);
numpy.random.Generator with PCG64 (O'Neill 2014, "PCG: a family of simple fast space-efficient statistically
good algorithms for random number generation").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from ..errors import ParameterError, ScenarioError
from .parsing import as_float, checked_mapping
from . import tooth_loop
from .tooth_loop import compiled as compiled_block

DEFAULT_TIMEOUT = 1.0  # [s] no edge for this long: the wheel reads 0 (0.063 rad/s at 100 pulses)


@dataclass(frozen=True)
class SensorSpec:
    """The measured signals of a vehicle.

    Parameters
    ----------
    pulses_per_rev : int
        teeth of the wheel-speed sensor's tooth wheel [-]; 0 = the wheel speed is measured exactly.
    speed_noise : float
        1-sigma noise of the vehicle speed reference, relative to the speed [-].
    bias : float
        systematic error of the speed reference, relative to the speed [-] (> -1).
    seed : int
        seed of the speed reference's noise (PCG64) [-].
    timeout : float
        no edge for this long and the wheel speed reads 0 [s] (> 0; inf = never).
    """

    pulses_per_rev: int = 0
    speed_noise: float = 0.0
    bias: float = 0.0
    seed: int = 0
    timeout: float = DEFAULT_TIMEOUT

    def __post_init__(self) -> None:
        for name in ("pulses_per_rev", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ParameterError(f"sensors.{name}", value, "must be a whole number >= 0")
        for name in ("speed_noise", "bias", "timeout"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
                raise ParameterError(f"sensors.{name}", value, "must be a number")
        if not (math.isfinite(self.speed_noise) and self.speed_noise >= 0.0):
            raise ParameterError("sensors.speed_noise", self.speed_noise, "must be finite and >= 0 (relative 1-sigma)")
        if not (math.isfinite(self.bias) and self.bias > -1.0):
            raise ParameterError("sensors.bias", self.bias, "must be finite and > -1 (relative)")
        if not self.timeout > 0.0:
            raise ParameterError("sensors.timeout", self.timeout, "must be > 0 [s] (inf: never)")

    @property
    def off(self) -> bool:
        """No sensor model at all: the measured signals are the exact ones, bit for bit."""
        return self.pulses_per_rev == 0 and self.speed_noise == 0.0 and self.bias == 0.0

    def as_dict(self) -> dict[str, float | int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_mapping(cls, doc: Any, source: str) -> "SensorSpec":
        """The scenario key `sensors:`; None is `off`.  Unknown keys and bad values: ScenarioError naming
        `sensors.<field>`."""
        if doc is None:
            return cls()
        checked_mapping(doc, "sensors", FIELDS, source)
        values: dict[str, Any] = {}
        try:
            for key, raw in doc.items():
                value = as_float(f"sensors.{key}", raw)
                if key in ("pulses_per_rev", "seed"):
                    if not value.is_integer():
                        raise ParameterError(f"sensors.{key}", raw, "must be a whole number >= 0")
                    value = int(value)
                values[key] = value
            return cls(**values)
        except ParameterError as err:
            raise ScenarioError(source, err.field, f"{err.reason}, got {err.value!r}") from None


FIELDS: tuple[str, ...] = tuple(f.name for f in fields(SensorSpec))


class ToothWheel:
    """Wheel speed from a tooth wheel by edge timing, block by block (module docstring).

    State carried across blocks: time and greatest angle at the end of the last block, the index of the last
    edge passed, the times of the last two edges and nothing else, so the readings do not depend on how the
    run is cut into blocks.
    """

    def __init__(self, pulses_per_rev: int, timeout: float = DEFAULT_TIMEOUT,
                 initial_time: float = 0.0, initial_angle: float = 0.0):
        if isinstance(pulses_per_rev, bool) or not isinstance(pulses_per_rev, (int, np.integer)) or pulses_per_rev < 1:
            raise ParameterError("pulses_per_rev", pulses_per_rev, "must be a whole number >= 1")
        if not timeout > 0.0:
            raise ParameterError("timeout", timeout, "must be > 0 [s]")
        self.pitch = 2.0 * math.pi / int(pulses_per_rev)  #: angle between edges [rad]
        self.timeout = float(timeout)
        self._initial = (float(initial_time), float(initial_angle))
        self.reset()

    def reset(self) -> None:
        """Back to the start: no edges seen, the wheel at its initial time and angle."""
        self._t, self._angle = self._initial  # end of the last block [s], greatest angle so far [rad]
        self._k = self._last_edge_index(self._angle)  # edges up to k*pitch are behind the wheel
        self._edges = np.empty(0)  # times of the last (up to) two edges [s]

    def _last_edge_index(self, angle: float) -> int:
        """Largest k with k*pitch <= angle, in the same float arithmetic as the edge angles below."""
        k = math.floor(angle / self.pitch)
        while (k + 1) * self.pitch <= angle:
            k += 1
        while k * self.pitch > angle:
            k -= 1
        return k

    def measure_block(self, step_t: np.ndarray, step_angle: np.ndarray, sample_t: np.ndarray) -> np.ndarray:
        """Wheel speed readings [rad/s] at the sample times of one block.

        Parameters
        ----------
        step_t : array (n_steps,)
            end time of every physics step of the block [s], increasing, after the previous block's end.
        step_angle : array (n_steps,)
            wheel angle at those times [rad], non-decreasing (flat while the wheel stands).
        sample_t : array (n_samples,)
            sample times [s], non-decreasing, none after step_t[-1].

        Returns
        -------
        array (n_samples,)
            pitch / (last edge interval), capped by pitch / (time since the last edge); 0 before two edges
            and after `timeout` without an edge.
        """
        step_t = np.asarray(step_t, dtype=float)
        step_angle = np.asarray(step_angle, dtype=float)
        sample_t = np.asarray(sample_t, dtype=float)
        if step_t.shape != step_angle.shape or step_t.ndim != 1:
            raise ValueError(f"`step_t` and `step_angle` must be 1-d of one length, got {step_t.shape} and {step_angle.shape}")
        if len(sample_t) and (not len(step_t) or sample_t[-1] > step_t[-1]):
            raise ValueError("`sample_t` must not pass the block's last step time")
        kernel = compiled_block() if self.use_compiled else None
        if kernel is not None:
            readings = np.empty(len(sample_t))
            self.compiled_block(kernel, step_t, step_angle, sample_t, readings)
            return readings
        if len(step_t):
            self._edges = np.concatenate((self._edges, self._new_edges(step_t, step_angle)))
        readings = self._read(self._edges, sample_t)
        self._edges = self._edges[-2:]
        return readings

    #: take blocks through the compiled loop when numba is installed (same bits, tested; off for that test)
    use_compiled = True

    def compiled_block(self, kernel, step_t: np.ndarray, step_angle: np.ndarray, sample_t: np.ndarray,
                       out: np.ndarray) -> None:
        """`measure_block` through `kernel` (railgrip_core.model.tooth_loop: the same arithmetic in one compiled loop),
        the readings written to `out`; the arguments as `measure_block` checks them."""
        kept = np.empty(2)
        self._t, self._angle, self._k, n_kept = kernel(self.pitch, self.timeout, self._t, self._angle, self._k,
                                                       self._edges, step_t, step_angle, sample_t, out, kept)
        self._edges = kept[:n_kept]

    def _new_edges(self, step_t: np.ndarray, step_angle: np.ndarray) -> np.ndarray:
        t = np.concatenate(([self._t], step_t))
        angle = np.concatenate(([self._angle], step_angle))
        if not (angle[1:] >= angle[:-1]).all():  # a backward rotation (rare): no edges until past the maximum
            angle = np.maximum.accumulate(angle)  # (the check is ~40x cheaper than the accumulate)
        k_end = self._last_edge_index(float(angle[-1]))
        edge_angle = np.arange(self._k + 1, k_end + 1) * self.pitch
        # first step end at or past each edge: angle[j-1] < edge <= angle[j], so the step has moved (no 0/0)
        j = np.searchsorted(angle, edge_angle, side="left")
        a0, a1, t0, t1 = angle[j - 1], angle[j], t[j - 1], t[j]
        edge_t = t0 + (edge_angle - a0) * (t1 - t0) / (a1 - a0)
        self._t, self._angle, self._k = float(t[-1]), float(angle[-1]), k_end
        return edge_t

    def _read(self, edges: np.ndarray, sample_t: np.ndarray) -> np.ndarray:
        out = np.zeros(len(sample_t))
        last = np.searchsorted(edges, sample_t, side="right") - 1  # last edge at or before each sample
        ok = last >= 1
        if not ok.any():
            return out
        i = last[ok]
        interval_speed = self.pitch / (edges[i] - edges[i - 1])
        since = sample_t[ok] - edges[i]
        with np.errstate(divide="ignore"):
            overdue_cap = np.where(since > 0.0, self.pitch / since, np.inf)
        reading = np.minimum(interval_speed, overdue_cap)
        out[ok] = np.where(since > self.timeout, 0.0, reading)
        return out


class SpeedReference:
    """Vehicle speed reference (radar or a non-driven axle): v * (1 + bias + speed_noise * xi), xi ~ N(0, 1)."""

    def __init__(self, spec: SensorSpec):
        self.spec = spec
        self.reset()

    def reset(self) -> None:
        """Re-seed: the readings start over with the same noise sequence."""
        self._rng = np.random.Generator(np.random.PCG64(self.spec.seed))

    def measure(self, v: np.ndarray) -> np.ndarray:
        """Readings [m/s] for the true speeds v [m/s] of consecutive samples (one noise draw per sample)."""
        v = np.asarray(v, dtype=float)
        if self.spec.speed_noise == 0.0:
            return v.copy() if self.spec.bias == 0.0 else v * (1.0 + self.spec.bias)
        xi = self._rng.standard_normal(v.shape)
        return v * (1.0 + self.spec.bias + self.spec.speed_noise * xi)


class Readings(NamedTuple):
    """What the sensors read in one block, one entry per sensor by name (`_asdict()` is the mapping).

    A reading named X measures the exact output X of the same shape, and is that output itself where no sensor
    model applies (`VehicleSamples.of` with no readings).  Each entry is the `VehicleSamples` field `measured_<X>`, and its topic
    is `railgrip_core.bagio.topics.SENSOR_TOPICS[X]`: a new sensor is a field here, its model in
    `Sensors.measure_block`, and that one topic row.
    """

    wheel_speed: np.ndarray  #: (n, N) tooth wheel by edge timing [rad/s]
    vehicle_speed: np.ndarray  #: (n,) speed reference [m/s]


class Sensors:
    """All measured signals of an N-axle vehicle: one tooth wheel per axle and the speed reference."""

    def __init__(self, spec: SensorSpec, n_axles: int, initial_time: float = 0.0,
                 initial_angles: np.ndarray | None = None):
        self.spec = spec
        angles = np.zeros(n_axles) if initial_angles is None else np.asarray(initial_angles, dtype=float)
        if angles.shape != (n_axles,):
            raise ParameterError("initial_angles", initial_angles, f"must have one angle per axle ({n_axles})")
        self.wheels = [ToothWheel(spec.pulses_per_rev, spec.timeout, initial_time, float(a)) for a in angles] \
            if spec.pulses_per_rev > 0 else []
        self.reference = SpeedReference(spec)
        # the wheels' states as rows of one array (tooth_loop.STATE_*) while the compiled all-wheel block
        # (`tooth_loop.tooth_blocks`) takes them; None: each ToothWheel holds its own (`_unpack`)
        self._packed = None

    def reset(self) -> None:
        self._packed = None
        for wheel in self.wheels:
            wheel.reset()
        self.reference.reset()

    def _pack(self) -> np.ndarray:
        """The wheels' states as `tooth_loop.tooth_blocks` takes them (kept until `_unpack`)."""
        if self._packed is None:
            state = np.zeros((len(self.wheels), tooth_loop.STATE_SIZE))
            for row, w in zip(state, self.wheels):
                row[:tooth_loop.STATE_EDGES] = (w._t, w._angle, w._k, len(w._edges))
                row[tooth_loop.STATE_EDGES:tooth_loop.STATE_EDGES + len(w._edges)] = w._edges
            self._packed = state
            self._kept = np.empty(2)
        return self._packed

    def _unpack(self) -> None:
        """Each wheel's state back from the packed rows, for the wheels' own paths."""
        if self._packed is not None:
            for row, w in zip(self._packed.tolist(), self.wheels):
                w._t, w._angle, w._k = row[tooth_loop.STATE_T], row[tooth_loop.STATE_ANGLE], int(row[tooth_loop.STATE_K])
                n_edges = int(row[tooth_loop.STATE_N_EDGES])
                w._edges = np.array(row[tooth_loop.STATE_EDGES:tooth_loop.STATE_EDGES + n_edges])
            self._packed = None

    def measure_block(self, step_t: np.ndarray, step_angle: np.ndarray, sample_t: np.ndarray,
                      wheel_speed: np.ndarray, vehicle_speed: np.ndarray,
                      exact: Mapping[str, np.ndarray] | None = None) -> Readings:
        """The `Readings` of one block: (measured wheel speed (n, N) [rad/s], measured vehicle speed (n,) [m/s]).

        step_angle is (n_steps, N) [rad] at step_t (n_steps,) [s]; wheel_speed (n, N) [rad/s] and
        vehicle_speed (n,) [m/s] are the exact values at sample_t, returned as they are where no sensor
        model applies; `exact` holds every exact output at sample_t by name (`VehicleSamples` fields), for a
        sensor of another quantity.
        """
        kernel = compiled_block() if self.wheels and self.wheels[0].use_compiled else None
        if kernel is not None:  # the checks of ToothWheel.measure_block once for all wheels
            step_t, step_angle = np.asarray(step_t, dtype=float), np.asarray(step_angle, dtype=float)
            sample_t = np.asarray(sample_t, dtype=float)
            if step_angle.shape != (len(step_t), len(self.wheels)) or step_t.ndim != 1:
                raise ValueError(f"`step_angle` must be (n_steps, {len(self.wheels)}) at `step_t` (n_steps,), "
                                 f"got {step_angle.shape} and {step_t.shape}")
            if len(sample_t) and (not len(step_t) or sample_t[-1] > step_t[-1]):
                raise ValueError("`sample_t` must not pass the block's last step time")
            wheel = np.empty((len(sample_t), len(self.wheels)))
            tooth_loop.compiled_wheels()(self.wheels[0].pitch, self.wheels[0].timeout, self._pack(), step_t,
                                         step_angle, sample_t, wheel, self._kept)
        elif self.wheels:
            self._unpack()
            step_angle = np.asarray(step_angle, dtype=float)
            wheel = np.column_stack([w.measure_block(step_t, step_angle[:, k], sample_t)
                                     for k, w in enumerate(self.wheels)])
        else:
            wheel = np.array(wheel_speed, dtype=float, copy=True)
        return Readings(wheel, self.reference.measure(vehicle_speed))
