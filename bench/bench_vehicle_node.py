"""Benchmark of the vehicle node (railgrip_sim with `vehicle_file`, 4 axles) next to the single-axle node, in the
same run: 10 kHz physics, 1 kHz publish, real time, recording.  Not a test: prints figures and ratios.

    python bench/bench_vehicle_node.py [--seconds 30] [--rounds 2]

The nodes run one after the other (never side by side, so they do not compete for the 2 cores), alternating
single, vehicle, single, vehicle ... for --rounds, so a change of the machine's load hits both.  Per node:
* CPU per tick [ms]: user + system CPU of the sim and its bag writer process over the window / ticks run;
* late ticks (overruns, started > 1 period late) from the sim's own diagnostics, over the window;
* command-to-state latency: every 20 ms a new value goes to every axle's torque_cmd; the time to the first
  `applied_torque` (axle 1's) that carries it.  The vehicle is that of config/scenarios/emu_full_wet_patch.yaml
  (4 axles, 172 t, wet patch) with an ideal drive, so the applied torque is the command itself;
* rclpy publish cost in this process: a raw publish of one Float64 and of one 4-joint JointState [us], the
  per-message price that decides whether the per-axle Float64 topics are worth decimating.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_node import cpu_seconds, pct  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
VEHICLE = REPO / "config" / "scenarios" / "emu_full_wet_patch.yaml"


def vehicle_file(tmp: Path) -> Path:
    """The scenario's vehicle and track, without its drive lag (the latency probe needs applied = command)."""
    import yaml
    doc = yaml.safe_load(VEHICLE.read_text())
    path = tmp / "vehicle.yaml"
    path.write_text(yaml.safe_dump({"vehicle": doc["vehicle"], "track": doc["track"]}))
    return path


def measure_node(node, q, seconds: float, vehicle: bool, tmp: Path, label: str, extra: list[str]) -> dict:
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64

    from railgrip_core.bagio import cdr
    from railgrip_core.bagio.topics import axle_topic, command_topic

    n = 4 if vehicle else 1
    ns = f"b_{label}"
    bag = tmp / f"{label}.mcap"
    args = [sys.executable, "-m", "railgrip_ros.cli", "sim", "--params", str(REPO / "config" / "emu_bo2222bo.yaml"),
            "--record", str(bag), "--ros-args", "--log-level", "warn", "-r", f"__ns:=/{ns}",
            "-p", "command_timeout:=0.0", *extra]
    if vehicle:
        args += ["-p", f"vehicle_file:={vehicle_file(tmp)}"]
    sim = subprocess.Popen(args)
    lock = threading.Lock()
    sent: dict[float, int] = {}
    lat: dict[float, int] = {}
    diags: list[dict] = []

    def on_applied(data):
        now = time.monotonic_ns()
        value = cdr.decode_float64(data)
        with lock:
            if value in sent and value not in lat:
                lat[value] = now - sent[value]

    def on_diag(data):
        msg = cdr.decode("diagnostic_msgs/msg/DiagnosticArray", bytes(data))
        values = {kv["key"]: kv["value"] for kv in msg["status"][0]["values"]}
        if msg["status"][0]["name"].startswith("railgrip_sim") and values.get("phase") == "running":
            diags.append(values)

    subs = [node.create_subscription(Float64, f"/{ns}/{axle_topic('applied_torque', 1, n)}", on_applied, q,
                                     raw=True),
            node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10, raw=True)]
    pubs = [node.create_publisher(Float64, f"/{ns}/{command_topic(k, n)}", q) for k in range(1, n + 1)]
    deadline = time.monotonic() + 180
    while (any(p.get_subscription_count() == 0 for p in pubs) or not diags) and time.monotonic() < deadline:
        if sim.poll() is not None:
            raise RuntimeError(f"{label}: the sim exited with status {sim.returncode}")
        time.sleep(0.05)
    if not diags:
        sim.send_signal(2)
        raise RuntimeError(f"{label}: no diagnostics from the sim in 180 s")
    time.sleep(1.0)
    d0 = dict(diags[-1])
    c0, w0 = cpu_seconds(sim.pid), time.monotonic()
    k = 0
    while time.monotonic() - w0 < seconds:
        k += 1
        value = 1000.0 + k * 0.25
        with lock:
            sent[value] = time.monotonic_ns()
        for p in pubs:
            p.publish(Float64(data=value))
        time.sleep(0.02)
    wall = time.monotonic() - w0
    cpu = cpu_seconds(sim.pid) - c0
    d1 = dict(diags[-1])
    sim.send_signal(2)
    stop0 = time.monotonic()
    sim.wait(600)
    stop_s = time.monotonic() - stop0  # [s] wall from SIGINT to exit: mostly the bag writer catching up
    for e in subs:
        node.destroy_subscription(e)
    for p in pubs:
        node.destroy_publisher(p)
    ticks = float(d1["sim_time_s"]) - float(d0["sim_time_s"])  # [s] of sim time = ticks / 1000
    ticks = int(round(ticks * 1000))
    s = np.array(list(lat.values())) * 1e-6
    size = bag.stat().st_size if bag.exists() else 0
    return {"label": label, "wall": wall, "ticks": ticks, "cpu_per_tick_ms": cpu / max(ticks, 1) * 1e3,
            "cpu_pct": cpu / wall * 100, "late": int(d1["overruns"]) - int(d0["overruns"]),
            "rate": ticks / wall, "lat50": pct(s, 50), "lat99": pct(s, 99), "probes": len(s),
            "bag_MB_per_s": size / 1e6 / max(ticks / 1000, 1e-9), "stop_s": stop_s}


