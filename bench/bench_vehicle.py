"""Benchmark: the whole vehicle (4 axles, railgrip_core.model.plant) against the single-axle run, in one process.

Run from the repository root:  python bench/bench_vehicle.py [--quick] [--repeat N]

Measured in one run (figures and findings: bench/RESULTS.md, "Vehicle (batch)"):

1. The single-axle paper run (config/scenarios/paper_emu.yaml, the Plant with N = 1 of `compose.build_single_axle`):
   the yardstick.
2. Four identical axles on the paper run (M_v = 4 m, the same torque on every axle: each axle is the paper run).
3. config/scenarios/emu_full_wet_patch.yaml: the whole EMU, drive lag and power limit, a wet patch on which the
   wheels spin (about 1500 impulsive slips per second per axle on the patch).
4. config/scenarios/emu_full_load_transfer.yaml: the whole EMU with axle load transfer.

Each vehicle case runs twice: with the all-adhering steps through the numba-compiled loop
(railgrip_core.model.stick_loop, when numba is installed) and through the pure-Python path; both give the same bits
(tests/test_vehicle.py).  Every figure is simulated seconds per wall second at the default step (10 kHz), best
of N runs, with the CPU seconds of the process beside it, and the ratio to the single-axle run measured in the
same process.  The compiled loop's one-off cost (compiling it, or loading it from numba's cache) is timed
apart, before the runs.  Goal (issue 7): >= 50x real time for 4 axles.

Not a test: it prints a table.  Wall times are of one process on whatever machine runs it; the load average of
the machine is printed with them (a shared 2-core machine halves the figures under load; the ratios hold).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from railgrip_core.model import stick_loop  # noqa: E402
from railgrip_core.model.plant import Plant  # noqa: E402
from railgrip_core.runs.scenario import load_scenario, scenario_from_doc, simulate, simulate_vehicle  # noqa: E402

SCENARIOS = ROOT / "config" / "scenarios"
EMU_AXLES = [{"position": 0.0}, {"position": 2.5}, {"position": 68.0}, {"position": 70.5}]  # as the EMU files


def paper_four_axles():
    """The paper run on four identical axles (body mass 4 m by default)."""
    doc = yaml.safe_load((SCENARIOS / "paper_emu.yaml").read_text())
    return scenario_from_doc({**doc, "vehicle": {"axles": EMU_AXLES}}, SCENARIOS, "paper_emu.yaml x 4 axles")


def timed(run, repeat: int) -> tuple[float, float, object]:
    """Best wall and best CPU seconds of `repeat` calls of run(), and the last result."""
    best_wall = best_cpu = float("inf")
    result = None
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        result = run()
        best_wall = min(best_wall, time.perf_counter() - wall)
        best_cpu = min(best_cpu, time.process_time() - cpu)
    return best_wall, best_cpu, result


def vehicle_run(scenario, compiled: bool):
    def run():
        Plant.use_compiled = compiled
        try:
            return simulate_vehicle(scenario)
        finally:
            Plant.use_compiled = True
    return run


def warm_up(scenario) -> float:
    """Wall seconds of the first compiled-loop call of this process (compile, or load from numba's cache)."""
    short = dataclasses.replace(scenario, duration=0.01)
    start = time.perf_counter()
    loop = stick_loop.compiled()
    if loop is not None:
        simulate_vehicle(short)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="one run per case, 4 s of each scenario")
    parser.add_argument("--repeat", type=int, default=3, help="runs per case; the best counts (default 3)")
    args = parser.parse_args()
    repeat = 1 if args.quick else args.repeat

    single = load_scenario(SCENARIOS / "paper_emu.yaml")
    cases = [("4 identical axles, paper run", paper_four_axles()),
             ("EMU on the wet patch", load_scenario(SCENARIOS / "emu_full_wet_patch.yaml")),
             ("EMU with load transfer", load_scenario(SCENARIOS / "emu_full_load_transfer.yaml"))]
    if args.quick:
        single = dataclasses.replace(single, duration=4.0)
        cases = [(name, dataclasses.replace(s, duration=min(s.duration, 4.0 if "wet" not in name else 8.0)))
                 for name, s in cases]

    have_loop = stick_loop.compiled() is not None
    load_before = os.getloadavg()
    print(f"railgrip vehicle benchmark: Python {platform.python_version()}, {platform.machine()}, "
          f"{os.cpu_count()} cores, load average {load_before[0]:.2f} / {load_before[1]:.2f} (1 / 5 min)")
    if have_loop:
        import numba
        print(f"compiled loop: numba {numba.__version__}; first call (compile or cache load): "
              f"{warm_up(cases[0][1]):.2f} s wall")
    else:
        print("compiled loop: not available (numba not installed or RAILGRIP_NUMBA=0): pure Python only")

    wall_1, cpu_1, _ = timed(lambda: simulate(single), repeat)
    rt_1 = single.duration / wall_1
    header = f"{'case':34s} {'path':9s} {'sim s':>6s} {'wall s':>7s} {'cpu s':>6s} {'x real time':>11s} {'/ 1 axle':>8s}"
    print("\n" + header + "\n" + "-" * len(header))
    print(f"{'1 axle, paper run (Plant N = 1)':34s} {'compiled' if have_loop else 'Python':9s} {single.duration:6.1f} {wall_1:7.3f} {cpu_1:6.3f} "
          f"{rt_1:11.1f} {1.0:8.2f}")
    for name, scenario in cases:
        for compiled in ([True, False] if have_loop else [False]):
            wall, cpu, (samples, plant) = timed(vehicle_run(scenario, compiled), repeat)
            rt = scenario.duration / wall
            print(f"{name:34s} {'compiled' if compiled else 'Python':9s} {scenario.duration:6.1f} {wall:7.3f} "
                  f"{cpu:6.3f} {rt:11.1f} {rt / rt_1:8.3f}")
        print(f"{'':34s} slip events per axle: {plant.onsets}")
    load_after = os.getloadavg()
    print(f"\nload average after: {load_after[0]:.2f} / {load_after[1]:.2f}; goal: >= 50x real time for 4 axles")


if __name__ == "__main__":
    main()
