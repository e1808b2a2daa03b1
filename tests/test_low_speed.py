"""The low-speed start the reference laws share (railgrip_core/control/low_speed.py) and the named sets of
defaults a `controller:` mapping resolves with (base.DEFAULT_SETS, control.as_recorded)."""

from __future__ import annotations

import pytest

from railgrip_core.control import (CONTROLLERS, CURRENT_DEFAULTS, FIRST_FAMILY, LEGACY_DEFAULTS, Measurement,
                                   as_recorded, controller_from_mapping, to_record)
from railgrip_core.control.low_speed import EdgeRate, LowSpeedSlip
from railgrip_core.errors import ParameterError
from railgrip_core.model.params import load_params_file

from conftest import PARAMS

P = load_params_file(PARAMS)
R = P.wheel_radius


def staircase(v0: float, a: float, pulses: int, rate: float, n: int):
    """(t, r*omega_meas) at n control instants of a wheel accelerating at a [m/s^2] from v0 [m/s], read by edge
    timing with `pulses` per revolution: the speed over the last whole edge interval, held between edges."""
    pitch = 2.0 * 3.141592653589793 * R / pulses  # [m] of rim per edge
    out, edges, x, t, v, dt = [], [], 0.0, 0.0, v0, 1e-4
    for i in range(1, n + 1):
        while t < i / rate - 1e-12:
            x += v * dt + 0.5 * a * dt * dt
            v += a * dt
            t += dt
            if x >= pitch * (len(edges) + 1):
                edges.append(t)
        reading = pitch / (edges[-1] - edges[-2]) if len(edges) >= 2 else 0.0
        out.append((i / rate, reading))
    return out


def test_the_rate_between_edges_is_the_staircase_slope_where_the_rate_between_samples_jumps():
    samples = staircase(0.5, 0.5, 100, 100.0, 200)  # 0.5 -> 1.5 m/s: one edge every 26-53 ms
    rate, between_samples, previous = EdgeRate(), [], None
    edge_rates = []
    for t, x in samples:
        edge_rates.append(rate(t, x))
        if previous is not None and previous[1] > 0.0:
            between_samples.append((x - previous[1]) / (t - previous[0]))
        previous = (t, x)
    assert max(between_samples) > 2.0  # a jump of one edge interval's speed change over one 10 ms period
    # the slope, up to the 10 ms at which a new reading is seen (measured 0.26-0.91, mean 0.525 m/s^2): below
    # the 1 m/s^2 the test takes for a slip, where the rate between samples is 2.5
    assert all(0.0 < r < 1.0 for r in edge_rates[60:]), edge_rates[60:]
    assert sum(edge_rates[60:]) / len(edge_rates[60:]) == pytest.approx(0.5, abs=0.05)


def test_a_reading_of_zero_restarts_the_edge_rate():
    rate = EdgeRate()
    rate(0.01, 1.0)
    assert rate(0.02, 1.1) == pytest.approx(10.0)
    assert rate(0.03, 0.0) == 0.0 and rate(0.04, 1.2) == 0.0  # no rate across a missing reading
    assert rate(0.05, 1.3) == pytest.approx(10.0)


def test_the_low_speed_test_takes_a_spin_not_a_staircase():
    low = LowSpeedSlip(5.0, 0.3, 1.0)
    assert low.active(4.9) and not low.active(5.0)
    adhering = [low(t, x, x - 0.999 * x, 0.5) for t, x in staircase(0.5, 0.5, 100, 100.0, 200)]
    assert not any(adhering)  # the creep slip and the staircase: no slip
    low.reset()
    assert low(0.01, 1.0, 0.31, 0.5)  # an absolute slip speed above 0.3 m/s
    low.reset()
    low(0.01, 1.0, 0.0, 0.5)
    assert low(0.05, 1.1, 0.05, 0.5)  # 2.5 m/s^2 between edges against the body's 0.5 m/s^2


