"""End to end: the installed ``driver`` against the installed ``mcu_emulator`` over a real pty,
real DDS between processes.  Figures (tracking, watchdog latency) are printed (-s)."""

from __future__ import annotations

import math
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hiro_driver.emulator import request
from hiro_driver.tracking import sine_metrics, step_metrics
from hiro_msgs_py import topics
from hiro_msgs_py.joints import JOINT_INDEX, JOINT_NAMES

pytestmark = pytest.mark.e2e


@dataclass
class Rig:
    ros: Any
    emulator: Any
    driver: Any
    control: str
    states: list[tuple[float, np.ndarray]] = field(default_factory=list)
    diags: list[dict[str, str]] = field(default_factory=list)
    levels: list[int] = field(default_factory=list)

    def emu(self, cmd: str, **kw: Any) -> dict[str, Any]:
        return request(self.control, {"cmd": cmd, **kw})

    def set_mode(self, mode: int) -> Any:
        from hiro_interfaces.srv import SetMode

        return self.ros.call(self.mode_client, SetMode.Request(mode=mode))

    def last_diag(self) -> dict[str, str]:
        return self.diags[-1] if self.diags else {}

    def wait_diag(self, pred: Any, timeout: float = 10.0) -> dict[str, str]:
        n = len(self.diags)
        ok = self.ros.spin_until(lambda: len(self.diags) > n and pred(self.diags[-1]), timeout)
        assert ok, f"diagnostics never satisfied the condition; last: {self.last_diag()}"
        return self.diags[-1]

    def command(self, targets: dict[str, float]) -> None:
        from sensor_msgs.msg import JointState

        msg = JointState(name=list(targets), position=[float(v) for v in targets.values()])
        self.cmd_pub.publish(msg)

    def pwm(self, duties: list[float]) -> None:
        from std_msgs.msg import Float64MultiArray

        self.pwm_pub.publish(Float64MultiArray(data=[float(d) for d in duties]))


@pytest.fixture(params=["model", "firmware"])
def backend(request: pytest.FixtureRequest) -> list[str]:
    """The board behind the pty: the Python model, or the real firmware on a simulated
    ATmega2560 (``mcu_emulator --firmware``, hiro_driver.hil)."""
    if request.param == "model":
        return []
    from hiro_driver.hil.build import ensure_built

    elf, _ = ensure_built()
    return ["--firmware", str(elf)]


@pytest.fixture
def rig(start_exe: Any, ros_node: Any, tmp_path: Path, backend: list[str]) -> Rig:
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from hiro_interfaces.srv import SetMode
    from hiro_msgs_py.conversions import joint_positions
    from hiro_msgs_py.qos import COMMAND_QOS, DIAGNOSTICS_QOS, STATE_QOS, to_rclpy

    link, control = str(tmp_path / "mcu"), str(tmp_path / "mcu.sock")
    emulator = start_exe(
        "hiro_driver",
        "mcu_emulator",
        ["--link", link, "--control", control, "--seed", "7", *backend],
        ready=r"mcu_emulator: ready",
    )
    driver = start_exe(
        "hiro_driver",
        "driver",
        # link_timeout 1 s (default 0.25): this test machine is shared and
        # heavily loaded; a descheduled emulator must not read as a lost link
        ["--ros-args", "-p", f"port:={link}", "-p", "diagnostics_rate_hz:=5.0", "-p", "link_timeout_s:=1.0"],
        ready=r"board connected",
    )
    r = Rig(ros_node, emulator, driver, control)
    node = ros_node.node
    node.create_subscription(
        JointState,
        topics.JOINT_STATES,
        lambda m: r.states.append((time.monotonic(), joint_positions(m))),
        to_rclpy(STATE_QOS),
    )

    def on_diag(msg: DiagnosticArray) -> None:
        for s in msg.status:
            if "board link" in s.name:
                r.diags.append({kv.key: kv.value for kv in s.values})
                r.levels.append(int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level))

    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, to_rclpy(DIAGNOSTICS_QOS))
    r.mode_client = node.create_client(SetMode, topics.SET_MODE)  # type: ignore[attr-defined]
    r.cmd_pub = node.create_publisher(
        JointState,
        topics.JOINT_COMMAND,  # type: ignore
        to_rclpy(COMMAND_QOS),
    )
    r.pwm_pub = node.create_publisher(
        Float64MultiArray,
        topics.PWM_COMMAND,  # type: ignore
        to_rclpy(COMMAND_QOS),
    )
    assert ros_node.spin_until(lambda: len(r.states) > 20 and r.diags, 15.0), (
        f"no joint_states/diagnostics from the driver; output:\n{driver.output()[-3000:]}"
    )
    return r


