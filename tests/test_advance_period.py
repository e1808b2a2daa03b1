"""`Plant.advance` one publish period at a time, as the live loop calls it, gives the bits of one long call and
the bits recorded from the plant before its per-call fast path (the digests below), on the EMU's wet patch
(track edges, slips, the drive's lag and power limit), the leaf film with tooth wheels and a noisy speed
reference (the control scenarios' sensors), and a single-axle vehicle."""

from __future__ import annotations

import copy
import hashlib
from pathlib import Path

import numpy as np
import pytest
import yaml

from railgrip_core.runs.scenario import make_plant, scenario_from_doc
from railgrip_core.model.vehicle_samples import VehicleSamples

SCENARIOS = Path(__file__).resolve().parent.parent / "config" / "scenarios"

# sha256 of the samples and counters of each case in one-period calls, recorded from the plant before its
# per-call fast path (commit 62df5d0) with `_digest` below
RECORDED = {
    "wet_patch": "9ee938f7778538d469bda8150699e1ea1cec38b3e4f868a6635af1e549d0f5d1",
    "leaves_sensors": "f82c271078358ee502728a2d6d75b3c0c2da8b740f88ed3b13203387ec5e1fe9",
    "one_axle": "a99b577d690332a1b4c8d27a52e146e9a3de0c95d32de817d77324920f805e2d",
}


def _scenario(case: str):
    """(scenario, seconds) of a case, at a 1 kHz publish rate as in the live loop."""
    if case == "wet_patch":
        path, seconds, edit = SCENARIOS / "emu_full_wet_patch.yaml", 16.0, {}
    elif case == "leaves_sensors":
        path, seconds, edit = SCENARIOS / "control" / "emu_wet_observer.yaml", 8.0, {}
    else:
        path, seconds = SCENARIOS / "emu_full_wet_patch.yaml", 10.0
        edit = {"vehicle": {"mass": 43000.0, "axles": [{"position": 0.0}]}}
    doc = yaml.safe_load(path.read_text())
    doc.pop("controller", None)  # open loop: the profile's demand straight into the plant
    doc.update(edit, publish_rate=1000.0, duration=seconds)
    if case == "leaves_sensors":
        doc["track"] = [{"from": 20.0, "to": 200.0, "preset": "leaves"}]
    return scenario_from_doc(doc, path.parent, f"{path.name} ({case})"), seconds


def _run(case: str, block_periods: int):
    """Samples and final counters of a case, advanced `block_periods` periods per call."""
    scenario, seconds = _scenario(case)
    plant = make_plant(scenario)
    per = scenario.steps_per_sample
    n_periods = int(round(seconds * scenario.publish_rate))
    demands = scenario.demands(n_periods * per, plant.dt)
    parts = []
    for start in range(0, n_periods, block_periods):
        stop = min(n_periods, start + block_periods)
        parts.append(plant.advance(demands[start * per:stop * per], per))
    return VehicleSamples.concat(parts), plant


def _counters(plant) -> dict:
    return {"state": plant.state, "position": plant.position, "angles": list(plant.angles),
            "step_count": plant.step_count, "onsets": list(plant.onsets),
            "onset_times": [list(t) for t in plant.onset_times], "slip_distance": list(plant.slip_distance),
            "wheel_impulse": list(plant.wheel_impulse), "vehicle_impulse": plant.vehicle_impulse}


def _digest(samples: VehicleSamples, plant) -> str:
    h = hashlib.sha256()
    for name in VehicleSamples.__dataclass_fields__:
        value = np.ascontiguousarray(getattr(samples, name))
        h.update(name.encode() + str(value.dtype).encode() + str(value.shape).encode() + value.tobytes())
    h.update(repr(sorted(_counters(plant).items())).encode())
    h.update(repr(list(plant.drive_impulse)).encode())  # summed per call: only the same call pattern has its bits
    return h.hexdigest()


def _same_samples(a: VehicleSamples, b: VehicleSamples) -> None:
    for name in VehicleSamples.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), f"{name} differs"


@pytest.mark.parametrize("case", sorted(RECORDED))
def test_one_period_calls_give_the_recorded_bits_and_those_of_one_long_call(case):
    one, plant_one = _run(case, 1)
    long, plant_long = _run(case, 1000)  # one second per call, as `simulate` does
    _same_samples(one, long)
    assert _counters(plant_one) == _counters(plant_long)
    assert _digest(one, plant_one) == RECORDED[case]
    # the cases take the paths they are here for
    assert one.slipped.any() and sum(plant_one.onsets) > 0
    if case == "wet_patch":
        assert (one.adhesion_force[-1] < one.adhesion_force[0]).any()  # an axle is on the patch
    if case == "leaves_sensors":
        assert not np.array_equal(one.measured_wheel_speed, one.wheel_speed)


