"""Numerics of the nonsmooth stepper: invariants, momentum balance, convergence, closed-form limits,
two implementations agreeing, braking and rest, determinism."""

import dataclasses
import math

import numpy as np
import pytest

from railgrip_core.runs.events import quasi_static_threshold
from railgrip_core.model.lewandowski import phi_scalar
from railgrip_core.model.params import load_params_file
from railgrip_core.model.profiles import TorqueProfile
from railgrip_core.runs.scenario import load_scenario, simulate
from railgrip_core.model.solver import REST, Simulator, State, _Step, resistance_force, step

PARAMS = load_params_file("config/emu_bo2222bo.yaml")
PAPER = load_scenario("config/scenarios/paper_emu.yaml")
DT = 1e-4


def step_loop(p, torques, state=REST, dt=DT):
    """The reference path: `step` called once per physics step; yields (state_before, torque, state, result)."""
    for m in torques:
        new, res = step(state, float(m), p, dt)
        yield state, m, new, res
        state = new


def test_invariants_along_the_paper_run():
    torques = PAPER.torque.step_means(70000, DT)  # 7 s: onset, vibrations, re-adhesion
    t0, beta = PARAMS.adhesion_force, PARAMS.creep_beta
    events = 0
    for before, m, after, res in step_loop(PARAMS, torques):
        assert abs(after.tangential_force) <= t0
        if res.events == 0:
            assert res.slip_distance == 0.0 and res.end_slip_velocity == 0.0  # exactly 0.0 while adhering
            # and the stick solution satisfies the discrete (7c) with v_ss = 0, independently recomputed
            resid = _Step(PARAMS, before, m, DT).residual(after.tangential_force)
            assert abs(resid) < 1e-15 + 1e-12 * beta * t0
        else:
            events += res.events
            # friction never does positive work: the slip goes the way the force points
            assert res.slip_distance * after.tangential_force > 0.0
            # each impulsive slip releases the spring from T0 to T01 = phi(inf)
            assert res.slip_distance == pytest.approx(res.events * beta * (t0 - PARAMS.sliding_force), rel=1e-12)
    assert events > 100, "the paper run must show stick-slip vibrations"


def test_slip_velocity_output_is_exactly_zero_in_adhesion_and_t_stays_in_gamma():
    samples, _ = simulate(PAPER)
    stuck = samples.slipped == 0
    assert np.all(samples.slip_velocity[stuck] == 0.0)
    assert np.all(samples.slip_velocity[~stuck] > 0.0)
    assert np.max(np.abs(samples.tangential_force)) <= PARAMS.adhesion_force


def test_fast_loop_and_reference_step_agree_bit_for_bit():
    torques = PAPER.torque.step_means(60000, DT)
    sim = Simulator(PARAMS, 1.0 / DT)
    fast = sim.advance(torques, 10)
    ref = [s for _, _, s, _ in step_loop(PARAMS, torques)][9::10]
    assert np.array_equal(fast.tangential_force, [s.tangential_force for s in ref])
    assert np.array_equal(fast.wheel_speed, [s.wheel_speed for s in ref])
    assert np.array_equal(fast.vehicle_speed, [s.vehicle_speed for s in ref])


@pytest.mark.parametrize("case", ["traction", "braking_with_resistances"])
def test_momentum_balance_to_round_off(case):
    p, state = PARAMS, REST
    profile = PAPER.torque
    if case == "braking_with_resistances":
        p = PARAMS.replace(resistance_force=2000.0, resistance_torque=150.0, resistance_force_per_speed=30.0,
                           resistance_force_per_speed_squared=6.0)
        state = State(15.0, 15.0 / 0.42, 0.0)
        profile = TorqueProfile.from_pairs([[0, 0], [1, -40000], [6, -40000], [7, 5000]])
    sim = Simulator(p, 1.0 / DT, state)
    sim.advance(profile.step_means(80000, DT), 10)
    c = sim.counters
    r, J, m = p.wheel_radius, p.inertia, p.mass
    momentum = J * sim.state.wheel_speed + m * r * sim.state.vehicle_speed
    expected = J * state.wheel_speed + m * r * state.vehicle_speed + c.drive_impulse - c.wheel_impulse - r * c.vehicle_impulse
    assert momentum == pytest.approx(expected, rel=1e-11, abs=1e-9 * (abs(c.drive_impulse) + abs(c.wheel_impulse) + 1.0))


def run_at(rate, duration=7.0):
    samples, sim = simulate(dataclasses.replace(PAPER, physics_rate=rate, duration=duration))
    return samples, sim