@pytest.mark.slow
def test_pid_tracks_a_step_and_a_sine(rig: Rig) -> None:
    from hiro_interfaces.srv import SetMode

    assert rig.set_mode(SetMode.Request.MODE_POSITION).success
    joints = ["index_pip", "middle_mcp_pitch", "thumb_mcp_roll"]
    goal = {"index_pip": 0.8, "middle_mcp_pitch": 0.6, "thumb_mcp_roll": 0.2}
    idx = [JOINT_INDEX[j] for j in joints]
    y0 = rig.states[-1][1][idx]
    t0 = time.monotonic()
    n0 = len(rig.states)
    while time.monotonic() - t0 < 6.0:
        rig.command(goal)
        rig.ros.spin_for(0.02)
    t = np.array([s[0] for s in rig.states[n0:]]) - t0
    y = np.array([s[1][idx] for s in rig.states[n0:]])
    for k, j in enumerate(joints):
        m = step_metrics(t, y[:, k], float(y0[k]), goal[j])
        print(f"\nstep {j} {y0[k]:.3f} -> {goal[j]} rad: " + ", ".join(f"{key} {v:.3f}" for key, v in m.items()))
        assert m["steady_error_deg"] < 4.0 and m["overshoot_pct"] < 25.0
        assert m["settling_time_s"] < 6.0

    # sine on index_pip around 0.5 rad, 0.3 rad amplitude, 0.25 Hz
    t0 = time.monotonic()
    n0 = len(rig.states)
    while time.monotonic() - t0 < 8.0:
        now = time.monotonic() - t0
        q = 0.5 + 0.3 * math.sin(2 * math.pi * 0.25 * now)
        rig.command({"index_pip": q})
        rig.ros.spin_for(0.02)
    t = np.array([s[0] for s in rig.states[n0:]]) - t0
    y = np.array([s[1][JOINT_INDEX["index_pip"]] for s in rig.states[n0:]])
    m = sine_metrics(t, y, 0.5, 0.3, 0.25)
    print("sine index_pip 0.5 + 0.3 sin(2 pi 0.25 t) rad: " + ", ".join(f"{key} {v:.3f}" for key, v in m.items()))
    # the paper's gains give a closed-loop bandwidth of about kp * v_max = 4 rad/s on the
    # emulated plant: a 0.25 Hz sine is followed with a lag, not exactly
    assert m["rms_error_deg"] < 10.0 and m["lag_s"] < 0.8 and m["rms_error_after_lag_deg"] < 5.0


