"""The recorder node's parameters and the ROS types of the HIRO topics it records (pure)."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from hiro_msgs_py import topics as T
from hiro_teach.episode_writer import STORAGES
from hiro_teach.errors import RecorderError

KNOWN_TYPES: dict[str, str] = {
    T.JOINT_STATES: "sensor_msgs/msg/JointState",
    T.CAMERA_IMAGE: "sensor_msgs/msg/Image",
    T.CAMERA_INFO: "sensor_msgs/msg/CameraInfo",
    T.JOINT_COMMAND: "sensor_msgs/msg/JointState",
    T.JOINT_STEP: "hiro_interfaces/msg/JointStep",
    T.RAIL_STATE: "sensor_msgs/msg/JointState",
    T.RAIL_COMMAND: "std_msgs/msg/Float64",
    T.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    T.PWM_COMMAND: "std_msgs/msg/Float64MultiArray",
    T.WEARER_TARGETS: "sensor_msgs/msg/JointState",
    T.TASK_OBJECT_POSE: "geometry_msgs/msg/PoseStamped",
}
"""ROS types of the HIRO topics (the recorder needs no graph lookup for these)."""

DEFAULT_TOPICS: tuple[str, ...] = (
    T.JOINT_STATES,
    T.CAMERA_IMAGE,
    T.CAMERA_INFO,
    T.JOINT_COMMAND,
    T.JOINT_STEP,
    T.RAIL_STATE,
    T.DIAGNOSTICS,
)


def parse_topic_entry(entry: str) -> tuple[str, str | None]:
    """``"name"`` or ``"name=pkg/msg/Type"`` -> (name, type or the known type or None)."""
    name, _, msgtype = entry.partition("=")
    name, msgtype = name.strip(), msgtype.strip()
    if not name:
        raise ValueError(f"empty topic name in topics entry {entry!r}")
    if msgtype and msgtype.count("/") != 2:
        raise ValueError(f"topic type must look like 'pkg/msg/Type' in {entry!r}")
    return name, msgtype or KNOWN_TYPES.get(name)


@dataclass(frozen=True)
class RecorderConfig:
    """The recorder node's parameters (defaults in ``share/hiro_teach/config/recorder.yaml``).

    output_dir: parent of session folders ("~" expanded).  session_name: "" = local time
    ``YYYYmmdd_HHMMSS``; an existing session is continued (new episodes numbered after the
    last one, nothing overwritten).  topics: entries ``name`` or ``name=pkg/msg/Type``.
    storage: "mcap" or "sqlite3".  queue_size: messages buffered for the writer thread.
    flush_period_s: the most a SIGKILL loses (s).  fsync: also survive power loss.
    calibration_file: the driver's calibration YAML copied into each bag ("" = none).
    default_task/default_operator: used when a StartEpisode request leaves them empty.
    diagnostics_rate_hz: how often the node publishes its ``/diagnostics`` (Hz, 0.1-10).
    """

    output_dir: str = "~/hiro_demos"
    session_name: str = ""
    topics: list[str] = field(default_factory=lambda: list(DEFAULT_TOPICS))
    storage: str = "mcap"
    queue_size: int = 2000
    flush_period_s: float = 0.5
    fsync: bool = True
    calibration_file: str = ""
    default_task: str = ""
    default_operator: str = ""
    diagnostics_rate_hz: float = 1.0

    def __post_init__(self) -> None:
        if not self.output_dir:
            raise ValueError("output_dir must not be empty")
        if "/" in self.session_name or self.session_name in (".", ".."):
            raise ValueError(f"session_name must be a plain folder name, got {self.session_name!r}")
        if self.storage not in STORAGES:
            raise ValueError(f"storage must be one of {STORAGES}, got {self.storage!r}")
        if self.queue_size < 10:
            raise ValueError(f"queue_size must be >= 10, got {self.queue_size}")
        if not 0.05 <= self.flush_period_s <= 1.0:
            raise ValueError(f"flush_period_s must be in [0.05, 1.0] s, got {self.flush_period_s}")
        if not 0.1 <= self.diagnostics_rate_hz <= 10.0:
            raise ValueError(f"diagnostics_rate_hz must be in [0.1, 10] Hz, got {self.diagnostics_rate_hz}")
        if not self.topics:
            raise ValueError("topics must name at least one topic")
        for entry in self.topics:
            parse_topic_entry(entry)
        if self.calibration_file and not Path(self.calibration_file).expanduser().is_file():
            raise ValueError(f"calibration_file {self.calibration_file!r} does not exist")

    def session_dir(self) -> Path:
        name = self.session_name or datetime.now().strftime("%Y%m%d_%H%M%S")
        return Path(self.output_dir).expanduser() / name


MAX_NAME_CHARS = 200
"""Longest ``task`` / ``operator`` a start_episode request may carry."""
MAX_NOTES_CHARS = 65536
"""Longest ``notes`` a start/stop request may carry."""


def check_episode_text(*, task: str = "", operator: str = "", notes: str = "") -> None:
    """RecorderError naming the field when an episode's text cannot be metadata: ``task`` and
    ``operator`` one line of printable text up to MAX_NAME_CHARS, ``notes`` up to
    MAX_NOTES_CHARS with no control character but newline and tab."""
    for field_name, text, limit, allowed in (
        ("task", task, MAX_NAME_CHARS, ""),
        ("operator", operator, MAX_NAME_CHARS, ""),
        ("notes", notes, MAX_NOTES_CHARS, "\n\t"),
    ):
        if len(text) > limit:
            raise RecorderError(f"{field_name} has {len(text)} characters (at most {limit})")
        bad = sorted({c for c in text if (ord(c) < 32 or 0x7F <= ord(c) < 0xA0) and c not in allowed})
        if bad:
            raise RecorderError(f"{field_name} contains control characters {[hex(ord(c)) for c in bad]}")
