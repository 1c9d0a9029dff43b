"""Exceptions of hiro_driver's pure modules."""

from __future__ import annotations

from hiro_msgs_py.errors import HiroError


class DriverError(HiroError):
    """Base class of every hiro_driver error."""


class ConfigError(DriverError, ValueError):
    """A configuration value (gains, limits, calibration, rates) is invalid."""


class CommandRejected(DriverError, ValueError):
    """A command (target, step, duty, mode) was refused; the message says why.

    ``reason`` is a short stable key counted in diagnostics (``non_finite``, ``out_of_range``,
    ``wrong_mode``, ``wrong_shape``, ``unknown_names``).
    """

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class ProtocolError(DriverError):
    """A frame cannot be encoded, or a decoded payload does not match its message type."""


class LinkError(DriverError, OSError):
    """The serial link is lost, or the board answered the handshake wrongly."""
