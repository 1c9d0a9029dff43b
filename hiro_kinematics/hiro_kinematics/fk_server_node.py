"""``fk_server``: forward / inverse kinematics services and fingertip poses of the joint states.

    ros2 run hiro_kinematics fk_server [--ros-args -p hand_description:=/path/hand.yaml]

Services (names from hiro_msgs_py.topics):
  ``forward_kinematics`` (hiro_interfaces/srv/ForwardKinematics)
  ``inverse_kinematics`` (hiro_interfaces/srv/InverseKinematics)
Subscription: ``joint_states`` (sensor_msgs/JointState, all 15 actuated joints).
Publications, one message per joint state, stamped as the input, frame ``hiro_palm``:
  ``fingertip_poses`` (geometry_msgs/PoseArray, thumb..little)
  ``fingertip_markers`` (visualization_msgs/MarkerArray: a sphere per fingertip, a line strip
  through each finger's joints).
  ``/diagnostics`` (``diagnostics_rate_hz``): joint states used / dropped, FK and IK requests
  answered / refused, each refusal also counted by its reason.
Bad requests answer ``success=false`` with the reason; bad joint states are dropped.  Either
way a warning is logged (throttled, one call site per kind) and counted in ``/diagnostics``;
the node keeps serving.  Stamps are copied, never judged (a zero or future stamp is not an
error of the joint angles).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Point, Pose, PoseArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from hiro_interfaces.srv import ForwardKinematics, InverseKinematics
from hiro_kinematics.errors import TargetError
from hiro_kinematics.fk import clamp_measured, forward_kinematics, link_frames
from hiro_kinematics.hand_model import HandModel, load_hand_model
from hiro_kinematics.ik import IKOptions, solve_hand_ik
from hiro_kinematics.transforms import quaternion_from_rotation_rows
from hiro_msgs_py import topics
from hiro_msgs_py.conversions import arrays_to_joint_state, diagnostic_array, joint_positions
from hiro_msgs_py.errors import HiroError
from hiro_msgs_py.joints import FINGER_NAMES
from hiro_msgs_py.node_utils import create_publisher, create_subscription, declare_config, run_node
from hiro_msgs_py.qos import DIAGNOSTICS_QOS, STATE_QOS
from hiro_msgs_py.validation import require_positive

PACKAGE = "hiro_kinematics"
NODE_NAME = "fk_server"
CONFIG_FILE = "fk_server.yaml"


@dataclass(frozen=True)
class FkServerConfig:
    """Parameters of fk_server (defaults in share/hiro_kinematics/config/fk_server.yaml)."""

    hand_description: str = ""
    check_limits: bool = True
    ik_tolerance: float = 1e-5
    ik_max_iterations: int = 200
    ik_damping: float = 1e-3
    marker_radius: float = 0.006
    measured_limit_margin_deg: float = 1.0
    diagnostics_rate_hz: float = 1.0

    def __post_init__(self) -> None:
        require_positive("marker_radius", self.marker_radius)
        require_positive("diagnostics_rate_hz", self.diagnostics_rate_hz)
        if not (math.isfinite(self.measured_limit_margin_deg) and self.measured_limit_margin_deg >= 0.0):
            raise ValueError(
                f"measured_limit_margin_deg must be a finite angle >= 0, got {self.measured_limit_margin_deg}"
            )
        self.ik_options()  # validates the IK settings with their own messages

    def ik_options(self) -> IKOptions:
        return IKOptions(tolerance=self.ik_tolerance, damping=self.ik_damping, max_iterations=self.ik_max_iterations)


def poses_to_msgs(positions: np.ndarray, rotations: np.ndarray) -> list[Pose]:
    """``(5, 3)`` positions and ``(5, 3, 3)`` rotations -> five geometry_msgs/Pose."""
    out = []
    for p, rot in zip(positions.tolist(), rotations.tolist(), strict=True):
        q = quaternion_from_rotation_rows(rot)
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = p
        pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = q
        out.append(pose)
    return out


class FkServer(Node):
    """Serves FK/IK of the hand description and publishes the fingertips of ``joint_states``."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        self.config = declare_config(self, FkServerConfig, PACKAGE, CONFIG_FILE)
        self.hand: HandModel = load_hand_model(self.config.hand_description or None)
        self._ik_options = self.config.ik_options()
        self._poses_pub = create_publisher(self, PoseArray, topics.FINGERTIP_POSES, STATE_QOS)
        self._markers_pub = create_publisher(self, MarkerArray, topics.FINGERTIP_MARKERS, STATE_QOS)
        create_subscription(self, JointState, topics.JOINT_STATES, self._on_joint_state, STATE_QOS)
        self.create_service(ForwardKinematics, topics.FORWARD_KINEMATICS, self._on_fk)
        self.create_service(InverseKinematics, topics.INVERSE_KINEMATICS, self._on_ik)
        self.bad_joint_states = 0
        self.served: Counter[str] = Counter()  # joint_states / fk / ik answered with success
        self.rejected: Counter[str] = Counter()  # "<what>_<error class>" -> count
        self._service_loggers = {
            "fk": self.get_logger().get_child("forward_kinematics"),
            "ik": self.get_logger().get_child("inverse_kinematics"),
        }
        self._diag_pub = create_publisher(self, DiagnosticArray, topics.DIAGNOSTICS, DIAGNOSTICS_QOS)
        self.create_timer(1.0 / self.config.diagnostics_rate_hz, self._publish_diagnostics)
        self.get_logger().info(
            f"fk_server ready: hand {self.hand.source}, services "
            f"{topics.FORWARD_KINEMATICS}, {topics.INVERSE_KINEMATICS}; "
            f"{topics.JOINT_STATES} -> {topics.FINGERTIP_POSES}, {topics.FINGERTIP_MARKERS}"
        )

    # -------------------------------------------------------------------------- services

    def _on_fk(
        self, request: ForwardKinematics.Request, response: ForwardKinematics.Response
    ) -> ForwardKinematics.Response:
        response.frame_id = topics.PALM_FRAME
        try:
            q = joint_positions(request.joint_state)
            poses = forward_kinematics(self.hand, q, check_limits=self.config.check_limits)
        except (HiroError, ValueError) as err:
            return self._refuse("fk", err, response)
        self.served["fk"] += 1
        response.success = True
        response.message = ""
        response.finger_names = list(FINGER_NAMES)
        response.fingertip_poses = poses_to_msgs(poses.positions, poses.rotations)
        return response

    def _on_ik(
        self, request: InverseKinematics.Request, response: InverseKinematics.Response
    ) -> InverseKinematics.Response:
        try:
            targets = ik_targets(request.finger_names, request.targets, request.frame_id)
            seed = joint_positions(request.seed) if len(request.seed.name) else None
            result = solve_hand_ik(self.hand, targets, seed, self._ik_options)
        except (HiroError, ValueError) as err:
            return self._refuse("ik", err, response)
        names = list(targets)
        response.joint_state = arrays_to_joint_state(
            result.q, stamp_ns=self.get_clock().now().nanoseconds, frame_id=topics.PALM_FRAME
        )
        response.residuals = [result.residuals[n] for n in names]
        response.reached = [result.reached[n] for n in names]
        response.success = result.success
        self.served["ik" if result.success else "ik_unreached"] += 1
        failed = [n for n in names if not result.reached[n]]
        response.message = (
            ""
            if not failed
            else "unreachable: "
            + ", ".join(f"{n} residual {result.residuals[n] * 1e3:.3f} mm" for n in failed)
            + f" (tolerance {self._ik_options.tolerance * 1e3:.3f} mm)"
        )
        return response

    # ---------------------------------------------------------------------------- topics

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            q = joint_positions(msg)
            if self.config.check_limits:  # a joint resting on its end stop reads a hair beyond it
                q = clamp_measured(self.hand, q, math.radians(self.config.measured_limit_margin_deg))
            poses = forward_kinematics(self.hand, q, check_limits=self.config.check_limits)
            frames = link_frames(self.hand, q, check_limits=False)
        except (HiroError, ValueError) as err:
            self.bad_joint_states += 1
            self._count_rejected("joint_states", err)
            self.get_logger().warning(
                f"dropping joint state ({self.bad_joint_states} so far): {err}", throttle_duration_sec=5.0
            )
            return
        array = PoseArray()
        array.header.stamp = msg.header.stamp
        array.header.frame_id = topics.PALM_FRAME
        array.poses = poses_to_msgs(poses.positions, poses.rotations)
        self._poses_pub.publish(array)
        self._markers_pub.publish(self._markers(msg, poses.positions, frames))
        self.served["joint_states"] += 1

    # ----------------------------------------------------------------------- diagnostics

    def _refuse(self, what: str, err: Exception, response: Any) -> Any:
        """A refused ``what`` ("fk" / "ik") request: counted, logged (throttled per service:
        each has its own child logger), answered with ``success`` false and the reason."""
        self._count_rejected(what, err)
        self._service_loggers[what].warning(f"refused: {err}", throttle_duration_sec=5.0)
        response.success = False
        response.message = str(err)
        return response

    def _count_rejected(self, what: str, err: Exception) -> None:
        self.rejected[f"{what}_{type(err).__name__}"] += 1

    def diagnostic_values(self) -> dict[str, object]:
        """The counters ``/diagnostics`` reports (totals first, then refusals by reason)."""
        total = {w: sum(n for k, n in self.rejected.items() if k.startswith(f"{w}_")) for w in ("fk", "ik")}
        values: dict[str, object] = {
            "joint_states_used": self.served["joint_states"],
            "joint_states_dropped": self.bad_joint_states,
            "fk_answered": self.served["fk"],
            "fk_rejected": total["fk"],
            "ik_answered": self.served["ik"],
            "ik_unreached": self.served["ik_unreached"],
            "ik_rejected": total["ik"],
        }
        for key, n in sorted(self.rejected.items()):
            values[f"rejected_{key}"] = n
        return values

    def _publish_diagnostics(self) -> None:
        refused = sum(self.rejected.values())
        level = DiagnosticStatus.WARN if refused else DiagnosticStatus.OK
        message = f"{refused} inputs refused" if refused else "serving"
        self._diag_pub.publish(
            diagnostic_array(
                f"{self.get_name()}: kinematics",
                level,
                message,
                self.diagnostic_values(),
                self.get_clock().now().to_msg(),
            )
        )

    def _markers(self, msg: JointState, positions: np.ndarray, frames: dict[str, np.ndarray]) -> MarkerArray:
        out = MarkerArray()
        r = self.config.marker_radius
        for i, name in enumerate(FINGER_NAMES):
            tip = Marker()
            tip.header.stamp = msg.header.stamp
            tip.header.frame_id = topics.PALM_FRAME
            tip.ns, tip.id, tip.type, tip.action = "fingertips", i, Marker.SPHERE, Marker.ADD
            tip.pose.position.x, tip.pose.position.y, tip.pose.position.z = positions[i].tolist()
            tip.pose.orientation.w = 1.0
            tip.scale.x = tip.scale.y = tip.scale.z = 2.0 * r
            tip.color.r, tip.color.g, tip.color.b, tip.color.a = 1.0, 0.4, 0.1, 1.0
            chain = Marker()
            chain.header = tip.header
            chain.ns, chain.id, chain.type, chain.action = "fingers", i, Marker.LINE_STRIP, Marker.ADD
            chain.pose.orientation.w = 1.0
            chain.scale.x = 0.3 * r
            chain.color.r, chain.color.g, chain.color.b, chain.color.a = 0.8, 0.8, 0.8, 1.0
            chain.points = [Point(x=p[0], y=p[1], z=p[2]) for p in frames[name][:, :3, 3].tolist()]
            out.markers.extend([tip, chain])
        return out


def ik_targets(
    finger_names: Sequence[str], targets: Sequence[Point], frame_id: str
) -> dict[str, tuple[float, float, float]]:
    """Validate an IK request's lists; raise TargetError naming the problem."""
    if frame_id not in ("", topics.PALM_FRAME):
        raise TargetError(f"targets must be in the palm frame {topics.PALM_FRAME!r} (or ''), got {frame_id!r}")
    names = list(finger_names)
    if not names and not targets:  # the seed (or home) back as "success" would answer nothing asked
        raise TargetError("no finger targets given")
    if len(names) != len(targets):
        raise TargetError(f"{len(names)} finger names for {len(targets)} targets")
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise TargetError(f"duplicated fingers {duplicated}")
    unknown = [n for n in names if n not in FINGER_NAMES]
    if unknown:
        raise TargetError(f"unknown fingers {unknown}; expected names from {FINGER_NAMES}")
    return {n: (float(p.x), float(p.y), float(p.z)) for n, p in zip(names, targets, strict=True)}


def main(args: Sequence[str] | None = None) -> int:
    return run_node(FkServer, args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
