"""Benchmark of hiro_driver at 1 Mbaud through the emulator's pty.

Figures, each against a baseline measured in this run:
  1. STATE frame rate the host link parses, emulator streaming as fast as the wire allows,
     against the wire limit baud / 10 / frame bytes                              (goal >= 90 %)
  2. command -> state round trip p50 / p99 (PWM frame written -> STATE carrying its sequence
     number parsed), wire-paced and at the default 1 kHz stream; against the state period
                                                                                 (goal p99 <= 3.5 ms)
  3. joint_states rate received over 60 s (--quick: 10 s) against the configured 200 Hz
                                                                                 (goal >= 99 %)
  4. control period jitter p99 of the driver against a bare Python sleep loop at the same rate
     and priority, run at the same time in its own process                       (goal <= 2x)
  5. time from the last pwm_command to zero PWM on the wire, repeated      (goal <= 100 ms)
  6. CPU of the driver and the emulator processes, % of one core

Run:  source env.sh && python bench/bench_driver.py [--quick] [--rt-priority N]
(--rt-priority N: emulator, host link, driver threads and the bare loop with SCHED_FIFO N, as the
driver's ``thread_priority`` parameter does; needs CAP_SYS_NICE.)
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_report import BenchReport, Figure

from hiro_msgs_py.ros_isolation import isolate

isolate("HIRO_BENCH_DOMAIN_ID")  # loopback discovery, a ROS domain of its own (before any ROS import)
os.environ.pop("ROS_STATIC_PEERS", None)

import numpy as np  # noqa: E402
from bench_report import fail  # noqa: E402

from hiro_msgs_py.launch import stop_process  # noqa: E402
from hiro_msgs_py.node_utils import spin_call, spin_until  # noqa: E402

READY_TIMEOUT_S = 30.0
"""Wall seconds for a process, a link, a topic or a service to answer before the bench fails."""

BARE_LOOP = r"""
import os, sys, time
rate, seconds, prio = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
if prio:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
period = 1.0 / rate
nxt = time.monotonic(); end = nxt + seconds; last = None; periods = []
while True:
    now = time.monotonic()
    if now > end: break
    if last is not None: periods.append(now - last)
    last = now
    nxt += period
    d = nxt - time.monotonic()
    if d > 0: time.sleep(d)
