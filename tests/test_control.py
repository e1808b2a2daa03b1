"""Anti-slip controllers closed around the single-axle plant (railgrip_core.control), their interface, their
parameters, the closed loop's fallback, and the closed-loop metrics of railgrip_core.runs.events."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

from railgrip_core.runs.events import (distance_to_speed, drive_energy, holding_torque,
                                    over_limit_intervals, patch_entries, quasi_static_threshold, readhesion_time,
                                    time_to_speed, tractive_energy)
from railgrip_core.control import (CONTROLLERS, FAMILY_2026_12_25, FIRST_FAMILY, Controller, Measurement,
                                   controller_from_mapping, controller_from_scenario)
from railgrip_core.control.slip_speed import SlipSpeed
from railgrip_core.control.loop import control_steps, profile_demand, run_closed_loop
from railgrip_core.control.single_axle import SingleAxlePlant
from railgrip_core.studies.study import OpenLoop, cases, run_case, run_metrics
from railgrip_core.errors import ControllerError, ParameterError, ScenarioError
from railgrip_core.model.params import load_params_file
from railgrip_core.model.profiles import TorqueProfile

from conftest import PARAMS

P = load_params_file(PARAMS)
PUBLISH_RATE = 1000.0
# A demand above the adhesion limit (21.6 kN·m for T0 = 22 kN): a ramp to 27 kN·m in 5 s, held to 15 s.
DEMAND, DURATION, _ = cases(P)["above the limit (ramp to 27 kN·m in 5 s)"]
OBSERVER = {"type": "observer", "defaults": "exact_sensor", "inertia": P.inertia}
DOCS = {"reduce_on_slip": {"type": "reduce_on_slip", "defaults": "exact_sensor"}, "slip_speed": {"type": "slip_speed", "defaults": "exact_sensor"}, "observer": OBSERVER}
# "Sustained stick-slip": a vibration interval (slip events closer than analysis.DEFAULT_MAX_GAP = 0.25 s
# grouped) longer than this.  Open loop above the limit it lasts as long as the demand does.
SUSTAINED = 1.0  # [s]


def closed_loop(controller, plant=None, duration=DURATION, **kw):
    plant = plant or SingleAxlePlant(P)
    return run_closed_loop(plant, controller, profile_demand(DEMAND, 1.0 / PUBLISH_RATE), duration, PUBLISH_RATE, **kw)


def metrics(run):
    found = run_metrics(P, run)
    assert len(found) == 1, found  # the demand crosses the limit once and stays above it
    return found[0]


@pytest.fixture(scope="module")
def runs():
    out = {"open_loop": closed_loop(OpenLoop())}
    out.update({name: closed_loop(controller_from_mapping(doc)) for name, doc in DOCS.items()})
    return out


# --- the interface --------------------------------------------------------------------------------------------

def test_measurement_holds_only_what_a_vehicle_measures():
    assert {f.name for f in dataclasses.fields(Measurement)} == {
        "t", "wheel_speed", "vehicle_speed", "demand", "last_command", "wheel_radius"}


class _GroundTruthScrambled:
    """The same plant, but every ground-truth array of its samples replaced by noise (measured_* untouched)."""

    TRUTH = ("vehicle_speed", "vehicle_position", "wheel_speed", "wheel_angle", "tangential_force", "adhesion_force",
             "slip_velocity", "applied_torque")

    def __init__(self, plant, seed=1, scramble_measured=False):
        self.plant, self.rng, self.measured = plant, np.random.default_rng(seed), scramble_measured
        self.n_axles, self.wheel_radius = plant.n_axles, plant.wheel_radius

    dt = property(lambda self: self.plant.dt)
    time_ns = property(lambda self: self.plant.time_ns)

    def advance(self, demands, per):
        s = self.plant.advance(demands, per)
        fake = {f: self.rng.normal(size=getattr(s, f).shape) * 1e4 for f in self.TRUTH}
        fake["slipped"] = self.rng.integers(0, 2, size=s.slipped.shape).astype(np.uint8)
        if self.measured:
            fake = {"measured_wheel_speed": s.measured_wheel_speed + self.rng.normal(size=s.slipped.shape) * 0.5}
        return dataclasses.replace(s, **fake)


@pytest.mark.parametrize("name", sorted(DOCS))
def test_commands_do_not_depend_on_ground_truth(name, runs):
    """Scrambling T, T0, v, omega, the slip flags ... of the samples changes no command, bit for bit; the
    same noise on the *measured* wheel speed does (so the check can fail)."""
    reference = runs[name].samples.demand
    scrambled = closed_loop(controller_from_mapping(DOCS[name]), _GroundTruthScrambled(SingleAxlePlant(P)))
    np.testing.assert_array_equal(scrambled.samples.demand, reference)
    sensed = closed_loop(controller_from_mapping(DOCS[name]),
                         _GroundTruthScrambled(SingleAxlePlant(P), scramble_measured=True))
    assert not np.array_equal(sensed.samples.demand, reference)


@pytest.mark.parametrize("name", sorted(DOCS))
def test_a_reset_controller_repeats_itself(name):
    ctrl = controller_from_mapping(DOCS[name])
    first = closed_loop(ctrl, duration=6.0).samples.demand
    ctrl.reset()
    np.testing.assert_array_equal(closed_loop(ctrl, duration=6.0).samples.demand, first)


def test_the_loop_holds_commands_over_control_periods_and_measures_the_last_sample():
    seen = []

    class Recorder(OpenLoop):
        DEFAULT_RATE = 50.0  # 20 publish periods

        def command(self, m):
            seen.append(m)
            return (m.demand[0] * 0.5,)

    run = closed_loop(Recorder(), duration=1.0)
    s = run.samples
    assert [round(m.t, 9) for m in seen] == [round(0.02 * k, 9) for k in range(1, 50)]
    cmd = s.demand[:, 0].reshape(50, 20)
    assert np.all(cmd == cmd[:, :1]) and np.all(cmd[0] == 0.0)  # held per period; the first holds 0
    for j, m in enumerate(seen):
        i = 20 * (j + 1) - 1  # the period's last sample
        assert m.wheel_speed == (s.measured_wheel_speed[i, 0],) and m.vehicle_speed == s.measured_vehicle_speed[i]
        assert m.demand == (profile_demand(DEMAND, 1e-3)(m.t),) and m.wheel_radius == (P.wheel_radius,)
        assert cmd[j + 1, 0] == 0.5 * m.demand[0] and m.last_command == (cmd[j, 0],)


# --- closed around the plant ----------------------------------------------------------------------------------

def test_open_loop_stick_slips_and_passes_on_the_mean_of_t0_and_t01(runs):
    m = metrics(runs["open_loop"])
    assert m.slip_events > 100 and m.longest_vibration > 5.0
    # the stick-slip cycle climbs from T01 to T0 and jumps back: about (T0 + T01)/2 on average (docs/model.md)
    expected = 0.5 * (P.adhesion_force + P.sliding_force) / P.adhesion_force
    assert m.utilisation == pytest.approx(expected, abs=0.01)
    assert math.isnan(m.readhesion_time)  # it never re-adheres while the demand stays


# utilisation gained over open loop, measured (docs/control.md, `python -m railgrip_core.studies.study`):
# reduce_on_slip +9.5, slip_speed +15.5, observer +13.7 percentage points; asserted a little below that.
GAIN = {"reduce_on_slip": 0.08, "slip_speed": 0.13, "observer": 0.13}


@pytest.mark.parametrize("name", sorted(DOCS))
def test_controllers_hold_adhesion_and_use_more_of_it(name, runs):
    open_loop, m = metrics(runs["open_loop"]), metrics(runs[name])
    assert runs[name].error is None
    assert m.longest_vibration <= SUSTAINED  # no sustained stick-slip
    assert m.slip_events <= m.duration * 1.0  # at most one slip event per second
    assert m.utilisation >= open_loop.utilisation + GAIN[name]
    # bounded slip: the creep slip of adhesion at ~12 m/s (4.5 % of v) and no spin-up; open loop spins to 37 m/s
    assert m.peak_slip_speed < 0.6 < 30.0 < open_loop.peak_slip_speed
    assert m.readhesion_time <= 1.0


PATCH_AT, PATCH_END = 8.0, 14.0  # [s]: T0 22 -> 15 kN (T01 = 0.6 T0) under a 20 kN·m demand the patch cannot hold
PATCH_DEMAND, PATCH_DURATION, PATCH_CHANGES = cases(P)["patch 8-14 s (T0 15 kN) under 20 kN·m"]


def patch_run(controller):
    return run_case(P, controller, PATCH_DEMAND, PATCH_DURATION, PATCH_CHANGES)


@pytest.fixture(scope="module")
def patch_runs():
    out = {"open_loop": patch_run(OpenLoop())}
    out.update({name: patch_run(controller_from_mapping(doc)) for name, doc in DOCS.items()})
    return out


def test_a_patch_is_found_from_the_grip_limit_and_open_loop_stick_slips_on_it(patch_runs):
    s = patch_runs["open_loop"].samples
    np.testing.assert_allclose(patch_entries(s.t, s.adhesion_force[:, 0]), [PATCH_AT + 1e-3])
    m = metrics(patch_runs["open_loop"])
    assert (m.start, m.end) == pytest.approx((PATCH_AT + 1e-3, PATCH_END))  # only the patch is over the limit
    assert m.slip_events > 100 and m.longest_vibration > 5.0 and math.isnan(m.readhesion_time)
    assert m.utilisation == pytest.approx(0.8, abs=0.01)  # (T0 + T01)/2 of the patch


# measured on the patch (docs/control.md): re-adhesion after 0.62 s (reduce_on_slip), 0.04 s (observer)
@pytest.mark.parametrize("name", ["reduce_on_slip", "observer"])
def test_controllers_re_adhere_on_a_patch(name, patch_runs):
    open_loop, m = metrics(patch_runs["open_loop"]), metrics(patch_runs[name])
    assert m.longest_vibration <= SUSTAINED and m.readhesion_time <= SUSTAINED
    assert m.utilisation >= open_loop.utilisation + 0.03
    assert m.peak_slip_speed < 0.5 < 10.0 < open_loop.peak_slip_speed


# the observer's dwelling settings of the whole-vehicle scenarios (docs/control.md), on the exact-sensor bridge
DWELL = {"dwell_fraction": 0.98, "dwell_probe_rate": 15.0, "dwell_backoff": 0.75, "detection_delay": 0.08,
         "probe_confirm_time": 0.15}


@pytest.mark.parametrize("case,gain", [("above the limit (ramp to 27 kN·m in 5 s)", 0.002),
                                       ("patch 8-14 s (T0 15 kN) under 20 kN·m", 0.01)])
def test_the_observer_dwelling_below_a_probed_limit_uses_more_adhesion_with_no_more_slips(case, gain):
    """After a slip a probe found, the observer returns to 0.98 of that torque and dwells there, probing at
    15 N·m/s, instead of returning to 0.95 and probing at 200 N·m/s.  Measured: 93.53 % -> 93.96 % on the ramp
    (2 slip events each), 87.86 % -> 89.37 % on the patch (5 -> 3 events); asserted with half the gain."""
    demand, duration, changes = cases(P)[case]
    found = {}
    for name, extra in [("default", {}), ("dwell", DWELL)]:
        run = run_case(P, controller_from_mapping({**OBSERVER, **extra}), demand, duration, changes)
        found[name] = run_metrics(P, run)[0]
    assert found["dwell"].utilisation > found["default"].utilisation + gain, found
    assert found["dwell"].slip_events <= found["default"].slip_events, found
    assert found["dwell"].longest_vibration <= SUSTAINED, found


@functools.lru_cache(maxsize=None)
def release_then_patch(defaults: str):
    """The observer (a named set of defaults) on the bridge: 25 kN·m over the dry limit for 2 s, the demand down to
    15 kN·m at 4.5 s (the law, probing towards the dry limit, is released), a patch T0 = 13.2 kN (T01 = 0.6 T0)
    from 7 s under it: (the patch's metrics, the torque the law remembered at the end, was it marked by a probe)."""
    t0 = 0.6 * P.adhesion_force
    demand = TorqueProfile.from_pairs([[0.0, 0.0], [2.0, 25000.0], [4.0, 25000.0], [4.5, 15000.0], [16.0, 15000.0]])
    c = controller_from_mapping({"type": "observer", "inertia": P.inertia, "defaults": defaults})
    run = run_case(P, c, demand, 16.0, [(7.0, {"adhesion_force": t0, "sliding_force": 0.6 * t0})])
    patch = [m for m in run_metrics(P, run) if m.start >= 7.0 - 1e-9]
    return run, patch[0], c._axles[0].slip_torque, c._axles[0].found_probing


def test_a_release_ends_the_observers_probe_so_a_patch_is_probed_for_its_limit():
    """A release to the demand ends the probe (release_ends_probe, registered 1).  Left marked (family_2026_12_25)
    the slip onto the patch counts as found by a probe: the law remembers 2 r T_hat / slip_force_ratio =
    11.87 kN·m and dwells at 0.98 of it, where the patch's limit is M = 2 r T0 + J a / r = 11.09 + 1.61 =
    12.70 kN·m at a = 0.56 m/s^2: T = (11.63 - 1.61) / 0.84 = 11.9 kN, 89.82 % of T0.  Ended, the law recovers
    and probes to the limit, slips once more there (12.72 kN·m remembered, the limit within 0.2 %) and dwells at
    0.98 of it: 94.57 % over the patch, 2 slip events against 1, no sustained stick-slip either way."""
    _, before, remembered_before, probe_before = release_then_patch(FAMILY_2026_12_25)
    _, after, remembered_after, probe_after = release_then_patch("family")
    assert probe_before and probe_after  # the last slip counted as a probe's: the patch entry / the real probe
    assert 11500.0 < remembered_before < 12000.0 < 12500.0 < remembered_after < 12900.0
    assert before.utilisation < 0.905 and after.utilisation > 0.94
    assert after.slip_events <= 3 and max(before.longest_vibration, after.longest_vibration) <= SUSTAINED


def test_release_ends_probe_off_is_the_law_before_it_bit_for_bit():
    """The observer's registered defaults of 2026-12-19 (FIRST_FAMILY) never had release_ends_probe; its off value
    (family_2026_12_25) runs them bit for bit, and the switch refuses anything but 0 or 1, naming itself."""
    old, _, _, _ = release_then_patch(FIRST_FAMILY)
    off, _, _, _ = release_then_patch(FAMILY_2026_12_25)
    assert np.array_equal(old.samples.wheel_speed, off.samples.wheel_speed)
    assert np.array_equal(old.samples.tangential_force, off.samples.tangential_force)
    with pytest.raises(ParameterError) as err:
        controller_from_mapping({"type": "observer", "inertia": P.inertia, "release_ends_probe": 0.5})
    assert err.value.field == "controller.release_ends_probe"


def test_the_defaults_of_2026_12_25_are_todays_but_the_observers_release_ends_probe():
    """`family_2026_12_25` names the registered defaults of that day's figures (docs/control.md): a default changed
    since is listed here, and one changed later needs a set of its own."""
    for name in CONTROLLERS:
        extra = {"inertia": P.inertia} if name == "observer" else {}
        then = controller_from_mapping({"type": name, "defaults": FAMILY_2026_12_25, **extra}).params
        now = controller_from_mapping({"type": name, **extra}).params
        assert {k for k in now if then[k] != now[k]} == ({"release_ends_probe"} if name == "observer" else set())


def test_the_observer_takes_no_t_hat_dip_for_a_slip_below_min_speed():
    """A jump of the measured wheel speed is a dip of T_hat = (M - J dw/dt)/(2r) as deep as a slip's; below
    min_speed (where a tooth wheel gives less than one edge per control period) it is not taken for one."""
    def commands(v_ref):
        c = controller_from_mapping({**OBSERVER, "min_speed": 3.0})
        r, demand, out = P.wheel_radius, 15000.0, []
        omega = v_ref / r
        for i in range(10):
            omega += 0.5 if i == 6 else 0.0  # 0.5 rad/s in one 10 ms period: J dw/dt = 60 kN·m
            m = Measurement(t=0.01 * (i + 1), wheel_speed=(omega,), vehicle_speed=v_ref, demand=(demand,),
                            last_command=(out[-1] if out else demand,), wheel_radius=(r,))
            out.append(c.command(m)[0])
        return out
    assert commands(2.0) == [15000.0] * 10
    assert min(commands(5.0)) < 0.8 * 15000.0  # the same dip above min_speed: a cut


def reduce_on_slip_caps(slip_speeds, **params):
    """reduce_on_slip's commands (demand 15 kN·m, v_ref 5 m/s, 100 Hz) for a scripted slip speed r*omega - v_ref."""
    c = controller_from_mapping({"type": "reduce_on_slip", "defaults": "exact_sensor", **params})
    r, v_ref, demand, out = P.wheel_radius, 5.0, 15000.0, []
    for i, v_s in enumerate(slip_speeds):
        m = Measurement(t=0.01 * (i + 1), wheel_speed=((v_ref + v_s) / r,), vehicle_speed=v_ref, demand=(demand,),
                        last_command=(out[-1] if out else demand,), wheel_radius=(r,))
        out.append(c.command(m)[0])
    return np.array(out)


def test_reduce_on_slip_hysteresis_recut_and_restore():
    """A slip (0.6 m/s > the 0.4 m/s threshold at 5 m/s) that falls to 0.3 m/s (below the threshold, above half
    of it: the spin not worked off) for 1 s, then to 0.05 m/s (worked off) for 1.5 s.  The plain law releases
    x1.02 every 0.3 s during the 0.3 m/s second; with release_slip_fraction 0.5 it holds the cap there, cuts it
    again while the slip speed still rises, and with restore_fraction 0.9 returns to 0.9 x 15 kN·m at once
    (release_interval counts from the last detection, 1 s before)."""
    flat = [0.05] * 10 + [0.6] * 3 + [0.3] * 100 + [0.05] * 150
    plain = reduce_on_slip_caps(flat)
    assert plain[12] == 0.8 * 15000.0 and plain[112] > plain[12]  # released while the spin is still there
    held = reduce_on_slip_caps(flat, release_slip_fraction=0.5)
    assert np.all(held[12:113] == held[12]) and held[-1] > held[12]  # no release until worked off, then staged
    assert held[113] == 1.02 * held[12]  # released at once: release_interval counts from the last detection
    rising = [0.05] * 10 + [0.6] * 3 + list(np.linspace(0.25, 0.35, 100)) + [0.05] * 150
    recut = reduce_on_slip_caps(rising, release_slip_fraction=0.5)
    assert recut[112] < 0.8 ** 10 * 15000.0 * 1.0001  # cut again every 50 ms while it rose
    restored = reduce_on_slip_caps(flat, release_slip_fraction=0.5, restore_fraction=0.9)
    assert restored[112] == restored[12] and restored[113] == 0.9 * 15000.0


def test_slip_speed_stick_slips_on_a_patch_below_its_set_point(patch_runs):
    """Its set point (4.2 % slip, T ~ 21 kN in adhesion) lies above the patch's creep peak (15 kN): the PI holds
    the slip speed near the set point and the contact stick-slips under it -- the cost of a fixed set point."""
    m = metrics(patch_runs["slip_speed"])
    assert m.longest_vibration > 5.0 and m.peak_slip_speed < 0.5


def test_no_controller_cuts_a_demand_the_contact_holds():
    """Below the limit every controller passes the driver's demand from its first period on -- but slip_speed
    in the first 0.3 s from rest: there its set point (5 mm/s) is below the slip speed of the contact's own
    oscillation (beta*T'), and it trims the demand by up to 150 N·m (measured: 144 N·m at 0.15 s)."""
    low = TorqueProfile.from_pairs([[0.0, 0.0], [5.0, 18000.0]])
    for name, doc in DOCS.items():
        run = run_closed_loop(SingleAxlePlant(P), controller_from_mapping(doc), profile_demand(low, 1e-3), 6.0,
                              PUBLISH_RATE)
        assert not run.samples.slipped.any()
        first = 300 if name == "slip_speed" else 10
        np.testing.assert_array_equal(run.samples.demand[first:, 0], run.driver_demand[first:, 0])
        cut = run.driver_demand[10:, 0] - run.samples.demand[10:, 0]
        assert 0.0 <= cut.min() and cut.max() <= 150.0


# --- parameters -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("doc, field", [
    ({"type": "slip_speed", "defaults": "exact_sensor", "kp_gain": 1.0}, "controller.kp_gain"),
    ({"type": "slip_speed", "defaults": "exact_sensor", "kp": -1.0}, "controller.kp"),
    ({"type": "slip_speed", "defaults": "exact_sensor", "ki": "fast"}, "controller.ki"),
    ({"type": "reduce_on_slip", "defaults": "exact_sensor", "reduction_factor": 1.5}, "controller.reduction_factor"),
    ({"type": "reduce_on_slip", "defaults": "exact_sensor", "update_interval": 0.0}, "controller.update_interval"),
    ({"type": "pid"}, "controller.type"),
    ({"kp": 1.0}, "controller.type"),
    ({"type": "observer", "defaults": "exact_sensor"}, "controller.inertia"),
    ({"type": "slip_speed", "defaults": "exact_sensor", "rate": -100.0}, "controller.rate"),
    ({"type": "slip_speed", "defaults": "exact_sensor", "rate": True}, "controller.rate"),
])
def test_bad_parameters_are_named(doc, field):
    with pytest.raises(ParameterError) as err:
        controller_from_mapping(doc, source="scn.yaml")
    assert err.value.field == field and str(err.value).startswith("scn.yaml: parameter `" + field)


