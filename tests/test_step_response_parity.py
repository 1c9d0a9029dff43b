"""The same step-response test against both backends of the driver interface.

``driver``: the real driver node talking to the MCU emulator over a pty (hiro_driver);
``sim``: the MuJoCo simulator (hiro_sim).  Both run the driver's controller; the test only
speaks the ROS interface (set_mode, joint_command, joint_states), so a client written against
the driver runs unchanged against the simulator.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.e2e

JOINT = "ring_pip"
STEP_RAD = 0.6
OTHERS_TOL_RAD = 0.06
RESPONSE_S = 2.5
"""Observed span of the response, in the backend's own time (joint_states stamps)."""
SMALL_STEP_DEG = 1.0
SMALL_STEP_MOVED_DEG = 0.8
SMALL_STEP_WITHIN_S = 0.5
"""With the driver's default PID preset a single +1 deg step moves the joint >= 0.8 deg
within 0.5 s (the paper's gains read as radians/duty give 0.87 % duty: inside the deadband)."""


def _start_backend(backend: str, start_exe, tmp_path: Path) -> None:
    if backend == "driver":
        link = tmp_path / "hiro_pty"
        start_exe("hiro_driver", "mcu_emulator", ["--link", str(link), "--seed", "3"], ready=r"port ")
        start_exe("hiro_driver", "driver", ["--ros-args", "-p", f"port:={link}"], ready=r"driver on")
    else:
        start_exe(
            "hiro_sim",
            "sim",
            ["--ros-args", "-p", "camera_rate_hz:=0.0", "-p", "time_mode:=realtime"],
            ready=r"sim ready",
        )


def _step(backend: str, start_exe, ros_node, tmp_path: Path, joint: str, step_rad: float, span: float):
    """Start ``backend``, enter POSITION, step ``joint`` by ``step_rad`` and stream that target
    until the backend's clock covers ``span`` s; returns (t, q, q0) from joint_states."""
    from sensor_msgs.msg import JointState

    from hiro_interfaces.srv import SetMode
    from hiro_msgs_py import topics
    from hiro_msgs_py.conversions import joint_positions
    from hiro_msgs_py.joints import JOINT_INDEX
    from hiro_msgs_py.qos import COMMAND_QOS, STATE_QOS, to_rclpy

    _start_backend(backend, start_exe, tmp_path)
    node = ros_node.node
    samples: list[tuple[int, np.ndarray]] = []
    node.create_subscription(
        JointState,
        topics.JOINT_STATES,
        lambda m: samples.append((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, joint_positions(m))),
        to_rclpy(STATE_QOS),
    )
    command_pub = node.create_publisher(JointState, topics.JOINT_COMMAND, to_rclpy(COMMAND_QOS))
    assert ros_node.spin_until(lambda: len(samples) > 5, 20.0), "no joint_states"

    client = node.create_client(SetMode, topics.SET_MODE)
    response = ros_node.call(client, SetMode.Request(mode=SetMode.Request.MODE_POSITION))
    assert response.success, response.message
    ros_node.spin_for(0.3)
    q0 = samples[-1][1].copy()
    target = q0[JOINT_INDEX[joint]] + step_rad

    command = JointState(name=[joint], position=[target])
    samples.clear()

    def span_s() -> float:
        return (samples[-1][0] - samples[0][0]) * 1e-9 if len(samples) > 1 else 0.0

    # a streaming client (20 Hz wall) until the backend's own clock covers the span (the
    # simulator's clock may run slower than the wall on a loaded machine)
    deadline = time.monotonic() + 60.0
    while span_s() < span and time.monotonic() < deadline:
        command_pub.publish(command)
        ros_node.spin_for(0.05)
    assert span_s() >= span, f"{backend}: only {span_s():.2f} s of joint_states in 60 s"
    assert len(samples) > 50
    t = np.array([s for s, _ in samples], dtype=np.float64) * 1e-9
    t -= t[0]
    q = np.array([p for _, p in samples])
    return t, q, q0


@pytest.mark.parametrize("backend", ["driver", "sim"])
def test_step_response(backend: str, start_exe, ros_node, tmp_path: Path) -> None:
    from hiro_msgs_py.joints import JOINT_INDEX

    t, q, q0 = _step(backend, start_exe, ros_node, tmp_path, JOINT, STEP_RAD, RESPONSE_S)
    j = JOINT_INDEX[JOINT]
    moved = q[:, j] - q0[j]
    # same criteria for both backends
    half = np.flatnonzero(moved > 0.5 * STEP_RAD)
    assert half.size, f"{backend}: never reached half of the step (max {moved.max():.3f} rad)"
    assert t[half[0]] < 0.4, f"{backend}: half of the step after {t[half[0]]:.3f} s"
    assert moved.max() < STEP_RAD + math.radians(3), f"{backend}: overshoot {moved.max():.3f} rad"
    assert abs(moved[-1] - STEP_RAD) < 0.1, f"{backend}: final error {moved[-1] - STEP_RAD:.3f} rad"
    others = np.delete(np.abs(q - q0), j, axis=1)
    assert others.max() < OTHERS_TOL_RAD, f"{backend}: other joints moved {others.max():.3f} rad"


@pytest.mark.parametrize("joint", ["middle_mcp_pitch", "ring_pip"])
@pytest.mark.parametrize("backend", ["driver", "sim"])
def test_one_degree_step_moves_the_joint(backend: str, joint: str, start_exe, ros_node, tmp_path: Path) -> None:
    from hiro_msgs_py.joints import JOINT_INDEX

    t, q, q0 = _step(backend, start_exe, ros_node, tmp_path, joint, math.radians(SMALL_STEP_DEG), 1.0)
    j = JOINT_INDEX[joint]
    moved = np.degrees(q[:, j] - q0[j])
    early = moved[t <= SMALL_STEP_WITHIN_S]
    assert early.max() >= SMALL_STEP_MOVED_DEG, (
        f"{backend}: {joint} moved only {early.max():.2f} deg within {SMALL_STEP_WITHIN_S} s of a "
        f"+{SMALL_STEP_DEG} deg step (max over 1 s {moved.max():.2f} deg)"
    )
    assert moved.max() < SMALL_STEP_DEG + 1.0, f"{backend}: overshoot to {moved.max():.2f} deg"
