"""The time base: sim time is an integer count of nanoseconds, physics steps and publish periods whole numbers of
them.  A rate [Hz] becomes an integer period [ns] here, once, with a clear error when it cannot.

Integer nanoseconds keep sim time exact over any run length (a float sum of dt drifts) and are what ROS 2 time
and MCAP log times are.
"""

from __future__ import annotations

import math


def rate_to_period_ns(rate: float, name: str) -> int:
    """A rate [Hz] as an integer period [ns]; the period must be a whole number of nanoseconds."""
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or rate <= 0:
        raise ValueError(f"`{name}` must be a positive number of Hz, got {rate!r}")
    period = 1e9 / rate
    period_ns = round(period)
    if period_ns < 1 or abs(period - period_ns) > 1e-6 * period:
        raise ValueError(f"`{name}` = {rate!r} Hz gives a period of {period!r} ns; choose a rate whose period is a whole number of ns")
    return period_ns


def steps_per_sample(physics_rate: float, publish_rate: float) -> int:
    """Physics steps per publish period; the publish period must be a whole number of physics steps."""
    dt_ns = rate_to_period_ns(physics_rate, "physics_rate")
    pub_ns = rate_to_period_ns(publish_rate, "publish_rate")
    if pub_ns % dt_ns:
        raise ValueError(f"`publish_rate` = {publish_rate!r} Hz must divide `physics_rate` = {physics_rate!r} Hz evenly")
    return pub_ns // dt_ns
