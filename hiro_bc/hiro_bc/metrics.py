"""Per-joint classification metrics of binary step predictions, and the success-rate
interval of the closed-loop tables (pure numpy)."""

from __future__ import annotations

import math

import numpy as np

from hiro_msgs_py.joints import JOINT_NAMES


def per_joint_metrics(pred: np.ndarray, truth: np.ndarray) -> dict[str, np.ndarray]:
    """``pred``, ``truth`` ``(N, 15)`` 0/1 -> accuracy, precision, recall, F1, each ``(15,)``.

    A joint with neither true nor predicted positives is perfect (precision, recall and F1
    are 1); otherwise an undefined ratio (no predicted, or no true positives) is 0.
    """
    p = pred.astype(bool)
    t = truth.astype(bool)
    tp = (p & t).sum(axis=0).astype(np.float64)
    fp = (p & ~t).sum(axis=0).astype(np.float64)
    fn = (~p & t).sum(axis=0).astype(np.float64)
    n = max(p.shape[0], 1)
    acc = (p == t).sum(axis=0) / n
    empty = (tp + fp + fn) == 0
    precision = np.divide(tp, tp + fp, out=empty.astype(np.float64), where=(tp + fp) > 0)
    recall = np.divide(tp, tp + fn, out=empty.astype(np.float64), where=(tp + fn) > 0)
    f1 = np.divide(2 * tp, 2 * tp + fp + fn, out=np.ones_like(tp), where=~empty)
    return {"accuracy": acc, "precision": precision, "recall": recall, "f1": f1}


def format_table(metrics: dict[str, np.ndarray]) -> str:
    """Joint-by-joint text table of ``per_joint_metrics`` with a mean row."""
    cols = list(metrics)
    lines = [f"{'joint':<18}" + "".join(f"{c:>11}" for c in cols)]
    for j, name in enumerate(JOINT_NAMES):
        lines.append(f"{name:<18}" + "".join(f"{metrics[c][j]:>11.3f}" for c in cols))
    lines.append(f"{'mean':<18}" + "".join(f"{metrics[c].mean():>11.3f}" for c in cols))
    return "\n".join(lines)


Z_95 = 1.959963984540054
"""The standard normal's 97.5th percentile: a two-sided 95 % interval."""


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a success rate ``successes / n`` (95 % by default).

    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0/n or n/n,
    which small evaluations (N = 20) hit: 0/20 -> (0, 0.161), 20/20 -> (0.839, 1).
    """
    if isinstance(successes, bool) or isinstance(n, bool) or int(successes) != successes or int(n) != n:
        raise ValueError(f"successes and n must be integers, got {successes!r}, {n!r}")
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need n >= 1 and 0 <= successes <= n, got {successes}/{n}")
    if not z > 0:
        raise ValueError(f"z must be > 0, got {z}")
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    lo, hi = centre - half, centre + half
    return (0.0 if successes == 0 else max(0.0, lo), 1.0 if successes == n else min(1.0, hi))
