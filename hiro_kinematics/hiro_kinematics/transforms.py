"""Rotation helpers (pure numpy): rotation matrices <-> quaternions (ROS order x, y, z, w)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt


def quaternion_from_matrix(rot: npt.ArrayLike) -> np.ndarray:
    """``(..., 3, 3)`` rotation matrices -> ``(..., 4)`` unit quaternions (x, y, z, w), w >= 0.

    Shepperd's method: picks the largest of (w, x, y, z) per matrix, so it is accurate for
    every rotation, including 180-degree turns.
    """
    r = np.asarray(rot, dtype=np.float64)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    trace = m00 + m11 + m22
    cand = np.stack([trace, m00, m11, m22], axis=-1)
    pick = np.argmax(cand, axis=-1)
    q = np.empty((*r.shape[:-2], 4))
    # w largest
    t = np.sqrt(np.maximum(1.0 + trace, 1e-300)) * 2.0
    qw = np.stack(
        [
            (r[..., 2, 1] - r[..., 1, 2]) / t,
            (r[..., 0, 2] - r[..., 2, 0]) / t,
            (r[..., 1, 0] - r[..., 0, 1]) / t,
            0.25 * t,
        ],
        axis=-1,
    )
    t = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 1e-300)) * 2.0
    qx = np.stack(
        [
            0.25 * t,
            (r[..., 0, 1] + r[..., 1, 0]) / t,
            (r[..., 0, 2] + r[..., 2, 0]) / t,
            (r[..., 2, 1] - r[..., 1, 2]) / t,
        ],
        axis=-1,
    )
    t = np.sqrt(np.maximum(1.0 - m00 + m11 - m22, 1e-300)) * 2.0
    qy = np.stack(
        [
            (r[..., 0, 1] + r[..., 1, 0]) / t,
            0.25 * t,
            (r[..., 1, 2] + r[..., 2, 1]) / t,
            (r[..., 0, 2] - r[..., 2, 0]) / t,
        ],
        axis=-1,
    )
    t = np.sqrt(np.maximum(1.0 - m00 - m11 + m22, 1e-300)) * 2.0
    qz = np.stack(
        [
            (r[..., 0, 2] + r[..., 2, 0]) / t,
            (r[..., 1, 2] + r[..., 2, 1]) / t,
            0.25 * t,
            (r[..., 1, 0] - r[..., 0, 1]) / t,
        ],
        axis=-1,
    )
    q = np.choose(pick[..., None], [qw, qx, qy, qz])
    q *= np.where(q[..., 3:4] < 0.0, -1.0, 1.0)
    out: np.ndarray = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return out


def matrix_from_quaternion(quat: npt.ArrayLike) -> np.ndarray:
    """``(..., 4)`` quaternions (x, y, z, w; normalised here) -> ``(..., 3, 3)`` rotations."""
    q = np.asarray(quat, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty((*q.shape[:-1], 3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - z * w)
    out[..., 0, 2] = 2 * (x * z + y * w)
    out[..., 1, 0] = 2 * (x * y + z * w)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - x * w)
    out[..., 2, 0] = 2 * (x * z - y * w)
    out[..., 2, 1] = 2 * (y * z + x * w)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def quaternion_from_rotation_rows(rot: Sequence[Sequence[float]]) -> tuple[float, float, float, float]:
    """One 3x3 rotation (nested sequences of floats) -> (x, y, z, w), w >= 0; math only.

    The same Shepperd method as :func:`quaternion_from_matrix`, without numpy's per-call
    overhead (the FK service converts five matrices per request).
    """
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = rot
    trace = m00 + m11 + m22
    if trace >= m00 and trace >= m11 and trace >= m22:
        t = 2.0 * math.sqrt(max(1.0 + trace, 1e-300))
        q = ((m21 - m12) / t, (m02 - m20) / t, (m10 - m01) / t, 0.25 * t)
    elif m00 >= m11 and m00 >= m22:
        t = 2.0 * math.sqrt(max(1.0 + m00 - m11 - m22, 1e-300))
        q = (0.25 * t, (m01 + m10) / t, (m02 + m20) / t, (m21 - m12) / t)
    elif m11 >= m22:
        t = 2.0 * math.sqrt(max(1.0 - m00 + m11 - m22, 1e-300))
        q = ((m01 + m10) / t, 0.25 * t, (m12 + m21) / t, (m02 - m20) / t)
    else:
        t = 2.0 * math.sqrt(max(1.0 - m00 - m11 + m22, 1e-300))
        q = ((m02 + m20) / t, (m12 + m21) / t, 0.25 * t, (m10 - m01) / t)
    norm = math.sqrt(sum(v * v for v in q)) * (-1.0 if q[3] < 0.0 else 1.0)
    return (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm)
