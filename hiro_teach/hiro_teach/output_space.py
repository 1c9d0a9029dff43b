"""Room on the recorder's output file system: a reserve for closing a bag, and a probe (pure).

A bag that hits a full disk still has to write its summary (MCAP: one chunk index per flush)
and ``metadata.yaml`` to be readable.  :class:`SpaceReserve` keeps ``reserve_bytes`` allocated
in ``<session>/.hiro_reserve`` while recording; when the disk fills, the recorder deletes it and
closes the bag in the space it frees.  :meth:`SpaceReserve.problem` says why a new episode may
not start (too little free space, not writable), or "" when it may.
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

from hiro_teach.episode_writer import output_error
from hiro_teach.errors import RecorderError

RESERVE_NAME = ".hiro_reserve"
PROBE_NAME = ".hiro_write_probe"

RESERVE_BYTES = 2 * 1024 * 1024
"""Kept for closing a bag on a full disk: an MCAP chunk index is 61 + 10 x topics bytes, so
2 MiB closes a bag of about 16,000 flushes or 1 MiB chunks with 7 topics (plus metadata)."""

MIN_FREE_BYTES = 4 * 1024 * 1024
"""Free space (beyond the reserve) a new episode needs to start: under a second of the camera
(320 x 160 RGB at 30 Hz is 4.6 MB/s), so an episode never starts on a disk that is full."""


class SpaceReserve:
    """The reserve file of one session folder."""

    def __init__(self, folder: Path, reserve_bytes: int = RESERVE_BYTES, min_free_bytes: int = MIN_FREE_BYTES) -> None:
        self.path = folder / RESERVE_NAME
        self.reserve_bytes = reserve_bytes
        self.min_free_bytes = min_free_bytes

    def ensure(self) -> None:
        """Allocate the reserve (real blocks, not a sparse file) and check free space after it.

        Raises DiskFullError (with the free and needed bytes) or OutputReadOnlyError.
        """
        folder = self.path.parent
        try:
            _write_probe(folder)
            have = self.path.stat().st_size if self.path.is_file() else 0
            if have < self.reserve_bytes:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT, 0o644)
                try:
                    os.posix_fallocate(fd, 0, self.reserve_bytes)
                    os.fsync(fd)
                finally:
                    os.close(fd)
            free = shutil.disk_usage(self.path.parent).free
        except OSError as err:
            self.release()
            raise output_error(folder, "cannot start an episode", err) from err
        if free < self.min_free_bytes:
            raise output_error(
                folder,
                f"cannot start an episode: {free} bytes free, needs "
                f"{self.min_free_bytes} beyond the {self.reserve_bytes}-byte reserve",
                OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)),
            )

    def release(self) -> int:
        """Delete the reserve (the disk is full: its room closes the bag); bytes freed."""
        try:
            size = self.path.stat().st_size
            self.path.unlink()
        except OSError:
            return 0
        return size

    def problem(self) -> str:
        """Why a new episode cannot start now ("" = it can), without allocating anything."""
        folder = self.path.parent
        try:
            usage = shutil.disk_usage(folder)
        except OSError as err:
            return str(RecorderError(f"{folder}: {err.strerror}"))
        try:
            _write_probe(folder)
        except OSError as err:
            return str(output_error(folder, "cannot start an episode", err))
        try:
            have = self.path.stat().st_size if self.path.is_file() else 0
        except OSError:
            have = 0
        need = self.min_free_bytes + max(0, self.reserve_bytes - have)
        if usage.free < need:
            return f"{folder}: disk full, {usage.free} bytes free, needs {need}"
        return ""


def _write_probe(folder: Path) -> None:
    """Create, write and delete a small file: ``os.access`` says "writable" on a file system
    the kernel has turned read-only after an error (``emergency_ro``)."""
    probe = folder / PROBE_NAME
    fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        os.write(fd, b"hiro")
    finally:
        os.close(fd)
        probe.unlink(missing_ok=True)
