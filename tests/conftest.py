"""Shared fixtures: an isolated ROS domain per test run, `railgrip` subprocesses, an in-process test node.

* `needs_ros`, `needs_dask`: skip markers for tests that need rclpy or Dask (declared once, here).
* `ros_env` (session): the environment every DDS participant of this run uses -- a ROS_DOMAIN_ID in 1..100
  picked from the pid and held with a lock file so two concurrent runs never share one, and discovery kept on
  the local host.  It is also put into os.environ, so rclpy in the test process joins the same domain.
* `railgrip(*args)` / `start_railgrip(*args)`: the `railgrip` command of the current interpreter's venv
  (`sys.executable -m railgrip_ros.cli`), run to completion or started in the background.
* `ros_node` (module): an rclpy node spinning in a thread of the test process, with helpers to collect topics,
  publish and call services.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from railgrip_ros.domain_lock import isolated_ros_env, lock_free_domain

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "config" / "emu_bo2222bo.yaml"
HAVE_RCLPY = importlib.util.find_spec("rclpy") is not None
needs_ros = pytest.mark.skipif(not HAVE_RCLPY, reason="rclpy is not installed (pip install railgrip[ros])")
HAVE_DASK = importlib.util.find_spec("distributed") is not None
needs_dask = pytest.mark.skipif(not HAVE_DASK, reason="Dask is not installed (pip install railgrip[sweep])")

WAIT = 60.0  # [s] wall: how long a test waits for something before it fails (never a pass/fail timing)


def _lock_domain() -> tuple[int, object]:
    """A ROS_DOMAIN_ID in 1..100, starting from the pid, that no other test run on this machine holds."""
    return lock_free_domain()


@pytest.fixture(scope="session")
def ros_env():
    domain, lock = _lock_domain()
    env = {**isolated_ros_env(domain), "PYTHONUNBUFFERED": "1"}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    full = dict(os.environ)
    full.pop("ROS_STATIC_PEERS", None)
    yield full
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    lock.close()


def railgrip_cmd(*args) -> list[str]:
    return [sys.executable, "-m", "railgrip_ros.cli", *map(str, args)]


@pytest.fixture
def railgrip(ros_env):
    """Run `railgrip ARGS...` to completion: CompletedProcess with text stdout/stderr."""
    def run(*args, timeout: float = 120.0, **kw):
        return subprocess.run(railgrip_cmd(*args), env=ros_env, capture_output=True, text=True, timeout=timeout,
                              cwd=REPO, **kw)
    return run


@pytest.fixture
def start_railgrip(ros_env, tmp_path):
    """Start `railgrip ARGS...` in the background (stderr to a file); every process is stopped at teardown."""
    procs: list[subprocess.Popen] = []

    def start(*args, **kw) -> subprocess.Popen:
        log = open(tmp_path / f"proc{len(procs)}.log", "w+")
        proc = subprocess.Popen(railgrip_cmd(*args), env=ros_env, stdout=log, stderr=subprocess.STDOUT, cwd=REPO,
                                text=True, **kw)
        proc.log = log  # type: ignore[attr-defined]
        procs.append(proc)
        return proc

    yield start
    for proc in procs:  # a clean stop: a killed DDS participant stays "matched" for its lease time
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        proc.log.close()


def output(proc: subprocess.Popen) -> str:
    proc.log.flush()
    proc.log.seek(0)
    return proc.log.read()


def wait_for(predicate, what: str, timeout: float = WAIT, period: float = 0.02, proc=None, state=None):
    """Poll until predicate() is truthy (returns it) or fail naming `what`.

    `proc`: a process the wait depends on; if it exits first, fail at once with its exit status and output
    (instead of waiting out the timeout for something that can no longer come).  `state()`: a text added to
    the failure message (what was received), so that a failure says what was found instead."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"waiting for {what}: the process exited with status {proc.returncode}"
                        f"{'; ' + state() if state else ''}\n{output(proc)}")
        time.sleep(period)
    pytest.fail(f"timed out after {timeout:g} s waiting for {what}{'; ' + state() if state else ''}"
                f"{chr(10) + output(proc) if proc is not None else ''}")


