"""fk_server: in-process node checks, and the installed executable over real DDS."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from geometry_msgs.msg import Point, PoseArray
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from hiro_interfaces.srv import ForwardKinematics, InverseKinematics
from hiro_kinematics.fk import forward_kinematics
from hiro_kinematics.fk_server_node import FkServer, FkServerConfig, ik_targets
from hiro_kinematics.transforms import matrix_from_quaternion, quaternion_from_matrix
from hiro_msgs_py import topics
from hiro_msgs_py.conversions import arrays_to_joint_state
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_NAMES
from hiro_msgs_py.qos import STATE_QOS, to_rclpy

READY = r"fk_server ready"


def shuffled_state(q: np.ndarray, seed: int = 0) -> JointState:
    """A JointState of ``q`` with its joints in a random order (the server must reorder)."""
    order = list(range(15))
    random.Random(seed).shuffle(order)
    msg = JointState()
    msg.name = [JOINT_NAMES[i] for i in order]
    msg.position = [float(q[i]) for i in order]
    return msg


def check_fk_response(hand, q: np.ndarray, resp) -> None:
    assert resp.success, resp.message
    assert resp.frame_id == topics.PALM_FRAME
    assert list(resp.finger_names) == list(FINGER_NAMES)
    fk = forward_kinematics(hand, q)
    for i, pose in enumerate(resp.fingertip_poses):
        p = [pose.position.x, pose.position.y, pose.position.z]
        quat = [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]
        np.testing.assert_allclose(p, fk.positions[i], atol=1e-12)
        np.testing.assert_allclose(matrix_from_quaternion(quat), fk.rotations[i], atol=1e-9)


def test_quaternions_round_trip(hand, rng, random_joints) -> None:
    rots = forward_kinematics(hand, random_joints(hand, rng, 50)).rotations
    np.testing.assert_allclose(matrix_from_quaternion(quaternion_from_matrix(rots)), rots, atol=1e-12)
    half_turn = np.diag([1.0, -1.0, -1.0])
    np.testing.assert_allclose(quaternion_from_matrix(half_turn), [1, 0, 0, 0], atol=1e-15)


def test_config_and_request_validation() -> None:
    with pytest.raises(ValueError, match="-0.1"):
        FkServerConfig(marker_radius=-0.1)
    with pytest.raises(ValueError, match="tolerance"):
        FkServerConfig(ik_tolerance=0.0)
    with pytest.raises(ValueError, match="world"):
        ik_targets(["index"], [Point()], "world")
    with pytest.raises(ValueError, match="duplicated fingers \\['index'\\]"):
        ik_targets(["index", "index"], [Point(), Point()], "")
    with pytest.raises(ValueError, match="2 finger names for 1 targets"):
        ik_targets(["index", "ring"], [Point()], "")


def test_node_in_process(hand, rng, ros_context, ros_node, random_joints) -> None:
    server = FkServer(context=ros_context)
    ros_node.executor.add_node(server)
    try:
        client = ros_node.node.create_client(ForwardKinematics, topics.FORWARD_KINEMATICS)
        q = random_joints(hand, rng, 1)[0]
        check_fk_response(hand, q, ros_node.call(client, ForwardKinematics.Request(joint_state=shuffled_state(q))))
        bad = shuffled_state(q)
        bad.name[3] = "wrist"
        resp = ros_node.call(client, ForwardKinematics.Request(joint_state=bad))
        assert not resp.success and "wrist" in resp.message
    finally:
        ros_node.executor.remove_node(server)
        server.destroy_node()


@pytest.mark.e2e
def test_installed_fk_server_services_and_topics(hand, rng, start_exe, ros_node, random_joints) -> None:
    start_exe("hiro_kinematics", "fk_server", ready=READY)
    node = ros_node.node
    fk = node.create_client(ForwardKinematics, topics.FORWARD_KINEMATICS)
    ik = node.create_client(InverseKinematics, topics.INVERSE_KINEMATICS)

    # forward kinematics equals the library, for joints in any order
    for k, q in enumerate(random_joints(hand, rng, 5)):
        check_fk_response(hand, q, ros_node.call(fk, ForwardKinematics.Request(joint_state=shuffled_state(q, k))))

    # bad input: success = false with the reason, and the server keeps serving
    q = random_joints(hand, rng, 1)[0]
    nan_state = shuffled_state(q)
    nan_state.position[0] = math.nan
    cases = {
        "nan": nan_state,
        "missing joint names": JointState(name=list(JOINT_NAMES[:14]), position=[0.0] * 14),
        "duplicated joint names": JointState(name=[*JOINT_NAMES[:14], JOINT_NAMES[0]], position=[0.0] * 15),
        "outside its limits": arrays_to_joint_state(np.full(15, 2.0)),
        "15 joint names": JointState(name=list(JOINT_NAMES), position=[0.0] * 3),
    }
    for reason, state in cases.items():
        resp = ros_node.call(fk, ForwardKinematics.Request(joint_state=state))
        assert not resp.success and reason in resp.message, (reason, resp.message)
    check_fk_response(hand, q, ros_node.call(fk, ForwardKinematics.Request(joint_state=shuffled_state(q))))

    # inverse kinematics: reachable targets are reached; the answer is the library's FK
    goal = random_joints(hand, rng, 1)[0]
    tips = forward_kinematics(hand, goal).positions
    req = InverseKinematics.Request(
        finger_names=["ring", "thumb"],
        targets=[
            Point(x=float(tips[3][0]), y=float(tips[3][1]), z=float(tips[3][2])),
            Point(x=float(tips[0][0]), y=float(tips[0][1]), z=float(tips[0][2])),
        ],
    )
    resp = ros_node.call(ik, req)
    assert resp.success, resp.message
    assert list(resp.reached) == [True, True] and max(resp.residuals) < 1e-4
    assert list(resp.joint_state.name) == list(JOINT_NAMES)
    solved = forward_kinematics(hand, np.array(resp.joint_state.position)).positions
    assert np.linalg.norm(solved[[3, 0]] - tips[[3, 0]], axis=1).max() < 1e-4
    np.testing.assert_allclose(np.array(resp.joint_state.position)[3:9], hand.home[3:9])  # unrequested

    # unreachable targets are reported; bad IK requests fail with the reason
    far = InverseKinematics.Request(finger_names=["index"], targets=[Point(x=0.5)], frame_id=topics.PALM_FRAME)
    resp = ros_node.call(ik, far)
    assert not resp.success and list(resp.reached) == [False]
    assert "unreachable: index residual" in resp.message and resp.residuals[0] > 0.3
    for reason, bad in {
        "unknown fingers ['pinky']": InverseKinematics.Request(finger_names=["pinky"], targets=[Point()]),
        "palm frame": InverseKinematics.Request(finger_names=["index"], targets=[Point()], frame_id="world"),
        "1 finger names for 0 targets": InverseKinematics.Request(finger_names=["index"]),
        "thumb_pip = 3": InverseKinematics.Request(  # a seed outside the limits
            finger_names=["index"], targets=[Point(x=0.1)], seed=arrays_to_joint_state(np.tile([0.0, 1.0, 3.0], 5))
        ),
    }.items():
        resp = ros_node.call(ik, bad)
        assert not resp.success and reason in resp.message, (reason, resp.message)

    # joint_states -> fingertip_poses and fingertip_markers, stamped as the input
    poses: list[PoseArray] = []
    markers: list[MarkerArray] = []
    node.create_subscription(PoseArray, topics.FINGERTIP_POSES, poses.append, to_rclpy(STATE_QOS))
    node.create_subscription(MarkerArray, topics.FINGERTIP_MARKERS, markers.append, to_rclpy(STATE_QOS))
    pub = node.create_publisher(JointState, topics.JOINT_STATES, to_rclpy(STATE_QOS))
    state = shuffled_state(goal)
    state.header.stamp.sec, state.header.stamp.nanosec = 42, 7
    bad_state = shuffled_state(goal)
    bad_state.position[2] = math.inf

    def publish_until_answered() -> bool:
        pub.publish(bad_state)  # dropped by the server, which must keep going
        pub.publish(state)
        ros_node.spin_for(0.1)
        return bool(poses) and bool(markers)

    assert ros_node.spin_until(publish_until_answered, timeout=15.0)
    msg = poses[-1]
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (42, 7)
    assert msg.header.frame_id == topics.PALM_FRAME and len(msg.poses) == 5
    got = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses])
    np.testing.assert_allclose(got, tips, atol=1e-12)
    spheres = [m for m in markers[-1].markers if m.ns == "fingertips"]
    assert len(spheres) == 5 and spheres[2].header.stamp.sec == 42
    assert spheres[2].pose.position.x == pytest.approx(tips[2][0], abs=1e-12)

    # a measured joint resting a hair beyond its end stop (sensor noise) is a state at the
    # limit; one further out than measured_limit_margin_deg is still dropped
    pip = JOINT_NAMES.index("little_pip")
    at_stop = np.array(hand.home, dtype=np.float64)
    at_stop[pip] = hand.lower_limits[pip]
    near, far = at_stop.copy(), at_stop.copy()
    near[pip] -= math.radians(0.073)
    far[pip] -= math.radians(5.0)
    near_state, far_state = arrays_to_joint_state(near), arrays_to_joint_state(far)
    near_state.header.stamp.sec, far_state.header.stamp.sec = 43, 44

    def answered_near() -> bool:
        pub.publish(far_state)  # same publisher, reliable: taken before the near state
        pub.publish(near_state)
        ros_node.spin_for(0.1)
        return any(m.header.stamp.sec == 43 for m in poses)

    assert ros_node.spin_until(answered_near, timeout=15.0)
    assert not any(m.header.stamp.sec == 44 for m in poses)
    near_msg = next(m for m in poses if m.header.stamp.sec == 43)
    got = np.array([[p.position.x, p.position.y, p.position.z] for p in near_msg.poses])
    np.testing.assert_allclose(got, forward_kinematics(hand, at_stop).positions, atol=1e-12)


@pytest.mark.e2e
def test_fk_server_uses_the_hand_description_parameter(tmp_path, start_exe, ros_node) -> None:
    from pathlib import Path

    import yaml

    from hiro_kinematics.hand_model import default_hand_path, load_hand_model

    data = yaml.safe_load(Path(default_hand_path()).read_text())
    data["fingers"]["middle"]["dh"][3][0] = 0.030  # a 30 mm distal phalanx
    custom = tmp_path / "long_middle.yaml"
    custom.write_text(yaml.safe_dump(data))
    start_exe("hiro_kinematics", "fk_server", ["--ros-args", "-p", f"hand_description:={custom}"], ready=READY)
    client = ros_node.node.create_client(ForwardKinematics, topics.FORWARD_KINEMATICS)
    q = np.zeros(15)
    resp = ros_node.call(client, ForwardKinematics.Request(joint_state=arrays_to_joint_state(q)))
    check_fk_response(load_hand_model(custom), q, resp)
    assert resp.fingertip_poses[2].position.x == pytest.approx(0.045 + 0.013 + 0.018 + 0.0175 + 0.030)


@pytest.mark.e2e
def test_fk_server_refuses_a_bad_hand_description(tmp_path, start_exe) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema_version: 1\npalm: {size: [0.09, 0.08, 0.02], mass: -2}\nfingers: {}\n")
    proc = start_exe("hiro_kinematics", "fk_server", ["--ros-args", "-p", f"hand_description:={bad}"])
    assert proc.popen.wait(timeout=30) == 1
    assert "cannot start" in proc.output() and "-2" in proc.output()
