"""The whole vehicle (railgrip_core.model.vehicle, railgrip_core.model.plant): N axles on one body.

Oracles: the single-axle solver (N identical axles on N*m are N copies of it), the reference step against the
fast path (bit for bit), the momentum balance (contact forces cancel exactly), invariants per axle, and
convergence under step refinement.
"""

import dataclasses

import numpy as np
import pytest

from railgrip_core.errors import ScenarioError
from railgrip_core.model.params import load_params_file
from railgrip_core.model.plant import Plant
from railgrip_core.model.profiles import TorqueProfile
from railgrip_core.runs.scenario import load_scenario, make_plant, scenario_from_doc, simulate, simulate_vehicle
from railgrip_core.model.solver import Simulator, State
from railgrip_core.model.vehicle import Wheelset, Vehicle, VehicleState, vehicle_step

PARAMS = load_params_file("config/emu_bo2222bo.yaml")
PAPER = load_scenario("config/scenarios/paper_emu.yaml")
BRAKING = load_scenario("config/scenarios/braking.yaml")
DT = 1e-4


def identical_vehicle(n, p=PARAMS):
    return Vehicle(n * p.mass, tuple(Wheelset(p, position=2.5 * i) for i in range(n)))


def run_plant(vehicle, torques, state=None, steps_per_sample=10):
    plant = Plant(vehicle, 1.0 / DT, state)
    demands = np.repeat(np.asarray(torques)[:, None], vehicle.n_axles, axis=1)
    return plant.advance(demands, steps_per_sample), plant