def test_convergence_as_dt_halves_three_times(capsys):
    rates = [10000.0, 20000.0, 40000.0, 80000.0]
    runs = [run_at(rate) for rate in rates]
    ref_s, ref_sim = runs[-1]
    onset = [sim.onset_times[0][0] for _, sim in runs]
    end = [sim.onset_times[0][-1] for _, sim in runs]
    speed = [s.vehicle_speed[-1] for s, _ in runs]
    spin = [s.wheel_speed[-1] for s, _ in runs]
    err = lambda xs: np.abs(np.asarray(xs[:-1]) - xs[-1])
    report = []
    for name, xs in (("onset", onset), ("end of vibration", end), ("final v", speed), ("final omega", spin)):
        e = err(xs)
        orders = np.log2(e[:-1] / e[1:])
        report.append(f"{name}: errors {e} -> observed orders {orders}")
        assert np.all(np.diff(e) < 0), f"{name} must converge monotonically: {e}"
        assert np.all(orders > 1.7), f"{name} must converge at second order: {orders}"
    with capsys.disabled():
        print("\n" + "\n".join(report))
    # the slip-velocity history (slip distance per 1 ms period) converges: same events, same periods
    for s, _ in runs[:-1]:
        assert np.array_equal(s.slipped, ref_s.slipped)
        np.testing.assert_allclose(np.cumsum(s.slip_velocity), np.cumsum(ref_s.slip_velocity), rtol=0, atol=1e-9)
    # the goals of the issue, at the default step against the finest run
    assert err(onset)[0] < 1e-4 and err(end)[0] < 1e-2


def equilibrium_state(p, torque, speed):
    """A state in quasi-static adhesion under `torque`: T shares the acceleration, the creep law holds."""
    r, J, m = p.wheel_radius, p.inertia, p.mass
    k = 2 * r * r / J + 2 / m
    t = (r * torque / J) / k
    w = speed * (1 + p.creep_alpha * t) / (r * (1 - p.creep_alpha * t))  # v_s = alpha*(r w + v)*T
    return State(speed, w, t)


def test_slow_ramp_onset_matches_the_quasi_static_threshold():
    p = PARAMS
    threshold = quasi_static_threshold(p)
    m0 = 0.99 * threshold
    rate = 50.0  # [N·m/s]
    sim = Simulator(p, 1.0 / DT, equilibrium_state(p, m0, 2.0))
    profile = TorqueProfile.ramp(0.0, 8.0, m0, m0 + 8.0 * rate)
    sim.advance(profile.step_means(80000, DT), 10)
    assert sim.counters.onset_times, "the ramp passes the threshold, so the contact must slip"
    onset_torque = profile(sim.counters.onset_times[0])
    assert onset_torque == pytest.approx(threshold, rel=1e-3)
    # the paper's M0 (2 T0 r at the axle) is 14 % lower: the simulation follows the derived threshold
    assert onset_torque > 1.1 * 2 * p.adhesion_force * p.wheel_radius


def test_just_below_the_threshold_no_slip_ever():
    p = PARAMS
    threshold = quasi_static_threshold(p)
    sim = Simulator(p, 1.0 / DT, equilibrium_state(p, 0.99 * threshold, 2.0))
    profile = TorqueProfile.from_pairs([[0.0, 0.99 * threshold], [4.0, 0.998 * threshold], [20.0, 0.998 * threshold]])
    s = sim.advance(profile.step_means(200000, DT), 10)
    assert sim.counters.onsets == 0 and not s.slipped.any()
    assert s.tangential_force.max() > 0.99 * p.adhesion_force  # it really came close


def test_adhesion_agrees_with_an_independent_ode_solution():
    """Two implementations: in adhesion (7a)-(7c) is a smooth ODE; scipy at tight tolerance is the oracle."""
    scipy_integrate = pytest.importorskip("scipy.integrate")
    p = PARAMS
    profile = TorqueProfile.ramp(0.0, 3.0, 0.0, 15000.0)
    r, J, m, a, b = p.wheel_radius, p.inertia, p.mass, p.creep_alpha, p.creep_beta

    def rhs(t, y):
        v, w, T = y
        return [2 * T / m, (profile(t) - 2 * T * r) / J, (r * w - v - a * (r * w + v) * T) / b]

    t_eval = np.arange(1, 3001) * 1e-3
    ref = scipy_integrate.solve_ivp(rhs, (0, 3.0), [0, 0, 0], method="DOP853", rtol=1e-11, atol=1e-12,
                                    t_eval=t_eval, max_step=1e-3)
    s = Simulator(p, 1.0 / DT).advance(profile.step_means(30000, DT), 10)
    assert not s.slipped.any()
    np.testing.assert_allclose(s.tangential_force, ref.y[2], atol=0.05)  # N, of forces up to 12 kN
    np.testing.assert_allclose(s.vehicle_speed, ref.y[0], atol=1e-7)
    np.testing.assert_allclose(s.wheel_speed, ref.y[1], rtol=5e-6, atol=1e-9)


