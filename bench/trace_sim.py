"""The sim node with timestamps on a command's path, for bench_node.py --trace (a probe, not part of the node).

    python bench/trace_sim.py OUT.npz sim [railgrip sim arguments ...]

Wraps, from outside the node's code, the calls a command passes through and notes the wall clock
(time.time_ns, the clock of DDS's source and reception timestamps) at each:
* per command taken: its value, the sim reader's DDS reception timestamp, when SimNode took it (entry to
  `_take_commands`: the executor's callback or `drain_commands`) and when it was held (after the lock);
* per tick: when the loop woke for it (`_LoopStats.lateness`, right after the pacing wait), when `advance`
  began (the lock taken) and ended, when applied_torque was published, when the bag had the period, and the
  torque the period applied.
Written to OUT.npz when the node stops.  The wrappers cost a few µs per tick, on the traced run only.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from railgrip_ros import sim_node


def install(out_path: str) -> None:
    now = time.time_ns
    cmds: list[tuple] = []  # (value, dds received, taken, held)
    ticks: list[tuple] = []  # (wake, advance start, advance end, applied_torque published, bag written, torque)
    tick = {}

    take = sim_node.SimNode._take_commands

    def traced_take(self, batch, axle=0):
        t_taken = now()
        take(self, batch, axle)
        t_held = now()
        for data, info in batch:
            try:
                value = sim_node.cdr.decode_float64(data)
            except Exception:
                continue
            cmds.append((value, info.get("received_timestamp", 0), t_taken, t_held))

    lateness = sim_node._LoopStats.lateness

    def traced_lateness(self, late_ns, overrun):
        tick["wake"] = now()
        lateness(self, late_ns, overrun)

    start = sim_node.SimNode.start

    def traced_start(self):
        advance = self.sim.advance

        def traced_advance(torques, n):
            t0 = now()
            out = advance(torques, n)
            tick.update(adv0=t0, adv1=now(), torque=float(np.ravel(torques)[0]))
            return out
        self.sim.advance = traced_advance

        class Published:  # applied_torque's publisher, noting when its publish returned
            def __init__(self, pub):
                self.pub = pub

            def publish(self, data):
                self.pub.publish(data)
                tick["pub"] = now()
        self._pubs["applied_torque"] = Published(self._pubs["applied_torque"])
        if self.sink is not None:
            write_period = self.sink.write_period

            def traced_write_period(t_ns, channels, payloads):
                write_period(t_ns, channels, payloads)
                if len(payloads) == 7 and "adv1" in tick:  # a tick's period (a command burst has other lengths)
                    ticks.append((tick.get("wake", 0), tick["adv0"], tick["adv1"], tick.get("pub", 0), now(),
                                  tick["torque"]))
                    tick.clear()
            self.sink.write_period = traced_write_period
        start(self)

    stop = sim_node.SimNode.stop

    def traced_stop(self):
        stop(self)
        if cmds or ticks:
            np.savez(out_path, cmd_value=np.array([c[0] for c in cmds], dtype=np.float64),
                     cmd_ns=np.array([c[1:] for c in cmds], dtype=np.int64).reshape(-1, 3),
                     tick_ns=np.array([t[:5] for t in ticks], dtype=np.int64).reshape(-1, 5),
                     tick_torque=np.array([t[5] for t in ticks], dtype=np.float64))
            cmds.clear()
            ticks.clear()

    sim_node.SimNode._take_commands = traced_take
    sim_node._LoopStats.lateness = traced_lateness
    sim_node.SimNode.start = traced_start
    sim_node.SimNode.stop = traced_stop


if __name__ == "__main__":
    from railgrip_ros import cli

    install(sys.argv[1])
    sys.exit(cli.main(sys.argv[2:]))
