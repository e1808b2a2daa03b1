"""`railgrip record` against the node at its default rates (7 topics at 1 kHz): is anything lost?

Not a test: prints figures.

    python bench/bench_record.py [--runs 10] [--seconds 20] [--against DIR]

Each run starts the sim (real time, not recording itself) and `railgrip record --out BAG` (every topic),
records for --seconds of wall time, stops the recorder with SIGINT, then the sim.  Loss is judged two ways:
* from the bag alone: gaps in the recorded /clock values (one per 1 ms period, so a gap is a lost message);
* from the bag alone: /clock periods missing at the end, up to the sim time of the sim's last /diagnostics
  (phase "stopped"; the sim is stopped first, the recorder 3 s later);
* the recorder's own count (gaps in each publisher's sequence numbers, every topic), from its last line.
`--against DIR`: a railgrip source tree (e.g. `git archive` of an older commit) whose recorder runs in
alternate runs, same sim, for an A/B in the same load.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def one_run(env: dict, folder: Path, k: int, seconds: float, tree: str | None) -> dict:
    from railgrip_core.bagio.bag import read_bag

    bag = folder / f"rec_{k}.mcap"
    sim = subprocess.Popen([sys.executable, "-m", "railgrip_ros.cli", "sim", "--params",
                            str(REPO / "config" / "emu_bo2222bo.yaml"), "--ros-args", "--log-level", "error"], env=env)
    rec_env = dict(env, PYTHONPATH=tree) if tree else env
    rec = subprocess.Popen([sys.executable, "-m", "railgrip_ros.cli", "record", "--out", str(bag), "--ros-args",
                            "--log-level", "error"], env=rec_env, stdout=subprocess.PIPE, text=True,
                           cwd=tree)  # `-m` puts the working directory first on sys.path, before PYTHONPATH
    load0 = os.getloadavg()[0]
    time.sleep(seconds)
    sim.send_signal(signal.SIGINT)  # the sim first: its last /diagnostics says where sim time ended
    sim.wait(60)
    time.sleep(3.0)  # for a recorder that lags to take what is still in its reader histories
    rec.send_signal(signal.SIGINT)
    out = rec.communicate(timeout=120)[0]
    run = read_bag(bag, require_railgrip=False)
    clock = np.round(np.asarray(run["/clock"].values) * 1e9).astype(np.int64)
    steps = np.diff(clock)
    clock_lost = int(np.sum(np.maximum(steps // 1_000_000 - 1, 0)))
    final = [float({kv["key"]: kv["value"] for kv in d["status"][0]["values"]}["sim_time_s"])
             for d in run["/diagnostics"].values
             if {kv["key"]: kv["value"] for kv in d["status"][0]["values"]}.get("phase") == "stopped"] \
        if "/diagnostics" in run.topics else []
    tail = int(round(final[-1] * 1000)) - int(clock[-1] // 1_000_000) if final else None
    m = re.search(r"lost (\d+) messages \([^)]*\)(: [^;]*)?", out)
    return {"tree": tree or "this", "clock_msgs": len(clock), "clock_lost": clock_lost, "tail": tail,
            "recorder_lost": int(m.group(1)) if m else None, "recorder_line": m.group(0) if m else "", "load": load0,
            "total": sum(len(s.log_time_ns) for s in run.topics.values())}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=10, help="runs of this tree's recorder (default 10)")
    parser.add_argument("--seconds", type=float, default=20.0, help="wall time recorded per run [s] (default 20)")
    parser.add_argument("--against", metavar="DIR", help="another source tree's recorder in alternate runs")
    args = parser.parse_args()
    from domain import ros_env  # bench/domain.py: a ROS_DOMAIN_ID no test run or benchmark holds

    env = ros_env()
    tmp = tempfile.TemporaryDirectory(prefix="railgrip_recbench_")
    results = []
    for k in range(args.runs):
        for tree in ([None, os.path.abspath(args.against)] if args.against else [None]):
            r = one_run(env, Path(tmp.name), len(results), args.seconds, tree)
            results.append(r)
            print(f"  run {len(results):2d} ({'this tree' if tree is None else tree}): {r['total']} messages, "
                  f"/clock {r['clock_msgs']} with {r['clock_lost']} missing inside, "
                  f"{r['tail'] if r['tail'] is not None else '(no final diagnostics)'} missing at the end; "
                  f"recorder: {r['recorder_line'] or '(no loss count)'}; "
                  f"load {r['load']:.1f}", flush=True)
    print(f"railgrip record, sim at default rates (7 topics x 1 kHz + diagnostics), {args.seconds:g} s per run, "
          f"{os.cpu_count()} cores")
    for tree in sorted({r["tree"] for r in results}):
        rs = [r for r in results if r["tree"] == tree]
        lossy = [r for r in rs if r["clock_lost"] or r["recorder_lost"] or r["tail"]]
        print(f"  {tree}: {len(lossy)} of {len(rs)} runs lost messages; /clock missing in total "
              f"{sum(r['clock_lost'] for r in rs)} inside + {sum(r['tail'] or 0 for r in rs)} at the end, of "
              f"{sum(r['clock_msgs'] for r in rs)}; recorder's count "
              f"{sum(r['recorder_lost'] or 0 for r in rs)}; load average {min(r['load'] for r in rs):.1f}.."
              f"{max(r['load'] for r in rs):.1f}")
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