@pytest.mark.parametrize("scenario", [PAPER, BRAKING], ids=["paper", "braking"])
@pytest.mark.parametrize("n_axles", [1, 4])
def test_identical_axles_on_n_times_the_mass_are_the_single_axle(scenario, n_axles):
    """N identical axles, the same torque, M_v = N m: every axle runs exactly the single-axle model."""
    single, sim = simulate(scenario)
    steps = len(single) * scenario.steps_per_sample
    v, w, T = scenario.initial_state
    state = VehicleState(v, (w,) * n_axles, (T,) * n_axles)
    out, plant = run_plant(identical_vehicle(n_axles, scenario.params),
                           scenario.torque.step_means(steps, DT), state)
    np.testing.assert_allclose(out.vehicle_speed, single.vehicle_speed, rtol=0, atol=1e-9)
    for i in range(n_axles):
        assert np.array_equal(out.slipped[:, i], single.slipped), "the same periods slip"
        assert plant.onsets[i] == sim.onsets[0]
        np.testing.assert_allclose(plant.onset_times[i], sim.onset_times[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(out.wheel_speed[:, i], single.wheel_speed, rtol=0, atol=1e-8)
        np.testing.assert_allclose(out.tangential_force[:, i], single.tangential_force, rtol=0, atol=1e-3)
        np.testing.assert_allclose(np.cumsum(out.slip_velocity[:, i]), np.cumsum(single.slip_velocity), rtol=0,
                                   atol=1e-9)


def test_fast_path_and_reference_step_agree_bit_for_bit():
    vehicle = Vehicle(3 * PARAMS.mass * 1.1, (Wheelset(PARAMS), Wheelset(PARAMS.replace(inertia=1400.0), 2.5),
                                              Wheelset(PARAMS.replace(adhesion_force=21000.0), 9.0)))
    torques = PAPER.torque.step_means(60000, DT)
    fast, _ = run_plant(vehicle, torques)
    slow_plant = Plant(vehicle, 1.0 / DT)
    slow_plant.reference_only = True  # every step through vehicle_step
    slow = slow_plant.advance(np.repeat(torques[:, None], 3, axis=1), 10)
    assert fast.slipped.any()
    for name in ("vehicle_speed", "wheel_speed", "tangential_force", "slip_velocity", "slipped"):
        assert np.array_equal(getattr(fast, name), getattr(slow, name)), name


@pytest.mark.parametrize("name", ["emu_full_wet_patch", "emu_full_load_transfer"])
def test_compiled_loop_and_python_path_agree_bit_for_bit(name):
    """The steps through the numba-compiled loop (railgrip_core.model.stick_loop: all-adhering and slipping steps) and
    through the pure-Python path give the same bits: drive lag and power limit, track edges, load transfer,
    slips and their onset times, sampling."""
    pytest.importorskip("numba")
    from railgrip_core.model import stick_loop
    if stick_loop.compiled() is None:
        pytest.skip("the compiled loop is switched off (RAILGRIP_NUMBA=0)")
    scenario = dataclasses.replace(load_scenario(f"config/scenarios/{name}.yaml"), duration=8.0 if "wet" in name else 5.0)
    runs = []
    for compiled in (True, False):
        plant = make_plant(scenario)
        plant.use_compiled = compiled
        per = scenario.steps_per_sample
        runs.append((plant.advance(scenario.demands(scenario.n_samples() * per, plant.dt), per), plant))
    (fast, fast_plant), (slow, slow_plant) = runs
    assert fast.slipped.any()
    for field in fast.__dataclass_fields__:
        assert np.array_equal(getattr(fast, field), getattr(slow, field)), field
    for attr in ("state", "position", "angles", "onsets", "onset_times", "slip_distance", "wheel_impulse",
                 "vehicle_impulse", "drive_impulse"):
        assert getattr(fast_plant, attr) == getattr(slow_plant, attr), attr


@pytest.mark.parametrize("case", ["traction", "braking_with_resistances"])
def test_momentum_balance_to_round_off(case):
    """sum_i J_i w_i / r_i + M_v v = integral of sum (M_i - brake - M_opr)/r_i - F dt: the T_i cancel exactly."""
    ps = [PARAMS, PARAMS.replace(inertia=1300.0, adhesion_force=20000.0), PARAMS.replace(wheel_radius=0.45)]
    v0, profile = 0.0, PAPER.torque
    if case == "braking_with_resistances":
        ps = [p.replace(resistance_force=2000.0, resistance_torque=150.0, resistance_force_per_speed=30.0,
                        resistance_force_per_speed_squared=6.0) for p in ps]
        v0 = 15.0
        profile = TorqueProfile.from_pairs([[0, 0], [1, -40000], [6, -40000], [7, 5000]])
    vehicle = Vehicle(150000.0, tuple(Wheelset(p, 3.0 * i) for i, p in enumerate(ps)))
    state = VehicleState(v0, tuple(v0 / p.wheel_radius for p in ps), (0.0,) * 3)
    out, plant = run_plant(vehicle, profile.step_means(80000, DT), state)
    assert out.slipped.any()
    def momentum(v, ws):
        return vehicle.body_mass * v + sum(p.inertia * w / p.wheel_radius for p, w in zip(ps, ws))
    impulses = sum((d - wi) / p.wheel_radius for p, d, wi in zip(ps, plant.drive_impulse, plant.wheel_impulse))
    expected = momentum(v0, state.wheel_speed) + impulses - plant.vehicle_impulse
    got = momentum(plant.state.vehicle_speed, plant.state.wheel_speed)
    scale = sum(abs(x) for x in plant.drive_impulse) + sum(abs(x) for x in plant.wheel_impulse) + 1.0
    assert got == pytest.approx(expected, rel=1e-11, abs=1e-10 * scale)


def test_invariants_per_axle_along_a_run_with_different_axles():
    vehicle = Vehicle(3 * PARAMS.mass, (Wheelset(PARAMS.replace(adhesion_force=19000.0, sliding_force=12000.0)),
                                        Wheelset(PARAMS, 2.5), Wheelset(PARAMS.replace(creep_beta=9e-7), 9.0)))
    state = VehicleState(0.0, (0.0,) * 3, (0.0,) * 3)
    t0s = [a.params.adhesion_force for a in vehicle.axles]
    t01s = [a.params.sliding_force for a in vehicle.axles]
    events = [0, 0, 0]
    for m in PAPER.torque.step_means(60000, DT):
        new, res = vehicle_step(vehicle, state, (m, m, m), list(zip(t0s, t01s)), DT)
        for i in range(3):
            assert abs(new.tangential_force[i]) <= t0s[i]
            if res.events[i] == 0:
                assert res.slip_distance[i] == 0.0  # exactly 0.0 while adhering
            else:
                events[i] += res.events[i]
                assert res.slip_distance[i] * new.tangential_force[i] > 0.0  # friction does no positive work
                beta = vehicle.axles[i].params.creep_beta
                assert res.slip_distance[i] == pytest.approx(res.events[i] * beta * (t0s[i] - t01s[i]), rel=1e-12)
        state = new
    assert events[0] > events[1] > 0, "the axle with the least grip slips most"


def test_a_brake_locks_one_wheel_while_the_others_roll():
    """One wheel locked by its brake (a Coulomb element holding) while the body and the others keep moving."""
    vehicle = identical_vehicle(2)
    v0 = 20.0
    state = VehicleState(v0, (v0 / PARAMS.wheel_radius,) * 2, (0.0, 0.0))
    plant = Plant(vehicle, 1.0 / DT, state)
    n = 30000
    demands = np.zeros((n, 2))
    demands[:, 0] = TorqueProfile.from_pairs([[0, 0], [0.5, -60000], [3, -60000]]).step_means(n, DT)
    out = plant.advance(demands, 10)
    assert out.wheel_speed[:, 0].min() == 0.0 and np.all(out.wheel_speed >= 0.0)
    assert out.wheel_speed[-1, 1] > 0.0
    assert np.all(np.diff(out.vehicle_speed) <= 1e-12)
    assert plant.onsets[0] > 0 and plant.slip_distance[0] < 0.0 and plant.onsets[1] == 0


def test_rest_stays_rest():
    vehicle = identical_vehicle(3, PARAMS.replace(resistance_force=3000.0, resistance_torque=200.0))
    out, _ = run_plant(vehicle, [0.0] * 1000 + [150.0] * 1000 + [-5000.0] * 1000)
    assert np.all(out.vehicle_speed == 0.0) and np.all(out.wheel_speed == 0.0)
    assert np.all(out.tangential_force == 0.0)


def test_identical_inputs_give_identical_arrays():
    vehicle = identical_vehicle(2)
    a, _ = run_plant(vehicle, PAPER.torque.step_means(50000, DT))
    b, _ = run_plant(vehicle, PAPER.torque.step_means(50000, DT))
    for name in a.__dataclass_fields__:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


# --- load transfer ---------------------------------------------------------------------------------------------

LOAD_TRANSFER = {"parameters": "emu_bo2222bo.yaml", "duration": 6.0,
                 "vehicle": {"axles": [{"position": 0.0}, {"position": 2.5}, {"position": 68.0},
                                       {"position": 70.5}],
                             "load_transfer": [-0.04, -0.04, 0.04, 0.04]},
                 "torque": [[0.0, 0.0], [4.5, 23000.0], [5.5, 13500.0]]}


def load_transfer_run(rate=10000.0, **changes):
    doc = {**LOAD_TRANSFER, "physics_rate": rate, **changes}
    return simulate_vehicle(scenario_from_doc(doc, "config", "<load transfer>"))


def test_load_transfer_the_unloaded_axles_slip_first():
    samples, plant = load_transfer_run()
    first = [times[0] for times in plant.onset_times]
    assert first[0] == first[1] < first[2] == first[3], first
    # the grip under each axle follows its load: T0_i = T0 (1 + c_i sum 2 T_j / Q)
    k = 3000  # 3 s, all adhering
    effort = 2.0 * samples.tangential_force[k - 1].sum()
    expected = PARAMS.adhesion_force * (1.0 + np.array([-0.04, -0.04, 0.04, 0.04]) * effort / PARAMS.wheel_load)
    np.testing.assert_allclose(samples.adhesion_force[k], expected, rtol=1e-3)


def test_load_transfer_onset_converges_at_second_order(capsys):
    """The loads are solved in the step (the limit uses the forces being tested), so the onset of the unloaded
    axle is located to round-off and the run keeps the method's second order."""
    rates = [10000.0, 20000.0, 40000.0, 80000.0]
    runs = [load_transfer_run(rate, duration=4.5) for rate in rates]
    firsts = [plant.onset_times[0][0] for _, plant in runs]
    speeds = [samples.vehicle_speed[-1] for samples, _ in runs]
    report = []
    for name, xs in (("onset", firsts), ("final v", speeds)):
        err = np.abs(np.array(xs[:-1]) - xs[-1])
        orders = np.log2(err[:-1] / err[1:])
        report.append(f"load transfer {name} errors {err} -> orders {orders}")
        assert np.all(np.diff(err) < 0) and np.all(orders > 1.7), report[-1]
    with capsys.disabled():
        print("\n" + "\n".join(report))


# --- the scenario keys -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("change, field", [
    ({"vehicle": {"axles": [{"position": 0.0}, {"position": -1.0}]}}, "vehicle.axles[1].position"),
    ({"vehicle": {"axles": [{"position": 5.0}, {"position": 1.0}]}}, "vehicle.axles[1].position"),
    ({"vehicle": {"axles": [{}, {"position": 2.0}], "load_transfer": [0.1, 0.05]}}, "vehicle.load_transfer"),
    ({"vehicle": {"axles": [{}, {"position": 2.0}], "load_transfer": [0.1]}}, "vehicle.load_transfer"),
    ({"vehicle": {"axles": [{"positon": 0.0}]}}, "vehicle.axles[0].positon"),
    ({"vehicle": {"axles": [{"inertia": -3.0}]}}, "vehicle.axles[0].inertia"),
    ({"vehicle": {"mass": 0.0}}, "vehicle.mass"),
    ({"vehicle": {"wheels": 4}}, "vehicle.wheels"),
    ({"vehicle": {"axles": [{}, {"position": 2.0}]}, "torque_per_axle": [[[0.0, 1.0]]]}, "torque_per_axle"),
    ({"torque_per_axle": [[[0.0, 1.0]]]}, "torque_per_axle"),
    ({"vehicles": {}}, "vehicles"),
])
def test_bad_vehicle_keys_are_named_errors(change, field):
    doc = {"parameters": "emu_bo2222bo.yaml", "duration": 1.0, "torque": [[0.0, 0.0]], **change}
    if "torque_per_axle" in change and "vehicle" not in change:
        del doc["torque"]
        doc["vehicle"] = {"axles": [{}, {"position": 2.0}, {"position": 4.0}]}
    with pytest.raises(ScenarioError) as err:
        scenario_from_doc(doc, "config", "<bad>")
    assert f"`{field}`" in str(err.value)


