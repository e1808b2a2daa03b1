"""Benchmark: Polach's law in the batch path, compiled loop against the pure-Python reference step, beside the
paper's law on the same vehicle and track; with --tree OLD the same cases of another source tree, alternating
with this one (OLD, NEW, OLD, NEW ...) so that a change of the machine's load hits both.

Run from the repository root:

    python bench/bench_polach_loop.py [--python-seconds S] [--repeats N] [--tree OLD] [--rounds R] [--floor]

Cases, in one process per tree and round: `config/scenarios/polach_emu_wet_patch.yaml` (four axles, 16 s)
through the compiled loop (`polach_loop`), the same scenario's first S seconds through the pure-Python step
(`Plant.reference_only`; its rate is per simulated second, so the short run stands for the whole), and
`emu_full_wet_patch.yaml` (the paper's law, its compiled loop).  The simulation alone (`scenario.simulate_vehicle`,
no bag), best of N (and of the R rounds).  Printed: wall and CPU time, the real-time factor of each, and the
ratio of each case's wall time to the compiled Polach loop's (of this tree); with --tree the ratio of this
tree's CPU time to OLD's per case; the load average.  OLD runs its own code from its own directory (PYTHONPATH, its scenarios and numba cache).

--floor prints where a step's time goes instead (this tree): the law evaluations a step makes per axle (counted
in the pure-Python step over the first S seconds; the compiled loop makes one fewer: it takes a step's start
evaluation from the step before), the CPU time of one evaluation compiled (`polach.creep_force_rates` over the
run's own sampled (w, v) and grips), the loop's CPU time per step, and the floor they give: evaluations times
their cost, as a real-time factor.

Not a test: it prints a table.  Wall times are of one process on whatever machine runs it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

CASES = ("polach, compiled loop", "polach, pure Python", "paper, compiled loop")


def best_of(scenario, repeats: int, reference: bool) -> tuple[float, float]:
    """(best wall time [s], best CPU time of the process [s]) of `repeats` runs."""
    from railgrip_core.model.plant import Plant
    from railgrip_core.runs.scenario import simulate_vehicle

    Plant.reference_only = reference
    try:
        wall = cpu = float("inf")
        for _ in range(repeats):
            start, start_cpu = time.perf_counter(), time.process_time()
            simulate_vehicle(scenario)
            wall, cpu = min(wall, time.perf_counter() - start), min(cpu, time.process_time() - start_cpu)
        return wall, cpu
    finally:
        Plant.reference_only = False


def measure(python_seconds: float, repeats: int) -> list[tuple[str, float, float, float]]:
    """[(case, sim time [s], best wall time [s], best CPU time [s])] of the tree that is imported (the current
    directory's)."""
    from railgrip_core.runs.scenario import load_scenario, simulate_vehicle

    polach = load_scenario("config/scenarios/polach_emu_wet_patch.yaml")
    paper = load_scenario("config/scenarios/emu_full_wet_patch.yaml")
    short = dataclasses.replace(polach, duration=python_seconds)
    simulate_vehicle(polach), simulate_vehicle(paper)  # compile or load the compiled code first
    return [(CASES[0], polach.duration, *best_of(polach, repeats, False)),
            (CASES[1], short.duration, *best_of(short, 1, True)),
            (CASES[2], paper.duration, *best_of(paper, repeats, False))]


def in_child(tree: Path, python_seconds: float, repeats: int) -> list[tuple[str, float, float, float]]:
    """`measure` in a process of its own that imports `tree`'s code from `tree`'s directory."""
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); import bench_polach_loop as b; "
            "print(json.dumps(b.measure(float(sys.argv[2]), int(sys.argv[3]))))")
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", code, str(Path(__file__).resolve().parent), str(python_seconds),
                          str(repeats)], cwd=tree, env=env, check=True, capture_output=True, text=True).stdout
    return [tuple(row) for row in json.loads(out.splitlines()[-1])]


