"""Adhesion along the track: lookups at and around the edges, the three ways to give grip, named errors."""

import math

import pytest

from railgrip_core.errors import ScenarioError
from railgrip_core.model.params import adhesion_preset, load_params_file
from railgrip_core.model.track import LOW_ADHESION_SETS, TRACK_PRESETS, Track, track_preset

BASE = load_params_file("config/emu_bo2222bo.yaml")
OWN = (BASE.adhesion_force, BASE.sliding_force, BASE.friction_decay_velocity)
ROWS = [
    {"from": 300.0, "to": 320.0, "factor": 0.5},
    {"from": 150.0, "to": 230.0, "preset": "wet"},
    {"from": 230.0, "to": 240.0, "adhesion_force": 5000.0, "sliding_force": 3000.0},
    {"from": 400.0, "to": "1e3", "adhesion_force": 8000.0, "sliding_force": 8000.0, "friction_decay_velocity": 2.0},
]


def wet():
    w = adhesion_preset("wet", BASE.wheel_load)
    return w["adhesion_force"], w["sliding_force"], w["friction_decay_velocity"]


@pytest.fixture(scope="module")
def track():
    return Track.from_list(ROWS, "s.yaml")


def test_lookups_at_just_before_and_just_after_edges(track):
    before, after = math.nextafter(150.0, 0.0), math.nextafter(150.0, math.inf)
    assert track.grip(before, BASE) == OWN
    assert track.grip(150.0, BASE) == wet()  # half-open: `from` is on the segment
    assert track.grip(after, BASE) == wet()
    assert track.grip(math.nextafter(230.0, 0.0), BASE) == wet()
    assert track.grip(230.0, BASE) == (5000.0, 3000.0, BASE.friction_decay_velocity)  # touching segments
    assert track.grip(240.0, BASE) == OWN  # `to` has left the segment
    assert track.grip(-70.5, BASE) == OWN  # a trailing axle before it reaches the start of the track
    assert track.grip(1e3, BASE) == OWN and track.grip(999.0, BASE) == (8000.0, 8000.0, 2.0)


def test_next_boundary_is_the_smallest_edge_strictly_ahead(track):
    assert track.next_boundary(-5.0) == 150.0
    assert track.next_boundary(150.0) == 230.0  # strictly greater: a wheel on an edge looks past it
    assert track.next_boundary(math.nextafter(150.0, 0.0)) == 150.0
    assert track.next_boundary(235.0) == 240.0
    assert track.next_boundary(250.0) == 300.0
    assert track.next_boundary(1e3) == math.inf
    assert Track.from_list(None, "s.yaml").next_boundary(0.0) == math.inf


def test_next_boundary_agrees_with_a_scan_and_grip_is_constant_between_edges(track):
    """A brute-force second path: the grip only changes at the edges next_boundary reports."""
    xs = [i * 0.37 - 20.0 for i in range(3500)]
    edges = sorted({e for r in track.as_list() for e in (r["from"], r["to"])})
    for x in xs:
        assert track.next_boundary(x) == min((e for e in edges if e > x), default=math.inf)
    for a, b in zip(xs, xs[1:]):
        if track.next_boundary(a) > b:
            assert track.grip(a, BASE) == track.grip(b, BASE)


def test_factor_scales_t0_and_t01_and_keeps_v0s(track):
    assert track.grip(310.0, BASE) == (0.5 * BASE.adhesion_force, 0.5 * BASE.sliding_force,
                                       BASE.friction_decay_velocity)
    other = BASE.replace(adhesion_force=30000.0, sliding_force=10000.0)  # the axle's own values, not a constant
    assert track.grip(310.0, other) == (15000.0, 5000.0, other.friction_decay_velocity)


