"""The whole vehicle's step under Polach's law (railgrip_core.model.polach_step): TR-BDF2 with implicit Coulomb elements.

Oracles: the quasi-steady small-creep limit in closed form, the convergence order under step halving, the
momentum balance (the contact forces cancel), the Coulomb elements holding without driving, the sign of the
friction power, determinism, and a start at rest to 200 km/h at the default 10 kHz step.
"""

import dataclasses
import math

import numpy as np
import pytest

from railgrip_core.model.params import load_params_file
from railgrip_core.model.plant import Plant
from railgrip_core.model.polach import Polach, contact_stiffness, polach_constants, MIN_SPEED
from railgrip_core.model.vehicle import Vehicle, VehicleState, Wheelset, rest_state

PARAMS = load_params_file("config/emu_bo2222bo.yaml")
AXES = [6e-3, 6e-3]
C = contact_stiffness(8.1e10, 4.12, AXES[0])
DRY = Polach(polach_constants({"preset": "dry", "contact_stiffness": C, "semi_axes": AXES}))
WET = Polach(polach_constants({"preset": "wet", "contact_stiffness": C, "semi_axes": AXES}))
DT = 1e-4


def vehicle(n=4, p=PARAMS, **changes):
    p = p.replace(**changes) if changes else p
    return Vehicle(n * p.mass, tuple(Wheelset(p, position=2.5 * i) for i in range(n)))


def moving(veh, v, creep=0.0):
    w = v * (1.0 + creep) / veh.axles[0].params.wheel_radius
    return VehicleState(v, (w,) * veh.n_axles, (0.0,) * veh.n_axles)


def run(law, veh, state, torques, dt, t_end, load_transfer=None):
    """(states after each step, results) of law.vehicle_step with constant torques."""
    veh = law.prepare(veh)
    grips = [law.grip(a.params) for a in veh.axles]
    states, results = [state], []
    for _ in range(int(round(t_end / dt))):
        state, res = law.vehicle_step(veh, state, torques, grips, dt, load_transfer)
        states.append(state)
        results.append(res)
    return states, results


def test_small_creep_is_the_quasi_steady_closed_form():
    """A small torque at speed: after the creep transient (time constant J v / (2 r^2 K), ~8 ms here) the
    wheels' creep s stays steady while the body accelerates at a = 2 N F / M_v, so J a (1 + s) / r = M - 2 r F:
    F = M / (2 r (1 + N J (1 + s) / (M_v r^2))), and s = F / K, K = (4/3)(k_A + k_S) C a^2 b, to O(eps^2)."""
    veh = vehicle(4)
    M = 300.0
    states, _ = run(DRY, veh, moving(veh, 20.0), (M,) * 4, DT, 0.25)
    p = PARAMS
    end = states[-1]
    s = (p.wheel_radius * end.wheel_speed[0] - end.vehicle_speed) / end.vehicle_speed
    F = M / (2 * p.wheel_radius * (1 + 4 * p.inertia * (1 + s) / (veh.body_mass * p.wheel_radius ** 2)))
    assert end.tangential_force[0] == pytest.approx(F, rel=1e-7)
    c = DRY.constants
    eps = c.kappa * s / (c.friction_coefficient * p.wheel_load)
    assert 0.0 < 1.0 - F / (c.kalker_slope * s) < eps ** 2  # g(eps) = (k_A + k_S) eps - O(eps^3)


def _errors(law, veh, state, torques, t_end, dts, ref_dt):
    ref = run(law, veh, state, torques, ref_dt, t_end)[0][-1]
    out = []
    for dt in dts:
        end = run(law, veh, state, torques, dt, t_end)[0][-1]
        out.append(max(abs(end.vehicle_speed - ref.vehicle_speed),
                       max(abs(a - b) * PARAMS.wheel_radius for a, b in zip(end.wheel_speed, ref.wheel_speed))))
    return out


@pytest.mark.parametrize("case", ["creep", "macro-slip"])
def test_the_step_is_second_order(case):
    """Error of v and r omega at the end against a 32x finer step: the ratio under halving is ~4.

    creep: 4 axles at 10 m/s from pure rolling under 15 kN·m, dry: the creep builds up over 20 ms (time
    constant ~4 ms), the rising branch.  macro-slip: 40 kN·m on the wet set, above its peak: the wheels leave
    the peak and spin up on the falling branch, the nonlinear case.
    """
    veh = vehicle(4)
    law, torque, t_end = (DRY, 15000.0, 0.02) if case == "creep" else (WET, 40000.0, 0.2)
    errs = _errors(law, veh, moving(veh, 10.0), (torque,) * 4, t_end, [1e-3, 5e-4, 2.5e-4], 3.125e-5)
    orders = [math.log2(a / b) for a, b in zip(errs, errs[1:])]
    assert all(1.8 < q < 2.3 for q in orders), (errs, orders)


