"""The recorder's core: session folder, episodes, and the writer thread (pure, no rclpy).

The ROS node (:mod:`hiro_teach.recorder_node`) calls :meth:`Recorder.offer` from its
subscription callbacks with each message's CDR bytes and receive time; ``offer`` only puts
the message into a bounded queue (never blocks, counts a drop when the queue is full).  One
writer thread owns every bag: it writes, flushes every ``flush_period_s`` and runs the episode
control operations in queue order, so a stop finalises exactly what was offered before it.
"""

from __future__ import annotations

import logging
import shutil
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import yaml

from hiro_msgs_py import topics as T
from hiro_teach import __version__
from hiro_teach.bag_io import EpisodeMetadata, episode_dir_name, list_episodes
from hiro_teach.episode_writer import STORAGES, EpisodeWriter, TopicSpec
from hiro_teach.errors import DiskFullError, RecorderError, TeachError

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
    T.JOINT_STATES, T.CAMERA_IMAGE, T.CAMERA_INFO, T.JOINT_COMMAND, T.JOINT_STEP,
    T.RAIL_STATE, T.DIAGNOSTICS,
)

IDLE_SLEEP_S = 0.02
"""How long the writer thread sleeps on an empty queue while recording (s)."""

SESSION_FILE = "session.yaml"
DISCARDED_DIR = ".discarded"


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
            raise ValueError(f"diagnostics_rate_hz must be in [0.1, 10] Hz, got "
                             f"{self.diagnostics_rate_hz}")
        if not self.topics:
            raise ValueError("topics must name at least one topic")
        for entry in self.topics:
            parse_topic_entry(entry)
        if self.calibration_file and not Path(self.calibration_file).expanduser().is_file():
            raise ValueError(f"calibration_file {self.calibration_file!r} does not exist")

    def session_dir(self) -> Path:
        name = self.session_name or datetime.now().strftime("%Y%m%d_%H%M%S")
        return Path(self.output_dir).expanduser() / name


@dataclass
class EpisodeResult:
    """The outcome of a stopped (or discarded) episode."""

    index: int
    path: Path
    message_count: int
    dropped_count: int
    counts: dict[str, int]
    dropped: dict[str, int]
    error: str = ""
    lost: dict[str, int] = field(default_factory=dict)
    """Messages DDS reported lost before they reached the recorder (``message_lost`` events:
    a best-effort sample or a reliable one the publisher's history overwrote), per topic."""


@dataclass(frozen=True)
class RecorderStats:
    """A snapshot of the recorder for its ``/diagnostics`` (see :meth:`Recorder.stats`).

    Counts are of the open episode (or the last one when idle); ``received`` counts every
    message offered while recording (written + dropped + still queued).
    """

    state: str  # "idle" | "recording"
    episode: int | None
    queue_depth: int
    queue_capacity: int
    received: dict[str, int]
    written: dict[str, int]
    dropped: dict[str, int]
    lost: dict[str, int]
    bytes_written: int
    write_rate_msg_s: float  # messages written per second since the previous snapshot
    write_rate_bytes_s: float
    last_flush_age_s: float | None  # None when no episode is open
    flush_period_s: float
    error: str  # the last write error ("" = none)
    disk_full: bool
    max_wakeup_delay_s: float = 0.0
    """The longest the writer thread woke up late from a short sleep in this episode (s): how
    long this process was descheduled.  A stall longer than a publisher's history (depth /
    rate) loses reliable messages in DDS; see ``messages_lost_dds``."""


@dataclass
class _Active:
    index: int
    path: Path
    writer: EpisodeWriter
    metadata: EpisodeMetadata
    dropped: dict[str, int] = field(default_factory=dict)
    error: str = ""


_STOP = object()


