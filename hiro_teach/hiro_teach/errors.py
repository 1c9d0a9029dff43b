"""Exceptions of hiro_teach.  Every message is one line that names the file and the problem."""

from __future__ import annotations

from pathlib import Path

from hiro_msgs_py.errors import HiroError


class TeachError(HiroError):
    """Base class of hiro_teach's errors."""


class BagError(TeachError):
    """A bag or session folder cannot be read: corrupt, truncated, foreign, missing metadata."""

    def __init__(self, path: Path | str, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class NeedsRecoveryError(BagError):
    """The bag was not finalised (its recorder was killed): run ``recover`` on it."""


class RecorderError(TeachError):
    """An episode cannot be started, written or stopped (wrong state, bad configuration)."""


class DiskFullError(RecorderError):
    """The disk (or the file size limit) is full while writing an episode."""


class OutputReadOnlyError(RecorderError):
    """The output folder cannot be written (read-only file system, no permission)."""