def test_momentum_balance_and_friction_power():
    """M_v dv + sum J_i domega_i / r_i = sum (h M_i+ - wheel impulse_i) / r_i - body impulse: the contact forces
    cancel to round-off.  F_i w_i >= 0 at every step end, and the slip (integral of w) has the force's sign."""
    veh = vehicle(4, resistance_force=3000.0, resistance_torque=200.0, resistance_force_per_speed=50.0)
    torques = (30000.0, 30000.0, -500.0, 45000.0)  # one axle braked lightly, one above the dry peak
    states, results = run(DRY, veh, moving(veh, 8.0), torques, DT, 0.3)
    r, J, M = PARAMS.wheel_radius, PARAMS.inertia, veh.body_mass
    for a, b, res in zip(states, states[1:], results):
        lhs = M * (b.vehicle_speed - a.vehicle_speed) + sum(J * (y - x) / r for x, y in zip(a.wheel_speed, b.wheel_speed))
        rhs = sum((DT * max(m, 0.0) - imp) / r for m, imp in zip(torques, res.wheel_impulse)) - res.vehicle_impulse
        assert lhs == pytest.approx(rhs, abs=1e-9 * DT * 1e5)
        for i in range(4):
            w = r * b.wheel_speed[i] - b.vehicle_speed
            assert b.tangential_force[i] * w >= 0.0
            assert res.slip_distance[i] * b.tangential_force[i] >= 0.0
        assert res.vehicle_impulse > 0.0 and all(x > 0.0 for x in res.wheel_impulse)  # they brake, never drive
    assert results[-1].slipping[3] == 1 and results[-1].slipping[0] == 0  # the 45 kN·m axle is past the peak
    assert sum(r.events[3] for r in results) == 1 and sum(r.events[0] for r in results) == 0


def test_the_coulomb_elements_hold_at_rest_and_never_drive():
    """At rest, a torque below M_opr leaves the wheel at exactly 0; a body whose resistance exceeds the contact
    forces stays at exactly 0; a coasting body stops at exactly 0 and stays there (never backwards)."""
    veh = vehicle(2, resistance_force=40000.0, resistance_torque=500.0)
    states, _ = run(DRY, veh, rest_state(2), (400.0, 400.0), DT, 0.05)
    assert all(s.wheel_speed == (0.0, 0.0) and s.vehicle_speed == 0.0 for s in states)
    states, _ = run(DRY, veh, rest_state(2), (3000.0, 3000.0), DT, 0.05)  # wheels turn, body held (2 F < F_opr)
    assert all(s.vehicle_speed == 0.0 for s in states) and states[-1].wheel_speed[0] > 0.0
    states, _ = run(DRY, veh, moving(veh, 0.05), (0.0, 0.0), DT, 0.2)
    v = [s.vehicle_speed for s in states]
    assert all(b <= a for a, b in zip(v, v[1:])) and v[-1] == 0.0 and min(v) == 0.0
    assert all(w == 0.0 for w in states[-1].wheel_speed)


def test_the_step_is_deterministic():
    veh = vehicle(4)
    a = run(WET, veh, moving(veh, 5.0), (30000.0,) * 4, DT, 0.05, load_transfer=(1e-7, -1e-7, 2e-7, -2e-7))
    b = run(WET, veh, moving(veh, 5.0), (30000.0,) * 4, DT, 0.05, load_transfer=(1e-7, -1e-7, 2e-7, -2e-7))
    assert a == b


def test_load_transfer_acts_on_Q():
    """With load transfer the step's force on axle i is Polach's at the load Q_i = Q (1 + c_i sum 2 F_j / Q)
    of those very forces (the fixed point), in the creep regime where F ~ K s does not depend on Q."""
    veh = WET.prepare(vehicle(2))
    c = (0.3 / PARAMS.wheel_load, -0.3 / PARAMS.wheel_load)  # c_i / Q
    grips = [WET.grip(a.params) for a in veh.axles]
    state = moving(veh, 10.0, creep=0.02)  # far past the wet peak: F ~ P = Q_i mu
    new, _ = WET.vehicle_step(veh, state, (30000.0, 30000.0), grips, DT, c)
    effort = 2 * sum(new.tangential_force)
    shares = [1 + k * effort for k in c]
    law = WET
    for i in range(2):
        p0, pinf = grips[i]
        w = PARAMS.wheel_radius * new.wheel_speed[i] - new.vehicle_speed
        from railgrip_core.model.polach import creep_force_rates
        want = creep_force_rates(w, new.vehicle_speed, p0 * shares[i], pinf * shares[i],
                                 law.constants.friction_decay, law.constants.adhesion_reduction,
                                 law.constants.slip_reduction, law.constants.kappa)[0]
        assert new.tangential_force[i] == pytest.approx(want, rel=1e-12)
    assert new.tangential_force[0] > new.tangential_force[1] * 1.1