class RosTestNode:
    """An rclpy node of the test process: collects topics, publishes, calls services (spun in a thread).

    Entities are created and destroyed only through this class (`collect`, `publisher`, `destroy`, `call`),
    between two turns of the executor (`_turn` lock).  In rclpy Jazzy a subscription or publisher destroyed
    while the executor thread builds its wait set makes the executor raise InvalidHandle (from the entity's
    QoS event handler, `EventHandler.add_to_wait_set`) and stop spinning: this process then hears nothing
    more, and every later wait times out (reproduced: the executor died on the 18th of 150 create/destroy
    cycles against a running sim).  Should the thread still stop, `error` says why and the waits fail with
    it at once."""

    def __init__(self):
        import rclpy
        from rclpy.executors import MultiThreadedExecutor
        from rclpy.node import Node

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("railgrip_test", context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.data: dict[str, list] = {}
        self.error: str | None = None  # why the executor thread stopped, if it did
        self._turn = threading.Lock()  # held for one turn of the executor, and to create or destroy entities
        # How many threads wait for `_turn` to change entities.  A Lock is not fair: the executor thread, which
        # takes it again at once after each turn, kept it from a waiting `collect` for seconds at a time (a
        # fixture that collects 15 topics took 72 s to set up on one machine); it lets a waiter go first.
        self._waiting = 0
        self._waiting_lock = threading.Lock()
        self._closing = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            while not self._closing.is_set() and self.context.ok():
                with self._turn:
                    self.executor.spin_once(timeout_sec=0.02)
                while self._waiting and not self._closing.is_set():  # an entity change goes first
                    time.sleep(0.001)
        except BaseException as err:  # noqa: BLE001 -- kept, and every later wait fails with it
            import traceback
            self.error = "".join(traceback.format_exception(err))

    def check(self) -> None:
        """Fail at once if the executor thread has stopped (nothing more can be received)."""
        if self.error is not None:
            pytest.fail(f"the test process's executor stopped, it receives nothing more:\n{self.error}")

    @contextlib.contextmanager
    def _between_turns(self):
        """Hold `_turn` between two turns of the executor, ahead of its next turn."""
        with self._waiting_lock:
            self._waiting += 1
        try:
            with self._turn:
                yield
        finally:
            with self._waiting_lock:
                self._waiting -= 1

    def publisher(self, msg_cls, topic: str, qos):
        with self._between_turns():
            return self.node.create_publisher(msg_cls, topic, qos)

    def destroy(self, *entities) -> None:
        """Destroy subscriptions, publishers and clients between two turns of the executor."""
        from rclpy.client import Client
        from rclpy.publisher import Publisher

        with self._between_turns():
            for entity in entities:
                if isinstance(entity, Publisher):
                    self.node.destroy_publisher(entity)
                elif isinstance(entity, Client):
                    self.node.destroy_client(entity)
                else:
                    self.node.destroy_subscription(entity)

    def collect(self, topic: str, msgtype: str, qos=None):
        """Keep every message of `topic` (decoded by railgrip_core.bagio.cdr from the raw bytes: cheaper than rclpy's
        deserialisation, which matters at 8 kHz in one Python process); /clock values are int ns."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from railgrip_core.bagio import cdr
        from railgrip_ros.conversions import message_class

        self.data.setdefault(topic, [])
        if msgtype.endswith("Float64"):
            decode = cdr.decode_float64
        elif msgtype.endswith("UInt8"):
            decode = cdr.decode_uint8
        elif msgtype.endswith("Clock"):
            clock = struct.Struct("<iI")  # builtin_interfaces/Time after the 4-byte CDR header

            def decode(data):
                sec, nanosec = clock.unpack_from(data, 4)
                return sec * 1_000_000_000 + nanosec
        else:
            def decode(data):
                return cdr.decode(msgtype, bytes(data))

        def cb(data):
            value = decode(data)
            with self.lock:
                self.data[topic].append(value)
        qos = qos or QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        with self._between_turns():
            return self.node.create_subscription(message_class(msgtype), topic, cb, qos, raw=True)

    def values(self, topic: str) -> list:
        with self.lock:
            return list(self.data.get(topic, []))

    def count(self, topic: str) -> int:
        with self.lock:
            return len(self.data.get(topic, []))

    def wait_seen(self, topic: str, predicate, what: str, *, after: int = 0, proc=None, timeout: float = WAIT) -> int:
        """Wait until a message of `topic` whose value satisfies `predicate` has been received, at index
        `after` or later of what was collected; returns its index.

        Every message is kept, so this asks whether the value was *ever* seen: a value the sim held only
        briefly (a 0.2 s plateau before a timeout ramp) is found however late this process takes it from
        DDS, whereas a poll of the latest value misses it whenever the collector falls behind by more than
        the plateau (this process takes ~7000 callbacks/s per sim and lags under load)."""
        scanned = [after]

        def found():
            self.check()
            with self.lock:
                new = self.data.get(topic, [])[scanned[0]:]
            for i, value in enumerate(new):
                if predicate(value):
                    return scanned[0] + i + 1  # +1: index 0 is a hit too, and 0 is falsy
            scanned[0] += len(new)
            return None

        def state():
            values = self.values(topic)
            return (f"{len(values)} messages of {topic} received, {len(values) - after} since index {after}, "
                    f"last {values[-1] if values else None!r}")

        return wait_for(found, what, timeout=timeout, proc=proc, state=state) - 1

    def clear(self, topic: str) -> None:
        with self.lock:
            self.data[topic] = []

    def call(self, srv_cls, name: str, request, timeout: float = WAIT):
        with self._between_turns():
            client = self.node.create_client(srv_cls, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                pytest.fail(f"service {name} did not appear")
            future = client.call_async(request)
            end = time.monotonic() + timeout
            while not future.done() and time.monotonic() < end:
                self.check()
                time.sleep(0.01)
            if not future.done():
                pytest.fail(f"service {name} did not answer")
            return future.result()
        finally:
            self.destroy(client)

    def close(self):
        self._closing.set()
        self._thread.join()
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope="module")
def ros_node(ros_env):
    if not HAVE_RCLPY:
        pytest.skip("rclpy is not installed")
    node = RosTestNode()
    yield node
    node.close()