def _reduce_on_slip_commands(params, speeds):
    """reduce_on_slip's commands at 100 Hz for (v_ref, r*omega) pairs, demand 10 kN·m."""
    c = controller_from_mapping({"type": "reduce_on_slip", **params})
    out = []
    for i, (v, w) in enumerate(speeds):
        m = Measurement(t=0.01 * (i + 1), wheel_speed=(w / R,), vehicle_speed=v, demand=(10000.0,),
                        last_command=(out[-1] if out else 10000.0,), wheel_radius=(R,))
        out.append(c.command(m)[0])
    return out


def test_reduce_on_slip_below_low_speed_passes_a_staircase_and_cuts_a_spin():
    steps = staircase(0.5, 0.5, 100, 100.0, 200)
    rolling = [(t * 0.5 + 0.5, x) for t, x in steps]  # the body at the wheel's speed: adhesion
    assert min(_reduce_on_slip_commands({"defaults": "exact_sensor"}, rolling)) < 10000.0  # the rate between samples cuts
    low = {"defaults": "exact_sensor", "low_speed": 5.0, "low_speed_slip": 0.3, "low_speed_acceleration": 1.0}
    assert _reduce_on_slip_commands(low, rolling) == [10000.0] * len(rolling)
    spinning = [(v, x + (0.5 if i >= 100 else 0.0)) for i, (v, x) in enumerate(rolling)]
    assert min(_reduce_on_slip_commands(low, spinning)[100:]) < 8000.0


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_the_legacy_set_is_every_default_the_bags_were_recorded_with(name):
    cls = CONTROLLERS[name]
    legacy = cls.DEFAULT_SETS[LEGACY_DEFAULTS]
    required = {k for k, p in cls.PARAMETERS.items() if p.default is None}
    new = {"low_speed_slip", "low_speed_acceleration"}  # used only with low_speed > 0, which the set turns off
    assert set(legacy) == set(cls.PARAMETERS) - required - new and legacy["low_speed"] == 0.0
    extra = {"inertia": P.inertia} if required else {}
    old = controller_from_mapping({"type": name, "defaults": LEGACY_DEFAULTS, **extra})
    assert old.defaults == LEGACY_DEFAULTS and all(old.params[k] == v for k, v in legacy.items())
    given = controller_from_mapping({"type": name, "defaults": LEGACY_DEFAULTS, "low_speed": 2.0, **extra})
    assert given.params["low_speed"] == 2.0  # a value given wins over the set
    now = controller_from_mapping({"type": name, **extra})
    assert now.defaults == CURRENT_DEFAULTS and all(now.params[k] == p.default for k, p in cls.PARAMETERS.items()
                                                     if p.default is not None)


def test_an_unknown_set_of_defaults_is_named():
    with pytest.raises(ParameterError) as err:
        controller_from_mapping({"type": "slip_speed", "defaults": "tuned"})
    assert err.value.field == "controller.defaults" and "exact_sensor" in str(err.value)


def test_a_recorded_mapping_without_a_set_is_the_legacy_one_and_a_recording_names_its_own():
    assert as_recorded({"type": "slip_speed"})["defaults"] == LEGACY_DEFAULTS
    for name, cls in CONTROLLERS.items():
        extra = {"inertia": 1210.0} if name == "observer" else {}
        recorded = to_record({"type": name, "rate": 100.0, **extra})
        # the set named and every value it gave listed, so a later change of the registered defaults cannot move it
        assert recorded["defaults"] == CURRENT_DEFAULTS and recorded["rate"] == 100.0
        assert {k: recorded[k] for k in cls.PARAMETERS} == controller_from_mapping(recorded).params
        assert as_recorded(recorded) == recorded
        assert controller_from_mapping(as_recorded(recorded)).params == \
            controller_from_mapping({"type": name, **extra}).params
        # a set named explicitly is listed the same way, a value given wins over it
        exact = to_record({"type": name, "defaults": LEGACY_DEFAULTS, "low_speed": 2.0, **extra})
        assert exact["defaults"] == LEGACY_DEFAULTS and exact["low_speed"] == 2.0
        assert controller_from_mapping(exact).params == controller_from_mapping(
            {"type": name, "defaults": LEGACY_DEFAULTS, "low_speed": 2.0, **extra}).params


