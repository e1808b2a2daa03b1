"""The command rule (railgrip_core.model.command_rule): refusal, clamp, hold and the timeout ramp, by hand."""

import math

from railgrip_core.model.command_rule import accepted, clamp, hold_then_ramp, is_late, ramp_down, ramp_drop


def test_refusal_and_clamp():
    assert accepted(1.0) and not accepted(math.nan) and not accepted(math.inf)
    assert clamp(70000.0, 60000.0) == 60000.0 and clamp(-70000.0, 60000.0) == -60000.0
    assert clamp(123.0, 60000.0) == 123.0


def test_hold_then_ramp_to_zero_and_not_past_it():
    # command 12 N·m given at t = 0, timeout 3 steps of 1000 ns, ramp 5 N·m per step
    calls = []
    out = hold_then_ramp(12.0, 0, 12.0, 0, 8, 1000, 3000, 5.0, lambda i, m: calls.append((i, m)))
    assert out == [12.0, 12.0, 12.0, 7.0, 2.0, 0.0, 0.0, 0.0]
    assert calls == [(3, 12.0)]  # once, at the first late step, with the torque it ramps from
    assert hold_then_ramp(-12.0, 0, -12.0, 0, 5, 1000, 3000, 5.0) == [-12.0, -12.0, -12.0, -7.0, -2.0]


def test_no_timeout_and_no_command_hold():
    assert hold_then_ramp(4.0, 0, 4.0, 10**9, 3, 1000, 0, 5.0) == [4.0] * 3  # 0 = never
    assert hold_then_ramp(0.0, None, 0.0, 10**9, 3, 1000, 3000, 5.0) == [0.0] * 3  # no command yet
    assert not is_late(2999, 0, 3000) and is_late(3000, 0, 3000) and not is_late(10**9, 0, 0)
    assert ramp_down(-1.0, 5.0) == 0.0 and ramp_drop(50000.0, 1e-4) == 50000.0 * 1e-4
