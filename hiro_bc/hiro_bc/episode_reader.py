"""Read recorded episodes (rosbag2 directories written by hiro_teach) for the dataset (pure).

Layout (hiro_teach): ``<dir>/<session>/episode_0000/`` is one rosbag2 bag (MCAP or sqlite3)
with ``camera/image_raw`` (sensor_msgs/Image, rgb8, 160x320), ``joint_states``
(sensor_msgs/JointState, 15 joints) and bag custom_data ``hiro.task``, ``hiro.success``
("true"/"false"/"unknown"), ``hiro.episode_index``, ``hiro.operator``.  Topics may be stored
relative (``camera/image_raw``) or fully qualified (``/camera/image_raw``, what the recorder
writes); a namespaced hand's ``/left/camera/image_raw`` is found too.

Bags are opened through ``hiro_teach.bag_io`` (the recorder's own reader: typestore with
hiro_interfaces, killed-bag detection); its errors become ``EpisodeError``.  Times are integer
nanoseconds: the message header stamp, or the bag's receive time where the stamp is zero.

A bag recorded in the simulator also holds the simulator's own ``/diagnostics`` (hardware id
``mujoco``, key ``task``): ``check_task`` refuses an episode whose ``hiro.task`` says otherwise
(a renamed or edited bag would teach the policy one task's motions under another's name).
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hiro_bc.errors import EpisodeError
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py import image_codec, topics
from hiro_msgs_py.errors import HiroError
from hiro_teach import bag_io
from hiro_teach.errors import BagError, NeedsRecoveryError


@dataclass(frozen=True)
class EpisodeInfo:
    """Where an episode lies and what its bag's custom_data says about it."""

    path: Path
    key: str  # "<session>/<episode>", stable across machines; used to record splits
    task: str
    success: str  # "true" | "false" | "unknown"
    episode_index: int
    operator: str
    custom_data: dict[str, str] = field(default_factory=dict)


def is_episode_dir(path: Path) -> bool:
    return (path / "metadata.yaml").is_file()


def find_episodes(roots: list[Path] | tuple[Path, ...]) -> list[Path]:
    """Every finalised bag directory under ``roots`` (an episode, a session, or a folder of
    sessions), sorted.  A killed, unrecovered bag raises EpisodeError naming ``recover``."""
    found: set[Path] = set()
    for root in roots:
        root = Path(root)
        if not root.exists():
            raise EpisodeError(f"{root}: no such file or directory")
        candidates = [root] if root.is_dir() else []
        candidates += [p for p in root.rglob("*") if p.is_dir()] if root.is_dir() else []
        for path in candidates:
            if is_episode_dir(path):
                found.add(path.resolve())
            elif bag_io.needs_recovery(path):
                raise EpisodeError(
                    f"{path}: not finalised (recorder killed?): run `ros2 run hiro_teach recover {path}` first"
                )
    return sorted(found)


def read_episode_info(path: Path) -> EpisodeInfo:
    """Read the bag's ``metadata.yaml`` custom_data (without opening its storage)."""
    path = Path(path)
    try:
        custom = bag_io.read_custom_data(path)
        meta = bag_io.EpisodeMetadata.from_custom_data(custom)
    except (BagError, ValueError) as err:
        raise EpisodeError(f"{path}: not a readable rosbag2 bag ({err})") from err
    success = custom.get("hiro.success", "unknown").lower()
    if success not in bag_io.SUCCESS_VALUES:
        raise EpisodeError(f"{path}: hiro.success must be one of {bag_io.SUCCESS_VALUES}, got {success!r}")
    return EpisodeInfo(
        path=path,
        key=f"{path.parent.name}/{path.name}",
        task=meta.task,
        success=success,
        episode_index=meta.episode_index,
        operator=meta.operator,
        custom_data=custom,
    )


@contextmanager
def _open(path: Path) -> Iterator[bag_io.Episode]:
    try:
        episode = bag_io.open_episode(path)
    except NeedsRecoveryError as err:
        raise EpisodeError(str(err)) from err
    except BagError as err:  # its message names the bag and the problem
        raise EpisodeError(str(err)) from err
    try:
        yield episode
    except BagError as err:
        raise EpisodeError(str(err)) from err
    finally:
        episode.close()


def _require_topic(episode: bag_io.Episode, topic: str, path: Path) -> str:
    resolved = episode.resolve_topic(topic)
    if resolved is None:
        raise EpisodeError(f"{path}: no topic {topic!r} in bag (topics: {sorted(episode.topics)})")
    return resolved


def _stamp_ns(msg: object, log_ns: int) -> int:
    stamp = msg.header.stamp  # type: ignore[attr-defined]
    ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return ns if ns > 0 else int(log_ns)


JOINT_LIMIT_TOLERANCE_RAD = 0.1
"""How far beyond the hand's joint limits (``hiro_kinematics`` hand description) a recorded
reading may lie and still be used (5.7 deg): a finger pushed against its stop goes past the
nominal limit (the simulator's limits are soft: the wearer's demonstrations reach 4.1 deg past
them) and a potentiometer reads past it by its calibration error.  Further out, a row is a
wrong message, not a pose (docs/design.md, "Out-of-limit joint states")."""


@functools.cache
def _hand_limits() -> tuple[np.ndarray, np.ndarray]:
    hand = load_hand_model(None)
    return hand.lower_limits, hand.upper_limits