@pytest.mark.parametrize("name", TRACK_PRESETS)
def test_presets_follow_the_wheel_load(name):
    t = Track.from_list([{"from": 0.0, "to": 10.0, "preset": name}], "s.yaml")
    t0, t01, v0s = t.grip(5.0, BASE)
    assert (t0, t01, v0s) == track_preset(name, BASE.wheel_load)
    assert 0.0 <= t01 <= t0 and v0s > 0.0
    if name != "paper":
        mu0 = t0 / BASE.wheel_load
        assert t.grip(5.0, BASE.replace(wheel_load=2 * BASE.wheel_load))[0] == pytest.approx(2 * t0, rel=1e-15)
        assert 0.01 <= mu0 <= 0.6


def test_low_adhesion_presets_lie_below_wet_rail():
    q = BASE.wheel_load
    wet_t0 = track_preset("wet", q)[0]
    for name, (mu0, a, b) in LOW_ADHESION_SETS.items():
        t0, t01, v0s = track_preset(name, q)
        assert (t0, t01, v0s) == pytest.approx((mu0 * q, a * mu0 * q, 1.0 / b), rel=1e-15)
        assert t0 < wet_t0 and mu0 < 0.09  # below what a 9 %g service brake needs (module docstring)


def test_as_list_round_trips(track):
    rows = track.as_list()
    assert [r["from"] for r in rows] == [150.0, 230.0, 300.0, 400.0]
    again = Track.from_list(rows, "provenance")
    assert again.as_list() == rows
    for x in (0.0, 150.0, 235.0, 310.0, 500.0):
        assert again.grip(x, BASE) == track.grip(x, BASE)


def test_empty_track():
    for rows in (None, []):
        t = Track.from_list(rows, "s.yaml")
        assert t.empty and t.grip(12.0, BASE) == OWN and t.as_list() == []
    assert not Track.from_list(ROWS, "s.yaml").empty


@pytest.mark.parametrize("rows,words", [
    ([{"from": 230.0, "to": 150.0, "preset": "wet"}], "`track[0]` `from` must be less than `to`"),
    ([{"from": 10.0, "to": 10.0, "preset": "wet"}], "`track[0]` `from` must be less than `to`"),
    ([{"from": 0.0, "to": 100.0, "preset": "wet"}, {"from": 99.0, "to": 120.0, "factor": 0.5}],
     "`track[1]` overlaps track[0]"),
    ([{"from": 50.0, "to": 60.0, "preset": "wet"}, {"from": 0.0, "to": 200.0, "factor": 0.5}],
     "`track[0]` overlaps track[1]"),
    ([{"from": -1.0, "to": 10.0, "preset": "wet"}], "`track[0].from` must be a finite position >= 0"),
    ([{"from": 0.0, "to": 10.0, "preset": "wet", "colour": "red"}], "`track[0]` has unknown key(s) colour"),
    ([{"from": 0.0, "to": 10.0, "preset": "wet", "factor": 0.5}], "`track[0]` gives both preset and factor"),
    ([{"from": 0.0, "to": 10.0, "factor": 0.5, "adhesion_force": 1.0, "sliding_force": 1.0}],
     "`track[0]` gives both factor and adhesion_force/sliding_force"),
    ([{"from": 0.0, "to": 10.0}], "`track[0]` gives no grip"),
    ([{"from": 0.0, "to": 10.0, "adhesion_force": 5000.0, "sliding_force": 6000.0}],
     "`track[0].sliding_force` must not exceed adhesion_force (5000.0), got 6000.0"),
    ([{"from": 0.0, "to": 10.0, "adhesion_force": 5000.0}], "`track[0].sliding_force` is missing"),
    ([{"from": 0.0, "to": 10.0, "adhesion_force": 0.0, "sliding_force": 0.0}], "`track[0].adhesion_force` must be"),
    ([{"from": 0.0, "to": 10.0, "adhesion_force": 5.0, "sliding_force": 1.0, "friction_decay_velocity": 0.0}],
     "`track[0].friction_decay_velocity` must be a finite velocity > 0"),
    ([{"from": 0.0, "to": 10.0, "preset": "icy"}], "`track[0].preset` is not a preset"),
    ([{"from": 0.0, "to": 10.0, "factor": 0.0}], "`track[0].factor` must be a finite number > 0"),
    ([{"from": "near", "to": 10.0, "factor": 0.5}], "`track[0].from` must be a number, got 'near'"),
    ([{"to": 10.0, "factor": 0.5}], "`track[0].from` is missing"),
    ([[0.0, 10.0, 0.5]], "`track[0]` must be a mapping"),
    ({"from": 0.0, "to": 10.0, "factor": 0.5}, "`track` must be a list of segments"),
])
def test_bad_tracks_are_named(rows, words):
    with pytest.raises(ScenarioError) as err:
        Track.from_list(rows, "s.yaml")
    assert str(err.value).startswith("s.yaml: ") and words in str(err.value)