def test_torque_per_axle_gives_each_axle_its_demand():
    doc = {"parameters": "emu_bo2222bo.yaml", "duration": 0.5,
           "vehicle": {"axles": [{}, {"position": 2.5}]},
           "torque_per_axle": [[[0.0, 1000.0]], [[0.0, 0.0], [0.5, 5000.0]]]}
    samples, _ = simulate_vehicle(scenario_from_doc(doc, "config", "<per axle>"))
    np.testing.assert_allclose(samples.applied_torque[:, 0], 1000.0, rtol=1e-12)
    np.testing.assert_allclose(samples.applied_torque[:, 1], 5000.0 * (samples.t - 0.5e-4) / 0.5, rtol=1e-9)


# --- adhesion along the track ----------------------------------------------------------------------------------

WET_PATCH = scenario_from_doc(load_scenario("config/scenarios/emu_full_wet_patch.yaml").raw, "config/scenarios",
                              "emu_full_wet_patch.yaml")


def short_patch_doc(rate, duration=3.8):
    """Four axles (a short vehicle, so all meet the patch soon) entering a wet patch at 5 m from 3 m/s."""
    return {"parameters": "emu_bo2222bo.yaml", "duration": duration, "physics_rate": rate,
            "initial_state": {"vehicle_speed": 3.0, "wheel_speed": 3.0 / 0.42},
            "vehicle": {"axles": [{"position": 0.0}, {"position": 2.5}, {"position": 6.0}, {"position": 8.5}]},
            "track": [{"from": 5.0, "to": 400.0, "factor": 0.6}],
            "torque": [[0.0, 0.0], [0.3, 16000.0], [9.0, 16000.0]]}