def test_a_scenarios_controller_mapping_gives_scenario_errors():
    ctrl = controller_from_scenario({"type": "slip_speed", "defaults": "exact_sensor", "rate": 200.0, "kp": 1.0e5}, "scn.yaml", 1000.0)
    assert ctrl.rate == 200.0 and ctrl.kp == 1.0e5 and ctrl.ki == SlipSpeed.PARAMETERS["ki"].default
    for doc, field in [({"type": "slip_speed", "defaults": "exact_sensor", "rate": 300.0}, "controller.rate"),
                       ({"type": "slip_speed", "defaults": "exact_sensor", "kp": -2.0}, "controller.kp"),
                       ({"type": "nope"}, "controller.type")]:
        with pytest.raises(ScenarioError) as err:
            controller_from_scenario(doc, "scn.yaml", 1000.0)
        assert err.value.field == field and str(err.value).startswith(f"scn.yaml: `{field}`")


def test_the_control_rate_must_divide_the_publish_rate():
    assert control_steps(100.0, 1000.0) == 10 and control_steps(1000.0, 1000.0) == 1
    for rate in (300.0, 2000.0):
        with pytest.raises(ParameterError, match="controller.rate") as err:
            run_closed_loop(SingleAxlePlant(P), controller_from_mapping({"type": "slip_speed", "defaults": "exact_sensor", "rate": rate}),
                            lambda t: 0.0, 1.0, PUBLISH_RATE)
        assert err.value.value == rate


