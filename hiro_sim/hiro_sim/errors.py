"""Exceptions of hiro_sim's pure modules."""

from __future__ import annotations

from hiro_msgs_py.errors import HiroError


class SimError(HiroError):
    """Base class of hiro_sim errors."""


class ModelBuildError(SimError, ValueError):
    """The hand description cannot be turned into a MuJoCo model."""


class ModelLoadError(SimError, RuntimeError):
    """A generated model file is missing or MuJoCo refuses it."""


class TaskError(SimError, ValueError):
    """An unknown task name or an invalid task request."""


class SimConfigError(SimError, ValueError):
    """An invalid simulator configuration value."""
