"""QoS profiles of the HIRO topics, defined without rclpy.

Profiles are plain data so that pure code (the recorder's bag metadata, tests) can use them;
``to_rclpy`` turns one into an ``rclpy.qos.QoSProfile`` where a node needs it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Final, Literal

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile as data: history depth, reliability and durability."""

    depth: int
    reliability: Literal["reliable", "best_effort"]
    durability: Literal["volatile", "transient_local"]

    def __post_init__(self) -> None:
        if self.depth < 1:
            raise ValueError(f"QoS depth must be >= 1, got {self.depth}")


STATE_QOS: Final = QosSpec(depth=100, reliability="reliable", durability="volatile")
"""joint_states, rail/state, fingertip_poses: reliable so recorders lose nothing.  Depth 100
is 0.5 s at 200 Hz: a subscriber starved of CPU for that long (a loaded 2-core machine) still
gets every message; depth 10 lost 0.2 % in a 10-minute recording under load."""

COMMAND_QOS: Final = QosSpec(depth=100, reliability="reliable", durability="volatile")
"""joint_command, joint_step, pwm_command, rail/command."""

IMAGE_QOS: Final = QosSpec(depth=5, reliability="best_effort", durability="volatile")
"""camera/image_raw and camera/camera_info: sensor-data QoS (a subscriber never slows the camera)."""

RECORDER_IMAGE_QOS: Final = QosSpec(depth=30, reliability="reliable", durability="volatile")
"""What a recorder may ask of a reliable camera publisher to lose no frame; it is compatible
only with reliable publishers, so recorders fall back to IMAGE_QOS for best-effort ones."""

LATCHED_QOS: Final = QosSpec(depth=1, reliability="reliable", durability="transient_local")
"""Data that late joiners must still get (calibration, robot description)."""

DIAGNOSTICS_QOS: Final = QosSpec(depth=10, reliability="reliable", durability="volatile")


def to_rclpy(spec: QosSpec) -> QoSProfile:
    """Return the ``rclpy.qos.QoSProfile`` for ``spec`` (imports rclpy)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=(
            ReliabilityPolicy.RELIABLE
            if spec.reliability == "reliable"
            else ReliabilityPolicy.BEST_EFFORT
        ),
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL
            if spec.durability == "transient_local"
            else DurabilityPolicy.VOLATILE
        ),
    )
