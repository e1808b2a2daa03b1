"""Benchmark: what writing a bag costs per publish period, vehicle layout against the legacy layout.

Run from the repository root:  python bench/bench_bag_write.py [--periods N]

The legacy layout writes 7 messages a period (six state topics and /clock); the vehicle layout of N axles writes
7N + 5 (six per axle, the measured wheel speeds, vehicle speed and position, the measured speed, joint_states and
/clock; `railgrip_core.bagio.recording`).  Both through the same `Ros2BagWriter`, in the same process, best of 3, on
samples of random values (the values do not change the cost).  Printed: microseconds per period, the ratio to the
legacy baseline and the real-time factor the writing alone would allow at a 1 kHz publish rate.

Not a test: it prints a table.  Wall times are of one process on whatever machine runs it.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from railgrip_core.bagio.mcap_writer import Ros2BagWriter
from railgrip_core.bagio.recording import open_topics, open_vehicle_topics, write_samples, write_vehicle_samples
from railgrip_core.model.solver import Samples
from railgrip_core.model.vehicle_samples import VehicleSamples

PERIOD_NS = 1_000_000  # 1 kHz


def legacy_samples(n: int, rng) -> Samples:
    return Samples(np.arange(1, n + 1, dtype=np.int64) * PERIOD_NS, *rng.normal(size=(5, n)),
                   (rng.random(n) < 0.3).astype(np.uint8))


def vehicle_samples(n: int, n_axles: int, rng) -> VehicleSamples:
    fields = VehicleSamples.__dataclass_fields__
    one = {"vehicle_speed", "vehicle_position", "measured_vehicle_speed"}
    values = {f: rng.normal(size=(n,) if f in one else (n, n_axles)) for f in fields if f not in ("time_ns", "slipped")}
    return VehicleSamples(time_ns=np.arange(1, n + 1, dtype=np.int64) * PERIOD_NS,
                          slipped=(rng.random((n, n_axles)) < 0.3).astype(np.uint8), **values)


def best_of(write, path: str, reps: int = 3) -> float:
    times = []
    for _ in range(reps):
        start = time.perf_counter()
        with Ros2BagWriter(path) as writer:
            write(writer)
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=3000, help="publish periods per bag (default 3000)")
    args = parser.parse_args()
    n, rng = args.periods, np.random.default_rng(1)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bench.mcap")
        legacy = legacy_samples(n, rng)
        base = best_of(lambda w: (open_topics(w), write_samples(w, legacy)), path)
        print(f"{'layout':<14} {'msgs/period':>11} {'us/period':>10} {'x legacy':>9} {'x real time at 1 kHz':>21}")
        print(f"{'legacy':<14} {7:>11} {base / n * 1e6:>10.0f} {1.0:>9.2f} {n * 1e-3 / base:>21.1f}")
        for n_axles in (1, 2, 4):
            s = vehicle_samples(n, n_axles, rng)
            t = best_of(lambda w: (open_vehicle_topics(w, n_axles), write_vehicle_samples(w, s)), path)
            print(f"{f'vehicle N={n_axles}':<14} {7 * n_axles + 5:>11} {t / n * 1e6:>10.0f} {t / base:>9.2f} "
                  f"{n * 1e-3 / t:>21.1f}")


if __name__ == "__main__":
    main()
