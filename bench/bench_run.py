"""Benchmark of `railgrip run` (sim, driver and, with --controller, the anti-slip node, in lock-step, recording):
CPU per publish period of each process against the number of axles and the publish rate, and the real-time
factor the run kept.  Not a test: prints figures; with --tree OLD the same runs of another source tree,
alternating with this one (OLD, NEW, OLD, NEW ...) so a change of the machine's load hits both.

    python bench/bench_run.py [--axles 1 4 16] [--rates 500 1000] [--seconds 2 6] [--fast] [--controller]
                              [--burners 2] [--tree OLD] [--rounds 1] [--modes per_axle arrays]
                              [--tree-modes per_axle arrays] [--threads]

--modes: `per_axle` is `railgrip run` as it is by default (a Float64 per axle and output, a command per axle);
`arrays` is `railgrip run --arrays` (the all-axle arrays only, one `commands` array per period).  This tree runs
every mode given, OLD those of --tree-modes (default `per_axle`), each OLD run right before this tree's run in
the same mode.  --threads splits the driver's and the anti-slip node's CPU by thread (main, Fast DDS's).

With two --seconds (S1 < S2) each configuration runs at both and the CPU per period is the marginal one,
(CPU(S2) - CPU(S1)) / (periods(S2) - periods(S1)): start-up (imports, DDS discovery, numba's cache) drops
out.  RTF, late ticks and wall are those of the longer run.

The vehicle is that of config/scenarios/emu_full_wet_patch.yaml with N axles (2.5 m apart, 43 t each), 10 kHz
physics, the scenario's torque profile and wet patch.  --controller puts the `observer` of
config/scenarios/control/emu_wet_observer.yaml between driver and sim.  CPU: user + system seconds of each
process from /proc, sampled every 0.1 s while it runs (the last sample before it exits is kept, so up to 0.1 s
of each process's CPU is not seen); the bag writer is the sim's child.  --threads also prints each process's
run-queue wait per period (summed over its threads: the time they were runnable but not running, from /proc
schedstat), where a busy machine holds up the lock-step chain.  --burners K: K `while True: pass`
processes beside the run (the issue's "two CPU-bound processes").
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from domain import ros_env  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
VEHICLE = REPO / "config" / "scenarios" / "emu_full_wet_patch.yaml"
OBSERVER = REPO / "config" / "scenarios" / "control" / "emu_wet_observer.yaml"
_TICK = os.sysconf("SC_CLK_TCK")
ROLES = ("sim", "bag", "drive", "antislip")


def scenario_file(tmp: Path, n_axles: int, rate: float, seconds: float, controller: bool) -> Path:
    """The EMU of VEHICLE (or OBSERVER with --controller) with n_axles driven axles at `rate` Hz publish."""
    doc = yaml.safe_load((OBSERVER if controller else VEHICLE).read_text())
    src = OBSERVER if controller else VEHICLE
    doc["parameters"] = str((src.parent / doc["parameters"]).resolve())
    doc["vehicle"] = {**doc["vehicle"], "mass": 43000.0 * n_axles,
                      "axles": [{"position": 2.5 * k} for k in range(n_axles)]}
    doc["publish_rate"] = float(rate)
    doc["duration"] = float(seconds)
    path = tmp / f"emu_{n_axles}_{rate:g}{'_ctrl' if controller else ''}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _role(cmdline: list[str]) -> str | None:
    # the bag writer child, under its module name in this tree or in an older --tree (before the bagio/ folder)
    if "railgrip_core.bagio.bag_process" in cmdline or "railgrip_core.bag_process" in cmdline:
        return "bag"
    if "railgrip_ros.cli" in cmdline:
        i = cmdline.index("railgrip_ros.cli")
        if i + 1 < len(cmdline) and cmdline[i + 1] in ("sim", "drive", "antislip"):
            return cmdline[i + 1]
    return None


def _descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            kids = [int(k) for t in os.listdir(f"/proc/{p}/task")
                    for k in Path(f"/proc/{p}/task/{t}/children").read_text().split()]
        except OSError:
            kids = []
        out += kids
        todo += kids
    return out


def _cpu(pid: int) -> float | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / _TICK


def thread_stats(pid: int) -> list[tuple[int, str, float, float]]:
    """(tid, name, CPU [s], run-queue wait [s]) of each thread of `pid`; the wait is how long the thread was
    runnable but not running (/proc/PID/task/TID/schedstat, second field [ns]; 0 where not readable)."""
    out = []
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for t in tids:
        try:
            stat = Path(f"/proc/{pid}/task/{t}/stat").read_text()
            sched = Path(f"/proc/{pid}/task/{t}/schedstat").read_text().split()
        except OSError:
            continue
        name = stat[stat.index("(") + 1:stat.rindex(")")]
        fields = stat.rsplit(")", 1)[1].split()
        wait = int(sched[1]) * 1e-9 if len(sched) > 1 else 0.0
        out.append((int(t), name, (int(fields[11]) + int(fields[12])) / _TICK, wait))
    return out


def run_once(tree: Path, scenario: Path, out: Path, fast: bool, env: dict, arrays: bool = False) -> dict:
    """One `railgrip run` of `tree`'s code (`arrays`: with --arrays): CPU [s] per role, wall [s], the printed
    real-time factor."""
    cmd = [sys.executable, "-m", "railgrip_ros.cli", "run", str(scenario), "--out", str(out), "--overwrite"]
    if fast:
        cmd.append("--fast")
    if arrays:
        cmd.append("--arrays")
    run_env = {**env, "PYTHONPATH": str(tree)}
    start = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=tree, env=run_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seen: dict[int, tuple[str, float]] = {}
    threads: dict[tuple[int, int], tuple[str, float]] = {}  # (pid, tid) -> (role/main or role/dds, CPU [s])
    waits: dict[tuple[int, int], tuple[str, float]] = {}  # (pid, tid) -> (wait/role, run-queue wait [s])
    while proc.poll() is None:
        for pid in _descendants(proc.pid):
            if pid not in seen or seen[pid][0]:
                try:
                    role = seen[pid][0] if pid in seen else _role(
                        Path(f"/proc/{pid}/cmdline").read_text().split("\0"))
                except OSError:
                    continue
                cpu = _cpu(pid)
                if role and cpu is not None:
                    seen[pid] = (role, cpu)
                    for tid, name, tcpu, delay in thread_stats(pid):
                        waits[(pid, tid)] = (f"wait/{role}", delay)
                        if role in ("drive", "antislip"):  # Fast DDS's threads are named dds.*
                            kind = "main" if tid == pid else "dds" if name.startswith("dds.") else "other"
                            threads[(pid, tid)] = (f"{role}/{kind}", tcpu)
        time.sleep(0.1)
    wall = time.monotonic() - start
    text = proc.stdout.read()
    cpu = {role: sum(c for r, c in seen.values() if r == role) for role in ROLES}
    for key, c in [*threads.values(), *waits.values()]:
        cpu[key] = cpu.get(key, 0.0) + c
    m = re.search(r"real-time factor over the run: ([0-9.]+)", text)
    late = re.search(r"late ticks: (\d+) of (\d+)", text)
    return {"cpu": cpu, "wall": wall, "rtf": float(m.group(1)) if m else None, "diag": last_diagnostics(out),
            "late": (int(late.group(1)), int(late.group(2))) if late else None, "exit": proc.returncode,
            "text": text}


def last_diagnostics(bag: Path) -> dict[str, str]:
    """The sim's last /diagnostics values in the bag ({} if none can be read)."""
    from railgrip_core.bagio.bag import read_bag
    try:
        diag = read_bag(bag, topics=["/diagnostics"], require_railgrip=False).topics.get("/diagnostics")
    except Exception:  # a benchmark prints what it has
        return {}
    return {kv["key"]: kv["value"] for kv in diag.values[-1]["status"][0]["values"]} if diag is not None else {}


