"""The compiled Polach loop (railgrip_core.model.polach_loop) against the pure-Python reference step
(polach_step.polach_vehicle_step through `Plant.reference_only`), bit for bit over whole runs.

The runs cover what the loop does itself and what it hands back to Python: a start from rest (the MIN_SPEED
regularisation, the Coulomb elements holding), rolling starts on the wet and dry sets, a spin-up onto the
falling branch, braking, a track patch (its edges are split in Python), load transfer, the drive's lag and
power limit, tooth-wheel sensors (their per-step angles), 1 and 4 axles, and a run advanced in blocks.
"""

import numpy as np
import pytest

import railgrip_core.model.polach_step as polach_step
from railgrip_core.model.plant import Plant
from railgrip_core.runs.scenario import make_plant, scenario_from_doc, simulate_vehicle

pytest.importorskip("numba")

CONTACT = {"model": "polach", "contact_stiffness": 2.08575e13, "semi_axes": [0.006, 0.006]}
FOUR = [{"position": 0.0}, {"position": 2.5}, {"position": 8.0}, {"position": 10.5}]
FIELDS = ("time_ns", "vehicle_speed", "vehicle_position", "wheel_speed", "wheel_angle", "tangential_force",
          "adhesion_force", "slip_velocity", "slipped", "applied_torque", "measured_wheel_speed",
          "measured_vehicle_speed")


def doc(axles, preset="wet", speed=1.0, torque=16000.0, duration=0.3, **keys):
    d = {"parameters": "emu_bo2222bo.yaml", "duration": duration, "physics_rate": 10000.0, "publish_rate": 500.0,
         "initial_state": {"vehicle_speed": speed, "wheel_speed": speed / 0.42, "tangential_force": 0.0},
         "vehicle": {"axles": axles}, "contact": {**CONTACT, "preset": preset},
         "torque": [[0.0, 0.0], [0.05, torque], [10.0, torque]]}
    d.update(keys)
    return d


CASES = {
    "4 axles, wet, track patch, load transfer, drive, sensors": doc(
        FOUR, speed=1.0, torque=20000.0, duration=0.4,
        vehicle={"axles": FOUR, "load_transfer": [-0.0659, 0.0541, -0.0541, 0.0659]},
        drive={"time_constant": 0.02, "max_power": 500000.0},
        track=[{"from": 0.05, "to": 0.25, "factor": 0.6}, {"from": 0.3, "to": 0.4, "preset": "dry"}],
        sensors={"pulses_per_rev": 100, "speed_noise": 0.01, "seed": 3}),
    "1 axle, dry, from rest": doc([{"position": 0.0}], preset="dry", speed=0.0, torque=30000.0, duration=0.4),
    "1 axle, wet, spin-up onto the falling branch": doc([{"position": 0.0}], speed=5.0, torque=40000.0),
    "4 axles, dry, braking into macro-slip": doc(
        FOUR, preset="dry", speed=10.0, torque=-60000.0, duration=0.25,
        vehicle={"axles": FOUR, "load_transfer": [-0.0659, 0.0541, -0.0541, 0.0659]}),
}


def run(d, reference: bool, monkeypatch):
    """The run's samples and the plant, through the compiled loop or the reference step; counts the steps the
    reference step took."""
    calls = []
    original = polach_step.polach_vehicle_step

    def counted(*args):
        calls.append(1)
        return original(*args)

    monkeypatch.setattr(polach_step, "polach_vehicle_step", counted)
    monkeypatch.setattr(Plant, "reference_only", reference)
    samples, plant = simulate_vehicle(scenario_from_doc(d, "config", "<polach loop>"))
    return samples, plant, len(calls)


def assert_same_run(a, pa, b, pb):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("onsets", "onset_times", "slip_distance", "drive_impulse", "wheel_impulse", "vehicle_impulse",
                 "position", "angles", "step_count"):
        assert getattr(pa, name) == getattr(pb, name), name
    assert pa.state == pb.state


@pytest.mark.parametrize("case", list(CASES))
def test_the_compiled_loop_is_the_reference_bit_for_bit(case, monkeypatch):
    d = CASES[case]
    fast, plant_fast, python_steps = run(d, False, monkeypatch)
    ref, plant_ref, reference_steps = run(d, True, monkeypatch)
    assert_same_run(fast, plant_fast, ref, plant_ref)
    n_steps = round(d["duration"] * d["physics_rate"])
    assert reference_steps >= n_steps
    # the loop took the steps itself: Python takes only those that may reach a track edge (a few per edge)
    assert python_steps <= 4 * 2 * len(d.get("track", [])) * len(d["vehicle"]["axles"])