def test_braking_never_reverses_the_wheel_and_the_brake_can_lock_it():
    state = State(20.0, 20.0 / 0.42, 0.0)
    sim = Simulator(PARAMS, 1.0 / DT, state)
    profile = TorqueProfile.from_pairs([[0, 0], [0.5, -60000], [3, -60000]])
    s = sim.advance(profile.step_means(30000, DT), 10)
    assert s.wheel_speed.min() == 0.0, "a 60 kN·m brake locks the wheel"
    assert np.all(s.wheel_speed >= 0.0)
    assert np.all(s.tangential_force <= 0.0 + 1e-9) and s.tangential_force.min() >= -PARAMS.adhesion_force
    assert np.all(np.diff(s.vehicle_speed) <= 1e-12), "braking only slows the vehicle"
    assert sim.counters.onsets > 0 and sim.counters.slip_distance < 0.0  # a locked wheel slides backwards on the rail


def test_rest_stays_rest_and_resistances_never_push():
    p = PARAMS.replace(resistance_force=3000.0, resistance_torque=200.0)
    sim = Simulator(p, 1.0 / DT)
    s = sim.advance([0.0] * 1000 + [150.0] * 1000 + [-5000.0] * 1000, 10)  # nothing, below M_opr, a brake
    assert np.all(s.vehicle_speed == 0.0) and np.all(s.wheel_speed == 0.0)
    assert np.all(s.tangential_force == 0.0)  # held wheel, unloaded contact: exactly


def test_start_from_rest_moves_forward():
    sim = Simulator(PARAMS, 1.0 / DT)
    s = sim.advance(TorqueProfile.ramp(0, 1, 0, 5000).step_means(10000, DT), 10)
    assert s.vehicle_speed[-1] > 0 and s.wheel_speed[-1] > 0 and s.tangential_force[-1] > 0
    assert np.all(np.diff(s.vehicle_speed) >= 0)


def test_identical_inputs_give_identical_arrays():
    a, _ = simulate(PAPER)
    b, _ = simulate(PAPER)
    for name in ("wheel_speed", "vehicle_speed", "tangential_force", "slip_velocity", "slipped", "time_ns"):
        assert np.array_equal(getattr(a, name), getattr(b, name))


def test_coulomb_friction_slides_at_t0_with_finite_slip_velocity():
    p = PARAMS.replace(sliding_force=PARAMS.adhesion_force)
    sim = Simulator(p, 1.0 / DT)
    s = sim.advance(TorqueProfile.from_pairs([[0, 0], [5, 25000], [8, 25000]]).step_means(80000, DT), 10)
    slipping = s.slipped == 1
    assert slipping.any()
    assert np.max(np.abs(s.tangential_force)) <= p.adhesion_force
    # while it slides the force is T0 and the slip velocity grows smoothly (no chattering between modes)
    late = slipping & (s.t > 6.0)
    assert np.all(s.tangential_force[late] == p.adhesion_force)
    assert np.all(np.diff(s.slip_velocity[late]) > 0)


def test_results_do_not_depend_on_v0s():
    """The slip is impulsive, so phi enters only through phi(0+) = T0 and phi(inf) = T01 (docs/model.md)."""
    runs = [simulate(dataclasses.replace(PAPER, params=PARAMS.replace(friction_decay_velocity=v0s), duration=7.0))[0]
            for v0s in (0.3, 5.0, 50.0)]
    for other in runs[1:]:
        assert np.array_equal(other.tangential_force, runs[0].tangential_force)


def test_set_params_applies_a_wet_patch_at_a_step_boundary():
    sim = Simulator(PARAMS, 1.0 / DT, equilibrium_state(PARAMS, 15000.0, 5.0))
    sim.advance([15000.0] * 100, 10)
    assert sim.counters.onsets == 0
    wet = PARAMS.replace(adhesion_force=10000.0, sliding_force=4000.0)
    sim.set_params(wet)
    assert abs(sim.state.tangential_force) <= wet.adhesion_force
    s = sim.advance([15000.0] * 1000, 10)
    assert sim.counters.onsets > 0 and np.max(np.abs(s.tangential_force)) <= 10000.0
