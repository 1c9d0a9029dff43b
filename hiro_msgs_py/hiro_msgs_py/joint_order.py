"""Reordering named joint values into the canonical order (pure, no ROS imports)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from hiro_msgs_py.errors import JointNameError, JointValueError
from hiro_msgs_py.joints import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS


def canonical_indices(names: Sequence[str], *, allow_subset: bool = False) -> np.ndarray:
    """Map ``names`` to canonical indices.

    Returns an ``(len(names),)`` int array ``idx`` such that ``names[k] == JOINT_NAMES[idx[k]]``.
    Raises JointNameError listing unknown or duplicated names, and (unless ``allow_subset``)
    the missing ones.
    """
    names = list(names)
    unknown = [n for n in names if n not in JOINT_INDEX]
    if unknown:
        raise JointNameError(f"unknown joint names {unknown}; expected names from {JOINT_NAMES}")
    seen: set[str] = set()
    duplicated = sorted({n for n in names if n in seen or seen.add(n)})  # type: ignore[func-returns-value]
    if duplicated:
        raise JointNameError(f"duplicated joint names {duplicated}")
    if not allow_subset:
        missing = [n for n in JOINT_NAMES if n not in seen]
        if missing:
            raise JointNameError(f"missing joint names {missing}")
    return np.fromiter((JOINT_INDEX[n] for n in names), dtype=np.intp, count=len(names))


def to_canonical(
    names: Sequence[str],
    values: Sequence[float] | npt.ArrayLike,
    *,
    allow_subset: bool = False,
    fill: float = np.nan,
    field: str = "position",
) -> tuple[np.ndarray, np.ndarray]:
    """Reorder named values into canonical order.

    Returns ``(values15, present)``: a ``(15,)`` float64 array (``fill`` where a joint is
    absent) and a ``(15,)`` bool mask of the joints that were given.  ``field`` names the
    values in error messages.
    """
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if arr.shape[0] != len(names):
        raise JointValueError(f"{field} has {arr.shape[0]} values for {len(names)} joint names")
    idx = canonical_indices(names, allow_subset=allow_subset)
    out = np.full(NUM_JOINTS, fill, dtype=np.float64)
    present = np.zeros(NUM_JOINTS, dtype=bool)
    out[idx] = arr
    present[idx] = True
    return out, present


def require_finite(values: npt.ArrayLike, *, field: str = "values") -> np.ndarray:
    """Return ``values`` as float64, raising JointValueError naming the non-finite joints."""
    arr = np.asarray(values, dtype=np.float64)
    bad = ~np.isfinite(arr)
    if bad.any():
        if arr.shape == (NUM_JOINTS,):
            which = {JOINT_NAMES[i]: float(arr[i]) for i in np.flatnonzero(bad)}
            raise JointValueError(f"non-finite {field}: {which}")
        raise JointValueError(f"non-finite {field} at indices {np.argwhere(bad).tolist()}")
    return arr


def require_shape(values: npt.ArrayLike, *, field: str = "values") -> np.ndarray:
    """Return ``values`` as a float64 ``(15,)`` array or raise JointValueError."""
    arr = np.asarray(values, dtype=np.float64)
    if arr.shape != (NUM_JOINTS,):
        raise JointValueError(f"{field} must have shape ({NUM_JOINTS},), got {arr.shape}")
    return arr