def test_every_registered_controller_documents_its_parameters():
    for cls in CONTROLLERS.values():
        for key, p in cls.PARAMETERS.items():
            assert p.unit and p.meaning and p.source, (cls.name, key)


# --- a controller that fails ----------------------------------------------------------------------------------

class Failing(Controller):
    name = "failing"

    def __init__(self, bad, at=1.0):
        self.bad, self.at = bad, at
        super().__init__(100.0)

    def command(self, m):
        if m.t >= self.at - 1e-9:
            if self.bad == "raise":
                raise RuntimeError("boom")
            return self.bad
        return (20000.0,)


@pytest.mark.parametrize("bad, words", [
    ("raise", "raised RuntimeError: boom"),
    ((float("nan"),), "non-finite command nan"),
    ((math.inf,), "non-finite command inf"),
    ((1.0, 2.0), "returned 2 commands for 1 axles"),
    ("x", "not a sequence of numbers"),
])
def test_a_failing_controller_is_stopped_and_the_torque_ramps_down(bad, words):
    run = closed_loop(Failing(bad), duration=2.0, command_timeout=0.5, timeout_ramp_rate=50000.0)
    err = run.error
    assert isinstance(err, ControllerError) and err.controller == "failing" and err.time == pytest.approx(1.0)
    assert words in str(err) and "t = 1.0000 s" in str(err)
    s = run.samples
    assert len(s) == 2000  # the run finishes
    # the node's rule: the last command (20 kN·m, given at 0.99 s) holds for 0.5 s, then falls 5 N·m per step
    t = s.t
    steps_late = np.round((t - 0.99 - 0.5) * 1e4)  # physics steps (0.1 ms) since the timeout, at the samples
    expected = np.where(t <= 1.49 + 1e-9, 20000.0, np.maximum(20000.0 - 5.0 * steps_late, 0.0))
    np.testing.assert_allclose(s.applied_torque[100:, 0], expected[100:], rtol=0, atol=1e-6)
    assert s.applied_torque[-1, 0] == 0.0 and s.applied_torque[1500, 0] < 20000.0


