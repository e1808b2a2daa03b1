"""The Plant-contract bridge (SingleAxlePlant) against the Simulator it wraps, and the closed loop on several
axles (independent single axles stacked behind the contract: a stand-in for the vehicle, no shared body)."""

from __future__ import annotations

import numpy as np
import pytest

from railgrip_core.control import controller_from_mapping
from railgrip_core.control.loop import profile_demand, run_closed_loop
from railgrip_core.control.single_axle import SingleAxlePlant
from railgrip_core.studies.study import OpenLoop
from railgrip_core.model.params import load_params_file
from railgrip_core.model.profiles import TorqueProfile
from railgrip_core.model.solver import Simulator
from railgrip_core.model.vehicle_samples import VehicleSamples

from conftest import PARAMS

P = load_params_file(PARAMS)


def test_the_bridge_gives_the_simulators_samples():
    torques = TorqueProfile.from_pairs([[0.0, 0.0], [5.0, 27000.0]]).step_means(60000, 1e-4)
    sim = Simulator(P).advance(torques, 10)
    plant = SingleAxlePlant(P)
    parts = [plant.advance(torques[i:i + 5000, None], 10) for i in range(0, 60000, 5000)]
    s = VehicleSamples.concat(parts)
    for ours, theirs in [(s.wheel_speed[:, 0], sim.wheel_speed), (s.vehicle_speed, sim.vehicle_speed),
                         (s.tangential_force[:, 0], sim.tangential_force), (s.slipped[:, 0], sim.slipped),
                         (s.slip_velocity[:, 0], sim.slip_velocity), (s.applied_torque[:, 0], sim.applied_torque),
                         (s.measured_wheel_speed[:, 0], sim.wheel_speed), (s.measured_vehicle_speed, sim.vehicle_speed),
                         (s.time_ns, sim.time_ns)]:
        np.testing.assert_array_equal(ours, theirs)
    np.testing.assert_array_equal(s.demand[:, 0], torques[9::10])
    assert np.all(s.adhesion_force == P.adhesion_force) and sim.slipped.any()
    # positions: the trapezoidal rule over the samples, across the advance boundaries
    h = 1e-3
    v = np.concatenate(([0.0], sim.vehicle_speed))
    np.testing.assert_allclose(s.vehicle_position, np.cumsum(0.5 * h * (v[1:] + v[:-1])), rtol=1e-12)
    w = np.concatenate(([0.0], sim.wheel_speed))
    np.testing.assert_allclose(s.wheel_angle[:, 0], np.cumsum(0.5 * h * (w[1:] + w[:-1])), rtol=1e-12)


def test_the_bridge_changes_the_grip_at_the_given_time():
    plant = SingleAxlePlant(P, adhesion_changes=[(0.5, {"adhesion_force": 15000.0, "sliding_force": 9000.0})])
    s = VehicleSamples.concat([plant.advance(np.zeros((1000, 1)), 10) for _ in range(10)])
    np.testing.assert_array_equal(s.adhesion_force[:, 0], np.where(s.t <= 0.5 + 1e-9, 22000.0, 15000.0))
    with pytest.raises(ValueError, match="shape"):
        plant.advance(np.zeros((10, 2)), 10)


class Stacked:
    """N single axles side by side behind the Plant contract (no shared body: each carries its own mass)."""

    def __init__(self, plants):
        self.plants = plants
        self.n_axles = len(plants)
        self.wheel_radius = tuple(p.wheel_radius[0] for p in plants)

    dt = property(lambda self: self.plants[0].dt)
    time_ns = property(lambda self: self.plants[0].time_ns)

    def advance(self, demands, per):
        parts = [p.advance(demands[:, [i]], per) for i, p in enumerate(self.plants)]
        axle = lambda f: np.concatenate([getattr(s, f) for s in parts], axis=1)  # noqa: E731
        first = parts[0]
        return VehicleSamples(first.time_ns, first.vehicle_speed, first.vehicle_position, axle("wheel_speed"),
                              axle("wheel_angle"), axle("tangential_force"), axle("adhesion_force"),
                              axle("slip_velocity"), axle("slipped"), axle("applied_torque"), axle("demand"),
                              axle("measured_wheel_speed"), first.measured_vehicle_speed)


