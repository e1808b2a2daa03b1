"""Who takes a node's torque commands from DDS: the executor (a callback per message) or the loop thread itself,
right before the step that applies them.

Measured (bench/bench_node.py --trace, FIFO 10): the executor took a command a median 1.0 ms (p99 3.5 ms) after
DDS had it in the reader; its Python (a wait set rebuilt per spin, a task per callback) then also held the GIL
while the loop thread woke for its tick.  A free-running loop that takes what DDS holds right before each step
(the same rcl take, ~10 µs) puts neither on the command's path.  The executor keeps the commands while the loop
does not tick freely (lock-step, waiting for the first command, paused): there a command must wake the loop.

Both take under one lock, each take and its handling at once, so commands are handled in the order DDS hands
them out (latest wins, lock-step queues in order) whoever takes them.

In lock-step the loop takes every command itself, also while it waits for one: it waits in a wait set of its
own (`TakeWaiter`: the command subscriptions and a guard condition a pause or a stop triggers) instead of on a
callback per command.  The executor took each of them as a Python task (~0.2 ms of CPU per message on this
machine, bench/RESULTS.md) and held the GIL while the loop wanted it.  A subscription is in one wait set only:
the executor leaves those of `CommandIntake` out while `loop_takes` is set, and in lock-step it is set before
the executor first spins.  `railgrip drive` (its /clock) and `railgrip antislip` (its sensor, demand and /clock
topics) take their inputs the same way: `taken_by_caller()` as their subscriptions' group, a TakeWaiter, and
`take_all` per subscription.
"""

from __future__ import annotations

import threading
from contextlib import ExitStack, contextmanager

from rclpy.callback_groups import CallbackGroup
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy


class CommandIntake(CallbackGroup):
    """The callback group of the command subscriptions.

    `loop_takes` True: the executor leaves the subscriptions out of its wait set (from its next spin on) and the
    loop takes commands under `lock`; False: the executor takes them, its take and callback under `lock`."""

    def __init__(self):
        super().__init__()
        self.lock = threading.Lock()
        self.loop_takes = False

    def can_execute(self, entity) -> bool:
        return not self.loop_takes

    def beginning_execution(self, entity) -> bool:
        self.lock.acquire()  # held over the executor's take and callback (rclpy then calls ending_execution)
        return True

    def ending_execution(self, entity) -> None:
        self.lock.release()


class TakeWaiter:
    """Waits, off the executor, until one of `subscriptions` holds a message or `wake` is called (the GIL is
    released while it waits); the caller then takes the messages itself (rcl take).

    The wait set is made once; rcl_wait leaves only the ready entities in it, so each wait clears it and adds
    the subscriptions (and the guard condition) again.  `wakeable` False: no guard condition (a node's own loop
    that a stop ends within its wait's timeout; `wake` then does nothing)."""

    def __init__(self, subscriptions, context, *, wakeable: bool = True):
        self._subs = list(subscriptions)
        self._context = context
        # not a node's: no executor waits on it
        self._guard = GuardCondition(None, None, context) if wakeable else None
        self._wait_set = _rclpy.WaitSet(len(self._subs), int(wakeable), 0, 0, 0, 0, context.handle)
        self._handles = [sub.handle for sub in self._subs]
        self._held = False  # inside `holding`

    def wake(self) -> None:
        """End a wait now (a pause, a resume or a stop)."""
        if self._guard is not None:
            self._guard.trigger()

    @contextmanager
    def holding(self):
        """Hold the handles `wait` needs (as rclpy's executor does per wait) for as long as this lasts, so that
        a wait costs only the wait: the caller's loop, which ends before the node's entities are destroyed."""
        with ExitStack() as held:
            self._enter(held)
            self._held = True
            try:
                yield self
            finally:
                self._held = False

    def _enter(self, held: ExitStack) -> None:
        for sub in self._subs:
            held.enter_context(sub.handle)
        if self._guard is not None:
            held.enter_context(self._guard.handle)
        held.enter_context(self._context.handle)

    def wait(self, timeout_s: float) -> bool:
        """Block up to `timeout_s` [s]; True if a subscription has a message to take."""
        if self._held:
            return self._wait(timeout_s)
        with ExitStack() as held:  # the handles must outlive the wait (as in rclpy's executor)
            self._enter(held)
            return self._wait(timeout_s)

    def _wait(self, timeout_s: float) -> bool:
        ws = self._wait_set
        ws.clear_entities()
        for handle in self._handles:
            ws.add_subscription(handle)
        if self._guard is not None:
            ws.add_guard_condition(self._guard.handle)
        ws.wait(int(timeout_s * 1e9))
        return bool(ws.get_ready_entities("subscription"))

    def destroy(self) -> None:
        if self._guard is not None:
            self._guard.destroy()


def taken_by_caller() -> CommandIntake:
    """A callback group the executor never takes from: its subscriptions are taken with `take_all`."""
    group = CommandIntake()
    group.loop_takes = True
    return group


def take_all(sub, handle, limit: int = 10000) -> int:
    """Take up to `limit` messages `sub` holds, in order, calling `handle(raw CDR)` on each (the callback the
    executor would have called, without the task machinery); how many were taken."""
    n = 0
    while n < limit:
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
        if taken is None:
            break
        handle(taken[0])
        n += 1
    return n


def latest_qos():
    """Keep-last 1, reliable: a reader of which only the newest message counts (/clock for a node that only needs
    to know how far the sim is, a lock-step node's sensor at its control instant).  It matches the sim's
    keep-last-1000 writers; a message it replaced unread was not needed."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE)


def take_latest(sub):
    """(raw CDR, message info) of the newest message `sub` holds (the older ones are taken and dropped), or
    None if it holds none."""
    last = None
    handle = sub.handle
    with handle:
        while True:
            taken = handle.take_message(sub.msg_type, True)
            if taken is None:
                return last
            last = taken