@pytest.mark.parametrize("period_calls", [False, True])
def test_switching_between_the_compiled_and_the_python_path_between_calls_keeps_the_bits(monkeypatch, period_calls):
    """The state lives in the compiled loop's work vector between compiled calls and in the attributes between
    Python ones: a run that changes path every few calls, and reads the state in between, is the compiled run;
    through `advance` or `advance_period` (whose Python calls go through `advance`)."""
    pytest.importorskip("numba")
    from railgrip_core.model import stick_loop
    from railgrip_core.model.plant import Plant
    if stick_loop.compiled() is None:
        pytest.skip("the compiled loop is switched off (RAILGRIP_NUMBA=0)")
    scenario, _ = _scenario("wet_patch")
    per = scenario.steps_per_sample
    n_periods = 7000  # to x ~ 21 m: the leading axle crosses the patch's edge
    reference = make_plant(scenario)
    demands = scenario.demands(n_periods * per, reference.dt)
    expected = reference.advance(demands, per)
    plant = make_plant(scenario)
    parts = []
    for k in range(n_periods):
        monkeypatch.setattr(plant, "use_compiled", (k // 3) % 4 != 0)  # 3 Python calls in every 12
        block = demands[k * per:(k + 1) * per]
        parts.append(copy.deepcopy(plant.advance_period(block)) if period_calls else plant.advance(block, per))
        if k % 5 == 0:
            assert plant.state.vehicle_speed > 0.0 and plant.position >= 0.0  # a read between calls
    _same_samples(VehicleSamples.concat(parts), expected)
    assert _counters(plant) == _counters(reference)
    assert plant.position > 20.0 and Plant.use_compiled


@pytest.mark.parametrize("case", sorted(RECORDED))
def test_advance_period_gives_advances_bits_every_period(case):
    """`Plant.advance_period` (the live loop's call: the plant's kept arrays) against `advance` on a second
    plant, every field's bits every period and the counters, on the recorded cases (sensors on and off); the
    periods in which Python takes a step go through `advance` after the compiled run is undone, and the run
    has both kinds."""
    scenario, seconds = _scenario(case)
    reference, plant = make_plant(scenario), make_plant(scenario)
    per = scenario.steps_per_sample
    n_periods = int(round(seconds * scenario.publish_rate))
    demands = scenario.demands(n_periods * per, plant.dt)
    whole = []
    plant_advance = plant.advance

    def counted(*args):
        whole.append(plant.step_count)
        return plant_advance(*args)

    plant.advance = counted
    parts = []
    for k in range(n_periods):
        block = demands[k * per:(k + 1) * per]
        expected = reference.advance(block, per)
        got = plant.advance_period(block)
        _same_samples(got, expected)
        parts.append(copy.deepcopy(got))  # the next call writes over `got`
    assert _counters(plant) == _counters(reference)
    assert list(plant.drive_impulse) == list(reference.drive_impulse)
    assert _digest(VehicleSamples.concat(parts), plant) == RECORDED[case]
    from railgrip_core.model import stick_loop
    if stick_loop.compiled() is not None:
        assert 0 < len(whole) < n_periods / 2  # mostly the kept arrays, some periods through `advance`


def test_advance_period_refuses_demands_of_another_axle_count():
    scenario, _ = _scenario("one_axle")
    plant = make_plant(scenario)
    with pytest.raises(ValueError, match="columns"):
        plant.advance_period(np.zeros((scenario.steps_per_sample, 2)))


def test_the_compiled_drive_impulse_sum_is_numpys_sum():
    """`stick_loop._pairwise_sum` against np.sum over a row, for the lengths of one period and of long calls."""
    pytest.importorskip("numba")
    from railgrip_core.model import stick_loop
    if stick_loop.compiled() is None:
        pytest.skip("the compiled loop is switched off (RAILGRIP_NUMBA=0)")
    rng = np.random.default_rng(17)
    lengths = [*range(1, 300), 1000, 1023, 1024, 4097, 10000, 20000]
    for n in lengths:
        row = np.maximum(rng.normal(size=n) * 10.0 ** rng.integers(-3, 6, size=n), 0.0)
        assert 0.0 + stick_loop._pairwise_sum(row, 0, n) == row.sum(), n
