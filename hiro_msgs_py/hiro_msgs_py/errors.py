"""Exceptions of the shared vocabulary."""

from __future__ import annotations


class HiroError(Exception):
    """Base class of every error raised by HIRO packages' pure modules."""


class JointNameError(HiroError, ValueError):
    """Joint names in a message are unknown, duplicated or missing."""


class JointValueError(HiroError, ValueError):
    """Joint values have the wrong length or are not finite."""


class ImageFormatError(HiroError, ValueError):
    """An image's encoding, size, stride or buffer length is not acceptable."""
