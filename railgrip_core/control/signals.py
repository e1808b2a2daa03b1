"""Small signal blocks the controllers share: a filtered backward difference (wheel and slip acceleration from
sampled speeds)."""

from __future__ import annotations

import math


class Derivative:
    """d x / d t of a sampled signal by the backward difference over the last interval, passed through a
    first-order low-pass of time constant `tau` [s] (0 = none; exact discretisation of the lag for the
    interval, so the result does not depend on the rate for a slow signal).  0.0 at the first sample."""

    def __init__(self, tau: float = 0.0):
        self.tau = float(tau)
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self._x = 0.0
        self.value = 0.0

    def __call__(self, t: float, x: float) -> float:
        if self._t is not None and t > self._t:
            h = t - self._t
            raw = (x - self._x) / h
            if self.tau > 0.0:
                self.value += (raw - self.value) * (1.0 - math.exp(-h / self.tau))
            else:
                self.value = raw
        self._t, self._x = t, x
        return self.value


class _SampledFilter:
    """What LowPass and RampTracker share: a time constant `tau` [s], the output `value` and its `rate`, the
    time of the last sample (None before the first)."""

    def __init__(self, tau: float):
        self.tau = float(tau)
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self.value = self.rate = 0.0


class LowPass(_SampledFilter):
    """First-order low-pass of time constant `tau` [s] on a sampled signal, the lag discretised exactly for each
    interval; starts at the first value; `tau` = 0 passes the signal unchanged.  `rate` is the output's
    backward difference over the last interval (0 at the first value), as the ramp tracker has one."""

    def __init__(self, tau: float = 0.0):
        super().__init__(tau)

    def __call__(self, t: float, x: float) -> float:
        before = self.value
        if self._t is None or self.tau <= 0.0:
            self.value = x
        elif t > self._t:
            self.value += (x - self.value) * (1.0 - math.exp(-(t - self._t) / self.tau))
        if self._t is not None and t > self._t:
            self.rate = (self.value - before) / (t - self._t)
        self._t = t
        return self.value


class RampTracker(_SampledFilter):
    """Second-order tracking filter of a sampled signal: critically damped, natural frequency 1/`tau` [1/s],
    type 2 (it follows a constant rate of change without lag, where a first-order low-pass of time constant
    tau lags by tau times the rate: 0.2 m/s behind a vehicle accelerating at 0.7 m/s^2 for tau = 0.3 s, as much
    as the slip speed a controller regulates).  Per interval h: predict x + rate*h, correct by the residual e
    with gains 2h/tau (value) and h/tau^2 (rate).  Starts at the first value with rate 0; needs h < tau."""

    def __call__(self, t: float, x: float) -> float:
        if self._t is None:
            self.value, self.rate = x, 0.0
        elif t > self._t:
            h = t - self._t
            predicted = self.value + self.rate * h
            e = x - predicted
            self.value = predicted + 2.0 * h / self.tau * e
            self.rate += h / self.tau ** 2 * e
        self._t = t
        return self.value


def speed_reference_filter(speed_filter_time: float, speed_tracking_time: float):
    """The filter of the vehicle speed reference a controller's `speed_filter_time` / `speed_tracking_time`
    ask for: the ramp tracker if the tracking time is > 0 (the controller refuses both > 0), else the low-pass."""
    if speed_tracking_time > 0.0:
        return RampTracker(speed_tracking_time)
    return LowPass(speed_filter_time)
