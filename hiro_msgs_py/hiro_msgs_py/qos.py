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


STATE_QOS: Final = QosSpec(depth=400, reliability="reliable", durability="volatile")
"""joint_states, rail/state, fingertip_poses: reliable so recorders lose nothing.

A reliable KEEP_LAST publisher keeps only ``depth`` samples for a subscriber that has not
acknowledged them: a subscriber descheduled longer than depth / rate loses the overwritten ones
(Fast DDS reports them as ``message_lost``).  Measured with ``bench/bench_teach.py --stall``
(recorder SIGSTOPped 0.6 s every 3 s, 200 Hz joint_states): depth 100 (0.5 s) lost 240 and 187
of 6000, depth 400 lost 0 (also with 1.5 s stalls); depth 10 lost 0.2 % in a loaded 10-minute
recording.  Depth 400 = 2 s at the driver's 200 Hz (~0.3 MB of history per publisher).
A subscriber that only wants the latest state should ask for a shallow depth of its own."""

COMMAND_QOS: Final = QosSpec(depth=400, reliability="reliable", durability="volatile")
"""joint_command, joint_step, pwm_command, rail/command: as STATE_QOS (4 s of the 100 Hz
joint_command).  Depth 200 (2 s) still lost 4 of 3000 with 0.6 s stalls, depth 400 none with
1.5 s stalls; likely a sample missed during the stall is resent only after a later heartbeat,
so the history must outlast the stall plus that delay."""

IMAGE_QOS: Final = QosSpec(depth=5, reliability="best_effort", durability="volatile")
"""camera/image_raw and camera/camera_info subscribers: sensor-data QoS (matches best-effort
cameras too; a subscriber never slows the camera).  A best-effort *publisher* loses frames for
any subscriber descheduled for more than ~0.1 s (Fast DDS's shared-memory segment holds about
three 160x320 frames): 57 of 901 frames with 0.3 s stalls every 3 s in ``bench_teach --stall``."""

CAMERA_PUBLISHER_QOS: Final = QosSpec(depth=60, reliability="reliable", durability="volatile")
"""What a HIRO camera publisher should offer: reliable, 2 s at 30 Hz (~9 MB of history), so a
recorder (which asks for reliable when every publisher offers it) gets frames back after a
stall: 0 of 901 lost with 0.6 s stalls every 3 s.  Best-effort IMAGE_QOS subscribers still
match a reliable publisher and see no difference."""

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
        reliability=(ReliabilityPolicy.RELIABLE if spec.reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT),
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local" else DurabilityPolicy.VOLATILE
        ),
    )
