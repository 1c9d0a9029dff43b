"""Benchmark of hiro_kinematics: batched FK throughput and the FK service round trip.

    source env.sh && python bench/bench_kinematics.py [--quick]

1. Batched FK (numpy closed form) on N random configurations against a pure-Python per-sample
   loop (``fk_reference``: the literal D-H 4x4 product per finger) on the same inputs, and
   against a loop of single-configuration ``forward_kinematics`` calls.  Goals: >= 15x over
   the pure-Python loop; 1e6 configurations in <= 1.5 s.
2. ``forward_kinematics`` service round trip to the installed ``fk_server`` (a separate
   process, real DDS on loopback), 1000 calls polled with ``spin_once``; baseline: the same
   server answering a request it rejects before any kinematics (transport + message cost).
   Goal: p99 <= 2.5 ms.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from bench_report import BenchReport, Figure, fail

from hiro_msgs_py.ros_isolation import isolate

isolate("HIRO_BENCH_DOMAIN_ID")  # loopback discovery, a ROS domain of its own (before any ROS import)

import numpy as np  # noqa: E402

from hiro_kinematics.fk import fk_reference, forward_kinematics  # noqa: E402
from hiro_kinematics.hand_model import load_hand_model  # noqa: E402
from hiro_msgs_py.launch import stop_process  # noqa: E402


def bench_fk(n: int, n_loop: int, repeats: int) -> list[Figure]:
    hand = load_hand_model()
    rng = np.random.default_rng(0)
    q = rng.uniform(hand.lower_limits, hand.upper_limits, size=(n, 15))
    forward_kinematics(hand, q[:1000])  # warm caches
    full = min(_time(lambda: forward_kinematics(hand, q)) for _ in range(repeats))
    pos_only = min(_time(lambda: forward_kinematics(hand, q, rotations=False)) for _ in range(repeats))
    sub = q[:n_loop]
    t0 = time.perf_counter()
    ref = [fk_reference(hand, row) for row in sub.tolist()]
    per_python = (time.perf_counter() - t0) / n_loop
    t0 = time.perf_counter()
    for row in sub:
        forward_kinematics(hand, row)
    per_single = (time.perf_counter() - t0) / n_loop
    batched = forward_kinematics(hand, sub)
    err = max(float(np.abs(np.array([p for p, _ in r]) - batched.positions[k]).max()) for k, r in enumerate(ref))
    per_batched = full / n
    print(f"FK, {n} configurations (best of {repeats}; baselines on the first {n_loop} of the same inputs)")
    print(f"  batched poses (positions + rotations): {full:.3f} s  = {per_batched * 1e6:.3f} us/config")
    print(f"  batched positions only               : {pos_only:.3f} s  = {pos_only / n * 1e6:.3f} us/config")
    print(f"  pure-Python per-sample loop          : {per_python * 1e6:.1f} us/config")
    print(f"  per-sample forward_kinematics() loop : {per_single * 1e6:.1f} us/config")
    print(
        f"  speed-up vs pure-Python loop: {per_python / per_batched:.0f}x (goal >= 15x); "
        f"vs per-sample calls: {per_single / per_batched:.0f}x"
    )
    scaled = full * 1e6 / n
    print(
        f"  1e6 configurations: {scaled:.2f} s with rotations, {pos_only * 1e6 / n:.2f} s positions only "
        f"(goal <= 1.5 s){'' if n == 1_000_000 else ' (scaled from N)'}"
    )
    print(f"  max |batched - pure-Python| = {err:.2e} m")
    speedup = per_python / per_batched
    return [
        Figure(
            "batched FK speed-up over the pure-Python per-sample loop",
            float(speedup),
            "x",
            ">= 15",
            bool(speedup >= 15),
            "pure-Python per-sample loop (us/config), same inputs",
            float(per_python * 1e6),
            f"batched {per_batched * 1e6:.3f} us/config; per-sample calls {per_single / per_batched:.0f}x slower",
        ),
        Figure(
            "batched FK, 1e6 configurations (poses)",
            float(scaled),
            "s",
            "<= 1.5",
            bool(scaled <= 1.5),
            note=f"N = {n}{'' if n == 1_000_000 else ', scaled to 1e6'}; positions only {pos_only * 1e6 / n:.2f} s",
        ),
    ]


def _time(fn) -> float:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


CALL_TIMEOUT_S = 10.0
"""Wall seconds one forward_kinematics call may take before the bench fails."""


def bench_service(calls: int) -> list[Figure]:
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from hiro_interfaces.srv import ForwardKinematics
    from hiro_msgs_py import topics
    from hiro_msgs_py.conversions import arrays_to_joint_state

    exe = Path(get_package_prefix("hiro_kinematics")) / "lib" / "hiro_kinematics" / "fk_server"
    server = subprocess.Popen(
        [str(exe)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("bench_kinematics_client", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        client = node.create_client(ForwardKinematics, topics.FORWARD_KINEMATICS)
        deadline = time.monotonic() + 30.0
        while not client.service_is_ready():
            if time.monotonic() > deadline or server.poll() is not None:
                fail("fk_server did not come up within 30 s")
            executor.spin_once(timeout_sec=0.05)

        def round_trips(request: ForwardKinematics.Request, n: int, expect: bool) -> np.ndarray:
            out = np.empty(n)
            for k in range(n):
                t0 = time.perf_counter()
                future = client.call_async(request)
                deadline = t0 + CALL_TIMEOUT_S
                while not future.done():
                    if time.perf_counter() > deadline:
                        fail(f"forward_kinematics call {k} not answered within {CALL_TIMEOUT_S:g} s")
                    executor.spin_once(timeout_sec=0.001)
                out[k] = time.perf_counter() - t0
                if future.result().success != expect:
                    raise RuntimeError(f"unexpected answer: {future.result().message}")
            return out

        good = ForwardKinematics.Request(joint_state=arrays_to_joint_state(np.full(15, 0.3)))
        rejected = ForwardKinematics.Request()  # no joint names: rejected before any kinematics
        round_trips(good, 50, True)  # warm-up
        round_trips(rejected, 50, False)
        base = round_trips(rejected, calls, False)
        fk = round_trips(good, calls, True)
        p50, p99 = np.percentile(fk, [50, 99]) * 1e3
        b50, b99 = np.percentile(base, [50, 99]) * 1e3
        print(f"FK service round trip, {calls} calls to the fk_server process (spin_once polling)")
        print(
            f"  forward_kinematics : p50 {p50:.3f} ms  p99 {p99:.3f} ms  max {fk.max() * 1e3:.3f} ms "
            f"(goal p99 <= 2.5 ms)"
        )
        print(f"  rejected request   : p50 {b50:.3f} ms  p99 {b99:.3f} ms (transport baseline)")
        print(f"  ratio FK / baseline: p50 {p50 / b50:.2f}x  p99 {p99 / b99:.2f}x")
        return [
            Figure(
                "forward_kinematics service round trip p99",
                float(p99),
                "ms",
                "<= 2.5",
                bool(p99 <= 2.5),
                "p99 of a request rejected before any kinematics (ms)",
                float(b99),
                f"p50 {p50:.3f} ms; {calls} calls to the fk_server process",
            )
        ]
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        stop_process(server, timeout=5.0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller N and fewer calls")
    args = parser.parse_args()
    print(f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} cpu_count={os.cpu_count()} loadavg={os.getloadavg()[0]:.2f}")
    if args.quick:
        figures = bench_fk(100_000, 300, 2) + bench_service(200)
    else:
        figures = bench_fk(1_000_000, 2000, 3) + bench_service(1000)
    report = BenchReport(
        "bench_kinematics", "python bench/bench_kinematics.py" + (" --quick" if args.quick else ""), quick=args.quick
    )
    for figure in figures:
        report.add(figure)
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
