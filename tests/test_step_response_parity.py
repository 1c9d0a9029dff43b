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


@pytest.mark.parametrize("backend", ["driver", "sim"])
def test_step_response(backend: str, start_exe, ros_node, tmp_path: Path) -> None:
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
    target = q0[JOINT_INDEX[JOINT]] + STEP_RAD

    command = JointState(name=[JOINT], position=[target])
    samples.clear()

    def span_s() -> float:
        return (samples[-1][0] - samples[0][0]) * 1e-9 if len(samples) > 1 else 0.0

    # a streaming client (20 Hz wall) until the backend's own clock covers RESPONSE_S (the
    # simulator's clock may run slower than the wall on a loaded machine)
    deadline = time.monotonic() + 60.0
    while span_s() < RESPONSE_S and time.monotonic() < deadline:
        command_pub.publish(command)
        ros_node.spin_for(0.05)
    assert span_s() >= RESPONSE_S, f"{backend}: only {span_s():.2f} s of joint_states in 60 s"
    assert len(samples) > 50
    t = np.array([s for s, _ in samples], dtype=np.float64) * 1e-9
    t -= t[0]
    q = np.array([p for _, p in samples])
    j = JOINT_INDEX[JOINT]
    moved = q[:, j] - q0[j]
    # same criteria for both backends (the paper's gains kp 0.5, ki 0.1 settle slowly)
    half = np.flatnonzero(moved > 0.5 * STEP_RAD)
    assert half.size, f"{backend}: never reached half of the step (max {moved.max():.3f} rad)"
    assert t[half[0]] < 0.4, f"{backend}: half of the step after {t[half[0]]:.3f} s"
    assert moved.max() < STEP_RAD + math.radians(3), f"{backend}: overshoot {moved.max():.3f} rad"
    assert abs(moved[-1] - STEP_RAD) < 0.1, f"{backend}: final error {moved[-1] - STEP_RAD:.3f} rad"
    others = np.delete(np.abs(q - q0), j, axis=1)
    assert others.max() < OTHERS_TOL_RAD, f"{backend}: other joints moved {others.max():.3f} rad"