DOCS = [{"type": "reduce_on_slip", "defaults": "exact_sensor"}, {"type": "slip_speed", "defaults": "exact_sensor"}, {"type": "observer", "defaults": "exact_sensor", "inertia": P.inertia}]


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: d["type"])
def test_n_identical_axles_get_the_single_axle_commands(doc):
    """Three identical axles behind the contract: every column of commands is the single-axle run's, bit for bit."""
    demand = TorqueProfile.from_pairs([[0.0, 0.0], [4.0, 20000.0]])
    patch = [(6.0, {"adhesion_force": 15000.0, "sliding_force": 9000.0})]

    def run(plant):
        return run_closed_loop(plant, controller_from_mapping(doc), profile_demand(demand, 1e-3), 8.0, 1000.0)

    one = run(SingleAxlePlant(P, adhesion_changes=patch))
    three = run(Stacked([SingleAxlePlant(P, adhesion_changes=patch) for _ in range(3)]))
    for k in range(3):
        np.testing.assert_array_equal(three.samples.demand[:, k], one.samples.demand[:, 0])
    assert three.driver_demand.shape == (8000, 3)


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: d["type"])
def test_each_axle_is_controlled_on_its_own(doc):
    """Axle 1 spins up, axle 2 rolls in creep under the same demand: only axle 1's command falls."""
    from railgrip_core.control import Measurement

    ctrl = controller_from_mapping(doc)
    r, v, demand = P.wheel_radius, 10.0, 20000.0
    last = (demand, demand)
    for j in range(30):
        t = 0.01 * (j + 1)
        spin = 0.3 + (3.0 * (t - 0.1) if t > 0.1 else 0.0)  # axle 1's slip speed grows at 3 m/s^2 from 0.1 s
        m = Measurement(t=t, wheel_speed=((v + spin) / r, (v + 0.3) / r), vehicle_speed=v, demand=(demand, demand),
                        last_command=last, wheel_radius=(r, r))
        last = ctrl.command(m)
    assert last[0] < 0.9 * demand and last[1] == pytest.approx(demand, rel=0.02)


def test_low_pass_and_derivative_do_not_depend_on_the_rate():
    """Step response of the low-pass and the filtered slope of a ramp, sampled at 1 ms and 10 ms: both are the
    continuous responses at the samples (the lag is discretised exactly per interval)."""
    from railgrip_core.control.signals import Derivative, LowPass

    assert LowPass(0.0)(0.5, 3.25) == 3.25
    for h in (1e-3, 1e-2):
        lp = LowPass(0.1)
        lp(0.0, 0.0)
        for t in np.arange(1, round(0.3 / h) + 1) * h:
            lp(t, 1.0)
        assert lp.value == pytest.approx(1.0 - np.exp(-0.3 / 0.1), rel=1e-9)
        d = Derivative(0.1)
        for t in np.arange(0, round(0.3 / h) + 1) * h:
            d(t, 2.0 * t)  # slope 2 from the second sample on; the filtered rate starts at 0 there
        assert d.value == pytest.approx(2.0 * (1.0 - np.exp(-0.3 / 0.1)), rel=1e-9)


class NoisyReference:
    """A plant whose speed reference reads the true speed with white relative noise (seeded)."""

    def __init__(self, plant, noise, seed=1):
        self.plant, self.noise, self.rng = plant, noise, np.random.default_rng(seed)
        self.n_axles, self.wheel_radius = plant.n_axles, plant.wheel_radius

    dt = property(lambda self: self.plant.dt)
    time_ns = property(lambda self: self.plant.time_ns)

    def advance(self, demands, per):
        import dataclasses

        s = self.plant.advance(demands, per)
        noisy = s.measured_vehicle_speed * (1.0 + self.noise * self.rng.normal(size=len(s)))
        return dataclasses.replace(s, measured_vehicle_speed=noisy)


def test_the_observer_holds_with_a_noisy_speed_reference_once_filtered():
    """1 % white noise on v_ref (docs/control.md, "With sensor noise"): filtered over 0.2 s the observer keeps
    its figures (measured 93.06 % above the limit, re-adhesion 0.04 s on the patch)."""
    from railgrip_core.studies.study import cases, run_metrics

    doc = {"type": "observer", "defaults": "exact_sensor", "inertia": P.inertia, "speed_filter_time": 0.2}
    for name, (demand, duration, changes) in cases(P).items():
        plant = NoisyReference(SingleAxlePlant(P, adhesion_changes=changes), 0.01)
        run = run_closed_loop(plant, controller_from_mapping(doc), profile_demand(demand, 1e-3), duration, 1000.0)
        (m,) = run_metrics(P, run)
        assert m.longest_vibration <= 1.0 and m.readhesion_time <= 0.1 and m.peak_slip_speed < 0.6, name
        assert m.utilisation >= (0.9 if name.startswith("above") else 0.83), name