# --- metrics --------------------------------------------------------------------------------------------------

def test_holding_torque_is_the_quasi_static_threshold():
    for t0 in (22000.0, 15000.0):
        for v in (0.0, 12.0):
            expected = quasi_static_threshold(P.replace(adhesion_force=t0, sliding_force=min(P.sliding_force, t0),
                                                        resistance_force_per_speed=3.0), v)
            assert holding_torque(P.replace(resistance_force_per_speed=3.0), t0, v) == pytest.approx(expected, rel=1e-14)


def test_interval_and_readhesion_definitions():
    assert over_limit_intervals([0, 5, 5, 0, 5], [1, 1, 1, 1, 1]) == [(1, 3), (4, 5)]
    t = np.arange(1, 2001) * 1e-3
    slipped = np.zeros(2000, dtype=np.uint8)
    slipped[[100, 200, 350]] = 1  # gaps 0.1 s and 0.15 s: one group ending at t[350]
    slipped[1000] = 1  # 0.65 s later: after re-adhesion
    assert readhesion_time(t, slipped, 50) == pytest.approx(t[350] - t[50])
    assert readhesion_time(t, slipped, 400) == pytest.approx(0.0)  # the next slip is > 0.25 s away
    assert math.isnan(readhesion_time(t, np.ones(2000), 0))
    np.testing.assert_array_equal(patch_entries([0.0, 1.0, 2.0, 3.0], [22e3, 22e3, 15e3, 22e3]), [2.0])


