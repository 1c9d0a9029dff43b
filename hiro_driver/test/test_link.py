"""The host link and the driver core against the in-process board (no pty, no ROS)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from hiro_driver import protocol as proto
from hiro_driver.board import Board, HandSetup
from hiro_driver.calibration import Calibration
from hiro_driver.controller import Mode
from hiro_driver.driver_config import DriverConfig
from hiro_driver.driver_core import HandDriver
from hiro_driver.errors import CommandRejected, ConfigError
from hiro_driver.protocol import BoardMode, Fault, MsgType
from hiro_driver.transport import BoardTransport

CAL = Calibration.load(Path(__file__).parents[1] / "config" / "calibration.yaml")
N = 15


def wait(pred, timeout: float = 5.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return False


def test_board_firmware_duties() -> None:
    t = 100.0
    b = Board(HandSetup(CAL, seed=0), t)
    assert b.mode is BoardMode.DISARMED and b.faults & Fault.RESET
    pwm = proto.encode_frame(MsgType.PWM, 1, proto.pack_pwm(np.full(N, 0.5)))
    b.receive(pwm, t)  # before HELLO and disarmed: ignored
    assert not b.duty.any()
    refused = b.receive(proto.encode_frame(MsgType.SET_MODE, 2, proto.pack_mode(BoardMode.DRIVE)), t)
    assert b.mode is BoardMode.DISARMED and b.faults & Fault.BAD_COMMAND
    assert list(proto.FrameParser().feed(refused))[0].type == MsgType.FAULT
    ack = b.receive(proto.encode_frame(MsgType.HELLO, 3, proto.Hello(watchdog_ms=50).pack()), t)
    assert proto.HelloAck.unpack(list(proto.FrameParser().feed(ack))[0].payload).watchdog_ms == 50
    b.receive(proto.encode_frame(MsgType.SET_MODE, 4, proto.pack_mode(BoardMode.DRIVE)), t)
    b.receive(proto.encode_frame(MsgType.PWM, 5, proto.pack_pwm(np.full(N, 0.5))), t)
    assert b.mode is BoardMode.DRIVE and np.all(b.duty == 0.5)
    b.advance(t + 0.04)
    assert np.all(b.duty == 0.5)
    b.advance(t + 0.06)  # firmware watchdog: no command for 50 ms
    assert not b.duty.any() and b.faults & Fault.WATCHDOG
    frames = list(proto.FrameParser().feed(b.take_fault_frames()))
    assert proto.FaultReport.unpack(frames[0].payload).faults & Fault.WATCHDOG
    st = proto.State.unpack(list(proto.FrameParser().feed(b.state_frame(t + 0.07)))[0].payload)
    assert st.ack_seq == 5 and st.mode is BoardMode.DRIVE


def test_board_stall_fault_disarms() -> None:
    t = 0.0
    b = Board(HandSetup(CAL), t)
    b.receive(proto.encode_frame(MsgType.HELLO, 1, proto.Hello().pack()), t)
    b.receive(proto.encode_frame(MsgType.SET_MODE, 2, proto.pack_mode(BoardMode.DRIVE)), t)
    b.plant.jammed[3] = True
    for k in range(1, 50):
        b.receive(proto.encode_frame(MsgType.PWM, k, proto.pack_pwm(np.full(N, 0.5))), k * 0.01)
        b.advance(k * 0.01)
    assert b.faults & Fault.MOTOR_STALL and b.mode is BoardMode.DISARMED


@pytest.fixture
def driver():
    tr = BoardTransport(CAL, 1000.0)
    events: list = []
    # a generous link timeout: this machine is shared and a test must not flake on load
    d = HandDriver(DriverConfig(port="in-process", link_timeout_s=1.0), tr, CAL, on_event=events.append)
    d.start()
    assert wait(lambda: d.link.latest() is not None)
    d.events = events  # type: ignore[attr-defined]
    d.transport = tr  # type: ignore[attr-defined]
    try:
        yield d
    finally:
        d.stop()


def test_core_position_control_reaches_the_board(driver) -> None:
    driver.set_mode(Mode.POSITION)
    tgt = np.full(N, np.nan)
    tgt[4] = 0.5
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        driver.set_joint_targets(tgt, np.isfinite(tgt))
        time.sleep(0.02)
    r = driver.link.latest()
    assert r.board_mode is BoardMode.DRIVE
    assert abs(r.position[4] - 0.5) < 0.1
    assert driver.link.stats.round_trip_s  # ack_seq measured
    with pytest.raises(CommandRejected):
        driver.set_pwm(np.zeros(N))


def test_core_link_loss_disarms_and_reconnects(driver) -> None:
    driver.set_mode(Mode.PWM)
    driver.transport.disconnected = True
    assert wait(lambda: not driver.link.connected)
    assert driver.mode is Mode.DISARMED
    assert any("link lost" in e.text for e in driver.events)
    with pytest.raises(CommandRejected, match="not connected"):
        driver.set_mode(Mode.PWM)
    driver.transport.disconnected = False
    assert wait(lambda: driver.link.connected and driver.link.stats.reconnects == 1)
    assert driver.mode is Mode.DISARMED


def test_core_board_reset_detected(driver) -> None:
    driver.set_mode(Mode.TEACH)
    assert wait(lambda: driver.link.latest() and driver.link.latest().board_mode is BoardMode.TEACH)
    with driver.transport._lock:
        driver.transport.board.reset(time.monotonic())
    assert wait(lambda: driver.link.stats.board_resets == 1 and driver.link.connected)
    assert driver.mode is Mode.DISARMED and driver.transport.board.hello_done


def test_core_stop_sends_zero_disarm_zero(driver) -> None:
    driver.set_mode(Mode.PWM)
    driver.set_pwm(np.full(N, 0.3))
    assert wait(lambda: driver.transport.board.duty.any())
    driver.stop()
    hist = list(driver.transport.board.history)[-3:]
    assert [h.type for h in hist] == [MsgType.PWM, MsgType.SET_MODE, MsgType.PWM]
    assert not hist[-1].duty.any() and driver.transport.board.mode is BoardMode.DISARMED


def test_driver_config_validation() -> None:
    with pytest.raises(ConfigError, match="publish_rate_hz"):
        DriverConfig(publish_rate_hz=1000.0, control_rate_hz=400.0)
    with pytest.raises(ConfigError, match="'off'"):
        DriverConfig(pwm_watchdog_action="off")
    with pytest.raises(ConfigError, match="both"):
        DriverConfig(joint_lower=[0.0] * 15)
    with pytest.raises(ConfigError, match="kp"):
        DriverConfig(kp=[0.1, 0.2])


def test_velocity_estimate_follows_a_ramp(driver) -> None:
    driver.set_mode(Mode.TEACH)
    board = driver.transport.board
    t0 = time.monotonic()
    speeds = []
    while (t := time.monotonic() - t0) < 1.5:
        w = np.full(N, np.nan)
        w[5] = 0.1 + 0.5 * t  # the wearer flexes thumb_pip at 0.5 rad/s
        with driver.transport._lock:
            board.wearer = w
        if t > 0.7:
            speeds.append(driver.link.latest().velocity[5])
        time.sleep(0.01)
    assert np.mean(speeds) == pytest.approx(0.5, abs=0.1)


def test_thread_priority_config_and_helper() -> None:
    from hiro_driver.realtime import set_thread_priority

    assert set_thread_priority(0) is None
    with pytest.raises(ConfigError, match="thread_priority"):
        DriverConfig(thread_priority=120)
    assert DriverConfig(thread_priority=10).link_config().thread_priority == 10