def test_the_runs_leave_the_rising_branch():
    """The cases are not all quiet adhesion: the spin-up and the braking pass the peak (slip_state 1)."""
    for case in ("1 axle, wet, spin-up onto the falling branch", "4 axles, dry, braking into macro-slip"):
        samples, _ = simulate_vehicle(scenario_from_doc(CASES[case], "config", "<polach loop>"))
        assert samples.slipped.any(), case


def test_a_run_in_blocks_is_the_run_in_one(monkeypatch):
    """A closed loop advances one publish period at a time: the loop resumes mid-run with the same bits."""
    sc = scenario_from_doc(CASES["4 axles, wet, track patch, load transfer, drive, sensors"], "config", "<b>")
    whole, _ = simulate_vehicle(sc)
    plant = make_plant(sc)
    step = sc.steps_per_sample
    demands = sc.demands(sc.n_samples() * step, plant.dt, first_step=0)
    parts = [plant.advance(demands[k:k + 40 * step], step) for k in range(0, len(demands), 40 * step)]
    for name in ("wheel_speed", "tangential_force", "slip_velocity", "slipped", "vehicle_speed"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, name) for p in parts]), getattr(whole, name))


def test_the_compiled_step_takes_the_bracketing_solve_as_the_reference(monkeypatch):
    """Near rest with long steps (1 ms), one wheel braked, one turning, one driven hard, load transfer: Newton
    cycles and the nested bisection solves the stages (tests/test_polach_step.py).  The compiled step
    (`polach_loop.polach_step`) gives the reference's bits step after step."""
    from railgrip_core.model import polach_loop
    from railgrip_core.model.params import load_params_file
    from railgrip_core.model.polach import Polach, polach_constants
    from railgrip_core.model.vehicle import MIN_LOAD_SHARE, Vehicle, VehicleState, Wheelset

    p = load_params_file("config/emu_bo2222bo.yaml").replace(resistance_force=3000.0)
    law = Polach(polach_constants({**CONTACT, "preset": "dry"}))
    veh = law.prepare(Vehicle(3 * p.mass, tuple(Wheelset(p, position=2.5 * i) for i in range(3))))
    grips = [law.grip(a.params) for a in veh.axles]
    transfer = (1e-7, 0.0, -1e-7)
    torques = (-40000.0, -11000.0, 74000.0)
    dt = 1e-3
    bracketed = []
    original = polach_step._stage_bracketed
    monkeypatch.setattr(polach_step, "_stage_bracketed", lambda *a: bracketed.append(1) or original(*a))
    step = polach_loop.compiled_step()
    axles, body = law.stick_constants(veh, dt)
    axles, body = np.array(axles), np.array(body)
    t0s, t01s = np.array([g[0] for g in grips]), np.array([g[1] for g in grips])
    wk = np.empty((polach_loop._ROWS, 3))
    out = [np.empty(3) for _ in range(7)]
    scalars = np.empty(2)
    state = VehicleState(0.0, (0.0, 0.175, 0.0), (0.0, 0.0, 0.0))
    for _ in range(5):
        new, res = law.vehicle_step(veh, state, torques, grips, dt, transfer)
        step(axles, body, state.vehicle_speed, np.array(state.wheel_speed), np.array(state.tangential_force),
             np.array(torques), t0s, t01s, np.array(transfer), True, MIN_LOAD_SHARE, wk, *out, scalars)
        ws, Ts, slip, wimp, ev, first, slipping = (o.tolist() for o in out)
        assert (scalars[0], tuple(ws), tuple(Ts)) == (new.vehicle_speed, new.wheel_speed, new.tangential_force)
        assert (tuple(slip), tuple(wimp), scalars[1]) == (res.slip_distance, res.wheel_impulse, res.vehicle_impulse)
        assert (tuple(int(e) for e in ev), tuple(first), tuple(int(s) for s in slipping)) == (
            res.events, res.first_event_fraction, res.slipping)
        state = new
    assert bracketed
