"""SIGINT and SIGTERM at any moment of a recording command's start-up (importing rclpy, starting DDS, opening
the bag, the first ticks) stop it with exit status 0 and either a finished bag or the one line saying that no
bag was started.

The signal goes at several delays after the command has installed its handlers (seen in /proc/PID/status,
SigCgt); which of the two outcomes a delay gives depends on the machine's load, so the assertions are on the
outcome being one of the two, complete, never on which one or when."""

from __future__ import annotations

import signal
import subprocess
import time
import warnings

import pytest

from conftest import PARAMS, REPO, WAIT, needs_ros, railgrip_cmd
from railgrip_core.bagio.bag import BagRecoveryWarning, read_bag

pytestmark = [needs_ros, pytest.mark.ros]

DELAYS = (0.0, 0.05, 0.15, 0.4, 1.0, 2.5)  # [s] wall after the handlers are in place
MAGIC = b"\x89MCAP0\r\n"


def catches(pid: int, signum: int) -> bool:
    """Whether process `pid` has a handler for `signum` (its SigCgt mask in /proc)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("SigCgt:"):
                    return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
    except FileNotFoundError:
        pass
    return False


def stop_during_start(ros_env, args, signum: int, delay: float) -> subprocess.CompletedProcess:
    proc = subprocess.Popen(railgrip_cmd(*args), env=ros_env, cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + WAIT
    # SIGTERM: Python itself catches SIGINT from its first moment; SIGTERM only once railgrip's code runs
    while not catches(proc.pid, signal.SIGTERM) and proc.poll() is None and time.monotonic() < end:
        time.sleep(0.001)
    assert proc.poll() is None, proc.communicate()
    time.sleep(delay)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=WAIT)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def assert_finished_or_no_bag(r: subprocess.CompletedProcess, bag, prog: str, signum: int) -> str:
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    no_bag = [line for line in r.stderr.splitlines() if "no bag was started" in line]
    if not bag.exists():
        assert no_bag == [f"{prog}: stopped by {signal.Signals(signum).name} during start-up: no bag was started"], \
            r.stderr
        return "no bag"
    assert no_bag == [], r.stderr
    assert bag.read_bytes().endswith(MAGIC)  # finished: footer and closing magic written
    with warnings.catch_warnings():
        warnings.simplefilter("error", BagRecoveryWarning)  # a cut file would be read with this warning
        run = read_bag(bag, require_railgrip=False)
    return "finished bag" if run.metadata else "bag without metadata"


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_sim_stopped_during_start_up(ros_env, tmp_path, signum):
    outcomes = []
    for delay in DELAYS:
        bag = tmp_path / f"sim_{delay:g}.mcap"
        r = stop_during_start(ros_env, ["sim", "--params", PARAMS, "--record", bag], signum, delay)
        outcome = assert_finished_or_no_bag(r, bag, "railgrip sim", signum)
        assert outcome != "bag without metadata"  # the node writes its provenance when it opens the bag
        if outcome == "finished bag":
            assert "railgrip" in read_bag(bag).metadata
        outcomes.append(outcome)
    print(dict(zip(DELAYS, outcomes)))


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_record_stopped_during_start_up(ros_env, tmp_path, signum):
    outcomes = []
    for delay in DELAYS[::2]:
        bag = tmp_path / f"rec_{delay:g}.mcap"
        r = stop_during_start(ros_env, ["record", "--out", bag], signum, delay)
        outcomes.append(assert_finished_or_no_bag(r, bag, "railgrip record", signum))
    print(dict(zip(DELAYS[::2], outcomes)))
