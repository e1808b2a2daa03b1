"""Benchmark: the single-axle layout's stepper, the Plant with `lewandowski.SingleAxleKernel` (N = 1, its
compiled loop `single_axle_loop`) against the reference `solver.Simulator`, on the single-axle scenarios.

Run from the repository root:

    python bench/bench_single_axle.py [--rounds R]

Each case is one whole scenario run the way `railgrip simulate` steps it (blocks of one second of samples), the
same demands for both steppers; then the live node's case, one publish period per call (10 steps, the first
3000 periods of paper_emu's demand; the Plant's samples taken to the single-axle `Samples` as the node does).
The two are measured alternately (Simulator, Plant, Simulator, Plant, ...) so that a change of the machine's
load hits both, and the best of R rounds is kept.  The compiled loop is compiled
(or loaded from numba's cache) before the first round.  Printed: the wall time of each, the ratio
Simulator / Plant (above 1: the Plant is faster) and the load average.  Not a test: it prints a table.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from railgrip_core.model.lewandowski import SingleAxleKernel  # noqa: E402
from railgrip_core.model.plant import Plant  # noqa: E402
from railgrip_core.model.solver import Samples, Simulator, State  # noqa: E402
from railgrip_core.model.vehicle import Vehicle, VehicleState, Wheelset  # noqa: E402
from railgrip_core.runs.scenario import load_scenario  # noqa: E402


def blocks(scenario):
    """The per-step demand blocks [N·m] of a scenario run, one second of samples each."""
    per = scenario.steps_per_sample
    n_total = scenario.n_samples()
    block = max(1, int(round(scenario.publish_rate)))
    out, done = [], 0
    while done < n_total:
        count = min(block, n_total - done)
        out.append(scenario.torque.step_means(count * per, 1.0 / scenario.physics_rate, first_step=done * per))
        done += count
    return out


def run_simulator(scenario, demands) -> float:
    sim = Simulator(scenario.params, scenario.physics_rate, State(*scenario.initial_state))
    start = time.perf_counter()
    for d in demands:
        sim.advance(d, scenario.steps_per_sample)
    return time.perf_counter() - start


def run_plant(scenario, demands, to_samples: bool = False) -> float:
    v, w, T = scenario.initial_state
    plant = Plant(Vehicle(scenario.params.mass, (Wheelset(scenario.params),)), scenario.physics_rate,
                  VehicleState(v, (w,), (T,)), contact=SingleAxleKernel())
    start = time.perf_counter()
    for d in demands:
        out = plant.advance(d[:, None], scenario.steps_per_sample)
        if to_samples:
            Samples.of_axle(out)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    paths = sorted(p for p in Path("config/scenarios").rglob("*.yaml") if load_scenario(p).vehicle is None)
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'scenario':<24}{'sim s':>8}{'Simulator [s]':>15}{'Plant N=1 [s]':>15}{'Simulator/Plant':>17}")
    for path in paths:
        scenario = load_scenario(path)
        demands = blocks(scenario)
        run_plant(scenario, demands[:1])  # compiles, or loads the compiled loop from numba's cache
        best_sim = best_plant = float("inf")
        for _ in range(args.rounds):
            best_sim = min(best_sim, run_simulator(scenario, demands))
            best_plant = min(best_plant, run_plant(scenario, demands))
        seconds = scenario.n_samples() / scenario.publish_rate
        print(f"{path.stem:<24}{seconds:>8.1f}{best_sim:>15.4f}{best_plant:>15.4f}{best_sim / best_plant:>17.1f}")
    scenario = load_scenario("config/scenarios/paper_emu.yaml")
    per = scenario.steps_per_sample
    periods = [d for block in blocks(scenario) for d in block.reshape(-1, per)][:3000]
    best_sim = best_plant = float("inf")
    for _ in range(args.rounds):
        best_sim = min(best_sim, run_simulator(scenario, periods))
        best_plant = min(best_plant, run_plant(scenario, periods, to_samples=True))
    n = len(periods)
    print(f"{'one period per call':<24}{n / scenario.publish_rate:>8.1f}{best_sim / n * 1e6:>13.1f}us"
          f"{best_plant / n * 1e6:>13.1f}us{best_sim / best_plant:>17.2f}")
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