def test_from_rest_to_200_kmh_at_10_kHz():
    """A single axle (m = 10 t, so that the run is short) from rest to 200 km/h under 30 kN·m, dry rail, at the
    default step: no oscillation (the creep and the force are smooth step to step), the force stays below the
    peak, and the end speeds agree with a 2x finer step to 1e-6 relative."""
    veh = vehicle(1, mass=10000.0)
    law = DRY
    plant = Plant(veh, 10000.0, contact=law)
    plant.reference_only = True
    target = 200.0 / 3.6
    n = 140000
    samples = plant.advance(np.full((n, 1), 30000.0), 10)
    v = samples.vehicle_speed
    assert v[-1] > target and np.all(np.diff(v) > 0.0)
    F = samples.tangential_force[:, 0]
    assert np.all(F > 0.0) and np.all(F < law.constants.friction_coefficient * PARAMS.wheel_load)
    assert not samples.slipped.any()
    # Smooth: above the regularisation the sampled force's second difference is tiny against its range (an
    # oscillating step would not be).  Where v passes MIN_SPEED the law has a kink (below it the creep velocity
    # w stays put, above it w = s v grows, so the wheel takes a little more torque to accelerate: F drops ~28 N).
    fast = F[v > 2.0 * MIN_SPEED]
    assert np.max(np.abs(np.diff(fast, 2))) < 1e-3 * (fast.max() - fast.min())
    finer = Plant(veh, 20000.0, contact=law)
    finer.reference_only = True
    f = finer.advance(np.full((2 * n, 1), 30000.0), 20)
    assert f.vehicle_speed[-1] == pytest.approx(v[-1], rel=1e-6)
    assert f.wheel_speed[-1, 0] == pytest.approx(samples.wheel_speed[-1, 0], rel=1e-6)


def test_slip_state_in_braking_is_past_the_peak_too():
    """F is odd in w: a brake below the peak leaves slip_state 0, one above it locks the wheel into macro-slip."""
    veh = vehicle(2)
    _, light = run(DRY, veh, moving(veh, 10.0), (-10000.0, -10000.0), DT, 0.05)
    assert not any(any(r.slipping) or any(r.events) for r in light)
    states, hard = run(DRY, veh, moving(veh, 10.0), (-60000.0, -10000.0), DT, 0.1)
    assert hard[-1].slipping == (1, 0) and sum(r.events[0] for r in hard) == 1
    w = PARAMS.wheel_radius * states[-1].wheel_speed[0] - states[-1].vehicle_speed
    assert w < -0.5 and states[-1].tangential_force[0] < 0.0


def test_near_rest_where_newton_cycles_the_bracketed_solve_takes_the_stage(monkeypatch):
    """A long step (1 ms) from rest with one wheel braked, one turning and one driven hard: semismooth Newton
    cycles between the Coulomb elements' pieces; the nested bisection solves the stage (its residual at
    round-off) and the momentum balance holds as for every step."""
    import railgrip_core.model.polach_step as ps
    from railgrip_core.model.solver import _coulomb
    used = []
    original = ps._stage_bracketed

    def counted(ax, w_hat, k, w_bound, v_hat, c_v, v_bound, bounds):
        ws, v, forces, rates = out = original(ax, w_hat, k, w_bound, v_hat, c_v, v_bound, bounds)
        used.append(max([abs(v - _coulomb(v_hat + c_v * sum(forces), v_bound))]
                        + [abs(ax.r[i] * (ws[i] - _coulomb(w_hat[i] - k[i] * forces[i], w_bound[i])))
                           for i in range(ax.n)]))
        return out

    monkeypatch.setattr(ps, "_stage_bracketed", counted)
    veh = vehicle(3, resistance_force=3000.0)
    state = VehicleState(0.0, (0.0, 0.175, 0.0), (0.0, 0.0, 0.0))
    torques = (-40000.0, -11000.0, 74000.0)
    dt = 1e-3
    states, results = run(DRY, veh, state, torques, dt, 0.005, load_transfer=(1e-7, 0.0, -1e-7))
    assert used and max(used) < 1e-12
    r, J, M = PARAMS.wheel_radius, PARAMS.inertia, veh.body_mass
    for a, b, res in zip(states, states[1:], results):
        lhs = M * (b.vehicle_speed - a.vehicle_speed) + sum(J * (y - x) / r for x, y in zip(a.wheel_speed, b.wheel_speed))
        rhs = sum((dt * max(m, 0.0) - imp) / r for m, imp in zip(torques, res.wheel_impulse)) - res.vehicle_impulse
        assert lhs == pytest.approx(rhs, abs=1e-6)
        assert all(math.isfinite(x) for x in (b.vehicle_speed, *b.wheel_speed, *b.tangential_force))