class Recorder:
    """Episodes of one session folder, written by one writer thread.

    ``start_episode``/``stop_episode``/``discard_episode`` are thread-safe and wait for the
    writer thread (bounded by ``timeout``); ``offer`` never blocks.
    """

    def __init__(self, config: RecorderConfig, *, session_dir: Path | None = None,
                 logger: logging.Logger | Any | None = None) -> None:
        self.config = config
        self.session_dir = session_dir or config.session_dir()
        self.log = logger or logging.getLogger("hiro_teach.recorder")
        try:
            self.session_dir.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise RecorderError(f"{self.session_dir}: cannot create session folder "
                                f"({err.strerror})") from None
        self.calibration = ""
        if config.calibration_file:
            self.calibration = Path(config.calibration_file).expanduser().read_text()
        # A deque, not queue.Queue: append/popleft are atomic under the GIL, so offer() on the
        # executor thread never takes a lock; the bound is checked by offer().
        self._queue: deque[Any] = deque()
        self._lock = threading.Lock()
        self._active: _Active | None = None
        self._recording = False  # read without the lock by offer(): a plain bool is atomic
        self._dropped: dict[str, int] = {}
        self._received: dict[str, int] = {}
        self._lost: dict[str, int] = {}
        self._last_error = ""
        self._disk_full = False
        self._max_wakeup_delay = 0.0
        self._rate_mark = (time.monotonic(), 0, 0)  # (t, messages, bytes) of the last stats()
        self._last_writer: EpisodeWriter | None = None
        self.results: list[EpisodeResult] = []
        self._thread = threading.Thread(target=self._run, name="hiro_teach_writer", daemon=True)
        self._thread.start()

    # -- producer side (executor thread) ------------------------------------------------------
    def offer(self, topic: str, log_time_ns: int, data: bytes) -> bool:
        """Queue one message for the open episode; False when not recording or dropped."""
        if not self._recording:
            return False
        received = self._received
        received[topic] = received.get(topic, 0) + 1
        if len(self._queue) >= self.config.queue_size:
            self._dropped[topic] = self._dropped.get(topic, 0) + 1
            return False
        self._queue.append((topic, log_time_ns, data))
        return True

    def note_lost(self, topic: str, count: int) -> None:
        """Count ``count`` messages of ``topic`` that DDS reported lost (while recording)."""
        if self._recording and count > 0:
            self._lost[topic] = self._lost.get(topic, 0) + count

    def stats(self, now: float | None = None) -> RecorderStats:
        """A snapshot for diagnostics (any thread; counts may be a message apart)."""
        now = time.monotonic() if now is None else now
        active = self._active
        writer = active.writer if active is not None else self._last_writer
        written = dict(writer.counts) if writer is not None else {}
        n_msgs = writer.message_count if writer is not None else 0
        n_bytes = writer.bytes_written if writer is not None else 0
        t0, m0, b0 = self._rate_mark
        if n_msgs < m0 or n_bytes < b0:  # a new episode started since the last snapshot
            m0 = b0 = 0
        dt = max(now - t0, 1e-6)
        self._rate_mark = (now, n_msgs, n_bytes)
        flush_age = None
        if active is not None and active.writer.is_open:
            flush_age = max(0.0, now - active.writer.last_flush)
        dropped = self._dropped_total(active) if active is not None else (
            dict(self.results[-1].dropped) if self.results else {})
        return RecorderStats(
            state="recording" if self._recording else "idle",
            episode=active.index if active is not None else (
                self.results[-1].index if self.results else None),
            queue_depth=len(self._queue), queue_capacity=self.config.queue_size,
            received=dict(self._received), written=written, dropped=dropped,
            lost=dict(self._lost), bytes_written=n_bytes,
            write_rate_msg_s=(n_msgs - m0) / dt, write_rate_bytes_s=(n_bytes - b0) / dt,
            last_flush_age_s=flush_age, flush_period_s=self.config.flush_period_s,
            error=self._last_error, disk_full=self._disk_full,
            max_wakeup_delay_s=self._max_wakeup_delay)

    @property
    def recording(self) -> bool:
        return self._recording

    @property
    def active_index(self) -> int | None:
        active = self._active
        return active.index if active else None

    @property
    def queue_fill(self) -> float:
        return len(self._queue) / self.config.queue_size

    # -- control (service callbacks) ---------------------------------------------------------
    def next_index(self) -> int:
        existing = [int(p.name.split("_")[1]) for p in list_episodes(self.session_dir)]
        return max(existing) + 1 if existing else 0

    def start_episode(self, topics: Sequence[TopicSpec], *, task: str = "", operator: str = "",
                      notes: str = "", timeout: float = 10.0) -> tuple[int, Path]:
        """Open the next episode bag with ``topics``; return (index, bag path)."""
        with self._lock:
            if self._active is not None:
                raise RecorderError(f"episode {self._active.index} is recording; stop or "
                                    "discard it first")
            index = self.next_index()
            path = self.session_dir / episode_dir_name(index)
            meta = EpisodeMetadata(
                task=task or self.config.default_task,
                operator=operator or self.config.default_operator,
                episode_index=index, success="unknown", notes=notes,
                calibration=self.calibration, software_version=software_version(),
                extra={"hiro.start_time": datetime.now().astimezone().isoformat()})
            writer = EpisodeWriter(path, storage=self.config.storage,
                                   custom_data=meta.to_custom_data(),
                                   flush_period_s=self.config.flush_period_s,
                                   fsync=self.config.fsync)

            def open_bag() -> None:
                writer.open()
                for spec in topics:
                    writer.add_topic(spec)

            self._control(open_bag, timeout)
            self._active = _Active(index, path, writer, meta)
            self._last_writer = writer
            self._dropped, self._received, self._lost = {}, {}, {}
            self._last_error, self._disk_full = "", False
            self._max_wakeup_delay = 0.0
            self._recording = True
            return index, path

    def stop_episode(self, *, success: bool | None = None, notes: str = "",
                     timeout: float = 30.0) -> EpisodeResult:
        """Finalise the open episode with its success label (None = "unknown")."""
        with self._lock:
            active = self._require_active()
            self._recording = False
            label = "unknown" if success is None else ("true" if success else "false")
            custom = {"hiro.success": label, "hiro.stop_time": datetime.now().astimezone().isoformat()}
            if notes:
                custom["hiro.notes"] = "\n".join(n for n in (active.metadata.notes, notes) if n)

            def close_bag() -> None:
                dropped = self._dropped_total(active)
                custom["hiro.dropped_count"] = str(sum(dropped.values()))
                custom["hiro.dds_lost_count"] = str(sum(self._lost.values()))
                if active.writer.is_open:
                    active.writer.close(custom)

            try:
                self._control(close_bag, timeout)
            except TeachError as err:
                active.error = active.error or str(err)
            return self._finish(active, label)

    def discard_episode(self, timeout: float = 30.0) -> EpisodeResult:
        """Abort the open episode and move its bag to ``<session>/.discarded/`` (kept, unlisted)."""
        with self._lock:
            active = self._require_active()
            self._recording = False

            def drop_bag() -> None:
                active.writer.abort()
                target = self.session_dir / DISCARDED_DIR
                target.mkdir(exist_ok=True)
                stamp = datetime.now().strftime("%Y%m%d_%H%M%S_%f")
                shutil.move(str(active.path), str(target / f"{active.path.name}_{stamp}"))

            self._control(drop_bag, timeout)
            return self._finish(active, "discarded")

    def close(self, timeout: float = 30.0) -> EpisodeResult | None:
        """Finalise any open episode (label "unknown") and stop the writer thread."""
        result = None
        if self._active is not None:
            result = self.stop_episode(success=None, timeout=timeout)
        if self._thread.is_alive():
            self._queue.append(_STOP)
            self._thread.join(timeout)
        return result

    # -- internals ---------------------------------------------------------------------------
    def _require_active(self) -> _Active:
        if self._active is None:
            raise RecorderError("no episode is recording")
        return self._active

    def _dropped_total(self, active: _Active) -> dict[str, int]:
        total = dict(self._dropped)
        for topic, n in active.dropped.items():
            total[topic] = total.get(topic, 0) + n
        return total

    def _finish(self, active: _Active, label: str) -> EpisodeResult:
        dropped = self._dropped_total(active)
        result = EpisodeResult(active.index, active.path, active.writer.message_count,
                               sum(dropped.values()), dict(active.writer.counts), dropped,
                               active.error, dict(self._lost))
        self._active = None
        self.results.append(result)
        self._write_session_file(active, label, result)
        return result

    def _control(self, func: Callable[[], None], timeout: float) -> None:
        """Run ``func`` on the writer thread after every message queued before it."""
        done = threading.Event()
        box: list[BaseException] = []
        self._queue.append((func, done, box))  # control items are never dropped
        if not done.wait(timeout):
            raise RecorderError(f"writer thread did not answer within {timeout} s")
        if box:
            raise box[0]

    def _run(self) -> None:
        # Polls instead of blocking on a condition, so the producer never takes a lock.  An
        # empty queue sleeps IDLE_SLEEP_S: the queue holds seconds of messages and a flush is
        # due only every flush_period_s, so a short poll would only burn CPU (and the GIL)
        # that the executor thread needs.
        idle = min(IDLE_SLEEP_S, self.config.flush_period_s / 10)
        while True:
            try:
                item = self._queue.popleft()
            except IndexError:
                nap = idle if self._recording else 0.05
                t0 = time.monotonic()
                time.sleep(nap)
                late = time.monotonic() - t0 - nap
                if late > self._max_wakeup_delay and self._recording:
                    self._max_wakeup_delay = late  # the process was descheduled this long
                item = None
            if item is _STOP:
                return
            active = self._active
            if item is not None and len(item) == 3 and callable(item[0]):
                func, done, box = item
                try:
                    func()
                except BaseException as err:  # noqa: BLE001 - handed to the caller
                    box.append(err)
                done.set()
                continue
            if active is None or not active.writer.is_open:
                if item is not None and active is not None:
                    active.dropped[item[0]] = active.dropped.get(item[0], 0) + 1
                continue
            try:
                if item is not None:
                    active.writer.write(*item)
                active.writer.maybe_flush()
            except TeachError as err:
                # Disk full or a failed write: the episode is aborted (what was flushed stays
                # recoverable), every later message of it is counted as dropped.
                active.error = self._last_error = str(err)
                self._disk_full = isinstance(err, DiskFullError)
                level = "disk full" if self._disk_full else "write failed"
                self.log.error(f"{level}: {err}")
                if item is not None:
                    active.dropped[item[0]] = active.dropped.get(item[0], 0) + 1

    def _write_session_file(self, active: _Active, label: str, result: EpisodeResult) -> None:
        path = self.session_dir / SESSION_FILE
        try:
            data = yaml.safe_load(path.read_text()) if path.is_file() else None
        except (OSError, yaml.YAMLError):
            data = None
        if not isinstance(data, dict):
            data = {"session": self.session_dir.name, "software_version": software_version(),
                    "storage": self.config.storage, "episodes": []}
        data["episodes"] = [e for e in data.get("episodes") or []
                            if not (isinstance(e, dict) and e.get("index") == active.index
                                    and label == "discarded")]
        data["episodes"].append({
            "index": active.index, "bag": active.path.name if label != "discarded" else None,
            "task": active.metadata.task, "operator": active.metadata.operator,
            "success": label, "message_count": result.message_count,
            "dropped_count": result.dropped_count, "error": result.error,
            "counts": dict(sorted(result.counts.items())),
            "dropped": dict(sorted(result.dropped.items())),
            "dds_lost": dict(sorted(result.lost.items())),
            "max_wakeup_delay_s": round(self._max_wakeup_delay, 3),
            "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        try:
            tmp = path.with_suffix(".yaml.tmp")
            tmp.write_text(yaml.safe_dump(data, sort_keys=False))
            tmp.replace(path)
        except OSError as err:  # a full disk must not hide the episode's own result
            self.log.error(f"{path}: cannot update ({err.strerror})")


def software_version() -> str:
    """``hiro_teach <version>, rosbags <version>`` for the bags' ``hiro.software_version``."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        rosbags = version("rosbags")
    except PackageNotFoundError:
        rosbags = "?"
    return f"hiro_teach {__version__}, rosbags {rosbags}"


OK, WARN, ERROR = 0, 1, 2
"""``diagnostic_msgs/DiagnosticStatus`` levels (bytes 0/1/2), without importing the message."""


def diagnostic_values(stats: RecorderStats, cpu_fraction: float | None
                      ) -> tuple[int, str, dict[str, str]]:
    """The recorder's health as ``(level, message, key/values)`` for ``/diagnostics``.

    ERROR: a write error or a full disk (the episode was aborted).  WARN: any message dropped
    by the recorder's queue or reported lost by DDS, or (while recording) a flush older than
    2 x ``flush_period_s`` (the writer thread is stuck or the disk is slow).  ``cpu_fraction``:
    the process's CPU use since the previous report, in cores (1.0 = one core busy).
    """
    dropped, lost = sum(stats.dropped.values()), sum(stats.lost.values())
    episode = "-" if stats.episode is None else str(stats.episode)
    values: dict[str, str] = {
        "state": stats.state, "episode": episode,
        "queue_depth": str(stats.queue_depth), "queue_capacity": str(stats.queue_capacity),
        "messages_received": str(sum(stats.received.values())),
        "messages_written": str(sum(stats.written.values())),
        "messages_dropped": str(dropped), "messages_lost_dds": str(lost),
        "bytes_written": str(stats.bytes_written),
        "write_rate_msg_s": f"{stats.write_rate_msg_s:.1f}",
        "write_rate_mb_s": f"{stats.write_rate_bytes_s / 1e6:.3f}",
        "last_flush_age_s": "-" if stats.last_flush_age_s is None
        else f"{stats.last_flush_age_s:.3f}",
        "flush_period_s": f"{stats.flush_period_s:g}",
        "cpu_percent": "-" if cpu_fraction is None else f"{cpu_fraction * 100:.1f}",
        "max_wakeup_delay_s": f"{stats.max_wakeup_delay_s:.3f}",
        "error": stats.error or "none",
    }
    for topic in sorted(set(stats.received) | set(stats.written) | set(stats.dropped)
                        | set(stats.lost)):
        values[f"written {topic}"] = str(stats.written.get(topic, 0))
        values[f"dropped {topic}"] = str(stats.dropped.get(topic, 0))
        values[f"lost_dds {topic}"] = str(stats.lost.get(topic, 0))
    stale = (stats.state == "recording" and stats.last_flush_age_s is not None
             and stats.last_flush_age_s > 2 * stats.flush_period_s)
    if stats.error:
        level = ERROR
        message = ("disk full: " if stats.disk_full else "write error: ") + stats.error
    elif dropped or lost or stale:
        level = WARN
        parts = []
        if dropped:
            parts.append(f"{dropped} dropped (queue full)")
        if lost:
            parts.append(f"{lost} lost in DDS")
        if stale:
            parts.append(f"last flush {stats.last_flush_age_s:.2f} s ago "
                         f"(> 2 x {stats.flush_period_s:g} s)")
        message = f"{stats.state} episode {episode}: " + ", ".join(parts)
    else:
        level = OK
        message = (f"recording episode {episode}" if stats.state == "recording"
                   else "idle")
    return level, message, values