STAGE_KEYS = ("take", "step", "encode", "publish", "bag")


def stage_text(diag: dict[str, str]) -> str:
    """The sim's own split of a tick (diagnostics cpu_per_tick_ms, stage_<name>_us), '-' from older code."""
    if "cpu_per_tick_ms" not in diag:
        return "-"
    stages = [float(diag[f"stage_{k}_us"]) for k in STAGE_KEYS]
    rest = float(diag["cpu_per_tick_ms"]) * 1e3 - sum(stages)
    return f"{float(diag['cpu_per_tick_ms']):.3f}: " + " ".join(f"{x:.0f}" for x in stages) + f" {rest:.0f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--axles", type=int, nargs="+", default=[1, 4])
    parser.add_argument("--rates", type=float, nargs="+", default=[1000.0])
    parser.add_argument("--seconds", type=float, nargs="+", default=[2.0, 6.0],
                        help="sim time per run [s]; two values: the marginal CPU per period between them")
    parser.add_argument("--fast", action="store_true", help="railgrip run --fast (lock-step, as fast as possible)")
    parser.add_argument("--controller", action="store_true", help="the observer node between driver and sim")
    parser.add_argument("--burners", type=int, default=0, help="CPU-bound processes beside the run")
    parser.add_argument("--tree", type=Path, help="another source tree, run alternately as the baseline")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--modes", nargs="+", choices=("per_axle", "arrays"), default=["per_axle"],
                        help="this tree's topic modes (OLD runs per_axle only, unless --tree-modes)")
    parser.add_argument("--tree-modes", nargs="+", choices=("per_axle", "arrays"), default=["per_axle"],
                        help="OLD's topic modes (arrays: an OLD with `railgrip run --arrays`)")
    parser.add_argument("--threads", action="store_true",
                        help="also split the driver's and the anti-slip node's CPU per period by thread: the main "
                             "thread (its Python, its waits' wake-ups, publishing) and Fast DDS's threads (dds.*: "
                             "receiving, acknowledging)")
    args = parser.parse_args()
    env = ros_env()
    # pairs: OLD and this tree in the same mode one after the other
    trees = [pair for mode in args.modes for pair in
             ([("old", args.tree.resolve(), mode)] if args.tree and mode in args.tree_modes else []) +
             [("new", REPO, mode)]]
    trees += [("old", args.tree.resolve(), mode) for mode in args.tree_modes if args.tree and mode not in args.modes]
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.burners)]
    try:
        with tempfile.TemporaryDirectory(prefix="bench_run_") as tmp:
            tmp = Path(tmp)
            spans = sorted(args.seconds)[-2:]
            print(f"railgrip run{' --fast' if args.fast else ''}, {' and '.join(f'{x:g}' for x in spans)} s of "
                  f"sim time per run{' (marginal CPU between them)' if len(spans) == 2 else ''}, "
                  f"{'observer between driver and sim, ' if args.controller else ''}{args.burners} burner(s); "
                  f"CPU per publish period [ms] by process; load {os.getloadavg()[0]:.1f}")
            print(f"{'tree':4} {'mode':8} {'axles':>5} {'rate':>6} {'sim':>7} {'bag':>7} {'drive':>7} {'antislip':>8} "
                  f"{'total':>7} {'RTF':>7} {'late %':>7} {'wall s':>7} exit | sim CPU/tick [ms] and loop stages "
                  f"[us/tick] of the longer run: {' '.join(STAGE_KEYS)} rest | load average after the row")
            for _ in range(args.rounds):
                for n in args.axles:
                    for rate in args.rates:
                        for label, tree, mode in trees:
                            runs = [run_once(tree, scenario_file(tmp, n, rate, sec, args.controller),
                                             tmp / "run.mcap", args.fast, env, mode == "arrays") for sec in spans]
                            r = runs[-1]
                            cpu0 = runs[0]["cpu"] if len(runs) == 2 else {k: 0.0 for k in ROLES}
                            periods = (spans[-1] - (spans[0] if len(runs) == 2 else 0.0)) * rate
                            per = {k: (v - cpu0.get(k, 0.0)) / periods * 1e3 for k, v in r["cpu"].items()}
                            waits = {k[5:]: per.pop(k) for k in list(per) if k.startswith("wait/")}
                            split = {k: per.pop(k) for k in list(per) if "/" in k}
                            late = f"{r['late'][0] / r['late'][1] * 100:.2f}" if r["late"] else "-"
                            rtf = f"{r['rtf']:.4f}" if r["rtf"] is not None else "-"
                            print(f"{label:4} {mode:8} {n:5d} {rate:6g} {per['sim']:7.3f} {per['bag']:7.3f} "
                                  f"{per['drive']:7.3f} {per['antislip']:8.3f} {sum(per.values()):7.3f} "
                                  f"{rtf:>7} {late:>7} {r['wall']:7.1f} {r['exit']:4d} | {stage_text(r['diag'])} "
                                  f"| load {os.getloadavg()[0]:.1f}",
                                  flush=True)
                            if args.threads:
                                print("     by thread [ms per period]: " + "  ".join(
                                    f"{k} {v:.3f}" for k, v in sorted(split.items())), flush=True)
                                print("     run-queue wait [ms per period]: " + "  ".join(
                                    f"{k} {waits.get(k, 0.0):.3f}" for k in ROLES), flush=True)
                            if r["exit"] not in (0, 1):
                                print(r["text"][-2000:])
    finally:
        for b in burners:
            b.kill()
            b.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
