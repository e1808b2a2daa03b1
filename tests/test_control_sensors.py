"""What the controllers needed to work with real sensors (docs/control.md, "Measured on the whole vehicle"):
the ramp tracker of v_ref, the missing tooth-wheel reading, the physical constants from the axle parameters."""

from __future__ import annotations

import numpy as np
import pytest

from railgrip_core.control import controller_from_mapping, with_physical_constants
from railgrip_core.control.base import Measurement, no_wheel_reading
from railgrip_core.control.signals import LowPass, RampTracker
from railgrip_core.errors import ParameterError
from railgrip_core.model.params import load_params_file

P = load_params_file("config/emu_bo2222bo.yaml")
H = 0.01  # [s] control period


def filtered(f, x):
    return np.array([f(k * H, v) for k, v in enumerate(x)])


def test_the_tracker_follows_a_ramp_without_lag_where_the_low_pass_lags_by_tau_times_the_rate():
    a, tau = 0.7, 0.3  # [m/s^2], [s]
    ramp = 1.0 + a * H * np.arange(600)
    tracked, lagged = filtered(RampTracker(tau), ramp), filtered(LowPass(tau), ramp)
    assert abs(tracked[-1] - ramp[-1]) < 1e-6  # 20 tau after the start: the type-2 loop's error is gone
    assert lagged[-1] - ramp[-1] == pytest.approx(-a * tau, rel=0.02)  # first order: lag a*tau (+ O(h))


def test_the_tracker_cuts_white_noise():
    noise = np.random.default_rng(1).normal(size=4000)
    assert np.std(filtered(RampTracker(0.3), noise)[200:]) < 0.3  # of the input's 1


def test_a_missing_tooth_wheel_reading_is_no_spin():
    """A tooth wheel reads 0 until its second edge: the jump to the first reading must not cut the torque."""
    m = lambda t, w: Measurement(t, (w,), 1.0, (16000.0,), (16000.0,), (0.42,))  # noqa: E731
    assert no_wheel_reading(m(0.0, 0.0), 0) and not no_wheel_reading(m(0.0, 2.38), 0)
    for kind in ("reduce_on_slip", "observer"):
        ctrl = controller_from_mapping(with_physical_constants({"type": kind}, [P]))
        commands = [ctrl.command(m(k * H, w))[0] for k, w in enumerate([0.0, 0.0, 0.0, 2.38, 2.38, 2.381])]
        assert commands == [16000.0] * 6, kind


def test_physical_constants_come_from_the_axle_parameters_unless_given():
    assert with_physical_constants({"type": "observer"}, [P, P])["inertia"] == P.inertia
    assert with_physical_constants({"type": "observer", "inertia": 900.0}, [P])["inertia"] == 900.0
    assert "inertia" not in with_physical_constants({"type": "slip_speed"}, [P])  # it declares none
    other = P.replace(inertia=2.0 * P.inertia)
    with pytest.raises(ParameterError, match="controller.inertia"):
        with_physical_constants({"type": "observer"}, [P, other])


def test_one_filter_on_the_speed_reference():
    with pytest.raises(ParameterError, match="controller.speed_filter_time"):
        controller_from_mapping({"type": "slip_speed", "speed_filter_time": 0.2, "speed_tracking_time": 0.3})
