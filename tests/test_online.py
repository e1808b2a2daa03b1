"""The live controller's core (railgrip_core.control.online) against the batch closed loop: fed the same
samples message by message, in any order between topics, it asks the controller the same questions and gives
the same commands, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from railgrip_core.control import controller_from_mapping
from railgrip_core.control.loop import profile_demand, run_closed_loop
from railgrip_core.control.online import OnlineLoop
from railgrip_core.control.single_axle import SingleAxlePlant
from railgrip_core.errors import ParameterError
from railgrip_core.model.params import load_params_file
from railgrip_core.model.profiles import TorqueProfile

from conftest import PARAMS

P = load_params_file(PARAMS)
DEMAND = TorqueProfile.from_pairs([[0.0, 0.0], [5.0, 27000.0], [8.0, 27000.0]])
DOCS = [{"type": "slip_speed"}, {"type": "reduce_on_slip"}, {"type": "observer", "inertia": P.inertia}]


def batch(doc, duration=8.0):
    return run_closed_loop(SingleAxlePlant(P), controller_from_mapping(doc), profile_demand(DEMAND, 1e-3),
                           duration, 1000.0)


def messages(run, demand_fn, rng=None, lag=0):
    """The messages a live sim + driver would send, per sample: demand for the period starting at the sample's
    start, then /clock and the sensors.  With rng the topics of a sample come in a random order, and /clock may
    come up to `lag` samples late."""
    s = run.samples
    out = [("demand", demand_fn(0.0)), ("clock", 0)]
    late = []
    for k in range(len(s)):
        t_ns = int(s.time_ns[k])
        group = [("wheel", float(s.measured_wheel_speed[k, 0])), ("vehicle", float(s.measured_vehicle_speed[k])),
                 ("demand", demand_fn(t_ns * 1e-9))]
        late.append(("clock", t_ns))
        if rng is not None:
            rng.shuffle(group)
            while late and (len(late) > lag or rng.random() < 0.5):
                group.append(late.pop(0))
        else:
            group.append(late.pop(0))
        out += group
    return out + late


def feed(loop, msgs):
    sent = []
    for kind, value in msgs:
        if kind == "clock":
            loop.clock(value)
        elif kind == "wheel":
            loop.wheel_speed(0, value)
        elif kind == "vehicle":
            loop.vehicle_speed(value)
        else:
            loop.demand(value)
        sent += loop.pop_commands()
    return sent


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: d["type"])
@pytest.mark.parametrize("shuffled", [False, True])
def test_online_gives_the_batch_commands(doc, shuffled):
    run = batch(doc)
    ctrl = controller_from_mapping(doc)
    loop = OnlineLoop(ctrl, 1, (P.wheel_radius,), 1000.0, demand_per_period=True, every_sample=True)
    rng = np.random.default_rng(7) if shuffled else None
    sent = feed(loop, messages(run, profile_demand(DEMAND, 1e-3), rng, lag=5))
    # one command per period (the initial one at /clock 0, then one per sample); the last sample's is extra
    times = [t for t, _ in sent]
    assert times == [0] + list(run.samples.time_ns)
    live = np.array([c for _, c in sent[:-1]])
    np.testing.assert_array_equal(live, run.samples.demand)
    assert loop.calls == len(run.control_times) + 1 and loop.error is None


def test_online_sends_at_the_control_rate_and_ignores_resent_clocks():
    run = batch(DOCS[0], duration=0.1)
    loop = OnlineLoop(controller_from_mapping(DOCS[0]), 1, (P.wheel_radius,), 1000.0)
    msgs = messages(run, profile_demand(DEMAND, 1e-3))
    sent = feed(loop, msgs[:2] + [("clock", 0)] * 3 + msgs[2:])
    assert [t for t, _ in sent] == [0] + [10_000_000 * j for j in range(1, 11)]


def test_online_waits_for_the_periods_demand():
    loop = OnlineLoop(controller_from_mapping(DOCS[0]), 1, (P.wheel_radius,), 1000.0, demand_per_period=True)
    for k in range(1, 11):
        loop.clock(k * 1_000_000)
        loop.wheel_speed(0, 0.0)
        loop.vehicle_speed(0.0)
    assert loop.pop_commands() == [] and loop.calls == 0
    for _ in range(10):
        loop.demand(5000.0)
    assert loop.pop_commands() == [] and loop.calls == 0  # the demand for the period starting at 10 ms is no. 10
    loop.demand(5000.0)
    assert [t for t, _ in loop.pop_commands()] == [10_000_000] and loop.calls == 1


def test_online_holds_its_initial_commands_until_the_first_demand():
    """With demand_per_period the k-th demand counts as period k's, so the first one must be period 0's: the
    initial commands at /clock 0 (which a lock-step sim needs to run period 0) wait for it.  Without the wait a
    sim ran ahead on them and a driver that matched late (it starts at the /clock it hears first) sent period
    5's demand first, which the controller then took for period 0's."""
    loop = OnlineLoop(controller_from_mapping(DOCS[0]), 1, (P.wheel_radius,), 1000.0, demand_per_period=True,
                      every_sample=True)
    loop.clock(0)
    loop.clock(0)  # re-sent while the sim waits
    assert loop.pop_commands() == []
    loop.demand(5000.0)
    assert loop.pop_commands() == [(0, (0.0,))]
    loop.clock(0)
    loop.demand(5000.0)
    assert loop.pop_commands() == []  # once only
    latest = OnlineLoop(controller_from_mapping(DOCS[0]), 1, (P.wheel_radius,), 1000.0, every_sample=True)
    latest.clock(0)
    assert latest.pop_commands() == [(0, (0.0,))]  # the latest demand holds: nothing to count, nothing to wait for


def test_online_stops_after_a_controller_error():
    class Bad:
        name, rate = "bad", 1000.0

        def command(self, m):
            return (float("nan"),) if m.t > 0.0025 else (1.0,)

    loop = OnlineLoop(Bad(), 1, (0.42,), 1000.0)
    loop.demand(1.0)
    for k in range(1, 6):
        for feed_one in (lambda: loop.clock(k * 1_000_000), lambda: loop.wheel_speed(0, 1.0),
                         lambda: loop.vehicle_speed(0.4)):
            feed_one()
    assert [t for t, _ in loop.pop_commands()] == [1_000_000, 2_000_000]
    assert "controller `bad` stopped at t = 0.0030 s" in str(loop.error)


def test_online_checks_the_rate_against_the_publish_rate():
    with pytest.raises(ParameterError, match="controller.rate"):
        OnlineLoop(controller_from_mapping({"type": "slip_speed", "rate": 300.0}), 1, (0.42,), 1000.0)


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: d["type"])
def test_online_ahead_gives_every_samples_commands_from_the_instants_samples_alone(doc):
    """`ahead` with `sample` (the antislip node beside a lock-step sim): fed only the control instants' samples,
    it sends, at each instant, the command of every period up to the next one: period for period the floats
    that `every_sample` sends fed every message, and the batch loop's; `stop_time` drops those of periods
    that start at or after it."""
    run = batch(doc)
    demand = profile_demand(DEMAND, 1e-3)
    every = OnlineLoop(controller_from_mapping(doc), 1, (P.wheel_radius,), 1000.0, demand_per_period=True,
                       every_sample=True)
    reference = feed(every, messages(run, demand))[:-1]  # the last sample's answer is beyond the run
    n = len(run.samples)
    stop = 7.995  # not a control instant: the last instant's batch is cut short
    ahead = OnlineLoop(controller_from_mapping(doc), 1, (P.wheel_radius,), 1000.0, demand_per_period=True,
                       ahead=True, stop_time=stop)
    ahead.clock(0)
    assert ahead.start_pending and ahead.pop_commands() == []  # the initial commands wait for period 0's demand
    ahead.demand(demand(0.0))
    sent, s = ahead.pop_commands(), run.samples
    for k in range(n):
        t_ns = int(s.time_ns[k])
        ahead.demand(demand(t_ns * 1e-9))  # the driver's demand for the period starting at this sample
        sent += ahead.pop_commands()
        if t_ns % ahead.ctrl_ns == 0:
            assert ahead.next_instant_ns == t_ns
            ahead.sample(t_ns, (float(s.measured_wheel_speed[k, 0]),), float(s.measured_vehicle_speed[k]))
            sent += ahead.pop_commands()
    ahead.sample(int(s.time_ns[-1]), (0.0,), 0.0)  # a repeated time is ignored
    assert ahead.pop_commands() == []
    kept = [(t, c) for t, c in reference if t < round(stop * 1e9)]
    assert [t for t, _ in sent] == [t for t, _ in kept]
    np.testing.assert_array_equal(np.array([c for _, c in sent]), np.array([c for _, c in kept]))
    np.testing.assert_array_equal(np.array([c for _, c in sent]), run.samples.demand[:len(sent)])
    assert ahead.calls == every.calls == len(run.control_times) + 1  # + the instant at the end of the run