def floor(python_seconds: float, repeats: int) -> None:
    """Print the breakdown of `--floor` (module docstring)."""
    import numba
    import numpy as np

    import railgrip_core.model.polach_step as polach_step
    from railgrip_core.model import polach
    from railgrip_core.model.plant import Plant
    from railgrip_core.runs.scenario import load_scenario, make_plant, simulate_vehicle

    sc = load_scenario("config/scenarios/polach_emu_wet_patch.yaml")
    samples, _ = simulate_vehicle(sc)
    cpu = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        simulate_vehicle(sc)
        cpu = min(cpu, time.process_time() - start)
    n_steps = round(sc.duration * sc.physics_rate)
    counts = {"evaluations": 0, "steps": 0}
    forces, step = polach_step._Axles.forces, polach_step.polach_vehicle_step

    def counted_forces(self, *a):
        counts["evaluations"] += self.n
        return forces(self, *a)

    def counted_step(*a):
        counts["steps"] += 1
        return step(*a)

    polach_step._Axles.forces, polach_step.polach_vehicle_step = counted_forces, counted_step
    Plant.reference_only = True
    try:
        simulate_vehicle(dataclasses.replace(sc, duration=python_seconds))
    finally:
        Plant.reference_only = False
        polach_step._Axles.forces, polach_step.polach_vehicle_step = forces, step
    n_axles = samples.wheel_speed.shape[1]
    per_axle = counts["evaluations"] / counts["steps"] / n_axles
    # one evaluation: the run's sampled states (w = r omega - v per axle, v), each axle's grips and constants
    plant = make_plant(sc)
    axles, body = (np.array(x, dtype=float) for x in plant.contact.stick_constants(plant.vehicle, plant.dt))
    grips = np.array([plant.contact.grip(a.params) for a in plant.vehicle.axles])
    w = (samples.wheel_speed * axles[:, 0] - samples.vehicle_speed[:, None]).ravel()
    v = np.repeat(samples.vehicle_speed, n_axles)
    which = np.tile(np.arange(n_axles), len(samples.vehicle_speed))
    law = numba.njit(polach.creep_force_rates)

    @numba.njit
    def evaluate(w, v, which, axles, grips, vmin, times):
        total = 0.0
        for _ in range(times):
            for j in range(w.shape[0]):
                i = which[j]
                f = law(w[j], v[j], grips[i, 0], grips[i, 1], axles[i, 3], axles[i, 4], axles[i, 5], axles[i, 6], vmin)
                total += f[0] + f[1] + f[2]
        return total

    evaluate(w, v, which, axles, grips, body[5], 1)
    times = max(1, 2_000_000 // len(w))
    one = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        evaluate(w, v, which, axles, grips, body[5], times)
        one = min(one, (time.process_time() - start) / (times * len(w)))
    loop_evaluations = (per_axle - 1.0) * n_axles  # the start evaluation comes from the step before
    floor_s = loop_evaluations * one
    per_step = cpu / n_steps
    print(f"load average {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores); CPU times, best of {repeats}")
    print(f"law evaluations per axle and step (pure-Python step, first {python_seconds:g} s): {per_axle:.2f}; "
          f"in the compiled loop {per_axle - 1.0:.2f}, {loop_evaluations:.1f} per step for {n_axles} axles")
    print(f"one evaluation (F, dF/dw, dF/dv; exp and atan from libm): {one * 1e9:.1f} ns")
    print(f"floor: {loop_evaluations:.1f} x {one * 1e9:.1f} ns = {floor_s * 1e6:.2f} us per step, "
          f"{1.0 / (floor_s * sc.physics_rate):.0f}x real time at {sc.physics_rate:g} Hz")
    print(f"simulate_vehicle (compiled loop, the Python around it): {cpu:.3f} s CPU for {sc.duration:g} s, "
          f"{per_step * 1e6:.2f} us per step, {sc.duration / cpu:.1f}x real time; the evaluations are "
          f"{floor_s / per_step:.0%} of it")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--python-seconds", type=float, default=1.0, help="sim time of the pure-Python run [s]")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tree", type=Path, help="another source tree, run alternately as the baseline")
    ap.add_argument("--rounds", type=int, default=1, help="with --tree: OLD, NEW pairs")
    ap.add_argument("--floor", action="store_true", help="where a step's time goes (this tree), no table")
    args = ap.parse_args()
    if args.floor:
        floor(args.python_seconds, args.repeats)
        return
    here = Path(__file__).resolve().parent.parent
    if args.tree is None:
        rows = {"new": measure(args.python_seconds, args.repeats)}
    else:
        rows = {}
        for _ in range(args.rounds):
            for label, tree in (("old", args.tree.resolve()), ("new", here)):
                run = in_child(tree, args.python_seconds, args.repeats)
                rows[label] = run if label not in rows else [
                    (a[0], a[1], min(a[2], b[2]), min(a[3], b[3])) for a, b in zip(rows[label], run)]
    base = rows["new"][0][2] / rows["new"][0][1]
    print(f"load average {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores); x real time = sim / wall, and sim / CPU "
          "(the process's CPU time: what the run costs, whatever the load)")
    print(f"{'tree':4} {'case':<24} {'sim [s]':>8} {'wall [s]':>9} {'CPU [s]':>8} {'x real time':>12} "
          f"{'(of CPU)':>9} {'wall/sim vs compiled polach':>28} {'CPU vs OLD':>11}")
    for label in ("old", "new"):
        for k, (name, sim, wall, cpu) in enumerate(rows.get(label, ())):
            vs_old = f"{cpu / rows['old'][k][3]:.2f}" if "old" in rows and label == "new" else ""
            print(f"{label:4} {name:<24} {sim:>8.1f} {wall:>9.3f} {cpu:>8.3f} {sim / wall:>12.1f} {sim / cpu:>9.1f} "
                  f"{wall / sim / base:>28.2f} {vs_old:>11}")


if __name__ == "__main__":
    main()