def test_teach_watchdog_and_bad_input(rig: Rig) -> None:
    from hiro_interfaces.srv import SetMode

    # --- TEACH: motors off, the (emulated) wearer moves index_pip, state keeps streaming
    assert rig.set_mode(SetMode.Request.MODE_TEACH).success
    t_teach = time.monotonic()
    rig.emu("wearer", positions={"index_pip": 0.7})
    n0 = len(rig.states)
    assert rig.ros.spin_until(lambda: abs(rig.states[-1][1][JOINT_INDEX["index_pip"]] - 0.7) < 0.02, 5.0)
    rig.ros.spin_for(1.0)
    assert len(rig.states) - n0 > 100  # 200 Hz nominal: streaming goes on in TEACH
    log = rig.emu("pwm_log", since=t_teach)["log"]
    assert len(log) > 100 and max(m for _, m in log) == 0.0
    assert rig.emu("status")["mode"] == "TEACH"
    rig.emu("wearer", positions={})

    # --- PWM mode: duties reach the board; stop commanding -> zero within 100 ms
    assert rig.set_mode(SetMode.Request.MODE_PWM).success
    duties = [0.0] * 15
    duties[JOINT_INDEX["index_pip"]] = 0.4
    t_end = time.monotonic() + 0.6
    while time.monotonic() < t_end:
        # taken before the publish: the driver may have the message before publish() returns
        # (and this process may be descheduled in between on a loaded host)
        t_stop = time.monotonic()  # the last command leaves now
        rig.pwm(duties)
        rig.ros.spin_for(0.02)
    rig.ros.spin_for(0.4)
    log = rig.emu("pwm_log", since=t_stop - 0.3)["log"]
    assert any(m == pytest.approx(0.4) for t, m in log if t < t_stop), "duty never reached board"
    assert log[-1][1] == 0.0  # zero once commands stopped ...
    last_nonzero = max(t for t, m in log if m != 0.0)
    zero_at = next(t for t, m in log if t > last_nonzero)
    latency = zero_at - t_stop
    # ... by the watchdog (not before its timeout); the 100 ms goal is measured, over repeated
    # trials, by bench/bench_driver.py: no tight timing assertion on this shared machine
    print(f"\nPWM zero {latency * 1e3:.1f} ms after the last pwm_command (timeout 50 ms)")
    assert 0.05 <= latency < 1.0
    assert int(rig.wait_diag(lambda d: int(d["watchdog_trips"]) >= 1)["watchdog_trips"]) >= 1

    # --- bad input never reaches the wire and is counted
    t_bad = time.monotonic()
    for _ in range(5):
        rig.pwm([1.5] + [0.0] * 14)
        rig.pwm([math.nan] * 15)
        rig.pwm([0.1] * 3)
        rig.ros.spin_for(0.02)
    assert rig.set_mode(SetMode.Request.MODE_POSITION).success
    for _ in range(5):
        rig.command({"index_pip": math.inf})
        rig.command({"index_pip": 3.0})
        rig.command({"no_such_joint": 0.1, "index_pip": 0.2})
        rig.ros.spin_for(0.02)
    d = rig.wait_diag(lambda d: int(d.get("rejected_unknown_names", 0)) >= 5)
    assert int(d["rejected_out_of_range"]) >= 10 and int(d["rejected_non_finite"]) >= 10
    assert int(d["rejected_wrong_shape"]) >= 5
    log = rig.emu("pwm_log", since=t_bad)["log"]
    assert log and max(m for _, m in log) <= 1.0
    assert rig.driver.output().count("no_such_joint") == 1  # logged once, names listed
    bad = rig.set_mode(9)
    assert not bad.success and "unknown mode" in bad.message


def test_port_drop_and_board_reset_come_back_disarmed(rig: Rig) -> None:
    from hiro_interfaces.srv import SetMode

    assert rig.set_mode(SetMode.Request.MODE_POSITION).success
    rig.emu("disconnect", seconds=1.5)
    d = rig.wait_diag(lambda d: d["connected"] == "False", 5.0)
    assert rig.levels[-1] == 2 and d["mode"] == "DISARMED"
    assert rig.driver.popen.poll() is None
    d = rig.wait_diag(lambda d: d["connected"] == "True" and int(d["reconnects"]) >= 1, 10.0)
    assert d["mode"] == "DISARMED"
    assert "link lost" in d["mode_reason"] or d["mode_reason"] == "link (re)connected", d["mode_reason"]
    n = len(rig.states)
    assert rig.ros.spin_until(lambda: len(rig.states) > n + 50, 5.0)  # streaming again
    assert rig.emu("status")["mode"] == "DISARMED"
    assert "link lost" in rig.driver.output()

    assert rig.set_mode(SetMode.Request.MODE_PWM).success
    rig.emu("reset")
    d = rig.wait_diag(lambda d: int(d["board_resets"]) >= 1 and d["connected"] == "True", 10.0)
    assert d["mode"] == "DISARMED"
    assert rig.emu("status")["hello_done"]  # the driver shook hands again


def test_sigterm_sends_zero_pwm_and_disarm_last(rig: Rig) -> None:
    from hiro_interfaces.srv import SetMode

    assert rig.set_mode(SetMode.Request.MODE_PWM).success
    duties = [0.3] * 15
    for _ in range(20):
        rig.pwm(duties)
        rig.ros.spin_for(0.01)
    assert rig.emu("status")["last_pwm"] == pytest.approx(duties)
    code = rig.driver.stop(signal.SIGTERM)
    assert code == 0, rig.driver.output()[-2000:]
    st = rig.emu("status")
    frames = rig.emu("frames", last=3)["frames"]
    assert [f[1] for f in frames] == ["PWM", "SET_MODE", "PWM"]
    assert st["last_frame_type"] == "PWM" and st["last_pwm"] == [0.0] * 15
    assert st["mode"] == "DISARMED"