def entry_time(samples, distance):
    """The time the leading axle's position x(t) reaches `distance` [m], interpolated between samples."""
    return float(np.interp(distance, samples.vehicle_position, samples.t))


def test_each_axle_slips_when_its_position_reaches_the_patch():
    samples, plant = simulate_vehicle(WET_PATCH)
    start = WET_PATCH.track.segments[0].start
    firsts = [times[0] for times in plant.onset_times]
    assert firsts == sorted(firsts) and len(set(firsts)) == 4, "the leading axle first, the others in axle order"
    for axle, first in zip(WET_PATCH.vehicle.axles, firsts):
        assert first == pytest.approx(entry_time(samples, start + axle.position), abs=2e-6)
        assert first > 0.5  # the demand alone (16 kN·m < 21.6 kN·m on the dry rail) never slips
    # on the patch the limit under the axle is the patch's
    k = int(np.searchsorted(samples.t, firsts[0])) + 1
    assert samples.adhesion_force[k, 0] == pytest.approx(0.6 * PARAMS.adhesion_force)
    assert samples.adhesion_force[k, 3] == PARAMS.adhesion_force


def test_four_axles_on_a_wet_patch_converge_at_second_order(capsys):
    rates = [10000.0, 20000.0, 40000.0, 80000.0]
    runs = [simulate_vehicle(scenario_from_doc(short_patch_doc(rate), "config", "<patch>")) for rate in rates]
    report = []
    for i in range(4):
        firsts = [plant.onset_times[i][0] for _, plant in runs]
        err = np.abs(np.array(firsts[:-1]) - firsts[-1])
        orders = np.log2(err[:-1] / err[1:])
        report.append(f"axle {i + 1} onset errors {err} s -> orders {orders}")
        assert np.all(err < 1e-6) and np.all(orders > 1.7), report[-1]  # the entry is located inside the step
    v_end = [samples.vehicle_speed[-1] for samples, _ in runs]
    err = np.abs(np.array(v_end[:-1]) - v_end[-1])
    orders = np.log2(err[:-1] / err[1:])
    report.append(f"final v errors {err} m/s -> orders {orders}")
    with capsys.disabled():
        print("\n" + "\n".join(report))
    assert all(plant.onsets[i] > 3 for _, plant in runs for i in range(4)), "all four axles stick-slip"
    assert np.all(np.diff(err) < 0) and np.all(orders > 1.7), report[-1]