j = sorted(abs(p - period) for p in periods)
print(j[int(0.99 * (len(j) - 1))] * 1e3)
"""


def exe(pkg: str, name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix(pkg)) / "lib" / pkg / name)


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start_emulator(tmp: Path, tag: str, *extra: str) -> tuple[subprocess.Popen, str, str]:
    link, control = str(tmp / f"mcu_{tag}"), str(tmp / f"mcu_{tag}.sock")
    p = subprocess.Popen(
        [exe("hiro_driver", "mcu_emulator"), "--link", link, "--control", control, *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
        text=True,
    )
    seen = []
    for line in p.stdout:  # type: ignore[union-attr]
        seen.append(line)
        if "ready" in line:
            return p, link, control
    stop_process(p)
    fail(f"the emulator exited (code {p.returncode}) without saying ready: {''.join(seen)[-2000:]}")


def stop(p: subprocess.Popen) -> None:
    stop_process(p)


def link_run(link_path: str, seconds: float, send_hz: float, priority: int = 0) -> tuple[float, np.ndarray]:
    """Host link only (no ROS): state frames/s parsed, and round trips of PWM frames."""
    from hiro_driver import protocol as proto
    from hiro_driver.calibration import Calibration, default_calibration_path
    from hiro_driver.driver_node import SWITCH_INTERVAL_S
    from hiro_driver.link import BoardLink, LinkConfig
    from hiro_driver.transport import SerialTransport

    sys.setswitchinterval(SWITCH_INTERVAL_S)  # as the driver node runs its link
    link = BoardLink(
        SerialTransport(link_path), Calibration.load(default_calibration_path()), LinkConfig(thread_priority=priority)
    )
    link.start()
    deadline = time.monotonic() + READY_TIMEOUT_S
    while not link.connected:
        if time.monotonic() > deadline:
            link.stop()
            fail(f"the host link did not connect to {link_path} within {READY_TIMEOUT_S:g} s")
        time.sleep(0.01)
    link.send_mode(proto.BoardMode.DISARMED)
    time.sleep(0.3)
    n0, t0 = link.stats.state_frames, time.monotonic()
    link.stats.round_trip_s.clear()
    zero = np.zeros(15)
    nxt = t0
    while time.monotonic() - t0 < seconds:
        link.send_pwm(zero, 1.0)
        nxt += 1.0 / send_hz
        time.sleep(max(0.0, nxt - time.monotonic()))
    rate = (link.stats.state_frames - n0) / (time.monotonic() - t0)
    rt = np.array(link.stats.round_trip_s)
    link.stop()
    if rate <= 0 or rt.size == 0:
        fail(f"the host link parsed {rate:.0f} state frames/s and timed {rt.size} round trips")
    return rate, rt


def pwm_zero_trials(node, ex, control: str, trials: int) -> list[float]:
    """PWM mode; stream 0.3 duties at 50 Hz, stop, and time (CLOCK_MONOTONIC, shared with the
    emulator) from the last pwm_command published to the board's first zero PWM after which it
    stays zero."""
    from std_msgs.msg import Float64MultiArray

    from hiro_driver.emulator import request
    from hiro_interfaces.srv import SetMode
    from hiro_msgs_py import topics
    from hiro_msgs_py.qos import COMMAND_QOS, to_rclpy

    client = node.create_client(SetMode, topics.SET_MODE)
    pub = node.create_publisher(Float64MultiArray, topics.PWM_COMMAND, to_rclpy(COMMAND_QOS))
    res = spin_call(
        ex, client, SetMode.Request(mode=SetMode.Request.MODE_PWM), READY_TIMEOUT_S, idempotent=False
    )  # once: a late duplicate would zero the PWM mid-trial
    if not res.success:
        fail(f"set_mode PWM refused: {res.message}")
    out = []
    for _ in range(trials):
        end = time.monotonic() + 0.4
        while time.monotonic() < end:
            pub.publish(Float64MultiArray(data=[0.3] * 15))
            t_last = time.monotonic()
            ex.spin_once(timeout_sec=0.02)
        stop_at = time.monotonic() + 1.0
        while time.monotonic() < stop_at:
            ex.spin_once(timeout_sec=0.02)
        log = request(control, {"cmd": "pwm_log", "since": t_last - 0.2})["log"]
        last_nonzero = max((t for t, m in log if m != 0.0), default=t_last)
        # inf: still not zero 1 s after the last command (counted as a miss in the figure)
        out.append(next((t for t, m in log if t > last_nonzero), math.inf) - t_last)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="10 s joint_states window, shorter runs")
    ap.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="run emulator, host link and driver threads with SCHED_FIFO priority N",
    )
    args = ap.parse_args()
    window = 10.0 if args.quick else 60.0
    link_s = 3.0 if args.quick else 10.0

    from hiro_driver import protocol as proto

    baud = proto.DEFAULT_BAUD
    limit = proto.wire_limit_frames_per_s(baud)
    tmp = Path(tempfile.mkdtemp(prefix="bench_driver_"))
    print(
        f"bench_driver: {baud} baud, STATE frame {proto.STATE_FRAME_LEN} bytes, wire limit "
        f"{limit:.0f} frames/s; ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}; load average "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; SCHED_FIFO priority "
        f"{args.rt_priority or 'off'}"
    )

    # 1 + 2a: wire-paced stream
    rt_args = ["--rt-priority", str(args.rt_priority)]
    emu, link_path, _ = start_emulator(tmp, "wire", "--state-rate", "0", *rt_args)
    try:
        rate, rt = link_run(link_path, link_s, 400.0, args.rt_priority)
    finally:
        stop(emu)
    print(
        f"[1] STATE frames parsed      {rate:8.0f} /s  = {rate / limit * 100:5.1f} % of the "
        f"wire limit {limit:.0f} /s   (goal >= 90 %)"
    )
    p50, p99 = np.percentile(rt, [50, 99]) * 1e3
    per = 1e3 / limit
    print(
        f"[2] round trip, wire-paced   p50 {p50:.2f} ms  p99 {p99:.2f} ms  "
        f"(= {p99 / per:.1f} x the {per:.2f} ms state period; goal p99 <= 3.5 ms; n={rt.size})"
    )

    # 2b + 3 + 4 + 5: the driver node against the default 1 kHz emulator
    emu, link_path, control = start_emulator(tmp, "node", *rt_args)
    driver = subprocess.Popen(
        [
            exe("hiro_driver", "driver"),
            "--ros-args",
            "-p",
            f"port:={link_path}",
            "-p",
            "diagnostics_rate_hz:=2.0",
            "-p",
            f"thread_priority:={args.rt_priority}",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState

        from hiro_msgs_py import topics
        from hiro_msgs_py.qos import DIAGNOSTICS_QOS, STATE_QOS, to_rclpy

        rclpy.init()
        node = rclpy.create_node("bench_driver")
        stamps: list[float] = []
        diags: list[dict[str, str]] = []
        node.create_subscription(
            JointState, topics.JOINT_STATES, lambda m: stamps.append(time.monotonic()), to_rclpy(STATE_QOS)
        )

        def on_diagnostics(m: DiagnosticArray) -> None:
            diags.extend({kv.key: kv.value for kv in s.values} for s in m.status)

        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, to_rclpy(DIAGNOSTICS_QOS))
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        deadline = time.monotonic() + 30
        while len(stamps) < 200 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        if len(stamps) < 200:
            fail(f"the driver published {len(stamps)} joint_states in 30 s (200 needed to start)")
        bare = subprocess.Popen(
            [sys.executable, "-c", BARE_LOOP, "400", str(window), str(args.rt_priority)],
            stdout=subprocess.PIPE,
            text=True,
        )
        n_diag = len(diags)
        spin_until(ex, lambda: len(diags) > n_diag, READY_TIMEOUT_S, "the driver's /diagnostics")
        pub0, tpub0 = int(diags[-1]["joint_states_published"]), time.monotonic()
        cpu_d0, cpu_e0, t0 = cpu_seconds(driver.pid), cpu_seconds(emu.pid), time.monotonic()
        n0 = len(stamps)
        while time.monotonic() - t0 < window:
            ex.spin_once(timeout_sec=0.05)
        elapsed = time.monotonic() - t0
        n = len(stamps) - n0
        cpu_d = (cpu_seconds(driver.pid) - cpu_d0) / elapsed * 100
        cpu_e = (cpu_seconds(emu.pid) - cpu_e0) / elapsed * 100
        if n == 0:
            fail(f"no joint_states received in the {elapsed:.0f} s window")
        n_diag = len(diags)
        spin_until(ex, lambda: len(diags) > n_diag, READY_TIMEOUT_S, "the driver's /diagnostics")
        d = diags[-1]
        published = (int(d["joint_states_published"]) - pub0) / (time.monotonic() - tpub0)
        bare_p99 = float(bare.communicate(timeout=30)[0].strip())
        zero_lat = pwm_zero_trials(node, ex, control, 3 if args.quick else 8)
        node.destroy_node()
        rclpy.shutdown()
    finally:
        stop(driver)
        stop(emu)
    print(
        f"[2] round trip, 1 kHz stream p50 {float(d['latency_p50_ms']):.2f} ms  p99 "
        f"{float(d['latency_p99_ms']):.2f} ms  (driver's own, last 4000 commands; "
        f"state period 1.00 ms)"
    )
    print(
        f"[3] joint_states received    {n / elapsed:8.1f} /s over {elapsed:.0f} s = "
        f"{n / elapsed / 200.0 * 100:5.1f} % of the configured 200 Hz   (goal >= 99 %)"
    )
    print(
        f"    joint_states published   {published:8.1f} /s = {published / 2.0:5.1f} % "
        f"(the driver's own count; diagnostics are 2 Hz, so +-0.5 s of window)"
    )
    jit = float(d["control_jitter_p99_ms"])
    print(
        f"[4] control jitter p99       driver {jit:.3f} ms, bare sleep loop {bare_p99:.3f} ms "
        f"= {jit / bare_p99:.2f} x   (400 Hz, goal <= 2 x)"
    )
    zl = np.array(zero_lat) * 1e3
    print(
        f"[5] PWM zero after commands stop  median {np.median(zl):.1f} ms, max {zl.max():.1f} ms "
        f"over {zl.size} trials, {int(np.sum(zl > 100))} over 100 ms "
        f"(host watchdog 50 ms; goal <= 100 ms)"
    )
    print(
        f"[6] CPU                      driver {cpu_d:.1f} %, emulator {cpu_e:.1f} % of one core "
        f"({os.cpu_count()} cores)"
    )
    print(f"    load average at the end {os.getloadavg()[0]:.1f} (other processes share the cores)")

    report = BenchReport(
        "bench_driver", "python bench/bench_driver.py" + (" --quick" if args.quick else ""), quick=args.quick
    )
    report.add(
        Figure(
            "STATE frames parsed / wire limit",
            float(rate / limit),
            "ratio",
            ">= 0.90",
            bool(rate / limit >= 0.9),
            f"wire limit at {baud} baud (frames/s)",
            limit,
            f"{rate:.0f} frames/s over {link_s:g} s",
        )
    )
    report.add(
        Figure(
            "round trip p99, wire-paced stream",
            float(p99),
            "ms",
            "<= 3.5",
            bool(p99 <= 3.5),
            "state period at the wire limit (ms)",
            float(per),
            f"p50 {p50:.2f} ms, n={rt.size}",
        )
    )
    report.add(
        Figure(
            "round trip p99, 1 kHz stream (driver's own)",
            float(d["latency_p99_ms"]),
            "ms",
            baseline="state period (ms)",
            baseline_value=1.0,
            note=f"p50 {float(d['latency_p50_ms']):.2f} ms, last 4000 commands",
        )
    )
    received = n / elapsed
    report.add(
        Figure(
            "joint_states received / configured rate",
            float(received / 200.0),
            "ratio",
            ">= 0.99",
            bool(received / 200.0 >= 0.99),
            "configured publish rate (Hz)",
            200.0,
            f"{received:.1f} /s over {elapsed:.0f} s; the driver's own count {published:.1f} /s",
        )
    )
    report.add(
        Figure(
            "control jitter p99, driver / bare sleep loop",
            float(jit / bare_p99),
            "ratio",
            "<= 2",
            bool(jit / bare_p99 <= 2.0),
            "bare 400 Hz sleep loop p99 (ms), same window",
            float(bare_p99),
            f"driver {jit:.3f} ms",
        )
    )
    report.add(
        Figure(
            "PWM zero after commands stop, max",
            float(zl.max()),
            "ms",
            "<= 100",
            bool(zl.max() <= 100),
            "host watchdog (ms)",
            50.0,
            f"median {np.median(zl):.1f} ms over {zl.size} trials",
        )
        if np.isfinite(zl.max())
        else Figure(
            "PWM zero after commands stop, trials over 1 s",
            float(np.sum(~np.isfinite(zl))),
            "trials",
            "0",
            False,
            "host watchdog (ms)",
            50.0,
            f"{zl.size} trials",
        )
    )
    report.add(Figure("CPU, driver", float(cpu_d), "% of one core", note=f"emulator {cpu_e:.1f} %"))
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