def test_an_axle_that_starts_on_a_segment_has_its_grip_from_the_first_step():
    """A patch under the axles at t = 0 is the patch's grip from the first step, not the rail's until some axle
    crosses an edge: the same run as the axles' own T0, T01 scaled by the factor, with no track (bit for bit)."""
    import numpy as np

    from railgrip_core.model.plant import Plant
    from railgrip_core.model.vehicle import Vehicle, Wheelset

    p = load_params_file("config/emu_bo2222bo.yaml")
    factor = 0.5
    on_patch = Plant(Vehicle(p.mass, (Wheelset(p),)), 10000.0,  # the leading axle starts at x = 0
                     track=Track.from_list([{"from": 0.0, "to": 1000.0, "factor": factor}], "test"))
    scaled = p.replace(adhesion_force=factor * p.adhesion_force, sliding_force=factor * p.sliding_force)
    plain = Plant(Vehicle(p.mass, (Wheelset(scaled),)), 10000.0)
    assert on_patch.current_grips() == plain.current_grips()
    demand = np.full((20000, 1), 14000.0)  # above the patch's limit (~10.8 kN·m from rest), below the rail's
    a, b = on_patch.advance(demand, 10), plain.advance(demand, 10)
    assert b.slipped.any(), "the scaled contact slips"
    for name in ("vehicle_speed", "wheel_speed", "tangential_force", "slip_velocity", "slipped"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_a_trailing_axle_enters_a_segment_whose_edge_rounds_below_it():
    """x = 68.1 reaches the edge 0.1 m of the axle 68.0 m behind, but 68.1 - 68.0 rounds to 0.0999...: the axle
    still enters the patch (its grip from then on) and the step is split once, not forever (a from-rest
    benchmark case ran without end there).  A 60 s alarm turns a regression into a failure, not a hang."""
    import signal

    import numpy as np

    from railgrip_core.model.plant import Plant
    from railgrip_core.model.vehicle import Vehicle, VehicleState, Wheelset

    assert 68.1 - 68.0 < 0.1  # the rounding this test is about
    p = load_params_file("config/emu_bo2222bo.yaml")
    factor = 0.5
    v = 1.0
    plant = Plant(Vehicle(2 * p.mass, (Wheelset(p, 0.0), Wheelset(p, 68.0))), 10000.0,
                  VehicleState(v, (v / p.wheel_radius,) * 2, (0.0, 0.0)), position=68.09,
                  track=Track.from_list([{"from": 0.1, "to": 50.0, "factor": factor}], "test"))
    assert plant.current_grips()[1] == (p.adhesion_force, p.sliding_force)  # before the patch

    def hung(*_):
        raise AssertionError("Plant.advance did not finish across the edge")
    old = signal.signal(signal.SIGALRM, hung)
    signal.alarm(60)
    try:
        plant.advance(np.full((1000, 2), 1000.0), 10)  # 0.1 s at ~1 m/s: across x = 68.1
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert plant.position > 68.1
    assert plant.current_grips()[1] == plant.track.grip(1.0, p)[:2]  # on the patch (no load transfer)
    assert plant.current_grips()[1][0] == factor * p.adhesion_force
