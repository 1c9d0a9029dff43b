"""One episode's rosbag2 bag, written with ``rosbags`` and flushed so a crash loses little.

Pure module (no rclpy).  ``rosbags`` on its own keeps a whole sqlite3 bag in one transaction
and an MCAP bag's last 1 MiB chunk in memory until ``close()``.  :class:`EpisodeWriter` bounds
that: every ``flush_period_s`` it closes the open MCAP chunk (or commits the sqlite3
transaction), flushes the file to the OS and, with ``fsync``, to the disk.  After a SIGKILL
(or power loss with ``fsync``) at most the last ``flush_period_s`` (+ the queue latency) is
lost; :mod:`hiro_teach.recovery` turns the killed file back into a finalised bag.

A write that fails (disk full, read-only file system) leaves the writer *failed*, not closed:
:meth:`EpisodeWriter.salvage` cuts the file back to the last flush and finalises it there, so
the episode is readable with every message that was safely on disk; what it cut off is counted
in :attr:`EpisodeWriter.lost`.

Relies on rosbags 0.11's storage writers (``McapWriter.close_chunk``/``.bio``/``.chunk``, and
for :meth:`EpisodeWriter.salvage` ``.chunks``/``.channel_stats``/``.message_start_time``/
``.message_end_time``, ``PendingChunk``, ``Writer.counts``/``.min_timestamp``/``.max_timestamp``;
``Sqlite3Writer.conn``); ``test_bag_io`` and ``test_episode_salvage`` fail if a rosbags update
changes them.
"""

from __future__ import annotations

import errno
import os
import sqlite3
import time
from collections import defaultdict
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, NoReturn

import yaml

from hiro_teach.bag_io import META_PREFIX, SIDECAR_NAME, make_typestore
from hiro_teach.errors import DiskFullError, OutputReadOnlyError, RecorderError

STORAGES = ("mcap", "sqlite3")
_DISK_FULL_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}
_READ_ONLY_ERRNOS = {errno.EROFS, errno.EACCES, errno.EPERM}


@dataclass(frozen=True)
class TopicSpec:
    """A topic to record: name, ROS type (``sensor_msgs/msg/JointState``), offered QoS.

    ``offered_qos`` holds ``rosbags.interfaces.Qos`` profiles, one per publisher seen.
    """

    name: str
    msgtype: str
    offered_qos: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("topic name must not be empty")
        if self.msgtype.count("/") != 2:
            raise ValueError(f"message type must look like 'pkg/msg/Type', got {self.msgtype!r}")


def output_error(path: Path, what: str, err: OSError) -> RecorderError:
    """The precise error for an OSError on the output folder (raise it ``from err``)."""
    if err.errno in _DISK_FULL_ERRNOS:
        return DiskFullError(f"{path}: disk full, {what} ({err.strerror})")
    if err.errno in _READ_ONLY_ERRNOS:
        return OutputReadOnlyError(f"{path}: output not writable, {what} ({err.strerror})")
    return RecorderError(f"{path}: {what} ({err.strerror or err})")


@dataclass
class _SafePoint:
    """What the bag held at its last successful flush (everything before it is on disk)."""

    offset: int  # MCAP: file size; sqlite3: unused
    n_chunks: int
    channel_stats: dict[int, int]
    time_span: tuple[int, int, int, int]  # storage start/end, writer min/max (ns)
    writer_counts: dict[int, int]
    counts: dict[str, int] = field(default_factory=dict)
    message_count: int = 0
    bytes_written: int = 0