def test_a_recording_keeps_a_mapping_it_cannot_resolve_as_given():
    assert to_record({"type": "no_such_law", "gain": 1.0}) == {"type": "no_such_law", "gain": 1.0,
                                                               "defaults": CURRENT_DEFAULTS}
    assert to_record({"type": "slip_speed", "defaults": "tuned"}) == {"type": "slip_speed", "defaults": "tuned"}


def test_a_recording_that_names_the_family_without_its_values_follows_the_first_family():
    """Recordings of 2026-12-19 named `defaults: family` but listed only the values given: they re-simulate with
    the registered defaults of that day (base.FIRST_FAMILY), not with today's.  The snapshot lists every parameter
    that has a default, so a parameter added later cannot fall through to its new default."""
    for name, cls in CONTROLLERS.items():
        snapshot = cls.DEFAULT_SETS[FIRST_FAMILY]
        assert set(snapshot) == {k for k, p in cls.PARAMETERS.items() if p.default is not None}, name
        extra = {"inertia": 1210.0} if name == "observer" else {}
        old = as_recorded({"type": name, "defaults": CURRENT_DEFAULTS, **extra})
        assert old["defaults"] == FIRST_FAMILY
        params = controller_from_mapping(old).params
        assert {k: params[k] for k in snapshot} == snapshot
    # the one registered default that moved since: reduce_on_slip's slip acceleration from the rates
    old = controller_from_mapping(as_recorded({"type": "reduce_on_slip", "defaults": CURRENT_DEFAULTS})).params
    now = controller_from_mapping({"type": "reduce_on_slip"}).params
    assert old["slip_rate_from_rates"] == 0.0 and now["slip_rate_from_rates"] == 1.0
    assert {k: v for k, v in old.items() if k != "slip_rate_from_rates"} == \
        {k: v for k, v in now.items() if k != "slip_rate_from_rates"}


def test_a_batch_bag_names_the_set_it_ran_with_and_re_simulates_by_its_controller(tmp_path):
    """`railgrip simulate --out` records `defaults: family` and its values for a scenario that gives none, so the bag
    re-simulates by its controller with the registered defaults (not with `exact_sensor`, the set of recorded
    mappings without a name) bit for bit."""
    import subprocess

    import yaml

    from conftest import REPO, railgrip_cmd
    from railgrip_core.testing import assert_matches_resimulation, load_run

    scenario = {
        "parameters": str(PARAMS), "duration": 1.5, "publish_rate": 200.0,
        "initial_state": {"vehicle_speed": 3.0, "wheel_speed": 3.0 / R},
        "vehicle": {"axles": [{"position": 0.0}]},
        "track": [{"from": 2.0, "to": 100.0, "factor": 0.5}],
        "sensors": {"pulses_per_rev": 100, "speed_noise": 0.01, "seed": 5},
        "torque": [[0.0, 0.0], [0.3, 14000.0], [9.0, 14000.0]],
        "controller": {"type": "observer", "rate": 100.0},
    }
    path, bag = tmp_path / "s.yaml", tmp_path / "s.mcap"
    path.write_text(yaml.safe_dump(scenario))
    done = subprocess.run(railgrip_cmd("simulate", path, "--out", bag), capture_output=True, text=True,
                          timeout=300, cwd=REPO)
    assert done.returncode == 0, done.stderr
    run = load_run(bag)
    recorded = run.provenance["controller"]
    assert recorded == to_record(scenario["controller"])
    assert recorded["defaults"] == CURRENT_DEFAULTS and recorded["drop_fraction"] == 0.15  # the values listed
    assert assert_matches_resimulation(run, input="scenario") == "scenario"
