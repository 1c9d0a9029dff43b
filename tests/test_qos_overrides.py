"""QoS of every HIRO publisher and subscription can be tuned by parameter (QoSOverridingOptions).

The installed ``fk_server`` started with ``qos_overrides./fingertip_poses.publisher.reliability``
offers what the parameter says (``with_default_policies``: history, depth, reliability), seen
over DDS discovery from another process, while the publisher beside it, created from the same
QosSpec, keeps the default; in-process, the depth override reaches the publisher's profile.
"""

from __future__ import annotations

from typing import Any

from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy

POSES = "/fingertip_poses"
MARKERS = "/fingertip_markers"


def offered(ros_node: Any, topic: str) -> Any:
    infos: list[Any] = []

    def found() -> bool:
        infos[:] = ros_node.node.get_publishers_info_by_topic(topic)
        return bool(infos)

    assert ros_node.spin_until(found, 20.0), f"no publisher of {topic} discovered within 20 s"
    return infos[0].qos_profile


def test_reliability_overridden_by_parameter(start_exe, ros_node) -> None:
    start_exe(
        "hiro_kinematics",
        "fk_server",
        ["--ros-args", "-p", f"qos_overrides.{POSES}.publisher.reliability:=best_effort"],
        ready=r"fk_server ready",
        timeout=60.0,
    )
    poses = offered(ros_node, POSES)
    markers = offered(ros_node, MARKERS)
    assert poses.reliability == ReliabilityPolicy.BEST_EFFORT
    assert markers.reliability == ReliabilityPolicy.RELIABLE  # STATE_QOS, not overridden


def test_depth_override_reaches_the_publisher_and_subscription(ros_context) -> None:
    from hiro_kinematics.fk_server_node import FkServer

    node = FkServer(
        context=ros_context,
        parameter_overrides=[
            Parameter(f"qos_overrides.{POSES}.publisher.depth", value=3),
            Parameter("qos_overrides./joint_states.subscription.depth", value=5),
        ],
    )
    try:
        assert node._poses_pub.qos_profile.depth == 3
        assert node._markers_pub.qos_profile.depth == 400  # STATE_QOS
        (sub,) = [s for s in node.subscriptions if s.topic_name == "/joint_states"]
        assert sub.qos_profile.depth == 5
        assert node.get_parameter(f"qos_overrides.{POSES}.publisher.history").value == "keep_last"
    finally:
        node.destroy_node()
