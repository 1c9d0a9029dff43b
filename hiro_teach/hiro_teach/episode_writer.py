"""One episode's rosbag2 bag, written with ``rosbags`` and flushed so a crash loses little.

Pure module (no rclpy).  ``rosbags`` on its own keeps a whole sqlite3 bag in one transaction
and an MCAP bag's last 1 MiB chunk in memory until ``close()``.  :class:`EpisodeWriter` bounds
that: every ``flush_period_s`` it closes the open MCAP chunk (or commits the sqlite3
transaction), flushes the file to the OS and, with ``fsync``, to the disk.  After a SIGKILL
(or power loss with ``fsync``) at most the last ``flush_period_s`` (+ the queue latency) is
lost; :mod:`hiro_teach.recovery` turns the killed file back into a finalised bag.

Relies on rosbags 0.11's storage writers (``McapWriter.close_chunk``/``.bio``/``.chunk``,
``Sqlite3Writer.conn``); ``test_episode_writer`` fails if a rosbags update changes them.
"""

from __future__ import annotations

import errno
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from hiro_teach.bag_io import SIDECAR_NAME, make_typestore
from hiro_teach.errors import DiskFullError, RecorderError

STORAGES = ("mcap", "sqlite3")
_DISK_FULL_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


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


def _is_disk_full(err: OSError) -> bool:
    return err.errno in _DISK_FULL_ERRNOS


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
            raise RecorderError(f"{self.path}: {err}") from None
        except OSError as err:
            self._abort_quietly()
            if _is_disk_full(err):
                raise DiskFullError(f"{self.path}: disk full, cannot start episode "
                                    f"({err.strerror})") from None
            raise RecorderError(f"{self.path}: cannot create bag ({err.strerror})") from None
        self._last_flush = time.monotonic()

    def _write_sidecar(self) -> None:
        sidecar = {
            "storage": self.storage,
            "flush_period_s": self.flush_period_s,
            "custom_data": self.custom_data,
        }
        tmp = self.path / f"{SIDECAR_NAME}.tmp"
        tmp.write_text(yaml.safe_dump(sidecar, sort_keys=True))
        tmp.replace(self.path / SIDECAR_NAME)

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
                spec.name, spec.msgtype, typestore=store, offered_qos_profiles=list(spec.offered_qos))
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
        except OSError as err:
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
        except OSError as err:
            self._fail(err)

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
        except OSError as err:
            self._fail(err)
        self._closed = True

    def abort(self) -> None:
        """Stop writing without finalising: what was flushed stays for ``recover``."""
        if self._writer is not None and not self._closed:
            self._abort_quietly()
        self._closed = True

    def _abort_quietly(self) -> None:
        try:
            if self._writer is not None and self._writer.storage is not None:
                self._writer.abort()
        except Exception:  # noqa: BLE001 - aborting after a failure must not raise again
            pass

    @property
    def is_open(self) -> bool:
        return self._writer is not None and not self._closed

    def _require_open(self) -> None:
        if not self.is_open:
            raise RecorderError(f"{self.path}: bag is not open")

    def _fail(self, err: OSError) -> None:
        self._abort_quietly()
        self._closed = True
        if _is_disk_full(err):
            raise DiskFullError(
                f"{self.path}: disk full ({err.strerror}) after {self.message_count} messages; "
                "episode aborted (run `recover` on it), earlier episodes are intact") from None
        raise RecorderError(f"{self.path}: write failed ({err.strerror}); episode aborted") from None


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
