"""Benchmark of the board firmware (hiro_driver/firmware) on the simulated ATmega2560.

Figures (the simulated board beside the Python model, mcu_emulator, where the model has one):
  1. flash and RAM use (avr-size)                              (goal <= 25 % flash, <= 50 % RAM)
  2. the firmware's load at its STATE rate: cycles awake per STATE period over all cycles, from
     the simulated MCU's cycle counter, idle host and a host sending PWM at 400 Hz (goal <= 50 %)
  3. command -> PWM pin latency, p50 / p99 over repeated steps: in MCU time from the frame going
     into the simulated UART (load-independent; it includes the frame's wire time, 37 bytes at
     11 us in simavr), and in host wall time from writing the frame
  4. STATE frames/s parsed by the host link through the pty, and its command -> state round trip
     p50 / p99 (PWM frame -> STATE carrying its sequence number), both backends
  5. the driver's joint_states rate through each backend, against the configured 200 Hz
                                                                                 (goal >= 99 %)
Run:  source env.sh && python bench/bench_firmware.py [--quick]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
from bench_driver import exe, link_run, start_emulator, stop  # noqa: E402  (isolates ROS)
from bench_report import BenchReport, Figure, fail  # noqa: E402

STATE_PERIOD_S = 0.002
SIZE_RE = re.compile(r"(Program|Data):\s+(\d+) bytes \(([\d.]+)% Full\)")


def memory_use(elf: Path) -> dict[str, tuple[int, float]]:
    out = subprocess.run(
        ["avr-size", "--format=avr", "--mcu=atmega2560", str(elf)], check=True, capture_output=True, text=True
    ).stdout
    found = {m[0]: (int(m[1]), float(m[2])) for m in SIZE_RE.findall(out)}
    if set(found) != {"Program", "Data"}:
        fail(f"bench_firmware: cannot read avr-size output:\n{out}")
    return found


def firmware_load(seconds: float, pwm_hz: float, profile: Path | None = None) -> float:
    """Fraction of the simulated MCU's cycles spent awake, with PWM frames at pwm_hz (0: none);
    with ``profile``, the simulator writes its cycle profile of the measured window there."""
    from hiro_driver import protocol as proto
    from hiro_driver.hil.mcu import F_CPU, SimulatedMcu

    with SimulatedMcu(speed=1.0, profile=profile) as mcu:
        mcu.set_adc_mv(np.full(15, 2500.0))
        time.sleep(0.3)
        mcu.uart_write(proto.encode_frame(proto.MsgType.HELLO, 1, proto.Hello().pack()))
        mcu.zero_profile()
        c0, s0, t0 = mcu.cycle, mcu.sleep_cycles, time.monotonic()
        seq, nxt = 2, c0
        while time.monotonic() - t0 < seconds:
            # PWM at pwm_hz of the MCU's time (its clock is reported each simulated ms)
            if pwm_hz and mcu.cycle >= nxt:
                mcu.uart_write(proto.encode_frame(proto.MsgType.PWM, seq & 0xFF, proto.pack_pwm(np.zeros(15))))
                seq += 1
                nxt += round(F_CPU / pwm_hz)
            time.sleep(0.0005)
        cycles, asleep = mcu.cycle - c0, mcu.sleep_cycles - s0
    if cycles < F_CPU * seconds * 0.2:
        fail(f"bench_firmware: the simulated MCU ran only {cycles} cycles in {seconds} s")
    return 1.0 - asleep / cycles


def print_profile(seconds: float, pwm_hz: float) -> None:
    """Where the awake cycles go, per function/ISR of the firmware, in cycles per STATE period."""
    from hiro_driver.hil.mcu import F_CPU, firmware_elf, profile_by_function, read_profile

    with tempfile.TemporaryDirectory() as tmpdir:
        path = Path(tmpdir) / "profile.txt"
        load = firmware_load(seconds, pwm_hz, path)
        by_pc = read_profile(path)
    by_fn = profile_by_function(firmware_elf(), by_pc)
    total = sum(by_fn.values())
    periods = total / (load * F_CPU * STATE_PERIOD_S)  # the windows' length in STATE periods
    period_ms = STATE_PERIOD_S * 1e3
    print(f"load {load * 100:.1f} % with PWM at {pwm_hz:g} Hz; awake cycles per STATE period ({period_ms:g} ms):")
    for name, cycles in sorted(by_fn.items(), key=lambda kv: -kv[1]):
        print(f"  {cycles / periods:9.0f}  {cycles / total * 100:5.1f} %  {name}")


def pin_latency(trials: int) -> tuple[np.ndarray, np.ndarray]:
    """Seconds from a PWM frame (DRIVE) until its duty is on the pins: (host wall time from
    writing it, MCU time from the frame going into the simulated UART)."""
    from hiro_driver import protocol as proto
    from hiro_driver.hil.mcu import F_CPU, SimulatedMcu

    wall, mcu_time = [], []
    with SimulatedMcu(speed=1.0) as mcu:
        mcu.set_adc_mv(np.full(15, 2500.0))
        time.sleep(0.3)
        mcu.uart_write(proto.encode_frame(proto.MsgType.HELLO, 1, proto.Hello(1, 0, 60000).pack()))
        mcu.uart_write(proto.encode_frame(proto.MsgType.SET_MODE, 2, proto.pack_mode(proto.BoardMode.DRIVE)))
        time.sleep(0.2)
        for k in range(trials):
            duty = np.zeros(15)
            duty[2] = 0.1 if k % 2 else 0.15  # thumb pip: below the stall check's 20 %
            want = round(duty[2] * 10_000)
            rx_before = mcu.rx_done_cycle
            t0 = time.monotonic()
            mcu.uart_write(proto.encode_frame(proto.MsgType.PWM, (3 + k) & 0xFF, proto.pack_pwm(duty)))
            while abs(int(mcu.outputs.duty[2]) - want) > 20 or mcu.rx_done_cycle == rx_before:
                if time.monotonic() - t0 > 2.0:
                    fail(f"bench_firmware: duty {want} never reached the pins")
                time.sleep(0.0002)
            wall.append(time.monotonic() - t0)
            mcu_time.append((mcu.outputs.cycle - mcu.rx_done_cycle) / F_CPU)
            time.sleep(0.01)
    return np.array(wall), np.array(mcu_time)


def joint_states_rate(link_path: str, seconds: float) -> float:
    """joint_states messages/s received from a driver on link_path."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from hiro_msgs_py import topics
    from hiro_msgs_py.qos import STATE_QOS, to_rclpy

    driver = subprocess.Popen(
        [exe("hiro_driver", "driver"), "--ros-args", "-p", f"port:={link_path}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        rclpy.init()
        node = rclpy.create_node("bench_firmware")
        stamps: list[float] = []
        node.create_subscription(
            JointState, topics.JOINT_STATES, lambda _m: stamps.append(time.monotonic()), to_rclpy(STATE_QOS)
        )
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        t_start = time.monotonic()
        while len(stamps) < 200:  # the driver connected and publishes
            if time.monotonic() - t_start > 30:
                fail("bench_firmware: the driver published no joint_states in 30 s")
            ex.spin_once(timeout_sec=0.05)
        n0, t0 = len(stamps), time.monotonic()
        while time.monotonic() - t0 < seconds:
            ex.spin_once(timeout_sec=0.05)
        rate = (len(stamps) - n0) / (time.monotonic() - t0)
        node.destroy_node()
        rclpy.shutdown()
    finally:
        stop(driver)
    return rate


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="shorter windows")
    ap.add_argument(
        "--profile", type=float, metavar="HZ", help="only print where the cycles go, PWM frames at HZ (0: none)"
    )
    args = ap.parse_args()
    from hiro_driver.hil.build import ensure_built

    elf, _ = ensure_built()
    if args.profile is not None:
        print_profile(5.0, args.profile)
        return 0
    window = 5.0 if args.quick else 20.0
    report = BenchReport(
        "bench_firmware", "python bench/bench_firmware.py" + (" --quick" if args.quick else ""), quick=args.quick
    )
    mem = memory_use(elf)
    report.add(
        Figure(
            "flash",
            mem["Program"][1],
            "% of 256 KiB",
            "<= 25",
            mem["Program"][1] <= 25,
            note=f"{mem['Program'][0]} bytes (avr-size)",
        )
    )
    report.add(
        Figure(
            "RAM",
            mem["Data"][1],
            "% of 8 KiB",
            "<= 50",
            mem["Data"][1] <= 50,
            note=f"{mem['Data'][0]} bytes of .data + .bss + .noinit (avr-size)",
        )
    )
    print(f"[1] flash {mem['Program'][0]} B ({mem['Program'][1]} %), RAM {mem['Data'][0]} B ({mem['Data'][1]} %)")
    for pwm_hz, label in ((0.0, "idle host"), (400.0, "PWM at 400 Hz")):
        load = firmware_load(window / 2, pwm_hz) * 100
        report.add(
            Figure(
                f"firmware load, {label}",
                load,
                "% of CPU cycles",
                "<= 50",
                load <= 50,
                note="1 - asleep / all cycles of the simulated MCU, STATE at 500 Hz",
            )
        )
        print(f"[2] firmware load, {label}: {load:.1f} % of the cycles (goal <= 50 %)")
    wall, on_mcu = pin_latency(40 if args.quick else 200)
    for lat, label, note in (
        (
            on_mcu * 1e3,
            "MCU time",
            "the frame into the simulated UART (its wire time included) until the pins show the duty",
        ),
        (wall * 1e3, "host wall time", "UART write of the frame until the pins show the duty, through the pipes"),
    ):
        p50, p99 = float(np.percentile(lat, 50)), float(np.percentile(lat, 99))
        report.add(
            Figure(
                f"command -> PWM pin latency p99, {label}", p99, "ms", note=f"p50 {p50:.2f} ms, n={lat.size}; {note}"
            )
        )
        print(f"[3] command -> PWM pin, {label}: p50 {p50:.2f} ms  p99 {p99:.2f} ms  (n={lat.size})")
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        rates: dict[str, float] = {}
        for tag, extra in (("model", ()), ("firmware", ("--firmware", str(elf)))):
            emu, link_path, _ = start_emulator(tmp, tag, *extra)
            try:
                frames, rt = link_run(link_path, window / 2, 400.0)
                rates[tag] = joint_states_rate(link_path, window)
            finally:
                stop(emu)
            if rt.size == 0:
                fail(f"bench_firmware: no round trip measured through the {tag} board")
            rt_p50, rt_p99 = np.percentile(rt, 50) * 1e3, np.percentile(rt, 99) * 1e3
            report.add(Figure(f"STATE frames/s, {tag}", frames, "1/s", note="host link, pty"))
            report.add(
                Figure(
                    f"command -> state round trip p99, {tag}",
                    float(rt_p99),
                    "ms",
                    note=f"p50 {rt_p50:.2f} ms, n={rt.size}",
                )
            )
            print(f"[4] {tag:8s}: STATE {frames:6.1f} /s, round trip p50 {rt_p50:.2f} ms p99 {rt_p99:.2f} ms")
        for tag, rate in rates.items():
            report.add(
                Figure(
                    f"joint_states rate, {tag}",
                    rate / 200.0 * 100,
                    "% of 200 Hz",
                    ">= 99",
                    rate / 200.0 >= 0.99,
                    baseline="joint_states, model",
                    baseline_value=rates["model"] / 200.0 * 100,
                )
            )
            print(f"[5] {tag:8s}: joint_states {rate:6.1f} /s = {rate / 2.0:5.1f} % of 200 Hz")
    print(f"report: {report.write()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