def publish_cost(node, q) -> tuple[float, float]:
    """[us] per raw publish of a Float64 and of a 4-joint JointState, with no subscriber."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from railgrip_core.bagio import cdr
    f = node.create_publisher(Float64, "bench_cost_f", q)
    j = node.create_publisher(JointState, "bench_cost_j", q)
    fb = cdr.encode_float64(1.0)
    jb = cdr.encode_joint_state(1, ["axle_1", "axle_2", "axle_3", "axle_4"], [0.0] * 4, [1.0] * 4, [2.0] * 4)
    out = []
    for pub, data in ((f, fb), (j, jb)):
        best = []
        for _ in range(5):
            t = time.perf_counter()
            for _ in range(2000):
                pub.publish(data)
            best.append((time.perf_counter() - t) / 2000 * 1e6)
        out.append(min(best))
    return out[0], out[1]


def tick_parts() -> dict[str, float]:
    """[us] per publish period in this process, best of 5: the physics (10 steps) and building the messages,
    single axle and vehicle (the same vehicle as the node's)."""
    import yaml

    from railgrip_core.model.params import load_params_file
    from railgrip_core.model.plant import Plant
    from railgrip_core.bagio.recording import sample_payloads, vehicle_sample_payloads
    from railgrip_core.runs.scenario import scenario_from_doc
    from railgrip_core.model.solver import REST, Simulator
    from railgrip_core.model.vehicle import rest_state

    params = load_params_file(REPO / "config" / "emu_bo2222bo.yaml")
    doc = yaml.safe_load(VEHICLE.read_text())
    sc = scenario_from_doc({k: doc[k] for k in ("parameters", "duration", "torque", "vehicle", "track")},
                           VEHICLE.parent, str(VEHICLE))
    plant = Plant(sc.vehicle, 10000.0, rest_state(4), track=sc.track)
    sim = Simulator(params, 10000.0, REST)
    demands = np.full((10, 4), 1000.0)
    out = plant.advance(demands, 10)

    def best(f, n=500) -> float:
        times = []
        for _ in range(5):
            t = time.perf_counter()
            for _ in range(n):
                f()
            times.append((time.perf_counter() - t) / n * 1e6)
        return min(times)

    return {"physics_single": best(lambda: sim.advance([1000.0] * 10, 10)),
            "physics_vehicle": best(lambda: plant.advance(demands, 10)),
            "messages_single": best(lambda: sample_payloads(1, 1.0, 1.0, 1.0, 1.0, 0, 1.0)),
            "messages_vehicle": best(lambda: vehicle_sample_payloads(out))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=30.0, help="wall time per node and round [s]")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--rt-priority", type=int, default=0, help="the sims' realtime_priority (default 0)")
    parser.add_argument("--vehicle-setting", action="append", default=[], metavar="NAME:=VALUE",
                        help="a further -p for the vehicle node only (e.g. a design variant), measured as a third node")
    args = parser.parse_args()
    sys.path.insert(0, str(REPO / "tests"))
    from conftest import _lock_domain  # a domain no other run on this machine holds (their /diagnostics would mix in)
    domain, _lock = _lock_domain()
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = Node("bench_vehicle_probe")
    q = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    threading.Thread(target=ex.spin, daemon=True).start()
    cost_f, cost_j = publish_cost(node, q)
    parts = tick_parts()
    prio = ["-p", f"realtime_priority:={args.rt_priority}"]
    variants = [("single", False, prio), ("vehicle", True, prio)]
    if args.vehicle_setting:
        variants.append(("vehicle_variant", True, prio + [x for s in args.vehicle_setting for x in ("-p", s)]))
    results: dict[str, list[dict]] = {}
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="railgrip_vbench_") as tmp:
        for r in range(args.rounds):
            for label, vehicle, extra in variants:
                results.setdefault(label, []).append(
                    measure_node(node, q, args.seconds, vehicle, Path(tmp), f"{label}{r}", extra))
    load1 = os.getloadavg()[0]
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    print(f"vehicle node benchmark: {args.rounds} rounds x {args.seconds:g} s wall per node, 10 kHz physics / 1 kHz "
          f"publish, real time, recording, realtime_priority {args.rt_priority}; {os.cpu_count()} cores, load average {load0:.1f} -> {load1:.1f}"
          + (f"; variant: {' '.join(args.vehicle_setting)}" if args.vehicle_setting else ""))
    print(f"  rclpy raw publish in this process: Float64 {cost_f:.1f} us, JointState(4) {cost_j:.1f} us; per tick "
          f"single 7 messages = {7 * cost_f:.0f} us, vehicle 32 + 1 = {32 * cost_f + cost_j:.0f} us")
    print(f"  per tick in this process: physics single {parts['physics_single']:.0f} us, vehicle "
          f"{parts['physics_vehicle']:.0f} us; building the messages single {parts['messages_single']:.0f} us, "
          f"vehicle {parts['messages_vehicle']:.0f} us")
    base = None
    for label, rows in results.items():
        cpu = np.mean([x["cpu_per_tick_ms"] for x in rows])
        late = sum(x["late"] for x in rows)
        ticks = sum(x["ticks"] for x in rows)
        rate = np.mean([x["rate"] for x in rows])
        if base is None:
            base = (cpu, late)
        print(f"  {label:16s} CPU/tick {cpu:.3f} ms ({np.mean([x['cpu_pct'] for x in rows]):.0f} % of a core), "
              f"{rate:.1f} ticks/s wall, late {late} of {ticks} ({late / max(ticks, 1) * 100:.2f} %), "
              f"latency p50 {np.median([x['lat50'] for x in rows]):.2f} ms p99 {max(x['lat99'] for x in rows):.2f} ms, "
              f"bag {np.mean([x['bag_MB_per_s'] for x in rows]):.2f} MB per sim s; "
              f"ratio to single: CPU {cpu / base[0]:.2f}, late {late / max(base[1], 1):.2f}"
              + (" (single had 0: ratio against 1)" if base[1] == 0 else ""))
        for x in rows:
            print(f"      round: CPU/tick {x['cpu_per_tick_ms']:.3f} ms, late {x['late']} of {x['ticks']}, "
                  f"p50 {x['lat50']:.2f} ms, {x['stop_s']:.1f} s from SIGINT to exit (bag finished)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