# --- the batch path: bag, toolkit, re-simulation ---------------------------------------------------------------

def test_a_vehicle_bag_from_simulate_resimulates_bit_for_bit_and_reads_per_axle(tmp_path):
    from railgrip_core.runs.batch import run_to_bag
    from railgrip_core.testing import assert_matches_resimulation, assert_slips_before, load_run, onset_time

    scenario = scenario_from_doc(short_patch_doc(10000.0, duration=2.5), "config", "<patch>")
    samples, plant = run_to_bag(scenario, tmp_path / "patch.mcap")
    run = load_run(tmp_path / "patch.mcap")
    assert run.n_axles == 4 and run.layout == "vehicle"
    assert assert_matches_resimulation(run) == "scenario"
    assert onset_time(run, axle=1) == pytest.approx(plant.onset_times[0][0], abs=1e-3)
    assert_slips_before(run, first=1, then=2)
    np.testing.assert_array_equal(run.axle(2).wheel_speed, samples.wheel_speed[:, 1])
    np.testing.assert_array_equal(run.vehicle_position, samples.vehicle_position)
    # and the comparison does see a difference of one ulp-sized change on one axle
    from railgrip_core.runs.resim import resimulate_vehicle
    from railgrip_core.runs.vehicle_resim import vehicle_differences
    again = resimulate_vehicle(run, "scenario")
    nudged = again.wheel_speed.copy()
    nudged[100, 2] = np.nextafter(nudged[100, 2], np.inf)
    problems = vehicle_differences(run, dataclasses.replace(again, wheel_speed=nudged))
    assert problems == ["axle 3 wheel_speed: differs at 1 periods, first at t = 0.1010 s"]