class EpisodeWriter:
    """Write one episode bag at ``path`` (a directory that must not exist yet).

    ``write(topic, log_time_ns, cdr_bytes)`` appends a message; call ``maybe_flush()`` often
    (the recorder's writer thread does, at least every ``flush_period_s / 4``).  ``close()``
    finalises the bag (metadata.yaml with ``custom_data``); ``abort()`` leaves what was flushed
    for ``recover``.  Disk full raises :class:`DiskFullError`; the bag is then aborted.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        storage: str = "mcap",
        custom_data: dict[str, str] | None = None,
        flush_period_s: float = 0.5,
        fsync: bool = True,
    ) -> None:
        if storage not in STORAGES:
            raise RecorderError(f"storage must be one of {STORAGES}, got {storage!r}")
        if not flush_period_s > 0:
            raise RecorderError(f"flush_period_s must be > 0, got {flush_period_s}")
        self.path = Path(path)
        self.storage = storage
        self.custom_data = dict(custom_data or {})
        self.flush_period_s = float(flush_period_s)
        self.fsync = fsync
        self.message_count = 0
        self.bytes_written = 0
        self.counts: dict[str, int] = {}
        self._connections: dict[str, Any] = {}
        self._writer: Any = None
        self._last_flush = time.monotonic()
        self._closed = False
        self._failed: OSError | None = None
        self._safe: _SafePoint | None = None
        self.lost: dict[str, int] = {}
        """Messages written after the last flush that :meth:`salvage` cut off, per topic."""

    # -- lifetime ---------------------------------------------------------------------------
    def open(self) -> None:
        """Create the bag directory, the storage file and the recovery sidecar."""
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

        plugin = StoragePlugin.MCAP if self.storage == "mcap" else StoragePlugin.SQLITE3
        try:
            self._writer = Writer(self.path, version=Writer.VERSION_LATEST, storage_plugin=plugin)
            self._writer.open()
            self._write_sidecar()
            self._flush_to_disk()
        except WriterError as err:
            raise RecorderError(f"{self.path}: {err}") from err
        except OSError as err:
            self._abort_quietly()
            raise output_error(self.path, "cannot start episode", err) from err
        self._last_flush = time.monotonic()
        self._mark_safe()

    def _write_sidecar(self) -> None:
        sidecar = {"storage": self.storage, "flush_period_s": self.flush_period_s, "custom_data": self.custom_data}
        tmp = self.path / f"{SIDECAR_NAME}.tmp"
        with tmp.open("w") as f:
            f.write(yaml.safe_dump(sidecar, sort_keys=True))
            if self.fsync:  # `recover` needs it after a crash as much as the storage file
                f.flush()
                os.fsync(f.fileno())
        tmp.replace(self.path / SIDECAR_NAME)
        if self.fsync:  # the sidecar's name, and the bag directory's own in the session
            _fsync_dir(self.path)
            _fsync_dir(self.path.parent)

    def add_topic(self, spec: TopicSpec) -> None:
        """Register a topic (once); its message definition goes into the bag."""
        if spec.name in self._connections:
            return
        store = make_typestore()
        if spec.msgtype not in store.fielddefs:
            raise RecorderError(f"unknown message type {spec.msgtype!r} for topic {spec.name!r}")
        self._require_open()
        try:
            self._connections[spec.name] = self._writer.add_connection(
                spec.name, spec.msgtype, typestore=store, offered_qos_profiles=list(spec.offered_qos)
            )
        except OSError as err:
            self._fail(err)
        self.counts[spec.name] = 0

    @property
    def last_flush(self) -> float:
        """``time.monotonic()`` of the last flush (or of ``open()``)."""
        return self._last_flush

    def has_topic(self, name: str) -> bool:
        return name in self._connections

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Append one CDR-serialised message received at ``log_time_ns`` (ns, epoch)."""
        self._require_open()
        conn = self._connections.get(topic)
        if conn is None:
            raise RecorderError(f"topic {topic!r} was not added to {self.path}")
        try:
            self._writer.write(conn, log_time_ns, data)
        except (OSError, sqlite3.OperationalError) as err:
            self._fail(err)
        self.message_count += 1
        self.counts[topic] += 1
        self.bytes_written += len(data)

    def maybe_flush(self, now: float | None = None) -> bool:
        """Flush when ``flush_period_s`` has passed since the last flush; True if it did."""
        now = time.monotonic() if now is None else now
        if now - self._last_flush < self.flush_period_s:
            return False
        self.flush()
        self._last_flush = now
        return True

    def flush(self) -> None:
        """Make everything written so far survive a kill (and, with fsync, a power loss)."""
        self._require_open()
        storage = self._writer.storage
        try:
            if self.storage == "mcap":
                if storage.chunk.msgs:
                    storage.close_chunk()
            else:
                storage.conn.commit()
            self._flush_to_disk()
        except (OSError, sqlite3.OperationalError) as err:
            self._fail(err)
        self._mark_safe()

    def _flush_to_disk(self) -> None:
        storage = self._writer.storage
        if self.storage == "mcap":
            storage.bio.flush()
            if self.fsync:
                os.fsync(storage.bio.fileno())
        elif self.fsync:
            storage.conn.commit()

    def close(self, custom_data: dict[str, str] | None = None) -> None:
        """Finalise: write the summary and metadata.yaml (with ``custom_data``), drop the sidecar."""
        self._require_open()
        self.custom_data.update(custom_data or {})
        for key, value in self.custom_data.items():
            self._writer.set_custom_data(key, str(value))
        try:
            self._writer.close()
            (self.path / SIDECAR_NAME).unlink(missing_ok=True)
            if self.fsync:
                _fsync_dir(self.path)
        except (OSError, sqlite3.Error) as err:
            self._abort_quietly()
            self._closed = True
            raise _write_error(err, self.path, "cannot finalise the bag") from err
        self._closed = True

    def abort(self) -> None:
        """Stop writing without finalising: what was flushed stays for ``recover``."""
        if self._writer is not None and not self._closed:
            self._abort_quietly()
        self._closed = True

    @property
    def failed(self) -> bool:
        """A write or flush failed; :meth:`salvage` or :meth:`abort` the bag."""
        return self._failed is not None and not self._closed

    def salvage(self, custom_data: dict[str, str] | None = None) -> None:
        """Finalise a failed bag at its last flush: readable, with what was safely written.

        Messages after that flush are cut off and counted in :attr:`lost` (and taken out of
        ``counts``).  Needs a little free space for the summary and ``metadata.yaml``; raises
        DiskFullError / OutputReadOnlyError (the bag is then aborted, for ``recover``).
        """
        if not self.failed or self._safe is None:
            raise RecorderError(f"{self.path}: only a failed bag can be salvaged")
        safe = self._safe
        self.lost = {t: n - safe.counts.get(t, 0) for t, n in self.counts.items() if n > safe.counts.get(t, 0)}
        self.counts = {t: safe.counts.get(t, 0) for t in self.counts}
        self.message_count, self.bytes_written = safe.message_count, safe.bytes_written
        try:
            self._rewind(safe)
        except (OSError, sqlite3.Error) as err:
            self._abort_quietly()
            self._closed = True
            raise _write_error(err, self.path, "cannot cut the bag back to its last flush") from err
        self._failed = None
        lost = {f"{META_PREFIX}lost_unflushed_count": str(sum(self.lost.values()))}
        self.close({**(custom_data or {}), **lost})

    def _mark_safe(self) -> None:
        writer = self._writer
        storage = writer.storage
        mcap = self.storage == "mcap"
        self._safe = _SafePoint(
            offset=storage.bio.tell() if mcap else 0,
            n_chunks=len(storage.chunks) if mcap else 0,
            channel_stats=dict(storage.channel_stats) if mcap else {},
            time_span=((storage.message_start_time, storage.message_end_time) if mcap else (0, 0))
            + (writer.min_timestamp, writer.max_timestamp),
            writer_counts=dict(writer.counts),
            counts=dict(self.counts),
            message_count=self.message_count,
            bytes_written=self.bytes_written,
        )

    def _rewind(self, safe: _SafePoint) -> None:
        """Put the storage back to ``safe``: truncate the file, forget later chunks/messages."""
        writer = self._writer
        storage = writer.storage
        writer.counts = {cid: safe.writer_counts.get(cid, 0) for cid in writer.counts}
        writer.min_timestamp, writer.max_timestamp = safe.time_span[2:]
        if self.storage == "sqlite3":
            storage.conn.rollback()
            return
        from rosbags.rosbag2.storage_mcap import PendingChunk

        try:  # the buffer may still hold bytes a failed flush could not write: drop them
            storage.bio.close()
        except OSError:
            pass
        bio = storage.path.open("r+b")
        bio.truncate(safe.offset)
        bio.seek(safe.offset)
        storage.bio = bio
        del storage.chunks[safe.n_chunks :]
        storage.channel_stats = {cid: safe.channel_stats.get(cid, 0) for cid in storage.channel_stats}
        storage.message_start_time, storage.message_end_time = safe.time_span[:2]
        storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))

    def _abort_quietly(self) -> None:
        try:
            if self._writer is not None and self._writer.storage is not None:
                self._writer.abort()
        except Exception:  # noqa: BLE001 - aborting after a failure must not raise again
            pass

    @property
    def is_open(self) -> bool:
        return self._writer is not None and not self._closed and self._failed is None

    def _require_open(self) -> None:
        if not self.is_open:
            raise RecorderError(f"{self.path}: bag is not open")

    def _fail(self, err: OSError | sqlite3.Error) -> NoReturn:
        """Mark the bag failed (keep its state for :meth:`salvage`) and raise the precise error."""
        self._failed = err if isinstance(err, OSError) else OSError(errno.EIO, str(err))
        safe = self._safe.message_count if self._safe is not None else 0
        raise _write_error(
            err, self.path, f"write failed after {self.message_count} messages ({safe} flushed)"
        ) from err


def _write_error(err: OSError | sqlite3.Error, path: Path, what: str) -> RecorderError:
    """sqlite3 reports a full disk as ``OperationalError('database or disk is full')``."""
    if isinstance(err, OSError):
        return output_error(path, what, err)
    text = str(err)
    if "full" in text:
        return DiskFullError(f"{path}: disk full, {what} (sqlite3: {text})")
    if "readonly" in text or "read-only" in text:
        return OutputReadOnlyError(f"{path}: output not writable, {what} (sqlite3: {text})")
    return RecorderError(f"{path}: {what} (sqlite3: {text})")


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
