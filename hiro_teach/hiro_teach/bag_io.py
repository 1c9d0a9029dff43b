"""Reading HIRO episodes: open a bag, iterate typed messages per topic, read its metadata.

Pure module (no rclpy): ``hiro_bc`` and the bag tools read episodes through it.

Session layout (written by the recorder)::

    <output_dir>/<session_name>/
        session.yaml              # session-level summary (optional for readers)
        episode_0000/             # one rosbag2 bag per episode
            metadata.yaml         # rosbag2 metadata; custom_data holds the hiro.* keys
            episode_0000.mcap     # or episode_0000.db3 (sqlite3 storage)
        episode_0001/ ...

A bag whose recorder was killed has no ``metadata.yaml`` but a ``hiro_recording.yaml``
sidecar: opening it raises :class:`NeedsRecoveryError`; ``recover`` (see
:mod:`hiro_teach.recovery`) makes it readable again and keeps the killed file next to it.

Typical use::

    from hiro_teach import bag_io
    for path in bag_io.list_episodes(session_dir):
        with bag_io.open_episode(path) as ep:
            print(ep.metadata.task, ep.metadata.success, ep.duration_s)
            traj = ep.joint_trajectory()          # JointTrajectory, (N, 15) radians
            for m in ep.messages(["camera/image_raw"]):
                m.msg.data                         # rosbags-typed message, numpy arrays
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hiro_msgs_py import topics as hiro_topics
from hiro_msgs_py.errors import HiroError
from hiro_msgs_py.joint_order import to_canonical
from hiro_msgs_py.joints import NUM_JOINTS
from hiro_teach.errors import BagError, NeedsRecoveryError

EPISODE_DIR_RE = re.compile(r"^episode_(\d{4,})$")
"""Episode bag directories: ``episode_0000``, ``episode_0001``, ..."""

SIDECAR_NAME = "hiro_recording.yaml"
"""Written into a bag directory when recording starts, removed when the bag is finalised."""

KILLED_SUFFIX = ".killed"
"""``recover`` keeps the original, unfinalised storage file under this suffix."""

STORAGE_SUFFIXES = {".mcap": "mcap", ".db3": "sqlite3"}

META_PREFIX = "hiro."
SUCCESS_VALUES = ("true", "false", "unknown")


def episode_dir_name(index: int) -> str:
    """``episode_0007`` for index 7."""
    if index < 0:
        raise ValueError(f"episode index must be >= 0, got {index}")
    return f"episode_{index:04d}"


# --------------------------------------------------------------------------------------------
# Typestore: Jazzy's standard messages plus hiro_interfaces from its installed .msg files.


def hiro_interfaces_msg_dir() -> Path | None:
    """``share/hiro_interfaces/msg`` of the installed package, or None when not found."""
    try:
        from ament_index_python.packages import get_package_share_directory

        path = Path(get_package_share_directory("hiro_interfaces")) / "msg"
        if path.is_dir():
            return path
    except (ImportError, LookupError, ValueError):
        pass
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        path = Path(prefix) / "share" / "hiro_interfaces" / "msg"
        if prefix and path.is_dir():
            return path
    return None


@lru_cache(maxsize=1)
def make_typestore() -> Any:
    """A rosbags ``Typestore`` for ROS 2 Jazzy with ``hiro_interfaces/msg/*`` registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    msg_dir = hiro_interfaces_msg_dir()
    if msg_dir is not None:
        types: dict[str, Any] = {}
        for msg_file in sorted(msg_dir.glob("*.msg")):
            types.update(get_types_from_msg(msg_file.read_text(), f"hiro_interfaces/msg/{msg_file.stem}"))
        store.register(types)
    return store


# --------------------------------------------------------------------------------------------
# Episode metadata (the bag's custom_data, keys prefixed "hiro.").


@dataclass(frozen=True)
class EpisodeMetadata:
    """What the recorder stores in a bag's ``custom_data`` (all values strings on disk).

    ``success`` is "true", "false" or "unknown" (not labelled, e.g. a recovered bag).
    ``calibration`` is the driver's calibration as YAML text ("" when none was available).
    ``extra`` holds any other ``hiro.*`` keys (e.g. ``hiro.recovered``).
    """

    task: str = ""
    operator: str = ""
    episode_index: int = 0
    success: str = "unknown"
    notes: str = ""
    calibration: str = ""
    software_version: str = ""
    extra: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.success not in SUCCESS_VALUES:
            raise ValueError(f"success must be one of {SUCCESS_VALUES}, got {self.success!r}")
        if self.episode_index < 0:
            raise ValueError(f"episode_index must be >= 0, got {self.episode_index}")

    _KEYS = ("task", "operator", "episode_index", "success", "notes", "calibration", "software_version")

    def to_custom_data(self) -> dict[str, str]:
        """The ``hiro.*`` string -> string mapping written into the bag."""
        data = {f"{META_PREFIX}{key}": str(getattr(self, key)) for key in self._KEYS}
        data.update({k if k.startswith(META_PREFIX) else f"{META_PREFIX}{k}": v for k, v in self.extra.items()})
        return data

    @classmethod
    def from_custom_data(cls, data: dict[str, str] | None) -> EpisodeMetadata:
        """Parse ``custom_data``; unknown or missing keys fall back to defaults."""
        data = dict(data or {})
        values: dict[str, Any] = {}
        for key in cls._KEYS:
            if f"{META_PREFIX}{key}" in data:
                values[key] = str(data.pop(f"{META_PREFIX}{key}"))
        if "episode_index" in values:
            try:
                values["episode_index"] = int(values["episode_index"])
            except ValueError:
                values["episode_index"] = 0
        if values.get("success") not in (None, *SUCCESS_VALUES):
            values["success"] = "unknown"
        extra = {k: str(v) for k, v in data.items() if k.startswith(META_PREFIX)}
        return cls(**values, extra=extra)


def read_custom_data(bag_dir: Path | str) -> dict[str, str]:
    """The ``custom_data`` of a finalised bag (from ``metadata.yaml``), ``{}`` when it has none.

    Raises BagError when ``metadata.yaml`` is missing or not rosbag2 metadata.
    """
    bag_dir = Path(bag_dir)
    meta = bag_dir / "metadata.yaml"
    if not meta.is_file():
        _raise_missing_metadata(bag_dir)
    info = _load_yaml(meta).get("rosbag2_bagfile_information")
    if not isinstance(info, dict):
        raise BagError(meta, "not rosbag2 metadata (no 'rosbag2_bagfile_information' mapping)")
    custom = info.get("custom_data") or {}
    if not isinstance(custom, dict):
        raise BagError(meta, f"custom_data is not a mapping: {custom!r}")
    return {str(k): str(v) for k, v in custom.items()}


def read_sidecar(bag_dir: Path | str) -> dict[str, Any]:
    """The recorder's ``hiro_recording.yaml`` of an unfinalised bag (storage, custom_data)."""
    return _load_yaml(Path(bag_dir) / SIDECAR_NAME)


def _load_yaml(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise BagError(path, "file does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        raise BagError(path, f"cannot read: {err}") from None
    except yaml.YAMLError as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else "invalid YAML"
        raise BagError(path, f"invalid YAML ({first})") from None
    if not isinstance(data, dict):
        raise BagError(path, "not a YAML mapping")
    return data


def storage_files(bag_dir: Path) -> list[Path]:
    """The bag's storage files (``*.mcap``, ``*.db3``), killed originals excluded."""
    return sorted(p for p in bag_dir.iterdir() if p.suffix in STORAGE_SUFFIXES and p.is_file())


def needs_recovery(bag_dir: Path | str) -> bool:
    """True for a bag directory left unfinalised by a killed recorder."""
    bag_dir = Path(bag_dir)
    return bag_dir.is_dir() and not (bag_dir / "metadata.yaml").is_file() and bool(storage_files(bag_dir))


def _raise_missing_metadata(bag_dir: Path) -> None:
    if needs_recovery(bag_dir):
        raise NeedsRecoveryError(
            bag_dir, f"not finalised (recorder killed?), no metadata.yaml: run `ros2 run hiro_teach recover {bag_dir}`"
        )
    raise BagError(bag_dir / "metadata.yaml", "missing: not a rosbag2 bag directory")


def list_episodes(session_dir: Path | str) -> list[Path]:
    """The episode bag directories of a session folder, in index order.

    Raises BagError when ``session_dir`` is not a directory.
    """
    session_dir = Path(session_dir)
    if not session_dir.is_dir():
        raise BagError(session_dir, "not a session folder (not a directory)")
    found = [(int(m.group(1)), p) for p in session_dir.iterdir() if p.is_dir() and (m := EPISODE_DIR_RE.match(p.name))]
    return [p for _, p in sorted(found)]


# --------------------------------------------------------------------------------------------
# Episodes.


@dataclass(frozen=True)
class TopicInfo:
    """One recorded topic: name, type, message count and the publishers' offered QoS."""

    name: str
    msgtype: str
    count: int
    offered_qos: tuple[Any, ...]  # rosbags.interfaces.Qos


@dataclass(frozen=True)
class BagMessage:
    """One recorded message.

    ``log_time_ns``: the recorder's receive time (the bag timestamp), ns since the epoch.
    ``raw``: the CDR bytes.  ``msg``: the rosbags-typed message (None when iterated raw);
    ``msg.header.stamp`` is the publisher's stamp, untouched.
    """

    topic: str
    msgtype: str
    log_time_ns: int
    raw: bytes
    msg: Any = None


@dataclass(frozen=True)
class JointTrajectory:
    """The joint states of one topic in canonical joint order.

    ``log_time_ns``: ``(N,)`` int64, receive times.  ``stamp_ns``: ``(N,)`` int64, header stamps.
    ``position``: ``(N, 15)`` float64, radians (NaN for joints a message did not name).
    ``velocity``/``effort``: ``(N, 15)`` float64 or None when no message carried them.
    ``malformed``: messages whose names or field lengths were unusable (unknown, duplicated,
    a length that does not match the names); each is an all-NaN row, so every reader that
    keeps complete rows (replay, training) drops it, and the rest of the episode stays usable.
    """

    log_time_ns: np.ndarray
    stamp_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray | None
    effort: np.ndarray | None
    malformed: int = 0

    def __len__(self) -> int:
        return int(self.log_time_ns.shape[0])


class Episode:
    """An opened episode bag; use as a context manager or call ``close()``."""

    def __init__(self, path: Path) -> None:
        from rosbags.rosbag2 import Reader

        self.path = path
        self._store = make_typestore()
        custom = read_custom_data(path)
        self.custom_data: dict[str, str] = custom
        try:
            self.metadata = EpisodeMetadata.from_custom_data(custom)
        except ValueError as err:
            raise BagError(path / "metadata.yaml", f"bad hiro metadata: {err}") from None
        try:
            self._reader = Reader(path)
            self._reader.open()
        except Exception as err:  # rosbags raises many kinds on corrupt storage files
            raise BagError(path, f"cannot open bag: {_one_line(err)}") from None
        conns = self._reader.connections
        self._connections = conns
        self.storage = next((STORAGE_SUFFIXES.get(p.suffix, "?") for p in storage_files(path)), "?")
        self.topics: dict[str, TopicInfo] = {}
        for conn in conns:
            prev = self.topics.get(conn.topic)
            qos = tuple(getattr(conn.ext, "offered_qos_profiles", ()) or ())
            self.topics[conn.topic] = TopicInfo(
                conn.topic,
                conn.msgtype,
                conn.msgcount + (prev.count if prev else 0),
                qos or (prev.offered_qos if prev else ()),
            )

    # -- summary ----------------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        return int(self._reader.message_count)

    @property
    def start_ns(self) -> int:
        return int(self._reader.start_time) if self.message_count else 0

    @property
    def end_ns(self) -> int:
        """Receive time of the last message (ns); rosbags' end_time is exclusive (+1 ns)."""
        return int(self._reader.end_time) - 1 if self.message_count else 0

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9 if self.message_count else 0.0

    @property
    def recovered(self) -> bool:
        return self.custom_data.get(f"{META_PREFIX}recovered", "") == "true"

    # -- messages ---------------------------------------------------------------------------
    def resolve_topic(self, name: str) -> str | None:
        """The recorded topic ``name`` means: exact, else ``/name``, else the unique recorded
        topic ending in ``/name`` (a namespaced hand); None when absent.

        The recorder stores fully qualified names (``/joint_states``); readers may use the
        relative names of ``hiro_msgs_py.topics``.
        """
        if name in self.topics:
            return name
        if "/" + name.lstrip("/") in self.topics:
            return "/" + name.lstrip("/")
        matches = [t for t in self.topics if t.endswith("/" + name.lstrip("/"))]
        return matches[0] if len(matches) == 1 else None

    def topic_info(self, name: str) -> TopicInfo | None:
        """The :class:`TopicInfo` of ``name`` (resolved like :meth:`resolve_topic`)."""
        resolved = self.resolve_topic(name)
        return self.topics[resolved] if resolved else None

    def messages(self, topics: Iterable[str] | None = None, *, raw: bool = False) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all when None) in receive-time order.

        Unknown topics are simply absent.  ``raw=True`` skips deserialisation.
        Raises BagError on a corrupt storage file or a message type it cannot decode.
        """
        wanted = None if topics is None else {self.resolve_topic(t) for t in topics} - {None}
        conns = [c for c in self._connections if wanted is None or c.topic in wanted]
        if not conns:
            return
        for conn in conns:
            if not raw and conn.msgtype not in self._store.fielddefs:
                raise BagError(self.path, f"unknown message type {conn.msgtype!r} on topic {conn.topic!r}")
        try:
            for conn, timestamp, data in self._reader.messages(connections=conns):
                msg = None if raw else self._store.deserialize_cdr(data, conn.msgtype)
                yield BagMessage(conn.topic, conn.msgtype, int(timestamp), bytes(data), msg)
        except BagError:
            raise
        except Exception as err:
            raise BagError(self.path, f"cannot read messages: {_one_line(err)}") from None

    def log_times(self, topic: str) -> np.ndarray:
        """``(N,)`` int64 receive times (ns) of ``topic``'s messages."""
        return np.fromiter((m.log_time_ns for m in self.messages([topic], raw=True)), dtype=np.int64)

    def header_stamps(self, topic: str) -> np.ndarray:
        """``(N,)`` int64 header stamps (ns) of a topic whose messages have a header."""
        out = []
        for m in self.messages([topic]):
            stamp = m.msg.header.stamp
            out.append(int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec))
        return np.asarray(out, dtype=np.int64)

    def joint_trajectory(self, topic: str = hiro_topics.JOINT_STATES) -> JointTrajectory:
        """The ``sensor_msgs/JointState`` messages of ``topic`` as canonical-order arrays.

        Raises BagError when the topic is absent; a malformed message is an all-NaN row
        (counted in ``malformed``), not an error of the whole episode.
        """
        if self.resolve_topic(topic) is None:
            raise BagError(self.path, f"no topic {topic!r} (has {sorted(self.topics)})")
        log_t, stamps, pos, vel, eff = [], [], [], [], []
        any_vel = any_eff = False
        nan = np.full(NUM_JOINTS, np.nan)
        malformed = 0
        for m in self.messages([topic]):
            msg = m.msg
            names = list(msg.name)
            try:
                p, _ = to_canonical(names, msg.position, allow_subset=True)
                v = (
                    to_canonical(names, msg.velocity, allow_subset=True, field="velocity")[0]
                    if len(msg.velocity)
                    else nan
                )
                e = to_canonical(names, msg.effort, allow_subset=True, field="effort")[0] if len(msg.effort) else nan
            except HiroError:
                malformed += 1
                p = v = e = nan
            any_vel |= bool(len(msg.velocity))
            any_eff |= bool(len(msg.effort))
            log_t.append(m.log_time_ns)
            stamps.append(int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec))
            pos.append(p)
            vel.append(v)
            eff.append(e)
        empty = np.zeros((0, NUM_JOINTS))
        return JointTrajectory(
            np.asarray(log_t, dtype=np.int64),
            np.asarray(stamps, dtype=np.int64),
            np.asarray(pos).reshape(-1, NUM_JOINTS) if pos else empty,
            np.asarray(vel) if any_vel else None,
            np.asarray(eff) if any_eff else None,
            malformed,
        )

    # -- lifetime ---------------------------------------------------------------------------
    def close(self) -> None:
        self._reader.close()

    def __enter__(self) -> Episode:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_episode(path: Path | str) -> Episode:
    """Open an episode bag directory (or the bag's storage file).

    Raises NeedsRecoveryError for a killed, unfinalised bag and BagError (one line naming the
    file) for anything else that is not a readable rosbag2 bag.
    """
    path = Path(path)
    if path.is_file() and path.suffix in STORAGE_SUFFIXES:
        path = path.parent
    if not path.exists():
        raise BagError(path, "does not exist")
    if not path.is_dir():
        raise BagError(path, "not a bag directory")
    return Episode(path)


def _one_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0]}" if text else type(err).__name__


def episode_paths(session_or_bags: Sequence[Path | str]) -> list[Path]:
    """Expand arguments that are session folders or episode bags into episode bag paths."""
    out: list[Path] = []
    for item in session_or_bags:
        path = Path(item)
        if (
            path.is_dir()
            and not EPISODE_DIR_RE.match(path.name)
            and not (path / "metadata.yaml").exists()
            and not storage_files(path)
        ):
            out.extend(list_episodes(path))
        else:
            out.append(path)
    return out
