"""Benchmark: Polach's law in the batch path, compiled loop against the pure-Python reference step, beside the
paper's law on the same vehicle and track.

Run from the repository root:  python bench/bench_polach_loop.py [--python-seconds S] [--repeats N]

Cases, in one process: `config/scenarios/polach_emu_wet_patch.yaml` (four axles, 16 s) through the compiled
loop (`polach_loop`), the same scenario's first S seconds through the pure-Python step (`Plant.reference_only`;
its rate is per simulated second, so the short run stands for the whole), and `emu_full_wet_patch.yaml` (the
paper's law, its compiled loop).  The simulation alone (`scenario.simulate_vehicle`, no bag), best of N.
Printed: wall time, real-time factor, and the ratio of each to the compiled Polach loop; the load average.

Not a test: it prints a table.  Wall times are of one process on whatever machine runs it.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

from railgrip_core.model.plant import Plant
from railgrip_core.runs.scenario import load_scenario, simulate_vehicle


def best_of(scenario, repeats: int, reference: bool) -> float:
    Plant.reference_only = reference
    try:
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            simulate_vehicle(scenario)
            best = min(best, time.perf_counter() - start)
        return best
    finally:
        Plant.reference_only = False


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--python-seconds", type=float, default=1.0, help="sim time of the pure-Python run [s]")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    polach = load_scenario("config/scenarios/polach_emu_wet_patch.yaml")
    paper = load_scenario("config/scenarios/emu_full_wet_patch.yaml")
    short = dataclasses.replace(polach, duration=args.python_seconds)
    simulate_vehicle(polach), simulate_vehicle(paper)  # compile or load the compiled code first
    rows = [("polach, compiled loop", polach.duration, best_of(polach, args.repeats, False)),
            ("polach, pure Python", short.duration, best_of(short, 1, True)),
            ("paper, compiled loop", paper.duration, best_of(paper, args.repeats, False))]
    base = rows[0][2] / rows[0][1]
    print(f"load average {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores)")
    print(f"{'case':<24} {'sim [s]':>8} {'wall [s]':>9} {'x real time':>12} {'wall/sim vs compiled polach':>28}")
    for name, sim, wall in rows:
        print(f"{name:<24} {sim:>8.1f} {wall:>9.3f} {sim / wall:>12.1f} {wall / sim / base:>28.2f}")


if __name__ == "__main__":
    main()
