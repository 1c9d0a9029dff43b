"""Checks shared by the config dataclasses of every package (pure, no rclpy)."""

from __future__ import annotations

import math
from collections.abc import Iterable


def require_positive(name: str, value: object, error: type[Exception] = ValueError, reason: str = "") -> float:
    """``value`` as a float when it is a finite number > 0, else ``error`` naming it (and
    ``reason``, why it must be, when given).

    The one "finite and > 0" check of the suite: rates, periods, timeouts and sizes of every
    config dataclass go through it, so they all refuse NaN, inf, 0, negatives and non-numbers
    (a bool included) with the same message."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    if not ok:
        why = f" ({reason})" if reason else ""
        raise error(f"{name} must be finite and > 0{why}, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def require_positive_fields(obj: object, names: Iterable[str], error: type[Exception] = ValueError) -> None:
    """``require_positive`` on each attribute ``names`` of ``obj`` (a config dataclass)."""
    for name in names:
        require_positive(name, getattr(obj, name), error)


def require_exact_keys(
    where: str, what: str, given: Iterable[str], expected: Iterable[str], error: type[Exception] = ValueError
) -> None:
    """``error`` naming the unknown and the missing ones when the keys ``given`` (of a mapping
    read from a file: joints, fingers) are not exactly ``expected``; ``what`` names them in
    the plural ("joints")."""
    given_set, expected_list = set(given), list(expected)
    unknown = sorted(given_set - set(expected_list))
    missing = [k for k in expected_list if k not in given_set]
    if unknown or missing:
        raise error(f"{where}: unknown {what} {unknown}, missing {what} {missing}")
