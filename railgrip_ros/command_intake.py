"""Who takes a node's torque commands from DDS: the executor (a callback per message) or the loop thread itself,
right before the step that applies them.

Measured (bench/bench_node.py --trace, FIFO 10): the executor took a command a median 1.0 ms (p99 3.5 ms) after
DDS had it in the reader; its Python (a wait set rebuilt per spin, a task per callback) then also held the GIL
while the loop thread woke for its tick.  A free-running loop that takes what DDS holds right before each step
(the same rcl take, ~10 µs) puts neither on the command's path.  The executor keeps the commands while the loop
does not tick freely (lock-step, waiting for the first command, paused): there a command must wake the loop.

Both take under one lock, each take and its handling at once, so commands are handled in the order DDS hands
them out (latest wins, lock-step queues in order) whoever takes them.
"""

from __future__ import annotations

import threading

from rclpy.callback_groups import CallbackGroup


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