def test_corrupted_dropped_and_stalled_link(rig: Rig, start_exe: Any) -> None:
    ctl = start_exe(
        "hiro_driver", "mcu_emulator", ["--control", rig.control, "--ctl", '{"cmd": "corrupt", "rate": 0.002}']
    )
    assert ctl.popen.wait(20) == 0 and '"ok": true' in ctl.output()
    rig.emu("drop", rate=0.001)
    n = len(rig.states)
    rig.ros.spin_for(2.0)
    rig.emu("corrupt", rate=0.0)
    rig.emu("drop", rate=0.0)
    d = rig.wait_diag(lambda d: True)
    assert int(d["frames_bad_crc"]) + int(d["frames_bad_length"]) > 0
    assert len(rig.states) - n > 200  # kept streaming through the noise
    assert rig.emu("status")["rx_crc_errors"] > 0  # the board saw bad frames too
    rig.emu("stall", seconds=2.0)
    d = rig.wait_diag(lambda d: int(d["link_losses"]) >= 1, 5.0)
    assert "no state" in d["last_loss_reason"]
    rig.wait_diag(lambda d: d["connected"] == "True", 10.0)


def test_calibrate_recovers_the_mounting(start_exe: Any, tmp_path: Path) -> None:
    """calibrate against an emulator whose pots are mounted differently from the default."""
    import threading

    from hiro_driver.calibration import Calibration, default_calibration_path

    base = Calibration.load(default_calibration_path())
    joints = ["index_pip", "thumb_mcp_roll"]
    true = Calibration(base.offset.copy(), base.scale.copy(), base.sign.copy())
    for j in joints:
        i = JOINT_INDEX[j]
        true.offset[i] += 300.0
        true.sign[i] *= -1
        true.scale[i] *= 1.1
    true.save(tmp_path / "true.yaml")
    link, control = str(tmp_path / "mcu"), str(tmp_path / "mcu.sock")
    start_exe(
        "hiro_driver",
        "mcu_emulator",
        ["--link", link, "--control", control, "--calibration", str(tmp_path / "true.yaml")],
        ready=r"mcu_emulator: ready",
    )
    out = tmp_path / "calibration.yaml"
    proc = start_exe(
        "hiro_driver",
        "calibrate",
        ["--port", link, "--output", str(out), "--joints", ",".join(joints), "--seconds", "1.5", "--rest-s", "0.4"],
    )
    from hiro_driver.limits import default_limits

    lim = default_limits()

    def wearer() -> None:
        for j in joints:
            i = JOINT_INDEX[j]
            proc.wait_for_output(rf"joint {j}:", 20.0)
            t0 = time.monotonic()
            while (t := time.monotonic() - t0) < 1.8:
                if t < 0.5:
                    q = 0.0
                else:  # rest -> upper -> lower -> rest, full range
                    s = (t - 0.5) / 1.2
                    q = (
                        lim.upper[i] * math.sin(min(s, 1.0) * 2 * math.pi)
                        if lim.lower[i] < 0
                        else lim.upper[i] * math.sin(min(s, 1.0) * math.pi)
                    )
                request(control, {"cmd": "wearer", "positions": {j: float(q)}})
                time.sleep(0.01)

    th = threading.Thread(target=wearer, daemon=True)
    th.start()
    assert proc.popen.wait(30) == 0, proc.output()
    th.join(5)
    got = Calibration.load(out)
    for j in joints:
        i = JOINT_INDEX[j]
        assert got.sign[i] == true.sign[i]
        assert abs(got.offset[i] - true.offset[i]) < 5
        assert got.scale[i] == pytest.approx(true.scale[i], rel=0.05)
    others = [JOINT_INDEX[n] for n in JOINT_NAMES if n not in joints]
    np.testing.assert_array_equal(got.offset[others], base.offset[others])


def test_bad_parameters_give_a_one_line_error(start_exe: Any) -> None:
    proc = start_exe("hiro_driver", "driver", ["--ros-args", "-p", "control_rate_hz:=-5.0"])
    assert proc.popen.wait(30) == 1
    assert "control_rate_hz must be finite and > 0, got -5.0" in proc.output()