def usable_rows(position: np.ndarray, limits: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """``(M,)`` bool: the rows of ``position`` ``(M, 15)`` that are finite and within the joint
    ``limits`` (lower, upper; default: the hand description's) by ``JOINT_LIMIT_TOLERANCE_RAD``."""
    lo, hi = _hand_limits() if limits is None else limits
    with np.errstate(invalid="ignore"):
        inside = (position >= lo - JOINT_LIMIT_TOLERANCE_RAD) & (position <= hi + JOINT_LIMIT_TOLERANCE_RAD)
    return np.asarray(inside.all(axis=1), dtype=bool)  # NaN compares False: non-finite rows fail


def read_joint_states(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(stamps_ns (M,) int64, positions (M, 15) float64 radians)``, sorted by time.

    Messages that do not name all 15 joints, carry non-finite positions or lie beyond the
    joint limits (``usable_rows``) are skipped.
    """
    with _open(path) as episode:
        topic = _require_topic(episode, topics.JOINT_STATES, path)
        traj = episode.joint_trajectory(topic)
    stamps = np.where(traj.stamp_ns > 0, traj.stamp_ns, traj.log_time_ns)
    keep = usable_rows(traj.position)
    if not keep.any():
        raise EpisodeError(f"{path}: no complete joint_states message")
    stamps, position = stamps[keep], traj.position[keep]
    order = np.argsort(stamps, kind="stable")
    return stamps[order].astype(np.int64), position[order]


def iter_images(path: Path) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(stamp_ns, rgb (H, W, 3) uint8)`` of every camera image, in bag order.

    bgr8 is converted to RGB and mono8 repeated to three channels; other encodings raise.
    """
    with _open(path) as episode:
        topic = _require_topic(episode, topics.CAMERA_IMAGE, path)
        for m in episode.messages([topic]):
            msg = m.msg
            try:
                img = image_codec.decode(
                    np.asarray(msg.data, dtype=np.uint8), int(msg.height), int(msg.width), msg.encoding, int(msg.step)
                )
            except HiroError as err:
                raise EpisodeError(f"{path}: bad camera image at {m.log_time_ns} ns: {err}") from err
            if msg.encoding == "bgr8":
                img = img[:, :, ::-1]
            elif msg.encoding == "mono8":
                img = np.repeat(img[:, :, None], 3, axis=2)
            yield _stamp_ns(msg, m.log_time_ns), np.ascontiguousarray(img)


SIM_HARDWARE_ID = "mujoco"
"""``hardware_id`` of the simulator's ``/diagnostics`` status (``hiro_sim.sim_node``)."""


def recorded_task(path: Path) -> str | None:
    """The task the simulator reported in the bag's last ``/diagnostics`` status of its own;
    None for a bag without them (the real hand's driver does not know the task)."""
    task = None
    with _open(path) as episode:
        topic = episode.resolve_topic(topics.DIAGNOSTICS)
        if topic is None:
            return None
        for m in episode.messages([topic]):
            for status in m.msg.status:
                if status.hardware_id == SIM_HARDWARE_ID:
                    task = next((kv.value for kv in status.values if kv.key == "task"), task)
    return task


def check_task(info: EpisodeInfo) -> None:
    """EpisodeError when the simulator's recorded task is not the bag's ``hiro.task``."""
    task = recorded_task(info.path)
    if task is not None and task != info.task:
        raise EpisodeError(
            f"{info.path}: metadata says task {info.task!r} but the simulator "
            f"recorded in it ran {task!r}; refusing the episode"
        )


def count_images(path: Path) -> int:
    """Number of camera messages in the bag (from its index, without decoding)."""
    with _open(path) as episode:
        return episode.topics[_require_topic(episode, topics.CAMERA_IMAGE, path)].count


def camera_frames_info(path: Path, limit: int | None = None) -> tuple[np.ndarray, tuple[int, int], int]:
    """``(stamps_ns (F,) int64 in bag order, (height, width) of the first image, number of
    camera messages)`` with the stamp rule of ``iter_images``, without decoding the pixels;
    ``limit`` stops after that many stamps."""
    with _open(path) as episode:
        topic = _require_topic(episode, topics.CAMERA_IMAGE, path)
        count = episode.topics[topic].count
        stamps: list[int] = []
        size = (0, 0)
        for m in episode.messages([topic]):
            if not stamps:
                size = (int(m.msg.height), int(m.msg.width))
            stamps.append(_stamp_ns(m.msg, m.log_time_ns))
            if limit is not None and len(stamps) >= limit:
                break
    if not stamps:
        raise EpisodeError(f"{path}: no camera image in bag")
    return np.asarray(stamps, dtype=np.int64), size, count


def stream_times(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(camera stamps, camera receive times, joint_states stamps, joint_states receive
    times)``, each ``(N,)`` int64 ns in bag order (stamps 0 where a message had none), for
    ``episode_quality.check``."""
    with _open(path) as episode:
        cam = _require_topic(episode, topics.CAMERA_IMAGE, path)
        joints = _require_topic(episode, topics.JOINT_STATES, path)
        traj = episode.joint_trajectory(joints)
        return episode.header_stamps(cam), episode.log_times(cam), traj.stamp_ns, traj.log_time_ns
