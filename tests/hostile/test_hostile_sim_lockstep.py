"""Hostile answers over DDS to the installed ``sim`` in ``time_mode: lockstep``, where the stamp
of a command decides whether it is applied (``hiro_sim.lockstep``): every camera frame waits
for the answer stamped with its stamp.  Answers stamped zero, in the future or with any other
stamp are dropped (counted in ``task_status``); malformed answers with the awaited stamp are
refused (counted by reason in ``/diagnostics``, logged once) and leave the frame waiting; the
valid answer right after opens it.  Its own module: no other simulator may share the domain.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest

from hiro_msgs_py import topics
from hiro_msgs_py.qos import COMMAND_QOS
from hiro_sim.sim_streams import SIM_STEP

from .cases import Tally
from .rigs import matched_publisher, send_and_check_counted, start_sim_rig

pytestmark = pytest.mark.e2e

TALLY = Tally("sim (lockstep)")


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    print("\n" + TALLY.line())


def test_lockstep_answers(start_exe: Any, ros_node: Any) -> None:
    from sensor_msgs.msg import Image, JointState
    from std_msgs.msg import UInt32

    from hiro_interfaces.msg import JointStep
    from hiro_interfaces.srv import GetTaskStatus, SelectTask
    from hiro_msgs_py.conversions import stamp_to_ns
    from hiro_msgs_py.joints import JOINT_NAMES
    from hiro_msgs_py.qos import IMAGE_QOS, to_rclpy
    from hiro_sim.lockstep import parse_status

    from .cases import all_joint_step_cases, joint_state, joint_step, stamp

    params = ["time_mode:=lockstep", "camera_rate_hz:=15.0", "lockstep_timeout_s:=120.0"]
    rig = start_sim_rig(start_exe, ros_node, params, min_states=0)
    frames: list[int] = []
    ros_node.node.create_subscription(
        Image, topics.CAMERA_IMAGE, lambda m: frames.append(stamp_to_ns(m.header.stamp)), to_rclpy(IMAGE_QOS)
    )
    select = ros_node.node.create_client(SelectTask, topics.SELECT_TASK)
    status_client = ros_node.node.create_client(GetTaskStatus, topics.TASK_STATUS)

    def status() -> Any:
        counters = parse_status(ros_node.call(status_client, GetTaskStatus.Request()).message)
        assert counters is not None
        return counters

    def stamped(msg: Any, ns: int) -> Any:
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
        return msg

    names = list(JOINT_NAMES)
    assert ros_node.call(select, SelectTask.Request(task="cup", seed=3)).success
    matched_publisher(ros_node, UInt32, SIM_STEP, COMMAND_QOS).publish(UInt32(data=500))
    steps = matched_publisher(ros_node, JointStep, topics.JOINT_STEP, COMMAND_QOS)
    commands = matched_publisher(ros_node, JointState, topics.JOINT_COMMAND, COMMAND_QOS)
    if not ros_node.spin_until(lambda: bool(frames), 60.0):
        pytest.fail(f"no camera frame in lockstep; output:\n{rig.proc.tail()}")
    if frames[0] == 0:  # a frame at simulated time zero: answered (no step), the next one is awaited
        steps.publish(joint_step(names, [False] * len(names)))
        assert ros_node.spin_until(lambda: max(frames) > 0, 30.0), rig.proc.tail()
    awaited = max(frames)
    rig.enter(2)
    c0 = status()
    assert c0.steps == 0 and c0.pending > 0, c0

    up = [n == "index_pip" for n in names]
    others = (0, awaited - 1, awaited + 1, awaited + 10**9, time.time_ns(), stamp("future").sec * 10**9)
    wrong = [stamped(joint_step(names, up), ns) for ns in others]
    wrong += [stamped(joint_state(["index_pip"], [0.5]), ns) for ns in others]
    for msg in wrong:
        (steps if isinstance(msg, JointStep) else commands).publish(msg)
        ros_node.spin_for(0.004)
    assert ros_node.spin_until(lambda: status().dropped >= c0.dropped + len(wrong), 10.0), (status(), len(wrong))

    malformed = all_joint_step_cases()
    for case in malformed:
        stamped(case.msg, awaited)
    send_and_check_counted(rig, steps, malformed)
    c1 = status()
    assert (c1.frames, c1.steps, c1.pending) == (c0.frames, 0, c0.pending), (c0, c1)  # still waiting
    assert c1.dropped == c0.dropped + len(wrong), c1
    assert max(frames) == awaited, "the simulation stepped on past the awaited frame"
    TALLY.add("lockstep answers", len(wrong) + len(malformed))

    steps.publish(stamped(joint_step(names, up), awaited))
    assert ros_node.spin_until(lambda: max(frames) > awaited, 30.0), "the valid answer did not open the frame"
    c2 = status()
    assert c2.steps == 1 and c2.frames > c0.frames and c2.pending < c0.pending, c2
