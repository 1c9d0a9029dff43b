"""The recorder's core: session folder, episodes, and the writer thread (pure, no rclpy).

The ROS node (:mod:`hiro_teach.recorder_node`) calls :meth:`Recorder.offer` from its
subscription callbacks with each message's CDR bytes and receive time; ``offer`` only puts
the message into a bounded queue (never blocks, counts a drop when the queue is full).  One
writer thread owns every bag: it writes, flushes every ``flush_period_s`` and runs the episode
control operations in queue order, so a stop finalises exactly what was offered before it.

When the disk fills (or the folder turns read-only) the open bag is closed at its last flush,
readable, with every later message counted as dropped; new episodes are refused with the reason
until :class:`~hiro_teach.output_space.SpaceReserve` finds room again.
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

from hiro_teach.bag_io import EpisodeMetadata, episode_dir_name, list_episodes
from hiro_teach.episode_writer import EpisodeWriter, TopicSpec, output_error
from hiro_teach.errors import DiskFullError, OutputReadOnlyError, RecorderError, TeachError
from hiro_teach.output_space import SpaceReserve
from hiro_teach.recorder_config import (
    DEFAULT_TOPICS,
    KNOWN_TYPES,
    RecorderConfig,
    check_episode_text,
    parse_topic_entry,
)
from hiro_teach.recorder_diagnostics import ERROR, OK, WARN, RecorderStats, diagnostic_values
from hiro_teach.recovery import recover_episode
from hiro_teach.session_file import SESSION_FILE, record_episode, software_version

__all__ = [
    "DEFAULT_TOPICS",
    "ERROR",
    "KNOWN_TYPES",
    "OK",
    "WARN",
    "EpisodeResult",
    "Recorder",
    "RecorderConfig",
    "RecorderStats",
    "diagnostic_values",
    "parse_topic_entry",
    "software_version",
]

IDLE_SLEEP_S = 0.02
"""How long the writer thread sleeps on an empty queue while recording (s)."""

DISCARDED_DIR = ".discarded"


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

    def __init__(
        self, config: RecorderConfig, *, session_dir: Path | None = None, logger: logging.Logger | Any | None = None
    ) -> None:
        self.config = config
        self.session_dir = session_dir or config.session_dir()
        self.log = logger or logging.getLogger("hiro_teach.recorder")
        try:
            self.session_dir.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise RecorderError(f"{self.session_dir}: cannot create session folder ({err.strerror})") from None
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
        self._space = SpaceReserve(self.session_dir)
        self._blocked = ""  # why new episodes are refused ("" = they are not)
        self._unfinalised: list[Path] = []  # bags a read-only folder kept from being finalised
        self._max_wakeup_delay = 0.0
        self._rate_mark = (time.monotonic(), 0, 0)  # (t, messages, bytes) of the last stats()
        self._last_writer: EpisodeWriter | None = None
        self.last_result: EpisodeResult | None = None
        """The last episode's result (one kept: a long session must not grow with its episodes)."""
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
        dropped = (
            self._dropped_total(active)
            if active is not None
            else (dict(self.last_result.dropped) if self.last_result else {})
        )
        return RecorderStats(
            state="recording" if self._recording else "idle",
            episode=active.index if active is not None else (self.last_result.index if self.last_result else None),
            queue_depth=len(self._queue),
            queue_capacity=self.config.queue_size,
            received=dict(self._received),
            written=written,
            dropped=dropped,
            lost=dict(self._lost),
            bytes_written=n_bytes,
            write_rate_msg_s=(n_msgs - m0) / dt,
            write_rate_bytes_s=(n_bytes - b0) / dt,
            last_flush_age_s=flush_age,
            flush_period_s=self.config.flush_period_s,
            error=self._blocked_now() or self._last_error,
            disk_full=self._disk_full,
            max_wakeup_delay_s=self._max_wakeup_delay,
        )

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

    def start_episode(
        self, topics: Sequence[TopicSpec], *, task: str = "", operator: str = "", notes: str = "", timeout: float = 10.0
    ) -> tuple[int, Path]:
        """Open the next episode bag with ``topics``; return (index, bag path)."""
        check_episode_text(task=task, operator=operator, notes=notes)
        with self._lock:
            if self._active is not None:
                raise RecorderError(f"episode {self._active.index} is recording; stop or discard it first")
            try:
                self._space.ensure()
            except RecorderError as err:
                self._block(err)
                raise
            self._blocked = ""
            self._recover_unfinalised()
            index = self.next_index()
            path = self.session_dir / episode_dir_name(index)
            meta = EpisodeMetadata(
                task=task or self.config.default_task,
                operator=operator or self.config.default_operator,
                episode_index=index,
                success="unknown",
                notes=notes,
                calibration=self.calibration,
                software_version=software_version(),
                extra={"hiro.start_time": datetime.now().astimezone().isoformat()},
            )
            writer = EpisodeWriter(
                path,
                storage=self.config.storage,
                custom_data=meta.to_custom_data(),
                flush_period_s=self.config.flush_period_s,
                fsync=self.config.fsync,
            )

            def open_bag() -> None:
                writer.open()
                for spec in topics:
                    writer.add_topic(spec)

            try:
                self._control(open_bag, timeout)
            except (DiskFullError, OutputReadOnlyError) as err:
                self._block(err)
                raise
            self._active = _Active(index, path, writer, meta)
            self._last_writer = writer
            self._dropped, self._received, self._lost = {}, {}, {}
            self._last_error, self._disk_full = "", False
            self._max_wakeup_delay = 0.0
            self._recording = True
            return index, path

    def stop_episode(self, *, success: bool | None = None, notes: str = "", timeout: float = 30.0) -> EpisodeResult:
        """Finalise the open episode with its success label (None = "unknown")."""
        check_episode_text(notes=notes)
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
                stamp = datetime.now().strftime("%Y%m%d_%H%M%S_%f")
                try:
                    target.mkdir(exist_ok=True)
                    shutil.move(str(active.path), str(target / f"{active.path.name}_{stamp}"))
                except OSError as err:
                    raise output_error(active.path, "cannot discard the episode", err) from err

            try:
                self._control(drop_bag, timeout)
            except TeachError as err:  # the bag stays where it is, listed, with this error
                active.error = active.error or str(err)
                self._finish(active, "unknown")
                raise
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
        result = EpisodeResult(
            active.index,
            active.path,
            active.writer.message_count,
            sum(dropped.values()),
            dict(active.writer.counts),
            dropped,
            active.error,
            dict(self._lost),
        )
        self._active = None
        self.last_result = result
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
                    try:
                        active.writer.write(*item)
                    except TeachError:  # not in the bag: dropped (a flush failure is "lost")
                        active.dropped[item[0]] = active.dropped.get(item[0], 0) + 1
                        raise
                active.writer.maybe_flush()
            except TeachError as err:
                self._on_write_error(active, err)

    def _on_write_error(self, active: _Active, err: TeachError) -> None:
        """A write failed: close the bag at its last flush (readable), count what it lost, and
        refuse new episodes while the disk is full or the folder read-only."""
        writer = active.writer
        self._disk_full = isinstance(err, DiskFullError)
        outcome = ""
        if writer.failed:
            if self._disk_full:
                self._space.release()  # its room holds the summary and metadata.yaml
            try:
                writer.salvage(
                    {
                        "hiro.success": "unknown",
                        "hiro.error": str(err),
                        "hiro.stop_time": datetime.now().astimezone().isoformat(),
                        "hiro.dropped_count": str(sum(self._dropped_total(active).values())),
                        "hiro.dds_lost_count": str(sum(self._lost.values())),
                    }
                )
                outcome = (
                    f"; episode closed readable with {writer.message_count} messages, "
                    f"{sum(writer.lost.values())} written after the last flush lost"
                )
            except TeachError as why:
                writer.abort()
                self._unfinalised.append(active.path)
                outcome = (
                    f"; {writer.message_count} flushed messages left unfinalised ({why}), "
                    "recovered when the folder is writable again"
                )
            for topic, n in writer.lost.items():
                active.dropped[topic] = active.dropped.get(topic, 0) + n
        active.error = self._last_error = f"{err}{outcome}"
        if isinstance(err, (DiskFullError, OutputReadOnlyError)):
            self._blocked = active.error
        self.log.error(active.error)

    def _block(self, err: RecorderError) -> None:
        self._blocked = str(err)
        self._disk_full = isinstance(err, DiskFullError)
        self.log.error(f"new episodes refused: {err}")

    def _blocked_now(self) -> str:
        """The reason new episodes are refused, re-checked (cheaply) while idle."""
        if self._blocked and self._active is None and not self._space.problem():
            self.log.info(f"{self.session_dir}: writable with room again; episodes accepted")
            self._blocked = self._last_error = ""
            self._disk_full = False
        return self._blocked

    def _recover_unfinalised(self) -> None:
        for path in list(self._unfinalised):
            try:
                self.log.info(recover_episode(path).summary())
            except OSError as err:  # still not writable there: try again at the next start
                self.log.error(f"{path}: cannot recover yet ({err.strerror})")
                continue
            except (TeachError, ValueError) as err:
                self.log.error(f"{path}: cannot recover ({err}); run `recover` on it")
            self._unfinalised.remove(path)

    def _write_session_file(self, active: _Active, label: str, result: EpisodeResult) -> None:
        entry = {
            "index": active.index,
            "bag": active.path.name if label != "discarded" else None,
            "task": active.metadata.task,
            "operator": active.metadata.operator,
            "success": label,
            "message_count": result.message_count,
            "dropped_count": result.dropped_count,
            "error": result.error,
            "counts": dict(sorted(result.counts.items())),
            "dropped": dict(sorted(result.dropped.items())),
            "dds_lost": dict(sorted(result.lost.items())),
            "max_wakeup_delay_s": round(self._max_wakeup_delay, 3),
            "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        try:
            record_episode(self.session_dir, self.config.storage, entry, replaces=label == "discarded")
        except OSError as err:  # a full disk must not hide the episode's own result
            self.log.error(f"{self.session_dir / SESSION_FILE}: cannot update ({err.strerror})")
