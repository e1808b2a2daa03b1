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


# --- reduce_on_slip's slip acceleration: the backward difference of r*omega - v_ref or the rates ---------------

def reduce_on_slip_run(slip_rate_from_rates, v_ref, wheel, demand=12000.0):
    """reduce_on_slip with the registered defaults but `slip_rate_from_rates` (0 or 1) at 100 Hz, one axle:
    v_ref[k] the radar's reading and wheel[k] r*omega_meas [m/s] at t = (k + 1) h; its commands [N·m]."""
    c = controller_from_mapping({"type": "reduce_on_slip", "slip_rate_from_rates": slip_rate_from_rates})
    r, out = P.wheel_radius, []
    for k, (v, w) in enumerate(zip(v_ref, wheel)):
        m = Measurement(t=H * (k + 1), wheel_speed=(w / r,), vehicle_speed=v, demand=(demand,),
                        last_command=(out[-1] if out else demand,), wheel_radius=(r,))
        out.append(c.command(m)[0])
    return np.array(out)


def _rolling(seconds, speed=6.0, acceleration=0.3, creep=0.02):
    """A body at `speed` accelerating at `acceleration` [m/s, m/s^2] and a wheel that holds (creep ratio)."""
    v = speed + acceleration * H * np.arange(1, round(seconds / H) + 1)
    return v, v * (1.0 + creep)


def test_a_radar_error_is_no_slip_for_the_rates_but_is_for_the_backward_difference():
    """A radar that reads 0.3 m/s high at the first sample, then true: the tracker's value returns by 2h/tau of
    the residual per period, so v_s = r*omega - v_ref rises at ~2e/tau = 2 m/s^2 while the wheel holds.  The
    backward difference fires the 1.0 m/s^2 test and cuts; the wheel's rate minus the tracker's rate state
    (at most e/(e tau) = 0.37 m/s^2 here) does not.  The same for 2 % white noise at 10 m/s over 10 s."""
    v, wheel = _rolling(3.0)
    step = v.copy()
    step[0] += 0.3
    assert reduce_on_slip_run(0, step, wheel).min() < 0.9 * 12000.0
    assert np.all(reduce_on_slip_run(1, step, wheel) == 12000.0)
    v, wheel = _rolling(10.0, speed=10.0)
    noisy = v * (1.0 + 0.02 * np.random.default_rng(7).normal(size=v.size))
    assert reduce_on_slip_run(0, noisy, wheel).min() < 0.9 * 12000.0
    assert np.all(reduce_on_slip_run(1, noisy, wheel) == 12000.0)


def test_a_real_slip_is_cut_by_both_forms_of_the_slip_acceleration():
    """The wheel breaks away at 2 s and gains 2.5 m/s^2 on the body (2 r^2 (T0 - T01) / J on a wet patch), with
    1 % radar noise: both forms cut within 0.1 s of the onset, and at the same period."""
    v, wheel = _rolling(4.0)
    wheel = wheel + 2.5 * np.clip(H * np.arange(1, v.size + 1) - 2.0, 0.0, None)
    noisy = v * (1.0 + 0.01 * np.random.default_rng(3).normal(size=v.size))
    first_cut = {}
    for form in (0, 1):
        commands = reduce_on_slip_run(form, noisy, wheel)
        assert np.all(commands[:190] == 12000.0), form  # nothing before the onset with this seed
        first_cut[form] = int(np.argmax(commands < 12000.0))
        assert 200 <= first_cut[form] <= 210, (form, first_cut[form])
    assert first_cut[0] == first_cut[1]


@pytest.mark.parametrize("value", [0.5, 2.0, -1.0, True, "yes"])
def test_slip_rate_from_rates_is_a_switch(value):
    with pytest.raises(ParameterError, match="controller.slip_rate_from_rates") as err:
        controller_from_mapping({"type": "reduce_on_slip", "slip_rate_from_rates": value})
    assert err.value.field == "controller.slip_rate_from_rates"
    if isinstance(value, float):
        assert "must be one of 0, 1" in err.value.reason
