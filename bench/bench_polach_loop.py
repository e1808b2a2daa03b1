"""Benchmark: Polach's law in the batch path, compiled loop against the pure-Python reference step, beside the
paper's law on the same vehicle and track; with --tree OLD the same cases of another source tree, alternating
with this one (OLD, NEW, OLD, NEW ...) so that a change of the machine's load hits both.

Run from the repository root:

    python bench/bench_polach_loop.py [--python-seconds S] [--repeats N] [--tree OLD] [--rounds R]

Cases, in one process per tree and round: `config/scenarios/polach_emu_wet_patch.yaml` (four axles, 16 s)
through the compiled loop (`polach_loop`), the same scenario's first S seconds through the pure-Python step
(`Plant.reference_only`; its rate is per simulated second, so the short run stands for the whole), and
`emu_full_wet_patch.yaml` (the paper's law, its compiled loop).  The simulation alone (`scenario.simulate_vehicle`,
no bag), best of N (and of the R rounds).  Printed: wall time, real-time factor, and the ratio of each to the
compiled Polach loop (of this tree); with --tree the ratio of this tree's wall time to OLD's per case; the load
average.  OLD runs its own code from its own directory (PYTHONPATH, its scenarios and numba cache).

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


def best_of(scenario, repeats: int, reference: bool) -> float:
    from railgrip_core.model.plant import Plant
    from railgrip_core.runs.scenario import simulate_vehicle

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


def measure(python_seconds: float, repeats: int) -> list[tuple[str, float, float]]:
    """[(case, sim time [s], best wall time [s])] of the tree that is imported (the current directory's)."""
    from railgrip_core.runs.scenario import load_scenario, simulate_vehicle

    polach = load_scenario("config/scenarios/polach_emu_wet_patch.yaml")
    paper = load_scenario("config/scenarios/emu_full_wet_patch.yaml")
    short = dataclasses.replace(polach, duration=python_seconds)
    simulate_vehicle(polach), simulate_vehicle(paper)  # compile or load the compiled code first
    return [(CASES[0], polach.duration, best_of(polach, repeats, False)),
            (CASES[1], short.duration, best_of(short, 1, True)),
            (CASES[2], paper.duration, best_of(paper, repeats, False))]


def in_child(tree: Path, python_seconds: float, repeats: int) -> list[tuple[str, float, float]]:
    """`measure` in a process of its own that imports `tree`'s code from `tree`'s directory."""
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); import bench_polach_loop as b; "
            "print(json.dumps(b.measure(float(sys.argv[2]), int(sys.argv[3]))))")
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", code, str(Path(__file__).resolve().parent), str(python_seconds),
                          str(repeats)], cwd=tree, env=env, check=True, capture_output=True, text=True).stdout
    return [tuple(row) for row in json.loads(out.splitlines()[-1])]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--python-seconds", type=float, default=1.0, help="sim time of the pure-Python run [s]")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tree", type=Path, help="another source tree, run alternately as the baseline")
    ap.add_argument("--rounds", type=int, default=1, help="with --tree: OLD, NEW pairs")
    args = ap.parse_args()
    here = Path(__file__).resolve().parent.parent
    if args.tree is None:
        rows = {"new": measure(args.python_seconds, args.repeats)}
    else:
        rows = {}
        for _ in range(args.rounds):
            for label, tree in (("old", args.tree.resolve()), ("new", here)):
                run = in_child(tree, args.python_seconds, args.repeats)
                rows[label] = run if label not in rows else [
                    (a[0], a[1], min(a[2], b[2])) for a, b in zip(rows[label], run)]
    base = rows["new"][0][2] / rows["new"][0][1]
    print(f"load average {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores)")
    print(f"{'tree':4} {'case':<24} {'sim [s]':>8} {'wall [s]':>9} {'x real time':>12} "
          f"{'wall/sim vs compiled polach':>28} {'wall vs OLD':>12}")
    for label in ("old", "new"):
        for k, (name, sim, wall) in enumerate(rows.get(label, ())):
            vs_old = f"{wall / rows['old'][k][2]:.2f}" if "old" in rows and label == "new" else ""
            print(f"{label:4} {name:<24} {sim:>8.1f} {wall:>9.3f} {sim / wall:>12.1f} {wall / sim / base:>28.2f} "
                  f"{vs_old:>12}")


if __name__ == "__main__":
    main()
