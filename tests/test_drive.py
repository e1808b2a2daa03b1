"""The traction drive: lag against its closed form, the motor envelope, ideal = identity, named errors."""

import math

import pytest

from railgrip_core.model.drive import Drive, DriveSpec, torque_limit
from railgrip_core.errors import ParameterError, ScenarioError


def run_held(drive, demand, omega, dt, n):
    """n steps with the demand held; returns (means, end torques) per step."""
    means, ends = [], []
    for _ in range(n):
        means.append(drive.step(demand, omega, dt))
        ends.append(list(drive.torque))
    return means, ends


@pytest.mark.parametrize("dt", [1e-4, 1e-3, 7e-3])
def test_step_response_is_the_closed_form(dt):
    tau, demand = 0.02, 18000.0
    drive = Drive(DriveSpec(time_constant=tau), 2)
    means, ends = run_held(drive, [demand, -demand], [10.0, 10.0], dt, 200)
    for k, (mean, end) in enumerate(zip(means, ends)):
        t0, t1 = k * dt, (k + 1) * dt
        exact_end = demand * (1.0 - math.exp(-t1 / tau))
        # mean over [t0, t1] of D (1 - e^{-t/tau}) = D (1 - tau/dt (e^{-t0/tau} - e^{-t1/tau}))
        exact_mean = demand * (1.0 - tau / dt * (math.exp(-t0 / tau) - math.exp(-t1 / tau)))
        assert end[0] == pytest.approx(exact_end, rel=1e-12, abs=1e-9)
        assert end[1] == pytest.approx(-exact_end, rel=1e-12, abs=1e-9)
        assert mean[0] == pytest.approx(exact_mean, rel=1e-12, abs=1e-9)


def test_mean_is_the_integral_of_the_lagged_torque():
    """Mean over a step against a fine trapezoidal integral of the end-of-substep torques (an independent path)."""
    tau, dt, sub = 0.015, 4e-3, 4000
    coarse = Drive(DriveSpec(time_constant=tau), 1, initial_torque=[5000.0])
    fine = Drive(DriveSpec(time_constant=tau), 1, initial_torque=[5000.0])
    for demand in (20000.0, -3000.0, 0.0, 12000.0):
        mean = coarse.step([demand], [0.0], dt)[0]
        start = fine.torque[0]
        values = [start]
        for _ in range(sub):
            fine.step([demand], [0.0], dt / sub)
            values.append(fine.torque[0])
        trapezoid = (sum(values) - 0.5 * (values[0] + values[-1])) / sub
        assert mean == pytest.approx(trapezoid, rel=1e-7)
        assert coarse.torque[0] == pytest.approx(fine.torque[0], rel=1e-12)


def test_changing_dt_recomputes_the_lag():
    tau = 0.02
    a = Drive(DriveSpec(time_constant=tau), 1)
    a.step([1000.0], [0.0], 1e-3)
    a.step([1000.0], [0.0], 3e-3)
    assert a.torque[0] == pytest.approx(1000.0 * (1.0 - math.exp(-4e-3 / tau)), rel=1e-13)


@pytest.mark.parametrize("omega", [0.0, 5.0, 20.0, 40.0, 80.0, 150.0])
def test_power_limit_at_constant_speed(omega):
    power, m_max = 500000.0, 25000.0
    base = power / m_max  # 20 rad/s
    expected = m_max if omega <= base else power / omega
    instant = Drive(DriveSpec(max_power=power, max_torque=m_max), 1)
    assert instant.step([40000.0], [omega], 1e-4) == [pytest.approx(expected, rel=1e-15)]
    assert instant.step([-40000.0], [omega], 1e-4) == [pytest.approx(-expected, rel=1e-15)]
    assert instant.step([0.5 * expected], [omega], 1e-4) == [0.5 * expected]  # inside the envelope: untouched
    # with a lag the applied torque approaches the limit from below and never passes it
    lagged = Drive(DriveSpec(time_constant=0.02, max_power=power, max_torque=m_max), 1)
    means, ends = run_held(lagged, [40000.0], [omega], 1e-3, 400)
    assert max(max(m) for m in means + ends) <= expected
    assert ends[-1][0] == pytest.approx(expected, rel=1e-8)
    assert DriveSpec(max_power=power, max_torque=m_max).base_speed == base


