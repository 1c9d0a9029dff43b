"""Exceptions of hiro_bc."""

from __future__ import annotations

from hiro_msgs_py.errors import HiroError


class BcError(HiroError):
    """Base class of every hiro_bc error."""


class EpisodeError(BcError, ValueError):
    """An episode bag is missing, unreadable, or lacks the topics a dataset needs."""


class DatasetError(BcError, ValueError):
    """A dataset cannot be built or split as asked (no usable episodes, too few to split...)."""


class CheckpointError(BcError, ValueError):
    """A checkpoint is unreadable, unsafe, malformed, or does not fit what loads it."""


class PreprocessingMismatch(CheckpointError):
    """A checkpoint was trained with other preprocessing constants than this code applies."""


class PolicyOutputError(BcError, ArithmeticError):
    """The model produced a non-finite output."""