def test_time_distance_and_energy_against_closed_forms():
    a, m_v = 0.8, 43000.0
    t = np.arange(0, 10001) * 1e-3
    v, x = a * t, 0.5 * a * t ** 2
    assert time_to_speed(t, v, 4.0) == pytest.approx(5.0, abs=1e-12)
    assert distance_to_speed(t, v, x, 4.0) == pytest.approx(4.0 ** 2 / (2 * a), abs=1e-9)
    assert math.isnan(time_to_speed(t, v, 100.0))
    force = np.full(t.shape, 0.5 * m_v * a)  # per wheel: 2T = m a
    assert tractive_energy(t, force, v) == pytest.approx(0.5 * m_v * v[-1] ** 2, rel=1e-12)
    assert tractive_energy(t, np.stack([force, force], axis=1), v) == pytest.approx(m_v * v[-1] ** 2, rel=1e-12)


def test_energies_of_a_simulated_run_balance(runs):
    """Without resistances the contacts' work on the body is its kinetic energy (to the trapezoidal rule at
    1 kHz), and the drives put in more than that (the wheels' energy, creep and slip losses)."""
    s = runs["observer"].samples
    body = 0.5 * P.mass * s.vehicle_speed[-1] ** 2
    work = tractive_energy(np.concatenate(([0.0], s.t)), np.concatenate(([0.0], s.tangential_force[:, 0])),
                           np.concatenate(([0.0], s.vehicle_speed)))
    assert work == pytest.approx(body, rel=1e-4)
    assert drive_energy(s.t, s.applied_torque, s.wheel_speed) > work + 0.5 * P.inertia * s.wheel_speed[-1, 0] ** 2