def test_power_limit_alone_leaves_standstill_unlimited():
    spec = DriveSpec(max_power=500000.0)
    assert torque_limit(spec, 0.0) == math.inf
    assert torque_limit(spec, -50.0) == 10000.0  # |omega|: braking while rolling backwards is limited too
    assert Drive(spec, 1).step([1e6], [0.0], 1e-4) == [1e6]


def test_limit_acts_on_the_reference_and_the_lag_keeps_the_applied_torque():
    """A sudden rise in speed lowers the reference; the applied torque follows with the lag (documented)."""
    tau, dt = 0.02, 1e-3
    drive = Drive(DriveSpec(time_constant=tau, max_power=500000.0), 1, initial_torque=[25000.0])
    drive.step([25000.0], [100.0], dt)  # limit 5000 N·m at 100 rad/s
    assert drive.torque[0] == pytest.approx(5000.0 + 20000.0 * math.exp(-dt / tau), rel=1e-14)


def test_ideal_drive_is_the_identity_bit_for_bit():
    drive = Drive(DriveSpec(), 3)
    assert DriveSpec().ideal and not DriveSpec(max_torque=1.0).ideal
    for demand in ([0.1 + 0.2, -1e-300, 21630.123456789], [math.nextafter(5.0, 6.0), 0.0, -0.0]):
        out = drive.step(demand, [1e9, 0.0, -3.0], 1e-4)
        assert out == demand and all(math.copysign(1, a) == math.copysign(1, b) for a, b in zip(out, demand))
        assert out is not demand  # a copy: the caller may keep its list


def test_reset_restores_the_initial_torque():
    drive = Drive(DriveSpec(time_constant=0.02), 2, initial_torque=[1.0, 2.0])
    drive.step([100.0, 100.0], [0.0, 0.0], 1e-3)
    drive.reset()
    assert drive.torque == [1.0, 2.0]


@pytest.mark.parametrize("changes,words", [
    ({"time_constant": -0.01}, "`drive.time_constant` must be >= 0"),
    ({"max_power": math.inf}, "`drive.max_power` must be finite"),
    ({"max_torque": "big"}, "`drive.max_torque` must be a number"),
])
def test_bad_specs_are_named(changes, words):
    with pytest.raises(ParameterError, match=words.replace(".", r"\.")):
        DriveSpec(**changes)


@pytest.mark.parametrize("doc,words", [
    ({"time_constant": -1.0}, "`drive.time_constant` must be >= 0"),
    ({"max_power": "lots"}, "`drive.max_power` must be a number"),
    ({"time_constnat": 0.02}, "`drive` has unknown key(s) time_constnat"),
    ([0.02], "`drive` must be a mapping"),
])
def test_bad_scenario_keys_are_named(doc, words):
    with pytest.raises(ScenarioError) as err:
        DriveSpec.from_mapping(doc, "s.yaml")
    assert str(err.value).startswith("s.yaml: ") and words in str(err.value)


def test_from_mapping_reads_numbers_and_yaml_exponents():
    spec = DriveSpec.from_mapping({"time_constant": 0.02, "max_power": "5e5"}, "s.yaml")
    assert spec == DriveSpec(time_constant=0.02, max_power=500000.0, max_torque=0.0)
    assert DriveSpec.from_mapping(None, "s.yaml").ideal


def test_bad_drive_construction_is_named():
    with pytest.raises(ParameterError, match="n_axles"):
        Drive(DriveSpec(), 0)
    with pytest.raises(ParameterError, match="initial_torque"):
        Drive(DriveSpec(), 2, initial_torque=[0.0])
    with pytest.raises(ValueError, match="`dt` must be positive"):
        Drive(DriveSpec(time_constant=0.1), 1).step([1.0], [0.0], 0.0)


def test_fused_step_agrees_with_the_envelope_function():
    """Two paths: the step's inlined clip against torque_limit() over speeds across the base speed."""
    spec = DriveSpec(max_power=500000.0, max_torque=25000.0)
    omegas = [-60.0, -20.0, -1e-3, 0.0, 1e-3, 19.999, 20.0, 20.001, 55.5, 300.0]
    drive = Drive(spec, len(omegas))
    for demand in (30000.0, -30000.0, 24000.0, 1000.0):
        out = drive.step([demand] * len(omegas), omegas, 1e-4)
        assert out == [max(-torque_limit(spec, w), min(torque_limit(spec, w), demand)) for w in omegas]
