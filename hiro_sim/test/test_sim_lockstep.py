"""The installed ``sim`` in ``time_mode:=lockstep``, as a separate process over real DDS: every
camera frame waits for the joint_step stamped with its stamp; an unanswered one is missed
after ``lockstep_timeout_s``; the rail plays the episode's profile (rail/command refused)."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytestmark = pytest.mark.e2e


def test_frames_wait_for_their_answer(start_exe, ros_node) -> None:
    from sensor_msgs.msg import CameraInfo, JointState
    from std_msgs.msg import Float64, UInt32

    from hiro_interfaces.msg import JointStep
    from hiro_interfaces.srv import GetTaskStatus, SelectTask, SetMode
    from hiro_msgs_py import topics
    from hiro_msgs_py.conversions import array_to_joint_step, stamp_to_ns
    from hiro_msgs_py.joints import JOINT_INDEX, NUM_JOINTS
    from hiro_msgs_py.qos import CAMERA_PUBLISHER_QOS, COMMAND_QOS, STATE_QOS, to_rclpy
    from hiro_sim.lockstep import parse_status
    from hiro_sim.rail_profile import make_rail_profile

    timeout_s = 0.4
    start_exe(
        "hiro_sim",
        "sim",
        ["--ros-args", "-p", "time_mode:=lockstep", "-p", "task:=cup", "-p", f"lockstep_timeout_s:={timeout_s}"],
        ready=r"sim ready",
        timeout=120.0,
    )
    node = ros_node.node
    frames: list[int] = []
    rail: list[tuple[int, float]] = []
    answer = {"on": False}
    step_pub = node.create_publisher(JointStep, topics.JOINT_STEP, to_rclpy(COMMAND_QOS))
    tick_pub = node.create_publisher(UInt32, "sim/step", to_rclpy(COMMAND_QOS))
    rail_pub = node.create_publisher(Float64, topics.RAIL_COMMAND, to_rclpy(COMMAND_QOS))
    pip = np.zeros(NUM_JOINTS, dtype=bool)
    pip[JOINT_INDEX["index_pip"]] = True

    def on_frame(msg: CameraInfo) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        frames.append(stamp)
        if answer["on"]:
            step_pub.publish(array_to_joint_step(pip, stamp_ns=stamp))

    node.create_subscription(CameraInfo, topics.CAMERA_INFO, on_frame, to_rclpy(CAMERA_PUBLISHER_QOS))
    node.create_subscription(
        JointState,
        topics.RAIL_STATE,
        lambda m: rail.append((stamp_to_ns(m.header.stamp), m.position[0])),
        to_rclpy(STATE_QOS),
    )
    select, set_mode = node.create_client(SelectTask, topics.SELECT_TASK), node.create_client(SetMode, topics.SET_MODE)
    status_client = node.create_client(GetTaskStatus, topics.TASK_STATUS)
    assert ros_node.spin_until(lambda: tick_pub.get_subscription_count() > 0, 20.0)

    def status():
        res = ros_node.call(status_client, GetTaskStatus.Request())
        counters = parse_status(res.message)
        assert counters is not None, res.message
        return counters

    def episode(seed: int, ticks: int) -> None:
        req = SelectTask.Request()
        req.task, req.seed = "cup", seed
        assert ros_node.call(select, req).success
        mode = SetMode.Request()
        mode.mode = SetMode.Request.MODE_POSITION
        assert ros_node.call(set_mode, mode).success
        frames.clear()
        tick_pub.publish(UInt32(data=ticks))

    # No answer: each of the 0.5 s's 8 frames (15 Hz from the first tick) waits timeout_s, then is missed.
    episode(seed=3, ticks=250)
    start = time.monotonic()
    assert ros_node.spin_until(lambda: status().pending == 0 and status().frames == 8, 60.0), status()
    took = time.monotonic() - start
    c = status()
    assert c.missed == 8 and c.steps == 0, c
    assert took >= 8 * timeout_s - 0.2, took  # it waited at every frame
    # Answered: none missed, each answer applied (one step per frame); faster than timing out.
    answer["on"] = True
    episode(seed=3, ticks=2490)  # 4.98 s: 75 frames
    rail_pub.publish(Float64(data=0.0))  # refused in lockstep: the episode's profile drives the rail
    start = time.monotonic()
    assert ros_node.spin_until(lambda: status().pending == 0, 120.0), status()
    c = status()
    assert (c.frames, c.missed, c.steps) == (75, 0, 75), c
    assert time.monotonic() - start < 75 * timeout_s
    assert len(set(frames)) == 75 and frames == sorted(frames)
    # the rail followed the profile of (cup, seed 3) from the episode's start (t0), not 0.0
    profile = make_rail_profile("cup", 3)
    assert ros_node.spin_until(lambda: bool(rail) and rail[-1][0] >= c.t0_ns + int(4.9e9), 20.0)
    late = [(t, q) for t, q in rail if t >= c.t0_ns + int(4.5e9)]
    expected = np.asarray(profile.target([(t - c.t0_ns) * 1e-9 for t, _ in late]))
    assert np.abs(np.array([q for _, q in late]) - expected).max() < 0.01, (late[-1], expected[-1])
