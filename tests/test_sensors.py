"""Measured signals: tooth wheel by edge timing against closed forms, standstill, blocks, noise, seeds, off."""

import math

import numpy as np
import pytest

from railgrip_core.errors import ParameterError, ScenarioError
from railgrip_core.model.sensors import Sensors, SensorSpec, SpeedReference, ToothWheel

DT = 1e-4  # physics step [s]
PER = 10  # physics steps per sample (1 kHz samples)


def steps(duration, dt=DT):
    n = int(round(duration / dt))
    return np.arange(1, n + 1) * dt


def read(wheel, t, angle, per=PER, block=None):
    """Readings at every per-th step, fed in blocks of `block` samples (all at once if None)."""
    samples = t[per - 1::per]
    block = block or len(samples)
    out = []
    for b in range(0, len(samples), block):
        s = samples[b:b + block]
        last_step = (b + len(s)) * per
        first_step = b * per
        out.append(wheel.measure_block(t[first_step:last_step], angle[first_step:last_step], s))
    return samples, np.concatenate(out)


@pytest.mark.parametrize("ppr", [1, 60, 100, 300])
def test_constant_speed_is_exact_once_two_edges_have_passed(ppr):
    omega = 37.3  # [rad/s]
    t = steps(1.0)
    pitch = 2 * math.pi / ppr
    samples, r = read(ToothWheel(ppr), t, omega * t)
    second_edge = 2 * pitch / omega
    after = samples >= second_edge + 1e-12
    assert np.all(r[~after] == 0.0)
    assert np.abs(r[after] / omega - 1.0).max() < 1e-9


def ramp_edges(w0, alpha, pitch, k_max):
    k = np.arange(1, k_max + 1)
    return (-w0 + np.sqrt(w0 * w0 + 2 * alpha * k * pitch)) / alpha  # w0 t + alpha t^2/2 = k pitch


@pytest.mark.parametrize("ppr", [60, 100])
def test_linear_ramp_reads_the_speed_at_the_midpoint_of_the_last_edge_interval(ppr):
    w0, alpha, pitch = 5.0, 40.0, 2 * math.pi / ppr
    errors = []
    for dt in (4e-4, 2e-4, 1e-4):
        t = steps(1.0, dt)
        samples, r = read(ToothWheel(ppr), t, w0 * t + 0.5 * alpha * t * t, per=int(round(1e-3 / dt)))
        edges = ramp_edges(w0, alpha, pitch, int((w0 + 0.5 * alpha) / pitch) + 2)
        last = np.searchsorted(edges, samples + 1e-12, side="right") - 1
        ok = last >= 1
        expected = w0 + alpha * 0.5 * (edges[last[ok]] + edges[last[ok] - 1])
        # linear interpolation of the angle inside a step: edge time error <= alpha dt^2 / (8 omega)
        delta = alpha * dt * dt / (8 * w0)
        interval = edges[last[ok]] - edges[last[ok] - 1]
        bound = pitch * 2 * delta / (interval * (interval - 2 * delta))
        err = np.abs(r[ok] - expected)
        assert np.all(err <= bound * (1 + 1e-6) + 1e-9)
        errors.append(err.max())
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.0 < q < 5.5 for q in ratios), ratios  # second order in dt


