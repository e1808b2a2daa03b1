"""What one message of a 1 kHz topic costs a subscriber process, by how the subscriber takes it.  Not a test:
prints figures.

    python bench/probe_wakes.py [--seconds 6] [--variants SET ...] [MODE ...]

A publisher process sends a Float64 at 1 kHz (STATE_QOS, as the sim's topics); a subscriber process in MODE
runs for --seconds and prints its CPU (user + system of the whole process: its main thread and Fast DDS's
threads) and its main thread's, per message published:
* `wait`: a wait set woken for every message, then a take (railgrip's TakeWaiter + take_all);
* `sleep10`: sleeps 10 ms, then takes what has come (~10 messages);
* `latest`: a keep-last-1 reader, sleeps 10 ms, takes the newest message only;
* `idle`: subscribed, never taken (what DDS's threads cost alone: receiving, acknowledging).
The modes run one after the other, each with a publisher of its own, in the order given (repeat them to
interleave).  The publisher prints its own CPU per message too.  Both split their CPU by thread: `main` and
Fast DDS's (dds.ev: timed events; dds.shm: shared-memory receiving; dds.dsha: data-sharing receiving; dds.asyn:
asynchronous publishing).
--variants: each mode runs once per SET, a comma-separated list of NAME=VALUE environment variables for both
processes (`-` for none), e.g. `- FASTRTPS_DEFAULT_PROFILES_FILE=bench/dds_profiles/shm_only.xml`: Fast DDS
settings side by side in the same run."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

MODES = ("wait", "sleep10", "latest", "idle")


def _threads() -> dict[str, float]:
    """CPU [s] of this process's threads by kind: `main`, and Fast DDS's by name without its numbers (dds.ev:
    timed events, dds.shm: shared-memory receiving, dds.udp, dds.dsha: data-sharing receiving, ...)."""
    from bench_run import thread_stats

    out: dict[str, float] = {}
    for tid, name, cpu, _ in thread_stats(os.getpid()):
        kind = "main" if tid == os.getpid() else ".".join(name.split(".")[:2]) if name.startswith("dds.") else "other"
        out[kind] = out.get(kind, 0.0) + cpu
    return out


def _split(before: dict[str, float], per: int) -> str:
    """The CPU [us per message] of each thread kind since `before`, over `per` messages."""
    after = _threads()
    return " ".join(f"{k} {(v - before.get(k, 0.0)) / per * 1e6:.1f}" for k, v in sorted(after.items())
                    if v - before.get(k, 0.0) > 0)


def publisher(seconds: float) -> None:
    from std_msgs.msg import Float64

    from railgrip_core.bagio import cdr
    from railgrip_ros.conversions import STATE_QOS

    node = _node("probe_wakes_pub")
    pub = node.create_publisher(Float64, "probe_wakes", STATE_QOS)
    data = cdr.encode_float64(1.0)
    while pub.get_subscription_count() == 0:
        time.sleep(0.05)
    t = time.monotonic()
    end, settled, c0, sent = t + seconds, t + 1.0, None, 0
    while t < end:
        t += 1e-3
        delay = t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        pub.publish(data)
        if c0 is None and t >= settled:
            c0, th0, split0 = sum(os.times()[:2]), time.thread_time(), _threads()
        sent += c0 is not None
    print(f"publisher process {(sum(os.times()[:2]) - c0) / sent * 1e6:6.1f} us, main thread "
          f"{(time.thread_time() - th0) / sent * 1e6:6.1f} us per message; by thread: {_split(split0, sent)}",
          flush=True)


def subscriber(mode: str, seconds: float) -> None:
    from std_msgs.msg import Float64

    from railgrip_ros.command_intake import TakeWaiter, latest_qos, take_all, take_latest, taken_by_caller
    from railgrip_ros.conversions import STATE_QOS

    node = _node("probe_wakes_sub")
    sub = node.create_subscription(Float64, "probe_wakes", lambda d: None, latest_qos() if mode == "latest" else
                                   STATE_QOS, raw=True, callback_group=taken_by_caller())
    while sub.get_publisher_count() == 0:
        time.sleep(0.05)
    time.sleep(1.0)
    waiter = TakeWaiter([sub], node.context)
    take_all(sub, lambda d: None)
    c0, th0, t0, split0 = sum(os.times()[:2]), time.thread_time(), time.monotonic(), _threads()
    taken = 0
    while time.monotonic() < t0 + seconds:
        if mode == "wait":
            waiter.wait(0.05)
            taken += take_all(sub, lambda d: None)
        elif mode == "sleep10":
            time.sleep(0.01)
            taken += take_all(sub, lambda d: None)
        elif mode == "latest":
            time.sleep(0.01)
            taken += take_latest(sub) is not None
        else:
            time.sleep(0.1)
    published = (time.monotonic() - t0) * 1e3
    print(f"{mode:8} process {(sum(os.times()[:2]) - c0) / published * 1e6:6.1f} us, main thread "
          f"{(time.thread_time() - th0) / published * 1e6:6.1f} us per message published; {taken} taken; "
          f"by thread: {_split(split0, round(published))}")


def _node(name: str):
    import rclpy
    from rclpy.node import Node

    rclpy.init()
    return Node(name)


def main() -> int:
    args = sys.argv[1:]
    if args and args[0] in ("--publisher", "--subscriber"):
        (publisher(float(args[1])) if args[0] == "--publisher" else subscriber(args[1], float(args[2])))
        return 0
    seconds, variants = 6.0, ["-"]
    while args[:1] in (["--seconds"], ["--variants"]):
        if args[0] == "--seconds":
            seconds, args = float(args[1]), args[2:]
        else:
            n = next((i for i, a in enumerate(args[1:], 1) if a in MODES or a.startswith("--")), len(args))
            variants, args = args[1:n], args[n:]
    modes = args or list(MODES)
    bad = [m for m in modes if m not in MODES]
    if bad:
        print(f"probe_wakes: unknown mode {bad[0]!r} (known: {', '.join(MODES)})", file=sys.stderr)
        return 2
    from domain import ros_env

    env = ros_env()
    print(f"1 kHz Float64 from another process, {seconds:g} s per mode; load {os.getloadavg()[0]:.1f}")
    base = dict(env)
    for mode, variant in [(m, v) for m in modes for v in variants]:
        env = {**base, **dict(kv.split("=", 1) for kv in variant.split(",") if kv != "-")}
        if len(variants) > 1:
            print(f"{mode} with {variant}:", flush=True)
        pub = subprocess.Popen([sys.executable, __file__, "--publisher", str(seconds + 1)], env=env,
                               stdout=subprocess.PIPE, text=True)
        sub = subprocess.run([sys.executable, __file__, "--subscriber", mode, str(seconds)], env=env,
                             capture_output=True, text=True)
        print(sub.stdout.strip() or sub.stderr.strip()[-500:], flush=True)
        try:
            out, _ = pub.communicate(timeout=seconds + 10)
            print(f"{'':8} {out.strip()}", flush=True)
        except subprocess.TimeoutExpired:
            pub.kill()
            pub.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
