"""Benchmark: the cost of one `Plant.advance` call of one publish period (10 physics steps at 10 kHz), as the
live loop calls it, in-process with `time.perf_counter`.  With --tree OLD the same calls of another source tree
run in turn with this one (OLD, NEW, OLD, NEW ...), each in a process of its own, so a change of the machine's
load hits both.

    python bench/bench_advance.py [--tree OLD] [--rounds 3] [--seconds 3]

Cases (each at a 1 kHz publish rate, the scenario's own torque profile, open loop):
  emu4      the 4-axle EMU of config/scenarios/emu_full_wet_patch.yaml (drive lag and power limit, wet patch)
  emu1      the same with one axle (43 t)
  sensors4  the 4-axle EMU of config/scenarios/control/emu_wet_observer.yaml: tooth wheels and a noisy speed
            reference as in the control scenarios
  batch4    emu4 in calls of one second (the batch path), per period, for the physics' own cost
Printed per case and tree: µs per period, the minimum and the median over blocks of 200 calls, of wall time
(`time.perf_counter`) and of the thread's CPU time (`time.thread_time`: what a loaded machine's descheduling
leaves out), and new/old.

Not a test: it prints a table.  Figures are of whatever machine runs it; compare the trees of one run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "config" / "scenarios"
CASES = ("emu4", "emu1", "sensors4", "batch4")
BLOCK = 200  # calls per timed block


def _scenario(case: str):
    import yaml
    from railgrip_core.runs.scenario import scenario_from_doc
    path = SCENARIOS / ("control/emu_wet_observer.yaml" if case == "sensors4" else "emu_full_wet_patch.yaml")
    doc = yaml.safe_load(path.read_text())
    doc.pop("controller", None)
    doc["publish_rate"] = 1000.0
    if case == "emu1":
        doc["vehicle"] = {"mass": 43000.0, "axles": [{"position": 0.0}]}
    return scenario_from_doc(doc, path.parent, str(path))


def measure(case: str, seconds: float) -> list[tuple[float, float]]:
    """(wall, CPU) µs per period of each block of BLOCK periods, after one warm-up second."""
    from railgrip_core.runs.scenario import make_plant
    scenario = _scenario(case)
    plant = make_plant(scenario)
    per = scenario.steps_per_sample
    n_periods = int(round((seconds + 1.0) * 1000))
    demands = scenario.demands(n_periods * per, plant.dt)
    calls = BLOCK if case != "batch4" else 1
    size = 1 if case != "batch4" else 1000  # periods per call
    k = 0
    for _ in range(1000 // size):  # warm-up: numba's cache loads, the arrays are built
        plant.advance(demands[k * per:(k + size) * per], per)
        k += size
    blocks = []
    while k + calls * size <= n_periods:
        start, cpu = time.perf_counter(), time.thread_time()
        for _ in range(calls):
            plant.advance(demands[k * per:(k + size) * per], per)
            k += size
        blocks.append(((time.perf_counter() - start) / (calls * size) * 1e6,
                       (time.thread_time() - cpu) / (calls * size) * 1e6))
    return blocks


def child(seconds: float) -> None:
    print(json.dumps({case: measure(case, seconds) for case in CASES}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", type=Path, help="another source tree, measured in turn as the baseline")
    parser.add_argument("--rounds", type=int, default=3, help="alternations of the trees (default 3)")
    parser.add_argument("--seconds", type=float, default=3.0, help="sim time per case and round [s] (default 3)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.seconds)
        return
    trees = [("old", args.tree.resolve()), ("new", REPO)] if args.tree else [("new", REPO)]
    blocks: dict[str, dict[str, list]] = {label: {c: [] for c in CASES} for label, _ in trees}
    for _ in range(args.rounds):
        for label, tree in trees:
            env = {**os.environ, "PYTHONPATH": str(tree)}
            out = subprocess.run([sys.executable, __file__, "--child", "--seconds", str(args.seconds)], cwd=tree,
                                 env=env, capture_output=True, text=True, check=True).stdout
            for case, values in json.loads(out.strip().splitlines()[-1]).items():
                blocks[label][case] += values
    print(f"load average {os.getloadavg()[0]:.1f}; µs per period (min / median of blocks of {BLOCK} calls)")
    for which, name in ((0, "wall"), (1, "CPU")):
        print(f"{name:9} " + " ".join(f"{label:>17}" for label, _ in trees)
              + ("   new/old (min, median)" if args.tree else ""))
        for case in CASES:
            values = {label: [b[which] for b in blocks[label][case]] for label, _ in trees}
            cells = {label: (min(v), statistics.median(v)) for label, v in values.items()}
            line = f"{case:9} " + " ".join(f"{cells[label][0]:8.1f} {cells[label][1]:8.1f}" for label, _ in trees)
            if args.tree:
                line += f"   {cells['new'][0] / cells['old'][0]:.3f} {cells['new'][1] / cells['old'][1]:.3f}"
            print(line)


if __name__ == "__main__":
    main()