def test_reading_is_the_mean_speed_over_the_last_pulse_interval():
    """Quantisation bound of edge timing: the reading is at most the greatest true speed over the last edge
    interval and at least the least true speed since the edge before (the overdue cap only lowers it towards
    the true mean since the last edge), so it lags the true speed by at most max|omega'| * (t - t_prev_edge)."""
    ppr, dt = 100, 2e-5
    t = steps(2.0, dt)
    w = lambda s: 20.0 + 8.0 * np.sin(7.0 * s)  # noqa: E731
    angle = 20.0 * t - 8.0 / 7.0 * (np.cos(7.0 * t) - 1.0)
    wheel = ToothWheel(ppr)
    samples, r = read(wheel, t, angle, per=50)
    pitch = 2 * math.pi / ppr
    # true edges from a fine bisection on the closed-form angle (independent of the sensor's interpolation)
    k = np.arange(1, int(angle[-1] / pitch) + 1)
    lo, hi = np.zeros(len(k)), np.full(len(k), 2.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = 20.0 * mid - 8.0 / 7.0 * (np.cos(7.0 * mid) - 1.0) < k * pitch
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    edges = hi
    last = np.searchsorted(edges, samples, side="right") - 1
    ok = last >= 1
    for s, reading, i in zip(samples[ok], r[ok], last[ok]):
        interval, since_prev = np.linspace(edges[i - 1], edges[i], 200), np.linspace(edges[i - 1], s, 400)
        assert w(since_prev).min() - 1e-6 <= reading <= w(interval).max() + 1e-6
        assert abs(reading - w(s)) <= 8.0 * 7.0 * (s - edges[i - 1]) + 1e-6
    # against pulse counting over the same 1 ms samples: one pulse per window is 62.8 rad/s of resolution
    assert np.abs(r[ok] - w(samples[ok])).max() < 0.05 * 2 * math.pi / ppr / 1e-3


def test_standstill_decays_as_one_pitch_per_elapsed_time_then_reads_zero():
    ppr, omega, t_stop = 100, 10.0, 0.5
    pitch = 2 * math.pi / ppr
    t = steps(3.0)
    angle = omega * np.minimum(t, t_stop)
    wheel = ToothWheel(ppr, timeout=1.0)
    samples, r = read(wheel, t, angle)
    last_edge = math.floor(omega * t_stop / pitch + 1e-9) * pitch / omega
    after = samples > t_stop
    expected = np.minimum(omega, pitch / (samples[after] - last_edge))
    expected[samples[after] - last_edge > 1.0] = 0.0
    np.testing.assert_allclose(r[after], expected, rtol=1e-9)
    assert np.all(np.diff(r[after]) <= 1e-9)  # never rises while the wheel stands
    assert r[-1] == 0.0 and r[samples < t_stop][-1] == pytest.approx(omega, rel=1e-9)


def test_flat_parts_and_a_restart_inside_one_step():
    """The wheel rests, then starts inside a step: edges come from the moving part only (no 0/0)."""
    t = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    angle = np.array([0.0, 0.0, 0.0, 2.0, 4.0])  # rests until 0.3 s, then 20 rad/s
    wheel = ToothWheel(10)  # pitch 0.628 rad: edges at 0.3314 s, 0.3628 s, ...
    r = wheel.measure_block(t, angle, t)
    assert list(r[:3]) == [0.0, 0.0, 0.0]
    assert r[3] == pytest.approx(20.0, rel=1e-12) and r[4] == pytest.approx(20.0, rel=1e-12)


def test_backward_rotation_gives_no_edges_until_the_wheel_is_past_its_greatest_angle():
    ppr = 100
    pitch = 2 * math.pi / ppr
    t = steps(0.4)
    forward = 10.0 * t
    rocked = np.where(t < 0.2, forward, np.where(t < 0.3, 2.0 - 10.0 * (t - 0.2), 1.0 + 10.0 * (t - 0.3)))
    a = ToothWheel(ppr).measure_block(t, rocked, t)
    assert np.all(np.isfinite(a)) and np.all(a >= 0.0)
    assert a[np.searchsorted(t, 0.199)] == pytest.approx(10.0, rel=1e-9)
    assert np.all(a[(t > 0.2 + 2 * pitch / 10.0) & (t < 0.3)] < 10.0)  # overdue edges: the reading decays


@pytest.mark.parametrize("block", [1, 7, 100])
def test_readings_do_not_depend_on_the_block_size(block):
    t = steps(1.5)
    angle = 3.0 * t + 12.0 * t * t - 2.0 * np.cos(9.0 * t) + 2.0
    angle = np.maximum.accumulate(angle)
    _, whole = read(ToothWheel(60, timeout=0.3), t, angle)
    _, parts = read(ToothWheel(60, timeout=0.3), t, angle, block=block)
    assert np.array_equal(whole, parts)


def test_noise_statistics_over_1e5_samples():
    spec = SensorSpec(speed_noise=0.01, bias=0.002, seed=7)
    v = np.full(100_000, 20.0)
    rel = SpeedReference(spec).measure(v) / v - 1.0
    n = len(v)
    assert abs(rel.mean() - 0.002) < 4 * 0.01 / math.sqrt(n)
    assert abs(rel.std(ddof=1) / 0.01 - 1.0) < 4 / math.sqrt(2 * n)


def test_seeds_reproduce_and_blocks_do_not_matter():
    v = np.linspace(0.0, 30.0, 5000)
    spec = SensorSpec(speed_noise=0.01, seed=3)
    one = SpeedReference(spec).measure(v)
    ref = SpeedReference(spec)
    pieces = np.concatenate([ref.measure(v[i:i + 333]) for i in range(0, len(v), 333)])
    assert np.array_equal(one, pieces)
    assert np.array_equal(one, SpeedReference(SensorSpec(speed_noise=0.01, seed=3)).measure(v))
    assert not np.array_equal(one, SpeedReference(SensorSpec(speed_noise=0.01, seed=4)).measure(v))
    assert one[0] == 0.0  # relative noise: a vehicle at rest reads rest


def test_bias_without_noise_is_deterministic():
    v = np.array([0.0, 1.0, 10.0])
    assert np.array_equal(SpeedReference(SensorSpec(bias=0.05)).measure(v), v * 1.05)


def test_off_gives_the_exact_values_bit_for_bit():
    spec = SensorSpec()
    assert spec.off and not SensorSpec(pulses_per_rev=100).off and not SensorSpec(bias=0.01).off
    t = steps(0.1)
    angle = np.column_stack([11.0 * t, 12.0 * t])
    sample_t = t[PER - 1::PER]
    w = np.column_stack([np.full(len(sample_t), 0.1 + 0.2), np.full(len(sample_t), 1e-300)])
    v = np.full(len(sample_t), 7.0 / 3.0)
    wheel, speed = Sensors(spec, 2).measure_block(t, angle, sample_t, w, v)
    assert np.array_equal(wheel, w) and np.array_equal(speed, v)
    assert wheel is not w and speed is not v


def test_sensors_compose_a_tooth_wheel_per_axle():
    spec = SensorSpec(pulses_per_rev=100, speed_noise=0.01, seed=1)
    t = steps(0.5)
    angle = np.column_stack([11.0 * t, 12.0 * t])
    sample_t = t[PER - 1::PER]
    wheel, speed = Sensors(spec, 2).measure_block(t, angle, sample_t, np.zeros((len(sample_t), 2)),
                                                  np.full(len(sample_t), 5.0))
    assert wheel.shape == (len(sample_t), 2)
    np.testing.assert_allclose(wheel[-1], [11.0, 12.0], rtol=1e-9)
    assert np.array_equal(speed, SpeedReference(spec).measure(np.full(len(sample_t), 5.0)))


@pytest.mark.parametrize("changes,words", [
    ({"pulses_per_rev": -1}, "`sensors.pulses_per_rev` must be a whole number >= 0"),
    ({"pulses_per_rev": 99.5}, "`sensors.pulses_per_rev` must be a whole number >= 0"),
    ({"speed_noise": -0.01}, "`sensors.speed_noise` must be finite and >= 0"),
    ({"bias": -1.0}, "`sensors.bias` must be finite and > -1"),
    ({"seed": True}, "`sensors.seed` must be a whole number >= 0"),
    ({"timeout": 0.0}, "`sensors.timeout` must be > 0"),
])
def test_bad_specs_are_named(changes, words):
    with pytest.raises(ParameterError) as err:
        SensorSpec(**changes)
    assert words in str(err.value)


@pytest.mark.parametrize("doc,words", [
    ({"pulses_per_rev": 100, "noise": 0.01}, "`sensors` has unknown key(s) noise"),
    ({"pulses_per_rev": 100.5}, "`sensors.pulses_per_rev` must be a whole number >= 0"),
    ({"speed_noise": "some"}, "`sensors.speed_noise` must be a number"),
    ({"seed": -2}, "`sensors.seed` must be a whole number >= 0"),
    ("radar", "`sensors` must be a mapping"),
])
def test_bad_scenario_keys_are_named(doc, words):
    with pytest.raises(ScenarioError) as err:
        SensorSpec.from_mapping(doc, "s.yaml")
    assert str(err.value).startswith("s.yaml: ") and words in str(err.value)


def test_from_mapping_reads_the_issue_example():
    spec = SensorSpec.from_mapping({"pulses_per_rev": 100, "speed_noise": 0.01, "seed": 1}, "s.yaml")
    assert spec == SensorSpec(pulses_per_rev=100, speed_noise=0.01, bias=0.0, seed=1)
    assert isinstance(spec.pulses_per_rev, int) and SensorSpec.from_mapping(None, "s.yaml").off


def test_bad_blocks_are_named():
    wheel = ToothWheel(100)
    with pytest.raises(ValueError, match="one length"):
        wheel.measure_block(np.array([0.1, 0.2]), np.array([0.0]), np.array([0.1]))
    with pytest.raises(ValueError, match="must not pass"):
        wheel.measure_block(np.array([0.1]), np.array([0.0]), np.array([0.2]))
    with pytest.raises(ParameterError, match="pulses_per_rev"):
        ToothWheel(0)


def test_reset_starts_the_readings_over():
    spec = SensorSpec(pulses_per_rev=60, speed_noise=0.02, seed=5)
    t = steps(0.3)
    angle = np.column_stack([4.0 * t + 30.0 * t * t])
    sample_t = t[PER - 1::PER]
    v = np.linspace(1.0, 2.0, len(sample_t))
    sensors = Sensors(spec, 1)
    first = sensors.measure_block(t, angle, sample_t, np.zeros((len(sample_t), 1)), v)
    sensors.reset()
    again = sensors.measure_block(t, angle, sample_t, np.zeros((len(sample_t), 1)), v)
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
